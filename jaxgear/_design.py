"""Design optimisation: a bounded design vector over named model fields, penalty
constraints, and a small optax loop that returns its history as data.

The design vector `x` (SI values of the named fields) is reached from an unconstrained
latent vector `z` by `x = lower + (upper - lower) sigmoid(z)`, so every iterate respects
the bounds and optax works on `z`. Pair fields (`helix_angle`, `face_width`, ...) rebuild
the mesh stiffness from the pair (`HelicalPairDynamics.from_pair`), so a helix angle moves
the overlap ratio, the TVMS, the base helix angle of the force projection and the inertias.

Gradients: `method="periodic"` differentiates the periodic steady state by the implicit
function theorem in forward mode (one tangent per design variable, `jax.jacfwd`);
`method="transient"` differentiates a finite-horizon simulation in reverse mode
(`jax.grad`). Each step starts the orbit solves from the previous step's orbits, so only
the first step simulates a transient.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Array, ArrayLike, Float

from ._custom_types import Scalar
from ._geometry import PAIR_FIELDS
from ._model import HelicalPairDynamics
from ._objectives import BandResponse, IrregularMotionError, Measure, band_objective, band_response


"""Fields of the `GearPair` that a design may vary by their bare name; gear fields are
named `pinion.<field>` or `gear.<field>` (e.g. `pinion.mass`)."""


def _getter(name: str) -> Callable[[HelicalPairDynamics], Array]:
    if name in PAIR_FIELDS:
        return lambda m: getattr(m.pair, name)
    head, dot, tail = name.partition(".")
    if dot and head in ("pinion", "gear"):
        return lambda m: getattr(getattr(m.pair, head), tail)
    return lambda m: getattr(m, name)


def _is_pair_field(name: str) -> bool:
    return name in PAIR_FIELDS or name.partition(".")[0] in ("pinion", "gear")


class DesignSpace(eqx.Module):
    """Named, bounded design variables of a `HelicalPairDynamics`.

    **Arguments:**

    - `base`: the model whose other fields stay fixed.
    - `names`: the varied fields, e.g. `("helix_angle", "backlash",
      "mesh_damping_ratio")`: scalar float fields of the model, of its `GearPair`
      (`PAIR_FIELDS`) or of a gear (`"pinion.mass"`). Static.
    - `lower`, `upper`: bounds of each, SI (rad for angles), shape `(var,)`.
    - `n_harmonics`: harmonics of the TVMS rebuilt when a pair field varies (static).

    **Raises:** `ValueError` for an unknown or non-scalar field, or bounds of the wrong
    shape or not increasing (concrete).
    """

    base: HelicalPairDynamics
    names: tuple[str, ...] = eqx.field(static=True)
    lower: Float[Array, " var"] = eqx.field(converter=jnp.asarray)
    upper: Float[Array, " var"] = eqx.field(converter=jnp.asarray)
    n_harmonics: int = eqx.field(static=True, default=24)

    def __check_init__(self):
        if not self.names:
            raise ValueError("a design space needs at least one variable")
        for name in self.names:
            try:
                value = _getter(name)(self.base)
            except AttributeError:
                raise ValueError(f"unknown design variable {name!r}") from None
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

    @property
    def size(self) -> int:
        return len(self.names)

    def initial(self) -> Float[Array, " var"]:
        """The base model's values of the design variables, SI, shape `(var,)`."""
        return jnp.stack([jnp.asarray(_getter(n)(self.base)) for n in self.names])

    def to_values(self, latent: Float[Array, " var"]) -> Float[Array, " var"]:
        """Design values `lower + (upper - lower) sigmoid(latent)`, SI."""
        return self.lower + (self.upper - self.lower) * jax.nn.sigmoid(latent)

    def to_latent(self, values: Float[ArrayLike, " var"]) -> Float[Array, " var"]:
        """The latent vector of design values strictly inside the bounds (values on or
        beyond a bound are moved 1e-6 of the range inside)."""
        s = (jnp.asarray(values, self.lower.dtype) - self.lower) / (self.upper - self.lower)
        s = jnp.clip(s, 1e-6, 1 - 1e-6)
        return jnp.log(s) - jnp.log1p(-s)

    def model(self, values: Float[Array, " var"]) -> HelicalPairDynamics:
        """The base model with the design variables set to `values` (SI), the mesh
        stiffness rebuilt from the pair when a pair field is among them."""
        model = self.base
        for i, name in enumerate(self.names):
            value = jnp.asarray(values[i], _getter(name)(model).dtype)
            model = eqx.tree_at(_getter(name), model, value)
        if any(_is_pair_field(n) for n in self.names):
            model = model.restiffened(self.n_harmonics)
        return model


