"""Families of response curves: the branch of periodic orbits in one parameter for every
value of a second (a grid of backlash, damping ratio, ...), followed side by side.

`continue_family` steps every branch of the family in one compiled loop, vectorised over
the second parameter's values (`jax.vmap`). Each lane does what `continue_orbits` does on
the host: it predicts along its tangent, corrects by the same bordered Newton
(`_continuation._correct`), rejects a step that fails or turns by more than `max_turn`,
and adapts its own step by the same rules. A lane that has ended (left the range, reached
`max_points`, or failed below `min_step`) waits while the others go on. The host then
analyses each lane's points as `continue_orbits` does: the multipliers, the test
functions, the bifurcations located and confirmed, the last point put on the bound. So each
branch of the family is the branch that `continue_orbits` gives at that value, to Newton's
tolerance. With harmonic balance as the method, a family of frequency-response curves
costs one compiled call for the stepping of all of them.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._dynamics._family import AbstractForcedFamily
from .._dynamics._model import AbstractGearModel
from ._continuation import (
    Branch,
    ContinuationOptions,
    ModelParameter,
    _assemble,
    _correct,
    _encode,
    _host_point,
    _located,
    _onto_bound,
    _range_numerics,
    response_family,
    settled_guess,
)
from ._orbit_method import AbstractOrbitMethod, Shooting
from ._point import _check_values, parse_parameter


ATTEMPTS_PER_POINT = 8
"""A lane ends after `ATTEMPTS_PER_POINT * max_points` predictor-corrector attempts
(accepted or not), a bound that the step rules never reach in practice."""


class CurveFamily(eqx.Module):
    """The branches of `continue_family`, one per value of the second parameter.

    **Fields:** `values` `(curve,)`, the second parameter's values (its unit);
    `branches`, a `Branch` for each; `parameter2_name`, the second parameter's name."""

    values: Float[Array, " curve"]
    branches: tuple[Branch, ...]
    parameter2_name: str = eqx.field(static=True)

    def to_dataset(self):
        """The family as one `xarray.Dataset`: each branch's `Branch.to_dataset` along a
        new dimension `curve` (shorter branches padded with NaN over `point` and
        `bifurcation`), the second parameter's values as the coordinate named after it,
        and each branch's `status` and number of `points`. Attributes that the branches
        share are kept (the model's, less the second parameter)."""
        import xarray as xr

        ds = xr.concat(
            [b.to_dataset() for b in self.branches],
            dim="curve",
            join="outer",
            combine_attrs="drop_conflicts",
        )
        ds = ds.assign_coords({self.parameter2_name: ("curve", np.asarray(self.values))})
        ds["status"] = ("curve", np.asarray([b.status for b in self.branches]))
        ds["points"] = ("curve", np.asarray([b.parameter.shape[0] for b in self.branches]))
        ds.attrs.pop("status", None)
        ds.attrs.update(
            title="jaxgear family of continuation curves", parameter2=self.parameter2_name
        )
        return ds

    def folds(self) -> list[np.ndarray]:
        """The parameters of the folds located on each branch, in branch order."""
        return [
            np.asarray([p for label, p, _ in b.bifurcations() if label == "fold"])
            for b in self.branches
        ]


def _checked_values(values) -> np.ndarray:
    """The second parameter's values as a vector (`ValueError` unless a non-empty finite
    vector)."""
    values = np.asarray(values, float)
    if values.ndim != 1 or values.size == 0 or not np.all(np.isfinite(values)):
        raise ValueError(f"values must be a non-empty vector of finite numbers, got {values}")
    return values


def _one_per_value(guess, count: int) -> np.ndarray:
    """`guess` `(n,)` or `(count, n)` as `(count, n)`, one state per value (`ValueError`
    for another shape)."""
    guess = np.asarray(guess)
    if guess.ndim == 1:
        guess = np.broadcast_to(guess, (count, guess.shape[0]))
    if guess.ndim != 2 or guess.shape[0] != count:
        raise ValueError(
            f"guess must have shape (n,) or ({count}, n), one per value, got {guess.shape}"
        )
    return guess


