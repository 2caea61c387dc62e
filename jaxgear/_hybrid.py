"""Hybrid bifurcation diagrams: brute force where the motion is irregular, batched shooting
where it is period-1.

A brute-force sweep point integrates `transient_periods + kept_periods` mesh periods (and
the Lyapunov periods) to find its attractor. Where that attractor is a stable period-1
orbit, a few Newton iterations on the stroboscopic map find it from a nearby state for
about 3 x 11 trajectories of one period (the orbit and its tangents). `hybrid_diagram`:

1. sweeps every `every`-th value by brute force (the queue engine of `jaxgear.sweep`);
2. shoots (`jax.vmap` of the Newton corrector of `jaxgear._continuation`, in batches of a
   fixed size, sharded over the devices) at every other value next to a coarse period-1
   point, started from the state interpolated between the coarse neighbours (from the
   period-1 one where only one is), and keeps an orbit when Newton converged and every
   Floquet multiplier lies inside the unit circle by `stability_tolerance`;
3. sweeps every value left (no period-1 neighbour, Newton failed, the orbit unstable) by
   brute force, in the same compiled chunk shape as step 1.

A shooting point's sweep variables come from its orbit: the Poincare samples are its state
at the section, its DTE and mesh-force statistics are over the same `kept_periods *
samples_per_period + 1` samples that the sweep takes, and its Lyapunov exponent is `log
|mu_1|` per mesh period (exact for a periodic orbit; the sweep's is a 50-period estimate).
"""

import time
from collections.abc import Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ._continuation import (
    ModelFamily,
    _correct,
    _from_si_many,
    _Numerics,
    _sorted_multipliers,
)
from ._model import HelicalPairDynamics
from ._solve import DEFAULT_SOLVER, DEFAULT_STEPSIZE_CONTROLLER
from ._sweep import DERIVED_OUTPUTS, MOTION_PERIODIC, sweep


METHOD_NAMES = ("brute force", "shooting")
"""The `method` variable of a hybrid diagram indexes these."""

ROUND = 3
"""Jacobian evaluations per round of the batched Newton (see `_shoot`)."""


