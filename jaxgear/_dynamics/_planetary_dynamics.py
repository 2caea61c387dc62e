"""The dynamics of an epicyclic stage: time-varying mesh stiffness, backlash and mesh phasing
on the stage's elements, in the carrier's frame (`jaxgear._dynamics._planetary`).

**Operating point.** The ring is held (its torsional support), the sun is driven at `speed`
(rpm) by `torque` (N m) and the carrier is the output: its torsional support is the output
shaft to the load, which reacts the torque statically. The carrier turns at
`Omega = omega_s z_s / (z_s + z_r)` and every mesh at `f_m = z_s (n_s - n_c) / 60` (Hz).

**Equations.** With each mesh's deflection `delta_m = a_m . q` (its row), force
`F_m = k_m(t) f(delta_m) + c_m delta_m'` (`f` the dead zone across the half backlash `b`),

    M q'' + (C_b + Omega G) q' + (K_b - Omega^2 K_Omega) q + sum_m a_m F_m = f,

`f` the sun's torque `T / r_s` on `u_s`. `C_b` puts `2 zeta sqrt(k m)` on every bearing spring
(`m` the mass it carries); `c_m = 2 xi sqrt(kbar_m m_e)`, `m_e` the mesh's two rotational
masses `I / r^2` in series.

**Phases.** Planet `n`'s sun mesh runs at phase `f_m t - gamma_s,n` (cycles) and its ring
mesh at `f_m t - gamma_r,n - ring_phase`, with `gamma` from the tooth counts and angles
(`EpicyclicGeometry.mesh_phases`); `ring_phase` is the lag of a planet's ring mesh behind its
own sun mesh, set by the tooth geometry of the two meshes and given here as an input.

**Nondimensional form** (`PlanetarySystem`): time `tau = omega_n t` with
`omega_n^2 = kbar_s / m_p` (the sun mesh's mean stiffness on a planet's mass), lengths over
`LENGTH_SCALE`.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._custom_types import Scalar
from .._elementary import cos_sin_turns
from .._geometry._epicyclic import EpicyclicGeometry
from .._geometry._involute import _is_concrete
from .._parameters import DYNAMICS
from .._stiffness._mesh_stiffness import AbstractMeshStiffness
from ._contact import AbstractDeadZone, SmoothDeadZone
from ._helical_pair import LENGTH_SCALE, contact_terms
from ._model import AbstractGearModel
from ._planetary import CENTRAL, PlanetaryStage
from ._system import AbstractMeshSystem


PLANETARY_PARAMETERS = (
    "speed",
    "torque",
    "backlash",
    "mesh_damping_ratio",
    "bearing_damping_ratio",
    "ring_phase",
)
"""The parameters a sweep of a `PlanetaryDynamics` takes (scalar fields, SI; speed in
rpm, `ring_phase` in cycles)."""


@dataclasses.dataclass(frozen=True)
class PlanetaryParameter:
    """A scalar field of a `PlanetaryDynamics` by name (`PLANETARY_PARAMETERS`)."""

    name: str

    @property
    def unit(self) -> str:
        return "cycles" if self.name == "ring_phase" else DYNAMICS[self.name].unit

    def value(self, model: PlanetaryDynamics) -> Array:
        return getattr(model, self.name)

    def set(self, model: PlanetaryDynamics, value) -> PlanetaryDynamics:
        old = getattr(model, self.name)
        new = jnp.broadcast_to(value, jnp.shape(old)).astype(jnp.result_type(old))
        return eqx.tree_at(lambda m: getattr(m, self.name), model, new)

    def check(self, model: PlanetaryDynamics, value: float) -> None:
        """Refuse a value outside the registry's range with a `ValueError`."""
        if self.name != "ring_phase":
            DYNAMICS[self.name].check(value)


