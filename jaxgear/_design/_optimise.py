"""Design optimisation: a bounded design vector over named model fields, a stability
margin and penalty constraints, a global screening and a projected optax loop that
returns its history as data.

The model is a pair (`HelicalPairDynamics`) or a gear train (`GearTrain`), and the
design variables are named as a sweep names its parameters (`parse_parameter`): bare
names for a pair, paths such as `meshes[1].backlash` for a train. The optimiser works on
the design scaled to the unit box, `u = (x - lower) / (upper - lower)`, and each step is
projected back onto the box (`optax.projections.projection_box`), so a variable can sit
exactly on its bound; the result names the active bounds. A geometry field (a helix
angle, a face width) rebuilds each mesh stiffness that derives from the pair, so a helix
angle moves the overlap ratio, the TVMS and the base helix angle of the force
projection; inertias that the model gives stay as given. For a train the vibration
measures combine its meshes (`combine_meshes`: the RMS over the meshes) and a period is
the train's section period.

Gradients: `method="periodic"` differentiates the periodic steady state by the implicit
function theorem in forward mode (one tangent per design variable, `jax.jacfwd`);
`method="transient"` differentiates a finite-horizon simulation in reverse mode.
Each step starts the orbit solves from the previous step's orbits, so only the first step
simulates a transient.

Irregular motion is handled, not refused: at a speed where the periodic orbit is not
found or not stable, the band objective takes the finite-horizon average of the screening
engine there (its Lyapunov exponent reported), without a gradient; the stability-margin
penalty (differentiable wherever an orbit is found, stable or not) and the screening move
the design out of it (docs/design.md).
"""

import functools
import time
from collections.abc import Callable, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Array, ArrayLike, Float

from .._custom_types import Scalar
from .._dynamics._helical_pair import HelicalPairDynamics
from .._dynamics._train import GearTrain
from .._sweep._point import parse_parameter, set_parameters
from ._objectives import (
    BandResponse,
    IrregularMotionError,
    Measure,
    band_objective,
    band_response,
)
from ._robust import AbstractAttractorChoice, WorstAttractor, flatten_slots, stack
from ._screening import DEFAULT_HORIZON, Screening, ScreeningHorizon, evaluate_designs, screen


class DesignSpace(eqx.Module):
    """Named, bounded design variables of a model: a `HelicalPairDynamics` or a
    `GearTrain`.

    **Arguments:**

    - `base`: the model whose other fields stay fixed.
    - `names`: the varied parameters, by the names a sweep takes (`parse_parameter`):
      for a pair e.g. `("helix_angle", "backlash", "mesh_damping_ratio")` or
      `"pinion.mass"`; for a train paths such as `"meshes[1].backlash"` or
      `"meshes[0].helix_angle"`. Each must be one scalar value. Static.
    - `lower`, `upper`: bounds of each, SI (rad for angles), shape `(var,)`.

    A geometry field (helix angle, face width, a tooth field) rebuilds each mesh stiffness
    that derives from the pair, as in a sweep: the overlap ratio, the TVMS and the base
    helix angle of the force projection follow it; inertias that the model gives stay.

    **Raises:** `ValueError` for an unknown or non-scalar parameter, or bounds of the wrong
    shape or not increasing (concrete).
    """

    base: HelicalPairDynamics | GearTrain
    names: tuple[str, ...] = eqx.field(static=True)
    lower: Float[Array, " var"] = eqx.field(converter=jnp.asarray)
    upper: Float[Array, " var"] = eqx.field(converter=jnp.asarray)

    def __check_init__(self):
        if not self.names:
            raise ValueError("a design space needs at least one variable")
        for name, p in zip(self.names, self.parameters(), strict=True):
            value = p.value(self.base)
            if not isinstance(value, (jax.Array, np.ndarray)) or jnp.ndim(value) != 0:
                raise ValueError(f"design variable {name!r} must be a scalar array field")
        shape = (len(self.names),)
        if jnp.shape(self.lower) != shape or jnp.shape(self.upper) != shape:
            raise ValueError(
                f"lower and upper must have shape {shape}, got {jnp.shape(self.lower)} "
                f"and {jnp.shape(self.upper)}"
            )
        if not isinstance(self.lower, jax.core.Tracer) and not np.all(
            np.asarray(self.upper) > np.asarray(self.lower)
        ):
            raise ValueError("each upper bound must exceed its lower bound")

    def parameters(self) -> tuple:
        """The parsed parameters (`parse_parameter`), in the order of `names`.

        **Raises:** `ValueError` naming an unknown parameter."""
        parameters = []
        for name in self.names:
            try:
                parameters.append(parse_parameter(self.base, name))
            except ValueError as error:
                raise ValueError(f"design variable {name!r}: {error}") from None
        return tuple(parameters)

    @property
    def size(self) -> int:
        return len(self.names)

    def initial(self) -> Float[Array, " var"]:
        """The base model's values of the design variables, SI, shape `(var,)`."""
        return jnp.stack([jnp.asarray(p.value(self.base)) for p in self.parameters()])

    def to_values(self, unit: Float[Array, " var"]) -> Float[Array, " var"]:
        """Design values `lower + (upper - lower) unit`, SI, of the design scaled to the
        unit box."""
        return self.lower + (self.upper - self.lower) * unit

    def to_unit(self, values: Float[ArrayLike, " var"]) -> Float[Array, " var"]:
        """The design scaled to the unit box, `(values - lower) / (upper - lower)` (not
        clipped: see `project`)."""
        return (jnp.asarray(values, self.lower.dtype) - self.lower) / (self.upper - self.lower)

    def project(self, unit: Float[Array, " var"]) -> Float[Array, " var"]:
        """The nearest point of the unit box (`optax.projections.projection_box`)."""
        return optax.projections.projection_box(unit, 0.0, 1.0)

    def active_bounds(
        self,
        values: Float[ArrayLike, " var"],
        gradient: Float[ArrayLike, " var"],
        *,
        tolerance: float = 1e-9,
    ) -> dict[str, str]:
        """The bounds that hold the design `values` (SI) against the descent direction
        of `gradient`: `{name: "lower" | "upper"}` for each variable within `tolerance`
        of its range from a bound whose outward direction the gradient points down."""
        unit = np.asarray(self.to_unit(values))
        g = np.asarray(gradient)
        out = {}
        for name, u, d in zip(self.names, unit, g, strict=True):
            if u <= tolerance and d > 0:
                out[name] = "lower"
            elif u >= 1 - tolerance and d < 0:
                out[name] = "upper"
        return out

    def model(self, values: Float[Array, " var"]) -> HelicalPairDynamics | GearTrain:
        """The base model with the design variables set to `values` (SI), each mesh
        stiffness that derives from a changed geometry rebuilt (`set_parameters`)."""
        parameters = self.parameters()
        values = [
            jnp.asarray(values[i], jnp.result_type(p.value(self.base)))
            for i, p in enumerate(parameters)
        ]
        return set_parameters(self.base, parameters, values)


