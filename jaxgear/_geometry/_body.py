"""Gear bodies: the steel rim, web and hub (or the shaft) behind a gear's mass and inertia.

A gear of a given mass (the paper's Table 1) and bore (`Gear.bore_radius`, the radius the
fillet-foundation stiffness uses) is a body of stated proportions, and its polar moment of
inertia follows from them instead of from a free factor on a solid disc
(docs/model.md, gear bodies). A body model (`AbstractGearBody`) holds the design rules; given
the teeth of a gear (`gear_teeth`), its mass and its bore it solves the one dimension
the rules leave free so that the mass is met exactly, and returns the `GearBlank`:

- `WebbedBody`: rim under the teeth, a web of reduced thickness, a hub round the bore
  (the web thickness is solved);
- `ShaftBody`: a solid blank on, or cut on, a shaft of a stated length, with a coupling
  hub that carries the rest of the mass (the coupling's width is solved), for a pinion
  heavier than any blank of its face width.

Everything is pure JAX and differentiable in the masses, radii and rule values; the checks
that a mass can be met run on the host for concrete values and are skipped under tracing.
"""

import abc
import dataclasses
from collections.abc import Mapping

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

from .._custom_types import Scalar
from ._involute import GearGeometry, GearPair, _as_array, _is_concrete, pair_geometry


STEEL_DENSITY = 7850.0
"""Density of steel, kg/m^3: the default of every body model."""

_GEARS = ("pinion", "gear")
_ROUNDING = (
    1e-12  # a web or shaft this far below zero, relative, is rounding (a mass met at a bound)
)
_N_NODES = 16  # Gauss-Legendre nodes per piece of the teeth integrals (smooth integrands)
_N_GRID = (513, 129)  # journal radii and coupling ratios searched for a shaft body's extremes


def _gauss_legendre(n: int, dtype) -> tuple[Array, Array]:
    x, w = np.polynomial.legendre.leggauss(n)
    return jnp.asarray((x + 1) / 2, dtype), jnp.asarray(w / 2, dtype)


def _safe_sqrt(x: Array) -> Array:
    """`sqrt(max(x, 0))`, with a zero (not NaN) gradient where `x <= 0`."""
    positive = x > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, 1.0)), 0.0)


def _text(value) -> str:
    value = np.asarray(value)
    return f"{float(value):.4g}" if value.ndim == 0 else np.array2string(value, precision=4)


class GearTeeth(eqx.Module):
    """The teeth of a gear and the circles that bound them (m, m^2, m^4).

    `teeth_area` is the transverse section of all teeth together and `teeth_polar_moment`
    its polar second moment `integral of r^2 dA` about the axis; times density and face
    width they are the teeth's mass and polar inertia. The tooth is the one of the
    mesh-stiffness model: the involute from the base (or root) circle to the tip and, where
    the base circle lies above the root circle, a constant-thickness part below it; the
    small root fillets are left out (docs/model.md, gear bodies).
    """

    root_radius: Array
    tip_radius: Array
    tooth_height: Array
    face_width: Array
    teeth_area: Array
    teeth_polar_moment: Array


def _teeth_section(gg: GearGeometry, teeth: int) -> tuple[Array, Array]:
    """Area and polar moment of the teeth's transverse section, by Gauss-Legendre
    quadrature: of the constant-thickness part in `r`, of the involute in `t = tan(alpha)`,
    where `r = r_b sqrt(1 + t^2)` makes the integrand smooth down to the base circle."""
    r_b, r_f, r_a, alpha_2 = gg.base_radius, gg.root_radius, gg.tip_radius, gg.base_half_angle
    nodes, weights = _gauss_legendre(_N_NODES, r_b.dtype)
    # Below the base circle (r_b > r_f): half thickness h_b = r_b sin(alpha_2), so the tooth
    # subtends 2 asin(h_b / r) at radius r.
    top = jnp.maximum(r_b, r_f)
    r = r_f + (top - r_f) * nodes
    w = (top - r_f) * weights
    angle = 2 * jnp.arcsin(r_b * jnp.sin(alpha_2) / r)
    area = jnp.sum(w * angle * r)
    polar = jnp.sum(w * angle * r**3)
    # The involute: half angle alpha_2 - inv(alpha), r dr = r_b^2 t dt.
    t_low = _safe_sqrt((r_f / r_b) ** 2 - 1)
    t_tip = jnp.sqrt((r_a / r_b) ** 2 - 1)
    t = t_low + (t_tip - t_low) * nodes
    w = (t_tip - t_low) * weights
    angle = 2 * (alpha_2 - t + jnp.arctan(t))
    area = area + r_b**2 * jnp.sum(w * angle * t)
    polar = polar + r_b**4 * jnp.sum(w * angle * t * (1 + t**2))
    return teeth * area, teeth * polar


