import dataclasses

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _dynamics_reference import (
    hand_stiffness,
    numpy_model_like,
    preset_config,
    preset_model,
    preset_pair,
    scipy_solve,
)
from helpers import traced_functions

from jaxgear._dynamics._contact import ExactDeadZone
from jaxgear._dynamics._helical_pair import HelicalPairDynamics, dead_zone
from jaxgear._solve._simulate import SimulationError, integrate, simulate


def _controller(rtol):
    # array tolerances are traced, so one compilation serves every tolerance
    return diffrax.PIDController(rtol=jnp.asarray(rtol), atol=jnp.asarray(rtol * 1e-2))


def _with(model, **values):
    names = tuple(values)
    return eqx.tree_at(
        lambda m: tuple(getattr(m, n) for n in names),
        model,
        tuple(jnp.asarray(values[n]) for n in names),
    )


@pytest.mark.parametrize(
    "speed, periods, rtol, tolerance", [(3000.0, 10, 1e-8, 1e-6), (10000.0, 20, 1e-10, 1e-5)]
)
def test_agrees_with_scipy_dop853(speed, periods, rtol, tolerance):
    """Dopri8 against SciPy DOP853 at rtol 1e-10 of the numpy statement of the equations,
    from the static equilibrium with the preset TVMS. At 10,000 rpm the teeth strike the
    back flank and the motion amplifies errors (SciPy at 1e-10 and 1e-12 differ by 2e-6,
    jaxgear at the default 1e-8 by 2e-4 after 20 periods), so both run at 1e-10 there."""
    model = _with(preset_model(), speed=speed)
    ts = np.arange(periods * 16 + 1) * float(model.mesh_period) / 16
    y0 = np.asarray(model.static_equilibrium())
    ours = np.asarray(integrate(model, y0, ts, stepsize_controller=_controller(rtol)))
    ref = scipy_solve(numpy_model_like(model, preset_config()), y0, ts)
    scale = np.max(np.abs(ref - y0), axis=0)
    error = np.max(np.abs(ours - ref), axis=0) / scale
    assert np.max(error) < tolerance, error


def _linear_steady_state(ref, ts):
    """Analytic steady state of the linear (constant stiffness, b = 0) system under
    harmonic error forcing: (K - w^2 M + i w C) Q = g (k + i w c_m) E per harmonic."""
    M = np.diag(ref.mass)
    K = np.diag(np.r_[ref.kb, 0.0]) + ref.k_mean * np.outer(ref.g, ref.g)
    C = np.diag(np.r_[ref.cb, 0.0]) + ref.cm * np.outer(ref.g, ref.g)
    static = np.linalg.solve(K, np.r_[0, 0, 0, 0, ref.load] + ref.g * ref.k_mean * ref.e0)
    q = np.tile(static, (len(ts), 1)).astype(complex)
    dq = np.zeros_like(q)
    for i, (a, phi) in enumerate(zip(ref.e_amp, ref.e_phase, strict=True), start=1):
        w = i * ref.omega_m
        Q = np.linalg.solve(
            K - w**2 * M + 1j * w * C, ref.g * (ref.k_mean + 1j * w * ref.cm) * a * np.exp(1j * phi)
        )
        rot = np.exp(1j * w * ts)[:, None]
        q += (Q * rot).imag
        dq += (1j * w * Q * rot).imag
    return np.concatenate([q.real, dq.real], axis=1)


@pytest.mark.parametrize("dead_zone_kind", ["exact", "smooth"])
def test_linear_limit_matches_analytic_harmonic_response(dead_zone_kind):
    model = HelicalPairDynamics(
        preset_pair(),
        hand_stiffness(cos=(0.0,), sin=(0.0,)),
        speed=3000.0,
        torque=20.0,
        backlash=0.0,
        error_amplitude=1e-6,
        error_harmonics=[4e-7],
        error_phases=[0.3, 1.0],
        error_mean=1e-7,
        dead_zone=dead_zone_kind,
    )
    ref = numpy_model_like(model, preset_config())
    ts = np.arange(20 * 16 + 1) * float(model.mesh_period) / 16
    exact = _linear_steady_state(ref, ts)
    ours = np.asarray(integrate(model, exact[0], ts))
    dynamic = np.max(np.abs(exact - exact.mean(0)), axis=0)
    assert np.max(np.abs(ours - exact) / dynamic) < 1e-6


def test_energy_is_conserved_without_damping_and_forcing():
    """Constant stiffness, no error, no damping, exact dead zone: the energy
    1/2 v'Mv + 1/2 sum kb q^2 + 1/2 k_m f(delta)^2 - (T1/r_b1) x is constant, through
    contact loss."""
    model = HelicalPairDynamics(
        preset_pair(),
        hand_stiffness(cos=(0.0,), sin=(0.0,)),
        speed=5000.0,
        torque=20.0,
        backlash=1e-5,
        mesh_damping_ratio=0.0,
        bearing_damping_ratio=0.0,
        dead_zone="exact",
    )
    y0 = np.array(model.static_equilibrium())
    y0[9] = 1.0  # relative velocity kick, m/s: the teeth separate and strike back
    ts = np.linspace(0.0, 30 * float(model.mesh_period), 1201)
    ys = np.asarray(integrate(model, y0, ts, stepsize_controller=_controller(1e-11)))
    masses = np.asarray(model.masses())
    g = np.asarray(model.mesh_direction())
    delta = ys[:, :5] @ g
    f = np.asarray(dead_zone(delta, 1e-5))
    load = float(model.static_load()[4])
    energy = (
        0.5 * np.sum(masses * ys[:, 5:] ** 2, 1)
        + 0.5 * np.sum(np.asarray(model.bearing_stiffness) * ys[:, :4] ** 2, 1)
        + 0.5 * float(model.stiffness.mean) * f**2
        - load * ys[:, 4]
    )
    assert delta.min() < -1e-5  # back-flank contact happened
    kinetic0 = 0.5 * np.sum(masses * y0[5:] ** 2)
    assert np.max(np.abs(energy - energy[0])) < 1e-8 * kinetic0