# --- constraints -----------------------------------------------------------------------

Constraint = Callable[[HelicalPairDynamics, BandResponse], Array]
"""A constraint maps the model and its band response to violations, `<= 0` where it is
met (any shape, dimensionless: scale by the limit); penalised by
`penalty_weight * sum(relu(violation)^2)` in units of the objective (the penalised
objective is `objective * (1 + penalty)`)."""

DEFAULT_MARGIN = 0.01
"""The default stability margin: the largest Floquet multiplier modulus per mesh period at
most `1 - 0.01 = 0.99` at every speed of the band. Not 0.05: at the zhang2025 preset the
lateral mode of the gear on its bearing (1.5e7 N/m, 1.45 kg: 512 Hz, 3 % damping) alone
has the multiplier `exp(-zeta omega T)` = 0.971 at 8,000 rpm to 0.981 at 12,000 rpm, and
no design variable of the study moves it, so `1 - 0.05` would be infeasible."""


def max_axial_force(limit: float) -> Constraint:
    """Largest axial force on the pinion bearing over the band (the `axial_force_max_abs`
    measure, N) at most `limit` N."""

    def violation(model, band):
        return jnp.max(band.measures.axial_force_max_abs) / limit - 1

    return violation


def min_field(name: str, limit: float) -> Constraint:
    """A design field (e.g. `"backlash"`, SI) at least `limit` (a soft lower bound
    beside the hard `DesignSpace` bounds)."""

    def violation(model, band):
        return 1 - parse_parameter(model, name).value(model) / limit

    return violation


def penalty(constraints: Sequence[Constraint], model, band, weight: float | Scalar) -> Scalar:
    """`weight * sum(relu(violation)^2)` over the constraints (dimensionless)."""
    total = jnp.zeros((), model.speed.dtype)
    for constraint in constraints:
        total = total + jnp.sum(jax.nn.relu(constraint(model, band)) ** 2)
    return weight * total


def margin_violation(band: BandResponse, margin: float = DEFAULT_MARGIN) -> Float[Array, " speed"]:
    """`(max |mu| - (1 - margin)) / margin` at each speed whose orbit was found (stable or
    not; `BandResponse.spectral_radius`, differentiable), 0 where none was: positive where
    the margin is not met, in units of the margin."""
    radius = band.spectral_radius
    ok = band.successful & jnp.isfinite(radius)
    return jnp.where(ok, (jnp.where(ok, radius, 0.0) - (1 - margin)) / margin, 0.0)


def margin_penalty(violation: Array) -> Array:
    """`relu(v)^2` up to `v = 1` (the multiplier on the unit circle), continued as `1 + 2
    log(v)` beyond (smooth to first order): a stable orbit costs at most 1, an unstable
    one a slowly growing amount whose gradient still points to stability."""
    v = jax.nn.relu(violation)
    beyond = v > 1
    return jnp.where(beyond, 1 + 2 * jnp.log(jnp.where(beyond, v, 1.0)), v**2)


