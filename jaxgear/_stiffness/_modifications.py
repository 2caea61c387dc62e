"""Tooth modifications: tip and root relief of the profile and lead crowning, and the
separation they open between two mating slices before those touch
(docs/transmission_error.md).

Every amount is a distance along the transverse line of action (the base tangent in the
transverse plane, where profile and helix deviations are measured), the direction of the
slice stiffness; `direction="normal"` turns a separation into the normal to the flanks in
the plane of action (times `cos(beta_b)`), the direction of the dynamic model's mesh
deflection. A slice pair at roll `xi` on the path of contact and axial position `y` across
the face (from the front face) touches once the approach exceeds `separation(...)`: the sum
of the two gears' modifications at that point.

Roll `xi` runs from `path_start` (the gear's tip meets the pinion's lowest active point) to
`path_end` (the pinion's tip meets the gear's lowest active point). So the pinion's tip
relief acts near `path_end` and its root relief near `path_start`; the gear's tip relief
near `path_start` and its root relief near `path_end`. A relief of amount `C` and length `L`
(along the path, from the end it starts at) opens `C ((xi - onset) / L)^p` past its onset,
`p = 1` (linear) or `2` (parabolic); lead crowning of amount `C_b` opens `C_b (2 y / b - 1)^2`
(zero at mid-face, `C_b` at both faces). Each term is convex in `(xi, y)`, and so is their sum.
"""

from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._geometry._involute import GearPair, PairGeometry, _as_array, _is_concrete, pair_geometry
from .._parameters import AMOUNTS, LENGTHS, MODIFICATIONS
from ._tvms import Direction


_EXPONENTS = ("tip_relief_exponent", "root_relief_exponent")
MODIFICATION_KEYS = tuple(key for key, p in MODIFICATIONS.items() if p.kind == "float")
"""A mesh's modification values by side, as train files and parameter paths name them
(`pinion_tip_relief`, `gear_crowning`, ...; m)."""


class ToothModification(eqx.Module):
    """Profile relief and lead crowning of the teeth of one gear, SI.

    **Arguments:**

    - `tip_relief`: amount `C_a` removed at the tip, m (`>= 0`), along the transverse line
      of action.
    - `tip_relief_length`: `L_a`, m along the path of contact from the tip's end of the path
      (`>= 0`, positive where `tip_relief > 0`, at most the length of the path).
    - `tip_relief_exponent`: `1` linear, `2` parabolic (static).
    - `root_relief`, `root_relief_length`, `root_relief_exponent`: the same at the lowest
      active point of the flank.
    - `crowning`: lead crowning `C_b`, m (`>= 0`), removed at both faces, parabolic across
      the face width, zero at mid-face.

    The default is the unmodified tooth, whose separation is exactly zero.

    **Raises:** `ValueError` naming the field for a negative amount or length, a relief with
    an amount but no length, or an exponent other than 1 or 2 (concrete values; the length
    against the path of contact is checked where the pair is known, see `separation`).
    """

    tip_relief: Array = eqx.field(converter=_as_array, default=0.0)
    tip_relief_length: Array = eqx.field(converter=_as_array, default=0.0)
    root_relief: Array = eqx.field(converter=_as_array, default=0.0)
    root_relief_length: Array = eqx.field(converter=_as_array, default=0.0)
    crowning: Array = eqx.field(converter=_as_array, default=0.0)
    tip_relief_exponent: int = eqx.field(static=True, default=1)
    root_relief_exponent: int = eqx.field(static=True, default=1)

    def __check_init__(self):
        for name in _EXPONENTS:
            value = getattr(self, name)
            if isinstance(value, bool) or value not in (1, 2):
                raise ValueError(f"{name} must be 1 (linear) or 2 (parabolic), got {value!r}")
        for name in (*AMOUNTS, *LENGTHS):
            value = getattr(self, name)
            if _is_concrete(value):
                MODIFICATIONS[f"pinion_{name}"].check(value, name)
        for amount, length in (("tip_relief", LENGTHS[0]), ("root_relief", LENGTHS[1])):
            c, ell = getattr(self, amount), getattr(self, length)
            if _is_concrete(c, ell) and np.any((np.asarray(c) > 0) & ~(np.asarray(ell) > 0)):
                raise ValueError(f"{length} must be positive where {amount} > 0, got {ell} m")


class PairModification(eqx.Module):
    """The modifications of both gears of a pair: `pinion` and `gear`, each a
    `ToothModification` (default unmodified)."""

    pinion: ToothModification = eqx.field(default_factory=ToothModification)
    gear: ToothModification = eqx.field(default_factory=ToothModification)


