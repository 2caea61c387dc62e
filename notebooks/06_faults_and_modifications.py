# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Faulty teeth, their vibration signature, and tip relief
#
# (Run on `zhang2025_v0`, the preset before its calibration (docs/calibration.md): the
# numbers quoted below were measured with it.)
#
# The reference helical pair (`zhang2025`, 21/65 teeth) with one damaged pinion tooth: a
# root crack, a spall, a chipped or a missing tooth. This notebook shows
#
# 1. what each fault does to the time-varying mesh stiffness (TVMS) over one pinion
#    revolution, for the helical pair and its spur version;
# 2. the dynamic response of a cracked pair at 6,000 rpm: the once-per-revolution pattern
#    in the dynamic transmission error (DTE), the Poincare section at one revolution and the
#    sidebands about the mesh order 21 in the order spectrum;
# 3. how the classical condition indicators grow with the crack depth at several speeds,
#    and a small classifier that tells the crack depths apart from them;
# 4. the static transmission error with and without a tip relief against the torque.
#
# **Horizons.** Full: 256 phases per mesh cycle, 20 + 16 revolutions for the response and a
# dataset of 6 crack depths x 13 speeds (6 + 4 revolutions each). With `JAXGEAR_QUICK=1`
# (the test suite) 128 phases a cycle, 2 + 2 revolutions, a 3 x 2 dataset of 1 + 1
# revolutions, a forest of 30 trees and 4 torques for the STE: too short for the motion to
# settle and far too small for the classifier to mean anything; read the numbers of the full
# run in the markdown cells (for the STE also in `docs/transmission_error.md`). Its time is
# almost all compilation (the dataset's program about 35 s of its minute).

# %%
# ruff: noqa: E402 (x64 is switched on before anything else is imported)
import os

import jax


jax.config.update("jax_enable_x64", True)
import equinox as eqx
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

import jaxgear as jg


QUICK = os.environ.get("JAXGEAR_QUICK") == "1"
pair = jg.gear_pair_from_config(jg.load_config("zhang2025_v0"))
spur = jg.gear_pair_from_config(jg.load_config("zhang2025_v0", overrides=["helix_angle=0"]))
geo = pair.geometry()
z1, z2 = pair.pinion.teeth, pair.gear.teeth
b = float(pair.face_width)
h_root = float(jg.tooth_section(geo.pinion).root_half_width)
addendum = float(geo.pinion.tip_radius - geo.pinion.pitch_radius)
path = float(geo.path_end - geo.path_start)
print(f"{z1}/{z2} teeth, face width {b * 1e3:.0f} mm, path of contact {path * 1e3:.2f} mm")
print(f"pinion tooth: root half thickness {h_root * 1e3:.3f} mm, addendum {addendum * 1e3:.2f} mm")
eps_a, eps_b = float(geo.contact_ratio), float(geo.overlap_ratio)
print(f"contact ratios: transverse {eps_a:.3f}, overlap {eps_b:.3f}")

# %% [markdown]
# ## 1. The mesh stiffness of a faulty tooth
#
# A `ToothCondition` describes one tooth (lengths in m): a root crack of depth
# `crack_depth` at 45 degrees from the root circle of the loaded flank, across
# `crack_extent` of the face from the front face with a straight, linear or parabolic
# front; a spall (`spall_start`, `spall_length` along the path of contact, `spall_width`
# across the face); `lost_height` at the tip (a chipped tooth), or all of it
# (`ToothCondition.missing()`). `ToothConditions(pinion={0: ...})` puts it on pinion tooth
# 0, which enters contact at mesh phase 0, so the stiffness now repeats once per pinion
# revolution, 21 mesh cycles. `faulty_mesh_stiffness` is exact: healthy teeth give the
# healthy TVMS, and each faulty pair changes it only during its own passage (about
# `eps_alpha + eps_beta` = 4 cycles for this helical pair).
#
# One compiled function serves every condition with the same crack front and slice
# count, on either pair (the sizes are traced arrays): everything in this section but the
# parabolic fronts costs one compilation.

