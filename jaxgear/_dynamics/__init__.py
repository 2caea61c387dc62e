"""Dynamic models: the model interface and families of forced systems, the helical pair,
gear trains of parallel-axis meshes, the contact options, train parameters by path, and
linear modes.

The public names are imported on first use (`jaxgear._lazy`)."""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports


if TYPE_CHECKING:
    from ._contact import (
        AbstractDeadZone as AbstractDeadZone,
        AbstractMeshDamping as AbstractMeshDamping,
        ContactMeshDamping as ContactMeshDamping,
        ExactDeadZone as ExactDeadZone,
        SmoothDeadZone as SmoothDeadZone,
        ViscousMeshDamping as ViscousMeshDamping,
    )
    from ._family import (
        AbstractForcedFamily as AbstractForcedFamily,
        ForcedFamily as ForcedFamily,
        ModelFamily as ModelFamily,
    )
    from ._helical_pair import (
        LENGTH_SCALE as LENGTH_SCALE,
        STATE_NAMES as STATE_NAMES,
        HelicalPairDynamics as HelicalPairDynamics,
        NondimensionalSystem as NondimensionalSystem,
        contact_gate as contact_gate,
        dead_zone as dead_zone,
    )
    from ._modal import (
        CampbellData as CampbellData,
        Modes as Modes,
        campbell as campbell,
        linear_matrices as linear_matrices,
        modes as modes,
    )
    from ._model import AbstractGearModel as AbstractGearModel
    from ._pair_parameters import parameter_names as parameter_names
    from ._train import (
        Body as Body,
        Excitation as Excitation,
        GearTrain as GearTrain,
        Mesh as Mesh,
        Shaft as Shaft,
        TrainModes as TrainModes,
        TrainSystem as TrainSystem,
        faulty_train as faulty_train,
        train_modes as train_modes,
    )
    from ._train_parameters import (
        train_parameter_names as train_parameter_names,
    )

__getattr__, __dir__, __all__ = lazy_exports(__name__, __file__)
