"""Vibration measures of the gear pair over a speed band, as differentiable functions of
the model, from the periodic steady state or from a finite-horizon simulation.

Two ways to the response, because long trajectories of a nonlinear system are hard to
differentiate:

- `method="periodic"`: the period-1 (or period-n) orbit by shooting
  (`jaxgear._solve._periodic.periodic_response`), differentiated by the implicit function
  theorem in forward mode (`jax.jvp`/`jax.jacfwd`). Exact for periodic responses; needs
  no backpropagation through transients. Points whose orbit is not found or not stable
  (a Floquet multiplier outside the unit circle) are flagged: the simulated motion there
  is not that orbit.
- `method="transient"`: `simulate` over `transient_periods + kept_periods` mesh periods
  from the static equilibrium, differentiated in reverse mode (`jax.grad`) through
  `diffrax.RecursiveCheckpointAdjoint`. Its memory is that of the checkpoints
  (`compiled_memory` reports it). For chaotic motion the gradient of one trajectory
  grows like `exp(lambda t)` and means nothing: `lyapunov_exponents` flags it.

Speeds are evaluated with `jax.vmap`; the band objective is the weighted mean of one
measure over the speeds.
"""

from collections.abc import Callable, Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._analysis._response import CHAOS_THRESHOLD, largest_lyapunov_exponent
from .._custom_types import Scalar
from .._dynamics._helical_pair import HelicalPairDynamics
from .._dynamics._train import GearTrain
from .._solve._periodic import (
    ORBIT_STEPSIZE_CONTROLLER,
    STABILITY_LABELS,
    PeriodicResponse,
    describe_multipliers,
    period_map,
    periodic_response,
    stability_code,
)
from .._solve._simulate import simulate
from .._sweep._orbit_method import AbstractOrbitMethod
from .._sweep._orbit_response import orbit_response


MEASURES = (
    "dte_rms",
    "dte_peak_to_peak",
    "mesh_force_rms",
    "dynamic_factor",
    "pinion_acceleration_rms",
    "axial_force_max_abs",
)
"""Names of the fields of `VibrationMeasures` usable as a band objective."""


class IrregularMotionError(RuntimeError):
    """The response at some speeds is not a stable periodic orbit (no orbit found, an
    unstable orbit, a positive Lyapunov exponent or a diverging gradient): derivatives
    of a single trajectory there are not a design sensitivity."""


class VibrationMeasures(eqx.Module):
    """Vibration measures of one response window (each a scalar, or shape `(speed,)` for
    a band).

    - `dte_rms`: RMS of the dynamic transmission error (the mesh deflection `delta`)
      about its mean, m. `dte_peak_to_peak`: its range over the samples, m.
    - `mesh_force_rms`: RMS of the dynamic mesh force about its mean, N.
    - `dynamic_factor`: largest mesh force over the static mesh force
      `T1 / (r_b1 cos beta_b)` (ISO's `K_v` in spirit), dimensionless.
    - `pinion_acceleration_rms`: RMS of the pinion's acceleration along the line of action
      `y1''` (the bearing-housing signal), m/s^2.
    - `axial_force_max_abs`: largest axial force on the pinion bearing `|k1z z1 + c1z z1'|`,
      N (static part `T1 tan(beta_b) / r_b1` included).
    """

    dte_rms: Array
    dte_peak_to_peak: Array
    mesh_force_rms: Array
    dynamic_factor: Array
    pinion_acceleration_rms: Array
    axial_force_max_abs: Array


def _rms(x):
    """RMS about the mean along the leading (time) axis."""
    return jnp.sqrt(jnp.mean((x - jnp.mean(x, 0, keepdims=True)) ** 2, 0))


def combine_meshes(values: ArrayLike, *, largest: bool = False) -> Array:
    """One figure of a train from per-mesh figures (mesh axis last): the root mean square
    over the meshes, or with `largest` their maximum (for a largest absolute value). A
    pair's figures (no mesh axis) pass unchanged, so a one-mesh train and its pair give
    the same number. The single place where jaxgear's band objectives, screenings and
    calibrations reduce the meshes of a train."""
    values = jnp.asarray(values)
    if values.ndim == 0:
        return values
    return jnp.max(values, -1) if largest else jnp.sqrt(jnp.mean(values**2, -1))


