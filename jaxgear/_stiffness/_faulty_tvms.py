"""Mesh stiffness of a pair with faulty teeth, by slices, over the period of the faults.

A tooth pair with a faulty tooth differs from a healthy pair in three ways, each exact in
the contact-line integral of `_tvms.py`:

- a **root crack** lowers the slice-pair stiffness `k(xi)` of the slices it reaches (the
  cracked section in the bending, shear and axial terms, `_stiffness.py`); the face is cut
  into bands of constant crack depth, each with its own Chebyshev `k_j(xi)`, and a contact
  line's stiffness is the sum over bands of the exact integral of `k_j` over the band's
  part of the line;
- a **spall** removes the contact of the slices it covers while the contact point is on
  it: the integral of `k_j` over the spall's part of the line is taken away;
- a **chipped or missing tooth** ends (pinion tooth) or starts (gear tooth) the contact
  at the roll of its lowered tip: the integrals are cut there.

The mesh stiffness is the healthy TVMS plus, for every faulty pair, the difference
between its stiffness and a healthy pair's over the pair's passage through the mesh.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._custom_types import Scalar
from .._geometry._involute import GearPair, PairGeometry, pair_geometry
from .._geometry._tooth_condition import ToothCondition, ToothConditions
from ._mesh_stiffness import AbstractMeshStiffness, SliceMeshStiffness
from ._slice import StiffnessQuadrature, _gauss_legendre, root_crack_offset, tooth_section
from ._tvms import (
    PathStiffness,
    _direction_factor,
    mesh_stiffness,
    path_stiffness,
)


class _PairPassage(eqx.Module):
    """One faulty tooth pair's stiffness data (transverse direction): the face bands
    (`edges`, m, sorted; band `j` between `edges[j]` and `edges[j + 1]`) with the Chebyshev
    coefficients of their slice-pair stiffness (`values`, N/m^2) and its antiderivative
    (`integrals`, N/m); the roll span of contact `[lo, hi]` (m); the spalls, rows `(roll
    start, roll end, face start, face end)` (m)."""

    edges: Float[Array, " edge"]
    values: Float[Array, "band node"]
    integrals: Float[Array, "band node1"]
    lo: Scalar
    hi: Scalar
    spalls: Float[Array, "spall 4"]


class _Shape(eqx.Module):
    """What every pair of the mesh shares: the healthy slice-pair stiffness and the
    geometry of the contact lines."""

    healthy: PathStiffness
    base_pitch: Scalar
    tan_b: Scalar
    face_width: Scalar
    spur: bool | None = eqx.field(static=True)  # None: not known (a traced geometry)


def _band(shape: _Shape, passage: _PairPassage, j: int) -> PathStiffness:
    h = shape.healthy
    return PathStiffness(passage.values[j], passage.integrals[j], h.start, h.end)


def _span(k: PathStiffness, front, y0, y1, lo, hi, tan_b, spur: bool | None):
    """Stiffness (N/m) of the part `[y0, y1]` of a contact line with front end at roll
    `front`, counting only contact at roll within `[lo, hi]`. `spur`: whether the pair is
    spur (static), or `None` if the geometry is traced (both forms, then a choice)."""
    hi = jnp.maximum(hi, lo)
    y1 = jnp.maximum(y1, y0)
    out = {}
    if spur is not True:
        safe_tan = jnp.where(tan_b < 1e-9, 1.0, tan_b)
        upper = jnp.clip(front - y0 * tan_b, lo, hi)
        lower = jnp.clip(front - y1 * tan_b, lo, hi)
        out[False] = (k.integral(upper) - k.integral(lower)) / safe_tan
    if spur is not False:
        inside = (front >= lo) & (front <= hi)
        out[True] = (y1 - y0) * jnp.where(inside, k(front), 0.0)
    if spur is None:
        return jnp.where(tan_b < 1e-9, out[True], out[False])
    return out[spur]


def _healthy_line(shape: _Shape, front: Array) -> Array:
    """Stiffness (N/m) of a healthy tooth pair's contact line with front end at `front`."""
    h = shape.healthy
    zero = jnp.zeros_like(shape.face_width)
    return _span(h, front, zero, shape.face_width, h.start, h.end, shape.tan_b, shape.spur)


