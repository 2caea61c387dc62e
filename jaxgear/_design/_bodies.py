"""Gear bodies as calibration unknowns: a gear's inertia follows from its body model.

A configuration that gives a gear a body model (`[pinion] body = "shaft"`) derives the
gear's polar inertia from the body of its mass and bore (`jaxgear.gear_blank`). A
calibration of such a model takes the body's design rules as unknowns, named
`<gear>.body_<field>` (`pinion.body_shaft_length`), within the bounds the body model
declares; each candidate's inertia is the inertia of its body, with the candidate's bore
and mass where those are unknowns too. A candidate whose rules cannot make the gear's mass
(a shaft too long for it, a coupling wider than its journals) is no part a designer could
draw: it is scored worst. So a calibrated body is a drawable part by
construction, and the report lists its dimensions (`GearBlank.describe`).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence

import numpy as np

from .._geometry._body import (
    AbstractGearBody,
    GearBlank,
    GearTeeth,
    bounded_fields,
    bounds,
    gear_teeth,
)
from .._geometry._involute import GearPair


_PREFIX = "body_"


@dataclasses.dataclass(frozen=True)
class GearBodies:
    """The body models of a pair's gears: `pair` (its gears' masses and bores are the
    configuration's) and `bodies`, `{"pinion" | "gear": AbstractGearBody}` for the gears
    whose inertia a body gives."""

    pair: GearPair
    bodies: Mapping[str, AbstractGearBody]

    @staticmethod
    def field(name: str) -> tuple[str, str] | None:
        """`(gear, rule field)` of an unknown named `<gear>.body_<field>`, else `None`."""
        which, _, key = name.partition(".")
        if which in ("pinion", "gear") and key.startswith(_PREFIX):
            return which, key[len(_PREFIX) :]
        return None

    def check(self, unknowns: Sequence) -> None:
        """Refuse body unknowns that no body model of the pair has, bounds outside the
        model's design rules, and an unknown inertia of a gear whose body gives it.

        **Raises:** `ValueError` naming the unknown."""
        for u in unknowns:
            which, _, key = u.name.partition(".")
            if key == "inertia" and which in self.bodies:
                raise ValueError(
                    f"unknown {u.name!r}: the {which}'s inertia follows from its body model "
                    f"({type(self.bodies[which]).__name__}); calibrate its rules "
                    f"({', '.join(_PREFIX + f for f in bounded_fields(type(self.bodies[which])))})"
                )
            found = self.field(u.name)
            if found is None:
                continue
            which, field = found
            if which not in self.bodies:
                raise ValueError(
                    f"unknown {u.name!r}: the configuration gives the {which} no body model "
                    f"(set {which}.body)"
                )
            model = type(self.bodies[which])
            if field not in bounded_fields(model):
                raise ValueError(
                    f"unknown {u.name!r}: not a design rule of {model.__name__} (its rules: "
                    f"{', '.join(_PREFIX + f for f in bounded_fields(model))})"
                )
            low, high = bounds(model, field)
            if u.low < low or u.high > high:
                raise ValueError(
                    f"unknown {u.name!r}: bounds {u.low:g} to {u.high:g} leave the design "
                    f"rules of {model.__name__}, {low:g} to {high:g}"
                )

    def derives(self, names: Sequence[str]) -> bool:
        """Whether unknowns `names` change a body: a body rule, or a bore or mass of a gear
        with a body model."""
        return any(self.field(n) is not None or n in self._body_inputs() for n in names)

    def _body_inputs(self) -> set[str]:
        return {f"{w}.{k}" for w in self.bodies for k in ("bore_radius", "mass")}

    def blank(self, names: Sequence[str], values: Sequence[float], which: str) -> GearBlank:
        """The body of the `which` gear at unknowns `names = values` (the configuration's
        value for the others).

        **Raises:** `ValueError` where the rules cannot make the gear's mass."""
        body, gear = self.bodies[which], getattr(self.pair, which)
        rules, inputs = {}, {"mass": gear.mass, "bore_radius": gear.bore_radius}
        for name, value in zip(names, values, strict=True):
            found = self.field(name)
            if found is not None and found[0] == which:
                rules[found[1]] = float(value)
            elif name in (f"{which}.bore_radius", f"{which}.mass"):
                inputs[name.partition(".")[2]] = float(value)
        return dataclasses.replace(body, **rules).blank(
            self._teeth[which], inputs["mass"], inputs["bore_radius"], name=which
        )

    @functools.cached_property
    def _teeth(self) -> dict[str, GearTeeth]:
        """The teeth of each gear with a body (they do not depend on its mass or bore)."""
        return {w: gear_teeth(self.pair, w) for w in self.bodies}

    def inertias(
        self, names: Sequence[str], candidates: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """`({"<gear>.inertia": (candidate,)}, feasible (candidate,))`: each candidate's
        body inertias, and whether every body can be built; an infeasible candidate keeps
        the configuration's inertia (a calibration still integrates it, and scores it
        worst)."""
        n = candidates.shape[0]
        feasible = np.ones(n, bool)
        out = {}
        for which in self.bodies:
            values = np.full(n, float(getattr(self.pair, which).inertia))
            for c in range(n):
                try:
                    values[c] = float(self.blank(names, candidates[c], which).inertia)
                except ValueError:
                    feasible[c] = False
            out[f"{which}.inertia"] = values
        return out, feasible

    def describe(self, names: Sequence[str], values: Sequence[float]) -> dict[str, str]:
        """`{gear: the dimensions and masses of its body}` at unknowns `names = values`."""
        return {w: self.blank(names, values, w).describe() for w in self.bodies}