def _which(which: str) -> int:
    if which not in _GEARS:
        raise ValueError(f"which must be 'pinion' or 'gear', got {which!r}")
    return _GEARS.index(which)


def gear_teeth(pair: GearPair, which: str) -> GearTeeth:
    """The `GearTeeth` of the pinion or the gear of `pair`.

    **Arguments:**

    - `pair`: the `GearPair`.
    - `which`: `"pinion"` or `"gear"`.

    **Returns:** a `GearTeeth` (m, m^2, m^4).
    """
    index = _which(which)
    geo = pair_geometry(pair)
    gg = (geo.pinion, geo.gear)[index]
    teeth = (pair.pinion, pair.gear)[index].teeth
    area, polar = _teeth_section(gg, teeth)
    return GearTeeth(
        root_radius=gg.root_radius,
        tip_radius=gg.tip_radius,
        tooth_height=gg.tip_radius - gg.root_radius,
        face_width=pair.face_width,
        teeth_area=area,
        teeth_polar_moment=polar,
    )


def _annulus(inner: Array, outer: Array, width: Array, density: Array) -> tuple[Array, Array]:
    """Mass (kg) and polar inertia (kg m^2) of a steel annulus."""
    mass = density * jnp.pi * width * (outer**2 - inner**2)
    return mass, 0.5 * mass * (outer**2 + inner**2)


