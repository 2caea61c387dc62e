"""The compiled chunk of a sweep: many lanes side by side (`jax.vmap`, and `jax.shard_map`
over the devices), several steps one after another (`lax.scan`), each lane carrying its final
state to its next step; the engines that step the lanes (`Queue`, the work-queue engine in
stages, and `Diffrax`, a `vmap` of `diffeqsolve`); and the chunk run in segments so that
memory is bounded by the chunk.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._analysis._response import SignalStats, log_growth_slope, period_of_samples
from .._solve._queue import QueueLoop, tableau_of
from .._solve._simulate import STEPS_PER_PERIOD_LIMIT
from ._point import (
    DTE_ORDERS,
    TRACE_COUNT,
    _no_period_unless_periodic_forcing,
    _Numerics,
    _order_amplitudes,
    _order_products,
    _per_mesh,
    _point_outputs,
    _solve_point,
    _start_state,
    set_parameters,
)


@dataclasses.dataclass(frozen=True)
class AbstractEngine:
    """How a sweep integrates the lanes of its compiled chunk. An engine checks the solver
    it is given, says how a chunk is sized, and solves a batch of points (`solve_lanes`);
    the sweep calls these and never asks which engine it holds.

    - `name`: recorded in a sweep's spec and dataset.
    - `default_chunk_size`: points in a chunk when a sweep names none.
    - `leaves_out_padding`: whether the padding of a chunk costs nothing (its points are
      not integrated), so that chunks may be rounded up.
    - `segments`: whether a chunk can run in segments that report progress as they go.
    """

    name: typing.ClassVar[str]
    default_chunk_size: typing.ClassVar[int]
    leaves_out_padding: typing.ClassVar[bool]
    segments: typing.ClassVar[bool]

    def check(self, solver, stepsize_controller, horizon) -> None:
        """Refuse a solver, step-size controller or horizon this engine cannot run
        (`ValueError`)."""

    def traced(self, numerics: _Numerics) -> _Numerics:
        """`numerics` as this engine's compiled chunk takes them (unchanged here)."""
        return numerics

    def solve_lanes(self, base, parameters, numerics, values, y_start, restart, active, y0, has_y0):
        """Solve a batch of points (`values (point, p)`, `y_start (point, state)`, `restart`,
        `active (point,)`), as `_solve_point` does each: `(outputs, final_state, ok)`."""
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class Queue(AbstractEngine):
    """The work-queue engine (`jaxgear._solve._queue`): each device steps a pool of `lanes` points
    at a time, state-major, and a lane that finishes takes the next point, longest first. The
    points of a chunk that are not active (its padding) are left out."""

    lanes: int = 32

    name = "queue"
    default_chunk_size = 256
    leaves_out_padding = True
    segments = True

    def __post_init__(self):
        if not (isinstance(self.lanes, int | np.integer) and self.lanes >= 1):
            raise ValueError(f"lanes must be a positive integer, got {self.lanes!r}")

    def check(self, solver, stepsize_controller, horizon) -> None:
        tableau_of(solver)  # refuses a solver the queue engine cannot run
        if not isinstance(stepsize_controller, diffrax.PIDController):
            raise ValueError("the queue engine takes a diffrax.PIDController (its rtol, atol)")

    def traced(self, numerics: _Numerics) -> _Numerics:
        """The numbers that size no array as arrays, so that sweeps differing only in them
        share one compiled program."""
        transient = eqx.tree_at(
            lambda t: t.periods,
            numerics.horizon.transient,
            jnp.asarray(numerics.transient_periods, jnp.int32),
        )
        return dataclasses.replace(
            numerics,
            horizon=eqx.tree_at(lambda h: h.transient, numerics.horizon, transient),
            max_steps=jnp.asarray(numerics.max_steps, jnp.int32),
            period_tolerance=jnp.asarray(numerics.period_tolerance, jnp.float64),
            chaos_threshold=jnp.asarray(numerics.chaos_threshold, jnp.float64),
        )

    def solve_lanes(self, base, parameters, numerics, values, y_start, restart, active, y0, has_y0):
        return _solve_points_queue(
            base, parameters, numerics, values, y_start, restart, active, y0, has_y0
        )


