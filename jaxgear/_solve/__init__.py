"""Solving: the time horizon of steady-state runs, diffrax time responses, the work-queue
engine, periodic orbits by shooting, operating profiles.

The public names are imported on first use (`jaxgear._lazy`)."""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports


if TYPE_CHECKING:
    from ._horizon import (
        AbstractTransient as AbstractTransient,
        FixedTransient as FixedTransient,
        Horizon as Horizon,
        SettledTransient as SettledTransient,
    )
    from ._periodic import (
        STABILITY_LABELS as STABILITY_LABELS,
        PeriodicOrbit as PeriodicOrbit,
        PeriodicResponse as PeriodicResponse,
        describe_multipliers as describe_multipliers,
        floquet_multipliers as floquet_multipliers,
        period_map as period_map,
        periodic_orbit as periodic_orbit,
        periodic_response as periodic_response,
    )
    from ._profile import (
        AbstractProfile as AbstractProfile,
        CallableProfile as CallableProfile,
        ConstantProfile as ConstantProfile,
        PiecewiseLinearProfile as PiecewiseLinearProfile,
        SpeedRamp as SpeedRamp,
    )
    from ._simulate import (
        Response as Response,
        SimulationError as SimulationError,
        integrate as integrate,
        simulate as simulate,
    )

__getattr__, __dir__, __all__ = lazy_exports(__name__, __file__)