def penalised_objective(
    values: Float[Array, " speed *slot"],
    radius: Float[Array, " speed *slot"],
    constraint: Scalar,
    *,
    use: Array,
    successful: Array,
    fallback: Float[ArrayLike, " speed *slot"],
    weights: Float[ArrayLike, " speed"] | None = None,
    slot_weights: Float[ArrayLike, "speed slot"] | None = None,
    margin: float = DEFAULT_MARGIN,
    margin_weight: float = 1.0,
    penalty_weight: float = 1.0,
    irregular_weight: float = 1.0,
) -> tuple[Scalar, tuple[Scalar, Scalar]]:
    """The penalised band objective `objective * (1 + penalty)` and `(objective,
    penalty)`.

    `objective` is the weighted mean over the speeds of `values` where `use` (a stable
    orbit) and of `fallback` (a finite-horizon average, no gradient) elsewhere. With a
    slot axis (several attractors a speed) each speed's figure is the sum over its slots
    weighted by `slot_weights` (a constant, summing to 1 at each speed; the attractor
    choice's `weights`). `penalty` is `margin_weight * sum(margin_penalty(v))` of the
    margin violations `v` (`margin_violation`, at the `successful` slots), plus
    `penalty_weight * constraint`, plus `irregular_weight` times the (weighted) fraction of
    the objective not taken from a stable orbit. Works on concrete and traced arrays."""
    values = values if values.ndim == 2 else values[:, None]
    shape = values.shape
    radius, use, successful = (jnp.reshape(a, shape) for a in (radius, use, successful))
    fallback = jax.lax.stop_gradient(jnp.reshape(jnp.asarray(fallback, values.dtype), shape))
    slot_w = (
        jnp.ones(shape, values.dtype)
        if slot_weights is None
        else jnp.asarray(slot_weights, values.dtype)
    )
    n = shape[0]
    w = jnp.ones(n, values.dtype) if weights is None else jnp.asarray(weights, values.dtype)
    w = w / jnp.sum(w)
    chosen = jnp.where(use, values, jnp.where(use, 0.0, fallback))
    objective = jnp.sum(w * jnp.sum(jnp.where(slot_w > 0, slot_w * chosen, 0.0), 1))
    ok = successful & jnp.isfinite(radius)
    violation = jnp.where(ok, (jnp.where(ok, radius, 0.0) - (1 - margin)) / margin, 0.0)
    irregular = jnp.sum(w * jnp.sum(jnp.where(use, 0.0, slot_w), 1))
    extra = (
        margin_weight * jnp.sum(margin_penalty(violation))
        + penalty_weight * constraint
        + irregular_weight * irregular
    )
    return objective * (1 + extra), (objective, extra)


def design_objective(
    space: DesignSpace,
    speeds: Float[ArrayLike, " speed"],
    *,
    measure: Measure = "dte_rms",
    weights: Float[ArrayLike, " speed"] | None = None,
    method: str = "periodic",
    constraints: Sequence[Constraint] = (),
    penalty_weight: float = 1.0,
    margin: float = DEFAULT_MARGIN,
    margin_weight: float = 1.0,
    **band_options,
) -> Callable:
    """The penalised band objective of a design as one differentiable function,
    `f(unit, guesses) -> (objective * (1 + penalty), (objective, penalty, band))` of the
    design in the unit box (`DesignSpace.to_unit`); `guesses` as for `band_response` (or
    `None`); `band_options` to `band_response`. For a design whose orbits are stable at
    every speed (an irregular speed keeps its orbit's value, without a gradient, and
    counts in the penalty: `optimize` replaces it by a finite-horizon average)."""
    terms = design_terms(
        space, speeds, measure=measure, method=method, constraints=constraints, **band_options
    )

    def f(unit, guesses):
        (values, radius, constraint), band = terms(unit, guesses)
        radius = radius if method == "periodic" else jnp.full_like(values, jnp.nan)
        value, (objective, extra) = penalised_objective(
            values,
            radius,
            constraint,
            use=band.regular,
            successful=band.successful,
            fallback=values,
            weights=weights,
            margin=margin,
            margin_weight=margin_weight,
            penalty_weight=penalty_weight,
        )
        return value, (objective, extra, band)

    return f


def design_terms(
    space: DesignSpace,
    speeds: Float[ArrayLike, " speed"],
    *,
    measure: Measure = "dte_rms",
    method: str = "periodic",
    constraints: Sequence[Constraint] = (),
    **band_options,
) -> Callable:
    """The differentiable pieces of the objective, `terms(unit, guesses) -> ((values,
    spectral_radius, constraint), band)`: the measure and the largest Floquet multiplier
    modulus at each speed, shape `(speed,)`, and the constraint sum `sum(relu(g)^2)`."""
    speeds = jnp.asarray(speeds, space.base.speed.dtype)

    def terms(unit, guesses):
        model = space.model(space.to_values(unit))
        band = band_response(
            model, speeds, measure=measure, method=method, guesses=guesses, **band_options
        )
        return (band.values, band.spectral_radius, penalty(constraints, model, band, 1.0)), band

    return terms


def value_and_gradient(f: Callable, method: str) -> Callable:
    """`g(unit, guesses) -> (value, gradient, aux)` of a `design_objective`: forward mode
    (`jax.jacfwd`) for `"periodic"`, reverse mode (`jax.grad`) for `"transient"`;
    jitted."""
    if method == "periodic":

        def g(unit, guesses):
            def wrapped(u):
                value, aux = f(u, guesses)
                return value, (value, aux)

            grad, (value, aux) = jax.jacfwd(wrapped, has_aux=True)(unit)
            return value, grad, aux

    else:

        def g(unit, guesses):
            (value, aux), grad = jax.value_and_grad(f, has_aux=True)(unit, guesses)
            return value, grad, aux

    return eqx.filter_jit(g)


# --- the loop --------------------------------------------------------------------------

FALLBACK_MEASURES = ("dte_rms", "dte_peak_to_peak", "mesh_force_rms")
"""Measures that the finite-horizon fallback at irregular speeds provides (the sweep
engine's statistics); with another measure an irregular design is refused."""


