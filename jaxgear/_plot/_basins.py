"""Figures of basin maps (a leaf of the package: the only place, with the other `_plot_*`
modules, that imports matplotlib)."""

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