class GearBlank(eqx.Module):
    """A gear body of stated dimensions (m; density kg/m^3), axisymmetric apart from its
    teeth, and the mass and polar inertia of each part.

    From the outside in: the teeth (`teeth`, a `GearTeeth`); the rim, from the root circle
    down to `rim_inner_radius`, of the full face width; the web, from there down to
    `hub_radius`, `web_thickness` wide; the hub, from there down to `bore_radius`, of the
    full face width. A solid blank has `rim_inner_radius = hub_radius = bore_radius`.

    A gear on, or cut on, a shaft (`shaft_length > 0`) also has the shaft: its seat fills
    the bore over the face width, and the rest of its `shaft_length` (the journals, the
    bearing seats and the spline end together) is a solid cylinder of `shaft_radius`. A
    coupling hub (or the hub of a motor rotor) on the shaft, an annulus from `shaft_radius`
    to `coupling_radius`, `coupling_width` wide, carries any mass beyond the part. Zero
    lengths and widths leave a part out (a gear on its own: `shaft_length = 0`).
    """

    teeth: GearTeeth
    rim_inner_radius: Array
    hub_radius: Array
    bore_radius: Array
    web_thickness: Array
    shaft_radius: Array
    shaft_length: Array
    coupling_radius: Array
    coupling_width: Array
    density: Array

    def parts(self) -> dict[str, tuple[Array, Array]]:
        """`{part: (mass kg, polar inertia kg m^2)}` for the teeth, rim, web, hub, shaft
        and coupling."""
        rho, b = self.density, self.teeth.face_width
        zero = jnp.zeros_like(self.bore_radius)
        seat = _annulus(zero, self.bore_radius, jnp.minimum(self.shaft_length, b), rho)
        journal = _annulus(zero, self.shaft_radius, jnp.maximum(self.shaft_length - b, 0.0), rho)
        return {
            "teeth": (rho * b * self.teeth.teeth_area, rho * b * self.teeth.teeth_polar_moment),
            "rim": _annulus(self.rim_inner_radius, self.teeth.root_radius, b, rho),
            "web": _annulus(self.hub_radius, self.rim_inner_radius, self.web_thickness, rho),
            "hub": _annulus(self.bore_radius, self.hub_radius, b, rho),
            "shaft": (seat[0] + journal[0], seat[1] + journal[1]),
            "coupling": _annulus(self.shaft_radius, self.coupling_radius, self.coupling_width, rho),
        }

    @property
    def mass(self) -> Array:
        """The body's mass, kg."""
        return sum(m for m, _ in self.parts().values())

    @property
    def inertia(self) -> Array:
        """The body's polar moment of inertia about its axis, kg m^2."""
        return sum(i for _, i in self.parts().values())

    def dimensions(self) -> dict[str, float]:
        """The dimensions a designer draws the part from, in millimetres (diameters,
        widths and lengths), for concrete values: the part's outline, then the shaft and
        the coupling where it has them."""
        mm = 1e3
        out = {
            "tip diameter": 2 * self.teeth.tip_radius,
            "root diameter": 2 * self.teeth.root_radius,
            "face width": self.teeth.face_width,
            "bore (seat) diameter": 2 * self.bore_radius,
        }
        if float(self.web_thickness) < float(self.teeth.face_width):
            out |= {
                "rim inner diameter": 2 * self.rim_inner_radius,
                "hub diameter": 2 * self.hub_radius,
                "web thickness": self.web_thickness,
            }
        if float(self.shaft_length) > 0:
            out |= {"shaft length": self.shaft_length, "shaft diameter": 2 * self.shaft_radius}
        if float(self.coupling_width) > 0:
            out |= {
                "coupling diameter": 2 * self.coupling_radius,
                "coupling width": self.coupling_width,
            }
        return {k: float(v) * mm for k, v in out.items()}

    def describe(self) -> str:
        """The dimensions and the parts' masses, one line each (for reports)."""
        lines = [f"{k} {v:.1f} mm" for k, v in self.dimensions().items()]
        masses = ", ".join(
            f"{k} {float(m):.3f} kg" for k, (m, _) in self.parts().items() if float(m) > 0
        )
        lines.append(f"mass {float(self.mass):.3f} kg ({masses})")
        lines.append(f"polar inertia {float(self.inertia):.4e} kg m^2")
        return "\n".join(lines)


def _solid_blank(teeth: GearTeeth, bore: Array, density: Array) -> GearBlank:
    """The solid blank from the bore to the root circle, with its teeth and no shaft."""
    zero = jnp.zeros_like(bore * density)
    return GearBlank(teeth, bore, bore, bore, teeth.face_width, bore, zero, bore, zero, density)


def bounds(body: type["AbstractGearBody"], field: str) -> tuple[float, float]:
    """The design-rule bounds `(low, high)` of a free field of a body model, as declared on
    the field (`metadata["bounds"]`).

    **Raises:** `ValueError` if `field` is not a bounded field of `body`."""
    for f in dataclasses.fields(body):
        if f.name == field and "bounds" in f.metadata:
            return f.metadata["bounds"]
    raise ValueError(f"{body.__name__} has no bounded field {field!r}")


def bounded_fields(body: type["AbstractGearBody"]) -> tuple[str, ...]:
    """The fields of a body model that its design rules bound (the free dimensions of
    `inertia_range`)."""
    return tuple(f.name for f in dataclasses.fields(body) if "bounds" in f.metadata)