def test_converges_as_tolerance_tightens():
    model = _with(preset_model(), speed=10000.0)
    ts = np.arange(20 * 8 + 1) * float(model.mesh_period) / 8
    y0 = model.static_equilibrium()

    def solve(rtol):
        return np.asarray(integrate(model, y0, ts, stepsize_controller=_controller(rtol)))

    reference = solve(1e-12)
    scale = np.max(np.abs(reference - np.asarray(y0)), axis=0)
    errors = [np.max(np.abs(solve(rtol) - reference) / scale) for rtol in (1e-5, 1e-7, 1e-9)]
    # at 10,000 rpm with back-flank impacts errors grow along the run: expect at least a
    # factor 10 per factor 100 of tolerance, and 1e-4 of the motion at rtol 1e-9
    assert errors[0] > 10 * errors[1] > 100 * errors[2], errors
    assert errors[2] < 1e-4, errors


def test_smoothed_dead_zone_converges_to_exact():
    """At 9,000 rpm with b = 10 um the teeth strike the back flank; the smoothed solution
    approaches the exact one as the width shrinks."""
    base = _with(preset_model(), speed=9000.0, backlash=1e-5)
    exact = dataclasses.replace(base, contact=ExactDeadZone())
    ts = np.arange(40 * 8 + 1) * float(base.mesh_period) / 8
    y0 = base.static_equilibrium()
    ys_exact = np.asarray(integrate(exact, y0, ts, stepsize_controller=_controller(1e-10)))
    delta = ys_exact[:, :5] @ np.asarray(base.mesh_direction())
    assert delta.min() < -1e-5  # contact loss and back-flank impact in this window
    scale = np.max(np.abs(ys_exact - np.asarray(y0)), axis=0)
    errors = []
    for width in (1e-6, 1e-7, 1e-8):
        smooth = _with(base, smoothing_width=width)
        errors.append(
            np.max(
                np.abs(
                    np.asarray(integrate(smooth, y0, ts, stepsize_controller=_controller(1e-10)))
                    - ys_exact
                )
                / scale
            )
        )
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-3, errors


def test_sweep_does_not_recompile_and_vmap_equals_loop():
    model = HelicalPairDynamics(
        preset_pair(),
        hand_stiffness(),
        speed=6000.0,
        torque=20.0,
        backlash=1e-5,
        error_amplitude=5e-6,
    )

    @eqx.filter_jit
    @eqx.debug.assert_max_traces(max_traces=1)
    def run(m):
        return simulate(m, transient_periods=3, kept_periods=4, throw=False).poincare_ys

    speeds = jnp.array([5000.0, 7000.0, 9000.0])
    loop = [run(_with(model, speed=s)) for s in speeds]  # three calls, one trace
    batched = jax.vmap(
        lambda s: (
            simulate(
                _with(model, speed=s), transient_periods=3, kept_periods=4, throw=False
            ).poincare_ys
        )
    )(speeds)
    np.testing.assert_allclose(np.stack(loop), batched, rtol=1e-7, atol=1e-13)


def test_a_longer_transient_does_not_recompile_and_is_honoured():
    """The transient's length is a traced value of the compiled simulation (the pair's
    stiffness declares no jumps): a run with another transient, the same kept window and
    the same step limit (the run's period count rounded up to a power of two) reuses the
    program, and its first Poincare point is the state that a run with the
    shorter transient reaches at the same time (to the integrator's tolerance: the step
    sequences differ)."""
    model = HelicalPairDynamics(preset_pair(), hand_stiffness(), speed=6000.0, torque=20.0)
    run = lambda transient: simulate(  # noqa: E731
        model, transient_periods=transient, kept_periods=3, samples_per_period=4
    )
    short = run(2)  # Poincare points at 2, 3 and 4 mesh periods
    with traced_functions() as traced:
        longer = run(4)  # 7 periods in all: the step limit of 8 periods, as for 5
    assert "_simulate" not in traced  # the program of the first run
    scale = np.abs(np.asarray(short.poincare_ys[2])).max()
    np.testing.assert_allclose(
        longer.poincare_ys[0], short.poincare_ys[2], rtol=0, atol=1e-7 * scale
    )


def test_failure_names_the_parameters():
    model = HelicalPairDynamics(preset_pair(), hand_stiffness(), speed=6000.0, torque=20.0)
    with pytest.raises(SimulationError, match="speed=6000"):
        simulate(model, transient_periods=2, kept_periods=2, max_steps=5)
    response = simulate(model, transient_periods=2, kept_periods=2, max_steps=5, throw=False)
    assert not bool(response.successful)
    ok = simulate(model, transient_periods=2, kept_periods=2)
    assert bool(ok.successful)
    assert ok.poincare_ys.shape == (2, 10) and ok.ys.shape == (2 * 32 + 1, 10)
