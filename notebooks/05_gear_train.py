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
# # A two-stage EV reducer as a gear train
#
# (Run on `zhang2025_v0`, the preset before its calibration (docs/calibration.md): the
# numbers quoted below were measured with it.)
#
# The preset `ev_reducer_2stage`: the reference paper's helical pair (21/65 teeth) as the
# high-speed stage, an estimated 23/67 second stage (overall ratio 9.02) and the
# intermediate shaft between them. This notebook shows the train's kinematics and section
# period, its modes and Campbell chart for every mesh order, the exact slice stiffness of a
# mesh against its Fourier series, the response at 12,000 rpm and a speed sweep.
#
# **Horizons.** Full: the preset's 8 + 8 section periods (520 + 520 input-mesh periods) and
# 120 speeds. With `JAXGEAR_QUICK=1` (the test suite) 2 + 3 sections and 4 speeds, too short
# for the motion to settle: read the numbers of the full run in `docs/gear_trains.md`.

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
train = jg.train_from_config(jg.load_train_config("ev_reducer_2stage"))
section = train.excitation()
print("bodies:", ", ".join(train.body_names()))
print("speed ratios to the input:", [str(r) for r in train.speed_ratios()])
print(f"overall ratio {float(1 / train.speed_ratios()[-1]):.4f}")
print("mesh orders (teeth per input revolution):", [str(o) for o in train.mesh_orders()])
print(
    f"section period: {section.input_mesh_periods} input-mesh periods, "
    f"{section.mesh_cycles[1]} cycles of stage 2; periodic forcing: {section.periodic}"
)
print("states:", ", ".join(train.state_names()[: train.n_dof]))

# %% [markdown]
# ## Modes and the Campbell chart
#
# Eleven modes. The two near 10.7 and 11 kHz are the mesh modes, shared by both meshes
# through the intermediate shaft; the low modes are bearing and shaft modes with a few
# per cent of their strain energy in stage 2.

# %%
modes = jg.train_modes(train)
f = np.asarray(modes.frequencies)
share = np.asarray(modes.mesh_energy_share)
orders = np.asarray([float(o) for o in train.mesh_orders()])
for j in range(f.size):
    print(
        f"mode {j + 1:2d}: {f[j]:8.1f} Hz, mesh shares {100 * share[0, j]:5.1f} % / "
        f"{100 * share[1, j]:5.1f} %, met by stage-1 order at {60 * f[j] / orders[0]:7.0f} rpm, "
        f"stage-2 order at {60 * f[j] / orders[1]:7.0f} rpm"
    )
speed = np.linspace(0, 16000, 161)
fig, ax = plt.subplots(figsize=(7, 4.5))
for fj in f:
    ax.axhline(fj, color="0.7", lw=0.8)
for k, o in enumerate(orders):
    for h in (1, 2):
        ax.plot(speed, h * o * speed / 60, label=f"stage {k + 1}, order {h}")
ax.set(xlabel="input speed (rpm)", ylabel="frequency (Hz)", ylim=(0, 12000))
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## The stiffness of a mesh: exact piecewise against Fourier
#
# Each mesh uses the slice TVMS held piecewise between its kinks (no truncation). For the
# helical stage the 24-harmonic Fourier series is close; for a spur version of the same
# pair (helix angle 0) the series rings at the single/double-contact jumps, which the
# piecewise model keeps sharp.

# %%
phase = jnp.linspace(0.0, 2.0, 801)
fig, axes = plt.subplots(1, 2, figsize=(10, 3.5), sharey=True)
spur_cfg = jg.load_config("zhang2025_v0", overrides=["helix_angle=0"])
for ax, pair, title in (
    (axes[0], train.meshes[0].pair, "stage 1 (helical)"),
    (axes[1], jg.gear_pair_from_config(spur_cfg), "stage 1 as a spur pair"),
):
    exact = jg.SliceMeshStiffness.from_pair(pair)
    fourier = jg.FourierMeshStiffness.from_pair(pair)
    ax.plot(phase, exact(phase) / 1e8, label="slice, piecewise")
    ax.plot(phase, fourier(phase) / 1e8, "--", label="Fourier, 24 harmonics")
    ax.set(title=title, xlabel="mesh phase (cycles)")
axes[0].set_ylabel("stiffness (1e8 N/m)")
axes[0].legend()
plt.show()

# %% [markdown]
# ## The response at 12,000 rpm
#
# Full run: period-1 over the 65-period section, largest Lyapunov exponent about
# -161 1/s; DTE RMS 0.61 um on stage 1 and 1.32 um on stage 2.

# %%
horizon = (
    dict(transient_periods=2, kept_periods=3)
    if QUICK
    else dict(transient_periods=8, kept_periods=8)
)
at_12k = eqx.tree_at(lambda t: t.speed, train, jnp.asarray(12000.0))
response = jg.simulate(at_12k, samples_per_period=1040, **horizon)
delta, force = (np.asarray(a) for a in jg.mesh_deflection_and_force(response))
t = np.asarray(response.ts)
fig, axes = plt.subplots(2, 1, figsize=(9, 6))
for k in range(2):
    x = delta[:, k] - delta[:, k].mean()
    axes[0].plot((t - t[0]) * 1e3, x * 1e6, lw=0.7, label=f"stage {k + 1}")
    spectrum = np.abs(np.fft.rfft(x)) * 2 / x.size
    freq = np.fft.rfftfreq(x.size, t[1] - t[0]) / float(at_12k.mesh_frequencies[0])
    axes[1].semilogy(freq, spectrum * 1e6, lw=0.8, label=f"stage {k + 1}")
    print(f"stage {k + 1}: DTE RMS {x.std() * 1e6:.3f} um, mean force {force[:, k].mean():.0f} N")
axes[0].set(xlabel="time (ms)", ylabel="DTE fluctuation (um)")
axes[1].set(xlabel="frequency / input mesh frequency", ylabel="amplitude (um)", xlim=(0, 3))
axes[0].legend()
plt.show()

# %% [markdown]
# ## A speed sweep
#
# The Poincare samples of the input pinion's `y` at the section, and each mesh's RMS DTE,
# against speed (the work-queue engine; one compiled program for the whole sweep).

# %%
n = 4 if QUICK else 120
kw = (
    dict(
        horizon=jg.Horizon(jg.FixedTransient(2), kept_periods=3, samples_per_period=130),
        lyapunov_periods=2,
    )
    if QUICK
    else dict(
        horizon=jg.Horizon(jg.FixedTransient(8), kept_periods=8, samples_per_period=260),
        lyapunov_periods=4,
    )
)
ds = jg.sweep(
    train, "speed", np.linspace(3000, 16000, n), outputs=("y_p1",), lyapunov_transient=1, **kw
)
codes = ds.motion.values
print(
    {name: int(np.sum(codes == c)) for c, name in enumerate(jg.MOTION_NAMES) if np.any(codes == c)}
)
fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
v = ds.speed.values
axes[0].plot(
    np.repeat(v, ds.poincare_sample.size), ds.poincare_y_p1.values.ravel() * 1e6, ".", ms=2
)
axes[0].set_ylabel("y_p1 at the section (um)")
for k in range(2):
    axes[1].plot(v, ds.dte_rms.values[:, k] * 1e6, label=f"stage {k + 1}")
axes[1].set(xlabel="input speed (rpm)", ylabel="DTE RMS (um)")
axes[1].legend()
plt.show()
