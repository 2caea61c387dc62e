"""Every attractor at one operating point: an ensemble of initial states settled in one
batch, grouped by Poincare signature, each group's figures and basin fraction, and the
periodic ones refined by shooting with their Floquet multipliers."""

from __future__ import annotations

import dataclasses
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._analysis._response import CHAOS_THRESHOLD, log_growth_slope, period_of_samples
from .._solve._periodic import periodic_orbit
from ._box import StateBox
from ._grouping import (
    KIND_LABELS,
    KIND_PERIODIC,
    _scale,
    group_members,
    motion_kinds,
    wilson_interval,
)
from ._settle import Settled, Settling, settle


@dataclasses.dataclass(frozen=True)
class Ensemble:
    """The initial states of a search: `members` states, the box's centre first (for a
    gear model the static equilibrium, where `simulate` starts) and the rest drawn
    uniformly in `box` from `seed`; then `extra` states of your own (reported units, for
    example the states a sweep carries from the neighbouring speeds). `box`: a
    `StateBox`, or `None` for the model's default (`ModelFamily.default_box`)."""

    members: int = 64
    seed: int = 0
    box: StateBox | None = None
    extra: Any = None

    def __post_init__(self):
        if not isinstance(self.members, int | np.integer) or self.members < 1:
            raise ValueError(f"members must be an integer >= 1, got {self.members!r}")

    def draws(self, family, parameter) -> np.ndarray:
        """The `members` initial states at `parameter` of `family` (reported units, `extra`
        not included): the box's centre first (`box`, or the family's default box there),
        then the draws from `seed`."""
        box = self.box if self.box is not None else StateBox(*family.default_box(parameter))
        return np.asarray(box.draw(self.members, self.seed))