@dataclasses.dataclass(frozen=True)
class Diffrax(AbstractEngine):
    """`jax.vmap` of `diffrax.diffeqsolve` over each chunk (every lane steps until the
    slowest point of the chunk finishes; the numerics stay static, as `simulate` needs)."""

    name = "diffrax"
    default_chunk_size = 32
    leaves_out_padding = False
    segments = False

    def check(self, solver, stepsize_controller, horizon) -> None:
        if horizon.transient.history:
            raise ValueError(
                "horizon: the diffrax engine integrates a fixed transient; give "
                f"Horizon(FixedTransient({int(horizon.transient_periods)}), ...) or use the "
                "queue engine"
            )

    def solve_lanes(self, base, parameters, numerics, values, y_start, restart, active, y0, has_y0):
        del active  # every lane is integrated
        point = lambda v, ys, rs: _solve_point(base, parameters, numerics, v, ys, rs, y0, has_y0)
        return jax.vmap(point)(values, y_start, restart)


def _solve_points_queue(base, parameters, numerics, values, y_start, restart, active, y0, has_y0):
    """`_solve_point` for a batch of points (`values (point, p)`, `y_start (point, 10)`,
    `restart (point,)`) through the work-queue engine (`jaxgear._solve._queue`): the same
    integration, samples and analysis; points not `active (point,)` (a chunk's padding)
    are not integrated and their outputs are meaningless. Returns `(outputs,
    final_states, ok)`."""
    stages = _QueueStages(base, parameters, numerics, y0, has_y0)
    state = stages.advance(stages.start(values, y_start, restart, active))
    return stages.outputs(stages.advance(stages.switch(state)))


def _vector_field(p, tau, u):
    """The queue's vector field of a batch of systems `p` (module level, so that every
    stage's `jax.jit` of it shares one trace)."""
    return p(tau, u)


def _tangent_field(p, tau, y):
    """The state and a tangent vector, `y = (u, v)`, advanced together."""
    n = y.shape[0] // 2
    return jnp.concatenate(p.linearised(tau, y[:n], y[n:]))


