# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Bifurcation diagrams of the zhang2025 pair
#
# First the paper's reported regimes, landmark by landmark, for the preset before its
# calibration (`zhang2025_v0`) and after it (`zhang2025`, docs/calibration.md), and the
# speed diagram of both. Then our versions of the paper's Figs. 5, 6, 7, 12 and 15 with
# `jaxgear.sweep`, each next to what the paper reports, the up/down hysteresis near the jump
# and a speed x backlash map (not in the paper): these, and the numbers quoted with them,
# are of `zhang2025_v0`, the preset they were measured with.
#
# With `JAXGEAR_QUICK=1` (the test suite) every sweep is tiny and short, so the pictures
# are not settled motions; unset it for the real figures (a few minutes on 2 cores).
# Initial condition: the static equilibrium of each point (independent sweeps) unless said.

# %%
import dataclasses
import os
from pathlib import Path

import jax


jax.config.update("jax_enable_x64", True)
import matplotlib.pyplot as plt
import numpy as np

import jaxgear as jg
from jaxgear import dynamics_from_config, sweep
from jaxgear.plot import plot_bifurcation, plot_map


QUICK = os.environ.get("JAXGEAR_QUICK") == "1"
N = 6 if QUICK else 200
OPTIONS = (
    dict(
        horizon=jg.Horizon(jg.FixedTransient(20), kept_periods=24, samples_per_period=4),
        lyapunov_periods=4,
        lyapunov_transient=1,
        chunk_size=6,
    )
    if QUICK
    else dict(horizon=jg.Horizon(jg.FixedTransient(400), kept_periods=200))
)
base = dynamics_from_config(jg.load_config("zhang2025_v0"))
calibrated = dynamics_from_config(jg.load_config("zhang2025"))


def at(speed):
    return dynamics_from_config(jg.load_config("zhang2025_v0", overrides=[f"speed={speed}"]))


def show(ds, title):
    fig = plot_bifurcation(ds)
    fig.suptitle(title, fontsize=10, y=1.0)
    plt.show()


# %% [markdown]
# ## The paper's regimes before and after calibration
#
# `examples/zhang2025_targets.toml` writes the paper's Section 4 statements as landmarks
# (an expected motion class at an operating point or over an interval). `jaxgear.assess`
# evaluates a preset at every landmark point in one batched run. (With `JAXGEAR_QUICK=1`
# the horizon is too short for the verdicts to mean anything.)

# %%
problem = jg.load_problem(Path(jg.__file__).parents[1] / "examples" / "zhang2025_targets.toml")
if QUICK:
    short = jg.ScreeningHorizon(
        transient=20, kept=24, samples_per_period=4, lyapunov=4, lyapunov_transient=1
    )
    problem = dataclasses.replace(
        problem, search=dataclasses.replace(problem.search, horizon=short, chunk_size=64)
    )
v0 = dynamics_from_config(jg.load_config("zhang2025_v0", overrides=["error_phases=0"]))
verdicts = {name: jg.assess(m, problem) for name, m in (("v0", v0), ("calibrated", calibrated))}
print(f"{'landmark':58s} {'zhang2025_v0':>22s} {'zhang2025':>22s}")
for a, b in zip(*(v.target_report() for v in verdicts.values()), strict=True):
    cell = lambda r: ("met " if r["met"] else "    ") + f"{100 * r['fraction']:3.0f} %"
    print(f"{a['target'][:58]:58s} {cell(a):>22s} {cell(b):>22s}")
for name, v in verdicts.items():
    print(f"{name}: {100 * v.scores.matched[0]:.1f} % of the landmark points met")

# %%
# (not in the quick run: the calibrated preset's sweep program would compile for it alone)
pairs = (("zhang2025_v0", base),) if QUICK else (("zhang2025_v0", base), ("zhang2025", calibrated))
fig, axes = plt.subplots(len(pairs), 1, figsize=(8, 3.5 * len(pairs)), sharex=True, squeeze=False)
axes = axes[:, 0]
for ax, (name, m) in zip(axes, pairs, strict=True):
    ds = sweep(m, "speed", np.linspace(3000.0, 16000.0, N), **OPTIONS)
    y = ds.poincare_y1.values * 1e6
    for i, s in enumerate(ds.speed.values):
        ax.plot(np.full(y.shape[1], s), y[i], ",", color="k")
    ax.set_title(f"{name}: speed sweep", fontsize=10)
    ax.set_ylabel("y1 (um)")
axes[-1].set_xlabel("speed (rpm)")
plt.show()

# %% [markdown]
# ## Fig. 5: speed 3,000-16,000 rpm
#
# **Paper:** period-1 at low speed; a jump at 9,470 rpm; period-1 at 10,200 rpm, period-2
# at 10,230-10,290 rpm, then period-1 from 10,300 rpm up to 16,000 rpm: no chaotic or
# quasi-periodic window. **Ours (full run: the README's 400-point job, queue
# engine):** period-1 from 3,000 rpm to about 9,150 rpm; a narrow chaotic window at
# 9,150-9,300 rpm (the jump region, about 2-3 % below the paper's 9,470 rpm); period-1 up
# the resonance of the 3.6 kHz mode to 10,050 rpm; a chaotic band to about 10,700 rpm and a
# few unsettled points; period-1 again to 14,100 rpm; then chaotic motion with period-3+
# and unsettled windows to 16,000 rpm (336 periodic, 48 chaotic, 4 quasi-periodic and 12
# unsettled points; the periodic points are stable to the last digit of arithmetic, the
# labels of the aperiodic ones among chaotic, quasi-periodic and unsettled are not). The
# unstated inertias and torque move the jump (an independent float64 study of this model).

