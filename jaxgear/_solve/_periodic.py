"""Periodic orbits of periodically forced systems by shooting, with Floquet stability.

The stroboscopic map `P(u) = phi(t0 + n T; t0, u)` (the flow over `n` forcing periods `T`)
has the points of period-`n` orbits as its fixed points. `periodic_orbit` solves
`P(u) - u = 0` by Newton's method (`optimistix.Newton` with a dense LU solve: the state is
small), from a guess that is usually the state after a transient. Its Jacobian at the
fixed point is the monodromy matrix `M = dP/du` (by `jax.jacfwd`), whose eigenvalues are
the Floquet multipliers: the orbit is asymptotically stable when all lie inside the unit
circle. A multiplier that leaves it through `-1` is a period doubling (flip), through `+1`
a fold (saddle-node, a jump), a complex pair a torus (Neimark-Sacker, quasi-periodic
motion).

Derivatives of the orbit with respect to the parameters of the vector field come from
the implicit function theorem, `du*/dp = (I - M)^-1 dP/dp`, which `optimistix`'s
`ImplicitAdjoint` applies to the root find: no differentiation through the transient or
the Newton iterations. The period map is integrated with `diffrax.ForwardMode`, so the
orbit is differentiated in forward mode (`jax.jvp`, `jax.jacfwd`): the cost grows with the
number of parameters differentiated, which suits a design vector of a few entries.

`periodic_response` applies all this to a gear model (an `AbstractGearModel`) in SI units.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx
from jaxtyping import Array, ArrayLike, Complex, Float, Int, PyTree

from .._custom_types import Scalar
from .._dynamics._model import AbstractGearModel
from ._simulate import simulate


ORBIT_SOLVER = diffrax.Dopri8()
ORBIT_STEPSIZE_CONTROLLER = diffrax.PIDController(rtol=1e-10, atol=1e-12)
"""Tighter than `simulate`'s defaults: Newton can only converge to the accuracy of the
period map, and the finite-difference checks of the gradients need it smooth to ~1e-9."""
ORBIT_ROOT_FINDER = optx.Newton(rtol=1e-8, atol=1e-9, linear_solver=lx.LU())
"""Newton on `P(u) - u` in the units of the state (for the gear model: micrometres and
micrometres per unit nondimensional time)."""

STABILITY_LABELS = ("stable", "period-doubling", "fold", "torus")
"""`PeriodicOrbit.stability_code` indexes these: `stable` when every multiplier lies inside
the unit circle by more than the tolerance; otherwise the way the largest multiplier
leaves it (`period-doubling`: real, near or beyond `-1`; `fold`: real, near or beyond
`+1`; `torus`: a complex pair)."""


class PeriodicOrbit(eqx.Module):
    """A periodic orbit of a forced system, as found by `periodic_orbit`.

    **Fields:**

    - `state`: the point of the orbit at time `t0`, shape `(n,)` (units of the vector
      field's state).
    - `t0`, `period`: start time and the orbit's period `n_periods T` (time unit of the
      vector field).
    - `monodromy`: `dP/du` at `state`, shape `(n, n)`.
    - `multipliers`: its eigenvalues (Floquet multipliers), complex, shape `(n,)`, largest
      modulus first.
    - `residual`: max-norm of `P(state) - state`.
    - `result`: the `optimistix.RESULTS` of the Newton solve. `num_steps`: its iterations.
    - `stability_code`: index into `STABILITY_LABELS` (see `stability_code`).
    """

    state: Float[Array, " state"]
    t0: Scalar
    period: Scalar
    monodromy: Float[Array, "state state"]
    multipliers: Complex[Array, " state"]
    residual: Scalar
    result: optx.RESULTS
    num_steps: Int[Array, ""]
    stability_code: Int[Array, ""]

    @property
    def successful(self) -> Array:
        """Newton converged (boolean array)."""
        return self.result == optx.RESULTS.successful

    @property
    def spectral_radius(self) -> Array:
        """Largest modulus of the multipliers; below 1 means asymptotically stable."""
        return jnp.abs(self.multipliers[..., 0])

    @property
    def stable(self) -> Array:
        return self.stability_code == 0

    @property
    def stability(self) -> str:
        """The label of an unbatched orbit: one of `STABILITY_LABELS`."""
        return STABILITY_LABELS[int(self.stability_code)]


@functools.partial(jax.jit, static_argnames="tolerance")
def stability_code(multipliers: Complex[Array, "*batch state"], tolerance: float = 1e-3) -> Array:
    """Classify Floquet multipliers (any order): 0 stable (all `|mu| < 1 - tolerance`),
    else, by the multiplier of largest modulus, 1 period doubling (real, negative),
    2 fold (real, positive), 3 torus (complex, `|Im mu| > tolerance`). Works under
    `jit`/`vmap`; see `STABILITY_LABELS`."""
    index = jnp.argmax(jnp.abs(multipliers), -1)
    critical = jnp.take_along_axis(multipliers, index[..., None], -1)[..., 0]
    radius = jnp.abs(critical)
    kind = jnp.where(jnp.abs(critical.imag) > tolerance, 3, jnp.where(critical.real < 0, 1, 2))
    return jnp.where(radius < 1 - tolerance, 0, kind)


def floquet_multipliers(monodromy: Float[Array, "state state"]) -> Complex[Array, " state"]:
    """Eigenvalues of the monodromy matrix, largest modulus first (complex, shape `(n,)`).
    `jnp.linalg.eigvals` runs on the CPU."""
    return by_modulus(jnp.linalg.eigvals(monodromy))


def by_modulus(mu: Complex[Array, " state"]) -> Complex[Array, " state"]:
    """Multipliers ordered by modulus, largest first (ties kept in their order), traced."""
    return mu[jnp.argsort(-jnp.abs(mu), stable=True)]


def _flow(vector_field, u0, t0, t1, args, solver, stepsize_controller, max_steps, saveat=None):
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        solver,
        t0=t0,
        t1=t1,
        dt0=(t1 - t0) / 64,
        y0=u0,
        args=args,
        saveat=diffrax.SaveAt(t1=True) if saveat is None else saveat,
        stepsize_controller=stepsize_controller,
        max_steps=max_steps,
        adjoint=diffrax.ForwardMode(),
        throw=False,
    )
    return solution


def period_map(
    vector_field: Callable[[Scalar, PyTree, PyTree], Array],
    u: Float[Array, " state"],
    *,
    t0: ArrayLike,
    period: ArrayLike,
    args: PyTree = None,
    solver: diffrax.AbstractSolver = ORBIT_SOLVER,
    stepsize_controller: diffrax.AbstractStepSizeController = ORBIT_STEPSIZE_CONTROLLER,
    max_steps: int = 100_000,
) -> Float[Array, " state"]:
    """The stroboscopic map: the state at `t0 + period` of `du/dt = vector_field(t, u,
    args)` from `u` at `t0`. Differentiable in forward mode (`diffrax.ForwardMode`).
    A failed solve returns NaN."""
    t0 = jnp.asarray(t0, u.dtype)
    solution = _flow(vector_field, u, t0, t0 + period, args, solver, stepsize_controller, max_steps)
    ok = solution.result == diffrax.RESULTS.successful
    return jnp.where(ok, solution.ys[-1], jnp.nan)


def periodic_orbit(
    vector_field: Callable[[Scalar, PyTree, PyTree], Array],
    guess: Float[Array, " state"],
    *,
    period: ArrayLike,
    t0: ArrayLike = 0.0,
    args: PyTree = None,
    n_periods: int = 1,
    solver: diffrax.AbstractSolver = ORBIT_SOLVER,
    stepsize_controller: diffrax.AbstractStepSizeController = ORBIT_STEPSIZE_CONTROLLER,
    root_finder: optx.AbstractRootFinder = ORBIT_ROOT_FINDER,
    max_newton_steps: int = 40,
    max_steps: int = 100_000,
    stability_tolerance: float = 1e-3,
    throw: bool = False,
) -> PeriodicOrbit:
    """Find a period-`n_periods` orbit of `du/dt = vector_field(t, u, args)`, forced with
    period `period`, by Newton shooting on the stroboscopic map, and its Floquet
    multipliers.

    The orbit is differentiable (forward mode) with respect to `guess`-independent
    inputs: the array fields of `vector_field` (an `equinox.Module` such as
    `NondimensionalSystem`), `args`, `t0` and `period`, by the implicit function theorem.

    **Arguments:**

    - `vector_field`: a diffrax-style vector field of a flat state, shape `(n,)`.
    - `guess`: initial guess of the orbit's state at `t0` (typically the state after a
      transient), shape `(n,)`. Not differentiated.
    - `period`: the forcing period `T` (time unit of `vector_field`). `t0`: the phase of
      the section.
    - `n_periods`: `n` of a period-`n` orbit (static); the map is over `n T`.
    - `solver`, `stepsize_controller`, `max_steps`: of the period-map solve (per map).
    - `root_finder`: an `optimistix` root finder (default Newton with LU,
      `ORBIT_ROOT_FINDER`); `max_newton_steps` its iteration limit.
    - `stability_tolerance`: the band about the unit circle for `stability_code`.
    - `throw`: raise if Newton fails; with `False` (the default, for `vmap`) inspect
      `PeriodicOrbit.result`.

    **Returns:** a `PeriodicOrbit`.

    **Raises:** `ValueError` if `n_periods < 1` or `guess` is not a vector.
    """
    if n_periods < 1:
        raise ValueError(f"n_periods must be >= 1, got {n_periods}")
    guess = jnp.asarray(guess)
    if guess.ndim != 1:
        raise ValueError(f"guess must be a state vector, shape (n,), got {guess.shape}")
    dtype = guess.dtype
    return _periodic_orbit(
        vector_field,
        guess,
        jnp.asarray(period, dtype) * n_periods,
        jnp.asarray(t0, dtype),
        args,
        solver,
        stepsize_controller,
        root_finder,
        max_newton_steps,
        max_steps,
        stability_tolerance,
        throw,
    )


@eqx.filter_jit
def _periodic_orbit(
    vector_field,
    guess,
    total,
    t0,
    args,
    solver,
    stepsize_controller,
    root_finder,
    max_newton_steps,
    max_steps,
    stability_tolerance,
    throw,
):
    """`periodic_orbit`'s solve, compiled once per vector field's structure and settings
    (the root finder's residual is a closure of each call: called outside a program of
    its own, the root finder would compile again at every call)."""

    def mapped(u, t0, total, vf, args):
        return period_map(
            vf,
            u,
            t0=t0,
            period=total,
            args=args,
            solver=solver,
            stepsize_controller=stepsize_controller,
            max_steps=max_steps,
        )

    def residual(u, inputs):
        return mapped(u, *inputs) - u

    inputs = (t0, total, vector_field, args)
    solution = optx.root_find(
        residual,
        root_finder,
        jax.lax.stop_gradient(guess),
        args=inputs,
        max_steps=max_newton_steps,
        throw=throw,
    )
    state = solution.value
    # Stability is a property of the orbit, not a design quantity: no derivatives of it.
    frozen = jax.lax.stop_gradient((state, inputs))
    monodromy = jax.jacfwd(mapped)(frozen[0], *frozen[1])
    multipliers = floquet_multipliers(monodromy)
    return PeriodicOrbit(
        state=state,
        t0=t0,
        period=total,
        monodromy=monodromy,
        multipliers=multipliers,
        residual=jnp.max(jnp.abs(residual(*frozen))),
        result=solution.result,
        num_steps=solution.stats["num_steps"],
        stability_code=stability_code(multipliers, stability_tolerance),
    )


def orbit_samples(
    vector_field: Callable[[Scalar, PyTree, PyTree], Array],
    orbit: PeriodicOrbit,
    *,
    samples: int = 64,
    args: PyTree = None,
    solver: diffrax.AbstractSolver = ORBIT_SOLVER,
    stepsize_controller: diffrax.AbstractStepSizeController = ORBIT_STEPSIZE_CONTROLLER,
    max_steps: int = 100_000,
) -> tuple[Float[Array, " sample"], Float[Array, "sample state"]]:
    """`samples` equally spaced times over one period of `orbit` (end point excluded) and
    the states there, shapes `(samples,)` and `(samples, n)`; differentiable (forward
    mode) like the orbit."""
    ts = orbit.t0 + orbit.period * jnp.arange(samples, dtype=orbit.state.dtype) / samples
    t1 = orbit.t0 + orbit.period
    saveat = diffrax.SaveAt(ts=jnp.concatenate([ts, t1[None]]))
    solution = _flow(
        vector_field,
        orbit.state,
        orbit.t0,
        t1,
        args,
        solver,
        stepsize_controller,
        max_steps,
        saveat,
    )
    return ts, solution.ys[:-1]


class PeriodicResponse(eqx.Module):
    """The periodic steady state of a gear model (SI units).

    **Fields:**

    - `orbit`: the `PeriodicOrbit` of the nondimensional system (its `state`, `t0` and
      `period` are nondimensional; `multipliers` are dimensionless anyway).
    - `state`: the orbit's SI state at `t = 0` modulo the mesh period, shape `(n_states,)`.
    - `ts`: times over one orbit period, s, shape `(samples,)`; `ys`: SI states there,
      shape `(samples, n_states)`.
    - `model`: the model.
    """

    orbit: PeriodicOrbit
    state: Float[Array, " state"]
    ts: Float[Array, " sample"]
    ys: Float[Array, "sample state"]
    model: AbstractGearModel

    @property
    def multipliers(self) -> Array:
        return self.orbit.multipliers

    @property
    def successful(self) -> Array:
        return self.orbit.successful


def periodic_response(
    model: AbstractGearModel,
    guess: Float[Array, " state"] | None = None,
    *,
    transient_periods: int = 300,
    n_periods: int = 1,
    samples: int = 64,
    stepsize_controller: diffrax.AbstractStepSizeController = ORBIT_STEPSIZE_CONTROLLER,
    root_finder: optx.AbstractRootFinder = ORBIT_ROOT_FINDER,
    max_newton_steps: int = 40,
    stability_tolerance: float = 1e-3,
) -> PeriodicResponse:
    """The period-`n_periods` steady state of the gear pair by shooting on the
    stroboscopic (mesh-period) map, its Floquet multipliers and `samples` states over one
    orbit period. Works under `jit`, `vmap` and forward-mode differentiation in the
    model's array fields (implicit function theorem; nothing is differentiated through
    the transient).

    **Arguments:**

    - `model`: the model, an `AbstractGearModel` (with the smooth dead zone for
      derivatives).
    - `guess`: SI state at a multiple of the mesh period near the orbit, shape `(n_states,)`;
      default the state after `transient_periods` mesh periods of `simulate` from the
      static equilibrium (0 uses the static equilibrium itself).
    - `n_periods`, `samples`, `stepsize_controller`, `root_finder`,
      `max_newton_steps`, `stability_tolerance`: as for `periodic_orbit` and
      `orbit_samples`.

    **Returns:** a `PeriodicResponse`; check `successful` and `orbit.stable` (an unstable
    orbit is a solution of the equations but not the motion a simulation shows).
    """
    if not model.forcing_periodic:
        raise ValueError(
            "the forcing of this train is not periodic at its section (Excitation.periodic "
            "is false): raise max_section_periods to its common period to shoot for an orbit"
        )
    model = model.checked()
    system = model.nondimensional()
    if guess is None:
        if transient_periods > 0:
            response = simulate(
                jax.lax.stop_gradient(model),
                transient_periods=transient_periods,
                kept_periods=1,
                samples_per_period=1,
                throw=False,
            )
            guess = response.poincare_ys[0]
        else:
            guess = model.static_equilibrium()
    guess = jax.lax.stop_gradient(system.to_nondimensional(jnp.asarray(guess)))
    period = system.time_scale * model.mesh_period
    orbit = periodic_orbit(
        system,
        guess,
        period=period,
        n_periods=n_periods,
        stepsize_controller=stepsize_controller,
        root_finder=root_finder,
        max_newton_steps=max_newton_steps,
        stability_tolerance=stability_tolerance,
    )
    taus, us = orbit_samples(
        system, orbit, samples=samples, stepsize_controller=stepsize_controller
    )
    return PeriodicResponse(
        orbit=orbit,
        state=system.to_si(orbit.state),
        ts=taus / system.time_scale,
        ys=system.to_si(us),
        model=model,
    )


def describe_multipliers(multipliers: ArrayLike, count: int = 4) -> str:
    """The `count` largest Floquet multipliers as text, `|mu| angle` (degrees)."""
    mu = np.asarray(multipliers)[:count]
    return ", ".join(f"{abs(m):.4f}@{np.degrees(np.angle(m)):.1f}deg" for m in mu)
