"""Simulated vibration datasets of faulty gears, for diagnosis and machine learning.

`fault_dataset` simulates every combination of fault severity and speed of a pair (in
vmapped chunks, resumable through a `SweepStore`), and keeps for each: the dynamic
transmission error and a housing-acceleration proxy sampled uniformly over whole pinion
revolutions, their time-synchronous averages, the condition indicators of
`_diagnostics.py`, and the labels. Noise is Gaussian from a seeded JAX key.

The severity of each fault, as a number from 0 (healthy) up:

- `crack`: the crack depth as a fraction of the tooth thickness at the root, a straight
  crack through the whole face at 45 degrees, on the pinion tooth `tooth`;
- `spall`: the fraction of the path of contact the spall covers, centred on the pitch
  point, over the whole face width;
- `chip`: the fraction of the addendum lost at the tip;
- `missing`: any severity above 0 removes the tooth.

The acceleration proxy is `housing_acceleration`: the sum of the dynamic bearing forces of
both gears along the line of action divided by `housing_mass`, the acceleration of a rigid
housing of that mass on which only the bearing forces act.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._analysis._diagnostics import indicators, time_synchronous_average
from .._dynamics._helical_pair import HelicalPairDynamics
from .._dynamics._train import GearTrain, faulty_train
from .._geometry._involute import pair_geometry
from .._geometry._tooth_condition import ToothCondition, ToothConditions
from .._parameters import unit
from .._stiffness._slice import tooth_section


FAULTS = ("crack", "spall", "chip", "missing")
SIGNALS = ("dte", "acceleration")


def fault_conditions(pair, fault: str, severity, tooth: int = 0) -> ToothConditions:
    """The `ToothConditions` of one faulty pinion tooth with `severity` of `fault` (see the
    module text for each fault's measure). `severity` may be traced.

    **Raises:** `ValueError` for an unknown fault."""
    if fault not in FAULTS:
        raise ValueError(f"fault must be one of {', '.join(FAULTS)}, got {fault!r}")
    geo = pair_geometry(pair)
    s = jnp.asarray(severity)
    if fault == "crack":
        depth = s * 2 * tooth_section(geo.pinion).root_half_width
        condition = ToothCondition(crack_depth=depth)
    elif fault == "spall":
        length = s * (geo.path_end - geo.path_start)
        # the pitch point, where the working pitch circles touch: r_w1 sin(alpha_wt)
        alpha_t, alpha_wt = geo.transverse_pressure_angle, geo.working_pressure_angle
        working_radius = geo.pinion.pitch_radius * (jnp.cos(alpha_t) / jnp.cos(alpha_wt))
        pitch = working_radius * jnp.sin(alpha_wt) - geo.path_start
        start = jnp.clip(pitch - length / 2, 0.0, geo.path_end - geo.path_start - length)
        condition = ToothCondition(spall_start=start, spall_length=length)
    elif fault == "chip":
        addendum = geo.pinion.tip_radius - geo.pinion.pitch_radius
        condition = ToothCondition(lost_height=s * addendum)
    else:
        height = geo.pinion.tip_radius - geo.pinion.root_radius
        condition = ToothCondition(lost_height=jnp.where(s > 0, height, 0.0))
    return ToothConditions(pinion={tooth: condition})


def _grid(severities, speeds):
    s, v = np.meshgrid(np.asarray(severities, float), np.asarray(speeds, float), indexing="ij")
    return s.reshape(-1), v.reshape(-1)


class _Point(eqx.Module):
    """One dataset point's simulation: the train, the faulty mesh and the options (static;
    the horizon in the faulty train's section periods)."""

    train: GearTrain
    fault: str = eqx.field(static=True)
    tooth: int = eqx.field(static=True)
    mesh: int = eqx.field(static=True)
    transient: int = eqx.field(static=True)
    kept: int = eqx.field(static=True)
    samples: int = eqx.field(static=True)
    housing_mass: float = eqx.field(static=True)

    def faulty(self, severity, speed) -> GearTrain:
        train = eqx.tree_at(lambda m: m.speed, self.train, speed)
        pair = train.mesh_at(self.mesh).pair
        conditions = fault_conditions(pair, self.fault, severity, self.tooth)
        return faulty_train(train, conditions, self.mesh)

    def __call__(self, severity, speed):
        from .._analysis._response import housing_acceleration, mesh_deflection_and_force
        from .._solve._simulate import simulate

        response = simulate(
            self.faulty(severity, speed),
            transient_periods=self.transient,
            kept_periods=self.kept,
            samples_per_period=self.samples,
            throw=False,
        )
        delta, _ = mesh_deflection_and_force(response)
        acceleration = housing_acceleration(response, self.housing_mass)
        return delta[:, self.mesh], acceleration, response.successful


def _revolutions_per_section(point: _Point, severity: float, speed: float) -> int:
    """Revolutions of the faulty pinion in one section period of the faulty train (a
    whole number: the section holds whole periods of the faulty mesh's tooth pattern).

    **Raises:** `ValueError` where the faulty train's forcing has no common period."""
    train = point.faulty(jnp.asarray(severity), jnp.asarray(speed))
    if not train.forcing_periodic:
        raise ValueError(
            f"mesh {point.mesh}: with a fault on its pinion the train's forcing has no common "
            f"period within max_section_periods = {train.max_section_periods} input-mesh "
            "periods; raise max_section_periods"
        )
    teeth = int(train.meshes[point.mesh].pair.pinion.teeth)
    turns = train.excitation().mesh_cycles[point.mesh] / teeth
    if turns.denominator != 1:  # pragma: no cover - the faulty pattern repeats each turn
        raise ValueError(f"the section is {turns} turns of the faulty pinion, not a whole number")
    return int(turns)


def fault_dataset(
    model: HelicalPairDynamics | GearTrain,
    *,
    fault: str,
    severities: Sequence[float],
    speeds: Sequence[float],
    noise: float = 0.0,
    seed: int = 0,
    tooth: int = 0,
    mesh: int = 0,
    transient_revolutions: int = 8,
    revolutions: int = 4,
    samples_per_mesh: int = 16,
    housing_mass: float = 20.0,
    chunk_size: int = 8,
    store=None,
    progress: Callable[[int, int], None] | None = None,
):
    """Simulate a faulty pair or train over a grid of severities and speeds.

    **Arguments:**

    - `model`: the healthy `HelicalPairDynamics` or `GearTrain` (its speed is replaced).
    - `fault`, `severities`: the fault (`FAULTS`) and its severities (module text).
    - `speeds`: rpm of the input. Every severity is simulated at every speed.
    - `noise`: Gaussian noise added to each signal, standard deviation `noise` times the
      RMS of that signal's fluctuation; from `jax.random.key(seed)`, one key per point.
    - `tooth`: the faulty pinion tooth.
    - `mesh`: the mesh whose pinion (its driver) carries the fault, an index into a
      train's meshes (`meshes[mesh]`); 0 for a pair. The DTE is that mesh's.
    - `transient_revolutions`, `revolutions`: revolutions of the faulty pinion discarded
      and kept (rounded up to whole section periods of the faulty train; the kept signal
      is cut to `revolutions`).
    - `samples_per_mesh`: samples per mesh period (`teeth * samples_per_mesh` per
      revolution, uniform in angle at constant speed).
    - `housing_mass`: kg, for the acceleration proxy.
    - `chunk_size`: points simulated together (one compiled program).
    - `store`: a `SweepStore` to write each chunk to as it finishes and to resume from.
    - `progress`: called as `progress(points_done, points)` after each chunk.

    **Returns:** an `xarray.Dataset` with dims `(point, time)` for the signals and their
    TSA `(point, angle)`, the labels `severity`, `speed`, `fault`, the indicators per
    signal (`dte_rms`, `acceleration_kurtosis`, ...), `successful`, and provenance attrs.

    **Raises:** `ValueError` for a bad fault, severity, speed, count or mesh, or a train
    whose forcing with the fault has no common period.
    """
    import xarray as xr

    from ._sweeps import model_fingerprint

    if fault not in FAULTS:
        raise ValueError(f"fault must be one of {', '.join(FAULTS)}, got {fault!r}")
    sev = np.asarray(severities, float)
    spd = np.asarray(speeds, float)
    if sev.ndim != 1 or sev.size == 0 or not np.all(np.isfinite(sev)) or np.any(sev < 0):
        raise ValueError(f"severities must be a non-empty list of numbers >= 0, got {sev}")
    limit = {"crack": 1 / (2 * np.sin(np.pi / 4)), "spall": 1.0, "chip": 1.0, "missing": np.inf}
    if np.any(sev > limit[fault]):
        raise ValueError(
            f"severities: {fault} severity {sev.max():.4g} exceeds its largest meaningful "
            f"value {limit[fault]:.4g}"
        )
    if spd.ndim != 1 or spd.size == 0 or not np.all(np.isfinite(spd) & (spd > 0)):
        raise ValueError(f"speeds must be a non-empty list of positive rpm, got {spd}")
    for name, value in (
        ("transient_revolutions", transient_revolutions),
        ("revolutions", revolutions),
        ("samples_per_mesh", samples_per_mesh),
        ("chunk_size", chunk_size),
    ):
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    if not noise >= 0:
        raise ValueError(f"noise must be >= 0, got {noise}")
    train = model.as_train()
    probe = _Point(train, fault, tooth, mesh, 1, 1, 1, float(housing_mass))
    turns = _revolutions_per_section(probe, float(sev.max()), float(spd[0]))  # checks `mesh`
    z1 = int(train.meshes[mesh].pair.pinion.teeth)
    spr = z1 * samples_per_mesh
    point = _Point(
        train,
        fault,
        tooth,
        mesh,
        math.ceil(transient_revolutions / turns),
        math.ceil(revolutions / turns),
        turns * spr,
        float(housing_mass),
    )
    severity, speed = _grid(sev, spd)
    n = severity.size
    n_chunks = math.ceil(n / chunk_size)
    run = eqx.filter_jit(eqx.filter_vmap(point))
    if store is not None:
        store.open(
            {
                "kind": "fault_dataset",
                "fault": fault,
                "severities": sev.tolist(),
                "speeds": spd.tolist(),
                "tooth": tooth,
                "mesh": mesh,
                "transient_revolutions": transient_revolutions,
                "revolutions": revolutions,
                "samples_per_mesh": samples_per_mesh,
                "housing_mass": float(housing_mass),
                "chunk_size": chunk_size,
                "model": model_fingerprint(model),
            }
        )
    chunks = []
    try:
        done = set(store.finished()) if store is not None else set()
        for k in range(n_chunks):
            if k in done:
                chunks.append(store.read(k))
                continue
            index = np.arange(k * chunk_size, (k + 1) * chunk_size).clip(max=n - 1)
            dte, acc, ok = run(jnp.asarray(severity[index]), jnp.asarray(speed[index]))
            arrays = {"dte": np.asarray(dte), "acceleration": np.asarray(acc), "ok": np.asarray(ok)}
            if store is not None:
                store.write(k, arrays)
            chunks.append(arrays)
            if progress is not None:
                progress(min((k + 1) * chunk_size, n), n)
    finally:
        if store is not None:
            store.release()
    signals = {name: np.concatenate([c[name] for c in chunks])[:n] for name in SIGNALS}
    ok = np.concatenate([c["ok"] for c in chunks])[:n]
    keys = jax.random.split(jax.random.key(seed), n)
    data = {}
    for j, name in enumerate(SIGNALS):
        x = jnp.asarray(signals[name])
        x = x[:, : revolutions * spr]
        scale = jnp.std(x, -1, keepdims=True)
        draw = jax.vmap(
            lambda key, like, j=j: jax.random.normal(jax.random.fold_in(key, j), like.shape)
        )
        x = x + noise * scale * draw(keys, x)
        tsa = time_synchronous_average(x, spr)
        found = indicators(tsa, z1).as_dict()
        data[name] = (("point", "time"), np.asarray(x))
        data[f"{name}_tsa"] = (("point", "angle"), np.asarray(tsa))
        for key, value in found.items():
            data[f"{name}_{key}"] = (("point",), np.asarray(value))
    data["severity"] = (("point",), severity)
    data["speed"] = (("point",), speed)
    data["successful"] = (("point",), ok)
    from ._store import jaxgear_version

    dataset = xr.Dataset(
        data,
        coords={"angle": np.arange(spr) / spr * 360.0},
        attrs={
            "fault": fault,
            "tooth": tooth,
            "fault_mesh": mesh,
            "pinion_teeth": z1,
            "samples_per_revolution": spr,
            "revolutions": revolutions,
            "transient_revolutions": transient_revolutions,
            "noise": float(noise),
            "seed": seed,
            "housing_mass_kg": float(housing_mass),
            "jaxgear_version": jaxgear_version(),
            "severity_measure": _MEASURES[fault],
        },
    )
    dataset["dte"].attrs["units"] = "m"
    dataset["acceleration"].attrs["units"] = "m/s^2"
    dataset["speed"].attrs["units"] = unit("speed")
    dataset["angle"].attrs["units"] = "deg of pinion rotation"
    return dataset


_MEASURES = {
    "crack": "crack depth / tooth thickness at the root (straight crack, whole face, 45 deg)",
    "spall": "spall length / length of the path of contact (centred on the pitch point)",
    "chip": "height lost at the tip / addendum",
    "missing": "tooth removed when > 0",
}
