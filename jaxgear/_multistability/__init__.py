"""Multistability: every attractor at an operating point, with its basin."""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports


if TYPE_CHECKING:
    from ._attractors import (
        Attractor as Attractor,
        Attractors as Attractors,
        Ensemble as Ensemble,
        Grouping as Grouping,
        find_attractors as find_attractors,
    )
    from ._basins import basin_map as basin_map
    from ._box import StateBox as StateBox
    from ._diagram import (
        attractor_diagram as attractor_diagram,
        coexistence_windows as coexistence_windows,
    )
    from ._settle import Settling as Settling


__getattr__, __dir__, __all__ = lazy_exports(__name__, __file__)
