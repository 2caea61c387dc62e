"""Hybrid bifurcation diagrams: brute force where the motion is irregular, batched shooting
where it is period-1.

A brute-force sweep point integrates its horizon's transient and kept periods (and the
Lyapunov periods) to find its attractor. Where that attractor is a stable period-1
orbit, a few Newton iterations on the stroboscopic map find it from a nearby state for
about 3 x 11 trajectories of one period (the orbit and its tangents). `hybrid_diagram`:

1. sweeps every `every`-th value by brute force (the queue engine of `jaxgear.sweep`);
2. shoots at every other value next to a coarse period-1 point, started from the state
   interpolated between the coarse neighbours (from the period-1 one where only one is):
   Newton on `P(u) - u = 0`, each iteration one integration of the orbit and its monodromy
   matrix (the variational equations) over one mesh period through the work-queue engine
   (`jaxgear._solve._queue`), every point not yet converged side by side in chunks of `batch`,
   sharded over the devices; an orbit is kept when Newton converged and every Floquet
   multiplier lies inside the unit circle by `stability_tolerance`;
3. sweeps every value left (no period-1 neighbour, Newton failed, the orbit unstable) by
   brute force.

A shooting point's sweep variables come from its orbit: the Poincare samples are its state
at the section, its DTE and mesh-force statistics are over the same `kept_periods *
samples_per_period + 1` samples of the horizon that the sweep takes, and its Lyapunov
exponent is `log |mu_1|` per mesh period (exact for a periodic orbit; the sweep's is a
50-period estimate).

With `branches=True` the period-1 branches through the diagram's period-1 stretches are
continued by pseudo-arclength (`continue_orbits` on the model's family, through folds),
stable and unstable, with their folds, period doublings and Neimark-Sacker points located:
from the first orbit of each stretch that no branch so far passes through, up to the
last value and down to the first. They go into the dataset over their own dimensions
(`branch_point`, `bifurcation`, `branch`), and `plot_bifurcation` draws them over the
Poincare points.
"""

import time
from collections.abc import Sequence
from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._dynamics._model import AbstractGearModel
from .._solve._horizon import Horizon
from .._solve._queue import solve_queue, tableau_of
from .._solve._simulate import DEFAULT_SOLVER, DEFAULT_STEPSIZE_CONTROLLER, STEPS_PER_PERIOD_LIMIT
from ._continuation import (
    BIFURCATION_LABELS,
    ContinuationOptions,
    continue_orbits,
    orbits_at,
)
from ._orbit_method import sorted_eigenvalues
from ._point import DERIVED_OUTPUTS, MOTION_PERIODIC
from ._sweeps import sweep


METHOD_NAMES = ("brute force", "shooting")
"""The `method` variable of a hybrid diagram indexes these."""

BRANCH_VARIABLES = {
    "branch_parameter": "(branch_point) the parameter of each continued orbit",
    "branch_id": "(branch_point) the branch it belongs to (index over `branch`)",
    "branch_state": "(branch_point, state) its SI state at the section",
    "branch_poincare_<output>": "(branch_point) each swept output at the section",
    "branch_dte_mean, branch_dte_rms, branch_dte_peak_to_peak": "(branch_point) over the orbit",
    "branch_spectral_radius, branch_stable": "(branch_point) largest |multiplier|, 1 if < 1",
    "bifurcation_kind": "(bifurcation) the `BIFURCATION_LABELS` code of each located point",
    "bifurcation_parameter, bifurcation_branch": "(bifurcation) where, on which branch",
    "bifurcation_state, bifurcation_poincare_<output>": "(bifurcation, ...) the orbit there",
    "bifurcation_multipliers_real, bifurcation_multipliers_imag": "(bifurcation, multiplier)",
    "branch_start, branch_stop, branch_status": "(branch) its range and why it ended",
}
"""The variables that `hybrid_diagram(..., branches=True)` adds, with their dimensions."""

_REACHED = 1e-7
"""A branch passes through a period-1 point when its orbit there has every displacement
within this (m) of the point's."""


