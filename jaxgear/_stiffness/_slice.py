"""Stiffness of one spur slice pair by the improved potential-energy method.

A slice of the helical tooth is a spur tooth in the transverse plane: a cantilever of
variable section on the gear body. Its compliance per unit width is the sum of the
bending, shear and axial-compression energies of the tooth (docs/mesh_stiffness.md), the
fillet-foundation flexibility of Sainsot, Velex and Duverger (2004), and the Hertzian
contact of the pair.

The improved method lets the base circle and the root circle differ:

- `r_b > r_f`: the involute runs from the base circle to the tip, and below the base
  circle the tooth continues as a straight (constant-thickness) part ending in a
  circular root fillet of radius `rho_f = rho_f* m_n` (capped at the height of that
  part), whose half-thickness is `h_b + rho - sqrt(rho^2 - t^2)` as in the paper;
- `r_b < r_f`: the involute starts at the root circle, above the base circle, and the
  integrals run from the contact point to the root circle.

Both cases, and the spur limit, go through one branch-free code path, so geometry can
be differentiated and `vmap`ped across the switch.

Positions of contact are given as the roll distance `roll` (m) along the transverse line
of action, measured from the point where it touches the pinion base circle.
"""

from __future__ import annotations

import functools
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._geometry._involute import (
    Gear,
    GearGeometry,
    GearPair,
    PairGeometry,
    _is_concrete,
    pair_geometry,
)


class StiffnessQuadrature(eqx.Module):
    """Quadrature settings of the mesh-stiffness computation (all static).

    **Arguments:**

    - `n_path`: Chebyshev nodes along the path of contact, at which the slice-pair
      stiffness is computed and interpolated (exponential convergence; 32 gives the
      mean to about 1e-9 relative on the zhang2025 pair).
    - `n_profile`: Gauss-Legendre nodes for each profile integral (involute part,
      straight part, fillet).
    - `max_pairs`: the most tooth pairs the transverse contact ratio may engage
      (`floor(eps_alpha) + 2`); 4 allows `eps_alpha < 3`.
    """

    n_path: int = eqx.field(static=True, default=32)
    n_profile: int = eqx.field(static=True, default=40)
    max_pairs: int = eqx.field(static=True, default=4)

    def __check_init__(self):
        for name in ("n_path", "n_profile", "max_pairs"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 2:
                raise ValueError(f"{name} must be an integer of at least 2, got {value!r}")


class SliceStiffness(eqx.Module):
    """Stiffness per unit face width (N/m per m of width) of a slice pair and its parts.

    Fields `bending`, `shear`, `axial` and `foundation` have shape `(*roll, 2)`, the last
    axis being (pinion, gear); `hertz` and `total` have shape `(*roll,)`. The parts are
    springs in series: `1/total = 1/hertz + sum over gears and parts of 1/part`.
    """

    bending: Float[Array, "*roll 2"]
    shear: Float[Array, "*roll 2"]
    axial: Float[Array, "*roll 2"]
    foundation: Float[Array, "*roll 2"]
    hertz: Float[Array, "*roll"]
    total: Float[Array, "*roll"]


@functools.cache
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the n-point Gauss-Legendre rule on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1) / 2, w / 2


def _safe_sqrt(x: Array) -> Array:
    """`sqrt(max(x, 0))` with a finite gradient at and below zero."""
    positive = x > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, 1.0)), 0.0)


# Sainsot, Velex and Duverger (2004), coefficients of
# X* = A / theta_f^2 + B h^2 + C h / theta_f + D / theta_f + E h + F, rows L*, M*, P*, Q*.
_SAINSOT = np.array(
    [
        [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],
        [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],
        [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],
        [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],
    ]
)


FOUNDATION_FIT_RANGE: dict[str, tuple[float, float]] = {
    "theta_f": (0.01, 0.12),
    "root_bore_ratio": (1.4, 7.0),
}
"""The ranges over which Sainsot, Velex and Duverger (2004) fitted the coefficients of the
fillet-foundation term: the root half angle `theta_f` (rad) and the root/bore radius ratio
`h_fi = r_f / r_int`. Outside them the term is an extrapolation (`check_foundation_fit`)."""


class ToothSection(eqx.Module):
    """Section of one tooth below the involute: the quantities the integrals need.

    `straight_length` (m) is the constant-thickness part below the base circle,
    `fillet_radius` (m) the circular fillet at its foot, `root_half_width` (m) the
    half tooth thickness where the tooth meets the root circle, `involute_end` (rad)
    the integration variable where the involute ends (the base circle for `r_b > r_f`,
    the root circle otherwise).
    """

    straight_length: Array
    fillet_radius: Array
    root_half_width: Array
    involute_end: Array


