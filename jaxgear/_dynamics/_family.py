"""Families of periodically forced systems: at each value of one scalar parameter, a vector
field and its forcing period. Continuation, harmonic balance, attractor searches and their
diagrams work on a family; `ModelFamily` makes one of a gear model in one of its parameter
paths, and `ForcedFamily` one of any vector field (a Duffing oscillator, say).
"""

import abc
import typing
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

from .._custom_types import Scalar
from ._model import AbstractGearModel


class AbstractForcedFamily(eqx.Module):
    """A one-parameter family of periodically forced systems: at each value `p` of the
    parameter a diffrax vector field `(t, u, args) -> du/dt` and its forcing period.

    Subclasses implement `__call__`; `state_names`, `to_si` and `outputs` have plain
    defaults (the state's own units, no derived outputs).
    """

    @abc.abstractmethod
    def __call__(self, parameter: Scalar) -> tuple[Callable[..., Array], Scalar]:
        """`(vector_field, period)` at `parameter` (the period in the vector field's time
        unit)."""

    def state_names(self, n: int) -> tuple[str, ...]:
        """Names of the `n` states."""
        return tuple(f"u{i}" for i in range(n))

    def parameter_unit(self) -> str:
        """The parameter's unit ("" if dimensionless or unknown)."""
        return ""

    def to_si(self, parameter: Scalar, t: Array, u: Array) -> tuple[Array, Array]:
        """Time and state of the vector field -> reported units (identity here)."""
        del parameter
        return t, u

    def from_si(self, parameter: Scalar, u: Array) -> Array:
        """A reported state -> the vector field's state (the inverse of `to_si`)."""
        del parameter
        return u

    def outputs(self, parameter: Scalar, t: Array, u: Array) -> dict[str, Array]:
        """Derived quantities at one time `t` and state `u` of the vector field (none
        here)."""
        del parameter, t, u
        return {}

    def output_units(self) -> dict[str, str]:
        return {}

    def model(self) -> Any:
        """The model whose parameters go into a dataset's attributes (`None` here)."""
        return None

    def forced_family(self, parameter: str) -> "AbstractForcedFamily":
        """The family itself: its parameter is its own, so `parameter` is not used (a gear
        model's `forced_family` is its `ModelFamily` in `parameter`). A search or a diagram
        that takes a model or a family asks this of either."""
        del parameter
        return self

    def own_value(self) -> float | None:
        """The parameter's value on the family's model, the operating point of a search
        given none (`None` here: a family of vector fields has no value of its own)."""
        return None

    # --- what an attractor search (`jaxgear.find_attractors`) asks of a family ---

    state_major: typing.ClassVar[bool] = False
    """Whether the vector field takes a batch laid out state-major (`u (n, lane)`, its
    parameters with a trailing lane axis, `t (lane,)`), as the gear models' systems do;
    otherwise the search maps it over the lanes with `jax.vmap`."""

    def signal_names(self) -> tuple[str, ...]:
        """Names of the rows of `signals` (none here)."""
        return ()

    def signals(self, vector_field: Any, t: Array, u: Array) -> Array:
        """Derived signals in reported units at time `t` and state `u` of `vector_field`
        (the family's at some parameter), one row per `signal_names` entry, the trailing
        lane axes of a state-major batch kept."""
        del vector_field
        return jnp.zeros((0,) + jnp.shape(t), u.dtype)

    def clearances(self, parameter: Scalar) -> Array | None:
        """The backlash of each mesh (reported units of the `dte` signals), against which
        a search names the contact regime; `None` (no contact) here."""
        del parameter
        return None

    def default_box(self, parameter: Scalar) -> tuple[Array, Array]:
        """The box of initial states a search draws from when none is given, as its
        `(center, half_width)` in reported units. A family without a natural scale has
        none.

        **Raises:** `ValueError` (here)."""
        raise ValueError(f"box: give the box of initial states for a {type(self).__name__}")

    def next_jump(self, vector_field: Any) -> Callable[[Any, Array], Array] | None:
        """`next_jump(p, tau)` for the work-queue engine when the vector field has declared
        jumps, else `None` (here)."""
        del vector_field
        return None

    def mesh_periods_per_section(self) -> int:
        """Mesh periods in one forcing period (the section), which sizes step budgets."""
        return 1

    def displacements(self) -> int:
        """How many leading states are displacements whose rates are the trailing states
        (`du_i/dt = u_{i + m}` for `i < m`, the `2m` states of a second-order system in
        first-order form), which harmonic balance uses to solve for the displacements
        alone; 0 when the vector field declares no such structure (here)."""
        return 0


