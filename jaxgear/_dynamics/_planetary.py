"""An epicyclic stage as elements: the lumped-parameter planetary model of Lin and Parker
(1999), in the carrier's frame, with the gyroscopic terms of Cooley and Parker (2012).

**Coordinates.** Each member has three: two in-plane translations and a rotation written
as a length, `u = r theta` (`r` its base radius; the carrier's is the planet-centre radius
`r_c`). The central members (carrier, ring, sun, in that order) translate along `x, y`
fixed in the carrier; planet `n`, at angle `psi_n`, along its radial and tangential
directions `zeta_n, eta_n`. All rotations are positive in one sense, the carrier's running
direction. `q = (x_c, y_c, u_c, x_r, y_r, u_r, x_s, y_s, u_s, zeta_1, eta_1, u_1, ...)`.

**Elements.** The stage is assembled from elements, each a spring whose stretch is a row
of coefficients on `q`, `delta = a . q`, so that it adds `k a a^T` to the stiffness:

- `Support`: a central member's bearing (both translations) and its torsional support;
- `PlanetBearing`: a planet's pin in the carrier, radial and tangential; the carrier point
  moves by `(x_c, y_c) + u_c e_t(psi_n)`;
- `GearMesh`: a mesh spring along its line of action `e_t(phi)`. The sun-planet mesh has
  `phi = psi_n - alpha_s` and `delta = (d_s - d_n) . e_t + u_s + u_n`; the ring-planet mesh
  `phi = psi_n + alpha_r` and `delta = (d_r - d_n) . e_t + u_r - u_n`, `d` a member's
  translation. These are Lin and Parker's mesh deflections, and their rows are what the
  dynamics will load with the time-varying stiffness and the dead zone.

**Carrier speed.** In a frame turning at a constant `Omega`, a member's translations obey
`m (d'' + 2 Omega e_z x d' - Omega^2 d)`: the gyroscopic matrix `Omega G`, `G` the block
`2 m [[0, -1], [1, 0]]` on each member's translations, and the centripetal softening
`-Omega^2 K_Omega`, `K_Omega = m I` on them. The rotations are perturbations about the
steady spin and gain neither. Kept: both terms, as Cooley and Parker (2012) do; dropped: the
mesh-stiffness change with speed and the members' tilts (a planar model).

    M q'' + Omega G q' + (K_b + K_m - Omega^2 K_Omega) q = f.

**Modes.** Lin and Parker (1999) proved that with equally spaced, identical planets every
mode is one of three kinds: rotational (the central members only turn; single), translational
(the central members only translate; double) and planet modes (the central members still;
multiplicity `N - 3`). `planetary_modes` finds the kind of each group of equal frequencies
from the motion of the central members.
"""

from __future__ import annotations

from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._custom_types import Scalar
from .._geometry._epicyclic import EpicyclicGeometry, equally_spaced, planet_gaps
from .._geometry._involute import _is_concrete
from .._parameters import MEMBER, STAGE


CENTRAL = ("carrier", "ring", "sun")
DOFS_PER_MEMBER = 3


def _array(x):
    return jnp.asarray(x)


class StageMember(eqx.Module):
    """A member of an epicyclic stage (sun, ring, carrier or a planet), SI.

    **Arguments:**

    - `mass`: kg. `inertia`: polar moment of inertia, kg m^2.
    - `radius`: the base radius of a gear, or the planet-centre radius of the carrier, m;
      the rotation is the length `u = radius * theta`.
    - `bearing_stiffness`: N/m in each in-plane direction (a planet's pin bearing; a central
      member's bearing to the housing).
    - `torsional_stiffness`: N m/rad to the housing (0: free to turn; a held member has a
      large one). A planet's is ignored (it turns on its pin).
    """

    mass: Scalar = eqx.field(converter=_array)
    inertia: Scalar = eqx.field(converter=_array)
    radius: Scalar = eqx.field(converter=_array)
    bearing_stiffness: Scalar = eqx.field(converter=_array)
    torsional_stiffness: Scalar = eqx.field(converter=_array, default=0.0)

    def __check_init__(self):
        for name in ("mass", "inertia", "radius", "bearing_stiffness", "torsional_stiffness"):
            if _is_concrete(getattr(self, name)):
                MEMBER[name].check(getattr(self, name))

    def masses(self) -> Float[Array, 3]:
        """`(m, m, I / r^2)`: the member's masses on its three coordinates, kg."""
        return jnp.stack([self.mass, self.mass, self.inertia / self.radius**2])

    def rotational_stiffness(self) -> Scalar:
        """The torsional support as a spring on `u`, `k_theta / r^2`, N/m."""
        return self.torsional_stiffness / self.radius**2