# %%
n_cycle = 128 if QUICK else 256
# One revolution from a cycle before tooth 0 enters contact (the TVMS repeats after z1 cycles).
phase = jnp.linspace(-1.0, z1 - 1.0, z1 * n_cycle, endpoint=False)


@eqx.filter_jit
def tvms(pair, condition):
    return jg.faulty_mesh_stiffness(pair, jg.ToothConditions(pinion={0: condition}), phase)


# A healthy tooth 0 through the same compiled path: the healthy TVMS (to 1e-12, tested).
healthy = np.asarray(tvms(pair, jg.ToothCondition()))
depths = (0.5e-3, 1.0e-3, 1.5e-3, 2.0e-3)
cracked = {q: np.asarray(tvms(pair, jg.ToothCondition(crack_depth=q))) for q in depths}
p = np.asarray(phase)
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True, width_ratios=(2, 1))
for ax in axes:
    ax.plot(p, healthy / 1e8, "k", lw=1, label="healthy")
    for q, k in cracked.items():
        ax.plot(p, k / 1e8, lw=0.9, label=f"crack {q * 1e3:.1f} mm")
axes[0].set(xlabel="mesh phase (cycles; one pinion revolution)", ylabel="TVMS (1e8 N/m)")
axes[1].set(xlim=(-1, 5), xlabel="mesh phase (cycles)", title="the passage of tooth 0")
axes[0].legend(fontsize=8, ncol=3)
plt.show()
print("crack depth  mean loss  largest loss (of the healthy TVMS at that phase)")
for q, k in cracked.items():
    print(
        f"  {q * 1e3:.1f} mm     {100 * (1 - k.mean() / healthy.mean()):6.3f} %"
        f"   {100 * np.max(1 - k / healthy):6.2f} %"
    )

# %% [markdown]
# The loss grows much faster than the depth (the second moment of area of the cracked
# section falls with the cube of the thickness left): full run, mean loss 0.003, 0.053,
# 0.224 and 0.468 % and largest loss 0.02, 0.46, 1.94 and 4.06 % for 0.5 to 2 mm. Small
# numbers: one tooth of 21 is cracked, and in a helical pair it carries only a part of the
# load at any time, shared with the three or four other pairs in contact.
#
# ### Across part of the face
#
# A real crack starts at one end of the face and runs out inside it. Against the crack
# through the whole face, the same 2 mm crack across half and across a quarter of the face
# from the front face (`crack_extent`). The slices of the face are independent springs, so
# the mean loss is in proportion to the cracked extent; in the helical pair the tooth's
# contact line sweeps across the face during the passage and crosses the cracked part only
# in the first cycles of it, so the dip is also shorter (a spur pair's line, parallel to
# the axis, meets it during the whole passage).
#
# A front that runs out gradually, `crack_front="parabolic"` (`q(y) = q0 sqrt(1 - y /
# extent)`, held piecewise constant over `crack_slices` face slices), costs another
# compilation of several seconds for 8 slices, so only the full run draws it. Full run,
# mean loss: straight through the whole face 0.468 %, over half of it 0.234 %, over a
# quarter 0.117 %; parabolic through the whole face 0.197 %, over half of it 0.099 %.

# %%
face = {
    "whole face": jg.ToothCondition(crack_depth=2e-3),
    "half the face": jg.ToothCondition(crack_depth=2e-3, crack_extent=b / 2),
    "a quarter of the face": jg.ToothCondition(crack_depth=2e-3, crack_extent=b / 4),
}
if not QUICK:
    face["parabolic, whole face"] = jg.ToothCondition(
        crack_depth=2e-3, crack_front="parabolic", crack_slices=8
    )
    face["parabolic, half the face"] = jg.ToothCondition(
        crack_depth=2e-3, crack_extent=b / 2, crack_front="parabolic", crack_slices=8
    )
fig, ax = plt.subplots(figsize=(7, 3.8))
ax.plot(p, healthy / 1e8, "k", lw=1, label="healthy")
for name, condition in face.items():
    k = np.asarray(tvms(pair, condition))
    ax.plot(p, k / 1e8, lw=0.9, label=f"2 mm, {name}")
    print(f"{name:25s}: mean loss {100 * (1 - k.mean() / healthy.mean()):.3f} %")
