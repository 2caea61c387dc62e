"""Calibration of a model's unknown inputs against reported regimes and measured curves.

A *calibration problem* names the unknown inputs (sweep parameters with bounds) and the
targets the model should meet:

- a `Landmark`: the motion class expected at an operating point, or over an interval of a
  swept parameter ("period-2 between 10,230 and 10,290 rpm at 10 um backlash");
- a `MeasuredCurve`: a measured quantity (RMS DTE, peak-to-peak DTE, RMS mesh force) against a
  swept parameter, fitted by weighted least squares.

Every candidate set of inputs is evaluated at every target point at once: the rows
`(candidate, point)` go through the batched work-queue engine of the sweeps
(`jaxgear._design._screening.evaluate_points`), one compiled program for the whole search, each
stage resumable from a `SweepStore`. A candidate's *score* (lower is better) is

    score = (1 - matched) + curve_weight * misfit

with `matched` the weighted fraction of landmark points whose motion class is the expected
one (an interval's points count as fractions of its landmark) and `misfit` the weighted
mean of the curves' mean squared residuals, each relative to the RMS of its measured values.

The search: a scrambled Sobol sample of the bounds (log-uniform for `scale="log"`), then
rounds of local Sobol samples in boxes shrunk around the best candidates, then, where
curves against speed are given, Levenberg-Marquardt steps on the curve misfit with the
Jacobian of the periodic orbits' measures by the implicit function theorem
(`jaxgear.band_response`, forward mode); a step is kept only if the batched evaluation of
all targets confirms a lower score. Finally a polish by coordinate moves: the best set
with each input moved by a fraction of its range both ways, in one batched evaluation,
repeated from any move that scores better; the last pass is the sensitivity of the best
score to each input.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._sweep._point import (
    DTE_ORDERS,
    MOTION_NAMES,
    MOTION_PERIODIC,
    _check_values,
    parse_parameter,
    set_parameters,
)
from ._bodies import GearBodies
from ._objectives import band_response, combine_meshes
from ._screening import DesignPoints, Queue, ScreeningHorizon, evaluate_points


CURVE_OUTPUTS = (
    "dte_rms",
    "dte_peak_to_peak",
    "mesh_force_rms",
    "mesh_force_max_abs",
    *(f"dte_order_{k}" for k in DTE_ORDERS),
)
"""Point results a `MeasuredCurve` can fit (SI: m or N), the finite-horizon values of the
sweeps: `dte_order_k` is the DTE amplitude at k times the mesh frequency."""


def curve_values(points: DesignPoints, output: str) -> np.ndarray:
    """The values of `output` (`CURVE_OUTPUTS`) in `points`."""
    if output.startswith("dte_order_"):
        k = DTE_ORDERS.index(int(output[len("dte_order_") :]))
        return np.asarray(points.dte_orders)[..., k]
    return np.asarray(getattr(points, output))


MOTIONS = ("periodic", "period-N", "quasi-periodic", "chaotic", "aperiodic", "unsettled")
"""Motion classes a `Landmark` can expect: `period-N` (N = 1, 2, ...) a period-N orbit in
mesh periods, `periodic` any period, `aperiodic` any motion that is not periodic (quasi-
periodic, chaotic, unsettled or unclassified), the others as in `sweep`."""

CALIBRATION_HORIZON = ScreeningHorizon(transient=400, kept=64, samples_per_period=16, lyapunov=50)
"""400 + 64 mesh periods: the transient of the sweeps' default, and enough kept periods
to detect periods up to 32 and average the Lyapunov exponent over 50."""


# ----------------------------------------------------------------------------------------
# The problem
# ----------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class UnknownInput:
    """An unknown input: a sweep parameter name (`jaxgear.parameter_names()`, e.g.
    `"torque"`, `"bearing_damping_ratio"`, `"gear.inertia"`, `"error_phases[0]"`), its
    bounds (SI) and whether it is sampled uniformly (`"linear"`) or log-uniformly
    (`"log"`, bounds positive)."""

    name: str
    low: float
    high: float
    scale: str = "linear"

    def __post_init__(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(
                f"unknown {self.name!r}: need finite low < high, got {self.low}, {self.high}"
            )
        if self.scale not in ("linear", "log"):
            raise ValueError(f"unknown {self.name!r}: scale must be 'linear' or 'log'")
        if self.scale == "log" and self.low <= 0:
            raise ValueError(f"unknown {self.name!r}: a log scale needs low > 0")

    def from_unit(self, u, xp=np):
        """Values at unit coordinates `u` in [0, 1] (`xp`: `numpy` or `jax.numpy`)."""
        if self.scale == "log":
            return xp.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        return self.low + u * (self.high - self.low)

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        """Unit coordinates of values `x`."""
        if self.scale == "log":
            return (np.log(x) - np.log(self.low)) / (np.log(self.high) - np.log(self.low))
        return (np.asarray(x) - self.low) / (self.high - self.low)


def _parse_motion(text: str) -> str:
    text = text.strip().lower()
    if text.startswith("period-"):
        try:
            n = int(text[len("period-") :])
        except ValueError:
            n = 0
        if n < 1:
            raise ValueError(f"motion {text!r}: period-N needs a whole N >= 1")
        return f"period-{n}"
    if text not in MOTIONS:
        raise ValueError(f"motion {text!r}: expected one of {', '.join(MOTIONS)}")
    return text


def motion_matches(expected: Sequence[str], motion: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Whether each point's motion (`sweep` codes) and period meet any of the `expected`
    classes (`MOTIONS`), elementwise."""
    motion, period = np.asarray(motion), np.asarray(period)
    periodic = motion == MOTION_PERIODIC
    hit = np.zeros(np.broadcast(motion, period).shape, bool)
    for name in expected:
        if name == "periodic":
            hit |= periodic
        elif name.startswith("period-"):
            hit |= periodic & (period == int(name[len("period-") :]))
        elif name == "aperiodic":
            hit |= (motion != MOTION_PERIODIC) & (motion != 0)
        else:
            hit |= motion == MOTION_NAMES.index(name)
    return hit


def _check_held(where: str, at: Mapping[str, float]) -> None:
    """Held values must be finite: a missing one is the model's, never NaN."""
    for name, value in at.items():
        if not math.isfinite(value):
            raise ValueError(f"{where}: the held {name} must be finite, got {value}")


