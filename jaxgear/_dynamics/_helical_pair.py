"""The 6-DOF bending-torsional-axial model of a helical pair (docs/model.md).

Coordinates (SI): pinion and gear translations `y_i` along the transverse line of action
and `z_i` along the axes, and the relative rotation reduced to the line of action,
`x = r_b1 theta1 - r_b2 theta2` (m). The rigid-body rotation drops out, leaving 5 DOF and
the 10-state vector

    [y1, z1, y2, z2, x, y1', z1', y2', z2', x']          (m and m/s)

The mesh deflection along the normal in the plane of action is

    delta = (y1 - y2 + x) cos(beta_b) + (z1 - z2) sin(beta_b) - e(t),

with the base helix angle `beta_b` where the paper prints `beta` (the mesh force acts in the
plane of action, which is inclined at `beta_b`). The mesh force is
`F = c_m delta' + k(t) f(delta)`, `c_m = 2 xi_m sqrt(k_m m_e)`, `k_m` the mean mesh stiffness
and `m_e = I1 I2 / (I1 r_b2^2 + I2 r_b1^2)`, and the equations are

    m1 y1'' + c1y y1' + k1y y1 = -F cos(beta_b)    m2 y2'' + c2y y2' + k2y y2 = F cos(beta_b)
    m1 z1'' + c1z z1' + k1z z1 = -F sin(beta_b)    m2 z2'' + c2z z2' + k2z z2 = F sin(beta_b)
    m_e x'' = T1 / r_b1 - F cos(beta_b).

The solver integrates them in nondimensional time `tau = omega_n t`,
`omega_n = sqrt(k_m / m_e)`, and length `q / LENGTH_SCALE` (see `NondimensionalSystem`);
the API is SI.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._custom_types import Scalar
from .._elementary import cos_sin_turns, log1p_near_one
from .._geometry._involute import GearPair, _is_concrete, pair_geometry
from .._parameters import DYNAMICS
from .._stiffness._fourier import FourierSeries, harmonic_sum
from .._stiffness._tvms import _compiled_series
from ._contact import (
    AbstractDeadZone,
    AbstractMeshDamping,
    dead_zone_option,
    mesh_damping_option,
)
from ._model import AbstractGearModel
from ._pair_parameters import PairParameter, parse_pair_parameter, with_pair_parameters


if TYPE_CHECKING:
    from ._train import GearTrain


LENGTH_SCALE = 1e-6
"""Reference length (m) of the nondimensional state: one micrometre, the order of the
static mesh deflection, the backlash and the mesh error of automotive gears."""

N_STATES = 10
STATE_NAMES = ("y1", "z1", "y2", "z2", "x", "dy1", "dz1", "dy2", "dz2", "dx")
"""Names of the 10 states, in order (`x = r_b1 theta1 - r_b2 theta2`; `d` = time rate)."""

DeadZone = Literal["exact", "smooth"]
MeshDamping = Literal["paper", "contact"]

MAX_PITCH_LINE_SPEED = 100.0
"""The largest pitch-line speed (m/s) `HelicalPairDynamics` accepts. Automotive and EV
reducer gears run below about 50 m/s (the zhang2025 preset at 16,000 rpm: 31 m/s). Beyond
100 m/s the model stops meaning what it says: its mesh stiffness is quasi-static, its
damping a constant ratio, and it has no centrifugal, windage or oil-film terms, which
turbine gears at such speeds need."""

_VALUE_CHECKS = tuple(
    (p.name, p.bound.holds, p.requirement()) for p in DYNAMICS.values() if p.bound is not None
)
"""`(field, valid(value), requirement)`: the value checks of `HelicalPairDynamics`, from the
parameter registry (`jaxgear._parameters.DYNAMICS`), on the host when it is built
(`ValueError`) and under `jit` by `checked` (`eqx.error_if`). The smoothing width is
checked for the smooth dead zone only."""

_FINITE_FIELDS = tuple(p.name for p in DYNAMICS.values() if p.kind != "str")
SMOOTHING_RATIO = 0.1
"""A smoothing width above this fraction of the backlash or of the static mesh deflection
is not "well below" them: building such a model warns."""


def _text(value: np.ndarray) -> str:
    if value.ndim == 0:
        return f"{float(value):g}"
    return np.array2string(value, separator=", ", precision=6)


def dead_zone(delta: ArrayLike, backlash: ArrayLike, width: ArrayLike | None = None) -> Array:
    """The backlash function `f(delta)` with half backlash `b` (docs/model.md).

    Exact (`width=None`): `delta - b` above `b`, `0` inside, `delta + b` below `-b`,
    written `delta - clip(delta, -b, b)` so that gradients stay finite.

    Smoothed (`width = eps > 0`):
    `f_eps = eps [softplus((delta - b)/eps) - softplus((-delta - b)/eps)]`. It is
    infinitely differentiable, odd, equals `delta` exactly when `b = 0`, and
    `|f_eps - f| <= eps log 2` (largest at `delta = +-b`), so `f_eps -> f` as `eps -> 0`.
    Its slope is the smooth contact indicator of `contact_gate`.

    **Arguments:**

    - `delta`: mesh deflection, m (any shape). `backlash`: half backlash `b >= 0`, m.
    - `width`: smoothing width `eps`, m, or `None` for the exact dead zone.

    **Returns:** `f(delta)`, m, the shape of `delta`.
    """
    delta = jnp.asarray(delta)
    if width is None:
        return delta - jnp.clip(delta, -backlash, backlash)
    return _smooth_dead_zone(delta, backlash, width)[0]


def contact_gate(delta: ArrayLike, backlash: ArrayLike, width: ArrayLike | None = None) -> Array:
    """1 where the teeth touch (`|delta| > b`), 0 in the gap: the slope `df/ddelta` of
    `dead_zone` (a step for `width=None`, a sum of two sigmoids of width `eps` otherwise).
    Used to let the mesh damping act only in contact."""
    delta = jnp.asarray(delta)
    if width is None:
        return (jnp.abs(delta) > backlash).astype(delta.dtype)
    _, rising, falling = _smooth_dead_zone(delta, backlash, width)
    return rising + falling


def contact_terms(delta: Array, backlash, width) -> tuple[Array, Array, Array]:
    """`(f, gate, d gate / d delta)` of the dead zone at `delta`: exact for `width=None`,
    smoothed otherwise (the mesh force of every model evaluates these once)."""
    if width is None:
        return dead_zone(delta, backlash), contact_gate(delta, backlash), jnp.zeros_like(delta)
    f, rising, falling = _smooth_dead_zone(delta, backlash, width)
    slope = (rising * (1 - rising) - falling * (1 - falling)) / width
    return f, rising + falling, slope


@jax.jit
def _smooth_dead_zone(delta: Array, backlash, width) -> tuple[Array, Array, Array]:
    """`f_eps(delta)` of `dead_zone` and the sigmoids `s(a)`, `s(c)` of its two edges,
    `a = (delta - b) / eps`, `c = (-delta - b) / eps` (so `f_eps' = s(a) + s(c)`), from
    two exponentials and no logarithm function (XLA vectorises it)."""
    a = (delta - backlash) / width
    c = (-delta - backlash) / width
    # softplus(x) = max(x, 0) + log(1 + exp(-|x|)), with both branches taken at x >= 0
    # (so the derivative at x = 0 is right) and the two logarithms as one, by a
    # vectorisable series (`u, v` in (0, 1], so its argument is in [-1/2, 1]).
    a_up, c_up = a >= 0, c >= 0
    u = jnp.exp(jnp.where(a_up, -a, a))
    v = jnp.exp(jnp.where(c_up, -c, c))
    logs = log1p_near_one((u - v) / (1 + v))
    f = width * (jnp.where(a_up, a, 0) - jnp.where(c_up, c, 0) + logs)
    return f, jnp.where(a_up, 1, u) / (1 + u), jnp.where(c_up, 1, v) / (1 + v)


class HelicalPairDynamics(AbstractGearModel):
    """Parameters of the dynamic model of one helical pair at one operating point.

    Every array field may be swept with `jax.vmap` or differentiated; the kinds of
    `contact` and `damping` are structural. The helix angle enters through `pair` (and the
    stiffness computed from it, see `from_pair`).

    **Arguments:**

    - `pair`: the `GearPair` (base radii, base helix angle, masses, inertias).
    - `stiffness`: the time-varying mesh stiffness along the normal in the plane of action,
      a `FourierSeries` in N/m over mesh phase in cycles (`mesh_stiffness_series(pair,
      direction="normal")`).
    - `speed`: pinion speed, rpm (> 0). Mesh frequency `z1 speed / 60` Hz.
    - `torque`: pinion (input) torque `T1`, N m; the load torque balances it statically.
    - `backlash`: half backlash `b` (total clearance `2b`), m, `>= 0`.
    - `mesh_damping_ratio`: `xi_m`, `c_m = 2 xi_m sqrt(k_m m_e)`.
    - `error_amplitude`: amplitude of the first harmonic of the mesh error, m.
    - `error_harmonics`: amplitudes of harmonics 2, 3, ..., m, shape `(H - 1,)` (may be
      empty).
    - `error_phases`: phases `phi_i` of all `H` harmonics, rad, shape `(H,)`, or empty for
      zeros. `e(t) = error_mean + sum_i e_i sin(i omega_m t + phi_i)`.
    - `error_mean`: mean mesh error `e0`, m.
    - `bearing_stiffness`: `(k1y, k1z, k2y, k2z)`, N/m, shape `(4,)`.
    - `bearing_damping_ratio`: damping ratio of each bearing DOF on its own mass,
      `c = 2 zeta sqrt(k m)`; scalar or shape `(4,)`.
    - `contact`: the dead zone, `SmoothDeadZone(width)` (default, width 0.1 um: `eps` of
      the smoothed dead zone and contact gate, m, > 0; keep it well below `b` and the static
      deflection, building a model warns above `SMOOTHING_RATIO` of either; for gradients)
      or `ExactDeadZone()` (reference runs).
    - `damping`: where the mesh damping acts, `ViscousMeshDamping()` (always, as the
      reference paper writes it; default) or `ContactMeshDamping()` (gated by
      `contact_gate`, so the mesh pulls no tension in the gap).
    - `dead_zone` (`"exact"` or `"smooth"`), `smoothing_width` (m) and `mesh_damping`
      (`"paper"` or `"contact"`): the same options by the names of a configuration file,
      accepted instead of `contact` and `damping` (and read back as properties).
    - `stiffness_from_pair`: whether `stiffness` is the pair's TVMS (static; set by
      `from_pair`), so that a sweep or design over a pair field recomputes it; a stiffness
      the user gave is kept.

    **Raises:** `ValueError` naming the field when the values are concrete (not traced)
    and one is not finite, breaks a bound of `checked`, or the pitch-line speed exceeds
    `MAX_PITCH_LINE_SPEED`. Under `jit` use `checked`.
    """

    pair: GearPair
    stiffness: FourierSeries
    speed: Scalar = eqx.field(converter=jnp.asarray)
    torque: Scalar = eqx.field(converter=jnp.asarray)
    backlash: Scalar = eqx.field(converter=jnp.asarray, default=0.0)
    mesh_damping_ratio: Scalar = eqx.field(converter=jnp.asarray, default=0.05)
    error_amplitude: Scalar = eqx.field(converter=jnp.asarray, default=0.0)
    error_harmonics: Float[Array, " harmonic_minus_one"] = eqx.field(
        converter=jnp.asarray, default=()
    )
    error_phases: Float[Array, " harmonic"] = eqx.field(converter=jnp.asarray, default=())
    error_mean: Scalar = eqx.field(converter=jnp.asarray, default=0.0)
    bearing_stiffness: Float[Array, 4] = eqx.field(
        converter=jnp.asarray, default=(6.0e8, 6.0e8, 1.5e7, 1.5e7)
    )
    bearing_damping_ratio: Array = eqx.field(converter=jnp.asarray, default=0.03)
    contact: AbstractDeadZone
    damping: AbstractMeshDamping
    stiffness_from_pair: bool = eqx.field(static=True, default=False)

    def __init__(
        self,
        pair: GearPair,
        stiffness: FourierSeries,
        speed: ArrayLike,
        torque: ArrayLike,
        backlash: ArrayLike = 0.0,
        mesh_damping_ratio: ArrayLike = 0.05,
        error_amplitude: ArrayLike = 0.0,
        error_harmonics: ArrayLike = (),
        error_phases: ArrayLike = (),
        error_mean: ArrayLike = 0.0,
        bearing_stiffness: ArrayLike = (6.0e8, 6.0e8, 1.5e7, 1.5e7),
        bearing_damping_ratio: ArrayLike = 0.03,
        contact: AbstractDeadZone | None = None,
        damping: AbstractMeshDamping | None = None,
        stiffness_from_pair: bool = False,
        *,
        dead_zone: DeadZone | None = None,
        smoothing_width: ArrayLike | None = None,
        mesh_damping: MeshDamping | None = None,
    ):
        self.pair, self.stiffness = pair, stiffness
        self.speed, self.torque, self.backlash = speed, torque, backlash
        self.mesh_damping_ratio, self.error_amplitude = mesh_damping_ratio, error_amplitude
        self.error_harmonics, self.error_phases = error_harmonics, error_phases
        self.error_mean, self.bearing_stiffness = error_mean, bearing_stiffness
        self.bearing_damping_ratio = bearing_damping_ratio
        self.stiffness_from_pair = stiffness_from_pair
        if contact is not None and (dead_zone is not None or smoothing_width is not None):
            raise ValueError("give contact= or dead_zone= and smoothing_width=, not both")
        if damping is not None and mesh_damping is not None:
            raise ValueError("give damping= or mesh_damping=, not both")
        if contact is None:
            contact = dead_zone_option(
                "smooth" if dead_zone is None else dead_zone, smoothing_width
            )
        if not isinstance(contact, AbstractDeadZone):
            raise ValueError(
                f"contact must be SmoothDeadZone(width) or ExactDeadZone(), got {contact!r}"
            )
        self.contact = contact
        damping = (
            mesh_damping_option("paper" if mesh_damping is None else mesh_damping)
            if damping is None
            else damping
        )
        if not isinstance(damping, AbstractMeshDamping):
            raise ValueError(
                f"damping must be ViscousMeshDamping() or ContactMeshDamping(), got {damping!r}"
            )
        self.damping = damping

    @property
    def dead_zone(self) -> DeadZone:
        """`"smooth"` or `"exact"`: the kind of `contact`, by its configuration name."""
        return self.contact.name

    @property
    def smoothing_width(self) -> Array | None:
        """The width of the smoothed dead zone (m), `None` for the exact one."""
        return self.contact.smoothing_width

    @property
    def mesh_damping(self) -> MeshDamping:
        """`"paper"` or `"contact"`: the kind of `damping`, by its configuration name."""
        return self.damping.name

    def __check_init__(self):
        if jnp.shape(self.bearing_stiffness)[-1:] != (4,):
            raise ValueError(
                "bearing_stiffness must have shape (4,): (k1y, k1z, k2y, k2z), got shape "
                f"{jnp.shape(self.bearing_stiffness)}"
            )
        n_phases = jnp.shape(self.error_phases)[-1:] if jnp.ndim(self.error_phases) else (1,)
        n_harmonics = 1 + (
            jnp.shape(self.error_harmonics)[-1] if jnp.ndim(self.error_harmonics) else 0
        )
        if jnp.size(self.error_phases) and n_phases != (n_harmonics,):
            raise ValueError(
                f"error_phases must have one phase per harmonic ({n_harmonics}), got shape "
                f"{jnp.shape(self.error_phases)}"
            )
        if _is_concrete(*jax.tree_util.tree_leaves(self)):
            self.check_values()

    def check_values(self) -> None:
        """The value checks of `checked` on the host, for concrete values: raise
        `ValueError` naming the field (also for a value that is not finite, and for a
        pitch-line speed beyond `MAX_PITCH_LINE_SPEED`); warn when the smoothing width is
        not well below the backlash or the static mesh deflection (`SMOOTHING_RATIO`)."""
        smooth = self.dead_zone == "smooth"
        for name in _FINITE_FIELDS:
            if name == "smoothing_width" and not smooth:
                continue
            value = np.asarray(getattr(self, name))
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be finite, got {_text(value)}")
        for name, valid, requirement in _VALUE_CHECKS:
            value = np.asarray(getattr(self, name))
            if (smooth or name != "smoothing_width") and not np.all(valid(value)):
                raise ValueError(f"{name} must be {requirement}, got {_text(value)}")
        km = np.asarray(self.stiffness.mean)
        if not np.all(np.isfinite(km) & (km > 0)):
            raise ValueError(f"the mean mesh stiffness must be > 0 (N/m), got {_text(km)}")
        v = np.asarray(self.pitch_line_speed)
        if np.any(v > MAX_PITCH_LINE_SPEED):
            raise ValueError(
                f"speed = {_text(np.asarray(self.speed))} rpm: the pitch-line speed "
                f"{float(np.max(v)):.4g} m/s exceeds the {MAX_PITCH_LINE_SPEED:g} m/s the "
                "model is meant for (MAX_PITCH_LINE_SPEED)"
            )
        if not smooth:
            return
        eps = np.asarray(self.smoothing_width)
        force = np.abs(np.asarray(self.static_load()[4] / self.mesh_direction()[0]))
        for what, scale in (
            ("backlash", np.asarray(self.backlash)),
            ("static mesh deflection", force / km),
        ):
            if np.any((scale > 0) & (eps > SMOOTHING_RATIO * scale)):
                warnings.warn(
                    f"smoothing_width = {_text(eps)} m is not well below the {what} "
                    f"{float(np.min(scale[scale > 0] if scale.ndim else scale)):.3g} m (at "
                    f"most {SMOOTHING_RATIO:g} of it): the smoothed dead zone departs from "
                    f"the exact one by up to {float(np.max(eps)) * np.log(2):.3g} m; lower "
                    "smoothing_width or set dead_zone = 'exact'",
                    UserWarning,
                    stacklevel=2,
                )

    @classmethod
    def from_pair(cls, pair: GearPair, *, n_harmonics: int = 24, **parameters):
        """Build the model with the mesh stiffness of `pair` from the potential-energy TVMS
        (`mesh_stiffness_series(pair, n_harmonics, direction="normal")`); differentiable
        in the pair's fields. `parameters` are the other fields of this class."""
        stiffness = _normal_stiffness_series(pair, n_harmonics)
        return cls(pair, stiffness, **parameters, stiffness_from_pair=True)

    def as_train(self) -> GearTrain:
        """The pair as its one-mesh train (`GearTrain.from_pair`): the same model."""
        from ._train import GearTrain

        return GearTrain.from_pair(self)

    def restiffened(self, n_harmonics: int | None = None) -> HelicalPairDynamics:
        """This model with its mesh stiffness recomputed from its pair (as `from_pair`;
        by default with as many harmonics as now), after a pair or gear field changed. A
        stiffness the user gave (`stiffness_from_pair` false) is kept as it is."""
        if not self.stiffness_from_pair:
            return self
        n = self.stiffness.n_harmonics if n_harmonics is None else n_harmonics
        stiffness = _normal_stiffness_series(self.pair, n)
        return eqx.tree_at(lambda m: m.stiffness, self, stiffness)

    # --- structure (static) ---

    n_states = N_STATES
    n_meshes = 1

    def state_names(self) -> tuple[str, ...]:
        """Names of the states, in order (`STATE_NAMES`)."""
        return STATE_NAMES

    # --- the model interface of sweeps, design and calibration ---

    reports_per_mesh = False
    """Whether datasets keep a mesh axis: a pair's one mesh is dropped."""
    forcing_periodic = True
    """Whether the forcing is periodic at the Poincare section (the mesh period)."""
    section_mesh_periods = 1
    """Mesh periods in one section period (a step budget counts per section)."""
    mesh_periods_per_section = 1.0

    def parameter(self, name: str) -> PairParameter:
        """The sweepable parameter `name` (see `jaxgear.parameter_names`).

        **Raises:** `ValueError` naming an unknown parameter or a bad index."""
        return parse_pair_parameter(self, name)

    def with_parameters(self, parameters, values) -> HelicalPairDynamics:
        """This model with `parameters` (from `parameter`) set to `values (p,)`, the
        stiffness recomputed once if the geometry changed."""
        return with_pair_parameters(self, parameters, values)

    @property
    def smooth_contact(self) -> bool:
        """Whether the dead zone is smoothed (shooting and continuation need it)."""
        return self.dead_zone == "smooth"

    def describe(self) -> str:
        """The operating point and the model's parameters as `name=value` text (SI)."""
        items = {
            "speed": self.speed,
            "torque": self.torque,
            "backlash": self.backlash,
            "mesh_damping_ratio": self.mesh_damping_ratio,
            "error_amplitude": self.error_amplitude,
            "error_harmonics": self.error_harmonics,
            "error_phases": self.error_phases,
            "error_mean": self.error_mean,
            "helix_angle": self.pair.helix_angle,
            "bearing_stiffness": self.bearing_stiffness,
            "bearing_damping_ratio": self.bearing_damping_ratio,
            "smoothing_width": self.smoothing_width,
            "mean_mesh_stiffness": self.stiffness.mean,
        }
        text = []
        for name, value in items.items():
            value = np.asarray(value)
            if value.size:
                text.append(f"{name}={np.array2string(value, precision=6, separator=',')}")
        text.append(f"dead_zone={self.dead_zone!r}, mesh_damping={self.mesh_damping!r}")
        return ", ".join(text)

    def failure_fields(self) -> dict:
        """The traced values a failed solve reports (`simulate` under `jit`)."""
        return {
            "speed": self.speed,
            "torque": self.torque,
            "backlash": self.backlash,
            "mesh_damping_ratio": self.mesh_damping_ratio,
            "error_amplitude": self.error_amplitude,
            "helix_angle": self.pair.helix_angle,
        }

    @property
    def mesh_backlash(self) -> Array:
        """The half backlash, m, `(1,)`."""
        return jnp.reshape(self.backlash, (1,))

    has_stiffness_jumps = False
    """Whether a mesh stiffness declares jumps or kinks (static): the pair's Fourier
    stiffness is smooth."""

    def stiffness_jump_times(self, system, n_periods: int) -> None:
        """No declared jumps: the pair's Fourier stiffness is smooth."""
        return None

    @property
    def mesh_frequencies(self) -> Array:
        """The mesh frequency, Hz, shape `(1,)` (one a mesh, as for every model)."""
        return jnp.reshape(self.mesh_frequency, (1,))

    def dataset_attributes(self) -> dict:
        """What a dataset records of the model besides its array leaves."""
        return {
            "model.dead_zone": self.dead_zone,
            "model.mesh_damping": self.mesh_damping,
            "model.pinion.teeth": int(self.pair.pinion.teeth),
            "model.gear.teeth": int(self.pair.gear.teeth),
        }

    # --- derived quantities (SI) ---

    @property
    def mesh_frequency(self) -> Array:
        """Mesh frequency `z1 n / 60`, Hz."""
        return self.pair.pinion.teeth * self.speed / 60

    @property
    def pitch_line_speed(self) -> Array:
        """Speed of the pitch circles `2 pi n r_1 / 60`, `r_1` the pinion's pitch radius,
        m/s."""
        return 2 * jnp.pi * self.speed / 60 * pair_geometry(self.pair).pinion.pitch_radius

    @property
    def mesh_period(self) -> Array:
        """Mesh period `60 / (z1 n)`, s."""
        return 1 / self.mesh_frequency

    @property
    def equivalent_mass(self) -> Array:
        """`m_e = I1 I2 / (I1 r_b2^2 + I2 r_b1^2)` of the relative rotation, kg."""
        geo = pair_geometry(self.pair)
        i1, i2 = self.pair.inertias()
        r1, r2 = geo.pinion.base_radius, geo.gear.base_radius
        return i1 * i2 / (i1 * r2**2 + i2 * r1**2)

    @property
    def mesh_damping_coefficient(self) -> Array:
        """`c_m = 2 xi_m sqrt(k_m m_e)`, N s/m."""
        return 2 * self.mesh_damping_ratio * jnp.sqrt(self.stiffness.mean * self.equivalent_mass)

    def masses(self) -> Float[Array, 5]:
        """Masses of the 5 DOF `(m1, m1, m2, m2, m_e)`, kg."""
        m1, m2 = jnp.asarray(self.pair.pinion.mass), jnp.asarray(self.pair.gear.mass)
        return jnp.stack([m1, m1, m2, m2, self.equivalent_mass])

    def bearing_damping(self) -> Float[Array, 4]:
        """Bearing damping `2 zeta sqrt(k m)` of `(y1, z1, y2, z2)`, N s/m."""
        return 2 * self.bearing_damping_ratio * jnp.sqrt(self.bearing_stiffness * self.masses()[:4])

    def bearing_matrices(self) -> tuple[Array, Array]:
        """The bearings' stiffness and damping on the bodies' translations `(y1, z1, y2,
        z2)`, N/m and N s/m, each `(4,)` (the bearing forces' interface)."""
        return self.bearing_stiffness, self.bearing_damping()

    def mesh_direction(self) -> Float[Array, 5]:
        """`d delta / d q` for the 5 coordinates: `(cb, sb, -cb, -sb, cb)`, `beta_b` the base
        helix angle."""
        beta_b = pair_geometry(self.pair).base_helix_angle
        c, s = jnp.cos(beta_b), jnp.sin(beta_b)
        return jnp.stack([c, s, -c, -s, c])

    def static_load(self) -> Float[Array, 5]:
        """Generalised static loads `(0, 0, 0, 0, T1 / r_b1)`, N."""
        r1 = pair_geometry(self.pair).pinion.base_radius
        load = self.torque / r1
        zero = jnp.zeros_like(load)
        return jnp.stack([zero, zero, zero, zero, load])

    def static_mesh_forces(self) -> Array:
        """The static mesh force along the line of action, `T1 / (r_b1 cos beta_b)`, N (a
        scalar: the pair's one mesh; a train gives one per mesh)."""
        return self.static_load()[4] / self.mesh_direction()[0]

    def input_bearing(self) -> tuple[int, Array, Array]:
        """The pinion's (the input body's) line-of-action displacement, as its index in
        the state's displacements, and its axial bearing's stiffness (N/m) and damping
        (N s/m); the axial displacement is the next coordinate."""
        return 0, self.bearing_stiffness[1], self.bearing_damping()[1]

    def error_coefficients(self) -> tuple[Array, Array]:
        """Amplitudes (m) and phases (rad) of all mesh-error harmonics, each shape `(H,)`."""
        amplitudes = jnp.concatenate(
            [jnp.reshape(self.error_amplitude, (1,)), jnp.reshape(self.error_harmonics, (-1,))]
        )
        if jnp.size(self.error_phases):
            phases = jnp.reshape(self.error_phases, (-1,))
        else:
            phases = jnp.zeros_like(amplitudes)
        return amplitudes, phases

    def mesh_error(self, t: ArrayLike) -> tuple[Array, Array]:
        """Mesh error `e(t)` (m) and its exact rate `e'(t)` (m/s) at times `t` (s, any
        shape)."""
        amplitudes, phases = self.error_coefficients()
        omega = 2 * jnp.pi * self.mesh_frequency
        order = jnp.arange(1, amplitudes.shape[0] + 1, dtype=amplitudes.dtype)
        angle = order * omega * jnp.asarray(t)[..., None] + phases
        e = self.error_mean + jnp.sum(amplitudes * jnp.sin(angle), -1)
        de = jnp.sum(amplitudes * order * omega * jnp.cos(angle), -1)
        return e, de

    def checked(self) -> HelicalPairDynamics:
        """This model with its values checked under `jit` (`eqx.error_if`): speed > 0,
        backlash >= 0, damping ratios >= 0, positive bearing and mean mesh stiffness, and a
        positive smoothing width for the smooth dead zone. (Concrete values are checked
        when the model is built, see `check_values`.)"""
        names = [n for n, _, _ in _VALUE_CHECKS]
        if self.dead_zone != "smooth":
            names.remove("smoothing_width")
        values = []
        for name, valid, requirement in _VALUE_CHECKS:
            if name in names:
                value = jnp.asarray(getattr(self, name))  # a leaf set to a Python number
                values.append(
                    eqx.error_if(
                        value, jnp.logical_not(valid(value)), f"{name} must be {requirement}"
                    )
                )
        km = self.stiffness.mean
        stiffness = eqx.tree_at(
            lambda s: s.mean, self.stiffness, eqx.error_if(km, km <= 0, "mean mesh stiffness <= 0")
        )
        model = eqx.tree_at(lambda m: [getattr(m, n) for n in names], self, values)
        return eqx.tree_at(lambda m: m.stiffness, model, stiffness)

    def static_equilibrium(self) -> Float[Array, 10]:
        """The static equilibrium state (SI) under the torque, with the mean mesh stiffness
        and the mean error `e0`, in contact on the drive flank (back flank for a negative
        torque); velocities zero. For the smooth dead zone the deflection solves
        `k_m f_eps(delta) = F` (to within `exp(-(|delta| - b)/eps)`)."""
        g = self.mesh_direction()
        kb = self.bearing_stiffness
        beta_c = g[0]
        force = self.static_load()[4] / beta_c  # mesh force balancing T1 / r_b1
        s = force / self.stiffness.mean  # f(delta) at equilibrium
        delta = self.contact.deflection(s, self.backlash)
        translations = -g[:4] * force / kb
        x = (delta + self.error_mean - jnp.dot(g[:4], translations)) / beta_c
        q = jnp.concatenate([translations, jnp.reshape(x, (1,))])
        return jnp.concatenate([q, jnp.zeros_like(q)])

    def nondimensional(self) -> NondimensionalSystem:
        """The vector field in nondimensional form, ready for `diffrax`."""
        km = self.stiffness.mean
        me = self.equivalent_mass
        omega_n = jnp.sqrt(km / me)
        masses = self.masses()
        zero = jnp.zeros_like(km)[None]
        kb = jnp.concatenate([self.bearing_stiffness, zero])
        cb = jnp.concatenate([self.bearing_damping(), zero])
        amplitudes, phases = self.error_coefficients()
        width = self.smoothing_width / LENGTH_SCALE if self.dead_zone == "smooth" else None
        return NondimensionalSystem(
            time_scale=omega_n,
            length_scale=jnp.asarray(LENGTH_SCALE, dtype=km.dtype),
            force_scale=km * LENGTH_SCALE,
            stiffness_cos=self.stiffness.cos / km,
            stiffness_sin=self.stiffness.sin / km,
            mesh_rate=self.mesh_frequency / omega_n,
            bearing_stiffness=kb / (masses * omega_n**2),
            bearing_damping=cb / (masses * omega_n),
            mesh_coupling=self.mesh_direction() * me / masses,
            mesh_direction=self.mesh_direction(),
            load=self.static_load() / (masses * LENGTH_SCALE * omega_n**2),
            mesh_damping=2 * self.mesh_damping_ratio,
            backlash=self.backlash / LENGTH_SCALE,
            width=width,
            error_mean=self.error_mean / LENGTH_SCALE,
            error_cos=amplitudes * jnp.sin(phases) / LENGTH_SCALE,
            error_sin=amplitudes * jnp.cos(phases) / LENGTH_SCALE,
            gated=self.mesh_damping == "contact",
        )