@dataclasses.dataclass(frozen=True)
class Grouping:
    """How settled members are told apart (`jaxgear._multistability._grouping`):
    `tolerance` relative to the orbit's size, the Poincare `period_tolerance` and
    `max_period` of the period test, and the Lyapunov `chaos_threshold` per forcing
    period."""

    tolerance: float = 1e-2
    period_tolerance: float = 1e-3
    max_period: int = 16
    chaos_threshold: float = CHAOS_THRESHOLD
    confidence: float = 0.95

    def __post_init__(self):
        for name in ("tolerance", "period_tolerance", "chaos_threshold"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if not 0 < self.confidence < 1:
            raise ValueError(f"confidence must lie in (0, 1), got {self.confidence!r}")


@dataclasses.dataclass(frozen=True)
class Attractor:
    """One attractor found at the operating point.

    - `label`: `period-n`, `quasi-periodic`, `chaotic`, `unsettled` or `aperiodic`;
      `period`: n, or `None`.
    - `members`, `basin_fraction` and its Wilson `basin_interval`: of the settled members
      drawn from the box (with its centre); an attractor that only `Ensemble.extra` states
      reach has a fraction of 0, its basin below what the draws resolve.
    - `lyapunov_per_period`: the largest exponent per forcing period (NaN when not
      computed).
    - `signals`: RMS, peak magnitude, mean, minimum and maximum of each of the family's
      signals (`dte`, `mesh_force`, ...) over the kept window, `{name: {stat: value}}`.
    - `contact`: `contact` (the teeth never separate), `separating`, `back-flank` (impacts
      on the back flank), or `None` for a family without meshes.
    - `section`: its Poincare points over the last period (the whole kept window when not
      periodic), `(points, state)`, reported units.
    - `orbit_state`, `multipliers`, `stable`: the orbit refined by shooting (reported
      units at the section), its Floquet multipliers and stability; `None` when not
      periodic, not refined, or when the shooting failed.
    - `from_rest`: whether the first member of the ensemble (the static equilibrium, for a
      gear model) settles on it.
    - `first_member`: the ensemble member whose figures these are (the first member of
      the attractor's group of shortest period).
    """

    label: str
    period: int | None
    members: int
    basin_fraction: float
    basin_interval: tuple[float, float]
    lyapunov_per_period: float
    signals: dict
    contact: str | None
    section: np.ndarray
    orbit_state: np.ndarray | None
    multipliers: np.ndarray | None
    stable: bool | None
    from_rest: bool
    first_member: int


@dataclasses.dataclass(frozen=True)
class Attractors:
    """The result of `find_attractors`: the `attractors`, loudest first by the RMS of the
    first signal (by their first member's index for a family without signals); `labels
    (member,)` the attractor of each ensemble member (-1: its integration failed);
    `initial (member, state)` the initial states (reported units); `parameter` and
    `value`."""

    parameter: str
    value: float
    attractors: tuple[Attractor, ...]
    labels: np.ndarray
    initial: np.ndarray
    signal_names: tuple[str, ...]

    @property
    def count(self) -> int:
        return len(self.attractors)

    @property
    def from_rest(self) -> Attractor | None:
        """The attractor reached from the ensemble's first member (the start from rest)."""
        return next((a for a in self.attractors if a.from_rest), None)

    @property
    def failed(self) -> int:
        return int(np.sum(self.labels < 0))

    def summary(self) -> str:
        """A table, one line per attractor."""
        name = self.signal_names[0] if self.signal_names else None
        lines = [
            f"{self.parameter} = {self.value:g}: {self.count} attractor(s), "
            f"{self.labels.size} initial states ({self.failed} failed)"
        ]
        for a in self.attractors:
            lo, hi = a.basin_interval
            rms = f", {name} RMS {a.signals[name]['rms']:.4g}" if name else ""
            contact = f", {a.contact}" if a.contact else ""
            rest = " (from rest)" if a.from_rest else ""
            lines.append(
                f"  {a.label}: basin {a.basin_fraction:.3f} [{lo:.3f}, {hi:.3f}]{rms}"
                f"{contact}{rest}"
            )
        return "\n".join(lines)


@eqx.filter_jit
def _from_si(family, parameter, states):
    return jax.vmap(lambda u: family.from_si(parameter, u))(states)


@eqx.filter_jit
def _to_si(family, parameter, states):
    return jax.vmap(lambda u: family.to_si(parameter, jnp.zeros((), u.dtype), u)[1])(states)


@eqx.filter_jit
def _refine(family, parameter, guess, n_periods: int):
    vector_field, period = family(parameter)
    return periodic_orbit(vector_field, guess, period=period, n_periods=n_periods)


def _as_family(model, parameter: str):
    """`(family, its own parameter value or None)` of a gear model or a family."""
    family = model.forced_family(parameter)
    return family, family.own_value()


def find_attractors(
    model,
    value: float | None = None,
    *,
    parameter: str = "speed",
    ensemble: Ensemble = Ensemble(),
    settling: Settling = Settling(),
    grouping: Grouping = Grouping(),
    refine: bool = True,
) -> Attractors:
    """Every attractor that an ensemble of initial states reaches at one operating point.

    **Arguments:**

    - `model`: a gear model (`HelicalPairDynamics` or `GearTrain`), or a family of forced
      systems (`AbstractForcedFamily`, such as `ForcedFamily` of a Duffing oscillator).
    - `value`: the operating point: the value of `parameter` (a sweep parameter of the
      model, `speed` in rpm by default); for a model, its own value when omitted; for a
      family, required (the family's parameter).
    - `ensemble`: the initial states (`Ensemble`).
    - `settling`: the integration (`Settling`: transient, kept window, Lyapunov periods,
      tolerances, lanes), one batch through the work-queue engine.
    - `grouping`: how members are told apart (`Grouping`).
    - `refine`: refine each periodic attractor by Newton shooting and give its Floquet
      multipliers.

    **Returns:** `Attractors`.

    **Raises:** `ValueError` for a bad parameter, box or count, or a family without a
    value or without a default box.
    """
    family, x, value = _operating_point(model, value, parameter, settling, grouping)
    initial = ensemble.draws(family, x)
    if ensemble.extra is not None:
        extra = np.atleast_2d(np.asarray(ensemble.extra, float))
        if extra.shape[1:] != initial.shape[1:] or not np.all(np.isfinite(extra)):
            raise ValueError(
                f"extra: initial states of shape (k, {initial.shape[1]}) with finite values, "
                f"got {extra.shape}"
            )
        initial = np.concatenate([initial, extra])
    u0 = _from_si(family, x, jnp.asarray(initial, jnp.float64))
    out = settle(family, settling, x, u0)
    return _search(family, x, value, initial, out, settling, grouping, refine, ensemble.members)


def _operating_point(model, value, parameter: str, settling: Settling, grouping: Grouping):
    """`(family, value as an array, value)` of a search, its inputs checked."""
    if not 1 <= grouping.max_period < settling.horizon.kept_periods:
        raise ValueError(
            f"grouping.max_period ({grouping.max_period}) must lie in [1, "
            f"settling.horizon.kept_periods) = [1, {settling.horizon.kept_periods})"
        )
    family, own = _as_family(model, parameter)
    if value is None:
        if own is None:
            raise ValueError("value: give the family's parameter value to search at")
        value = own
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"value must be finite, got {value}")
    if family.model() is not None:
        from .._sweep._point import _check_values

        _check_values(family.base, family.parameter, np.asarray([value]))
    return family, jnp.asarray(value, jnp.float64), value