@dataclasses.dataclass(frozen=True)
class Landmark:
    """An expected motion class: at the operating point `at` (parameter name -> SI value),
    or at `points` equally spaced values of `parameter` over `interval` (ends included;
    the midpoint for one point) with `at` held. `motion`: the accepted classes
    (`MOTIONS`); `weight` its weight in the matched fraction."""

    name: str
    motion: tuple[str, ...]
    at: Mapping[str, float] = dataclasses.field(default_factory=dict)
    parameter: str | None = None
    interval: tuple[float, float] | None = None
    points: int = 1
    weight: float = 1.0

    def __post_init__(self):
        motions = (self.motion,) if isinstance(self.motion, str) else tuple(self.motion)
        if not motions:
            raise ValueError(f"landmark {self.name!r}: give the expected motion")
        object.__setattr__(self, "motion", tuple(_parse_motion(m) for m in motions))
        object.__setattr__(self, "at", dict(self.at))
        _check_held(f"landmark {self.name!r}", self.at)
        if (self.parameter is None) != (self.interval is None):
            raise ValueError(f"landmark {self.name!r}: an interval needs its parameter")
        if self.interval is not None:
            lo, hi = map(float, self.interval)
            if not lo <= hi:
                raise ValueError(f"landmark {self.name!r}: the interval needs from <= to")
            object.__setattr__(self, "interval", (lo, hi))
            if self.parameter in self.at:
                raise ValueError(f"landmark {self.name!r}: {self.parameter} is both swept and held")
        if self.points < 1:
            raise ValueError(f"landmark {self.name!r}: points must be >= 1")
        if not self.weight > 0:
            raise ValueError(f"landmark {self.name!r}: weight must be positive")

    def operating_points(self) -> list[dict[str, float]]:
        """The operating points, each a dict of parameter values."""
        if self.interval is None:
            return [dict(self.at)] * self.points
        lo, hi = self.interval
        values = [(lo + hi) / 2] if self.points == 1 else np.linspace(lo, hi, self.points)
        return [{**self.at, self.parameter: float(v)} for v in values]

    def score(self, points: DesignPoints, columns: np.ndarray) -> np.ndarray:
        """Per candidate, the fraction of this landmark's points (the `columns` of
        `points`, shape `(candidate, point)`) whose motion is one of the expected."""
        motion, period = np.asarray(points.motion), np.asarray(points.period)
        return motion_matches(self.motion, motion[:, columns], period[:, columns]).mean(1)

    def report(self, points: DesignPoints, candidate: int, columns, score: float) -> dict:
        """What `Calibration.target_report` says of this landmark for one candidate."""
        return {
            "target": self.name,
            "kind": "landmark",
            "expected": " or ".join(self.motion),
            "found": _found(points, candidate, columns),
            "fraction": float(score),
            "met": float(score) == 1.0,
        }


@dataclasses.dataclass(frozen=True)
class MeasuredCurve:
    """A measured curve: `output` (`CURVE_OUTPUTS`) at `values` of `parameter` with `at`
    held; `measured` the measured values (SI), `weights` per value (default equal),
    `weight` the curve's weight among the curves."""

    name: str
    parameter: str
    values: tuple[float, ...]
    measured: tuple[float, ...]
    output: str = "dte_rms"
    weights: tuple[float, ...] | None = None
    at: Mapping[str, float] = dataclasses.field(default_factory=dict)
    weight: float = 1.0

    def __post_init__(self):
        values = tuple(map(float, self.values))
        measured = tuple(map(float, self.measured))
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "measured", measured)
        object.__setattr__(self, "at", dict(self.at))
        _check_held(f"curve {self.name!r}", self.at)
        if not values or len(values) != len(measured):
            raise ValueError(
                f"curve {self.name!r}: values and measured need the same non-zero length"
            )
        if not all(map(math.isfinite, values + measured)):
            raise ValueError(f"curve {self.name!r}: values and measured must be finite")
        if self.output not in CURVE_OUTPUTS:
            raise ValueError(
                f"curve {self.name!r}: output must be one of {', '.join(CURVE_OUTPUTS)}"
            )
        if self.weights is not None:
            weights = tuple(map(float, self.weights))
            if len(weights) != len(values) or min(weights) < 0 or sum(weights) <= 0:
                raise ValueError(
                    f"curve {self.name!r}: weights need one non-negative value per point"
                )
            object.__setattr__(self, "weights", weights)
        if self.parameter in self.at:
            raise ValueError(f"curve {self.name!r}: {self.parameter} is both swept and held")
        if not self.weight > 0:
            raise ValueError(f"curve {self.name!r}: weight must be positive")

    def operating_points(self) -> list[dict[str, float]]:
        return [{**self.at, self.parameter: v} for v in self.values]

    def point_weights(self) -> np.ndarray:
        w = np.ones(len(self.values)) if self.weights is None else np.asarray(self.weights)
        return w / w.sum()

    def scale(self) -> float:
        """The RMS of the measured values: residuals are relative to it."""
        return float(np.sqrt(np.mean(np.square(self.measured)))) or 1.0

    def score(self, points: DesignPoints, columns: np.ndarray) -> np.ndarray:
        """Per candidate, the weighted mean squared residual of the simulated curve at this
        curve's points (the `columns` of `points`) relative to `scale` (inf where a point
        is missing)."""
        simulated = curve_values(points, self.output)[:, columns]
        residual = (simulated - np.asarray(self.measured)) / self.scale()
        return np.where(np.isfinite(residual), residual**2, np.inf) @ self.point_weights()

    def report(self, points: DesignPoints, candidate: int, columns, score: float) -> dict:
        """What `Calibration.target_report` says of this curve for one candidate."""
        return {
            "target": self.name,
            "kind": "curve",
            "expected": f"{self.output} (measured)",
            "found": _found(points, candidate, columns),
            "simulated": curve_values(points, self.output)[candidate, columns].tolist(),
            "relative_rms_residual": float(np.sqrt(score)),
            "met": None,
        }


