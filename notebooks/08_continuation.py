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
# # Continuation of periodic orbits
#
# (Run on `zhang2025_v0`, the preset before its calibration (docs/calibration.md): the
# numbers quoted below were measured with it.)
#
# A brute-force bifurcation diagram integrates hundreds of transient periods at every
# point and sees only stable motion. Pseudo-arclength continuation follows a branch of
# periodic orbits (stable or not) through its folds, with the Floquet multipliers of
# every orbit and the folds, period doublings and Neimark-Sacker points located on it.
# This notebook shows it on the forced Duffing oscillator against harmonic balance, then
# on the zhang2025 pair over 8,000-11,000 rpm.
#
# **Horizons.** Full: the pair's branch over 8,000-11,000 rpm (about 400 orbits, a
# couple of minutes). With `JAXGEAR_QUICK=1` (the test suite) the pair over 8,000-8,300
# rpm only, from its static equilibrium, without the orbits' samples and without the
# last section: read the numbers of the full run in `docs/continuation.md`.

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
from jaxgear.plot import plot_branch


QUICK = os.environ.get("JAXGEAR_QUICK") == "1"

# %% [markdown]
# ## The Duffing oscillator against harmonic balance
#
# `x'' + 2 zeta x' + x + alpha x^3 = F cos(w t)` with `zeta = 0.01`, `F = 0.015`,
# hardening (`alpha = 0.1`) and softening (`alpha = -0.1`), continued in the drive
# frequency `w` from 0.8 to 1.2. A `ForcedFamily` names the parameter's field and the
# forcing period as a function of the vector field. The one-term harmonic balance,
# `[(1 - w^2 + 3/4 alpha A^2)^2 + (2 zeta w)^2] A^2 = F^2`, is a quadratic in `w^2` for
# each amplitude `A`.


# %%
class Duffing(eqx.Module):
    drive: jax.Array
    alpha: jax.Array
    zeta: jax.Array
    force: jax.Array

    def __call__(self, t, u, args):
        x, v = u[0], u[1]
        a = -2 * self.zeta * v - x - self.alpha * x**3 + self.force * jnp.cos(self.drive * t)
        return jnp.stack([v, a])


def harmonic_balance(amplitude, alpha, zeta=0.01, force=0.015):
    k = 1 + 0.75 * alpha * amplitude**2
    b = k - 2 * zeta**2
    disc = b**2 - k**2 + force**2 / amplitude**2
    root = np.sqrt(np.where(disc >= 0, disc, np.nan))
    low = np.sqrt(np.where(b - root >= 0, b - root, np.nan))
    return low, np.sqrt(b + root)


fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
amplitudes = np.linspace(0.005, 0.75, 3000)
for ax, alpha in zip(axes, (0.1, -0.1), strict=True):
    field = Duffing(*(jnp.asarray(v) for v in (0.8, alpha, 0.01, 0.015)))
    family = jg.ForcedFamily(field, where=lambda f: f.drive, period=lambda f: 2 * jnp.pi / f.drive)
    branch = jg.continue_orbits(family, 0.8, 1.2, jnp.zeros(2))
    x = np.asarray(branch.samples[:, :, 0])
    n = x.shape[1]
    first = 2 / n * np.abs(np.sum(x * np.exp(-2j * np.pi * np.arange(n) / n), 1))
    w, stable = np.asarray(branch.parameter), np.asarray(branch.stable)
    for curve in harmonic_balance(amplitudes, alpha):
        ax.plot(
            curve,
            amplitudes,
            color="0.7",
            lw=4,
            label="harmonic balance" if curve is not None else None,
        )
    ax.plot(np.where(stable, w, np.nan), np.where(stable, first, np.nan), "C0-", label="stable")
    ax.plot(
        np.where(~stable, w, np.nan), np.where(~stable, first, np.nan), "C3--", label="unstable"
    )
    for label, p, mu in branch.bifurcations():
        print(f"alpha {alpha:+.1f}: {label} at w = {p:.6f}, multipliers {np.round(mu, 6)}")
    ax.set_title(f"alpha = {alpha:+.1f} ({branch.parameter.shape[0]} orbits)")
    ax.set_xlabel("drive frequency w")
axes[0].set_ylabel("first-harmonic amplitude A")
axes[0].legend()
fig.tight_layout()