def _search(
    family,
    x,
    value,
    initial,
    out: Settled,
    settling: Settling,
    grouping: Grouping,
    refine: bool,
    counted: int,
) -> Attractors:
    """The attractors of the settled members `out` of the ensemble `initial`; the basin
    fractions count the first `counted` members only (the box's centre and its random
    draws, not states given as `extra`)."""
    section, stats = np.asarray(out.section), np.asarray(out.stats)
    n = section.shape[2]
    ranges = stats[:, :n, 2] - stats[:, :n, 3]
    ok = (np.asarray(out.status) == 0) & np.all(np.isfinite(section), (1, 2))
    period = np.asarray(
        period_of_samples(
            jnp.asarray(np.where(ok[:, None, None], section, 0.0)),
            jnp.asarray(np.where(ok[:, None], ranges, 1.0)),
            tolerance=grouping.period_tolerance,
            max_period=grouping.max_period,
        )
    )
    if settling.lyapunov_periods > 0:
        logs = jnp.asarray(np.asarray(out.log_growth)[:, settling.lyapunov_transient :])
        exponent = np.asarray(log_growth_slope(logs))
    else:
        exponent = np.full(section.shape[0], np.nan)
    kinds = motion_kinds(period, exponent, ok, grouping.chaos_threshold)
    members = [
        dict(
            kind=int(kinds[m]),
            period=int(period[m]),
            points=section[m, -max(int(period[m]), 1) :],
            low=stats[m, :n, 3],
            high=stats[m, :n, 2],
        )
        for m in range(section.shape[0])
    ]
    labels = group_members(members, grouping.tolerance)
    labels, groups = _refined_groups(family, x, members, labels, grouping, refine)
    names = tuple(family.signal_names())
    clearance = family.clearances(x)
    found = []
    settled = int(np.sum(labels[:counted] >= 0))
    for g, refined in enumerate(groups):
        count = int(np.sum(labels[:counted] == g))
        first = refined["first"]
        signals = _signals(stats[first, n:], names)
        kind, p = int(kinds[first]), int(period[first])
        points = section[first, -p:] if kind == KIND_PERIODIC else section[first]
        found.append(
            Attractor(
                label=f"period-{p}" if kind == KIND_PERIODIC else KIND_LABELS[kind],
                period=p if kind == KIND_PERIODIC else None,
                members=count,
                basin_fraction=count / max(settled, 1),
                basin_interval=wilson_interval(count, settled, grouping.confidence),
                lyapunov_per_period=float(exponent[first]),
                signals=signals,
                contact=_contact(signals, names, clearance),
                section=np.asarray(_to_si(family, x, jnp.asarray(points))),
                orbit_state=refined.get("state"),
                multipliers=refined.get("multipliers"),
                stable=refined.get("stable"),
                from_rest=bool(labels[0] == g),
                first_member=first,
            )
        )
    order = list(range(len(found)))
    if names:  # loudest first, and the labels renumbered to match
        order.sort(key=lambda g: -found[g].signals[names[0]]["rms"])
    rank = np.empty(len(found), int)
    rank[order] = np.arange(len(found))
    labels = np.where(labels >= 0, rank[np.maximum(labels, 0)], -1)
    found = [found[g] for g in order]
    return Attractors(
        parameter=family.parameter.name if family.model() is not None else "parameter",
        value=value,
        attractors=tuple(found),
        labels=labels,
        initial=initial,
        signal_names=names,
    )