def tooth_section(gg: GearGeometry) -> ToothSection:
    """Below-involute section of a tooth of geometry `gg` (both cases of the method)."""
    r_b, r_f, alpha_2 = gg.base_radius, gg.root_radius, gg.base_half_angle
    below_base = jnp.maximum(r_b - r_f, 0.0)
    rho = jnp.minimum(gg.fillet_radius, below_base)
    # r_b < r_f: the involute ends at the root circle, where tan(alpha_f) = sqrt(r_f^2/r_b^2 - 1).
    tan_alpha_f = _safe_sqrt((r_f / r_b) ** 2 - 1)
    involute_end = alpha_2 - tan_alpha_f
    h_b = r_b * jnp.sin(alpha_2)
    # Half thickness of the involute at the root circle (equals h_b when r_f <= r_b).
    alpha_f = jnp.arctan(tan_alpha_f)
    h_involute_root = r_f * jnp.sin(alpha_2 - (tan_alpha_f - alpha_f))
    root_half_width = jnp.where(r_b > r_f, h_b + rho, h_involute_root)
    return ToothSection(
        straight_length=below_base - rho,
        fillet_radius=rho,
        root_half_width=root_half_width,
        involute_end=involute_end,
    )


def _load_angle(roll_on_gear: Array, gg: GearGeometry) -> Array:
    """Load angle `alpha_1` (rad): between the contact force and the normal to the tooth
    centre line, `tan(alpha_c) - alpha_2` for a contact at pressure angle `alpha_c`."""
    return roll_on_gear / gg.base_radius - gg.base_half_angle


@eqx.filter_jit
def _beam_compliances(
    alpha_1: Array, gg: GearGeometry, gear: Gear, n: int, crack_offset: Array | None = None
):
    """Bending, shear and axial compliances per unit width (m/N per m^-1, i.e. 1/Pa)
    of one tooth loaded at load angle `alpha_1`, shape of `alpha_1`.

    `crack_offset` (m, broadcast against `alpha_1`): for a tooth with a root crack, the
    distance `h_q` from the tooth centre line to the crack tip (`_cracked_compliances`);
    `None` for a healthy tooth."""
    if crack_offset is not None:
        return _cracked_compliances(alpha_1, gg, gear, n, crack_offset)
    E, nu = gear.youngs_modulus, gear.poisson_ratio
    r_b, alpha_2 = gg.base_radius, gg.base_half_angle
    section = tooth_section(gg)
    # Quadrature nodes run along a trailing axis; everything per contact gets [..., None].
    shape = (1,) * alpha_1.ndim + (n,)
    nodes, weights = (jnp.asarray(v, r_b.dtype).reshape(shape) for v in _gauss_legendre(n))
    cos1, sin1 = jnp.cos(alpha_1), jnp.sin(alpha_1)
    a1 = alpha_1[..., None]

    # Involute part, lengths in units of r_b (Tian's integrals): alpha from -alpha_1 to
    # the end of the involute.
    span = section.involute_end + a1
    lo = -a1
    alpha = lo + span * nodes
    w = span * weights
    lever = alpha_2 - alpha
    h = jnp.sin(alpha) + lever * jnp.cos(alpha)  # half thickness / r_b
    dx = lever * jnp.cos(alpha)  # |dx/dalpha| / r_b
    moment = 1 + cos1[..., None] * (lever * jnp.sin(alpha) - jnp.cos(alpha))  # M / (F r_b)
    bend = jnp.sum(w * moment**2 * dx / h**3, -1)
    thin = jnp.sum(w * dx / h, -1)  # integral of dx / h

    # Below the base circle (r_b > r_f): straight part then a circular fillet.
    # d = height of the contact point above the base point along the centre line, h_c
    # its half thickness (both / r_b); moment arm at depth s below the base point.
    d = cos1 + (alpha_1 + alpha_2) * sin1 - jnp.cos(alpha_2)
    h_c = (alpha_1 + alpha_2) * cos1 - sin1
    h_b = jnp.sin(alpha_2)
    arm0 = (d * cos1 - h_c * sin1)[..., None]
    length = section.straight_length / r_b
    s = length * nodes
    moment_s = arm0 + s * cos1[..., None]
    bend = bend + length * jnp.sum(weights * moment_s**2, -1) / h_b**3
    thin = thin + length / h_b
    rho = section.fillet_radius / r_b
    phi = jnp.pi / 2 * nodes  # t = rho sin(phi), h = h_b + rho (1 - cos(phi))
    w_phi = jnp.pi / 2 * weights * rho * jnp.cos(phi)
    h_fillet = h_b + rho * (1 - jnp.cos(phi))
    moment_f = arm0 + (length + rho * jnp.sin(phi)) * cos1[..., None]
    bend = bend + jnp.sum(w_phi * moment_f**2 / h_fillet**3, -1)
    thin = thin + jnp.sum(w_phi / h_fillet, -1)

    bending = 1.5 * bend / E
    shear = 1.2 * (1 + nu) * cos1**2 * thin / E
    axial = sin1**2 * thin / (2 * E)
    return bending, shear, axial


