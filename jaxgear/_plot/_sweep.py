"""Figures of sweep datasets: the bifurcation diagram (Poincare samples coloured by motion
class over the swept parameter, the largest Lyapunov exponent in a panel below; up and
down continuation overlaid) and the 2-D map of a grid sweep. A leaf of the package."""

from __future__ import annotations

import numpy as np


# Motion categories drawn: (label, colour).
CATEGORIES = (
    ("period-1", "#1f77b4"),
    ("period-2", "#2ca02c"),
    ("period-3+", "#9467bd"),
    ("quasi-periodic", "#ff7f0e"),
    ("chaotic", "#d62728"),
    ("aperiodic", "#8c564b"),
    ("failed", "#7f7f7f"),
    ("unsettled", "#bcbd22"),
)
_SCALES = {"m": (1e6, "um"), "m/s": (1.0, "m/s"), "N": (1.0, "N"), "rad": (180 / np.pi, "deg")}


def motion_category(motion: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Index into `CATEGORIES` of each point from the `motion` and `period` variables."""
    motion, period = np.asarray(motion), np.asarray(period)
    cat = np.full(motion.shape, 5)
    cat = np.where(motion == 0, 6, cat)
    cat = np.where(motion == 2, 3, cat)
    cat = np.where(motion == 3, 4, cat)
    cat = np.where(motion == 5, 7, cat)
    periodic = motion == 1
    cat = np.where(periodic & (period == 1), 0, cat)
    cat = np.where(periodic & (period == 2), 1, cat)
    cat = np.where(periodic & (period > 2), 2, cat)
    return cat


def _axis(ds, name):
    values = np.asarray(ds[name].values, dtype=float)
    unit = ds[name].attrs.get("units", "")
    scale, shown = _SCALES.get(unit, (1.0, unit))
    return values * scale, f"{name} ({shown})" if shown else name


def plot_bifurcation(ds, *, output: str | None = None, lyapunov: bool = True, fig=None):
    """Bifurcation diagram of a 1-D sweep dataset.

    **Arguments:**

    - `ds`: a dataset from `jaxgear.sweep` (or `load_sweep`) over one parameter.
    - `output`: the Poincare output drawn (default the first one swept, e.g. `"y1"`).
    - `lyapunov`: draw the largest Lyapunov exponent per mesh period in a panel below.
    - `fig`: a matplotlib figure to draw into (default a new one).

    **Returns:** the figure. Up and down continuation sweeps are overlaid (dots up,
    crosses down; the Lyapunov panel draws a solid and a dashed line). The branches of a
    hybrid diagram (`hybrid_diagram(..., branches=True)`) are drawn over the points,
    stable solid and unstable dashed, their bifurcation points marked (and `log |mu_1|`
    along them in the Lyapunov panel).
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    parameter = ds.attrs["parameter"]
    if "parameter2" in ds.attrs:
        raise ValueError("a grid sweep: draw it with plot_map")
    output = output or ds.attrs["outputs"].split()[0]
    key = f"poincare_{output}"
    if key not in ds:
        raise ValueError(
            f"the dataset has no Poincare samples of {output!r}; it has {ds.attrs['outputs']}"
        )
    if fig is None:
        fig = plt.figure(figsize=(8, 6.5 if lyapunov else 4.5))
    if lyapunov:
        top, bottom = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.2]})
    else:
        top, bottom = fig.subplots(1, 1), None
    x, xlabel = _axis(ds, parameter)
    unit = ds[key].attrs.get("units", "")
    scale, shown = _SCALES.get(unit, (1.0, unit))
    directions = list(ds["direction"].values) if "direction" in ds.dims else [None]
    markers = {None: ("o", 1.5), "up": ("o", 1.5), "down": ("x", 3.0)}
    used = set()
    for d in directions:
        sub = ds if d is None else ds.sel(direction=d)
        samples = np.asarray(sub[key].values) * scale  # (n, samples)
        cat = motion_category(sub["motion"].values, sub["period"].values)
        marker, size = markers[d]
        for c, (_, colour) in enumerate(CATEGORIES):
            rows = cat == c
            if not np.any(rows):
                continue
            used.add(c)
            xs = np.repeat(x[rows][:, None], samples.shape[1], 1)
            top.scatter(
                xs.ravel(),
                samples[rows].ravel(),
                s=size,
                marker=marker,
                color=colour,
                linewidths=0.6,
                alpha=0.8 if d != "down" else 0.6,
                rasterized=True,
            )
        if bottom is not None:
            style = "--" if d == "down" else "-"
            bottom.plot(
                x,
                sub["lyapunov_per_period"].values,
                style,
                color="k",
                lw=0.9,
                label=d or "independent",
            )
    handles = [
        Line2D([], [], ls="", marker="o", color=CATEGORIES[c][1], label=CATEGORIES[c][0])
        for c in sorted(used)
    ]
    if len(directions) > 1:
        handles += [
            Line2D([], [], ls="", marker="o", color="k", ms=3, label="up"),
            Line2D([], [], ls="", marker="x", color="k", ms=4, label="down"),
        ]
    if "branch_point" in ds.dims and f"branch_poincare_{output}" in ds:
        handles += _draw_branches(ds, output, top, bottom)
    top.legend(handles=handles, fontsize=7, loc="upper right", ncol=2, framealpha=0.8)
    top.set_ylabel(f"{output} at Poincare section ({shown})" if shown else output)
    mode = ds.attrs.get("mode", "")
    direction = ds.attrs.get("direction", "none")
    how = mode if direction == "none" else f"{mode}, {direction}"
    top.set_title(f"Bifurcation diagram: {parameter} ({how})", fontsize=10)
    if bottom is not None:
        threshold = float(ds.attrs.get("chaos_threshold", 0.01))
        bottom.axhline(0.0, color="0.6", lw=0.6)
        bottom.axhline(threshold, color="#d62728", lw=0.6, ls=":")
        bottom.set_ylabel("largest Lyapunov\nexponent per period")
        if len(directions) > 1:
            bottom.legend(fontsize=7)
        bottom.set_xlabel(xlabel)
    else:
        top.set_xlabel(xlabel)
    fig.tight_layout()
    return fig