@dataclasses.dataclass(frozen=True)
class CalibrationSearch:
    """Options of the search: `samples` Sobol candidates (a power of two keeps the
    sample balanced) from `seed`; `rounds` local rounds, each sampling `local_samples`
    candidates around each of the `keep` best so far in a box of `shrink^round` of the
    bounds; `gradient_steps` Levenberg-Marquardt steps on the curves (0 skips them);
    `curve_weight` of the misfit in the score; `sensitivity_step`, the fraction of each
    range by which the polish (and the sensitivity) moves an input, and `polish_passes`
    the most passes that move the best set; `include_base` evaluates the model's
    own values of the unknowns as a candidate (clipped to the bounds); `horizon` and
    `lanes` of the batched engine; `chunk_size` points per compiled chunk."""

    samples: int = 64
    seed: int = 0
    rounds: int = 2
    keep: int = 4
    local_samples: int = 16
    shrink: float = 0.3
    gradient_steps: int = 4
    curve_weight: float = 1.0
    sensitivity_step: float = 0.05
    polish_passes: int = 4
    include_base: bool = True
    horizon: ScreeningHorizon = CALIBRATION_HORIZON
    lanes: int = 32
    chunk_size: int = 256

    def __post_init__(self):
        checks = {
            "samples": self.samples >= 1,
            "rounds": self.rounds >= 0,
            "keep": self.keep >= 1,
            "local_samples": self.local_samples >= 1,
            "shrink": 0 < self.shrink < 1,
            "gradient_steps": self.gradient_steps >= 0,
            "curve_weight": self.curve_weight >= 0,
            "sensitivity_step": 0 < self.sensitivity_step <= 0.5,
            "polish_passes": self.polish_passes >= 0,
            "lanes": self.lanes >= 1,
            "chunk_size": self.chunk_size >= 1,
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"search.{name} = {getattr(self, name)!r} is out of range")


@dataclasses.dataclass(frozen=True)
class CalibrationProblem:
    """Unknowns, targets and search options (see `load_problem` for the TOML form)."""

    unknowns: tuple[UnknownInput, ...]
    landmarks: tuple[Landmark, ...] = ()
    curves: tuple[MeasuredCurve, ...] = ()
    search: CalibrationSearch = CalibrationSearch()

    def __post_init__(self):
        object.__setattr__(self, "unknowns", tuple(self.unknowns))
        object.__setattr__(self, "landmarks", tuple(self.landmarks))
        object.__setattr__(self, "curves", tuple(self.curves))
        if not self.unknowns:
            raise ValueError("a calibration needs at least one unknown")
        if not self.landmarks and not self.curves:
            raise ValueError("a calibration needs at least one landmark or curve")
        names = [u.name for u in self.unknowns]
        if len(set(names)) != len(names):
            raise ValueError(f"unknowns repeat a name: {names}")
        for target in self.targets:
            for point in target.operating_points():
                clash = sorted(set(point) & set(names))
                if clash:
                    raise ValueError(
                        f"target {target.name!r} holds {', '.join(clash)}, which is unknown"
                    )

    @property
    def targets(self) -> tuple[Landmark | MeasuredCurve, ...]:
        return self.landmarks + self.curves

    def columns(self) -> tuple[str, ...]:
        """The parameter names of the evaluation table: the unknowns, then every name the
        targets set, in order of appearance."""
        names = [u.name for u in self.unknowns]
        for target in self.targets:
            for point in target.operating_points():
                names += [n for n in point if n not in names]
        return tuple(names)

    def target_points(self) -> list[tuple[int, dict[str, float]]]:
        """`(target index, operating point)` of every point a candidate is evaluated at."""
        return [(t, p) for t, target in enumerate(self.targets) for p in target.operating_points()]


# ----------------------------------------------------------------------------------------
# TOML
# ----------------------------------------------------------------------------------------

_UNKNOWN_KEYS = {"name", "low", "high", "scale"}
_LANDMARK_KEYS = {"name", "motion", "set", "parameter", "from", "to", "points", "weight"}
_CURVE_KEYS = {"name", "parameter", "values", "measured", "output", "weights", "set", "weight"}
_HORIZON_KEYS = {f.name for f in dataclasses.fields(ScreeningHorizon)}
_SEARCH_KEYS = {f.name for f in dataclasses.fields(CalibrationSearch)} - {"horizon"}


def _check_keys(where: str, table: Mapping, allowed: set[str]) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise ValueError(f"{where}: unknown key {extra[0]!r}; keys: {', '.join(sorted(allowed))}")


def _numbers(where: str, table: Mapping) -> dict[str, float]:
    out = {}
    for key, value in table.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{where}: {key} must be a number, got {value!r}")
        out[key] = float(value)
    return out


def problem_from_dict(data: Mapping[str, Any], source: str = "targets") -> CalibrationProblem:
    """A `CalibrationProblem` from the parsed TOML tables (see `load_problem`).

    **Raises:** `ValueError` naming the table and key that is wrong."""
    _check_keys(source, data, {"search", "unknown", "landmark", "curve", "title"})
    search_table = dict(data.get("search", {}))
    horizon_table = search_table.pop("horizon", {})
    _check_keys(f"{source} [search]", search_table, _SEARCH_KEYS)
    _check_keys(f"{source} [search.horizon]", horizon_table, _HORIZON_KEYS)
    try:
        horizon = dataclasses.replace(CALIBRATION_HORIZON, **horizon_table)
        search = CalibrationSearch(**search_table, horizon=horizon)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{source} [search]: {error}") from None
    unknowns, landmarks, curves = [], [], []
    for k, table in enumerate(data.get("unknown", [])):
        where = f"{source} [[unknown]] {k + 1}"
        _check_keys(where, table, _UNKNOWN_KEYS)
        try:
            unknowns.append(
                UnknownInput(
                    str(table["name"]),
                    float(table["low"]),
                    float(table["high"]),
                    str(table.get("scale", "linear")),
                )
            )
        except KeyError as error:
            raise ValueError(f"{where}: missing key {error.args[0]!r}") from None
    for k, table in enumerate(data.get("landmark", [])):
        where = f"{source} [[landmark]] {k + 1}"
        _check_keys(where, table, _LANDMARK_KEYS)
        if "motion" not in table:
            raise ValueError(f"{where}: missing key 'motion'")
        interval = None
        if "from" in table or "to" in table:
            if "from" not in table or "to" not in table or "parameter" not in table:
                raise ValueError(f"{where}: an interval needs parameter, from and to")
            interval = (float(table["from"]), float(table["to"]))
        landmarks.append(
            Landmark(
                name=str(table.get("name", f"landmark {k + 1}")),
                motion=table["motion"],
                at=_numbers(f"{where} set", table.get("set", {})),
                parameter=table.get("parameter") if interval is not None else None,
                interval=interval,
                points=int(table.get("points", 1)),
                weight=float(table.get("weight", 1.0)),
            )
        )
    for k, table in enumerate(data.get("curve", [])):
        where = f"{source} [[curve]] {k + 1}"
        _check_keys(where, table, _CURVE_KEYS)
        for key in ("parameter", "values", "measured"):
            if key not in table:
                raise ValueError(f"{where}: missing key {key!r}")
        curves.append(
            MeasuredCurve(
                name=str(table.get("name", f"curve {k + 1}")),
                parameter=str(table["parameter"]),
                values=tuple(table["values"]),
                measured=tuple(table["measured"]),
                output=str(table.get("output", "dte_rms")),
                weights=None if "weights" not in table else tuple(table["weights"]),
                at=_numbers(f"{where} set", table.get("set", {})),
                weight=float(table.get("weight", 1.0)),
            )
        )
    return CalibrationProblem(tuple(unknowns), tuple(landmarks), tuple(curves), search)


