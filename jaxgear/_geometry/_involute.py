"""Geometry of a standard involute helical gear pair (docs/mesh_stiffness.md, geometry).

All lengths are metres and all angles radians. Sweepable quantities are array
fields, so `jax.grad` and `jax.vmap` see them; tooth counts are static.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

from .._custom_types import Scalar
from .._parameters import GEAR, PAIR


def _as_array(x: ArrayLike) -> Array:
    """A sweepable field: an array of the default float dtype, never weakly typed, so a
    Python float and an array of the same value trace the same way."""
    x = jnp.asarray(x)
    return x.astype(jnp.result_type(float)) if x.dtype.kind in "biu" or x.weak_type else x


def _is_concrete(*values) -> bool:
    return not any(isinstance(v, jax.core.Tracer) for v in values)


def involute(angle: ArrayLike) -> Array:
    """Involute function `inv(a) = tan(a) - a` of a pressure angle `a` (rad)."""
    angle = jnp.asarray(angle)
    return jnp.tan(angle) - angle


def inverse_involute(value: ArrayLike, guess: ArrayLike) -> Array:
    """The pressure angle `a` (rad) with `inv(a) = value`, by Newton's method from `guess`
    (an angle near it, such as the reference pressure angle), with `inv'(a) = tan(a)^2`: 12
    steps (tests/test_properties.py checks the working pressure angles of profile shifts
    -0.4 to 0.7 against SciPy's `brentq` to 1e-11). Differentiable; when `value` is
    `inv(guess)` exactly it returns `guess` exactly."""
    value = jnp.asarray(value)
    a = jnp.asarray(guess, value.dtype)
    for _ in range(12):
        a = a - (involute(a) - value) / jnp.tan(a) ** 2
    return a


class Gear(eqx.Module):
    """One gear of a pair: tooth count, basic-rack coefficients, material and body.

    **Arguments:**

    - `teeth`: number of teeth (static).
    - `bore_radius`: radius of the bore or rim under the teeth, m; sets the
      fillet-foundation term (Sainsot et al. 2004, fitted for root/bore radius ratios
      1.4 to 7).
    - `mass`: kg. `inertia`: polar moment of inertia, kg m^2; `None` means a solid disc
      at the pitch radius, `I = m r^2 / 2` (see `GearPair.inertias`).
    - `youngs_modulus`: Pa. `poisson_ratio`: dimensionless.
    - `addendum_coefficient` `h_a*` (1.0), `dedendum_coefficient` `h_f*` (1.25),
      `profile_shift` `x` (0.0) and `fillet_radius_coefficient` `rho_f*` (0.38): the
      ISO 53 basic rack A, all in multiples of the normal module.
    """

    teeth: int = eqx.field(static=True)
    bore_radius: Array = eqx.field(converter=_as_array)
    mass: Array = eqx.field(converter=_as_array, default=1.0)
    inertia: Array | None = eqx.field(default=None)
    youngs_modulus: Array = eqx.field(converter=_as_array, default=206e9)
    poisson_ratio: Array = eqx.field(converter=_as_array, default=0.3)
    addendum_coefficient: Array = eqx.field(converter=_as_array, default=1.0)
    dedendum_coefficient: Array = eqx.field(converter=_as_array, default=1.25)
    profile_shift: Array = eqx.field(converter=_as_array, default=0.0)
    fillet_radius_coefficient: Array = eqx.field(converter=_as_array, default=0.38)

    def __check_init__(self):
        if not isinstance(self.teeth, (int, np.integer)) or self.teeth < 5:
            raise ValueError(f"teeth must be an integer of at least 5, got {self.teeth!r}")
        for name in GEAR:
            value = getattr(self, name)
            if name != "teeth" and value is not None and _is_concrete(value):
                GEAR[name].check(value)


class GearGeometry(eqx.Module):
    """Derived radii and angles of one gear of a pair (all m or rad).

    `base_half_angle` is the half tooth-thickness angle at the base circle,
    `alpha_2 = pi / (2 z) + 2 x tan(alpha_n) / z + inv(alpha_t)`.
    `fillet_radius` is `rho_f* m_n`.
    """

    pitch_radius: Scalar
    base_radius: Scalar
    tip_radius: Scalar
    root_radius: Scalar
    base_half_angle: Scalar
    fillet_radius: Scalar
    tip_half_angle: Scalar


class PairGeometry(eqx.Module):
    """Derived geometry of a helical pair (all m or rad; ratios dimensionless).

    `transverse_pressure_angle` is the reference value `alpha_t` (of the basic rack);
    `working_pressure_angle` `alpha_wt` and `centre_distance` `a_w` are those of the pair
    meshing without backlash, which profile shifts with `x1 + x2 != 0` move from the
    reference (`inv(alpha_wt) = inv(alpha_t) + 2 tan(alpha_n) (x1 + x2) / (z1 + z2)`,
    `a_w = (r1 + r2) cos(alpha_t) / cos(alpha_wt)`; ISO 21771). `line_of_action` is the
    length `a_w sin(alpha_wt)` of the transverse line of action between the base-circle
    tangent points. `path_start` and `path_end` are the ends of active contact, measured
    along it from the point where it touches the pinion base circle.
    """

    pinion: GearGeometry
    gear: GearGeometry
    transverse_module: Scalar
    transverse_pressure_angle: Scalar
    base_helix_angle: Scalar
    transverse_base_pitch: Scalar
    centre_distance: Scalar
    working_pressure_angle: Scalar
    line_of_action: Scalar
    contact_ratio: Scalar
    overlap_ratio: Scalar
    path_start: Scalar
    path_end: Scalar


PAIR_FIELDS = tuple(PAIR)
"""The array fields of `GearPair` (a user may sweep or differentiate them)."""


class GearPair(eqx.Module):
    """A standard involute helical pair (spur when `helix_angle = 0`), SI units.

    **Arguments:**

    - `pinion`, `gear`: the two `Gear`s (pinion drives).
    - `normal_module`: m. `normal_pressure_angle`: rad. `helix_angle`: rad, in [0, 45 deg).
    - `face_width`: m.

    Invalid geometry (non-positive sizes, undercut, helix angle out of range, contact
    ratio below 1, pointed tips) raises `ValueError` naming the input when the values
    are concrete; under `jit` the mesh-stiffness functions check the contact ratio with
    `eqx.error_if`.
    """

    pinion: Gear
    gear: Gear
    normal_module: Array = eqx.field(converter=_as_array)
    normal_pressure_angle: Array = eqx.field(converter=_as_array)
    helix_angle: Array = eqx.field(converter=_as_array)
    face_width: Array = eqx.field(converter=_as_array)

    def __check_init__(self):
        values = (self.normal_module, self.normal_pressure_angle, self.helix_angle)
        values += (self.face_width,)
        if not _is_concrete(*values):
            return
        for name, parameter in PAIR.items():
            parameter.check(getattr(self, name))
        beta, alpha_n = np.asarray(self.helix_angle), np.asarray(self.normal_pressure_angle)
        if not _is_concrete(*jax.tree_util.tree_leaves((self.pinion, self.gear))):
            return
        if np.ndim(beta) or np.ndim(alpha_n) or np.ndim(self.normal_module):
            return  # batched pairs are checked point by point by `check_geometry`
        check_geometry(self)

    def geometry(self) -> PairGeometry:
        """The derived radii, angles and ratios of this pair (see `PairGeometry`)."""
        return pair_geometry(self)

    def inertias(self) -> tuple[Array, Array]:
        """Polar moments of inertia (kg m^2) of pinion and gear; solid discs at the
        pitch radius where a `Gear.inertia` is `None`."""
        geo = pair_geometry(self)
        out = []
        for g, gg in ((self.pinion, geo.pinion), (self.gear, geo.gear)):
            out.append(0.5 * g.mass * gg.pitch_radius**2 if g.inertia is None else g.inertia)
        return out[0], out[1]


def _gear_geometry(gear: Gear, m_n, alpha_n, m_t, alpha_t) -> GearGeometry:
    z = gear.teeth
    r = z * m_t / 2
    r_b = r * jnp.cos(alpha_t)
    x = gear.profile_shift
    r_a = r + (gear.addendum_coefficient + x) * m_n
    r_f = r - (gear.dedendum_coefficient - x) * m_n
    alpha_2 = jnp.pi / (2 * z) + 2 * x * jnp.tan(alpha_n) / z + involute(alpha_t)
    alpha_a = jnp.arccos(r_b / r_a)
    return GearGeometry(
        pitch_radius=r,
        base_radius=r_b,
        tip_radius=r_a,
        root_radius=r_f,
        base_half_angle=alpha_2,
        fillet_radius=gear.fillet_radius_coefficient * m_n,
        tip_half_angle=alpha_2 - involute(alpha_a),
    )


def pair_geometry(pair: GearPair) -> PairGeometry:
    """Derived geometry of `pair`: radii, transverse quantities, contact and overlap
    ratios, and the ends of the path of contact (docs/mesh_stiffness.md, geometry)."""
    m_n, alpha_n, beta = pair.normal_module, pair.normal_pressure_angle, pair.helix_angle
    m_t = m_n / jnp.cos(beta)
    alpha_t = jnp.arctan(jnp.tan(alpha_n) / jnp.cos(beta))
    g1 = _gear_geometry(pair.pinion, m_n, alpha_n, m_t, alpha_t)
    g2 = _gear_geometry(pair.gear, m_n, alpha_n, m_t, alpha_t)
    beta_b = jnp.arcsin(jnp.sin(beta) * jnp.cos(alpha_n))
    p_bt = jnp.pi * m_t * jnp.cos(alpha_t)
    # Profile shifts that do not cancel move the gears apart at zero backlash: the
    # transverse working pressure angle solves inv(alpha_wt) = inv(alpha_t) + 2 tan(alpha_n)
    # (x1 + x2) / (z1 + z2), and the working centre distance is a cos(alpha_t) / cos(alpha_wt)
    # (both equal the reference values, exactly, when x1 + x2 = 0).
    x_sum = pair.pinion.profile_shift + pair.gear.profile_shift
    z_sum = pair.pinion.teeth + pair.gear.teeth
    alpha_wt = inverse_involute(involute(alpha_t) + 2 * jnp.tan(alpha_n) * x_sum / z_sum, alpha_t)
    a = (g1.pitch_radius + g2.pitch_radius) * (jnp.cos(alpha_t) / jnp.cos(alpha_wt))
    line_of_action = a * jnp.sin(alpha_wt)
    path_end = jnp.sqrt(g1.tip_radius**2 - g1.base_radius**2)
    path_start = line_of_action - jnp.sqrt(g2.tip_radius**2 - g2.base_radius**2)
    return PairGeometry(
        pinion=g1,
        gear=g2,
        transverse_module=m_t,
        transverse_pressure_angle=alpha_t,
        base_helix_angle=beta_b,
        transverse_base_pitch=p_bt,
        centre_distance=a,
        working_pressure_angle=alpha_wt,
        line_of_action=line_of_action,
        contact_ratio=(path_end - path_start) / p_bt,
        overlap_ratio=pair.face_width * jnp.sin(beta) / (jnp.pi * m_n),
        path_start=path_start,
        path_end=path_end,
    )


def init_fields(module: eqx.Module) -> dict:
    """The fields of `module` that its constructor takes, by name."""
    return {f.name: getattr(module, f.name) for f in dataclasses.fields(module) if f.init}


def check_rebuilt(pair: GearPair) -> None:
    """Run every check of `Gear` and `GearPair` on `pair`, by building it again from its
    fields (a pair changed with `eqx.tree_at` skips them). **Raises:** `ValueError`
    naming the input."""
    GearPair(
        Gear(**init_fields(pair.pinion)),
        Gear(**init_fields(pair.gear)),
        **{name: getattr(pair, name) for name in PAIR_FIELDS},
    )


def check_geometry(pair: GearPair) -> None:
    """Refuse a pair whose concrete geometry is invalid, naming the input.

    **Raises:** `ValueError` for undercut pinion or gear teeth, a pointed tip, a bore
    radius not below the root radius, a path of contact running below a base or
    root circle, or a transverse contact ratio below 1.
    """
    geo = jax.tree_util.tree_map(np.asarray, pair_geometry(pair))
    alpha_t = geo.transverse_pressure_angle
    beta = float(pair.helix_angle)
    for name, gear, gg in (("pinion", pair.pinion, geo.pinion), ("gear", pair.gear, geo.gear)):
        # Undercut: the end of the straight flank of the generating rack (its dedendum
        # less the rounded tip) must stay above the gear's base-circle point.
        x = float(gear.profile_shift)
        rho = float(gear.fillet_radius_coefficient)
        alpha_n = float(pair.normal_pressure_angle)
        straight = float(gear.dedendum_coefficient) - rho * (1 - math.sin(alpha_n))
        z_min = 2 * (straight - x) * math.cos(beta) / math.sin(alpha_t) ** 2
        if gear.teeth < z_min:
            raise ValueError(
                f"{name}.teeth = {gear.teeth} is below the undercut limit {z_min:.1f} for "
                f"dedendum_coefficient {float(gear.dedendum_coefficient)}, "
                f"fillet_radius_coefficient {rho} and profile_shift {x}"
            )
        if gg.tip_half_angle <= 0:
            raise ValueError(
                f"{name} teeth are pointed (tip thickness {2 * gg.tip_half_angle:.3g} rad): "
                f"reduce {name}.addendum_coefficient or {name}.profile_shift"
            )
        if float(gear.bore_radius) >= gg.root_radius:
            raise ValueError(
                f"{name}.bore_radius = {float(gear.bore_radius):.4g} m must be below the "
                f"root radius {gg.root_radius:.4g} m"
            )
    if geo.path_start < 0:
        raise ValueError(
            "the gear tip reaches past the pinion's base circle (interference): reduce "
            "gear.addendum_coefficient"
        )
    lowest_gear_contact = geo.line_of_action - geo.path_end
    if lowest_gear_contact < 0:
        raise ValueError(
            "the pinion tip reaches past the gear's base circle (interference): reduce "
            "pinion.addendum_coefficient"
        )
    for name, gg, roll in (
        ("pinion", geo.pinion, geo.path_start),
        ("gear", geo.gear, lowest_gear_contact),
    ):
        lowest_radius = math.hypot(gg.base_radius, roll)
        if lowest_radius < gg.root_radius:
            raise ValueError(f"contact on the {name} runs below its root circle")
    if geo.contact_ratio < 1:
        raise ValueError(
            f"transverse contact ratio {geo.contact_ratio:.3f} is below 1: the teeth lose "
            "contact (increase addendum_coefficient or teeth)"
        )
