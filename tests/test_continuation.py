"""Pseudo-arclength continuation of periodic orbits: the forced Duffing oscillator
(hardening and softening) against its harmonic-balance frequency-response curve, with its
folds and the unstable middle branch; a linear oscillator against its exact response;
the two-well Duffing oscillator's period doubling against bisection; the dataset."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _duffing_reference import (
    FORCE,
    ZETA,
    duffing_family,
    harmonic_balance_drive,
    harmonic_balance_folds,
    two_well_family,
)

import jaxgear as jg
from jaxgear._sweep._continuation import (
    BIFURCATION_LABELS,
    ContinuationOptions,
    continue_orbits,
)


def first_harmonic(branch):
    """Amplitude of the first harmonic of x over each orbit."""
    x = np.asarray(branch.samples[:, :, 0])
    n = x.shape[1]
    return 2 / n * np.abs(np.sum(x * np.exp(-2j * np.pi * np.arange(n) / n), 1))


@pytest.fixture(scope="module", params=[0.1, -0.1], ids=["hardening", "softening"])
def duffing(request):
    alpha = request.param
    family = duffing_family(alpha)
    branch = continue_orbits(
        family, 0.8, 1.2, jnp.zeros(2), options=ContinuationOptions(step=0.02, max_step=0.05)
    )
    return alpha, family, branch


@pytest.mark.claim(
    "pseudo-arclength continuation follows a frequency-response curve through its folds",
    reference="the Duffing oscillator's harmonic-balance curve (a closed form)",
    tolerance="1.5e-4 of the amplitude; Newton residual below 1e-8",
)
def test_duffing_branch_follows_harmonic_balance(duffing):
    alpha, _, branch = duffing
    assert branch.status == "reached stop"
    w = np.asarray(branch.parameter)
    assert w[0] == 0.8 and abs(w[-1] - 1.2) < 1e-12
    # Along the whole curve, through both folds: the drive at each orbit's first-harmonic
    # amplitude on the harmonic-balance curve (measured: 4e-5 hardening, 6e-5 softening;
    # the one-term balance neglects the third harmonic, ~alpha A^3 / 32).
    amplitude = first_harmonic(branch)
    lower, upper = harmonic_balance_drive(amplitude, alpha)
    error = np.fmin(np.abs(w - lower), np.abs(w - upper))
    assert np.max(error) < 1.5e-4
    assert np.max(amplitude) > 0.7  # the resonance peak was passed (A = 0.73-0.77)
    assert np.all(np.asarray(branch.residual) < 1e-8)


def test_duffing_folds_against_harmonic_balance_and_refined_continuation(duffing):
    alpha, family, branch = duffing
    found = branch.bifurcations()
    assert [label for label, _, _ in found] == ["fold", "fold"]
    folds = [p for _, p, _ in found]
    # Upward in drive the branch turns back at the first fold and forward at the second;
    # the first is on the large-amplitude branch when hardening (the jump down), on the
    # small one when softening (the jump up).
    assert folds[0] > folds[1]
    amplitude = first_harmonic(branch)
    i, j = (int(k) for k in np.asarray(branch.bifurcation_index))
    assert (amplitude[i] > amplitude[j + 1]) == (alpha > 0)
    # Against the harmonic-balance folds (measured differences 0.8e-5 to 4.1e-5).
    np.testing.assert_allclose(sorted(folds), harmonic_balance_folds(alpha), atol=1e-4)
    parameter = np.asarray(branch.parameter)
    for (_, p, mu), i in zip(found, np.asarray(branch.bifurcation_index), strict=True):
        # A multiplier is +1 at the fold.
        assert np.min(np.abs(mu - 1)) < 1e-6
        # A refined continuation, arclength steps of 1e-3 across the fold from the point
        # before it, the way the branch goes there: the vertex of the parabola through
        # the three points about the extreme drive it passes is the located fold.
        upward = parameter[i] > parameter[i - 1]
        refined = continue_orbits(
            family,
            float(parameter[i]),
            1.2 if upward else 0.8,
            branch.state[i],
            options=ContinuationOptions(step=1e-3, max_step=1e-3, max_points=100, samples=0),
        )
        passed, s = np.asarray(refined.parameter), np.asarray(refined.arclength)
        k = int(np.argmax(passed) if upward else np.argmin(passed))
        assert 0 < k < passed.size - 1
        c2, c1, _ = np.polyfit(s[k - 1 : k + 2] - s[k], passed[k - 1 : k + 2], 2)
        vertex = np.polyval([c2, c1, passed[k]], -c1 / (2 * c2))
        assert abs(vertex - p) < 1e-7
        assert abs(passed[k] - p) < 1e-5


def test_duffing_middle_branch_is_unstable(duffing):
    _, _, branch = duffing
    i, j = (int(k) for k in np.asarray(branch.bifurcation_index))
    mu = np.asarray(branch.multipliers)
    stable = np.asarray(branch.stable)
    # Outside the folds every orbit is stable; between them (the middle branch) the
    # largest multiplier is real, positive and outside the unit circle.
    assert stable[: i + 1].all() and stable[j + 1 :].all()
    middle = mu[i + 1 : j + 1, 0]
    assert middle.size >= 3
    assert np.all(np.abs(middle.imag) < 1e-9) and np.all(middle.real > 1)
    assert np.all(np.asarray(branch.stability_code)[i + 1 : j + 1] == 2)  # "fold"
    # Liouville: det M = exp(-2 zeta T) on every point.
    period = 2 * np.pi / np.asarray(branch.parameter)
    np.testing.assert_allclose(np.prod(mu, 1).real, np.exp(-2 * ZETA * period), rtol=1e-8)


def test_linear_oscillator_branch_is_the_exact_response():
    # x'' + 0.1 x' + x = 0.2 cos(w t): `Duffing` with alpha = 0 (the same compiled code).
    family = duffing_family(0.0, zeta=0.05, force=0.2)
    branch = continue_orbits(family, 0.5, 1.5, jnp.zeros(2), options=ContinuationOptions())
    assert branch.status == "reached stop" and branch.bifurcations() == []
    w = np.asarray(branch.parameter)
    phasor = 0.2 / (1 - w**2 + 0.1j * w)
    exact = np.stack([phasor.real, (1j * w * phasor).real], 1)
    np.testing.assert_allclose(np.asarray(branch.state), exact, rtol=0, atol=5e-9)
    # Over the resonance (peak 2.0 at w = 1): the orbits there were computed.
    assert w.min() < 0.97 and w.max() > 1.03 and np.abs(phasor).max() > 1.99
    assert np.all(np.asarray(branch.stable))
    lam = -0.05 + 1j * np.sqrt(1 - 0.05**2)
    radius = np.exp(lam.real * 2 * np.pi / w)
    np.testing.assert_allclose(np.asarray(branch.spectral_radius), radius, rtol=1e-9)
    # The sampled orbit: the exact x(t) over one period (samples are Dopri8's dense
    # output between steps: measured 1.8e-8, 1e-8 of the peak).
    t = np.asarray(branch.times)
    x = (phasor[:, None] * np.exp(1j * w[:, None] * t)).real
    np.testing.assert_allclose(np.asarray(branch.samples[:, :, 0]), x, rtol=0, atol=4e-8)


def _gamma(f):
    return f.gamma


@pytest.fixture(scope="module")
def two_well():
    family = two_well_family()
    options = ContinuationOptions(samples=0)
    branch = continue_orbits(family, 0.20, 0.30, jnp.asarray([1.0, 0.0]), options=options)
    return family, branch


def test_period_doubling_of_the_two_well_duffing_oscillator(two_well):
    family, branch = two_well
    found = branch.bifurcations()
    assert [label for label, _, _ in found] == ["period-doubling"]
    _, gamma, mu = found[0]
    # tests/test_periodic.py brackets it in (0.262, 0.268).
    assert 0.262 < gamma < 0.268
    assert np.min(np.abs(mu + 1)) < 1e-6
    # The same by bisection on the largest multiplier of the orbit at fixed gamma (the
    # first point of a branch), 40 halvings.
    lo, hi = 0.26, 0.27
    u = branch.state[int(branch.bifurcation_index[0])]
    one = ContinuationOptions(max_points=1, samples=0)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        at = continue_orbits(family, mid, 0.30, u, options=one)
        lo, hi = (mid, hi) if float(at.multipliers[0, 0].real) > -1 else (lo, mid)
    assert abs(gamma - lo) < 1e-7
    stable = np.asarray(branch.stable)
    past = np.asarray(branch.parameter) > gamma
    assert stable[~past].all() and not stable[past].any()
    assert np.all(np.asarray(branch.stability_code)[past] == 1)  # "period-doubling"


# ~5 s: compiles the map over two periods
@pytest.mark.slow(
    repeats="test_continuation.py::test_period_doubling_of_the_two_well_duffing_oscillator"
)
def test_switch_to_the_period_doubled_branch(two_well):
    family, branch = two_well
    gamma = branch.bifurcation_parameter[0]
    options = ContinuationOptions(samples=0)
    doubled = jg.switch_period_doubling(family, branch, 0, 0.30, options=options)
    assert doubled.n_periods == 2 and doubled.status == "reached stop"
    # It leaves the flip: next to it a multiplier near +1 (the pitchfork of the doubled map).
    p = np.asarray(doubled.parameter)
    assert 0 < p[0] - gamma < 1e-3 and abs(abs(doubled.multipliers[0, 0]) - 1) < 0.05
    # Liouville over two periods: det M = exp(-0.3 * 2T).
    np.testing.assert_allclose(
        np.prod(np.asarray(doubled.multipliers), 1).real,
        np.exp(-0.3 * 2 * 2 * np.pi / 1.2),
        rtol=1e-8,
    )
    # At gamma = 0.28 its orbit is the stable period-2 motion of tests/test_periodic.py, two
    # Poincare points apart from the (unstable) period-1 orbit.
    one_point = ContinuationOptions(max_points=1, samples=0)

    def orbit_at(b, gamma):  # Newton at gamma from the nearest point of branch b
        k = int(np.argmin(np.abs(np.asarray(b.parameter) - gamma)))
        start = continue_orbits(
            family, gamma, 0.30, b.state[k], options=one_point, n_periods=b.n_periods
        )
        return start.state[0], bool(start.stable[0])

    (two, two_stable), (one, one_stable) = orbit_at(doubled, 0.28), orbit_at(branch, 0.28)
    assert two_stable and not one_stable
    assert float(jnp.max(jnp.abs(two - one))) > 0.05
    # Its own period doubling, the next of the cascade, after 0.28.
    found = doubled.bifurcations()
    assert [label for label, _, _ in found] == ["period-doubling"]
    assert 0.28 < found[0][1] < 0.29 and np.min(np.abs(found[0][2] + 1)) < 1e-6
    kinds = jnp.zeros_like(branch.bifurcation_kind)  # call the flip a fold
    as_fold = eqx.tree_at(lambda b: b.bifurcation_kind, branch, kinds)
    with pytest.raises(ValueError, match="not a period doubling"):
        jg.switch_period_doubling(family, as_fold, 0, 0.30)


def _with_force(family, value):
    return eqx.tree_at(lambda f: f.vector_field.force, family, value)


def test_fold_curve_in_the_forcing_goes_round_the_cusp():
    alpha, family = 0.1, duffing_family(0.1)  # hardening (softening is its mirror)
    branch = continue_orbits(
        family, 0.8, 1.2, jnp.zeros(2), options=ContinuationOptions(step=0.02, max_step=0.05)
    )
    options = ContinuationOptions(step=0.02, max_step=0.1, max_points=100)
    curve = jg.continue_fold(family, _with_force, branch, 0, FORCE, 0.0, options=options)
    # From the first fold down in force to the cusp, where the two folds meet, and back up
    # along the other: it ends at the branch's second fold (measured 6e-12).
    (_, first, _), (_, other, _) = branch.bifurcations()
    assert curve.status == "returned to start"
    assert abs(float(curve.parameter[0]) - first) < 1e-12
    assert abs(float(curve.parameter2[-1]) - FORCE) < 1e-12
    assert abs(float(curve.parameter[-1]) - other) < 1e-8
    mu = np.asarray(curve.multipliers)
    assert np.all(np.min(np.abs(mu - 1), 1) < 1e-7)  # a fold at every point
    # The cusp: the smallest force on the curve against harmonic balance's (the force
    # below which its folds vanish, by bisection): measured 0.0131403 against 0.0131523.
    lo, hi = 0.010, FORCE
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if harmonic_balance_folds(alpha, force=mid) else (mid, hi)
    assert abs(float(curve.parameter2.min()) - hi) < 5e-5
    # A point of the curve is a fold of the one-parameter branch at its force (3e-12).
    k = 1
    force = float(curve.parameter2[k])
    at = continue_orbits(
        duffing_family(alpha, force=force),
        0.8,
        1.2,
        jnp.zeros(2),
        options=ContinuationOptions(step=0.02, max_step=0.05, samples=0),
    )
    folds = [p for label, p, _ in at.bifurcations() if label == "fold"]
    assert min(abs(p - float(curve.parameter[k])) for p in folds) < 1e-8
    with pytest.raises(ValueError, match="not a fold"):
        kinds = jnp.ones_like(branch.bifurcation_kind)
        flipped = eqx.tree_at(lambda b: b.bifurcation_kind, branch, kinds)
        jg.continue_fold(family, _with_force, flipped, 0, FORCE, 0.0)


class DampedTwoWellDuffing(eqx.Module):
    """x'' + delta x' - x + x^3 = gamma cos(1.2 t): `TwoWellDuffing` with its damping a
    field."""

    gamma: jax.Array
    delta: jax.Array

    def __call__(self, t, u, args):
        x, v = u[0], u[1]
        return jnp.stack([v, -self.delta * v + x - x**3 + self.gamma * jnp.cos(1.2 * t)])


def _with_delta(family, value):
    return eqx.tree_at(lambda f: f.vector_field.delta, family, value)


def test_period_doubling_curve_in_the_damping():
    def family_at(delta):
        vf = DampedTwoWellDuffing(jnp.asarray(0.2), jnp.asarray(delta))
        return jg.ForcedFamily(vf, where=_gamma, period=2 * np.pi / 1.2)

    options = ContinuationOptions(samples=0)
    branch = continue_orbits(family_at(0.3), 0.20, 0.30, jnp.asarray([1.0, 0.0]), options=options)
    ((label, flip, _),) = branch.bifurcations()
    assert label == "period-doubling" and abs(flip - 0.26558) < 1e-4
    curve_options = ContinuationOptions(step=0.05, max_step=0.2, max_points=40)
    curve = jg.continue_period_doubling(
        family_at(0.3), _with_delta, branch, 0, 0.3, 0.25, options=curve_options
    )
    assert isinstance(curve, jg.FoldCurve) and curve.kind == "period-doubling"
    assert curve.status == "reached stop"
    gamma, delta = np.asarray(curve.parameter), np.asarray(curve.parameter2)
    assert abs(gamma[0] - flip) < 1e-8 and delta[0] == 0.3 and abs(delta[-1] - 0.25) < 1e-12
    # Less damping, an earlier flip (measured: gamma 0.26558 -> 0.23947 at delta 0.25).
    assert np.all(np.diff(gamma) < 0) and gamma[-1] < flip - 0.02
    # A multiplier -1 at every point (measured 7e-10), and Liouville: det M = exp(-delta T)
    # (measured 6e-11 relative).
    mu = np.asarray(curve.multipliers)
    assert np.all(np.min(np.abs(mu + 1), 1) < 1e-7)
    np.testing.assert_allclose(np.prod(mu, 1).real, np.exp(-delta * 2 * np.pi / 1.2), rtol=1e-8)
    # Each of three points of the curve is the period doubling that the one-parameter
    # branch in gamma at its damping locates (measured 1.2e-11 or less at every point).
    for k in (1, len(gamma) // 2, len(gamma) - 1):
        at = continue_orbits(
            family_at(delta[k]), 0.20, 0.30, jnp.asarray([1.0, 0.0]), options=options
        )
        flips = [p for label, p, _ in at.bifurcations() if label == "period-doubling"]
        assert len(flips) == 1 and abs(flips[0] - gamma[k]) < 1e-7, (delta[k], flips, gamma[k])
    with pytest.raises(ValueError, match="not a period doubling"):
        kinds = jnp.zeros_like(branch.bifurcation_kind)
        as_fold = eqx.tree_at(lambda b: b.bifurcation_kind, branch, kinds)
        jg.continue_period_doubling(family_at(0.3), _with_delta, as_fold, 0, 0.3, 0.25)


# compiles the map over four periods
@pytest.mark.slow(
    repeats="test_continuation.py::test_period_doubling_of_the_two_well_duffing_oscillator"
)
def test_period_doubling_cascade(two_well):
    family, branch = two_well
    options = ContinuationOptions(samples=0)
    flips = [float(branch.bifurcation_parameter[0])]
    for _ in range(2):
        branch = jg.switch_period_doubling(family, branch, 0, 0.30, options=options)
        flips.append(float(branch.bifurcation_parameter[0]))
    assert branch.n_periods == 4
    # Measured 0.26558, 0.28669, 0.29109: the first Feigenbaum ratio 4.8 (4.669 in the
    # limit of the cascade).
    ratio = (flips[1] - flips[0]) / (flips[2] - flips[1])
    assert 4.0 < ratio < 5.5, flips


def test_branch_dataset_round_trip(tmp_path, duffing):
    _, _, branch = duffing
    ds = branch.to_dataset()
    assert ds.sizes["point"] == branch.parameter.shape[0] and ds.sizes["bifurcation"] == 2
    kinds = [BIFURCATION_LABELS[k] for k in ds["bifurcation_kind"].values]
    assert kinds == ["fold", "fold"]
    mu = ds["multipliers_real"].values + 1j * ds["multipliers_imag"].values
    np.testing.assert_array_equal(mu, np.asarray(branch.multipliers))
    jg.save_sweep(ds, tmp_path / "branch.nc")
    import xarray as xr

    xr.testing.assert_identical(jg.load_sweep(tmp_path / "branch.nc"), ds)


def test_options_and_inputs_are_checked():
    with pytest.raises(ValueError, match="min_step <= step <= max_step"):
        ContinuationOptions(step=1.0, max_step=0.1)
    with pytest.raises(ValueError, match="rtol"):
        ContinuationOptions(rtol=0.0)
    family = duffing_family(0.1)
    with pytest.raises(ValueError, match="differ"):
        continue_orbits(family, 1.0, 1.0, jnp.zeros(2))
    with pytest.raises(ValueError, match="state vector"):
        continue_orbits(family, 0.8, 1.0, jnp.zeros((2, 2)))
    branch = continue_orbits(
        family, 1.0, 0.9, jnp.zeros(2), options=ContinuationOptions(max_points=3, samples=0)
    )
    assert branch.status == "max_points" and branch.parameter.shape == (3,)
    assert np.all(np.diff(np.asarray(branch.parameter)) < 0)  # downward from start


def test_orbits_at_finds_every_coexisting_orbit(duffing):
    alpha, family, branch = duffing
    lo, hi = sorted(p for _, p, _ in branch.bifurcations())
    inside = 0.5 * (lo + hi)
    values = [0.9, inside, 1.1]
    crossings = jg.orbits_at(family, branch, values, batch=1)  # the compiled corrector
    counts = np.bincount(np.asarray(crossings.value_index), minlength=3)
    assert counts.tolist() == [1, 3, 1]
    # Inside the fold window: two stable orbits and the unstable middle one between them.
    stable = np.asarray(crossings.stable)[np.asarray(crossings.value_index) == 1]
    assert stable.tolist() == [True, False, True]
    # Each is a fixed point of the map at exactly that value, and at the branch's own
    # values the branch's orbits come back.
    np.testing.assert_array_equal(np.asarray(crossings.value), np.repeat(values, counts))
    assert np.all(np.asarray(crossings.residual) < 1e-8)
    again = jg.orbits_at(family, branch, np.asarray(branch.parameter[5:8]), batch=1)
    np.testing.assert_allclose(again.state, branch.state[5:8], rtol=0, atol=1e-9)
    del alpha


# compiles the batched corrector
@pytest.mark.slow(repeats="test_continuation.py::test_orbits_at_finds_every_coexisting_orbit")
def test_orbits_at_in_batches_equals_one_at_a_time(duffing):
    _, family, branch = duffing
    values = np.linspace(0.8, 1.2, 21)
    one = jg.orbits_at(family, branch, values, batch=1)
    many = jg.orbits_at(family, branch, values, batch=16)
    np.testing.assert_array_equal(one.value_index, many.value_index)
    # Side by side, a lane may take one more Newton step than alone (to the tolerance).
    np.testing.assert_allclose(one.state, many.state, rtol=0, atol=1e-9)
    np.testing.assert_allclose(one.multipliers, many.multipliers, rtol=0, atol=1e-8)


@pytest.mark.parametrize(
    "args, message",
    [
        (["speed", "9000", "9000"], "START and STOP must differ"),
        (["speed", "8000", "9000", "--step", "0.5"], "--step 0.5: larger than --max-step"),
        (["speed", "8000", "x"], "STOP: expected a number"),
        (["speed", "8000", "9000", "--set", "backlash=-1e-5"], "backlash must be >= 0"),
        (["speed", "8000", "9000", "--fold", "backlash", "2e-5", "3e-5"], "must bracket it"),
        (["speed", "8000", "9000", "--flip", "backlash", "2e-5", "3e-5"], "--flip backlash"),
        (["speed", "8000", "9000", "--flip", "backlash", "x", "3e-5"], "--flip START2: expected"),
        (
            ["speed", "8000", "9000", "--fold", "backlash", "5e-6", "2e-5"]
            + ["--flip", "mesh_damping_ratio", "0.05", "0.2"],
            "the same second parameter",
        ),
        (["speed", "8000", "9000", "--method", "newton"], "--method 'newton': expected one of"),
        (
            ["speed", "8000", "9000", "--method", "harmonic-balance", "--harmonics", "0"],
            "--harmonics: need at least 1, got 0",
        ),
        (
            ["speed", "8000", "9000", "--method", "harmonic-balance", "--harmonics", "8"]
            + ["--aft-samples", "16"],
            "--aft-samples: 16 time samples cannot resolve 8 harmonics",
        ),
        (["speed", "8000", "9000", "--harmonics", "8"], "--harmonics: only with --method"),
        (["speed", "8000", "9000", "--stability", "hill"], "--stability: only with --method"),
        (
            ["speed", "8000", "9000", "--method", "harmonic-balance", "--stability", "floquet"],
            "--stability 'floquet': expected one of hill, monodromy",
        ),
    ],
)
def test_continue_command_refuses_bad_input(args, message, tmp_path):
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    out = tmp_path / "branch.nc"
    result = CliRunner().invoke(
        app, ["continue", *args, "--preset", "zhang2025_v0", "--out", str(out)]
    )
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0]
    assert list(tmp_path.iterdir()) == []


# ~1-2 min on two busy cores, mostly compiling the pair's corrector
def _jump(dte_peak_to_peak: np.ndarray) -> int:
    """The index `k` of a sweep row's jump (speeds ascending): the largest change between
    the points `k - 1` and `k`."""
    return int(np.argmax(np.abs(np.diff(dte_peak_to_peak)))) + 1


@pytest.mark.claim(
    "continuation of the gear pair's periodic orbits finds the folds where the motion jumps",
    reference="brute-force sweeps up and down in speed (the state carried from point to "
    "point, settled by 300 periods of time integration each), on a 2.5 rpm grid",
    tolerance="each fold inside the grid cell of its jump or the one before it",
)
def test_gear_pair_folds_lie_in_the_hysteresis_of_brute_force_sweeps(preset_v0, hysteresis_sweeps):
    """The pair's branch over 8,750-8,800 rpm has two folds (measured 8,769.28 and
    8,782.56 rpm) bounding a loop where two stable period-1 orbits coexist. Swept up from
    8,750 rpm, the motion stays on the small orbit until its fold and jumps; swept down from
    where the up sweep ended (8,800 rpm, on the other orbit: a sweep down from the static
    equilibrium lands on a third, large orbit), it stays on that orbit until its fold. A
    point just past a fold settles slowly (a multiplier near 1), so a finite transient can
    only delay a jump: each fold lies in the cell of its jump or the cell before it.
    Measured: the up sweep jumps in 8,782.5-8,785, the down sweep in 8,770-8,767.5."""
    branch = jg.continue_response(
        preset_v0, "speed", 8750.0, 8800.0, options=ContinuationOptions(samples=0)
    )
    assert branch.status == "reached stop"
    folds = sorted(speed for label, speed, _ in branch.bifurcations() if label == "fold")
    assert len(folds) == 2, branch.bifurcations()
    low, high = folds
    speeds, up, down = hysteresis_sweeps
    for ds in (up, down):
        assert np.all(ds["motion"].values == 1) and np.all(ds["period"].values == 1)
    up_ptp, down_ptp = up["dte_peak_to_peak"].values, down["dte_peak_to_peak"].values[::-1]
    k = _jump(up_ptp)  # leaves the small orbit between k - 1 and k, past the upper fold
    assert speeds[k - 1] - 2.5 <= high <= speeds[k], (high, speeds[k - 1 : k + 1])
    k = _jump(down_ptp)  # leaves the other orbit between k and k - 1, past the lower fold
    assert speeds[k - 1] <= low <= speeds[k] + 2.5, (low, speeds[k - 1 : k + 1])
    # between the folds the two sweeps are on different orbits (measured 1.3-1.6 um apart)
    inside = (speeds > low) & (speeds < high)
    assert inside.sum() >= 4 and np.all(np.abs(up_ptp[inside] - down_ptp[inside]) > 5e-7)


@pytest.mark.slow(
    repeats="test_continuation.py::test_gear_pair_folds_lie_in_the_hysteresis_of_brute_force_sweeps"
)
def test_continue_command_writes_branch_and_figure(tmp_path):
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    out, figure = tmp_path / "branch.nc", tmp_path / "branch.png"
    args = ["continue", "speed", "8000", "8400", "--preset", "zhang2025_v0"]
    result = CliRunner().invoke(app, [*args, "--out", str(out), "--plot", str(figure)])
    assert result.exit_code == 0, result.output
    assert "ended: reached stop" in result.output
    ds = jg.load_sweep(out)
    speed = ds["parameter"].values
    assert speed[0] == 8000 and abs(speed[-1] - 8400) < 1e-9 and ds.attrs["parameter"] == "speed"
    assert ds["stable"].values.all() and ds.sizes["bifurcation"] == 0  # period-1, stable
    assert ds["orbit_dte"].attrs["units"] == "m" and figure.stat().st_size > 10_000
    # The orbit at 8000 rpm is the one periodic_response finds there.
    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    model = eqx.tree_at(lambda m: m.speed, model, jnp.asarray(8000.0))
    reference = jg.periodic_response(model)
    np.testing.assert_allclose(
        ds["state_at_section"].values[0], reference.state, rtol=0, atol=1e-12
    )


# ~1 min: compiles the pair's fold system
@pytest.mark.slow(
    repeats="test_continuation.py::test_gear_pair_folds_lie_in_the_hysteresis_of_brute_force_sweeps"
)
def test_continue_command_follows_the_folds_in_backlash(tmp_path):
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    out = tmp_path / "branch.nc"
    args = ["continue", "speed", "8700", "8900", "--preset", "zhang2025_v0", "--samples", "0"]
    args += ["--fold", "backlash", "5e-6", "1.5e-5", "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    ds = jg.load_sweep(out)
    assert ds.sizes["fold_curve"] == 2 and ds.attrs["parameter2"] == "backlash"
    speed = ds["fold_curve_parameter"].values
    backlash = ds["fold_curve_parameter2"].values
    # The narrow loop's orbits never touch the back flank: the backlash only shifts the
    # deflection, and the folds do not move (to 1e-6 rpm) from 5 to 15 um. They are the
    # located folds to 1e-3 rpm (measured 2.7e-4: at the Newton tolerance, rtol 1e-8, a
    # fold's speed is resolved to about that).
    for k, fold in enumerate(sorted(ds["bifurcation_parameter"].values, reverse=True)):
        ok = np.isfinite(speed[k])
        assert np.nanmin(backlash[k]) == 5e-6 and np.nanmax(backlash[k]) == 1.5e-5
        assert np.ptp(speed[k][ok]) < 1e-6
        np.testing.assert_allclose(speed[k][ok], fold, rtol=0, atol=1e-3)


# ~2 min: the branch through both folds and the pair's flip system
@pytest.mark.slow(
    repeats="test_continuation.py::test_gear_pair_folds_lie_in_the_hysteresis_of_brute_force_sweeps"
)
def test_continue_command_follows_the_period_doubling_in_backlash(tmp_path):
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    out, figure = tmp_path / "branch.nc", tmp_path / "branch.png"
    args = ["continue", "speed", "8700", "9100", "--preset", "zhang2025_v0", "--samples", "0"]
    args += ["--flip", "backlash", "5e-6", "1.5e-5", "--out", str(out), "--plot", str(figure)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    ds = jg.load_sweep(out)
    kinds = [BIFURCATION_LABELS[k] for k in ds["bifurcation_kind"].values]
    flip = float(ds["bifurcation_parameter"].values[kinds.index("period-doubling")])
    # 9,038.11 rpm: a regression pin (the flip jaxgear located when this test was written)
    assert kinds.count("period-doubling") == 1 and abs(flip - 9038.11) < 0.01
    assert ds.sizes["flip_curve"] == 1 and "fold_curve" not in ds.dims
    speed = ds["flip_curve_parameter"].values[0]
    backlash = ds["flip_curve_parameter2"].values[0]
    ok = np.isfinite(speed)
    assert np.nanmin(backlash) == 5e-6 and np.nanmax(backlash) == 1.5e-5
    # The orbit at this flip never touches the back flank: the flip does not move with the
    # backlash (measured 1.8e-10 rpm over 5-15 um), and it is the located flip (4.5e-7 rpm).
    assert np.ptp(speed[ok]) < 1e-6
    np.testing.assert_allclose(speed[ok], flip, rtol=0, atol=1e-5)
    flips_figure = tmp_path / "branch_flips.png"
    assert flips_figure.stat().st_size > 10_000


# ~2 min: the pair's branch, its fold system and one sweep row
@pytest.mark.slow(
    repeats="test_continuation.py::test_gear_pair_folds_lie_in_the_hysteresis_of_brute_force_sweeps"
)
def test_fold_curve_lies_on_the_boundary_of_the_brute_force_map():
    # The reduced check of benchmarks/bench_two_parameter.py: the large-amplitude orbit's
    # lower fold of zhang2025_v0, followed in backlash from 10 um to 7 um (where it has
    # moved up by 8 rpm), against the row at 7 um of the brute-force speed x backlash map.
    from jaxgear._config._dynamics_config import simulate_options

    cfg = jg.load_config("zhang2025_v0")
    model = jg.dynamics_from_config(cfg)
    options = ContinuationOptions(max_step=0.3, max_points=2000, samples=0)
    branch = jg.continue_response(model, "speed", 8000.0, 9200.0, options=options)
    found = branch.bifurcations()
    folds = [k for k, (label, _, _) in enumerate(found) if label == "fold"]
    fold = min(folds, key=lambda k: found[k][1])  # the large orbit's lower end, 8,493.44
    flip = next(k for k in range(fold + 1, len(found)) if found[k][0] == "period-doubling")
    family, second = jg.ModelFamily(model, "speed"), jg.ModelParameter("backlash")
    curve_options = ContinuationOptions(step=0.02, max_step=0.2, max_points=100)
    curve = jg.continue_fold(family, second, branch, fold, 1e-5, 7e-6, options=curve_options)
    assert curve.status == "reached stop" and abs(float(curve.parameter2[-1]) - 7e-6) < 1e-18
    target = float(curve.parameter[-1])  # measured 8,501.79 rpm
    assert 8495 < target < 8510
    assert np.all(np.min(np.abs(np.asarray(curve.multipliers) - 1), 1) < 1e-7)
    # The map's row: a continuation sweep down from the large orbit at 8,750 rpm (its state
    # at 10 um moved with the static equilibrium), the preset's transient and kept periods;
    # 20 rpm apart down to 8,530 rpm (the large side is period-2 there: at 7 um the large
    # orbit is stable only from its fold to its flip at 8,517 rpm), 10 rpm below.
    at = jg.orbits_at(family, branch, [8750.0], batch=1)
    lo, hi = (int(branch.bifurcation_index[k]) for k in (fold, flip))
    (pick,) = np.flatnonzero((np.asarray(at.segment) >= lo) & (np.asarray(at.segment) <= hi))
    row = second(family, jnp.asarray(7e-6)).base
    y0 = at.state[pick] + row.static_equilibrium() - model.static_equilibrium()
    speeds = np.concatenate([np.arange(8750.0, 8530.0, -20.0), np.arange(8530.0, 8475.0, -10.0)])
    solution = simulate_options(cfg)  # the preset's periods and tolerances
    horizon = jg.Horizon.pop_from(solution)
    ds = jg.sweep(
        row,
        "speed",
        speeds,
        mode="continuation",
        direction="up",  # through the values as given, downward in speed
        chains=1,
        y0=y0,
        lyapunov_periods=0,
        horizon=horizon,
        **solution,
    ).isel(direction=0)
    periodic = (ds["motion"].values == 1) & (ds["period"].values == 1)
    large = periodic & (ds["dte_peak_to_peak"].values > 15e-6)
    small = periodic & ~large
    # Down in speed the row is on the large side (period-2 above the flip, then large
    # period-1) until it jumps to the small orbit: the fold lies in that cell (measured
    # 8,500-8,510 rpm; the period-2 motion ends in 8,510-8,520 rpm).
    (jump,) = np.flatnonzero(small[1:] & ~small[:-1]) + 1
    assert not small[:jump].any() and small[jump:].all() and large[jump - 1]
    assert speeds[jump] <= target <= speeds[jump - 1], (speeds, large, small, target)
    assert np.all(ds["period"].values[: jump - 1] == 2)
