"""Slice-pair stiffness: beam integrals, fillet foundation and Hertz against
independent references."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import zhang_pair
from scipy.integrate import quad

import jaxgear as jg


E, NU = 206e9, 0.3


def _tian(alpha_1, alpha_2, upper):
    """Tian's (2004) bending, shear and axial compliances per unit width of the involute
    part of a tooth, from alpha = -alpha_1 (contact) to `upper` (base circle, or the root
    circle when it lies above it), by adaptive quadrature."""

    def h(a):
        return math.sin(a) + (alpha_2 - a) * math.cos(a)

    def bend(a):
        m = 1 + math.cos(alpha_1) * ((alpha_2 - a) * math.sin(a) - math.cos(a))
        return 3 * m**2 * (alpha_2 - a) * math.cos(a) / (2 * E * h(a) ** 3)

    def shear(a):
        c = 1.2 * (1 + NU) * (alpha_2 - a) * math.cos(a) * math.cos(alpha_1) ** 2
        return c / (E * h(a))

    def axial(a):
        return (alpha_2 - a) * math.cos(a) * math.sin(alpha_1) ** 2 / (2 * E * h(a))

    opts = dict(epsabs=0, epsrel=1e-13, limit=200)
    return [quad(f, -alpha_1, upper, **opts)[0] for f in (bend, shear, axial)]


def _straight_closed_form(alpha_1, alpha_2, r_b, length):
    """Closed-form compliances per unit width of a constant-thickness part of length
    `length` (m) below the base circle, half thickness h_b = r_b sin(alpha_2)."""
    c, s = math.cos(alpha_1), math.sin(alpha_1)
    d = r_b * (c + (alpha_1 + alpha_2) * s - math.cos(alpha_2))
    h_c = r_b * ((alpha_1 + alpha_2) * c - s)
    h_b = r_b * math.sin(alpha_2)
    a0 = d * c - h_c * s  # moment arm at the base point
    bend = 1.5 / (E * h_b**3) * ((a0 + length * c) ** 3 - a0**3) / (3 * c)
    shear = 1.2 * (1 + NU) * c**2 * length / (E * h_b)
    axial = s**2 * length / (2 * E * h_b)
    return np.array([bend, shear, axial]), a0


def _fillet_quadrature(alpha_1, alpha_2, r_b, straight, rho):
    """Compliances of the circular fillet, half thickness h_b + rho - sqrt(rho^2 - t^2),
    by adaptive quadrature in t (the paper's coordinate)."""
    c, s = math.cos(alpha_1), math.sin(alpha_1)
    _, a0 = _straight_closed_form(alpha_1, alpha_2, r_b, 0.0)
    h_b = r_b * math.sin(alpha_2)

    def h(t):
        return h_b + rho - math.sqrt(rho**2 - t**2)

    opts = dict(epsabs=0, epsrel=1e-13, limit=200)
    bend = quad(lambda t: 1.5 * (a0 + (straight + t) * c) ** 2 / (E * h(t) ** 3), 0, rho, **opts)
    thin = quad(lambda t: 1 / h(t), 0, rho, **opts)[0]
    return np.array([bend[0], 1.2 * (1 + NU) * c**2 * thin / E, s**2 * thin / (2 * E)])


def _parts(pair, roll):
    s = jg.slice_stiffness(pair, jnp.asarray(roll), quadrature=jg.StiffnessQuadrature(n_profile=64))
    return np.stack([1 / np.asarray(s.bending), 1 / np.asarray(s.shear), 1 / np.asarray(s.axial)])


@pytest.mark.parametrize("where", [0.05, 0.5, 0.95])
@pytest.mark.parametrize("fillet", [0.0, 0.38])
def test_beam_terms_against_closed_forms(where, fillet):
    """r_b > r_f (pinion) and r_b < r_f (gear) against Tian's integrals plus the closed
    form of the straight part and the quadrature of the fillet: 1e-10 relative."""
    pair = zhang_pair(**{"pinion.fillet_radius_coefficient": fillet})
    geo = pair.geometry()
    start, end = float(geo.path_start), float(geo.path_end)
    roll = start + where * (end - start)
    got = _parts(pair, roll)

    g1 = jax.tree_util.tree_map(float, geo.pinion)
    alpha_1 = roll / g1.base_radius - g1.base_half_angle
    expected = np.array(_tian(alpha_1, g1.base_half_angle, g1.base_half_angle))
    below = g1.base_radius - g1.root_radius
    rho = min(fillet * 1.6e-3, below)
    straight, _ = _straight_closed_form(alpha_1, g1.base_half_angle, g1.base_radius, below - rho)
    expected += straight
    if rho > 0:
        expected += _fillet_quadrature(
            alpha_1, g1.base_half_angle, g1.base_radius, below - rho, rho
        )
    np.testing.assert_allclose(got[:, 0], expected, rtol=1e-10)

    g2 = jax.tree_util.tree_map(float, geo.gear)
    line = float(geo.centre_distance) * math.sin(float(geo.transverse_pressure_angle))
    alpha_1 = (line - roll) / g2.base_radius - g2.base_half_angle
    alpha_f = math.acos(g2.base_radius / g2.root_radius)
    upper = g2.base_half_angle - math.tan(alpha_f)
    expected = np.array(_tian(alpha_1, g2.base_half_angle, upper))
    np.testing.assert_allclose(got[:, 1], expected, rtol=1e-10)


def test_coincident_circles_join_both_cases():
    """Moving the root circle across the base circle changes the compliance continuously
    (the two cases of the improved method meet at r_b = r_f)."""
    pair = zhang_pair(**{"pinion.fillet_radius_coefficient": 0.0})
    geo = pair.geometry()
    m_n = 1.6e-3
    crossing = (float(geo.pinion.pitch_radius) - float(geo.pinion.base_radius)) / m_n
    roll = float(geo.path_start + geo.path_end) / 2

    def compliance(dedendum):
        p = zhang_pair(
            **{"pinion.fillet_radius_coefficient": 0.0, "pinion.dedendum_coefficient": dedendum}
        )
        return float(1 / jg.slice_stiffness(p, roll).total)

    below, above = compliance(crossing + 1e-7), compliance(crossing - 1e-7)
    assert below == pytest.approx(above, rel=1e-6)
    assert compliance(crossing + 0.1) > compliance(crossing) > compliance(crossing - 0.05)


def test_hertz_and_foundation_against_formulae():
    """Hertz: pi E / (4 (1 - nu^2)). Foundation: Sainsot et al. (2004), evaluated here
    from the paper's formula with theta_f, u_f and S_f computed by hand."""
    pair = zhang_pair()
    geo = jax.tree_util.tree_map(float, pair.geometry())
    assert float(jg.hertz_stiffness(pair)) == pytest.approx(math.pi * E / (4 * (1 - NU**2)))

    coefficients = {
        "L": (-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045),
        "M": (60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086),
        "P": (-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236),
        "Q": (-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904),
    }
    roll = geo.path_start + 0.3 * (geo.path_end - geo.path_start)
    got = 1 / np.asarray(jg.slice_stiffness(pair, roll).foundation)
    line = geo.centre_distance * math.sin(geo.transverse_pressure_angle)
    for i, (g, bore, roll_on) in enumerate(
        ((geo.pinion, 9e-3, roll), (geo.gear, 20e-3, line - roll))
    ):
        alpha_1 = roll_on / g.base_radius - g.base_half_angle
        if g.base_radius > g.root_radius:  # fillet of radius rho_f widens the root
            half_width = g.base_radius * math.sin(g.base_half_angle) + 0.38 * 1.6e-3
        else:  # involute meets the root circle
            alpha_f = math.acos(g.base_radius / g.root_radius)
            inv_f = math.tan(alpha_f) - alpha_f
            half_width = g.root_radius * math.sin(g.base_half_angle - inv_f)
        theta_f = math.asin(half_width / g.root_radius)
        h = g.root_radius / bore
        X = {
            k: A / theta_f**2 + B * h**2 + C * h / theta_f + D / theta_f + Ek * h + F
            for k, (A, B, C, D, Ek, F) in coefficients.items()
        }
        u_f = g.base_radius / math.cos(alpha_1) - g.root_radius
        ratio = u_f / (2 * g.root_radius * theta_f)
        bracket = (
            X["L"] * ratio**2 + X["M"] * ratio + X["P"] * (1 + X["Q"] * math.tan(alpha_1) ** 2)
        )
        assert got[i] == pytest.approx(math.cos(alpha_1) ** 2 / E * bracket, rel=1e-12)


def test_slice_stiffness_is_series_sum_of_parts():
    pair = zhang_pair()
    geo = pair.geometry()
    roll = jnp.linspace(geo.path_start, geo.path_end, 7)
    s = jg.slice_stiffness(pair, roll)
    compliance = 1 / s.hertz + sum(
        jnp.sum(1 / p, -1) for p in (s.bending, s.shear, s.axial, s.foundation)
    )
    np.testing.assert_allclose(s.total, 1 / compliance, rtol=1e-14)
    assert s.total.shape == roll.shape and s.bending.shape == (7, 2)
    # the fillet foundation is the largest compliance of these short teeth at every contact
    # point (both gears' shares summed; measured 4.2-5.7e-11 m/N against at most 2.2e-11
    # for the shear, 1.8e-11 for the bending, 5.6e-12 for the Hertzian contact)
    foundation = np.asarray(jnp.sum(1 / s.foundation, -1))
    for part in (s.bending, s.shear, s.axial):
        assert np.all(foundation > np.asarray(jnp.sum(1 / part, -1)))
    assert np.all(foundation > np.asarray(1 / s.hertz))


# --- the fit range of the fillet-foundation term ---


def test_foundation_parameters_by_hand():
    """theta_f = asin(h_f / r_f) (the pinion's root half width h_b + rho_f, the gear's the
    involute's at the root circle) and h_fi = r_f / r_int, as the foundation term uses them."""
    pair = zhang_pair()
    geo = pair.geometry()
    p, g = geo.pinion, geo.gear
    half = float(p.base_radius) * math.sin(float(p.base_half_angle)) + 0.38 * 1.6e-3
    alpha_f = math.acos(float(g.base_radius) / float(g.root_radius))
    half_gear = float(g.root_radius) * math.sin(
        float(g.base_half_angle) - (math.tan(alpha_f) - alpha_f)
    )
    got = jg.foundation_parameters(pair)
    np.testing.assert_allclose(
        got.theta_f,
        [math.asin(half / float(p.root_radius)), math.asin(half_gear / float(g.root_radius))],
        rtol=1e-12,
    )
    np.testing.assert_allclose(
        got.root_bore_ratio, [float(p.root_radius) / 9e-3, float(g.root_radius) / 20e-3]
    )
    # docs/mesh_stiffness.md: the pinion lies outside the fit's theta_f range, the gear inside
    np.testing.assert_allclose(got.theta_f, [0.13324, 0.035501], atol=1e-5)


def test_foundation_fit_range_warns_once_naming_the_gear_and_value(capsys):
    import warnings

    from jaxgear._cli._app import input_errors

    pair = zhang_pair()
    with pytest.warns(UserWarning) as record:
        jg.check_foundation_fit(pair)
    assert len(record) == 1
    message = str(record[0].message)
    assert message.startswith("pinion theta_f = 0.1332 rad lies outside 0.01 to 0.12 rad")
    assert "Sainsot" in message and "gear theta_f" not in message
    assert "root_bore_ratio" not in message  # 1.81 and 2.74, inside 1.4 to 7
    # the command line shows it as one line
    input_errors(lambda: jg.check_foundation_fit(pair))()
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning: pinion theta_f = 0.1332 rad")
    # silent inside the fit and under tracing, where it only returns the parameters
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        inside = zhang_pair(**{"pinion.teeth": 40})
        assert 0.01 < float(jg.check_foundation_fit(inside).theta_f[0]) < 0.12
        traced = jax.jit(jg.check_foundation_fit)(pair)
        np.testing.assert_allclose(traced.theta_f, jg.foundation_parameters(pair).theta_f)
    # a thin pinion body: the root/bore ratio too, in the same single warning
    with pytest.warns(UserWarning) as record:
        jg.check_foundation_fit(zhang_pair(**{"pinion.bore_radius": 12e-3}))
    assert len(record) == 1
    assert "pinion theta_f = 0.1332 rad" in str(record[0].message)
    assert "pinion root_bore_ratio = 1.36 lies outside 1.4 to 7" in str(record[0].message)


def test_foundation_fit_range_of_a_batched_pair_warns_once():
    import equinox as eqx

    pair = zhang_pair()
    angles = jnp.radians(jnp.array([15.0, 23.5, 30.0]))
    batched = eqx.tree_at(lambda p: p.helix_angle, pair, angles)
    with pytest.warns(UserWarning) as record:
        params = jg.check_foundation_fit(batched)
    assert params.theta_f.shape == (3, 2) and len(record) == 1
    assert "pinion theta_f = 0.13" in str(record[0].message) and " to 0.1" in str(record[0].message)
