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
# # A planetary stage
#
# `jaxgear.planetary` builds an epicyclic stage (sun, ring, planets, carrier) from elements
# and gives its modes, kinematics, load sharing and dynamics. This notebook takes the
# example stage of Lin and Parker (1999), the preset `lin_parker_1999`, through its modes for
# 3, 4 and 5 planets and their change with carrier speed, then a small stage with tooth
# counts through its kinematics, its load sharing with a planet position error, and the
# mesh-phasing signature of the ring's forces in its steady state.
#
# **Horizons.** The dynamics at the end shoots for the periodic steady state after 20 mesh
# periods (after 5 with `JAXGEAR_QUICK=1`, the test suite; the shooting converges from
# either).

# %%
# ruff: noqa: E402 (x64 is switched on before anything else is imported)
import os

import jax


jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

import jaxgear as jg
import jaxgear.planetary as jp
from jaxgear._solve._periodic import periodic_response
from jaxgear.plot import plot_planetary_modes


QUICK = os.environ.get("JAXGEAR_QUICK") == "1"


def lin_parker(planets):
    return jp.planetary_from_config(
        jp.load_planetary_config("lin_parker_1999", overrides=[f"planets={planets}"])
    )


# %% [markdown]
# ## Modes and their kinds
#
# Every mode is rotational (the central members only turn), translational (they only
# translate, in pairs of equal frequency) or a planet mode (they are still, `N - 3` of equal
# frequency). The planet modes' frequencies do not depend on the number of planets.

# %%
for planets in (3, 4, 5):
    m = jp.planetary_modes(lin_parker(planets))
    print(f"N = {planets}")
    for kind in ("rotational", "translational", "planet"):
        print(f"  {kind:13s}", np.round(m.of_kind(kind), 1))

# %%
stage = lin_parker(4)
modes = jp.planetary_modes(stage)
plot_planetary_modes(stage, modes)
plt.show()

# %% [markdown]
# ## Carrier speed
#
# In the carrier's frame each member's translations gain gyroscopic and centripetal terms.
# The translational pairs split as the carrier speeds up; the planet modes stay repeated.
# The example's sun and carrier are free to turn, a rigid-body motion that the centripetal
# term softens at any speed, so the carrier is held here by an output shaft
# (1e7 N m/rad).

# %%
shafted = jp.planetary_from_config(
    jp.load_planetary_config(
        "lin_parker_1999", overrides=["planets=4", "carrier.torsional_stiffness=1e7"]
    )
)
speeds = np.linspace(0.0, 600.0, 31)  # rad/s
curves = np.stack([np.asarray(jp.gyroscopic_frequencies(shafted, w)) for w in speeds])
fig, ax = plt.subplots(figsize=(7, 4.5))
ax.plot(speeds * 60 / (2 * np.pi), curves[:, :12], color="C0", lw=1)
ax.set(xlabel="carrier speed (rpm)", ylabel="natural frequency (Hz)", ylim=(0, 2500))
ax.set_title("the lowest modes against carrier speed (N = 4)")
plt.show()

# %% [markdown]
# ## Kinematics and load sharing
#
# A stage with tooth counts 29/23/75 and four planets (assemblable: (29 + 75) / 4 = 26).
# Willis's relation gives the speeds for each held member.


# %%
def member(mass, inertia_over_r2, bearing, torsional=0.0, radius=0.05):
    return jp.StageMember(
        mass=mass,
        inertia=inertia_over_r2 * radius**2,
        radius=radius,
        bearing_stiffness=bearing,
        torsional_stiffness=torsional * radius**2,
    )


geometry = jp.EpicyclicGeometry(29, 23, 75, 1.5e-3, np.radians(20.0), jp.equally_spaced(4))
for held, driving in (("ring", "sun"), ("carrier", "sun"), ("sun", "ring")):
    speeds = geometry.speeds(held=held, driving=driving, speed=1000.0)
    text = ", ".join(f"{k} {v:8.1f}" for k, v in speeds.items())
    print(f"{held:7s} held, {driving} at 1000 rpm: {text}")


def small_stage(sun_bearing=1e8):
    return jp.planetary_stage(
        carrier=member(3.0, 2.0, 1e8, 1e9),
        ring=member(2.0, 2.5, 1e8, 1e9),
        sun=member(0.5, 0.3, sun_bearing),
        planet=member(0.3, 0.2, 1e8),
        sun_mesh_stiffness=4e8,
        ring_mesh_stiffness=5e8,
        geometry=geometry,
    )