def _lane_step(h, steps, options):
    """`_continuation._next_step` in array form, for a lane after an accepted point."""
    updates = steps - 1
    longer = jnp.minimum(h * options.growth, options.max_step)
    shorter = jnp.maximum(h / options.growth, options.min_step)
    target = options.target_newton_steps
    return jnp.where(updates < target, longer, jnp.where(updates > target, shorter, h))


@eqx.filter_jit
def _first_points(family, second, values, numerics, x):
    """The orbit at the start of each lane, corrected with the parameter held."""
    border = jnp.zeros(x.shape[1], x.dtype).at[-1].set(1.0)
    return jax.vmap(lambda v, y: _correct(second(family, v), numerics, y, border, border))(
        values, x
    )


@eqx.filter_jit
def _follow_lanes(family, second, values, numerics, first, options, end):
    """Step every lane from its first point (a batched `_Corrected`) until it ends. Returns
    `(count, stuck, x, tangent, source, residual, steps)`: the points each lane accepted
    (its first point at index 0, `count` in all), whether it ended by failing below
    `min_step`, and each point's fields, padded to `max_points`."""
    capacity = options.max_points
    cos_turn = math.cos(options.max_turn)

    def lane(value, x0, t0, source0, residual0, steps0):
        at = second(family, value)
        m = x0.shape[0] - 1
        record0 = (x0, t0, source0, residual0, steps0)
        buffers = tuple(jnp.zeros((capacity,) + jnp.shape(r), jnp.result_type(r)) for r in record0)
        buffers = tuple(b.at[0].set(r) for b, r in zip(buffers, record0, strict=True))

        def body(carry):
            x, t, h, count, attempts, done, stuck, buffers = carry
            c = _correct(at, numerics, x + h * t, t, t)
            ok = (
                c.converged & jnp.all(jnp.isfinite(c.tangent)) & (jnp.dot(c.tangent, t) >= cos_turn)
            )
            accept = ok & ~done
            record = (c.x, c.tangent, c.source, c.residual, c.steps)
            buffers = tuple(
                b.at[count].set(jnp.where(accept, r, b[count]))
                for b, r in zip(buffers, record, strict=True)
            )
            left = (c.x[m] < 0) | (c.x[m] > end)
            failed_here = ~ok & ~done & (h <= options.min_step)
            h = jnp.where(
                done,
                h,
                jnp.where(
                    ok, _lane_step(h, c.steps, options), jnp.maximum(0.5 * h, options.min_step)
                ),
            )
            count = count + accept.astype(count.dtype)
            done = done | failed_here | (accept & left) | (count >= capacity)
            x = jnp.where(accept, c.x, x)
            t = jnp.where(accept, c.tangent, t)
            return x, t, h, count, attempts + 1, done, stuck | failed_here, buffers

        def cond(carry):
            attempts, done = carry[4], carry[5]
            return ~done & (attempts < ATTEMPTS_PER_POINT * capacity)

        h0 = jnp.asarray(options.step, x0.dtype)
        init = (
            x0,
            t0,
            h0,
            jnp.asarray(1),
            jnp.asarray(0),
            jnp.asarray(capacity <= 1),
            False,
            buffers,
        )
        _, _, _, count, _, _, stuck, buffers = jax.lax.while_loop(cond, body, init)
        return (count, stuck, *buffers)

    return jax.vmap(lane)(values, first.x, first.tangent, first.source, first.residual, first.steps)


