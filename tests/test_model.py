import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _dynamics_reference import hand_stiffness, numpy_model_like, preset_config, preset_pair

import jaxgear as jg
from jaxgear._config._dynamics_config import dynamics_from_config
from jaxgear._dynamics._helical_pair import (
    MAX_PITCH_LINE_SPEED,
    HelicalPairDynamics,
    contact_gate,
    dead_zone,
)


def _model(**kw):
    params = dict(speed=10000.0, torque=20.0, backlash=1e-5, error_amplitude=1e-5)
    params.update(kw)
    return HelicalPairDynamics(preset_pair(), hand_stiffness(), **params)


def test_dead_zone_exact_and_smooth():
    b = 1e-5
    delta = jnp.array([-3e-5, -1e-5, -2e-6, 0.0, 4e-6, 1e-5, 2.5e-5])
    exact = dead_zone(delta, b)
    np.testing.assert_allclose(exact, [-2e-5, 0, 0, 0, 0, 0, 1.5e-5], atol=1e-20)
    for eps in (1e-6, 1e-7, 1e-8):
        smooth = dead_zone(delta, b, eps)
        assert np.max(np.abs(smooth - exact)) <= eps * np.log(2) * (1 + 1e-12)
    # b = 0: the smoothed function is the identity, exactly linear
    np.testing.assert_allclose(dead_zone(delta, 0.0, 1e-7), delta, rtol=1e-12, atol=1e-22)
    # the gate is the slope of the dead zone
    slope = jax.vmap(jax.grad(lambda d: dead_zone(d, b, 1e-6)))(delta)
    np.testing.assert_allclose(slope, contact_gate(delta, b, 1e-6), rtol=1e-10)
    assert np.all(np.isfinite(jax.vmap(jax.grad(lambda d: dead_zone(d, b)))(delta)))


def test_smooth_dead_zone_is_the_softplus_difference():
    """The vectorised form (two exponentials, one series logarithm) against the softplus
    statement, in value, slope and curvature, at the edges `delta = +-b` and for `b = 0`."""

    def reference(d, b, eps):
        return eps * (jax.nn.softplus((d - b) / eps) - jax.nn.softplus((-d - b) / eps))

    eps = 1e-7
    for b in (0.0, 1e-5, 5e-5):
        d = jnp.concatenate([jnp.linspace(-3e-5 - b, 3e-5 + b, 20001), jnp.array([b, -b, 0.0])])
        np.testing.assert_allclose(dead_zone(d, b, eps), reference(d, b, eps), rtol=0, atol=1e-20)
        for order in (1, 2):
            ours, ref = (lambda x, f=f, b=b: f(x, b, eps) for f in (dead_zone, reference))
            for _ in range(order):
                ours, ref = jax.grad(ours), jax.grad(ref)
            scale = 1.0 if order == 1 else 1 / eps
            np.testing.assert_allclose(
                jax.vmap(ours)(d), jax.vmap(ref)(d), rtol=0, atol=1e-13 * scale
            )


@pytest.mark.parametrize("dead", ["smooth", "exact"])
@pytest.mark.parametrize("damping", ["paper", "contact"])
def test_linearised_is_the_jvp(dead, damping):
    """`NondimensionalSystem.linearised` (written out for the Lyapunov pass) against
    `jax.jvp` of the vector field, in contact, in the gap and near the edges."""
    model = _model(dead_zone=dead, mesh_damping=damping)
    system = model.nondimensional()
    u0 = system.to_nondimensional(model.static_equilibrium())
    rng = np.random.default_rng(3)
    for _ in range(60):
        u = u0 + rng.normal(size=10) * rng.choice([0.01, 3.0, 10.0])
        v = rng.normal(size=10)
        tau = rng.uniform(0, 100)
        f, jv = system.linearised(tau, u, v)
        f_ref, jv_ref = jax.jvp(lambda z, tau=tau: system(tau, z), (u,), (v,))
        np.testing.assert_allclose(f, f_ref, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(jv, jv_ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(jv_ref)))


def test_vector_field_matches_numpy_statement():
    """The nondimensional vector field, mapped back to SI, is the numpy model."""
    cfg = preset_config()
    for kw in (
        {},
        {"dead_zone": "exact", "mesh_damping": "contact"},
        {"error_harmonics": [3e-6, 1e-6], "error_phases": [0.3, 1.1, -0.4], "error_mean": 2e-6},
    ):
        model = _model(**kw)
        ref = numpy_model_like(model, cfg)
        system = model.nondimensional()
        rng = np.random.default_rng(0)
        for t in (0.0, 1.3e-4, 7.7e-4):
            y = (
                model.static_equilibrium()
                + rng.normal(size=10) * np.r_[np.full(5, 2e-5), np.full(5, 0.2)]
            )
            du = system(t * system.time_scale, system.to_nondimensional(y))
            dy_si = np.asarray(du) * np.r_[np.full(5, 1.0), np.full(5, float(system.time_scale))]
            dy_si *= float(system.length_scale) * float(system.time_scale)
            np.testing.assert_allclose(dy_si, ref.rhs(t, np.asarray(y)), rtol=1e-10, atol=1e-6)


def test_static_equilibrium_is_equilibrium():
    for kw in ({"dead_zone": "exact"}, {}, {"error_mean": 3e-6, "torque": -15.0}):
        model = _model(error_amplitude=0.0, **kw)
        model = eqx.tree_at(lambda m: m.stiffness, model, hand_stiffness(cos=(0.0,), sin=(0.0,)))
        system = model.nondimensional()
        du = system(0.0, system.to_nondimensional(model.static_equilibrium()))
        assert np.max(np.abs(du)) < 1e-9


