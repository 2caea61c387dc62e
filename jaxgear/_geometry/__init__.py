"""Gear geometry: the involute pair, gear bodies and the condition of the teeth.

The public names are imported on first use (`jaxgear._lazy`)."""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports


if TYPE_CHECKING:
    from ._body import (
        STEEL_DENSITY as STEEL_DENSITY,
        AbstractGearBody as AbstractGearBody,
        GearBlank as GearBlank,
        GearTeeth as GearTeeth,
        InertiaRange as InertiaRange,
        ShaftBody as ShaftBody,
        WebbedBody as WebbedBody,
        body_inertia as body_inertia,
        gear_blank as gear_blank,
        gear_teeth as gear_teeth,
        inertia_range as inertia_range,
    )
    from ._involute import (
        Gear as Gear,
        GearGeometry as GearGeometry,
        GearPair as GearPair,
        PairGeometry as PairGeometry,
        check_geometry as check_geometry,
        involute as involute,
        pair_geometry as pair_geometry,
    )
    from ._tooth_condition import (
        ToothCondition as ToothCondition,
        ToothConditions as ToothConditions,
    )

__getattr__, __dir__, __all__ = lazy_exports(__name__, __file__)
