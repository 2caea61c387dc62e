"""The condition of individual teeth: root cracks, spalls, chipped or missing teeth.

A `ToothCondition` describes one tooth; `ToothConditions` says which teeth of the pinion
and of the gear carry one (the others are healthy). The mesh-stiffness functions of
`_faulty_tvms.py` turn them into the stiffness of each tooth pair, slice by slice.

Positions and sizes are in metres:

- the crack depth `q` is measured along the crack, which starts on the loaded flank at the
  root circle and runs into the tooth at `crack_angle` to the tooth centre line; its tip
  lies `h_root - q sin(crack_angle)` from the centre line (`h_root` the half thickness at
  the root circle). Across the face it covers `[0, crack_extent]` from the front face
  (the face where a tooth pair enters contact), with a front that is straight (the same
  depth everywhere) or runs out linearly or parabolically to zero depth at
  `crack_extent`;
- a spall is a rectangle on the flank: `spall_start` and `spall_length` along the path of
  contact (roll distance along the transverse line of action, from the start of active
  contact), `spall_face_start` and `spall_width` across the face from the front face;
- `lost_height` is the height lost at the tip (radially), for a chipped or broken tooth;
  a tooth that has lost its whole working height never makes contact (a missing tooth).
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._custom_types import Scalar


CrackFront = Literal["straight", "linear", "parabolic"]
_FRONTS = ("straight", "linear", "parabolic")


def _concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


class ToothCondition(eqx.Module):
    """The condition of one tooth (all lengths in m, angles in rad; see the module text
    for where each is measured from). The defaults are a healthy tooth.

    **Arguments:**

    - `crack_depth`: root-crack depth along the crack at the front face (0: no crack).
    - `crack_angle`: angle between the crack and the tooth centre line (default 45 deg).
    - `crack_extent`: how far the crack reaches across the face from the front face
      (`inf`: the whole face).
    - `crack_front`: `"straight"` (uniform depth over the extent), `"linear"` or
      `"parabolic"` (`q(y) = q0 (1 - y/extent)` or `q0 sqrt(1 - y/extent)`) (static).
    - `crack_slices`: face slices the cracked extent is divided into, each with the depth
      at its middle (static; 1 is exact for a straight front).
    - `spall_start`, `spall_length`: the spall's span along the path of contact.
    - `spall_face_start`, `spall_width`: its span across the face (`inf`: to the back face).
    - `lost_height`: height lost at the tip (0: none).
    - `pitch_error`: the flank's offset from its nominal place along the line of action
      (m; positive: away from the mate, a separation the load must close first), as from
      a measured pitch-deviation list. It enters the mesh error (`FaultyMeshStiffness`).
    """

    crack_depth: Scalar = eqx.field(converter=jnp.asarray, default=0.0)
    crack_angle: Scalar = eqx.field(converter=jnp.asarray, default=np.pi / 4)
    crack_extent: Scalar = eqx.field(converter=jnp.asarray, default=np.inf)
    spall_start: Scalar = eqx.field(converter=jnp.asarray, default=0.0)
    spall_length: Scalar = eqx.field(converter=jnp.asarray, default=0.0)
    spall_face_start: Scalar = eqx.field(converter=jnp.asarray, default=0.0)
    spall_width: Scalar = eqx.field(converter=jnp.asarray, default=np.inf)
    lost_height: Scalar = eqx.field(converter=jnp.asarray, default=0.0)
    pitch_error: Scalar = eqx.field(converter=jnp.asarray, default=0.0)
    crack_front: CrackFront = eqx.field(static=True, default="straight")
    crack_slices: int = eqx.field(static=True, default=1)
    # (crack, spall, lost height, pitch error) present, fixed while the values are concrete
    # (`settled`), so that a compiled function sees the structure rather than tracers
    structure: tuple[bool, bool, bool, bool] | None = eqx.field(static=True, default=None)

    def __check_init__(self):
        if self.crack_front not in _FRONTS:
            raise ValueError(f"crack_front must be one of {_FRONTS}, got {self.crack_front!r}")
        if not isinstance(self.crack_slices, int) or self.crack_slices < 1:
            raise ValueError(f"crack_slices must be a positive integer, got {self.crack_slices!r}")
        checks = {
            "crack_depth": (self.crack_depth, lambda x: x >= 0, ">= 0 (m)"),
            "crack_angle": (
                self.crack_angle,
                lambda x: (x > 0) & (x <= np.pi / 2),
                "in (0, pi/2] rad",
            ),
            "crack_extent": (self.crack_extent, lambda x: x > 0, "> 0 (m)"),
            "spall_start": (self.spall_start, lambda x: x >= 0, ">= 0 (m)"),
            "spall_length": (self.spall_length, lambda x: x >= 0, ">= 0 (m)"),
            "spall_face_start": (self.spall_face_start, lambda x: x >= 0, ">= 0 (m)"),
            "spall_width": (self.spall_width, lambda x: x >= 0, ">= 0 (m)"),
            "lost_height": (self.lost_height, lambda x: x >= 0, ">= 0 (m)"),
            "pitch_error": (self.pitch_error, np.isfinite, "finite (m)"),
        }
        for name, (value, ok, text) in checks.items():
            if _concrete(value):
                v = np.asarray(value)
                if np.any(np.isnan(v)) or not np.all(ok(v)):
                    raise ValueError(f"{name} must be {text}, got {v}")

    @classmethod
    def missing(cls) -> ToothCondition:
        """A tooth broken off at the root: it never makes contact."""
        return cls(lost_height=np.inf)

    def _present(self) -> tuple[bool, bool, bool, bool]:
        if self.structure is not None:
            return self.structure

        def nonzero(x):  # a traced value counts as present
            return not _concrete(x) or bool(np.any(np.asarray(x) != 0))

        return (
            nonzero(self.crack_depth),
            nonzero(self.spall_length),
            nonzero(self.lost_height),
            nonzero(self.pitch_error),
        )

    def settled(self) -> ToothCondition:
        """This condition with its structure (which faults it has) fixed from its present
        values, for use inside a compiled function."""
        return dataclasses.replace(self, structure=self._present())

    @property
    def has_crack(self) -> bool:
        """Whether the crack is part of the model (static: a traced depth counts as one)."""
        return self._present()[0]

    @property
    def has_spall(self) -> bool:
        """Whether a spall is part of the model (static, as `has_crack`)."""
        return self._present()[1]

    @property
    def has_pitch_error(self) -> bool:
        """Whether a pitch error is part of the model (static, as `has_crack`)."""
        return self._present()[3]

    @property
    def changes_stiffness(self) -> bool:
        """Whether the condition changes the tooth's stiffness (a crack, a spall or a lost
        height; static, as `has_crack`)."""
        crack, spall, lost, _ = self._present()
        return crack or spall or lost

    def crack_depth_at(self, y: Array, face_width: Array) -> Array:
        """Crack depth (m) at face position `y` (m from the front face), piecewise constant
        over the `crack_slices` slices of the cracked extent."""
        extent = jnp.minimum(self.crack_extent, face_width)
        n = self.crack_slices
        index = jnp.clip(jnp.floor(y / extent * n), 0, n - 1)
        middle = (index + 0.5) / n  # fraction of the extent at the slice's middle
        if self.crack_front == "straight":
            shape = jnp.ones_like(middle)
        elif self.crack_front == "linear":
            shape = 1 - middle
        else:
            shape = jnp.sqrt(1 - middle)
        return jnp.where(y < extent, self.crack_depth * shape, 0.0)

    def face_edges(self, face_width: Array) -> Array:
        """Face positions (m) where this tooth's stiffness changes across the face: the
        front and back faces and the edges of the crack's slices, `(crack_slices + 2,)`
        (a healthy or uncracked tooth: the front and back faces, `(2,)`)."""
        b = jnp.asarray(face_width)
        if not self.has_crack:
            return jnp.stack([jnp.zeros_like(b), b])
        extent = jnp.minimum(self.crack_extent, b)
        fractions = jnp.arange(self.crack_slices + 1, dtype=b.dtype) / self.crack_slices
        return jnp.concatenate([fractions * extent, b[None]])


class ToothConditions(eqx.Module):
    """Which teeth of a pair are not healthy: `pinion` and `gear` map a tooth index
    (`0 .. teeth - 1`; tooth 0 of both gears enters contact at mesh phase 0, tooth `n`
    of each at phase `n`) to its `ToothCondition`.

    The mesh stiffness then repeats once per revolution of the gear with a faulty tooth
    (its tooth count in mesh cycles), or once per hunting period (the least common
    multiple of the tooth counts) if both gears have one.
    """

    pinion_teeth: tuple[int, ...] = eqx.field(static=True)
    gear_teeth: tuple[int, ...] = eqx.field(static=True)
    pinion: tuple[ToothCondition, ...]
    gear: tuple[ToothCondition, ...]

    def __init__(
        self,
        pinion: dict[int, ToothCondition] | None = None,
        gear: dict[int, ToothCondition] | None = None,
    ):
        pinion, gear = dict(pinion or {}), dict(gear or {})
        for side, table in (("pinion", pinion), ("gear", gear)):
            for index, condition in table.items():
                if not isinstance(index, (int, np.integer)) or index < 0:
                    raise ValueError(f"{side} tooth index must be an integer >= 0, got {index!r}")
                if not isinstance(condition, ToothCondition):
                    raise ValueError(
                        f"{side}[{index}] must be a ToothCondition, got {type(condition).__name__}"
                    )
        self.pinion_teeth = tuple(sorted(int(i) for i in pinion))
        self.gear_teeth = tuple(sorted(int(i) for i in gear))
        self.pinion = tuple(pinion[i] for i in self.pinion_teeth)
        self.gear = tuple(gear[i] for i in self.gear_teeth)

    def settled(self) -> ToothConditions:
        """These conditions with the structure of each fixed (`ToothCondition.settled`)."""
        return ToothConditions(
            dict(zip(self.pinion_teeth, (c.settled() for c in self.pinion), strict=True)),
            dict(zip(self.gear_teeth, (c.settled() for c in self.gear), strict=True)),
        )

    @property
    def is_healthy(self) -> bool:
        return not (self.pinion_teeth or self.gear_teeth)

    def of(self, side: str, index: int) -> ToothCondition | None:
        """The condition of tooth `index` of `side` (`"pinion"` or `"gear"`), `None` if
        healthy."""
        teeth = self.pinion_teeth if side == "pinion" else self.gear_teeth
        conditions = self.pinion if side == "pinion" else self.gear
        return conditions[teeth.index(index)] if index in teeth else None

    def period(self, pinion_teeth: int, gear_teeth: int) -> int:
        """Period of the mesh stiffness in mesh cycles (static)."""
        if self.pinion_teeth and self.gear_teeth:
            return int(np.lcm(pinion_teeth, gear_teeth))
        if self.pinion_teeth:
            return pinion_teeth
        if self.gear_teeth:
            return gear_teeth
        return 1

    @property
    def has_pitch_errors(self) -> bool:
        return any(c.has_pitch_error for c in self.pinion + self.gear)

    def pair_errors(self, pinion_teeth: int, gear_teeth: int) -> Array:
        """The separation (m) of each tooth pair over one period, `(period,)`: the pitch
        errors of its pinion tooth and its gear tooth, added."""
        period = self.period(pinion_teeth, gear_teeth)
        n = np.arange(period)
        dtype = jnp.result_type(*(c.pitch_error for c in self.pinion + self.gear))
        out = jnp.zeros((period,), dtype)
        for teeth, conditions, z in (
            (self.pinion_teeth, self.pinion, pinion_teeth),
            (self.gear_teeth, self.gear, gear_teeth),
        ):
            for i, c in zip(teeth, conditions, strict=True):
                out = out + jnp.where(jnp.asarray(n % z == i), c.pitch_error, 0.0)
        return out

    def faulty_pairs(self, pinion_teeth: int, gear_teeth: int) -> tuple[tuple[int, int, int], ...]:
        """The tooth pairs whose stiffness a faulty tooth changes within one period, as
        `(entry cycle, pinion tooth, gear tooth)`: the pair that enters contact at phase `n`
        is pinion tooth `n mod z1` and gear tooth `n mod z2`."""
        for side, teeth, z in (
            ("pinion", self.pinion_teeth, pinion_teeth),
            ("gear", self.gear_teeth, gear_teeth),
        ):
            if teeth and teeth[-1] >= z:
                raise ValueError(
                    f"{side} tooth index {teeth[-1]} is out of range: the {side} has {z} teeth"
                )
        period = self.period(pinion_teeth, gear_teeth)
        stiff_p = {
            i for i, c in zip(self.pinion_teeth, self.pinion, strict=True) if c.changes_stiffness
        }
        stiff_g = {
            i for i, c in zip(self.gear_teeth, self.gear, strict=True) if c.changes_stiffness
        }
        return tuple(
            (n, n % pinion_teeth, n % gear_teeth)
            for n in range(period)
            if n % pinion_teeth in stiff_p or n % gear_teeth in stiff_g
        )