# --- elements: each a set of springs `k`, with stretches `A q` ---


def _e_t(angle):
    return jnp.stack([-jnp.sin(angle), jnp.cos(angle)])


def _e_r(angle):
    return jnp.stack([jnp.cos(angle), jnp.sin(angle)])


class Springs(NamedTuple):
    """Springs of stiffness `k` (N/m, `(spring,)`) whose stretches are `rows @ q` (`rows`
    shape `(spring, dof)`)."""

    k: Array
    rows: Array


class Support(eqx.Module):
    """A central member's bearing (`k` on both translations) and torsional support."""

    member: int = eqx.field(static=True)

    def springs(self, stage: PlanetaryStage) -> Springs:
        m = stage.central(CENTRAL[self.member])
        rows = (
            jnp.zeros((3, stage.n_dofs))
            .at[:, 3 * self.member : 3 * self.member + 3]
            .set(jnp.eye(3))
        )
        k = jnp.stack([m.bearing_stiffness, m.bearing_stiffness, m.rotational_stiffness()])
        return Springs(k, rows)

    def masses(self, stage: PlanetaryStage) -> Array:
        """The mass each spring carries (for its damping), kg: the member's."""
        return stage.central(CENTRAL[self.member]).masses()


class PlanetBearing(eqx.Module):
    """Planet `planet`'s pin bearing in the carrier: a radial and a tangential spring
    between the planet's centre and the carrier's point under it."""

    planet: int = eqx.field(static=True)

    def springs(self, stage: PlanetaryStage) -> Springs:
        psi = stage.planet_angles[self.planet]
        n = stage.planet_dof(self.planet)
        rows = jnp.zeros((2, stage.n_dofs))
        # radial: zeta - (x_c, y_c) . e_r;  tangential: eta - (x_c, y_c) . e_t - u_c
        rows = rows.at[0, n].set(1.0).at[0, 0:2].set(-_e_r(psi))
        rows = rows.at[1, n + 1].set(1.0).at[1, 0:2].set(-_e_t(psi)).at[1, 2].set(-1.0)
        k = jnp.broadcast_to(stage.planets.bearing_stiffness[self.planet], (2,))
        return Springs(k, rows)

    def masses(self, stage: PlanetaryStage) -> Array:
        """The mass each spring carries (for its damping), kg: the planet's."""
        return jnp.broadcast_to(stage.planets.mass[self.planet], (2,))


class GearMesh(eqx.Module):
    """The mesh of central gear `member` (`"sun"` or `"ring"`) with planet `planet`: one
    spring along the line of action (module docstring)."""

    member: str = eqx.field(static=True)
    planet: int = eqx.field(static=True)

    def row(self, stage: PlanetaryStage) -> Array:
        """The mesh's deflection per coordinate, `d delta / d q`, shape `(dof,)`."""
        psi = stage.planet_angles[self.planet]
        internal = self.member == "ring"
        alpha = stage.ring_pressure_angle if internal else stage.sun_pressure_angle
        phi = psi + alpha if internal else psi - alpha
        t = _e_t(phi)
        c = 3 * CENTRAL.index(self.member)
        n = stage.planet_dof(self.planet)
        planet_frame = jnp.stack([_e_r(psi), _e_t(psi)])  # rows: the zeta and eta directions
        row = jnp.zeros(stage.n_dofs)
        row = row.at[c : c + 2].set(t).at[c + 2].set(1.0)
        row = row.at[n : n + 2].set(-planet_frame @ t)
        return row.at[n + 2].set(-1.0 if internal else 1.0)

    def springs(self, stage: PlanetaryStage) -> Springs:
        k = stage.ring_mesh_stiffness if self.member == "ring" else stage.sun_mesh_stiffness
        return Springs(k[self.planet][None], self.row(stage)[None, :])


