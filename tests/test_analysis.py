import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from _dynamics_reference import numpy_model_like, preset_config, preset_model

from jaxgear._analysis._response import (
    amplitude_spectrum,
    classify_motion,
    lyapunov_exponent,
    mesh_deflection_and_force,
    phase_portrait,
    poincare_period,
    poincare_section,
    signal_stats,
    summarise,
)
from jaxgear._solve._simulate import simulate


def lorenz(t, y, args):
    sigma, rho, beta = 10.0, 28.0, 8.0 / 3.0
    return jnp.stack([sigma * (y[1] - y[0]), y[0] * (rho - y[2]) - y[1], y[0] * y[1] - beta * y[2]])


def test_lyapunov_lorenz():
    """Lorenz (10, 28, 8/3): largest exponent 0.9056 (Sprott, *Chaos and Time-Series
    Analysis*, 2003). Finite-time estimate over 600 time units, within 0.03."""
    exponent, running = lyapunov_exponent(
        lorenz, jnp.array([1.0, 1.0, 20.0]), period=1.0, n_periods=600, transient_periods=30
    )
    assert abs(float(exponent) - 0.9056) < 0.03, float(exponent)
    assert running.shape == (600,)


def test_lyapunov_linear_damped_oscillator():
    """x'' + 2 zeta w x' + w^2 x = 0: both exponents are -zeta w."""
    zeta, w = 0.05, 1.0

    def field(t, y, args):
        return jnp.stack([y[1], -2 * zeta * w * y[1] - w**2 * y[0]])

    period = 2 * np.pi / (w * np.sqrt(1 - zeta**2))  # damped period: the norm ratio is exact
    exponent, _ = lyapunov_exponent(field, jnp.array([1.0, 0.0]), period=period, n_periods=20)
    np.testing.assert_allclose(float(exponent), -zeta * w, rtol=1e-6)


@pytest.fixture(scope="module")
def response_3000():
    model = eqx.tree_at(lambda m: m.speed, preset_model(), jnp.asarray(3000.0))
    return simulate(model)


def test_period_one_at_3000_rpm(response_3000):
    motion = classify_motion(response_3000, lyapunov=None)
    assert motion.kind == "period" and motion.period == 1
    summary = summarise(response_3000)
    assert summary.motion.label == "period-1"
    assert summary.motion.lyapunov < 0  # an attracting orbit
    record = summary.as_dict()
    assert set(record) == {
        "motion",
        "period",
        "lyapunov",
        "dte_rms",
        "dte_peak_to_peak",
        "dte_max_abs",
        "mesh_force_rms",
        "mesh_force_peak_to_peak",
        "mesh_force_max_abs",
        "drive_flank_fraction",
        "apart_fraction",
        "back_flank_fraction",
    }
    # the shares of time on each flank, counted by hand from the mesh deflection
    b = float(response_3000.model.backlash)
    delta = np.asarray(mesh_deflection_and_force(response_3000)[0])
    assert record["back_flank_fraction"] == np.mean(delta < -b)
    assert record["apart_fraction"] == pytest.approx(np.mean(np.abs(delta) <= b), abs=1e-15)
    assert record["drive_flank_fraction"] + record["apart_fraction"] + record[
        "back_flank_fraction"
    ] == pytest.approx(1.0, abs=1e-15)
    # the vibration figures are of the fluctuation; the largest absolute value carries the
    # backlash and static offsets
    delta, force = (np.asarray(x) for x in mesh_deflection_and_force(response_3000))
    for name, x in (("dte", delta), ("mesh_force", force)):
        assert record[f"{name}_rms"] == pytest.approx(np.std(x), rel=1e-12)
        assert record[f"{name}_peak_to_peak"] == pytest.approx(np.ptp(x), rel=1e-12)
        assert record[f"{name}_max_abs"] == pytest.approx(np.max(np.abs(x)), rel=1e-12)
    assert 0 < record["dte_rms"] < record["dte_peak_to_peak"] / 2
    assert record["dte_max_abs"] > float(response_3000.model.backlash) > record["dte_peak_to_peak"]