class _QueueStages:
    """`_solve_points_queue` in stages whose state (a dict of arrays) may leave a compiled
    program between them, so that a chunk can run in segments and its progress be shown:
    `start`, `advance` (the integration, to the end or `budget` steps at a time), `switch`
    (from the integration to the tangent one of the Lyapunov exponent), `advance` again,
    `outputs`. `_solve_points_queue` runs them in one program."""

    def __init__(self, base, parameters, numerics, y0, has_y0):
        self.base, self.parameters, self.numerics = base, parameters, numerics
        self.y0, self.has_y0 = y0, has_y0

    def _options(self, systems):
        controller = self.numerics.stepsize_controller
        return dict(
            tableau=tableau_of(self.numerics.solver),
            rtol=float(controller.rtol),
            atol=float(controller.atol),
            lanes=self.numerics.engine.lanes,
            next_jump=(lambda p, tau: p.next_jump(tau)) if systems.has_jumps else None,
        )

    def _main(self, systems) -> QueueLoop:
        numerics = self.numerics
        K, S = numerics.kept_periods, numerics.samples_per_period

        def observe(p, tau, u):
            delta, force = p.mesh(tau, u)  # (lane,) for a pair, (mesh, lane) otherwise
            rows = (-1, *tau.shape)
            delta = delta.reshape(rows)
            values = jnp.concatenate([u, delta, force.reshape(rows)])
            if not numerics.dte_orders:
                return values, values
            rate = p.mesh_rates  # (mesh, lane) mesh cycles per unit tau
            products = _order_products(delta, rate * tau[None])
            return jnp.concatenate([values, products.reshape(rows)]), values

        # the queue samples the kept window with both ends; the Fourier sums leave out the
        # end (the start's phase again), so that they cover whole periods exactly
        n_products = 2 * len(DTE_ORDERS) * self.base.n_meshes if numerics.dte_orders else 0
        return QueueLoop(
            _vector_field,
            transient=numerics.horizon.transient,
            kept=K,
            samples_per_period=S,
            observe=observe,
            whole_periods=n_products,
            max_steps=numerics.max_steps,
            **self._options(systems),
        )

    def _tangent(self, systems) -> QueueLoop:
        n_lyap = self.numerics.lyapunov_transient + self.numerics.lyapunov_periods
        return QueueLoop(
            _tangent_field,
            transient=0,
            kept=n_lyap,
            samples_per_period=1,
            tangent=True,
            max_steps=STEPS_PER_PERIOD_LIMIT * self.base.section_mesh_periods * n_lyap,
            **self._options(systems),
        )

    @property
    def _has_tangent(self) -> bool:
        return self.numerics.lyapunov_periods > 0

    def start(self, values, y_start, restart, active) -> dict:
        """The state of the batch before its integration (`active`: the points that
        are integrated)."""
        state = dict(inputs=(values, y_start, restart), active=active)
        systems, u0, tau_period, _ = setup = self._setup(state)
        main = self._main(systems).start(
            systems, u0, jnp.zeros_like(tau_period), tau_period, active
        )
        return dict(state, setup=setup, stage=main)

    def _setup(self, state: dict):
        """`(systems, u0, tau_period, mesh_period)` of the batch: those the state holds
        (`start` in the same program), else computed again from the inputs (a stage in a
        program of its own, which then sees the same operations as one program does)."""
        if "setup" in state:
            return state["setup"]
        base, parameters, y0, has_y0 = self.base, self.parameters, self.y0, self.has_y0

        def setup(v, ys, rs):
            model = set_parameters(base, parameters, v)
            system = model.nondimensional()
            u0 = system.to_nondimensional(_start_state(model, ys, rs, y0, has_y0))
            return system, u0, system.time_scale * model.mesh_period, model.mesh_period

        return jax.vmap(setup)(*state["inputs"])

    def advance(self, state: dict, budget=None, *, tangent: bool | None = None) -> dict:
        """`state` with the running integration (`tangent`: the tangent one; default: the
        one `switch` has reached, as the state's keys tell) advanced to its end, or by at
        most `budget` steps."""
        tangent = "main" in state if tangent is None else tangent
        if tangent and not self._has_tangent:
            return state
        loop = (self._tangent if tangent else self._main)(state["stage"]["const"]["table"])
        return dict(state, stage=loop.advance(state["stage"], budget))

    def finished(self, state: dict) -> Array:
        """Points whose running integration is done."""
        return QueueLoop.finished(state["stage"])

    def switch(self, state: dict) -> dict:
        """From the end of the integration to the start of the tangent one (kept as
        `main`)."""
        out = dict(state, main=state["stage"])
        if not self._has_tangent:
            return out
        n = self.base.n_states
        systems, _, tau_period, _ = self._setup(state)
        main = self._main(systems).result(state["stage"])
        v0 = jnp.full_like(main.final, 1 / math.sqrt(n))
        ends = (main.transient + self.numerics.kept_periods).astype(tau_period.dtype)
        out["stage"] = self._tangent(systems).start(
            systems,
            jnp.concatenate([main.final, v0], 1),
            ends * tau_period,
            tau_period,
            state["active"],
        )
        return out

    def outputs(self, state: dict):
        """`(outputs, final_states, ok)` of the finished state."""
        base, numerics = self.base, self.numerics
        systems, _, tau_period, mesh_period = self._setup(state)
        K, S = numerics.kept_periods, numerics.samples_per_period
        main = self._main(systems).result(state["main"])
        ok = (main.status == 0) & jnp.all(jnp.isfinite(main.samples), (1, 2))
        n, n_mesh = base.n_states, base.n_meshes
        stats = main.stats  # (point, signal, 5): mean, mean square, max, min, max |x|
        state_scale = jax.vmap(lambda s: s._state_scale(jnp.zeros(n)))(systems)
        final_state = main.final * state_scale
        length = systems.length_scale[:, None]
        force_scale = systems.force_scale[:, None]
        si = jnp.concatenate(
            [state_scale, jnp.repeat(length, n_mesh, 1), jnp.repeat(force_scale, n_mesh, 1)], 1
        )  # (point, states + 2 meshes)
        samples = main.samples * si[:, None, :]
        dte_rows, force_rows = slice(n, n + n_mesh), slice(n + n_mesh, n + 2 * n_mesh)
        dte_orders = None
        if numerics.dte_orders:
            products = stats[:, n + 2 * n_mesh :, 0] * (K * S + 1) / (K * S)  # means over K S
            products = products.reshape(-1, 2 * len(DTE_ORDERS), n_mesh).swapaxes(0, 1)
            amplitudes = _order_amplitudes(products) * length[None]  # (order, point, mesh)
            dte_orders = _per_mesh(base, amplitudes.swapaxes(0, 1))
        sampled = {}
        for name in numerics.outputs:
            if name == "dte":
                sampled[name] = _per_mesh(base, samples[:, :, dte_rows])
            elif name == "mesh_force":
                sampled[name] = _per_mesh(base, samples[:, :, force_rows])
            else:
                sampled[name] = samples[:, :, base.state_names().index(name)]
        period = period_of_samples(
            main.samples[:, :, :n],
            stats[:, :n, 2] - stats[:, :n, 3],
            tolerance=numerics.period_tolerance,
            max_period=numerics.max_period,
        )
        period = _no_period_unless_periodic_forcing(base, period)

        def signal(rows, unit):
            """`SignalStats` of the rows (point, mesh) in SI, the pair's mesh axis dropped."""
            mean = stats[:, rows, 0]
            rms = jnp.sqrt(jnp.maximum(stats[:, rows, 1] - mean**2, 0.0))
            peak_to_peak = stats[:, rows, 2] - stats[:, rows, 3]
            out = SignalStats(
                mean * unit, rms * unit, stats[:, rows, 4] * unit, peak_to_peak * unit
            )
            return _per_mesh(base, out)

        if self._has_tangent:
            tangent = self._tangent(systems).result(state["stage"])
            per_period = log_growth_slope(tangent.samples[:, numerics.lyapunov_transient :])
            per_period = jnp.where(tangent.status == 0, per_period, jnp.nan)
        else:
            per_period = jnp.full_like(tau_period, jnp.nan)
        out = jax.vmap(functools.partial(_point_outputs, numerics))(
            ok=ok,
            sampled=sampled,
            period=period,
            per_period=per_period,
            mesh_period=mesh_period,
            dte=signal(dte_rows, length),
            dte_orders=dte_orders,
            mesh_force=signal(force_rows, force_scale),
            status=main.status,
            num_steps=main.steps,
            final_state=final_state,
            transient=main.transient,
        )
        return out, final_state, ok