class History(eqx.Module):
    """Per-step record of a refinement (step 0 is its start): `objective` (the band
    objective, the measure's unit), `penalty` (dimensionless: the penalised objective is
    `objective * (1 + penalty)`), `values` (SI design values, shape `(step, var)`),
    `gradient` (of the penalised objective with respect to the design values, SI, shape
    `(step, var)`), `gradient_norm` (of the relative gradient in the unit box, which the
    optimiser sees), `spectral_radius` (largest Floquet multiplier modulus over the speeds
    whose orbit was found), `irregular` (speeds without a stable orbit), `seconds` (wall
    time of each evaluation)."""

    objective: Float[Array, " step"]
    penalty: Float[Array, " step"]
    values: Float[Array, "step var"]
    gradient: Float[Array, "step var"]
    gradient_norm: Float[Array, " step"]
    spectral_radius: Float[Array, " step"]
    irregular: Array
    seconds: Float[Array, " step"]


class Evaluation(eqx.Module):
    """One design evaluated by `optimize` (concrete arrays): `value` (penalised),
    `objective`, `penalty`, `gradient` (of `value`, unit box), `band` (the periodic
    `BandResponse`), `use` (speeds whose stable orbit gives the value), `fallback` (the
    finite-horizon value there, NaN where not needed), `lyapunov` (largest exponent per
    mesh period of the finite-horizon motion where it was computed, else NaN),
    `spectral_radius` (max over the found orbits whose margin counts), `guesses` (states
    to start the next orbit solves from, or seeds on the attractors found), `attractors`
    (with an attractor search: per speed, a list of records of every attractor found,
    `Slots.as_list`; else `None`). With a search, `band`, `use` and `fallback` are those of
    the attractor that sets (or weighs most in) each speed's figure."""

    values: Float[Array, " var"]
    value: Scalar
    objective: Scalar
    penalty: Scalar
    gradient: Float[Array, " var"]
    band: BandResponse
    use: Array
    fallback: Float[Array, " speed"]
    lyapunov: Float[Array, " speed"]
    spectral_radius: Scalar
    guesses: Float[Array, "speed *slot state"]
    attractors: tuple[list[dict], ...] | None
    seconds: float = eqx.field(static=True)

    @property
    def irregular(self) -> int:
        return int(np.sum(~np.asarray(self.use)))

    def margin_met(self, margin: float) -> bool:
        """A stable orbit at every speed, each orbit whose margin counts with `max |mu| <=
        1 - margin`."""
        radius = float(self.spectral_radius)
        return bool(np.all(np.asarray(self.use)) and radius <= 1 - margin)


class DesignResult(eqx.Module):
    """The outcome of `optimize`.

    - `names`: the design variables. `initial`: the start, `optimum`: the best design
      evaluated, SI values, shape `(var,)`. `objective_initial`, `objective_optimum`:
      band objective (without penalty; finite-horizon averages at irregular speeds).
    - `history`: the `History` of the refinement that gave the optimum.
    - `start`, `best`: the `Evaluation`s of the start and the optimum.
    - `margin`: the stability margin asked for. `active_bounds`: `(name, "lower" |
      "upper")` pairs (`DesignSpace.active_bounds` at the optimum).
    - `screening`: the `Screening` of the global stage, or `None`. `stages`: `(stage,
      seconds)` pairs: the start's evaluation, the screening, each refinement.
    - `status`: `"completed"` or why the refinement stopped early.
    """

    names: tuple[str, ...] = eqx.field(static=True)
    initial: Float[Array, " var"]
    optimum: Float[Array, " var"]
    objective_initial: Scalar
    objective_optimum: Scalar
    history: History
    start: Evaluation
    best: Evaluation
    margin: float = eqx.field(static=True)
    active_bounds: tuple[tuple[str, str], ...] = eqx.field(static=True)
    screening: Screening | None
    stages: tuple[tuple[str, float], ...] = eqx.field(static=True)
    status: str = eqx.field(static=True)

    @property
    def band_initial(self) -> BandResponse:
        return self.start.band

    @property
    def band_optimum(self) -> BandResponse:
        return self.best.band

    @property
    def reduction(self) -> float:
        """Relative reduction of the objective, `1 - optimum / initial`."""
        return 1 - float(self.objective_optimum) / float(self.objective_initial)

    def as_dict(self) -> dict:
        """JSON-ready: `initial`, `optimum` (name -> SI value), `objective_initial`,
        `objective_optimum`, `reduction`, `margin`, `active_bounds`, `screened`,
        `stages`, `status`, `steps` (list of step records), `attractors` (per speed, the
        attractors found at the start and at the optimum, `Slots.as_list`; `None` without
        a search)."""
        h = jax.tree_util.tree_map(np.asarray, self.history)
        steps = [
            {
                "step": k,
                "objective": float(h.objective[k]),
                "penalty": float(h.penalty[k]),
                "values": dict(zip(self.names, map(float, h.values[k]), strict=True)),
                "gradient": dict(zip(self.names, map(float, h.gradient[k]), strict=True)),
                "gradient_norm": float(h.gradient_norm[k]),
                "spectral_radius": float(h.spectral_radius[k]),
                "irregular": int(h.irregular[k]),
                "seconds": float(h.seconds[k]),
            }
            for k in range(h.objective.shape[0])
        ]

        def speeds_of(e: Evaluation) -> list[dict]:
            band = e.band
            rows = []
            for i, s in enumerate(np.asarray(band.speeds)):
                used = bool(e.use[i])
                rows.append(
                    {
                        "speed": float(s),
                        "value": float(band.values[i] if used else e.fallback[i]),
                        "stable_orbit": used,
                        "spectral_radius": float(band.spectral_radius[i]),
                        "lyapunov_per_period": float(e.lyapunov[i]),
                    }
                )
            return rows

        def attractors_of(start: Evaluation, best: Evaluation) -> list[dict] | None:
            if start.attractors is None:
                return None
            speeds = np.asarray(start.band.speeds)
            return [
                {"speed": float(v), "initial": a, "optimum": b}
                for v, a, b in zip(speeds, start.attractors, best.attractors, strict=True)
            ]

        return {
            "initial": dict(zip(self.names, map(float, self.initial), strict=True)),
            "optimum": dict(zip(self.names, map(float, self.optimum), strict=True)),
            "objective_initial": float(self.objective_initial),
            "objective_optimum": float(self.objective_optimum),
            "reduction": self.reduction,
            "margin": {
                "margin": self.margin,
                "limit": 1 - self.margin,
                "spectral_radius_initial": float(self.start.spectral_radius),
                "spectral_radius_optimum": float(self.best.spectral_radius),
                "met_initial": self.start.margin_met(self.margin),
                "met_optimum": self.best.margin_met(self.margin),
            },
            "active_bounds": dict(self.active_bounds),
            "screened": None if self.screening is None else self.screening.as_dict(),
            "stages": dict(self.stages),
            "speeds_initial": speeds_of(self.start),
            "speeds_optimum": speeds_of(self.best),
            "attractors": attractors_of(self.start, self.best),
            "status": self.status,
            "steps": steps,
        }


