"""Gear pairs and operating points described in TOML files, with `key=value` overrides.

A configuration is a flat table of pair and model keys plus `[pinion]` and `[gear]`
tables. Presets are such files shipped in `jaxgear/presets/`. An angle may be given in
degrees by the suffix `_deg` on its key (`helix_angle_deg = 23.5`) or `deg` on its value
(`helix_angle=25deg` on the command line); it is stored in radians under the plain key.
Unknown keys and bad values raise `ValueError` naming them.

A gear's polar inertia is given as `inertia` (kg m^2), or derived from a body model
(`jaxgear.WebbedBody`, `jaxgear.ShaftBody`) by `body = "webbed"` or `body = "shaft"`,
with the model's fields as `body_<field>` keys (`body_rim_ratio`, `body_hub_ratio`,
`body_shaft_ratio`, `body_density`), so that the body of the stated mass and bore gives
it; with neither, a solid disc at the pitch radius. `inertia` and `body` exclude each
other within one source; a later source (a file after the preset, `--set` after both)
that gives one replaces the other, so `--set pinion.inertia=...` overrides a preset's body
model and `--set pinion.body=webbed` a preset's inertia.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any


if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .._geometry._body import BODIES, body_inertia
from .._geometry._involute import Gear, GearPair
from .._parameters import kinds


# key -> kind ("int", "float", "angle" (rad), "floats", "angles", "bool", "str"), from the
# parameter registry (`jaxgear._parameters`, which holds their units and bounds).
GEAR_KEYS: dict[str, str] = kinds("gear")
# How a gear's inertia is derived (`inertia` excluded): the body model by name, and its
# fields, as declared by the body models (`jaxgear._geometry._body.BODIES`).
GEAR_BODY_KEYS: dict[str, str] = {
    "body": "str",
    **{f"body_{f}": "float" for cls in BODIES.values() for f in cls.__dataclass_fields__},
}
PAIR_KEYS: dict[str, str] = kinds("pair")
# Keys of the dynamic model and its solution (SI units), shared by the Python API, the TOML
# files and `--set`.
MODEL_KEYS: dict[str, str] = kinds("dynamics", "solution")
TABLES = ("pinion", "gear")


def _kind(section: str | None, key: str) -> str | None:
    if section in TABLES:
        return GEAR_KEYS.get(key) or GEAR_BODY_KEYS.get(key)
    return PAIR_KEYS.get(key) or MODEL_KEYS.get(key)


def _known(section: str | None) -> list[str]:
    if section in TABLES:
        return sorted([*GEAR_KEYS, *GEAR_BODY_KEYS])
    return sorted([*PAIR_KEYS, *MODEL_KEYS])


def _parse_angle(where: str, value: Any, degrees: bool) -> float:
    if isinstance(value, str):
        text = value.strip().lower()
        if text.endswith("deg"):
            return math.radians(_parse_float(where, text[:-3]))
        if text.endswith("rad"):
            text = text[:-3]
        value = _parse_float(where, text)
    value = _parse_float(where, value)
    return math.radians(value) if degrees else value


def _parse_float(where: str, value: Any) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{where}: expected a number, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: expected a number, got {value!r}") from None
    if not math.isfinite(out):
        raise ValueError(f"{where}: expected a finite number, got {value!r}")
    return out


def _coerce(where: str, kind: str, value: Any, degrees: bool = False) -> Any:
    if kind == "int":
        number = _parse_float(where, value)
        if number != int(number):
            raise ValueError(f"{where}: expected an integer, got {value!r}")
        return int(number)
    if kind == "float":
        return _parse_float(where, value)
    if kind == "angle":
        return _parse_angle(where, value, degrees)
    if kind in ("floats", "angles"):
        if isinstance(value, str):
            value = [v for v in value.replace(",", " ").split() if v]
        if not isinstance(value, (list, tuple)):
            value = [value]
        inner = "float" if kind == "floats" else "angle"
        return [_coerce(f"{where}[{i}]", inner, v, degrees) for i, v in enumerate(value)]
    if kind == "bool":
        if isinstance(value, bool):
            return value
        text = str(value).strip().lower()
        if text in ("1", "true", "yes", "on"):
            return True
        if text in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"{where}: expected true or false, got {value!r}")
    if kind == "str":
        return str(value)
    raise AssertionError(kind)


def _set(cfg: dict, section: str | None, key: str, value: Any, source: str) -> None:
    degrees = key.endswith("_deg")
    name = key[:-4] if degrees else key
    kind = _kind(section, name)
    where = f"{section}.{name}" if section else name
    if kind is None or (degrees and kind not in ("angle", "angles")):
        raise ValueError(
            f"unknown key '{f'{section}.' if section else ''}{key}' in {source}; "
            f"known keys{f' of [{section}]' if section else ''}: {', '.join(_known(section))}"
        )
    target = cfg.setdefault(section, {}) if section else cfg
    value = _coerce(f"{where} ({source})", kind, value, degrees)
    if section in TABLES and (name == "inertia" or name in GEAR_BODY_KEYS):
        # an inertia replaces an earlier source's body model, and a body model its inertia
        replaced = GEAR_BODY_KEYS if name == "inertia" else ("inertia",)
        for key in replaced:
            target.pop(key, None)
    target[name] = value


SWEEP_KEYS: dict[str, type] = {
    "parameter": str,
    "start": float,
    "stop": float,
    "points": int,
    "direction": str,
}
"""Keys of a scenario's `[sweep]` table: what `jaxgear sweep --config FILE` sweeps when it is
given no parameter and range of its own (`direction`: up, down or both)."""


def _sweep_table(table: Mapping[str, Any], source: str) -> dict[str, Any]:
    """A `[sweep]` table, checked: its keys, their types, a whole number of points."""
    out = {}
    for key, value in table.items():
        kind = SWEEP_KEYS.get(key)
        if kind is None:
            raise ValueError(
                f"unknown key 'sweep.{key}' in {source}; known keys of [sweep]: "
                f"{', '.join(SWEEP_KEYS)}"
            )
        if kind is str:
            if not isinstance(value, str):
                raise ValueError(f"sweep.{key} ({source}): expected a string, got {value!r}")
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"sweep.{key} ({source}): expected a whole number >= 1")
        else:
            value = _parse_float(f"sweep.{key} ({source})", value)
        out[key] = value
    missing = [k for k in ("parameter", "start", "stop") if k not in out]
    if missing:
        raise ValueError(f"[sweep] in {source}: missing key(s) {', '.join(missing)}")
    if out.get("direction", "up") not in ("up", "down", "both"):
        raise ValueError(f"sweep.direction ({source}): expected up, down or both")
    return out


def _merge(cfg: dict, table: Mapping[str, Any], source: str) -> None:
    for key, value in table.items():
        if key == "sweep" and isinstance(value, Mapping):
            cfg["sweep"] = _sweep_table(value, source)
            continue
        if isinstance(value, Mapping):
            if key not in TABLES:
                raise ValueError(
                    f"unknown table [{key}] in {source}; known tables: "
                    f"{', '.join((*TABLES, 'sweep'))}"
                )
            if "inertia" in value and any(k in GEAR_BODY_KEYS for k in value):
                raise ValueError(
                    f"[{key}] in {source} gives both inertia and a body model ("
                    f"{', '.join(k for k in value if k in GEAR_BODY_KEYS)}): give one (an inertia "
                    "overrides a body model given by an earlier source)"
                )
            for sub, v in value.items():
                _set(cfg, key, sub, v, source)
        else:
            _set(cfg, None, key, value, source)


def preset_names() -> list[str]:
    """Names of the presets shipped with jaxgear."""
    files = resources.files("jaxgear").joinpath("presets").iterdir()
    return sorted(f.name[:-5] for f in files if f.name.endswith(".toml"))


def preset_path(name: str):
    """The TOML file of preset `name` (a `Traversable` inside the package)."""
    if name not in preset_names():
        raise ValueError(f"unknown preset '{name}'; presets: {', '.join(preset_names())}")
    return resources.files("jaxgear").joinpath("presets").joinpath(f"{name}.toml")


def load_config(
    preset: str | None = None,
    path: str | Path | None = None,
    overrides: Iterable[str] = (),
) -> dict[str, Any]:
    """Read a configuration from a preset or a TOML file, then apply overrides.

    **Arguments:**

    - `preset`: name of a shipped preset (`preset_names()`), or `None`.
    - `path`: a TOML file, read after the preset (so it may override it). A file may name
      the preset it is based on (`preset = "zhang2025"`, a scenario) and carry a `[sweep]`
      table (`SWEEP_KEYS`), kept as `cfg["sweep"]`.
    - `overrides`: strings `key=value` or `pinion.key=value`, applied last.

    **Returns:** a dict of top-level keys plus `pinion` and `gear` dicts, angles in rad.

    **Raises:** `ValueError` naming an unknown key or a bad value.
    """
    cfg: dict[str, Any] = {}
    file_table = None
    if path is not None:
        try:
            with open(path, "rb") as f:
                file_table = tomllib.load(f)
        except tomllib.TOMLDecodeError as error:
            raise ValueError(f"{path}: not valid TOML ({error})") from None
        base = file_table.pop("preset", None)
        if base is not None:
            if not isinstance(base, str):
                raise ValueError(f"preset ({path}): expected a preset's name, got {base!r}")
            if preset is not None and preset != base:
                raise ValueError(
                    f"{path} is based on preset '{base}': drop --preset {preset} (or give the "
                    "file without its preset key)"
                )
            preset = base
    if preset is not None:
        with preset_path(preset).open("rb") as f:
            table = tomllib.load(f)
        if "meshes" in table:
            raise ValueError(f"preset '{preset}' is a gear train: load it with load_train_config")
        _merge(cfg, table, f"preset '{preset}'")
    if file_table is not None:
        _merge(cfg, file_table, str(path))
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"override '{item}' is not of the form key=value")
        section, dot, name = key.strip().rpartition(".")
        if dot and section not in TABLES:
            raise ValueError(f"unknown key '{key.strip()}' in --set; tables: {', '.join(TABLES)}")
        _set(cfg, section or None, name, value.strip(), f"--set {item}")
    return cfg


def gear_pair_from_config(cfg: Mapping[str, Any]) -> GearPair:
    """Build the `GearPair` a configuration describes. A gear with a `body` key gets the
    inertia of that body model at its mass and bore (`jaxgear.body_inertia`).

    **Raises:** `ValueError` naming a missing key, invalid geometry, or a body model that
    cannot meet the gear's mass.
    """
    gears, bodies = [], []
    for name in TABLES:
        table = dict(cfg.get(name, {}))
        for required in ("teeth", "bore_radius"):
            if required not in table:
                raise ValueError(f"missing key '{name}.{required}'")
        body = {k: table.pop(k) for k in list(table) if k in GEAR_BODY_KEYS}
        bodies.append(_gear_body(name, body))
        try:
            gears.append(Gear(**table))
        except ValueError as error:
            raise ValueError(f"{name}: {error}") from None
    missing = [k for k in PAIR_KEYS if k not in cfg]
    if missing:
        raise ValueError(f"missing key(s): {', '.join(missing)}")
    pair = GearPair(gears[0], gears[1], **{k: cfg[k] for k in PAIR_KEYS})
    if all(body is None for body in bodies):
        return pair
    for name, body in zip(TABLES, bodies, strict=True):
        if body is not None:
            try:
                inertia = float(body_inertia(pair, name, body=body))
            except ValueError as error:
                raise ValueError(f"{name}.body = '{cfg[name]['body']}': {error}") from None
            pair = dataclasses.replace(
                pair, **{name: dataclasses.replace(getattr(pair, name), inertia=inertia)}
            )
    return pair


def gear_bodies(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """`{"pinion" | "gear": AbstractGearBody}`: the body models a pair configuration gives
    its gears (none for a gear with a stated inertia, and none for a train's configuration).

    **Raises:** `ValueError` as `gear_pair_from_config` for bad body keys."""
    out = {}
    for name in TABLES:
        table = cfg.get(name)
        if not isinstance(table, Mapping):
            continue
        body = _gear_body(name, {k: v for k, v in table.items() if k in GEAR_BODY_KEYS})
        if body is not None:
            out[name] = body
    return out


def _gear_body(name: str, keys: Mapping[str, Any]):
    """The body model that the `body` keys of gear table `name` give, or `None`.

    **Raises:** `ValueError` naming an unknown body model, or a `body_<field>` key without
    `body` or not a field of the model."""
    if "body" not in keys:
        if keys:
            raise ValueError(
                f"{name}.{next(iter(keys))} is a field of a body model: set {name}.body "
                f"({' or '.join(repr(b) for b in BODIES)})"
            )
        return None
    model = BODIES.get(keys["body"])
    if model is None:
        raise ValueError(
            f"{name}.body = {keys['body']!r}: expected one of {', '.join(repr(b) for b in BODIES)}"
        )
    fields = {}
    for key, value in keys.items():
        if key == "body":
            continue
        field = key[len("body_") :]
        if field not in model.__dataclass_fields__:
            raise ValueError(
                f"{name}.{key} is not a field of body '{keys['body']}' ({model.__name__}: "
                f"{', '.join(f'body_{f}' for f in model.__dataclass_fields__)})"
            )
        fields[field] = value
    return model(**fields)


def config_from_options(
    preset: str | None,
    config: str | Path | None,
    overrides: Iterable[str] | None = None,
    extra: Iterable[str] = (),
) -> dict[str, Any]:
    """The configuration given by the command line's `--preset`, `--config` and `--set`
    options; `extra` overrides (e.g. from `--speed`) come before `overrides`.

    **Raises:** `ValueError` naming a missing source, a missing file, an unknown key or a
    bad value.
    """
    if preset is None and config is None:
        raise ValueError("give --preset NAME or --config FILE (see `jaxgear presets`)")
    if config is not None and not Path(config).is_file():
        raise ValueError(f"--config {config}: no such file")
    return load_config(preset, config, [*extra, *(overrides or [])])
