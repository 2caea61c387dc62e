"""The epicyclic stage: its modes against the published tables and the analytic structure
of Lin and Parker (1999), the gyroscopic case of Cooley and Parker (2012), Kahraman's (1994)
torsional model in closed form, the kinematics against Willis's relation, the statics of load
sharing against hand calculations, and the assembly and phasing rules.

Independent references, each written here without the library's element assembly:
- published natural frequencies (Lin and Parker 1999, Table 2; Cooley and Parker 2012,
  Table 2 at zero carrier speed), to 1 %;
- a single planet's 3-DOF problem against held central members (the planet modes);
- Kahraman's torsional model written out by hand, its frequencies in closed form;
- the rigid-body motion of the assembled stiffness against the tooth counts;
- force balance (a floating sun shares the load of three planets equally) and a series-spring
  hand calculation of load sharing with a planet position error;
- the phasing rules against the direct sum of the phased mesh forces."""

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize
from helpers import assert_refused, stage_member
from typer.testing import CliRunner

from jaxgear._cli._app import app
from jaxgear.planetary import (
    EpicyclicGeometry,
    StageMember,
    equally_spaced,
    gyroscopic_frequencies,
    load_planetary_config,
    load_sharing,
    planetary_from_config,
    planetary_modes,
    planetary_stage,
    torsional_constraint,
)


def lin_parker(planets: int):
    return planetary_from_config(
        load_planetary_config("lin_parker_1999", overrides=[f"planets={planets}"])
    )


# Lin and Parker (1999), Table 2, Hz: rotational (single, the first the rigid-body mode),
# translational (double), planet modes (multiplicity N - 3).
LIN_PARKER_TABLE = {
    3: (
        (0.0, 1475.7, 1930.3, 2658.3, 7462.8, 11775.3),
        (743.2, 1102.4, 1896.0, 2276.4, 6986.3, 9647.9),
        (),
    ),
    4: (
        (0.0, 1536.6, 1970.6, 2625.7, 7773.6, 13071.1),
        (727.0, 1091.0, 1892.8, 2342.5, 7189.9, 10437.6),
        (1808.2, 5963.8, 6981.7),
    ),
    5: (
        (0.0, 1567.4, 2006.1, 2614.8, 8065.4, 14253.1),
        (710.0, 1072.0, 1888.1, 2425.3, 7382.4, 11172.3),
        (1808.2, 5963.8, 6981.7),
    ),
}


@pytest.mark.claim(
    "a planetary stage's natural frequencies and mode kinds",
    reference="Lin and Parker (1999), Table 2, for 3, 4 and 5 planets",
    tolerance="1 %",
)
@pytest.mark.parametrize("planets", [3, 4, 5])
def test_lin_parker_modes_match_the_published_table(planets):
    m = planetary_modes(lin_parker(planets))
    rotational, translational, planet = LIN_PARKER_TABLE[planets]
    np.testing.assert_allclose(m.of_kind("rotational")[1:], rotational[1:], rtol=0.01)
    assert m.of_kind("rotational")[0] < 1e-3  # the rigid-body mode (sun and carrier free)
    np.testing.assert_allclose(m.of_kind("translational"), translational, rtol=0.01)
    np.testing.assert_allclose(m.of_kind("planet"), planet, rtol=0.01)
    assert "mixed" not in m.kinds


@pytest.mark.parametrize("planets", [3, 4, 5])
def test_mode_kinds_have_the_lin_parker_multiplicities(planets):
    m = planetary_modes(lin_parker(planets))
    count = {k: m.kinds.count(k) for k in ("rotational", "translational", "planet")}
    assert count == {"rotational": 6, "translational": 12, "planet": 3 * (planets - 3)}
    for kind, multiplicity in zip(m.kinds, m.multiplicities, strict=True):
        assert multiplicity == {"rotational": 1, "translational": 2, "planet": planets - 3}[kind]