ax.set(xlim=(-1, 5), xlabel="mesh phase (cycles)", ylabel="TVMS (1e8 N/m)")
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ### A spall, a chipped and a missing tooth
#
# A spall 2 mm long along the path, centred on the pitch point, over the whole face: the
# flank loses contact there (the spall's slices carry nothing). A chipped tooth has lost
# half its addendum; a missing tooth never makes contact. In the helical pair the other
# pairs in contact still carry the load, so even the missing tooth leaves more than half
# of the stiffness.

# %%
pitch = float(geo.pinion.pitch_radius * jnp.sin(geo.transverse_pressure_angle) - geo.path_start)
others = {
    "spall 2 mm at the pitch point": jg.ToothCondition(spall_start=pitch - 1e-3, spall_length=2e-3),
    "chipped, half the addendum": jg.ToothCondition(lost_height=addendum / 2),
    "missing": jg.ToothCondition.missing(),
}
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
axes[0].plot(p, healthy / 1e8, "k", lw=1, label="healthy")
for name, condition in others.items():
    k = np.asarray(tvms(pair, condition))
    axes[0].plot(p, k / 1e8, lw=0.9, label=name)
    print(
        f"helical, {name:30s}: mean loss {100 * (1 - k.mean() / healthy.mean()):5.2f} %, "
        f"least {k.min() / healthy.mean():.3f} of the mean"
    )
axes[0].set(xlim=(-1, 5), xlabel="mesh phase (cycles)", ylabel="TVMS (1e8 N/m)", title="helical")
axes[0].legend(fontsize=8)

# The spur version: single contact between the double-contact zones, so the missing tooth
# leaves no tooth in contact at all for part of its passage.
spur_healthy = np.asarray(tvms(spur, jg.ToothCondition()))
axes[1].plot(p, spur_healthy / 1e8, "k", lw=1, label="healthy")
for name, condition in (
    ("crack 2 mm", jg.ToothCondition(crack_depth=2e-3)),
    ("missing", jg.ToothCondition.missing()),
):
    k = np.asarray(tvms(spur, condition))
    axes[1].plot(p, k / 1e8, lw=0.9, label=name)
    print(
        f"spur,    {name:30s}: mean loss {100 * (1 - k.mean() / spur_healthy.mean()):5.2f} %, "
        f"least {k.min() / spur_healthy.mean():.3f} of the mean"
    )
axes[1].set(xlim=(-1, 3), xlabel="mesh phase (cycles)", title="spur (helix angle 0)")
axes[1].legend(fontsize=8)
plt.show()

# %% [markdown]
# ## 2. The response of a cracked pair
#
# `jg.faulty_train(model, conditions)` puts the faulty stiffness into the pair's one-mesh
# train: its section period is one pinion revolution (21 mesh periods), so `simulate`'s
# periods are revolutions and its Poincare section (`response.poincare_ys`) is taken once
# per revolution. The healthy reference goes through the same path with a healthy tooth 0
# (crack depth 0; a zero depth leaves the crack out of the model, so it is compiled apart).

# %%
model = jg.dynamics_from_config(jg.load_config("zhang2025_v0", overrides=["speed=6000"]))
per_mesh = 32
n_rev = z1 * per_mesh  # samples per revolution
horizon = (
    dict(transient_periods=2, kept_periods=2)
    if QUICK
    else dict(transient_periods=20, kept_periods=16)
)
deflection = eqx.filter_jit(jg.mesh_deflection_and_force)
responses, dte = {}, {}
for name, q in (("healthy", 0.0), ("crack 1.5 mm", 1.5e-3)):
    conditions = jg.ToothConditions(pinion={0: jg.ToothCondition(crack_depth=q)})
    train = jg.faulty_train(model, conditions)
    responses[name] = jg.simulate(train, samples_per_period=n_rev, **horizon)
    delta, force = deflection(responses[name])
    dte[name] = np.asarray(delta[:-1, 0])  # whole revolutions (the last sample starts the next)
    x = dte[name]
    print(f"{name}: DTE mean {x.mean() * 1e6:.4f} um, fluctuation RMS {x.std() * 1e9:.2f} nm")

