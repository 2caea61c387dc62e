"""Parameters of a `GearTrain` by path, for sweeps: `speed`, `torque`,
`meshes[1].backlash`, `meshes[0].helix_angle`, `meshes[0].error_amplitudes[0]`,
`gears.p1.inertia` (or `bodies[0].inertia`), `gears.g2.bearing_stiffness[0]`,
`shafts[0].torsional_stiffness`, `meshes[0].pinion_tip_relief` (a mesh with modified
teeth): the same paths as `--set` in train files.

A pair field of a mesh (`normal_module`, `normal_pressure_angle`, `helix_angle`,
`face_width`) or a tooth field of a gear (`bore_radius`, the rack coefficients, the
material) changes the geometry: the stiffness of each mesh it touches is rebuilt from the
new pair when its model derives from the pair (`AbstractMeshStiffness.rebuilt`), and a
user's table or constant is kept.
"""

from __future__ import annotations

import dataclasses
import re

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._geometry._involute import check_rebuilt, init_fields
from .._parameters import GEAR, GROUPS, PAIR
from .._stiffness._modifications import MODIFICATION_KEYS, ToothModification
from .._stiffness._modified_mesh import ModifiedMeshStiffness
from ._contact import SmoothDeadZone
from ._pair_parameters import field_value
from ._train import GearTrain


# path field -> attribute on the part; units and bounds in the registry (`jaxgear._parameters`)
_TOP = {"speed": "speed", "torque": "torque"}
_MESH = {
    "backlash": "backlash",
    "mesh_damping_ratio": "damping_ratio",
    "damping_ratio": "damping_ratio",  # the mesh's own name of it
    "error_mean": "error_mean",
    "error_amplitudes": "error_amplitudes",
    "error_phases": "error_phases",
    "phase": "phase",
    "smoothing_width": "contact.width",
}
_MODIFICATION = {  # a mesh's tooth modifications, when its stiffness is modified
    key: f"stiffness.modification.{key.partition('_')[0]}.{key.partition('_')[2]}"
    for key in MODIFICATION_KEYS
}
_PAIR = tuple(PAIR)
_BODY = ("mass", "inertia", "bearing_stiffness", "bearing_damping_ratio")
_TOOTH = tuple(name for name, p in GEAR.items() if p.stiffness and p.kind != "int")
_SHAFT = ("torsional_stiffness", "damping_ratio")


def _unit(group: str, field: str) -> str:
    if field == "damping_ratio" and group == "mesh":
        field = "mesh_damping_ratio"
    return GROUPS[group][field].unit


_PATTERN = re.compile(
    r"^\s*(?:(gears)\.(\w+)\.|(meshes|bodies|shafts)\[(\d+)\]\.)?(\w+)\s*(?:\[\s*(\d+)\s*\])?\s*$"
)


def train_parameter_names(train: GearTrain) -> list[str]:
    """Examples of every kind of path a sweep of `train` accepts."""
    names = list(_TOP)
    for k in range(len(train.meshes)):
        names += [f"meshes[{k}].{f}" for f in (*_MESH, *_PAIR) if f != "damping_ratio"]
        if isinstance(train.meshes[k].stiffness, ModifiedMeshStiffness):
            names += [f"meshes[{k}].{f}" for f in _MODIFICATION]
    for name in train.body_names():
        names += [f"gears.{name}.{f}" for f in (*_BODY, *_TOOTH)]
    for k in range(len(train.shafts)):
        names += [f"shafts[{k}].{f}" for f in _SHAFT]
    return names


@dataclasses.dataclass(frozen=True)
class TrainParameter:
    """A parsed path: the part (`"train"`, `"mesh"`, `"body"`, `"shaft"`) and its index,
    the attribute, an entry index for a vector field, and the meshes whose stiffness is
    rebuilt when it changes."""

    name: str
    part: str
    number: int
    attribute: str
    index: int | None
    unit: str
    rebuild: tuple[int, ...]

    def _where(self, train: GearTrain):
        attribute = self.attribute

        def where(t):
            if self.part == "train":
                owner = t
            elif self.part == "mesh":
                owner = t.meshes[self.number]
            elif self.part == "body":
                owner = t.bodies[self.number]
            elif self.part == "shaft":
                owner = t.shafts[self.number]
            else:  # a tooth field: the gear in the pair of the body's mesh
                mesh, side = _tooth_owner(t, self.number)
                owner = getattr(t.meshes[mesh].pair, side)
            for name in attribute.split("."):
                owner = getattr(owner, name)
            return owner

        return where

    def value(self, train: GearTrain) -> Array:
        """The parameter's current value on `train`."""
        old = self._where(train)(train)
        return old if self.index is None else jnp.asarray(old)[self.index]

    def set(self, train: GearTrain, value: Array) -> GearTrain:
        where = self._where(train)
        train = eqx.tree_at(where, train, field_value(where(train), value, self.index))
        for k in self.rebuild:
            mesh = train.meshes[k]
            train = eqx.tree_at(
                lambda t, k=k: t.meshes[k].stiffness, train, mesh.stiffness.rebuilt(mesh.pair)
            )
        return train

    def check(self, train: GearTrain, value: float) -> None:
        """Host-side checks of `train` with this parameter at `value` (the parts' own
        checks, and the geometry's when it changes). **Raises:** `ValueError`."""
        changed = self.set(train, jnp.asarray(value)) if not self.rebuild else None
        if self.attribute.startswith("stiffness.modification."):
            # the modification's own checks, then against the path of contact (rebuilt)
            t = dataclasses.replace(self, rebuild=()).set(train, jnp.asarray(value))
            side = t.meshes[self.number].stiffness.modification
            for part in (side.pinion, side.gear):
                ToothModification(**init_fields(part))
            changed = self.set(train, jnp.asarray(value))
        elif self.rebuild:  # rebuild the pair from its fields, which runs its checks
            t = dataclasses.replace(self, rebuild=()).set(train, jnp.asarray(value))
            for k in self.rebuild:
                check_rebuilt(t.meshes[k].pair)
            changed = t
        changed.check_values()