class PlanetaryDynamics(AbstractGearModel):
    """An epicyclic stage at one operating point: ring held, sun driven, carrier output.

    **Arguments:**

    - `stage`: the `PlanetaryStage` (members, supports, planet angles, pressure angles); its
      mean mesh stiffnesses are replaced by those of the stiffness models. The carrier's
      `torsional_stiffness` (the output shaft) must be positive, so that the stage has no
      rigid-body motion.
    - `geometry`: the `EpicyclicGeometry` (tooth counts: speeds and mesh phases).
    - `sun_stiffness`, `ring_stiffness`: the stiffness of one sun-planet and one ring-planet
      mesh over its cycle (`AbstractMeshStiffness`, N/m), shared by the planets and phased.
    - `speed`: sun speed, rpm. `torque`: sun torque, N m.
    - `backlash`: half backlash `b` of every mesh, m. `mesh_damping_ratio`: `xi`.
    - `bearing_damping_ratio`: `zeta` of every bearing spring.
    - `contact`: the dead zone (`SmoothDeadZone(width)` or `ExactDeadZone()`).
    - `ring_phase`: the lag of each planet's ring mesh behind its sun mesh, cycles.
    - `gyroscopic`: keep the carrier-frame terms `Omega G` and `Omega^2 K_Omega` (static).
    """

    stage: PlanetaryStage
    geometry: EpicyclicGeometry
    sun_stiffness: AbstractMeshStiffness
    ring_stiffness: AbstractMeshStiffness
    speed: Scalar = eqx.field(converter=jnp.asarray)
    torque: Scalar = eqx.field(converter=jnp.asarray)
    backlash: Scalar = eqx.field(converter=jnp.asarray, default=10e-6)
    mesh_damping_ratio: Scalar = eqx.field(converter=jnp.asarray, default=0.05)
    bearing_damping_ratio: Scalar = eqx.field(converter=jnp.asarray, default=0.03)
    contact: AbstractDeadZone = SmoothDeadZone()
    ring_phase: Scalar = eqx.field(converter=jnp.asarray, default=0.0)
    gyroscopic: bool = eqx.field(static=True, default=True)

    def __check_init__(self):
        if self.stage.n_planets != self.geometry.planets:
            raise ValueError(
                f"geometry: it has {self.geometry.planets} planets, the stage "
                f"{self.stage.n_planets}"
            )
        for name in ("speed", "torque", "backlash", "mesh_damping_ratio"):
            if _is_concrete(getattr(self, name)):
                DYNAMICS[name].check(getattr(self, name))
        carrier = self.stage.carrier.torsional_stiffness
        if _is_concrete(carrier) and not float(carrier) > 0:
            raise ValueError(
                "carrier.torsional_stiffness must be > 0 (the output shaft to the load) for "
                "the dynamics: a free carrier leaves the stage a rigid-body motion"
            )

    # --- the model interface of simulate, sweeps and the analysis ---

    reports_per_mesh = True
    """Whether datasets keep a mesh axis (one value a mesh: sun meshes, then ring)."""
    forcing_periodic = True
    """The forcing repeats every mesh period: every mesh runs at one frequency."""
    section_mesh_periods = 1
    mesh_periods_per_section = 1.0

    def failure_fields(self) -> dict:
        """The traced values a failed solve reports (`simulate` under `jit`)."""
        return {"speed": self.speed, "torque": self.torque}

    @property
    def smooth_contact(self) -> bool:
        """Whether the dead zone is smoothed (shooting and continuation need it)."""
        return self.contact.smoothing_width is not None

    @property
    def mesh_backlash(self) -> Array:
        """Each mesh's half backlash, m, `(mesh,)`."""
        return jnp.broadcast_to(self.backlash, (self.n_meshes,))

    def parameter(self, name: str) -> PlanetaryParameter:
        """The sweepable parameter `name`: one of `PLANETARY_PARAMETERS`.

        **Raises:** `ValueError` naming an unknown parameter."""
        key = name.strip()
        if key not in PLANETARY_PARAMETERS:
            raise ValueError(
                f"unknown parameter {name!r}; parameters: {', '.join(PLANETARY_PARAMETERS)}"
            )
        return PlanetaryParameter(key)

    def with_parameters(self, parameters, values) -> PlanetaryDynamics:
        """This model with `parameters` (from `parameter`) set to `values (p,)`."""
        model = self
        for k, p in enumerate(parameters):
            model = p.set(model, values[k])
        return model

    @property
    def mesh_frequencies(self) -> Array:
        """Hz, `(mesh,)`: every mesh at the one mesh frequency."""
        return jnp.broadcast_to(self.mesh_frequency, (self.n_meshes,))

    def dataset_attributes(self) -> dict:
        """What a dataset records of the stage besides its array leaves."""
        g = self.geometry
        return {
            "model.teeth": np.asarray([g.sun_teeth, g.planet_teeth, g.ring_teeth]),
            "model.meshes": " ".join(self.mesh_names()),
            "model.contact": type(self.contact).__name__,
            "model.sun_stiffness_model": type(self.sun_stiffness).__name__,
            "model.ring_stiffness_model": type(self.ring_stiffness).__name__,
        }

    @property
    def n_meshes(self) -> int:
        return 2 * self.stage.n_planets

    @property
    def n_states(self) -> int:
        return 2 * self.stage.n_dofs

    def state_names(self) -> tuple[str, ...]:
        """Names of the states: the stage's coordinates, then their rates (`d`)."""
        names = self.stage.dof_names()
        return names + tuple("d" + n for n in names)

    def mesh_names(self) -> tuple[str, ...]:
        n = range(1, self.stage.n_planets + 1)
        return tuple(f"sun-p{p}" for p in n) + tuple(f"ring-p{p}" for p in n)

    def carrier_speed(self) -> Array:
        """The carrier's speed, rad/s."""
        z_s, z_r = self.geometry.sun_teeth, self.geometry.ring_teeth
        return 2 * jnp.pi * self.speed / 60 * z_s / (z_s + z_r)

    @property
    def mesh_frequency(self) -> Array:
        """Hz: `z_s (n_s - n_c) / 60`."""
        z_s, z_r = self.geometry.sun_teeth, self.geometry.ring_teeth
        return z_s * self.speed / 60 * z_r / (z_s + z_r)

    @property
    def mesh_period(self) -> Array:
        """The mesh period, s: the forcing's period, the Poincare section."""
        return 1 / self.mesh_frequency

    has_stiffness_jumps = False
    """Whether a mesh stiffness declares jumps or kinks (static): the stage's are smooth."""

    def stiffness_jump_times(self, system, n_periods: int):
        """No declared jumps: the stage's stiffness models are smooth (Fourier, constant)."""
        return None

    def describe(self) -> str:
        return (
            f"speed={np.asarray(self.speed)}, torque={np.asarray(self.torque)}, "
            f"backlash={np.asarray(self.backlash)}, planets={self.stage.n_planets}"
        )

    def checked(self) -> PlanetaryDynamics:
        """This model with its speed checked under `jit`."""
        speed = eqx.error_if(self.speed, self.speed <= 0, "speed (rpm) must be positive")
        return eqx.tree_at(lambda m: m.speed, self, speed)

    def _mean_stiffness(self) -> Array:
        """Each mesh's mean stiffness, N/m, `(mesh,)`: the sun meshes', then the ring's."""
        n = self.stage.n_planets
        return jnp.concatenate(
            [jnp.broadcast_to(m.mean, (n,)) for m in (self.sun_stiffness, self.ring_stiffness)]
        )

    def linear_stage(self) -> PlanetaryStage:
        """The stage with the stiffness models' mean stiffnesses (for its modes)."""
        n, means = self.stage.n_planets, self._mean_stiffness()
        return eqx.tree_at(
            lambda s: (s.sun_mesh_stiffness, s.ring_mesh_stiffness),
            self.stage,
            (means[:n], means[n:]),
        )

    def _rows(self) -> Array:
        """Each mesh's deflection per coordinate, `(mesh, dof)` (no stiffness in it)."""
        return jnp.stack([mesh.row(self.stage) for mesh in self.stage.meshes()])

    def _structure(self):
        """`(M, C, K)`, SI: the supports and pins with their damping, and the carrier-frame
        terms; the meshes are apart (their forces are nonlinear)."""
        stage = self.stage
        mats = stage.matrices()
        omega = self.carrier_speed() if self.gyroscopic else jnp.zeros_like(self.speed)
        springs = [e.springs(stage) for e in stage.bearings()]
        masses = jnp.concatenate([e.masses(stage) for e in stage.bearings()])
        k = jnp.concatenate([s.k for s in springs])
        rows = jnp.concatenate([s.rows for s in springs])
        c = 2 * self.bearing_damping_ratio * jnp.sqrt(k * masses)
        damping = (rows.T * c[None, :]) @ rows + omega * mats.gyroscopic
        return mats.mass, damping, mats.bearing - omega**2 * mats.centripetal

    def _load(self) -> Array:
        f = jnp.zeros(self.stage.n_dofs, dtype=self.torque.dtype)
        sun = 3 * CENTRAL.index("sun") + 2
        return f.at[sun].set(self.torque / self.stage.sun.radius)

    def mesh_damping(self) -> Array:
        """`c_m`, N s/m, `(mesh,)`: `2 xi sqrt(kbar m_e)`, `m_e` the two rotational masses
        in series."""
        stage = self.stage
        m_p = stage.planets.inertia / stage.planets.radius**2
        out = []
        for member in ("sun", "ring"):
            central = stage.central(member)
            m_c = central.inertia / central.radius**2
            out.append(m_c * m_p / (m_c + m_p))
        m_e = jnp.concatenate(out)
        return 2 * self.mesh_damping_ratio * jnp.sqrt(self._mean_stiffness() * m_e)

    def static_equilibrium(self) -> Array:
        """The static state (SI) under the torque with the mean mesh stiffnesses, every mesh
        on its loaded flank (`F = kbar (delta - b)`, the smooth dead zone's far field);
        velocities zero."""
        _, _, k = self._structure()
        rows, kbar = self._rows(), self._mean_stiffness()
        stiffness = k + (rows.T * kbar[None, :]) @ rows
        offset = (rows.T * kbar[None, :]) @ jnp.broadcast_to(self.backlash, kbar.shape)
        q = jnp.linalg.solve(stiffness, self._load() + offset)
        return jnp.concatenate([q, jnp.zeros_like(q)])

    def mesh_phases(self) -> Array:
        """Each mesh's phase at `t = 0`, cycles, `(mesh,)`: `-gamma_s` for the sun meshes and
        `-gamma_r - ring_phase` for the ring meshes."""
        gamma_s, gamma_r = self.geometry.mesh_phases()
        return jnp.concatenate([-gamma_s, -gamma_r - self.ring_phase])

    def nondimensional(self) -> PlanetarySystem:
        mass, damping, stiffness = self._structure()
        m_p = self.stage.planets.mass[0]
        omega_n = jnp.sqrt(self.sun_stiffness.mean / m_p)
        minv = 1 / jnp.diag(mass)
        return PlanetarySystem(
            time_scale=omega_n,
            length_scale=jnp.asarray(LENGTH_SCALE, dtype=omega_n.dtype),
            force_scale=jnp.asarray(LENGTH_SCALE, dtype=omega_n.dtype),
            sun_stiffness=self.sun_stiffness,
            ring_stiffness=self.ring_stiffness,
            rate=self.mesh_frequency / omega_n,
            offset=self.mesh_phases(),
            backlash=jnp.broadcast_to(self.backlash / LENGTH_SCALE, (self.n_meshes,)),
            width=(
                None
                if self.contact.smoothing_width is None
                else jnp.broadcast_to(self.contact.smoothing_width / LENGTH_SCALE, (self.n_meshes,))
            ),
            rows=self._rows(),
            mesh_damping=self.mesh_damping() * omega_n,
            structure_stiffness=minv[:, None] * stiffness / omega_n**2,
            structure_damping=minv[:, None] * damping / omega_n,
            inverse_mass=minv / omega_n**2,
            load=minv * self._load() / (omega_n**2 * LENGTH_SCALE),
        )


