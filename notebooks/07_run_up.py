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
# # Run-ups and order maps
#
# (Run on `zhang2025_v0`, the preset before its calibration (docs/calibration.md): the
# numbers quoted below were measured with it.)
#
# An electric motor sweeps its speed, and gear whine is judged on run-ups: the amplitude of
# each mesh order against speed, with the natural frequencies laid over it. This notebook
# runs the zhang2025 pair up (and down) through a speed ramp in one adaptive solve, draws
# its order map with the lines `order x speed = f_n` of `jaxgear.modes`, and compares the
# run-up with stationary solutions at fixed speeds.
#
# **Horizons.** Full: 1,000 to 16,000 rpm over 10 s, up and down, and 40 stationary speeds
# (minutes). With `JAXGEAR_QUICK=1` (the test suite) 4,500 to 5,700 rpm over 0.4 s, across
# the speed where mesh order 2 meets the 3.6 kHz mode, and 3 stationary speeds: read the
# numbers of the full run in `docs/runup.md`.

# %%
# ruff: noqa: E402 (x64 is switched on before anything else is imported)
import os
import time

import jax


jax.config.update("jax_enable_x64", True)
import equinox as eqx
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

import jaxgear as jg
import jaxgear.plot


QUICK = os.environ.get("JAXGEAR_QUICK") == "1"
model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
m = jg.modes(model)
print("natural frequencies (Hz):", np.round(np.asarray(m.frequencies), 1))
print("mesh order k meets mode j at (rpm):")
print(np.round(np.asarray(m.resonance_speeds((1, 2, 3)))))

# %% [markdown]
# ## A run-up
#
# The mesh phase follows the rotation angle (the integral of the speed), not `speed * t`;
# the solve starts 200 mesh periods before the ramp at its start speed, so that the start
# transient has gone. The order analysis resamples the DTE to the input angle (exactly: the
# solver saves where the angle is a multiple of 1/256 revolution), cuts it into Hann
# windows of 8 revolutions overlapping by half, and tracks each mesh order.

# %%
start, stop, duration = (4500.0, 5700.0, 0.4) if QUICK else (1000.0, 16000.0, 10.0)
outputs = (jg.DTEOutput(), jg.BearingForceOutput(), jg.AccelerationOutput())
started = time.perf_counter()
response = jg.simulate_runup(model, jg.SpeedRamp(start, stop, duration), outputs=outputs)
up = jg.runup_dataset(response)  # 8-revolution windows, half overlap
print(
    f"{start:.0f} -> {stop:.0f} rpm in {duration} s: {up.attrs['num_steps']} steps, "
    f"{time.perf_counter() - started:.1f} s (with compilation)"
)
fig = jaxgear.plot.plot_runup(up)
plt.show()

# %% [markdown]
# The same run saved the bearing forces and the housing-acceleration proxy (their sum along
# the line of action over a 20 kg housing). To locate where order 2 meets the 3.6 kHz mode,
# the same response is analysed again with shorter windows (4 revolutions, overlapping by
# 3/4: finer in speed). The bearing force and the proxy peak within a percent of the speed
# `modes` predicts (0.5 % at the 10 s ramp's 1,500 rpm/s; the quick run's ramp is twice as
# fast, and a run-up sees a peak late), the DTE 1.2 to 1.6 % lower: the DTE sums that mode's
# response with a large non-resonant part of the stiff mesh, which the time-varying mesh
# stiffness changes (docs/runup.md, "Where the crossings lie").

# %%
fig = jaxgear.plot.plot_runup(up, output="acceleration")
plt.show()
fine = jg.runup_dataset(response, window_revolutions=4, overlap=0.75)
crossing = 60 * float(m.frequencies[2]) / (2 * 21)  # rpm: order 2 meets the 3.6 kHz mode
near = np.flatnonzero(np.abs(fine["window_speed"].values / crossing - 1) < 0.07)
for name, curve in (
    ("DTE", fine["dte_tracked"].values[0, :, 1]),
    ("pinion bearing force", fine["bearing_force_tracked"].values[0, :, 0, 1]),
    ("acceleration proxy", fine["acceleration_tracked"].values[0, :, 0, 1]),
):
    speed = fine["window_speed"].values[near[np.argmax(curve[near])]]
    print(f"{name}: order 2 peaks at {speed:.0f} rpm ({100 * (speed / crossing - 1):+.2f} %)")

# %% [markdown]
# ## Against stationary solutions
#
# At a few fixed speeds `simulate` settles the motion; the RMS of its DTE is compared with
# the RMS of the run-up's DTE over the window centred at that speed. Where the motion is
# period-1 and the ramp slow against the modes' decay, the two agree (docs/runup.md gives
# the ramp rate below which they agree to 5 % for a linear pair). In the separation region
# near 10,000 rpm the run-up (and the run-down) follow one branch of the coexisting
# motions, as the up and down continuation sweeps do.

# %%
per_rev = up.attrs["samples_per_revolution"]
window = up.attrs["window_revolutions"] * per_rev
hop = window // 2
dte = up["dte_angle"].values[0]
windowed_rms = np.asarray(
    [dte[i : i + window].std() for i in range(0, dte.size - window + 1, hop)]
)[: up.sizes["window"]]
speeds = np.linspace(start + 0.1 * (stop - start), stop - 0.1 * (stop - start), 3 if QUICK else 40)


def stationary_rms(speed):
    point = eqx.tree_at(lambda x: x.speed, model, speed)
    response = jg.simulate(point, transient_periods=200, kept_periods=64, throw=False)
    delta, _ = jg.mesh_deflection_and_force(response)
    return jnp.std(delta)


stationary = np.asarray(jax.jit(jax.vmap(stationary_rms))(jnp.asarray(speeds)))
fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
ax.plot(up["window_speed"].values, windowed_rms * 1e6, lw=1, label="run-up, per window")
if not QUICK:
    down = jg.runup(model, jg.SpeedRamp(stop, start, duration))
    rms_down = np.asarray(
        [
            down["dte_angle"].values[0][i : i + window].std()
            for i in range(0, down.sizes["revolution"] - window + 1, hop)
        ]
    )[: down.sizes["window"]]
    ax.plot(down["window_speed"].values, rms_down * 1e6, lw=1, label="run-down, per window")
ax.plot(speeds, stationary * 1e6, "ko", ms=4, label="stationary (simulate)")
ax.set(xlabel="input speed (rpm)", ylabel="DTE RMS (um)", title="run-up against fixed speeds")
ax.legend()
plt.show()
near = np.interp(speeds, up["window_speed"].values, windowed_rms)
print("run-up / stationary RMS at the stationary speeds:", np.round(near / stationary, 3))