class ForcedFamily(AbstractForcedFamily):
    """A vector field with one of its array fields as the parameter.

    **Arguments:**

    - `vector_field`: an `equinox.Module` diffrax vector field `(t, u, args) -> du/dt`.
    - `where`: picks the parameter's field, `lambda f: f.drive` (static).
    - `period`: the forcing period, a number, or a function of the vector field (static),
      `lambda f: 2 * jnp.pi / f.drive`, when it depends on the parameter.
    - `unit`: the parameter's unit, for datasets and figures.
    - `second_order`: `m`, when the first `m` of the `2m` states are displacements whose
      rates are the last `m` (`displacements`); default 0, no such structure.
    """

    vector_field: eqx.Module
    where: Callable[[Any], Array] = eqx.field(static=True)
    period: Any = eqx.field(static=True)
    unit: str = eqx.field(static=True, default="")
    second_order: int = eqx.field(static=True, default=0)

    def __call__(self, parameter: Scalar) -> tuple[Callable[..., Array], Scalar]:
        old = self.where(self.vector_field)
        value = jnp.broadcast_to(parameter, jnp.shape(old)).astype(jnp.result_type(old))
        field = eqx.tree_at(self.where, self.vector_field, value)
        period = self.period(field) if callable(self.period) else jnp.asarray(self.period)
        return field, period

    def parameter_unit(self) -> str:
        return self.unit

    def displacements(self) -> int:
        return self.second_order


