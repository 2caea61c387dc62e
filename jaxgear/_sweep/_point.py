"""What a sweep computes at one point: the motion codes and the derived outputs, the
parameters set from the swept values (checked on the host first), the integration of one
point with its Lyapunov exponent (`_solve_point`, the diffrax engine's), and the Poincare
samples and statistics of its kept window (`_point_outputs`, which every engine shares).
"""

from __future__ import annotations

import math
from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._analysis._response import (
    log_growth_slope,
    mesh_deflection_and_force,
    poincare_period,
    signal_stats,
)
from .._solve._horizon import Horizon
from .._solve._simulate import landing_on_jumps, simulate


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
"""Derived quantities that may be sampled on the Poincare section besides the states:
the dynamic transmission error (mesh deflection along the normal in the plane of
action) and the dynamic mesh force."""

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


def parse_parameter(model, name: str):
    """Check and parse a parameter name against `model` (`model.parameter(name)`: a pair's
    field names, a train's paths, a planetary stage's fields).

    **Raises:** `ValueError` naming an unknown parameter, a bad index, or a field that is
    not set on `model`.
    """
    return model.parameter(name)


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


def set_parameters(model, parameters, values):
    """`model` with the parsed `parameters` (`parse_parameter`) set to `values (p,)`
    (`model.with_parameters`: a stiffness that derives from the geometry is rebuilt once,
    after all of them are set)."""
    return model.with_parameters(parameters, values)


# ----------------------------------------------------------------------------------------
# The compiled chunk: many lanes side by side, several steps one after another
# ----------------------------------------------------------------------------------------


class _Numerics(eqx.Module):
    """Options of the per-point computation. The static ones are part of the jit key; the
    other four (the horizon's transient periods, step limit, period tolerance, chaos
    threshold) are too while they are Python numbers (as the vmap engine needs them), and
    are traced once `traced` has made them arrays (the queue engine). `engine`: the engine object
    (`jaxgear._sweep._chunk.AbstractEngine`) that solves the lanes."""

    horizon: Horizon
    outputs: tuple[str, ...] = eqx.field(static=True)
    lyapunov_periods: int = eqx.field(static=True)
    lyapunov_transient: int = eqx.field(static=True)
    max_period: int = eqx.field(static=True)
    period_tolerance: float | Array
    chaos_threshold: float | Array
    max_steps: int | Array
    solver: Any = eqx.field(static=True)
    stepsize_controller: Any = eqx.field(static=True)
    engine: Any = eqx.field(static=True)
    # also the DTE amplitudes at the mesh orders `DTE_ORDERS`
    dte_orders: bool = eqx.field(static=True, default=False)

    @property
    def transient_periods(self) -> int | Array:
        """The most periods before the kept window."""
        return self.horizon.transient_periods

    @property
    def kept_periods(self) -> int:
        return self.horizon.kept_periods

    @property
    def samples_per_period(self) -> int:
        return self.horizon.samples_per_period

    def traced(self) -> _Numerics:
        """The numerics as the engine's compiled chunk takes them (`engine.traced`)."""
        return self.engine.traced(self)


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
        transient=numerics.transient_periods,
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
    transient,
    dte_orders=None,
):
    """The result variables of one sweep point (`ok` false: NaN and motion code 0);
    `transient`: the periods integrated before the kept window; `dte_orders` (order axis
    first) adds `dte_order_1`, ... when given."""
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
        "transient_length": jnp.asarray(transient).astype(jnp.int32),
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


def _start_state(model, y_start, restart, y0, has_y0):
    """The SI state a point starts from: the carried `y_start`, or on a restart `y0` if
    given, else the static equilibrium of `model`."""
    initial = jnp.where(has_y0, y0, model.static_equilibrium())
    return jnp.where(restart, initial, y_start)
