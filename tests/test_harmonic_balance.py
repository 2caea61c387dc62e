"""Harmonic balance with AFT and Hill's method (`jaxgear.HarmonicBalance`), checked against
the Duffing oscillator's one-term closed form and against shooting (`jaxgear.Shooting`) on
the same branches: the Duffing oscillator's, the two-well Duffing oscillator's period
doubling, and the gear pair's."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _duffing_reference import (
    duffing_family,
    harmonic_balance_drive,
    harmonic_balance_folds,
    two_well_family,
)
from helpers import assert_first_rates_are_velocities

import jaxgear as jg
from jaxgear._sweep._continuation import ContinuationOptions, continue_orbits, parameter_value


def first_harmonic(branch, harmonics):
    """The amplitude of the first harmonic of x, from each orbit's coefficients."""
    c = np.asarray(branch.unknowns).reshape(-1, 2 * harmonics + 1, 2)
    return np.hypot(c[:, 1, 0], c[:, 2, 0])


CURVE = ContinuationOptions(step=0.02, max_step=0.05)


@pytest.mark.parametrize("alpha", [0.1, -0.1], ids=["hardening", "softening"])
@pytest.mark.claim(
    "harmonic balance gives the frequency-response curve, folds included",
    reference="the one-term harmonic balance of the Duffing oscillator (a closed form)",
    tolerance="1e-10 in drive along the curve, 1e-8 at the folds",
)
def test_one_term_balance_is_the_closed_form(alpha):
    branch = continue_orbits(
        duffing_family(alpha),
        0.8,
        1.2,
        jnp.zeros(2),
        options=eqx.tree_at(lambda o: (o.rtol, o.atol), CURVE, (1e-13, 1e-14)),
        method=jg.HarmonicBalance(harmonics=1),
    )
    assert branch.status == "reached stop"
    w = np.asarray(branch.parameter)
    amplitude = first_harmonic(branch, 1)
    # With one harmonic the balance is the closed form's own equations (the cubic's third
    # harmonic is dropped, and 12 AFT samples resolve x^3 of a first harmonic exactly); Newton
    # is run to 1e-13 here.
    lower, upper = harmonic_balance_drive(amplitude, alpha)
    assert np.max(np.fmin(np.abs(w - lower), np.abs(w - upper))) < 1e-10
    found = branch.bifurcations()
    assert [label for label, _, _ in found] == ["fold", "fold"]
    np.testing.assert_allclose(
        sorted(p for _, p, _ in found), harmonic_balance_folds(alpha), atol=1e-8
    )
    # The backbone: at the peak the drive is sqrt(1 + 3/4 alpha A^2 - 2 zeta^2), the
    # closed form where its two roots meet.
    peak = int(np.argmax(amplitude))
    backbone = np.sqrt(1 + 0.75 * alpha * amplitude[peak] ** 2 - 2 * 0.01**2)
    assert abs(w[peak] - backbone) < 2e-4  # the branch's point spacing near the peak
    # Hill's stability: the middle branch between the folds, and only it, is unstable.
    i, j = (int(k) for k in np.asarray(branch.bifurcation_index))
    stable = np.asarray(branch.stable)
    assert stable[: i + 1].all() and stable[j + 1 :].all() and not stable[i + 1 : j + 1].any()


@pytest.fixture(scope="module")
def duffing_pair():
    """The hardening Duffing branch by shooting and by 9-harmonic balance."""
    family = duffing_family(0.1)
    shooting = continue_orbits(family, 0.8, 1.2, jnp.zeros(2), options=CURVE)
    balance = continue_orbits(
        family, 0.8, 1.2, jnp.zeros(2), options=CURVE, method=jg.HarmonicBalance(harmonics=9)
    )
    return family, shooting, balance