def _bisect_crossing(alpha_2: Array, level: Array, a: Array, b: Array, increasing: bool):
    """The angle in `[a, b]` where the involute half thickness `h(alpha) = sin(alpha) +
    (alpha_2 - alpha) cos(alpha)` (units of `r_b`) crosses `level`, on a branch where `h`
    is monotone; an end of the interval if it does not cross there. Bisection, outside
    the gradient: the integrand is continuous where the integral is split, so the split
    point's derivative does not enter the integral's."""
    alpha_2, level, a, b = (jax.lax.stop_gradient(v) for v in (alpha_2, level, a, b))

    def step(_, ends):
        lo, hi = ends
        mid = (lo + hi) / 2
        below = jnp.sin(mid) + (alpha_2 - mid) * jnp.cos(mid) < level
        right = below if increasing else ~below
        return jnp.where(right, mid, lo), jnp.where(right, hi, mid)

    lo, hi = jax.lax.fori_loop(0, 60, step, (a, b))
    return (lo + hi) / 2


def _cracked_compliances(alpha_1: Array, gg: GearGeometry, gear: Gear, n: int, offset):
    """`_beam_compliances` of a tooth with a straight root crack whose tip lies `offset`
    (m) from the tooth centre line, on the side of the crack.

    The crack starts on the flank at the root circle and runs into the tooth; below the
    height where the profile is thinner than `offset`, the effective section runs from
    the crack tip's line to the other flank (the limiting-line model of Tian (2004) and
    Wu, Zuo and Parey (2008)): thickness `h + min(h, h_q)` instead of `2 h`, area moment
    `(h + min(h, h_q))^3 / 12` and area `h + min(h, h_q)` per unit width. Each integral is
    split where `h = h_q`, so that the quadrature sees smooth integrands only (the
    involute's half thickness rises from the load point to `alpha = 0` and falls again
    towards the base circle: one crossing on each side at most)."""
    E, nu = gear.youngs_modulus, gear.poisson_ratio
    r_b, alpha_2 = gg.base_radius, gg.base_half_angle
    section = tooth_section(gg)
    hq = jnp.broadcast_to(jnp.asarray(offset, r_b.dtype) / r_b, jnp.shape(alpha_1))
    shape = (1,) * alpha_1.ndim + (n,)
    nodes, weights = (jnp.asarray(v, r_b.dtype).reshape(shape) for v in _gauss_legendre(n))
    cos1, sin1 = jnp.cos(alpha_1), jnp.sin(alpha_1)
    q = hq[..., None]

    def weighted(moment, h, dx, w):
        """`(integral of 8 M^2 / T^3, integral of 2 / T)` over nodes, `T = h + min(h, h_q)`."""
        t = h + jnp.minimum(h, q)
        return jnp.sum(w * 8 * moment**2 * dx / t**3, -1), jnp.sum(w * 2 * dx / t, -1)

    lo = -alpha_1
    end = jnp.broadcast_to(section.involute_end, lo.shape)
    middle = jnp.clip(0.0, lo, end)
    first = _bisect_crossing(alpha_2, hq, lo, middle, increasing=True)
    second = _bisect_crossing(alpha_2, hq, middle, end, increasing=False)
    bend = jnp.zeros_like(alpha_1)
    thin = jnp.zeros_like(alpha_1)
    for a, b in ((lo, first), (first, second), (second, end)):
        span = (b - a)[..., None]
        alpha = a[..., None] + span * nodes
        lever = alpha_2 - alpha
        h = jnp.sin(alpha) + lever * jnp.cos(alpha)
        dx = lever * jnp.cos(alpha)
        moment = 1 + cos1[..., None] * (lever * jnp.sin(alpha) - jnp.cos(alpha))
        db, dt = weighted(moment, h, dx, span * weights)
        bend, thin = bend + db, thin + dt

    d = cos1 + (alpha_1 + alpha_2) * sin1 - jnp.cos(alpha_2)
    h_c = (alpha_1 + alpha_2) * cos1 - sin1
    h_b = jnp.sin(alpha_2)
    arm0 = (d * cos1 - h_c * sin1)[..., None]
    length = section.straight_length / r_b
    moment_s = arm0 + length * nodes * cos1[..., None]
    db, dt = weighted(moment_s, jnp.broadcast_to(h_b, moment_s.shape), 1.0, length * weights)
    bend, thin = bend + db, thin + dt
    rho = section.fillet_radius / r_b
    # The fillet thickens downwards, h = h_b + rho (1 - cos(phi)): split where h = h_q.
    safe_rho = jnp.where(rho > 0, rho, 1.0)
    split = jnp.arccos(jnp.clip(1 - (hq - h_b) / safe_rho, 0.0, 1.0))
    split = jax.lax.stop_gradient(jnp.where(rho > 0, split, 0.0))
    for a, b in ((jnp.zeros_like(split), split), (split, jnp.full_like(split, jnp.pi / 2))):
        span = (b - a)[..., None]
        phi = a[..., None] + span * nodes
        h_fillet = h_b + rho * (1 - jnp.cos(phi))
        moment_f = arm0 + (length + rho * jnp.sin(phi)) * cos1[..., None]
        db, dt = weighted(moment_f, h_fillet, rho * jnp.cos(phi), span * weights)
        bend, thin = bend + db, thin + dt

    bending = 1.5 * bend / E
    shear = 1.2 * (1 + nu) * cos1**2 * thin / E
    axial = sin1**2 * thin / (2 * E)
    return bending, shear, axial