def _refined_groups(family, x, members, labels, grouping: Grouping, refine: bool) -> tuple:
    """Each group's orbit refined by shooting (periodic groups, when `refine`), and groups
    whose refined orbits coincide merged into the one of shortest period. Returns
    `(labels, groups)`: the merged labels, renumbered in the order of first members, and
    per group `{first, state, multipliers, stable}` with `first` the member that
    represents it (the first member of the group of shortest period)."""
    n_groups = int(labels.max()) + 1 if labels.size and labels.max() >= 0 else 0
    groups = []
    for g in range(n_groups):
        first = int(np.nonzero(labels == g)[0][0])
        member, entry = members[first], {"first": first}
        groups.append(entry)
        if not refine or member["kind"] != KIND_PERIODIC:
            continue
        orbit = _refine(family, x, jnp.asarray(member["points"][-1]), member["period"])
        if not bool(orbit.successful):
            continue
        entry.update(
            state=np.asarray(_to_si(family, x, orbit.state[None]))[0],
            multipliers=np.asarray(orbit.multipliers),
            stable=bool(orbit.stable),
            _point=dict(member, state=np.asarray(orbit.state)),
        )
    # groups whose orbits converged to one orbit are one attractor: each joins the
    # earliest group of shortest period it coincides with
    root = list(range(n_groups))
    shots = sorted(
        (g for g in range(n_groups) if "_point" in groups[g]),
        key=lambda g: (groups[g]["_point"]["period"], g),
    )
    for i, a in enumerate(shots):
        for b in shots[:i]:
            if root[b] == b and _same_orbit(groups[a]["_point"], groups[b]["_point"], grouping):
                root[a] = b
                break
    merged = np.asarray([root[g] for g in labels[labels >= 0]], int)
    order: dict[int, int] = {}
    for g in merged:
        order.setdefault(int(g), len(order))
    new = np.full(labels.shape, -1)
    new[labels >= 0] = [order[int(g)] for g in merged]
    out = [None] * len(order)
    for g, k in order.items():
        out[k] = {key: v for key, v in groups[g].items() if key != "_point"}
    return new, out


def _same_orbit(a: dict, b: dict, grouping: Grouping) -> bool:
    """Whether two periodic groups are one orbit: the refined state of the one of longer
    period lies on the other's section points, the periods dividing one another (a member
    still turning about a period-1 orbit may repeat at lag 6 first, and its shooting over
    6 periods then converges to the period-1 orbit)."""
    if a["period"] % b["period"] and b["period"] % a["period"]:
        return False
    longer, shorter = (a, b) if a["period"] >= b["period"] else (b, a)
    scale = _scale(a["high"] - a["low"], b["high"] - b["low"])
    gaps = np.max(np.abs(shorter["points"] - longer["state"][None]) / scale, -1)
    return bool(np.min(gaps) < grouping.tolerance)


def _signals(stats: np.ndarray, names: tuple[str, ...]) -> dict:
    """`{name: {rms, peak, mean, min, max}}` from one member's statistics rows."""
    out = {}
    for k, name in enumerate(names):
        mean, square, high, low, peak = stats[k]
        out[name] = dict(
            rms=float(np.sqrt(max(square - mean**2, 0.0))),
            peak=float(peak),
            mean=float(mean),
            min=float(low),
            max=float(high),
        )
    return out


def _contact(signals: dict, names: tuple[str, ...], clearance) -> str | None:
    """The contact regime from the smallest deflection of each mesh against its backlash:
    above `b` throughout, the teeth stay in contact; below `-b`, the back flanks meet."""
    if clearance is None:
        return None
    b = np.asarray(clearance).reshape(-1)
    low = np.asarray([signals[name]["min"] for name in names if name.startswith("dte")])
    if np.any(low < -b):
        return "back-flank"
    if np.any(low <= b):
        return "separating"
    return "contact"