# %% [markdown]
# ### The once-per-revolution pattern
#
# Top: the DTE fluctuation over the first kept revolution, healthy and cracked: the
# mesh-order ripple of the helical pair (1.16 um peak-to-peak) hides the crack. Bottom:
# the difference, cracked minus healthy, over all kept revolutions: a larger deflection,
# up to 46 nm (full run), once per revolution while tooth 0 is in contact, and nothing in
# between.

# %%
angle = np.arange(dte["healthy"].size) / n_rev  # pinion revolutions into the kept window
fig, axes = plt.subplots(2, 1, figsize=(9, 5.5))
first = angle < 1
for name, x in dte.items():
    axes[0].plot(angle[first] * z1, (x[first] - x.mean()) * 1e9, lw=0.8, label=name)
axes[0].set(xlabel="mesh cycles into the first kept revolution", ylabel="DTE fluctuation (nm)")
axes[0].legend(fontsize=8, loc="lower right")
difference = dte["crack 1.5 mm"] - dte["healthy"]
axes[1].plot(angle, difference * 1e9, "C3", lw=0.8)
axes[1].set(xlabel="pinion revolutions", ylabel="cracked - healthy (nm)")
fig.tight_layout()
plt.show()
ripple = np.ptp(dte["healthy"])
print(f"healthy DTE peak-to-peak {ripple * 1e9:.1f} nm")
print(f"cracked - healthy: from {difference.min() * 1e9:.2f} to {difference.max() * 1e9:.2f} nm")

# %% [markdown]
# ### Poincare sections
#
# Left: the pinion's displacement and velocity along the line of action sampled once per
# *mesh* period, at the same mesh phase. The healthy pair's response repeats every mesh
# period: all its samples are one point. The cracked pair's repeats only once per
# revolution: 21 points, most of them on the healthy point and the few taken while tooth
# 0 is in contact (and while its disturbance dies out) away from it. Right: the Poincare
# section at one *revolution* (`response.poincare_ys`): the distance of each revolution's
# point from the last one. It falls to rounding (full run: below 1e-6 nm after the 20
# transient revolutions) for both, a period-1 motion in the revolution. The quick run
# keeps two revolutions only.

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
for j, (name, r) in enumerate(responses.items()):
    strobe = np.asarray(r.ys[:-1])[::per_mesh]
    axes[0].plot(
        strobe[:, 0] * 1e6,
        strobe[:, 5] * 1e3,
        "o" if j else "s",
        ms=4 if j else 9,
        mfc="none" if j else None,
        label=name,
    )
    section = np.asarray(r.poincare_ys)
    distance = np.linalg.norm((section[:-1, :5] - section[-1, :5]), axis=1)
    axes[1].semilogy(np.arange(distance.size), distance * 1e9, "o-", ms=4, label=name)
    print(f"{name}: distance from the last revolution's point, last {distance[-1] * 1e9:.2e} nm")
axes[0].set(xlabel="pinion y (um)", ylabel="pinion dy/dt (mm/s)", title="once per mesh period")
axes[1].set(
    xlabel="kept revolution", ylabel="|displacements - last| (nm)", title="once per revolution"
)
axes[0].legend(fontsize=8)
fig.tight_layout()
plt.show()

# %% [markdown]
# ### Order spectrum: sidebands about the mesh order
#
# The time-synchronous average (`time_synchronous_average`, over the kept revolutions)
# keeps what is synchronous with the pinion; its order spectrum (`order_spectrum`, orders
# = cycles per pinion revolution) shows the mesh order 21 and its harmonics. The cracked
# tooth modulates the meshing once per revolution: shaft orders 1, 2, ... and sidebands
# `21 +- k` appear, which the healthy pair does not have. Full run: the healthy TSA has
# the mesh order (581.2 nm) and its harmonic 42 and nothing else above 1e-5 nm; the
# cracked one has shaft orders 1, 2, 3 at 7.5, 6.9 and 5.9 nm, a whole comb of sidebands
# (21 -+ 1: 1.31 and 1.30 nm, 21 -+ 2: 1.22 and 1.21 nm, 21 -+ 3: 1.06 and 1.08 nm),
# and a mesh order barely changed (582.6 nm). The quick run's two transient revolutions
# leave a trace of the start (about 0.01 nm) at the low orders of the healthy pair.

