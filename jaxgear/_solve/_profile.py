"""Operating profiles: a speed or a torque as a function of time, for run-ups
(docs/runup.md).

A profile gives its value `v(t)` and, exactly, its integral `I(t) = int_0^t v dt`; for a
speed profile in rpm the input rotation is `I(t) / 60` revolutions. Before `t = 0` a
profile holds its first value and after its `duration` its last one (the integral goes on
linearly), so a solve may start before the profile (a lead-in at the start speed). The
kinks of `v` (the ends, the nodes of a table) are declared (`kinks`) so that an adaptive
solver ends its steps there.
"""

import abc
import csv
from collections.abc import Callable
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._custom_types import Scalar
from .._geometry._involute import _is_concrete


def _array(x):
    return jnp.asarray(x)


class AbstractProfile(eqx.Module):
    """A quantity over time `t` (s): `value(t)`, its exact integral `integral(t)` from
    `t = 0`, and the inverse of the integral for a positive profile (`time_at`). Held at
    its first value before `t = 0` and at its last after `duration`."""

    duration: eqx.AbstractVar[Scalar]

    @abc.abstractmethod
    def value(self, t: ArrayLike) -> Array:
        """`v(t)`, the shape of `t`."""

    @abc.abstractmethod
    def integral(self, t: ArrayLike) -> Array:
        """`int_0^t v dt` (value unit x s; negative for `t < 0`), the shape of `t`."""

    @abc.abstractmethod
    def time_at(self, integral: ArrayLike) -> Array:
        """The time `t` at which `integral(t)` reaches `integral` (a positive profile:
        `integral` increases strictly), the shape of `integral`."""

    @abc.abstractmethod
    def bounds(self) -> tuple[float, float]:
        """The least and the largest value over `[0, duration]` (host floats; for a
        callable, over a fine sample)."""

    def kinks(self) -> Array:
        """Times in `[0, duration]` at which the slope of `v` jumps, s."""
        return jnp.stack([jnp.zeros_like(self.duration), self.duration])

    # a speed profile in rpm
    def revolutions(self, t: ArrayLike) -> Array:
        """For a speed profile in rpm: the rotation since `t = 0`, revolutions."""
        return self.integral(t) / 60

    def time_at_revolutions(self, revolutions: ArrayLike) -> Array:
        """For a speed profile in rpm: the time at which the rotation reaches
        `revolutions`."""
        return self.time_at(60 * jnp.asarray(revolutions))

    def check_speed(self, name: str = "speed profile") -> None:
        """**Raises:** `ValueError` naming `name` when the profile reaches zero or a
        negative speed (a run-up needs the input turning one way)."""
        low, _ = self.bounds()
        if not low > 0:
            raise ValueError(
                f"the {name} reaches zero or negative speed (least value {low:g} rpm); a "
                "run-up needs a positive speed throughout"
            )


def _held(t, duration):
    """`t` clipped to `[0, duration]`, and the spans before and after it."""
    t = jnp.asarray(t)
    inside = jnp.clip(t, 0.0, duration)
    return inside, jnp.minimum(t, 0.0), jnp.maximum(t - duration, 0.0)


def _quadratic_time(integral, v0, slope):
    """The `s >= 0` with `v0 s + slope s^2 / 2 = integral` (`v0 > 0`, the value positive
    on the way), in the cancellation-free form."""
    disc = jnp.maximum(v0**2 + 2 * slope * integral, 0.0)
    return 2 * integral / (v0 + jnp.sqrt(disc))


class SpeedRamp(AbstractProfile):
    """A linear speed ramp from `start_rpm` to `end_rpm` over `duration` (up or down).

    **Arguments:** `start_rpm`, `end_rpm`: rpm (> 0). `duration`: s (> 0).

    **Raises:** `ValueError` naming the field for a speed that is not positive or a
    duration that is not (when concrete).
    """

    start_rpm: Scalar = eqx.field(converter=_array)
    end_rpm: Scalar = eqx.field(converter=_array)
    duration: Scalar = eqx.field(converter=_array)

    def __check_init__(self):
        for name in ("start_rpm", "end_rpm"):
            value = getattr(self, name)
            if _is_concrete(value) and not np.all(np.asarray(value) > 0):
                raise ValueError(
                    f"SpeedRamp {name} must be positive: the profile reaches zero or "
                    f"negative speed ({np.asarray(value)} rpm)"
                )
        if _is_concrete(self.duration) and not np.all(np.asarray(self.duration) > 0):
            raise ValueError(
                f"SpeedRamp duration must be positive, got {np.asarray(self.duration)}"
            )

    @property
    def slope(self) -> Array:
        """rpm/s."""
        return (self.end_rpm - self.start_rpm) / self.duration

    def value(self, t):
        inside, _, _ = _held(t, self.duration)
        return self.start_rpm + self.slope * inside

    def integral(self, t):
        inside, before, after = _held(t, self.duration)
        ramp = self.start_rpm * inside + self.slope * inside**2 / 2
        return ramp + self.start_rpm * before + self.end_rpm * after

    def time_at(self, integral):
        s = jnp.asarray(integral)
        total = self.integral(self.duration)
        inside = _quadratic_time(jnp.clip(s, 0.0, total), self.start_rpm, self.slope)
        before = jnp.minimum(s, 0.0) / self.start_rpm
        after = jnp.maximum(s - total, 0.0) / self.end_rpm
        return inside + before + after

    def bounds(self):
        a, b = float(self.start_rpm), float(self.end_rpm)
        return min(a, b), max(a, b)


