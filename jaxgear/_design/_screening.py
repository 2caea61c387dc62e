"""Global screening of a bounded design space: many designs, each at every speed of a band,
by finite-horizon simulation in the batched work-queue engine of the sweeps.

A design point is a row `(x_1, ..., x_var, speed)`; all rows of a screening go through one
compiled chunk program of `jaxgear._sweep._sweeps` (the same integration, motion classification
and Lyapunov exponent as `sweep`), so a screening of hundreds of designs compiles once and
is resumable from a `SweepStore`. Each point gives the RMS dynamic transmission error over
the kept window (a finite-horizon average: meaningful whether the motion is periodic or
not), its motion class and period, and the largest Lyapunov exponent per mesh period. For a
stable period-1 orbit that exponent is the logarithm of the largest Floquet multiplier
modulus, so the stability margin is screened too.

A design is ranked by its band mean RMS DTE times `1 + irregular_weight * f`, `f` the
fraction of its speeds that are not a period-1 orbit with the margin met: irregular speeds
count, they are not dropped.
"""

import dataclasses
import hashlib
import math
import time
from collections.abc import Callable, Sequence

import diffrax
import equinox as eqx
import jax
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._analysis._response import CHAOS_THRESHOLD, MAX_PERIOD
from .._solve._horizon import FixedTransient, Horizon
from .._solve._simulate import DEFAULT_SOLVER, STEPS_PER_PERIOD_LIMIT
from .._sweep._chunk import Queue
from .._sweep._plans import _independent_plan
from .._sweep._point import DTE_ORDERS, MOTION_PERIODIC, _check_values, _Numerics, parse_parameter
from .._sweep._sweeps import _compute, model_fingerprint
from ._objectives import combine_meshes


@dataclasses.dataclass(frozen=True)
class ScreeningHorizon:
    """The finite horizon of a screening point, in mesh periods: `transient` discarded,
    `kept` averaged (RMS DTE) and searched for a period, `lyapunov` averaged for the
    largest Lyapunov exponent after `lyapunov_transient` to align the tangent;
    `samples_per_period` samples per period for the RMS; `rtol`, `atol` of the queue
    engine's step control (nondimensional state)."""

    transient: int = 400
    kept: int = 32
    samples_per_period: int = 16
    lyapunov: int = 40
    lyapunov_transient: int = 10
    rtol: float = 1e-7
    atol: float = 1e-9


DEFAULT_HORIZON = ScreeningHorizon()
"""200 + 32 mesh periods: at the zhang2025 preset's 3 % bearing damping the slowest mode
decays by `0.97^200 = 2e-3` over the transient; the band mean RMS DTE of the preset from
this horizon differs from the 400 + 200-period sweep's by under 1 %."""


class DesignPoints(eqx.Module):
    """Finite-horizon results of designs at speeds, each of shape `(design, speed)`:
    `dte_rms`, `dte_peak_to_peak` (m), `mesh_force_rms` (N) over the kept window,
    `dte_orders` (m, the DTE amplitudes at the mesh orders `jaxgear._sweep._point.DTE_ORDERS`,
    order axis last),
    `mesh_force_max_abs` (N), `motion` (`jaxgear._sweep._point.MOTION_NAMES`), `period` (mesh
    periods, 0 aperiodic), `lyapunov_per_period` (largest exponent per mesh period),
    `status` (0 successful), `final_state` (SI state at the end, a multiple of the mesh
    period, shape `(design, speed, state)`)."""

    dte_rms: Float[Array, "design speed"]
    dte_peak_to_peak: Float[Array, "design speed"]
    dte_orders: Float[Array, "design speed order"]
    mesh_force_rms: Float[Array, "design speed"]
    mesh_force_max_abs: Float[Array, "design speed"]
    motion: Array
    period: Array
    lyapunov_per_period: Float[Array, "design speed"]
    status: Array
    final_state: Float[Array, "design speed state"]

    def period_one(self) -> np.ndarray:
        """Boolean `(design, speed)`: a period-1 orbit."""
        return (np.asarray(self.motion) == MOTION_PERIODIC) & (np.asarray(self.period) == 1)

    def regular(self, margin: float) -> np.ndarray:
        """Boolean `(design, speed)`: period-1 with the largest Lyapunov exponent per mesh
        period (the log of the largest Floquet multiplier modulus) below
        `log(1 - margin)`."""
        exponent = np.asarray(self.lyapunov_per_period)
        return self.period_one() & (exponent < math.log1p(-margin))