def _passage_stiffness(shape: _Shape, passage: _PairPassage, window: Array) -> Array:
    """Transverse stiffness (N/m) of the faulty pair `window` cycles after it entered
    contact, minus a healthy pair's."""
    h = shape.healthy
    spur = shape.spur
    front = h.start + window * shape.base_pitch
    total = -_healthy_line(shape, front)
    for j in range(passage.values.shape[0]):
        k = _band(shape, passage, j)
        y0, y1 = passage.edges[j], passage.edges[j + 1]
        total = total + _span(k, front, y0, y1, passage.lo, passage.hi, shape.tan_b, spur)
        for s in range(passage.spalls.shape[0]):
            a, b, f0, f1 = (passage.spalls[s, i] for i in range(4))
            lo, hi = jnp.maximum(a, passage.lo), jnp.minimum(b, passage.hi)
            u0, u1 = jnp.maximum(y0, f0), jnp.minimum(y1, f1)
            total = total - _span(k, front, u0, u1, lo, hi, shape.tan_b, spur)
    return total


def _kinks(shape: _Shape, passage: _PairPassage) -> Array:
    """Windows (cycles) at which the pair's difference from a healthy pair may kink or
    jump: where a face edge (of a band or a spall) meets a roll edge (the ends of the path
    and of the contact span, the ends of a spall)."""
    h = shape.healthy
    faces = [passage.edges, jnp.zeros_like(shape.face_width)[None], shape.face_width[None]]
    rolls = [jnp.stack([h.start, h.end, passage.lo, passage.hi])]
    if passage.spalls.shape[0]:
        faces.append(jnp.clip(passage.spalls[:, 2:].reshape(-1), 0.0, shape.face_width))
        rolls.append(passage.spalls[:, :2].reshape(-1))
    e = jnp.concatenate(faces)
    r = jnp.concatenate(rolls)
    return ((r[:, None] + e[None, :] * shape.tan_b - h.start) / shape.base_pitch).reshape(-1)


def _passage_integral(shape: _Shape, passage: _PairPassage, n: int = 16) -> Array:
    """Integral of `_passage_stiffness` over the pair's passage (N/m times cycles), by
    Gauss-Legendre on each smooth piece between its kinks."""
    h = shape.healthy
    length = (h.end - h.start + shape.face_width * shape.tan_b) / shape.base_pitch
    zero = jnp.zeros_like(length)
    ends = jnp.sort(
        jnp.clip(jnp.concatenate([zero[None], length[None], _kinks(shape, passage)]), 0.0, length)
    )
    nodes, weights = (jnp.asarray(v, ends.dtype) for v in _gauss_legendre(n))
    span = ends[1:] - ends[:-1]
    window = (ends[:-1, None] + span[:, None] * nodes[None, :]).reshape(-1)
    values = _passage_stiffness(shape, passage, window)
    return jnp.sum((span[:, None] * weights[None, :]).reshape(-1) * values)


def _check_condition(
    condition: ToothCondition, side: str, index: int, geo: PairGeometry, pair: GearPair
):
    """Refuse a condition that the tooth cannot have (concrete values; traced ones pass)."""
    gg = geo.pinion if side == "pinion" else geo.gear
    name = f"{side}[{index}]"
    values = {
        "h_root": tooth_section(gg).root_half_width,
        "path": geo.path_end - geo.path_start,
        "b": pair.face_width,
        "height": gg.tip_radius - gg.root_radius,
    }
    leaves = [
        condition.crack_depth,
        condition.crack_angle,
        condition.spall_start,
        condition.spall_length,
        condition.spall_face_start,
        condition.spall_width,
        condition.lost_height,
    ] + list(values.values())
    if any(isinstance(v, jax.core.Tracer) for v in leaves):
        return
    v = {k: float(x) for k, x in values.items()}
    reach = float(condition.crack_depth * jnp.sin(condition.crack_angle))
    if reach > v["h_root"]:
        raise ValueError(
            f"{name}.crack_depth: the crack tip would pass the tooth centre line (depth x "
            f"sin(angle) = {reach:.4g} m > half the root thickness {v['h_root']:.4g} m); "
            "cracks beyond the centre line are not modelled"
        )
    spall_end = float(condition.spall_start + condition.spall_length)
    if condition.has_spall and spall_end > v["path"] * (1 + 1e-12):
        raise ValueError(
            f"{name}.spall_start + spall_length = {spall_end:.4g} m lies beyond the path of "
            f"contact ({v['path']:.4g} m long)"
        )
    face_start = float(condition.spall_face_start)
    width = float(condition.spall_width)
    if condition.has_spall and (
        face_start >= v["b"] or (np.isfinite(width) and face_start + width > v["b"] * (1 + 1e-12))
    ):
        raise ValueError(
            f"{name}.spall_face_start + spall_width = {face_start + width:.4g} m lies beyond "
            f"the face width {v['b']:.4g} m"
        )
    lost = float(condition.lost_height)
    if np.isfinite(lost) and lost > v["height"]:
        raise ValueError(
            f"{name}.lost_height = {lost:.4g} m exceeds the tooth height {v['height']:.4g} m "
            "(use ToothCondition.missing() for a tooth broken at the root)"
        )


