"""Parameters of a gear pair (`HelicalPairDynamics`) by name, for sweeps, design and
calibration: a float field of the model (`speed` rpm, `backlash` m, ...), an entry of a
vector field (`bearing_stiffness[2]` N/m), a pair field (`helix_angle` rad: the mesh
stiffness is recomputed from the new pair) or a gear field (`pinion.mass` kg). The names
and units come from the parameter registry (`jaxgear._parameters`).
"""

from __future__ import annotations

import dataclasses
import re
from typing import TYPE_CHECKING

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._geometry._involute import PAIR_FIELDS, check_rebuilt
from .._parameters import DYNAMICS, GEAR, unit


if TYPE_CHECKING:
    from ._helical_pair import HelicalPairDynamics


# The sweepable fields, from the parameter registry (`jaxgear._parameters`): the gears'
# array fields, the model's scalar fields and its vector fields (swept by index).
_GEAR_FIELDS = tuple(name for name, p in GEAR.items() if p.kind != "int")
_MODEL_FIELDS = tuple(name for name, p in DYNAMICS.items() if p.kind == "float")
_VECTOR_FIELDS = (
    *(name for name, p in DYNAMICS.items() if p.kind in ("floats", "angles")),
    "bearing_damping_ratio",  # scalar or one per bearing DOF
)


def parameter_names() -> list[str]:
    """The parameter names `sweep` accepts (vector fields take an index, e.g.
    `bearing_stiffness[2]`; pinion and gear fields a prefix, e.g. `pinion.mass`)."""
    names = list(_MODEL_FIELDS) + list(PAIR_FIELDS)
    names += [f"{v}[i]" for v in _VECTOR_FIELDS]
    names += [f"{g}.{f}" for g in ("pinion", "gear") for f in _GEAR_FIELDS]
    return names


def parameter_units(name: str) -> str:
    """The SI unit of parameter `name` ("" if dimensionless)."""
    return unit(re.sub(r"\[\d+\]$", "", name).rpartition(".")[2])


@dataclasses.dataclass(frozen=True)
class PairParameter:
    """A parsed parameter name: which field, which index, whether the mesh stiffness
    depends on it (pair geometry, so it is recomputed per point)."""

    name: str
    owner: str  # "model", "pair", "pinion" or "gear"
    field: str
    index: int | None
    restiffen: bool

    def _where(self, model: HelicalPairDynamics):
        """The field of the parameter (the whole vector of an indexed one)."""
        if self.owner == "model":
            return getattr(model, self.field)
        if self.owner == "pair":
            return getattr(model.pair, self.field)
        return getattr(getattr(model.pair, self.owner), self.field)

    def value(self, model: HelicalPairDynamics) -> Array:
        """The parameter's current value on `model`."""
        old = self._where(model)
        return old if self.index is None else jnp.asarray(old)[self.index]

    @property
    def unit(self) -> str:
        """The SI unit of the parameter ("" if dimensionless)."""
        return parameter_units(self.name)

    def check(self, model: HelicalPairDynamics, value: float) -> None:
        """Refuse a value `model` does not admit with a `ValueError`: the geometry checks
        of a pair or gear field (the pair is rebuilt), then the model's
        (`HelicalPairDynamics.check_values`)."""
        if self.owner != "model":
            check_rebuilt(dataclasses.replace(self, restiffen=False).set(model, value).pair)
        self.set(model, jnp.asarray(value)).check_values()

    def set(self, model: HelicalPairDynamics, value: Array) -> HelicalPairDynamics:
        """`model` with the parameter set to `value` (the stiffness recomputed when it
        depends on it)."""
        where = self._where
        model = eqx.tree_at(where, model, field_value(where(model), value, self.index))
        return model.restiffened() if self.restiffen else model


def field_value(old: Array, value: Array, index: int | None) -> Array:
    """A field's new value: `old` with entry `index` set to `value`, or (no index) `value`
    in `old`'s shape and type."""
    if index is not None:
        return jnp.broadcast_to(old, jnp.shape(old)).at[index].set(value)
    return jnp.broadcast_to(value, jnp.shape(old)).astype(jnp.result_type(old))


def parse_pair_parameter(model: HelicalPairDynamics, name: str) -> PairParameter:
    """Check and parse a parameter name against the pair `model`.

    **Raises:** `ValueError` naming an unknown parameter, a bad index, or a field that is
    not set on `model` (an inertia of `None`).
    """
    match = re.fullmatch(r"\s*([A-Za-z_][\w.]*)\s*(?:\[\s*(\d+)\s*\])?\s*", name)
    if match is None:
        raise ValueError(
            f"parameter {name!r}: not a name; parameters: {', '.join(parameter_names())}"
        )
    path, index = match.group(1), match.group(2)
    index = None if index is None else int(index)
    owner, _, field = path.rpartition(".")
    if owner in ("pinion", "gear"):
        if field not in _GEAR_FIELDS:
            raise ValueError(
                f"parameter {name!r}: unknown field of [{owner}]; fields: {', '.join(_GEAR_FIELDS)}"
            )
        value = getattr(getattr(model.pair, owner), field)
        if value is None:
            raise ValueError(f"parameter {name!r} is not set on the model (None); give it a value")
        restiffen = GEAR[field].stiffness
        kind = owner
    elif owner:
        raise ValueError(f"parameter {name!r}: unknown prefix {owner!r} (use pinion. or gear.)")
    elif field in PAIR_FIELDS:
        value, restiffen, kind = getattr(model.pair, field), True, "pair"
    elif field in _MODEL_FIELDS or field in _VECTOR_FIELDS:
        value, restiffen, kind = getattr(model, field), False, "model"
        if value is None:  # the smoothing width of the exact dead zone
            raise ValueError(f"parameter {name!r}: the model has an exact dead zone")
    else:
        raise ValueError(f"unknown parameter {name!r}; parameters: {', '.join(parameter_names())}")
    size = int(np.size(value))
    if index is None and np.ndim(value) > 0 and field not in ("bearing_damping_ratio",):
        raise ValueError(
            f"parameter {name!r} has {size} entries; sweep one of them, e.g. {field}[0]"
        )
    if index is not None and not (np.ndim(value) == 1 and index < size):
        raise ValueError(
            f"parameter {name!r}: index out of range (the field has shape {np.shape(value)})"
        )
    return PairParameter(name.strip(), kind, field, index, restiffen)


def with_pair_parameters(model: HelicalPairDynamics, parameters, values) -> HelicalPairDynamics:
    """`model` with `parameters` (`PairParameter`s) set to `values (p,)`; the stiffness
    recomputed once, after all of them are set, when any of them changes the geometry."""
    for k, p in enumerate(parameters):
        model = dataclasses.replace(p, restiffen=False).set(model, values[k])
    if any(p.restiffen for p in parameters):
        model = model.restiffened()
    return model