class AbstractGearBody(eqx.Module):
    """A body model: design rules that, with a gear's mass and bore, fix its body.

    Implementations solve the one dimension their rules leave free so that the body's mass
    equals the given mass exactly (`blank`), and say which of their bodies within the
    bounds of their rules have the smallest and the largest inertia (`extremes`). Their
    fields are arrays (sweepable, differentiable); the bounds are field metadata.
    """

    density: eqx.AbstractVar[Array]

    @abc.abstractmethod
    def blank(
        self, teeth: GearTeeth, mass: ArrayLike, bore_radius: ArrayLike, *, name: str = "gear"
    ) -> GearBlank:
        """The `GearBlank` of mass `mass` (kg) with bore `bore_radius` (m) under `teeth`.

        **Raises:** `ValueError`, naming `name.mass` or the rule, where concrete values
        cannot be met."""

    @abc.abstractmethod
    def extremes(
        self,
        teeth: GearTeeth,
        mass: ArrayLike,
        bore_radius: ArrayLike,
        *,
        ranges: Mapping[str, tuple[float, float]],
        name: str = "gear",
    ) -> tuple["AbstractGearBody", "AbstractGearBody"]:
        """The bodies of this model, with the free fields within `ranges`, whose blanks
        have the smallest and the largest inertia for this mass and bore."""

    def _check_density(self) -> None:
        if _is_concrete(self.density) and not np.all(np.asarray(self.density) > 0):
            raise ValueError(f"density must be positive, got {_text(self.density)} kg/m^3")


