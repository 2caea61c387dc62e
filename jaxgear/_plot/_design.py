"""Figures of a design optimisation: loss curves, the design path and the before/after
band response. A leaf of the package (matplotlib)."""

import matplotlib.pyplot as plt
import numpy as np

from .._design._optimise import DesignResult


def design_figure(result: DesignResult, *, scale: float = 1e6, unit: str = "um"):
    """Three panels: the objective (and penalty) per step, each design variable per step
    as a fraction of its history's range, and the per-speed measure before and after.
    `scale`/`unit` label the measure (default micrometres for DTE)."""
    h = result.history
    objective = np.asarray(h.objective) * scale
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), layout="constrained")
    ax = axes[0]
    ax.plot(objective, label="objective")
    penalty = np.asarray(h.penalty)
    if np.any(penalty > 0):
        ax.plot(penalty * scale, label="penalty")
    ax.set(xlabel="step", ylabel=f"objective ({unit})", title="Loss curve")
    ax.legend()
    ax = axes[1]
    values = np.asarray(h.values)
    for i, name in enumerate(result.names):
        v = values[:, i]
        span = np.ptp(v) or 1.0
        ax.plot((v - v.min()) / span, label=name)
    ax.set(xlabel="step", ylabel="value (normalised to its range)", title="Design path")
    ax.legend()
    ax = axes[2]
    for evaluation, marker, label in (
        (result.start, "o-", "initial"),
        (result.best, "s-", "optimum"),
    ):
        # the orbit's value where it is stable, the finite-horizon average elsewhere
        use = np.asarray(evaluation.use)
        speeds = np.asarray(evaluation.band.speeds)
        values = np.where(use, np.asarray(evaluation.band.values), np.asarray(evaluation.fallback))
        line = ax.plot(speeds, values * scale, marker, label=label)[0]
        if not use.all():
            ax.plot(speeds[~use], values[~use] * scale, "x", c=line.get_color(), ms=10)
    ax.set(
        xlabel="speed (rpm)",
        ylabel=f"measure ({unit})",
        title="Before / after (x: no stable orbit, finite-horizon average)",
    )
    ax.legend()
    return fig


def response_comparison(ts_before, y_before, ts_after, y_after, *, label="DTE (um)"):
    """Two time histories over one (or a few) mesh periods, before and after."""
    fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
    ax.plot(np.asarray(ts_before) * 1e3, np.asarray(y_before) * 1e6, label="initial")
    ax.plot(np.asarray(ts_after) * 1e3, np.asarray(y_after) * 1e6, label="optimum")
    ax.set(xlabel="time (ms)", ylabel=label)
    ax.legend()
    return fig
