"""Attractor diagrams: every attractor found at each value of a parameter, the search at
each value seeded with the attractors of its neighbours, up and down."""

from __future__ import annotations

from collections.abc import Callable

import jax.numpy as jnp
import numpy as np

from ._attractors import Attractors, Ensemble, Grouping, _as_family, find_attractors
from ._settle import Settling


def _interleaved(a: list, b: list) -> list:
    """`a[0], b[0], a[1], b[1], ...`, then the rest of the longer."""
    out = []
    for k in range(max(len(a), len(b))):
        out += a[k : k + 1] + b[k : k + 1]
    return out


def _seeds(found: Attractors | None) -> list[np.ndarray]:
    """States on the attractors of a neighbouring value: the refined orbit's section state,
    or the first section point."""
    if found is None:
        return []
    return [a.orbit_state if a.orbit_state is not None else a.section[0] for a in found.attractors]


def attractor_diagram(
    model,
    values,
    *,
    parameter: str = "speed",
    ensemble: Ensemble = Ensemble(members=16),
    settling: Settling = Settling(),
    grouping: Grouping = Grouping(),
    seed_slots: int = 8,
    progress: Callable[[int, int], None] | None = None,
):
    """The attractors at each of `values` (ascending) of `parameter`.

    At each value `find_attractors` searches from `ensemble` (the same draws at every
    value) and from the states on the attractors found at the neighbouring values: first
    upward, each value seeded from the one below, then downward, each seeded from both
    neighbours, so that an attractor followed from either side is found where a random
    draw would miss its small basin. Basin fractions count the draws only. `seed_slots`
    states on the neighbours' attractors are added at each value (those of the two
    neighbours alternately, each loudest first; repeated to fill the slots, the box's
    centre at the first value, so that every value runs one compiled batch).

    **Returns:** an `xarray.Dataset` over `(parameter, attractor)`, the attractor axis
    padded to the largest count: `count`, and per attractor `label`, `period`,
    `basin_fraction` with `basin_low` and `basin_high`, `from_rest`, `contact`,
    `lyapunov_per_period`, `state_at_section (parameter, attractor, state)` (a point of
    its section: the orbit refined by shooting where it was, else the settled state) and
    the RMS and peak of each of the model's signals (`dte_rms`, ...), loudest first.

    **Raises:** `ValueError` for fewer than 2 values, values not ascending, or as
    `find_attractors`.
    """
    import xarray as xr

    if not isinstance(seed_slots, int) or seed_slots < 1:
        raise ValueError(f"seed_slots must be a positive integer, got {seed_slots!r}")
    values = np.asarray(values, float)
    if values.ndim != 1 or values.size < 2 or not np.all(np.diff(values) > 0):
        raise ValueError(f"values must be at least 2 ascending numbers, got {values}")
    if ensemble.extra is not None:
        raise ValueError("ensemble.extra: the diagram seeds each value itself; leave it unset")
    family, _ = _as_family(model, parameter)
    centre = ensemble.draws(family, jnp.asarray(values[0], jnp.float64))[0]  # the box's centre

    def search(k, seeds):
        # a fixed number of seed slots (the last seed repeated, or the first draw when
        # there is none), so that every value runs the one compiled batch
        seeds = list(seeds) or [centre]  # the first value of the upward pass: none yet
        extra = np.asarray((seeds + [seeds[-1]] * seed_slots)[:seed_slots])
        run = Ensemble(ensemble.members, ensemble.seed, ensemble.box, extra)
        return find_attractors(
            model,
            values[k],
            parameter=parameter,
            ensemble=run,
            settling=settling,
            grouping=grouping,
        )

    n = values.size
    up: list[Attractors] = []
    for k in range(n):
        up.append(search(k, _seeds(up[-1] if up else None)))
        if progress is not None:
            progress(k + 1, 2 * n)
    found: list[Attractors | None] = [None] * n
    found[-1] = up[-1]
    for k in range(n - 2, -1, -1):
        below = up[k - 1] if k > 0 else None
        found[k] = search(k, _interleaved(_seeds(below), _seeds(found[k + 1])))
        if progress is not None:
            progress(2 * n - 1 - k, 2 * n)
    if progress is not None:
        progress(2 * n, 2 * n)
    width = max(f.count for f in found)
    names = found[0].signal_names

    def column(get, fill, dtype=None):
        out = np.full((n, width), fill, dtype=dtype)
        for k, f in enumerate(found):
            for j, a in enumerate(f.attractors):
                out[k, j] = get(a)
        return out

    dims = (family.parameter.name if family.model() is not None else "parameter", "attractor")
    data = {
        "count": ((dims[0],), np.asarray([f.count for f in found], np.int32)),
        "label": (dims, column(lambda a: a.label, "", dtype=object).astype(str)),
        "period": (dims, column(lambda a: a.period or 0, 0, dtype=np.int32)),
        "basin_fraction": (dims, column(lambda a: a.basin_fraction, np.nan)),
        "basin_low": (dims, column(lambda a: a.basin_interval[0], np.nan)),
        "basin_high": (dims, column(lambda a: a.basin_interval[1], np.nan)),
        "from_rest": (dims, column(lambda a: a.from_rest, False, dtype=bool)),
        "contact": (dims, column(lambda a: a.contact or "", "", dtype=object).astype(str)),
        "lyapunov_per_period": (dims, column(lambda a: a.lyapunov_per_period, np.nan)),
    }
    n_states = found[0].initial.shape[1]
    section = np.full((n, width, n_states), np.nan)
    for k, f in enumerate(found):
        for j, a in enumerate(f.attractors):
            section[k, j] = a.orbit_state if a.orbit_state is not None else a.section[0]
    data["state_at_section"] = ((*dims, "state"), section)
    for name in names:
        key = name.replace("[", "_").replace("]", "")
        data[f"{key}_rms"] = (dims, column(lambda a, s=name: a.signals[s]["rms"], np.nan))
        data[f"{key}_peak"] = (dims, column(lambda a, s=name: a.signals[s]["peak"], np.nan))
    return xr.Dataset(
        data,
        coords={
            dims[0]: values,
            "attractor": np.arange(width),
            "state": list(family.state_names(n_states)),
        },
        attrs={
            "kind": "attractor_diagram",
            "parameter": dims[0],
            "members": int(ensemble.members),
            "seed": int(ensemble.seed),
            "transient_periods": int(settling.horizon.transient_periods),
            "kept_periods": settling.horizon.kept_periods,
        },
    )


def coexistence_windows(ds) -> list[tuple[float, float]]:
    """The spans of the parameter where more than one attractor was found: `(first, last)`
    value of each run of values with `count > 1`."""
    name = ds.attrs["parameter"]
    values, many = ds[name].values, ds["count"].values > 1
    windows, start = [], None
    for k, flag in enumerate(many):
        if flag and start is None:
            start = k
        if start is not None and (not flag or k == many.size - 1):
            stop = k if flag else k - 1
            windows.append((float(values[start]), float(values[stop])))
            start = None
    return windows