def _single_planet(stage, carrier_speed=0.0):
    """One planet against held central members, written from Lin and Parker's mesh
    deflections: bearing `k_p` on (zeta, eta); sun mesh `(-sin a_s, -cos a_s, 1)`, ring mesh
    `(sin a_r, -cos a_r, -1)` on (zeta, eta, u); Hz, with the gyroscopic terms at speed."""
    p = stage.planets
    k_p, m, j = (float(np.asarray(x)[0]) for x in (p.bearing_stiffness, p.mass, p.inertia))
    j = j / float(np.asarray(p.radius)[0]) ** 2
    a_s, a_r = float(stage.sun_pressure_angle), float(stage.ring_pressure_angle)
    v_s = np.array([-np.sin(a_s), -np.cos(a_s), 1.0])
    v_r = np.array([np.sin(a_r), -np.cos(a_r), -1.0])
    k = np.diag([k_p, k_p, 0.0])
    k = k + float(stage.sun_mesh_stiffness[0]) * np.outer(v_s, v_s)
    k = k + float(stage.ring_mesh_stiffness[0]) * np.outer(v_r, v_r)
    k = k - carrier_speed**2 * np.diag([m, m, 0.0])
    mass = np.diag([m, m, j])
    g = carrier_speed * 2 * m * np.array([[0, -1, 0], [1, 0, 0], [0, 0, 0.0]])
    a = np.block(
        [[np.zeros((3, 3)), np.eye(3)], [-np.linalg.solve(mass, k), -np.linalg.solve(mass, g)]]
    )
    lam = np.linalg.eigvals(a)
    return np.sort(lam.imag[lam.imag > 0]) / (2 * np.pi)


def test_planet_modes_are_one_planet_against_still_central_members():
    four, five = planetary_modes(lin_parker(4)), planetary_modes(lin_parker(5))
    # the planet-mode frequencies do not depend on N, and are a single planet's
    np.testing.assert_allclose(four.of_kind("planet"), five.of_kind("planet"), rtol=1e-10)
    np.testing.assert_allclose(five.of_kind("planet"), _single_planet(lin_parker(5)), rtol=1e-10)
    # in planet modes the central members do not move (mass-normalised shapes)
    shapes = np.asarray(five.shapes)
    planet = [j for j, k in enumerate(five.kinds) if k == "planet"]
    assert np.abs(shapes[:9, planet]).max() < 1e-9 * np.abs(shapes[:, planet]).max()
    # rotational modes: no central translation; translational: no central rotation
    rotational = [j for j, k in enumerate(five.kinds) if k == "rotational"]
    translational = [j for j, k in enumerate(five.kinds) if k == "translational"]
    central_x = [0, 1, 3, 4, 6, 7]
    assert np.abs(shapes[np.ix_(central_x, rotational)]).max() < 1e-9
    assert np.abs(shapes[np.ix_([2, 5, 8], translational)]).max() < 1e-9


def test_unequal_spacing_mixes_the_kinds():
    angles = np.radians([0.0, 80.0, 200.0, 290.0])
    stage = lin_parker(4)
    stage = planetary_stage(
        carrier=stage.carrier,
        ring=stage.ring,
        sun=stage.sun,
        planet=StageMember(
            mass=0.66,
            inertia=float(stage.planets.inertia[0]),
            radius=0.05015,
            bearing_stiffness=1e8,
        ),
        sun_mesh_stiffness=5e8,
        ring_mesh_stiffness=5e8,
        sun_pressure_angle=stage.sun_pressure_angle,
        ring_pressure_angle=stage.ring_pressure_angle,
        planet_angles=angles,
    )
    m = planetary_modes(stage)
    assert "mixed" in m.kinds
    assert m.kinds.count("translational") == 0  # no double frequencies are left


def _cooley_parker(planets):
    """Cooley and Parker (2012), Table 1: masses, I/r^2 (kg), supports and torsional
    supports (N/m at the radius), mesh stiffness 1e8 N/m, 20 deg; the radii only turn I/r^2
    into I."""
    return planetary_stage(
        carrier=stage_member(12.0, 6.80, 5e7, 1e8),
        ring=stage_member(7.64, 8.09, 1e8, 1e8),
        sun=stage_member(3.00, 1.75, 2e7, 2e7),
        planet=stage_member(1.86, 1.25, 1e7, 0.0),
        sun_mesh_stiffness=1e8,
        ring_mesh_stiffness=1e8,
        sun_pressure_angle=np.radians(20.0),
        ring_pressure_angle=np.radians(20.0),
        planets=planets,
    )


# Cooley and Parker (2012), Table 2 at zero carrier speed, frequencies over sqrt(k_p / m_p)
# with k_p = 1e7 N/m and m_p = 1.86 kg.
COOLEY_PARKER_TABLE = {
    3: (
        (0.9296, 1.090, 1.358, 1.931, 5.566, 7.741),
        (0.7432, 1.018, 1.265, 1.487, 4.976, 6.282),
        (),
    ),
    4: (
        (0.9077, 1.046, 1.317, 2.013, 5.809, 8.383),
        (0.7199, 1.001, 1.317, 1.481, 5.153, 6.488),
        (0.9617, 4.320, 5.672),
    ),
    5: (
        (0.8802, 1.019, 1.281, 2.090, 6.030, 8.986),
        (0.6992, 0.9863, 1.344, 1.496, 5.317, 6.693),
        (0.9617, 4.320, 5.672),
    ),
}


