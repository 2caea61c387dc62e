"""Epicyclic stages: a sun and a ring joined by planets on a carrier, as elements, with
their geometry, kinematics, modes and load sharing. Imported as `jaxgear.planetary`."""

from ._analysis._housing import housing_signal as housing_signal
from ._config._planetary_config import (
    load_planetary_config as load_planetary_config,
    planetary_from_config as planetary_from_config,
)
from ._dynamics._planetary import (
    GearMesh as GearMesh,
    LoadSharing as LoadSharing,
    PlanetaryMatrices as PlanetaryMatrices,
    PlanetaryModes as PlanetaryModes,
    PlanetaryStage as PlanetaryStage,
    PlanetBearing as PlanetBearing,
    StageMember as StageMember,
    Support as Support,
    gyroscopic_frequencies as gyroscopic_frequencies,
    load_sharing as load_sharing,
    planetary_modes as planetary_modes,
    planetary_stage as planetary_stage,
    torsional_constraint as torsional_constraint,
)
from ._dynamics._planetary_dynamics import (
    PlanetaryDynamics as PlanetaryDynamics,
    PlanetarySystem as PlanetarySystem,
)
from ._geometry._epicyclic import (
    EpicyclicGeometry as EpicyclicGeometry,
    equally_spaced as equally_spaced,
)