def _trailing(x: Array, like: Array) -> Array:
    """`x` with unit axes appended to broadcast against `like` (a time or lane axis that
    the states have and the field has not)."""
    return jnp.reshape(x, jnp.shape(x) + (1,) * (jnp.ndim(like) - jnp.ndim(x)))


class PlanetarySystem(AbstractMeshSystem):
    """A `PlanetaryDynamics` in nondimensional time `tau = omega_n t` and length `q / L`:
    the vector field `(tau, u, args) -> du/dtau` for diffrax. The mesh stiffness `k(phase)`
    is in N/m, so each mesh force is `F_m / L` (N/m, `force_scale = L` turns it to N) and
    `inverse_mass` is `M^-1 / omega_n^2` (the accelerations `q_hat''`). Every array field
    and the state may carry trailing lane axes (the queue engine's state-major batches)."""

    time_scale: Scalar
    length_scale: Scalar
    force_scale: Scalar
    sun_stiffness: AbstractMeshStiffness
    ring_stiffness: AbstractMeshStiffness
    rate: Scalar  # mesh cycles per unit tau
    offset: Array  # (mesh,) cycles at tau = 0
    backlash: Array  # (mesh,)
    width: Array | None  # (mesh,)
    rows: Array  # (mesh, dof)
    mesh_damping: Array  # (mesh,) c_m omega_n, N/m (the force over L per unit delta_hat')
    structure_stiffness: Array  # M^-1 K / omega_n^2
    structure_damping: Array  # M^-1 C / omega_n
    inverse_mass: Array  # (dof,)
    load: Array  # (dof,) M^-1 f / (omega_n^2 L)

    has_jumps = False
    """The stage's stiffness models here are smooth: no declared jumps."""

    @property
    def n_dof(self) -> int:
        return self.rows.shape[1]

    @property
    def n_meshes(self) -> int:
        return self.rows.shape[0]

    @property
    def mesh_rates(self) -> Array:
        """Mesh cycles per unit tau, one a mesh, `(mesh, ...)`."""
        return jnp.broadcast_to(self.rate, (self.n_meshes, *jnp.shape(self.rate)))

    def _kappa(self, phase):
        n = self.n_meshes // 2
        rows = []
        for k in range(self.n_meshes):
            model = self.sun_stiffness if k < n else self.ring_stiffness
            rows.append(model.evaluate(phase[k], cos_sin_turns(phase[k])))
        return jnp.stack(rows)

    def _forces(self, tau, u, v=None):
        """`(delta, F, dF)` of every mesh, `(mesh, ...)`; `dF` along the tangent `v`."""
        n = self.n_dof
        delta = jnp.einsum("mj...,j...->m...", self.rows, u[:n])
        rate = jnp.einsum("mj...,j...->m...", self.rows, u[n:])
        width = None if self.width is None else _trailing(self.width, delta)
        f, gate, _ = contact_terms(delta, _trailing(self.backlash, delta), width)
        cycles = (self.rate * jnp.asarray(tau))[None]
        kappa = self._kappa(_trailing(self.offset, cycles) + cycles)
        damping = _trailing(self.mesh_damping, rate)
        force = kappa * f + damping * rate
        if v is None:
            return delta, force, None
        d_delta = jnp.einsum("mj...,j...->m...", self.rows, v[:n])
        d_rate = jnp.einsum("mj...,j...->m...", self.rows, v[n:])
        return delta, force, kappa * gate * d_delta + damping * d_rate

    def _rates(self, u, force, loaded: bool):
        n = self.n_dof
        q, dq = u[:n], u[n:]
        mesh = jnp.einsum("mj...,m...->j...", self.rows, force)
        acc = (
            -jnp.einsum("ij...,j...->i...", self.structure_stiffness, q)
            - jnp.einsum("ij...,j...->i...", self.structure_damping, dq)
            - _trailing(self.inverse_mass, mesh) * mesh
        )
        return jnp.concatenate([dq, acc + _trailing(self.load, acc) if loaded else acc])