def vibration_measures(
    model: HelicalPairDynamics | GearTrain,
    ts: Float[Array, " time"],
    ys: Float[Array, "time state"],
) -> VibrationMeasures:
    """`VibrationMeasures` of SI states `ys` at times `ts` (s), uniformly sampled over a
    whole number of mesh periods (section periods for a train), end point excluded (so
    means and RMS are unbiased). Differentiable in the model and the states.

    For a `GearTrain` each mesh's figure is combined by `combine_meshes` (RMS over the
    meshes; the dynamic factor the largest), the "pinion" is the input body, and its
    acceleration and axial force are those of the input body's bearings."""
    system = model.nondimensional()
    taus = ts * system.time_scale
    u = system.to_nondimensional(ys)
    delta, force = jax.vmap(system.mesh)(taus, u)
    dte = delta * system.length_scale
    mesh_force = force * system.force_scale
    rate = jax.vmap(system)(taus, u)
    n_dof = ys.shape[1] // 2  # displacements, then velocities
    y_in, kz, cz = model.input_bearing()
    static_force = model.static_mesh_forces()
    acceleration = rate[:, n_dof + y_in] * system.length_scale * system.time_scale**2
    axial = kz * ys[:, y_in + 1] + cz * ys[:, n_dof + y_in + 1]
    return VibrationMeasures(
        dte_rms=combine_meshes(_rms(dte)),
        dte_peak_to_peak=combine_meshes(jnp.max(dte, 0) - jnp.min(dte, 0)),
        mesh_force_rms=combine_meshes(_rms(mesh_force)),
        dynamic_factor=combine_meshes(jnp.max(mesh_force, 0) / static_force, largest=True),
        pinion_acceleration_rms=_rms(acceleration),
        axial_force_max_abs=jnp.max(jnp.abs(axial)),
    )


class BandResponse(eqx.Module):
    """The response of a model over a band of speeds (leading axis `speed`).

    **Fields:**

    - `speeds`: rpm, shape `(speed,)`.
    - `measures`: `VibrationMeasures`, each of shape `(speed,)`.
    - `values`: the per-speed value of the chosen measure, shape `(speed,)`.
    - `states`: an SI state on the attractor at a multiple of the mesh period, shape
      `(speed, state)`: the orbit point (periodic) or the last Poincare sample (transient);
      a warm start for the next design.
    - `regular`: the response can be differentiated meaningfully (periodic: orbit found
      and stable; transient: the solve succeeded and, where computed, the Lyapunov
      exponent is not positive), shape `(speed,)`.
    - `stability_code`: see `jaxgear._solve._periodic.STABILITY_LABELS`, shape `(speed,)`
      (transient: -1).
    - `multipliers`: Floquet multipliers, shape `(speed, state)` (transient: NaN).
    - `successful`: the orbit solve (or the simulation) succeeded, shape `(speed,)`.
    - `spectral_radius`: the largest multiplier modulus, differentiable in the model
      (`spectral_radius`), shape `(speed,)` (transient: NaN).
    """

    speeds: Float[Array, " speed"]
    measures: VibrationMeasures
    values: Float[Array, " speed"]
    states: Float[Array, "speed state"]
    regular: Array
    stability_code: Array
    multipliers: Array
    successful: Array
    spectral_radius: Float[Array, " speed"]

    def describe_irregular(self) -> str:
        """One line per speed whose response is not regular (concrete arrays only)."""
        lines = []
        for i in np.flatnonzero(~np.asarray(self.regular)):
            code = int(self.stability_code[i])
            if not bool(self.successful[i]):
                what = "no periodic orbit found (the motion is not period-n near the guess)"
            elif code > 0:
                what = (
                    f"unstable orbit ({STABILITY_LABELS[code]}; multipliers "
                    f"{describe_multipliers(self.multipliers[i], 2)})"
                )
            else:
                what = "irregular (positive Lyapunov exponent or failed solve)"
            lines.append(f"{float(self.speeds[i]):.6g} rpm: {what}")
        return "\n".join(lines)