# %%
fig, ax = plt.subplots(figsize=(9, 4))
spectra = {}
for j, (name, x) in enumerate(dte.items()):
    tsa = jg.time_synchronous_average(x, n_rev)
    orders, amplitude = jg.order_spectrum(tsa - jnp.mean(tsa), n_rev)
    orders, amplitude = np.asarray(orders), np.asarray(amplitude)
    spectra[name] = amplitude
    keep = orders <= 2.5 * z1
    marker = dict(marker="o", ms=4) if j else dict(marker="s", ms=7, mfc="none")
    ax.semilogy(orders[keep], amplitude[keep] * 1e9, ls="none", label=name, **marker)
ax.set(xlabel="order (per pinion revolution)", ylabel="TSA amplitude (nm)", ylim=(1e-4, 2e3))
for h in (1, 2):
    ax.axvline(h * z1, color="0.8", lw=0.8, zorder=0)
ax.legend(fontsize=8)
plt.show()
print("order   healthy (nm)   cracked (nm)")
for order in [1, 2, 3, z1 - 3, z1 - 2, z1 - 1, z1, z1 + 1, z1 + 2, z1 + 3, 2 * z1]:
    a, c = (spectra[name][order] * 1e9 for name in dte)
    print(f"{order:5d}   {a:12.5f}   {c:12.5f}")

# %% [markdown]
# ## 3. Condition indicators and the crack depth
#
# `fault_dataset` simulates every combination of crack severity (depth as a fraction of the
# tooth thickness at the root, 4.34 mm here: a severity of 0.3 is a 1.3 mm crack) and
# speed, vmapped in chunks (one compiled program), and keeps the DTE and a
# housing-acceleration proxy (the bearing forces over a 20 kg housing), sampled uniformly
# over whole revolutions with 5 % seeded Gaussian noise, their TSAs and the indicators of
# `docs/diagnostics.md` for each.

# %%
if QUICK:
    severities, speeds = [0.0, 0.3, 0.6], [3000.0, 6000.0]
    grid = dict(transient_revolutions=1, revolutions=1, samples_per_mesh=8, chunk_size=6)
else:
    severities = [0.0, 0.15, 0.3, 0.4, 0.5, 0.6]
    speeds = list(np.linspace(2000.0, 8000.0, 13))
    grid = dict(transient_revolutions=6, revolutions=4, samples_per_mesh=16, chunk_size=13)
ds = jg.fault_dataset(
    model, fault="crack", severities=severities, speeds=speeds, noise=0.05, seed=0, **grid
)
print(f"{ds.sizes['point']} points, all successful: {bool(ds.successful.all())}")
names = ("rms", "kurtosis", "crest_factor", "fm0", "fm4", "na4", "sideband_level")
for signal in ("dte", "acceleration"):
    fig, axes = plt.subplots(2, 4, figsize=(13, 5.5))
    for ax, name in zip(axes.flat, names, strict=False):
        for j, v in enumerate(speeds):
            at = ds.speed.values == v
            ax.plot(
                ds.severity.values[at],
                ds[f"{signal}_{name}"].values[at],
                ".-",
                color=plt.cm.viridis(j / max(len(speeds) - 1, 1)),
                lw=0.8,
                ms=4,
            )
        ax.set(title=f"{signal} {name}", xlabel="crack severity")
    axes.flat[-1].axis("off")
    sm = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(min(speeds), max(speeds)))
    fig.colorbar(sm, ax=axes.flat[-1], label="speed (rpm)", fraction=0.5)
    fig.tight_layout()
    plt.show()

