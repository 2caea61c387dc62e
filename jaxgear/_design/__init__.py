"""Design and calibration: band objectives, screening, gradient design, calibration.

The public names are imported on first use (`jaxgear._lazy`)."""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports


if TYPE_CHECKING:
    from ._bodies import GearBodies as GearBodies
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
    from ._objectives import (
        BandResponse as BandResponse,
        IrregularMotionError as IrregularMotionError,
        VibrationMeasures as VibrationMeasures,
        band_objective as band_objective,
        band_response as band_response,
        spectral_radius as spectral_radius,
        vibration_measures as vibration_measures,
    )
    from ._optimise import (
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
    from ._robust import (
        AbstractAttractorChoice as AbstractAttractorChoice,
        AttractorSearch as AttractorSearch,
        BasinWeighted as BasinWeighted,
        FromRest as FromRest,
        SingleOrbit as SingleOrbit,
        WorstAttractor as WorstAttractor,
    )
    from ._screening import (
        DesignPoints as DesignPoints,
        Screening as Screening,
        ScreeningHorizon as ScreeningHorizon,
        evaluate_designs as evaluate_designs,
        evaluate_points as evaluate_points,
        grid_designs as grid_designs,
        screen as screen,
        sobol_designs as sobol_designs,
    )

__getattr__, __dir__, __all__ = lazy_exports(__name__, __file__)
