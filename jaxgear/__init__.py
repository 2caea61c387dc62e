"""jaxgear: differentiable helical-gear dynamics on JAX.

The public names are imported on first use (PEP 562 `__getattr__`): `import jaxgear` and
`jaxgear --version` load no JAX; `jaxgear.sweep` imports `jaxgear._sweep` (and JAX) when
it is first looked up. The names and their modules are the imports in the
`TYPE_CHECKING` block below, which type checkers read as plain re-exports.
"""

import ast
import importlib
import importlib.metadata
from pathlib import Path
from typing import TYPE_CHECKING


if TYPE_CHECKING:
    from ._analysis import (
        Motion as Motion,
        ResponseSummary as ResponseSummary,
        SignalStats as SignalStats,
        Spectrum as Spectrum,
        amplitude_spectrum as amplitude_spectrum,
        bearing_forces as bearing_forces,
        classify_motion as classify_motion,
        housing_acceleration as housing_acceleration,
        largest_lyapunov_exponent as largest_lyapunov_exponent,
        lyapunov_exponent as lyapunov_exponent,
        mesh_deflection_and_force as mesh_deflection_and_force,
        phase_portrait as phase_portrait,
        poincare_period as poincare_period,
        poincare_section as poincare_section,
        signal_stats as signal_stats,
        summarise as summarise,
        time_history as time_history,
    )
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
    from ._calibration import (
        CALIBRATION_HORIZON as CALIBRATION_HORIZON,
        Calibration as Calibration,
        CalibrationProblem as CalibrationProblem,
        CalibrationSearch as CalibrationSearch,
        Landmark as Landmark,
        MeasuredCurve as MeasuredCurve,
        UnknownInput as UnknownInput,
        assess as assess,
        calibrate as calibrate,
        evaluate_candidates as evaluate_candidates,
        load_problem as load_problem,
    )
    from ._config import (
        gear_pair_from_config as gear_pair_from_config,
        load_config as load_config,
        preset_names as preset_names,
        preset_path as preset_path,
    )
    from ._contact import (
        AbstractDeadZone as AbstractDeadZone,
        AbstractMeshDamping as AbstractMeshDamping,
        ContactMeshDamping as ContactMeshDamping,
        ExactDeadZone as ExactDeadZone,
        SmoothDeadZone as SmoothDeadZone,
        ViscousMeshDamping as ViscousMeshDamping,
    )
    from ._continuation import (
        BIFURCATION_LABELS as BIFURCATION_LABELS,
        AbstractForcedFamily as AbstractForcedFamily,
        BifurcationCurve as BifurcationCurve,
        Branch as Branch,
        ContinuationOptions as ContinuationOptions,
        Crossings as Crossings,
        FoldCurve as FoldCurve,
        ForcedFamily as ForcedFamily,
        ModelFamily as ModelFamily,
        ModelParameter as ModelParameter,
        continue_fold as continue_fold,
        continue_orbits as continue_orbits,
        continue_period_doubling as continue_period_doubling,
        continue_response as continue_response,
        orbits_at as orbits_at,
        switch_period_doubling as switch_period_doubling,
    )
    from ._dataset import (
        FAULTS as FAULTS,
        fault_conditions as fault_conditions,
        fault_dataset as fault_dataset,
    )
    from ._design import (
        DEFAULT_MARGIN as DEFAULT_MARGIN,
        DesignResult as DesignResult,
        DesignSpace as DesignSpace,
        Evaluation as Evaluation,
        History as History,
        design_objective as design_objective,
        grid_check as grid_check,
        margin_violation as margin_violation,
        max_axial_force as max_axial_force,
        min_field as min_field,
        optimize as optimize,
        value_and_gradient as value_and_gradient,
    )
    from ._diagnostics import (
        Indicators as Indicators,
        angle_resample as angle_resample,
        crest_factor as crest_factor,
        difference_signal as difference_signal,
        fm0 as fm0,
        fm4 as fm4,
        hann_window as hann_window,
        indicators as indicators,
        kurtosis as kurtosis,
        na4 as na4,
        order_spectrum as order_spectrum,
        regular_signal as regular_signal,
        residual_signal as residual_signal,
        rms as rms,
        sideband_level as sideband_level,
        time_synchronous_average as time_synchronous_average,
    )
    from ._dynamics_config import (
        dynamics_from_config as dynamics_from_config,
        simulate_options as simulate_options,
    )
    from ._faulty_tvms import (
        FaultyMeshStiffness as FaultyMeshStiffness,
        faulty_mesh_stiffness as faulty_mesh_stiffness,
    )
    from ._fourier import FourierSeries as FourierSeries, fourier_fit as fourier_fit
    from ._geometry import (
        Gear as Gear,
        GearGeometry as GearGeometry,
        GearPair as GearPair,
        PairGeometry as PairGeometry,
        check_geometry as check_geometry,
        involute as involute,
        pair_geometry as pair_geometry,
    )
    from ._hybrid import METHOD_NAMES as METHOD_NAMES, hybrid_diagram as hybrid_diagram
    from ._iso6336 import IsoStiffness as IsoStiffness, iso_mesh_stiffness as iso_mesh_stiffness
    from ._mesh_stiffness import (
        AbstractMeshStiffness as AbstractMeshStiffness,
        ConstantMeshStiffness as ConstantMeshStiffness,
        FourierMeshStiffness as FourierMeshStiffness,
        SliceMeshStiffness as SliceMeshStiffness,
        TabulatedMeshStiffness as TabulatedMeshStiffness,
    )
    from ._modal import (
        CampbellData as CampbellData,
        Modes as Modes,
        campbell as campbell,
        linear_matrices as linear_matrices,
        modes as modes,
    )
    from ._model import (
        LENGTH_SCALE as LENGTH_SCALE,
        STATE_NAMES as STATE_NAMES,
        HelicalPairDynamics as HelicalPairDynamics,
        NondimensionalSystem as NondimensionalSystem,
        contact_gate as contact_gate,
        dead_zone as dead_zone,
    )
    from ._modifications import (
        PairModification as PairModification,
        ToothModification as ToothModification,
        separation as separation,
    )
    from ._modified_mesh import ModifiedMeshStiffness as ModifiedMeshStiffness
    from ._objectives import (
        BandResponse as BandResponse,
        IrregularMotionError as IrregularMotionError,
        VibrationMeasures as VibrationMeasures,
        band_objective as band_objective,
        band_response as band_response,
        spectral_radius as spectral_radius,
        vibration_measures as vibration_measures,
    )
    from ._order_map import (
        short_time_order_spectrum as short_time_order_spectrum,
        spectrogram as spectrogram,
        tracked_orders as tracked_orders,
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
    from ._runup import (
        AbstractRunUpOutput as AbstractRunUpOutput,
        AccelerationOutput as AccelerationOutput,
        BearingForceOutput as BearingForceOutput,
        DTEOutput as DTEOutput,
        MeshForceOutput as MeshForceOutput,
        RunUpResponse as RunUpResponse,
        RunUpSystem as RunUpSystem,
        load_runup as load_runup,
        runup as runup,
        runup_dataset as runup_dataset,
        save_runup as save_runup,
        simulate_runup as simulate_runup,
        simulate_runups as simulate_runups,
    )
    from ._screening import (
        DesignPoints as DesignPoints,
        Horizon as Horizon,
        Screening as Screening,
        evaluate_designs as evaluate_designs,
        evaluate_points as evaluate_points,
        grid_designs as grid_designs,
        screen as screen,
        sobol_designs as sobol_designs,
    )
    from ._solve import (
        Response as Response,
        SimulationError as SimulationError,
        integrate as integrate,
        simulate as simulate,
    )
    from ._stiffness import (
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
    from ._sweep import (
        MOTION_NAMES as MOTION_NAMES,
        Diffrax as Diffrax,
        Queue as Queue,
        load_sweep as load_sweep,
        parameter_names as parameter_names,
        save_sweep as save_sweep,
        sweep as sweep,
    )
    from ._tooth_condition import (
        ToothCondition as ToothCondition,
        ToothConditions as ToothConditions,
    )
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
    from ._train_config import (
        load_train_config as load_train_config,
        train_from_config as train_from_config,
    )
    from ._train_parameters import train_parameter_names as train_parameter_names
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


def _exports() -> dict[str, str]:
    """Public name -> private module, from the `TYPE_CHECKING` imports of this file."""
    tree = ast.parse(Path(__file__).read_text(encoding="utf-8"))
    block = next(node for node in tree.body if isinstance(node, ast.If))
    return {
        alias.asname or alias.name: node.module
        for node in block.body
        if isinstance(node, ast.ImportFrom)
        for alias in node.names
    }


_EXPORTS = _exports()
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'jaxgear' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # found directly from now on
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})


try:
    __version__ = importlib.metadata.version("jaxgear")
except importlib.metadata.PackageNotFoundError:  # pragma: no cover
    __version__ = "0.0.0+unknown"
