"""Epicyclic stages described in TOML files, with path overrides.

A stage file has the stage's keys at the top level and one table per member:

    planets = 4                     # equally spaced unless planet_angles is given
    sun_mesh_stiffness = 5e8        # N/m, each sun-planet mesh
    ring_mesh_stiffness = 5e8       # N/m, each ring-planet mesh
    sun_pressure_angle_deg = 24.6
    ring_pressure_angle_deg = 24.6
    [carrier]                       # and [ring], [sun], [planet] (one for all planets)
    mass = 5.43                     # kg
    inertia = 0.0492                # kg m^2
    radius = 0.0884                 # m: planet-centre radius (a gear's: base radius)
    bearing_stiffness = 1e8         # N/m
    torsional_stiffness = 0.0       # N m/rad to the housing

Overrides address a value by its path: `planets=3`, `sun.mass=0.5`,
`ring.torsional_stiffness=2e7`. Keys, units and ranges are declared in
`jaxgear._parameters` (groups "stage" and "member"); unknown keys and bad values raise
`ValueError` naming the path.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from .._dynamics._planetary import CENTRAL, PlanetaryStage, StageMember, planetary_stage
from .._parameters import MEMBER, STAGE, kinds
from ._pair_config import _coerce
from ._train_config import _check_table, _read


STAGE_KEYS: dict[str, str] = kinds("stage")
MEMBER_KEYS: dict[str, str] = kinds("member")
MEMBERS = (*CENTRAL, "planet")


def is_planetary_file(table: Mapping[str, Any]) -> bool:
    """Whether a parsed TOML table describes an epicyclic stage (it has `[sun]` and
    `[ring]` tables)."""
    return isinstance(table.get("sun"), Mapping) and isinstance(table.get("ring"), Mapping)


def is_planetary_source(preset: str | None, path: str | Path | None) -> bool:
    """Whether the preset or file (the file wins) describes an epicyclic stage."""
    if path is not None and Path(path).is_file():
        return is_planetary_file(_read(None, path)[0])
    if preset is not None:
        return is_planetary_file(_read(preset, None)[0])
    return False


def load_planetary_config(
    preset: str | None = None, path: str | Path | None = None, overrides: Iterable[str] = ()
) -> dict[str, Any]:
    """Read a stage configuration from a preset or a TOML file, then apply overrides.

    **Returns:** `{stage keys..., "carrier": {...}, "ring": {...}, "sun": {...},
    "planet": {...}}`, angles in rad.

    **Raises:** `ValueError` naming an unknown key, path or a bad value.
    """
    if preset is None and path is None:
        raise ValueError("give a preset or a file")
    table, source = _read(preset if path is None else None, path)
    if not is_planetary_file(table):
        raise ValueError(f"{source} is not an epicyclic-stage file (it has no [sun] and [ring])")
    cfg: dict[str, Any] = {}
    for key, value in table.items():
        if key in MEMBERS:
            cfg[key] = _check_table(value, MEMBER_KEYS, key)
        else:
            cfg.update(_check_table({key: value}, STAGE_KEYS, "stage"))
    for name in MEMBERS:
        if name not in cfg:
            raise ValueError(f"{source}: the stage needs a [{name}] table")
    for item in overrides:
        _override(cfg, item)
    return cfg


def _override(cfg: dict[str, Any], item: str) -> None:
    key, sep, value = item.partition("=")
    key = key.strip()
    member, dot, field = key.rpartition(".")
    if not sep or (dot and member not in MEMBERS):
        raise ValueError(
            f"override '{item}' is not of the form path=value (paths: planets, "
            f"{'.key, '.join(MEMBERS)}.key)"
        )
    target, keys = (cfg[member], MEMBER_KEYS) if dot else (cfg, STAGE_KEYS)
    degrees = field.endswith("_deg")
    plain = field[:-4] if degrees else field
    kind = keys.get(plain)
    if kind is None or (degrees and kind not in ("angle", "angles")):
        raise ValueError(f"unknown key '{key}' in --set; known keys: {', '.join(sorted(keys))}")
    target[plain] = _coerce(f"{key} (--set)", kind, value.strip(), degrees)
    if plain == "planets":
        cfg.pop("planet_angles", None)  # a new count means equal spacing


def planetary_from_config(cfg: Mapping[str, Any]) -> PlanetaryStage:
    """The `PlanetaryStage` a configuration describes.

    **Raises:** `ValueError` naming a missing key or a bad value."""
    for name in ("sun_mesh_stiffness", "ring_mesh_stiffness"):
        if name not in cfg:
            raise ValueError(f"stage: missing key '{name}'")
    members = {}
    for name in MEMBERS:
        table = dict(cfg[name])
        for key in ("mass", "inertia", "radius", "bearing_stiffness"):
            if key not in table:
                raise ValueError(f"{name}: missing key '{key}'")
        for key, value in table.items():
            MEMBER[key].check(value, f"{name}.{key}")
        members[name] = StageMember(**table)
    for key in STAGE:
        if key in cfg:
            STAGE[key].check(cfg[key], key)
    angles = cfg.get("planet_angles")
    return planetary_stage(
        carrier=members["carrier"],
        ring=members["ring"],
        sun=members["sun"],
        planet=members["planet"],
        sun_mesh_stiffness=cfg["sun_mesh_stiffness"],
        ring_mesh_stiffness=cfg["ring_mesh_stiffness"],
        sun_pressure_angle=cfg.get("sun_pressure_angle"),
        ring_pressure_angle=cfg.get("ring_pressure_angle"),
        planets=None if angles is not None else cfg.get("planets", 3),
        planet_angles=angles,
    )
