"""Figures of an epicyclic stage (matplotlib; a leaf of the package): mode shapes drawn as
the stage's members moving."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from .._dynamics._planetary import CENTRAL, PlanetaryModes, PlanetaryStage


_SPOKE = {"carrier": np.pi / 4, "ring": 3 * np.pi / 4, "sun": -np.pi / 2}
"""Where each central member's spoke points at rest, rad (a planet's is tangential)."""


def _first_of_each_kind(modes: PlanetaryModes) -> list[int]:
    chosen, kinds = [], set()
    f = np.asarray(modes.frequencies)
    for j, kind in enumerate(modes.kinds):
        if kind not in kinds and f[j] > 1e-6 * f.max():
            kinds.add(kind)
            chosen.append(j)
    return chosen


def plot_planetary_modes(
    stage: PlanetaryStage,
    modes: PlanetaryModes,
    which: list[int] | None = None,
    *,
    amplitude: float = 0.12,
) -> Figure:
    """Mode shapes as the members moving: each member's base circle (the carrier's
    planet-centre circle, dashed) at rest in grey and displaced by the mode, scaled so that
    the largest translation or rotation arc is `amplitude` times the carrier radius, with a
    spoke that turns with the member. `which`: the modes to draw (indices), default the
    lowest non-rigid mode of each kind."""
    which = _first_of_each_kind(modes) if which is None else list(which)
    shapes = np.asarray(modes.shapes)
    f = np.asarray(modes.frequencies)
    angles = np.asarray(stage.planet_angles)
    r_c = float(stage.carrier.radius)
    radius = {name: float(stage.central(name).radius) for name in CENTRAL}
    r_p = np.asarray(stage.planets.radius)
    circle = np.linspace(0, 2 * np.pi, 97)
    fig, axes = plt.subplots(1, len(which), figsize=(3.4 * len(which), 3.6), squeeze=False)
    for ax, j in zip(axes[0], which, strict=True):
        phi = shapes[:, j] / np.abs(shapes[:, j]).max() * amplitude * r_c
        bodies = []
        for c, name in enumerate(CENTRAL):
            x, y, u = phi[3 * c : 3 * c + 3]
            turn = _SPOKE[name] + u / radius[name]
            bodies.append((np.zeros(2), np.array([x, y]), radius[name], turn, name))
        for n, psi in enumerate(angles):
            zeta, eta, u = phi[3 * (len(CENTRAL) + n) : 3 * (len(CENTRAL) + n) + 3]
            e_r, e_t = np.array([np.cos(psi), np.sin(psi)]), np.array([-np.sin(psi), np.cos(psi)])
            turn = psi + np.pi / 2 + u / r_p[n]
            bodies.append((r_c * e_r, zeta * e_r + eta * e_t, r_p[n], turn, "planet"))
        for centre, move, r, turn, name in bodies:
            style = dict(ls="--") if name == "carrier" else {}
            ring = centre[:, None] + r * np.stack([np.cos(circle), np.sin(circle)])
            ax.plot(*ring, color="0.8", lw=0.8, **style)
            moved = (centre + move)[:, None] + r * np.stack([np.cos(circle), np.sin(circle)])
            ax.plot(*moved, color="C0" if name != "carrier" else "C1", lw=1.2, **style)
            spoke = (centre + move)[:, None] + r * np.outer([np.cos(turn), np.sin(turn)], [0, 1])
            ax.plot(*spoke, color="C3", lw=1.0)
        ax.set_aspect("equal")
        ax.axis("off")
        ax.set_title(
            f"mode {j + 1}: {f[j]:.0f} Hz\n{modes.kinds[j]}, x{modes.multiplicities[j]}",
            fontsize=9,
        )
    fig.tight_layout()
    return fig
