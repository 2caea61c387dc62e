"""A work-queue Runge-Kutta engine for sweeps: many points through a fixed pool of lanes.

`jax.vmap` of an adaptive `diffrax.diffeqsolve` is one `while_loop` over the whole batch:
every lane keeps stepping (masked) until the slowest point finishes, and the state is laid
out `(lane, state)`. Here a fixed pool of lanes steps together, state-major `(state, lane)`,
and a lane that finishes takes the next point of a queue ordered longest first, so nearly
every step does useful work (docs/sweeps.md). The step is an explicit Runge-Kutta pair with
diffrax's Butcher tableau (Dopri8 by default) and diffrax's integral step-size control
(RMS norm of `err / (atol + rtol max(|y0|, |y1|))`, factor `0.9 r^(-1/order)` kept in
`[1, 10]` after an accepted step and in `[0.2, 0.9]` after a rejected one).

Each point integrates from `tau0` over `transient` mesh periods and then `kept` periods,
with its steps clipped to land exactly on the `samples_per_period` sample times of the kept
window (so nothing is interpolated). At every sample an `observe` function gives signals
whose mean, mean square, maximum, minimum and largest magnitude are accumulated, and on the
stroboscopic samples (once a period) values that are stored. With `tangent=True` the second
half of the state is a tangent vector, renormalised at every stroboscopic sample, and the
logarithm of its growth is stored (for Lyapunov exponents).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int, PyTree

from ._horizon import AbstractTransient, FixedTransient


STATUS_SUCCESSFUL = int(diffrax.RESULTS.successful._value)
STATUS_MAX_STEPS = int(diffrax.RESULTS.max_steps_reached._value)
STATUS_STEP_SIZE = int(diffrax.RESULTS.dt_min_reached._value)
"""Status codes, the same as diffrax's `RESULTS` (0 successful)."""

SAFETY, FACTOR_MIN, FACTOR_MAX = 0.9, 0.2, 10.0  # diffrax's PIDController defaults


class Tableau(NamedTuple):
    """An explicit Runge-Kutta pair, first-same-as-last: nodes `c (s,)`, matrix
    `a (s, s)` (strictly lower), solution weights `b (s,)`, error weights `e (s,)`, and the
    exponent order of the error estimate."""

    c: np.ndarray
    a: np.ndarray
    b: np.ndarray
    e: np.ndarray
    order: int


def tableau_of(solver: diffrax.AbstractSolver) -> Tableau:
    """The `Tableau` of a diffrax explicit Runge-Kutta solver with an error estimate and the
    first-same-as-last property (`Dopri5`, `Dopri8`, `Tsit5`)."""
    t = getattr(solver, "tableau", None)
    if not isinstance(t, diffrax.ButcherTableau) or t.implicit or not t.fsal:
        raise ValueError(
            f"the queue engine needs an explicit first-same-as-last Runge-Kutta solver "
            f"(Dopri5, Dopri8, Tsit5), got {type(solver).__name__}"
        )
    s = len(t.b_sol)
    a = np.zeros((s, s))
    for i, row in enumerate(t.a_lower):
        a[i + 1, : i + 1] = row
    c = np.concatenate([[0.0], np.asarray(t.c)])
    return Tableau(c, a, np.asarray(t.b_sol), np.asarray(t.b_error), solver.error_order(None))


class QueueResult(NamedTuple):
    """Per point (leading axis): `final (point, n)` state at the end; `samples (point, kept,
    m)` the stored values at the stroboscopic samples (or the log tangent growth, `(point,
    kept)`, with `tangent=True`); `stats (point, k, 5)` the mean, mean square, maximum,
    minimum and largest magnitude of each observed signal over the `kept *
    samples_per_period + 1` samples; `steps (point,)` steps taken (rejected included);
    `status (point,)` 0 successful, else a diffrax `RESULTS` code; `transient (point,)`
    the periods integrated before the kept window (fewer than the transient's `periods`
    where a `SettledTransient` ended it)."""

    final: Float[Array, "point n"]
    samples: Float[Array, "point kept ..."]
    stats: Float[Array, "point k 5"]
    steps: Int[Array, " point"]
    status: Int[Array, " point"]
    transient: Int[Array, " point"]


