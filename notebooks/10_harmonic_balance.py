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
# # Harmonic balance
#
# A periodic orbit can be solved for as its state at a Poincaré section (shooting) or as a
# truncated Fourier series whose harmonics balance the equations of motion (harmonic
# balance, the contact force evaluated in the time domain by AFT). jaxgear's continuation
# takes either as `method=`; the stability of a harmonic-balance orbit comes from Hill's
# method (the default) or from the monodromy along the series
# (`HarmonicBalance(stability=jg.MonodromyStability())`, faster). This notebook shows both
# representations on the forced Duffing oscillator, against the one-term closed form, and
# then on the `zhang2025_v0` pair against shooting.
#
# **Horizons.** Full: the pair over 8,000-9,200 rpm. With `JAXGEAR_QUICK=1` (the test
# suite) over 8,000-8,300 rpm.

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


# %% [markdown]
# ## The Duffing oscillator
#
# `x'' + 0.02 x' + x + 0.1 x^3 = 0.015 cos(w t)`. Its one-term harmonic balance,
# `x = A cos(w t - phi)`, has the closed form
# `[(1 - w^2 + 3/4 alpha A^2)^2 + (2 zeta w)^2] A^2 = F^2`.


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


alpha, zeta, force = 0.1, 0.01, 0.015
family = jg.ForcedFamily(
    Duffing(*(jnp.asarray(v) for v in (0.8, alpha, zeta, force))),
    where=lambda f: f.drive,
    period=lambda f: 2 * jnp.pi / f.drive,
)
options = jg.ContinuationOptions(step=0.02, max_step=0.05)
branches = {
    h: jg.continue_orbits(
        family, 0.8, 1.2, jnp.zeros(2), options=options, method=jg.HarmonicBalance(harmonics=h)
    )
    for h in (1, 9)
}
shooting = jg.continue_orbits(family, 0.8, 1.2, jnp.zeros(2), options=options)

amplitude = np.linspace(1e-3, 0.8, 2000)
k = 1 + 0.75 * alpha * amplitude**2
b = k - 2 * zeta**2
root = np.sqrt(np.clip(b**2 - k**2 + force**2 / amplitude**2, 0, None))
ok = b**2 - k**2 + force**2 / amplitude**2 >= 0

fig, ax = plt.subplots(figsize=(7, 4))
low = np.sqrt(np.where(ok & (b >= root), b - root, np.nan))
ax.plot(low, amplitude, "k-", lw=3, alpha=0.25, label="closed form")
ax.plot(np.sqrt(np.where(ok, b + root, np.nan)), amplitude, "k-", lw=3, alpha=0.25)
for h, branch in branches.items():
    c = np.asarray(branch.unknowns).reshape(branch.parameter.shape[0], 2 * h + 1, 2)
    stable = np.asarray(branch.stable)
    a1 = np.hypot(c[:, 1, 0], c[:, 2, 0])
    w = np.asarray(branch.parameter)
    ax.plot(np.where(stable, w, np.nan), a1, "-", label=f"{h} harmonic(s), stable")
    ax.plot(np.where(~stable, w, np.nan), a1, "--", label=f"{h} harmonic(s), unstable")
ax.set_xlabel("drive frequency w")
ax.set_ylabel("first-harmonic amplitude of x")
ax.legend()
for h, branch in branches.items():
    print(h, "harmonic(s):", [(label, round(p, 6)) for label, p, _ in branch.bifurcations()])
print("shooting:", [(label, round(p, 6)) for label, p, _ in shooting.bifurcations()])

# %% [markdown]
# ## The gear pair
#
# The same branch of `zhang2025_v0` by shooting and by harmonic balance with 16
# harmonics. Where the teeth stay in contact the two agree to about 1e-5 of the state
# (1e-10 with 32 harmonics) and their folds to 0.001 rpm. Where the large-amplitude orbit
# separates, the smoothed dead zone's corner needs many harmonics: there the two branches'
# folds differ by up to about 1 rpm, and harmonic balance with 16 harmonics finds a few
# folds and period doublings that shooting does not, artefacts of the truncation
# (docs/harmonic_balance.md has the convergence study).

# %%
model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
stop = 8300.0 if QUICK else 9200.0
pair = {
    name: jg.continue_response(
        model, "speed", 8000.0, stop, options=jg.ContinuationOptions(max_step=0.3), method=m
    )
    for name, m in (("shooting", jg.Shooting()), ("harmonic balance", jg.HarmonicBalance(16)))
}
fig, ax = plt.subplots(figsize=(7, 4))
for (name, branch), style in zip(pair.items(), ("k-", "C1--"), strict=True):
    dte = np.asarray(branch.outputs["dte"])
    rms = np.sqrt(np.mean((dte - dte.mean(1, keepdims=True)) ** 2, 1)) * 1e6
    ax.plot(np.asarray(branch.parameter), rms, style, label=name)
    print(name, [(label, round(p, 3)) for label, p, _ in branch.bifurcations()])
ax.set_xlabel("speed, rpm")
ax.set_ylabel("RMS DTE over the orbit, um")
ax.legend()

# %% [markdown]
# ## A family of curves, and a fold as a function of the design
#
# `continue_response_family` follows the curve once for each value of a second parameter,
# all stepped side by side in one compiled loop; each curve is the one `continue_response`
# gives alone. Here three mesh damping ratios with 8 harmonics (the monodromy along the
# series for the stability): the hysteresis loop near 8,770 rpm closes as the damping
# grows. `fold_of` then refines the first fold of the lightest damping and `jax.grad`
# gives its speed's derivative in the damping ratio (the implicit-function theorem).

# %%
ratios = [0.05, 0.055, 0.06]
method = jg.HarmonicBalance(8, stability=jg.MonodromyStability())
curves = jg.continue_response_family(
    model,
    "speed",
    8700.0,
    8800.0 if QUICK else 8900.0,
    "mesh_damping_ratio",
    ratios,
    method=method,
    options=jg.ContinuationOptions(max_step=0.3),
)
fig, ax = plt.subplots(figsize=(7, 4))
for k, (ratio, branch, folds) in enumerate(
    zip(ratios, curves.branches, curves.folds(), strict=True)
):
    dte = np.asarray(branch.outputs["dte"])
    rms = np.sqrt(np.mean((dte - dte.mean(1, keepdims=True)) ** 2, 1)) * 1e6
    ax.plot(np.asarray(branch.parameter), rms, f"C{k}-", label=f"damping ratio {ratio:g}")
    print(f"damping ratio {ratio:g}: folds at", np.round(np.sort(folds), 2), "rpm")
ax.set_xlabel("speed, rpm")
ax.set_ylabel("RMS DTE over the orbit, um")
ax.legend()

# %%
family = jg.ModelFamily(model, "speed")
light = curves.branches[0]
setter = jg.ModelParameter("mesh_damping_ratio")


def fold_speed(ratio):
    return jg.fold_of(setter(family, ratio), light, 0).parameter


print(
    "fold at",
    float(fold_speed(jnp.asarray(0.05))),
    "rpm;",
    "d(speed)/d(damping ratio) =",
    float(jax.grad(fold_speed)(jnp.asarray(0.05))),
    "rpm",
)