def _normal_stiffness_series(pair: GearPair, n_harmonics: int) -> FourierSeries:
    """`mesh_stiffness_series` in the normal direction, compiled and kept by the persistent
    compilation cache (`_compiled_series`)."""
    return _compiled_series(pair, n_harmonics=n_harmonics, direction="normal")


class NondimensionalSystem(eqx.Module):
    """The model in nondimensional time `tau = omega_n t` and length `q / L`.

    State `u = (q / L, (dq/dt) / (L omega_n))`; mesh stiffness relative to its mean,
    `kappa(tau) = k(t) / k_m`; mesh force relative to `k_m L`:
    `F / (k_m L) = 2 xi_m delta_hat' + kappa f(delta_hat)` (since `c_m omega_n / k_m = 2 xi_m`).
    Then `q_hat'' = -kb_hat q_hat - cb_hat q_hat' - (m_e / m) g F_hat + load_hat`.
    Call it as a diffrax vector field `(tau, u, args) -> du/dtau`.
    """

    time_scale: Scalar  # omega_n, rad/s
    length_scale: Scalar  # L, m
    force_scale: Scalar  # k_m L, N
    stiffness_cos: Array
    stiffness_sin: Array
    mesh_rate: Scalar  # mesh cycles per unit tau
    bearing_stiffness: Array
    bearing_damping: Array
    mesh_coupling: Array
    mesh_direction: Array
    load: Array
    mesh_damping: Scalar
    backlash: Scalar
    width: Scalar | None
    error_mean: Scalar
    # e(tau) = error_mean + sum_k error_cos_k cos(k theta) + error_sin_k sin(k theta)
    error_cos: Array
    error_sin: Array
    gated: bool = eqx.field(static=True)

    has_jumps = False
    """The Fourier stiffness is smooth: no declared jumps."""

    @property
    def mesh_rates(self) -> Array:
        """Mesh cycles per unit tau, one a mesh, `(1, ...)`."""
        return jnp.expand_dims(self.mesh_rate, 0)

    def _cos_sin(self, tau: ArrayLike) -> tuple[Array, Array]:
        """`cos(theta)`, `sin(theta)` of the mesh angle `theta = 2 pi f_m t` at `tau`."""
        return cos_sin_turns(self.mesh_rate * jnp.asarray(tau))

    def relative_stiffness(self, tau: ArrayLike) -> Array:
        """`k(t) / k_m` at nondimensional times `tau`.

        Coefficient arrays have the harmonic axis first; any further axes (lanes of a batch)
        broadcast against `tau`, so one system gives the shape of `tau` and a batch with
        coefficients `(harmonic, lane)` takes `tau (lane,)`."""
        return self._relative_stiffness(*self._cos_sin(tau))

    def _relative_stiffness(self, x: Array, y: Array) -> Array:
        return 1 + harmonic_sum(self.stiffness_cos, self.stiffness_sin, x, y)

    def error(self, tau: ArrayLike) -> tuple[Array, Array]:
        """Nondimensional mesh error and its `tau`-rate (axes as in `relative_stiffness`)."""
        return self._error(*self._cos_sin(tau))

    def _error(self, x: Array, y: Array) -> tuple[Array, Array]:
        order = jnp.arange(1, self.error_cos.shape[0] + 1, dtype=x.dtype)
        order = jnp.reshape(order, order.shape + (1,) * (jnp.ndim(self.error_cos) - 1))
        rate = 2 * jnp.pi * order * jnp.expand_dims(self.mesh_rate, 0)
        e = self.error_mean + harmonic_sum(self.error_cos, self.error_sin, x, y)
        de = harmonic_sum(rate * self.error_sin, -rate * self.error_cos, x, y)
        return e, de

    def mesh(self, tau: ArrayLike, u: Float[Array, "10 ..."]) -> tuple[Array, Array]:
        """Nondimensional mesh deflection `delta / L` and mesh force `F / (k_m L)`: at one
        time for one system (`vmap` it over many), or for a batch laid out state-major
        (`u (10, lane)`, parameters with a trailing lane axis, `tau (lane,)`)."""
        delta, force, _ = self._mesh(tau, u)
        return delta, force

    def _mesh(self, tau, u, v=None):
        """`(delta, F, dF)`: deflection and force at `u`, and with a tangent `v` the
        derivative of the force along it (else `None`)."""
        g = self.mesh_direction
        x, y = self._cos_sin(tau)
        e, de = self._error(x, y)
        # Row by row rather than `sum(q * g, 0)`: elementwise, so XLA fuses it with the
        # force instead of materialising a reduction.
        delta = sum(u[i] * g[i] for i in range(5)) - e
        ddelta = sum(u[5 + i] * g[i] for i in range(5)) - de
        # Stored once: otherwise XLA recomputes the phase polynomials in every fusion that
        # needs them.
        x, y, delta, ddelta = jax.lax.optimization_barrier(jnp.stack([x, y, delta, ddelta]))
        f, gate, gate_slope = contact_terms(delta, self.backlash, self.width)
        kappa = self._relative_stiffness(x, y)
        damping = self.mesh_damping * ddelta
        force = (damping * gate if self.gated else damping) + kappa * f
        if v is None:
            return delta, force, None
        dv = sum(v[i] * g[i] for i in range(5))
        ddv = sum(v[5 + i] * g[i] for i in range(5))
        if self.gated:
            d_damping = self.mesh_damping * (ddv * gate + ddelta * gate_slope * dv)
        else:
            d_damping = self.mesh_damping * ddv
        return delta, force, d_damping + kappa * gate * dv

    def __call__(self, tau, u: Float[Array, "10 ..."], args=None) -> Float[Array, "10 ..."]:
        _, force, _ = self._mesh(tau, u)
        return self._rates(u, force, self.load)

    def linearised(
        self, tau, u: Float[Array, "10 ..."], v: Float[Array, "10 ..."]
    ) -> tuple[Array, Array]:
        """`(du/dtau, J(u) v)`: the vector field and its Jacobian along a tangent `v`
        (what `jax.jvp` of `__call__` gives, written out so that the mesh is evaluated
        once; used for Lyapunov exponents). Shapes as in `mesh`."""
        _, force, d_force = self._mesh(tau, u, v)
        return self._rates(u, force, self.load), self._rates(v, d_force, 0)

    def _rates(self, u, force, load):
        # Stored once per lane: without the barrier XLA fuses the force into every element
        # of the (5, lane) acceleration below and evaluates it five times over. (Barriers
        # are dropped before fusion, but a concatenation whose parts are all used stays.)
        z = jax.lax.optimization_barrier(jnp.concatenate([u, force[None]]))
        q, dq, force = z[:5], z[5:10], z[10]
        ddq = load - self.bearing_stiffness * q - self.bearing_damping * dq
        return jnp.concatenate([dq, ddq - self.mesh_coupling * force[None]])

    def to_nondimensional(self, y: Float[Array, "*time 10"]) -> Array:
        """SI state -> nondimensional state."""
        return y / self._state_scale(y)

    def to_si(self, u: Float[Array, "*time 10"]) -> Array:
        """Nondimensional state -> SI state."""
        return u * self._state_scale(u)

    def _state_scale(self, y: Array) -> Array:
        ones = jnp.ones(5, y.dtype)
        scale = self.length_scale * jnp.concatenate([ones, ones * self.time_scale])
        return jnp.reshape(scale, (1,) * (jnp.ndim(y) - 1) + (N_STATES,))