@eqx.filter_jit
def _terms_and_jacobians(
    space, points, unit, guesses, *, measure, method, constraints, band_options
):
    """`design_terms` at `points` (rpm) and their Jacobians in the unit box (forward mode
    for the periodic method, reverse for the transient one): `(jacobians, (terms,
    band))`. At module level, so that every evaluator of one space, band shape and
    options (several `optimize` calls) runs one compiled program."""
    terms = design_terms(
        space, points, measure=measure, method=method, constraints=constraints, **band_options
    )

    def wrapped(u, g):
        out, band = terms(u, g)
        return out, (out, band)

    jac = jax.jacfwd if method == "periodic" else jax.jacrev
    return jac(wrapped, has_aux=True)(unit, guesses)


class _Evaluator:
    """Evaluates designs for `optimize`: the periodic terms and their Jacobians in one
    compiled function, at one orbit a speed (`SingleOrbit`: the finite-horizon fallback
    at irregular speeds) or at the slots of each speed's attractors (an attractor choice
    with a search), the penalised objective and its gradient assembled on the host."""

    def __init__(
        self,
        space,
        speeds,
        *,
        measure,
        weights,
        method,
        robust,
        constraints,
        penalty_weight,
        margin,
        margin_weight,
        irregular_weight,
        horizon,
        band_options,
    ):
        self.space, self.speeds, self.method = space, speeds, method
        self.measure, self.horizon, self.robust = measure, horizon, robust
        self.options = dict(
            weights=weights,
            margin=margin,
            margin_weight=margin_weight,
            penalty_weight=penalty_weight,
            irregular_weight=irregular_weight,
        )
        search = robust.search
        points = speeds if search is None else jnp.repeat(speeds, search.slots)
        self.jacobian = functools.partial(
            _terms_and_jacobians,
            space,
            points,
            measure=measure,
            method=method,
            constraints=tuple(constraints),
            # the spectral radius's derivatives serve the margin penalty and constraints
            band_options=dict(
                band_options, radius_derivatives=margin_weight != 0 or bool(constraints)
            ),
        )

    def finite_horizon(self, x):
        """The screening engine's finite-horizon response of design `x` (SI) at the
        band's speeds (one compiled program, reused)."""
        return evaluate_designs(
            self.space, np.asarray(x)[None], np.asarray(self.speeds), horizon=self.horizon
        )

    def __call__(self, unit, guesses) -> Evaluation:
        """The `Evaluation` of the design `unit`; `guesses` the previous `Evaluation`'s
        (orbit states, or seeds on its attractors), or `None`."""
        t0 = time.perf_counter()
        if self.robust.search is None:
            parts = self._single_orbit(unit, guesses)
        else:
            parts = self._attractors(unit, guesses)
        values, radius, (jv, jr, jc), constraint, terms, record = parts
        fn = lambda v, r, c: penalised_objective(v, r, c, **terms, **self.options)  # noqa: E731
        (value, (objective, extra)), (dv, dr, dc) = jax.value_and_grad(
            fn, argnums=(0, 1, 2), has_aux=True
        )(values, radius, constraint)
        use, successful = terms["use"], terms["successful"]
        jv = jnp.where(use.reshape(-1)[:, None], jv, 0.0)
        jr = jnp.where(successful.reshape(-1)[:, None], jr, 0.0)
        gradient = dv.reshape(-1) @ jv + dr.reshape(-1) @ jr + dc * jc
        found = np.asarray(radius)[np.asarray(successful)]
        return Evaluation(
            values=self.space.to_values(unit),
            value=value,
            objective=objective,
            penalty=extra,
            gradient=gradient,
            spectral_radius=jnp.asarray(found.max() if found.size else np.nan),
            seconds=time.perf_counter() - t0,
            **record,
        )

    def _single_orbit(self, unit, guesses):
        """One orbit a speed, from `guesses` (or the finite-horizon motion from rest)."""
        space = self.space
        x = space.to_values(unit)
        points = None
        if guesses is None:  # start the orbit solves from the finite-horizon motion
            points = self.finite_horizon(x)
            states = np.asarray(points.final_state[0])
            rest = np.asarray(space.model(x).static_equilibrium())
            finite = np.all(np.isfinite(states), -1, keepdims=True)
            guesses = jnp.asarray(np.where(finite, states, rest))
        jacobians, ((values, radius, constraint), band) = self.jacobian(unit, guesses)
        values, radius, band = jax.block_until_ready((values, radius, band))
        if self.method != "periodic":
            radius = jnp.full_like(values, jnp.nan)
            jacobians = (jacobians[0], jnp.zeros_like(jacobians[0]), jacobians[2])
        use = np.asarray(band.regular) & np.isfinite(np.asarray(values))
        successful = np.asarray(band.successful) & np.isfinite(np.asarray(radius))
        n = values.shape[0]
        fallback = np.full(n, np.nan)
        lyapunov = np.full(n, np.nan)
        guesses_next = np.asarray(band.states)
        if not use.all():
            if self.measure not in FALLBACK_MEASURES:
                raise IrregularMotionError(
                    f"the response is not a stable periodic orbit at (and measure "
                    f"{self.measure!r} has no finite-horizon fallback):\n"
                    + band.describe_irregular()
                )
            points = self.finite_horizon(x) if points is None else points
            fallback = np.where(use, np.nan, getattr(points, self.measure)[0])
            lyapunov = np.where(use, np.nan, np.asarray(points.lyapunov_per_period)[0])
            state = np.asarray(points.final_state)[0]
            bad = ~use | ~np.all(np.isfinite(guesses_next), -1)
            guesses_next = np.where(bad[:, None], state, guesses_next)
        terms = dict(
            use=jnp.asarray(use),
            successful=jnp.asarray(successful),
            fallback=jnp.asarray(np.where(use, 0.0, fallback)),
        )
        record = dict(
            band=band,
            use=jnp.asarray(use),
            fallback=jnp.asarray(fallback),
            lyapunov=jnp.asarray(lyapunov),
            guesses=jnp.asarray(guesses_next),
            attractors=None,
        )
        radius = jnp.where(jnp.asarray(successful), radius, 0.0)
        return values, radius, jacobians, constraint, terms, record

    def _attractors(self, unit, seeds):
        """The slots of each speed's attractors (`AttractorSearch.run`, seeded with the
        previous design's `seeds (speed, k, state)`), each period-1 one's orbit solved
        from its section state."""
        search = self.robust.search
        x = self.space.to_values(unit)
        slots = search.run(self.space.model(x), self.speeds, self.measure, seeds)
        states = flatten_slots(slots)
        jacobians, ((values, radius, constraint), band) = self.jacobian(unit, jnp.asarray(states))
        values, radius, band = jax.block_until_ready((values, radius, band))
        n_speed, n_slot = len(slots), search.slots
        shape = (n_speed, n_slot)
        figure, valid = stack(slots, "figure"), stack(slots, "valid")
        periodic_values = np.asarray(values).reshape(shape)
        agree = np.abs(periodic_values - figure) <= search.agreement * np.abs(figure)
        use = valid & np.asarray(band.regular).reshape(shape) & np.isfinite(periodic_values) & agree
        current = np.where(use, periodic_values, figure)
        slot_weights = self.robust.weights(
            current, stack(slots, "fraction"), stack(slots, "rest"), valid
        )
        successful = (
            self.robust.margined(slot_weights, valid)
            & np.asarray(band.successful).reshape(shape)
            & np.isfinite(np.asarray(radius)).reshape(shape)
        )
        terms = dict(
            use=jnp.asarray(use),
            successful=jnp.asarray(successful),
            fallback=jnp.asarray(np.where(use | ~valid, 0.0, figure)),
            slot_weights=jnp.asarray(slot_weights),
        )
        # the slot that sets (or weighs most in) each speed's figure stands for the speed
        deciding = np.argmax(slot_weights, 1)
        pick = np.arange(n_speed) * n_slot + deciding
        seeds_next = stack(slots, "state")
        seeds_next = np.where(valid[..., None], seeds_next, np.nan)
        record = dict(
            band=jax.tree_util.tree_map(lambda a: a[pick], band),
            use=jnp.asarray(use[np.arange(n_speed), deciding]),
            fallback=jnp.asarray(np.where(use, np.nan, figure)[np.arange(n_speed), deciding]),
            lyapunov=jnp.full(n_speed, np.nan),
            guesses=jnp.asarray(seeds_next),
            attractors=tuple(s.as_list() for s in slots),
        )
        radius = jnp.where(jnp.asarray(successful).reshape(-1), radius, 0.0)
        return values.reshape(shape), radius.reshape(shape), jacobians, constraint, terms, record


