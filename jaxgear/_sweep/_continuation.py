"""Pseudo-arclength continuation of the periodic orbits of a forced system in one scalar
parameter, with their Floquet multipliers and the folds, period doublings and
Neimark-Sacker points along the branch.

A point of the branch is `x = (u / sigma, s)`: an orbit's state at the section time `t0`
(`sigma` the `state_scale`) and the scaled parameter `s = (p - start) / (stop - start)`,
so that the range is `s in [0, 1]` whatever the unit. It solves the shooting equations
`G(x) = P(u; p) - u = 0`, `P` the stroboscopic map over `n_periods` forcing periods
(`jaxgear._solve._periodic.period_map`). From a point `x_k` with unit tangent `t_k` (the null
vector of `dG/dx`, oriented along the branch) the next point is predicted at
`x_k + h t_k` and corrected by Newton's method on the bordered system

    [ M - I   dP/ds ] dx = -[ G(x)                  ]
    [      t_k^T    ]       [ t_k . (x - x_k - h t_k)]

(`M = dP/du`, the monodromy matrix; both blocks by one `jax.jacfwd` of the map, and the
last Jacobian of a converged solve is taken at its solution). The arclength equation
keeps the system regular at a fold, where `M - I` is singular, so the branch is followed
round it. The step `h` grows when Newton converges in few iterations and shrinks when it
needs many, fails, or the tangent turns by more than `max_turn`.

At every point the eigenvalues of `M` are the Floquet multipliers. Three test functions
change sign at the three codimension-one bifurcations of a forced orbit:

- fold (a real multiplier through +1): the parameter component of the tangent;
- period doubling (a real multiplier through -1): `det(M + I) = prod(mu + 1)`;
- Neimark-Sacker (a complex pair through the unit circle): the bialternate-product
  determinant `det(M (.) M - I) = prod_{i<j} (mu_i mu_j - 1)`, whose sign changes also
  when two real multipliers pass `mu_i mu_j = 1` (a neutral saddle); such roots are
  discarded by the multipliers found there.

A sign change between two points is located by the Illinois false-position method on the
arclength step from the first of them, each trial a corrected point of the branch, to
`locate_tol` in arclength.

All of this is written for any representation of the orbit (`method=`, an
`AbstractOrbitMethod`): shooting, described above, or harmonic balance, whose unknowns are
the orbit's Fourier coefficients, its residual their balance and its multipliers Hill's
or the monodromy's along the series (`jaxgear._sweep._harmonic_balance`).
"""

import functools
import math
import typing
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Complex, Float, Int

from .._custom_types import Scalar
from .._dynamics._family import AbstractForcedFamily, ModelFamily
from .._dynamics._model import AbstractGearModel
from .._solve._periodic import STABILITY_LABELS, stability_code
from ._fold_point import minimally_augmented
from ._orbit_method import AbstractOrbitMethod, Shooting
from ._point import _check_values, parse_parameter
from ._sweeps import _version, model_attributes


BIFURCATION_LABELS = ("fold", "period-doubling", "neimark-sacker")
"""`Branch.bifurcation_kind` indexes these."""


# ----------------------------------------------------------------------------------------
# Options and results
# ----------------------------------------------------------------------------------------


