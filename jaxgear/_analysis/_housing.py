"""What a sensor on the housing of a planetary stage sees: the ring's mesh forces weighted by
how near each planet is to the sensor as the carrier turns it past.

With the ring held, planet `n` is at the fixed angle `psi_n + Omega t` (`Omega` the carrier
speed), and a sensor at angle `theta` on the ring sees

    s(t) = sum_n w(psi_n + Omega t - theta) F_r,n(t),

`F_r,n` the ring-planet mesh force and `w` the transmission path's weighting, here the
smooth window `w(phi) = ((1 + cos phi) / 2)^p` (1 at the sensor, 0 opposite it; a larger `p`
a more local sensor).

McFadden and Smith (1985, Proc. IMechE C 199, 287) showed what this gives for equally spaced
planets: the components of mesh harmonic `m` lie at multiples of `N` times the carrier
frequency, so that the mesh frequency itself (`z_r` carrier orders) is missing unless `N`
divides `m z_r`, and the strongest lies at the multiple of `N` nearest `m z_r` allowed by the
planets' phasing; the spectrum is lopsided about the mesh frequency.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float


def housing_signal(
    model,
    ts: Float[Array, " time"],
    ys: Float[Array, "time state"],
    *,
    sensor_angle: float = 0.0,
    window_power: int = 8,
) -> Float[Array, " time"]:
    """The signal `s(t)` (N) of a sensor at `sensor_angle` (rad, fixed frame) on the housing
    of the planetary stage `model` (a `PlanetaryDynamics`), at the times `ts` (s) of its SI
    states `ys` (module docstring). `window_power`: `p` of the window (>= 1).

    **Raises:** `ValueError` for `window_power < 1` or states of the wrong size."""
    if window_power < 1:
        raise ValueError(f"window_power must be >= 1, got {window_power}")
    ys = jnp.asarray(ys)
    if ys.ndim != 2 or ys.shape[1] != model.n_states:
        raise ValueError(f"ys must have shape (time, {model.n_states}), got {ys.shape}")
    ts = jnp.asarray(ts, ys.dtype)
    system = model.nondimensional()
    _, force = system.mesh(ts * system.time_scale, system.to_nondimensional(ys).T)
    n = model.stage.n_planets
    ring = force[n:] * system.force_scale  # (planet, time), N
    angle = model.stage.planet_angles[:, None] + model.carrier_speed() * ts[None] - sensor_angle
    weight = ((1 + jnp.cos(angle)) / 2) ** window_power
    return jnp.sum(weight * ring, axis=0)