def continue_family(
    family: AbstractForcedFamily,
    second,
    values,
    start: float,
    stop: float,
    guess: Float[Array, "*curve state"],
    *,
    options: ContinuationOptions = ContinuationOptions(),
    n_periods: int = 1,
    t0: float = 0.0,
    method: AbstractOrbitMethod = Shooting(),
    parameter_name: str = "parameter",
    parameter2_name: str = "parameter2",
) -> CurveFamily:
    """The branch of `continue_orbits` from `start` toward `stop` for each value of a
    second parameter, all stepped in one compiled loop (see the module's docstring).

    **Arguments:**

    - `family`: an `AbstractForcedFamily`.
    - `second(family, value)`: the family with the second parameter set to `value`
      (static; for a model, `ModelParameter(name)`), as for `continue_fold`.
    - `values`: the second parameter's values, a non-empty vector.
    - `start`, `stop`, `options`, `n_periods`, `t0`, `method`, `parameter_name`: as for
      `continue_orbits`.
    - `guess`: a state near the orbit at `start` (vector-field units), shape `(n,)` for
      every value or `(curve, n)`, one for each.
    - `parameter2_name`: the second parameter's name, for messages and the result.

    **Returns:** a `CurveFamily`.

    **Raises:** `ValueError` for `values` that are not a non-empty finite vector, a
    `guess` of another shape, and what `continue_orbits` refuses; `RuntimeError` naming
    the value whose first orbit Newton does not find.
    """
    values = _checked_values(values)
    if n_periods < 1:
        raise ValueError(f"n_periods must be >= 1, got {n_periods}")
    method.check(family, n_periods)
    guess = _one_per_value(guess, values.size)
    dtype = guess.dtype
    numerics, end = _range_numerics(
        options,
        dtype,
        start,
        stop,
        t0=t0,
        n_periods=n_periods,
        method=method,
        n_states=guess.shape[1],
    )
    lanes = [second(family, jnp.asarray(v, dtype)) for v in values]
    x = np.stack([_encode(f, numerics, start, u) for f, u in zip(lanes, guess, strict=True)])
    values_array = jnp.asarray(values, dtype)
    first = _first_points(family, second, values_array, numerics, jnp.asarray(x))
    converged = np.asarray(first.converged) & np.all(np.isfinite(np.asarray(first.tangent)), 1)
    if not converged.all():
        bad = values[np.flatnonzero(~converged)[0]]
        raise RuntimeError(
            f"no periodic orbit found at {parameter_name} = {start:g}, {parameter2_name} = "
            f"{bad:g} from the guess (Newton did not converge): start from a settled state"
        )
    count, stuck, *fields = (
        np.asarray(a)
        for a in _follow_lanes(family, second, values_array, numerics, first, options, end)
    )
    branches = []
    for i, at in enumerate(lanes):
        points = [_host_point(numerics, *(f[i, k] for f in fields)) for k in range(count[i])]
        status = "step below min_step" if stuck[i] else "max_points"
        if len(points) > 1:
            last, ended = _onto_bound(at, numerics, points[-2], points[-1], end)
            points[-1], status = last, ended or status
        arclength, found = _located(at, numerics, points, options)
        branches.append(
            _assemble(at, numerics, points, arclength, found, options, parameter_name, status)
        )
    return CurveFamily(
        values=jnp.asarray(values), branches=tuple(branches), parameter2_name=parameter2_name
    )


def continue_response_family(
    model: AbstractGearModel,
    parameter: str,
    start: float,
    stop: float,
    second: str,
    values,
    guess: Float[Array, "*curve state"] | None = None,
    *,
    transient_periods: int = 300,
    options: ContinuationOptions = ContinuationOptions(),
    n_periods: int = 1,
    method: AbstractOrbitMethod = Shooting(),
) -> CurveFamily:
    """The branches of `continue_response` in `parameter` for each value of the sweep
    parameter `second` (for example `speed` for a grid of `mesh_damping_ratio`), stepped
    side by side (`continue_family`). States and outputs SI, as `continue_response`.

    **Arguments:** as for `continue_response`, and `second`, a sweep parameter name other
    than `parameter`, with its `values` (its unit). `guess` is an SI state at `start`,
    shape `(n,)` or `(curve, n)`; by default the state after `transient_periods` mesh
    periods of `simulate` at `start` for each value.

    **Returns:** a `CurveFamily`.

    **Raises:** `ValueError` for an unknown parameter, `second` equal to `parameter`,
    values the model refuses (naming the parameter), or the exact dead zone.
    """
    if second == parameter:
        raise ValueError(f"second must differ from parameter, both are {parameter!r}")
    family = response_family(model, parameter, start, stop, method, n_periods)
    values = _checked_values(values)
    _check_values(model, parse_parameter(model, second), values)
    if guess is not None:
        guess = _one_per_value(guess, values.size)
    setter = ModelParameter(second)
    us = [
        settled_guess(
            setter(family, jnp.asarray(v)),
            start,
            None if guess is None else guess[i],
            transient_periods,
        )
        for i, v in enumerate(values)
    ]
    return continue_family(
        family,
        setter,
        values,
        start,
        stop,
        jnp.stack(us),
        options=options,
        n_periods=n_periods,
        method=method,
        parameter_name=family.parameter.name,
        parameter2_name=second,
    )