def _refine(
    space, evaluate, x0, first, *, optimiser, steps, max_gradient_norm, warm_start, callback
):
    """Projected optimiser steps from `x0` (its `Evaluation` `first`, or `None`).
    Returns `(best Evaluation, History, status)`."""
    unit = space.project(space.to_unit(x0))
    state = optimiser.init(unit)
    current = evaluate(unit, None) if first is None else first
    scale = 1 / max(abs(float(current.value)), np.finfo(np.float64).tiny)
    best = current
    trust = 1.0
    rows = []
    status = "completed"
    for step in range(steps + 1):
        gradient_values = current.gradient / (space.upper - space.lower)
        norm = float(jnp.linalg.norm(current.gradient)) * scale
        rows.append(
            (
                current.objective,
                current.penalty,
                current.values,
                gradient_values,
                norm,
                current.spectral_radius,
                current.irregular,
                current.seconds,
            )
        )
        if callback is not None:
            callback(
                step,
                {
                    "objective": float(current.objective),
                    "penalty": float(current.penalty),
                    "gradient_norm": norm,
                    "values": dict(zip(space.names, map(float, current.values), strict=True)),
                    "spectral_radius": float(current.spectral_radius),
                    "irregular": current.irregular,
                    "seconds": current.seconds,
                },
            )
        if float(current.value) < float(best.value):
            best = current
        elif current.irregular > best.irregular:
            # The step entered irregular motion: back to the best design, shorter steps.
            current, trust = best, trust / 2
        if not np.isfinite(norm) or norm > max_gradient_norm:
            status = (
                f"stopped at step {step}: diverging gradient (relative norm {norm:.3g}); "
                "the response may be chaotic"
            )
            break
        if step == steps:
            break
        unit = space.to_unit(current.values)
        with jax.numpy_dtype_promotion("standard"):  # optax mixes int counts and floats
            updates, state = optimiser.update(current.gradient * scale, state, unit)
        unit = space.project(unit + trust * updates)
        guesses = current.guesses if warm_start and evaluate.method == "periodic" else None
        current = evaluate(unit, guesses)
    stacked = [jnp.stack([jnp.asarray(r[i]) for r in rows]) for i in range(8)]
    history = History(*stacked)
    return best, history, status


