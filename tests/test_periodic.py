"""Periodic orbits by shooting and their Floquet multipliers: a forced linear oscillator
(exact orbit and multipliers), the forced Duffing oscillator (its period doubling) and the
preset at 3000 rpm against a long simulation."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import traced_functions

import jaxgear as jg
from jaxgear._config._dynamics_config import dynamics_from_config
from jaxgear._solve._periodic import (
    STABILITY_LABELS,
    floquet_multipliers,
    periodic_orbit,
    periodic_response,
    stability_code,
)
from jaxgear._solve._simulate import simulate


class ForcedOscillator(eqx.Module):
    omega: jax.Array  # natural frequency, rad/s
    zeta: jax.Array
    force: jax.Array  # per unit mass
    drive: jax.Array  # forcing frequency, rad/s

    def __call__(self, t, u, args):
        x, v = u[0], u[1]
        a = (
            -(self.omega**2) * x
            - 2 * self.zeta * self.omega * v
            + self.force * jnp.cos(self.drive * t)
        )
        return jnp.stack([v, a])


class Duffing(eqx.Module):
    """x'' + delta x' - x + x^3 = gamma cos(w t) (the two-well Duffing oscillator)."""

    gamma: jax.Array
    delta: float = 0.3
    drive: float = 1.2

    def __call__(self, t, u, args):
        x, v = u[0], u[1]
        return jnp.stack([v, -self.delta * v + x - x**3 + self.gamma * jnp.cos(self.drive * t)])


def _oscillator(omega=1.3, zeta=0.05, force=0.7, drive=0.9):
    return ForcedOscillator(*(jnp.asarray(v) for v in (omega, zeta, force, drive)))


def test_linear_oscillator_orbit_and_multipliers_are_exact():
    vf = _oscillator()
    omega, zeta, force, drive = 1.3, 0.05, 0.7, 0.9
    period = 2 * np.pi / drive
    orbit = periodic_orbit(vf, jnp.zeros(2), period=period, t0=0.4)
    amplitude = force / (omega**2 - drive**2 + 2j * zeta * omega * drive)
    phasor = amplitude * np.exp(1j * drive * 0.4)
    np.testing.assert_allclose(orbit.state, [phasor.real, (1j * drive * phasor).real], rtol=1e-9)
    lam = -zeta * omega + 1j * omega * np.sqrt(1 - zeta**2)
    exact = np.exp(np.array([lam, np.conj(lam)]) * period)
    mu = np.asarray(orbit.multipliers)
    np.testing.assert_allclose(np.sort_complex(mu), np.sort_complex(exact), rtol=1e-9)
    assert bool(orbit.successful) and orbit.stability == "stable"
    assert int(orbit.num_steps) <= 3  # linear map: Newton converges in one step


def test_linear_oscillator_orbit_gradient_by_implicit_function_theorem():
    drive = 0.9
    period = 2 * np.pi / drive

    def x0(omega):
        vf = eqx.tree_at(lambda v: v.omega, _oscillator(), omega)
        return periodic_orbit(vf, jnp.zeros(2), period=period).state[0]

    def exact(omega):
        return (0.7 / (omega**2 - drive**2 + 2j * 0.05 * omega * drive)).real

    got = jax.jacfwd(x0)(jnp.asarray(1.3))
    np.testing.assert_allclose(got, jax.jacfwd(exact)(1.3), rtol=1e-7)


def test_stability_labels_of_synthetic_multipliers():
    cases = {
        (0.5 + 0.1j, 0.2 + 0j): "stable",
        (-1.2 + 0j, 0.3 + 0j): "period-doubling",
        (1.1 + 0j, 0.3 + 0j): "fold",
        (0.8 + 0.8j, 0.8 - 0.8j): "torus",
    }
    for mu, label in cases.items():
        assert STABILITY_LABELS[int(stability_code(jnp.asarray(mu)))] == label
    m = jnp.asarray([[0.0, 1.0], [-0.5, 0.1]])
    np.testing.assert_allclose(np.prod(floquet_multipliers(m)).real, 0.5, rtol=1e-12)


@pytest.fixture(scope="module")
def duffing_branch():
    """The period-1 orbit of the Duffing oscillator followed in gamma by continuation."""
    period = 2 * np.pi / 1.2
    solve = jax.jit(lambda g, u: periodic_orbit(Duffing(g), u, period=period))
    u = jnp.asarray([1.0, 0.0])
    branch = {}
    for gamma in (0.20, 0.23, 0.25, 0.26, 0.27, 0.28):
        orbit = solve(jnp.asarray(gamma), u)
        u = orbit.state
        branch[gamma] = orbit
    return solve, branch