Field = Callable[[PyTree, Array, Array], Array]
Observe = Callable[[PyTree, Array, Array], tuple[Array, Array]]


def _lane_major(tree: PyTree) -> PyTree:
    """Leading point axis -> trailing axis."""
    return jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, 0, -1), tree)


def _take(tree: PyTree, index: Array) -> PyTree:
    return jax.tree_util.tree_map(lambda x: x[..., index], tree)


def _select(mask: Array, new: PyTree, old: PyTree) -> PyTree:
    """`new` where the lane `mask (lane,)` is set, else `old` (lane axis trailing)."""
    return jax.tree_util.tree_map(lambda a, b: jnp.where(_lanewise(mask, a), a, b), new, old)


def _lanewise(mask: Array, like: Array) -> Array:
    return jnp.reshape(mask, (1,) * (jnp.ndim(like) - 1) + mask.shape)


def solve_queue(
    field: Field,
    params: PyTree,
    y0: Float[Array, "point n"],
    tau0: Float[Array, " point"],
    period: Float[Array, " point"],
    *,
    transient: AbstractTransient | int | Array,
    kept: int,
    samples_per_period: int,
    observe: Observe | None = None,
    whole_periods: int = 0,
    tangent: bool = False,
    tableau: Tableau,
    rtol: float,
    atol: float,
    lanes: int,
    max_steps: int | Array,
    next_jump: Callable[[PyTree, Array], Array] | None = None,
) -> QueueResult:
    """Integrate every point of a batch through a pool of `lanes` lanes.

    **Arguments:**

    - `field(params, tau, y) -> dy/dtau`: the vector field on a state-major batch, `y (n,
      lane)`, `tau (lane,)`, parameter leaves with a trailing lane axis.
    - `params`: the points' parameters, a PyTree with leading point axis.
    - `y0 (point, n)`, `tau0 (point,)`, `period (point,)`: initial state, initial time and
      mesh period of each point (nondimensional time).
    - `transient`, `kept`, `samples_per_period`: the transient before the kept window (an
      `AbstractTransient`; a number of periods is a `FixedTransient`), periods in the
      window, and samples a period in it. The transient's `periods` sizes no array and
      may be a traced integer, so one compiled program serves every transient length. A
      `SettledTransient` makes each lane land on every period of its transient, keep its
      last returns and end its transient once they pass the settling test.
    - `observe(params, tau, y) -> (signals (k, lane), values (m, lane))`: what is
      accumulated at every sample and stored on the stroboscopic ones.
    - `whole_periods`: the last `whole_periods` signals are accumulated over the samples
      of whole periods (the window's last sample, the phase of its first again, is left
      out), as Fourier sums need.
    - `tangent`: the state is `(u, v)` with `v` a tangent vector (see the module).
    - `tableau`, `rtol`, `atol`: the Runge-Kutta pair and tolerances.
    - `lanes`: the pool size; `max_steps`: steps a point may take before it fails (may
      be traced, as `transient`).
    - `next_jump(params, tau) -> tau_jump (lane,)`: where the vector field next jumps or
      kinks, strictly after `tau` (a lane sitting on a jump gets the one after it). Steps
      end there as they end on sample times, and the first stage of the following step is
      evaluated again just past the jump (not reused from the step before, which saw the
      other side). `None`: a smooth field (no extra work).

    **Returns:** a `QueueResult`.

    The same as `QueueLoop(...).start`, `advance` to the end and `result`; a caller that
    wants to see the queue part-way (a progress bar) runs `advance` with a step budget in
    separate calls instead.
    """
    loop = QueueLoop(
        field,
        transient=transient,
        kept=kept,
        samples_per_period=samples_per_period,
        observe=observe,
        whole_periods=whole_periods,
        tangent=tangent,
        tableau=tableau,
        rtol=rtol,
        atol=atol,
        lanes=lanes,
        max_steps=max_steps,
        next_jump=next_jump,
    )
    return loop.result(loop.advance(loop.start(params, y0, tau0, period)))