def hybrid_diagram(
    model: HelicalPairDynamics,
    parameter: str,
    values: ArrayLike,
    *,
    every: int = 5,
    batch: int = 32,
    outputs: Sequence[str] = ("y1",),
    transient_periods: int = 400,
    kept_periods: int = 200,
    samples_per_period: int = 16,
    lyapunov_periods: int = 50,
    stability_tolerance: float = 1e-3,
    max_newton_steps: int = 8,
    newton_rtol: float = 1e-8,
    newton_atol: float = 1e-9,
    chunk_size: int = 32,
    solver: diffrax.AbstractSolver = DEFAULT_SOLVER,
    stepsize_controller: diffrax.AbstractStepSizeController = DEFAULT_STEPSIZE_CONTROLLER,
    devices: int | None = None,
    progress: bool = False,
    **sweep_options,
):
    """A bifurcation diagram over one parameter, brute force on a coarse subset and
    wherever the motion is not a stable period-1 orbit, shooting elsewhere (see the
    module).

    **Arguments:**

    - `model`: a `HelicalPairDynamics` with the smooth dead zone (shooting needs the
      monodromy matrix).
    - `parameter`, `values`: as for `jaxgear.sweep` (`"speed"` in rpm, ...), `values`
      `(n,)` strictly monotonic.
    - `every`: the coarse brute-force pass takes every `every`-th value (and the last).
    - `batch`: orbits corrected side by side (one compiled shape; rounded up to a
      multiple of the devices).
    - `outputs`, `transient_periods`, `kept_periods`, `samples_per_period`,
      `lyapunov_periods`, `solver`, `stepsize_controller`, `devices`, `progress` and
      `sweep_options`: of the brute-force sweeps (`jaxgear.sweep`, independent points);
      the solver and controller also integrate the period map.
    - `stability_tolerance`: a shot orbit is kept when every multiplier has modulus below
      `1 - stability_tolerance`.
    - `max_newton_steps`, `newton_rtol`, `newton_atol`: Newton stops when `max|P(u) - u|
      <= atol + rtol max|u|` (nondimensional state, micrometres).
    - `chunk_size`: points per brute-force chunk; both brute-force passes are padded to a
      multiple of it, so they share one compiled chunk.

    **Returns:** an `xarray.Dataset` with the variables of a `sweep` over `parameter`
    (`num_steps` is 0 at a shooting point), and `method` (codes of `METHOD_NAMES`),
    `newton_steps` (Jacobian evaluations; 0 for brute force) and `spectral_radius` (the
    largest multiplier's modulus; NaN for brute force) per point.

    **Raises:** `ValueError` for values that are not a strictly monotonic vector, the exact
    dead zone, `every < 1`, `batch < 1`, a train, or what `sweep` refuses.
    """
    from ._train import GearTrain

    if isinstance(model, GearTrain):
        raise ValueError("hybrid diagrams take a HelicalPairDynamics (not a GearTrain) for now")
    if getattr(model, "dead_zone", "smooth") == "exact":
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
    if every < 1 or batch < 1 or chunk_size < 1:
        raise ValueError("need every >= 1, batch >= 1 and chunk_size >= 1")
    n = values.size
    n_local = len(jax.local_devices())
    n_devices = n_local if devices is None else int(devices)
    family = ModelFamily(model, parameter)  # refuses an unknown parameter
    kw = dict(
        outputs=tuple(outputs),
        transient_periods=transient_periods,
        kept_periods=kept_periods,
        samples_per_period=samples_per_period,
        lyapunov_periods=lyapunov_periods,
        solver=solver,
        stepsize_controller=stepsize_controller,
        devices=devices,
        progress=progress,
        **sweep_options,
    )

    def brute(index):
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
        samples=samples_per_period,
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
    ds = _assemble(model, family, values, parts, accepted, sampled, outputs, kept_periods, every)
    spans = zip(clock[:-1], clock[1:], strict=True)
    for key, (a, b) in zip(("coarse", "shooting", "brute_force"), spans, strict=True):
        ds.attrs[f"seconds_{key}"] = round(b - a, 3)
    return ds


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
    """Newton at each of `values (m,)` from SI `guesses (m, n)`, in batches of `batch`:
    converged flags, Floquet multipliers, Jacobian evaluations, and the SI state and
    samples over one period of the converged orbits (zeros elsewhere).

    A vmapped Newton loop runs until its slowest lane converges, so each round stops a
    batch after `ROUND` Jacobian evaluations (most orbits converge in the first) and the
    rest continue from their last iterate, side by side, in the next round."""
    m, n = guesses.shape
    dtype = jnp.float64
    numerics = _Numerics(
        t0=jnp.asarray(0.0, dtype),
        start=jnp.asarray(0.0, dtype),
        scale=jnp.asarray(1.0, dtype),
        sigma=jnp.asarray(1.0, dtype),
        n_periods=1,
        solver=solver,
        controller=controller,
        max_steps=100_000,
        max_newton_steps=min(ROUND, newton["max_newton_steps"]),
        rtol=newton["rtol"],
        atol=newton["atol"],
    )
    out = {
        "x": np.zeros((m, n + 1)),
        "jacobian": np.zeros((m, n, n + 1)),
        "newton_steps": np.zeros(m, np.int64),
        "converged": np.zeros(m, bool),
    }

    def run(numerics, index, function, *inputs):
        pieces = []
        for lo in range(0, index.size, batch):
            count = min(batch, index.size - lo)
            pad = index[np.r_[np.arange(lo, lo + count), np.full(batch - count, lo + count - 1)]]
            args = [_sharded(jnp.asarray(a[pad], dtype), n_devices) for a in inputs]
            result = function(family, numerics, *args)
            pieces.append(jax.tree_util.tree_map(lambda v, c=count: np.asarray(v)[:c], result))
        return jax.tree_util.tree_map(lambda *p: np.concatenate(p), *pieces)

    x0 = np.asarray(_from_si_many(family, jnp.asarray(values, dtype), jnp.asarray(guesses)))
    x0 = np.concatenate([x0, np.zeros((m, 1))], 1)
    todo, left = np.arange(m), newton["max_newton_steps"]
    while todo.size and left > 0:
        x, jacobian, _, k, converged = run(numerics, todo, _newton_batch, values, x0)
        out["x"][todo], out["jacobian"][todo] = x, jacobian
        out["newton_steps"][todo] += k
        out["converged"][todo] = converged
        x0[todo] = x
        left -= numerics.max_newton_steps
        todo = todo[~converged & np.all(np.isfinite(x), 1)]
    out["multipliers"] = np.stack([_sorted_multipliers(j[:, :n]) for j in out["jacobian"]]).reshape(
        m, n
    )
    del out["jacobian"]
    done = np.flatnonzero(out["converged"])
    if done.size:
        sample = lambda f, q, v, u: _orbit_batch(f, q, samples, v, u)  # noqa: E731
        orbit = run(numerics, done, sample, values, out["x"][:, :n])
        for key, value in orbit.items():
            out[key] = np.zeros((m,) + value.shape[1:], value.dtype)
            out[key][done] = value
    return out