class WebbedBody(AbstractGearBody):
    """A webbed gear: rim, web and hub of steel; the web thickness is solved for the mass.

    **Arguments:**

    - `rim_ratio`: rim thickness under the root circle in tooth heights, `s_R / h_t`.
      Default 1.2, the thinnest rim for which ISO 6336-3 takes the rim thickness factor
      `Y_B = 1` (AGMA 2001's backup ratio `m_B >= 1.2`, `K_B = 1`): a thinner rim flexes
      under the tooth, which neither the root-stress rating nor the fillet-foundation term
      of the mesh stiffness allows for. Bounds 1.2 to 2.5 (2.7 to 5.6 normal modules for
      the standard tooth height of 2.25 modules).
    - `hub_ratio`: hub outside radius over bore radius (= diameter over bore diameter).
      Default 1.8, bounds 1.5 to 2.0: the common machine-design proportion of a hub
      outside diameter of 1.5 to 2 bore diameters, with the rule of thumb "twice the
      shaft" at its upper end.
    - `density`: kg/m^3, default steel (`STEEL_DENSITY`).

    Rim and hub are of the full face width; the web spans the radii between them. The
    solved web thickness must lie between zero (rim, hub and teeth alone make the mass) and
    the face width (a solid blank): `blank` refuses a mass outside that.
    """

    rim_ratio: Array = eqx.field(converter=_as_array, default=1.2, metadata={"bounds": (1.2, 2.5)})
    hub_ratio: Array = eqx.field(converter=_as_array, default=1.8, metadata={"bounds": (1.5, 2.0)})
    density: Array = eqx.field(converter=_as_array, default=STEEL_DENSITY)

    def radii(self, teeth: GearTeeth, bore_radius: ArrayLike) -> tuple[Array, Array]:
        """Rim inner radius and hub outside radius (m) of these rules."""
        return (
            teeth.root_radius - self.rim_ratio * teeth.tooth_height,
            self.hub_ratio * _as_array(bore_radius),
        )

    def blank(self, teeth, mass, bore_radius, *, name="gear"):
        mass, bore = _as_array(mass), _as_array(bore_radius)
        rho, b = self.density, teeth.face_width
        rim_inner, hub = self.radii(teeth, bore)
        none = jnp.zeros_like(mass)
        fixed = GearBlank(
            teeth, rim_inner, hub, bore, jnp.zeros_like(b), bore, none, bore, none, rho
        )
        full_web = rho * jnp.pi * b * (rim_inner**2 - hub**2)
        web = b * (mass - fixed.mass) / full_web
        out = GearBlank(teeth, rim_inner, hub, bore, web, bore, none, bore, none, rho)
        if _is_concrete(mass, bore, rim_inner, hub, rho, web):
            self._check(out, fixed.mass, mass, name)
        return out

    def _check(self, out: GearBlank, fixed: Array, mass: Array, name: str) -> None:
        self._check_density()
        for field, low in (("rim_ratio", 0.0), ("hub_ratio", 1.0)):
            value = np.asarray(getattr(self, field))
            if not np.all(value > low):
                inside = " (the bore must lie inside the hub)" if field == "hub_ratio" else ""
                raise ValueError(f"{field} must be above {low:g}{inside}, got {_text(value)}")
        mm = 1e3
        bore = np.asarray(out.bore_radius)
        solid = _solid_blank(out.teeth, out.bore_radius, self.density).mass
        if np.any(mass > solid * (1 + _ROUNDING)):
            raise ValueError(
                f"{name}.mass = {_text(mass)} kg exceeds the {_text(solid)} kg of a solid "
                f"blank of this gear with bore_radius {_text(bore * mm)} mm: no web can carry "
                "it (ShaftBody puts the rest of the mass in a shaft)"
            )
        rim_inner, hub = np.asarray(out.rim_inner_radius), np.asarray(out.hub_radius)
        if not np.all(hub < rim_inner):
            raise ValueError(
                f"{name}: the hub (outside radius {_text(hub * mm)} mm = hub_ratio "
                f"{_text(self.hub_ratio)} x bore_radius {_text(bore * mm)} mm) reaches the rim "
                f"(inner radius {_text(rim_inner * mm)} mm = root radius less rim_ratio "
                f"{_text(self.rim_ratio)} tooth heights): lower hub_ratio or rim_ratio"
            )
        if np.any(np.asarray(out.web_thickness) < -_ROUNDING * np.asarray(out.teeth.face_width)):
            raise ValueError(
                f"{name}.mass = {_text(mass)} kg is below the {_text(fixed)} kg of the teeth, "
                f"rim (rim_ratio {_text(self.rim_ratio)}) and hub (hub_ratio "
                f"{_text(self.hub_ratio)}) alone: lower rim_ratio or hub_ratio"
            )

    def extremes(self, teeth, mass, bore_radius, *, ranges, name="gear"):
        # At a fixed mass the inertia grows with the rim thickness (the web's material moves
        # out to the rim's inner radius) and falls with the hub radius (it moves in to the
        # hub): the largest inertia has the thickest rim and the smallest hub that the mass
        # allows, the smallest the thinnest rim and the largest hub (docs/model.md).
        mass, bore = _as_array(mass), _as_array(bore_radius)
        (t_lo, t_hi), (k_lo, k_hi) = ranges["rim_ratio"], ranges["hub_ratio"]
        # The lightest rules must leave mass for a web, and a solid blank must be heavy
        # enough: checked by their blank.
        WebbedBody(t_lo, k_lo, self.density).blank(teeth, mass, bore, name=name)
        rho, b, r_f, h_t = self.density, teeth.face_width, teeth.root_radius, teeth.tooth_height
        # budget = r_f^2 - r_rim^2 + r_hub^2 - r_bore^2 when the web vanishes (zero thickness)
        budget = (mass - rho * b * teeth.teeth_area) / (rho * jnp.pi * b)
        hub = k_lo * bore
        rim_inner = jnp.maximum(r_f - t_hi * h_t, _safe_sqrt(r_f**2 + hub**2 - bore**2 - budget))
        heaviest_rim = WebbedBody((r_f - rim_inner) / h_t, k_lo, self.density)
        rim_inner = r_f - t_lo * h_t
        hub = jnp.minimum(k_hi * bore, _safe_sqrt(budget - r_f**2 + rim_inner**2 + bore**2))
        largest_hub = WebbedBody(t_lo, hub / bore, self.density)
        return largest_hub, heaviest_rim