def _root_half_angle(gg: GearGeometry) -> Array:
    """`theta_f = asin(h_f / r_f)` (rad), the half angle of the tooth's root arc."""
    return jnp.arcsin(tooth_section(gg).root_half_width / gg.root_radius)


def _foundation_compliance(alpha_1: Array, gg: GearGeometry, gear: Gear) -> Array:
    """Fillet-foundation compliance per unit width (1/Pa) of Sainsot et al. (2004)."""
    r_f = gg.root_radius
    theta_f = _root_half_angle(gg)
    s_f = 2 * r_f * theta_f
    h = r_f / gear.bore_radius
    basis = jnp.stack([1 / theta_f**2, h**2, h / theta_f, 1 / theta_f, h, jnp.ones_like(h)])
    L, M, P, Q = jnp.asarray(_SAINSOT, basis.dtype) @ basis
    # Distance from the root circle to where the load line crosses the centre line.
    u_f = gg.base_radius / jnp.cos(alpha_1) - r_f
    ratio = u_f / s_f
    bracket = L * ratio**2 + M * ratio + P * (1 + Q * jnp.tan(alpha_1) ** 2)
    return jnp.cos(alpha_1) ** 2 / gear.youngs_modulus * bracket


def hertz_stiffness(pair: GearPair) -> Array:
    """Hertzian contact stiffness per unit width, `pi E / (4 (1 - nu^2))` for equal
    materials (N/m per m); for unequal ones `E/(1 - nu^2)` is the mean of the two."""
    p, g = pair.pinion, pair.gear
    compliance = (1 - p.poisson_ratio**2) / p.youngs_modulus
    compliance = compliance + (1 - g.poisson_ratio**2) / g.youngs_modulus
    return jnp.pi / (2 * compliance)


def slice_stiffness(
    pair: GearPair,
    roll: Float[ArrayLike, "*roll"],
    *,
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
    geometry: PairGeometry | None = None,
    crack_offsets: tuple[ArrayLike | None, ArrayLike | None] = (None, None),
) -> SliceStiffness:
    """Stiffness per unit width of one spur slice pair in contact at `roll`, with parts.

    **Arguments:**

    - `pair`: the `GearPair`.
    - `roll`: contact positions (m) along the transverse line of action from the
      pinion's base-circle tangent point; the active path is
      `[geometry.path_start, geometry.path_end]`. Any shape.
    - `quadrature`: `StiffnessQuadrature` (only `n_profile` is used here).
    - `geometry`: `pair_geometry(pair)`, if already computed.
    - `crack_offsets`: for (pinion, gear), `None` for a healthy tooth, or the distance
      (m) from the tooth centre line to the tip of a root crack (`root_crack_offset`),
      broadcast against `roll`. The fillet-foundation term of a cracked tooth is the
      healthy one.

    **Returns:** a `SliceStiffness` (N/m per m of face width), along the transverse line
    of action.
    """
    geo = pair_geometry(pair) if geometry is None else geometry
    roll = jnp.asarray(roll, geo.centre_distance.dtype)
    line_of_action = geo.line_of_action
    parts = []
    for gear, gg, roll_on_gear, crack in (
        (pair.pinion, geo.pinion, roll, crack_offsets[0]),
        (pair.gear, geo.gear, line_of_action - roll, crack_offsets[1]),
    ):
        alpha_1 = _load_angle(roll_on_gear, gg)
        bending, shear, axial = _beam_compliances(alpha_1, gg, gear, quadrature.n_profile, crack)
        foundation = _foundation_compliance(alpha_1, gg, gear)
        parts.append(jnp.stack([bending, shear, axial, foundation]))
    compliance = jnp.stack(parts, -1)  # (4, *roll, 2)
    hertz = hertz_stiffness(pair)
    total = 1 / (1 / hertz + jnp.sum(compliance, (0, -1)))
    return SliceStiffness(
        bending=1 / compliance[0],
        shear=1 / compliance[1],
        axial=1 / compliance[2],
        foundation=1 / compliance[3],
        hertz=jnp.broadcast_to(hertz, total.shape),
        total=total,
    )