@pytest.mark.claim(
    "harmonic-balance orbits, their Floquet multipliers (Hill) and folds agree with shooting",
    reference="shooting on the same Duffing branch (Dopri8, rtol 1e-10)",
    tolerance="states 1e-8, multipliers 1e-9, folds 1e-7",
)
def test_multi_term_balance_agrees_with_shooting(duffing_pair):
    family, shooting, balance = duffing_pair
    folds = [p for _, p, _ in balance.bifurcations()]
    assert [label for label, _, _ in balance.bifurcations()] == ["fold", "fold"]
    np.testing.assert_allclose(folds, [p for _, p, _ in shooting.bifurcations()], atol=1e-7)
    # The folds are at 1.02013 and 1.02139: three coexisting orbits between them.
    values = [0.85, 0.95, 1.0, 1.0205, 1.021, 1.1]
    # Newton to 1e-12 (next to a fold a residual of 1e-8 leaves 1e-6 in the state).
    tight = eqx.tree_at(lambda o: (o.rtol, o.atol), CURVE, (1e-12, 1e-13))
    a = jg.orbits_at(family, shooting, values, options=tight)
    b = jg.orbits_at(family, balance, values, options=tight)
    assert np.array_equal(np.asarray(a.value_index), np.asarray(b.value_index))
    assert np.bincount(np.asarray(b.value_index)).tolist() == [1, 1, 1, 3, 3, 1]
    # Measured: states 7e-10 apart, multipliers 2e-11 (a conjugate pair in either order).
    np.testing.assert_allclose(np.asarray(b.state), np.asarray(a.state), rtol=0, atol=1e-8)
    np.testing.assert_allclose(
        np.sort_complex(np.asarray(b.multipliers)),
        np.sort_complex(np.asarray(a.multipliers)),
        atol=1e-9,
    )
    assert np.array_equal(np.asarray(b.stable), np.asarray(a.stable))
    assert not np.all(np.asarray(b.stable))


def test_dataset_holds_the_series(duffing_pair):
    _, _, balance = duffing_pair
    ds = balance.to_dataset()
    assert ds.attrs["method"] == "harmonic-balance" and ds.attrs["harmonics"] == 9
    c = ds["harmonic_coefficients"].values  # (point, term, state)
    # The series at the section time (phase 0) is the orbit's state there.
    np.testing.assert_allclose(c[:, 0] + c[:, 1::2].sum(1), balance.state, atol=1e-12)
    assert ds["term"].values[:3].tolist() == ["mean", "cos1", "sin1"]


def test_hill_locates_the_period_doubling_and_the_doubled_branch_follows():
    """The two-well Duffing oscillator's period-1 orbit period-doubles at gamma ~ 0.265
    (test_continuation.py): located by Hill's multipliers at the parameter shooting finds,
    and the branch switched onto there is, at gamma = 0.28, the period-2 orbit that
    shooting over two periods converges to."""
    family, options = two_well_family(), ContinuationOptions(samples=0)
    balance = jg.HarmonicBalance(harmonics=12)
    shooting = continue_orbits(family, 0.20, 0.30, jnp.asarray([1.0, 0.0]), options=options)
    # From the orbit's state at 0.20 (one period integrated from [1, 0] is too far from the
    # orbit for Newton on the series).
    branch = continue_orbits(family, 0.20, 0.30, shooting.state[0], options=options, method=balance)
    assert [label for label, _, _ in branch.bifurcations()] == ["period-doubling"]
    flip, reference = branch.bifurcation_parameter[0], shooting.bifurcation_parameter[0]
    assert abs(float(flip - reference)) < 1e-6
    assert np.min(np.abs(np.asarray(branch.bifurcation_multipliers[0]) + 1)) < 1e-6
    past = np.asarray(branch.parameter) > float(flip)
    assert np.all(np.asarray(branch.stability_code)[past] == 1)  # "period-doubling"
    assert np.asarray(branch.stable)[~past].all()
    doubled = jg.switch_period_doubling(family, branch, 0, 0.30, options=options)
    assert doubled.n_periods == 2 and doubled.method == jg.HarmonicBalance(harmonics=24)
    at = jg.orbits_at(family, doubled, [0.28], options=options)
    assert at.state.shape[0] == 1 and bool(at.stable[0])
    # Shooting over two periods from the balance's orbit converges to the same one.
    two = continue_orbits(
        family,
        0.28,
        0.30,
        at.state[0],
        options=ContinuationOptions(max_points=1, samples=0),
        n_periods=2,
    )
    np.testing.assert_allclose(np.asarray(two.state[0]), np.asarray(at.state[0]), atol=1e-7)
    one = jg.orbits_at(family, branch, [0.28], options=options)
    assert float(jnp.max(jnp.abs(one.state[0] - at.state[0]))) > 0.05