def _contact_span(
    pair: GearPair, geo: PairGeometry, cp: ToothCondition | None, cg: ToothCondition | None
):
    """Roll span (m) in which the pair can touch: the path, cut by a lowered tip."""
    lo, hi = geo.path_start, geo.path_end
    if cp is not None:
        r = jnp.maximum(geo.pinion.tip_radius - cp.lost_height, 0.0)
        hi = jnp.minimum(hi, jnp.sqrt(jnp.maximum(r**2 - geo.pinion.base_radius**2, 0.0)))
    if cg is not None:
        line = geo.line_of_action
        r = jnp.maximum(geo.gear.tip_radius - cg.lost_height, 0.0)
        lo = jnp.maximum(lo, line - jnp.sqrt(jnp.maximum(r**2 - geo.gear.base_radius**2, 0.0)))
    return lo, hi


def _passage(pair, geo, shape, cp, cg, quadrature) -> _PairPassage:
    b = pair.face_width
    cracked = [c for c in (cp, cg) if c is not None and c.has_crack]
    if cracked:
        edges = jnp.sort(jnp.concatenate([c.face_edges(b) for c in cracked]))
        values, integrals = [], []
        for j in range(edges.shape[0] - 1):
            middle = (edges[j] + edges[j + 1]) / 2
            offsets = []
            for c, gg in ((cp, geo.pinion), (cg, geo.gear)):
                if c is None or not c.has_crack:
                    offsets.append(None)
                else:
                    offsets.append(
                        root_crack_offset(gg, c.crack_depth_at(middle, b), c.crack_angle)
                    )
            k = path_stiffness(
                pair, quadrature=quadrature, geometry=geo, crack_offsets=tuple(offsets)
            )
            values.append(k.coefficients)
            integrals.append(k.integral_coefficients)
        values, integrals = jnp.stack(values), jnp.stack(integrals)
    else:
        edges = jnp.stack([jnp.zeros_like(b), b])
        values = shape.healthy.coefficients[None]
        integrals = shape.healthy.integral_coefficients[None]
    spalls = []
    for c in (cp, cg):
        if c is not None and c.has_spall:
            a = geo.path_start + c.spall_start
            f1 = jnp.minimum(c.spall_face_start + c.spall_width, b)
            spalls.append(jnp.stack([a, a + c.spall_length, c.spall_face_start, f1]))
    spalls = jnp.stack(spalls) if spalls else jnp.zeros((0, 4), b.dtype)
    lo, hi = _contact_span(pair, geo, cp, cg)
    return _PairPassage(edges, values, integrals, lo, hi, spalls)


def _reach(pair: GearPair, quadrature: StiffnessQuadrature) -> int:
    """How many tooth pairs can touch at once, `ceil(eps_alpha + eps_beta) + 1` (static;
    for a traced geometry the bound of the quadrature plus four overlap pitches)."""
    geo = pair_geometry(pair)
    total = (
        geo.contact_ratio
        + pair.face_width * jnp.tan(geo.base_helix_angle) / geo.transverse_base_pitch
    )
    if isinstance(total, jax.core.Tracer):
        return quadrature.max_pairs + 4
    return int(np.ceil(float(total))) + 1