class PiecewiseLinearProfile(AbstractProfile):
    """A profile linear between the nodes `(times[i], values[i])`.

    **Arguments:** `times`: s, strictly increasing from `0`, shape `(node,)` (at least
    two). `values`: the profile there (rpm for a speed, N m for a torque), `(node,)`.

    **Raises:** `ValueError` for fewer than two nodes, shapes that differ, a first time
    other than 0 or times that do not increase strictly (naming the first bad node).
    """

    times: Float[Array, " node"] = eqx.field(converter=_array)
    values: Float[Array, " node"] = eqx.field(converter=_array)

    def __check_init__(self):
        if jnp.ndim(self.times) != 1 or jnp.shape(self.times) != jnp.shape(self.values):
            raise ValueError(
                "times and values must be 1-D of one length, got shapes "
                f"{jnp.shape(self.times)} and {jnp.shape(self.values)}"
            )
        if jnp.shape(self.times)[0] < 2:
            raise ValueError("a piecewise-linear profile needs at least two nodes")
        if _is_concrete(self.times):
            t = np.asarray(self.times)
            if t[0] != 0:
                raise ValueError(f"times must start at 0 s, got {t[0]}")
            bad = np.flatnonzero(np.diff(t) <= 0)
            if bad.size:
                i = int(bad[0]) + 1
                raise ValueError(
                    f"times must increase strictly (not monotone): times[{i}] = {t[i]} "
                    f"after times[{i - 1}] = {t[i - 1]}"
                )

    @classmethod
    def from_csv(
        cls, path: str | Path, *, time: str | None = None, value: str | None = None
    ) -> "PiecewiseLinearProfile":
        """A profile from a CSV file with a header row: the column `time` (s; default the
        first) and the column `value` (default the second). Times are taken relative to
        the first row's.

        **Raises:** `ValueError` naming the file and column for a missing column, a cell
        that is not a number, or a time column that does not increase strictly.
        """
        path = Path(path)
        try:
            with path.open(newline="", encoding="utf-8") as f:
                rows = [r for r in csv.reader(f) if r and any(c.strip() for c in r)]
        except OSError as error:
            raise ValueError(f"{path}: cannot read ({error.strerror})") from None
        if len(rows) < 3:
            raise ValueError(f"{path}: need a header row and at least two rows of values")
        header = [c.strip() for c in rows[0]]
        columns = []
        for wanted, default in ((time, 0), (value, 1)):
            if wanted is None:
                if len(header) <= default:
                    raise ValueError(f"{path}: need two columns, got {header}")
                columns.append(default)
            elif wanted in header:
                columns.append(header.index(wanted))
            else:
                raise ValueError(f"{path}: no column {wanted!r} (columns {header})")
        data = []
        for line, row in enumerate(rows[1:], start=2):
            try:
                data.append([float(row[c]) for c in columns])
            except (ValueError, IndexError):
                raise ValueError(f"{path}, line {line}: not two numbers: {row}") from None
        t, v = np.asarray(data).T
        name = header[columns[0]]
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"{path}: the time column {name!r} is not strictly increasing (line "
                f"{i + 3}: {t[i + 1]} after {t[i]})"
            )
        if not np.all(np.isfinite(data)):
            raise ValueError(f"{path}: values must be finite")
        return cls(jnp.asarray(t - t[0]), jnp.asarray(v))

    @property
    def duration(self) -> Array:  # pyright: ignore[reportIncompatibleVariableOverride]
        return self.times[-1]

    def _segment(self, t):
        inside, before, after = _held(t, self.duration)
        i = jnp.clip(jnp.searchsorted(self.times, inside, side="right") - 1, 0, None)
        i = jnp.minimum(i, self.times.shape[0] - 2)
        return i, inside, before, after

    def _slopes(self):
        return jnp.diff(self.values) / jnp.diff(self.times)

    def _cumulative(self):
        steps = jnp.diff(self.times) * (self.values[1:] + self.values[:-1]) / 2
        return jnp.concatenate([jnp.zeros_like(steps[:1]), jnp.cumsum(steps)])

    def value(self, t):
        i, inside, _, _ = self._segment(t)
        return self.values[i] + self._slopes()[i] * (inside - self.times[i])

    def integral(self, t):
        i, inside, before, after = self._segment(t)
        s = inside - self.times[i]
        part = self._cumulative()[i] + self.values[i] * s + self._slopes()[i] * s**2 / 2
        return part + self.values[0] * before + self.values[-1] * after

    def time_at(self, integral):
        s = jnp.asarray(integral)
        cumulative = self._cumulative()
        total = cumulative[-1]
        inside = jnp.clip(s, 0.0, total)
        i = jnp.clip(jnp.searchsorted(cumulative, inside, side="right") - 1, 0, None)
        i = jnp.minimum(i, self.times.shape[0] - 2)
        local = _quadratic_time(inside - cumulative[i], self.values[i], self._slopes()[i])
        before = jnp.minimum(s, 0.0) / self.values[0]
        after = jnp.maximum(s - total, 0.0) / self.values[-1]
        return self.times[i] + local + before + after

    def bounds(self):
        v = np.asarray(self.values)
        return float(v.min()), float(v.max())

    def kinks(self):
        return self.times


