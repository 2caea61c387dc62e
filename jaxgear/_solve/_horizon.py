"""The time horizon of a steady-state run: a transient, then a kept window sampled a given
number of times a period.

The transient is an option with two forms. `FixedTransient(n)` always integrates `n`
periods before the kept window (the reference runs, and what `simulate` does).
`SettledTransient(n, ...)` ends a point's transient as soon as its Poincare sequence has
settled onto a period-`m` orbit (`m <= max_order`), and otherwise runs the full `n`; the
work-queue engine gives the lane the next point at once, so a sweep whose points settle
quickly costs a fraction of the fixed horizon.

The settling test, at each return `k` of the transient to the section (a whole excitation
period), for each order `m`: with `d_k = ||y_k - y_{k-m}||`, scaled component-wise by
`1 + |y_k|` and taken as the largest component, and the contraction `r = d_k / d_{k-m}`
over the last `m` returns, the distance still to go to the orbit, if the sequence
contracts geometrically, is `d_k r / (1 - r)`; the return passes when `r < 1` and that
distance plus `d_k` is below `tolerance`. The transient ends at the first return after
`returns` passes in a row (of any order) and after at least `2 max_order + returns`
returns. A chaotic, quasi-periodic or long-period point never passes and runs the full
transient.
"""

import abc

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float


class AbstractTransient(eqx.Module):
    """How long a run integrates before its kept window. `periods`: the most periods
    (excitation periods) integrated first. The work-queue engine asks a transient for
    `history`, the returns to the section a lane keeps for the settling test (0: the
    transient is fixed, and no test is made), `least_periods`, `streak` and `passes`."""

    periods: eqx.AbstractVar[int | Array]

    @property
    @abc.abstractmethod
    def history(self) -> int:
        """Returns to the section a lane keeps for the settling test (0: none)."""

    @property
    @abc.abstractmethod
    def least_periods(self) -> int:
        """Returns before the test may end the transient."""

    @property
    @abc.abstractmethod
    def streak(self) -> int:
        """Passes of the test in a row that end the transient."""

    @abc.abstractmethod
    def passes(
        self, history: Float[Array, "return n lane"], y: Float[Array, "n lane"]
    ) -> Bool[Array, " lane"]:
        """Whether the return `y` passes the settling test against the earlier returns
        `history` (newest last)."""

    def describe(self) -> dict:
        """What a dataset records of the transient (attributes)."""
        return {"transient": type(self).__name__, "transient_periods": int(self.periods)}


class FixedTransient(AbstractTransient):
    """`periods` periods, always (the reference horizon)."""

    periods: int | Array = 400

    def __check_init__(self):
        _check_periods(self.periods)

    history = property(lambda self: 0)
    least_periods = property(lambda self: 0)
    streak = property(lambda self: 1)

    def passes(self, history, y):
        return jnp.zeros(y.shape[-1], bool)


class SettledTransient(AbstractTransient):
    """At most `periods` periods, ended as soon as the Poincare sequence has settled (see
    the module): to within `tolerance` (relative, component-wise), on an orbit of period
    at most `max_order` excitation periods, for `returns` returns in a row."""

    periods: int | Array = 400
    tolerance: float = eqx.field(static=True, default=1e-7)
    max_order: int = eqx.field(static=True, default=4)
    returns: int = eqx.field(static=True, default=3)

    def __check_init__(self):
        _check_periods(self.periods)
        if not (isinstance(self.tolerance, float | int) and 0 < self.tolerance < 1):
            raise ValueError(f"tolerance must lie in (0, 1), got {self.tolerance!r}")
        for name in ("max_order", "returns"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name} must be a positive integer, got {value!r}")

    history = property(lambda self: 2 * self.max_order)
    least_periods = property(lambda self: 2 * self.max_order + self.returns)
    streak = property(lambda self: self.returns)

    def passes(self, history, y):
        scale = 1.0 + jnp.abs(y)
        best = jnp.full(y.shape[-1], jnp.inf, y.dtype)
        for m in range(1, self.max_order + 1):
            d_now = jnp.max(jnp.abs(y - history[-m]) / scale, 0)
            d_before = jnp.max(jnp.abs(history[-m] - history[-2 * m]) / scale, 0)
            ratio = jnp.where(
                d_before > 0,
                d_now / jnp.where(d_before > 0, d_before, 1.0),
                jnp.where(d_now == 0, 0.0, jnp.inf),
            )
            contracting = ratio < 1
            to_go = d_now + d_now * ratio / jnp.where(contracting, 1 - ratio, 1.0)
            best = jnp.minimum(best, jnp.where(contracting, to_go, jnp.inf))
        return best < self.tolerance

    def describe(self) -> dict:
        return dict(
            super().describe(),
            settle_tolerance=float(self.tolerance),
            settle_max_order=int(self.max_order),
            settle_returns=int(self.returns),
        )


def _check_periods(periods) -> None:
    if isinstance(periods, int | float) and (periods < 0 or periods != int(periods)):
        raise ValueError(f"periods must be a non-negative integer, got {periods!r}")


def _transient(value) -> AbstractTransient:
    if isinstance(value, AbstractTransient):
        return value
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(
            f"transient must be a FixedTransient, a SettledTransient or a whole number of "
            f"periods, got {value!r}"
        )
    return FixedTransient(value)


class Horizon(eqx.Module):
    """The horizon of a steady-state run: the `transient` (an `AbstractTransient`; a whole
    number `n` is `FixedTransient(n)`), then `kept_periods` periods sampled
    `samples_per_period` times a period (both ends of the window included)."""

    transient: AbstractTransient = eqx.field(converter=_transient, default=SettledTransient())
    kept_periods: int = eqx.field(static=True, default=200)
    samples_per_period: int = eqx.field(static=True, default=16)

    def __check_init__(self):
        if not (isinstance(self.kept_periods, int) and self.kept_periods >= 2):
            raise ValueError(f"kept_periods must be an integer >= 2, got {self.kept_periods!r}")
        if not (isinstance(self.samples_per_period, int) and self.samples_per_period >= 1):
            raise ValueError(
                f"samples_per_period must be a positive integer, got {self.samples_per_period!r}"
            )

    @classmethod
    def pop_from(cls, options: dict, kind: type[AbstractTransient] = FixedTransient) -> "Horizon":
        """The horizon of `simulate`-style keywords, taken out of the dict `options`:
        `transient_periods` (as a `kind` transient, default 400), `kept_periods` and
        `samples_per_period` (this class's defaults where absent)."""
        defaults = cls()
        return cls(
            kind(options.pop("transient_periods", 400)),
            options.pop("kept_periods", defaults.kept_periods),
            options.pop("samples_per_period", defaults.samples_per_period),
        )

    @property
    def transient_periods(self) -> int | Array:
        """The most periods before the kept window."""
        return self.transient.periods

    @property
    def periods(self) -> int | Array:
        """The most periods integrated in all."""
        return self.transient.periods + self.kept_periods

    def describe(self) -> dict:
        """What a dataset records of the horizon (attributes)."""
        return dict(
            self.transient.describe(),
            kept_periods=self.kept_periods,
            samples_per_period=self.samples_per_period,
        )