def _sharded(x, n_devices: int):
    """`x` split over its leading axis across `n_devices` local devices (the compiled batch
    is then partitioned over them)."""
    if n_devices == 1:
        return x
    from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

    mesh = Mesh(np.asarray(jax.local_devices()[:n_devices]), ("x",))
    return jax.device_put(x, NamedSharding(mesh, P("x")))


@eqx.filter_jit
def _newton_batch(family, numerics, values, x0):
    """`_correct` at the fixed parameters `values (batch,)` from `x0 (batch, n + 1)`."""

    def one(value, x):
        at = eqx.tree_at(lambda m: m.start, numerics, value)
        border = jnp.zeros_like(x).at[-1].set(1.0)
        return _correct(family, at, x, border)

    return jax.vmap(one)(values, x0)


@eqx.filter_jit
def _orbit_batch(family, numerics, samples: int, values, u):
    return jax.vmap(lambda v, z: _orbit(family, numerics, v, z, samples))(values, u)


def _orbit(family, numerics, value, u, samples: int):
    """The SI state at the section, the outputs (`dte`, `mesh_force`) and SI states at
    `samples` times over one period, and the period (s) of the orbit through `u`."""
    vector_field, period = family(value)
    ts = numerics.t0 + period * jnp.arange(samples + 1, dtype=u.dtype) / samples
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        numerics.solver,
        t0=numerics.t0,
        t1=numerics.t0 + period,
        dt0=period / 64,
        y0=u,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=numerics.controller,
        max_steps=numerics.max_steps,
        throw=False,
    )
    us = solution.ys[:-1]
    outputs = jax.vmap(lambda t, y: family.outputs(value, t, y))(ts[:-1], us)
    si_states = jax.vmap(lambda t, y: family.to_si(value, t, y)[1])(ts[:-1], us)
    return {"state": si_states[0], "states": si_states, **outputs}


def _stats(x: np.ndarray, kept: int) -> dict[str, np.ndarray]:
    """Mean, RMS about the mean, peak-to-peak and largest magnitude over `kept` periods of
    samples `x (point, sample)` of one period, both ends of the window included (the
    section sample `kept + 1` times, each other `kept` times), as the sweep takes them."""
    s = x.shape[1]
    weight = np.full(s, float(kept))
    weight[0] += 1.0
    total = kept * s + 1
    mean = (x * weight).sum(1) / total
    square = (x**2 * weight).sum(1) / total
    return {
        "mean": mean,
        "rms": np.sqrt(np.maximum(square - mean**2, 0.0)),
        "peak_to_peak": x.max(1) - x.min(1),
        "max_abs": np.abs(x).max(1),
    }


def _assemble(model, family, values, parts, accepted, shot, outputs, kept, every):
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
            "final_state": shot["state"],
        }
        for signal in DERIVED_OUTPUTS:
            for stat, value in _stats(shot[signal], kept).items():
                fill[f"{signal}_{stat}"] = value
        states = list(model.state_names())
        for output in outputs:
            section = (
                shot[output][:, 0]
                if output in DERIVED_OUTPUTS
                else shot["state"][:, states.index(output)]
            )
            fill[f"poincare_{output}"] = np.repeat(section[:, None], kept, 1)
        for key, value in fill.items():
            if key in data:
                data[key][accepted] = value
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