@pytest.mark.claim(
    "harmonic balance of the gear pair agrees with shooting where the teeth stay in contact",
    reference="the shooting orbit at the same speed (Dopri8, rtol 1e-10)",
    tolerance="relative state error 1e-4 (7.5e-6 at 16 harmonics against shooting at 1e-12)",
)
def test_gear_pair_by_the_command_agrees_with_shooting_in_contact(preset_v0, tmp_path):
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    out, plot = tmp_path / "frc.nc", tmp_path / "frc.png"
    args = ["continue", "speed", "8000", "8200", "--preset", "zhang2025_v0"]
    args += ["--method", "harmonic-balance", "--harmonics", "16", "--max-points", "3"]
    result = CliRunner().invoke(app, [*args, "--out", str(out), "--plot", str(plot)])
    assert result.exit_code == 0, result.output
    ds = jg.load_sweep(out)
    assert ds.attrs["method"] == "harmonic-balance" and ds.attrs["harmonics"] == 16
    assert ds.sizes["point"] == 3 and ds.sizes["term"] == 33 and plot.stat().st_size > 0
    # The DTE's amplitudes: the mesh frequency's harmonic (1) leads the second.
    amplitude = ds["amplitude_dte"].values
    assert np.all(amplitude[:, 1] > amplitude[:, 2])
    # In contact: the DTE stays above zero over the whole orbit.
    assert ds["orbit_dte"].values[0].min() > 0
    one = ContinuationOptions(max_points=1, samples=0)
    shooting = jg.continue_response(preset_v0, "speed", 8000.0, 9000.0, options=one)
    a, b = np.asarray(shooting.state[0]), ds["state_at_section"].values[0]
    assert np.max(np.abs(b - a)) / np.max(np.abs(a)) < 1e-4
    mu = ds["multipliers_real"].values[0] + 1j * ds["multipliers_imag"].values[0]
    np.testing.assert_allclose(np.abs(mu), np.abs(shooting.multipliers[0]), rtol=1e-6)
    assert bool(ds["stable"].values[0]) == bool(shooting.stable[0])


def test_the_displacements_alone_give_the_whole_series_orbits(duffing_pair):
    """A family that declares its displacements (`ForcedFamily(second_order=1)`: `x' = v`)
    is solved for the displacement's coefficients alone, the velocity's then `omega D c_x`:
    the same orbits, multipliers (Hill's, from the whole Jacobian) and folds as the
    balance of both states, with half the unknowns."""
    family, _, balance = duffing_pair
    second_order = jg.ForcedFamily(
        family.vector_field, family.where, family.period, family.unit, second_order=1
    )
    method = jg.HarmonicBalance(harmonics=9)
    reduced = continue_orbits(second_order, 0.8, 1.2, jnp.zeros(2), options=CURVE, method=method)
    assert np.asarray(reduced.unknowns).shape[1] == 19 == np.asarray(balance.unknowns).shape[1] // 2
    np.testing.assert_allclose(
        [p for _, p, _ in reduced.bifurcations()],
        [p for _, p, _ in balance.bifurcations()],
        atol=1e-7,
    )
    tight = eqx.tree_at(lambda o: (o.rtol, o.atol), CURVE, (1e-12, 1e-13))
    values = [0.85, 1.0205, 1.1]
    a = jg.orbits_at(family, balance, values, options=tight)
    b = jg.orbits_at(second_order, reduced, values, options=tight)
    assert np.array_equal(np.asarray(a.value_index), np.asarray(b.value_index))
    # Measured: states 3e-11 apart, multipliers 2e-11.
    np.testing.assert_allclose(np.asarray(b.state), np.asarray(a.state), rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        np.sort_complex(np.asarray(b.multipliers)),
        np.sort_complex(np.asarray(a.multipliers)),
        atol=1e-9,
    )


@pytest.mark.parametrize("preset", ["zhang2025_v0", "ev_reducer_2stage"])
def test_a_gear_models_first_rates_are_its_velocities(preset):
    from jaxgear._cli._options import load_model

    assert_first_rates_are_velocities(load_model(preset, None, [], None))