def load_problem(path: str | Path) -> CalibrationProblem:
    """Read a calibration problem from a TOML file:

        [search]                  # optional: fields of `CalibrationSearch`
        samples = 64
        [search.horizon]          # optional: fields of `ScreeningHorizon`
        transient = 400
        [[unknown]]               # one table per unknown input
        name = "torque"
        low = 5.0
        high = 100.0
        scale = "log"             # optional, "linear" by default
        [[landmark]]              # an expected motion class
        name = "period-2 window"
        motion = "period-2"       # or a list of accepted classes
        parameter = "speed"       # optional: an interval of a parameter,
        from = 10230.0            #   `points` values from `from` to `to`
        to = 10290.0
        points = 3
        set = { backlash = 1e-5 } # the values held
        [[curve]]                 # a measured curve
        parameter = "speed"
        values = [3000.0, 4000.0]
        measured = [1.2e-6, 1.5e-6]
        output = "dte_rms"        # optional; `CURVE_OUTPUTS`
        weights = [1.0, 2.0]      # optional

    **Raises:** `ValueError` naming the file, table and key that is wrong.
    """
    import tomllib

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as error:
        raise ValueError(f"{path}: cannot read ({error.strerror})") from None
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML ({error})") from None
    return problem_from_dict(data, str(path))


# ----------------------------------------------------------------------------------------
# Scoring
# ----------------------------------------------------------------------------------------


@dataclasses.dataclass
class Scores:
    """Per candidate: `score`, `matched` (weighted fraction of landmark points met),
    `misfit` (weighted relative mean squared curve residual), each `(candidate,)`, and
    `target` the per-target match fraction (landmarks) or mean squared relative residual
    (curves), `(candidate, target)`."""

    score: np.ndarray
    matched: np.ndarray
    misfit: np.ndarray
    target: np.ndarray


def score_points(
    problem: CalibrationProblem, points: DesignPoints, curve_weight: float | None = None
) -> Scores:
    """Score candidates from their point results (`DesignPoints` of shape `(candidate,
    point)`, the points of `problem.target_points()`)."""
    curve_weight = problem.search.curve_weight if curve_weight is None else curve_weight
    owners = np.asarray([t for t, _ in problem.target_points()])
    n_candidates = np.asarray(points.motion).shape[0]
    per_target = np.zeros((n_candidates, len(problem.targets)))
    for t, target in enumerate(problem.targets):
        per_target[:, t] = target.score(points, np.flatnonzero(owners == t))
    n_l = len(problem.landmarks)
    matched = np.ones(n_candidates)
    if n_l:
        w = np.asarray([lm.weight for lm in problem.landmarks])
        matched = per_target[:, :n_l] @ w / w.sum()
    misfit = np.zeros(n_candidates)
    if problem.curves:
        w = np.asarray([c.weight for c in problem.curves])
        misfit = per_target[:, n_l:] @ w / w.sum()
    score = (1 - matched) + curve_weight * misfit
    score = np.where(np.isnan(score), np.inf, score)
    return Scores(score, matched, misfit, per_target)


# ----------------------------------------------------------------------------------------
# Evaluation
# ----------------------------------------------------------------------------------------


def _base_values(model, names: Sequence[str]) -> np.ndarray:
    return np.asarray([float(parse_parameter(model, n).value(model)) for n in names])


def candidate_table(model, problem: CalibrationProblem, candidates: np.ndarray) -> np.ndarray:
    """The evaluation table of `candidates (candidate, input)`: one row per candidate
    and target point, candidate-major, the candidates' model inputs (the unknowns, or what
    `_model_inputs` derives from them) and then the held columns of `problem.columns()`;
    a held column a point does not set keeps the model's value."""
    held = held_values(problem)
    base = _base_values(model, problem.columns()[len(problem.unknowns) :])
    held = np.where(np.isnan(held), base[None], held)
    n_c, n_p = candidates.shape[0], held.shape[0]
    return np.concatenate(
        [np.repeat(candidates, n_p, 0), np.tile(held, (n_c, 1))], 1
    )  # (candidate * point, column)


def held_values(problem: CalibrationProblem) -> np.ndarray:
    """The held columns (`problem.columns()` after the unknowns) of each target point,
    shape `(point, column)`; NaN where a point leaves a column at the model's value."""
    columns = problem.columns()[len(problem.unknowns) :]
    rows = [[point.get(name, np.nan) for name in columns] for _, point in problem.target_points()]
    return np.asarray(rows, np.float64).reshape(len(rows), len(columns))


def evaluate_candidates(
    model,
    problem: CalibrationProblem,
    candidates: np.ndarray,
    *,
    store=None,
    progress: bool | Callable[[int, int], None] = False,
    bodies: GearBodies | None = None,
) -> DesignPoints:
    """Point results of `candidates (candidate, unknown)` at every target point, shape
    `(candidate, point)`, from one batched evaluation. With `bodies`, unknown body rules
    set the gears' inertias (`jaxgear._design._bodies`)."""
    return _evaluate(model, problem, candidates, store, progress, bodies)[0]