class ShaftBody(AbstractGearBody):
    """A gear on, or cut on, a shaft of a buildable length, and a coupling hub that carries
    the rest of the mass; the coupling's width is solved for the mass.

    **Arguments:**

    - `shaft_ratio`: radius of the shaft's journals over the bore radius. Default 1.0 (a
      pinion cut on a shaft of one diameter), bounds 0.5 to 1.0 (a shaft steps down from
      its gear seat to its bearing seats and spline).
    - `shaft_length`: the shaft's whole length, m, the gear seat included. Default 0.2,
      bounds 0.06 to 0.25: the bearing spans of single-stage reducers of this size, about
      60 to 250 mm.
    - `coupling_ratio`: outside radius of the coupling hub over the shaft radius. Default
      2.0, bounds 1.5 to 2.0, the proportion of a hub (`WebbedBody.hub_ratio`).
    - `density`: kg/m^3, default steel (`STEEL_DENSITY`).

    The blank runs from the bore to the root circle over the face width, with its teeth;
    the shaft's seat fills the bore, and its journals (radius `shaft_ratio x bore_radius`)
    make up the rest of `shaft_length`. Whatever mass the blank and the shaft leave is a
    coupling hub on a journal (the spline coupling to the motor, or a rotor's hub), so a
    stated rotor mass is met by parts of stated size instead of by a shaft of whatever
    length makes it. `blank` refuses a mass that needs a coupling wider than its diameter
    (a hub about as long as it is wide) or than the journals are long, or a mass less than
    the blank and the shaft weigh.
    """

    shaft_ratio: Array = eqx.field(
        converter=_as_array, default=1.0, metadata={"bounds": (0.5, 1.0)}
    )
    shaft_length: Array = eqx.field(
        converter=_as_array, default=0.2, metadata={"bounds": (0.06, 0.25)}
    )
    coupling_ratio: Array = eqx.field(
        converter=_as_array, default=2.0, metadata={"bounds": (1.5, 2.0)}
    )
    density: Array = eqx.field(converter=_as_array, default=STEEL_DENSITY)

    def _fixed(self, teeth: GearTeeth, bore: Array) -> GearBlank:
        """The blank and shaft of these rules, without a coupling."""
        r_s = self.shaft_ratio * bore
        none = jnp.zeros_like(bore)
        return GearBlank(
            teeth,
            bore,
            bore,
            bore,
            teeth.face_width,
            r_s,
            self.shaft_length,
            2 * r_s,
            none,
            self.density,
        )

    def blank(self, teeth, mass, bore_radius, *, name="gear"):
        mass, bore = _as_array(mass), _as_array(bore_radius)
        fixed = self._fixed(teeth, bore)
        r_s, rho = fixed.shaft_radius, self.density
        r_c = self.coupling_ratio * r_s
        width = (mass - fixed.mass) / (rho * jnp.pi * (r_c**2 - r_s**2))
        out = GearBlank(
            teeth, bore, bore, bore, teeth.face_width, r_s, self.shaft_length, r_c, width, rho
        )
        if _is_concrete(mass, bore, rho, self.shaft_ratio, self.shaft_length, width):
            self._check(out, fixed.mass, mass, name)
        return out

    def _check(self, out: GearBlank, fixed: Array, mass: Array, name: str) -> None:
        self._check_density()
        for field, low in (("shaft_ratio", 0.0), ("coupling_ratio", 1.0)):
            value = np.asarray(getattr(self, field))
            if not np.all(value > low):
                raise ValueError(f"{field} must be above {low:g}, got {_text(value)}")
        mm = 1e3
        b = np.asarray(out.teeth.face_width)
        length = np.asarray(self.shaft_length)
        if not np.all(length > b):
            raise ValueError(
                f"{name}: shaft_length {_text(length * mm)} mm must exceed the face width "
                f"{_text(b * mm)} mm (the gear seat is part of the shaft)"
            )
        width, journals = np.asarray(out.coupling_width), length - b
        if np.any(width < -_ROUNDING * journals):
            raise ValueError(
                f"{name}.mass = {_text(mass)} kg is below the {_text(fixed)} kg of the blank "
                f"and a shaft of {_text(length * mm)} mm (bore_radius "
                f"{_text(np.asarray(out.bore_radius) * mm)} mm): shorten the shaft "
                "(WebbedBody lightens a blank with a web)"
            )
        widest = np.minimum(journals, 2 * np.asarray(out.coupling_radius))
        if np.any(width > widest * (1 + _ROUNDING)):
            raise ValueError(
                f"{name}.mass = {_text(mass)} kg needs a coupling {_text(width * mm)} mm wide, "
                f"more than its diameter {_text(2 * np.asarray(out.coupling_radius) * mm)} mm "
                f"or the journals' {_text(journals * mm)} mm (shaft_length "
                f"{_text(length * mm)} mm less the face width): lengthen the shaft or raise "
                "shaft_ratio or coupling_ratio"
            )

    def extremes(self, teeth, mass, bore_radius, *, ranges, name="gear"):
        # With the coupling's mass m_c = M - F - m_s (F the blank and its seat, m_s the
        # journals, `line` = rho pi r_s^2 a metre over their length l = L - b), the inertia
        # beyond the blank is r_s^2 [(1 + k^2)(M - F) - k^2 m_s] / 2 for a coupling ratio
        # k: at a journal radius and k it falls as the journals lengthen. So the smallest
        # inertia at (r_s, k) has the longest journals the mass allows, the largest the
        # shortest journals that still carry a coupling no wider than they are long and
        # than its diameter; (r_s, k) are searched on a grid (docs/model.md).
        mass, bore = _as_array(mass), _as_array(bore_radius)
        (s_lo, s_hi), (l_lo, l_hi), (k_lo, k_hi) = (
            ranges[f] for f in ("shaft_ratio", "shaft_length", "coupling_ratio")
        )
        rho, b = self.density, teeth.face_width
        ratio, k = jnp.meshgrid(
            jnp.linspace(s_lo, s_hi, _N_GRID[0]), jnp.linspace(k_lo, k_hi, _N_GRID[1])
        )
        r_s = ratio * bore
        solid = _solid_blank(teeth, bore, rho).mass + rho * jnp.pi * bore**2 * b
        free = mass - solid  # the journals' and the coupling's mass
        line = rho * jnp.pi * r_s**2
        per_width = line * (k**2 - 1)  # coupling mass a metre of its width

        def extra(journals):
            return r_s**2 * ((1 + k**2) * free - k**2 * line * journals) / 2

        def fits(journals):  # a coupling no wider than the journals and than its diameter
            widest = jnp.minimum(journals, 2 * k * r_s)
            return free - line * journals <= per_width * widest * (1 + _ROUNDING)

        longest = jnp.minimum(l_hi - b, free / line)
        shortest = jnp.maximum(
            l_lo - b,
            jnp.maximum(free / (line * k**2), free / line - 2 * k * r_s * (k**2 - 1)),
        )
        low = jnp.where(fits(longest) & (longest >= l_lo - b), extra(longest), jnp.inf)
        high = jnp.where((shortest <= longest) & fits(shortest), extra(shortest), -jnp.inf)
        if not (np.isfinite(np.min(np.asarray(low))) and np.isfinite(np.max(np.asarray(high)))):
            raise ValueError(
                f"{name}.mass = {_text(mass)} kg: no shaft of {_text(np.asarray(l_lo) * 1e3)}-"
                f"{_text(np.asarray(l_hi) * 1e3)} mm with journals of {_text(s_lo)}-"
                f"{_text(s_hi)} bore radii and a coupling of {_text(k_lo)}-{_text(k_hi)} "
                "journal radii makes this mass"
            )
        i, j = jnp.argmin(low), jnp.argmax(high)
        lightest = ShaftBody(ratio.ravel()[i], longest.ravel()[i] + b, k.ravel()[i], rho)
        heaviest = ShaftBody(ratio.ravel()[j], shortest.ravel()[j] + b, k.ravel()[j], rho)
        return lightest, heaviest


