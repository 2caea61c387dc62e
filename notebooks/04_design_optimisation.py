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
# # 04 Design optimisation: the quietest reducer over 8,000-12,000 rpm
#
# (Run on `zhang2025_v0`, the preset before its calibration (docs/calibration.md): the
# numbers quoted below were measured with it.)
#
# Minimise the band-averaged RMS dynamic transmission error of the zhang2025 pair by
# helix angle, half backlash and mesh damping ratio within practical bounds, from the
# preset as it is (which is not period-1 at every speed of the band):
#
# 1. a global screening: a scrambled Sobol sample of the box, every design at every speed
#    by finite-horizon simulation in the batched work-queue engine;
# 2. gradient refinement from the best screened designs, with gradients through the
#    periodic steady state (shooting + implicit function theorem), a stability margin on
#    the Floquet multipliers and steps projected onto the bounds;
# 3. the trade-off between vibration and the axial bearing force over the helix angle.
#
# `JAXGEAR_QUICK=1` (the test suite) runs few speeds, designs and steps on short horizons,
# and its screening reuses the program compiled for the preset's finite-horizon run (chunks
# of one design); its numbers mean nothing.

# %%
# ruff: noqa: E402 (x64 is switched on before anything else is imported)
import os
import time

import jax


jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np
import optax

import jaxgear as jg
from jaxgear import MOTION_NAMES, DesignSpace, band_response, dynamics_from_config, optimize
from jaxgear._design._screening import ScreeningHorizon, evaluate_designs, screen
from jaxgear._solve._periodic import STABILITY_LABELS
from jaxgear.plot import design_figure


QUICK = os.environ.get("JAXGEAR_QUICK") == "1"
SPEEDS = jnp.asarray([10000.0, 11000.0]) if QUICK else jnp.linspace(8000.0, 12000.0, 9)
SAMPLES = 8 if QUICK else 256
STEPS = 1 if QUICK else 25
HORIZON = (
    ScreeningHorizon(transient=120, kept=12, samples_per_period=8, lyapunov=8, lyapunov_transient=2)
    if QUICK
    else ScreeningHorizon()
)
OPTIONS = dict(transient_periods=100 if QUICK else 300, samples_per_period=8 if QUICK else 32)
# Points per compiled chunk of the screening: quick, one design's speeds, the shape of the
# preset's evaluation below and of the optimiser's own, so all three share one program.
CHUNK = len(SPEEDS) if QUICK else None

# %% [markdown]
# ## Design space: practical bounds
# Helix angle 15-30 deg, half backlash 5-30 um (a minimum clearance for lubrication and
# thermal growth), mesh damping ratio 0.03-0.15.

# %%
model = dynamics_from_config(jg.load_config("zhang2025_v0"))
names = ("helix_angle", "backlash", "mesh_damping_ratio")
lower = jnp.asarray([np.radians(15.0), 5e-6, 0.03])
upper = jnp.asarray([np.radians(30.0), 30e-6, 0.15])
space = DesignSpace(model, names, lower, upper)

# %% [markdown]
# ## The preset design: finite-horizon motion
# Each speed simulated from the static equilibrium through the screening's horizon by the
# batched work-queue engine: the motion class, the RMS DTE and the largest Lyapunov
# exponent. The periodic orbits of the preset, with their Floquet multipliers, come with
# the optimiser's evaluation of its start below.

# %%
points = evaluate_designs(
    space, space.initial()[None], np.asarray(SPEEDS), horizon=HORIZON, chunk_size=CHUNK
)
for i, s in enumerate(np.asarray(SPEEDS)):
    motion = MOTION_NAMES[int(points.motion[0, i])]
    print(
        f"{s:7.0f} rpm  {motion} (period {int(points.period[0, i])}), RMS DTE "
        f"{float(points.dte_rms[0, i]) * 1e6:.3f} um, Lyapunov "
        f"{float(points.lyapunov_per_period[0, i]):+.4f} per period"
    )

# %% [markdown]
# ## Global stage: a scrambled Sobol screening of the box
# Each design at every speed of the band, by the queue engine (one compiled program),
# ranked by the band mean RMS DTE times `1 + f`, `f` the fraction of speeds that are not
# period-1 with the margin met.

# %%
t0 = time.perf_counter()
screening = screen(
    space, np.asarray(SPEEDS), samples=SAMPLES, seed=0, horizon=HORIZON, chunk_size=CHUNK
)
summary = screening.as_dict(top=3)
print(
    f"{summary['designs']} designs x {len(SPEEDS)} speeds = {summary['points']} points in "
    f"{screening.seconds:.1f} s ({summary['points_per_second']:.1f} points/s, compilation "
    f"included); {summary['regular_designs']} designs regular at every speed"
)
for row in summary["best"]:
    v = row["values"]
    print(
        f"  {np.degrees(v['helix_angle']):5.2f} deg  {v['backlash'] * 1e6:5.2f} um  "
        f"{v['mesh_damping_ratio']:.4f}: band RMS DTE {row['objective'] * 1e6:.4f} um, "
        f"irregular {row['irregular_fraction']:.0%}"
    )
fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
d = screening.designs
ok = screening.irregular == 0
for ax, j, label in ((axes[0], 0, "helix angle (deg)"), (axes[1], 1, "half backlash (um)")):
    x = np.degrees(d[:, 0]) if j == 0 else d[:, 1] * 1e6
    im = ax.scatter(x[ok], d[ok, 2], c=screening.objective[ok] * 1e6, cmap="viridis", s=18)
    ax.scatter(x[~ok], d[~ok, 2], marker="x", c="red", s=18, label="irregular somewhere")
    ax.set(xlabel=label, ylabel="mesh damping ratio")
    ax.legend(loc="lower right")
fig.colorbar(im, ax=axes, label="band RMS DTE (um)")

# %% [markdown]
# ## Local stage: refinement from the best screened designs
# Projected Adam steps on the unit box; each evaluation solves the period-1 orbit at every
# speed and differentiates the RMS DTE and the largest Floquet multiplier modulus through
# it (forward mode, implicit function theorem). The optimiser first evaluates the preset
# (`result.start`), the design the result is compared with: at each speed the periodic
# orbit started from the finite-horizon motion, its stability and largest Floquet
# multiplier modulus (how close the speed is to a bifurcation), and the RMS DTE the
# objective takes there, the orbit's where it is stable, else the finite-horizon average.

# %%
t0 = time.perf_counter()
result = optimize(
    space,
    SPEEDS,
    steps=STEPS,
    optimiser=optax.adam(0.02, eps=1e-3),
    screen_samples=screening,  # the screening above
    refine=1 if QUICK else 2,
    horizon=HORIZON,
    **OPTIONS,
)
record = result.as_dict()
x = np.asarray(result.optimum)
print(
    f"optimum {np.degrees(x[0]):.2f} deg, {x[1] * 1e6:.2f} um, {x[2]:.4f}: band RMS DTE "
    f"{float(result.objective_initial) * 1e6:.4f} -> {float(result.objective_optimum) * 1e6:.4f}"
    f" um ({result.reduction:.1%}); max|mu| {record['margin']['spectral_radius_initial']:.4f}"
    f" -> {record['margin']['spectral_radius_optimum']:.4f} (limit "
    f"{record['margin']['limit']}); active bounds {record['active_bounds']}; "
    f"{time.perf_counter() - t0:.1f} s"
)
print("stages:", {k: round(v, 1) for k, v in record["stages"].items()})
for label, e in (("preset", result.start), ("optimum", result.best)):
    print(label)
    for i, s in enumerate(np.asarray(e.band.speeds)):
        orbit = (
            STABILITY_LABELS[int(e.band.stability_code[i])]
            if bool(e.band.successful[i])
            else "not found"
        )
        used = bool(e.use[i])
        value = float(e.band.values[i] if used else e.fallback[i])
        print(
            f"  {s:7.0f} rpm  orbit {orbit:16s} max|mu| {float(e.band.spectral_radius[i]):.4f}"
            f"  RMS DTE {value * 1e6:7.3f} um ({'orbit' if used else 'finite horizon'})"
        )
design_figure(result)

# %% [markdown]
# ## Trade-off: vibration against the axial bearing force over the helix angle
# A larger helix angle smooths the mesh stiffness (more teeth in contact along the face)
# but raises the axial load `T tan(beta_b) / r_b` on the pinion bearing. Each point is
# the periodic steady state at every speed of the band, at the optimum's backlash and
# damping ratio.

# %%
if QUICK:  # the front compiles the band's orbits once more: full run only
    print("Pareto front: computed in the full run only (without JAXGEAR_QUICK)")
else:
    helix = np.radians(np.linspace(15.0, 30.0, 11))
    guesses = result.best.guesses

    @jax.jit
    def pareto_point(beta):
        xs = jnp.asarray(result.optimum).at[0].set(beta)
        b = band_response(space.model(xs), SPEEDS, guesses=guesses, **OPTIONS)
        return jnp.mean(b.measures.dte_rms), jnp.max(b.measures.axial_force_max_abs), b.regular

    dte, axial, regular = (np.asarray(a) for a in jax.vmap(pareto_point)(jnp.asarray(helix)))
    stable = regular.all(-1)
    front = np.ones(helix.size, bool)
    for i in range(helix.size):  # non-dominated: no other point is better in both
        front[i] = not np.any((dte < dte[i]) & (axial < axial[i]))
    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    ax.plot(axial, dte * 1e6, "o-", c="0.6")
    ax.plot(axial[front & stable], dte[front & stable] * 1e6, "o", c="C1", label="Pareto front")
    for b, a, v in zip(np.degrees(helix), axial, dte, strict=True):
        ax.annotate(f"{b:.1f} deg", (a, v * 1e6), fontsize=7)
    ax.set(xlabel="peak axial force on the pinion bearing (N)", ylabel="band RMS DTE (um)")
    ax.legend()
    for b, a, v, s in zip(np.degrees(helix), axial, dte, stable, strict=True):
        print(
            f"{b:5.1f} deg: band RMS DTE {v * 1e6:.4f} um, peak axial force {a:.1f} N, stable {s}"
        )
