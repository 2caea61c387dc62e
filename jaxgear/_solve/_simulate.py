"""Time response of the helical-pair model with diffrax's adaptive solvers.

Default solver: `diffrax.Dopri8` with a PID controller (integral-only, diffrax's
default coefficients) at `rtol = 1e-8`, `atol = 1e-10` on the nondimensional state
(1e-10 of a micrometre, i.e. 1e-16 m: below float64 resolution of the
states, so rtol governs). Why: the model is not stiff (highest mode about 10 kHz against
mesh frequencies of 1-5.6 kHz), so explicit Runge-Kutta is right; on this class of model
Dopri8 at 1e-8 matched Tsit5 at 1e-10 in Poincare-point accuracy for about 40 % of the
cost, and at 1e-6 some points jump to another attractor (docs/sweeps.md). The tests check
convergence as rtol tightens and agreement with SciPy's DOP853 at 1e-10.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._custom_types import Scalar
from .._dynamics._model import AbstractGearModel


DEFAULT_SOLVER = diffrax.Dopri8()
DEFAULT_STEPSIZE_CONTROLLER = diffrax.PIDController(rtol=1e-8, atol=1e-10)
STEPS_PER_PERIOD_LIMIT = 2000
"""`max_steps` defaults to this many steps per simulated mesh period."""


class Response(eqx.Module):
    """The solution of `simulate`: the kept window, densely and stroboscopically.

    **Fields:**

    - `ts`: times of the dense samples, s, shape `(kept_periods * samples_per_period + 1,)`,
      from the end of the transient to the end of the run.
    - `ys`: SI states at `ts` (see `jaxgear._dynamics._helical_pair.STATE_NAMES`), shape
      `(time, 10)`.
    - `poincare_ts`, `poincare_ys`: one sample per mesh period (the stroboscopic Poincare
      section, every `samples_per_period`-th dense sample), shapes `(kept_periods,)` and
      `(kept_periods, 10)`.
    - `mesh_period`: s. `samples_per_period`: static.
    - `result`: the `diffrax.RESULTS` code (`successful` is a boolean array).
    - `num_steps`: accepted plus rejected steps of the adaptive solver.
    - `model`: the model that was solved (an `AbstractGearModel`).
    """

    ts: Float[Array, " time"]
    ys: Float[Array, "time 10"]
    poincare_ts: Float[Array, " period"]
    poincare_ys: Float[Array, "period 10"]
    mesh_period: Scalar
    result: diffrax.RESULTS
    num_steps: Int[Array, ""]
    model: AbstractGearModel
    samples_per_period: int = eqx.field(static=True)

    @property
    def successful(self) -> Array:
        return self.result == diffrax.RESULTS.successful

    @property
    def final_state(self) -> Float[Array, " state"]:
        """The last state, SI: a starting point for continuation."""
        return self.ys[..., -1, :]


class SimulationError(RuntimeError):
    """The adaptive solver failed; the message names the parameters it failed at."""


def describe_parameters(model) -> str:
    """The operating and model parameters of `model` as `name=value` text (SI)."""
    return model.describe()


def landing_on_jumps(model, system, n_periods: int, controller):
    """`controller` made to end its steps at the declared jumps and kinks of the mesh
    stiffness over `n_periods` periods (a train whose stiffness models declare any, such
    as the piecewise slice TVMS); unchanged otherwise. An adaptive step that straddles a
    jump is rejected again and again until it is tiny, and loses accuracy."""
    if not isinstance(controller, diffrax.AbstractAdaptiveStepSizeController):
        return controller
    times = model.stiffness_jump_times(system, n_periods)
    if times is None or isinstance(controller, diffrax.ClipStepSizeController):
        return controller
    return diffrax.ClipStepSizeController(controller, jump_ts=times)


def _is_traced(tree) -> bool:
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(tree))


def simulate(
    model: AbstractGearModel,
    y0: Float[Array, " state"] | None = None,
    *,
    transient_periods: int = 400,
    kept_periods: int = 200,
    samples_per_period: int = 32,
    solver: diffrax.AbstractSolver = DEFAULT_SOLVER,
    stepsize_controller: diffrax.AbstractStepSizeController = DEFAULT_STEPSIZE_CONTROLLER,
    max_steps: int | None = None,
    adjoint: diffrax.AbstractAdjoint = diffrax.RecursiveCheckpointAdjoint(),
    throw: bool = True,
) -> Response:
    """Integrate the pair from `y0` through a discarded transient and a kept window.

    Works under `jit`, `vmap` and `grad` (the model's array fields are traced, so
    sweeping a parameter does not recompile; so is the transient's length, unless the
    model's stiffness declares jumps, whose times the step controller needs as a static
    count; the kept window's counts are static).

    **Arguments:**

    - `model`: the model (an `AbstractGearModel`: a pair, a train or a planetary stage).
    - `y0`: initial SI state, shape `(n_states,)`; default `model.static_equilibrium()`.
    - `transient_periods`, `kept_periods`: mesh periods discarded and kept.
    - `samples_per_period`: dense samples per mesh period in the kept window (static).
    - `solver`, `stepsize_controller`, `adjoint`: any diffrax objects (keyword-only);
      defaults `Dopri8()` and `PIDController(rtol=1e-8, atol=1e-10)` (module docstring).
      Tolerances apply to the nondimensional state (lengths in micrometres).
    - `max_steps`: solver step limit; default `STEPS_PER_PERIOD_LIMIT` per mesh period
      of the run, its period count rounded up to a power of two (so that runs of
      similar lengths share one program).
    - `throw`: raise `SimulationError` naming the parameter values if the solver fails.
      With `throw=False` (use it in a `vmap`-ped sweep) inspect `Response.result` instead:
      failed points are marked and their states are whatever the solver reached.

    **Returns:** a `Response`.

    **Raises:** `ValueError` for non-positive period counts; `SimulationError` (or, under
    an outer `jit`, an `eqx.error_if` runtime error after printing the parameters) when
    the solver fails and `throw=True`.
    """
    if transient_periods < 0 or kept_periods < 1 or samples_per_period < 1:
        raise ValueError(
            "need transient_periods >= 0, kept_periods >= 1 and samples_per_period >= 1, got "
            f"{transient_periods}, {kept_periods}, {samples_per_period}"
        )
    if max_steps is None:
        # per mesh period: a train's section period holds several (`section_mesh_periods`)
        per_period = STEPS_PER_PERIOD_LIMIT * model.section_mesh_periods
        max_steps = per_period * _power_of_two(transient_periods + kept_periods)
    # A traced transient: runs that differ only in it share one program. The times of
    # declared stiffness jumps are laid out for a static count of periods.
    transient = transient_periods
    if not model.has_stiffness_jumps:
        transient = np.asarray(transient_periods, np.float64)
    response = _simulate(
        model,
        y0,
        transient,
        kept_periods,
        samples_per_period,
        solver,
        stepsize_controller,
        max_steps,
        adjoint,
    )
    if throw:
        response = _check_result(response)
    return response


def _power_of_two(n: int) -> int:
    """The least power of two `>= n` (`n >= 1`)."""
    return 1 << (int(n) - 1).bit_length()


def _point(model, index, ndim):
    """Point `index` of a model batched over its leading `ndim` axes."""
    return jax.tree_util.tree_map(lambda x: x[index] if np.ndim(x) >= ndim else x, model)


def _check_result(response: Response) -> Response:
    if not _is_traced(response.result._value):
        ok = np.asarray(response.successful)
        if not np.all(ok):
            where = np.argwhere(~ok)
            model = response.model
            lines = []
            for index in where[:5]:
                point = model if ok.ndim == 0 else _point(model, tuple(index), ok.ndim)
                code = response.result if ok.ndim == 0 else response.result[tuple(index)]
                lines.append(f"  {describe_parameters(point)}: {code}")
            raise SimulationError(
                f"the solver failed at {len(where)} point(s):\n" + "\n".join(lines)
            )
        return response

    def report(failed, fields):
        if np.any(failed):
            text = ", ".join(f"{name}={value}" for name, value in fields.items())
            print(f"jaxgear.simulate: solver failed at {text}")

    model = response.model
    failed = jnp.logical_not(response.successful)
    jax.debug.callback(report, failed, model.failure_fields())
    ys = eqx.error_if(response.ys, failed, "jaxgear.simulate: the solver failed (see above)")
    return eqx.tree_at(lambda r: r.ys, response, ys)


@eqx.filter_jit
def _simulate(
    model,
    y0,
    transient_periods,
    kept_periods,
    samples_per_period,
    solver,
    stepsize_controller,
    max_steps,
    adjoint,
):
    model = model.checked()
    system = model.nondimensional()
    if y0 is None:
        y0 = model.static_equilibrium()
    u0 = system.to_nondimensional(jnp.asarray(y0))
    period = system.time_scale * model.mesh_period  # mesh period in tau
    dtype = u0.dtype
    n_kept = kept_periods * samples_per_period
    grid = transient_periods + jnp.arange(n_kept + 1, dtype=dtype) / samples_per_period
    t1 = (transient_periods + kept_periods) * period
    taus = jnp.minimum(grid * period, t1)  # the last sample is t1 (not one ulp past it)
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(system),
        solver,
        t0=jnp.zeros((), dtype),
        t1=t1,
        dt0=period / 64,
        y0=u0,
        saveat=diffrax.SaveAt(ts=taus),
        stepsize_controller=landing_on_jumps(
            model, system, transient_periods + kept_periods, stepsize_controller
        ),
        max_steps=max_steps,
        adjoint=adjoint,
        throw=False,
    )
    ys = system.to_si(solution.ys)
    ts = taus / system.time_scale
    stride = slice(0, n_kept, samples_per_period)
    return Response(
        ts=ts,
        ys=ys,
        poincare_ts=ts[stride],
        poincare_ys=ys[stride],
        mesh_period=model.mesh_period,
        result=solution.result,
        num_steps=solution.stats["num_steps"],
        model=model,
        samples_per_period=samples_per_period,
    )


def integrate(
    model: AbstractGearModel,
    y0: Float[Array, " state"],
    ts: Float[Array, " time"],
    *,
    solver: diffrax.AbstractSolver = DEFAULT_SOLVER,
    stepsize_controller: diffrax.AbstractStepSizeController = DEFAULT_STEPSIZE_CONTROLLER,
    max_steps: int = 1_000_000,
    throw: bool = True,
) -> Float[Array, "time 10"]:
    """SI states at times `ts` (s, increasing, `ts[0]` the start) from the SI state `y0`:
    the low-level solve behind `simulate`, for checks and custom windows."""
    return _integrate(
        model, jnp.asarray(y0), jnp.asarray(ts), solver, stepsize_controller, max_steps, throw
    )


@eqx.filter_jit
def _integrate(model, y0, ts, solver, stepsize_controller, max_steps, throw):
    model = model.checked()
    system = model.nondimensional()
    taus = ts * system.time_scale
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(system),
        solver,
        t0=taus[0],
        t1=taus[-1],
        dt0=(taus[1] - taus[0]) / 4,
        y0=system.to_nondimensional(y0),
        saveat=diffrax.SaveAt(ts=taus),
        stepsize_controller=stepsize_controller,
        max_steps=max_steps,
        throw=throw,
    )
    return system.to_si(solution.ys)
