import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _dynamics_reference import hand_stiffness, numpy_model_like, preset_config, preset_pair

from jaxgear._dynamics_config import dynamics_from_config
from jaxgear._model import HelicalPairDynamics, contact_gate, dead_zone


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
    model = _model(backlash=-1e-6)
    with pytest.raises(Exception, match="backlash"):
        jax.jit(lambda m: m.checked().backlash)(model).block_until_ready()