_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(8)


class CallableProfile(AbstractProfile):
    """A profile given by a pure JAX function `function(t)` (t in s, any shape) over
    `[0, duration]`. Its integral is composite 8-point Gauss-Legendre quadrature over
    `panels` equal panels (exact to float64 rounding for a function smooth on each
    panel, a polynomial of degree 15 at least); its inverse Newton's method from the
    panel table.

    **Arguments:** `function`: `t -> value` (static: hashable, pure JAX). `duration`: s
    (> 0). `panels`: the quadrature panels (static).
    """

    function: Callable[[Array], Array] = eqx.field(static=True)
    duration: Scalar = eqx.field(converter=_array)
    panels: int = eqx.field(static=True, default=512)

    def __check_init__(self):
        if not callable(self.function):
            raise ValueError(f"function must be callable, got {type(self.function).__name__}")
        if self.panels < 1:
            raise ValueError(f"panels must be >= 1, got {self.panels}")
        if _is_concrete(self.duration) and not np.all(np.asarray(self.duration) > 0):
            raise ValueError(f"duration must be positive, got {np.asarray(self.duration)}")

    def value(self, t):
        inside, _, _ = _held(t, self.duration)
        return jnp.asarray(self.function(inside))

    def _gauss(self, a, b):
        """`int_a^b v dt` by the 8-point rule, any shape of `a`, `b`."""
        nodes = jnp.asarray(_GAUSS_NODES, jnp.result_type(a, b))
        weights = jnp.asarray(_GAUSS_WEIGHTS, nodes.dtype)
        half = (b - a) / 2
        mid = (b + a) / 2
        shape = (1,) * jnp.ndim(half) + (8,)
        points = mid[..., None] + half[..., None] * nodes.reshape(shape)
        values = jnp.asarray(self.function(points))
        return half * jnp.sum(values * weights.reshape(shape), axis=-1)

    def _table(self):
        edges = self.duration * jnp.linspace(0.0, 1.0, self.panels + 1)
        steps = self._gauss(edges[:-1], edges[1:])
        return edges, jnp.concatenate([jnp.zeros_like(steps[:1]), jnp.cumsum(steps)])

    def integral(self, t):
        edges, cumulative = self._table()
        inside, before, after = _held(t, self.duration)
        width = self.duration / self.panels
        i = jnp.clip(jnp.floor(inside / width), 0, self.panels - 1).astype(jnp.int32)
        part = cumulative[i] + self._gauss(edges[i], inside)
        first, last = self.value(jnp.zeros_like(self.duration)), self.value(self.duration)
        return part + first * before + last * after

    def time_at(self, integral):
        s = jnp.asarray(integral)
        edges, cumulative = self._table()
        total = cumulative[-1]
        inside = jnp.clip(s, 0.0, total)
        guess = jnp.interp(inside, cumulative, edges)

        def newton(_, t):
            return jnp.clip(t - (self.integral(t) - inside) / self.value(t), 0.0, self.duration)

        t = jax.lax.fori_loop(0, 6, newton, guess)
        first, last = self.value(jnp.zeros_like(self.duration)), self.value(self.duration)
        return t + jnp.minimum(s, 0.0) / first + jnp.maximum(s - total, 0.0) / last

    def bounds(self):
        t = np.asarray(self.duration) * np.linspace(0.0, 1.0, 8 * self.panels + 1)
        v = np.asarray(self.value(jnp.asarray(t)))
        return float(v.min()), float(v.max())

    def kinks(self):
        return jnp.stack([jnp.zeros_like(self.duration), self.duration])


class ConstantProfile(AbstractProfile):
    """A constant value `level` (a torque held through a run-up, say).

    **Arguments:** `level`: the value. `duration`: s (> 0).
    """

    level: Scalar = eqx.field(converter=_array)
    duration: Scalar = eqx.field(converter=_array, default=1.0)

    def value(self, t):
        return jnp.full(jnp.shape(t), self.level)

    def integral(self, t):
        return self.level * jnp.asarray(t)

    def time_at(self, integral):
        return jnp.asarray(integral) / self.level

    def bounds(self):
        return float(self.level), float(self.level)

    def kinks(self):
        return jnp.zeros((0,), jnp.asarray(self.duration).dtype)