def evaluate_designs(
    space,
    designs: Float[ArrayLike, "design var"],
    speeds: Float[ArrayLike, " speed"],
    *,
    members: int = 1,
    seed: int = 0,
    horizon: ScreeningHorizon = DEFAULT_HORIZON,
    engine: Queue = Queue(lanes=32),
    chunk_size: int | None = None,
    store=None,
    progress: bool | Callable[[int, int], None] = False,
) -> DesignPoints:
    """Finite-horizon response of each design at each speed through the work-queue engine
    (one compiled chunk program for all points; `evaluate_points` of the rows
    `(design, speed)`, or `(design, speed, member)`).

    **Arguments:**

    - `space`: a `DesignSpace` (its `base` model and variable `names`).
    - `designs`: SI design values, shape `(design, var)`. `speeds`: rpm, shape `(speed,)`.
    - `members`: initial states per design and speed: the static equilibrium (from rest)
      first, then states drawn from `seed` in the base model's default box of initial
      states at that speed (the attractor search's box; the same draws for every design).
    - `horizon`, `engine`, `chunk_size`, `store`, `progress`: see `evaluate_points`.

    **Returns:** a `DesignPoints` of shape `(design, speed)`, or `(design, speed, member)`
    with `members > 1`.

    **Raises:** `ValueError` for designs or speeds of the wrong shape, or names the sweep
    engine does not know.
    """
    designs = np.asarray(designs, np.float64)
    speeds = np.asarray(speeds, np.float64)
    if designs.ndim != 2 or designs.shape[1] != len(space.names) or speeds.ndim != 1:
        raise ValueError(
            f"designs must have shape (design, {len(space.names)}) and speeds (speed,), got "
            f"{designs.shape} and {speeds.shape}"
        )
    if not isinstance(members, int | np.integer) or members < 1:
        raise ValueError(f"members must be an integer >= 1, got {members!r}")
    n_design, n_speed = designs.shape[0], speeds.size
    rows = np.tile(np.repeat(speeds, members), n_design)[:, None]
    table = np.concatenate(
        [np.repeat(designs, n_speed * members, 0), rows], 1
    )  # (design * speed * member, var + 1), design-major
    initial = None
    if members > 1:
        starts = _drawn_starts(space.base, speeds, members, seed)  # (speed, member, state)
        initial = np.tile(starts.reshape(n_speed * members, -1), (n_design, 1))
    points = evaluate_points(
        space.base,
        (*space.names, "speed"),
        table,
        horizon=horizon,
        engine=engine,
        chunk_size=chunk_size,
        store=store,
        progress=progress,
        kind="design screening",
        initial=initial,
    )
    shape = (n_design, n_speed) if members == 1 else (n_design, n_speed, members)
    return jax.tree_util.tree_map(lambda a: a.reshape(*shape, *a.shape[1:]), points)


def _drawn_starts(model, speeds, members: int, seed: int) -> np.ndarray:
    """`(speed, member, state)` SI initial states: NaN (from rest) first, then the draws
    of an attractor search's ensemble in the model's default box at each speed
    (`Ensemble.draws`)."""
    import jax.numpy as jnp

    from .._multistability._attractors import Ensemble

    family, ensemble = model.forced_family("speed"), Ensemble(members, seed)
    out = []
    for speed in speeds:
        draws = ensemble.draws(family, jnp.asarray(speed, jnp.float64)).copy()
        draws[0] = np.nan  # the static equilibrium of each design, as the engine starts
        out.append(draws)
    return np.stack(out)