class ContinuationOptions(eqx.Module):
    """How `continue_orbits` steps along a branch. Lengths are in the scaled variables
    `(u / state_scale, (p - start) / parameter_scale)`.

    **Fields:**

    - `step`, `min_step`, `max_step`: first, smallest and largest arclength step. The
      branch ends when a step below `min_step` fails.
    - `max_points`: the most points kept.
    - `max_newton_steps`: Jacobian evaluations per corrector; `target_newton_steps`:
      Newton updates at which the step is kept (fewer grow it by `growth`, more shrink
      it).
    - `growth`: step factor after an easy correction (its inverse after a hard one).
    - `max_turn`: the largest angle (rad) between successive tangents; a step that
      turns more is halved.
    - `rtol`, `atol`: Newton stops when `max|P(u) - u| <= atol + rtol max|u|` (scaled
      state).
    - `locate_tol`, `max_locate_steps`: arclength accuracy and iteration limit of the
      location of a bifurcation.
    - `parameter_scale`: the parameter's unit length; default `stop - start`.
    - `state_scale`: the state's unit length (a number).
    - `stability_tolerance`: a point is stable when every multiplier has modulus below
      `1 - stability_tolerance`.
    - `samples`: states kept over one period of each orbit (0: none).

    **Raises:** `ValueError` for steps out of order or non-positive tolerances.
    """

    step: float = 0.02
    min_step: float = 1e-6
    max_step: float = 0.1
    max_points: int = 500
    max_newton_steps: int = 8
    target_newton_steps: int = 3
    growth: float = 1.5
    max_turn: float = 0.4
    rtol: float = 1e-8
    atol: float = 1e-9
    locate_tol: float = 1e-9
    max_locate_steps: int = 40
    parameter_scale: float | None = None
    state_scale: float = 1.0
    stability_tolerance: float = 0.0
    samples: int = 64

    def __check_init__(self):
        if not 0 < self.min_step <= self.step <= self.max_step:
            raise ValueError(
                "ContinuationOptions: need 0 < min_step <= step <= max_step, got "
                f"{self.min_step}, {self.step}, {self.max_step}"
            )
        for name in ("rtol", "atol", "locate_tol", "state_scale", "max_turn"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ContinuationOptions: {name} must be > 0")
        if self.growth <= 1:
            raise ValueError("ContinuationOptions: growth must be > 1")
        for name in ("max_points", "max_newton_steps", "target_newton_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"ContinuationOptions: {name} must be >= 1")
        if self.samples < 0:
            raise ValueError("ContinuationOptions: samples must be >= 0")
        if self.parameter_scale is not None and not self.parameter_scale > 0:
            raise ValueError("ContinuationOptions: parameter_scale must be > 0")


class Branch(eqx.Module):
    """A branch of periodic orbits, as `continue_orbits` follows it.

    **Fields** (`point` along the branch, `state` the system's states, `sample` over one
    orbit period, `bifurcation` the detected points):

    - `parameter`: `(point,)`, in the parameter's unit. `arclength`: `(point,)`, scaled.
    - `state`: the orbit's state at the section, `(point, state)` (SI for a model).
    - `multipliers`: Floquet multipliers, largest modulus first, `(point, state)`.
    - `stability_code`: `(point,)`, indices into `jaxgear._solve._periodic.STABILITY_LABELS`.
    - `newton_steps`, `residual`: Jacobian evaluations of the corrector and `max|P(u) -
      u|` (vector-field units), `(point,)`.
    - `period`: the orbit's period, `(point,)` (s for a model).
    - `times`, `samples`: `(point, sample)` times from the section and the states there,
      `(point, sample, state)`; `outputs`: derived quantities there (`dte`, `mesh_force`
      for a model), each `(point, sample, ...)`.
    - `bifurcation_kind`: `(bifurcation,)`, indices into `BIFURCATION_LABELS`;
      `bifurcation_parameter`, `bifurcation_state`, `bifurcation_multipliers`; and
      `bifurcation_index`, the point after which each lies.
    - `unknowns`: `(point, unknown)`, each orbit as its method holds it, in the vector
      field's units (the state at the section for `Shooting`, the Fourier coefficients for
      `HarmonicBalance`); `bifurcation_unknowns`, the same of each located bifurcation;
      `method`, that `AbstractOrbitMethod`.
    - `parameter_name`, `parameter_unit`, `state_names`, `n_periods`, `status` (why the
      branch ended: `"reached stop"`, `"returned to start"`, `"max_points"`,
      `"step below min_step"`).
    """

    parameter: Float[Array, " point"]
    arclength: Float[Array, " point"]
    state: Float[Array, "point state"]
    multipliers: Complex[Array, "point state"]
    stability_code: Int[Array, " point"]
    newton_steps: Int[Array, " point"]
    residual: Float[Array, " point"]
    period: Float[Array, " point"]
    times: Float[Array, "point sample"]
    samples: Float[Array, "point sample state"]
    outputs: dict[str, Array]
    bifurcation_kind: Int[Array, " bifurcation"]
    bifurcation_parameter: Float[Array, " bifurcation"]
    bifurcation_state: Float[Array, "bifurcation state"]
    bifurcation_multipliers: Complex[Array, "bifurcation state"]
    bifurcation_index: Int[Array, " bifurcation"]
    unknowns: Float[Array, "point unknown"]
    bifurcation_unknowns: Float[Array, "bifurcation unknown"]
    model: Any
    method: AbstractOrbitMethod
    parameter_name: str = eqx.field(static=True)
    parameter_unit: str = eqx.field(static=True)
    state_names: tuple[str, ...] = eqx.field(static=True)
    output_units: tuple[tuple[str, str], ...] = eqx.field(static=True)
    n_periods: int = eqx.field(static=True)
    status: str = eqx.field(static=True)

    @property
    def stable(self) -> Array:
        """`(point,)` booleans: every multiplier inside the unit circle."""
        return self.stability_code == 0

    @property
    def spectral_radius(self) -> Array:
        """`(point,)`: the largest modulus of the multipliers."""
        return jnp.abs(self.multipliers[:, 0])

    def bifurcations(self) -> list[tuple[str, float, np.ndarray]]:
        """`(label, parameter, multipliers)` of each detected point, in branch order."""
        return [
            (BIFURCATION_LABELS[int(k)], float(p), np.asarray(mu))
            for k, p, mu in zip(
                self.bifurcation_kind,
                self.bifurcation_parameter,
                self.bifurcation_multipliers,
                strict=True,
            )
        ]

    def to_dataset(self):
        """The branch as an `xarray.Dataset`: variables over `point` (and `state`,
        `sample`), the bifurcation points over `bifurcation`, multipliers as real and
        imaginary parts, and the model's parameters and the jaxgear version as
        attributes. Write it with `jaxgear.save_sweep` (netCDF)."""
        import xarray as xr

        units = dict(self.output_units)
        state_units = _state_units(self.state_names, self.model is not None)
        coords = {
            "point": ("point", np.arange(self.parameter.shape[0])),
            "state": ("state", np.asarray(self.state_names)),
            "sample": ("sample", np.arange(self.times.shape[1])),
            "bifurcation": ("bifurcation", np.arange(self.bifurcation_kind.shape[0])),
        }
        p_attrs = {"units": self.parameter_unit, "long_name": self.parameter_name}
        variables = {
            "parameter": ("point", np.asarray(self.parameter), p_attrs),
            "arclength": ("point", np.asarray(self.arclength)),
            "state_at_section": (("point", "state"), np.asarray(self.state), state_units),
            "multipliers_real": (("point", "state"), np.asarray(self.multipliers.real)),
            "multipliers_imag": (("point", "state"), np.asarray(self.multipliers.imag)),
            "spectral_radius": ("point", np.asarray(self.spectral_radius)),
            "stable": ("point", np.asarray(self.stable).astype(np.int8)),
            "stability": (
                "point",
                np.asarray(self.stability_code).astype(np.int8),
                {
                    "flag_values": np.arange(len(STABILITY_LABELS), dtype=np.int8),
                    "flag_meanings": " ".join(s.replace("-", "_") for s in STABILITY_LABELS),
                },
            ),
            "newton_steps": ("point", np.asarray(self.newton_steps)),
            "residual": ("point", np.asarray(self.residual)),
            "period": ("point", np.asarray(self.period)),
            "time": (("point", "sample"), np.asarray(self.times)),
            "orbit": (("point", "sample", "state"), np.asarray(self.samples), state_units),
            "bifurcation_kind": (
                "bifurcation",
                np.asarray(self.bifurcation_kind).astype(np.int8),
                {
                    "flag_values": np.arange(len(BIFURCATION_LABELS), dtype=np.int8),
                    "flag_meanings": " ".join(s.replace("-", "_") for s in BIFURCATION_LABELS),
                },
            ),
            "bifurcation_parameter": (
                "bifurcation",
                np.asarray(self.bifurcation_parameter),
                p_attrs,
            ),
            "bifurcation_state": (
                ("bifurcation", "state"),
                np.asarray(self.bifurcation_state),
                state_units,
            ),
            "bifurcation_multipliers_real": (
                ("bifurcation", "state"),
                np.asarray(self.bifurcation_multipliers.real),
            ),
            "bifurcation_multipliers_imag": (
                ("bifurcation", "state"),
                np.asarray(self.bifurcation_multipliers.imag),
            ),
            "bifurcation_index": ("bifurcation", np.asarray(self.bifurcation_index)),
        }
        for name, value in self.outputs.items():
            value = np.asarray(value)
            dims = ("point", "sample") + (("mesh",) if value.ndim == 3 else ())
            variables[f"orbit_{name}"] = (dims, value, {"units": units.get(name, "")})
        attrs = {
            "title": "jaxgear continuation",
            "jaxgear_version": _version(),
            "parameter": self.parameter_name,
            "n_periods": self.n_periods,
            "status": self.status,
            "method": self.method.name,
        }
        for name, (dims, value, var_attrs) in self.method.dataset_variables(self).items():
            variables[name] = (dims, value, var_attrs)
        attrs.update(self.method.dataset_attributes())
        if self.model is not None:
            attrs.update(model_attributes(self.model))
        return xr.Dataset(variables, coords=coords, attrs=attrs)


def _state_units(names: tuple[str, ...], si: bool) -> dict[str, str]:
    del names
    return {"units": "m (displacements), m/s (velocities)"} if si else {}


# ----------------------------------------------------------------------------------------
# The corrector (compiled) and the analysis of a point (host)
# ----------------------------------------------------------------------------------------


class _Numerics(eqx.Module):
    """What the compiled corrector needs besides the point: the section, the scales, the
    orbit's representation and Newton's settings (static)."""

    t0: Scalar
    start: Scalar
    scale: Scalar
    sigma: Scalar
    method: AbstractOrbitMethod
    n_states: int = eqx.field(static=True)
    n_periods: int = eqx.field(static=True)
    max_newton_steps: int = eqx.field(static=True)
    rtol: float = eqx.field(static=True)
    atol: float = eqx.field(static=True)

    @classmethod
    def of(cls, options, dtype, *, t0, start, scale, n_periods, method, n_states):
        """The numerics of a continuation with `options` (`ContinuationOptions`), in
        `dtype`, mapping `s` to the parameter `start + scale s`."""
        return cls(
            t0=jnp.asarray(t0, dtype),
            start=jnp.asarray(start, dtype),
            scale=jnp.asarray(scale, dtype),
            sigma=jnp.asarray(options.state_scale, dtype),
            method=method,
            n_states=n_states,
            n_periods=n_periods,
            max_newton_steps=options.max_newton_steps,
            rtol=options.rtol,
            atol=options.atol,
        )

    def parameter(self, s):
        return self.start + self.scale * s


def _residual(family, numerics: _Numerics, x: Array) -> Array:
    """The method's residual in the scaled unknowns at `x = (z, s)`, `z` the unknowns over
    `sigma`."""
    m = x.shape[0] - 1
    g = numerics.method.residual(
        family, numerics.parameter(x[m]), numerics.t0, numerics.n_periods, x[:m] * numerics.sigma
    )
    return g / numerics.sigma


def _linearised(family, numerics: _Numerics, x: Array) -> tuple[Array, Array]:
    """`_residual` at `x` and its Jacobian `(m, m + 1)` in `x`."""
    m = x.shape[0] - 1
    g, dz, dp = numerics.method.linearise(
        family, numerics.parameter(x[m]), numerics.t0, numerics.n_periods, x[:m] * numerics.sigma
    )
    jacobian = jnp.concatenate([dz, (dp * numerics.scale)[:, None] / numerics.sigma], 1)
    return g / numerics.sigma, jacobian


def _encode(family, numerics: _Numerics, parameter, u: Array) -> np.ndarray:
    """The point `(z / sigma, s)` of the orbit through the state `u` (vector-field units)
    at `parameter`."""
    z = _encoded(family, numerics, jnp.asarray(parameter, numerics.t0.dtype), jnp.asarray(u))
    s = (parameter - float(numerics.start)) / float(numerics.scale)
    return np.append(np.asarray(z) / float(numerics.sigma), s)


@eqx.filter_jit
def _encoded(family, numerics, parameter, u):
    return numerics.method.encode(family, parameter, numerics.t0, numerics.n_periods, u)


class _Corrected(typing.NamedTuple):
    """What the compiled corrector returns: the point `x`, the Jacobian `(m, m + 1)` of
    the residual there, the residual's size, the Jacobian evaluations, whether Newton
    converged, the unit tangent at `x` and the method's `multiplier_source` there."""

    x: Array
    jacobian: Array
    residual: Array
    steps: Array
    converged: Array
    tangent: Array
    source: Array


@eqx.filter_jit
def _correct(family, numerics: _Numerics, predicted: Array, border: Array, orient: Array):
    """Newton on the bordered system from `predicted` with the arclength equation
    `border . (x - predicted) = 0`, then the analysis that needs the converged point's
    Jacobian: the tangent (the null vector of the Jacobian, from the same LU
    factorisation as the last Newton step, oriented along `orient`) and the method's
    `multiplier_source`. Returns a `_Corrected`."""
    m = predicted.shape[0] - 1
    last = jnp.zeros(m + 1, predicted.dtype).at[m].set(1.0)

    def body(carry):
        x, _, _, _, k, _, _ = carry
        g, jacobian = _linearised(family, numerics, x)
        residual = jnp.max(jnp.abs(g))
        finite = jnp.all(jnp.isfinite(jacobian)) & jnp.all(jnp.isfinite(g))
        converged = finite & (residual <= numerics.atol + numerics.rtol * jnp.max(jnp.abs(x[:m])))
        matrix = jnp.concatenate([jacobian, border[None]], 0)
        rhs = jnp.concatenate([g, jnp.dot(border, x - predicted)[None]])
        factors = jax.scipy.linalg.lu_factor(jnp.where(finite, matrix, jnp.eye(m + 1)))
        solved = jax.scipy.linalg.lu_solve(
            factors, jnp.stack([-jnp.where(finite, rhs, 0), last], 1)
        )
        x_new = jnp.where(converged | ~finite, x, x + solved[:, 0])
        return x_new, jacobian, solved[:, 1], residual, k + 1, converged, ~finite

    def cond(carry):
        *_, k, converged, failed = carry
        return (~converged) & (~failed) & (k < numerics.max_newton_steps)

    zero = jnp.zeros((), predicted.dtype)
    init = (predicted, jnp.zeros((m, m + 1), predicted.dtype), last, zero, 0, False, False)
    x, jacobian, null, residual, k, converged, _ = jax.lax.while_loop(cond, body, init)
    tangent = null / jnp.linalg.norm(null)
    tangent = jnp.where(jnp.dot(tangent, orient) < 0, -tangent, tangent)
    source = numerics.method.multiplier_source(
        family,
        numerics.parameter(x[m]),
        numerics.t0,
        numerics.n_periods,
        x[:m] * numerics.sigma,
        jacobian[:, :m],
    )
    return _Corrected(x, jacobian, residual * numerics.sigma, k, converged, tangent, source)


def _tests(mu: np.ndarray, tangent: np.ndarray) -> np.ndarray:
    """Fold, period-doubling and Neimark-Sacker test functions at a point."""
    i, j = _pairs(mu.shape[0])
    ns = np.prod(mu[i] * mu[j] - 1).real if i.size else 1.0
    return np.asarray([tangent[-1], np.prod(mu + 1).real, ns])


@functools.cache
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The index pairs `i < j` of `n` multipliers."""
    return np.triu_indices(n, 1)


class _Point(typing.NamedTuple):
    x: np.ndarray
    tangent: np.ndarray
    multipliers: np.ndarray
    tests: np.ndarray
    residual: float
    steps: int


def _point(family, numerics, predicted, tangent, orient=None) -> _Point | None:
    """Correct `predicted` with the border `tangent` and analyse it: the new tangent
    (oriented along `orient`, default `tangent`), multipliers and test functions; `None`
    if Newton fails."""
    orient = tangent if orient is None else orient
    return _analyse(numerics, _correct(family, numerics, predicted, tangent, orient))


def _at_fixed_parameter(family, numerics, x) -> _Point | None:
    """`_point` from `x` with its parameter held (the border along the parameter alone)."""
    border = np.zeros(x.shape[0])
    border[-1] = 1.0
    return _point(family, numerics, x, border)


def _analyse(numerics, corrected: _Corrected) -> _Point | None:
    """The host's part of a point: its multipliers and test functions; `None` if Newton
    failed or the tangent is not finite."""
    tangent = np.asarray(corrected.tangent)
    if not bool(corrected.converged) or not np.all(np.isfinite(tangent)):
        return None
    return _host_point(
        numerics, corrected.x, tangent, corrected.source, corrected.residual, corrected.steps
    )


def _host_point(numerics, x, tangent, source, residual, steps) -> _Point:
    """A converged point on the host: its multipliers (the method's, from `source`) and
    test functions."""
    tangent = np.asarray(tangent)
    mu = numerics.method.multipliers(np.asarray(source), numerics.n_states)
    return _Point(np.asarray(x), tangent, mu, _tests(mu, tangent), float(residual), int(steps))


@eqx.filter_jit
def _correct_many(family, numerics: _Numerics, starts, predicted, tangent):
    """`_correct` at fixed parameters `starts (m,)` from `predicted (m, n + 1)`, side by
    side (`vmap`)."""

    def one(start, x):
        return _correct(
            family, eqx.tree_at(lambda m: m.start, numerics, start), x, tangent, tangent
        )

    return jax.vmap(one)(starts, predicted)


def _confirmed(kind: int, mu: np.ndarray, tolerance: float) -> bool:
    """Whether the multipliers at a located root show the bifurcation, to `tolerance` (the
    method's `bifurcation_tolerance`): a multiplier near +1 for a fold (not a bound of the
    range), near -1 for a period doubling, a complex pair on the circle for
    Neimark-Sacker (not a neutral saddle)."""
    if kind == 0:
        return bool(np.min(np.abs(mu - 1)) < tolerance)
    if kind == 1:
        return bool(np.min(np.abs(mu + 1)) < tolerance)
    pair = np.abs(mu.imag) > 1e-6
    return bool(np.any(pair & (np.abs(np.abs(mu) - 1) < tolerance)))


def _locate(family, numerics, a: _Point, b: _Point, kind: int, options) -> _Point | None:
    """The root of test function `kind` between `a` and `b` on the branch, by the
    Illinois false-position method on the arclength step from `a`."""
    lo, hi = 0.0, float(np.dot(a.tangent, b.x - a.x))
    f_lo, f_hi = a.tests[kind], b.tests[kind]
    best, side = None, 0
    for _ in range(options.max_locate_steps):
        h = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        if not min(lo, hi) < h < max(lo, hi):
            h = 0.5 * (lo + hi)
        trial = _point(family, numerics, a.x + h * a.tangent, a.tangent)
        if trial is None:
            return best
        best = trial
        f = trial.tests[kind]
        if np.sign(f) == np.sign(f_lo):
            lo, f_lo = h, f
            if side == -1:
                f_hi *= 0.5
            side = -1
        else:
            hi, f_hi = h, f
            if side == 1:
                f_lo *= 0.5
            side = 1
        if abs(hi - lo) < options.locate_tol or f == 0:
            break
    return best


# ----------------------------------------------------------------------------------------
# The driver
# ----------------------------------------------------------------------------------------


def continue_orbits(
    family: AbstractForcedFamily,
    start: float,
    stop: float,
    guess: Float[Array, " state"],
    *,
    options: ContinuationOptions = ContinuationOptions(),
    n_periods: int = 1,
    t0: float = 0.0,
    method: AbstractOrbitMethod = Shooting(),
    parameter_name: str = "parameter",
) -> Branch:
    """Follow the period-`n_periods` orbits of `family` from parameter `start` toward
    `stop` by pseudo-arclength continuation, through folds, with the Floquet multipliers
    of every point and the folds, period doublings and Neimark-Sacker points located.

    **Arguments:**

    - `family`: an `AbstractForcedFamily` (`ForcedFamily`, `ModelFamily`).
    - `start`, `stop`: the parameter range (its unit). The branch ends where it leaves
      the range (the last point is put on the bound), or after `options.max_points`.
    - `guess`: a state near the orbit at `start`, at the section time `t0`, in the
      vector field's units, shape `(n,)` (typically the state after a transient).
    - `options`: a `ContinuationOptions`.
    - `n_periods`: `n` of a period-`n` orbit (static); `t0`: the section time.
    - `method`: how the orbit is represented and solved for: `Shooting()` (the state at
      the section and the period map, with its solver) or `HarmonicBalance(harmonics)`
      (a Fourier series balanced by AFT, its stability by Hill's method or the
      monodromy along the series).
    - `parameter_name`: for the dataset.

    **Returns:** a `Branch`.

    **Raises:** `ValueError` for `start == stop`, a `guess` that is not a vector,
    `n_periods < 1`, or a family the method cannot hold; `RuntimeError` if no orbit is found
    at `start` from `guess`.
    """
    if n_periods < 1:
        raise ValueError(f"n_periods must be >= 1, got {n_periods}")
    method.check(family, n_periods)
    guess = jnp.asarray(guess)
    if guess.ndim != 1:
        raise ValueError(f"guess must be a state vector, shape (n,), got {guess.shape}")
    numerics, end = _range_numerics(
        options,
        guess.dtype,
        start,
        stop,
        t0=t0,
        n_periods=n_periods,
        method=method,
        n_states=guess.shape[0],
    )
    first = _at_fixed_parameter(family, numerics, _encode(family, numerics, start, guess))
    if first is None:
        raise RuntimeError(
            f"no periodic orbit found at {parameter_name} = {start:g} from the guess "
            "(Newton did not converge): start from a settled state"
        )
    points, arclength, found, status = _follow(family, numerics, first, options, end)
    return _assemble(family, numerics, points, arclength, found, options, parameter_name, status)


def _range_numerics(options, dtype, start, stop, *, t0, n_periods, method, n_states):
    """The `_Numerics` of a branch from `start` toward `stop` (`ValueError` unless both
    are finite and differ), and the scaled parameter's end, `s = end` at `stop`."""
    if not (math.isfinite(start) and math.isfinite(stop)) or start == stop:
        raise ValueError(f"start and stop must be finite and differ, got {start}, {stop}")
    scale = math.copysign(options.parameter_scale or abs(stop - start), stop - start)
    numerics = _Numerics.of(
        options,
        dtype,
        t0=t0,
        start=start,
        scale=scale,
        n_periods=n_periods,
        method=method,
        n_states=n_states,
    )
    return numerics, (stop - start) / scale


def _follow(family, numerics, first: _Point, options, end: float):
    """Step along the branch from `first` until it leaves `s in [0, end]`: the points,
    their arclength, the located bifurcations and why it ended."""
    points = [first]
    h = options.step
    status = "max_points"
    cos_turn = math.cos(options.max_turn)
    while len(points) < options.max_points:
        a = points[-1]
        b = _point(family, numerics, a.x + h * a.tangent, a.tangent)
        if b is None or np.dot(b.tangent, a.tangent) < cos_turn:
            if h <= options.min_step:
                status = "step below min_step"
                break
            h = max(0.5 * h, options.min_step)
            continue
        b, ended = _onto_bound(family, numerics, a, b, end)
        points.append(b)
        if ended is not None:
            status = ended
            break
        h = _next_step(h, b.steps, options)
    arclength, found = _located(family, numerics, points, options)
    return points, arclength, found, status


def _next_step(h: float, steps: int, options) -> float:
    """The arclength step after a point that Newton reached in `steps` Jacobian
    evaluations: longer when it needed fewer updates than `target_newton_steps`, shorter
    when it needed more."""
    updates = steps - 1
    if updates < options.target_newton_steps:
        return min(h * options.growth, options.max_step)
    if updates > options.target_newton_steps:
        return max(h / options.growth, options.min_step)
    return h


def _onto_bound(family, numerics, a: _Point, b: _Point, end: float):
    """`(b, None)` when `b` lies in `s in [0, end]`; otherwise the point on the bound it
    crossed (corrected there from the chord `a`-`b`; `b` itself if that fails) and why the
    branch ends."""
    n = b.x.shape[0] - 1
    if 0 <= b.x[n] <= end:
        return b, None
    bound = end if b.x[n] > end else 0.0
    fraction = (bound - a.x[n]) / (b.x[n] - a.x[n])
    e_s = np.zeros(n + 1)
    e_s[n] = 1.0
    on_bound = _point(family, numerics, a.x + fraction * (b.x - a.x), e_s, a.tangent)
    return (b if on_bound is None else on_bound), (
        "reached stop" if bound == end else "returned to start"
    )


def _located(family, numerics, points: list[_Point], options):
    """The arclength at each point, and the bifurcations between neighbours: where a test
    function changes sign, its root located and confirmed by the multipliers there, as
    `(kind, index of the point before, point)`."""
    arclength, found = [0.0], []
    tolerance = numerics.method.bifurcation_tolerance
    for i, (a, b) in enumerate(zip(points[:-1], points[1:], strict=True)):
        for kind in range(3):
            if np.sign(a.tests[kind]) != np.sign(b.tests[kind]):
                located = _locate(family, numerics, a, b, kind, options)
                if located is not None and _confirmed(kind, located.multipliers, tolerance):
                    found.append((kind, i, located))
        arclength.append(arclength[-1] + float(np.linalg.norm(b.x - a.x)))
    return arclength, found


def switch_period_doubling(
    family: AbstractForcedFamily,
    branch: Branch,
    index: int,
    stop: float,
    *,
    options: ContinuationOptions = ContinuationOptions(),
    t0: float = 0.0,
) -> Branch:
    """Follow the period-doubled branch born at the period doubling `index` of `branch`
    toward `stop`: the orbits of period `2 n_periods`.

    At the flip the orbit, represented over `2 n` periods, is a pitchfork: its new branch
    leaves the old one along the null vector `v` of the residual's Jacobian there (for
    shooting, the eigenvector of the multiplier -1; for harmonic balance, the mode of the
    odd harmonics of the doubled period), with no change of parameter. The first point is
    predicted at `z* + step v` and corrected with the border `(v, 0)` (so Newton cannot
    fall back onto the period-`n` orbit), then the branch is followed as by
    `continue_orbits` with the branch's method at twice the period (`method.doubled()`:
    twice the harmonics for harmonic balance), its bifurcations located (a period
    doubling on it is the next of the cascade: switch again).

    **Arguments:** `family`, and `branch` from `continue_orbits` or `continue_response`
    (with `ModelFamily(model, name)`); `index` into its bifurcations; `stop`, the end of the
    parameter range, on the side where the new branch exists (a supercritical flip: where
    the old orbit is unstable); `options` and `t0` as for `continue_orbits`.

    **Returns:** the `Branch` of period-`2 n` orbits, from the period doubling.

    **Raises:** `ValueError` if bifurcation `index` is not a period doubling or `stop` is the
    flip's parameter; `RuntimeError` if no period-doubled orbit is found next to it.
    """
    if BIFURCATION_LABELS[int(branch.bifurcation_kind[index])] != "period-doubling":
        raise ValueError(f"bifurcation {index} of the branch is not a period doubling")
    start = float(branch.bifurcation_parameter[index])
    if stop == start or not math.isfinite(stop):
        raise ValueError(f"stop must be finite and differ from the flip at {start:g}")
    dtype = branch.state.dtype
    u = np.asarray(
        _from_si_many(
            family,
            jnp.asarray([start], dtype),
            jnp.asarray(branch.bifurcation_state[index])[None],
        )[0]
    )
    doubled, end = _range_numerics(
        options,
        dtype,
        start,
        stop,
        t0=t0,
        n_periods=2 * branch.n_periods,
        method=branch.method.doubled(),
        n_states=u.shape[0],
    )
    x_flip = _encode(family, doubled, start, u)
    m = x_flip.shape[0] - 1
    e_s = jnp.zeros(m + 1, dtype).at[m].set(1.0)
    # The flip's mode: the null vector of the doubled orbit's Jacobian there.
    jacobian = _correct(family, doubled, jnp.asarray(x_flip), e_s, e_s).jacobian
    v = np.linalg.svd(np.asarray(jacobian)[:, :m])[2][-1]
    border = np.append(v, 0.0)
    first = None
    for h in options.step * 0.5 ** np.arange(6):
        first = _point(family, doubled, x_flip + h * border, border, border)
        if first is not None and np.linalg.norm(first.x[:m] - x_flip[:m]) > 0.5 * h:
            break
        first = None
    if first is None:
        raise RuntimeError(f"no period-doubled orbit found next to the flip at {start:g}")
    if first.tangent[m] < 0:  # head toward stop
        first = first._replace(tangent=-first.tangent)
    points, arclength, found, status = _follow(family, doubled, first, options, end)
    name = branch.parameter_name
    return _assemble(family, doubled, points, arclength, found, options, name, status)


def parameter_value(model: AbstractGearModel, name: str) -> float:
    """The value of sweep parameter `name` on `model` (its unit)."""
    return float(np.asarray(parse_parameter(model, name).value(model)).reshape(-1)[0])


class ModelParameter(eqx.Module):
    """`second` of `continue_fold` and `continue_period_doubling` for a `ModelFamily`: sets
    the model's sweep parameter `name` (`backlash`, `mesh_damping_ratio`, ...; the names of
    `jaxgear.sweep`)."""

    name: str = eqx.field(static=True)

    def __call__(self, family: ModelFamily, value: Array) -> ModelFamily:
        parameter = parse_parameter(family.base, self.name)
        return eqx.tree_at(lambda f: f.base, family, parameter.set(family.base, value))


class BifurcationCurve(eqx.Module):
    """A curve of folds or of period doublings in two parameters, as `continue_fold` and
    `continue_period_doubling` follow it.

    **Fields:** `parameter` and `parameter2` `(point,)`, the first (continued) and the
    second parameter of each point; `state` `(point, state)` (the branch's units);
    `multipliers` `(point, state)`, one of which is +1 (fold) or -1 (period doubling) at
    each point; `status`, why it ended (`"reached stop"`, `"returned to start"`,
    `"max_points"`, `"step below min_step"`); `kind`, `"fold"` or `"period-doubling"`.
    """

    parameter: Float[Array, " point"]
    parameter2: Float[Array, " point"]
    state: Float[Array, "point state"]
    multipliers: Complex[Array, "point state"]
    status: str = eqx.field(static=True)
    kind: str = eqx.field(static=True, default="fold")


FoldCurve = BifurcationCurve
"""The name of `BifurcationCurve` from before period doublings could be followed."""


@eqx.filter_jit
def _curve_system(family, second, numerics: _Numerics, start2, scale2, x, b, c, shift):
    """The minimally augmented system of a fold (`shift = 0.0`) or a period doubling
    (`2.0`, shooting only; static) at `x = (z, s, s2)`: `(G, g)`, `G` the method's residual
    and `g` the last entry of the solution of `[[A, b], [c^T, 0]] (w, g) = (0, 1)` with
    `A = dG/dz + shift I` (`M - I` or `M + I` for shooting; zero exactly where `A` is
    singular), its Jacobian `(m + 1, m + 2)` (the derivative of `g` by `-psi^T d(A w)`, a
    second derivative of the residual in forward mode), `dG/dz` and the method's
    `multiplier_source`."""
    m = x.shape[0] - 2

    def residual(x):
        at = second(family, start2 + scale2 * x[m + 1])
        return _residual(at, numerics, x[: m + 1])

    value, g, full, jacobian = minimally_augmented(residual, x, m, b, c, shift)
    source = numerics.method.multiplier_source(
        second(family, start2 + scale2 * x[m + 1]),
        numerics.parameter(x[m]),
        numerics.t0,
        numerics.n_periods,
        x[:m] * numerics.sigma,
        jacobian[:, :m],
    )
    return jnp.concatenate([value, g[None]]), full, jacobian[:, :m], source


def continue_fold(
    family: AbstractForcedFamily,
    second: Callable[[AbstractForcedFamily, Array], AbstractForcedFamily],
    branch: Branch,
    index: int,
    start2: float,
    stop2: float,
    *,
    options: ContinuationOptions = ContinuationOptions(),
    t0: float = 0.0,
) -> BifurcationCurve:
    """Follow the fold `index` of `branch` in a second parameter: the curve of folds in the
    (parameter, parameter2) plane, by pseudo-arclength continuation of the minimally
    augmented system `P(u; p, p2) - u = 0`, `g(u, p, p2) = 0` (`g` of the bordered
    matrix `[[M - I, b], [c^T, 0]]`, bordered by the left and right null vectors of
    `M - I` at the first fold). The curve goes through cusps (where two folds meet) as
    regular points.

    **Arguments:** `family` and `branch` as from `continue_orbits`; `second(family,
    value)`, the family with the second parameter set to `value` (static; for a model,
    `ModelParameter(name)`); `start2`, the second parameter's value of `branch`, and
    `stop2`; `options` (steps in the scaled variables, Newton tolerances), `t0` and the
    solver as for `continue_orbits`.

    **Returns:** a `BifurcationCurve` of kind `"fold"`.

    **Raises:** `ValueError` if bifurcation `index` is not a fold or `start2 == stop2`;
    `RuntimeError` if Newton fails at the first point.
    """
    return _continue_curve(
        "fold",
        family,
        second,
        branch,
        index,
        start2,
        stop2,
        options=options,
        t0=t0,
    )


def continue_period_doubling(
    family: AbstractForcedFamily,
    second: Callable[[AbstractForcedFamily, Array], AbstractForcedFamily],
    branch: Branch,
    index: int,
    start2: float,
    stop2: float,
    *,
    options: ContinuationOptions = ContinuationOptions(),
    t0: float = 0.0,
) -> BifurcationCurve:
    """Follow the period doubling `index` of `branch` in a second parameter: the curve of
    flips (a Floquet multiplier at -1) in the (parameter, parameter2) plane, as
    `continue_fold` follows a fold, with `M + I` in place of `M - I` in the bordered
    matrix `[[M + I, b], [c^T, 0]]` (bordered by the left and right null vectors of
    `M + I` at the first flip).

    **Arguments:** as for `continue_fold`.

    **Returns:** a `BifurcationCurve` of kind `"period-doubling"`.

    **Raises:** `ValueError` if bifurcation `index` is not a period doubling or `start2 ==
    stop2`; `RuntimeError` if Newton fails at the first point.
    """
    return _continue_curve(
        "period-doubling",
        family,
        second,
        branch,
        index,
        start2,
        stop2,
        options=options,
        t0=t0,
    )


def _continue_curve(
    kind,
    family,
    second,
    branch,
    index,
    start2,
    stop2,
    *,
    options,
    t0,
) -> BifurcationCurve:
    """`continue_fold` (`kind` "fold") and `continue_period_doubling` ("period-doubling")."""
    if BIFURCATION_LABELS[int(branch.bifurcation_kind[index])] != kind:
        raise ValueError(f"bifurcation {index} of the branch is not a {kind.replace('-', ' ')}")
    if start2 == stop2 or not (math.isfinite(start2) and math.isfinite(stop2)):
        raise ValueError(f"start2 and stop2 must be finite and differ, got {start2}, {stop2}")
    if kind == "period-doubling" and not branch.method.follows_period_doubling_curves:
        raise ValueError(
            "method: a curve of period doublings is followed by shooting; continue the "
            "branch with method=Shooting()"
        )
    shift = 0.0 if kind == "fold" else 2.0
    dtype = branch.state.dtype
    p1 = float(branch.bifurcation_parameter[index])
    p_range = np.asarray(branch.parameter)
    scale1 = options.parameter_scale or float(np.ptp(p_range)) or 1.0
    scale2 = stop2 - start2
    u = np.asarray(
        _from_si_many(
            family, jnp.asarray([p1], dtype), jnp.asarray(branch.bifurcation_state[index])[None]
        )[0]
    )
    numerics = _Numerics.of(
        options,
        dtype,
        t0=t0,
        start=p1,
        scale=scale1,
        n_periods=branch.n_periods,
        method=branch.method,
        n_states=u.shape[0],
    )
    args = (family, second, numerics, jnp.asarray(start2, dtype), jnp.asarray(scale2, dtype))
    x = np.append(_encode(family, numerics, p1, u), 0.0)
    n = x.shape[0] - 2  # the unknowns
    # Borders: the right and left null vectors of A at the first point.
    guess = jnp.asarray(np.ones(n) / math.sqrt(n))
    _, _, square, _ = _curve_system(*args, jnp.asarray(x), guess, guess, shift)
    left, _, right = np.linalg.svd(np.asarray(square) + shift * np.eye(n))
    b, c = jnp.asarray(left[:, -1]), jnp.asarray(right[-1])

    def solve(predicted, tangent):
        """Newton on (the augmented system, tangent . (x - predicted) = 0)."""
        y = predicted
        for k in range(options.max_newton_steps):
            residual, jacobian, _, source = (
                np.asarray(a) for a in _curve_system(*args, jnp.asarray(y), b, c, shift)
            )
            if not np.all(np.isfinite(jacobian)):
                return None
            size = np.max(np.abs(residual[:n]))
            if k and size <= options.atol + options.rtol * np.max(np.abs(y[:n])):
                if abs(residual[n]) < 1e-8:
                    return y, jacobian, source
            matrix = np.concatenate([jacobian, tangent[None]], 0)
            rhs = np.concatenate([residual, [np.dot(tangent, y - predicted)]])
            y = y - np.linalg.solve(matrix, rhs)
        return None

    def tangent_at(jacobian, orient):
        matrix = np.concatenate([jacobian, orient[None]], 0)
        t = np.linalg.solve(matrix, np.eye(n + 2)[-1])
        return t / np.linalg.norm(t)

    e2 = np.eye(n + 2)[-1]
    found = solve(x, e2)
    if found is None:
        raise RuntimeError(f"Newton did not converge on the {kind} at {p1:g}")

    def multipliers(source):
        return numerics.method.multipliers(source, numerics.n_states)

    x, jacobian, source = found
    tangent = tangent_at(jacobian, e2)
    points = [(x, multipliers(source))]
    h, status = options.step, "max_points"
    cos_turn = math.cos(options.max_turn)
    while len(points) < options.max_points:
        found = solve(x + h * tangent, tangent)
        new = None if found is None else tangent_at(found[1], tangent)
        if new is None or np.dot(new, tangent) < cos_turn:
            if h <= options.min_step:
                status = "step below min_step"
                break
            h = max(0.5 * h, options.min_step)
            continue
        if not 0 <= found[0][n + 1] <= 1:  # onto the bound of the second parameter
            bound = 1.0 if found[0][n + 1] > 1 else 0.0
            fraction = (bound - x[n + 1]) / (found[0][n + 1] - x[n + 1])
            on_bound = solve(x + fraction * (found[0] - x), e2)
            found = on_bound if on_bound is not None else found
            status = "reached stop" if bound == 1 else "returned to start"
        x, jacobian, source = found
        tangent = new
        points.append((x, multipliers(source)))
        if status != "max_points":
            break
        h = min(h * options.growth, options.max_step)
    xs = np.stack([q for q, _ in points])
    parameter, parameter2 = p1 + scale1 * xs[:, n], start2 + scale2 * xs[:, n + 1]
    states = [
        _si_state(second(family, jnp.asarray(q2, dtype)), numerics, q1, z)
        for q1, q2, z in zip(parameter, parameter2, xs[:, :n] * options.state_scale, strict=True)
    ]
    return BifurcationCurve(
        parameter=jnp.asarray(parameter),
        parameter2=jnp.asarray(parameter2),
        state=jnp.stack(states),
        multipliers=jnp.asarray(np.stack([m for _, m in points])),
        status=status,
        kind=kind,
    )


def _assemble(family, numerics, points, arclength, found, options, parameter_name, status):
    m = points[0].x.shape[0] - 1
    n = numerics.n_states
    x = np.stack([p.x for p in points])
    parameter = float(numerics.start) + float(numerics.scale) * x[:, m]
    unknowns = x[:, :m] * options.state_scale
    mu = np.stack([p.multipliers for p in points])
    times, samples, outputs, periods = _orbit_samples(
        family, numerics, jnp.asarray(parameter), jnp.asarray(unknowns), options.samples
    )
    si_states = _to_si(family, numerics, parameter, unknowns)
    kinds = np.asarray([k for k, _, _ in found], dtype=np.int64)
    index = np.asarray([i for _, i, _ in found], dtype=np.int64)
    b_x = np.stack([p.x for _, _, p in found]) if found else np.zeros((0, m + 1))
    b_parameter = float(numerics.start) + float(numerics.scale) * b_x[:, m]
    b_state = _to_si(family, numerics, b_parameter, b_x[:, :m] * options.state_scale)
    b_mu = np.stack([p.multipliers for _, _, p in found]) if found else np.zeros((0, n), complex)
    return Branch(
        parameter=jnp.asarray(parameter),
        arclength=jnp.asarray(arclength),
        state=jnp.asarray(si_states).reshape(-1, n),
        multipliers=jnp.asarray(mu),
        stability_code=stability_code(jnp.asarray(mu), options.stability_tolerance),
        newton_steps=jnp.asarray([p.steps for p in points]),
        residual=jnp.asarray([p.residual for p in points]),
        period=periods,
        times=times,
        samples=samples,
        outputs=outputs,
        bifurcation_kind=jnp.asarray(kinds),
        bifurcation_parameter=jnp.asarray(b_parameter),
        bifurcation_state=jnp.asarray(b_state).reshape(-1, n),
        bifurcation_multipliers=jnp.asarray(b_mu),
        bifurcation_index=jnp.asarray(index),
        unknowns=jnp.asarray(unknowns),
        bifurcation_unknowns=jnp.asarray(b_x[:, :m] * options.state_scale),
        model=family.model(),
        method=numerics.method,
        parameter_name=parameter_name,
        parameter_unit=family.parameter_unit(),
        state_names=family.state_names(n),
        output_units=tuple(family.output_units().items()),
        n_periods=numerics.n_periods,
        status=status,
    )


def _to_si(family, numerics, parameter, unknowns) -> np.ndarray:
    """SI states at the section of the orbits with the given unknowns (vector-field
    units), `(k, n)`."""
    if unknowns.shape[0] == 0:
        return np.zeros((0, numerics.n_states))
    return np.asarray(_si_states(family, numerics, jnp.asarray(parameter), jnp.asarray(unknowns)))


@eqx.filter_jit
def _si_state(family, numerics, parameter, unknowns):
    u = numerics.method.section_state(
        family, parameter, numerics.t0, numerics.n_periods, jnp.asarray(unknowns), numerics.n_states
    )
    return family.to_si(jnp.asarray(parameter), numerics.t0, u)[1]


@eqx.filter_jit
def _si_states(family, numerics, parameter, unknowns):
    return jax.vmap(lambda p, z: _si_state(family, numerics, p, z))(parameter, unknowns)


def _orbit_samples(family, numerics, parameter, unknowns, samples):
    """Times, SI states and outputs over one period of every orbit, and the periods, in
    batches of a fixed size (one compilation)."""
    count = parameter.shape[0]
    n = numerics.n_states
    if samples == 0:
        _, period = jax.vmap(lambda p: family(p))(parameter)
        si_period = jax.vmap(lambda p, t: family.to_si(p, t, jnp.zeros(n, t.dtype))[0])(
            parameter, numerics.n_periods * period
        )
        empty = jnp.zeros((count, 0), parameter.dtype)
        return empty, jnp.zeros((count, 0, n), unknowns.dtype), {}, si_period
    batch = 32
    padded = -(-count // batch) * batch
    p = jnp.concatenate([parameter, jnp.full(padded - count, parameter[-1])])
    z = jnp.concatenate(
        [unknowns, jnp.broadcast_to(unknowns[-1], (padded - count, unknowns.shape[1]))]
    )
    pieces = [
        _sample_batch(family, numerics, p[i : i + batch], z[i : i + batch], samples)
        for i in range(0, padded, batch)
    ]
    joined = jax.tree_util.tree_map(lambda *a: jnp.concatenate(a)[:count], *pieces)
    return joined


@eqx.filter_jit
def _sample_batch(family, numerics, parameter, unknowns, samples: int):
    def one(p, z):
        _, period = family(p)
        period = numerics.n_periods * period
        ts = numerics.t0 + period * jnp.arange(samples, dtype=z.dtype) / samples
        us = numerics.method.orbit(family, p, numerics.t0, numerics.n_periods, z, samples)
        outputs = jax.vmap(lambda t, y: family.outputs(p, t, y))(ts, us)
        si_ts, si_us = jax.vmap(lambda t, y: family.to_si(p, t, y))(ts, us)
        si_period, _ = family.to_si(p, period, us[0])
        return si_ts - si_ts[:1], si_us, outputs, si_period

    return jax.vmap(one)(parameter, unknowns)


class Crossings(eqx.Module):
    """The orbits of a branch at given parameter values (see `orbits_at`).

    **Fields:** `value` `(k,)`, the parameter value of each orbit; `value_index` `(k,)`,
    its index in the values asked for; `segment` `(k,)`, the branch point after which it
    lies; `state` `(k, state)` (the branch's units), `multipliers` `(k, state)`,
    `residual` `(k,)`; `stable` `(k,)`.
    """

    value: Float[Array, " k"]
    value_index: Int[Array, " k"]
    segment: Int[Array, " k"]
    state: Float[Array, "k state"]
    multipliers: Complex[Array, "k state"]
    residual: Float[Array, " k"]

    @property
    def stable(self) -> Array:
        return jnp.abs(self.multipliers[:, 0]) < 1


def orbits_at(
    family: AbstractForcedFamily,
    branch: Branch,
    values: ArrayLike,
    *,
    options: ContinuationOptions = ContinuationOptions(),
    t0: float = 0.0,
    batch: int = 16,
) -> Crossings:
    """Every orbit of `branch` at each of `values`: where a segment between two points of
    the branch spans a value, Newton at that fixed value from the state interpolated
    along the segment (a few iterations, with the branch's method; every crossing, so a
    value inside a fold window gets all its coexisting orbits). A point that does not
    converge is left out.

    **Arguments:** `family` and `branch` as from `continue_orbits` (or `ModelFamily(model,
    name)` and the branch of `continue_response`); `values` `(m,)` in the parameter's
    unit; `options` (its Newton tolerances, `state_scale`) and `t0`: as for
    `continue_orbits`; `batch`, orbits corrected side by side (`vmap`; 1: one at a time,
    with the corrector `continue_orbits` compiled).

    **Returns:** `Crossings`, in order of `values`, then along the branch.
    """
    values = np.asarray(values, float).reshape(-1)
    p = np.asarray(branch.parameter)
    unknowns = np.asarray(branch.unknowns)
    dtype = branch.state.dtype
    n = branch.state.shape[1]
    numerics = _Numerics.of(
        options,
        dtype,
        t0=t0,
        start=0.0,
        scale=1.0,
        n_periods=branch.n_periods,
        method=branch.method,
        n_states=n,
    )
    e_s = np.zeros(unknowns.shape[1] + 1)
    e_s[-1] = 1.0
    jobs = []
    for k, v in enumerate(values):
        for i in range(p.size - 1):
            # Each segment from its first point (included) to the next (excluded), the
            # last one to the end.
            lo, hi = sorted((p[i], p[i + 1]))
            inside = v == p[i] or lo < v < hi or (i == p.size - 2 and v == p[-1])
            if not inside:
                continue
            w = (v - p[i]) / (p[i + 1] - p[i]) if p[i + 1] != p[i] else 0.0
            jobs.append((v, k, i, (1 - w) * unknowns[i] + w * unknowns[i + 1]))
    if batch < 1:
        raise ValueError(f"batch must be >= 1, got {batch}")
    rows = []
    for first in range(0, len(jobs), batch):
        chunk = jobs[first : first + batch]
        pad = chunk + [chunk[-1]] * (batch - len(chunk))
        v = jnp.asarray([j[0] for j in pad], dtype)
        z = jnp.asarray(np.stack([j[3] for j in pad]), dtype) / options.state_scale
        x0 = jnp.concatenate([z, jnp.zeros((batch, 1), dtype)], 1)
        border = jnp.asarray(e_s)
        if batch == 1:
            at = eqx.tree_at(lambda m: m.start, numerics, v[0])
            out = jax.tree.map(lambda a: a[None], _correct(family, at, x0[0], border, border))
        else:
            out = _correct_many(family, numerics, v, x0, border)
        for j, (value, k, i, _) in enumerate(chunk):
            point = _analyse(numerics, jax.tree.map(lambda a, j=j: a[j], out))
            if point is not None:
                rows.append((value, k, i, point))
    si = _to_si(
        family,
        numerics,
        np.asarray([r[0] for r in rows]),
        np.stack([r[3].x[:-1] * options.state_scale for r in rows])
        if rows
        else np.zeros((0, unknowns.shape[1])),
    )
    return Crossings(
        value=jnp.asarray([r[0] for r in rows], dtype),
        value_index=jnp.asarray([r[1] for r in rows], int),
        segment=jnp.asarray([r[2] for r in rows], int),
        state=jnp.asarray(si, dtype).reshape(len(rows), n),
        multipliers=jnp.asarray(
            np.stack([r[3].multipliers for r in rows]) if rows else np.zeros((0, n), complex)
        ),
        residual=jnp.asarray([r[3].residual for r in rows], dtype),
    )


@eqx.filter_jit
def _from_si_many(family, parameter, states):
    return jax.vmap(family.from_si)(parameter, states)


# ----------------------------------------------------------------------------------------
# Models in SI units
# ----------------------------------------------------------------------------------------


def continue_response(
    model: AbstractGearModel,
    parameter: str,
    start: float,
    stop: float,
    guess: Float[Array, " state"] | None = None,
    *,
    transient_periods: int = 300,
    options: ContinuationOptions = ContinuationOptions(),
    n_periods: int = 1,
    method: AbstractOrbitMethod = Shooting(),
) -> Branch:
    """The branch of periodic steady states of a gear pair or train in one of its sweep
    parameters, by shooting on the stroboscopic mesh-period (section) map and
    pseudo-arclength continuation (`continue_orbits` with a `ModelFamily`). States and
    times in the branch are SI; its outputs are the DTE (m) and mesh force (N) over each
    orbit.

    **Arguments:**

    - `model`: a `HelicalPairDynamics` (the smooth dead zone: the exact one has no
      monodromy matrix) or a `GearTrain` whose forcing is periodic at its section.
    - `parameter`: a sweep parameter name (`speed` in rpm, `backlash`, ...; see
      `jaxgear.sweep`).
    - `start`, `stop`: its range, in its unit.
    - `guess`: SI state near the orbit at `start` at a multiple of the mesh period;
      default the state after `transient_periods` mesh periods of `simulate` from the
      static equilibrium at `start`.
    - `options`, `n_periods`, `method`: as for `continue_orbits` (`Shooting()` or
      `HarmonicBalance(harmonics)`).

    **Returns:** a `Branch` (SI).

    **Raises:** `ValueError` for an unknown parameter, values the model refuses at
    `start` or `stop`, or the exact dead zone.
    """
    family = response_family(model, parameter, start, stop, method, n_periods)
    u = settled_guess(family, start, guess, transient_periods)
    return continue_orbits(
        family,
        start,
        stop,
        u,
        options=options,
        n_periods=n_periods,
        method=method,
        parameter_name=family.parameter.name,
    )


def response_family(model, parameter: str, start, stop, method, n_periods) -> ModelFamily:
    """The model's family in `parameter`, once the model, the range's bounds and the
    method are checked (`ValueError` naming what is refused)."""
    if not model.smooth_contact:
        raise ValueError(
            "continuation needs the smooth dead zone (dead_zone='smooth'): the exact one "
            "has no derivative at contact, so no monodromy matrix"
        )
    family = model.forced_family(parameter)
    _check_values(model, family.parameter, np.asarray([start, stop], float))
    method.check(family, n_periods)
    return family


def settled_guess(family: ModelFamily, start, guess, transient_periods: int) -> Array:
    """The state to start a branch of `family` at `start` from, in the vector field's
    units: the SI `guess`, or by default the state after `transient_periods` mesh periods
    of `simulate` from the static equilibrium there."""
    from .._solve._simulate import simulate

    at_start = family.at(start)
    if guess is None:
        response = simulate(
            at_start, transient_periods=transient_periods, kept_periods=1, samples_per_period=1
        )
        guess = response.poincare_ys[0]
    return at_start.nondimensional().to_nondimensional(jnp.asarray(guess))
