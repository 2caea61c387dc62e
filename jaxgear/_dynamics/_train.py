"""A gear train of parallel-axis meshes: bodies on bearings, meshes and torsional shafts,
assembled into one bending-torsional-axial model.

**Parts.** A `Body` is a gear (or any rotor) with mass, polar inertia and bearings along
the two translations the model keeps: `y`, along the transverse line of action of the
mesh it takes part in, and `z`, along its axis. A `Mesh` joins a driver body to a driven
body through a `GearPair` (geometry) with its own stiffness model, backlash, mesh error,
damping law and hand of helix. A `Shaft` joins two bodies that turn together (a gear and a
pinion on one intermediate shaft) by a torsional spring and damper. The input body carries
the driving torque; the output body the load torque, which balances it statically
(`T_out = T_in * n_in / n_out`, power balance).

**Rotations.** Each body's rotation `theta_i` is counted positive in its own running
direction. The connections form a tree (`bodies - 1` connections, every body reached), so
their relative coordinates `r = R theta`,

    x_m = r_b,driver theta_driver - r_b,driven theta_driven    (mesh m, m)
    phi_s = r_s (theta_a - theta_b)                            (shaft s, m; r_s a radius)

are independent and the rigid-body rotation is the one motion they do not see. It is
removed exactly: with `theta = P r + phi_0 s`, `P = J^-1 R^T (R J^-1 R^T)^-1` (so the
rigid coordinate `s` is `J`-orthogonal to `P r`), the relative coordinates obey
`M_r r'' + ... = P^T T` with `M_r = (R J^-1 R^T)^-1`, and `P^T T = M_r R J^-1 T`. For one
mesh this is the pair's `m_e = I1 I2 / (I1 r_b2^2 + I2 r_b1^2)` and load `T1 / r_b1`.
Shaft twists use the base radius `r_s` of the first of the two bodies that meshes, so
that every coordinate is a length.

**State.** `q = (y_1, z_1, y_2, z_2, ..., x_1, ..., phi_1, ...)`: the translations body by
body, then the meshes' and the shafts' relative coordinates; the state is `(q, q')`.

**Equations.** With mesh `m`'s deflection `delta_m = g_m . q - e_m(t)`,
`g_m = d delta_m / d q` (`cos(beta_b)` on `y` and `x_m`, `+- hand sin(beta_b)` on `z`), its
force `F_m = c_m delta_m' [gate] + k_m(t) f_m(delta_m)`, and the diagonal bearing and shaft
stiffness and damping `K`, `C`:

    M q'' + C q' + K q = L - sum_m g_m F_m,       M = diag(masses, M_r).

`c_m = 2 xi_m sqrt(kbar_m m_e,m)` with `m_e,m` the pair formula for the mesh's two bodies.

**Nondimensional form** (`TrainSystem`): time `tau = omega_n t`, `omega_n^2 = kbar_0 /
m_e,0` (the first mesh), lengths over `LENGTH_SCALE`, forces over `kbar_0 L`; for one mesh
the same scaling as `NondimensionalSystem`.

**Excitation period.** Mesh `m` turns at `f_m = z_driver n_driver / 60`; the body speeds
follow from the tooth counts exactly. The train's forcing repeats after the least common
multiple of the meshes' periods (`Excitation`), which for one mesh is the mesh period. If
that is more than `max_section_periods` input-mesh periods, the input mesh period is used
instead and `Excitation.periodic` is `False`: the forcing is then not periodic at that
section, and the classification says so.
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._custom_types import Scalar
from .._elementary import cos_sin_turns
from .._geometry._involute import GearPair, _is_concrete, pair_geometry
from .._geometry._tooth_condition import ToothConditions
from .._parameters import BODY, MESH, SHAFT
from .._stiffness._faulty_tvms import FaultyMeshStiffness
from .._stiffness._fourier import harmonic_sum
from .._stiffness._mesh_stiffness import AbstractMeshStiffness
from ._contact import (
    AbstractDeadZone,
    AbstractMeshDamping,
    SmoothDeadZone,
    ViscousMeshDamping,
)
from ._helical_pair import LENGTH_SCALE, contact_terms
from ._model import AbstractGearModel
from ._system import AbstractMeshSystem


# --- parts ---


def _array(x):
    return jnp.asarray(x)


class Body(eqx.Module):
    """A gear body (or rotor) of a train, SI.

    **Arguments:**

    - `mass`: kg. `inertia`: polar moment of inertia, kg m^2.
    - `bearing_stiffness`: `(k_y, k_z)`, N/m, along the line of action and the axis.
    - `bearing_damping_ratio`: `zeta` of each bearing DOF on the body's mass,
      `c = 2 zeta sqrt(k m)`; scalar or `(2,)`.
    """

    mass: Scalar = eqx.field(converter=_array)
    inertia: Scalar = eqx.field(converter=_array)
    bearing_stiffness: Float[Array, 2] = eqx.field(converter=_array)
    bearing_damping_ratio: Array = eqx.field(converter=_array, default=0.03)

    def __check_init__(self):
        if jnp.shape(self.bearing_stiffness)[-1:] != (2,):
            raise ValueError(
                "bearing_stiffness must have shape (2,): (k_y, k_z), got shape "
                f"{jnp.shape(self.bearing_stiffness)}"
            )
        for name in ("mass", "inertia", "bearing_stiffness", "bearing_damping_ratio"):
            if _is_concrete(getattr(self, name)):
                BODY[name].check(getattr(self, name))


class Mesh(eqx.Module):
    """A parallel-axis mesh between bodies `driver` and `driven` (indices into the
    train's bodies), SI.

    **Arguments:**

    - `pair`: the `GearPair` (pinion = driver); its geometry, tooth counts and base radii.
      (The gears' `mass` and `inertia` in `pair` are not used: the bodies hold them.)
    - `stiffness`: an `AbstractMeshStiffness` (normal direction, N/m over mesh phase).
    - `backlash`: half backlash `b`, m (`>= 0`). `damping_ratio`: `xi_m`.
    - `error_amplitudes`, `error_phases`: harmonics `i = 1..H` of the mesh error
      `e = error_mean + sum_i a_i sin(2 pi i p + phi_i)`, `p` the mesh phase, m and rad,
      shape `(H,)` each (phases may be empty for zeros). `error_mean`: m.
    - `phase`: the mesh phase at `t = 0`, cycles (the relative timing of the meshes).
    - `contact`: `SmoothDeadZone(width)` or `ExactDeadZone()`.
    - `damping`: `ViscousMeshDamping()` or `ContactMeshDamping()`.
    - `hand`: `+1` or `-1`, the sign of the axial component of the mesh force on the
      driven gear (the driver gets the opposite; static). Each body has its own axial
      bearing in this model, so the hand changes only the sign of the axial motions.
    """

    pair: GearPair
    driver: int = eqx.field(static=True)
    driven: int = eqx.field(static=True)
    stiffness: AbstractMeshStiffness
    backlash: Scalar = eqx.field(converter=_array, default=0.0)
    damping_ratio: Scalar = eqx.field(converter=_array, default=0.05)
    error_amplitudes: Float[Array, " harmonic"] = eqx.field(converter=_array, default=())
    error_phases: Float[Array, " harmonic"] = eqx.field(converter=_array, default=())
    error_mean: Scalar = eqx.field(converter=_array, default=0.0)
    phase: Scalar = eqx.field(converter=_array, default=0.0)
    # factories: a default built at import would create an array and start the JAX backend
    # before the command line has chosen its devices
    contact: AbstractDeadZone = eqx.field(default_factory=SmoothDeadZone)
    damping: AbstractMeshDamping = eqx.field(default_factory=ViscousMeshDamping)
    hand: int = eqx.field(static=True, default=1)

    def __check_init__(self):
        if self.hand not in (1, -1):
            raise ValueError(f"hand must be +1 or -1, got {self.hand!r}")
        if not isinstance(self.stiffness, AbstractMeshStiffness):
            raise ValueError(
                "stiffness must be a mesh-stiffness model (SliceMeshStiffness, "
                f"FourierMeshStiffness, ...), got {type(self.stiffness).__name__}"
            )
        n = (
            (int(jnp.size(self.error_amplitudes)),)
            if jnp.ndim(self.error_amplitudes) <= 1
            else (jnp.shape(self.error_amplitudes)[-1],)
        )
        if jnp.size(self.error_phases) and jnp.shape(self.error_phases)[-1:] != n:
            raise ValueError(
                f"error_phases must have one phase per harmonic ({n[0]}), got shape "
                f"{jnp.shape(self.error_phases)}"
            )
        for name, key in (("backlash", "backlash"), ("damping_ratio", "mesh_damping_ratio")):
            if _is_concrete(getattr(self, name)):
                MESH[key].check(getattr(self, name), name)
        width = self.contact.smoothing_width
        if width is not None and _is_concrete(width):
            MESH["smoothing_width"].check(width, "contact.width (smoothing width)")

    def error_coefficients(self) -> tuple[Array, Array]:
        """Amplitudes (m) and phases (rad) of the error harmonics, each `(H,)`."""
        a = jnp.reshape(self.error_amplitudes, (-1,))
        phases = jnp.reshape(self.error_phases, (-1,)) if jnp.size(self.error_phases) else None
        return a, jnp.zeros_like(a) if phases is None else phases


class Shaft(eqx.Module):
    """A torsional shaft between bodies `a` and `b` (indices), which turn together.

    **Arguments:** `torsional_stiffness`: N m/rad. `damping_ratio`: `zeta` of the twist on
    the two bodies' equivalent inertia `I_a I_b / (I_a + I_b)`, `c = 2 zeta sqrt(k I_eq)`.
    """

    a: int = eqx.field(static=True)
    b: int = eqx.field(static=True)
    torsional_stiffness: Scalar = eqx.field(converter=_array)
    damping_ratio: Scalar = eqx.field(converter=_array, default=0.02)

    def __check_init__(self):
        for name in ("torsional_stiffness", "damping_ratio"):
            if _is_concrete(getattr(self, name)):
                SHAFT[name].check(getattr(self, name))


class Excitation(NamedTuple):
    """The period of a train's forcing, used for the Poincare section, classification and
    shooting.

    - `input_mesh_periods`: the section period in periods of the input mesh (exact).
    - `mesh_cycles`: how many cycles of each mesh one section period holds (exact).
    - `periodic`: `True` when the forcing repeats exactly after the section period; `False`
      when the common period was too long and the input mesh period is used instead.
    """

    input_mesh_periods: Fraction
    mesh_cycles: tuple[Fraction, ...]
    periodic: bool


# --- the train ---


def declares_jumps(stiffness_models) -> bool:
    """Whether any of the mesh stiffness models declares jumps or kinks (static: the
    number of its jump phases)."""
    return any(k.jump_phases().shape[0] for k in stiffness_models)


class GearTrain(AbstractGearModel):
    """A gear train at one operating point (see the module docstring for the model).

    **Arguments:**

    - `bodies`: tuple of `Body`. `meshes`: tuple of `Mesh`. `shafts`: tuple of `Shaft`.
    - `speed`: input body speed, rpm (> 0). `torque`: input torque, N m.
    - `names`: a name per body (static; used for state names and paths).
    - `input_body`, `output_body`: indices (static; default the first and the last body).
    - `max_section_periods`: the longest common excitation period (in input-mesh periods)
      used as the Poincare section (static).

    **Raises:** `ValueError` for a train that is not a tree of connections, a body in more
    than one mesh, indices out of range, or a bad value (naming the field).
    """

    bodies: tuple[Body, ...]
    meshes: tuple[Mesh, ...]
    shafts: tuple[Shaft, ...] = ()
    speed: Scalar = eqx.field(converter=_array, default=1000.0)
    torque: Scalar = eqx.field(converter=_array, default=0.0)
    names: tuple[str, ...] | None = eqx.field(static=True, default=None)
    input_body: int = eqx.field(static=True, default=0)
    output_body: int = eqx.field(static=True, default=-1)
    max_section_periods: int = eqx.field(static=True, default=100)

    def __check_init__(self):
        n = len(self.bodies)
        if not self.meshes:
            raise ValueError("a gear train needs at least one mesh")
        if self.names is not None and len(self.names) != n:
            raise ValueError(f"names: {len(self.names)} names for {n} bodies")
        links = [(m.driver, m.driven) for m in self.meshes] + [(s.a, s.b) for s in self.shafts]
        for k, (a, b) in enumerate(links):
            where = f"meshes[{k}]" if k < len(self.meshes) else f"shafts[{k - len(self.meshes)}]"
            if not (0 <= a < n and 0 <= b < n) or a == b:
                raise ValueError(f"{where}: body indices ({a}, {b}) must be two of 0..{n - 1}")
        in_mesh = [b for m in self.meshes for b in (m.driver, m.driven)]
        twice = sorted({b for b in in_mesh if in_mesh.count(b) > 1})
        if twice:
            raise ValueError(
                f"bodies {twice} take part in more than one mesh; model an idler or a "
                "compound gear as bodies joined by a shaft"
            )
        if len(links) != n - 1 or len(_reach(n, links, self._input)) != n:
            raise ValueError(
                f"the meshes and shafts must connect the {n} bodies as a tree "
                f"({n - 1} connections, every body reached), got {len(links)}"
            )
        if not -n <= self.input_body < n:
            raise ValueError(
                f"input_body must be a body index in [-{n}, {n}), got {self.input_body}"
            )
        if not -n <= self.output_body < n or self._output == self._input:
            raise ValueError("output_body must be a body other than the input body")
        if self.names is not None and len(set(self.names)) != n:
            raise ValueError(f"names must differ, got {self.names}")
        if self.max_section_periods < 1:
            raise ValueError(f"max_section_periods must be >= 1, got {self.max_section_periods}")
        if _is_concrete(self.speed) and not np.all(np.asarray(self.speed) > 0):
            raise ValueError(f"speed (rpm) must be positive, got {np.asarray(self.speed)}")

    @property
    def _input(self) -> int:
        return self.input_body % len(self.bodies)

    @property
    def _output(self) -> int:
        return self.output_body % len(self.bodies)

    @classmethod
    def from_pair(cls, model) -> GearTrain:
        """The one-mesh train of a `HelicalPairDynamics` (the same model: pinion body 0
        named `"1"`, gear body 1 named `"2"`, so the state names are the pair's)."""
        from .._stiffness._mesh_stiffness import FourierMeshStiffness
        from ._helical_pair import HelicalPairDynamics

        if not isinstance(model, HelicalPairDynamics):
            raise ValueError(f"expected a HelicalPairDynamics, got {type(model).__name__}")
        i1, i2 = model.pair.inertias()
        kb = jnp.reshape(model.bearing_stiffness, (2, 2))
        zeta = jnp.broadcast_to(model.bearing_damping_ratio, (4,)).reshape(2, 2)
        bodies = (
            Body(model.pair.pinion.mass, i1, kb[0], zeta[0]),
            Body(model.pair.gear.mass, i2, kb[1], zeta[1]),
        )
        amplitudes, phases = model.error_coefficients()
        mesh = Mesh(
            model.pair,
            0,
            1,
            FourierMeshStiffness(model.stiffness, from_geometry=model.stiffness_from_pair),
            backlash=model.backlash,
            damping_ratio=model.mesh_damping_ratio,
            error_amplitudes=amplitudes,
            error_phases=phases,
            error_mean=model.error_mean,
            contact=model.contact,
            damping=model.damping,
        )
        return cls((bodies[0], bodies[1]), (mesh,), (), model.speed, model.torque, ("1", "2"))

    # --- structure (static) ---

    def as_train(self) -> GearTrain:
        """The train itself (a pair's `as_train` gives its one-mesh train)."""
        return self

    def mesh_at(self, index: int) -> Mesh:
        """The mesh `meshes[index]`.

        **Raises:** `ValueError` for an index that is not a mesh's."""
        if not (isinstance(index, int) and 0 <= index < len(self.meshes)):
            raise ValueError(f"mesh must be a mesh index in [0, {len(self.meshes)}), got {index!r}")
        return self.meshes[index]

    @property
    def n_bodies(self) -> int:
        return len(self.bodies)

    @property
    def n_meshes(self) -> int:
        return len(self.meshes)

    def check_values(self) -> None:
        """Run the parts' value checks again (for values set after construction, as a sweep
        sets them). **Raises:** `ValueError` naming the part."""
        for group, parts in (
            ("bodies", self.bodies),
            ("meshes", self.meshes),
            ("shafts", self.shafts),
        ):
            for k, part in enumerate(parts):
                try:
                    part.__check_init__()
                except ValueError as error:
                    raise ValueError(f"{group}[{k}]: {error}") from None
        self.__check_init__()
        means = np.asarray(self.mean_stiffnesses())
        if not np.all(means > 0):
            raise ValueError(f"mean mesh stiffness must be positive, got {means}")

    @property
    def n_dof(self) -> int:
        """Degrees of freedom: two translations a body, one relative coordinate a
        connection."""
        return 2 * self.n_bodies + len(self.meshes) + len(self.shafts)

    @property
    def n_states(self) -> int:
        return 2 * self.n_dof

    def body_names(self) -> tuple[str, ...]:
        return (
            self.names
            if self.names is not None
            else tuple(str(i + 1) for i in range(self.n_bodies))
        )

    def state_names(self) -> tuple[str, ...]:
        """Names of the states, in order (`d` = time rate)."""

        def tag(prefix, name):
            return f"{prefix}{name}" if name.isdigit() else f"{prefix}_{name}"

        names = self.body_names()
        q = [tag(axis, names[i]) for i in range(self.n_bodies) for axis in ("y", "z")]
        if len(self.meshes) == 1 and not self.shafts:
            q.append("x")
        else:
            q += [tag("x", f"{names[m.driver]}_{names[m.driven]}") for m in self.meshes]
            q += [tag("phi", f"{names[s.a]}_{names[s.b]}") for s in self.shafts]
        return tuple(q) + tuple("d" + n for n in q)

    # --- the model interface of sweeps, design and calibration ---

    reports_per_mesh = True
    """Whether datasets keep a mesh axis (one value a mesh)."""

    @property
    def forcing_periodic(self) -> bool:
        """Whether the forcing is periodic at the section (`Excitation.periodic`)."""
        return self.excitation().periodic

    @property
    def mesh_periods_per_section(self) -> float:
        """Input-mesh periods in one section period (`Excitation.input_mesh_periods`)."""
        return float(self.excitation().input_mesh_periods)

    def failure_fields(self) -> dict:
        """The traced values a failed solve reports (`simulate` under `jit`)."""
        return {"speed": self.speed, "torque": self.torque}

    @property
    def smooth_contact(self) -> bool:
        """Whether every mesh's dead zone is smoothed (shooting and continuation need it)."""
        return all(m.contact.smoothing_width is not None for m in self.meshes)

    @property
    def mesh_backlash(self) -> Array:
        """Each mesh's half backlash, m, `(mesh,)`."""
        return jnp.stack([jnp.asarray(m.backlash) for m in self.meshes])

    def parameter(self, name: str):
        """The sweepable parameter at path `name` (`jaxgear._dynamics._train_parameters`).

        **Raises:** `ValueError` naming an unknown path or a bad index."""
        from ._train_parameters import parse_train_parameter

        return parse_train_parameter(self, name)

    def with_parameters(self, parameters, values) -> GearTrain:
        """This train with `parameters` (from `parameter`) set to `values (p,)`; a stiffness
        that derives from the geometry is rebuilt once, after all of them are set, for every
        mesh a pair or tooth field among them touches."""
        train = self
        for k, p in enumerate(parameters):
            train = dataclasses.replace(p, rebuild=()).set(train, values[k])
        for k in sorted({k for p in parameters for k in p.rebuild}):
            mesh = train.meshes[k]
            train = eqx.tree_at(
                lambda t, k=k: t.meshes[k].stiffness, train, mesh.stiffness.rebuilt(mesh.pair)
            )
        return train

    def dataset_attributes(self) -> dict:
        """What a dataset records of the train besides its array leaves."""
        attrs = {"model.bodies": " ".join(self.body_names())}
        for k, m in enumerate(self.meshes):
            attrs[f"model.meshes[{k}].teeth"] = np.asarray([m.pair.pinion.teeth, m.pair.gear.teeth])
            attrs[f"model.meshes[{k}].stiffness_model"] = type(m.stiffness).__name__
            attrs[f"model.meshes[{k}].contact"] = type(m.contact).__name__
            attrs[f"model.meshes[{k}].damping"] = type(m.damping).__name__
        section = self.excitation()
        attrs["section_input_mesh_periods"] = float(section.input_mesh_periods)
        attrs["forcing_periodic_at_section"] = int(section.periodic)
        return attrs

    def speed_ratios(self) -> tuple[Fraction, ...]:
        """Each body's speed over the input body's, exact from the tooth counts."""
        ratio: dict[int, Fraction] = {self._input: Fraction(1)}
        links = self._links()
        while len(ratio) < self.n_bodies:
            for a, b, factor in links:
                if a in ratio and b not in ratio:
                    ratio[b] = ratio[a] * factor
                elif b in ratio and a not in ratio:
                    ratio[a] = ratio[b] / factor
        return tuple(ratio[i] for i in range(self.n_bodies))

    def _links(self):
        out = [
            (m.driver, m.driven, Fraction(m.pair.pinion.teeth, m.pair.gear.teeth))
            for m in self.meshes
        ]
        return out + [(s.a, s.b, Fraction(1)) for s in self.shafts]

    def mesh_orders(self) -> tuple[Fraction, ...]:
        """Mesh frequency of each mesh in orders of the input speed (teeth per input
        revolution), exact."""
        ratios = self.speed_ratios()
        return tuple(m.pair.pinion.teeth * ratios[m.driver] for m in self.meshes)

    def excitation(self) -> Excitation:
        """The section period of the forcing (see `Excitation`). A mesh whose stiffness
        model repeats over several cycles (`cycles`) counts with that period."""
        orders = self.mesh_orders()
        cycles = [Fraction(m.stiffness.cycles) for m in self.meshes]
        periods = [c / o for c, o in zip(cycles, orders, strict=True)]  # in input revolutions
        common = Fraction(
            math.lcm(*(p.numerator for p in periods)), math.gcd(*(p.denominator for p in periods))
        )
        input_periods = common * orders[0]
        periodic = input_periods <= self.max_section_periods
        if not periodic:
            common = 1 / orders[0]
        return Excitation(common * orders[0], tuple(common * o for o in orders), periodic)

    # --- derived quantities (SI) ---

    @property
    def mesh_frequencies(self) -> Array:
        """Mesh frequencies, Hz, shape `(mesh,)`."""
        orders = jnp.asarray([float(o) for o in self.mesh_orders()], self.speed.dtype)
        return orders * self.speed / 60

    @property
    def mesh_period(self) -> Array:
        """The section period, s: the period of the forcing (`excitation`), which for one
        mesh is the mesh period. (Named as for the pair, so that `simulate` and the
        analysis take a train.)"""
        return float(self.excitation().input_mesh_periods) / self.mesh_frequencies[0]

    @property
    def section_mesh_periods(self) -> int:
        """Input-mesh periods in one section period (rounded up; static)."""
        return math.ceil(self.excitation().input_mesh_periods)

    def base_radii(self) -> list[Array | None]:
        """Base radius of each body's gear (m), `None` for a body in no mesh."""
        out: list[Array | None] = [None] * self.n_bodies
        for m in self.meshes:
            geo = pair_geometry(m.pair)
            out[m.driver], out[m.driven] = geo.pinion.base_radius, geo.gear.base_radius
        return out

    def _shaft_radius(self, s: Shaft, radii) -> Array:
        r = radii[s.a] if radii[s.a] is not None else radii[s.b]
        if r is None:
            return jnp.asarray(0.05)
        return r

    def relative_map(self) -> Array:
        """`R`, shape `(connection, body)`: relative coordinates (m) from the body
        rotations (rad)."""
        radii = self.base_radii()
        rows = []
        zero = jnp.zeros((), self.speed.dtype)
        for m in self.meshes:
            row = [zero] * self.n_bodies
            row[m.driver], row[m.driven] = radii[m.driver], -radii[m.driven]
            rows.append(jnp.stack(row))
        for s in self.shafts:
            r = self._shaft_radius(s, radii)
            row = [zero] * self.n_bodies
            row[s.a], row[s.b] = r, -r
            rows.append(jnp.stack(row))
        return jnp.stack(rows)

    def inertias(self) -> Array:
        return jnp.stack([b.inertia for b in self.bodies])

    def masses(self) -> Array:
        return jnp.stack([b.mass for b in self.bodies])

    def equivalent_masses(self) -> Array:
        """The pair formula `I_a I_b / (I_a r_b^2 + I_b r_a^2)` of each mesh, kg."""
        radii, inertia = self.base_radii(), self.inertias()
        out = []
        for m in self.meshes:
            ia, ib = inertia[m.driver], inertia[m.driven]
            ra, rb = radii[m.driver], radii[m.driven]
            out.append(ia * ib / (ia * rb**2 + ib * ra**2))
        return jnp.stack(out)

    def mean_stiffnesses(self) -> Array:
        return jnp.stack([m.stiffness.mean for m in self.meshes])

    def mesh_damping_coefficients(self) -> Array:
        """`c_m = 2 xi_m sqrt(kbar_m m_e,m)`, N s/m, shape `(mesh,)`."""
        xi = jnp.stack([m.damping_ratio for m in self.meshes])
        return 2 * xi * jnp.sqrt(self.mean_stiffnesses() * self.equivalent_masses())

    def torques(self) -> Array:
        """External torques on the bodies (N m): `T_in` on the input, the balancing
        `-T_in n_in / n_out` on the output."""
        ratios = self.speed_ratios()
        t = [jnp.zeros_like(self.torque)] * self.n_bodies
        t[self._input] = self.torque
        t[self._output] = -self.torque / float(ratios[self._output])
        return jnp.stack(t)

    def mesh_dofs(self) -> tuple[tuple[int, ...], ...]:
        """The five coordinates each mesh's deflection depends on: `y`, `z` of the driver
        and of the driven body, then the mesh's relative coordinate (static)."""
        n_t = 2 * self.n_bodies
        return tuple(
            (2 * m.driver, 2 * m.driver + 1, 2 * m.driven, 2 * m.driven + 1, n_t + k)
            for k, m in enumerate(self.meshes)
        )

    def mesh_directions(self) -> Array:
        """`g_m = d delta_m / d q`, shape `(mesh, dof)`."""
        rows = []
        for m, dofs in zip(self.meshes, self.mesh_dofs(), strict=True):
            beta_b = pair_geometry(m.pair).base_helix_angle
            c, s = jnp.cos(beta_b), m.hand * jnp.sin(beta_b)
            row = jnp.zeros(self.n_dof, c.dtype)
            rows.append(row.at[jnp.asarray(dofs)].set(jnp.stack([c, s, -c, -s, c])))
        return jnp.stack(rows)

    def mass_matrix(self) -> Array:
        """`M = diag(translational masses, M_r)`, `M_r = (R J^-1 R^T)^-1`, kg."""
        n_t = 2 * self.n_bodies
        m = jnp.repeat(self.masses(), 2)
        r = self.relative_map()
        mr = jnp.linalg.inv(r @ (r / self.inertias()[None, :]).T)
        out = jnp.zeros((self.n_dof, self.n_dof), m.dtype)
        return out.at[:n_t, :n_t].set(jnp.diag(m)).at[n_t:, n_t:].set(mr)

    def bearing_matrices(self) -> tuple[Array, Array]:
        """The bearings' stiffness and damping on the bodies' translations, body by body,
        N/m and N s/m, each `(2 bodies,)` (the bearing forces' interface)."""
        k, c = self.support_matrices()
        n_t = 2 * self.n_bodies
        return k[:n_t], c[:n_t]

    def support_matrices(self) -> tuple[Array, Array]:
        """Diagonal `(K, C)` of the bearings and shafts (not the meshes), N/m and N s/m,
        each `(dof,)`."""
        ks, cs = [], []
        for b in self.bodies:
            kb = b.bearing_stiffness
            ks.append(kb)
            cs.append(2 * jnp.broadcast_to(b.bearing_damping_ratio, (2,)) * jnp.sqrt(kb * b.mass))
        zero = jnp.zeros((len(self.meshes),), self.speed.dtype)
        radii, inertia = self.base_radii(), self.inertias()
        k_shaft, c_shaft = [], []
        for s in self.shafts:
            r2 = self._shaft_radius(s, radii) ** 2
            i_eq = inertia[s.a] * inertia[s.b] / (inertia[s.a] + inertia[s.b])
            k_shaft.append(s.torsional_stiffness / r2)
            c_shaft.append(2 * s.damping_ratio * jnp.sqrt(s.torsional_stiffness * i_eq) / r2)
        shaft = [jnp.stack(k_shaft)] if self.shafts else []
        shaft_c = [jnp.stack(c_shaft)] if self.shafts else []
        return (
            jnp.concatenate([*ks, zero, *shaft]),
            jnp.concatenate([*cs, zero, *shaft_c]),
        )

    def connection_forces(self) -> Array:
        """The static forces `lambda` (N) along the relative coordinates, from torque
        balance: `R^T lambda = T` (the external torques), solved leaf by leaf through the
        tree; inertia-free, as statics must be. For a mesh, `lambda_m = cos(beta_b) F_m`
        with `F_m` its static mesh force; for a shaft, its torque over `r_s`."""
        r = self.relative_map()
        torque = list(self.torques())
        links = [(m.driver, m.driven) for m in self.meshes] + [(s.a, s.b) for s in self.shafts]
        force: list[Array | None] = [None] * len(links)
        while any(f is None for f in force):
            for i in range(self.n_bodies):
                open_ = [c for c, ab in enumerate(links) if i in ab and force[c] is None]
                if len(open_) != 1:
                    continue
                c = open_[0]
                force[c] = torque[i] / r[c, i]
                j = links[c][1] if links[c][0] == i else links[c][0]
                torque[j] = torque[j] - r[c, j] * force[c]
        return jnp.stack(force)

    def static_mesh_forces(self) -> Array:
        """Each mesh's static force along its line of action, N, shape `(mesh,)`
        (`connection_forces` over the mesh's `d delta / d (relative coordinate)`)."""
        n_t, n_m = 2 * self.n_bodies, self.n_meshes
        lam = self.connection_forces()[:n_m]
        return lam / self.mesh_directions()[jnp.arange(n_m), n_t + jnp.arange(n_m)]

    def input_bearing(self) -> tuple[int, Array, Array]:
        """The input body's line-of-action displacement `y`, as its index in the state's
        displacements, and its axial bearing's stiffness (N/m) and damping (N s/m); the
        axial displacement `z` is the next coordinate."""
        y = 2 * self._input
        k, c = self.support_matrices()
        return y, k[y + 1], c[y + 1]

    def static_load(self) -> Array:
        """Generalised static loads `(0, ..., lambda)`, N, shape `(dof,)`: with the rigid
        rotation removed `J`-orthogonally they are `M_r R J^-1 T`, which for balanced
        torques `T = R^T lambda` is `lambda` (`connection_forces`)."""
        rot = self.connection_forces()
        return jnp.concatenate([jnp.zeros(2 * self.n_bodies, rot.dtype), rot])

    def linear_matrices(self) -> tuple[Array, Array, Array]:
        """`(M, C, K)` linearised about the static equilibrium with the mean mesh
        stiffness (teeth in contact), each `(dof, dof)`."""
        g = self.mesh_directions()
        k_s, c_s = self.support_matrices()
        km, cm = self.mean_stiffnesses(), self.mesh_damping_coefficients()
        stiffness = jnp.diag(k_s) + jnp.einsum("m,mi,mj->ij", km, g, g)
        damping = jnp.diag(c_s) + jnp.einsum("m,mi,mj->ij", cm, g, g)
        return self.mass_matrix(), damping, stiffness

    def describe(self) -> str:
        """The operating point and the mesh parameters as `name=value` text (SI)."""
        text = [f"speed={np.asarray(self.speed)}", f"torque={np.asarray(self.torque)}"]
        for k, m in enumerate(self.meshes):
            for name in ("backlash", "damping_ratio", "error_amplitudes", "error_mean"):
                value = np.asarray(getattr(m, name))
                if value.size:
                    text.append(f"meshes[{k}].{name}={np.array2string(value, precision=6)}")
            text.append(f"meshes[{k}].mean_stiffness={np.asarray(m.stiffness.mean):.6g}")
        return ", ".join(text)

    def checked(self) -> GearTrain:
        """This train with its values checked under `jit` (`eqx.error_if`)."""
        speed = jnp.asarray(self.speed)
        speed = eqx.error_if(speed, speed <= 0, "speed (rpm) must be positive")
        means = self.mean_stiffnesses()
        speed = eqx.error_if(speed, jnp.any(means <= 0), "mean mesh stiffness must be > 0")
        return eqx.tree_at(lambda t: t.speed, self, speed)

    def static_equilibrium(self) -> Array:
        """The static equilibrium state (SI) under the torque with the mean mesh stiffness
        and mean errors, every mesh in contact on its loaded flank; velocities zero.

        A tree is statically determined: each mesh force is `lambda_m / cos(beta_b)`
        (`connection_forces`), the translations are `-g F / k`, a shaft twists by its
        torque over its stiffness, and each mesh's relative coordinate makes its deflection
        the dead zone's inverse of `F / kbar` (for the smooth dead zone to within
        `exp(-(|delta| - b)/eps)`)."""
        g = self.mesh_directions()
        k_s, _ = self.support_matrices()
        n_t, n_m = 2 * self.n_bodies, len(self.meshes)
        lam = self.connection_forces()
        q = [jnp.zeros_like(lam[0])] * self.n_dof
        forces = []
        dofs = self.mesh_dofs()
        for k in range(n_m):
            force = lam[k] / g[k, n_t + k]
            forces.append(force)
            for i in dofs[k][:4]:
                q[i] = -g[k, i] * force / k_s[i]
        for k, m in enumerate(self.meshes):
            idx = dofs[k][:4]
            delta = m.contact.deflection(forces[k] / m.stiffness.mean, m.backlash)
            moved = jnp.dot(jnp.stack([g[k, i] for i in idx]), jnp.stack([q[i] for i in idx]))
            q[n_t + k] = (delta + m.error_mean - moved) / g[k, n_t + k]
        for j, _ in enumerate(self.shafts):
            q[n_t + n_m + j] = lam[n_m + j] / k_s[n_t + n_m + j]
        q = jnp.stack(q)
        return jnp.concatenate([q, jnp.zeros_like(q)])

    def nondimensional(self) -> TrainSystem:
        """The vector field in nondimensional form (`TrainSystem`), ready for diffrax."""
        n_t, n_m = 2 * self.n_bodies, len(self.meshes)
        km = self.mean_stiffnesses()
        me = self.equivalent_masses()
        k_ref, m_ref = km[0], me[0]
        omega_n = jnp.sqrt(k_ref / m_ref)
        length = jnp.asarray(LENGTH_SCALE, k_ref.dtype)
        k_s, c_s = self.support_matrices()
        g = self.mesh_directions()
        masses = jnp.repeat(self.masses(), 2)
        r = self.relative_map()
        if r.shape[0] == 1:  # one connection: M_r is the pair formula m_e,0 itself
            rot_mass = jnp.ones((1, 1), k_ref.dtype)
        else:  # A_rr = m_ref M_r^-1
            rot_mass = m_ref * (r @ (r / self.inertias()[None, :]).T)
        rot_load = self.connection_forces() / (m_ref * length * omega_n**2)
        frequencies = self.mesh_frequencies
        xi = jnp.stack([m.damping_ratio for m in self.meshes])
        damping = 2 * xi * jnp.sqrt(km * me / (k_ref * m_ref))  # c_m omega_n / kbar_0
        contacts = {m.contact.name for m in self.meshes}
        if len(contacts) > 1:
            raise ValueError(
                "all meshes of a train take the same dead zone (SmoothDeadZone or ExactDeadZone)"
            )
        smooth = contacts == {"smooth"}
        errors = [m.error_coefficients() for m in self.meshes]
        dofs = self.mesh_dofs()
        trans_mesh = [n_m] * n_t  # n_m: no mesh
        for k, d in enumerate(dofs):
            for i in d[:4]:
                trans_mesh[i] = k
        zero = jnp.zeros((), g.dtype)
        coupling = jnp.stack(
            [g[trans_mesh[i], i] if trans_mesh[i] < n_m else zero for i in range(n_t)]
        )
        return TrainSystem(
            time_scale=omega_n,
            length_scale=length,
            force_scale=k_ref * length,
            stiffness=tuple(m.stiffness.scaled(k_ref, length) for m in self.meshes),
            rate=frequencies / omega_n,
            offset=jnp.stack([m.phase for m in self.meshes]),
            backlash=jnp.stack([m.backlash for m in self.meshes]) / length,
            width=jnp.stack([m.contact.smoothing_width for m in self.meshes]) / length
            if smooth
            else None,
            damping=damping,
            error_mean=jnp.stack([m.error_mean for m in self.meshes]) / length,
            error_cos=tuple(a * jnp.sin(ph) / length for a, ph in errors),
            error_sin=tuple(a * jnp.cos(ph) / length for a, ph in errors),
            direction=jnp.stack([jnp.stack([g[k, i] for i in d]) for k, d in enumerate(dofs)]),
            trans_stiffness=k_s[:n_t] / (masses * omega_n**2),
            trans_damping=c_s[:n_t] / (masses * omega_n),
            trans_coupling=coupling * m_ref / masses,
            rot_mass=rot_mass,
            rot_stiffness=k_s[n_t:] / k_ref,
            rot_damping=c_s[n_t:] * omega_n / k_ref,
            rot_load=rot_load,
            dofs=dofs,
            gated=tuple(m.damping.gated for m in self.meshes),
            trans_mesh=tuple(trans_mesh),
        )

    @property
    def has_stiffness_jumps(self) -> bool:
        """Whether a mesh stiffness declares jumps or kinks (static)."""
        return declares_jumps(m.stiffness for m in self.meshes)

    def stiffness_jump_times(self, system: TrainSystem, n_periods: int) -> Array | None:
        """Nondimensional times in `[0, n_periods section periods]` at which a mesh
        stiffness has a declared jump or kink (for the step controller), sorted; `None`
        if no mesh declares any."""
        cycles = self.excitation().mesh_cycles
        times = []
        for k, (m, c) in enumerate(zip(self.meshes, cycles, strict=True)):
            jumps = m.stiffness.jump_phases()
            if jumps.shape[0] == 0:
                continue
            period = m.stiffness.cycles
            n = math.ceil(float(c) * n_periods / period) + 1
            cycle = period * jnp.arange(n, dtype=jumps.dtype)
            phases = (cycle[:, None] + jnp.mod(jumps - m.phase, period)[None, :]).reshape(-1)
            times.append(phases / system.rate[k])
        return jnp.sort(jnp.concatenate(times)) if times else None


def _reach(n: int, links, start: int) -> set[int]:
    seen, todo = {start}, [start]
    while todo:
        i = todo.pop()
        for a, b in links:
            for x, y in ((a, b), (b, a)):
                if x == i and y not in seen:
                    seen.add(y)
                    todo.append(y)
    return seen


class TrainSystem(AbstractMeshSystem):
    """A `GearTrain` in nondimensional time `tau = omega_n t` and length `q / L`: the
    vector field `(tau, u, args) -> du/dtau` for diffrax, with its tangent (`linearised`).

    Mesh force `F_m / (kbar_0 L) = c_m delta_m' [gate] + (k_m / kbar_0) f(delta_m)`, then
    `q_hat'' = -k_t q_hat - c_t q_hat' - a_t F_hat` on the translations (each coupled to its
    own mesh) and `r_hat'' = A (l_r - k_r r_hat - c_r r_hat' - G_r^T F_hat)` on the relative
    coordinates, `A = m_e,0 M_r^-1` (dense; exactly 1 for one mesh). Written over whole
    arrays of meshes and DOF, so that XLA sees few, large operations; states may carry
    trailing lane axes (state-major batches), as in `NondimensionalSystem`.
    """

    time_scale: Scalar  # omega_n, rad/s
    length_scale: Scalar  # L, m
    force_scale: Scalar  # kbar_0 L, N
    stiffness: tuple[AbstractMeshStiffness, ...]  # k_m / kbar_0
    rate: Array  # (mesh,) mesh cycles per unit tau
    offset: Array  # (mesh,) phase at tau = 0, cycles
    backlash: Array  # (mesh,)
    width: Array | None  # (mesh,), or None for the exact dead zone
    damping: Array  # (mesh,) c_m omega_n / kbar_0
    error_mean: Array  # (mesh,)
    error_cos: tuple[Array, ...]  # per mesh (harmonic,)
    error_sin: tuple[Array, ...]
    direction: Array  # (mesh, 5): g on each mesh's five coordinates
    trans_stiffness: Array
    trans_damping: Array
    trans_coupling: Array
    rot_mass: Array
    rot_stiffness: Array
    rot_damping: Array
    rot_load: Array
    dofs: tuple[tuple[int, ...], ...] = eqx.field(static=True)
    gated: tuple[bool, ...] = eqx.field(static=True)
    trans_mesh: tuple[int, ...] = eqx.field(static=True)

    @property
    def n_meshes(self) -> int:
        return len(self.dofs)

    @property
    def n_dof(self) -> int:
        return len(self.trans_mesh) + self.rot_mass.shape[0]

    def _rows(self, u: Array, j: int, offset: int = 0) -> Array:
        """Entry `j` of each mesh's five coordinates, `(mesh, ...)`."""
        return u[np.asarray([d[j] + offset for d in self.dofs])]

    def _forces(self, tau, u, v=None):
        """`(delta, F, dF)` of every mesh, each `(mesh, ...)`."""
        tau = jnp.asarray(tau)
        return self.forces_at(self.rate * tau[None] + self.offset, self.rate, u, v)

    def forces_at(self, phase, phase_rate, u, v=None):
        """`(delta, F, dF)` of every mesh, each `(mesh, ...)`, at the mesh phases `phase`
        (cycles) turning at `phase_rate` (cycles per unit tau), each `(mesh, ...)`: at
        constant speed `rate * tau + offset` and `rate`; a run-up gives its own."""
        n = self.n_dof
        g = self.direction
        x, y = cos_sin_turns(phase)
        e, de = [], []
        for k in range(self.n_meshes):
            rate = phase_rate[k]
            order = jnp.arange(1, self.error_cos[k].shape[0] + 1, dtype=x.dtype)
            order = jnp.reshape(order, order.shape + (1,) * (jnp.ndim(self.error_cos[k]) - 1))
            w = 2 * jnp.pi * order * jnp.expand_dims(rate, 0)
            c, s = self.error_cos[k], self.error_sin[k]
            e.append(self.error_mean[k] + harmonic_sum(c, s, x[k], y[k]))
            de.append(harmonic_sum(w * s, -w * c, x[k], y[k]))
        for k, model in enumerate(self.stiffness):
            if model.has_error:  # the teeth's own errors (m), and their tau-rate
                own, rate = jax.jvp(
                    model.error, (phase[k],), (jnp.broadcast_to(phase_rate[k], phase[k].shape),)
                )
                e[k] = e[k] + own / self.length_scale
                de[k] = de[k] + rate / self.length_scale
        e, de = jnp.stack(e), jnp.stack(de)
        delta = sum(self._rows(u, j) * g[:, j] for j in range(5)) - e
        ddelta = sum(self._rows(u, j, n) * g[:, j] for j in range(5)) - de
        # Stored once (as the pair's): otherwise XLA recomputes the phase polynomials and
        # the error sums in every fusion that needs them.
        x, y, delta, ddelta = jax.lax.optimization_barrier(jnp.stack([x, y, delta, ddelta]))
        f, gate, gate_slope = contact_terms(delta, self.backlash, self.width)
        kappa = jnp.stack(
            [self.stiffness[k].evaluate(phase[k], (x[k], y[k])) for k in range(self.n_meshes)]
        )
        damping = self.damping * ddelta
        if any(self.gated):
            on = np.asarray(self.gated).reshape((-1,) + (1,) * (delta.ndim - 1))
            damping = jnp.where(on, damping * gate, damping)
        # a load-dependent mesh (modified teeth): the force less the deficit of the gaps
        stiffness = kappa * gate
        if any(m.load_dependent for m in self.stiffness):
            elastic, slopes = [], []
            for k, m in enumerate(self.stiffness):
                if m.load_dependent:
                    d, d_slope = m.deficit_at(phase[k], f[k])
                    elastic.append(kappa[k] * f[k] - d)
                    slopes.append((kappa[k] - d_slope) * gate[k])
                else:
                    elastic.append(kappa[k] * f[k])
                    slopes.append(stiffness[k])
            force = damping + jnp.stack(elastic)
            stiffness = jnp.stack(slopes)
        else:
            force = damping + kappa * f
        if v is None:
            return delta, force, None
        dv = sum(self._rows(v, j) * g[:, j] for j in range(5))
        ddv = sum(self._rows(v, j, n) * g[:, j] for j in range(5))
        d_damping = self.damping * ddv
        if any(self.gated):
            gated = self.damping * (ddv * gate + ddelta * gate_slope * dv)
            d_damping = jnp.where(on, gated, d_damping)
        return delta, force, d_damping + stiffness * dv

    @property
    def mesh_rates(self) -> Array:
        """Mesh cycles per unit tau, `(mesh, ...)`."""
        return self.rate

    @property
    def has_jumps(self) -> bool:
        """Whether any mesh stiffness declares jumps or kinks (static)."""
        return declares_jumps(self.stiffness)

    def next_jump(self, tau: ArrayLike) -> Array:
        """The first time after `tau` at which a mesh stiffness has a declared jump or
        kink (`inf` if none); at a jump itself, the one after it. Lanes as in `mesh`."""
        tau = jnp.asarray(tau)
        out = jnp.full_like(tau, jnp.inf)
        for k, model in enumerate(self.stiffness):
            if model.jump_phases().shape[0] == 0:
                continue
            rate, offset = self.rate[k], self.offset[k]
            ahead = model.next_jump_phase(rate * tau + offset)
            out = jnp.minimum(out, (ahead - offset) / rate)
        return out

    def _rates(self, u, forces, loaded):
        n, n_t, n_m = self.n_dof, len(self.trans_mesh), self.n_meshes
        # Stored once per lane (as the pair's): without the barrier XLA fuses the mesh
        # forces into every element of the accelerations and evaluates them over again.
        z = jax.lax.optimization_barrier(jnp.concatenate([u, forces]))
        u, forces = z[: 2 * n], z[2 * n :]
        q, dq = u[:n], u[n:]
        padded = jnp.concatenate([forces, jnp.zeros_like(forces[:1])])  # row n_m: no mesh
        on_dof = padded[np.asarray(self.trans_mesh)]
        acc_t = (
            -self.trans_stiffness * q[:n_t] - self.trans_damping * dq[:n_t]
        ) - self.trans_coupling * on_dof
        w = self.direction[:, 4] * forces  # G_r^T F on the meshes' coordinates
        if n - n_t > n_m:  # the shafts' coordinates
            k, c = self.rot_stiffness[n_m:], self.rot_damping[n_m:]
            w = jnp.concatenate([w, k * q[n_t + n_m :] + c * dq[n_t + n_m :]])
        w = self.rot_load - w if loaded else -w
        acc_r = jnp.sum(self.rot_mass * w[None], 1)
        return jnp.concatenate([dq, acc_t, acc_r])


def train_modes(train: GearTrain):
    """The undamped linear modes of `train` about its static equilibrium: natural
    frequencies (Hz, ascending), modal damping ratios, mass-normalised shapes `(dof, mode)`
    and each mode's share of strain energy in each mesh `(mesh, mode)`."""
    mass, damping, stiffness = train.linear_matrices()
    chol = jnp.linalg.cholesky(mass)
    inv = jax.scipy.linalg.solve_triangular(
        chol, jnp.eye(mass.shape[0], dtype=mass.dtype), lower=True
    )
    omega2, vectors = jnp.linalg.eigh(inv @ stiffness @ inv.T)
    shapes = inv.T @ vectors
    omega = jnp.sqrt(omega2)
    modal_damping = jnp.einsum("im,ij,jm->m", shapes, damping, shapes)
    g = train.mesh_directions()
    mesh_energy = train.mean_stiffnesses()[:, None] * (g @ shapes) ** 2
    strain = jnp.einsum("im,ij,jm->m", shapes, stiffness, shapes)
    return TrainModes(
        omega / (2 * jnp.pi), modal_damping / (2 * omega), shapes, mesh_energy / strain[None, :]
    )


class TrainModes(NamedTuple):
    """Linear modes of a train (see `train_modes`)."""

    frequencies: Array
    damping_ratios: Array
    shapes: Array
    mesh_energy_share: Array


def faulty_train(model, conditions: ToothConditions, mesh: int = 0) -> GearTrain:
    """The train of `model` (a pair as its one-mesh train) with the tooth `conditions` in
    the stiffness of mesh `mesh` (`FaultyMeshStiffness` of that mesh's pair; the pinion is
    its driver): the model a fault is simulated on.

    **Raises:** `ValueError` for a mesh the train lacks or a condition a tooth cannot have."""
    train = model.as_train()
    stiffness = FaultyMeshStiffness.from_pair(train.mesh_at(mesh).pair, conditions)
    return eqx.tree_at(lambda t: t.meshes[mesh].stiffness, train, stiffness)
