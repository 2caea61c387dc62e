"""The parameter registry: every input of a gear pair, a gear train and their solution,
declared once with its kind, SI unit, admissible range, default design bounds and whether
the mesh stiffness depends on it.

Configuration keys (`jaxgear._config`), the value checks of the models, sweep parameters
and their dataset units, and the design variables' default bounds and display units are all
read from here. A leaf module: it imports nothing from jaxgear.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable

import numpy as np


@dataclasses.dataclass(frozen=True)
class Bound:
    """An admissible range `low <(=) value <(=) high`; `None` leaves a side open, and
    `strict_low` / `strict_high` exclude the end."""

    low: float | None = None
    high: float | None = None
    strict_low: bool = False
    strict_high: bool = False

    def holds(self, value):
        """Elementwise whether `value` lies in the range (NumPy or JAX arrays)."""
        ok = value == value  # False for NaN
        if self.low is not None:
            ok = ok & ((value > self.low) if self.strict_low else (value >= self.low))
        if self.high is not None:
            ok = ok & ((value < self.high) if self.strict_high else (value <= self.high))
        return ok

    def text(self, unit: str = "", factor: float = 1.0) -> str:
        """The requirement in words: `"> 0 (rpm)"`, `"in (0, 1)"`, `"in [0, 45) deg"`."""
        low = None if self.low is None else _number(self.low * factor)
        high = None if self.high is None else _number(self.high * factor)
        if low is not None and high is not None:
            left, right = "(" if self.strict_low else "[", ")" if self.strict_high else "]"
            return f"in {left}{low}, {high}{right}{f' {unit}' if unit else ''}"
        if low is not None:
            text = f"{'>' if self.strict_low else '>='} {low}"
        else:
            text = f"{'<' if self.strict_high else '<='} {high}"
        return f"{text} ({unit})" if unit else text


def _number(x: float) -> str:
    return f"{x:.6g}"


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One input, declared once.

    - `name`: the key of configuration files and `--set`, and the field of the model.
    - `kind`: how a configuration writes it: `"int"`, `"float"`, `"angle"` (rad; `deg`
      accepted), `"floats"`, `"angles"`, `"str"` or `"bool"`.
    - `unit`: SI unit (`""` if dimensionless); angles `"rad"`.
    - `bound`: the admissible range (checked when a model is built, and under `jit`).
    - `choices`: the admissible strings of a `"str"` option.
    - `stiffness`: whether the mesh stiffness depends on it (a change rebuilds it).
    - `design`: default bounds as a design variable (SI), or `None`.
    - `shown`: the unit people read and its factor from SI (`("um", 1e6)`).
    - `about`: one line of what it is.
    """

    name: str
    kind: str
    unit: str = ""
    bound: Bound | None = None
    choices: tuple[str, ...] = ()
    stiffness: bool = False
    design: tuple[float, float] | None = None
    shown: tuple[str, float] | None = None
    about: str = ""

    @property
    def display(self) -> tuple[str, float]:
        """The unit people read and its factor from SI: `shown`, degrees for angles, or
        the SI unit."""
        if self.shown is not None:
            return self.shown
        if self.kind in ("angle", "angles"):
            return "deg", math.degrees(1.0)
        return self.unit, 1.0

    def requirement(self) -> str:
        """`bound` in words, angles in degrees (`""` without a bound)."""
        if self.bound is None:
            return ""
        if self.kind in ("angle", "angles"):
            return self.bound.text("deg", math.degrees(1.0))
        return self.bound.text(self.unit)

    def check(self, value, where: str | None = None) -> None:
        """Raise `ValueError` naming `where` (default the name) if a concrete `value` is
        not finite or breaks `bound`."""
        where = where or self.name
        array = np.asarray(value)
        if self.kind == "str":
            if self.choices and value not in self.choices:
                choices = " or ".join(repr(c) for c in self.choices)
                raise ValueError(f"{where} must be {choices}, got {value!r}")
            return
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{where} must be finite, got {_shown(array, self)}")
        if self.bound is not None and not np.all(self.bound.holds(array)):
            verb = "lie" if self.bound.low is not None and self.bound.high is not None else "be"
            raise ValueError(f"{where} must {verb} {self.requirement()}, got {_shown(array, self)}")


def _shown(array: np.ndarray, parameter: Parameter) -> str:
    degrees = parameter.kind in ("angle", "angles")
    array = np.degrees(array) if degrees else array
    text = (
        f"{float(array):g}"
        if array.ndim == 0
        else np.array2string(array, separator=", ", precision=6)
    )
    return f"{text} deg" if degrees else text


_POSITIVE = Bound(0.0, strict_low=True)
_NONNEGATIVE = Bound(0.0)
_DEG = math.radians(1.0)
_UM = ("um", 1e6)


def _p(name, kind, unit="", bound=None, **rest) -> Parameter:
    return Parameter(name, kind, unit, bound, **rest)


def _group(*parameters: Parameter) -> dict[str, Parameter]:
    return {p.name: p for p in parameters}