class _Parts(NamedTuple):
    """The lane start and the step of a `QueueLoop` over one batch."""

    start: Callable
    step: Callable
    n_sig: int
    n_store: int


@dataclasses.dataclass(frozen=True)
class QueueLoop:
    """The queue as a loop whose state may leave a compiled program and come back: `start`
    makes the state of a batch, `advance` steps it (to the end, or for at most `budget`
    steps), `finished` counts the points done and `result` reads the `QueueResult` off a
    finished state. The arguments are those of `solve_queue`. The state is a dict of
    arrays (a PyTree); the parts of a loop run in one program or in several give the same
    values, since each step does the same operations on the same carried values."""

    field: Field
    transient: AbstractTransient | int | Array
    kept: int
    samples_per_period: int
    tableau: Tableau
    rtol: float
    atol: float
    lanes: int
    max_steps: int | Array
    observe: Observe | None = None
    whole_periods: int = 0
    tangent: bool = False
    next_jump: Callable[[PyTree, Array], Array] | None = None

    @property
    def _transient(self) -> AbstractTransient:
        t = self.transient
        return t if isinstance(t, AbstractTransient) else FixedTransient(t)

    def start(
        self,
        params: PyTree,
        y0: Float[Array, "point n"],
        tau0: Float[Array, " point"],
        period: Float[Array, " point"],
        active: Array | None = None,
    ) -> dict:
        """The state before the first step: the first `lanes` points (longest first) in
        the lanes, the queue of the others. `active (point,)`: the points to integrate
        (default all); the others are never started, and their results are zeros."""
        n_points, n = y0.shape
        dtype = y0.dtype
        lanes = max(1, min(self.lanes, n_points))
        table = _lane_major(params)
        duration = jnp.asarray(self._transient.periods + self.kept, dtype) * period
        if active is None:
            active = jnp.ones(n_points, bool)
        duration = jnp.where(active, duration, -jnp.inf)  # inactive points last
        const = dict(
            table=table,
            y0t=y0.T,
            tau0=tau0,
            period=period,
            order=jnp.argsort(-duration).astype(jnp.int32),  # longest first
            n_active=jnp.sum(active, dtype=jnp.int32),
        )
        parts = self._parts(const, n_points, n, dtype, lanes)
        first = const["order"][:lanes]
        lane_p = _take(table, first)
        carry = dict(
            point=jnp.where(jnp.arange(lanes, dtype=jnp.int32) < const["n_active"], first, -1),
            next=jnp.asarray(lanes, jnp.int32),
            p=lane_p,
            lane=parts.start(first, lane_p),
            final=jnp.zeros((n_points + 1, n), dtype),
            samples=jnp.zeros((parts.n_store, n_points * self.kept + 1), dtype),
            stats=jnp.zeros((n_points + 1, parts.n_sig, 5), dtype),
            steps=jnp.zeros(n_points + 1, jnp.int32),
            status=jnp.zeros(n_points + 1, jnp.int32),
            transient=jnp.zeros(n_points + 1, jnp.int32),
        )
        return dict(const=const, carry=carry)

    def advance(self, state: dict, budget: Array | int | None = None) -> dict:
        """`state` after every point is done (`budget=None`), or after at most `budget`
        more steps of the lanes."""
        const, carry = state["const"], state["carry"]
        n_points, n = carry["final"].shape[0] - 1, carry["final"].shape[1]
        parts = self._parts(const, n_points, n, carry["final"].dtype, carry["point"].shape[0])
        running = lambda c: jnp.any(c["point"] >= 0)
        if budget is None:
            carry = jax.lax.while_loop(running, parts.step, carry)
        else:
            budget = jnp.asarray(budget, jnp.int32)

            def counted(c):
                carry, k = c
                return parts.step(carry), k + 1

            carry, _ = jax.lax.while_loop(
                lambda c: running(c[0]) & (c[1] < budget),
                counted,
                (carry, jnp.asarray(0, jnp.int32)),
            )
        return dict(const=const, carry=carry)

    @staticmethod
    def finished(state: dict) -> Array:
        """Points of the batch done (an integer array)."""
        carry = state["carry"]
        return carry["next"] - carry["point"].shape[0]

    def result(self, state: dict) -> QueueResult:
        """The `QueueResult` of a finished state."""
        out = state["carry"]
        n_points = out["final"].shape[0] - 1
        n_store = out["samples"].shape[0]
        samples = out["samples"][:, : n_points * self.kept].reshape(n_store, n_points, self.kept)
        samples = samples[0] if self.tangent else jnp.moveaxis(samples, 0, -1)
        return QueueResult(
            final=out["final"][:n_points],
            samples=samples,
            stats=out["stats"][:n_points],
            steps=out["steps"][:n_points],
            status=out["status"][:n_points],
            transient=out["transient"][:n_points],
        )

    def _parts(self, const, n_points, n, dtype, lanes) -> _Parts:
        """The lane start and the step of the loop, over the batch constants `const`."""
        settling = self._transient
        transient, kept, samples_per_period = settling.periods, self.kept, self.samples_per_period
        history = settling.history  # 0: a fixed transient, the lanes keep no returns
        open_rows = self.whole_periods
        tableau, rtol, atol, max_steps = self.tableau, self.rtol, self.atol, self.max_steps
        tangent, next_jump = self.tangent, self.next_jump
        # Traced once and called at every stage (the jaxpr is reused; XLA inlines it):
        # tracing the README job's chunk takes 0.8 s instead of 2.1 s, which a warm-cache
        # rerun pays.
        field = jax.jit(self.field)
        observe = self.observe
        table, y0t, tau0, period, order = (
            const[k] for k in ("table", "y0t", "tau0", "period", "order")
        )
        s = len(tableau.b)
        n_samples = kept * samples_per_period
        if observe is None:

            def observe(p, t, y):
                nothing = jnp.zeros((0,) + t.shape, dtype)
                return nothing, nothing

        probe_p = _take(table, jnp.zeros(lanes, jnp.int32))
        probe_sig, probe_val = jax.eval_shape(
            observe, probe_p, jnp.zeros(lanes, dtype), jnp.zeros((n, lanes), dtype)
        )
        n_sig, n_val = probe_sig.shape[0], probe_val.shape[0]
        n_store = 1 if tangent else n_val
        half = n // 2
        big = jnp.asarray(jnp.inf, dtype)
        stats0 = jnp.stack(
            [jnp.zeros((n_sig, lanes), dtype)] * 2
            + [jnp.full((n_sig, lanes), -big)]
            + [jnp.full((n_sig, lanes), big)]
            + [jnp.zeros((n_sig, lanes), dtype)]
        )  # (5, k, lane): sum, sum of squares, max, min, max |x|

        def start(point, lane_p):
            """Lane state for points `point (lane,)`."""
            tau = tau0[point]
            y = y0t[:, point]
            lane = dict(
                tau=tau,
                h=period[point] / 64,
                y=y,
                k1=field(lane_p, tau, y),
                j=jnp.zeros(lanes, jnp.int32),
                steps=jnp.zeros(lanes, jnp.int32),
                stats=stats0,
                stop=jnp.broadcast_to(jnp.asarray(transient, jnp.int32), (lanes,)),
            )
            if history:  # returns to the section so far, passes in a row, the last returns
                zeros = jnp.zeros(lanes, jnp.int32)
                lane.update(returns=zeros, run=zeros, hist=jnp.zeros((history, n, lanes), dtype))
            return lane

        c, a, b, e = (jnp.asarray(x, dtype) for x in tableau[:4])

        def _unsettled(lane):
            keys = ("returns", "run", "hist", "stop")
            return dict({k: lane[k] for k in keys}, opens=jnp.zeros(lanes, bool))

        def _settle(lane, back, y):
            """The settling test at the lanes `back` on the section: their returns, passes
            in a row, last returns, and whether their kept window opens (`stop`: the
            returns before it)."""
            returns = lane["returns"] + back.astype(jnp.int32)
            passes = settling.passes(lane["hist"], y)
            run = jnp.where(back, jnp.where(passes, lane["run"] + 1, 0), lane["run"])
            settled = (returns >= settling.least_periods) & (run >= settling.streak)
            stop = lane["stop"]
            opens = back & ((returns >= stop) | settled)
            hist = jnp.where(
                back[None, None], jnp.concatenate([lane["hist"][1:], y[None]]), lane["hist"]
            )
            # a transient of 0 periods opens on its start, counted as a return
            stop = jnp.where(opens, jnp.minimum(returns, stop), stop)
            return dict(returns=returns, run=run, hist=hist, stop=stop, opens=opens)

        def step(carry):
            point, lane, p = carry["point"], carry["lane"], carry["p"]
            active = point >= 0
            tau, h, y, k1, j = lane["tau"], lane["h"], lane["y"], lane["k1"], lane["j"]
            per = period[jnp.maximum(point, 0)] / samples_per_period
            start_tau = tau0[jnp.maximum(point, 0)]
            if history:  # the transient lands on every return to the section
                stop = lane["stop"]
                in_transient = j == 0
                to_return = jnp.minimum(lane["returns"] + 1, stop).astype(dtype)
                target = jnp.where(
                    in_transient,
                    start_tau + to_return * period[jnp.maximum(point, 0)],
                    start_tau + (stop * samples_per_period + j).astype(dtype) * per,
                )
            else:
                target = start_tau + (transient * samples_per_period + j).astype(dtype) * per
            if next_jump is not None:
                jump = next_jump(p, tau)
                to_sample = target <= jump
                # a jump at the sample time (to rounding) is landed on too: k1 is taken again
                rounding = 64 * jnp.finfo(dtype).eps * jnp.maximum(jnp.abs(target), 1.0)
                on_jump = jump <= target + rounding
                target = jnp.minimum(target, jump)
            remaining = target - tau
            clipped = h >= remaining
            dt = jnp.where(clipped, remaining, h)
            ks = [k1]
            for i in range(1, s):
                yi = y + dt[None] * sum(a[i, m] * ks[m] for m in range(i) if tableau.a[i, m] != 0)
                ks.append(jax.lax.optimization_barrier(field(p, tau + c[i] * dt, yi)))
            y1 = y + dt[None] * sum(b[m] * ks[m] for m in range(s) if tableau.b[m] != 0)
            err = dt[None] * sum(e[m] * ks[m] for m in range(s) if tableau.e[m] != 0)
            scale = atol + rtol * jnp.maximum(jnp.abs(y), jnp.abs(y1))
            ratio = jnp.sqrt(jnp.mean((err / scale) ** 2, 0))
            ratio = jnp.where(jnp.isfinite(ratio), ratio, big)
            accept = ratio < 1
            factor = jnp.clip(
                SAFETY * ratio ** (-1.0 / tableau.order),
                jnp.where(accept, 1.0, FACTOR_MIN),
                jnp.where(accept, FACTOR_MAX, SAFETY),
            )
            h_new = dt * factor
            h_new = jnp.where(clipped & accept, jnp.maximum(h_new, h), h_new)
            tau1 = jnp.where(clipped, target, tau + dt)
            hit = active & accept & clipped
            if next_jump is not None:
                landed = hit & on_jump  # on a jump (perhaps also a sample)
                hit = hit & to_sample
            tau = jnp.where(accept, tau1, tau)
            y = jnp.where(accept[None], y1, y)
            k1 = jnp.where(accept[None], ks[-1], k1)
            settle = {}
            if history:  # a return of the transient: the window starts if it has settled
                back = hit & in_transient
                settle = jax.lax.cond(  # a few lanes return at a step, at most
                    jnp.any(back), _settle, lambda *_: _unsettled(lane), lane, back, y
                )
                opens = settle.pop("opens")
                hit = jnp.where(in_transient, opens, hit)
            if next_jump is not None:  # the far side of the jump, a rounding past it
                past = jnp.maximum(tau, jump)
                past = past + 4 * jnp.finfo(dtype).eps * jnp.maximum(jnp.abs(past), 1.0)
                k1 = jnp.where(landed[None], field(p, past, y), k1)

            stats = lane["stats"]
            samples = carry["samples"]
            stroboscopic = hit & (j % samples_per_period == 0)
            column = jnp.maximum(point, 0) * kept + j // samples_per_period
            if tangent:
                growth = jnp.sqrt(jnp.sum(y[half:] ** 2, 0))
                growth = jnp.where(growth > 0, growth, 1.0)
                renorm = jnp.where(hit, growth, 1.0)
                y = jnp.concatenate([y[:half], y[half:] / renorm[None]])
                k1 = jnp.concatenate([k1[:half], k1[half:] / renorm[None]])
                store = stroboscopic & (j > 0)
                column = jnp.where(store, column - 1, n_points * kept)
                samples = samples.at[:, column].set(jnp.log(growth)[None], mode="drop")
            else:
                signals, values = observe(p, tau, y)
                upd = jnp.stack(
                    [
                        stats[0] + signals,
                        stats[1] + signals**2,
                        jnp.maximum(stats[2], signals),
                        jnp.minimum(stats[3], signals),
                        jnp.maximum(stats[4], jnp.abs(signals)),
                    ]
                )
                counted = hit[None, None]
                if open_rows:  # whole periods: not the window's last sample
                    row = jnp.arange(n_sig)[None, :, None] >= n_sig - open_rows
                    counted = counted & ~(row & (j == n_samples)[None, None])
                stats = jnp.where(counted, upd, stats)
                store = stroboscopic & (j < n_samples)
                column = jnp.where(store, column, n_points * kept)
                samples = samples.at[:, column].set(values, mode="drop")
            j = j + hit.astype(jnp.int32)
            steps = lane["steps"] + active.astype(jnp.int32)
            done_ok = hit & (j > n_samples)
            too_many = active & ~done_ok & (steps >= max_steps)
            too_small = active & ~done_ok & (h_new <= 1e-13 * jnp.maximum(jnp.abs(tau), 1.0))
            done = done_ok | too_many | too_small
            status = jnp.where(
                done_ok,
                STATUS_SUCCESSFUL,
                jnp.where(too_many, STATUS_MAX_STEPS, STATUS_STEP_SIZE),
            )
            lane = dict(
                dict(lane, tau=tau, h=h_new, y=y, k1=k1, j=j, steps=steps, stats=stats), **settle
            )
            rest = {k: v for k, v in carry.items() if k != "samples"}
            rest = jax.lax.cond(
                jnp.any(done), _finish, lambda c, *_: c, dict(rest, lane=lane), done, status
            )
            return dict(rest, samples=samples)

        def _finish(carry, done, status):
            point, lane = carry["point"], carry["lane"]
            where = jnp.where(done, point, n_points)
            acc = carry["lane"]["stats"]
            stats = jnp.concatenate([acc[:2] / (n_samples + 1), acc[2:]])  # (5, k, lane)
            rank = jnp.cumsum(done, dtype=jnp.int32) - 1
            slot = carry["next"] + rank
            refill = done & (slot < const["n_active"])
            new_point = order[jnp.minimum(slot, n_points - 1)]
            point1 = jnp.where(refill, new_point, jnp.where(done, -1, point))
            p_new = _take(table, jnp.where(refill, new_point, 0))
            p = _select(refill, p_new, carry["p"])
            fresh = start(jnp.where(refill, new_point, 0), p)
            lane = _select(refill, fresh, lane)
            return dict(
                carry,
                point=point1,
                next=carry["next"] + jnp.sum(done, dtype=jnp.int32),
                p=p,
                lane=lane,
                final=carry["final"].at[where].set(carry["lane"]["y"].T, mode="drop"),
                stats=carry["stats"].at[where].set(jnp.transpose(stats, (2, 1, 0)), mode="drop"),
                steps=carry["steps"].at[where].set(carry["lane"]["steps"], mode="drop"),
                status=carry["status"].at[where].set(status, mode="drop"),
                transient=carry["transient"].at[where].set(carry["lane"]["stop"], mode="drop"),
            )

        return _Parts(start=start, step=step, n_sig=n_sig, n_store=n_store)