def test_duffing_multipliers_obey_liouville(duffing_branch):
    # det M = exp(trace(J) T) = exp(-delta T) exactly for this system.
    _, branch = duffing_branch
    period = 2 * np.pi / 1.2
    for orbit in branch.values():
        np.testing.assert_allclose(
            np.prod(np.asarray(orbit.multipliers)).real, np.exp(-0.3 * period), rtol=1e-8
        )


def test_duffing_period_doubling(duffing_branch):
    solve, branch = duffing_branch
    labels = {g: o.stability for g, o in branch.items()}
    assert all(labels[g] == "stable" for g in (0.20, 0.23, 0.25, 0.26))
    assert labels[0.27] == labels[0.28] == "period-doubling"
    # The multiplier that leaves the unit circle is real and negative, and passes -1.
    mu = {g: np.asarray(o.multipliers)[0] for g, o in branch.items()}
    assert abs(mu[0.26].imag) < 1e-9 and -1 < mu[0.26].real < -0.8
    assert abs(mu[0.27].imag) < 1e-9 and mu[0.27].real < -1
    # Bisection for the crossing: the literature's gamma ~ 0.265 (Holmes 1979 parameters).
    lo, hi, u = 0.26, 0.27, branch[0.26].state
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        orbit = solve(jnp.asarray(mid), u)
        lo, hi = (mid, hi) if float(orbit.multipliers[0].real) > -1 else (lo, mid)
    assert 0.262 < lo < 0.268
    # Past it, the period-1 orbit seen as a period-2 orbit has the squared multipliers,
    # and a stable period-2 orbit with two distinct Poincare points attracts the motion.
    period = 2 * np.pi / 1.2
    unstable = branch[0.28]
    duffing = Duffing(jnp.asarray(0.28))
    twice = periodic_orbit(duffing, unstable.state, period=period, n_periods=2)
    np.testing.assert_allclose(twice.multipliers, unstable.multipliers**2, rtol=1e-7)
    controller = diffrax.PIDController(rtol=1e-10, atol=1e-12)
    settled = diffrax.diffeqsolve(
        diffrax.ODETerm(duffing),
        diffrax.Dopri8(),
        0.0,
        60 * period,
        period / 64,
        unstable.state + jnp.asarray([0.01, 0.0]),
        stepsize_controller=controller,
        max_steps=100_000,
    ).ys[-1]
    two = periodic_orbit(duffing, settled, period=period, n_periods=2)
    assert bool(two.successful) and two.stability == "stable"
    other = periodic_orbit(duffing, two.state, period=2 * period).state
    np.testing.assert_allclose(other, two.state, atol=1e-8)
    half = diffrax.diffeqsolve(
        diffrax.ODETerm(duffing),
        diffrax.Dopri8(),
        0.0,
        period,
        period / 64,
        two.state,
        stepsize_controller=controller,
    ).ys[-1]
    assert float(jnp.max(jnp.abs(half - two.state))) > 0.05
    # And the period-2 orbit's multiplier product is exp(-delta 2T).
    np.testing.assert_allclose(
        np.prod(np.asarray(two.multipliers)).real, np.exp(-0.3 * 2 * period), rtol=1e-8
    )


@pytest.fixture(scope="module")
def preset_3000():
    model = dynamics_from_config(jg.load_config("zhang2025_v0"))
    return eqx.tree_at(lambda m: m.speed, model, jnp.asarray(3000.0))


def test_preset_orbit_equals_long_simulation_poincare_point(preset_3000):
    response = periodic_response(preset_3000, transient_periods=0)  # from static equilibrium
    assert bool(response.successful) and response.orbit.stability == "stable"
    long_run = simulate(preset_3000, transient_periods=800, kept_periods=1, samples_per_period=1)
    point = np.asarray(long_run.poincare_ys[0])
    state = np.asarray(response.state)
    # Displacements to 1e-13 m (orbit amplitude ~1e-7 m), velocities to 1e-9 m/s (2e-8 of the
    # largest, the accuracy of an 800-period run at rtol 1e-8).
    np.testing.assert_allclose(state[:5], point[:5], rtol=0, atol=1e-13)
    np.testing.assert_allclose(state[5:], point[5:], rtol=0, atol=1e-9)
    # The orbit is a fixed point of the period map: the sampled orbit closes.
    np.testing.assert_allclose(response.ys[0], state, rtol=0, atol=1e-14)
    # Multipliers inside the unit circle, the slowest as in the Lyapunov test (~0.93).
    radius = float(response.orbit.spectral_radius)
    assert 0.85 < radius < 0.99
    # The shooting is one program: another speed's orbit traces neither it nor its Newton.
    other = eqx.tree_at(lambda m: m.speed, preset_3000, jnp.asarray(3100.0))
    with traced_functions() as traced:
        again = periodic_response(other, transient_periods=0)
    assert not {"_periodic_orbit", "root_find"} & set(traced), traced
    assert bool(again.successful)