def _check_conditions(pair: GearPair, conditions: ToothConditions, geo=None) -> None:
    geo = pair_geometry(pair) if geo is None else geo
    for side, teeth, conds in (
        ("pinion", conditions.pinion_teeth, conditions.pinion),
        ("gear", conditions.gear_teeth, conditions.gear),
    ):
        for i, c in zip(teeth, conds, strict=True):
            _check_condition(c, side, i, geo, pair)
    conditions.faulty_pairs(pair.pinion.teeth, pair.gear.teeth)  # tooth indices in range


def _spur(pair: GearPair) -> bool | None:
    """Whether the pair is spur (static), `None` for a traced geometry."""
    tan_b = jnp.tan(pair_geometry(pair).base_helix_angle)
    return None if isinstance(tan_b, jax.core.Tracer) else bool(tan_b < 1e-9)


def _passages(
    pair: GearPair, conditions: ToothConditions, quadrature: StiffnessQuadrature, spur=None
):
    geo = pair_geometry(pair)
    tan_b = jnp.tan(geo.base_helix_angle)
    shape = _Shape(
        path_stiffness(pair, quadrature=quadrature, geometry=geo),
        geo.transverse_base_pitch,
        tan_b,
        pair.face_width,
        _spur(pair) if spur is None else spur,
    )
    _check_conditions(pair, conditions, geo)
    pairs = conditions.faulty_pairs(pair.pinion.teeth, pair.gear.teeth)
    passages = tuple(
        _passage(pair, geo, shape, conditions.of("pinion", i), conditions.of("gear", j), quadrature)
        for _, i, j in pairs
    )
    return geo, shape, tuple(n for n, _, _ in pairs), passages


def faulty_mesh_stiffness(
    pair: GearPair,
    conditions: ToothConditions,
    phase: Float[ArrayLike, "*phase"],
    *,
    direction: str = "transverse",
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
) -> Float[Array, "*phase"]:
    """TVMS (N/m) of `pair` with the tooth `conditions`, at mesh `phase` (cycles, any
    shape; it repeats after `conditions.period(z1, z2)` cycles). Healthy teeth give the
    healthy `mesh_stiffness` exactly.

    **Arguments:** as for `mesh_stiffness`, plus `conditions`, a `ToothConditions`.
    """
    phase = jnp.asarray(phase, pair.face_width.dtype)
    healthy = mesh_stiffness(pair, phase, direction=direction, quadrature=quadrature)
    if conditions.is_healthy:
        return healthy
    geo, shape, entries, passages = _passages(pair, conditions, quadrature)
    period = conditions.period(pair.pinion.teeth, pair.gear.teeth)
    change = jnp.zeros_like(phase)
    for n, passage in zip(entries, passages, strict=True):
        change = change + _passage_stiffness(shape, passage, jnp.mod(phase - n, period))
    return healthy + change * _direction_factor(geo, direction)


