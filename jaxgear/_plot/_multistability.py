"""Figures of basin maps and attractor diagrams (a leaf of the package: the only place,
with the other `_plot_*` modules, that imports matplotlib)."""

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap


def plot_basins(ds, *, ax=None):
    """Draw a basin map (`jaxgear.basin_map`): each grid state coloured by the attractor it
    settles on (grey where its integration failed), each attractor's section point marked
    on top and named in the legend with its basin fraction; the start from rest starred.

    **Arguments:** `ds`, the dataset of `basin_map`; `ax`, the axes to draw on (default a
    new figure).

    **Returns:** the figure.
    """
    a, b = str(ds.attrs["grid_coordinates"]).split(",")
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 5.2), layout="constrained")
    else:
        fig = ax.figure
    n = ds.sizes["attractor"]
    colours = [plt.get_cmap("tab10")(k % 10) for k in range(n)]
    cmap = ListedColormap([(0.8, 0.8, 0.8, 1.0), *colours])
    norm = BoundaryNorm(np.arange(-1.5, n + 0.5), cmap.N)
    x, y = ds[a].values, ds[b].values
    ax.pcolormesh(x, y, ds["basin"].values.T, cmap=cmap, norm=norm, shading="nearest")
    for k in range(n):
        name = str(ds["label"].values[k])
        fraction = float(ds["basin_fraction"].values[k])
        rest = bool(ds["from_rest"].values[k])
        ax.plot(
            ds[f"section_{a}"].values[k],
            ds[f"section_{b}"].values[k],
            marker="*" if rest else "o",
            markersize=12 if rest else 7,
            markeredgecolor="black",
            color=colours[k],
            linestyle="none",
            label=f"{name}: {100 * fraction:.1f} %" + (" (from rest)" if rest else ""),
        )
    ax.set_xlabel(a)
    ax.set_ylabel(b)
    ax.set_title(f"basins at {ds.attrs['parameter']} = {ds.attrs['value']:g}")
    ax.legend(loc="upper right", fontsize="small", framealpha=0.9)
    return fig


def plot_attractor_diagram(ds, *, signal: str = "dte", ax=None):
    """Draw an attractor diagram (`jaxgear.attractor_diagram`): the RMS of `signal` of
    every attractor at each parameter value (for a family without signals, its first
    state at the section), shaded by its basin fraction (pale where only
    the neighbours' states reach it), the attractor reached from rest ringed, and the
    spans where several attractors coexist shaded.

    **Returns:** the figure.
    """
    from .._multistability._diagram import coexistence_windows

    name = ds.attrs["parameter"]
    if ax is None:
        fig, ax = plt.subplots(figsize=(7.0, 4.2), layout="constrained")
    else:
        fig = ax.figure
    values = ds[name].values
    if f"{signal}_rms" in ds:
        rms, label = ds[f"{signal}_rms"].values, f"{signal} RMS"
        unit = 1e6 if signal.startswith("dte") else 1.0
    else:  # a family without signals: its first state at the section
        state = str(ds["state"].values[0])
        rms, label, unit = ds["state_at_section"].values[..., 0], f"{state} at the section", 1.0
    for low, high in coexistence_windows(ds):
        ax.axvspan(low, high, color="0.9", zorder=0)
    x = np.broadcast_to(values[:, None], rms.shape)
    fraction = np.nan_to_num(ds["basin_fraction"].values)
    colours = plt.get_cmap("viridis")(0.15 + 0.85 * fraction)
    colours[..., 3] = 0.35 + 0.65 * fraction
    ok = np.isfinite(rms)
    ax.scatter(x[ok], unit * rms[ok], c=colours[ok], s=18, edgecolors="none", label="attractor")
    rest = ds["from_rest"].values & ok
    ax.scatter(
        x[rest],
        unit * rms[rest],
        s=60,
        facecolors="none",
        edgecolors="crimson",
        label="reached from rest",
    )
    ax.set_xlabel(name)
    ax.set_ylabel(label + (" (um)" if unit != 1.0 else ""))
    ax.legend(loc="best", fontsize="small")
    return fig
