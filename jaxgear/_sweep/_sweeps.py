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

This module holds the entry point, the model fingerprints, the dataset's assembly and its
netCDF I/O; the point's analysis is in `_point`, the compiled chunk and its engines in
`_chunk`, the plans and the progress bar in `_plans`.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from collections.abc import Callable, Sequence
from typing import Any, Literal

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._analysis._response import CHAOS_THRESHOLD, MAX_PERIOD
from .._dynamics._model import AbstractGearModel
from .._solve._horizon import Horizon
from .._solve._simulate import DEFAULT_SOLVER, DEFAULT_STEPSIZE_CONTROLLER, STEPS_PER_PERIOD_LIMIT
from ._chunk import AbstractEngine, Queue, _run_chunk, _run_chunk_in_segments
from ._plans import Progress, _continuation_plan, _independent_plan
from ._point import (
    DERIVED_OUTPUTS,
    DTE_ORDERS,
    MOTION_NAMES,
    _check_values,
    _Numerics,
    parse_parameter,
)


def _check_engine(engine) -> AbstractEngine:
    """**Raises:** `ValueError` for an `engine=` that is not an engine object."""
    if not isinstance(engine, AbstractEngine):
        raise ValueError(f"engine must be an engine, Queue(lanes=...) or Diffrax(), got {engine!r}")
    return engine


Mode = Literal["independent", "continuation"]
Direction = Literal["up", "down", "both"]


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
    horizon: Horizon = Horizon(),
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
    engine: AbstractEngine = Queue(),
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
    - `horizon`: the transient, then the kept window and its samples a mesh period (of a
      section, for a train). Default `Horizon()`: a `SettledTransient` of at most 400
      periods, which ends a point's transient once its Poincare sequence has settled on a
      period-1 to period-4 orbit (the queue engine; see `jaxgear.Horizon`), then 200 kept
      periods of 16 samples. `Horizon(FixedTransient(n), ...)` (or `Horizon(n, ...)`)
      always integrates `n` periods first, as `simulate` does; the diffrax engine takes
      only this one. The `transient_length` variable gives the periods each point
      integrated before its kept window.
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
      the solver tolerance.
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
    if not isinstance(horizon, Horizon):
        raise ValueError(f"horizon must be a jaxgear.Horizon, got {type(horizon).__name__}")
    kept_periods = horizon.kept_periods
    if lyapunov_periods < 0 or lyapunov_transient < 0:
        raise ValueError("lyapunov_periods and lyapunov_transient must be >= 0")
    engine = _check_engine(engine)
    engine.check(solver, stepsize_controller, horizon)
    if chunk_size is None:
        chunk_size = engine.default_chunk_size
    if chunk_size < 1 or chunk_steps < 1 or overlap < 0:
        raise ValueError("need chunk_size >= 1, chunk_steps >= 1 and overlap >= 0")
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
        max_steps = per_period * int(horizon.periods)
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
        plan = _independent_plan(n1 * n2, chunk_size, n_devices, rounded=engine.leaves_out_padding)
    else:
        if chains is None:
            chains = max(1, min(32, n1 // 8))
        plan = _continuation_plan(n1, n2, directions, chains, overlap, chunk_steps, n_devices)

    numerics = _Numerics(
        horizon=horizon,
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
        **horizon.describe(),
        "lyapunov_periods": numerics.lyapunov_periods,
        "lyapunov_transient": numerics.lyapunov_transient,
        "max_period": numerics.max_period,
        "period_tolerance": numerics.period_tolerance,
        "chaos_threshold": numerics.chaos_threshold,
        "max_steps": numerics.max_steps,
        "solver": _describe(solver),
        "stepsize_controller": _describe(stepsize_controller),
        "engine": engine.name,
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
        and numerics.engine.segments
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
        if k == "transient_length":
            attrs = {
                "long_name": "periods of the section (a pair's mesh periods) integrated "
                "before the kept window"
            }
        variables[k] = (lead + dims + extra, arr, attrs)
    attrs = {
        "title": "jaxgear sweep",
        "jaxgear_version": _version(),
        "sweep_spec": json.dumps(spec, sort_keys=True),
        "parameter": spec["parameters"][0],
        "mode": spec["mode"],
        "direction": spec["direction"] or "none",
        "outputs": " ".join(spec["outputs"]),
        "transient": spec["transient"],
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