# %% [markdown]
# Full run, the median over the 13 speeds at severity 0 and 0.6 (2.6 mm): the DTE's
# sideband level rises from 0.0039 to 0.026, FM4 from 2.77 to 3.92, NA4 from 2.81 to 4.14,
# FM0 from 1.88 to 2.24, the crest factor from 1.44 to 1.92 and the kurtosis from 1.47 to
# 1.54 (the impulsive ones, kurtosis, crest factor and FM0, most at low speed: at
# 2,000 rpm the kurtosis reaches 2.59 and FM0 3.19); the RMS is set by the speed and
# hardly moves. At a severity of 0.15 (0.65 mm, 0.006 % of the mean stiffness) the
# changes are within the scatter over speeds and noise; at 0.3 (1.3 mm, 0.15 %) they
# begin to show. The acceleration proxy shows little (its sideband level goes from 0.0040
# to 0.0056, within its scatter): its fluctuation is dominated by the mesh harmonics of
# the bearing forces, and the crack's modulation of them is small against the 5 % noise.
#
# ### A classifier of the crack depth
#
# A random forest on the 14 indicator columns and the speed (known: the TSA needs a
# once-per-revolution tachometer signal anyway) predicts the severity class. The points
# are split into training and test sets by a fixed seed, stratified by severity, so each
# test point is at a speed the forest has seen for the other severities but not for its
# own. With the quick grid (6 points) it is a smoke test only.

# %%
from sklearn.ensemble import RandomForestClassifier
from sklearn.metrics import accuracy_score, confusion_matrix
from sklearn.model_selection import train_test_split


features = [f"{s}_{n}" for s in ("dte", "acceleration") for n in names] + ["speed"]
X = np.column_stack([ds[f].values for f in features])
labels = np.unique(ds.severity.values)
y = np.searchsorted(labels, ds.severity.values)
X_train, X_test, y_train, y_test = train_test_split(
    X, y, test_size=0.5 if QUICK else 0.3, random_state=0, stratify=y
)
trees = 30 if QUICK else 300
forest = RandomForestClassifier(n_estimators=trees, random_state=0).fit(X_train, y_train)
predicted = forest.predict(X_test)
accuracy = accuracy_score(y_test, predicted)
near = np.mean(np.abs(predicted - y_test) <= 1)
print(f"{len(y_train)} training points, {len(y_test)} test points, test accuracy {accuracy:.3f}")
print(f"within one severity class: {near:.3f}")
matrix = confusion_matrix(y_test, predicted, labels=np.arange(labels.size))
order = np.argsort(forest.feature_importances_)
fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
axes[0].imshow(matrix, cmap="Blues")
for (i, j), count in np.ndenumerate(matrix):
    color = "w" if count > matrix.max() / 2 else "k"
    axes[0].text(j, i, str(count), ha="center", va="center", color=color)
ticks = [f"{s:g}" for s in labels]
axes[0].set(
    xticks=range(labels.size),
    xticklabels=ticks,
    yticks=range(labels.size),
    yticklabels=ticks,
    xlabel="predicted severity",
    ylabel="true severity",
    title=f"test accuracy {accuracy:.2f}",
)
axes[1].barh(np.asarray(features)[order], forest.feature_importances_[order])
axes[1].set(xlabel="importance (mean decrease in impurity)")
fig.tight_layout()
plt.show()

# %% [markdown]
# Full run: test accuracy 0.50 on 24 test points, 0.83 within one class. The three shallow
# classes (0, 0.15, 0.3: up to 1.3 mm) are confused among themselves but never taken for a
# deep crack; of the deep ones (0.4 to 0.6) 9 of 12 are exact, all four at 0.6, and one
# at 0.4 is taken for healthy. The DTE indicators carry the importance (sideband level
# 0.13, FM4 0.13, FM0 0.12, crest factor 0.11, NA4 0.10, kurtosis 0.10), each acceleration
# indicator and the speed about 0.04, the DTE's RMS 0.01. What limits the classifier is
# the physics: a shallow crack changes the indicators less than the speed and the noise
# do.