def optimize(
    space: DesignSpace,
    speeds: Float[ArrayLike, " speed"],
    start: Float[ArrayLike, " var"] | None = None,
    *,
    measure: Measure = "dte_rms",
    weights: Float[ArrayLike, " speed"] | None = None,
    method: str = "periodic",
    robust: AbstractAttractorChoice = WorstAttractor(),
    optimiser: optax.GradientTransformation | None = None,
    steps: int = 100,
    margin: float = DEFAULT_MARGIN,
    margin_weight: float = 1.0,
    irregular_weight: float = 1.0,
    constraints: Sequence[Constraint] = (),
    penalty_weight: float = 1.0,
    screen_samples: int | Screening = 0,
    refine: int = 2,
    seed: int = 0,
    horizon: ScreeningHorizon = DEFAULT_HORIZON,
    store=None,
    max_gradient_norm: float = 1e6,
    warm_start: bool = True,
    callback: Callable[[int, dict], None] | None = None,
    progress: bool | Callable[[int, int], None] = False,
    **band_options,
) -> DesignResult:
    """Minimise a vibration measure over a speed band: optionally a global screening of
    the design box, then projected gradient steps from the best screened designs (or from
    `start`), with a stability margin.

    **Arguments:**

    - `space`: the `DesignSpace`. `speeds`: rpm, shape `(speed,)`.
    - `start`: SI design values, shape `(var,)` (default the base model's, clipped to the
      bounds): the design the result is compared with, and the refinement's start when
      there is no screening. Any start: irregular speeds are handled (module docstring).
    - `measure`, `weights`: the band objective (`band_response`, `band_objective`).
    - `method`: `"periodic"` (steady state, forward mode) or `"transient"`.
    - `robust`: which attractors of each speed the objective takes (`WorstAttractor`,
      `BasinWeighted`, `FromRest` or `SingleOrbit`; `jaxgear._design._robust`): each
      design's attractors are searched at every speed and the periodic ones' orbits
      differentiated. `SingleOrbit()` follows one orbit a speed from the first design on
      (no search; the only choice with `method="transient"`).
    - `optimiser`: an optax transformation of the design in the unit box, fed the
      gradient of the penalised objective divided by its start value; each step is
      projected onto the box. Default `optax.adam(0.02, eps=1e-3)`: about 2 % of each range
      a step, and a variable whose relative gradient is below about `1e-3` (the backlash
      while the teeth never separate) stays put instead of drifting under Adam's
      normalisation.
    - `steps`: optimiser steps per refinement.
    - `margin`, `margin_weight`: the largest Floquet multiplier modulus at most `1 -
      margin` at every speed (`DEFAULT_MARGIN`), penalised by `margin_weight *
      sum(relu(v)^2)`, `v` the violation in units of the margin (`margin_violation`).
    - `irregular_weight`: penalty per unit fraction of speeds without a stable orbit (and
      the screening's weight of irregular points).
    - `constraints`, `penalty_weight`: further penalties (`max_axial_force`, ...).
    - `screen_samples`: designs of a scrambled Sobol screening (`screen`, with the box's
      vertices, each ranked by `robust`'s reduction over its screening members; 0: none),
      or a `Screening` already run; `refine` refinements from its best designs; `seed`
      of the sample; `horizon` of the screening and of the fallback at irregular speeds;
      `store` a directory that makes the screening resumable; `progress` its progress
      line.
    - `max_gradient_norm`: stop a refinement above this relative gradient norm (or at a
      non-finite one): the sign of chaos in a transient objective.
    - `warm_start`: start each step's orbit solves from the previous orbits (periodic).
    - `callback`: called as `callback(step, record)` after each evaluation of a
      refinement, `record` a dict of floats (`objective`, `penalty`, `gradient_norm`,
      `spectral_radius`, `irregular`, `values`, `seconds`).
    - `band_options`: to `band_response` (e.g. `transient_periods`, `samples_per_period`).

    **Returns:** a `DesignResult`; its optimum is the refined design of least penalised
    objective.

    **Raises:** `ValueError` for a bad `start` shape or method; `IrregularMotionError` if
    a design is irregular and the measure has no finite-horizon fallback
    (`FALLBACK_MEASURES`).
    """
    if method not in ("periodic", "transient"):
        raise ValueError(f"method must be 'periodic' or 'transient', got {method!r}")
    if not 0 < margin < 1:
        raise ValueError(f"margin must lie in (0, 1), got {margin}")
    if not isinstance(robust, AbstractAttractorChoice):
        raise ValueError(
            f"robust must be an attractor choice (WorstAttractor(), ...), got {robust!r}"
        )
    if robust.search is not None and method != "periodic":
        raise ValueError(
            f"robust: {type(robust).__name__} searches attractors, which needs method='periodic'"
        )
    if robust.search is not None and measure not in FALLBACK_MEASURES:
        raise ValueError(
            f"measure {measure!r}: an attractor search gives finite-horizon figures of "
            f"{', '.join(FALLBACK_MEASURES)} only; use robust=SingleOrbit() for another"
        )
    speeds = jnp.asarray(speeds, space.base.speed.dtype)
    x0 = space.initial() if start is None else jnp.asarray(start, space.lower.dtype)
    if x0.shape != (space.size,):
        raise ValueError(f"start must have shape {(space.size,)}, got {x0.shape}")
    x0 = jnp.clip(x0, space.lower, space.upper)
    optimiser = optax.adam(0.02, eps=1e-3) if optimiser is None else optimiser
    evaluate = _Evaluator(
        space,
        speeds,
        measure=measure,
        weights=weights,
        method=method,
        robust=robust,
        constraints=constraints,
        penalty_weight=penalty_weight,
        margin=margin,
        margin_weight=margin_weight,
        irregular_weight=irregular_weight,
        horizon=horizon,
        band_options=band_options,
    )
    stages = []
    t0 = time.perf_counter()
    first = evaluate(space.to_unit(x0), None)
    stages.append(("start", time.perf_counter() - t0))
    screening = None
    if isinstance(screen_samples, Screening):
        screening = screen_samples
        starts = [(jnp.asarray(screening.designs[i]), None) for i in screening.order[:refine]]
    elif screen_samples > 0:
        screening = screen(
            space,
            np.asarray(speeds),
            samples=screen_samples,
            seed=seed,
            weights=weights,
            margin=margin,
            irregular_weight=irregular_weight,
            robust=robust,
            horizon=horizon,
            store=store,
            progress=progress,
        )
        stages.append(("screening", screening.seconds))
        starts = [(jnp.asarray(screening.designs[i]), None) for i in screening.order[:refine]]
    else:
        starts = [(x0, first)]
    runs = []
    for k, (x, evaluation) in enumerate(starts):
        t0 = time.perf_counter()
        runs.append(
            _refine(
                space,
                evaluate,
                x,
                evaluation,
                optimiser=optimiser,
                steps=steps,
                max_gradient_norm=max_gradient_norm,
                warm_start=warm_start,
                callback=callback,
            )
        )
        stages.append((f"refinement {k + 1}", time.perf_counter() - t0))
    best, history, status = min(runs, key=lambda r: float(r[0].value))
    return DesignResult(
        names=space.names,
        initial=x0,
        optimum=best.values,
        objective_initial=first.objective,
        objective_optimum=best.objective,
        history=history,
        start=first,
        best=best,
        margin=float(margin),
        active_bounds=tuple(space.active_bounds(best.values, best.gradient).items()),
        screening=screening,
        stages=tuple(stages),
        status=status,
    )