def test_spectrum_of_period_one_motion_is_on_mesh_orders(response_3000):
    spectrum = amplitude_spectrum(response_3000, "y1")
    order = np.asarray(spectrum.order)
    amplitude = np.asarray(spectrum.amplitude)
    np.testing.assert_allclose(order[200], 1.0)  # 200 kept periods: bin 200 is the mesh order
    np.testing.assert_allclose(spectrum.frequency[200], 3000 * 21 / 60)
    off = np.abs(order - np.round(order)) > 1e-9
    assert amplitude[off].max() < 1e-4 * amplitude.max()
    # a sinusoid of amplitude A shows A on its bin
    ts = response_3000.ts
    wave = 2e-6 * jnp.sin(2 * jnp.pi * 3 * ts / response_3000.mesh_period + 0.4)
    np.testing.assert_allclose(
        amplitude_spectrum(response_3000, wave).amplitude[600], 2e-6, rtol=1e-9
    )


def test_mesh_deflection_and_force_match_numpy_statement(response_3000):
    ref = numpy_model_like(response_3000.model, preset_config())
    delta, force = mesh_deflection_and_force(response_3000)
    for i in (0, 17, 333, 6400):
        d, f = ref.force(float(response_3000.ts[i]), np.asarray(response_3000.ys[i]))
        np.testing.assert_allclose([delta[i], force[i]], [d, f], rtol=1e-9)
    stats = signal_stats(force)
    np.testing.assert_allclose(stats.mean, np.mean(force), rtol=1e-12)
    # mean mesh force balances the torque: T1 / (r_b1 cos(beta_b))
    static = float(response_3000.model.static_load()[4] / response_3000.model.mesh_direction()[0])
    np.testing.assert_allclose(stats.mean, static, rtol=1e-2)
    x, v = phase_portrait(response_3000)
    px, pv = poincare_section(response_3000)
    assert x.shape == v.shape == (200 * 32 + 1,) and px.shape == pv.shape == (200,)


def test_poincare_period_on_synthetic_samples(response_3000):
    for n in (1, 2, 3, 7):
        k = np.arange(200)
        pattern = np.sin(2 * np.pi * (k % n) / n + 0.3)[:, None] * np.ones(10)
        fake = eqx.tree_at(lambda r: r.poincare_ys, response_3000, jnp.asarray(pattern * 1e-7))
        fake = eqx.tree_at(
            lambda r: r.ys, fake, jnp.asarray(np.linspace(-1e-7, 1e-7, 6401)[:, None] * np.ones(10))
        )
        assert int(poincare_period(fake)) == n
    noisy = eqx.tree_at(
        lambda r: r.poincare_ys,
        fake,
        jnp.asarray(np.random.default_rng(1).normal(size=(200, 10)) * 1e-7),
    )
    assert int(poincare_period(noisy)) == 0


def test_lyapunov_of_period_one_orbit_is_its_floquet_exponent(response_3000):
    """A stable period-1 orbit: the largest Lyapunov exponent (variational equations over
    the kept window) equals the largest Floquet exponent log|mu_1| / T of the orbit found
    independently by Newton shooting, and is near minus the decay rate of the slowest
    linear mode (gear bearing). The estimate is the least-squares slope of the log-growth;
    the plain average is biased by 10 % here (exponents 82 and 96 1/s lie close)."""
    from jaxgear._analysis._response import largest_lyapunov_exponent
    from jaxgear._dynamics._modal import modes
    from jaxgear._solve._periodic import periodic_orbit

    model = response_3000.model
    system = model.nondimensional()
    period = model.mesh_period * system.time_scale
    guess = system.to_nondimensional(response_3000.poincare_ys[-1])
    t0 = response_3000.poincare_ts[-1] * system.time_scale
    orbit = periodic_orbit(system, guess, period=period, t0=t0)
    assert bool(orbit.successful) and float(orbit.spectral_radius) < 1
    floquet = float(jnp.log(orbit.spectral_radius) / model.mesh_period)
    exponent, _ = largest_lyapunov_exponent(response_3000)
    np.testing.assert_allclose(float(exponent), floquet, rtol=0.02)
    m = modes(model)
    slowest = -float(m.damping_ratios[0] * 2 * np.pi * m.frequencies[0])
    np.testing.assert_allclose(float(exponent), slowest, rtol=0.02)