# %% [markdown]
# ## 4. Tip relief and the static transmission error
#
# A modification is designed for a load. The static transmission error (STE, the approach
# of the gears under a torque at rest, `docs/transmission_error.md`) of the spur and the
# helical version of the pair, with and without the classical long linear tip relief on
# pinion and gear sized for a design torque of 50 N m: an amount equal to the deflection
# of one tooth pair, `F / (b <k>)`, over the whole double-contact zone `(eps_alpha - 1) p_bt`.
# The unmodified pair is a zero relief of the same length (the same compiled program).
# The command line has it too: `jaxgear ste --preset zhang2025_v0 --tip-relief 7e-6`.

# %%
design = 50.0  # N m
n_ste = 64 if QUICK else 256  # phases per mesh cycle
torques = jnp.asarray([5.0, 25.0, 50.0, 100.0] if QUICK else np.geomspace(0.5, 200.0, 27))


def long_relief(pair, amount_scale=1.0):
    g = pair.geometry()
    force = design / float(g.pinion.base_radius)
    amount = force / (float(pair.face_width) * float(jg.mean_slice_stiffness(pair)))
    length = float((g.contact_ratio - 1) * g.transverse_base_pitch)
    tooth = jg.ToothModification(tip_relief=amount_scale * amount, tip_relief_length=length)
    return jg.PairModification(tooth, tooth)


@eqx.filter_jit
def peak_to_peak(pair, torques, modification):
    return jax.vmap(
        lambda t: jg.ste_peak_to_peak(pair, t, n_phase=n_ste, modification=modification)
    )(torques)


fig, axes = plt.subplots(1, 2, figsize=(11, 4))
for ax, (title, gears) in zip(axes, (("spur", spur), ("helical", pair)), strict=True):
    relief = long_relief(gears)
    plain = np.asarray(peak_to_peak(gears, torques, long_relief(gears, 0.0)))
    relieved = np.asarray(peak_to_peak(gears, torques, relief))
    ax.loglog(torques, plain * 1e6, "o-", ms=3, label="unmodified")
    ax.loglog(torques, relieved * 1e6, "s-", ms=3, label="long tip relief for 50 N m")
    ax.axvline(design, color="0.7", lw=0.8)
    ax.set(
        title=f"{title}: C_a {float(relief.pinion.tip_relief) * 1e6:.2f} um", xlabel="torque (N m)"
    )
    at = int(np.argmin(np.abs(np.asarray(torques) - design)))
    light = int(np.argmin(np.abs(np.asarray(torques) - design / 10)))
    print(
        f"{title}: STE peak-to-peak at {float(torques[at]):.3g} N m {plain[at] * 1e6:.3f} -> "
        f"{relieved[at] * 1e6:.3f} um, at {float(torques[light]):.3g} N m "
        f"{plain[light] * 1e6:.3f} -> {relieved[light] * 1e6:.3f} um"
    )
    best = int(np.argmin(relieved))
    print(
        f"  least with the relief: {relieved[best] * 1e6:.3f} um at {float(torques[best]):.3g} N m"
    )
axes[0].set_ylabel("STE peak-to-peak (um)")
axes[0].legend(fontsize=8)
plt.show()

# %% [markdown]
# Each relief is best at one load (the Harris map): near the design torque the entering
# pair takes up its load gradually and the STE fluctuates much less; at a tenth of it the
# relief is not closed, the STE follows the relief's own profile and fluctuates ten times
# more than without it. The helical pair, whose contact lines already enter gradually,
# fluctuates about ten times less to begin with and behaves alike. Full run (256 phases a
# cycle), peak-to-peak without -> with the relief: spur 3.45 -> 1.04 um at 50 N m and
# 0.35 -> 3.91 um at 5 N m, helical 0.449 -> 0.111 um and 0.045 -> 0.310 um (as in
# `docs/transmission_error.md`). The least fluctuation with the relief is not at the
# design torque but above it, at 63 N m (spur 0.69 um, helical 0.031 um): the sizing rule
# is an estimate, not the optimum, and `jax.grad` of `jg.ste_rms` can size the relief for
# the design load instead.