@pytest.mark.claim(
    "the gyroscopic planetary model at zero carrier speed",
    reference="Cooley and Parker (2012), Table 2, for 3, 4 and 5 planets",
    tolerance="1 %",
)
@pytest.mark.parametrize("planets", [3, 4, 5])
def test_cooley_parker_gyroscopic_model_at_rest_matches_the_published_table(planets):
    stage = _cooley_parker(planets)
    scale = np.sqrt(1e7 / 1.86) / (2 * np.pi)
    f = np.asarray(gyroscopic_frequencies(stage, 0.0)) / scale
    rotational, translational, planet = COOLEY_PARKER_TABLE[planets]
    expected = np.sort(
        np.r_[rotational, np.repeat(translational, 2), np.repeat(planet, planets - 3)]
    )
    np.testing.assert_allclose(f, expected, rtol=0.01)
    # and the first-order gyroscopic solver agrees with the symmetric one at rest
    m = planetary_modes(stage)
    np.testing.assert_allclose(gyroscopic_frequencies(stage, 0.0), m.frequencies, rtol=1e-9)


def test_carrier_speed_splits_translational_pairs_and_keeps_planet_modes():
    stage = _cooley_parker(5)
    omega = 300.0  # rad/s
    f = np.asarray(gyroscopic_frequencies(stage, omega))
    at_rest = planetary_modes(stage)
    # the planet modes: a single planet's gyroscopic problem, still doubled (N - 3 = 2)
    for expected in _single_planet(stage, omega):
        assert np.sum(np.abs(f - expected) < 1e-9 * expected) == 2
    # the lowest translational pair splits about its frequency at rest
    pair = at_rest.of_kind("translational")[0]
    near = f[np.abs(f - pair) < 0.2 * pair]
    assert len(near) == 2 and near[1] - near[0] > 1e-3 * pair


def test_gyroscopic_divergence_is_refused_with_the_speed():
    stage = _cooley_parker(3)
    with pytest.raises(ValueError, match="carrier_speed: the stage is unstable"):
        gyroscopic_frequencies(stage, 3000.0)


def test_kahraman_torsional_model_in_closed_form():
    """Kahraman (1994), ring held, sun and carrier free: one rigid-body mode, the planet
    frequency `(k_s + k_r) / m_p` repeated N - 1 times, and a pair from a quadratic."""
    planets = 4
    stage = lin_parker(planets)
    keep = [0, 2, *range(3, 3 + planets)]  # u_c, u_s, u_1..u_N: the ring's u_r held
    mats = stage.matrices()
    t = np.asarray(torsional_constraint(stage))[:, keep]
    m_t = t.T @ np.asarray(mats.mass) @ t
    k_t = t.T @ np.asarray(mats.stiffness()) @ t
    f = np.sqrt(np.clip(scipy.linalg.eigh(k_t, m_t, eigvals_only=True), 0, None))
    # by hand: equivalent masses, and the stretches of each planet's two meshes
    r = {n: float(getattr(stage, n).radius) for n in ("carrier", "sun")}
    m_p, m_pu = 0.66, float(stage.planets.inertia[0] / stage.planets.radius[0] ** 2)
    m_c = float(stage.carrier.inertia) / r["carrier"] ** 2 + planets * m_p
    m_s = float(stage.sun.inertia) / r["sun"] ** 2
    k_s, k_r = 5e8, 5e8
    c_s = c_r = np.cos(np.radians(24.6))
    planet_mode = np.sqrt((k_s + k_r) / m_pu)
    # in-phase motion (u_c, u_s, u_p): K = N (k_s a a^T + k_r b b^T), a = (-c_s, 1, 1),
    # b = (-c_r, 0, -1); M = diag(m_c, m_s, N m_pu); its non-zero pair solves
    # lambda^2 - tr lambda + s2 = 0 with tr and s2 the invariants of M^-1 K.
    a, b = np.array([-c_s, 1.0, 1.0]), np.array([-c_r, 0.0, -1.0])
    k3 = planets * (k_s * np.outer(a, a) + k_r * np.outer(b, b))
    minv_k = k3 / np.array([m_c, m_s, planets * m_pu])[:, None]
    tr = np.trace(minv_k)
    s2 = 0.5 * (tr**2 - np.trace(minv_k @ minv_k))
    pair = np.sqrt([(tr - np.sqrt(tr**2 - 4 * s2)) / 2, (tr + np.sqrt(tr**2 - 4 * s2)) / 2])
    expected = np.sort(np.r_[0.0, pair, np.full(planets - 1, planet_mode)])
    assert f[0] < 1e-6 * f[-1]
    np.testing.assert_allclose(f[1:], expected[1:], rtol=1e-10)