@pytest.mark.parametrize(
    "fields, message",
    [
        (dict(harmonics=0), "harmonics: need at least 1"),
        (dict(harmonics=8, samples=16), "samples: 16 time samples cannot resolve 8"),
        (dict(harmonics=8, stability=jg.HillStability(9)), "stability: a Hill matrix of 9"),
        (dict(harmonics=8, stability="hill"), "stability: need HillStability"),
    ],
)
def test_bad_settings_are_refused_naming_the_field(fields, message):
    with pytest.raises(ValueError, match=message):
        jg.HarmonicBalance(**fields)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: jg.HillStability(0), "harmonics: need at least 1"),
        (lambda: jg.MonodromyStability(steps=0), "steps: need at least 1"),
    ],
)
def test_bad_stability_settings_are_refused_naming_the_field(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_batched_expm_is_scipys_expm():
    """One scaling for the whole batch, then a Taylor polynomial: against SciPy's Pade
    `expm` of each member, for Gaussian matrices scaled by 1e-3 to 8 in one batch
    (1-norms up to about 30)."""
    from scipy.linalg import expm

    from jaxgear._sweep._series_stability import batched_expm

    rng = np.random.default_rng(7)
    matrices = rng.normal(size=(6, 5, 5)) * np.logspace(-3, np.log10(8), 6)[:, None, None]
    ours = np.asarray(batched_expm(jnp.asarray(matrices)))
    for a, e in zip(matrices, ours, strict=True):
        reference = expm(a)
        assert np.max(np.abs(e - reference)) < 1e-12 * np.max(np.abs(reference))


@pytest.mark.claim(
    "the monodromy along a harmonic-balance series gives its Floquet multipliers",
    reference="shooting's multipliers at the same Duffing orbits (Dopri8, rtol 1e-10)",
    tolerance="2e-6 at the default steps (measured 7.7e-7); the error falls as h^4 (Magnus)",
)
def test_monodromy_along_the_series_agrees_with_shooting(duffing_pair):
    family, shooting, balance = duffing_pair
    values = [0.85, 1.0205, 1.1]  # three orbits at 1.0205: the middle one unstable
    tight = eqx.tree_at(lambda o: (o.rtol, o.atol), CURVE, (1e-12, 1e-13))
    reference = jg.orbits_at(family, shooting, values, options=tight)
    mu = np.sort_complex(np.asarray(reference.multipliers))

    def errors(steps):
        stability = jg.MonodromyStability(steps=steps)
        method = jg.HarmonicBalance(harmonics=9, stability=stability)
        at = jg.orbits_at(
            family, eqx.tree_at(lambda b: b.method, balance, method), values, options=tight
        )
        assert np.array_equal(np.asarray(at.stable), np.asarray(reference.stable))
        return np.max(np.abs(np.sort_complex(np.asarray(at.multipliers)) - mu))

    # 76 steps (the AFT samples): measured 7.7e-7, at the orbit nearest the fold (its
    # multipliers 0.875 and 1.0105); 2e-11 at the others, where the series' error is left.
    assert errors(None) < 2e-6
    coarse, fine = errors(8), errors(16)
    assert 10 < coarse / fine < 24  # halving h divides a fourth-order error by 16 (17.1)


def test_a_train_without_a_common_period_in_the_harmonic_set_is_refused(tmp_path):
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    out = tmp_path / "frc.nc"
    args = ["continue", "speed", "3000", "3100", "--preset", "ev_reducer_2stage"]
    args += ["--method", "harmonic-balance", "--harmonics", "16", "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "no common period within the harmonic set" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_the_convergence_test_chooses_the_harmonics_and_reports_them(duffing_pair):
    family, shooting, _ = duffing_pair
    at = jg.orbits_at(family, shooting, [1.0])  # amplitude 0.5: a third harmonic of 4e-3
    orbit = jg.harmonic_balance(family, 1.0, at.state[0], tolerance=1e-6)
    # The counts tried, each change measured from the last; the coarser of the first pair
    # closer than the tolerance is returned, its change the estimate of its error.
    counts = [h for h, _ in orbit.history]
    assert counts == [4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128][: len(counts)]
    assert orbit.harmonics == counts[-2] and orbit.change == orbit.history[-1][1] < 1e-6
    assert all(change >= 1e-6 for _, change in orbit.history[1:-1])
    # Measured: 3.7e-6 from 4 to 6 harmonics, 4.4e-9 from 6 to 8, so 6 are chosen.
    assert orbit.harmonics == 6
    # Against the shooting orbit (itself to ~1e-10): within the estimated error.
    error = np.max(np.abs(np.asarray(orbit.state) - np.asarray(at.state[0])))
    assert error < 10 * orbit.change * np.max(np.abs(np.asarray(at.state[0]))) + 1e-10
    np.testing.assert_allclose(
        np.sort_complex(np.asarray(orbit.multipliers)),
        np.sort_complex(np.asarray(at.multipliers[0])),
        atol=1e-8,
    )
    assert orbit.stable == bool(at.stable[0])
    given = jg.harmonic_balance(family, 1.0, at.state[0], method=jg.HarmonicBalance(harmonics=6))
    assert given.harmonics == 6 and np.isnan(given.change) and given.coefficients.shape == (13, 2)


def test_gear_pair_monodromy_multipliers_agree_with_shooting_in_contact(preset_v0):
    """At 8,000 rpm, with the 8 harmonics that the convergence study finds enough in
    contact: every multiplier by the monodromy along the series against shooting's."""
    one = ContinuationOptions(max_points=1, samples=0)
    shooting = jg.continue_response(preset_v0, "speed", 8000.0, 9000.0, options=one)
    method = jg.HarmonicBalance(harmonics=8, stability=jg.MonodromyStability())
    guess = shooting.state[0]
    balance = jg.continue_response(
        preset_v0, "speed", 8000.0, 9000.0, guess, options=one, method=method
    )
    a, b = np.asarray(shooting.state[0]), np.asarray(balance.state[0])
    assert np.max(np.abs(b - a)) / np.max(np.abs(a)) < 1e-4
    # Measured 4e-9.
    np.testing.assert_allclose(
        np.sort_complex(np.asarray(balance.multipliers[0])),
        np.sort_complex(np.asarray(shooting.multipliers[0])),
        atol=1e-7,
    )
    assert bool(balance.stable[0]) == bool(shooting.stable[0])


@pytest.mark.claim(
    "the gradient of a frequency-response curve's peak by harmonic balance",
    reference="central differences of the peak, refined as the maximum along the curve",
    tolerance="1e-5 relative (measured 5e-8)",
)
def test_gradient_of_the_peak_amplitude_against_central_differences():
    """By the envelope theorem the derivative of the curve's maximum is the partial
    derivative of the amplitude at the peak's drive, which `HarmonicBalance.solve` gives by
    the implicit-function theorem; against central differences of the maximum itself,
    each found by a bounded search in the drive."""
    from scipy.optimize import minimize_scalar

    method = jg.HarmonicBalance(harmonics=7)
    base = duffing_family(0.1, zeta=0.05, force=0.05)  # a single peak near 1.0067
    branch = continue_orbits(base, 0.9, 1.1, jnp.zeros(2), method=method)
    amplitudes = first_harmonic(branch, 7)
    k = int(np.argmax(amplitudes))
    w0, z0 = float(branch.parameter[k]), branch.unknowns[k]

    @jax.jit
    def amplitude(fields, w):
        where = lambda f: (f.vector_field.alpha, f.vector_field.zeta, f.vector_field.force)  # noqa: E731
        c = method.solve(eqx.tree_at(where, base, tuple(fields)), w, z0).reshape(15, 2)
        return jnp.hypot(c[1, 0], c[2, 0])

    def peak(fields):
        found = minimize_scalar(
            lambda w: -float(amplitude(fields, jnp.asarray(w))),
            bracket=(w0 - 0.01, w0, w0 + 0.01),
            tol=1e-12,
        )
        return -found.fun, found.x

    theta = jnp.asarray([0.1, 0.05, 0.05])  # alpha, zeta, force
    _, drive = peak(theta)
    gradient = np.asarray(jax.grad(amplitude)(theta, jnp.asarray(drive)))
    differences = []
    for i in range(3):
        h = 1e-5 * float(theta[i])
        step = jnp.zeros(3).at[i].set(h)
        differences.append((peak(theta + step)[0] - peak(theta - step)[0]) / (2 * h))
    np.testing.assert_allclose(gradient, differences, rtol=1e-5)


@pytest.fixture(scope="module")
def v0_hysteresis(preset_v0):
    """`zhang2025_v0` over 8,700-9,000 rpm by 16-harmonic balance: its two folds (8,769.3
    and 8,782.6 rpm), the hysteresis between them, and the RMS DTE's peak at 8,961 rpm."""
    return jg.continue_response(
        preset_v0, "speed", 8700.0, 9000.0, method=jg.HarmonicBalance(harmonics=16)
    )


def test_harmonic_balance_orbits_seed_the_attractor_search(preset_v0, v0_hysteresis):
    """Inside the hysteresis loop of `zhang2025_v0` (folds 8,769.3 and 8,782.6 rpm) the
    harmonic-balance branch has three orbits at 8,777.5 rpm, two of them stable. Given as
    `extra` states of a search (with 16 from the default box), each stable one is the
    refined orbit of a distinct attractor found, and the unstable one is not an
    attractor. (Harmonic balance sees no basins: the fractions come from the box.)"""
    at = jg.orbits_at(jg.ModelFamily(preset_v0, "speed"), v0_hysteresis, [8777.5])
    states, stable = np.asarray(at.state), np.asarray(at.stable)
    assert states.shape[0] == 3 and stable.sum() == 2
    settling = jg.Settling(
        jg.Horizon(jg.FixedTransient(300), kept_periods=24, samples_per_period=8),
        lyapunov_periods=0,
    )
    extra = [*states, states[0]]  # four, as test_attractors.py's search gives (one program)
    found = jg.find_attractors(
        preset_v0, 8777.5, ensemble=jg.Ensemble(members=16, extra=extra), settling=settling
    )

    def on(attractor, state):  # the refined orbit through the state, to 0.02 um
        orbit = attractor.orbit_state
        return orbit is not None and np.max(np.abs(orbit[:5] - state[:5])) < 2e-8

    hits = [[a for a in found.attractors if on(a, s)] for s in states]
    assert [len(h) for h, ok in zip(hits, stable, strict=True) if ok] == [1, 1]
    first, second = (h[0] for h, ok in zip(hits, stable, strict=True) if ok)
    assert first is not second and first.stable and second.stable
    assert not [h for h, ok in zip(hits, stable, strict=True) if not ok][0]


@pytest.mark.claim(
    "the fold speeds of a frequency-response curve and their gradients in design inputs",
    reference="the one-term harmonic balance of the Duffing oscillator (a closed form) and "
    "central differences of its folds",
    tolerance="folds 1e-10; gradients 1e-6 relative (measured 1e-8)",
)
def test_the_fold_point_and_its_gradient_are_the_closed_forms():
    """`fold_of` solves the extended system at each fold of the one-term curve: the drive
    where the closed form's `w(A)` turns, and its derivative in `alpha`, `zeta` and the
    force by the implicit-function theorem, against central differences of the closed
    form's folds (no harmonic balance in the reference)."""
    method = jg.HarmonicBalance(harmonics=1)
    base = duffing_family(0.1)
    branch = continue_orbits(base, 0.8, 1.2, jnp.zeros(2), options=CURVE, method=method)
    theta = np.asarray([0.1, base.vector_field.zeta, base.vector_field.force])
    where = lambda f: (f.vector_field.alpha, f.vector_field.zeta, f.vector_field.force)  # noqa: E731

    def fold(values, index):
        return jg.fold_of(eqx.tree_at(where, base, tuple(values)), branch, index)

    closed = harmonic_balance_folds(*theta)
    found = [fold(jnp.asarray(theta), k) for k in (0, 1)]
    assert all(float(f.residual) < 1e-14 for f in found)
    np.testing.assert_allclose(sorted(float(f.parameter) for f in found), closed, atol=1e-10)
    # Against the branch's own location (false position on its tangent) to its tolerance.
    np.testing.assert_allclose(
        [float(f.parameter) for f in found], np.asarray(branch.bifurcation_parameter), atol=1e-7
    )
    upper = int(np.argmax([float(f.parameter) for f in found]))
    gradient = jax.grad(lambda values: fold(values, upper).parameter)(jnp.asarray(theta))
    differences = []
    for i in range(3):
        step = np.zeros(3)
        step[i] = 1e-4 * theta[i]
        differences.append(
            (
                harmonic_balance_folds(*(theta + step))[1]
                - harmonic_balance_folds(*(theta - step))[1]
            )
            / (2 * step[i])
        )
    np.testing.assert_allclose(np.asarray(gradient), differences, rtol=1e-6)
    with pytest.raises(ValueError, match="index: bifurcation 2 of the branch is not a fold"):
        jg.fold_of(base, branch, 2)


@pytest.mark.slow(
    repeats="test_harmonic_balance.py::test_the_fold_point_and_its_gradient_are_the_closed_forms"
)
def test_gear_pair_fold_speed_and_peak_gradients(preset_v0, v0_hysteresis):
    """On `zhang2025_v0`, in the mesh damping ratio and the transmission error's amplitude:
    the gradient of the lower fold's speed (`fold_of`, the implicit-function theorem on the
    extended system), and of the peak RMS DTE along the curve (the envelope
    theorem: the partial derivative at the peak's speed, through `HarmonicBalance.solve`),
    each against central differences of the figure itself, the peak refined by a bounded
    search in speed: the Duffing tests' two gradient claims (the fold's and the peak's) on
    the gear pair, at 1e-5 relative (measured 3e-8 and 5e-9 for the fold speed, 1.3e-7
    and 4e-8 for the peak)."""
    from scipy.optimize import minimize_scalar

    branch, method = v0_hysteresis, v0_hysteresis.method
    names = ("mesh_damping_ratio", "error_amplitude")
    theta = jnp.asarray([parameter_value(preset_v0, n) for n in names])

    def family_at(values):
        family = jg.ModelFamily(preset_v0, "speed")
        for name, value in zip(names, values, strict=True):
            family = jg.ModelParameter(name)(family, value)
        return family

    kinds = [label for label, _, _ in branch.bifurcations()]
    assert kinds == ["fold", "fold"]
    lower = int(np.argmin(np.asarray(branch.bifurcation_parameter)))

    def fold_speed(values):
        return jg.fold_of(family_at(values), branch, lower).parameter

    speed = float(fold_speed(theta))
    assert abs(speed - float(branch.bifurcation_parameter[lower])) < 1e-3  # the locator's tolerance
    gradient = np.asarray(jax.grad(fold_speed)(theta))

    k = int(np.argmax(np.std(np.asarray(branch.outputs["dte"]), axis=1)))  # the RMS DTE
    s0, z0 = float(branch.parameter[k]), branch.unknowns[k]
    assert 8940.0 < s0 < 8990.0 and bool(branch.stable[k])
    bracket = tuple(float(branch.parameter[i]) for i in (k - 1, k, k + 1))
    phases = np.arange(method.n_samples) / method.n_samples

    @jax.jit
    def rms_dte(values, speed):
        family = family_at(values)
        z = method.solve(family, speed, z0, rtol=1e-14)  # the differences need 1e-15
        _, period = family(speed)
        states = method.states_at(family, speed, 1, z, phases)
        delta = jax.vmap(lambda t, u: family.outputs(speed, t, u)["dte"])(phases * period, states)
        return jnp.std(delta)

    def peak(values):
        found = minimize_scalar(
            lambda s: -float(rms_dte(values, jnp.asarray(s))),
            bracket=bracket,
            tol=1e-10,
        )
        return -found.fun, found.x

    _, at = peak(theta)
    peak_gradient = np.asarray(jax.grad(rms_dte)(theta, jnp.asarray(at)))
    fold_differences, peak_differences = [], []
    for i in range(2):
        h = 1e-4 * float(theta[i])
        step = jnp.zeros(2).at[i].set(h)
        fold_differences.append(
            (float(fold_speed(theta + step)) - float(fold_speed(theta - step))) / (2 * h)
        )
        peak_differences.append((peak(theta + step)[0] - peak(theta - step)[0]) / (2 * h))
    np.testing.assert_allclose(gradient, fold_differences, rtol=1e-5)
    np.testing.assert_allclose(peak_gradient, peak_differences, rtol=1e-5)