def _evaluate(
    model, problem, candidates, store, progress, bodies
) -> tuple[DesignPoints, np.ndarray]:
    """`evaluate_candidates`, and whether each candidate's bodies can be built."""
    candidates = np.atleast_2d(np.asarray(candidates, np.float64))
    n_c = candidates.shape[0]
    names, candidates, buildable = _model_inputs(problem, candidates, bodies)
    held = problem.columns()[len(problem.unknowns) :]
    search = problem.search
    # Pad with copies of the last row to whole chunks of `chunk` rows, so that every stage
    # runs the same compiled chunk program (its shape is the chunk's).
    n_p = len(problem.target_points())
    devices = len(jax.local_devices())
    chunk = -(-max(search.chunk_size, n_p) // devices) * devices
    table = candidate_table(model, problem, candidates)
    rows = -(-table.shape[0] // chunk) * chunk
    table = np.concatenate([table, np.repeat(table[-1:], rows - table.shape[0], 0)])
    points = evaluate_points(
        model,
        (*names, *held),
        table,
        horizon=search.horizon,
        engine=Queue(lanes=search.lanes),
        chunk_size=chunk,
        store=store,
        progress=progress,
        dte_orders=any(c.output.startswith("dte_order_") for c in problem.curves),
        kind="calibration",
    )
    points = jax.tree_util.tree_map(lambda a: np.asarray(a)[: n_c * n_p], points)
    return _reshape(points, n_c), buildable


def _model_inputs(
    problem: CalibrationProblem, candidates: np.ndarray, bodies: GearBodies | None
) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """The model inputs that `candidates (candidate, unknown)` set, their values, and
    whether each candidate's bodies can be built: the unknowns themselves, with body rules
    replaced by the inertias of the bodies they make (all buildable without bodies)."""
    names = tuple(u.name for u in problem.unknowns)
    if bodies is None or not bodies.derives(names):
        return names, candidates, np.ones(candidates.shape[0], bool)
    inertias, buildable = bodies.inertias(names, candidates)
    keep = [k for k, n in enumerate(names) if bodies.field(n) is None]
    return (
        (*(names[k] for k in keep), *inertias),
        np.concatenate([candidates[:, keep], np.stack(list(inertias.values()), 1)], 1),
        buildable,
    )


def _worst_where_infeasible(scores: Scores, ok: np.ndarray) -> Scores:
    return dataclasses.replace(scores, score=np.where(ok, scores.score, np.inf))


def _reshape(points: DesignPoints, n_candidates: int) -> DesignPoints:
    return jax.tree_util.tree_map(
        lambda a: np.asarray(a).reshape(n_candidates, -1, *np.shape(a)[1:]), points
    )


def _concat(parts: Sequence[DesignPoints]) -> DesignPoints:
    return jax.tree_util.tree_map(lambda *a: np.concatenate(a, 0), *parts)


# ----------------------------------------------------------------------------------------
# The search
# ----------------------------------------------------------------------------------------


def _sobol(d: int, n: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc

    return qmc.Sobol(d=d, scramble=True, seed=seed).random(n)


def _to_values(problem, unit: np.ndarray) -> np.ndarray:
    unit = np.clip(unit, 0.0, 1.0)
    return np.stack([u.from_unit(unit[:, i]) for i, u in enumerate(problem.unknowns)], 1)


def _to_unit(problem, values: np.ndarray) -> np.ndarray:
    return np.stack([u.to_unit(values[:, i]) for i, u in enumerate(problem.unknowns)], 1)


def _local_candidates(problem, centres: np.ndarray, half_width: float, seed: int) -> np.ndarray:
    """`local_samples` Sobol candidates in the unit box of `half_width` about each centre
    (unit coordinates), clipped to the bounds."""
    d = centres.shape[1]
    n = problem.search.local_samples
    out = []
    for k, centre in enumerate(centres):
        u = _sobol(d, n, seed + 7919 * (k + 1))
        out.append(np.clip(centre + (2 * u - 1) * half_width, 0.0, 1.0))
    return np.concatenate(out, 0)


class Calibration:
    """The outcome of `calibrate`.

    - `problem`: the `CalibrationProblem`; `names`: the unknowns.
    - `candidates`: every candidate evaluated, SI, `(candidate, unknown)`; `stage` which
      stage proposed it (`STAGES`).
    - `points`: their `DesignPoints`, `(candidate, point)`; `scores`: `Scores`.
    - `order`: candidate indices, best first. `best`: the best candidate's values.
    - `sensitivity`: `(unknown, 2)` scores of the best set with each input moved down and
      up by `search.sensitivity_step` of its range (clipped to the bounds), from the last
      polish pass; `sensitivity_values` the moved values.
    - `seconds`: wall time; `gradient_note`: what the gradient stage did.
    - `bodies`: the `GearBodies` the calibration derived inertias from, or `None`.
    """

    STAGES = ("base", "sobol", "local", "gradient", "polish")

    def __init__(
        self, problem, candidates, stage, points, scores, seconds, gradient_note, bodies=None
    ):
        self.problem = problem
        self.bodies = bodies
        self.names = tuple(u.name for u in problem.unknowns)
        self.candidates = candidates
        self.stage = stage
        self.points = points
        self.scores = scores
        self.seconds = seconds
        self.gradient_note = gradient_note
        self.order = np.argsort(scores.score, kind="stable")
        best = self.order[0]
        d = len(self.names)
        polish = np.flatnonzero(np.asarray(stage) == self.STAGES.index("polish"))
        if polish.size >= 2 * d:
            last = polish[-2 * d :]
            self.sensitivity = scores.score[last].reshape(d, 2)
            moved = candidates[last].reshape(d, 2, d)
            self.sensitivity_values = moved[np.arange(d), :, np.arange(d)]
        else:
            self.sensitivity = np.full((d, 2), np.nan)
            self.sensitivity_values = np.full((d, 2), np.nan)
        self.best = candidates[best]
        self.best_index = int(best)

    @property
    def n_points(self) -> int:
        return int(np.asarray(self.points.motion).size)

    def target_report(self, index: int | None = None) -> list[dict[str, Any]]:
        """Per target of candidate `index` (default the best): its name, kind, what was
        expected, what was found per point, and whether it was met (a landmark: every
        point; a curve: its relative RMS residual)."""
        i = self.best_index if index is None else int(index)
        owners = np.asarray([t for t, _ in self.problem.target_points()])
        return [
            target.report(self.points, i, np.flatnonzero(owners == t), self.scores.target[i, t])
            for t, target in enumerate(self.problem.targets)
        ]

    def summary(self, top: int = 3) -> dict[str, Any]:
        """JSON-ready: cost, the `top` sets with their scores, the best set's targets and
        its sensitivity."""
        rows, seen = [], []
        for i in self.order:
            if len(rows) == top:
                break
            if any(np.array_equal(self.candidates[i], self.candidates[j]) for j in seen):
                continue  # a clipped move can repeat a candidate
            seen.append(i)
            rows.append(
                {
                    "values": dict(zip(self.names, map(float, self.candidates[i]), strict=True)),
                    "score": float(self.scores.score[i]),
                    "matched": float(self.scores.matched[i]),
                    "misfit": float(self.scores.misfit[i]),
                    "stage": self.STAGES[int(self.stage[i])],
                }
            )
        sensitivity = {}
        for k, name in enumerate(self.names):
            lo, hi = self.sensitivity_values[k]
            sensitivity[name] = {
                "down": {"value": float(lo), "score": float(self.sensitivity[k, 0])},
                "up": {"value": float(hi), "score": float(self.sensitivity[k, 1])},
            }
        n_c = self.candidates.shape[0]
        return {
            "candidates": int(n_c),
            "points": self.n_points,
            "seconds": float(self.seconds),
            "candidates_per_minute": 60 * n_c / self.seconds if self.seconds > 0 else None,
            "best": rows,
            "targets": self.target_report(),
            "sensitivity": sensitivity,
            "gradient": self.gradient_note,
            "bodies": self.bodies_of_best(),
        }

    def bodies_of_best(self) -> dict[str, dict[str, float]]:
        """`{gear: {dimension: mm}}` of the best set's bodies, where body models give
        the gears' inertias (`GearBlank.dimensions`, with the part's mass in kg and its
        inertia in kg m^2)."""
        if self.bodies is None:
            return {}
        out = {}
        for which in self.bodies.bodies:
            blank = self.bodies.blank(self.names, self.best, which)
            out[which] = {
                **blank.dimensions(),
                "mass_kg": float(blank.mass),
                "inertia_kg_m2": float(blank.inertia),
            }
        return out

    def report(self, top: int = 3) -> str:
        """A plain-text report: the best sets, each target of the best met or missed, and
        the sensitivity of the score to each input."""
        s = self.summary(top)
        lines = [
            f"{s['candidates']} candidates, {s['points']} points in {s['seconds']:.1f} s "
            f"({s['candidates_per_minute']:.1f} candidates/min)"
        ]
        for rank, row in enumerate(s["best"], 1):
            values = ", ".join(f"{k}={v:.6g}" for k, v in row["values"].items())
            lines.append(
                f"#{rank} score {row['score']:.4f} (landmarks {100 * row['matched']:.1f} %, "
                f"misfit {row['misfit']:.4g}, {row['stage']}): {values}"
            )
        lines.append("targets of the best set:")
        for row in s["targets"]:
            if row["kind"] == "landmark":
                verdict = (
                    "met" if row["met"] else f"missed ({100 * row['fraction']:.0f} % of points)"
                )
                lines.append(
                    f"  {row['target']}: expected {row['expected']}, found "
                    f"{_compress(row['found'])}: {verdict}"
                )
            else:
                lines.append(
                    f"  {row['target']}: relative RMS residual "
                    f"{100 * row['relative_rms_residual']:.2f} % ({_compress(row['found'])})"
                )
        if not np.all(np.isnan(self.sensitivity)):
            lines.append("sensitivity of the score (input moved down / up):")
            for name, entry in s["sensitivity"].items():
                lines.append(
                    f"  {name}: {entry['down']['value']:.6g} -> {entry['down']['score']:.4f}, "
                    f"{entry['up']['value']:.6g} -> {entry['up']['score']:.4f}"
                )
        if s["gradient"]:
            lines.append(f"gradient stage: {s['gradient']}")
        if self.bodies is not None:
            for which, text in self.bodies.describe(self.names, self.best).items():
                lines.append(
                    f"{which} body of the best set ({type(self.bodies.bodies[which]).__name__}):"
                )
                lines += [f"  {line}" for line in text.splitlines()]
        return "\n".join(lines)

    def to_dataset(self):
        """An `xarray.Dataset`: candidates, their stage, scores, per-target results and
        per-point motion, period and measures; the problem and summary as attributes."""
        import json

        import xarray as xr

        p = self.points
        targets = [t.name for t in self.problem.targets]
        owners = np.asarray([t for t, _ in self.problem.target_points()])
        data = {
            "inputs": (("candidate", "unknown"), self.candidates),
            "stage": (
                ("candidate",),
                np.asarray(self.stage, np.int8),
                {"flag_meanings": " ".join(self.STAGES)},
            ),
            "score": (("candidate",), self.scores.score),
            "matched": (("candidate",), self.scores.matched),
            "misfit": (("candidate",), self.scores.misfit),
            "target_result": (("candidate", "target"), self.scores.target),
            "motion": (("candidate", "point"), np.asarray(p.motion)),
            "period": (("candidate", "point"), np.asarray(p.period)),
            "dte_rms": (("candidate", "point"), np.asarray(p.dte_rms), {"units": "m"}),
            "dte_peak_to_peak": (
                ("candidate", "point"),
                np.asarray(p.dte_peak_to_peak),
                {"units": "m"},
            ),
            "mesh_force_rms": (
                ("candidate", "point"),
                np.asarray(p.mesh_force_rms),
                {"units": "N"},
            ),
            "lyapunov_per_period": (("candidate", "point"), np.asarray(p.lyapunov_per_period)),
            "point_target": (("point",), owners),
        }
        columns = self.problem.columns()
        table = held_values(self.problem)
        for k, name in enumerate(columns[len(self.names) :]):
            data[f"held_{name}"] = (("point",), table[:, k])
        return xr.Dataset(
            data,
            coords={
                "unknown": list(self.names),
                "target": targets,
                "candidate": np.arange(self.candidates.shape[0]),
            },
            attrs={
                "title": "jaxgear calibration",
                "best": json.dumps(dict(zip(self.names, map(float, self.best), strict=True))),
                "summary": json.dumps(self.summary(), default=float),
                "problem": json.dumps(dataclasses.asdict(self.problem), default=str),
            },
        )


def _found(points: DesignPoints, candidate: int, columns) -> list[str]:
    """The motion labels of one candidate at the points `columns`."""
    motion = np.asarray(points.motion)[candidate]
    period = np.asarray(points.period)[candidate]
    return [_motion_label(motion[c], period[c]) for c in columns]


def _motion_label(code, period) -> str:
    code, period = int(code), int(period)
    if code == MOTION_PERIODIC:
        return f"period-{period}"
    return MOTION_NAMES[code]


def _compress(labels: Sequence[str]) -> str:
    """`["period-1", "period-1", "chaotic"]` -> `"period-1 x2, chaotic"`."""
    parts: list[list] = []
    for label in labels:
        if parts and parts[-1][0] == label:
            parts[-1][1] += 1
        else:
            parts.append([label, 1])
    return ", ".join(label if n == 1 else f"{label} x{n}" for label, n in parts)


def calibrate(
    model,
    problem: CalibrationProblem,
    *,
    store: str | Path | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    bodies: GearBodies | None = None,
) -> Calibration:
    """Find the unknown inputs of `model` that best meet the targets of `problem`.

    **Arguments:**

    - `model`: a `HelicalPairDynamics` or a `GearTrain` with every other input set.
    - `problem`: a `CalibrationProblem` (`load_problem` reads one from TOML).
    - `store`: a directory: each stage's finished chunks are written under it as they
      finish, and a rerun of the same calibration resumes from them.
    - `progress`: a callback `(stage, done, total)`.
    - `bodies`: the `GearBodies` of the pair's gears, where body models give their
      inertias: unknowns `<gear>.body_<rule>` are then the bodies' design rules, and a
      candidate whose body cannot be built scores worst.

    **Returns:** a `Calibration`.

    **Raises:** `ValueError` for an unknown or held name the model does not have, bounds
    or values the model refuses, body rules outside their model's bounds, or an unknown
    inertia of a gear whose body gives it.
    """
    t0 = time.perf_counter()
    search = problem.search
    _check_unknowns(model, problem, bodies)
    root = None if store is None else Path(store)
    d = len(problem.unknowns)
    parts: list[DesignPoints] = []
    candidates: list[np.ndarray] = []
    stages: list[np.ndarray] = []
    buildable: list[np.ndarray] = []

    def run(name: str, values: np.ndarray, number: int) -> Scores:
        sub = None if root is None else root / f"stage_{number:02d}_{name}"
        callback = None if progress is None else (lambda done, total: progress(name, done, total))
        pts, ok = _evaluate(model, problem, values, sub, callback or False, bodies)
        parts.append(pts)
        candidates.append(values)
        buildable.append(ok)
        stages.append(np.full(values.shape[0], Calibration.STAGES.index(name)))
        scores = score_points(problem, _concat(parts))
        return _worst_where_infeasible(scores, np.concatenate(buildable))

    first = []
    if search.include_base:
        base = _base_inputs(model, problem, bodies)
        lows = np.asarray([u.low for u in problem.unknowns])
        highs = np.asarray([u.high for u in problem.unknowns])
        first.append(("base", np.clip(base, lows, highs)[None]))
    first.append(("sobol", _to_values(problem, _sobol(d, search.samples, search.seed))))
    number = 0
    for name, values in first:
        scores = run(name, values, number)
        number += 1
    for r in range(1, search.rounds + 1):
        all_values = np.concatenate(candidates, 0)
        order = np.argsort(scores.score, kind="stable")
        centres = _distinct(_to_unit(problem, all_values[order]), search.keep)
        half = 0.5 * search.shrink**r
        local = _local_candidates(problem, centres, half, search.seed + 1000 * r)
        scores = run("local", _to_values(problem, local), number)
        number += 1
    note = ""
    if problem.curves and search.gradient_steps > 0:
        all_values = np.concatenate(candidates, 0)
        best = all_values[int(np.argmin(scores.score))]
        proposals, note = _gradient_proposals(model, problem, best)
        if proposals.size:
            scores = run("gradient", proposals, number)
            number += 1
    # polish: coordinate moves from the best, while a move scores better (the last pass,
    # around the final best, is its sensitivity)
    for k in range(search.polish_passes + 1):
        all_values = np.concatenate(candidates, 0)
        best_score = float(np.min(scores.score))
        best = all_values[int(np.argmin(scores.score))]
        scores = run("polish", _sensitivity_candidates(problem, best), number + k)
        if not float(np.min(scores.score)) < best_score:
            break
    return Calibration(  # `scores`, of the last stage's run, covers every candidate
        problem,
        np.concatenate(candidates, 0),
        np.concatenate(stages),
        _concat(parts),
        scores,
        time.perf_counter() - t0,
        note,
        bodies,
    )


def _check_unknowns(model, problem: CalibrationProblem, bodies: GearBodies | None) -> None:
    """Names and bounds checked on the host, before any tracing: body rules by `bodies`,
    the others by the model."""
    if bodies is not None:
        bodies.check(problem.unknowns)
        rules = [u.name for u in problem.unknowns if bodies.field(u.name) is not None]
        if rules and problem.curves and problem.search.gradient_steps > 0:
            raise ValueError(
                f"unknowns {', '.join(rules)}: the gradient stage does not reach body rules "
                "(set search.gradient_steps = 0)"
            )
    for u in problem.unknowns:
        if bodies is not None and bodies.field(u.name) is not None:
            continue
        p = parse_parameter(model, u.name)
        _check_values(model, p, np.asarray([u.low, u.high]))


def _base_inputs(model, problem: CalibrationProblem, bodies: GearBodies | None) -> np.ndarray:
    """The model's (or its bodies') values of the unknowns."""
    out = []
    for u in problem.unknowns:
        found = None if bodies is None else bodies.field(u.name)
        if found is None:
            out.append(float(parse_parameter(model, u.name).value(model)))
        else:
            out.append(float(getattr(bodies.bodies[found[0]], found[1])))
    return np.asarray(out)


def assess(
    model, problem: CalibrationProblem, *, store=None, bodies: GearBodies | None = None
) -> Calibration:
    """Evaluate `model` as it is (its own values of the unknowns, not clipped) at every
    target of `problem`: a `Calibration` with that one candidate (stage `"base"`), whose
    `report()` and `target_report()` say which targets the model meets. `bodies` as in
    `calibrate`; without them, body rules among the unknowns are left out (the model is
    judged with the inertias it holds)."""
    t0 = time.perf_counter()
    if bodies is None:
        unknowns = tuple(u for u in problem.unknowns if GearBodies.field(u.name) is None)
        if not unknowns:
            raise ValueError(
                "unknowns: every unknown is a body rule; give bodies= to assess the model "
                "through them"
            )
        problem = dataclasses.replace(problem, unknowns=unknowns)
    _check_unknowns(model, problem, bodies)
    values = _base_inputs(model, problem, bodies)[None]
    points, buildable = _evaluate(model, problem, values, store, False, bodies)
    return Calibration(
        problem,
        values,
        np.zeros(1, np.int64),
        points,
        _worst_where_infeasible(score_points(problem, points), buildable),
        time.perf_counter() - t0,
        "",
        bodies,
    )


def _distinct(unit_sorted: np.ndarray, keep: int) -> np.ndarray:
    """The first `keep` rows of `unit_sorted` that are not repeats."""
    out: list[np.ndarray] = []
    for row in unit_sorted:
        if all(np.max(np.abs(row - o)) > 1e-9 for o in out):
            out.append(row)
        if len(out) == keep:
            break
    return np.asarray(out)


def _sensitivity_candidates(problem, best: np.ndarray) -> np.ndarray:
    """The best set with each input moved down and up by `sensitivity_step` of its range
    (in unit coordinates, clipped): `(2 * unknown, unknown)`, input-major."""
    unit = _to_unit(problem, best[None])[0]
    h = problem.search.sensitivity_step
    rows = []
    for k in range(unit.size):
        for sign in (-1.0, 1.0):
            u = unit.copy()
            u[k] = np.clip(u[k] + sign * h, 0.0, 1.0)
            rows.append(u)
    return _to_values(problem, np.asarray(rows))


# ----------------------------------------------------------------------------------------
# Gradient refinement of the curves (periodic orbits, implicit function theorem)
# ----------------------------------------------------------------------------------------


def _with_inputs(model, problem, values, at):
    """`model` with the unknowns set to `values (unknown,)` (traceable) and the held
    values `at` set."""
    held = [(name, jnp.asarray(v)) for name, v in at.items() if name != "speed"]
    names = [u.name for u in problem.unknowns] + [name for name, _ in held]
    parameters = [parse_parameter(model, name) for name in names]
    return set_parameters(model, parameters, [*values, *(v for _, v in held)])


_ORBIT_MEASURES = (
    "dte_rms",
    "dte_peak_to_peak",
    "mesh_force_rms",
    *(f"dte_order_{k}" for k in DTE_ORDERS),
)


def _orbit_measure(output: str):
    """The `band_response` measure of a curve output: a name of `MEASURES`, or for
    `dte_order_k` the DTE amplitude at k times the mesh frequency over the orbit's samples
    (whole periods, end excluded), each mesh's at its own frequency and a train's meshes
    combined as the batched evaluation combines them (`combine_meshes`)."""
    if not output.startswith("dte_order_"):
        return output
    k = int(output[len("dte_order_") :])

    def measure(model, ts, ys):
        system = model.nondimensional()
        delta, _ = jax.vmap(system.mesh)(ts * system.time_scale, system.to_nondimensional(ys))
        dte = delta.reshape(ts.shape[0], -1) * system.length_scale  # (time, mesh)
        angle = 2 * jnp.pi * k * ts[:, None] * model.mesh_frequencies[None, :]
        cos, sin = jnp.mean(dte * jnp.cos(angle), 0), jnp.mean(dte * jnp.sin(angle), 0)
        amplitude = 2 * jnp.hypot(cos, sin)
        return combine_meshes(amplitude if model.reports_per_mesh else amplitude[0])

    return measure


def _gradient_proposals(model, problem, best: np.ndarray) -> tuple[np.ndarray, str]:
    """Levenberg-Marquardt iterates from `best` on the curves' weighted relative
    residuals, the residuals and their Jacobian (in unit coordinates of the unknowns) from
    the periodic orbits at the curve speeds (`band_response`, forward mode). Returns the
    iterates `(step, unknown)` for the batched evaluation to confirm, and a note."""
    curves = [c for c in problem.curves if c.parameter == "speed" and c.output in _ORBIT_MEASURES]
    if not curves:
        return np.zeros((0, best.size)), "skipped: no curve of an orbit measure against speed"
    curve_w = np.asarray([c.weight for c in problem.curves])
    curve_w = curve_w / curve_w.sum()

    def from_unit(u):
        return jnp.stack([k.from_unit(u[i], jnp) for i, k in enumerate(problem.unknowns)])

    horizon = problem.search.horizon
    weights = [
        jnp.sqrt(curve_w[problem.curves.index(c)] * c.point_weights()) / c.scale() for c in curves
    ]

    def residuals(u):
        values = from_unit(u)
        out, ok = [], []
        for c, w in zip(curves, weights, strict=True):
            m = _with_inputs(model, problem, values, c.at)
            band = band_response(
                m,
                jnp.asarray(c.values),
                measure=_orbit_measure(c.output),
                method="periodic",
                transient_periods=horizon.transient,
            )
            out.append(w * (band.values - jnp.asarray(c.measured)))
            ok.append(band.regular)
        return jnp.concatenate(out), jnp.concatenate(ok)

    value_and_jac = jax.jit(lambda u: (residuals(u), jax.jacfwd(lambda v: residuals(v)[0])(u)))
    u = _to_unit(problem, best[None])[0]
    damping = 1e-2
    iterates = []
    (r, ok), jac = value_and_jac(jnp.asarray(u))
    r, ok, jac = np.asarray(r), np.asarray(ok), np.asarray(jac)
    if not ok.all():
        return np.zeros((0, best.size)), (
            f"skipped: {int((~ok).sum())} of {ok.size} curve points are not stable period-1 "
            "orbits at the best set, so their gradient is not a sensitivity"
        )
    cost = float(r @ r)
    first = cost
    for _ in range(problem.search.gradient_steps):
        if not np.all(np.isfinite(jac)):
            break
        a = jac.T @ jac
        step = np.linalg.solve(a + damping * np.diag(np.diag(a) + 1e-12), -jac.T @ r)
        trial = np.clip(u + step, 0.0, 1.0)
        (r_t, ok_t), jac_t = value_and_jac(jnp.asarray(trial))
        r_t, ok_t = np.asarray(r_t), np.asarray(ok_t)
        cost_t = float(r_t @ r_t) if ok_t.all() else math.inf
        if cost_t < cost:
            u, r, jac, cost = trial, r_t, np.asarray(jac_t), cost_t
            damping = max(damping / 3, 1e-6)
            iterates.append(trial)
        else:
            damping *= 10
    note = (
        f"{len(iterates)} Levenberg-Marquardt steps kept of {problem.search.gradient_steps}; "
        f"periodic-orbit curve misfit {first:.4g} -> {cost:.4g}"
    )
    if not iterates:
        return np.zeros((0, best.size)), note
    return _to_values(problem, np.asarray(iterates)), note