# --- constraints -----------------------------------------------------------------------

Constraint = Callable[[HelicalPairDynamics, BandResponse], Array]
"""A constraint maps the model and its band response to violations, `<= 0` where it is
met (any shape, dimensionless: scale by the limit); penalised by
`penalty_weight * sum(relu(violation)^2)`."""


def max_axial_force(limit: float) -> Constraint:
    """Largest axial force on the pinion bearing over the band (the `axial_force_max_abs`
    measure, N) at most `limit` N."""

    def violation(model, band):
        return jnp.max(band.measures.axial_force_max_abs) / limit - 1

    return violation


def min_field(name: str, limit: float) -> Constraint:
    """A design field (e.g. `"backlash"`, SI) at least `limit` (a soft lower bound
    beside the hard `DesignSpace` bounds)."""
    getter = _getter(name)

    def violation(model, band):
        return 1 - getter(model) / limit

    return violation


def penalty(constraints: Sequence[Constraint], model, band, weight: float | Scalar) -> Scalar:
    """`weight * sum(relu(violation)^2)` over the constraints."""
    total = jnp.zeros((), model.speed.dtype)
    for constraint in constraints:
        total = total + jnp.sum(jax.nn.relu(constraint(model, band)) ** 2)
    return weight * total


# --- the loop --------------------------------------------------------------------------


class History(eqx.Module):
    """Per-step record of `optimize` (step 0 is the start; `steps + 1` rows when it ran
    to the end): `objective` (the band objective, the measure's unit), `penalty`,
    `values` (SI design values, shape `(step, var)`), `gradient` (of objective plus
    penalty with respect to the design values, SI, shape `(step, var)`),
    `gradient_norm` (of the gradient with respect to the latent vector, which the
    optimiser sees), `seconds` (wall time of each evaluation)."""

    objective: Float[Array, " step"]
    penalty: Float[Array, " step"]
    values: Float[Array, "step var"]
    gradient: Float[Array, "step var"]
    gradient_norm: Float[Array, " step"]
    seconds: Float[Array, " step"]


class DesignResult(eqx.Module):
    """The outcome of `optimize`.

    - `names`: the design variables. `initial`, `optimum`: SI values, shape `(var,)`
      (`optimum` is the best design evaluated). `objective_initial`,
      `objective_optimum`: band objective (without penalty).
    - `history`: a `History`. `band_initial`, `band_optimum`: the `BandResponse`s.
    - `status`: `"completed"` or why the loop stopped early (an irregular response or a
      diverging gradient).
    """

    names: tuple[str, ...] = eqx.field(static=True)
    initial: Float[Array, " var"]
    optimum: Float[Array, " var"]
    objective_initial: Scalar
    objective_optimum: Scalar
    history: History
    band_initial: BandResponse
    band_optimum: BandResponse
    status: str = eqx.field(static=True)

    @property
    def reduction(self) -> float:
        """Relative reduction of the objective, `1 - optimum / initial`."""
        return 1 - float(self.objective_optimum) / float(self.objective_initial)

    def as_dict(self) -> dict:
        """JSON-ready: `initial`, `optimum` (name -> SI value), `objective_initial`,
        `objective_optimum`, `steps` (list of step records), `status`."""
        h = jax.tree_util.tree_map(np.asarray, self.history)
        steps = [
            {
                "step": k,
                "objective": float(h.objective[k]),
                "penalty": float(h.penalty[k]),
                "values": dict(zip(self.names, map(float, h.values[k]), strict=True)),
                "gradient": dict(zip(self.names, map(float, h.gradient[k]), strict=True)),
                "gradient_norm": float(h.gradient_norm[k]),
                "seconds": float(h.seconds[k]),
            }
            for k in range(h.objective.shape[0])
        ]
        return {
            "initial": dict(zip(self.names, map(float, self.initial), strict=True)),
            "optimum": dict(zip(self.names, map(float, self.optimum), strict=True)),
            "objective_initial": float(self.objective_initial),
            "objective_optimum": float(self.objective_optimum),
            "reduction": self.reduction,
            "status": self.status,
            "steps": steps,
        }