def _block(base, parameters, numerics, values, restart, active, carry, carry_ok, y0, has_y0):
    """`steps` sweep steps over `lanes` lanes: `values (steps, lanes, p)`, `restart (steps,
    lanes)`, carried state `(lanes, 10)`. A lane restarts where told to and after a failed
    point (its state is not worth carrying). The queue engine leaves out the points that
    are not `active (steps, lanes)`; the vmap engine integrates every lane."""

    solve = lambda v, ys, rs, act: numerics.engine.solve_lanes(
        base, parameters, numerics, v, ys, rs, act, y0, has_y0
    )

    def step(state, xs):
        y, ok = state
        v, rs, act = xs
        out, final, good = solve(v, y, rs | ~ok, act)
        return (final, good), out

    xs = (values, restart, active)
    (carry, carry_ok), outs = jax.lax.scan(step, (carry, carry_ok), xs)
    return outs, carry, carry_ok


@eqx.filter_jit
def _run_chunk(
    base, parameters, numerics, n_devices, values, restart, active, carry, carry_ok, y0, has_y0
):
    TRACE_COUNT[0] += 1
    # the traced numbers enter `shard_map` as arguments, the static ones stay Python values
    traced, static = eqx.partition(numerics, eqx.is_array)
    body = lambda b, n, v, r, a, c, ck, y, h: _block(
        b, parameters, eqx.combine(n, static), v, r, a, c, ck, y, h
    )
    if n_devices > 1:
        from jax.sharding import Mesh, PartitionSpec as P

        mesh = Mesh(np.asarray(jax.local_devices()[:n_devices]), ("x",))
        body = jax.shard_map(
            body,
            mesh=mesh,
            in_specs=(P(), P(), *[P(None, "x")] * 3, P("x"), P("x"), P(), P()),
            out_specs=(P(None, "x"), P("x"), P("x")),
            check_vma=False,
        )
    return body(base, traced, values, restart, active, carry, carry_ok, y0, has_y0)


