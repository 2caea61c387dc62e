"""Properties over wide inputs (hypothesis, a fixed seed and no example database, so every
run tries the same examples): the geometry of spur and helical pairs with profile shifts
against its closed forms, the mean mesh stiffness against SciPy quadrature of the slice
stiffness along the path, and the dead zone (odd, its exact limit, its smoothing bound, its
derivatives in the deflection and the backlash against central differences)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.optimize
from helpers import mean_stiffness_by_quadrature
from hypothesis import HealthCheck, assume, given, settings, strategies as st

import jaxgear as jg
from jaxgear._dynamics._helical_pair import contact_gate, dead_zone


PROPERTY = settings(
    derandomize=True,
    database=None,
    deadline=None,
    max_examples=40,
    suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow],
)


@st.composite
def pairs(draw):
    """A spur or helical pair: 14-60 pinion teeth, ratio 1-4, modules 1-6 mm, pressure
    angles 15-25 deg, helix 0 or 5-35 deg, profile shifts -0.4 to 0.7 on either gear (most
    with x1 + x2 != 0), bores at 40 % of the root radius. Sets that ISO 53's rack cannot
    cut or mesh (undercut, pointed tips, interference, contact ratio below 1) are refused
    by the model and skipped."""
    z1 = draw(st.integers(14, 60))
    z2 = draw(st.integers(z1, 4 * z1))
    m_n = draw(st.sampled_from([1e-3, 1.5e-3, 2e-3, 3e-3, 4e-3, 6e-3]))
    alpha_n = math.radians(draw(st.floats(15.0, 25.0)))
    beta = math.radians(draw(st.one_of(st.just(0.0), st.floats(5.0, 35.0))))
    x1, x2 = draw(st.floats(-0.4, 0.7)), draw(st.floats(-0.4, 0.7))
    b = draw(st.floats(5.0, 60.0)) * 1e-3
    m_t = m_n / math.cos(beta)
    bores = [0.4 * (z * m_t / 2 - (1.25 - x) * m_n) for z, x in ((z1, x1), (z2, x2))]
    try:
        pair = jg.GearPair(
            jg.Gear(z1, bores[0], profile_shift=x1),
            jg.Gear(z2, bores[1], profile_shift=x2),
            m_n,
            alpha_n,
            beta,
            b,
        )
    except ValueError:
        assume(False)
    return pair, (z1, z2, m_n, alpha_n, beta, x1, x2, b)


def _involute(a):
    return math.tan(a) - a


@PROPERTY
@given(pairs())
def test_geometry_of_shifted_pairs_against_the_closed_forms(drawn):
    """The ISO 21771 closed forms, written out here: transverse pressure angle, working
    pressure angle from the involute equation (solved by SciPy's brentq), working centre
    distance, tip and root radii, the path of contact, the transverse contact ratio and the
    overlap ratio."""
    pair, (z1, z2, m_n, alpha_n, beta, x1, x2, b) = drawn
    geo = pair.geometry()
    alpha_t = math.atan(math.tan(alpha_n) / math.cos(beta))
    m_t = m_n / math.cos(beta)
    target = _involute(alpha_t) + 2 * math.tan(alpha_n) * (x1 + x2) / (z1 + z2)
    alpha_wt = scipy.optimize.brentq(lambda a: _involute(a) - target, 1e-3, 1.4, xtol=1e-15)
    r1, r2 = z1 * m_t / 2, z2 * m_t / 2
    rb1, rb2 = r1 * math.cos(alpha_t), r2 * math.cos(alpha_t)
    ra1, ra2 = r1 + (1 + x1) * m_n, r2 + (1 + x2) * m_n
    a_w = (rb1 + rb2) / math.cos(alpha_wt)
    start = a_w * math.sin(alpha_wt) - math.sqrt(ra2**2 - rb2**2)
    end = math.sqrt(ra1**2 - rb1**2)
    p_bt = math.pi * m_t * math.cos(alpha_t)
    expected = {
        "transverse_pressure_angle": alpha_t,
        "working_pressure_angle": alpha_wt,
        "centre_distance": a_w,
        "line_of_action": a_w * math.sin(alpha_wt),
        "path_start": start,
        "path_end": end,
        "contact_ratio": (end - start) / p_bt,
        "overlap_ratio": b * math.sin(beta) / (math.pi * m_n),
        "transverse_base_pitch": p_bt,
    }
    for name, value in expected.items():
        assert float(getattr(geo, name)) == pytest.approx(value, rel=1e-11, abs=1e-15), name
    for gg, r, rb, ra, x in ((geo.pinion, r1, rb1, ra1, x1), (geo.gear, r2, rb2, ra2, x2)):
        assert float(gg.base_radius) == pytest.approx(rb, rel=1e-13)
        assert float(gg.tip_radius) == pytest.approx(ra, rel=1e-13)
        assert float(gg.root_radius) == pytest.approx(r - (1.25 - x) * m_n, rel=1e-13)
    # the shifts that do not cancel spread the gears: a_w - a has the sign of x1 + x2
    assert np.sign(round(a_w - (r1 + r2), 12)) == np.sign(round(x1 + x2, 12))


@PROPERTY
@given(pairs())
def test_mean_mesh_stiffness_is_the_path_integral_of_the_slice_stiffness(drawn):
    """The mean of the TVMS over a mesh period is b / p_bt times the integral of the slice
    stiffness along the active path (every slice runs through the whole path once a base
    pitch), here by SciPy's adaptive quadrature of `slice_stiffness`; jaxgear's mean comes
    from its own quadrature of the compliances (24 path nodes by default), to 1e-6."""
    pair, _ = drawn
    expected = mean_stiffness_by_quadrature(pair, epsrel=1e-10)
    assert float(jg.mean_mesh_stiffness(pair)) == pytest.approx(expected, rel=1e-6)


DEFLECTIONS = st.floats(-50e-6, 50e-6)
BACKLASHES = st.floats(0.0, 30e-6)


@PROPERTY
@given(DEFLECTIONS, BACKLASHES, st.floats(1e-9, 1e-6))
def test_dead_zone_is_odd_and_its_smoothing_is_bounded(delta, b, eps):
    exact = float(dead_zone(delta, b))
    assert float(dead_zone(-delta, b)) == -exact
    # the exact law written out
    assert exact == (delta - b if delta > b else delta + b if delta < -b else 0.0)
    smooth = float(dead_zone(delta, b, eps))
    assert float(dead_zone(-delta, b, eps)) == pytest.approx(-smooth, rel=1e-12, abs=1e-22)
    assert abs(smooth - exact) <= eps * math.log(2) * (1 + 1e-9)
    gate = float(contact_gate(delta, b, eps))
    assert 0.0 <= gate <= 1.0


@PROPERTY
@given(st.floats(-20e-6, 20e-6), BACKLASHES, st.floats(1e-9, 1e-6))
def test_each_dead_zones_deflection_inverts_its_law(s, b, eps):
    """`deflection(s, b)` (the static equilibrium's mesh deflection) is the inverse of the
    dead-zone law: the law at it gives `s` back, exact and smoothed."""
    for option, width in ((jg.ExactDeadZone(), None), (jg.SmoothDeadZone(eps), eps)):
        delta = float(option.deflection(s, b))
        assert float(dead_zone(delta, b, width)) == pytest.approx(s, rel=1e-9, abs=1e-9 * eps)
    assert float(jg.SmoothDeadZone(eps).deflection(0.0, b)) == 0.0  # no force, no deflection


@PROPERTY
@given(DEFLECTIONS, BACKLASHES, st.floats(1e-8, 1e-6))
def test_dead_zone_derivatives_against_central_differences(delta, b, eps):
    """d f / d delta is the contact gate and d f / d b its negative signed part, both
    against central differences of the function itself (the backlash's derivative is what
    a design gradient in the backlash rests on); the exact law away from its kinks."""
    h = 1e-3 * eps
    d_delta, d_b = jax.grad(lambda d, c: dead_zone(d, c, eps), argnums=(0, 1))(delta, b)
    fd_delta = (float(dead_zone(delta + h, b, eps)) - float(dead_zone(delta - h, b, eps))) / (2 * h)
    fd_b = (float(dead_zone(delta, b + h, eps)) - float(dead_zone(delta, b - h, eps))) / (2 * h)
    assert float(d_delta) == pytest.approx(fd_delta, abs=1e-6)
    assert float(d_b) == pytest.approx(fd_b, abs=1e-6)
    assert float(d_delta) == pytest.approx(float(contact_gate(delta, b, eps)), abs=1e-12)
    # the exact law: -sign(delta) in contact, 0 in the gap (away from its kinks, and b > 0:
    # at b = 0 the law is one-sided in b)
    if abs(abs(delta) - b) > 1e-9 and b > 0:
        exact = jax.grad(dead_zone, argnums=1)(delta, b)
        assert float(exact) == (-np.sign(delta) if abs(delta) > b else 0.0)


def test_mesh_force_derivative_in_the_backlash_through_the_model(preset_v0):
    """The pair's mesh force at a state in contact (the static equilibrium, at the start of
    a mesh period: deflection 11.7 um against a half backlash of 10 um), differentiated in
    the model's backlash by `jax.grad`, against central differences of the force itself: the
    derivative every backlash design gradient rests on. In contact it is the negative of the
    mesh stiffness (times the gate)."""
    import equinox as eqx

    y = np.asarray(preset_v0.static_equilibrium())

    def force(b):
        m = eqx.tree_at(lambda m: m.backlash, preset_v0, b)
        s = m.nondimensional()
        _, f = s.mesh(jnp.asarray(0.0), s.to_nondimensional(jnp.asarray(y)))
        return f * s.force_scale

    b = preset_v0.backlash
    h = 1e-9  # m, a hundredth of the smoothing width
    fd = (float(force(b + h)) - float(force(b - h))) / (2 * h)
    grad = float(jax.grad(force)(b))
    assert grad == pytest.approx(fd, rel=1e-5)
    assert grad < 0 and -grad == pytest.approx(float(preset_v0.stiffness.mean), rel=0.5)