BODIES: dict[str, type[AbstractGearBody]] = {"webbed": WebbedBody, "shaft": ShaftBody}
"""The body models by the name a configuration gives them (`[pinion] body = "webbed"`)."""


def _gear(pair: GearPair, which: str):
    return (pair.pinion, pair.gear)[_which(which)]


def gear_blank(pair: GearPair, which: str, *, body: AbstractGearBody | None = None) -> GearBlank:
    """The body of the pinion or the gear of `pair` under a body model: the one whose mass
    is the gear's `mass` and whose bore is its `bore_radius`.

    **Arguments:**

    - `pair`: the `GearPair`; the gear's `mass` (kg) and `bore_radius` (m) are used, its
      `inertia` is not.
    - `which`: `"pinion"` or `"gear"`.
    - `body`: an `AbstractGearBody`; default `WebbedBody()` (rim, web and hub of steel).

    **Returns:** a `GearBlank`; `.inertia` is the polar moment of inertia (kg m^2).

    **Raises:** `ValueError` naming `which.mass` when the body model cannot meet the mass
    (more than a solid blank weighs, or less than what the rules fix), or the rule that
    cannot hold (a hub that reaches the rim, a bore outside the hub).
    """
    body = WebbedBody() if body is None else body
    gear = _gear(pair, which)
    return body.blank(gear_teeth(pair, which), gear.mass, gear.bore_radius, name=which)