# %% [markdown]
# The grey curves are the harmonic balance, the continuation is drawn over them: stable
# orbits solid, the unstable middle branch between the two folds dashed (its largest
# multiplier is real and above 1). `tests/test_continuation.py` checks the branch
# against the balance to 1.5e-4 in `w`, the folds to 1e-4 and against a refined
# continuation to 1e-7.
#
# ## The zhang2025 pair over speed
#
# `continue_response` continues the pair in any sweep parameter, in SI units, from the
# attractor after 300 mesh periods at the first value. Its branch holds, per orbit, the
# state at the section, the multipliers, and the DTE and mesh force over one mesh period.

# %%
model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
stop = 8300.0 if QUICK else 11000.0
options = jg.ContinuationOptions(max_step=0.3, max_points=2000, samples=0 if QUICK else 64)
# Quick: Newton from the static equilibrium (no transient to compile and run).
guess = model.static_equilibrium() if QUICK else None
branch = jg.continue_response(model, "speed", 8000.0, stop, guess, options=options)
print(
    f"{branch.parameter.shape[0]} orbits ({int(branch.stable.sum())} stable), "
    f"ended: {branch.status}"
)
for label, p, mu in branch.bifurcations():
    print(f"  {label:16s} {p:9.2f} rpm  {jg.describe_multipliers(mu, 2)}")
fig = plot_branch(branch.to_dataset())

# %% [markdown]
# Over the full range the branch from 8,000 rpm turns five times in speed: a narrow
# hysteresis loop near 8,770-8,780 rpm, a large-amplitude branch (contact loss, DTE
# peak-to-peak about 25 um) that is stable from its fold at about 8,490 rpm up to a
# period doubling at about 9,130 rpm, and unstable loops with period doublings and
# Neimark-Sacker points above 9,400 rpm, stable again on 10,709-10,777 and above 10,882
# rpm. The stable period-1 motion that the sweeps find between 9,300 and 10,075 rpm is on
# another, closed branch (an isola, stable from 8,928 to 10,095 rpm), not connected to
# this one: start a continuation there (`continue_response(model, "speed", 9500.0, ...)`).
#
# ## The orbits at given speeds
#
# `orbits_at` corrects the branch at given values, every crossing of each: inside a fold
# window it returns every coexisting orbit, stable and unstable.

# %%
if QUICK:
    print("quick run: orbits_at skipped (it compiles the corrector for a batch)")
else:
    family = jg.ModelFamily(model, "speed")
    speeds = np.linspace(8400.0, 9000.0, 7)
    at = jg.orbits_at(family, branch, speeds)
    for v, state, stable in zip(
        np.asarray(at.value), np.asarray(at.state), np.asarray(at.stable), strict=True
    ):
        print(f"{v:8.1f} rpm  y1 = {state[0]:+.6e} m  {'stable' if stable else 'unstable'}")

# %% [markdown]
# ## Folds and period doublings in two parameters
#
# `continue_fold` and `continue_period_doubling` follow a located fold or flip of the
# branch in a second parameter (`ModelParameter("backlash")` sets the model's backlash).
# The large-amplitude orbit's lower fold and its period doubling bound the speeds where it
# is stable; both stay put while the orbit does not touch the back flank (backlash above
# about 7.3 um) and move up in speed as the backlash closes below that.
# `benchmarks/bench_two_parameter.py` checks the two curves against the brute-force
# speed x backlash map (docs/continuation.md).

# %%
if QUICK:
    print("quick run: the curves skipped (they compile the pair's augmented systems)")
else:
    family = jg.ModelFamily(model, "speed")
    second = jg.ModelParameter("backlash")
    found = branch.bifurcations()
    fold = min((k for k, b in enumerate(found) if b[0] == "fold"), key=lambda k: found[k][1])
    flip = next(k for k in range(fold + 1, len(found)) if found[k][0] == "period-doubling")
    curve_options = jg.ContinuationOptions(step=0.02, max_step=0.2, max_points=200)
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, follow in ((fold, jg.continue_fold), (flip, jg.continue_period_doubling)):
        curve = follow(family, second, branch, k, 1e-5, 6.25e-6, options=curve_options)
        ax.plot(curve.parameter, 1e6 * curve.parameter2, label=f"{curve.kind} at {found[k][1]:.1f}")
    ax.set_xlabel("speed (rpm)")
    ax.set_ylabel("backlash (um)")
    ax.legend()
