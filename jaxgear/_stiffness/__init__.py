"""Mesh stiffness: the potential-energy slices, the TVMS along the contact lines, its
Fourier form, ISO 6336, the interchangeable mesh-stiffness models, faulty and modified
teeth and the static transmission error.

The public names are imported on first use (`jaxgear._lazy`)."""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports


if TYPE_CHECKING:
    from ._faulty_tvms import (
        FaultyMeshStiffness as FaultyMeshStiffness,
        faulty_mesh_stiffness as faulty_mesh_stiffness,
    )
    from ._fourier import (
        FourierSeries as FourierSeries,
        fourier_fit as fourier_fit,
    )
    from ._iso6336 import (
        IsoStiffness as IsoStiffness,
        iso_mesh_stiffness as iso_mesh_stiffness,
    )
    from ._mesh_stiffness import (
        AbstractMeshStiffness as AbstractMeshStiffness,
        ConstantMeshStiffness as ConstantMeshStiffness,
        FourierMeshStiffness as FourierMeshStiffness,
        SliceMeshStiffness as SliceMeshStiffness,
        TabulatedMeshStiffness as TabulatedMeshStiffness,
    )
    from ._modifications import (
        PairModification as PairModification,
        ToothModification as ToothModification,
        separation as separation,
    )
    from ._modified_mesh import (
        ModifiedMeshStiffness as ModifiedMeshStiffness,
    )
    from ._slice import (
        FOUNDATION_FIT_RANGE as FOUNDATION_FIT_RANGE,
        FoundationParameters as FoundationParameters,
        SliceStiffness as SliceStiffness,
        StiffnessQuadrature as StiffnessQuadrature,
        ToothSection as ToothSection,
        check_foundation_fit as check_foundation_fit,
        foundation_parameters as foundation_parameters,
        hertz_stiffness as hertz_stiffness,
        slice_stiffness as slice_stiffness,
        tooth_section as tooth_section,
    )
    from ._transmission_error import (
        FaceQuadrature as FaceQuadrature,
        LoadedContact as LoadedContact,
        kinematic_transmission_error as kinematic_transmission_error,
        loaded_contact as loaded_contact,
        loaded_mesh_stiffness as loaded_mesh_stiffness,
        static_transmission_error as static_transmission_error,
        ste_peak_to_peak as ste_peak_to_peak,
        ste_rms as ste_rms,
    )
    from ._tvms import (
        Direction as Direction,
        PathStiffness as PathStiffness,
        kink_phases as kink_phases,
        mean_mesh_stiffness as mean_mesh_stiffness,
        mean_slice_stiffness as mean_slice_stiffness,
        mesh_stiffness as mesh_stiffness,
        mesh_stiffness_series as mesh_stiffness_series,
        path_stiffness as path_stiffness,
        single_pair_stiffness as single_pair_stiffness,
        sliced_mesh_stiffness as sliced_mesh_stiffness,
        spur_equivalent_pair_stiffness as spur_equivalent_pair_stiffness,
    )

__getattr__, __dir__, __all__ = lazy_exports(__name__, __file__)