def root_crack_offset(gg: GearGeometry, depth: ArrayLike, angle: ArrayLike) -> Array:
    """Distance (m) from the tooth centre line to the tip of a straight root crack of
    `depth` (m, along the crack) that starts on the flank at the root circle and runs at
    `angle` (rad) to the centre line: `h_root - depth sin(angle)`, `h_root` the half tooth
    thickness at the root circle."""
    return tooth_section(gg).root_half_width - jnp.asarray(depth) * jnp.sin(angle)


class FoundationParameters(eqx.Module):
    """The arguments of the fillet-foundation fit for (pinion, gear), last axis 2:
    `theta_f` (rad), the half angle of the tooth's root arc, and `root_bore_ratio`,
    `h_fi = r_f / r_int` with `r_int = Gear.bore_radius`."""

    theta_f: Float[Array, "*batch 2"]
    root_bore_ratio: Float[Array, "*batch 2"]


def foundation_parameters(pair: GearPair) -> FoundationParameters:
    """`theta_f` and `h_fi` of the pinion and gear of `pair`, the two arguments of the
    fillet-foundation fit (`FOUNDATION_FIT_RANGE`); differentiable."""
    geo = pair_geometry(pair)
    gears = ((pair.pinion, geo.pinion), (pair.gear, geo.gear))
    return FoundationParameters(
        theta_f=jnp.stack([_root_half_angle(gg) for _, gg in gears], -1),
        root_bore_ratio=jnp.stack([gg.root_radius / g.bore_radius for g, gg in gears], -1),
    )


def foundation_fit_outside(parameters: FoundationParameters) -> list[str]:
    """One line for each gear and argument of `parameters` (concrete values) outside
    `FOUNDATION_FIT_RANGE`, e.g. `"pinion theta_f = 0.1332 rad lies outside 0.01 to 0.12
    rad"` (for a batch, the extreme values)."""
    units = {"theta_f": " rad", "root_bore_ratio": ""}
    outside = []
    for name, (low, high) in FOUNDATION_FIT_RANGE.items():
        values = np.asarray(getattr(parameters, name))
        for k, gear in enumerate(("pinion", "gear")):
            v = values[..., k]
            if np.any((v < low) | (v > high)):
                shown = f"{float(v):.4g}" if v.ndim == 0 else f"{v.min():.4g} to {v.max():.4g}"
                outside.append(
                    f"{gear} {name} = {shown}{units[name]} lies outside {low:g} to "
                    f"{high:g}{units[name]}"
                )
    return outside


def check_foundation_fit(pair: GearPair) -> FoundationParameters:
    """Warn where the fillet-foundation term of `pair` is extrapolated: `theta_f` or `h_fi`
    of the pinion or gear outside `FOUNDATION_FIT_RANGE`, the ranges of the fit of
    Sainsot, Velex and Duverger (2004).

    A check on the host, for concrete values: under `jit` or `vmap` tracing it returns the
    parameters without checking. At most one warning a call, on one line, naming each gear,
    value and range outside the fit (for a batched pair, the extreme values).

    **Returns:** the `FoundationParameters`.

    **Warns:** `UserWarning`, since the term stays defined outside the fit (the zhang2025
    pinion's `theta_f` is 0.133 rad).
    """
    parameters = foundation_parameters(pair)
    if not _is_concrete(*jax.tree_util.tree_leaves(parameters)):
        return parameters
    outside = foundation_fit_outside(parameters)
    if outside:
        warnings.warn(
            f"{'; '.join(outside)}: the range over which Sainsot, Velex and Duverger (2004) "
            "fitted the fillet-foundation coefficients, so the foundation term (the largest "
            "compliance of short teeth) is extrapolated there",
            UserWarning,
            stacklevel=2,
        )
    return parameters
