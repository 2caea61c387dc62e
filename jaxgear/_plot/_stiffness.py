"""Figures of the mesh stiffness: the TVMS like Fig. 4 of Zhang et al. (2025), and its parts.

A leaf of the package: nothing in the numerical core imports this module (or matplotlib).
Both functions draw on the axes they are given, or on a new figure, and return the figure.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .._geometry._involute import GearPair, pair_geometry
from .._stiffness._iso6336 import iso_mesh_stiffness
from .._stiffness._slice import StiffnessQuadrature, slice_stiffness
from .._stiffness._tvms import Direction, mean_mesh_stiffness, mesh_stiffness, single_pair_stiffness


_UNIT = 1e8  # N/m per axis unit, as in the paper's Fig. 4
_PARTS = ("bending", "shear", "axial", "foundation")


def plot_mesh_stiffness(
    pair: GearPair,
    *,
    periods: float = 3.0,
    samples_per_period: int = 400,
    direction: Direction = "transverse",
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
    single_pairs: bool = True,
    iso: bool = True,
    ax: Axes | None = None,
) -> Figure:
    """Plot the TVMS over `periods` mesh cycles, like Fig. 4 of the paper.

    Drawn: the total mesh stiffness; the stiffness of each tooth pair over its passage
    (shifted copies of `single_pair_stiffness`, one per pair, whose sum is the total);
    the mean (`mean_mesh_stiffness`); and the ISO 6336-1 method B mesh stiffness
    `c_gamma` for the face width.

    **Arguments:**

    - `pair`: the `GearPair`.
    - `periods`: number of mesh cycles on the x axis (> 0).
    - `samples_per_period`: phases drawn per mesh cycle.
    - `direction`, `quadrature`: as for `mesh_stiffness`.
    - `single_pairs`, `iso`: whether to draw the single-pair curves and the ISO level.
    - `ax`: matplotlib axes to draw on; a new figure if `None`.

    **Returns:** the matplotlib `Figure`. Stiffness is drawn in units of 1e8 N/m.

    **Raises:** `ValueError` if `periods` is not positive.
    """
    if not periods > 0:
        raise ValueError(f"periods must be positive, got {periods!r}")
    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    else:
        fig = ax.figure
    geo = pair_geometry(pair)
    dtype = geo.path_start.dtype
    n = max(2, int(math.ceil(periods * samples_per_period)) + 1)
    phase = jnp.linspace(0.0, periods, n, dtype=dtype)
    # Pair j enters at phase j; those that entered before phase 0 are still in mesh for up
    # to eps_alpha + eps_beta cycles.
    duration = float(geo.contact_ratio + geo.overlap_ratio)
    entries = jnp.arange(-math.ceil(duration), math.ceil(periods) + 1, dtype=dtype)
    total, mean, curves, c_gamma = _curves(pair, phase, entries, direction, quadrature)
    total, curves, phase = np.asarray(total), np.asarray(curves), np.asarray(phase)
    mean, c_gamma = float(mean), float(c_gamma)

    if single_pairs:
        label = "single tooth pairs (one curve per pair)"
        for curve in curves:
            if np.any(curve > 0):
                shown = np.where(curve > 0, curve, np.nan)
                ax.plot(phase, shown / _UNIT, lw=1.0, ls="--", alpha=0.8, label=label)
                label = None
    ax.plot(phase, total / _UNIT, color="tab:blue", lw=2.0, label="total (TVMS)")
    ax.axhline(mean / _UNIT, color="tab:blue", lw=1.0, ls=":", label=f"mean {mean:.4g} N/m")
    if iso:
        ax.axhline(
            c_gamma / _UNIT,
            color="tab:red",
            lw=1.2,
            ls="-.",
            label=f"ISO 6336-1 $c_\\gamma$ {c_gamma:.4g} N/m",
        )
    ax.set_xlim(0.0, periods)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("mesh phase (cycles)")
    ax.set_ylabel(f"mesh stiffness ({direction}) / $10^8$ N/m")
    eps_a, eps_b = float(geo.contact_ratio), float(geo.overlap_ratio)
    ax.set_title(
        f"TVMS, $z$ = {pair.pinion.teeth}/{pair.gear.teeth}, "
        f"$\\beta$ = {math.degrees(float(pair.helix_angle)):.4g} deg, "
        f"$\\varepsilon_\\alpha$ = {eps_a:.3f}, $\\varepsilon_\\beta$ = {eps_b:.3f}"
    )
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center right", fontsize="small", framealpha=0.9)
    return fig


@eqx.filter_jit
def _curves(pair, phase, entries, direction, quadrature):
    total = mesh_stiffness(pair, phase, direction=direction, quadrature=quadrature)
    mean = mean_mesh_stiffness(pair, direction=direction, quadrature=quadrature)
    shifted = phase[None, :] - entries[:, None]
    curves = single_pair_stiffness(pair, shifted, direction=direction, quadrature=quadrature)
    return total, mean, curves, iso_mesh_stiffness(pair).c_gamma_total


def plot_stiffness_parts(
    pair: GearPair,
    *,
    n_points: int = 200,
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
    axes: tuple[Axes, Axes] | None = None,
) -> Figure:
    """Plot the parts of the slice-pair stiffness along the path of contact.

    One panel per gear: bending, shear, axial and fillet-foundation stiffness per unit
    face width of its tooth (`slice_stiffness`), with the Hertzian and the total
    slice-pair stiffness on both, against the roll distance along the transverse line of
    action (mm, from the pinion's base-circle tangent point) over the active path.

    **Arguments:**

    - `pair`: the `GearPair`.
    - `n_points`: contact positions drawn along the path.
    - `quadrature`: as for `slice_stiffness`.
    - `axes`: two matplotlib axes (pinion, gear); a new figure if `None`.

    **Returns:** the matplotlib `Figure` (stiffness per unit width in N/m^2, log scale).
    """
    if axes is None:
        fig, axes = plt.subplots(
            1, 2, figsize=(10, 4.2), sharey=True, layout="constrained", squeeze=True
        )
    else:
        fig = axes[0].figure
    geo = pair_geometry(pair)
    roll = jnp.linspace(geo.path_start, geo.path_end, n_points)
    parts = eqx.filter_jit(slice_stiffness)(pair, roll, quadrature=quadrature)
    x = np.asarray(roll) * 1e3
    for i, (ax, name) in enumerate(zip(axes, ("pinion", "gear"), strict=True)):
        for part in _PARTS:
            ax.plot(x, np.asarray(getattr(parts, part)[..., i]), label=part)
        ax.plot(x, np.asarray(parts.hertz), color="k", ls=":", label="Hertz (pair)")
        ax.plot(x, np.asarray(parts.total), color="k", lw=2.0, label="total (pair)")
        gg = getattr(geo, name)
        case = "$r_b > r_f$" if float(gg.base_radius) > float(gg.root_radius) else "$r_b < r_f$"
        ax.set_title(f"{name} tooth ({case})")
        ax.set_xlabel("roll along the line of action (mm)")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("stiffness per unit width (N/m$^2$)")
    axes[1].legend(fontsize="small", loc="upper right")
    return fig


def faulty_tvms_figure(phase, healthy, faulty, direction: str):
    """The TVMS over one period of the faults (cycles), healthy and with the faulty teeth."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True, layout="constrained")
    axes[0].plot(phase, healthy / 1e8, lw=0.8, label="healthy")
    axes[0].plot(phase, faulty / 1e8, lw=0.8, label="with the faulty teeth")
    axes[0].set(ylabel=f"TVMS, {direction} (1e8 N/m)")
    axes[0].legend()
    axes[1].plot(phase, (faulty - healthy) / 1e6, lw=0.8, color="C3")
    axes[1].set(xlabel="mesh phase (cycles)", ylabel="change (1e6 N/m)")
    return fig