Measure = str | Callable[[HelicalPairDynamics, Array, Array], Scalar]


def _measure_fn(measure: Measure):
    if callable(measure):
        return measure
    if measure not in MEASURES:
        raise ValueError(f"unknown measure {measure!r}; measures: {', '.join(MEASURES)}")
    return None


def at_speed(model: HelicalPairDynamics, speed: ArrayLike) -> HelicalPairDynamics:
    """`model` at pinion speed `speed` (rpm)."""
    return eqx.tree_at(lambda m: m.speed, model, jnp.asarray(speed, model.speed.dtype))


def band_response(
    model: HelicalPairDynamics | GearTrain,
    speeds: Float[ArrayLike, " speed"],
    *,
    measure: Measure = "dte_rms",
    method: str = "periodic",
    guesses: Float[Array, "speed state"] | None = None,
    transient_periods: int = 300,
    kept_periods: int = 20,
    samples_per_period: int = 32,
    n_periods: int = 1,
    stepsize_controller: diffrax.AbstractStepSizeController | None = None,
    adjoint: diffrax.AbstractAdjoint = diffrax.RecursiveCheckpointAdjoint(),
    radius_derivatives: bool = True,
    orbits: AbstractOrbitMethod | None = None,
) -> BandResponse:
    """The vibration of `model` at each of `speeds` (by `vmap`), differentiable in the
    model's array fields (forward mode for `method="periodic"`, reverse mode for
    `"transient"`; see the module docstring).

    **Arguments:**

    - `model`: a `HelicalPairDynamics` (`dead_zone="smooth"` for derivatives) or a
      `GearTrain` (a `SmoothDeadZone` on each mesh; periods are its section periods).
    - `speeds`: pinion speeds, rpm, shape `(speed,)`.
    - `measure`: a name in `MEASURES`, or a callable `f(model, ts, ys) -> scalar` of the
      model at one speed and its SI states `ys` at times `ts` (s) over whole mesh
      periods (a user objective).
    - `method`: `"periodic"` or `"transient"`.
    - `guesses`: SI states near the orbits, shape `(speed, state)` (periodic; e.g. the
      `states` of a previous `BandResponse`); default `transient_periods` of simulation.
    - `transient_periods`: periods simulated before the orbit solve (periodic, without
      `guesses`) or discarded (transient). `kept_periods`: periods kept (transient).
    - `samples_per_period`: samples per mesh period for the measures.
    - `n_periods`: the orbit's period in mesh periods (periodic).
    - `stepsize_controller`: default the orbit controller (periodic) or `simulate`'s.
    - `adjoint`: of the transient solve.
    - `radius_derivatives`: whether the spectral radius carries derivatives (periodic;
      `spectral_radius`). Without them it is the same number, and a Jacobian of the band
      skips the two second-order tangent solves a speed that they cost (`optimize` leaves
      them out when neither a margin penalty nor a constraint uses them).
    - `orbits`: how the periodic method represents and solves the orbit: `None` (the
      default), shooting by `periodic_response`; an `AbstractOrbitMethod` such as
      `HarmonicBalance(24)`, its equations solved by `orbit_response` (Newton under the
      implicit-function theorem; for harmonic balance the multipliers are the monodromy's
      along the series, and the spectral radius is their largest modulus, differentiable
      through the eigenvalues). `stepsize_controller` does not apply to it.

    **Returns:** a `BandResponse`.

    **Raises:** `ValueError` for an unknown method or measure, or speeds not a vector.
    """
    fn = _measure_fn(measure)
    speeds = jnp.asarray(speeds, model.speed.dtype)
    if speeds.ndim != 1:
        raise ValueError(f"speeds must be a vector, got shape {speeds.shape}")
    if method not in ("periodic", "transient"):
        raise ValueError(f"method must be 'periodic' or 'transient', got {method!r}")

    def evaluate(m, ts, ys):
        measures = vibration_measures(m, ts, ys)
        value = getattr(measures, measure) if fn is None else fn(m, ts, ys)
        return measures, value

    if orbits is not None and method != "periodic":
        raise ValueError("orbits apply to method='periodic' only")
    options = {} if stepsize_controller is None else {"stepsize_controller": stepsize_controller}

    def by_shooting(speed, guess):
        m = at_speed(model, speed)
        r = periodic_response(
            m,
            guess,
            transient_periods=transient_periods,
            n_periods=n_periods,
            samples=samples_per_period * n_periods,
            **options,
        )
        measures, value = evaluate(r.model, r.ts, r.ys)
        regular = r.orbit.successful & r.orbit.stable
        return (
            measures,
            value,
            r.state,
            regular,
            r.orbit.stability_code,
            r.orbit.multipliers,
            r.orbit.successful,
            spectral_radius(r, differentiable=radius_derivatives, **options),
        )

    def by_orbit_method(speed, guess):
        m = at_speed(model, speed)
        r = orbit_response(
            m,
            orbits,
            guess,
            transient_periods=transient_periods,
            n_periods=n_periods,
            samples=samples_per_period * n_periods,
        )
        measures, value = evaluate(m, r.ts, r.ys)
        code = stability_code(r.multipliers)
        radius = jnp.abs(r.multipliers[0])
        if not radius_derivatives:
            radius = jax.lax.stop_gradient(radius)
        regular = r.successful & (code == 0)
        return measures, value, r.state, regular, code, r.multipliers, r.successful, radius

    if method == "periodic":
        one = by_shooting if orbits is None else by_orbit_method
        if guesses is None:
            out = jax.vmap(lambda s: one(s, None))(speeds)
        else:
            out = jax.vmap(one)(speeds, jnp.asarray(guesses))
        return BandResponse(speeds, *out)

    if guesses is not None:
        raise ValueError("guesses apply to method='periodic' only")

    def transient(speed):
        m = at_speed(model, speed)
        r = simulate(
            m,
            transient_periods=transient_periods,
            kept_periods=kept_periods,
            samples_per_period=samples_per_period,
            adjoint=adjoint,
            throw=False,
            **options,
        )
        measures, value = evaluate(r.model, r.ts[:-1], r.ys[:-1])
        nan = jnp.full((model.n_states,), jnp.nan + 0j)
        return (
            measures,
            value,
            r.poincare_ys[-1],
            r.successful,
            jnp.asarray(-1),
            nan,
            r.successful,
            jnp.full_like(value, jnp.nan),
        )

    return BandResponse(speeds, *jax.vmap(transient)(speeds))