def design_objective(
    space: DesignSpace,
    speeds: Float[ArrayLike, " speed"],
    *,
    measure: Measure = "dte_rms",
    weights: Float[ArrayLike, " speed"] | None = None,
    method: str = "periodic",
    constraints: Sequence[Constraint] = (),
    penalty_weight: float = 1.0,
    **band_options,
) -> Callable:
    """The function `f(latent, guesses) -> (objective + penalty, (objective, penalty,
    band))` that `optimize` differentiates; `guesses` as for `band_response` (or `None`).
    `band_options` go to `band_response`."""

    def f(latent, guesses):
        model = space.model(space.to_values(latent))
        band = band_response(
            model, speeds, measure=measure, method=method, guesses=guesses, **band_options
        )
        objective = band_objective(band, weights)
        extra = penalty(constraints, model, band, penalty_weight)
        return objective + extra, (objective, extra, band)

    return f


def value_and_gradient(f: Callable, method: str) -> Callable:
    """`g(latent, guesses) -> (value, gradient, aux)` of a `design_objective`: forward mode
    (`jax.jacfwd`) for `"periodic"`, reverse mode (`jax.grad`) for `"transient"`;
    jitted."""
    if method == "periodic":

        def g(latent, guesses):
            def wrapped(z):
                value, aux = f(z, guesses)
                return value, (value, aux)

            grad, (value, aux) = jax.jacfwd(wrapped, has_aux=True)(latent)
            return value, grad, aux

    else:

        def g(latent, guesses):
            (value, aux), grad = jax.value_and_grad(f, has_aux=True)(latent, guesses)
            return value, grad, aux

    return eqx.filter_jit(g)