# --- geometry, kinematics, statics ---


def _shifted_geometry(planets=3):
    """A profile-shifted set with z_r != z_s + 2 z_p (17 + 2 x 19 = 55, ring 57): the ring's
    shift that meets the sun mesh's centre distance is found here with SciPy."""
    z_s, z_p, z_r, m, alpha = 17, 19, 57, 2e-3, np.radians(20.0)
    x_s, x_p = 0.3, 0.4

    def inv(a):
        return np.tan(a) - a

    def working(value):
        return scipy.optimize.brentq(lambda a: inv(a) - value, 1e-3, 1.2)

    a_sp = (
        m
        * (z_s + z_p)
        * np.cos(alpha)
        / (2 * np.cos(working(inv(alpha) + 2 * np.tan(alpha) * (x_s + x_p) / (z_s + z_p))))
    )

    def mismatch(x_r):
        a_rp = working(inv(alpha) + 2 * np.tan(alpha) * (x_r - x_p) / (z_r - z_p))
        return m * (z_r - z_p) * np.cos(alpha) / (2 * np.cos(a_rp)) - a_sp

    x_r = scipy.optimize.brentq(mismatch, x_p - 0.6, 0.9, xtol=1e-14)
    angles = 2 * np.pi * np.round(np.arange(planets) * (z_s + z_r) / planets) / (z_s + z_r)
    return EpicyclicGeometry(z_s, z_p, z_r, m, alpha, angles, x_s, x_p, x_r), a_sp


def _geometric_stage(geometry):
    def member(m):
        return StageMember(mass=m, inertia=m * 1e-3, radius=1.0, bearing_stiffness=1e8)

    return planetary_stage(
        carrier=member(2.0),
        ring=member(1.5),
        sun=member(0.5),
        planet=member(0.3),
        sun_mesh_stiffness=4e8,
        ring_mesh_stiffness=4e8,
        geometry=geometry,
    )


def test_shifted_geometry_meets_one_carrier_radius():
    geometry, a_sp = _shifted_geometry()
    np.testing.assert_allclose(geometry.centre_distances(), [a_sp, a_sp], rtol=1e-12)


@pytest.mark.parametrize("held", ["ring", "carrier", "sun"])
def test_rigid_body_motion_of_the_stiffness_is_willis_relation(held):
    """With one central member held, the assembled stiffness has one rigid-body motion: its
    speed ratios are the kinematics of the tooth counts."""
    geometry, _ = _shifted_geometry()
    stage = _geometric_stage(geometry)
    k = np.asarray(stage.matrices().stiffness())
    held_dof = 3 * ("carrier", "ring", "sun").index(held) + 2
    free = [j for j in range(k.shape[0]) if j != held_dof]
    values, vectors = np.linalg.eigh(k[np.ix_(free, free)])
    assert values[0] < 1e-9 * values[1]
    q = np.zeros(k.shape[0])
    q[free] = vectors[:, 0]
    turn = {
        n: q[3 * j + 2] / float(getattr(stage, n).radius)
        for j, n in enumerate(("carrier", "ring", "sun"))
    }
    planet = q[3 * 3 + 2] / float(stage.planets.radius[0])
    driving = "sun" if held != "sun" else "ring"
    speeds = geometry.speeds(held=held, driving=driving, speed=1.0)
    scale = turn[driving]
    for name in ("carrier", "ring", "sun"):
        assert turn[name] / scale == pytest.approx(speeds[name], abs=1e-6)
    assert planet / scale == pytest.approx(speeds["planet"], rel=1e-6)
    # Willis in closed form, for each held member
    z_s, z_r = 17, 57
    closed = {
        "ring": 1 + z_r / z_s,  # sun driving, carrier driven
        "carrier": -z_r / z_s,  # sun driving, ring driven
        "sun": (z_s + z_r) / z_r,  # ring driving, carrier driven
    }
    assert geometry.ratio(held, driving) == pytest.approx(closed[held], rel=1e-12)


