"""Figures of the dynamic response (matplotlib; a leaf of the package): the paper's
four-panel response figure and the Campbell chart."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from .._analysis._response import (
    Motion,
    amplitude_spectrum,
    mesh_deflection_and_force,
    phase_portrait,
    poincare_section,
    time_history,
)
from .._dynamics._modal import CampbellData
from .._solve._simulate import Response


def response_figure(
    response: Response,
    motion: Motion | None = None,
    *,
    state: str = "y1",
    history_periods: int = 20,
    max_order: float = 4.0,
) -> Figure:
    """Time history (last `history_periods` mesh periods), amplitude spectrum (in mesh
    orders, with Hz on the top axis), phase portrait and Poincare map of one coordinate
    (default the pinion's `y1`), with the motion class in the title (Figs. 8-11 of the
    paper). Lengths in micrometres, velocities in mm/s."""
    t, y = (np.asarray(a) for a in time_history(response, state))
    x, v = (np.asarray(a) for a in phase_portrait(response, state))
    px, pv = (np.asarray(a) for a in poincare_section(response, state))
    spectrum = amplitude_spectrum(response, state)
    order, amplitude = np.asarray(spectrum.order), np.asarray(spectrum.amplitude)
    mesh_hz = 1 / float(response.mesh_period)

    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), layout="constrained")
    n = min(len(t), history_periods * response.samples_per_period + 1)
    ax = axes[0, 0]
    window = (t[-n:] - t[-n]) * 1e3
    ax.plot(window, y[-n:] * 1e6, lw=0.8)
    ax.set(xlabel="time in window (ms)", ylabel=f"{state} (um)", title="time history")
    # the mesh deflection against the backlash: below -b the teeth strike the back flank
    delta = np.asarray(mesh_deflection_and_force(response)[0])[-n:] * 1e6
    b = float(response.model.backlash) * 1e6
    twin = ax.twinx()
    twin.plot(window, delta, color="0.55", lw=0.6)
    for level in (-b, b):
        twin.axhline(level, color="0.3", lw=0.6, ls="--")
    twin.fill_between(window, delta, -b, where=delta < -b, color="tab:red", alpha=0.5, lw=0)
    twin.set_ylabel("mesh deflection (um)", color="0.4")
    ax.set_title("time history (grey: mesh deflection; dashed: +-b; red: back flank)", fontsize=9)
    ax = axes[0, 1]
    keep = order <= max_order
    ax.plot(order[keep], amplitude[keep] * 1e6, lw=0.8)
    ax.set(xlabel="mesh order", ylabel=f"{state} amplitude (um)", title="amplitude spectrum")
    top = ax.secondary_xaxis("top", functions=(lambda o: o * mesh_hz, lambda f: f / mesh_hz))
    top.set_xlabel("frequency (Hz)")
    ax = axes[1, 0]
    ax.plot(x * 1e6, v * 1e3, lw=0.5)
    ax.set(xlabel=f"{state} (um)", ylabel=f"d{state}/dt (mm/s)", title="phase portrait")
    ax = axes[1, 1]
    ax.plot(px * 1e6, pv * 1e3, ".", ms=3)
    ax.set(xlabel=f"{state} (um)", ylabel=f"d{state}/dt (mm/s)", title="Poincare map")
    model = response.model
    title = (
        f"{float(model.speed):.0f} rpm, b = {float(model.backlash) * 1e6:.3g} um, "
        f"e1 = {float(model.error_amplitude) * 1e6:.3g} um, "
        f"xi_m = {float(model.mesh_damping_ratio):.3g}"
    )
    if motion is not None:
        title += f": {motion.label}"
        if motion.lyapunov is not None:
            title += f" (largest Lyapunov exponent {motion.lyapunov:.3g} 1/s)"
    fig.suptitle(title)
    return fig


def campbell_figure(data: CampbellData, *, max_frequency: float | None = None) -> Figure:
    """Campbell chart: mesh orders against speed (lines through the origin), the natural
    frequencies (horizontal lines, labelled with their mesh strain-energy share) and the
    crossings (dots)."""
    speeds = np.asarray(data.speeds)
    orders = np.asarray(data.orders)
    freqs = np.asarray(data.natural_frequencies)
    share = np.asarray(data.mesh_energy_share)
    crossings = np.asarray(data.crossings)
    top = max_frequency or 1.1 * max(freqs.max(), np.asarray(data.order_frequencies).max())
    fig, ax = plt.subplots(figsize=(8, 5.5), layout="constrained")
    for k, line in zip(orders, np.asarray(data.order_frequencies), strict=True):
        ax.plot(speeds, line, lw=1, label=f"order {k:g}")
    for j, f in enumerate(freqs):
        ax.axhline(f, color="0.5", lw=0.8, ls="--")
        at, align = (speeds[0], "left") if j % 2 == 0 else (speeds[-1], "right")
        label = f" {f:.0f} Hz ({100 * share[j]:.0f} % mesh) "
        ax.text(at, f, label, ha=align, va="bottom", fontsize=8)
    inside = (crossings >= speeds.min()) & (crossings <= speeds.max())
    for k in range(len(orders)):
        ax.plot(crossings[k][inside[k]], freqs[inside[k]], "ko", ms=4)
    ax.set(
        xlabel="input speed (rpm)",
        ylabel="frequency (Hz)",
        ylim=(0, top),
        xlim=(speeds.min(), speeds.max()),
    )
    ax.set_title("Campbell chart: mesh orders against natural frequencies")
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, 0.93), fontsize=8)
    return fig
