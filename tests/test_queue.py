"""The work-queue Runge-Kutta engine against exact solutions of a forced linear oscillator,
and the sweep's two engines against each other."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from _dynamics_reference import preset_model

from jaxgear import Diffrax, FixedTransient, Horizon, Queue, SettledTransient, sweep
from jaxgear._solve._queue import STATUS_MAX_STEPS, QueueLoop, solve_queue, tableau_of


OMEGA = np.array([0.6, 0.9, 1.3, 2.0, 3.1])  # forcing frequencies (natural frequency 1)
ZETA = np.array([0.05, 0.1, 0.2, 0.3, 0.5])
TABLEAU = tableau_of(diffrax.Dopri8())


def _oscillator(params, tau, y):
    """`x'' + 2 zeta x' + x = cos(omega tau)` on a state-major batch `y (2, lane)`."""
    zeta, omega = params
    x, v = y[0], y[1]
    return jnp.stack([v, jnp.cos(omega * tau) - 2 * zeta * v - x])


def _steady(omega, zeta):
    """Amplitudes of the periodic solution `A cos(omega tau) + B sin(omega tau)`."""
    d = (1 - omega**2) ** 2 + (2 * zeta * omega) ** 2
    return (1 - omega**2) / d, 2 * zeta * omega / d


def _observe(params, tau, y):
    return y, y


def _on_orbit(omega=OMEGA, zeta=ZETA):
    """States `(point, 2)` on the periodic orbit at tau = 0."""
    a, b = _steady(omega, zeta)
    return np.stack([a, b * omega], 1)


def _solve(lanes, *, field=_oscillator, omega=OMEGA, zeta=ZETA, y0=None, periods=None, **kw):
    """`solve_queue` on the oscillators `omega`, `zeta` (defaults: the five of the module,
    from the orbit, 3 + 5 periods, 4 samples a period, rtol 1e-11); `kw` overrides the
    options."""
    options = dict(
        transient=3,
        kept=5,
        samples_per_period=4,
        observe=_observe,
        tableau=TABLEAU,
        rtol=1e-11,
        atol=1e-13,
        max_steps=100_000,
    )
    options.update(kw)
    return solve_queue(
        field,
        (jnp.asarray(zeta), jnp.asarray(omega)),
        jnp.asarray(_on_orbit(omega, zeta) if y0 is None else y0),
        jnp.zeros(omega.size),
        jnp.asarray(2 * np.pi / omega if periods is None else periods),
        lanes=lanes,
        **options,
    )


def test_samples_and_statistics_match_the_exact_periodic_solution():
    r = _solve(lanes=2)  # fewer lanes than points: lanes are refilled from the queue
    assert np.all(np.asarray(r.status) == 0)
    a, b = _steady(OMEGA, ZETA)
    np.testing.assert_allclose(r.samples[:, :, 0], np.repeat(a[:, None], 5, 1), atol=1e-9)
    np.testing.assert_allclose(r.samples[:, :, 1], np.repeat((b * OMEGA)[:, None], 5, 1), atol=1e-9)
    # statistics over the 5 * 4 + 1 samples of the kept window
    period = 2 * np.pi / OMEGA
    taus = (3 + np.arange(21)[None, :] / 4) * period[:, None]
    x = a[:, None] * np.cos(OMEGA[:, None] * taus) + b[:, None] * np.sin(OMEGA[:, None] * taus)
    expected = np.stack([x.mean(1), (x**2).mean(1), x.max(1), x.min(1), np.abs(x).max(1)], 1)
    np.testing.assert_allclose(r.stats[:, 0], expected, atol=1e-9)
    np.testing.assert_allclose(r.final[:, 0], a, atol=1e-9)


def test_lane_count_does_not_change_the_result():
    one, many = _solve(lanes=1), _solve(lanes=OMEGA.size)
    np.testing.assert_allclose(one.samples, many.samples, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(one.steps, many.steps)


@pytest.mark.parametrize("lanes", [2, 5])
def test_inactive_points_are_not_integrated_and_leave_the_others_unchanged(lanes):
    """A chunk's padding: points not `active` take no step and leave their rows zero;
    the active points' results equal those of a queue of all five (fewer active points
    than lanes, and more)."""
    active = np.array([True, False, True, False, True])
    options = dict(transient=3, kept=5, samples_per_period=4, observe=_observe, tableau=TABLEAU)
    loop = QueueLoop(_oscillator, rtol=1e-11, atol=1e-13, lanes=lanes, max_steps=100_000, **options)
    params = (jnp.asarray(ZETA), jnp.asarray(OMEGA))
    state = loop.start(
        params,
        jnp.asarray(_on_orbit()),
        jnp.zeros(OMEGA.size),
        jnp.asarray(2 * np.pi / OMEGA),
        jnp.asarray(active),
    )
    end = loop.advance(state)
    r = loop.result(end)
    assert int(QueueLoop.finished(end)) == active.sum()
    all_points = _solve(lanes=lanes)
    np.testing.assert_array_equal(np.asarray(r.steps)[~active], 0)
    np.testing.assert_array_equal(np.asarray(r.samples)[~active], 0.0)
    np.testing.assert_array_equal(np.asarray(r.steps)[active], np.asarray(all_points.steps)[active])
    np.testing.assert_allclose(r.samples[active], all_points.samples[active], rtol=0, atol=1e-13)


def test_tangent_growth_matches_the_monodromy_matrix():
    """With `tangent=True`, the summed log growth over `n` periods is
    `log |M^n v0|` for the monodromy matrix `M = expm(A P)`, whatever the renormalisation."""

    def augmented(params, tau, y):
        f, df = jax.jvp(lambda z: _oscillator(params, tau, z), (y[:2],), (y[2:],))
        return jnp.concatenate([f, df])

    v0 = np.array([1.0, 0.0])
    y0 = np.concatenate([_on_orbit(), np.tile(v0, (OMEGA.size, 1))], 1)
    r = _solve(
        3,
        field=augmented,
        y0=y0,
        transient=0,
        kept=6,
        samples_per_period=1,
        observe=None,
        tangent=True,
    )
    for i, (z, w) in enumerate(zip(ZETA, OMEGA, strict=True)):
        m = scipy.linalg.expm(np.array([[0.0, 1.0], [-1.0, -2 * z]]) * 2 * np.pi / w)
        exact = [np.log(np.linalg.norm(np.linalg.matrix_power(m, n) @ v0)) for n in range(1, 7)]
        np.testing.assert_allclose(np.cumsum(r.samples[i]), exact, atol=1e-8)


def test_a_point_out_of_steps_is_flagged_and_the_others_finish():
    periods = np.array([1.0, 1.0, 1.0, 1.0, 400.0]) * 2 * np.pi / OMEGA  # last: very long
    r = _solve(
        2,
        periods=periods,
        transient=1,
        kept=2,
        samples_per_period=2,
        rtol=1e-8,
        atol=1e-10,
        max_steps=2_000,
    )
    status = np.asarray(r.status)
    assert status[-1] == STATUS_MAX_STEPS and np.all(status[:-1] == 0)


def test_tableau_refuses_solvers_without_an_embedded_pair():
    with pytest.raises(ValueError, match="Euler"):
        tableau_of(diffrax.Euler())
    with pytest.raises(ValueError, match="Kvaerno5"):
        tableau_of(diffrax.Kvaerno5())


def test_the_two_sweep_engines_agree():
    """Queue and diffrax engines on the preset: the same integration to the tolerance, so the
    same Poincare samples on robust (periodic) points, the same exponents and statistics."""
    model = preset_model()
    speeds = np.array([3000.0, 4500.0, 6000.0])
    kw = dict(
        horizon=Horizon(FixedTransient(150), kept_periods=40), max_period=8, outputs=("y1", "dte")
    )
    q = sweep(model, "speed", speeds, engine=Queue(lanes=2), **kw)
    d = sweep(model, "speed", speeds, engine=Diffrax(), **kw)
    np.testing.assert_array_equal(q.motion.values, d.motion.values)
    np.testing.assert_array_equal(q.period.values, d.period.values)
    np.testing.assert_allclose(q.poincare_y1.values, d.poincare_y1.values, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q.poincare_dte.values, d.poincare_dte.values, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q.lyapunov.values, d.lyapunov.values, rtol=1e-6)
    for key in ("dte_rms", "dte_peak_to_peak", "dte_max_abs", "mesh_force_rms", "mesh_force_mean"):
        np.testing.assert_allclose(q[key].values, d[key].values, rtol=1e-6, err_msg=key)
    np.testing.assert_allclose(q.final_state.values, d.final_state.values, rtol=1e-6, atol=1e-12)


@pytest.mark.claim(
    "a settling transient ends once the Poincare sequence has reached its orbit, and only then",
    reference="the damped oscillator's closed-form periodic solution and free decay",
    tolerance="samples within the settling tolerance (1e-9) of the exact orbit; the "
    "transient at most the least periods after the free vibration has decayed below it",
)
def test_a_settling_transient_stops_where_the_free_vibration_has_decayed():
    """From rest, `x'' + 2 zeta x' + x = cos(omega tau)` leaves its periodic orbit as a free
    vibration of amplitude about `|(A, B omega)|` decaying as `exp(-zeta tau)`. With
    `SettledTransient(400)` each damped point ends its transient within the test's least
    periods (`2 max_order + returns`) of the periods that decay takes to reach the
    tolerance, and not before it; its kept samples are on the exact orbit to the
    tolerance. The undamped point, forced at an irrational frequency ratio, never repeats
    at the section and runs the full 400 periods."""
    omega = np.array([(np.sqrt(5.0) - 1) / 2, 0.6, 0.9, 1.3, 2.0, 3.1])
    zeta = np.array([0.0, 0.05, 0.1, 0.2, 0.3, 0.5])
    settled = SettledTransient(400, tolerance=1e-9)
    from_rest = dict(lanes=2, y0=np.zeros((omega.size, 2)), max_steps=1_000_000)
    r = _solve(omega=omega, zeta=zeta, transient=settled, **from_rest)
    assert np.all(np.asarray(r.status) == 0)
    periods = np.asarray(r.transient)
    assert periods[0] == 400
    a, b = _steady(omega[1:], zeta[1:])
    amplitude = np.hypot(a, b * omega[1:])
    decay = zeta[1:] * 2 * np.pi / omega[1:]  # the free vibration's log decrement a period
    needed = np.log(amplitude / settled.tolerance) / decay
    left = amplitude * np.exp(-decay * periods[1:])
    assert np.all(left < settled.tolerance), left
    assert np.all(periods[1:] <= needed + settled.least_periods), (periods, needed)
    error = np.abs(np.asarray(r.samples[1:, :, 0]) - a[:, None]).max(1)
    assert np.all(error < settled.tolerance * (1 + np.abs(a))), error
    # the kept window starts on the section: its first sample is the state after a whole
    # number of periods, as the fixed transient's is
    fixed = _solve(omega=omega, zeta=zeta, transient=int(periods[1]), **from_rest)
    np.testing.assert_allclose(r.samples[1], fixed.samples[1], rtol=0, atol=1e-12)


def test_a_settling_transient_of_no_periods_is_the_fixed_one():
    fixed, settled = _solve(lanes=2, transient=0), _solve(lanes=2, transient=SettledTransient(0))
    np.testing.assert_array_equal(np.asarray(settled.transient), 0)
    np.testing.assert_allclose(settled.samples, fixed.samples, rtol=0, atol=1e-13)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: SettledTransient(400, tolerance=0.0), "tolerance"),
        (lambda: SettledTransient(400, max_order=0), "max_order"),
        (lambda: SettledTransient(400, returns=1.5), "returns"),
        (lambda: FixedTransient(-1), "periods"),
        (lambda: Horizon(FixedTransient(10), kept_periods=1), "kept_periods"),
        (lambda: Horizon(FixedTransient(10), samples_per_period=0), "samples_per_period"),
        (lambda: Horizon("400"), "transient"),
    ],
)
def test_a_bad_horizon_is_refused_by_its_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()