def optimize(
    space: DesignSpace,
    speeds: Float[ArrayLike, " speed"],
    start: Float[ArrayLike, " var"] | None = None,
    *,
    measure: Measure = "dte_rms",
    weights: Float[ArrayLike, " speed"] | None = None,
    method: str = "periodic",
    optimiser: optax.GradientTransformation | None = None,
    steps: int = 100,
    constraints: Sequence[Constraint] = (),
    penalty_weight: float = 1.0,
    max_gradient_norm: float = 1e6,
    warm_start: bool = True,
    callback: Callable[[int, dict], None] | None = None,
    **band_options,
) -> DesignResult:
    """Minimise a vibration measure over a speed band by gradient descent on the bounded
    design vector.

    **Arguments:**

    - `space`: the `DesignSpace`. `speeds`: rpm, shape `(speed,)`.
    - `start`: initial SI design values, shape `(var,)`; default the base model's.
    - `measure`, `weights`: the band objective (`band_response`, `band_objective`).
    - `method`: `"periodic"` (steady state, forward mode) or `"transient"`.
    - `optimiser`: an optax transformation on the latent vector, fed the gradient of
      the objective divided by its start value (so SI magnitudes such as 1e-6 m do not
      meet Adam's `eps`; default
      `optax.adam(0.1)`: the latent scale is the bounds' logit, so 0.1 moves a variable
      at mid-range by about 2.5 % of its range per step).
    - `steps`: optimiser steps. `constraints`, `penalty_weight`: penalties.
    - `max_gradient_norm`: stop (status "diverging gradient") above this norm of the
      latent gradient of the relative objective, or at a non-finite one: the sign of chaos
      in a transient objective.
    - `warm_start`: start each step's orbit solves from the previous orbits (periodic).
    - `callback`: called as `callback(step, record)` after each evaluation, `record` a
      dict of floats (`objective`, `penalty`, `gradient_norm`, `values`, `seconds`):
      for progress printing.
    - `band_options`: to `band_response` (e.g. `transient_periods`, `kept_periods`,
      `samples_per_period`).

    **Returns:** a `DesignResult`. The loop stops early when a response turns irregular
    (a failed orbit solve or an unstable orbit: its gradient is no design sensitivity)
    or the gradient diverges; `status` says which and where.

    **Raises:** `IrregularMotionError` if the start itself is irregular; `ValueError`
    for a bad `start` shape or method.
    """
    if method not in ("periodic", "transient"):
        raise ValueError(f"method must be 'periodic' or 'transient', got {method!r}")
    speeds = jnp.asarray(speeds, space.base.speed.dtype)
    x0 = space.initial() if start is None else jnp.asarray(start, space.lower.dtype)
    if x0.shape != (space.size,):
        raise ValueError(f"start must have shape {(space.size,)}, got {x0.shape}")
    optimiser = optax.adam(0.1) if optimiser is None else optimiser
    f = design_objective(
        space,
        speeds,
        measure=measure,
        weights=weights,
        method=method,
        constraints=constraints,
        penalty_weight=penalty_weight,
        **band_options,
    )
    g = value_and_gradient(f, method)
    latent = space.to_latent(x0)
    opt_state = optimiser.init(latent)
    guesses = None
    rows: list[tuple] = []
    best = None
    first_band = None
    status = "completed"
    for step in range(steps + 1):
        start_time = time.perf_counter()
        value, grad, (objective, extra, band) = g(latent, guesses)
        grad = jax.block_until_ready(grad)
        seconds = time.perf_counter() - start_time
        regular = bool(np.all(np.asarray(band.regular)))
        if step == 0:
            if not regular:
                raise IrregularMotionError(
                    "the start design's response is not a stable periodic orbit at:\n"
                    + band.describe_irregular()
                )
            first_band = band
            # The optimiser sees the objective relative to its start value.
            scale = 1 / max(abs(float(value)), np.finfo(np.float64).tiny)
        elif not regular:
            status = f"stopped at step {step}: irregular response at\n" + band.describe_irregular()
            break
        norm = float(jnp.linalg.norm(grad))
        values = space.to_values(latent)
        # The map is diagonal: d objective / dx = (d objective / dz) / (dx / dz).
        s = jax.nn.sigmoid(latent)
        grad_values = grad / ((space.upper - space.lower) * s * (1 - s))
        rows.append((value, objective, extra, values, grad_values, norm, seconds))
        if callback is not None:
            callback(
                step,
                {
                    "objective": float(objective),
                    "penalty": float(extra),
                    "gradient_norm": norm,
                    "values": dict(zip(space.names, map(float, values), strict=True)),
                    "seconds": seconds,
                },
            )
        if best is None or float(value) < float(best[0]):
            best = (value, objective, values, band)
        if not np.isfinite(norm) or norm * scale > max_gradient_norm:
            status = (
                f"stopped at step {step}: diverging gradient (relative latent norm "
                f"{norm * scale:.3g}); "
                "the response may be chaotic"
            )
            break
        if step == steps:
            break
        with jax.numpy_dtype_promotion("standard"):  # optax mixes int counts and floats
            updates, opt_state = optimiser.update(grad * scale, opt_state, latent)
        latent = optax.apply_updates(latent, updates)
        if warm_start and method == "periodic":
            guesses = band.states
    assert best is not None and first_band is not None
    stacked = [jnp.stack([jnp.asarray(r[i]) for r in rows]) for i in range(7)]
    history = History(
        objective=stacked[1],
        penalty=stacked[2],
        values=stacked[3],
        gradient=stacked[4],
        gradient_norm=stacked[5],
        seconds=stacked[6],
    )
    return DesignResult(
        names=space.names,
        initial=stacked[3][0],
        optimum=best[2],
        objective_initial=stacked[1][0],
        objective_optimum=best[1],
        history=history,
        band_initial=first_band,
        band_optimum=best[3],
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
    guesses: Float[Array, "speed 10"] | None = None,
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