def test_mesh_phases_of_an_assemblable_set_agree_and_follow_the_tooth_counts():
    geometry, _ = _shifted_geometry(3)
    gamma_s, gamma_r = (np.asarray(g) for g in geometry.mesh_phases())
    np.testing.assert_allclose(np.mod(gamma_s - gamma_r + 0.5, 1.0) - 0.5, 0.0, atol=1e-12)
    # z_s + z_r = 74 is not a multiple of 3: the planets sit at 360 x {0, 25, 49} / 74 deg
    # (the nearest assemblable angles), and planet n's sun mesh lags by z_s psi_n / 360
    np.testing.assert_allclose(gamma_s, np.mod(17 * np.array([0, 25, 49]) / 74, 1.0), atol=1e-12)


def _phased_force_sums(z_s, planets, harmonic):
    """The harmonic's net torque and net force on the sun from equally spaced planets,
    summed directly: each mesh force `cos(2 pi l (t - gamma_n))` along its line."""
    # unshifted, z_r = z_s + 2 z_p, with the first planet count that assembles
    z_p = next(z for z in range(18, 40) if (2 * (z_s + z)) % planets == 0)
    z_r = z_s + 2 * z_p
    geometry = EpicyclicGeometry(z_s, z_p, z_r, 1e-3, np.radians(20), equally_spaced(planets))
    gamma = np.asarray(geometry.mesh_phases()[0])
    psi = equally_spaced(planets)
    torque = np.abs(np.sum(np.exp(2j * np.pi * harmonic * gamma)))
    force = max(
        np.abs(np.sum(np.exp(2j * np.pi * s * harmonic * gamma) * np.exp(1j * psi)))
        for s in (1, -1)
    )
    return torque / planets, force / planets


@pytest.mark.parametrize(
    ("z_s", "planets", "harmonic", "excites"),
    [
        (30, 3, 1, "rotational"),  # in phase: l z_s / N an integer
        (31, 3, 1, "translational"),  # sequential: (l z_s - 1) / N an integer
        (29, 3, 1, "translational"),  # (l z_s + 1) / N an integer
        (23, 5, 1, "planet"),  # counter-phase for N = 5: neither
        (27, 5, 1, "planet"),
        (27, 5, 2, "translational"),  # 2 x 27 = 54, 55 / 5
    ],
)
def test_phasing_rules_against_the_direct_sum_of_mesh_forces(z_s, planets, harmonic, excites):
    """Parker and Lin (2004), J. Mech. Des. 126, 365: with equally spaced planets, harmonic
    `l` of the mesh forces gives a net torque only if `l z_s / N` is an integer (it excites
    rotational modes), a net force only if `(l z_s +- 1) / N` is (translational modes), and
    neither otherwise (planet modes only)."""
    torque, force = _phased_force_sums(z_s, planets, harmonic)
    assert (torque > 1 - 1e-9, force > 1 - 1e-9) == (
        excites == "rotational",
        excites == "translational",
    )
    assert torque < 1e-9 or torque > 1 - 1e-9
    assert force < 1e-9 or force > 1 - 1e-9


def test_equal_spacing_shares_the_load_equally_and_balances_the_torque():
    stage = lin_parker(4)
    torque = 200.0
    share = load_sharing(stage, torque)
    sun, ring = np.asarray(share.sun_mesh_forces), np.asarray(share.ring_mesh_forces)
    np.testing.assert_allclose(sun, sun[0], rtol=1e-10)
    np.testing.assert_allclose(ring, sun, rtol=1e-10)  # each planet's torque balance
    assert sun.sum() * float(stage.sun.radius) == pytest.approx(torque, rel=1e-10)


