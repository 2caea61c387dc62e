"""Gear trains described in TOML files, with path overrides.

A train file has top-level operating keys, a `[gears.NAME]` table per body and arrays of
tables `[[meshes]]` and `[[shafts]]` that name the bodies they join:

    speed = 12000.0                 # input speed, rpm
    torque = 150.0                  # input torque, N m
    [gears.p1]                      # a body: its teeth and rack, material, mass, bearings
    teeth = 21
    ...
    [[meshes]]                      # stage 1: p1 drives g1
    driver = "p1"
    driven = "g1"
    normal_module = 1.6e-3
    ...
    [[shafts]]
    a = "g1"
    b = "p2"
    torsional_stiffness = 2.8e5     # N m/rad

Overrides address a value by its path: `speed=9000`, `gears.p1.inertia=1e-4`,
`meshes[1].backlash=2e-5`, `shafts[0].torsional_stiffness=3e5`. A mesh with modified teeth
names them by side: `pinion_tip_relief`, `pinion_tip_relief_length`, `gear_root_relief`,
`pinion_crowning`, ... (m; `*_relief_exponent` 1 linear or 2 parabolic); its stiffness is
then the slice model with the gaps the load must close (`ModifiedMeshStiffness`). As in
pair files, an angle takes the suffix `_deg` on its key or `deg` on its value. Unknown keys
and bad values raise `ValueError` naming the path.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any


if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .._dynamics._contact import dead_zone_option, mesh_damping_option
from .._dynamics._train import Body, GearTrain, Mesh, Shaft
from .._geometry._involute import Gear, GearPair
from .._parameters import kinds
from .._stiffness._mesh_stiffness import (
    ConstantMeshStiffness,
    FourierMeshStiffness,
    SliceMeshStiffness,
    TabulatedMeshStiffness,
)
from .._stiffness._modifications import PairModification, ToothModification
from ._pair_config import GEAR_KEYS, PAIR_KEYS, _coerce, preset_path


# The keys of a train file and their kinds (as in `jaxgear._config._pair_config`); units, bounds and
# what each means are declared in `jaxgear._parameters` (groups "train", "body", "mesh",
# "shaft").
TOP_KEYS: dict[str, str] = kinds("train")
BODY_KEYS: dict[str, str] = kinds("body")
MESH_KEYS: dict[str, str] = kinds("mesh")
SHAFT_KEYS: dict[str, str] = kinds("shaft")
_GEOMETRY_OF_GEAR = tuple(k for k in GEAR_KEYS if k not in ("mass", "inertia"))


def is_train_file(table: Mapping[str, Any]) -> bool:
    """Whether a parsed TOML table describes a gear train (it has `[[meshes]]`)."""
    return "meshes" in table


def _read(preset: str | None, path: str | Path | None) -> tuple[dict[str, Any], str]:
    if preset is not None:
        with preset_path(preset).open("rb") as f:
            return tomllib.load(f), f"preset '{preset}'"
    try:
        with open(path, "rb") as f:
            return tomllib.load(f), str(path)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML ({error})") from None


def is_train_source(preset: str | None, path: str | Path | None) -> bool:
    """Whether the preset or file (the file wins) describes a gear train."""
    if path is not None and Path(path).is_file():
        return is_train_file(_read(None, path)[0])
    if preset is not None:
        return is_train_file(_read(preset, None)[0])
    return False


def _check_table(table: Mapping[str, Any], keys: Mapping[str, str], where: str) -> dict:
    out = {}
    for key, value in table.items():
        degrees = key.endswith("_deg")
        name = key[:-4] if degrees else key
        kind = keys.get(name)
        if kind is None or (degrees and kind not in ("angle", "angles")):
            raise ValueError(f"unknown key '{where}.{key}'; known keys: {', '.join(sorted(keys))}")
        out[name] = _coerce(f"{where}.{name}", kind, value, degrees)
    return out


def load_train_config(
    preset: str | None = None, path: str | Path | None = None, overrides: Iterable[str] = ()
) -> dict[str, Any]:
    """Read a train configuration from a preset or a TOML file, then apply overrides.

    **Returns:** `{top-level keys..., "gears": {name: {...}}, "meshes": [...], "shafts":
    [...]}`, angles in rad.

    **Raises:** `ValueError` naming an unknown key, path or a bad value.
    """
    if preset is None and path is None:
        raise ValueError("give a preset or a file")
    table, source = _read(preset if path is None else None, path)
    if not is_train_file(table):
        raise ValueError(f"{source} is not a gear-train file (it has no [[meshes]])")
    cfg: dict[str, Any] = {"gears": {}, "meshes": [], "shafts": []}
    for key, value in table.items():
        if key == "gears":
            if not isinstance(value, Mapping):
                raise ValueError(f"{source}: gears must be tables [gears.NAME]")
            for name, body in value.items():
                cfg["gears"][name] = _check_table(body, BODY_KEYS, f"gears.{name}")
        elif key in ("meshes", "shafts"):
            keys = MESH_KEYS if key == "meshes" else SHAFT_KEYS
            cfg[key] = [_check_table(t, keys, f"{key}[{i}]") for i, t in enumerate(value)]
        else:
            cfg.update(_check_table({key: value}, TOP_KEYS, "train"))
    for item in overrides:
        _override(cfg, item)
    return cfg


_PATH = re.compile(r"^(?:(gears)\.([A-Za-z0-9_]+)\.|(meshes|shafts)\[(\d+)\]\.)?([A-Za-z_]+)$")


def _override(cfg: dict[str, Any], item: str) -> None:
    key, sep, value = item.partition("=")
    key = key.strip()
    match = _PATH.match(key)
    if not sep or match is None:
        raise ValueError(
            f"override '{item}' is not of the form path=value (paths: speed, "
            "gears.NAME.key, meshes[i].key, shafts[i].key)"
        )
    group, name, array, index, field = match.groups()
    degrees = field.endswith("_deg")
    plain = field[:-4] if degrees else field
    if group:
        if name not in cfg["gears"]:
            raise ValueError(f"--set {key}: no gear '{name}'; gears: {', '.join(cfg['gears'])}")
        target, keys = cfg["gears"][name], BODY_KEYS
    elif array:
        if int(index) >= len(cfg[array]):
            raise ValueError(f"--set {key}: the train has {len(cfg[array])} {array}")
        target, keys = cfg[array][int(index)], MESH_KEYS if array == "meshes" else SHAFT_KEYS
    else:
        target, keys = cfg, TOP_KEYS
    kind = keys.get(plain)
    if kind is None or (degrees and kind not in ("angle", "angles")):
        raise ValueError(f"unknown key '{key}' in --set; known keys: {', '.join(sorted(keys))}")
    target[plain] = _coerce(f"{key} (--set)", kind, value.strip(), degrees)


def _modification(mesh: Mapping[str, Any], where: str) -> PairModification | None:
    """The tooth modifications a mesh table gives (`pinion_tip_relief = 2e-5`, ...), or
    `None` where it gives none."""
    if not any(key.startswith(("pinion_", "gear_")) for key in mesh):
        return None
    sides = {}
    for side in ("pinion", "gear"):
        fields = {
            key[len(side) + 1 :]: value for key, value in mesh.items() if key.startswith(side + "_")
        }
        try:
            sides[side] = ToothModification(**fields)
        except ValueError as error:
            raise ValueError(f"{where}.{side}_{error}") from None
    return PairModification(**sides)


def _stiffness(spec: Any, pair: GearPair, mesh: Mapping[str, Any], where: str):
    modification = _modification(mesh, where)
    if modification is not None:
        from .._stiffness._modified_mesh import ModifiedMeshStiffness

        if spec not in (None, "slice"):
            raise ValueError(
                f"{where}.stiffness: tooth modifications need the slice stiffness, got {spec!r}"
            )
        return ModifiedMeshStiffness.from_pair(pair, modification)
    if spec in (None, "slice"):
        return SliceMeshStiffness.from_pair(pair, n_nodes=int(mesh.get("stiffness_nodes", 16)))
    if spec == "fourier":
        n = int(mesh.get("stiffness_harmonics", 24))
        return FourierMeshStiffness.from_pair(pair, n_harmonics=n)
    if spec == "iso6336":
        return ConstantMeshStiffness.iso6336(pair)
    try:
        return ConstantMeshStiffness(float(spec))
    except ValueError:
        pass
    if not Path(spec).is_file():
        raise ValueError(
            f"{where}.stiffness: expected slice, fourier, iso6336, a number (N/m) or a CSV "
            f"file, got {spec!r}"
        )
    return TabulatedMeshStiffness.from_csv(spec)


def train_from_config(cfg: Mapping[str, Any]) -> GearTrain:
    """The `GearTrain` a train configuration (from `load_train_config`) describes.

    Bodies are in the order of the `[gears.NAME]` tables; the first is the input, the last
    the output. **Raises:** `ValueError` naming a missing or bad key."""
    names = list(cfg["gears"])
    index = {n: i for i, n in enumerate(names)}

    def body_index(where, name):
        if name not in index:
            raise ValueError(f"{where}: no gear '{name}'; gears: {', '.join(names)}")
        return index[name]

    bodies = []
    for name, g in cfg["gears"].items():
        for required in ("mass", "inertia", "bearing_stiffness"):
            if required not in g:
                raise ValueError(f"missing key 'gears.{name}.{required}'")
        try:
            bodies.append(
                Body(
                    g["mass"],
                    g["inertia"],
                    g["bearing_stiffness"],
                    g.get("bearing_damping_ratio", 0.03),
                )
            )
        except ValueError as error:
            raise ValueError(f"gears.{name}: {error}") from None
    meshes = []
    for k, m in enumerate(cfg["meshes"]):
        where = f"meshes[{k}]"
        for required in ("driver", "driven", *PAIR_KEYS):
            if required not in m:
                raise ValueError(f"missing key '{where}.{required}'")
        a, b = (
            body_index(f"{where}.driver", m["driver"]),
            body_index(f"{where}.driven", m["driven"]),
        )
        gears = []
        for name in (m["driver"], m["driven"]):
            fields = {key: v for key, v in cfg["gears"][name].items() if key in _GEOMETRY_OF_GEAR}
            if "teeth" not in fields or "bore_radius" not in fields:
                raise ValueError(f"gears.{name}: a meshing gear needs teeth and bore_radius")
            gears.append(Gear(mass=cfg["gears"][name]["mass"], **fields))
        try:
            pair = GearPair(gears[0], gears[1], **{key: m[key] for key in PAIR_KEYS})
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from None
        contact = dead_zone_option(
            m.get("dead_zone", "smooth"), m.get("smoothing_width"), f"{where}.dead_zone"
        )
        damping = mesh_damping_option(m.get("mesh_damping", "paper"), f"{where}.mesh_damping")
        try:
            meshes.append(
                Mesh(
                    pair,
                    a,
                    b,
                    _stiffness(m.get("stiffness"), pair, m, where),
                    backlash=m.get("backlash", 0.0),
                    damping_ratio=m.get("mesh_damping_ratio", 0.05),
                    error_amplitudes=m.get("error_amplitudes", []),
                    error_phases=m.get("error_phases", []),
                    error_mean=m.get("error_mean", 0.0),
                    phase=m.get("phase", 0.0),
                    contact=contact,
                    damping=damping,
                    hand=int(m.get("hand", 1)),
                )
            )
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from None
    shafts = []
    for k, s in enumerate(cfg["shafts"]):
        where = f"shafts[{k}]"
        for required in ("a", "b", "torsional_stiffness"):
            if required not in s:
                raise ValueError(f"missing key '{where}.{required}'")
        try:
            shafts.append(
                Shaft(
                    body_index(f"{where}.a", s["a"]),
                    body_index(f"{where}.b", s["b"]),
                    s["torsional_stiffness"],
                    s.get("damping_ratio", 0.02),
                )
            )
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from None
    for required in ("speed", "torque"):
        if required not in cfg:
            raise ValueError(f"missing key '{required}'")
    return GearTrain(
        tuple(bodies),
        tuple(meshes),
        tuple(shafts),
        cfg["speed"],
        cfg["torque"],
        tuple(names),
        max_section_periods=int(cfg.get("max_section_periods", 100)),
    )
