"""Figures of continued branches (a leaf of the package: the only place, with the other
`_plot_*` modules, that imports matplotlib)."""

import matplotlib.pyplot as plt
import numpy as np

from .._sweep._continuation import BIFURCATION_LABELS


_MARKERS = {"fold": "o", "period-doubling": "s", "neimark-sacker": "D"}


def branch_measure(ds) -> tuple[np.ndarray, str]:
    """The quantity drawn along a branch dataset (`Branch.to_dataset`) and its label: the
    peak-to-peak DTE (um) over each orbit when the dataset has it, else the peak-to-peak
    of the first state over the orbit, else the first state at the section."""
    if "orbit_dte" in ds and ds.sizes["sample"] > 0:
        dte = ds["orbit_dte"].values
        dte = dte.reshape(dte.shape[0], dte.shape[1], -1)[:, :, 0]
        return 1e6 * (dte.max(1) - dte.min(1)), "DTE peak to peak (um)"
    name = str(ds["state"].values[0])
    if ds.sizes["sample"] > 0:
        x = ds["orbit"].values[:, :, 0]
        return x.max(1) - x.min(1), f"{name} peak to peak"
    return ds["state_at_section"].values[:, 0], f"{name} at the section"


def plot_branch(ds, *, ax=None):
    """Draw a branch: the measure of `branch_measure` against the parameter, stable
    orbits solid, unstable dashed, the detected bifurcation points marked; below it the
    largest Floquet multiplier's modulus against the unit circle.

    **Arguments:** `ds`, a dataset from `Branch.to_dataset` (or a list of them, drawn on
    the same axes); `ax`, two axes to draw on (default a new figure).

    **Returns:** the figure.
    """
    datasets = ds if isinstance(ds, (list, tuple)) else [ds]
    if ax is None:
        fig, ax = plt.subplots(
            2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1.3]}
        )
    else:
        fig = ax[0].figure
    top, bottom = ax
    seen: set[str] = set()
    for k, d in enumerate(datasets):
        p = d["parameter"].values
        y, label = branch_measure(d)
        radius = d["spectral_radius"].values
        stable = d["stable"].values.astype(bool)
        color = f"C{k}"
        # Runs of segments of one kind as single lines (so that dashes show).
        segment_stable = stable[:-1] & stable[1:]
        cuts = np.flatnonzero(np.diff(segment_stable.astype(int))) + 1
        for run in np.split(np.arange(segment_stable.size), cuts):
            if run.size == 0:
                continue
            both = bool(segment_stable[run[0]])
            kind = "stable" if both else "unstable"
            span = slice(run[0], run[-1] + 2)
            style = {"ls": "-" if both else "--", "lw": 1.6 if both else 1.0, "color": color}
            top.plot(p[span], y[span], label=kind if kind not in seen else None, **style)
            bottom.plot(p[span], radius[span], **style)
            seen.add(kind)
        for j in range(d.sizes["bifurcation"]):
            kind = BIFURCATION_LABELS[int(d["bifurcation_kind"].values[j])]
            i = int(d["bifurcation_index"].values[j])
            pb = float(d["bifurcation_parameter"].values[j])
            i1 = min(i + 1, p.size - 1)
            span = p[i1] - p[i]
            w = float(np.clip((pb - p[i]) / span, 0, 1)) if span else 0.0
            yb = (1 - w) * y[i] + w * y[i1]
            top.plot(
                pb,
                yb,
                _MARKERS[kind],
                mfc="none",
                mec="k",
                ms=7,
                label=kind if kind not in seen else None,
            )
            seen.add(kind)
        top.set_ylabel(label)
    bottom.axhline(1.0, color="0.5", lw=0.8)
    bottom.set_ylabel("max |multiplier|")
    first = datasets[0]
    unit = first["parameter"].attrs.get("units", "")
    name = first.attrs.get("parameter", "parameter")
    bottom.set_xlabel(f"{name} ({unit})" if unit else name)
    top.legend(loc="best", fontsize=8)
    top.set_title(f"Continuation of period-{first.attrs.get('n_periods', 1)} orbits")
    fig.tight_layout()
    return fig


def _curves_figure(ds, kind: str, label: str, title: str, ax, with_folds: bool = False):
    """The `kind` (`"fold"` or `"flip"`) curves of a branch dataset: each bifurcation's
    parameter against the second parameter (the fold curves dashed too if `with_folds`)."""
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4.5))
    else:
        fig = ax.figure
    first, second = ds[f"{kind}_curve_parameter"], ds[f"{kind}_curve_parameter2"]
    for k in range(first.shape[0]):
        ax.plot(first.values[k], second.values[k], "-", lw=1.6, label=f"{label} {k + 1}")
    if with_folds and "fold_curve" in ds.dims:
        pf, qf = ds["fold_curve_parameter"].values, ds["fold_curve_parameter2"].values
        for k in range(pf.shape[0]):
            ax.plot(pf[k], qf[k], "--", lw=1.2, color="0.3", label="folds" if k == 0 else None)
    unit, unit2 = first.attrs.get("units", ""), second.attrs.get("units", "")
    name, name2 = ds.attrs.get("parameter", "parameter"), ds.attrs.get("parameter2", "parameter2")
    ax.set_xlabel(f"{name} ({unit})" if unit else name)
    ax.set_ylabel(f"{name2} ({unit2})" if unit2 else name2)
    ax.ticklabel_format(axis="x", useOffset=False)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_fold_curves(ds, *, ax=None):
    """Draw the fold curves of a branch dataset written with `jaxgear continue --fold`: each
    fold's parameter against the second parameter.

    **Returns:** the figure.
    """
    return _curves_figure(ds, "fold", "fold", "Folds of the branch in two parameters", ax)


def plot_flip_curves(ds, *, ax=None):
    """Draw the period-doubling curves of a branch dataset written with `jaxgear continue
    --flip`: each flip's parameter against the second parameter (with the fold curves of
    `--fold`, dashed, when the dataset has them).

    **Returns:** the figure.
    """
    title = "Period doublings of the branch in two parameters"
    return _curves_figure(ds, "flip", "period doubling", title, ax, with_folds=True)