def evaluate_points(
    model,
    names: Sequence[str],
    table: Float[ArrayLike, "point name"],
    *,
    horizon: ScreeningHorizon = DEFAULT_HORIZON,
    engine: Queue = Queue(lanes=32),
    chunk_size: int | None = None,
    store=None,
    progress: bool | Callable[[int, int], None] = False,
    devices: int | None = None,
    dte_orders: bool = False,
    kind: str = "points",
    initial: Float[ArrayLike, "point state"] | None = None,
) -> DesignPoints:
    """Finite-horizon response of `model` at each row of `table` (the values of the sweep
    parameters `names`, SI, speed in rpm), through the work-queue engine: one compiled
    chunk program for all rows, the same integration, motion classification and Lyapunov
    exponent as `sweep`.

    **Arguments:**

    - `model`: a `HelicalPairDynamics` or a `GearTrain`.
    - `names`: sweep parameter names (`jaxgear.parameter_names()`, or a train's paths).
    - `table`: shape `(point, len(names))`.
    - `horizon`: a `ScreeningHorizon`. `engine`: a `Queue`.
    - `chunk_size`: points per compiled chunk (default all points, at most 512).
    - `store`: a `SweepStore` or a directory: finished chunks are kept there and a rerun
      of the same evaluation resumes from them.
    - `progress`: as for `sweep`. `devices`: local devices to shard each chunk over
      (default all). `dte_orders`: also the DTE amplitudes at the mesh orders (else NaN;
      see `sweep`). `kind`: a label written into the store's spec.
    - `initial`: the SI state each row starts from, shape `(point, state)`; a row of NaN
      (and the default `None`, every row) starts from the static equilibrium.

    **Returns:** a `DesignPoints` of shape `(point,)`.

    **Raises:** `ValueError` for a table of the wrong shape or not finite, names the sweep
    engine does not know, or values the model refuses.
    """
    from .._sweep._store import SweepStore

    table = np.asarray(table, np.float64)
    names = tuple(names)
    if table.ndim != 2 or table.shape[1] != len(names) or table.shape[0] == 0:
        raise ValueError(
            f"the table of points must have shape (point, {len(names)}), got {table.shape}"
        )
    parameters = tuple(parse_parameter(model, n) for n in names)
    for k, p in enumerate(parameters):
        _check_values(model, p, table[:, k])
    n_points = table.shape[0]
    if initial is not None:
        initial = np.asarray(initial, np.float64)
        if initial.shape != (n_points, model.n_states):
            raise ValueError(
                f"initial states must have shape ({n_points}, {model.n_states}), got "
                f"{initial.shape}"
            )
    n_local = len(jax.local_devices())
    n_devices = n_local if devices is None else int(devices)
    if not 1 <= n_devices <= n_local:
        raise ValueError(f"devices must lie in [1, {n_local}], got {devices}")
    chunk = min(n_points, 512) if chunk_size is None else int(chunk_size)
    plan = _independent_plan(n_points, chunk, n_devices, rounded=True)
    controller = diffrax.PIDController(rtol=horizon.rtol, atol=horizon.atol)
    total = horizon.transient + horizon.kept
    numerics = _Numerics(
        horizon=Horizon(
            FixedTransient(horizon.transient), horizon.kept, horizon.samples_per_period
        ),
        outputs=(model.state_names()[0],),
        lyapunov_periods=horizon.lyapunov,
        lyapunov_transient=horizon.lyapunov_transient,
        max_period=min(MAX_PERIOD, horizon.kept - 1),
        period_tolerance=1e-3,
        chaos_threshold=CHAOS_THRESHOLD,
        max_steps=STEPS_PER_PERIOD_LIMIT * model.section_mesh_periods * total,
        solver=DEFAULT_SOLVER,
        stepsize_controller=controller,
        engine=engine,
        dte_orders=bool(dte_orders),
    )
    if store is not None and not isinstance(store, SweepStore):
        store = SweepStore(store)
    if store is not None:
        spec = {
            "kind": kind,
            "dte_orders": numerics.dte_orders,
            "parameters": [p.name for p in parameters],
            "table_hash": hashlib.sha256(table.tobytes()).hexdigest(),
            "plan_shape": list(plan.index.shape),
            "horizon": dataclasses.asdict(horizon),
            "lanes": numerics.engine.lanes,
            "model": model_fingerprint(model),
        }
        if initial is not None:
            spec["initial_hash"] = hashlib.sha256(initial.tobytes()).hexdigest()
        store.open(spec)
    try:
        chunks = _compute(
            model,
            parameters,
            numerics,
            n_devices,
            plan,
            table,
            np.zeros(model.n_states),
            False,
            store,
            progress,
            0,
            1,
            initial=initial,
        )
    finally:
        if store is not None:
            store.release()
    keep = plan.keep[:, 0, :]
    index = plan.index[:, 0, :][keep]

    def orders(k):
        if dte_orders:
            return gather(f"dte_order_{k}", np.nan)
        return np.full(n_points, np.nan)

    def gather(key, fill):
        src = np.stack([c[key][0] for c in chunks])[keep]
        out = np.full((n_points, *src.shape[1:]), fill, dtype=src.dtype)
        out[index] = src
        if key == "final_state" or out.ndim == 1:
            return out
        return np.asarray(combine_meshes(out, largest=key.endswith("max_abs")))

    return DesignPoints(
        dte_rms=gather("dte_rms", np.nan),
        dte_peak_to_peak=gather("dte_peak_to_peak", np.nan),
        dte_orders=np.stack([orders(k) for k in DTE_ORDERS], -1),
        mesh_force_rms=gather("mesh_force_rms", np.nan),
        mesh_force_max_abs=gather("mesh_force_max_abs", np.nan),
        motion=gather("motion", 0),
        period=gather("period", 0),
        lyapunov_per_period=gather("lyapunov_per_period", np.nan),
        status=gather("status", -1),
        final_state=gather("final_state", np.nan),
    )


