"""Property-based test of bad input over every configuration key and every command.

Random invalid values (negative, zero, NaN, inf, wrong type, wrong shape, out-of-range
angles, unknown keys), given by `--set` or in a TOML file read after the preset, must give
one line `error: ...` naming the key, exit code 2, no traceback and no output file.

Deterministic and bounded: every key has explicit examples (so each is tried on every run),
and `hypothesis` draws `N_RANDOM` more with a fixed seed (`derandomize=True`). The CLI runs
in-process (typer's `CliRunner`); every case fails before anything is integrated.
"""

import json
import math
import string
import tempfile
from pathlib import Path

import pytest
from hypothesis import example, given, settings, strategies as st
from typer.testing import CliRunner

from jaxgear._cli._app import app
from jaxgear._config._pair_config import GEAR_KEYS, MODEL_KEYS, PAIR_KEYS, TABLES


KEYS = [(None, k, kind) for k, kind in {**PAIR_KEYS, **MODEL_KEYS}.items()] + [
    (table, k, kind) for table in TABLES for k, kind in GEAR_KEYS.items()
]
"""Every configuration key: `(table, key, kind)` (table `None` for the top level)."""
N_RANDOM = 60
COMMANDS = {
    "simulate": ["simulate"],
    "modes": ["modes"],
    "sweep": ["sweep", "speed", "3000", "4000", "--points", "2"],
    "optimize": ["optimize", "--steps", "1"],
    "tvms": ["tvms"],
}
OUT = {
    "simulate": "r.png",
    "modes": "c.png",
    "sweep": "s.nc",
    "optimize": "h.json",
    "tvms": "t.png",
}

# Bounds of the keys (what a valid value is): `POSITIVE` > 0, `NON_NEGATIVE` >= 0; the rest
# of the numeric keys take any finite value (a negative torque loads the back flank).
POSITIVE = {
    "speed",
    "smoothing_width",
    "bearing_stiffness",
    "normal_module",
    "face_width",
    "bore_radius",
    "mass",
    "inertia",
    "youngs_modulus",
    "dedendum_coefficient",
    "stiffness_harmonics",
    "kept_periods",
    "samples_per_period",
    "rtol",
    "atol",
}
NON_NEGATIVE = {
    "backlash",
    "mesh_damping_ratio",
    "bearing_damping_ratio",
    "addendum_coefficient",
    "fillet_radius_coefficient",
    "transient_periods",
}
ANGLE_RANGES = {"helix_angle": (0.0, 45.0), "normal_pressure_angle": (5.0, 35.0)}  # deg
STRINGS = {"dead_zone": ("exact", "smooth"), "mesh_damping": ("paper", "contact")}
VECTOR_LENGTH = {"bearing_stiffness": 4, "error_phases": 1}  # the preset has 1 error harmonic

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
non_finite = st.sampled_from([math.nan, math.inf, -math.inf])
words = st.text(string.ascii_letters + "_", min_size=1, max_size=8).filter(
    lambda w: w.lower() not in ("inf", "nan", "infinity") and not w.lower().endswith("deg")
)
wrong_type = words | st.booleans() | st.just("1..2") | st.just("")


def invalid_values(table, key, kind):
    """A strategy of Python values that `key` must refuse."""
    if kind == "str":
        return words.filter(lambda w: w not in STRINGS[key]) | finite | st.booleans()
    # an empty list is a valid `error_harmonics` or `error_phases` (none, zeros)
    choices = [non_finite, wrong_type.filter(lambda v: v != "" or kind not in ("floats", "angles"))]
    number = st.integers(-1000, 1000) if kind == "int" else finite
    if kind in ("float", "int", "angle"):
        choices.append(st.lists(finite, min_size=2, max_size=3))  # a list for a scalar
    if kind == "int":
        choices.append(finite.filter(lambda x: x != int(x)))
    if key in POSITIVE:
        choices.append(number.filter(lambda x: x <= 0))
    if key in NON_NEGATIVE:
        choices.append(number.filter(lambda x: x < 0))
    if key == "rtol":
        choices.append(st.floats(1.0, 1e6))
    if key == "teeth":
        choices.append(st.integers(-1000, 4))
    if key == "poisson_ratio":
        choices.append(st.floats(0.5, 1e3) | st.floats(-1e3, -1.0))
    if key in ANGLE_RANGES:
        low, high = ANGLE_RANGES[key]
        degrees = st.floats(high, 1e4) | st.floats(-1e4, low, exclude_max=key == "helix_angle")
        choices.append(degrees.filter(lambda d: not low < d < high).map(lambda d: f"{d!r}deg"))
    if key in VECTOR_LENGTH:
        n = VECTOR_LENGTH[key]
        lengths = st.integers(1, 6).filter(lambda k: k != n)
        choices.append(
            lengths.flatmap(lambda k: st.lists(st.floats(1e6, 1e9), min_size=k, max_size=k))
        )
    if kind in ("floats", "angles"):
        choices.append(
            st.lists(finite | non_finite, min_size=1, max_size=4).filter(
                lambda v: not all(math.isfinite(x) for x in v)
            )
        )
    return st.one_of(choices)