# --- a gear's teeth, rack, material and body (the `[pinion]` and `[gear]` tables) ---

GEAR = _group(
    _p("teeth", "int", "", Bound(5), stiffness=True, about="number of teeth"),
    _p("bore_radius", "float", "m", _POSITIVE, stiffness=True, shown=("mm", 1e3)),
    _p("mass", "float", "kg", _POSITIVE),
    _p("inertia", "float", "kg m^2", _POSITIVE, about="polar moment of inertia"),
    _p("youngs_modulus", "float", "Pa", _POSITIVE, stiffness=True),
    _p("poisson_ratio", "float", "", Bound(-1.0, 0.5, True, True), stiffness=True),
    _p("addendum_coefficient", "float", "", _NONNEGATIVE, stiffness=True),
    _p("dedendum_coefficient", "float", "", _POSITIVE, stiffness=True),
    _p("profile_shift", "float", "", stiffness=True),
    _p("fillet_radius_coefficient", "float", "", _NONNEGATIVE, stiffness=True),
)

# --- the pair's rack and size ---

PAIR = _group(
    _p("normal_module", "float", "m", _POSITIVE, stiffness=True, shown=("mm", 1e3)),
    _p(
        "normal_pressure_angle",
        "angle",
        "rad",
        Bound(5 * _DEG, 35 * _DEG, True, True),
        stiffness=True,
    ),
    _p(
        "helix_angle",
        "angle",
        "rad",
        Bound(0.0, 45 * _DEG, strict_high=True),
        stiffness=True,
        design=(15 * _DEG, 30 * _DEG),  # automotive reducers
    ),
    _p("face_width", "float", "m", _POSITIVE, stiffness=True, shown=("mm", 1e3)),
)

# --- the dynamic model of a pair at one operating point (`HelicalPairDynamics`) ---

SPEED = _p("speed", "float", "rpm", _POSITIVE, about="input (pinion) speed")
TORQUE = _p("torque", "float", "N m", about="input torque")
BACKLASH = _p(
    "backlash",
    "float",
    "m",
    _NONNEGATIVE,
    design=(5e-6, 30e-6),
    shown=_UM,
    about="half backlash b (the clearance is 2b)",
)
MESH_DAMPING_RATIO = _p(
    "mesh_damping_ratio",
    "float",
    "",
    _NONNEGATIVE,
    design=(0.03, 0.15),  # lubricated steel
    about="mesh damping ratio xi_m",
)
SMOOTHING_WIDTH = _p(
    "smoothing_width",
    "float",
    "m",
    _POSITIVE,
    shown=_UM,
    about="width of the smoothed dead zone",
)
DEAD_ZONE = _p("dead_zone", "str", choices=("exact", "smooth"))
MESH_DAMPING = _p("mesh_damping", "str", choices=("paper", "contact"))
ERROR_PHASES = _p("error_phases", "angles", "rad")
ERROR_MEAN = _p("error_mean", "float", "m", shown=_UM)

DYNAMICS = _group(
    SPEED,
    TORQUE,
    BACKLASH,
    MESH_DAMPING_RATIO,
    _p("error_amplitude", "float", "m", shown=_UM, about="first harmonic of the mesh error"),
    _p("error_harmonics", "floats", "m", about="harmonics 2, 3, ... of the mesh error"),
    ERROR_PHASES,
    ERROR_MEAN,
    _p("bearing_stiffness", "floats", "N/m", _POSITIVE, about="(k1y, k1z, k2y, k2z)"),
    _p("bearing_damping_ratio", "float", "", _NONNEGATIVE),
    SMOOTHING_WIDTH,
    DEAD_ZONE,
    MESH_DAMPING,
)

# --- the solution (`simulate`, sweeps) ---

_TOLERANCES = (
    _p("rtol", "float", "", Bound(0.0, 1.0, True, True)),
    _p("atol", "float", "", _POSITIVE),
)
_PERIODS = (
    _p("transient_periods", "int", "", Bound(0)),
    _p("kept_periods", "int", "", Bound(1)),
    _p("samples_per_period", "int", "", Bound(1)),
)
SOLUTION = _group(
    _p("stiffness_harmonics", "int", "", Bound(1), about="harmonics of the Fourier TVMS"),
    *_PERIODS,
    *_TOLERANCES,
)

# --- a gear train file (`jaxgear._config._train_config`) ---

TRAIN = _group(
    SPEED,
    TORQUE,
    _p("max_section_periods", "int", "", Bound(1)),
    *_PERIODS,
    _p("lyapunov_periods", "int", "", Bound(1)),
    *_TOLERANCES,
)
BODY = _group(
    *GEAR.values(),
    _p("bearing_stiffness", "floats", "N/m", _POSITIVE, about="(k_y, k_z)"),
    _p("bearing_damping_ratio", "float", "", _NONNEGATIVE),
)
_SIDES = ("pinion", "gear")
AMOUNTS = ("tip_relief", "root_relief", "crowning")
LENGTHS = ("tip_relief_length", "root_relief_length")