def test_position_error_sharing_matches_a_hand_calculation():
    """Rigid bearings: each planet is the sun and ring meshes in series; a pin error `e_n`
    (tangential) shortens its path by `e_n (cos a_s + cos a_r)`, so with sun rotation `u`:
    `F_n = k (u - e_n (cos a_s + cos a_r))`, `k = k_s k_r / (k_s + k_r)`, `sum F_n = T / r_s`."""
    stage = lin_parker(4)
    stiff = 1e15
    stage = planetary_stage(
        carrier=StageMember(mass=5.43, inertia=0.049, radius=0.0884, bearing_stiffness=stiff),
        ring=StageMember(
            mass=2.35,
            inertia=0.057,
            radius=0.1375,
            bearing_stiffness=stiff,
            torsional_stiffness=stiff,
        ),
        sun=StageMember(mass=0.4, inertia=5.8e-4, radius=0.0387, bearing_stiffness=stiff),
        planet=StageMember(mass=0.66, inertia=1.5e-3, radius=0.05015, bearing_stiffness=stiff),
        sun_mesh_stiffness=5e8,
        ring_mesh_stiffness=4e8,
        sun_pressure_angle=stage.sun_pressure_angle,
        ring_pressure_angle=stage.ring_pressure_angle,
        planets=4,
    )
    errors = np.array([20e-6, 0.0, -5e-6, 0.0])
    torque = 300.0
    share = load_sharing(stage, torque, position_errors=errors)
    k = 5e8 * 4e8 / 9e8
    c = 2 * np.cos(float(stage.sun_pressure_angle))
    u = (torque / 0.0387 + k * c * errors.sum()) / (4 * k)
    expected = k * (u - c * errors)
    np.testing.assert_allclose(share.sun_mesh_forces, expected, rtol=1e-5)
    assert np.ptp(expected) > 0.3 * expected.mean()  # the error matters


def test_a_floating_sun_shares_three_planets_load_equally_despite_an_error():
    """Force balance: a sun on no bearing can only be in equilibrium under three mesh forces
    120 deg apart when they are equal, whatever the planets' position errors."""
    stage = lin_parker(3)
    floating = planetary_stage(
        carrier=stage.carrier,
        ring=stage.ring,
        sun=StageMember(mass=0.4, inertia=5.8e-4, radius=0.0387, bearing_stiffness=0.0),
        planet=StageMember(mass=0.66, inertia=1.5e-3, radius=0.05015, bearing_stiffness=1e8),
        sun_mesh_stiffness=5e8,
        ring_mesh_stiffness=5e8,
        sun_pressure_angle=stage.sun_pressure_angle,
        ring_pressure_angle=stage.ring_pressure_angle,
        planets=3,
    )
    errors = np.array([30e-6, 0.0, 0.0])
    forces = np.asarray(load_sharing(floating, 100.0, position_errors=errors).sun_mesh_forces)
    np.testing.assert_allclose(forces, forces.mean(), rtol=1e-8)
    fixed = np.asarray(load_sharing(stage, 100.0, position_errors=errors).sun_mesh_forces)
    assert np.ptp(fixed) > 0.05 * fixed.mean()  # a sun on its bearing does not


# --- bad input ---


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (
            lambda: EpicyclicGeometry(17, 19, 55, 2e-3, np.radians(20), equally_spaced(5)),
            "cannot be assembled",
        ),
        (
            lambda: EpicyclicGeometry(16, 19, 56, 2e-3, np.radians(20), [0.0, 0.0]),
            "two planets at one angle",
        ),
        (
            lambda: EpicyclicGeometry(
                16, 19, 56, 2e-3, np.radians(20), equally_spaced(3), ring_shift=0.5
            ),
            "ring_shift: the sun mesh needs a centre distance",
        ),
        (
            lambda: EpicyclicGeometry(10, 25, 60, 2e-3, np.radians(20), equally_spaced(10)),
            "overlap",
        ),
        (
            lambda: EpicyclicGeometry(16, 19, 30, 2e-3, np.radians(20), equally_spaced(3)),
            "ring_teeth must exceed",
        ),
        (lambda: lin_parker(0), "planets must be >= 1"),
    ],
)
def test_bad_stages_are_refused_naming_the_field(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_modes_command_lists_the_kinds_and_refuses_bad_input(tmp_path):
    runner = CliRunner()
    result = runner.invoke(
        app, ["modes", "--preset", "lin_parker_1999", "--set", "planets=3", "--json"]
    )
    assert result.exit_code == 0, result.output
    import json

    data = json.loads(result.output)
    assert data["kinds"].count("translational") == 12 and "planet" not in data["kinds"]
    np.testing.assert_allclose(sorted(set(np.round(data["frequencies"], 1)))[1], 743.2, rtol=1e-3)
    out = tmp_path / "modes.png"
    result = runner.invoke(app, ["modes", "--preset", "lin_parker_1999", "--out", str(out)])
    assert result.exit_code == 0 and out.stat().st_size > 10_000
    assert_refused(
        runner.invoke(app, ["modes", "--preset", "lin_parker_1999", "--set", "sun.mas=1"]),
        "sun.mas",
    )
    assert_refused(
        runner.invoke(app, ["modes", "--preset", "lin_parker_1999", "--set", "planets=0"]),
        "planets",
    )