class FaultyMeshStiffness(AbstractMeshStiffness):
    """The slice TVMS of a pair with faulty teeth, periodic over `cycles` mesh cycles (one
    revolution of the gear with the faulty tooth): the healthy `SliceMeshStiffness` plus
    the exact difference made by each faulty tooth pair during its passage (normal
    direction). Build with `FaultyMeshStiffness.from_pair(pair, conditions)`; every fault
    size is an array, so the model is differentiable in it and a sweep may vary it.
    """

    healthy: SliceMeshStiffness
    shape: _Shape
    passages: tuple[_PairPassage, ...]
    scale: Scalar  # transverse -> normal, over the reference stiffness
    mean_value: Scalar
    conditions: ToothConditions
    tooth_errors: Float[Array, " cycles"] | None  # separation of each pair over the period, m
    entries: tuple[int, ...] = eqx.field(static=True)
    cycles: int = eqx.field(static=True)
    reach: int = eqx.field(static=True)  # contact lines that can touch at once

    @classmethod
    def from_pair(
        cls,
        pair: GearPair,
        conditions: ToothConditions,
        *,
        n_nodes: int = 16,
        quadrature: StiffnessQuadrature = StiffnessQuadrature(),
    ) -> FaultyMeshStiffness:
        """The model of `pair` with `conditions`; `n_nodes` as for `SliceMeshStiffness`.

        **Raises:** `ValueError` naming the tooth and field of a condition the tooth
        cannot have (a crack past the centre line, a spall off the flank, a lost height
        above the tooth's)."""
        if not isinstance(conditions, ToothConditions):
            raise ValueError(f"conditions must be ToothConditions, got {type(conditions).__name__}")
        _check_conditions(pair, conditions)
        conditions = conditions.settled()
        return _faulty_model(
            pair, conditions, n_nodes, quadrature, _reach(pair, quadrature), _spur(pair)
        )

    @property
    def mean(self) -> Array:
        return self.mean_value

    def evaluate(self, phase, cos_sin):
        k = self.healthy.evaluate(phase, cos_sin)
        for n, passage in zip(self.entries, self.passages, strict=True):
            window = jnp.mod(phase - n, self.cycles)
            k = k + self.scale * _passage_stiffness(self.shape, passage, window)
        return k

    @property
    def has_error(self) -> bool:
        return self.tooth_errors is not None

    def error(self, phase):
        """The load-shared mesh error (m) of the teeth's pitch errors: the separations
        `e_n` of the pairs in contact weighted by their stiffness, `sum k_n e_n / sum k_n`
        (the transmission error of pairs that all stay loaded). The weights are the healthy
        pair stiffnesses."""
        if self.tooth_errors is None:
            return jnp.zeros_like(phase)
        h = self.shape.healthy
        whole = jnp.floor(phase)
        num = jnp.zeros_like(phase)
        den = jnp.zeros_like(phase)
        for j in range(self.reach):
            front = h.start + (phase - whole + j) * self.shape.base_pitch
            k = _healthy_line(self.shape, front)
            n = jnp.mod(whole - j, self.cycles).astype(jnp.int32)
            if self.tooth_errors.ndim == 1:
                e = self.tooth_errors[n]
            else:  # a table per lane along the trailing axes
                e = jnp.take_along_axis(self.tooth_errors, n[None], axis=0)[0]
            num = num + k * e
            den = den + k
        return num / den

    def divided(self, reference):
        return eqx.tree_at(
            lambda m: (m.healthy, m.scale, m.mean_value),
            self,
            (self.healthy.divided(reference), self.scale / reference, self.mean_value / reference),
        )

    def _fault_kinks(self) -> Array:
        kinks = [
            n + _kinks(self.shape, p) for n, p in zip(self.entries, self.passages, strict=True)
        ]
        return jnp.mod(jnp.concatenate(kinks), self.cycles)

    def jump_phases(self):
        healthy = self.healthy.jump_phases()
        cycle = jnp.arange(self.cycles, dtype=healthy.dtype)
        cycle = jnp.reshape(cycle, cycle.shape + (1,) * (healthy.ndim))
        every = (cycle + healthy[None]).reshape((-1,) + healthy.shape[1:])
        if not self.entries:
            return every
        return jnp.concatenate([every, self._fault_kinks()])

    def next_jump_phase(self, phase):
        healthy = self.healthy.next_jump_phase(phase)
        if not self.entries:
            return healthy
        faults = self._fault_kinks()
        ahead = self.cycles * (jnp.floor((phase[None] - faults + 1e-9) / self.cycles) + 1)
        return jnp.minimum(healthy, jnp.min(ahead + faults, 0))

    def rebuilt(self, pair):
        return FaultyMeshStiffness.from_pair(
            pair, self.conditions, n_nodes=self.healthy.coefficients.shape[1]
        )


@eqx.filter_jit
def _faulty_model(pair, conditions, n_nodes, quadrature, reach, spur) -> FaultyMeshStiffness:
    healthy = SliceMeshStiffness.from_pair(pair, n_nodes=n_nodes)
    geo, shape, entries, passages = _passages(pair, conditions, quadrature, spur)
    period = conditions.period(pair.pinion.teeth, pair.gear.teeth)
    scale = _direction_factor(geo, "normal")
    change = sum((_passage_integral(shape, p) for p in passages), jnp.zeros_like(scale))
    mean = healthy.mean + scale * change / period
    errors = None
    if conditions.has_pitch_errors:
        errors = conditions.pair_errors(pair.pinion.teeth, pair.gear.teeth)
    return FaultyMeshStiffness(
        healthy, shape, passages, scale, mean, conditions, errors, entries, period, reach
    )