def _modification(side: str, name: str) -> Parameter:
    if name in LENGTHS:
        return _p(f"{side}_{name}", "float", "m", _NONNEGATIVE, stiffness=True, shown=("mm", 1e3))
    design = (0.0, 30e-6) if name == "tip_relief" else None
    return _p(
        f"{side}_{name}", "float", "m", _NONNEGATIVE, stiffness=True, shown=_UM, design=design
    )


MODIFICATIONS = _group(
    *(_modification(side, name) for side in _SIDES for name in (*AMOUNTS, *LENGTHS)),
    *(
        _p(f"{side}_{part}_relief_exponent", "int", "", Bound(1, 2), stiffness=True)
        for side in _SIDES
        for part in ("tip", "root")
    ),
)
"""A mesh's tooth modifications by side (`pinion_tip_relief`, `gear_crowning`, ...: amounts
and lengths in m; `*_relief_exponent` 1 linear or 2 parabolic)."""
MESH = _group(
    _p("driver", "str", about="the driving body"),
    _p("driven", "str", about="the driven body"),
    *PAIR.values(),
    _p("stiffness", "str", about='"slice", "fourier", "iso6336", a CSV file or N/m'),
    _p("stiffness_harmonics", "int", "", Bound(1), about='for stiffness = "fourier"'),
    _p("stiffness_nodes", "int", "", Bound(2), about='per smooth piece, for "slice"'),
    BACKLASH,
    MESH_DAMPING_RATIO,
    _p("error_amplitudes", "floats", "m", about="harmonics 1, 2, ... of the mesh error"),
    ERROR_PHASES,
    ERROR_MEAN,
    _p("phase", "float", "cycles", about="mesh phase at t = 0"),
    DEAD_ZONE,
    SMOOTHING_WIDTH,
    MESH_DAMPING,
    _p("hand", "int", "", Bound(-1, 1), about="+1 or -1: the sign of the axial force"),
    *MODIFICATIONS.values(),
)
SHAFT = _group(
    _p("a", "str"),
    _p("b", "str"),
    _p("torsional_stiffness", "float", "N m/rad", _POSITIVE),
    _p("damping_ratio", "float", "", _NONNEGATIVE, about="of the twist"),
)

# --- an epicyclic stage's members (sun, ring, carrier, planets) and the stage ---

MEMBER = _group(
    _p("mass", "float", "kg", _POSITIVE),
    _p("inertia", "float", "kg m^2", _POSITIVE, about="polar moment of inertia"),
    _p(
        "radius",
        "float",
        "m",
        _POSITIVE,
        shown=("mm", 1e3),
        about="base radius (a gear) or planet-centre radius (the carrier)",
    ),
    _p("bearing_stiffness", "float", "N/m", _NONNEGATIVE, about="in-plane, each direction"),
    _p("torsional_stiffness", "float", "N m/rad", _NONNEGATIVE, about="to the housing"),
)
STAGE = _group(
    _p("planets", "int", "", Bound(1), about="number of planets"),
    _p("sun_mesh_stiffness", "float", "N/m", _POSITIVE, about="mean, each sun-planet mesh"),
    _p("ring_mesh_stiffness", "float", "N/m", _POSITIVE, about="mean, each ring-planet mesh"),
    _p("sun_pressure_angle", "angle", "rad", Bound(0.0, 45 * _DEG, True, True)),
    _p("ring_pressure_angle", "angle", "rad", Bound(0.0, 45 * _DEG, True, True)),
    _p("planet_angles", "angles", "rad", about="from the first planet, default equal spacing"),
)

GROUPS = {
    "gear": GEAR,
    "pair": PAIR,
    "dynamics": DYNAMICS,
    "solution": SOLUTION,
    "train": TRAIN,
    "body": BODY,
    "mesh": MESH,
    "shaft": SHAFT,
    "member": MEMBER,
    "stage": STAGE,
}


def kinds(*groups: str) -> dict[str, str]:
    """`name -> kind` of the parameters of `groups`, in declaration order."""
    return {name: p.kind for group in groups for name, p in GROUPS[group].items()}


def lookup(name: str, groups: Iterable[str] = tuple(GROUPS)) -> Parameter | None:
    """The parameter `name` of the first of `groups` that declares it, or `None`."""
    for group in groups:
        if name in GROUPS[group]:
            return GROUPS[group][name]
    return None


def unit(name: str) -> str:
    """The SI unit of the field `name` (`""` if dimensionless or unknown)."""
    parameter = lookup(name)
    return "" if parameter is None else parameter.unit


def check(group: str, values: dict) -> None:
    """Check the concrete values of `group`'s parameters in `values` (a mapping name ->
    value; others ignored). **Raises:** `ValueError` naming the first that fails."""
    parameters = GROUPS[group]
    for name, value in values.items():
        if name in parameters:
            parameters[name].check(value)
