"""Response analysis (docs/analysis.md): time histories, spectra, phase portraits,
Poincare samples, dynamic transmission error and mesh force, motion classification and
the largest Lyapunov exponent."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Literal, NamedTuple

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, PyTree

from .._custom_types import Scalar
from .._dynamics._helical_pair import STATE_NAMES
from .._solve._simulate import DEFAULT_SOLVER, DEFAULT_STEPSIZE_CONTROLLER, Response


MotionKind = Literal["period", "quasi-periodic", "chaotic", "unsettled"]
CHAOS_THRESHOLD = 0.01
"""Largest Lyapunov exponent per mesh period above which an aperiodic motion is called
chaotic (1 % growth of a perturbation per period); below minus it, unsettled; between,
quasi-periodic."""
MAX_PERIOD = 32
"""The longest period (in mesh periods) the motion classifier looks for by default; it
needs more Poincare samples (kept periods) than that."""


def _state_index(state: int | str) -> int:
    if isinstance(state, str):
        if state not in STATE_NAMES:
            raise ValueError(f"unknown state {state!r}; states: {', '.join(STATE_NAMES)}")
        return STATE_NAMES.index(state)
    if not 0 <= state < len(STATE_NAMES):
        raise ValueError(f"state index must lie in [0, {len(STATE_NAMES)}), got {state}")
    return state


def time_history(response: Response, state: int | str = "y1") -> tuple[Array, Array]:
    """`(t, value)` of one state over the kept window (s and m or m/s)."""
    return response.ts, response.ys[..., _state_index(state)]


def phase_portrait(response: Response, state: int | str = "y1") -> tuple[Array, Array]:
    """`(displacement, velocity)` of a coordinate over the kept window (m, m/s);
    `state` names the displacement (`"y1"`, ..., `"x"`)."""
    i = _state_index(state) % 5
    return response.ys[..., i], response.ys[..., i + 5]


def poincare_section(response: Response, state: int | str = "y1") -> tuple[Array, Array]:
    """The stroboscopic Poincare samples `(displacement, velocity)` of a coordinate, one
    per mesh period (m, m/s)."""
    i = _state_index(state) % 5
    return response.poincare_ys[..., i], response.poincare_ys[..., i + 5]


def mesh_deflection_and_force(response: Response) -> tuple[Array, Array]:
    """Dynamic transmission error (the mesh deflection `delta` along the normal in the
    plane of action, m) and dynamic mesh force (N) over the kept window, shape `(time,)`."""
    system = response.model.nondimensional()
    taus = response.ts * system.time_scale
    u = system.to_nondimensional(response.ys)
    delta, force = jax.vmap(system.mesh)(taus, u)
    return delta * system.length_scale, force * system.force_scale


def bearing_forces(response: Response) -> Array:
    """Dynamic bearing forces (N) over the kept window, `(time, body, 2)`: for each gear
    body, along the line of action (`y`) and along the axis (`z`), `k q + c dq/dt` of its
    bearings (the static part included). For a `HelicalPairDynamics` the bodies are the
    pinion and the gear; for a `GearTrain` its bodies in order."""
    return bearing_forces_at(response.model, response.ys)


def bearing_forces_at(model, y: Array) -> Array:
    """`bearing_forces` of the SI states `y` (`(..., state)`) of `model` (a pair or a
    `GearTrain`: `model.bearing_matrices()`), `(..., body, 2)`."""
    k, c = model.bearing_matrices()
    n_t, n = k.shape[0], model.n_states // 2
    lead = (1,) * (y.ndim - 1)
    force = y[..., :n_t] * k[:n_t].reshape(lead + (n_t,)) + y[..., n : n + n_t] * c[:n_t].reshape(
        lead + (n_t,)
    )
    return force.reshape(force.shape[:-1] + (n_t // 2, 2))


def housing_acceleration(response: Response, housing_mass: float = 20.0) -> Array:
    """A housing-acceleration proxy (m/s^2) over the kept window, `(time,)`: the sum of the
    dynamic bearing forces of all bodies along the line of action, about their mean, over
    `housing_mass` (kg): the acceleration of a rigid housing of that mass on which only
    the bearing forces act."""
    total = jnp.sum(bearing_forces(response)[..., 0], -1)
    return (total - jnp.mean(total, -1, keepdims=True)) / housing_mass


class SignalStats(eqx.Module):
    """Summary of a signal over the kept window (its unit). `rms` and `peak_to_peak` are the
    RMS and the range of the fluctuation about the mean (the vibration figures);
    `max_abs` is the largest absolute value of the signal itself, offsets included (the
    mesh deflection carries the backlash and the static deflection)."""

    mean: Scalar
    rms: Scalar
    max_abs: Scalar
    peak_to_peak: Scalar


def signal_stats(x: Float[Array, " time"]) -> SignalStats:
    """`SignalStats` of a uniformly sampled signal."""
    mean = jnp.mean(x, -1)
    rms = jnp.sqrt(jnp.mean((x - mean[..., None]) ** 2, -1))
    return SignalStats(mean, rms, jnp.max(jnp.abs(x), -1), jnp.max(x, -1) - jnp.min(x, -1))


class Spectrum(eqx.Module):
    """One-sided amplitude spectrum: `frequency` (Hz), `order` (multiples of the mesh
    frequency) and `amplitude` (the signal's unit; a sinusoid of amplitude `A` on a bin
    shows `A`)."""

    frequency: Float[Array, " bin"]
    order: Float[Array, " bin"]
    amplitude: Float[Array, " bin"]


def amplitude_spectrum(response: Response, signal: int | str | Array = "y1") -> Spectrum:
    """Amplitude spectrum of a state (name or index) or of a signal sampled at
    `response.ts`, over the kept window without its end point (a whole number of mesh
    periods, so mesh harmonics and subharmonics of even order fall on bins; rectangular
    window). The mean is removed."""
    if isinstance(signal, (int, str)):
        signal = response.ys[..., _state_index(signal)]
    x = jnp.asarray(signal)[..., :-1]
    n = x.shape[-1]
    dt = response.ts[1] - response.ts[0]
    x = x - jnp.mean(x, -1, keepdims=True)
    amplitude = jnp.abs(jnp.fft.rfft(x, axis=-1)) * 2 / n
    frequency = jnp.arange(amplitude.shape[-1], dtype=x.dtype) / (n * dt)
    return Spectrum(frequency, frequency * response.mesh_period, amplitude)


def poincare_period(
    response: Response, *, tolerance: float = 1e-3, max_period: int = MAX_PERIOD
) -> Array:
    """The smallest `n <= max_period` with `P[k + n] = P[k]` for all Poincare samples `P`
    (each state scaled by its peak-to-peak range over the dense kept window, equality
    within `tolerance`), or 0 if there is none. Works under `jit`/`vmap`."""
    scale = jnp.max(response.ys, -2) - jnp.min(response.ys, -2)
    return period_of_samples(
        response.poincare_ys, scale, tolerance=tolerance, max_period=max_period
    )


@functools.partial(jax.jit, static_argnames="max_period")
def period_of_samples(
    samples: Float[Array, "*batch sample state"],
    scale: Float[Array, "*batch state"],
    *,
    tolerance: float = 1e-3,
    max_period: int = MAX_PERIOD,
) -> Array:
    """`poincare_period` of Poincare `samples`, each state scaled by `scale` (its
    peak-to-peak range over the kept window)."""
    scale = jnp.where(scale > 0, scale, 1.0)
    points = samples / scale[..., None, :]
    n_points = points.shape[-2]
    if max_period >= n_points:
        raise ValueError(f"need more than {max_period} Poincare samples, got {n_points}")
    lags = jnp.arange(1, max_period + 1)

    def mismatch(lag):
        shifted = jnp.roll(points, -lag, axis=-2)
        valid = jnp.arange(n_points) < n_points - lag
        diff = jnp.max(jnp.abs(shifted - points), -1)
        return jnp.max(jnp.where(valid, diff, 0.0), -1)

    errors = jax.vmap(mismatch, out_axes=-1)(lags)
    periodic = errors < tolerance
    first = jnp.argmax(periodic, -1)
    return jnp.where(jnp.any(periodic, -1), lags[first], 0)


def lyapunov_exponent(
    vector_field: Callable[[Scalar, PyTree, PyTree], PyTree],
    y0: Float[Array, " state"],
    *,
    period: float | Scalar,
    n_periods: int,
    t0: float | Scalar = 0.0,
    args: PyTree = None,
    transient_periods: int = 0,
    solver: diffrax.AbstractSolver = DEFAULT_SOLVER,
    stepsize_controller: diffrax.AbstractStepSizeController = DEFAULT_STEPSIZE_CONTROLLER,
    max_steps: int = 100_000,
) -> tuple[Scalar, Float[Array, " period"]]:
    """Largest Lyapunov exponent of `dy/dt = vector_field(t, y, args)` from the variational
    equations: the tangent `v` solves `dv/dt = J(t, y) v` by `jax.jvp` through the vector
    field, integrated beside `y` and renormalised once per `period` (Benettin's method).

    **Arguments:**

    - `vector_field`: a diffrax-style vector field over a flat state, shape `(n,)`.
    - `y0`: initial state (on or near the attractor), shape `(n,)`.
    - `period`: renormalisation interval (the forcing period for forced systems), in the
      time unit of `vector_field`. `n_periods`: intervals averaged (static).
    - `transient_periods`: intervals run first to align the tangent, not averaged.
    - `solver`, `stepsize_controller`, `max_steps` (per interval): diffrax options.

    **Returns:** `(exponent, running)`: the exponent (per time unit of `vector_field`), the
    least-squares slope of the accumulated log-growth over the averaged intervals (free of
    the `1/n` bias of the plain average), and the plain running average after each
    interval, shape `(n_periods,)`.
    """

    def augmented(t, state, args):
        y, v = state
        return jax.jvp(lambda z: vector_field(t, z, args), (y,), (v,))

    y0 = jnp.asarray(y0)
    v0 = jnp.ones_like(y0) / jnp.sqrt(jnp.asarray(y0.size, y0.dtype))
    period = jnp.asarray(period, y0.dtype)
    term = diffrax.ODETerm(augmented)

    def step(carry, k):
        y, v = carry
        start = t0 + k * period
        solution = diffrax.diffeqsolve(
            term,
            solver,
            t0=start,
            t1=start + period,
            dt0=period / 16,
            y0=(y, v),
            args=args,
            stepsize_controller=stepsize_controller,
            max_steps=max_steps,
        )
        y1, v1 = jax.tree_util.tree_map(lambda x: x[-1], solution.ys)
        growth = jnp.linalg.norm(v1)
        return (y1, v1 / growth), jnp.log(growth)

    total = transient_periods + n_periods
    _, logs = jax.lax.scan(step, (y0, v0), jnp.arange(total, dtype=y0.dtype))
    logs = logs[transient_periods:]
    k = jnp.arange(1, n_periods + 1, dtype=y0.dtype)
    running = jnp.cumsum(logs) / (k * period)
    return log_growth_slope(logs) / period, running


def log_growth_slope(logs: Float[Array, "*batch period"]) -> Array:
    """The growth rate per period of a tangent from its per-period log-growths `logs`
    (last axis): the least-squares slope of their running sum against the period count.

    The accumulated log-growth is `lambda k T + C`, `C` set by how the initial tangent
    projects on the attractor's directions. The plain average `sum / (n T)` carries a
    `C / (n T)` bias that decays slowly when exponents lie close together (about 10 % on the
    preset's test case); the slope, with `C` as intercept, removes it. One period: the log
    itself. The one estimator of `simulate`'s analysis and of both sweep engines."""
    n = logs.shape[-1]
    growth = jnp.cumsum(logs, -1)
    if n == 1:
        return growth[..., 0]
    k = jnp.arange(1, n + 1, dtype=logs.dtype)
    centred = jnp.reshape(k - jnp.mean(k), (1,) * (growth.ndim - 1) + (n,))
    mean = jnp.mean(growth, -1)
    return jnp.sum(centred * (growth - mean[..., None]), -1) / jnp.sum(centred**2)


@eqx.filter_jit
def _model_lyapunov(response, n_periods, transient_periods, solver, stepsize_controller):
    model = response.model
    system = model.nondimensional()
    period = system.time_scale * model.mesh_period
    tau0 = response.poincare_ts[0] * system.time_scale
    u0 = system.to_nondimensional(response.poincare_ys[0])
    exponent, running = lyapunov_exponent(
        system,
        u0,
        period=period,
        n_periods=n_periods,
        t0=tau0,
        transient_periods=transient_periods,
        solver=solver,
        stepsize_controller=stepsize_controller,
    )
    return exponent * system.time_scale, running * system.time_scale


def largest_lyapunov_exponent(
    response: Response,
    *,
    n_periods: int | None = None,
    transient_periods: int = 10,
    solver: diffrax.AbstractSolver = DEFAULT_SOLVER,
    stepsize_controller: diffrax.AbstractStepSizeController = DEFAULT_STEPSIZE_CONTROLLER,
) -> tuple[Scalar, Float[Array, " period"]]:
    """Largest Lyapunov exponent (1/s) of the model's motion, from the first Poincare
    sample of `response` over `n_periods` mesh periods (default: as many as were kept),
    renormalised once per mesh period (see `lyapunov_exponent`). Returns the exponent and
    its running estimate."""
    if n_periods is None:
        n_periods = response.poincare_ts.shape[-1]
    return _model_lyapunov(response, n_periods, transient_periods, solver, stepsize_controller)


class Motion(NamedTuple):
    """A motion class: `kind` ("period", "quasi-periodic", "chaotic" or "unsettled"), `period` (n of
    period-n, else `None`) and the largest Lyapunov exponent (1/s, or `None`)."""

    kind: MotionKind
    period: int | None
    lyapunov: float | None

    @property
    def label(self) -> str:
        return f"period-{self.period}" if self.kind == "period" else self.kind


def classify_motion(
    response: Response,
    lyapunov: float | Array | None = None,
    *,
    tolerance: float = 1e-3,
    max_period: int = MAX_PERIOD,
    chaos_threshold: float = CHAOS_THRESHOLD,
) -> Motion:
    """Classify the kept motion from its Poincare samples: period-n if the samples repeat
    with period `n <= max_period` (see `poincare_period`); otherwise chaotic if the largest
    Lyapunov exponent exceeds `chaos_threshold` per mesh period, unsettled if it is below
    `-chaos_threshold` (an attracting motion that has not yet repeated: still converging at
    the end of the window, or of period above `max_period`), else quasi-periodic (an
    exponent near zero, as on a torus).

    **Arguments:**

    - `response`: an unbatched `Response`.
    - `lyapunov`: the largest exponent (1/s); computed with `largest_lyapunov_exponent`
      when needed and not given.

    **Returns:** a `Motion`.
    """
    period = int(poincare_period(response, tolerance=tolerance, max_period=max_period))
    if period and lyapunov is None:
        return Motion("period", period, None)
    if lyapunov is None:
        lyapunov, _ = largest_lyapunov_exponent(response)
    lyapunov = float(lyapunov)
    if period:
        return Motion("period", period, lyapunov)
    per_period = lyapunov * float(response.mesh_period)
    kind: MotionKind = "chaotic" if per_period > chaos_threshold else "quasi-periodic"
    if per_period < -chaos_threshold:
        kind = "unsettled"
    return Motion(kind, None, lyapunov)


class ContactFractions(NamedTuple):
    """Shares of the kept samples in which the teeth are in contact on the drive flank
    (`delta > b`), apart inside the backlash (`|delta| <= b`), and on the back flank
    (`delta < -b`), `b` the half backlash: the three states of the dead zone. Back-flank
    impacts are what lets the backlash change the motion."""

    drive: float
    apart: float
    back: float


def contact_fractions(
    response: Response, delta: Float[Array, " time"] | None = None
) -> ContactFractions:
    """The `ContactFractions` of an unbatched `Response` of a pair (`delta`, its mesh
    deflection, when already computed)."""
    if delta is None:
        delta = mesh_deflection_and_force(response)[0]
    delta = np.asarray(delta)
    b = float(response.model.backlash)
    back, drive = float(np.mean(delta < -b)), float(np.mean(delta > b))
    return ContactFractions(drive, 1.0 - drive - back, back)


class ResponseSummary(NamedTuple):
    """What `jaxgear simulate` reports: the motion, the largest Lyapunov exponent (1/s),
    the statistics of the dynamic transmission error (m) and mesh force (N), and the
    shares of time on each flank (`ContactFractions`)."""

    motion: Motion
    dte: SignalStats
    mesh_force: SignalStats
    contact: ContactFractions

    def as_dict(self) -> dict:
        return {
            "motion": self.motion.kind,
            "period": self.motion.period,
            "lyapunov": self.motion.lyapunov,
            "dte_rms": float(self.dte.rms),
            "dte_peak_to_peak": float(self.dte.peak_to_peak),
            "dte_max_abs": float(self.dte.max_abs),
            "mesh_force_rms": float(self.mesh_force.rms),
            "mesh_force_peak_to_peak": float(self.mesh_force.peak_to_peak),
            "mesh_force_max_abs": float(self.mesh_force.max_abs),
            "drive_flank_fraction": self.contact.drive,
            "apart_fraction": self.contact.apart,
            "back_flank_fraction": self.contact.back,
        }


def summarise(response: Response, *, lyapunov: bool = True) -> ResponseSummary:
    """Classification (with the Lyapunov exponent when `lyapunov`), and DTE and mesh-force
    statistics of an unbatched `Response`."""
    exponent = largest_lyapunov_exponent(response)[0] if lyapunov else None
    motion = classify_motion(response, exponent)
    delta, force = mesh_deflection_and_force(response)
    return ResponseSummary(
        motion, signal_stats(delta), signal_stats(force), contact_fractions(response, delta)
    )
