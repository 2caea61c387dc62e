"""Sweeps: brute-force bifurcation diagrams and maps, their chunk stores, run-ups, fault
datasets, continuation of periodic orbits (by shooting or harmonic balance) and hybrid diagrams.

The public names are imported on first use (`jaxgear._lazy`)."""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports


if TYPE_CHECKING:
    from ._chunk import AbstractEngine as AbstractEngine, Diffrax as Diffrax, Queue as Queue
    from ._continuation import (
        BIFURCATION_LABELS as BIFURCATION_LABELS,
        BifurcationCurve as BifurcationCurve,
        Branch as Branch,
        ContinuationOptions as ContinuationOptions,
        Crossings as Crossings,
        FoldCurve as FoldCurve,
        ModelParameter as ModelParameter,
        continue_fold as continue_fold,
        continue_orbits as continue_orbits,
        continue_period_doubling as continue_period_doubling,
        continue_response as continue_response,
        orbits_at as orbits_at,
        switch_period_doubling as switch_period_doubling,
    )
    from ._curve_family import (
        CurveFamily as CurveFamily,
        continue_family as continue_family,
        continue_response_family as continue_response_family,
    )
    from ._dataset import (
        FAULTS as FAULTS,
        fault_conditions as fault_conditions,
        fault_dataset as fault_dataset,
    )
    from ._fold_point import (
        FoldPoint as FoldPoint,
        fold_of as fold_of,
        fold_point as fold_point,
    )
    from ._harmonic_balance import (
        HarmonicBalance as HarmonicBalance,
        HarmonicOrbit as HarmonicOrbit,
        harmonic_balance as harmonic_balance,
    )
    from ._hybrid import (
        METHOD_NAMES as METHOD_NAMES,
        hybrid_diagram as hybrid_diagram,
    )
    from ._orbit_method import (
        AbstractOrbitMethod as AbstractOrbitMethod,
        Shooting as Shooting,
    )
    from ._point import MOTION_NAMES as MOTION_NAMES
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
    from ._series_stability import (
        AbstractSeriesStability as AbstractSeriesStability,
        HillStability as HillStability,
        MonodromyStability as MonodromyStability,
    )
    from ._sweeps import load_sweep as load_sweep, save_sweep as save_sweep, sweep as sweep

__getattr__, __dir__, __all__ = lazy_exports(__name__, __file__)