class ModelFamily(AbstractForcedFamily):
    """A `HelicalPairDynamics` or `GearTrain` in one of its sweep parameters (the names of
    `jaxgear.sweep`: `speed` in rpm, `backlash` in m, `mesh_damping_ratio`,
    `error_amplitude`, pair and gear fields; a train's paths). The vector field is the
    model's nondimensional system, the period its mesh (section) period; reported states
    are SI and the outputs the dynamic transmission error `dte` (m) and mesh force
    `mesh_force` (N).

    **Raises:** `ValueError` for an unknown parameter (as `sweep`), or a train whose forcing
    is not periodic at its section.
    """

    base: AbstractGearModel
    parameter: Any = eqx.field(static=True)

    def __init__(self, model: AbstractGearModel, parameter: str):
        if not model.forcing_periodic:
            raise ValueError(
                "the forcing of this train is not periodic at its section (Excitation."
                "periodic is false): raise max_section_periods to its common period"
            )
        self.base = model
        self.parameter = model.parameter(parameter)

    def at(self, parameter: ArrayLike) -> AbstractGearModel:
        """The model at `parameter`."""
        return self.parameter.set(self.base, jnp.asarray(parameter))

    def __call__(self, parameter: Scalar) -> tuple[Callable[..., Array], Scalar]:
        model = self.at(parameter)
        system = model.nondimensional()
        return system, system.time_scale * model.mesh_period

    def state_names(self, n: int) -> tuple[str, ...]:
        return tuple(self.base.state_names())

    def parameter_unit(self) -> str:
        return self.parameter.unit

    def to_si(self, parameter: Scalar, t: Array, u: Array) -> tuple[Array, Array]:
        system, _ = self(parameter)
        return t / system.time_scale, system.to_si(u)

    def from_si(self, parameter: Scalar, u: Array) -> Array:
        system, _ = self(parameter)
        return system.to_nondimensional(u)

    def outputs(self, parameter: Scalar, t: Array, u: Array) -> dict[str, Array]:
        system, _ = self(parameter)
        delta, force = system.mesh(t, u)
        return {"dte": delta * system.length_scale, "mesh_force": force * system.force_scale}

    def output_units(self) -> dict[str, str]:
        return {"dte": "m", "mesh_force": "N"}

    def model(self) -> Any:
        return self.base

    def own_value(self) -> float:
        return float(np.asarray(self.parameter.value(self.base)).reshape(-1)[0])

    state_major: typing.ClassVar[bool] = True

    def signal_names(self) -> tuple[str, ...]:
        n = self.base.n_meshes
        if n == 1:
            return ("dte", "mesh_force")
        return tuple(f"{name}[{k}]" for name in ("dte", "mesh_force") for k in range(n))

    def signals(self, vector_field: Any, t: Array, u: Array) -> Array:
        delta, force = vector_field.mesh(t, u)
        rows = (-1, *jnp.shape(t))
        return jnp.concatenate(
            [
                jnp.reshape(delta, rows) * jnp.expand_dims(vector_field.length_scale, 0),
                jnp.reshape(force, rows) * jnp.expand_dims(vector_field.force_scale, 0),
            ]
        )

    def clearances(self, parameter: Scalar) -> Array:
        return self.at(parameter).mesh_backlash

    def default_box(self, parameter: Scalar):
        """Centred on the static equilibrium (`simulate`'s default start), each
        displacement `± a` and each velocity `± a 2 pi / T_m`, with `a` the static mesh
        deflection, the backlash and the quasi-static response amplitude summed
        (`_quasi_static_box`)."""
        model = self.at(parameter)
        system, period = self(parameter)
        u_static = system.to_nondimensional(model.static_equilibrium())
        clearance = self.clearances(parameter) / system.length_scale
        mesh_period = period / self.mesh_periods_per_section()
        center, half = _quasi_static_box(
            system, mesh_period, u_static, clearance, displacements=model.n_states // 2
        )
        return system.to_si(center), system.to_si(half)

    def next_jump(self, vector_field: Any) -> Callable[[Any, Array], Array] | None:
        if vector_field.has_jumps:
            return lambda p, tau: p.next_jump(tau)
        return None

    def mesh_periods_per_section(self) -> int:
        return int(self.base.section_mesh_periods)

    def displacements(self) -> int:
        """Half the states: a gear model's states are its displacements, then their
        velocities, and its system's first rates are those velocities."""
        return self.base.n_states // 2


def _quasi_static_box(system, period, u_static, clearance, displacements: int):
    """The default box of a gear model, in its nondimensional states, as `(center,
    half_width)` arrays: centred on the static
    equilibrium `u_static`, each displacement `± a` and each velocity `± a 2 pi / T_m`,
    where `a = delta_s + b + A` is the static mesh deflection, the backlash and the
    quasi-static response amplitude summed (largest over the meshes), and `T_m` the
    (input) mesh period `period` in the system's time (`clearance`: the backlash of each
    mesh, nondimensional; `displacements`: how many leading states are displacements).

    `A` is half the range, over one period, of the deflection that would carry the mean
    mesh force against the time-varying stiffness and error at the static state: the
    error's swing plus `(delta_s - b)` times the swing of `F_mean / F(t)`, `F` floored at
    a tenth of its mean (where the error alone opens the mesh). A box of this
    size reaches from beyond the drive flank's static deflection to the back flank."""
    taus = jnp.linspace(0.0, period, 64, endpoint=False)
    delta, force = jax.vmap(lambda t: system.mesh(t, u_static))(taus)  # (time, ...)
    delta = jnp.reshape(delta, (taus.shape[0], -1))
    force = jnp.reshape(force, (taus.shape[0], -1))
    delta_s = jnp.mean(delta, 0)
    mean = jnp.mean(force, 0)
    ratio = mean[None] / jnp.maximum(force, 0.1 * mean[None])  # F floored at a tenth of its mean
    swing = 0.5 * (jnp.ptp(delta, 0) + jnp.abs(delta_s - clearance) * jnp.ptp(ratio, 0))
    a = float(jnp.max(jnp.abs(delta_s) + clearance + swing))
    n = u_static.shape[0]
    rate = 2 * np.pi / float(period)
    half = np.where(np.arange(n) < displacements, a, a * rate)
    return u_static, jnp.asarray(half)