_BIFURCATION_MARKERS = ("o", "s", "D")  # fold, period doubling, Neimark-Sacker


def _draw_branches(ds, output, top, bottom):
    """Draw the branches of a hybrid diagram on the axes; returns the legend handles."""
    from matplotlib.lines import Line2D

    from .._sweep._continuation import BIFURCATION_LABELS

    name = ds.attrs["parameter"]
    xscale, _ = _SCALES.get(ds[name].attrs.get("units", ""), (1.0, ""))
    yscale, _ = _SCALES.get(ds[f"poincare_{output}"].attrs.get("units", ""), (1.0, ""))
    ids = ds["branch_id"].values
    p = ds["branch_parameter"].values * xscale
    y = ds[f"branch_poincare_{output}"].values * yscale
    stable = ds["branch_stable"].values.astype(bool)
    radius = ds["branch_spectral_radius"].values
    kinds = set()
    for k in np.unique(ids):
        rows = np.flatnonzero(ids == k)
        both = stable[rows][:-1] & stable[rows][1:]  # a segment is stable if both ends are
        cuts = np.flatnonzero(np.diff(both.astype(int))) + 1
        for run in np.split(np.arange(both.size), cuts):
            if not run.size:
                continue
            span = rows[run[0] : run[-1] + 2]
            solid = bool(both[run[0]])
            kinds.add(solid)
            style = dict(color="k", ls="-" if solid else "--", lw=1.1 if solid else 0.8, zorder=0.9)
            top.plot(p[span], y[span], **style)
            if bottom is not None:
                bottom.plot(p[span], np.log(radius[span]), **(style | {"color": "0.4"}))
    handles = [
        Line2D([], [], color="k", ls=ls, lw=1, label=label)
        for solid, ls, label in ((True, "-", "stable branch"), (False, "--", "unstable branch"))
        if solid in kinds
    ]
    codes = ds["bifurcation_kind"].values
    bp = ds["bifurcation_parameter"].values * xscale
    by = ds[f"bifurcation_poincare_{output}"].values * yscale
    for code in np.unique(codes):
        rows = codes == code
        marker = _BIFURCATION_MARKERS[int(code)]
        label = BIFURCATION_LABELS[int(code)]
        top.plot(bp[rows], by[rows], marker, ls="", mfc="none", mec="k", ms=7, mew=1.2)
        handles.append(Line2D([], [], ls="", marker=marker, mfc="none", mec="k", label=label))
    return handles


def plot_map(ds, *, color: str = "motion", direction: str | None = None, fig=None):
    """2-D map of a grid sweep, coloured by motion class (`color="motion"`) or by the
    largest Lyapunov exponent per mesh period (`color="lyapunov"`), or both side by side
    (`color="both"`). For continuation sweeps pick `direction` (default the first)."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap

    p1, p2 = ds.attrs["parameter"], ds.attrs.get("parameter2")
    if p2 is None:
        raise ValueError("not a grid sweep: draw it with plot_bifurcation")
    if "direction" in ds.dims:
        ds = ds.sel(direction=direction or ds["direction"].values[0])
    x, xlabel = _axis(ds, p1)
    y, ylabel = _axis(ds, p2)
    kinds = ["motion", "lyapunov"] if color == "both" else [color]
    if fig is None:
        fig = plt.figure(figsize=(5.5 * len(kinds), 4.5))
    axes = np.atleast_1d(fig.subplots(1, len(kinds)))
    for ax, kind in zip(axes, kinds, strict=True):
        if kind == "motion":
            cat = motion_category(ds["motion"].values, ds["period"].values)
            cmap = ListedColormap([c for _, c in CATEGORIES])
            norm = BoundaryNorm(np.arange(len(CATEGORIES) + 1) - 0.5, cmap.N)
            mesh = ax.pcolormesh(x, y, cat.T, cmap=cmap, norm=norm, shading="nearest")
            bar = fig.colorbar(mesh, ax=ax, ticks=np.arange(len(CATEGORIES)))
            bar.ax.set_yticklabels([label for label, _ in CATEGORIES], fontsize=7)
            ax.set_title("motion class", fontsize=10)
        elif kind == "lyapunov":
            lam = np.asarray(ds["lyapunov_per_period"].values)
            bound = np.nanmax(np.abs(lam)) if np.any(np.isfinite(lam)) else 1.0
            mesh = ax.pcolormesh(
                x, y, lam.T, cmap="coolwarm", vmin=-bound, vmax=bound, shading="nearest"
            )
            fig.colorbar(mesh, ax=ax, label="largest Lyapunov exponent per period")
            ax.set_title("largest Lyapunov exponent", fontsize=10)
        else:
            raise ValueError(f"color must be 'motion', 'lyapunov' or 'both', got {kind!r}")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
    fig.tight_layout()
    return fig


def plot_sweep(ds, **kwargs):
    """`plot_map` for a grid sweep, `plot_bifurcation` otherwise."""
    if "parameter2" in ds.attrs:
        return plot_map(ds, **kwargs)
    return plot_bifurcation(ds, **kwargs)