def spectral_radius(
    response: PeriodicResponse,
    *,
    stepsize_controller: diffrax.AbstractStepSizeController = ORBIT_STEPSIZE_CONTROLLER,
    differentiable: bool = True,
) -> Scalar:
    """The largest Floquet multiplier modulus `max |mu|` of a periodic response,
    differentiable (forward and reverse mode) in the model through the orbit.

    `PeriodicOrbit.multipliers` carry no derivatives. Here the multiplier `mu` of largest
    modulus is a simple eigenvalue of the monodromy `M` with right and left eigenvectors
    `v`, `w` (`w v = 1`), so `d mu = w (dM) v`, and `(dM) v` is the derivative of the
    tangent map `M v = dP/du (u*) v` along the orbit `u*(p)` (implicit-function
    derivative) and the parameters: two extra tangent solves of the period map (the real
    and imaginary parts of `v`), nothing differentiated through an eigen-decomposition.
    A kink where two multipliers of different value share the largest modulus.

    **Arguments:**

    - `response`: a `PeriodicResponse` (`periodic_response`).
    - `stepsize_controller`: of the period map (as for the orbit).
    - `differentiable`: `False` gives the same value without derivatives (no tangent
      solves).

    **Returns:** `max |mu|`, dimensionless (`< 1`: asymptotically stable).
    """
    orbit = response.orbit
    mu, vectors = jnp.linalg.eig(jax.lax.stop_gradient(orbit.monodromy))
    k = jnp.argmax(jnp.abs(mu))
    if not differentiable:
        return jnp.abs(mu[k])
    system = response.model.nondimensional()
    left = jnp.linalg.inv(vectors)[k]
    right = vectors[:, k]

    def tangent(direction):
        return jax.jvp(
            lambda u: period_map(
                system,
                u,
                t0=orbit.t0,
                period=orbit.period,
                stepsize_controller=stepsize_controller,
            ),
            (orbit.state,),
            (direction,),
        )[1]

    parts = jax.vmap(tangent)(jnp.stack([right.real, right.imag]))
    image = jax.lax.complex(parts[0], parts[1])
    change = jnp.sum(left * (image - jax.lax.stop_gradient(image)))
    return jnp.abs(jax.lax.stop_gradient(mu[k]) + change)