def grid_check(
    space: DesignSpace,
    speeds: Float[ArrayLike, " speed"],
    centre: Float[ArrayLike, " var"],
    *,
    relative_step: float = 0.05,
    points: int = 3,
    measure: Measure = "dte_rms",
    weights: Float[ArrayLike, " speed"] | None = None,
    guesses: Float[Array, "speed state"] | None = None,
    **band_options,
) -> tuple[Float[Array, "grid var"], Float[Array, " grid"], Array]:
    """Brute-force check of an optimum: the band objective (periodic method) on the full
    grid of `points` values per variable, spaced `relative_step` of each variable's range
    about `centre` and clipped to the bounds.

    **Returns:** `(designs, objectives, regular)`, shapes `(points^var, var)`,
    `(points^var,)` and `(points^var,)` (all speeds regular).
    """
    centre = jnp.asarray(centre, space.lower.dtype)
    width = (space.upper - space.lower) * relative_step
    offsets = jnp.linspace(-1.0, 1.0, points, dtype=centre.dtype)
    mesh = jnp.meshgrid(*[offsets] * space.size, indexing="ij")
    grid = jnp.stack([m.reshape(-1) for m in mesh], -1)
    designs = jnp.clip(centre + grid * width, space.lower, space.upper)

    @eqx.filter_jit
    def evaluate(x):
        band = band_response(
            space.model(x), speeds, measure=measure, guesses=guesses, **band_options
        )
        return band_objective(band, weights), jnp.all(band.regular)

    results = [evaluate(x) for x in designs]
    objectives = jnp.stack([r[0] for r in results])
    regular = jnp.stack([r[1] for r in results])
    return designs, objectives, regular
