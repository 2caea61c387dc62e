"""A gear model's periodic steady state by any representation of the orbit, as a
differentiable function of the model: what the design layer's periodic band evaluates
when it is given an orbit method (`band_response(orbits=HarmonicBalance(16))`).

The method's `solve` runs Newton on its equations under `jax.lax.custom_root`, so a
derivative of the orbit in the model's arrays is one linear solve at it (the
implicit-function theorem), forward or reverse mode, never a derivative through the
iterations. `orbit_response` wraps it for a model at its speed: the start (a settled state,
encoded by the method), the orbit's SI samples over one period, and its Floquet multipliers
by the method's traceable estimate (`AbstractOrbitMethod.traced_multipliers`).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Complex, Float

from .._dynamics._model import AbstractGearModel
from ._orbit_method import AbstractOrbitMethod


class OrbitResponse(eqx.Module):
    """The periodic steady state of a gear model by an orbit method (SI units).

    **Fields:** `state`, the orbit's SI state at `t = 0` modulo the mesh period; `ts`
    (s) and `ys`, the SI states at `samples` times over one orbit period; `multipliers`,
    the Floquet multipliers, largest modulus first; `successful`, whether Newton
    converged; `residual`, `max |R|` at the root relative to the unknowns' size."""

    state: Float[Array, " state"]
    ts: Float[Array, " sample"]
    ys: Float[Array, "sample state"]
    multipliers: Complex[Array, " state"]
    successful: Bool[Array, ""]
    residual: Float[Array, ""]


def orbit_response(
    model: AbstractGearModel,
    method: AbstractOrbitMethod,
    guess: Float[Array, " state"] | None = None,
    *,
    transient_periods: int = 300,
    n_periods: int = 1,
    samples: int = 64,
    newton_steps: int = 20,
    rtol: float = 1e-10,
) -> OrbitResponse:
    """The period-`n_periods` steady state of `model` at its speed by `method`, its
    Floquet multipliers and `samples` SI states over one orbit period; under `jit`,
    `vmap` and differentiation in the model's arrays (`orbit_root`; nothing is
    differentiated through the transient or the start).

    **Arguments:** `model` (the smooth dead zone); `method`, an `AbstractOrbitMethod`;
    `guess`, an SI state near the orbit at a multiple of the mesh period (default the
    state after `transient_periods` mesh periods of `simulate` from the static
    equilibrium); `n_periods` (static); `samples` over the orbit's period;
    `newton_steps`, `rtol` of the method's `solve`.

    **Returns:** an `OrbitResponse`; check `successful` and the multipliers."""
    from .._solve._simulate import simulate

    family = model.forced_family("speed")
    speed = jnp.asarray(model.speed)
    still = jax.lax.stop_gradient(model)  # the start carries no derivatives
    if guess is None:
        response = simulate(
            still,
            transient_periods=transient_periods,
            kept_periods=1,
            samples_per_period=1,
            throw=False,
        )
        guess = response.poincare_ys[0]
    held, p = still.forced_family("speed"), jnp.asarray(still.speed)
    u = held.from_si(p, jax.lax.stop_gradient(jnp.asarray(guess)))
    z0 = method.encode(held, p, 0.0, n_periods, u)
    z = method.solve(family, speed, z0, n_periods=n_periods, newton_steps=newton_steps, rtol=rtol)
    g = method.residual(family, speed, 0.0, n_periods, z)
    residual = jax.lax.stop_gradient(jnp.max(jnp.abs(g)) / jnp.max(jnp.abs(z)))
    n = u.shape[0]
    _, period = family(speed)
    ts = n_periods * period * jnp.arange(samples, dtype=z.dtype) / samples
    us = method.orbit(family, speed, 0.0, n_periods, z, samples)
    si_ts, si_ys = jax.vmap(lambda t, y: family.to_si(speed, t, y))(ts, us)
    state = family.to_si(speed, 0.0, method.section_state(family, speed, 0.0, n_periods, z, n))[1]
    mu = method.traced_multipliers(family, speed, 0.0, n_periods, z, n)
    successful = jnp.isfinite(residual) & (residual <= 100 * rtol)
    return OrbitResponse(state, si_ts, si_ys, mu, successful, residual)