errors = np.array([25e-6, 0.0, 0.0, 0.0])  # planet 1's pin 25 um ahead
for label, sun_bearing in (("sun on its bearing", 1e8), ("floating sun", 0.0)):
    share = jp.load_sharing(small_stage(sun_bearing), 50.0, position_errors=errors)
    forces = np.asarray(share.sun_mesh_forces)
    print(f"{label:18s} planet loads / mean:", np.round(forces / forces.mean(), 3))

# %% [markdown]
# With four planets a floating sun evens the load only in part: it has two translations to
# balance four forces. (With three planets it evens it exactly.)
#
# ## Mesh phasing at the ring
#
# The planets' meshes are phased by the tooth counts. With 29 sun teeth and four planets,
# harmonic 1 and 3 of the ring's mesh forces add up to a net force (sequential phasing:
# 29 +- 1 and 87 +- 1 divisible by 4), harmonic 2 cancels in both force and torque
# (counter-phase: it excites planet modes only) and harmonic 4 adds up to a net torque (in
# phase). The steady state, found by shooting, shows it.


# %%
def fourier(mean, c1, c2):
    series = jg.FourierSeries(
        jnp.asarray(mean), jnp.asarray([c1, c2]), jnp.asarray([0.0, 0.3 * c1]), jnp.asarray(0.0)
    )
    return jg.FourierMeshStiffness(series)


dynamics = jp.PlanetaryDynamics(
    small_stage(),
    geometry,
    fourier(4e8, 4e7, 1e7),
    fourier(5e8, 5e7, 1e7),
    speed=2000.0,
    torque=50.0,
    backlash=10e-6,
    ring_phase=0.3,
)
orbit = periodic_response(dynamics, transient_periods=5 if QUICK else 20, samples=64)
print("converged:", bool(orbit.successful), " stable:", bool(orbit.orbit.stable))
system = dynamics.nondimensional()
_, force = system.mesh(orbit.ts * system.time_scale, system.to_nondimensional(orbit.ys).T)
ring = np.asarray(force)[4:]  # N/m over the length scale: relative values below
psi = np.asarray(dynamics.stage.planet_angles)
line = np.exp(1j * (psi + float(dynamics.stage.ring_pressure_angle) + np.pi / 2))
torque, net = ring.sum(0), (ring * line[:, None]).sum(0)
k = np.arange(ring.shape[1])
rows = []
for harmonic in range(1, 7):
    e = np.exp(-2j * np.pi * harmonic * k / ring.shape[1])
    single = abs((ring[0] * e).mean())
    net_force = max(abs((net * e).mean()), abs((np.conj(net) * e).mean()))
    rows.append((harmonic, abs((torque * e).mean()) / (4 * single), net_force / (4 * single)))
    print(f"harmonic {harmonic}: net torque {rows[-1][1]:.2e}, net force {rows[-1][2]:.2e}")

fig, ax = plt.subplots(figsize=(7, 3.5))
h = np.array([r[0] for r in rows])
ax.bar(h - 0.15, [r[1] for r in rows], 0.3, label="net torque")
ax.bar(h + 0.15, [r[2] for r in rows], 0.3, label="net force")
ax.set(xlabel="mesh harmonic", ylabel="over N x one planet's", yscale="log", ylim=(1e-14, 3))
ax.legend()
ax.set_title("what the ring passes on, harmonic by harmonic (z_s = 29, N = 4)")
plt.show()

# %% [markdown]
# ## What a sensor on the housing sees
#
# A sensor fixed on the ring sees each planet's ring-mesh force as the carrier brings it
# past. Over one carrier revolution (75 mesh periods of the periodic steady state), the
# spectrum has its lines at multiples of 4 carrier orders only: the mesh frequency (order
# 75) is missing and the strongest line of the first mesh harmonic is at 76, as McFadden
# and Smith (1985) explained.

# %%
n = orbit.ts.shape[0]
ts = np.arange(75 * n) * float(dynamics.mesh_period) / n
signal = np.asarray(jp.housing_signal(dynamics, ts, np.tile(np.asarray(orbit.ys), (75, 1))))
spectrum = np.abs(np.fft.rfft(signal)) / signal.size
orders = np.arange(spectrum.size)
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.stem(orders[60:92], spectrum[60:92])
ax.axvline(75, color="0.6", ls="--", lw=1)
ax.set(xlabel="carrier orders", ylabel="line amplitude (N)", yscale="log")
ax.set_title("a housing sensor's spectrum about the mesh frequency (dashed)")
plt.show()