class PlanetaryMatrices(NamedTuple):
    """The stage's matrices, SI, each `(dof, dof)`: `mass`, `gyroscopic` (`G`, multiplied
    by the carrier speed), `bearing` (supports and planet pins), `mesh`, `centripetal`
    (`K_Omega`, multiplied by the carrier speed squared)."""

    mass: Array
    gyroscopic: Array
    bearing: Array
    mesh: Array
    centripetal: Array

    def stiffness(self, carrier_speed: float = 0.0) -> Array:
        """`K_b + K_m - Omega^2 K_Omega` at carrier speed `Omega`, rad/s."""
        return self.bearing + self.mesh - carrier_speed**2 * self.centripetal


class PlanetaryStage(eqx.Module):
    """A simple epicyclic stage: a sun and a ring joined by `N` planets on a carrier, SI.

    **Arguments:**

    - `carrier`, `ring`, `sun`: `StageMember`s.
    - `planets`: a `StageMember` whose fields have shape `(N,)` (one value per planet; a scalar
      field is broadcast by `planetary_stage`).
    - `planet_angles`: the planets' angles, rad, `(N,)`.
    - `sun_mesh_stiffness`, `ring_mesh_stiffness`: the mean stiffness of each sun-planet and
      ring-planet mesh, N/m, `(N,)`.
    - `sun_pressure_angle`, `ring_pressure_angle`: the working pressure angles, rad.
    """

    carrier: StageMember
    ring: StageMember
    sun: StageMember
    planets: StageMember
    planet_angles: Float[Array, " planet"] = eqx.field(converter=_array)
    sun_mesh_stiffness: Float[Array, " planet"] = eqx.field(converter=_array)
    ring_mesh_stiffness: Float[Array, " planet"] = eqx.field(converter=_array)
    sun_pressure_angle: Scalar = eqx.field(converter=_array)
    ring_pressure_angle: Scalar = eqx.field(converter=_array)

    def __check_init__(self):
        n = jnp.shape(self.planet_angles)
        if len(n) != 1 or n[0] < 1:
            raise ValueError(f"planet_angles must have shape (N,), N >= 1, got shape {n}")
        for name in ("mass", "inertia", "radius", "bearing_stiffness"):
            if jnp.shape(getattr(self.planets, name)) != n:
                raise ValueError(
                    f"planets.{name} must have shape {n} (one value a planet), got shape "
                    f"{jnp.shape(getattr(self.planets, name))}"
                )
        for name in ("sun_mesh_stiffness", "ring_mesh_stiffness"):
            if jnp.shape(getattr(self, name)) != n:
                raise ValueError(
                    f"{name} must have shape {n}, got shape {jnp.shape(getattr(self, name))}"
                )
        for name in (
            "sun_mesh_stiffness",
            "ring_mesh_stiffness",
            "sun_pressure_angle",
            "ring_pressure_angle",
        ):
            if _is_concrete(getattr(self, name)):
                STAGE[name].check(getattr(self, name))
        if _is_concrete(self.planet_angles):
            planet_gaps(self.planet_angles)

    @property
    def n_planets(self) -> int:
        return int(jnp.shape(self.planet_angles)[0])

    @property
    def n_dofs(self) -> int:
        return DOFS_PER_MEMBER * (len(CENTRAL) + self.n_planets)

    def central(self, name: str) -> StageMember:
        return getattr(self, name)

    def planet_dof(self, planet: int) -> int:
        """The index of planet `planet`'s first coordinate (`zeta`)."""
        return DOFS_PER_MEMBER * (len(CENTRAL) + planet)

    def dof_names(self) -> tuple[str, ...]:
        central = tuple(f"{c}_{a}" for c in ("c", "r", "s") for a in ("x", "y", "u"))
        planets = tuple(
            f"p{n + 1}_{a}" for n in range(self.n_planets) for a in ("zeta", "eta", "u")
        )
        return central + planets

    def bearings(self) -> tuple:
        """The supports of the central members and the planets' pins."""
        return (
            *(Support(j) for j in range(len(CENTRAL))),
            *(PlanetBearing(p) for p in range(self.n_planets)),
        )

    def meshes(self) -> tuple[GearMesh, ...]:
        """The sun-planet meshes, then the ring-planet meshes."""
        n = range(self.n_planets)
        return (*(GearMesh("sun", p) for p in n), *(GearMesh("ring", p) for p in n))

    def matrices(self) -> PlanetaryMatrices:
        """The assembled matrices (`PlanetaryMatrices`); one compiled program per planet
        count."""
        return _assemble(self)

    def _assembled(self) -> PlanetaryMatrices:
        planets = self.planets.masses().T.reshape(-1)  # (m, m, I / r^2) planet by planet
        masses = jnp.concatenate([*(self.central(c).masses() for c in CENTRAL), planets])

        def assembled(elements):
            springs = [e.springs(self) for e in elements]
            k = jnp.concatenate([s.k for s in springs])
            rows = jnp.concatenate([s.rows for s in springs])
            return (rows.T * k[None, :]) @ rows

        bearing, mesh = assembled(self.bearings()), assembled(self.meshes())
        translation = jnp.tile(jnp.asarray([1.0, 1.0, 0.0], dtype=masses.dtype), len(masses) // 3)
        spin = jnp.asarray([[0.0, -2.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 0.0]], masses.dtype)
        gyroscopic = jnp.kron(jnp.eye(len(masses) // 3, dtype=masses.dtype), spin)
        gyroscopic = gyroscopic * masses[:, None]
        return PlanetaryMatrices(
            mass=jnp.diag(masses),
            gyroscopic=gyroscopic,
            bearing=bearing,
            mesh=mesh,
            centripetal=jnp.diag(masses * translation),
        )


@eqx.filter_jit
def _assemble(stage: PlanetaryStage) -> PlanetaryMatrices:
    return stage._assembled()


def planetary_stage(
    *,
    carrier: StageMember,
    ring: StageMember,
    sun: StageMember,
    planet: StageMember,
    sun_mesh_stiffness,
    ring_mesh_stiffness,
    sun_pressure_angle=None,
    ring_pressure_angle=None,
    planets: int | None = None,
    planet_angles=None,
    geometry: EpicyclicGeometry | None = None,
) -> PlanetaryStage:
    """Build a `PlanetaryStage` with identical planets.

    **Arguments:** the members (`planet` with scalar fields, copied to every planet); the
    mesh stiffnesses (N/m, scalar or `(N,)`); either `geometry` (an `EpicyclicGeometry`,
    which gives the planet angles and the working pressure angles) or the pressure angles
    (rad) with `planets` (equally spaced) or `planet_angles` (rad). With `geometry`, the
    members' radii are its base radii and the carrier radius.
    """
    if geometry is not None:
        if planets is not None or planet_angles is not None:
            raise ValueError("planets / planet_angles: give them through geometry, not both")
        planet_angles = geometry.planet_angles
        radii = {**geometry.base_radii(), "carrier": geometry.carrier_radius()}
        carrier, ring, sun, planet = (
            eqx.tree_at(lambda m: m.radius, member, radii[name])
            for name, member in (
                ("carrier", carrier),
                ("ring", ring),
                ("sun", sun),
                ("planet", planet),
            )
        )
        alpha_sp, alpha_rp = geometry.working_pressure_angles()
        sun_pressure_angle = alpha_sp if sun_pressure_angle is None else sun_pressure_angle
        ring_pressure_angle = alpha_rp if ring_pressure_angle is None else ring_pressure_angle
    elif planet_angles is None:
        if planets is None:
            raise ValueError("planets: give the number of planets, planet_angles or geometry")
        STAGE["planets"].check(planets)
        planet_angles = equally_spaced(planets)
    if sun_pressure_angle is None or ring_pressure_angle is None:
        raise ValueError("sun_pressure_angle / ring_pressure_angle: give both, or geometry")
    angles = jnp.asarray(planet_angles, dtype=jnp.result_type(float))
    n = angles.shape
    each = lambda x: jnp.broadcast_to(jnp.asarray(x, dtype=angles.dtype), n)  # noqa: E731
    planets_member = StageMember(
        mass=each(planet.mass),
        inertia=each(planet.inertia),
        radius=each(planet.radius),
        bearing_stiffness=each(planet.bearing_stiffness),
        torsional_stiffness=each(0.0),
    )
    return PlanetaryStage(
        carrier=carrier,
        ring=ring,
        sun=sun,
        planets=planets_member,
        planet_angles=angles,
        sun_mesh_stiffness=each(sun_mesh_stiffness),
        ring_mesh_stiffness=each(ring_mesh_stiffness),
        sun_pressure_angle=sun_pressure_angle,
        ring_pressure_angle=ring_pressure_angle,
    )


# --- modes ---


KINDS = ("rotational", "translational", "planet", "mixed")


class PlanetaryModes(eqx.Module):
    """The undamped modes of a planetary stage, ascending in frequency.

    **Fields:**

    - `frequencies`: Hz, `(mode,)`.
    - `shapes`: mass-normalised mode shapes, columns over `PlanetaryStage.dof_names()`,
      `(dof, mode)`.
    - `kinds`: each mode's kind (`KINDS`): `"rotational"` (the central members only
      turn), `"translational"` (they only translate), `"planet"` (they are still) or
      `"mixed"` (none of these, as with unequal planet spacing).
    - `multiplicities`: how many modes share each mode's frequency (to 1e-7 relative).
    """

    frequencies: Float[Array, " mode"]
    shapes: Float[Array, "dof mode"]
    kinds: tuple[str, ...] = eqx.field(static=True)
    multiplicities: tuple[int, ...] = eqx.field(static=True)

    def of_kind(self, kind: str) -> np.ndarray:
        """The distinct frequencies (Hz) of the modes of `kind`, each once."""
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        f = np.asarray(self.frequencies)
        out, seen = [], -1
        for j, (k, m) in enumerate(zip(self.kinds, self.multiplicities, strict=True)):
            if k == kind and j > seen:
                out.append(f[j])
                seen = j + m - 1
        return np.asarray(out)


def _groups(frequencies: np.ndarray, tolerance: float) -> list[range]:
    groups, start = [], 0
    scale = max(float(frequencies.max()), 1.0)
    for j in range(1, len(frequencies) + 1):
        if j == len(frequencies) or (
            frequencies[j] - frequencies[start] > tolerance * max(frequencies[j], 1e-6 * scale)
        ):
            groups.append(range(start, j))
            start = j
    return groups


def _kind(shapes: np.ndarray, mass: np.ndarray, tolerance: float) -> str:
    """The kind of the modes spanned by `shapes` (columns), from the central members' share
    of their kinetic energy (`mass` the diagonal mass)."""
    energy = (shapes**2 * mass[:, None]).sum(axis=1)
    total = energy.sum()
    central = energy[: 3 * len(CENTRAL)].reshape(len(CENTRAL), 3)
    moves = central[:, :2].sum() / total > tolerance
    turns = central[:, 2].sum() / total > tolerance
    if not moves and not turns:
        return "planet"
    if not moves:
        return "rotational"
    if not turns:
        return "translational"
    return "mixed"


@eqx.filter_jit
def _undamped_modes(stage: PlanetaryStage):
    """Frequencies (Hz), mass-normalised shapes and the diagonal mass at zero speed."""
    mats = stage.matrices()
    mass = jnp.diag(mats.mass)
    scale = 1 / jnp.sqrt(mass)
    omega2, vectors = jnp.linalg.eigh(mats.stiffness() * scale[:, None] * scale[None, :])
    return jnp.sqrt(jnp.clip(omega2, 0.0)) / (2 * jnp.pi), vectors * scale[:, None], mass


def planetary_modes(
    stage: PlanetaryStage, *, multiplicity_tolerance: float = 1e-7, motion_tolerance=1e-12
) -> PlanetaryModes:
    """The undamped modes of `stage` at zero carrier speed, with their kinds.

    Modes whose frequencies agree to `multiplicity_tolerance` (relative) form one group;
    a group's kind is decided on its whole span (the shapes within a repeated frequency are
    not unique), the central members counting as still when their share of the group's
    kinetic energy is below `motion_tolerance`. A rigid-body mode (a free member) has
    frequency 0.
    """
    frequencies, shapes, mass = _undamped_modes(stage)
    f, phi, m = (np.asarray(a) for a in (frequencies, shapes, mass))
    kinds, multiplicities = [], []
    for group in _groups(f, multiplicity_tolerance):
        kind = _kind(phi[:, group], m, motion_tolerance)
        kinds += [kind] * len(group)
        multiplicities += [len(group)] * len(group)
    return PlanetaryModes(frequencies, shapes, tuple(kinds), tuple(multiplicities))


def gyroscopic_frequencies(stage: PlanetaryStage, carrier_speed: float) -> Array:
    """The natural frequencies (Hz, ascending, `(dof,)`) of `stage` with its carrier turning
    at `carrier_speed` (rad/s): the positive imaginary parts of the eigenvalues of
    `M q'' + Omega G q' + (K - Omega^2 K_Omega) q = 0`, solved in first-order form (each
    frequency once per conjugate pair; a rigid-body motion gives 0). Below the first
    divergence speed all eigenvalues are imaginary; a real part beyond 1e-6 of the largest
    eigenvalue raises `ValueError` naming the speed."""
    mats = stage.matrices()
    n = stage.n_dofs
    minv = 1 / jnp.diag(mats.mass)
    a = jnp.block(
        [
            [jnp.zeros((n, n)), jnp.eye(n)],
            [
                -minv[:, None] * mats.stiffness(carrier_speed),
                -carrier_speed * minv[:, None] * mats.gyroscopic,
            ],
        ]
    )
    eig = np.linalg.eigvals(np.asarray(a))
    # a rigid-body motion (a member free to turn) is a double zero eigenvalue, which the
    # solver splits into a tiny pair: frequency 0, not an instability
    rigid = np.abs(eig) < 1e-6 * np.abs(eig).max()
    if np.abs(eig[~rigid].real).max(initial=0.0) > 1e-6 * np.abs(eig).max():
        free = (
            np.linalg.eigvalsh(np.asarray(mats.stiffness()))[0]
            < 1e-9 * np.abs(np.diag(np.asarray(mats.stiffness()))).max()
        )
        hint = (
            " (a rigid-body motion, a member free to turn, is softened by the centripetal "
            "term at any speed: give the carrier or the sun a torsional support)"
            if free
            else ""
        )
        raise ValueError(
            f"carrier_speed: the stage is unstable (divergence or flutter) at "
            f"{carrier_speed:.6g} rad/s; its eigenvalues have real parts up to "
            f"{np.abs(eig[~rigid].real).max():.6g} 1/s{hint}"
        )
    imag = np.sort(np.where(rigid, 0.0, eig.imag))
    return jnp.asarray(imag[n:] / (2 * np.pi))


# --- the torsional model (Kahraman 1994) ---


def torsional_constraint(stage: PlanetaryStage) -> Array:
    """The matrix `T` (`(dof, 3 + N)`) that maps the torsional coordinates
    `(u_c, u_r, u_s, u_1, ..., u_N)` to the full ones with rigid bearings: no central member
    translates, and each planet's centre moves with the carrier (`eta_n = u_c`,
    `zeta_n = 0`). `T^T M T` and `T^T K T` are Kahraman's (1994) purely torsional model."""
    n = stage.n_planets
    t = np.zeros((stage.n_dofs, 3 + n))
    for j in range(len(CENTRAL)):
        t[3 * j + 2, j] = 1.0
    for p in range(n):
        d = stage.planet_dof(p)
        t[d + 1, 0] = 1.0
        t[d + 2, 3 + p] = 1.0
    return jnp.asarray(t)


# --- statics: load sharing ---


class LoadSharing(NamedTuple):
    """The static mesh forces of each planet, N, `(N,)` each, and the displacement `q`."""

    sun_mesh_forces: Array
    ring_mesh_forces: Array
    displacement: Array


def load_sharing(stage: PlanetaryStage, sun_torque: float, *, position_errors=None) -> LoadSharing:
    """Static mesh forces with `sun_torque` (N m) on the sun, the carrier held against
    turning (it reacts the output torque) and the ring on its supports.

    `position_errors`: each planet pin's tangential position error, m, `(N,)` (positive in
    the running direction): the pin bearing's unstretched length moves by it. Assumes every
    mesh stays in contact (the forces are linear in the load).
    """
    mats = stage.matrices()
    n = stage.n_planets
    errors = jnp.zeros(n) if position_errors is None else jnp.asarray(position_errors)
    if errors.shape != (n,):
        raise ValueError(f"position_errors must have shape ({n},), got shape {errors.shape}")
    load = jnp.zeros(stage.n_dofs).at[8].set(sun_torque / stage.sun.radius)
    for p in range(n):
        k, rows = PlanetBearing(p).springs(stage)
        load = load + rows[1] * k[1] * errors[p]
    keep = jnp.asarray([j for j in range(stage.n_dofs) if j != 2])  # u_c held
    stiffness = mats.stiffness()[keep][:, keep]
    q = jnp.zeros(stage.n_dofs).at[keep].set(jnp.linalg.solve(stiffness, load[keep]))
    forces = jnp.stack([e.springs(stage).k[0] * (e.row(stage) @ q) for e in stage.meshes()])
    return LoadSharing(forces[:n], forces[n:], q)