class _Relief(NamedTuple):
    """One profile relief on the path: `amount * max(side * (xi - onset) / length, 0)^exponent`,
    `side = +1` for a relief at `path_end`, `-1` at `path_start`."""

    name: str
    amount: Array
    onset: Array
    length: Array
    side: int
    exponent: int

    def signed(self, roll: Array) -> Array:
        """`side * (roll - onset) / length`, positive inside the relief (any `roll`)."""
        length = jnp.where(self.length > 0, self.length, 1.0)
        return self.side * (roll - self.onset) / length

    def __call__(self, roll: Array) -> Array:
        return self.amount * jnp.maximum(self.signed(roll), 0.0) ** self.exponent


def profile_reliefs(pinion: ToothModification, gear: ToothModification, geo: PairGeometry):
    """The four profile reliefs of a pair on the path of contact (a tuple of `_Relief`):
    pinion tip and gear root at `path_end`, pinion root and gear tip at `path_start`."""
    start, end = geo.path_start, geo.path_end
    out = []
    for name, m, tip_side in (("pinion", pinion, 1), ("gear", gear, -1)):
        for part, side in (("tip", tip_side), ("root", -tip_side)):
            length = getattr(m, f"{part}_relief_length")
            onset = end - length if side > 0 else start + length
            amount = getattr(m, f"{part}_relief")
            exponent = getattr(m, f"{part}_relief_exponent")
            out.append(_Relief(f"{name}.{part}_relief", amount, onset, length, side, exponent))
    return tuple(out)


def check_modification(
    pinion: ToothModification, gear: ToothModification, geometry: PairGeometry
) -> tuple[ToothModification, ToothModification]:
    """Refuse a relief longer than the path of contact: `ValueError` naming the field when
    the values are concrete, else `eqx.error_if` (under `jit`). Returns the modifications
    (with the runtime check attached)."""
    path = geometry.path_end - geometry.path_start
    checked = []
    for name, m in (("pinion", pinion), ("gear", gear)):
        for part in ("tip", "root"):
            field = f"{part}_relief_length"
            length = getattr(m, field)
            if _is_concrete(length, path):
                if np.any(np.asarray(length) > np.asarray(path)):
                    raise ValueError(
                        f"{name}.{field} = {np.asarray(length)} m is longer than the path of "
                        f"contact, {np.asarray(path):.6g} m"
                    )
            else:
                length = eqx.error_if(
                    length, length > path, f"{name}.{field} is longer than the path of contact"
                )
                m = eqx.tree_at(lambda t, f=field: getattr(t, f), m, length)
        checked.append(m)
    return checked[0], checked[1]


def crowning_total(pinion: ToothModification, gear: ToothModification) -> Array:
    """Total lead crowning of the pair, `C_b1 + C_b2` (m)."""
    return pinion.crowning + gear.crowning


def separation(
    pinion: ToothModification,
    gear: ToothModification,
    pair: GearPair,
    roll: Float[ArrayLike, "*shape"],
    y: Float[ArrayLike, "*shape"],
    *,
    geometry: PairGeometry | None = None,
    direction: Direction = "transverse",
) -> Float[Array, "*shape"]:
    """Separation (m) that the modifications open between the slices of pinion and gear
    meeting at roll `roll` and axial position `y`: the approach they need before they touch.

    A pure function of one point, for any consumer of slice contact (the static
    transmission error here, a per-slice dynamic mesh force with one dead zone per slice).

    **Arguments:**

    - `pinion`, `gear`: the `ToothModification` of each gear.
    - `pair`: the `GearPair` (its path of contact and face width).
    - `roll`: roll distance along the transverse line of action, m, on
      `[path_start, path_end]` (see `pair_geometry`).
    - `y`: axial position from the front face, m, on `[0, face_width]`; broadcast with
      `roll`.
    - `geometry`: `pair_geometry(pair)`, if already computed.
    - `direction`: `"transverse"` (along the transverse line of action, as the amounts) or
      `"normal"` (normal to the flanks, times `cos(beta_b)`).

    **Returns:** the separation, `>= 0`, shape of `roll` and `y` broadcast; exactly zero for
    unmodified teeth.

    **Raises:** `ValueError` naming the field for a relief longer than the path of contact.
    """
    geo = pair_geometry(pair) if geometry is None else geometry
    pinion, gear = check_modification(pinion, gear, geo)
    dtype = geo.path_start.dtype
    roll, y = jnp.asarray(roll, dtype), jnp.asarray(y, dtype)
    b = pair.face_width
    total = crowning_total(pinion, gear) * (2 * y / b - 1) ** 2
    for relief in profile_reliefs(pinion, gear, geo):
        total = total + relief(roll)
    if direction == "normal":
        return total * jnp.cos(geo.base_helix_angle)
    if direction != "transverse":
        raise ValueError(f"direction must be 'transverse' or 'normal', got {direction!r}")
    return total