def band_objective(band: BandResponse, weights: Float[ArrayLike, " speed"] | None = None) -> Scalar:
    """Weighted mean of `band.values` over the speeds (`weights` normalised to sum 1;
    default uniform)."""
    values = band.values
    if weights is None:
        return jnp.mean(values)
    weights = jnp.asarray(weights, values.dtype)
    if weights.shape != values.shape:
        raise ValueError(f"weights must have shape {values.shape}, got {weights.shape}")
    return jnp.sum(weights * values) / jnp.sum(weights)


def check_regular(band: BandResponse) -> BandResponse:
    """`band` unchanged if every speed is regular (concrete arrays).

    **Raises:** `IrregularMotionError` naming each irregular speed and why."""
    if not bool(np.all(np.asarray(band.regular))):
        raise IrregularMotionError(
            "the response is not a stable periodic orbit at:\n" + band.describe_irregular()
        )
    return band


def lyapunov_exponents(
    model: HelicalPairDynamics,
    speeds: Float[ArrayLike, " speed"],
    *,
    transient_periods: int = 300,
    n_periods: int = 100,
) -> Float[Array, " speed"]:
    """Largest Lyapunov exponent per mesh period at each speed (positive: chaos; by the
    variational equations, `jaxgear._analysis._response.largest_lyapunov_exponent`), from the state
    after `transient_periods`. Not differentiated."""
    model = jax.lax.stop_gradient(model)
    speeds = jnp.asarray(speeds, model.speed.dtype)

    def one(speed):
        m = at_speed(model, speed)
        r = simulate(
            m,
            transient_periods=transient_periods,
            kept_periods=n_periods,
            samples_per_period=1,
            throw=False,
        )
        exponent, _ = largest_lyapunov_exponent(r, n_periods=n_periods)
        return exponent * m.mesh_period

    return jax.vmap(one)(speeds)


def chaotic_speeds(
    exponents: Float[ArrayLike, " speed"], threshold: float = CHAOS_THRESHOLD
) -> np.ndarray:
    """Boolean mask of the speeds whose largest Lyapunov exponent per mesh period
    exceeds `threshold` (`jaxgear._analysis._response.CHAOS_THRESHOLD`)."""
    return np.asarray(exponents) > threshold


def compiled_memory(fn: Callable, *args) -> dict[str, int]:
    """Memory of `jax.jit(fn)(*args)` from XLA's `memory_analysis` of the compiled
    function, bytes: `temp` (work space: for a gradient through a solve, the
    checkpoints), `argument`, `output` and `generated_code`. Empty where the backend
    does not report it."""
    compiled = jax.jit(fn).lower(*args).compile()
    analysis = compiled.memory_analysis()
    if analysis is None:
        return {}
    if isinstance(analysis, Sequence):
        analysis = analysis[0]
    names = {
        "temp": "temp_size_in_bytes",
        "argument": "argument_size_in_bytes",
        "output": "output_size_in_bytes",
        "generated_code": "generated_code_size_in_bytes",
    }
    return {k: int(getattr(analysis, v)) for k, v in names.items() if hasattr(analysis, v)}
