"""The ensemble of initial states integrated in one batch through the work-queue engine:
every member settles over the transient, then its Poincare samples, the statistics of its
states and signals over the kept window, and (optionally) the log growth of a tangent
vector for its largest Lyapunov exponent are recorded."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .._solve._horizon import Horizon, SettledTransient
from .._solve._queue import QueueLoop, tableau_of
from .._solve._simulate import DEFAULT_SOLVER, STEPS_PER_PERIOD_LIMIT


@dataclasses.dataclass(frozen=True)
class Settling:
    """Static settings of the batch (hashable: part of the compiled program's key).

    - `horizon`: the transient before the kept window (by default each member's ends once
      its Poincare sequence has settled, at most 400 forcing periods), the periods in the
      window and the samples a period in it.
    - `lyapunov_periods`, `lyapunov_transient`: periods of the tangent run after the
      kept window that the exponent is fitted over (0: no exponent), and periods run
      before them and discarded.
    - `solver`, `rtol`, `atol`, `lanes`: the Runge-Kutta pair, its tolerances on the
      vector field's state and the engine's pool of lanes.
    """

    horizon: Horizon = Horizon(SettledTransient(400), kept_periods=64, samples_per_period=16)
    lyapunov_periods: int = 50
    lyapunov_transient: int = 10
    solver: diffrax.AbstractSolver = DEFAULT_SOLVER
    rtol: float = 1e-8
    atol: float = 1e-10
    lanes: int = 32

    def __post_init__(self):
        if not isinstance(self.horizon, Horizon):
            raise ValueError(
                f"horizon must be a jaxgear.Horizon, got {type(self.horizon).__name__}"
            )


class Settled(NamedTuple):
    """Per member: `section (member, kept, state)` the state at the kept window's
    stroboscopic samples; `stats (member, state + signal, 5)` the mean, mean square,
    maximum, minimum and largest magnitude of each state and signal over the window's
    samples; `final (member, state)`; `log_growth (member, lyapunov)` of the tangent per
    period (empty without an exponent); `status (member,)` 0 when both runs succeeded;
    `steps (member,)`."""

    section: Float[Array, "member kept state"]
    stats: Float[Array, "member row 5"]
    final: Float[Array, "member state"]
    log_growth: Float[Array, "member lyapunov"]
    status: Int[Array, " member"]
    steps: Int[Array, " member"]


def _lane_field(family, vector_field) -> Any:
    """The vector field on a state-major batch, `(p, tau (lane,), u (n, lane))`."""
    if family.state_major:
        return lambda p, tau, u: p(tau, u)
    one = lambda p, tau, u: p(tau, u, None)
    return lambda p, tau, u: jax.vmap(one, in_axes=(-1, 0, 1), out_axes=1)(p, tau, u)


def _lane_signals(family) -> Any:
    if family.state_major:
        return family.signals
    one = family.signals
    return lambda p, tau, u: jax.vmap(one, in_axes=(-1, 0, 1), out_axes=-1)(p, tau, u)


@eqx.filter_jit
def settle(family, settings: Settling, parameter, u0: Float[Array, "member state"]) -> Settled:
    """Integrate the members `u0` (the family's own states) at `parameter` of `family` (an
    `AbstractForcedFamily`) from the section at time 0."""
    vector_field, period = family(parameter)
    members, n = u0.shape
    systems = jax.tree_util.tree_map(
        lambda x: jnp.broadcast_to(x, (members, *jnp.shape(x))), vector_field
    )
    periods = jnp.full(members, period, u0.dtype)
    field = _lane_field(family, vector_field)
    signals = _lane_signals(family)

    def observe(p, tau, u):
        rows = jnp.concatenate([u, signals(p, tau, u)])
        return rows, u

    per_section = STEPS_PER_PERIOD_LIMIT * family.mesh_periods_per_section()
    common = dict(
        tableau=tableau_of(settings.solver),
        rtol=settings.rtol,
        atol=settings.atol,
        lanes=settings.lanes,
        next_jump=family.next_jump(vector_field),
    )
    horizon = settings.horizon
    T, K = horizon.transient_periods, horizon.kept_periods
    main = QueueLoop(
        field,
        transient=settings.horizon.transient,
        kept=K,
        samples_per_period=horizon.samples_per_period,
        observe=observe,
        max_steps=per_section * (T + K),
        **common,
    )
    out = main.result(main.advance(main.start(systems, u0, jnp.zeros(members, u0.dtype), periods)))
    status, steps = out.status, out.steps
    n_lyap = settings.lyapunov_transient + settings.lyapunov_periods
    log_growth = jnp.zeros((members, 0), u0.dtype)
    if settings.lyapunov_periods > 0:

        def tangent_field(p, tau, y):
            u, v = y[:n], y[n:]
            du, dv = jax.jvp(lambda z: field(p, tau, z), (u,), (v,))
            return jnp.concatenate([du, dv])

        tangent = QueueLoop(
            tangent_field,
            transient=0,
            kept=n_lyap,
            samples_per_period=1,
            tangent=True,
            max_steps=per_section * n_lyap,
            **common,
        )
        v0 = jnp.full_like(out.final, 1 / math.sqrt(n))
        ends = (out.transient + K).astype(u0.dtype)  # the kept window's ends
        start = tangent.start(systems, jnp.concatenate([out.final, v0], 1), ends * periods, periods)
        grown = tangent.result(tangent.advance(start))
        log_growth = grown.samples
        status = jnp.where(status == 0, grown.status, status)
        steps = steps + grown.steps
    return Settled(out.samples, out.stats, out.final, log_growth, status, steps)