def hybrid_diagram(
    model: AbstractGearModel,
    parameter: str,
    values: ArrayLike,
    *,
    every: int = 5,
    batch: int = 64,
    outputs: Sequence[str] | None = None,
    horizon: Horizon = Horizon(),
    lyapunov_periods: int = 50,
    stability_tolerance: float = 1e-3,
    max_newton_steps: int = 8,
    newton_rtol: float = 1e-8,
    newton_atol: float = 1e-9,
    chunk_size: int | None = None,
    solver: diffrax.AbstractSolver = DEFAULT_SOLVER,
    stepsize_controller: diffrax.AbstractStepSizeController = DEFAULT_STEPSIZE_CONTROLLER,
    devices: int | None = None,
    progress: bool = False,
    branches: bool = False,
    branch_options: ContinuationOptions | None = None,
    **sweep_options,
):
    """A bifurcation diagram over one parameter, brute force on a coarse subset and
    wherever the motion is not a stable period-1 orbit, shooting elsewhere (see the
    module).

    **Arguments:**

    - `model`: a `HelicalPairDynamics` or a `GearTrain` with the smooth dead zone
      (shooting needs the monodromy matrix). A train's period is its section period (the
      common period of its meshes), and its DTE and mesh-force variables are per mesh,
      as in its sweep.
    - `parameter`, `values`: as for `jaxgear.sweep` (`"speed"` in rpm, ...), `values`
      `(n,)` strictly monotonic.
    - `every`: the coarse brute-force pass takes every `every`-th value (and the last).
    - `batch`: orbits corrected side by side (one compiled shape; rounded up to a
      multiple of the devices).
    - `outputs`, `horizon`, `lyapunov_periods`, `solver`, `stepsize_controller`,
      `devices`, `progress` and `sweep_options`: of the brute-force sweeps
      (`jaxgear.sweep`, independent points); the solver and controller also integrate
      the period map.
    - `stability_tolerance`: a shot orbit is kept when every multiplier has modulus below
      `1 - stability_tolerance`.
    - `max_newton_steps`, `newton_rtol`, `newton_atol`: Newton stops when `max|P(u) - u|
      <= atol + rtol max|u|` (nondimensional state, micrometres).
    - `chunk_size`: points per brute-force chunk. Default `None`: each brute-force pass is
      one sweep of its own points as `sweep` chunks them (the second compiles its own
      chunk); a number pads both passes to a multiple of it, so that they share one
      compiled chunk (compiled once, but up to `chunk_size - 1` points computed for
      nothing in each pass, and small chunks keep the queue engine's lanes less busy).
    - `branches`: also continue the period-1 branches through the diagram's period-1
      stretches (see the module; costs a continuation, typically more than the diagram).
    - `branch_options`: the `ContinuationOptions` of those branches. Default: no orbit
      samples, the state in units of 10 um, the parameter in units of 50 value spacings,
      `max_points` 2000, `stability_tolerance` 0.

    **Returns:** an `xarray.Dataset` with the variables of a `sweep` over `parameter`
    (`num_steps` is 0 at a shooting point), and `method` (codes of `METHOD_NAMES`),
    `newton_steps` (Jacobian evaluations; 0 for brute force) and `spectral_radius` (the
    largest multiplier's modulus; NaN for brute force) per point. With `branches`, also
    the branches' variables (`_hybrid.BRANCH_VARIABLES`): over `branch_point` the orbits'
    parameter, branch index, SI state, outputs at the section, DTE mean, RMS and
    peak-to-peak, spectral radius and stability; over `bifurcation` the located points'
    kind (`BIFURCATION_LABELS`), parameter, branch, state and multipliers; over `branch`
    each branch's start, end and status.

    **Raises:** `ValueError` for values that are not a strictly monotonic vector, the exact
    dead zone, `every < 1`, `batch < 1`, a train whose forcing is not periodic at its
    section, or what `sweep` refuses.
    """
    if not model.smooth_contact:
        raise ValueError(
            "shooting needs the smooth dead zone (dead_zone='smooth'): the exact one has no "
            "monodromy matrix"
        )
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or values.size < 2:
        raise ValueError(f"values must be a vector of at least 2, got shape {values.shape}")
    steps = np.diff(values)
    if not (np.all(steps > 0) or np.all(steps < 0)):
        raise ValueError(f"values of {parameter!r} must be strictly monotonic")
    if every < 1 or batch < 1 or (chunk_size is not None and chunk_size < 1):
        raise ValueError("need every >= 1, batch >= 1 and chunk_size >= 1")
    n = values.size
    n_local = len(jax.local_devices())
    n_devices = n_local if devices is None else int(devices)
    family = model.forced_family(parameter)  # refuses an unknown parameter
    outputs = (model.state_names()[0],) if outputs is None else tuple(outputs)
    kw = dict(
        outputs=outputs,
        horizon=horizon,
        lyapunov_periods=lyapunov_periods,
        solver=solver,
        stepsize_controller=stepsize_controller,
        devices=devices,
        progress=progress,
        **sweep_options,
    )

    def brute(index):
        if chunk_size is None:
            return sweep(model, parameter, values[index], **kw)
        padded = -(-index.size // chunk_size) * chunk_size
        picked = np.concatenate([index, np.full(padded - index.size, index[-1])])
        ds = sweep(model, parameter, values[picked], chunk_size=chunk_size, **kw)
        return ds.isel({family.parameter.name: slice(0, index.size)})

    clock = [time.perf_counter()]
    coarse = np.unique(np.append(np.arange(0, n, every), n - 1))
    first = brute(coarse)
    clock.append(time.perf_counter())
    p1 = (first["motion"].values == MOTION_PERIODIC) & (first["period"].values == 1)
    final = first["final_state"].values

    candidates, guesses = _candidates(values, coarse, p1, final)
    shot = _shoot(
        family,
        values[candidates],
        guesses,
        batch=-(-batch // n_devices) * n_devices,
        n_devices=n_devices,
        samples=horizon.samples_per_period,
        solver=solver,
        controller=stepsize_controller,
        max_newton_steps=max_newton_steps,
        rtol=newton_rtol,
        atol=newton_atol,
    )
    clock.append(time.perf_counter())
    radius = np.abs(shot["multipliers"][:, 0]) if candidates.size else np.zeros(0)
    good = shot["converged"] & (radius < 1 - stability_tolerance)
    accepted = candidates[good]
    rest = np.setdiff1d(np.setdiff1d(np.arange(n), coarse), accepted)
    parts = [(coarse, first)]
    if rest.size:
        parts.append((rest, brute(rest)))
    clock.append(time.perf_counter())
    sampled = {k: v[good] for k, v in shot.items()}
    ds = _assemble(
        model,
        family,
        values,
        parts,
        accepted,
        sampled,
        outputs,
        horizon.kept_periods,
        horizon.samples_per_period,
        every,
    )
    if branches:
        found = _continue_branches(family, values, ds, branch_options)
        ds = ds.assign(
            _branch_variables(
                family,
                ds,
                found,
                outputs,
                horizon.kept_periods,
                horizon.samples_per_period,
                settings=dict(solver=solver, controller=stepsize_controller, n_devices=n_devices),
                batch=-(-batch // n_devices) * n_devices,
            )
        )
        clock.append(time.perf_counter())
    spans = zip(clock[:-1], clock[1:], strict=True)
    keys = ("coarse", "shooting", "brute_force", "branches")[: len(clock) - 1]
    for key, (a, b) in zip(keys, spans, strict=True):
        ds.attrs[f"seconds_{key}"] = round(b - a, 3)
    return ds


def _default_branch_options(values) -> ContinuationOptions:
    spacing = abs(float(values[-1] - values[0])) / (values.size - 1)
    return ContinuationOptions(
        samples=0, state_scale=10.0, parameter_scale=50 * spacing, max_points=2000
    )


def _continue_branches(family, values, ds, options):
    """The period-1 branches through the period-1 stretches of the diagram `ds`: from the
    first point of each stretch that no branch so far passes through, continued up to
    `values[-1]`, then down to `values[0]`. Returns `(branch, start index)` pairs."""
    options = options or _default_branch_options(values)
    p1 = (ds["motion"].values == MOTION_PERIODIC) & (ds["period"].values == 1)
    states = ds["final_state"].values
    index = np.flatnonzero(p1)
    runs = np.split(index, np.flatnonzero(np.diff(index) > 1) + 1) if index.size else []
    n = values.size
    found = []
    for run in runs:
        i = int(run[0])
        if any(_passes(family, b, values[i], states[i], options) for b, _ in found):
            continue
        u = _to_nondimensional(
            family, jnp.asarray(values[i : i + 1]), jnp.asarray(states[i : i + 1])
        )
        for end in (n - 1, 0):
            if end == i:
                continue
            try:
                branch = continue_orbits(
                    family,
                    float(values[i]),
                    float(values[end]),
                    u[0],
                    options=options,
                    parameter_name=family.parameter.name,
                )
            except RuntimeError:  # Newton failed from this point: no branch from it
                break
            found.append((branch, i))
    return found


def _passes(family, branch, value, state, options) -> bool:
    """Whether `branch` has an orbit at `value` whose displacements are within `_REACHED`
    of the SI `state`'s."""
    at = orbits_at(family, branch, [float(value)], options=options, batch=1)
    half = state.shape[0] // 2
    close = np.max(np.abs(np.asarray(at.state)[:, :half] - state[:half]), 1, initial=0.0)
    return bool(at.state.shape[0]) and bool(np.any(close < _REACHED))


def _branch_variables(family, ds, found, outputs, kept, samples, *, settings, batch):
    """The dataset variables of the branches `found` (see `BRANCH_VARIABLES`); the DTE and
    mesh force of each orbit from one period through the queue engine."""
    name = family.parameter.name
    p_attrs = {"units": ds[name].attrs.get("units", ""), "long_name": name}
    n = ds["final_state"].shape[1]
    branches = [b for b, _ in found]

    def cat(parts, shape, dtype=float):
        parts = [np.asarray(p) for p in parts]
        return np.concatenate(parts) if parts else np.zeros(shape, dtype)

    p = cat([b.parameter for b in branches], (0,))
    state = cat([b.state for b in branches], (0, n))
    mu = cat([b.multipliers for b in branches], (0, n), complex)
    ids = cat([np.full(b.parameter.shape[0], k) for k, b in enumerate(branches)], (0,), int)
    stable = cat([b.stable for b in branches], (0,), bool)
    b_kind = cat([b.bifurcation_kind for b in branches], (0,), int)
    b_p = cat([b.bifurcation_parameter for b in branches], (0,))
    b_state = cat([b.bifurcation_state for b in branches], (0, n))
    b_mu = cat([b.bifurcation_multipliers for b in branches], (0, n), complex)
    b_ids = cat(
        [np.full(b.bifurcation_kind.shape[0], k) for k, b in enumerate(branches)], (0,), int
    )
    section, stats = _orbit_signals(
        family, np.r_[p, b_p], np.concatenate([state, b_state]), samples, settings, batch
    )
    m = p.size
    mesh = ("mesh",) if family.base.reports_per_mesh else ()  # a pair's one mesh dropped

    def per_mesh(x):
        return x if mesh else x[..., 0]

    dte = _stats(section[:m, 0], stats[:m, 0], kept, samples)
    states = list(family.base.state_names())

    def at_section(dim, rows, st, output):
        if output in DERIVED_OUTPUTS:
            return (dim, *mesh), per_mesh(section[rows, list(DERIVED_OUTPUTS).index(output)])
        return (dim,), st[:, states.index(output)]

    flags = {
        "flag_values": np.arange(len(BIFURCATION_LABELS), dtype=np.int8),
        "flag_meanings": " ".join(k.replace("-", "_") for k in BIFURCATION_LABELS),
    }
    out = {
        "branch_parameter": ("branch_point", p, p_attrs),
        "branch_id": ("branch_point", ids.astype(np.int64), {"long_name": "branch index"}),
        "branch_state": (
            ("branch_point", "state"),
            state,
            {"long_name": "SI state at the section"},
        ),
        "branch_spectral_radius": ("branch_point", np.abs(mu[:, 0]) if m else np.zeros(0)),
        "branch_stable": ("branch_point", stable.astype(np.int8)),
        "bifurcation_kind": ("bifurcation", b_kind.astype(np.int8), flags),
        "bifurcation_parameter": ("bifurcation", b_p, p_attrs),
        "bifurcation_branch": ("bifurcation", b_ids.astype(np.int64)),
        "bifurcation_state": (("bifurcation", "state"), b_state),
        "bifurcation_multipliers_real": (("bifurcation", "multiplier"), b_mu.real),
        "bifurcation_multipliers_imag": (("bifurcation", "multiplier"), b_mu.imag),
        "branch_start": ("branch", np.asarray([float(b.parameter[0]) for b in branches]), p_attrs),
        "branch_stop": ("branch", np.asarray([float(b.parameter[-1]) for b in branches]), p_attrs),
        "branch_status": ("branch", np.asarray([b.status for b in branches], dtype=str)),
    }
    for stat in ("mean", "rms", "peak_to_peak"):
        out[f"branch_dte_{stat}"] = (("branch_point", *mesh), per_mesh(dte[stat]), {"units": "m"})
    for output in outputs:
        unit = {"units": ds[f"poincare_{output}"].attrs.get("units", "")}
        out[f"branch_poincare_{output}"] = (
            *at_section("branch_point", slice(0, m), state, output),
            unit,
        )
        out[f"bifurcation_poincare_{output}"] = (
            *at_section("bifurcation", slice(m, None), b_state, output),
            unit,
        )
    return out


def _orbit_signals(family, values, states, samples, settings, batch):
    """Each mesh's DTE and mesh force at the section `(m, 2, mesh)` and their statistics
    over one period `(m, 2, mesh, 5)` of the orbits through the SI `states (m, n)` at
    `values (m,)`."""
    m = values.size
    if not m:
        meshes = family.base.n_meshes
        return np.zeros((0, 2, meshes)), np.zeros((0, 2, meshes, 5))
    shooting = _queue_shooting(
        family, settings["solver"], settings["controller"], samples, settings["n_devices"]
    )
    u = np.asarray(_to_nondimensional(family, jnp.asarray(values), jnp.asarray(states)))
    sections, stats = [], []
    for lo in range(0, m, batch):
        index = np.arange(lo, min(lo + batch, m))
        pad = np.r_[index, np.full(batch - index.size, index[-1])]
        result = _period_batch(family, shooting, jnp.asarray(values[pad]), jnp.asarray(u[pad]))
        sections.append(np.asarray(result[2])[: index.size])
        stats.append(np.asarray(result[3])[: index.size])
    return np.concatenate(sections), np.concatenate(stats)


def _candidates(values, coarse, p1, final):
    """The values to shoot at, next to a period-1 coarse point (`p1 (coarse,)`), and their
    SI guesses: the coarse states `final (coarse, n)` interpolated in the parameter between
    two period-1 neighbours, or the one period-1 neighbour's."""
    n = values.size
    right = np.searchsorted(coarse, np.arange(n))  # coarse[right] >= i
    candidates, guesses = [], []
    for i in np.setdiff1d(np.arange(n), coarse):
        b = right[i]
        a = b - 1
        if p1[a] and p1[b]:
            w = (values[i] - values[coarse[a]]) / (values[coarse[b]] - values[coarse[a]])
            guesses.append((1 - w) * final[a] + w * final[b])
        elif p1[a] or p1[b]:
            guesses.append(final[a] if p1[a] else final[b])
        else:
            continue
        candidates.append(i)
    return np.asarray(candidates, dtype=np.int64), np.asarray(guesses).reshape(-1, final.shape[1])


def _shoot(family, values, guesses, *, batch, n_devices, samples, solver, controller, **newton):
    """Newton at each of `values (m,)` from SI `guesses (m, n)`: converged flags, Floquet
    multipliers, Jacobian evaluations, and at the converged orbits (zeros elsewhere) the SI
    `state`, each mesh's DTE and mesh force at the section (`section (m, 2, mesh)`) and
    their statistics over one period of `samples` samples, both ends included (`stats (m,
    2, mesh, 5)`: mean, mean square, maximum, minimum, largest magnitude).

    Each Newton iteration integrates the orbit and its monodromy matrix (the variational
    equations, `n + n^2` states) over one (section) period through the work-queue engine, all
    points not yet converged side by side in chunks of `batch`; the update is solved on
    the host. The last evaluation is at the accepted state, so its multipliers and
    samples are the orbit's."""
    m, n = guesses.shape
    meshes = family.base.n_meshes
    dtype = jnp.float64
    tableau_of(solver)  # refuses a solver the queue engine cannot run
    settings = _queue_shooting(family, solver, controller, samples, n_devices)
    out = {
        "state": np.zeros((m, n)),
        "monodromy": np.zeros((m, n, n)),
        "newton_steps": np.zeros(m, np.int64),
        "converged": np.zeros(m, bool),
        "section": np.zeros((m, 2, meshes)),
        "stats": np.zeros((m, 2, meshes, 5)),
    }
    if not m:
        del out["monodromy"]
        return out | {"multipliers": np.zeros((0, n), complex)}
    u = np.array(_to_nondimensional(family, jnp.asarray(values), jnp.asarray(guesses)))
    todo = np.arange(m)
    for _ in range(newton["max_newton_steps"]):
        if not todo.size:
            break
        pieces = []
        for lo in range(0, todo.size, batch):
            index = todo[lo : lo + batch]
            pad = np.r_[index, np.full(batch - index.size, index[-1])]
            result = _period_batch(
                family, settings, jnp.asarray(values[pad], dtype), jnp.asarray(u[pad], dtype)
            )
            pieces.append([np.asarray(r)[: index.size] for r in result])
        mapped, monodromy, section, stats, ok = (
            np.concatenate(p) for p in zip(*pieces, strict=True)
        )
        residual = mapped - u[todo]
        size = np.max(np.abs(residual), 1)
        finite = ok & np.all(np.isfinite(monodromy), (1, 2)) & np.isfinite(size)
        tolerance = newton["atol"] + newton["rtol"] * np.max(np.abs(u[todo]), 1)
        converged = finite & (size <= tolerance)
        out["newton_steps"][todo] += 1
        done = todo[converged]
        out["converged"][done] = True
        out["state"][done] = u[done]
        out["monodromy"][done] = monodromy[converged]
        out["section"][done] = section[converged]
        out["stats"][done] = stats[converged]
        going = np.flatnonzero(finite & ~converged)
        step = np.full((going.size, n), np.nan)
        for k, j in enumerate(going):  # a singular M - I (at a fold) stops that point
            try:
                step[k] = np.linalg.solve(monodromy[j] - np.eye(n), -residual[j])
            except np.linalg.LinAlgError:
                pass
        u[todo[going]] += step
        todo = todo[going][np.all(np.isfinite(step), 1)]
    mu = [sorted_eigenvalues(a) for a in out.pop("monodromy")]
    out["multipliers"] = np.asarray(mu, dtype=complex).reshape(m, n)
    out["state"] = np.asarray(_to_si(family, jnp.asarray(values), jnp.asarray(out["state"])))
    return out


class _QueueShooting(eqx.Module):
    """Static settings of `_period_batch`."""

    solver: Any = eqx.field(static=True)
    rtol: float = eqx.field(static=True)
    atol: float = eqx.field(static=True)
    samples: int = eqx.field(static=True)
    n_devices: int = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)


def _queue_shooting(family, solver, controller, samples, n_devices) -> _QueueShooting:
    """The settings of `_period_batch`: `STEPS_PER_PERIOD_LIMIT` steps a mesh period of
    the section period."""
    return _QueueShooting(
        solver=solver,
        rtol=float(controller.rtol),
        atol=float(controller.atol),
        samples=int(samples),
        n_devices=int(n_devices),
        max_steps=STEPS_PER_PERIOD_LIMIT * int(family.base.section_mesh_periods),
    )


@eqx.filter_jit
def _to_nondimensional(family, values, states):
    return jax.vmap(family.from_si)(values, states)


@eqx.filter_jit
def _to_si(family, values, states):
    return jax.vmap(lambda v, u: family.to_si(v, 0.0, u)[1])(values, states)


@eqx.filter_jit
def _period_batch(family, settings: _QueueShooting, values, u):
    """The period map `P(u)`, its monodromy matrix `(point, n, n)`, the DTE and mesh force
    of each mesh at the section `(point, 2, mesh)` and their statistics over the period
    `(point, 2, mesh, 5)`, and a success flag, for the nondimensional states `u (point,
    n)` at `values (point,)`."""

    def body(values, u):
        n = u.shape[1]

        def setup(v):
            model = family.at(v)
            system = model.nondimensional()
            return system, system.time_scale * model.mesh_period

        systems, tau_period = jax.vmap(setup)(values)
        eye = jnp.broadcast_to(jnp.eye(n, dtype=u.dtype).reshape(-1), (u.shape[0], n * n))

        def field(p, tau, y):
            x, tangents = y[:n], y[n:].reshape(n, n, -1)  # tangents[i, j] = dx_i / du_j
            rates = jax.vmap(lambda v: p.linearised(tau, x, v)[1], in_axes=1, out_axes=1)
            return jnp.concatenate([p(tau, x), rates(tangents).reshape(n * n, -1)])

        def observe(p, tau, y):
            delta, force = p.mesh(tau, y[:n])  # (lane,) for a pair, (mesh, lane) otherwise
            rows = (-1, *tau.shape)
            signals = jnp.concatenate([delta.reshape(rows), force.reshape(rows)])
            return signals, signals

        result = solve_queue(
            field,
            systems,
            jnp.concatenate([u, eye], 1),
            jnp.zeros_like(tau_period),
            tau_period,
            transient=0,
            kept=1,
            samples_per_period=settings.samples,
            observe=observe,
            tableau=tableau_of(settings.solver),
            rtol=settings.rtol,
            atol=settings.atol,
            lanes=32,
            max_steps=settings.max_steps,
        )
        meshes = result.stats.shape[1] // 2
        scale = jnp.stack([systems.length_scale, systems.force_scale], 1)[..., None]
        powers = jnp.asarray([1, 2, 1, 1, 1], u.dtype).reshape(1, 1, 1, 5)
        monodromy = result.final[:, n:].reshape(-1, n, n)
        ok = result.status == 0
        return (
            result.final[:, :n],
            monodromy,
            result.samples[:, 0].reshape(-1, 2, meshes) * scale,
            result.stats.reshape(-1, 2, meshes, 5) * scale[..., None] ** powers,
            ok,
        )

    if settings.n_devices > 1:
        from jax.sharding import Mesh, PartitionSpec as P

        mesh = Mesh(np.asarray(jax.local_devices()[: settings.n_devices]), ("x",))
        body = jax.shard_map(
            body, mesh=mesh, in_specs=(P("x"), P("x")), out_specs=P("x"), check_vma=False
        )
    return body(values, u)


def _stats(section, stats, kept: int, samples: int) -> dict[str, np.ndarray]:
    """Mean, RMS about the mean, peak-to-peak and largest magnitude of a periodic signal
    over `kept` periods of `samples` samples, both ends of the window included (the
    section sample `kept + 1` times, each other `kept` times), as the sweep takes them,
    from its value at the section `(point, ...)` and its statistics over one period, both
    ends included, `(point, ..., 5)` (mean, mean square, maximum, minimum, largest
    magnitude)."""
    total = kept * samples + 1

    def over_kept(mean, at_section):
        one_period = (samples + 1) * mean - at_section  # the sum without the end sample
        return (kept * one_period + at_section) / total

    mean = over_kept(stats[..., 0], section)
    square = over_kept(stats[..., 1], section**2)
    return {
        "mean": mean,
        "rms": np.sqrt(np.maximum(square - mean**2, 0.0)),
        "peak_to_peak": stats[..., 2] - stats[..., 3],
        "max_abs": stats[..., 4],
    }


def _assemble(model, family, values, parts, accepted, shot, outputs, kept, samples, every):
    """The diagram: the brute-force points of `parts` (`(indices, dataset)`) and the shot
    orbits at `accepted`, with `method`, `newton_steps` and `spectral_radius`."""
    import xarray as xr

    name = family.parameter.name
    template = parts[0][1]
    n = values.size
    data = {}
    for key, var in template.data_vars.items():
        shape = (n,) + var.shape[1:]
        data[key] = np.zeros(shape, var.dtype)
        for index, ds in parts:
            data[key][index] = ds[key].values
    if accepted.size:
        mesh_period = np.asarray(
            jax.vmap(lambda v: family.at(v).mesh_period)(jnp.asarray(values[accepted]))
        )
        mu = shot["multipliers"]
        per_period = np.log(np.abs(mu[:, 0]))
        fill = {
            "motion": MOTION_PERIODIC,
            "period": 1,
            "lyapunov": per_period / mesh_period,
            "lyapunov_per_period": per_period,
            "status": 0,
            "num_steps": 0,
            "transient_length": 0,
            "final_state": shot["state"],
        }
        for i, signal in enumerate(DERIVED_OUTPUTS):  # dte, mesh_force
            stats = _stats(shot["section"][:, i], shot["stats"][:, i], kept, samples)
            for stat, value in stats.items():
                fill[f"{signal}_{stat}"] = value
        states = list(model.state_names())
        for output in outputs:
            section = (
                shot["section"][:, list(DERIVED_OUTPUTS).index(output)]
                if output in DERIVED_OUTPUTS
                else shot["state"][:, states.index(output)]
            )
            fill[f"poincare_{output}"] = np.repeat(section[:, None], kept, 1)
        for key, value in fill.items():
            if key in data:  # a pair's single mesh drops to the pair's shape
                value = np.asarray(value)
                shape = (accepted.size, *data[key].shape[1:])
                data[key][accepted] = value.reshape(shape) if value.ndim else value
    method = np.zeros(n, np.int8)
    method[accepted] = 1
    newton = np.zeros(n, np.int64)
    newton[accepted] = shot["newton_steps"] if accepted.size else 0
    radius = np.full(n, np.nan)
    radius[accepted] = np.abs(shot["multipliers"][:, 0]) if accepted.size else 0
    variables = {
        key: (template[key].dims, data[key], template[key].attrs) for key in template.data_vars
    }
    variables["method"] = (
        (name,),
        method,
        {
            "flag_values": np.arange(len(METHOD_NAMES), dtype=np.int8),
            "flag_meanings": " ".join(m.replace(" ", "_") for m in METHOD_NAMES),
        },
    )
    variables["newton_steps"] = ((name,), newton, {"long_name": "Jacobian evaluations"})
    variables["spectral_radius"] = (
        (name,),
        radius,
        {"long_name": "largest Floquet multiplier modulus of the shot orbit"},
    )
    coords = {k: v for k, v in template.coords.items() if k != name}
    coords[name] = (name, values, template[name].attrs)
    attrs = {k: v for k, v in template.attrs.items() if k != "sweep_spec"}
    attrs.update(title="jaxgear hybrid diagram", mode="hybrid", coarse_every=int(every))
    return xr.Dataset(variables, coords=coords, attrs=attrs)