def test_config_builds_model():
    cfg = dict(preset_config(), speed=3000.0)
    model = dynamics_from_config(cfg, stiffness=hand_stiffness())
    assert float(model.speed) == 3000.0
    assert model.bearing_stiffness.shape == (4,)
    with pytest.raises(ValueError, match="bearing_stiffness"):
        HelicalPairDynamics(
            preset_pair(), hand_stiffness(), 1000.0, 10.0, bearing_stiffness=[1.0, 2.0]
        )
    with pytest.raises(ValueError, match="dead_zone"):
        _model(dead_zone="soft")
    with pytest.raises(ValueError, match="error_phases"):
        _model(error_phases=[0.1, 0.2])


def test_value_checks_under_jit():
    """A traced value is not checked when the model is built; `checked` refuses it at run
    time with `eqx.error_if`, naming the field."""
    model = _model()

    @eqx.filter_jit
    def checked_backlash(b):
        return eqx.tree_at(lambda m: m.backlash, model, b).checked().backlash

    assert float(checked_backlash(jnp.asarray(2e-6))) == 2e-6
    with pytest.raises(eqx.EquinoxRuntimeError, match="backlash must be >= 0"):
        jax.block_until_ready(checked_backlash(jnp.asarray(-1e-6)))


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("speed", 0.0, "speed must be > 0 (rpm), got 0"),
        ("speed", -100.0, "speed must be > 0 (rpm), got -100"),
        ("speed", float("nan"), "speed must be finite, got nan"),
        ("speed", float("inf"), "speed must be finite, got inf"),
        ("torque", float("nan"), "torque must be finite"),
        ("backlash", -1e-5, "backlash must be >= 0 (m), got -1e-05"),
        ("mesh_damping_ratio", -0.1, "mesh_damping_ratio must be >= 0, got -0.1"),
        ("bearing_damping_ratio", -0.03, "bearing_damping_ratio must be >= 0"),
        ("bearing_stiffness", [6e8, 6e8, 0.0, 1.5e7], "bearing_stiffness must be > 0 (N/m)"),
        ("smoothing_width", 0.0, "smoothing_width must be > 0 (m), got 0"),
        ("error_amplitude", float("inf"), "error_amplitude must be finite"),
        ("error_harmonics", [1e-6, float("nan")], "error_harmonics must be finite"),
    ],
)
def test_bad_value_raises_value_error_naming_the_field(field, value, message):
    with pytest.raises(ValueError) as raised:
        _model(**{field: value})
    assert str(raised.value) == message or str(raised.value).startswith(message)
    assert _model(**{"speed": 10000.0}).speed == 10000.0  # the good model still builds


def test_exact_dead_zone_does_not_check_the_smoothing_width():
    exact = _model(dead_zone="exact", smoothing_width=0.0)  # a file may give both
    assert isinstance(exact.contact, jg.ExactDeadZone) and exact.smoothing_width is None


def test_options_are_objects_with_their_configuration_names_as_aliases():
    smooth = _model(contact=jg.SmoothDeadZone(2e-7), damping=jg.ContactMeshDamping())
    assert (smooth.dead_zone, float(smooth.smoothing_width), smooth.mesh_damping) == (
        "smooth",
        2e-7,
        "contact",
    )
    alias = _model(dead_zone="smooth", smoothing_width=2e-7, mesh_damping="contact")
    assert float(alias.contact.width) == 2e-7 and type(alias.damping) is type(smooth.damping)
    assert isinstance(_model().damping, jg.ViscousMeshDamping)
    with pytest.raises(ValueError, match="not both"):
        _model(contact=jg.ExactDeadZone(), dead_zone="smooth")
    with pytest.raises(ValueError, match="damping must be ViscousMeshDamping"):
        _model(damping="contact")


def test_mean_stiffness_must_be_positive():
    with pytest.raises(ValueError, match=r"mean mesh stiffness must be > 0 \(N/m\), got -1"):
        HelicalPairDynamics(preset_pair(), hand_stiffness(mean=-1.0), 1000.0, 10.0)


def test_pitch_line_speed_limit():
    """The preset's pinion (pitch radius 18.3 mm) runs at 31 m/s at 16,000 rpm; the limit,
    100 m/s, is reached near 52,000 rpm."""
    model = _model(speed=16000.0)
    radius = 21 * 1.6e-3 / np.cos(np.radians(23.5)) / 2
    assert float(model.pitch_line_speed) == pytest.approx(2 * np.pi * 16000 / 60 * radius)
    assert 30 < float(model.pitch_line_speed) < 32
    limit_rpm = MAX_PITCH_LINE_SPEED / (2 * np.pi * radius) * 60
    assert float(_model(speed=0.999 * limit_rpm).pitch_line_speed) < MAX_PITCH_LINE_SPEED
    with pytest.raises(ValueError, match=r"speed = 1e\+09 rpm: the pitch-line speed 1\.9\d+e\+06"):
        _model(speed=1e9)
    with pytest.raises(ValueError, match="exceeds the 100 m/s"):
        _model(speed=1.001 * limit_rpm)


def test_smoothing_width_not_well_below_backlash_or_deflection_warns():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _model(smoothing_width=1e-7)  # 1/100 of the backlash, 1/17 of the deflection
    with pytest.warns(UserWarning, match="not well below the backlash 5e-07 m"):
        _model(backlash=5e-7, smoothing_width=1e-7)
    with pytest.warns(UserWarning, match="not well below the static mesh deflection"):
        _model(smoothing_width=5e-7)  # the deflection at 20 N m is about 1.7 um
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no backlash and no load: nothing to compare with
        _model(backlash=0.0, torque=0.0, smoothing_width=1e-6)
        _model(dead_zone="exact", backlash=5e-7, smoothing_width=1e-6)