def unknown_keys():
    known = {k for t, k, _ in KEYS if t is None}
    angles = {k for t, k, kind in KEYS if kind in ("angle", "angles")}
    name = st.from_regex(r"[a-z][a-z_]{0,12}", fullmatch=True).filter(
        lambda k: k not in known and not (k.endswith("_deg") and k[:-4] in angles)
    )
    gear_name = st.from_regex(r"[a-z][a-z_]{0,12}", fullmatch=True).filter(
        lambda k: k not in GEAR_KEYS and k[:-4] not in GEAR_KEYS
    )
    return st.one_of(
        name.map(lambda k: (None, k)),
        st.tuples(st.sampled_from(TABLES), gear_name),
        st.tuples(st.sampled_from(["shaft", "housing"]), name),
    )


@st.composite
def bad_inputs(draw):
    """`(table, key, value, named)`: a bad setting and what the message must name."""
    if draw(st.integers(0, 9)) == 0:
        table, key = draw(unknown_keys())
        return table, key, draw(finite), [key if table in (None, *TABLES) else table]
    table, key, kind = draw(st.sampled_from(KEYS))
    value = draw(invalid_values(table, key, kind))
    return table, key, value, [key] + ([table] if table else [])


def set_text(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list):
        return ",".join(set_text(v) for v in value)
    return repr(value) if isinstance(value, float) else str(value)


def toml_text(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return {math.inf: "inf", -math.inf: "-inf"}.get(
            value, "nan" if value != value else repr(value)
        )
    if isinstance(value, list):
        return "[" + ", ".join(toml_text(v) for v in value) + "]"
    return json.dumps(value) if isinstance(value, str) else str(value)


def run(command, table, key, value, via):
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        args = [*COMMANDS[command], "--preset", "zhang2025_v0", "--out", str(tmp / OUT[command])]
        if via == "toml":
            path = tmp / "bad.toml"
            line = f"{key} = {toml_text(value)}\n"
            path.write_text(f"[{table}]\n{line}" if table else line)
            args += ["--config", str(path)]
        else:
            args += ["--set", f"{table + '.' if table else ''}{key}={set_text(value)}"]
        result = CliRunner().invoke(app, args)
        left = sorted(p.name for p in tmp.iterdir() if p.name != "bad.toml")
    return result, left


def check(command, case, via):
    table, key, value, named = case
    result, left = run(command, table, key, value, via)
    assert result.exit_code == 2, (command, case, via, result.output[-2000:])
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), (case, via, result.stderr)
    assert all(name in lines[0] for name in named), (case, via, lines[0])
    assert "Traceback" not in result.output and result.stdout == ""
    assert left == [], left


def _examples(test):
    """One explicit example per key (the first of `explicit_values`) and command in turn,
    so every key is tried on every run."""
    for i, (table, key, kind) in enumerate(KEYS):
        value = explicit_value(key, kind)
        named = [key] + ([table] if table else [])
        command = list(COMMANDS)[i % len(COMMANDS)]
        via = ("set", "toml")[i % 2]
        test = example(command=command, case=(table, key, value, named), via=via)(test)
    return test


def explicit_value(key, kind):
    if key in STRINGS:
        return "neither"
    if key in ANGLE_RANGES:
        return "60deg"
    if key in VECTOR_LENGTH:
        return [1e8] * (VECTOR_LENGTH[key] + 1)
    if key == "teeth":
        return 4
    if key in POSITIVE:
        return 0
    if key in NON_NEGATIVE:
        return -1
    if key == "poisson_ratio":
        return 0.5
    return math.nan if kind != "floats" else [1e-6, math.inf]


N_EXAMPLES = len(KEYS) + N_RANDOM


@settings(max_examples=N_RANDOM, deadline=None, derandomize=True, database=None)
@_examples
@given(
    command=st.sampled_from(list(COMMANDS)),
    case=bad_inputs(),
    via=st.sampled_from(["set", "toml"]),
)
def test_invalid_value_of_any_key_is_one_line_naming_it(command, case, via):
    check(command, case, via)


def test_every_key_is_covered():
    assert len(KEYS) == 43 == len({(t, k) for t, k, _ in KEYS})
    bounded = (
        POSITIVE | NON_NEGATIVE | set(ANGLE_RANGES) | set(STRINGS) | {"teeth", "poisson_ratio"}
    )
    assert bounded <= {k for _, k, _ in KEYS}


@pytest.mark.parametrize("key", ["speed", "backlash"])
def test_a_valid_value_is_not_refused(key):
    """The harness itself: a valid override does not fail (tvms computes no dynamics)."""
    args = ["tvms", "--preset", "zhang2025_v0", "--json", "--set", f"{key}=1e-5"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
