"""Analysis of responses: motion classification, Lyapunov exponents, fault diagnosis
signals and order maps.

The public names are imported on first use (`jaxgear._lazy`)."""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports


if TYPE_CHECKING:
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
    from ._order_map import (
        short_time_order_spectrum as short_time_order_spectrum,
        spectrogram as spectrogram,
        tracked_orders as tracked_orders,
    )
    from ._response import (
        ContactFractions as ContactFractions,
        Motion as Motion,
        ResponseSummary as ResponseSummary,
        SignalStats as SignalStats,
        Spectrum as Spectrum,
        amplitude_spectrum as amplitude_spectrum,
        bearing_forces as bearing_forces,
        classify_motion as classify_motion,
        contact_fractions as contact_fractions,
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

__getattr__, __dir__, __all__ = lazy_exports(__name__, __file__)