@eqx.filter_jit
def _run_stage(stage: str, base, parameters, numerics, n_devices, args):
    """One stage of `_QueueStages` over the lanes of an independent chunk, sharded over the
    devices as `_run_chunk` is: `"start"` (`args`: values `(lanes, p)`, restart, active,
    carry, carry_ok, y0, has_y0), `"advance"` (state, budget), `"switch"` (state) or
    `"outputs"` (state). The state between stages has a leading device axis; the outputs
    are per lane."""

    traced, static = eqx.partition(numerics, eqx.is_array)  # as in `_run_chunk`

    def body(b, n, *a):
        n = eqx.combine(n, static)
        stages = _QueueStages(b, parameters, n, *(a[5:] if stage == "start" else (0, 0)))
        local = lambda tree: jax.tree_util.tree_map(lambda x: x[0], tree)
        shared = lambda state: jax.tree_util.tree_map(
            lambda x: x[None], {k: v for k, v in state.items() if k != "setup"}
        )
        if stage == "start":
            values, restart, active, carry, carry_ok = a[:5]
            return shared(stages.start(values, carry, restart | ~carry_ok, active))
        if stage == "advance":
            return shared(stages.advance(local(a[0]), a[1]))
        if stage == "switch":
            return shared(stages.switch(local(a[0])))
        return stages.outputs(local(a[0]))

    if n_devices > 1:
        from jax.sharding import Mesh, PartitionSpec as P

        in_specs = {
            "start": (P(), P(), *[P("x")] * 5, P(), P()),
            "advance": (P(), P(), P("x"), P()),
        }.get(stage, (P(), P(), P("x")))
        body = jax.shard_map(
            body,
            mesh=Mesh(np.asarray(jax.local_devices()[:n_devices]), ("x",)),
            in_specs=in_specs,
            out_specs=P("x"),
            check_vma=False,
        )
    return body(base, traced, *args)


def _run_chunk_in_segments(
    base,
    parameters,
    numerics,
    n_devices,
    values,
    restart,
    active,
    carry,
    carry_ok,
    y0,
    has_y0,
    *,
    budget: int,
    report: Callable[[float], None],
):
    """`_run_chunk` for an independent chunk on the queue engine (`values (1, lanes, p)`),
    its queues advanced `budget` steps a call, with `report(fraction)` of the chunk's work
    done after each call (the integration counts `(T + K) / (T + K + 2 L)` of a point,
    the Lyapunov exponent's tangent integration, twice the states over `L` periods, the
    rest). The same values as `_run_chunk`: each stage does what `_solve_points_queue`
    does in one program, and a step budget only decides where the loop pauses."""
    head = (base, parameters, numerics, n_devices)
    state = _run_stage(
        "start", *head, (values[0], restart[0], active[0], carry, carry_ok, y0, has_y0)
    )
    n_active = int(np.sum(np.asarray(active[0])))
    n_lyap = numerics.lyapunov_transient + numerics.lyapunov_periods
    main = numerics.transient_periods + numerics.kept_periods
    share = float(main / (main + 2 * n_lyap)) if numerics.lyapunov_periods > 0 else 1.0
    budget = jnp.asarray(budget, jnp.int32)
    for phase, (weight, offset) in enumerate(((share, 0.0), (1.0 - share, share))):
        if phase == 1:
            if numerics.lyapunov_periods == 0:
                break
            state = _run_stage("switch", *head, (state,))
        while True:
            state = _run_stage("advance", *head, (state, budget))
            stage = state["stage"]["carry"]
            done = int(np.sum(np.asarray(stage["next"]) - stage["point"].shape[1]))
            report(offset + weight * min(done, n_active) / n_active)
            if done >= n_active:
                break
    outs, carry, carry_ok = _run_stage("outputs", *head, (state,))
    return jax.tree_util.tree_map(lambda x: x[None], outs), carry, carry_ok
