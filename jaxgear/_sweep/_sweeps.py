"""Parameter sweeps of the helical-pair model: bifurcation diagrams and 2-D maps.

One entry point, `sweep`, varies one model parameter (or a grid of two) and returns an
`xarray.Dataset` with, per point, the stroboscopic Poincare samples of the chosen outputs,
the motion class and period, the largest Lyapunov exponent, the mean, RMS, peak-to-peak
and largest absolute value of the dynamic transmission error and mesh force, and the solver
status.

How the work is laid out. Every sweep is a *plan*: a table `plan[chunk, step, lane]` of
point indices. Lanes run side by side (`jax.vmap`, and `jax.shard_map` over the local
devices); steps run one after another inside the compiled chunk (`lax.scan`), each lane
carrying its final state to its next step. Independent sweeps have one step per chunk and
every lane restarts from its initial state; continuation sweeps have one lane per *chain*
(a segment of the range, run up or down, with a few warm-up points before the segment so
that it arrives on a continued branch) and many steps per chunk. A chunk has a fixed shape,
so the whole sweep, and any later sweep of the same shape with other values, compiles once.
Finished chunks go to an optional `SweepStore` (see `jaxgear._sweep._store`), which makes
sweeps resumable and lets several hosts share one sweep.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import Any, Literal

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._analysis._response import (
    CHAOS_THRESHOLD,
    MAX_PERIOD,
    SignalStats,
    log_growth_slope,
    mesh_deflection_and_force,
    period_of_samples,
    poincare_period,
    signal_stats,
)
from .._dynamics._model import AbstractGearModel
from .._solve._queue import QueueLoop, tableau_of
from .._solve._simulate import (
    DEFAULT_SOLVER,
    DEFAULT_STEPSIZE_CONTROLLER,
    STEPS_PER_PERIOD_LIMIT,
    landing_on_jumps,
    simulate,
)


@dataclasses.dataclass(frozen=True)
class Queue:
    """The work-queue engine (`jaxgear._solve._queue`): each device steps a pool of `lanes` points
    at a time, state-major, and a lane that finishes takes the next point, longest first."""

    lanes: int = 32

    name = "queue"


@dataclasses.dataclass(frozen=True)
class Diffrax:
    """`jax.vmap` of `diffrax.diffeqsolve` over each chunk (every lane steps until the
    slowest point of the chunk finishes)."""

    name = "diffrax"


Engine = Queue | Diffrax
Mode = Literal["independent", "continuation"]
Direction = Literal["up", "down", "both"]

(
    MOTION_FAILED,
    MOTION_PERIODIC,
    MOTION_QUASI_PERIODIC,
    MOTION_CHAOTIC,
    MOTION_APERIODIC,
    MOTION_UNSETTLED,
) = range(6)
MOTION_NAMES = ("failed", "periodic", "quasi-periodic", "chaotic", "aperiodic", "unsettled")

"""Motion codes of the `motion` variable (CF `flag_values` / `flag_meanings`):
0 the solver failed, 1 period-n (see `period`), 2 quasi-periodic (aperiodic, Lyapunov
exponent at most `CHAOS_THRESHOLD` per mesh period), 3 chaotic, 4 aperiodic but not
classified (Lyapunov exponent not computed)."""

DERIVED_OUTPUTS = {"dte": "m", "mesh_force": "N"}

DTE_ORDERS = (1, 2, 3)
"""Mesh orders whose DTE amplitude a sweep point reports with `dte_orders=True`
(`dte_order_1`, ...): the amplitude of the DTE's Fourier component at that multiple of the
mesh frequency over the kept window (of each mesh at its own frequency, for a train)."""


def _order_products(delta: Array, phase: Array) -> Array:
    """`delta * cos(2 pi k phase)` and `delta * sin(...)` for the orders `DTE_ORDERS`:
    shape `(2 * order, *delta.shape)`, whose means over a window give the Fourier
    components (`phase` in cycles)."""
    k = jnp.asarray(DTE_ORDERS, delta.dtype).reshape((-1,) + (1,) * delta.ndim)
    angle = 2 * jnp.pi * k * phase[None]
    return jnp.concatenate([delta[None] * jnp.cos(angle), delta[None] * jnp.sin(angle)])


def _order_amplitudes(means: Array) -> Array:
    """Amplitudes `2 |c_k|` from the window means of `_order_products` (first axis `2 *
    order`, then the order axis)."""
    n = len(DTE_ORDERS)
    return 2 * jnp.hypot(means[:n], means[n:])


"""Derived quantities that may be sampled on the Poincare section besides the states:
the dynamic transmission error (mesh deflection along the normal in the plane of
action) and the dynamic mesh force."""


def parse_parameter(model, name: str):
    """Check and parse a parameter name against `model` (`model.parameter(name)`: a pair's
    field names, a train's paths, a planetary stage's fields).

    **Raises:** `ValueError` naming an unknown parameter, a bad index, or a field that is
    not set on `model`.
    """
    return model.parameter(name)


# ----------------------------------------------------------------------------------------
# The compiled chunk: many lanes side by side, several steps one after another
# ----------------------------------------------------------------------------------------


class _Numerics(eqx.Module):
    """Options of the per-point computation. The static ones are part of the jit key; the
    other four (transient periods, step limit, period tolerance, chaos threshold) are too
    while they are Python numbers (as the vmap engine needs them), and are traced once
    `traced` has made them arrays (the queue engine)."""

    transient_periods: int | Array
    kept_periods: int = eqx.field(static=True)
    samples_per_period: int = eqx.field(static=True)
    outputs: tuple[str, ...] = eqx.field(static=True)
    lyapunov_periods: int = eqx.field(static=True)
    lyapunov_transient: int = eqx.field(static=True)
    max_period: int = eqx.field(static=True)
    period_tolerance: float | Array
    chaos_threshold: float | Array
    max_steps: int | Array
    solver: Any = eqx.field(static=True)
    stepsize_controller: Any = eqx.field(static=True)
    engine: str = eqx.field(static=True, default="queue")
    lanes: int = eqx.field(static=True, default=32)
    # also the DTE amplitudes at the mesh orders `DTE_ORDERS`
    dte_orders: bool = eqx.field(static=True, default=False)

    def traced(self) -> _Numerics:
        """The numerics as the compiled chunk takes them: on the queue engine, the numbers
        that size no array are arrays, so that sweeps differing only in them share one
        compiled program (the vmap engine's `simulate` needs them static)."""
        if self.engine != "queue":
            return self
        return dataclasses.replace(
            self,
            transient_periods=jnp.asarray(self.transient_periods, jnp.int32),
            max_steps=jnp.asarray(self.max_steps, jnp.int32),
            period_tolerance=jnp.asarray(self.period_tolerance, jnp.float64),
            chaos_threshold=jnp.asarray(self.chaos_threshold, jnp.float64),
        )


TRACE_COUNT = [0]
"""Number of times the chunk function has been traced (tests check that a second sweep of
the same shape does not retrace)."""


def _lyapunov(model, system, u0, tau0, period, numerics: _Numerics):
    """Largest Lyapunov exponent (per unit tau) by Benettin's method with `jax.jvp`, from
    `u0` at `tau0`, renormalised once per mesh period; `throw=False` so a failure only
    marks the point. Returns `(exponent, successful)`."""

    def augmented(t, state, args):
        u, v = state
        return jax.jvp(lambda z: system(t, z, None), (u,), (v,))

    term = diffrax.ODETerm(augmented)
    v0 = jnp.ones_like(u0) / math.sqrt(u0.shape[-1])
    per_period = max(
        numerics.max_steps // max(numerics.transient_periods + numerics.kept_periods, 1), 1
    )

    horizon = numerics.transient_periods + numerics.kept_periods
    horizon += numerics.lyapunov_transient + numerics.lyapunov_periods
    controller = landing_on_jumps(model, system, horizon, numerics.stepsize_controller)

    def step(carry, k):
        u, v, ok = carry
        start = tau0 + k * period
        sol = diffrax.diffeqsolve(
            term,
            numerics.solver,
            t0=start,
            t1=start + period,
            dt0=period / 64,
            y0=(u, v),
            stepsize_controller=controller,
            max_steps=per_period,
            throw=False,
        )
        u1, v1 = (x[-1] for x in sol.ys)
        growth = jnp.linalg.norm(v1)
        good = sol.result == diffrax.RESULTS.successful
        growth = jnp.where(good & (growth > 0), growth, 1.0)
        return (u1, v1 / growth, ok & good), jnp.log(growth)

    total = numerics.lyapunov_transient + numerics.lyapunov_periods
    ks = jnp.arange(total, dtype=u0.dtype)
    (_, _, ok), logs = jax.lax.scan(step, (u0, v0, jnp.asarray(True)), ks)
    exponent = log_growth_slope(logs[numerics.lyapunov_transient :]) / period
    return exponent, ok


def _solve_point(base, parameters, numerics: _Numerics, values, y_start, restart, y0, has_y0):
    """One sweep point: set the parameters, integrate from the carried state (or restart
    from `y0` / the static equilibrium), analyse. Returns `(outputs, final_state, ok)`."""
    model = set_parameters(base, parameters, values)
    r = simulate(
        model,
        _start_state(model, y_start, restart, y0, has_y0),
        transient_periods=numerics.transient_periods,
        kept_periods=numerics.kept_periods,
        samples_per_period=numerics.samples_per_period,
        solver=numerics.solver,
        stepsize_controller=numerics.stepsize_controller,
        max_steps=numerics.max_steps,
        throw=False,
    )
    ok = r.successful & jnp.all(jnp.isfinite(r.ys))
    delta, force = (_mesh_first(model, x) for x in mesh_deflection_and_force(r))  # (mesh, time)
    dte_orders = None
    if numerics.dte_orders:
        frequency = jnp.reshape(model.mesh_frequencies, (-1, 1))
        window = slice(0, numerics.kept_periods * numerics.samples_per_period)  # end excluded
        products = _order_products(delta[:, window], frequency * r.ts[window][None])
        dte_orders = _per_mesh(model, _order_amplitudes(jnp.mean(products, -1)))
    stride = slice(
        0, numerics.kept_periods * numerics.samples_per_period, numerics.samples_per_period
    )
    sampled = {}
    for name in numerics.outputs:
        if name == "dte":
            sampled[name] = _per_mesh(model, delta[:, stride].T)
        elif name == "mesh_force":
            sampled[name] = _per_mesh(model, force[:, stride].T)
        else:
            sampled[name] = r.poincare_ys[:, model.state_names().index(name)]
    period = poincare_period(r, tolerance=numerics.period_tolerance, max_period=numerics.max_period)
    period = _no_period_unless_periodic_forcing(model, period)
    system = r.model.nondimensional()
    tau_period = system.time_scale * r.mesh_period
    if numerics.lyapunov_periods > 0:
        tau_end = r.ts[-1] * system.time_scale
        exponent, lyap_ok = _lyapunov(
            r.model, system, system.to_nondimensional(r.final_state), tau_end, tau_period, numerics
        )
        per_period = jnp.where(lyap_ok, exponent * tau_period, jnp.nan)
    else:
        per_period = jnp.full_like(tau_period, jnp.nan)
    out = _point_outputs(
        numerics,
        ok=ok,
        sampled=sampled,
        period=period,
        per_period=per_period,
        mesh_period=r.mesh_period,
        dte=_per_mesh(model, signal_stats(delta)),
        dte_orders=dte_orders,
        mesh_force=_per_mesh(model, signal_stats(force)),
        status=r.result._value,
        num_steps=r.num_steps,
        final_state=r.final_state,
    )
    return out, r.final_state, ok


def _no_period_unless_periodic_forcing(model, period: Array) -> Array:
    """A train whose forcing is not periodic at its section (`Excitation.periodic` false)
    has no period-n motion there: its points are classified as aperiodic."""
    if not model.forcing_periodic:
        return jnp.zeros_like(period)
    return period


def _mesh_first(model, x: Array) -> Array:
    """A mesh signal with the mesh axis first: `(time,)` of a pair (a model that does not
    report per mesh) -> `(1, time)`; `(time, mesh)` -> `(mesh, time)`."""
    return x.T if model.reports_per_mesh else x[None]


def _per_mesh(model, x):
    """Per-mesh values (mesh axis last) as the dataset holds them: a model that reports per
    mesh keeps its mesh axis; a pair's single mesh is dropped (its variables stay one value a
    point)."""
    if model.reports_per_mesh:
        return x
    return jax.tree_util.tree_map(lambda a: a[..., 0], x)


def _point_outputs(
    numerics,
    *,
    ok,
    sampled,
    period,
    per_period,
    mesh_period,
    dte,
    mesh_force,
    status,
    num_steps,
    final_state,
    dte_orders=None,
):
    """The result variables of one sweep point (`ok` false: NaN and motion code 0);
    `dte_orders` (order axis first) adds `dte_order_1`, ... when given."""
    if numerics.lyapunov_periods > 0:
        aperiodic = jnp.where(
            per_period > numerics.chaos_threshold,
            MOTION_CHAOTIC,
            jnp.where(
                per_period < -numerics.chaos_threshold, MOTION_UNSETTLED, MOTION_QUASI_PERIODIC
            ),
        )
    else:
        aperiodic = jnp.asarray(MOTION_APERIODIC)
    motion = jnp.where(period > 0, MOTION_PERIODIC, aperiodic)
    motion = jnp.where(ok, motion, MOTION_FAILED).astype(jnp.int8)
    nan = jnp.asarray(jnp.nan, dte.mean.dtype)
    out = {
        **{f"poincare_{k}": jnp.where(ok, v, nan) for k, v in sampled.items()},
        "motion": motion,
        "period": jnp.where(ok, period, 0).astype(jnp.int32),
        "lyapunov": per_period / mesh_period,
        "lyapunov_per_period": per_period,
        "dte_mean": dte.mean,
        "dte_rms": dte.rms,
        "dte_peak_to_peak": dte.peak_to_peak,
        "dte_max_abs": dte.max_abs,
        "mesh_force_mean": mesh_force.mean,
        "mesh_force_rms": mesh_force.rms,
        "mesh_force_peak_to_peak": mesh_force.peak_to_peak,
        "mesh_force_max_abs": mesh_force.max_abs,
        "status": jnp.asarray(status).astype(jnp.int32),
        "num_steps": jnp.asarray(num_steps).astype(jnp.int64),
        "final_state": final_state,
    }
    if dte_orders is not None:
        out.update({f"dte_order_{k}": dte_orders[i] for i, k in enumerate(DTE_ORDERS)})
    for key in (
        "lyapunov",
        "lyapunov_per_period",
        "dte_mean",
        "dte_rms",
        "dte_peak_to_peak",
        "dte_max_abs",
        *(f"dte_order_{k}" for k in DTE_ORDERS if dte_orders is not None),
        "mesh_force_mean",
        "mesh_force_rms",
        "mesh_force_peak_to_peak",
        "mesh_force_max_abs",
    ):
        out[key] = jnp.where(ok, out[key], nan)
    return out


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
            lanes=self.numerics.lanes,
            next_jump=(lambda p, tau: p.next_jump(tau)) if systems.has_jumps else None,
        )

    def _main(self, systems) -> QueueLoop:
        numerics = self.numerics
        T, K, S = numerics.transient_periods, numerics.kept_periods, numerics.samples_per_period
        section = self.base.mesh_periods_per_section  # (input) mesh periods a section

        def observe(p, tau, u):
            delta, force = p.mesh(tau, u)  # (lane,) for a pair, (mesh, lane) otherwise
            rows = (-1, *tau.shape)
            delta = delta.reshape(rows)
            values = jnp.concatenate([u, delta, force.reshape(rows)])
            if not numerics.dte_orders:
                return values, values
            rate = p.mesh_rates  # (mesh, lane) mesh cycles per unit tau
            # the queue samples the kept window with both ends; the Fourier sums leave out
            # the end (the start's phase again), so they cover whole periods exactly
            sample = jnp.round(tau * rate[0] * S / section)
            inside = sample < jnp.asarray((T + K) * S, sample.dtype) - 0.5
            products = jnp.where(inside, _order_products(delta, rate * tau[None]), 0.0)
            return jnp.concatenate([values, products.reshape(rows)]), values

        return QueueLoop(
            _vector_field,
            transient=T,
            kept=K,
            samples_per_period=S,
            observe=observe,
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
        final = self._main(systems).result(state["stage"]).final
        T, K = self.numerics.transient_periods, self.numerics.kept_periods
        v0 = jnp.full_like(final, 1 / math.sqrt(n))
        out["stage"] = self._tangent(systems).start(
            systems,
            jnp.concatenate([final, v0], 1),
            jnp.asarray(T + K, tau_period.dtype) * tau_period,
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
        )
        return out, final_state, ok


def _check_values(model, parameter, values) -> None:
    """Refuse swept values the model does not admit, naming the parameter
    (`parameter.check`: for a pair, the geometry checks of a pair or gear field, then the
    model's), at the extremes of the range (the checks are bounds), after refusing values
    that are not finite. Checked here, on the host, so that the compiled sweep holds no
    callbacks and its compilation can be cached."""
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise ValueError(
            f"values of {parameter.name!r} must be finite, got {values[bad[0]]} at index {bad[0]}"
        )
    for value in sorted({float(np.min(values)), float(np.max(values))}):
        try:
            parameter.check(model, value)
        except ValueError as error:
            raise ValueError(f"{parameter.name} = {value:g}: {error}") from None


def _start_state(model, y_start, restart, y0, has_y0):
    """The SI state a point starts from: the carried `y_start`, or on a restart `y0` if
    given, else the static equilibrium of `model`."""
    initial = jnp.where(has_y0, y0, model.static_equilibrium())
    return jnp.where(restart, initial, y_start)


def set_parameters(model, parameters, values):
    """`model` with the parsed `parameters` (`parse_parameter`) set to `values (p,)`
    (`model.with_parameters`: a stiffness that derives from the geometry is rebuilt once,
    after all of them are set)."""
    return model.with_parameters(parameters, values)


def _block(base, parameters, numerics, values, restart, active, carry, carry_ok, y0, has_y0):
    """`steps` sweep steps over `lanes` lanes: `values (steps, lanes, p)`, `restart (steps,
    lanes)`, carried state `(lanes, 10)`. A lane restarts where told to and after a failed
    point (its state is not worth carrying). The queue engine leaves out the points that
    are not `active (steps, lanes)`; the vmap engine integrates every lane."""

    if numerics.engine == "queue":
        solve = lambda v, ys, rs, act: _solve_points_queue(
            base, parameters, numerics, v, ys, rs, act, y0, has_y0
        )
    else:
        point = lambda vv, ys, rr: _solve_point(base, parameters, numerics, vv, ys, rr, y0, has_y0)
        solve = lambda v, ys, rs, act: jax.vmap(point)(v, ys, rs)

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


# ----------------------------------------------------------------------------------------
# Plans
# ----------------------------------------------------------------------------------------


@dataclasses.dataclass
class _Plan:
    """`index[chunk, step, lane]`: flat point index (into the grid), `keep` whether that
    evaluation is a result (not padding or warm-up), `restart` whether the lane starts
    afresh, `route[lane]`: the position of the lane's direction in the sweep's directions
    (`[up]`, `[down]` or `[up, down]`; 0 for independent points)."""

    index: np.ndarray
    keep: np.ndarray
    restart: np.ndarray
    route: np.ndarray
    continued: bool  # carry states from one chunk to the next

    @property
    def n_chunks(self) -> int:
        return self.index.shape[0]


def _round_up(n: int, m: int) -> int:
    return -(-n // m) * m


def _independent_plan(
    n_points: int, chunk_size: int, n_devices: int, *, rounded: bool = False
) -> _Plan:
    """Chunks of equal size; within a chunk, device `d` (a contiguous block of lanes under
    `shard_map`) takes points `d, d + n_devices, ...`, so each device gets a like share of
    slow and fast points. `rounded` (for the queue engine, which leaves the padding out):
    the points of a chunk rounded up to a power of two, but not past `chunk_size`, so that
    sweeps of other sizes share one compiled chunk."""
    n_chunks = -(-n_points // max(1, min(chunk_size, n_points)))
    lanes = -(-n_points // n_chunks)
    if rounded:
        lanes = min(1 << (lanes - 1).bit_length(), chunk_size)  # lanes <= chunk_size
        n_chunks = -(-n_points // lanes)
    lanes = _round_up(lanes, n_devices)
    flat = np.arange(n_chunks * lanes).reshape(n_chunks, lanes // n_devices, n_devices)
    flat = np.swapaxes(flat, 1, 2).reshape(n_chunks, 1, lanes)
    keep = flat < n_points
    index = np.minimum(flat, n_points - 1)
    return _Plan(
        index=index,
        keep=keep,
        restart=np.ones_like(index, dtype=bool),
        route=np.zeros(lanes, dtype=np.int64),
        continued=False,
    )


def _continuation_plan(
    n1: int,
    n2: int,
    directions: Sequence[int],
    chains: int,
    overlap: int,
    chunk_steps: int,
    n_devices: int,
) -> _Plan:
    """Chains along the first parameter, one set per value of the second and per
    direction. Each chain covers a contiguous segment and starts `overlap` points before
    it (warm-up points, not kept), continuing from a fresh start at its first point."""
    chains = max(1, min(chains, n1))
    length = -(-n1 // chains)
    chains = -(-n1 // length)
    overlap = max(0, min(overlap, n1 - length))
    sequences, keeps, routes = [], [], []
    for route, d in enumerate(directions):
        order = np.arange(n1) if d == 0 else np.arange(n1)[::-1]
        for i2 in range(n2):
            for c in range(chains):
                lo, hi = c * length, min((c + 1) * length, n1)
                pos = np.arange(lo - overlap, lo + length)
                keep = (pos >= lo) & (pos < hi)
                pos = np.clip(pos, 0, n1 - 1)
                sequences.append(order[pos] * n2 + i2)
                keeps.append(keep)
                routes.append(route)
    lanes = _round_up(len(sequences), n_devices)
    while len(sequences) < lanes:  # padding lanes repeat the last one, nothing kept
        sequences.append(sequences[-1])
        keeps.append(np.zeros_like(keeps[-1]))
        routes.append(routes[-1])
    seq = np.stack(sequences, 1)  # (steps, lanes)
    keep = np.stack(keeps, 1)
    steps = seq.shape[0]
    chunk_steps = max(1, min(chunk_steps, steps))
    total = _round_up(steps, chunk_steps)
    pad = total - steps  # padding steps repeat the last point, nothing kept
    seq = np.concatenate([seq, np.repeat(seq[-1:], pad, 0)])
    keep = np.concatenate([keep, np.zeros((pad, lanes), bool)])
    restart = np.zeros_like(keep)
    restart[0] = True
    n_chunks = total // chunk_steps
    shape = (n_chunks, chunk_steps, lanes)
    return _Plan(
        seq.reshape(shape), keep.reshape(shape), restart.reshape(shape), np.asarray(routes), True
    )


# ----------------------------------------------------------------------------------------
# Progress
# ----------------------------------------------------------------------------------------


class Progress:
    """A progress bar of the points done on `stream` (stderr by default), with the rate,
    the time taken and the time left (`rich.progress`; on a stream that is not a terminal,
    one line when it closes)."""

    def __init__(self, total: int, *, done: int = 0, stream=None, label: str = "sweep"):
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress as Bar,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        resumed = f" ({done} from store)" if done else ""
        self._bar = Bar(
            TextColumn(f"{label}{resumed}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("points, {task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
            console=Console(file=sys.stderr if stream is None else stream),
        )
        self._task = self._bar.add_task(label, total=total, completed=done, rate="")
        self._bar.start()

    def update(self, n: int) -> None:
        """`n` more points done."""
        self._bar.advance(self._task, n)
        speed = self._bar.tasks[0].speed
        self._bar.update(self._task, rate=f"{speed:.3g} points/s" if speed else "")

    def close(self) -> None:
        self._bar.stop()


# ----------------------------------------------------------------------------------------
# Spec, hashes and the entry point
# ----------------------------------------------------------------------------------------


def model_fingerprint(model: AbstractGearModel) -> str:
    """A SHA-256 of every leaf (dtype, shape, bytes) and static field of `model`: two
    models with equal fingerprints give equal sweeps."""
    h = hashlib.sha256()
    leaves, treedef = jax.tree_util.tree_flatten(model)
    h.update(str(treedef).encode())
    for leaf in leaves:
        a = np.asarray(leaf)
        h.update(f"{a.dtype}{a.shape}".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def model_attributes(model) -> dict[str, Any]:
    """Every parameter of `model` as netCDF-storable attributes (`model.<path>`, SI)."""
    attrs: dict[str, Any] = {}
    flat, _ = jax.tree_util.tree_flatten_with_path(model)
    for path, leaf in flat:
        key = "model" + "".join(
            f".{p.name}" if hasattr(p, "name") else f"[{getattr(p, 'idx', p)}]" for p in path
        )
        a = np.asarray(leaf)
        attrs[key] = a.item() if a.ndim == 0 else a.reshape(-1)
    attrs.update(model.dataset_attributes())
    return attrs


def _describe(obj) -> str:
    """A stable text of a diffrax solver or controller for the spec."""
    if isinstance(obj, diffrax.PIDController):
        return (
            f"PIDController(rtol={obj.rtol!r}, atol={obj.atol!r}, pcoeff={obj.pcoeff!r}, "
            f"icoeff={obj.icoeff!r}, dcoeff={obj.dcoeff!r})"
        )
    return type(obj).__name__


def _version() -> str:
    from ._store import jaxgear_version

    return jaxgear_version()


def sweep(
    model: AbstractGearModel,
    parameter: str,
    values: ArrayLike,
    *,
    grid: tuple[str, ArrayLike] | None = None,
    mode: Mode = "independent",
    direction: Direction = "up",
    y0: Float[Array, " state"] | None = None,
    outputs: Sequence[str] | None = None,
    dte_orders: bool = False,
    transient_periods: int = 400,
    kept_periods: int = 200,
    samples_per_period: int = 16,
    lyapunov_periods: int = 50,
    lyapunov_transient: int = 10,
    max_period: int | None = None,
    period_tolerance: float = 1e-3,
    chaos_threshold: float = CHAOS_THRESHOLD,
    chunk_size: int | None = None,
    chains: int | None = None,
    overlap: int = 3,
    chunk_steps: int = 4,
    devices: int | None = None,
    solver: diffrax.AbstractSolver = DEFAULT_SOLVER,
    stepsize_controller: diffrax.AbstractStepSizeController = DEFAULT_STEPSIZE_CONTROLLER,
    max_steps: int | None = None,
    engine: Engine | Literal["queue", "diffrax"] = Queue(),
    lanes: int | None = None,
    store=None,
    progress: bool | Callable[[int, int], None] = False,
    progress_steps: int | None = None,
    process_index: int | None = None,
    process_count: int | None = None,
):
    """Sweep one model parameter (or a grid of two) and analyse the motion at each point.

    **Arguments:**

    - `model`: the model (an `AbstractGearModel`) at the base operating point.
    - `parameter`: name of the swept parameter (see `parameter_names()`): a float field of
      the model (`"speed"` rpm, `"backlash"` m, `"error_amplitude"` m,
      `"mesh_damping_ratio"`, `"torque"` N m, ...), an entry of a vector field
      (`"bearing_stiffness[2]"` N/m), a pair field (`"helix_angle"` rad; the mesh stiffness
      is recomputed per point) or a gear field (`"pinion.mass"` kg).
    - `values`: its values, shape `(n,)`, SI (speed in rpm).
    - `grid`: `(parameter2, values2)` for a 2-D map over both, shape `(n, n2)`.
    - `mode`: `"independent"` (every point from the same initial state, fully parallel) or
      `"continuation"` (each point starts from the final state of its neighbour; runs many
      chains at once, one per segment of the range; along `parameter`, for each value of
      `parameter2`).
    - `direction`: continuation `"up"`, `"down"` or `"both"` (a `direction` dimension).
    - `y0`: initial SI state, shape `(n_states,)`; default the static equilibrium of each point.
    - `outputs`: quantities sampled on the Poincare section: the model's state names
      (`model.state_names()`), `"dte"` (m) and `"mesh_force"` (N). Default: the first
      state (`y1` of a pair, the input body's `y` of a train).
    - `dte_orders`: also report `dte_order_1`, `dte_order_2`, `dte_order_3`, the DTE
      amplitudes at 1, 2 and 3 times the mesh frequency over the kept window (of each mesh
      at its own frequency in a train); off by default, since the queue engine then sums
      six more signals at every step (the benchmark sweep: 2.79 s against 2.10 s).
    - `transient_periods`, `kept_periods`, `samples_per_period`: as in `simulate`.
    - `lyapunov_periods`, `lyapunov_transient`: mesh periods averaged (and first run to
      align the tangent) for the largest Lyapunov exponent, from the end of the kept
      window; 0 skips it (aperiodic points are then code 4, "aperiodic").
    - `max_period`, `period_tolerance`: period detection (`poincare_period`); it needs
      more kept periods than `max_period`. Default `MAX_PERIOD` (32), lowered to
      `kept_periods - 1` with a warning when fewer periods are kept.
    - `chaos_threshold`: exponent per mesh period above which aperiodic is chaotic.
    - `chunk_size`: points per compiled chunk in independent mode (default 256 with the
      queue engine, 32 with diffrax; chunks are balanced and rounded up to a multiple of
      the devices). On the queue engine a chunk's points are rounded up to a power of two
      (but not past `chunk_size`) and the padding is not integrated, so that sweeps of
      other sizes run the same compiled chunk. A chunk is the unit of progress and of
      resuming. `chains`, `overlap`,
      `chunk_steps`: continuation chains per
      direction and row (default: about one per 8 points, at most 32), warm-up points
      before each chain's segment, and steps per chunk.
    - `devices`: local devices to shard each chunk over (default all; `jax.shard_map`).
    - `solver`, `stepsize_controller`, `max_steps`: as in `simulate` (the queue engine
      takes an explicit first-same-as-last Runge-Kutta solver and the `rtol`/`atol` of a
      `PIDController`).
    - `engine`: `Queue(lanes=32)` (default): each device steps a pool of `lanes` points at a
      time, state-major, and a lane that finishes takes the next point, longest first
      (`jaxgear._solve._queue`); `Diffrax()`: `vmap` of `diffrax.diffeqsolve` over the chunk
      (every lane steps until the slowest point finishes). Both give the same results to
      the solver tolerance. The names `"queue"` and `"diffrax"` are shorthands for these
      objects, and `lanes=` for `Queue(lanes=...)`.
    - `store`: a `SweepStore` or a directory path: finished chunks are written there and
      found again when the same sweep is rerun (resume). A store holding another sweep,
      written by another jaxgear version or in use by another process (other than the
      processes of this multi-process run) is refused with `ValueError`.
    - `progress`: `True` for a progress line on stderr, or a callback `(done, total)`,
      called once a chunk is done (and in its store).
    - `progress_steps`: with `progress`, also show it within each chunk, every
      `progress_steps` steps of the queue's lanes (independent sweeps on the queue
      engine; others are shown once a chunk). The chunk's queues then run in several
      compiled calls, which pause where the budget ends and give the same values bit for
      bit; the callback gets `done` as a fraction of points within a chunk (the
      integration counts as `(T + K) / (T + K + 2 L)` of a point for `T + K` periods
      integrated and `L` for the Lyapunov exponent), an integer once the chunk is done.
    - `process_index`, `process_count`: this host's share of the chunks (default
      `jax.process_index()` / `jax.process_count()`, see `jax.distributed.initialize`).
      With several processes a store is required; each process computes chunks
      `process_index::process_count` and the dataset is assembled once all are in the
      store (every process waits for it). Independent mode only.

    **Returns:** an `xarray.Dataset` (see `docs/sweeps.md` for its variables).

    **Raises:** `ValueError` for an unknown parameter or output, values of the wrong shape
    or not finite, values the model refuses, or a store that holds another sweep, was
    written by another version or is in use.
    """
    from ._store import SweepStore

    parameters = [parse_parameter(model, parameter)]
    values1 = np.asarray(values, dtype=np.float64)
    if values1.ndim != 1 or values1.size == 0:
        raise ValueError(
            f"values of {parameter!r} must be a non-empty 1-D array, got shape {values1.shape}"
        )
    axes = [(parameters[0].name, values1)]
    if grid is not None:
        name2, values2 = grid
        parameters.append(parse_parameter(model, name2))
        values2 = np.asarray(values2, dtype=np.float64)
        if values2.ndim != 1 or values2.size == 0:
            raise ValueError(
                f"values of {name2!r} must be a non-empty 1-D array, got shape {values2.shape}"
            )
        if parameters[1].name == parameters[0].name:
            raise ValueError("the two grid parameters must differ")
        axes.append((parameters[1].name, values2))
    for p, (_, v) in zip(parameters, axes, strict=True):
        _check_values(model, p, v)
    outputs = (model.state_names()[0],) if outputs is None else tuple(outputs)
    for name in outputs:
        if name not in model.state_names() and name not in DERIVED_OUTPUTS:
            known = ", ".join((*model.state_names(), *DERIVED_OUTPUTS))
            raise ValueError(f"unknown output {name!r}; outputs: {known}")
    if not outputs:
        raise ValueError("give at least one output")
    if mode not in ("independent", "continuation"):
        raise ValueError(f"mode must be 'independent' or 'continuation', got {mode!r}")
    if direction not in ("up", "down", "both"):
        raise ValueError(f"direction must be 'up', 'down' or 'both', got {direction!r}")
    if transient_periods < 0 or kept_periods < 2 or samples_per_period < 1:
        raise ValueError("need transient_periods >= 0, kept_periods >= 2, samples_per_period >= 1")
    if lyapunov_periods < 0 or lyapunov_transient < 0:
        raise ValueError("lyapunov_periods and lyapunov_transient must be >= 0")
    if isinstance(engine, str):
        if engine not in ("queue", "diffrax"):
            raise ValueError(
                f"engine must be Queue(), Diffrax(), 'queue' or 'diffrax', got {engine!r}"
            )
        engine = Queue(32 if lanes is None else int(lanes)) if engine == "queue" else Diffrax()
    elif not isinstance(engine, (Queue, Diffrax)):
        raise ValueError(f"engine must be Queue(lanes=...) or Diffrax(), got {engine!r}")
    elif lanes is not None:
        if not isinstance(engine, Queue):
            raise ValueError("lanes= is an option of the queue engine, Queue(lanes=...)")
        engine = Queue(int(lanes))
    lanes = engine.lanes if isinstance(engine, Queue) else 32
    engine = engine.name
    if engine == "queue":
        tableau_of(solver)  # refuses a solver the queue engine cannot run
        if not isinstance(stepsize_controller, diffrax.PIDController):
            raise ValueError("the queue engine takes a diffrax.PIDController (its rtol, atol)")
    if chunk_size is None:
        chunk_size = 256 if engine == "queue" else 32
    if chunk_size < 1 or chunk_steps < 1 or overlap < 0 or lanes < 1:
        raise ValueError("need chunk_size >= 1, chunk_steps >= 1, overlap >= 0 and lanes >= 1")
    if progress_steps is not None and (
        not isinstance(progress_steps, (int, np.integer)) or progress_steps < 1
    ):
        raise ValueError(f"progress_steps must be a positive integer, got {progress_steps!r}")
    if max_period is None:
        max_period = min(MAX_PERIOD, kept_periods - 1)
        if max_period < MAX_PERIOD:
            warnings.warn(
                f"kept_periods = {kept_periods}: the motion classifier can look for periods "
                f"of up to {max_period} mesh periods only (not {MAX_PERIOD}); longer ones are "
                "reported as aperiodic",
                UserWarning,
                stacklevel=2,
            )
    elif not 1 <= max_period < kept_periods:
        raise ValueError(
            f"max_period = {max_period}: the motion classifier needs 1 <= max_period < "
            f"kept_periods ({kept_periods})"
        )
    if max_steps is None:  # per mesh period; a train's section period holds several
        per_period = STEPS_PER_PERIOD_LIMIT * model.section_mesh_periods
        max_steps = per_period * (transient_periods + kept_periods)
    n_local = len(jax.local_devices())
    n_devices = n_local if devices is None else int(devices)
    if not 1 <= n_devices <= n_local:
        raise ValueError(f"devices must lie in [1, {n_local}], got {devices}")
    process_index = jax.process_index() if process_index is None else int(process_index)
    process_count = jax.process_count() if process_count is None else int(process_count)
    if process_count > 1 and mode != "independent":
        raise ValueError("several processes share independent sweeps only; run continuation on one")
    if process_count > 1 and store is None:
        raise ValueError("several processes need a shared store (store=DIRECTORY)")

    n1 = values1.size
    n2 = axes[1][1].size if grid is not None else 1
    grid_values = np.stack(np.meshgrid(*[v for _, v in axes], indexing="ij"), -1).reshape(
        n1 * n2, -1
    )
    directions = (
        {"up": [0], "down": [1], "both": [0, 1]}[direction] if mode == "continuation" else [0]
    )
    if mode == "independent":
        plan = _independent_plan(n1 * n2, chunk_size, n_devices, rounded=engine == "queue")
    else:
        if chains is None:
            chains = max(1, min(32, n1 // 8))
        plan = _continuation_plan(n1, n2, directions, chains, overlap, chunk_steps, n_devices)

    numerics = _Numerics(
        transient_periods=int(transient_periods),
        kept_periods=int(kept_periods),
        samples_per_period=int(samples_per_period),
        outputs=outputs,
        lyapunov_periods=int(lyapunov_periods),
        lyapunov_transient=int(lyapunov_transient),
        max_period=int(max_period),
        period_tolerance=float(period_tolerance),
        chaos_threshold=float(chaos_threshold),
        max_steps=int(max_steps),
        solver=solver,
        stepsize_controller=stepsize_controller,
        engine=engine,
        lanes=int(lanes),
        dte_orders=bool(dte_orders),
    )
    has_y0 = y0 is not None
    n_states = model.n_states
    y0_array = np.zeros(n_states) if y0 is None else np.asarray(y0, np.float64)
    if y0_array.shape != (n_states,):
        raise ValueError(f"y0 must have shape ({n_states},), got {y0_array.shape}")
    spec = {
        "parameters": [name for name, _ in axes],
        "values": [v.tolist() for _, v in axes],
        "mode": mode,
        "direction": direction if mode == "continuation" else None,
        "outputs": list(outputs),
        "dte_orders": numerics.dte_orders,
        "transient_periods": numerics.transient_periods,
        "kept_periods": numerics.kept_periods,
        "samples_per_period": numerics.samples_per_period,
        "lyapunov_periods": numerics.lyapunov_periods,
        "lyapunov_transient": numerics.lyapunov_transient,
        "max_period": numerics.max_period,
        "period_tolerance": numerics.period_tolerance,
        "chaos_threshold": numerics.chaos_threshold,
        "max_steps": numerics.max_steps,
        "solver": _describe(solver),
        "stepsize_controller": _describe(stepsize_controller),
        "engine": engine,
        "plan_shape": list(plan.index.shape),
        "plan_hash": hashlib.sha256(plan.index.tobytes() + plan.keep.tobytes()).hexdigest(),
        "y0": y0_array.tolist() if has_y0 else None,
        "model": model_fingerprint(model),
    }
    if store is not None and not isinstance(store, SweepStore):
        store = SweepStore(store)
    if store is not None:
        store.open(spec, process_index=process_index, process_count=process_count)
    try:
        chunks = _compute(
            model,
            parameters,
            numerics,
            n_devices,
            plan,
            grid_values,
            y0_array,
            has_y0,
            store,
            progress,
            process_index,
            process_count,
            progress_steps,
        )
    finally:
        if store is not None:
            store.release()
    return _assemble(model, spec, axes, plan, chunks, directions, numerics)


def _compute(
    model,
    parameters,
    numerics,
    n_devices,
    plan,
    grid_values,
    y0,
    has_y0,
    store,
    progress,
    process_index,
    process_count,
    progress_steps=None,
    initial=None,
):
    """Run (or load) every chunk of `plan`; returns the list of chunk result dicts.
    `progress_steps`: see `sweep`. `initial (point, state)`: SI states each point of an
    independent plan starts from (a row of NaN: the start of `y0` / the static
    equilibrium), handed to the lanes as their carried state; `None`: every point starts
    there."""
    lanes = plan.index.shape[2]
    kept_per_chunk = plan.keep.reshape(plan.n_chunks, -1).sum(1)
    total = int(kept_per_chunk.sum())
    mine = [k for k in range(plan.n_chunks) if plan.continued or k % process_count == process_index]
    have = set(store.finished()) if store is not None else set()
    bar = None
    if progress is True:
        bar = Progress(total, done=int(sum(kept_per_chunk[k] for k in have if k < plan.n_chunks)))
    callback = progress if callable(progress) else None
    done = int(sum(kept_per_chunk[k] for k in have if k < plan.n_chunks))
    shown = done  # points shown done, a fraction of the running chunk's included
    segmented = (
        progress_steps is not None
        and numerics.engine == "queue"
        and not plan.continued
        and plan.index.shape[1] == 1
        and (bar is not None or callback is not None)
    )
    results: dict[int, dict[str, np.ndarray]] = {}
    carry = np.zeros((lanes, model.n_states))
    carry_ok = np.zeros(lanes, dtype=bool)
    base = jax.tree_util.tree_map(jnp.asarray, model)
    params = tuple(parameters)
    compiled = numerics.traced()
    try:
        for k in mine:
            if k in have:
                if plan.continued:
                    chunk = store.read(k)
                    results[k] = chunk
                    carry, carry_ok = chunk["_carry"], chunk["_carry_ok"]
                continue
            values = jnp.asarray(grid_values[plan.index[k]])  # (steps, lanes, p)
            restart = plan.restart[k]
            if initial is not None:  # independent points: one step, given lanes carried
                rows = initial[plan.index[k, 0]]
                carry_ok = np.all(np.isfinite(rows), -1)
                carry = np.where(carry_ok[:, None], rows, 0.0)
                restart = restart & ~carry_ok[None]
            restart = jnp.asarray(restart)
            # the padding of an independent chunk is not integrated (queue engine)
            active = jnp.asarray(plan.keep[k] | plan.continued)
            args = (base, params, compiled, n_devices, values, restart, active)
            args += (jnp.asarray(carry),)
            args += (jnp.asarray(carry_ok), jnp.asarray(y0), jnp.asarray(has_y0))
            if segmented:

                def report(fraction, before=done, size=int(kept_per_chunk[k])):
                    nonlocal shown
                    now = before + size * fraction
                    if fraction < 1 and now > shown:
                        if bar is not None:
                            bar.update(now - shown)
                        if callback is not None:
                            callback(now, total)
                        shown = now

                outs, carry_j, carry_ok_j = _run_chunk_in_segments(
                    *args, budget=progress_steps, report=report
                )
            else:
                outs, carry_j, carry_ok_j = _run_chunk(*args)
            chunk = {key: np.asarray(v) for key, v in outs.items()}
            carry, carry_ok = np.asarray(carry_j), np.asarray(carry_ok_j)
            chunk["_carry"], chunk["_carry_ok"] = carry, carry_ok
            if store is not None:
                store.write(k, chunk)
            results[k] = chunk
            done += int(kept_per_chunk[k])
            if bar is not None:
                bar.update(done - shown)
            shown = done
            if callback is not None:
                callback(done, total)
    finally:
        if bar is not None:
            bar.close()
    missing = [k for k in range(plan.n_chunks) if k not in results]
    if missing and store is not None:
        missing = store.wait_for(missing) if process_count > 1 else missing
        for k in missing:
            results[k] = store.read(k)
    return [results[k] for k in range(plan.n_chunks)]


def _assemble(model, spec, axes, plan, chunks, directions, numerics):
    """Scatter the kept evaluations of every chunk into the dataset."""
    import xarray as xr

    n_dir = len(directions)
    shape = tuple(v.size for _, v in axes)
    n_points = int(np.prod(shape))
    keys = [k for k in chunks[0] if not k.startswith("_")]
    stacked = {
        k: np.concatenate([c[k] for c in chunks], 0) for k in keys
    }  # (steps_total, lanes, ...)
    index = plan.index.reshape(-1, plan.index.shape[2])
    keep = plan.keep.reshape(-1, plan.index.shape[2])
    route = np.broadcast_to(plan.route[None, :], index.shape)
    target = (route[keep], index[keep])
    filled = np.zeros((n_dir, n_points), dtype=np.int64)
    np.add.at(filled, target, 1)
    if not np.all(filled == 1):
        raise RuntimeError("internal error: the sweep plan does not cover every point once")
    data = {}
    for k in keys:
        src = stacked[k][keep]
        out = np.zeros((n_dir, n_points) + src.shape[1:], dtype=src.dtype)
        out[target] = src
        data[k] = out.reshape((n_dir,) + shape + src.shape[1:])
    dims = [name for name, _ in axes]
    lead = ["direction"] if spec["mode"] == "continuation" else []
    sel = (slice(None),) if lead else (0,)
    coords: dict[str, Any] = {name: (name, v, {"units": _unit(model, name)}) for name, v in axes}
    coords["poincare_sample"] = ("poincare_sample", np.arange(numerics.kept_periods))
    names = model.state_names()
    coords["state"] = ("state", np.asarray(names))
    train = model.reports_per_mesh  # a mesh axis (a train, a planetary stage)
    if train:
        coords["mesh"] = ("mesh", np.arange(1, model.n_meshes + 1))
    if lead:
        coords["direction"] = ("direction", np.asarray([("up", "down")[d] for d in directions]))
    variables = {}
    units = {
        "lyapunov": "1/s",
        "dte_mean": "m",
        "dte_rms": "m",
        "dte_peak_to_peak": "m",
        "dte_max_abs": "m",
        **{f"dte_order_{k}": "m" for k in DTE_ORDERS},
        "mesh_force_mean": "N",
        "mesh_force_rms": "N",
        "mesh_force_peak_to_peak": "N",
        "mesh_force_max_abs": "N",
    }
    for k in keys:
        arr = data[k][sel]
        extra = []
        if k.startswith("poincare_"):
            extra = ["poincare_sample"]
            name = k[len("poincare_") :]
            unit = DERIVED_OUTPUTS.get(name, "m" if name in names[: len(names) // 2] else "m/s")
            attrs = {"units": unit, "long_name": f"{name} at the stroboscopic Poincare section"}
            if train and name in DERIVED_OUTPUTS:
                extra = ["poincare_sample", "mesh"]
        elif k == "final_state":
            extra = ["state"]
            attrs = {"long_name": "SI state at the end of the kept window"}
        else:
            attrs = {"units": units[k]} if k in units else {}
            if train and k.startswith(("dte_", "mesh_force_")):
                extra = ["mesh"]
        if k == "motion":
            attrs = {
                "flag_values": np.arange(len(MOTION_NAMES), dtype=np.int8),
                "flag_meanings": " ".join(n.replace("-", "_") for n in MOTION_NAMES),
            }
        if k == "status":
            attrs = {"long_name": "diffrax RESULTS code (0 successful)"}
        variables[k] = (lead + dims + extra, arr, attrs)
    attrs = {
        "title": "jaxgear sweep",
        "jaxgear_version": _version(),
        "sweep_spec": json.dumps(spec, sort_keys=True),
        "parameter": spec["parameters"][0],
        "mode": spec["mode"],
        "direction": spec["direction"] or "none",
        "outputs": " ".join(spec["outputs"]),
        "transient_periods": spec["transient_periods"],
        "kept_periods": spec["kept_periods"],
        "chaos_threshold": spec["chaos_threshold"],
        "model_fingerprint": spec["model"],
        **model_attributes(model),
    }
    if len(axes) > 1:
        attrs["parameter2"] = spec["parameters"][1]
    return xr.Dataset(variables, coords=coords, attrs=attrs)


def _unit(model, name: str) -> str:
    return model.parameter(name).unit


def save_sweep(dataset, path) -> None:
    """Write a sweep dataset to netCDF (h5netcdf engine); `load_sweep` reads it back
    unchanged."""
    dataset.to_netcdf(path, engine="h5netcdf")


def load_sweep(path):
    """Read a sweep dataset written by `save_sweep` (loaded into memory)."""
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()