def _tooth_owner(train: GearTrain, body: int) -> tuple[int, str]:
    for k, m in enumerate(train.meshes):
        if m.driver == body:
            return k, "pinion"
        if m.driven == body:
            return k, "gear"
    raise ValueError(f"body {train.body_names()[body]} takes part in no mesh: it has no teeth")


def parse_train_parameter(train: GearTrain, name: str) -> TrainParameter:
    """Check and parse a parameter path against `train`.

    **Raises:** `ValueError` naming an unknown path, part, field or a bad index."""
    match = _PATTERN.match(name)
    examples = ", ".join(train_parameter_names(train)[:8])
    if match is None:
        raise ValueError(f"parameter {name!r}: not a path; for example {examples}, ...")
    gears, gear_name, group, number, field, index = match.groups()
    index = None if index is None else int(index)
    names = train.body_names()
    if gears or group == "bodies":
        if gears:
            if gear_name not in names:
                raise ValueError(
                    f"parameter {name!r}: no gear {gear_name!r}; gears: {', '.join(names)}"
                )
            body = names.index(gear_name)
        else:
            body = int(number)
            if body >= train.n_bodies:
                raise ValueError(f"parameter {name!r}: the train has {train.n_bodies} bodies")
        if field in _BODY:
            unit = _unit("body", field)
            p = TrainParameter(name.strip(), "body", body, field, index, unit, ())
        elif field in _TOOTH:
            mesh, _ = _tooth_owner(train, body)
            unit = _unit("gear", field)
            p = TrainParameter(name.strip(), "tooth", body, field, index, unit, (mesh,))
        else:
            raise ValueError(
                f"parameter {name!r}: unknown field of a gear; fields: "
                f"{', '.join([*_BODY, *_TOOTH])}"
            )
    elif group == "meshes":
        k = int(number)
        if k >= len(train.meshes):
            raise ValueError(f"parameter {name!r}: the train has {len(train.meshes)} meshes")
        if field in _MESH:
            attribute, unit = _MESH[field], _unit("mesh", field)
            if attribute == "contact.width" and not isinstance(
                train.meshes[k].contact, SmoothDeadZone
            ):
                raise ValueError(f"parameter {name!r}: mesh {k} has an exact dead zone")
            p = TrainParameter(name.strip(), "mesh", k, attribute, index, unit, ())
        elif field in _PAIR:
            unit = _unit("pair", field)
            p = TrainParameter(name.strip(), "mesh", k, f"pair.{field}", index, unit, (k,))
        elif field in _MODIFICATION:
            if not isinstance(train.meshes[k].stiffness, ModifiedMeshStiffness):
                raise ValueError(
                    f"parameter {name!r}: mesh {k} has unmodified teeth; give it a "
                    f"modification (e.g. {field} = 0 in its [[meshes]] table)"
                )
            unit = _unit("mesh", field)
            p = TrainParameter(name.strip(), "mesh", k, _MODIFICATION[field], index, unit, (k,))
        else:
            raise ValueError(
                f"parameter {name!r}: unknown field of a mesh; fields: "
                f"{', '.join([*_MESH, *_PAIR, *_MODIFICATION])}"
            )
    elif group == "shafts":
        k = int(number)
        if k >= len(train.shafts):
            raise ValueError(f"parameter {name!r}: the train has {len(train.shafts)} shafts")
        if field not in _SHAFT:
            raise ValueError(
                f"parameter {name!r}: unknown field of a shaft; fields: {', '.join(_SHAFT)}"
            )
        p = TrainParameter(name.strip(), "shaft", k, field, index, _unit("shaft", field), ())
    elif field in _TOP:
        unit = _unit("train", field)
        p = TrainParameter(name.strip(), "train", 0, _TOP[field], index, unit, ())
    else:
        raise ValueError(f"unknown parameter {name!r}; for example {examples}, ...")
    value = p._where(train)(train)
    shape = np.shape(value)
    if index is None and len(shape) > 0 and field != "bearing_damping_ratio":
        raise ValueError(
            f"parameter {name!r} has {int(np.prod(shape))} entries; sweep one, e.g. {name}[0]"
        )
    if index is not None and not (len(shape) == 1 and index < shape[0]):
        raise ValueError(f"parameter {name!r}: index out of range (the field has shape {shape})")
    return p