# %%
speed = sweep(base, "speed", np.linspace(3000.0, 16000.0, N), **OPTIONS)
show(speed, "Fig. 5: speed sweep (independent, from the static equilibrium)")

# %% [markdown]
# ## Fig. 6: backlash at 3,000 rpm
#
# **Paper:** period-1 for every backlash. **Ours (full run, 101 values 0-50 um):**
# period-1 throughout, as in the paper; at 3,000 rpm the teeth do not separate, and then a
# shift of the relative coordinate absorbs the backlash exactly (an independent float64 study of this model).

# %%
b = np.linspace(0.0, 5e-5, N)
show(sweep(at(3000.0), "backlash", b, **OPTIONS), "Fig. 6: backlash at 3,000 rpm")

# %% [markdown]
# ## Fig. 7: backlash at 10,000 rpm
#
# **Paper:** period-1 for small backlash, period-2 at about 30 um, quasi-periodic at 37 um,
# chaos at 45 um. **Ours (full run, 101 values 0-50 um):** period-1 up to 11 um, as in the
# paper; then chaotic from 11.5 um with narrow period-8 (14 um) and period-6 (15.5 um)
# windows, and chaotic to 50 um. The route differs: no period-2 or quasi-periodic stage, and
# chaos sets in at about a third of the paper's backlash.

# %%
show(sweep(at(10000.0), "backlash", b, **OPTIONS), "Fig. 7: backlash at 10,000 rpm")

# %% [markdown]
# ## Fig. 12: error amplitude at 10,000 rpm
#
# **Paper:** period-1 for small error (10 um), chaos at large error (40 um); it does not
# describe the route between them.
# **Ours (full run, 79 values 1-40 um):** period-1 to 5.5 um (one unsettled point at 4 um);
# a chaotic window at 6-9 um (not in the paper); period-1 again from 9.5 to 25 um; period-2
# at 25.5-27.5 um, chaos at 28.5-35.5 um, then period-2 to 40 um. The period-doubling into chaos matches;
# the early chaotic window and the return to period-2 at large error do not appear in the
# paper.

# %%
e = np.linspace(1e-6, 4e-5, N)
show(sweep(at(10000.0), "error_amplitude", e, **OPTIONS), "Fig. 12: error amplitude at 10,000 rpm")

# %% [markdown]
# ## Fig. 15: mesh damping ratio at 10,000 rpm
#
# **Paper:** chaotic or quasi-periodic for small damping, period-1 for large damping.
# **Ours (full run, 96 values 0.01-0.2):** chaotic below 0.018 and period-1 from 0.132,
# as in the paper; between them, period-1 at 0.018-0.062, a chaotic band at 0.064-0.106
# (not in the paper), and a reverse period-doubling cascade as damping grows: period-4
# (0.108-0.114), period-2 (0.116-0.13), period-1.

# %%
xi = np.linspace(0.01, 0.2, N)
show(
    sweep(at(10000.0), "mesh_damping_ratio", xi, **OPTIONS), "Fig. 15: damping ratio at 10,000 rpm"
)

# %% [markdown]
# ## Hysteresis: continuation up and down through the jump
#
# Each point starts from the last state of its neighbour; many chains run at once, one per
# segment of the range, each with a few warm-up points before its segment. Up and down
# are drawn together: where they differ, two attractors coexist. **Ours (full run, 101
# speeds 8,500-11,000 rpm):** the up sweep is chaotic at 9,150-9,275 rpm; the down sweep
# is period-2 at 9,125 rpm, chaotic at 9,150-9,200 rpm and period-1 from 9,225 rpm, so the
# branches differ at 9,125 and 9,225-9,275 rpm: the hysteresis the paper's jump implies,
# 2-3 % below its 9,470 rpm (how wide it is depends on the last digits of the arithmetic).
# Above 10,100 rpm both directions agree (chaotic band to about 10,680 rpm,
# period-1 from 10,720 rpm, with a few unsettled and period-2/period-11 points).

# %%
hyst = sweep(
    base, "speed", np.linspace(8500.0, 11000.0, N), mode="continuation", direction="both", **OPTIONS
)
show(hyst, "continuation up (dots) and down (crosses)")

# %% [markdown]
# ## A 2-D map: speed x backlash (not in the paper)
#
# **Ours (full run, 40 x 40 points, 8,000-16,000 rpm x 0-50 um, 40 s on 2 cores):** 1,060
# period-1/period-n points, 437 chaotic, 73 unsettled, 30 quasi-periodic (the CLI run of
# the same map: 1,060, 440, 72, 28; a few aperiodic labels depend on the chunk layout).
# Between about 9,200 and 10,800 rpm the motion is chaotic for backlash above about 10 um and periodic
# below (the band narrows as the backlash shrinks), so the preset's b = 10 um sits on the
# border at 10,000 rpm; from about 14,000 rpm chaotic and period-3+ regions interleave at
# every backlash; from 10,900 to 14,000 rpm it is period-1 for every backlash.

# %%
M = 4 if QUICK else 40
grid = sweep(
    base,
    "speed",
    np.linspace(8000.0, 16000.0, M),
    grid=("backlash", np.linspace(0.0, 5e-5, M)),
    **OPTIONS,
)
plot_map(grid, color="both")
plt.show()
