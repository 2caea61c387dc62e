"""Basin maps: a grid of initial states over two state coordinates, the other states at the
box's centre, each labelled with the attractor it settles on; chunk by chunk into a store,
so that an interrupted map resumes."""

from __future__ import annotations

import math
from collections.abc import Callable

import jax.numpy as jnp
import numpy as np

from ._attractors import Attractors, Grouping, _from_si, _operating_point, _search
from ._box import StateBox
from ._settle import Settled, Settling, settle


def _state_index(names: tuple[str, ...], coordinate: str | int) -> int:
    if isinstance(coordinate, int | np.integer):
        index = int(coordinate)
    elif coordinate in names:
        index = names.index(coordinate)
    else:
        raise ValueError(
            f"coordinates: {coordinate!r} is not a state of the model (states: {', '.join(names)})"
        )
    if not 0 <= index < len(names):
        raise ValueError(f"coordinates: state index {index} outside [0, {len(names)})")
    return index


def basin_map(
    model,
    value: float | None = None,
    *,
    parameter: str = "speed",
    coordinates: tuple[str | int, str | int] = ("x", "dx"),
    grid: tuple[int, int] = (64, 64),
    box: StateBox | None = None,
    settling: Settling = Settling(),
    grouping: Grouping = Grouping(),
    chunk_size: int = 256,
    store=None,
    progress: Callable[[int, int], None] | None = None,
):
    """The basins of attraction over a grid of initial states in two state coordinates.

    **Arguments:**

    - `model`, `value`, `parameter`: the operating point, as for `find_attractors`.
    - `coordinates`: the two states spanned by the grid, by name (the model's
      `state_names()`, `("x", "dx")` by default) or index; the other states sit at the box's
      centre (the static equilibrium for a gear model's default box).
    - `grid`: points along each coordinate, across the box.
    - `box`: a `StateBox` (reported units), default the model's.
    - `settling`, `grouping`: as for `find_attractors`; the attractors are grouped over
      the whole grid, with the start from rest (the box's centre) as member 0.
    - `chunk_size`: initial states integrated together (one compiled program).
    - `store`: a `SweepStore` that each chunk's raw results go to as it finishes; a rerun
      with the same inputs reads them back and computes only the rest.
    - `progress`: called as `progress(states_done, states)` after each chunk (computed or
      read back from the store).

    **Returns:** an `xarray.Dataset`: `basin (coordinate 1, coordinate 2)` the index of
    the attractor each grid state reaches (-1: its integration failed), the two grid axes
    as coordinates, and per attractor (dim `attractor`) its label, period, basin fraction
    over the grid, Wilson interval, contact regime, first signal's RMS and its section
    point in the two coordinates; provenance attributes.

    **Raises:** `ValueError` for coordinates that are not two distinct states, a grid of
    fewer than 2 points along an axis, a bad box, chunk size or operating point.
    """

    from .._sweep._sweeps import model_fingerprint

    if len(grid) != 2 or not all(isinstance(n, int | np.integer) and n >= 2 for n in grid):
        raise ValueError(f"grid must have at least 2 points along each axis, got {grid}")
    if not isinstance(chunk_size, int | np.integer) or chunk_size < 1:
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    family, x, value = _operating_point(model, value, parameter, settling, grouping)
    box = box if box is not None else StateBox(*family.default_box(x))
    names = tuple(family.state_names(box.n_states))
    if len(coordinates) != 2:
        raise ValueError(f"coordinates must name two states, got {coordinates}")
    i, j = (_state_index(names, c) for c in coordinates)
    grid_states, axis1, axis2 = box.grid((i, j), tuple(int(n) for n in grid))
    initial = np.concatenate([np.asarray(box.center)[None], np.asarray(grid_states)])
    n = initial.shape[0]
    n_chunks = math.ceil(n / chunk_size)
    if store is not None:
        store.open(
            {
                "kind": "basin_map",
                "parameter": parameter,
                "value": value,
                "coordinates": [names[i], names[j]],
                "grid": [int(g) for g in grid],
                "center": np.asarray(box.center).tolist(),
                "half_width": np.asarray(box.half_width).tolist(),
                "settling": repr(settling),
                "chunk_size": int(chunk_size),
                "model": model_fingerprint(family.model()) if family.model() is not None else "",
            }
        )
    parts = []
    try:
        done = set(store.finished()) if store is not None else set()
        for k in range(n_chunks):
            if k in done:
                parts.append(store.read(k))
                if progress is not None:
                    progress(min((k + 1) * chunk_size, n), n)
                continue
            index = np.arange(k * chunk_size, (k + 1) * chunk_size).clip(max=n - 1)
            u0 = _from_si(family, x, jnp.asarray(initial[index], jnp.float64))
            arrays = {
                key: np.asarray(v) for key, v in settle(family, settling, x, u0)._asdict().items()
            }
            if store is not None:
                store.write(k, arrays)
            parts.append(arrays)
            if progress is not None:
                progress(min((k + 1) * chunk_size, n), n)
    finally:
        if store is not None:
            store.release()
    settled = Settled(
        **{key: np.concatenate([p[key] for p in parts])[:n] for key in Settled._fields}
    )
    found = _search(family, x, value, initial, settled, settling, grouping, True, n)
    return _dataset(found, names, (i, j), axis1, axis2, grid, settling)


def _dataset(found: Attractors, names, coordinates, axis1, axis2, grid, settling: Settling):
    """The basin map as an `xarray.Dataset` (see `basin_map`)."""
    import xarray as xr

    from .._sweep._store import jaxgear_version

    i, j = coordinates
    a, b = names[i], names[j]
    labels = found.labels[1:].reshape(grid)  # member 0 is the start from rest
    attractors = found.attractors
    counts = np.asarray([np.sum(labels == k) for k in range(len(attractors))])
    total = max(int(np.sum(labels >= 0)), 1)
    first = found.signal_names[0] if found.signal_names else None
    key = first.replace("[", "_").replace("]", "") if first else None
    data = {
        "basin": ((a, b), labels.astype(np.int32)),
        "label": (
            ("attractor",),
            np.asarray([t.label for t in attractors], dtype=object).astype(str),
        ),
        "period": (("attractor",), np.asarray([t.period or 0 for t in attractors], np.int32)),
        "basin_fraction": (("attractor",), counts / total),
        "from_rest": (("attractor",), np.asarray([t.from_rest for t in attractors], bool)),
        "contact": (("attractor",), np.asarray([t.contact or "" for t in attractors], dtype=str)),
        f"section_{a}": (("attractor",), np.asarray([t.section[0, i] for t in attractors])),
        f"section_{b}": (("attractor",), np.asarray([t.section[0, j] for t in attractors])),
    }
    if first is not None:
        data[f"{key}_rms"] = (
            ("attractor",),
            np.asarray([t.signals[first]["rms"] for t in attractors]),
        )
    from ._grouping import wilson_interval

    intervals = np.asarray([wilson_interval(int(c), total) for c in counts]).reshape(-1, 2)
    data["basin_low"] = (("attractor",), intervals[:, 0])
    data["basin_high"] = (("attractor",), intervals[:, 1])
    ds = xr.Dataset(
        data,
        coords={a: axis1, b: axis2, "attractor": np.arange(len(attractors))},
        attrs={
            "kind": "basin_map",
            "parameter": found.parameter,
            "value": found.value,
            "grid_coordinates": f"{a},{b}",
            "failed": int(np.sum(labels < 0)),
            "transient_periods": int(settling.horizon.transient_periods),
            "kept_periods": settling.horizon.kept_periods,
            "jaxgear_version": jaxgear_version(),
        },
    )
    return ds