def band_score(
    points: DesignPoints,
    *,
    weights: Float[ArrayLike, " speed"] | None = None,
    margin: float = 0.01,
    irregular_weight: float = 1.0,
    robust=None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The screening rank of each design: `(score, objective, irregular)`, each of shape
    `(design,)`: `objective` the (weighted) band mean RMS DTE (m), `irregular` the fraction
    of speeds that are not period-1 with the margin met, `score = objective * (1 +
    irregular_weight * irregular)`; a failed point scores infinity. Points with a member
    axis `(design, speed, member)` are reduced over it by the attractor choice `robust`
    (`AbstractAttractorChoice.reduce_members`)."""
    dte = np.asarray(points.dte_rms)
    regular = points.regular(margin).astype(float)
    if dte.ndim == 3:
        if robust is None:
            raise ValueError("robust: give the attractor choice that reduces the members")
        dte, regular = robust.reduce_members(dte, regular)
    w = np.ones(dte.shape[1]) if weights is None else np.asarray(weights, np.float64)
    objective = dte @ w / w.sum()
    irregular = 1 - regular @ w / w.sum()
    score = objective * (1 + irregular_weight * irregular)
    score = np.where(np.isfinite(score), score, np.inf)
    return score, objective, irregular


def sobol_designs(space, samples: int, *, seed: int = 0, vertices: bool = True) -> np.ndarray:
    """A scrambled Sobol sample of the design box (`scipy.stats.qmc.Sobol(scramble=True,
    seed=seed)`, `samples` points; a power of two keeps its balance), with the `2^var`
    vertices of the box first when `vertices` (optima of damping-like variables sit on a
    bound, where a Sobol sample never lands). SI values, shape `(design, var)`."""
    from scipy.stats import qmc

    lower, upper = np.asarray(space.lower), np.asarray(space.upper)
    unit = qmc.Sobol(d=lower.size, scramble=True, seed=seed).random(samples)
    if vertices:
        corners = np.stack(np.meshgrid(*[[0.0, 1.0]] * lower.size, indexing="ij"), -1)
        unit = np.concatenate([corners.reshape(-1, lower.size), unit])
    return lower + (upper - lower) * unit


def grid_designs(space, points: int) -> np.ndarray:
    """The full grid of `points` equally spaced values per variable, bounds included, SI,
    shape `(points^var, var)`."""
    lower, upper = np.asarray(space.lower), np.asarray(space.upper)
    axes = [np.linspace(lo, hi, points) for lo, hi in zip(lower, upper, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, lower.size)


class Screening(eqx.Module):
    """The outcome of `screen`.

    - `names`: the variables. `designs`: SI values, shape `(design, var)`. `speeds`: rpm.
    - `points`: the `DesignPoints`. `score`, `objective`, `irregular`: `band_score`'s,
      shape `(design,)`. `order`: design indices, best first.
    - `seconds`: wall time (compilation included). `margin`, `irregular_weight`: as given.
    """

    names: tuple[str, ...] = eqx.field(static=True)
    designs: np.ndarray
    speeds: np.ndarray
    points: DesignPoints
    score: np.ndarray
    objective: np.ndarray
    irregular: np.ndarray
    order: np.ndarray
    seconds: float = eqx.field(static=True)
    margin: float = eqx.field(static=True)
    irregular_weight: float = eqx.field(static=True)

    @property
    def best(self) -> np.ndarray:
        """The best design, SI, shape `(var,)`."""
        return self.designs[self.order[0]]

    def as_dict(self, top: int = 5) -> dict:
        """JSON-ready summary: counts, cost, and the `top` designs with their scores."""
        n = self.designs.shape[0] * self.speeds.size
        rows = []
        for i in self.order[:top]:
            rows.append(
                {
                    "values": dict(zip(self.names, map(float, self.designs[i]), strict=True)),
                    "score": float(self.score[i]),
                    "objective": float(self.objective[i]),
                    "irregular_fraction": float(self.irregular[i]),
                }
            )
        return {
            "designs": int(self.designs.shape[0]),
            "points": int(n),
            "seconds": float(self.seconds),
            "points_per_second": n / self.seconds if self.seconds > 0 else None,
            "regular_designs": int(np.sum(self.irregular == 0)),
            "margin": self.margin,
            "irregular_weight": self.irregular_weight,
            "best": rows,
        }


def screen(
    space,
    speeds: Float[ArrayLike, " speed"],
    designs: Float[ArrayLike, "design var"] | None = None,
    *,
    samples: int = 256,
    seed: int = 0,
    weights: Float[ArrayLike, " speed"] | None = None,
    margin: float = 0.01,
    irregular_weight: float = 1.0,
    robust=None,
    horizon: ScreeningHorizon = DEFAULT_HORIZON,
    engine: Queue = Queue(lanes=32),
    chunk_size: int | None = None,
    store=None,
    progress: bool | Callable[[int, int], None] = False,
) -> Screening:
    """Rank the designs of a bounded design space by their finite-horizon band response.

    **Arguments:**

    - `space`: a `DesignSpace`. `speeds`: the band, rpm, shape `(speed,)`.
    - `designs`: SI designs, shape `(design, var)`; default `sobol_designs(space,
      samples, seed=seed)`.
    - `weights`: of the speeds in the band mean. `margin`, `irregular_weight`: see
      `band_score`.
    - `robust`: an attractor choice (`jaxgear._design._robust`): with a search, each
      design and speed is evaluated from its `AttractorSearch.screening_members` initial
      states (`evaluate_designs`) and ranked by the choice's reduction over them (the
      loudest member for `WorstAttractor`); default (or `SingleOrbit`, `FromRest`): from
      rest only.
    - `horizon`, `engine`, `chunk_size`, `store`, `progress`: see `evaluate_designs`.

    **Returns:** a `Screening`.
    """
    t0 = time.perf_counter()
    if designs is None:
        designs = sobol_designs(space, samples, seed=seed)
    designs = np.asarray(designs, np.float64)
    members = 1 if robust is None else robust.screening_members()
    points = evaluate_designs(
        space,
        designs,
        speeds,
        members=members,
        seed=seed,
        horizon=horizon,
        engine=engine,
        chunk_size=chunk_size,
        store=store,
        progress=progress,
    )
    score, objective, irregular = band_score(
        points, weights=weights, margin=margin, irregular_weight=irregular_weight, robust=robust
    )
    return Screening(
        names=tuple(space.names),
        designs=designs,
        speeds=np.asarray(speeds, np.float64),
        points=points,
        score=score,
        objective=objective,
        irregular=irregular,
        order=np.argsort(score, kind="stable"),
        seconds=time.perf_counter() - t0,
        margin=float(margin),
        irregular_weight=float(irregular_weight),
    )