def body_inertia(pair: GearPair, which: str, *, body: AbstractGearBody | None = None) -> Array:
    """Polar moment of inertia (kg m^2) of the pinion or gear of `pair` under a body model,
    `gear_blank(pair, which, body=body).inertia`; same arguments and errors."""
    return gear_blank(pair, which, body=body).inertia


class InertiaRange(eqx.Module):
    """The inertias (kg m^2) a body model admits for one mass and bore, and the blanks that
    attain them (`GearBlank`), over the model's free dimensions within its bounds."""

    minimum: Scalar
    maximum: Scalar
    minimum_blank: GearBlank
    maximum_blank: GearBlank


def inertia_range(
    pair: GearPair,
    which: str,
    *,
    body: AbstractGearBody | None = None,
    ranges: Mapping[str, tuple[float, float]] | None = None,
) -> InertiaRange:
    """The smallest and largest polar inertia of the pinion or gear of `pair` over the free
    dimensions of a body model within its design-rule bounds, at the gear's `mass` and
    `bore_radius` (calibration bounds for `pinion.inertia`, `gear.inertia`).

    **Arguments:**

    - `pair`, `which`: as `gear_blank`.
    - `body`: an `AbstractGearBody` (default `WebbedBody()`); its density is used, its
      bounded fields are varied.
    - `ranges`: `{field: (low, high)}` in place of the bounds declared on the model's fields
      (`bounds`), e.g. `{"hub_ratio": (1.5, 2.5)}`.

    **Returns:** an `InertiaRange`. Where the mass cannot be met at a bound (a hub so large
    that rim and hub outweigh the gear), the extreme lies at the largest admissible value
    instead.

    **Raises:** `ValueError` as `gear_blank`, when no body within the bounds has the mass.
    """
    body = WebbedBody() if body is None else body
    limits = {name: bounds(type(body), name) for name in bounded_fields(type(body))}
    for name, value in (ranges or {}).items():
        if name not in limits:
            raise ValueError(
                f"ranges: {type(body).__name__} has no bounded field {name!r}; its bounded "
                f"fields: {', '.join(limits)}"
            )
        low, high = (float(v) for v in value)
        if not low <= high:
            raise ValueError(f"ranges[{name!r}] = {value}: need low <= high")
        limits[name] = (low, high)
    gear = _gear(pair, which)
    teeth = gear_teeth(pair, which)
    low, high = body.extremes(teeth, gear.mass, gear.bore_radius, ranges=limits, name=which)
    low = low.blank(teeth, gear.mass, gear.bore_radius, name=which)
    high = high.blank(teeth, gear.mass, gear.bore_radius, name=which)
    return InertiaRange(low.inertia, high.inertia, low, high)
