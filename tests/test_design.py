"""Design gradients against central finite differences (periodic steady state and short
horizons), the optimisation loop, bounds, and the flagging of irregular motion."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
from helpers import simulated_dte_rms

from jaxgear._design._objectives import (
    IrregularMotionError,
    at_speed,
    band_response,
    check_regular,
    compiled_memory,
)
from jaxgear._design._optimise import (
    DesignSpace,
    design_objective,
    design_terms,
    max_axial_force,
    optimize,
    value_and_gradient,
)
from jaxgear._design._robust import FromRest, SingleOrbit
from jaxgear._sweep._harmonic_balance import HarmonicBalance


NAMES = ("helix_angle", "backlash", "mesh_damping_ratio")
LOWER = (np.radians(15.0), 5e-6, 0.03)
UPPER = (np.radians(30.0), 30e-6, 0.15)
# 9000 rpm: period-1 with back-flank contact (backlash matters); 11000 rpm: period-1
# without.
SPEEDS = (9000.0, 11000.0)
START = (np.radians(22.0), 10e-6, 0.05)
# 8000 and 12000 rpm: period-1 on either side of the resonances, where the motion from rest
# changes smoothly across the design box (measured on a 5 x 4 grid of helix angle and
# damping ratio; at 9000 rpm the motion from rest jumps between coexisting orbits as the
# damping ratio passes 0.05-0.1). The band objective falls by 23 % from 15 to 30 deg.
SMOOTH_SPEEDS = (8000.0, 12000.0)
OPTIONS = dict(transient_periods=200, samples_per_period=16)


@pytest.fixture(scope="module")
def space(preset_v0):
    return DesignSpace(preset_v0, NAMES, jnp.asarray(LOWER), jnp.asarray(UPPER))


@pytest.fixture(scope="module")
def periodic_objective(space):
    f = design_objective(space, jnp.asarray(SPEEDS), **OPTIONS)
    return f, value_and_gradient(f, "periodic"), eqx.filter_jit(lambda z: f(z, None)[0])


def test_bounds_by_projection(space):
    for u in (-3.0, 0.0, 0.5, 1.0, 4.0):
        x = np.asarray(space.to_values(space.project(jnp.full((3,), u))))
        assert np.all(x >= np.asarray(LOWER)) and np.all(x <= np.asarray(UPPER))
    x = jnp.asarray(START)
    np.testing.assert_allclose(space.to_values(space.to_unit(x)), x, rtol=1e-12)
    with pytest.raises(ValueError, match="design variable .no_such_field."):
        DesignSpace(space.base, ("no_such_field",), jnp.zeros(1), jnp.ones(1))
    with pytest.raises(ValueError, match="upper bound"):
        DesignSpace(space.base, ("backlash",), jnp.ones(1), jnp.zeros(1))


def test_helix_angle_moves_the_stiffness(space):
    a = space.model(jnp.asarray(START))
    b = space.model(jnp.asarray((np.radians(25.0), *START[1:])))
    assert float(b.stiffness.mean) != pytest.approx(float(a.stiffness.mean), rel=1e-4)
    assert float(b.mesh_direction()[1]) > float(a.mesh_direction()[1])  # more axial force


def _simulated_band_objective(space, unit, transient_periods=600):
    """The band objective (mean over SMOOTH_SPEEDS of the DTE's RMS) of the design `unit`, from
    `simulate` started at the static equilibrium: the DTE of a window of 4 kept periods,
    16 samples each, its RMS by NumPy. Another road than the objective's: a transient solve
    instead of shooting for the orbit, no sensitivities."""
    model = space.model(space.to_values(jnp.asarray(unit)))
    rms = [
        simulated_dte_rms(
            at_speed(model, speed),
            transient_periods=transient_periods,
            kept_periods=4,
            samples_per_period=16,
        )
        for speed in SMOOTH_SPEEDS
    ]
    return float(np.mean(rms))


@pytest.fixture(scope="module")
def optimized(space):
    """`optimize`: four Adam steps from 15 deg (the lower bound) on SMOOTH_SPEEDS, without
    the margin penalty, each design's figure that of the motion reached from rest
    (`FromRest`: a search of one member, the static equilibrium, at every step). One run
    for the two claims below: compiling its evaluator (the band terms and their Jacobian
    by `jax.jacfwd` through the shooting solve) is most of their cost."""
    return _optimize_from_15_degrees(space)


def _optimize_from_15_degrees(space, **options):
    start = jnp.asarray((np.radians(15.0), 10e-6, 0.05))
    return optimize(
        space,
        jnp.asarray(SMOOTH_SPEEDS),
        start,
        robust=FromRest(),
        steps=4,
        optimiser=optax.adam(0.25),
        margin_weight=0.0,
        **OPTIONS,
        **options,
    )


@pytest.mark.claim(
    "the gradient of a band objective through the dynamics (helix angle, backlash, mesh "
    "damping ratio), as `optimize` steps with it",
    reference="central differences of the same objective computed by `simulate` from the "
    "static equilibrium (600 transient periods) and NumPy",
    tolerance="rtol 1e-3 (+ 1e-3 of the largest component); the values rtol 1e-6",
)
def test_band_objective_gradient_against_differences_of_simulate(space, optimized):
    """The gradient of `optimize`'s first step (its history holds it, per SI design value)
    against central differences of the band objective that `simulate` gives from rest."""
    history = optimized.history
    z = space.to_unit(history.values[0])
    assert int(history.irregular[0]) == 0 and float(history.penalty[0]) == 0.0
    value = float(history.objective[0])
    grad = np.asarray(history.gradient[0] * (space.upper - space.lower))  # in the unit box
    # the orbit's figure is the settled simulation's
    assert value == pytest.approx(_simulated_band_objective(space, z), rel=1e-6)
    h = 2e-4  # of each variable's range
    fd = np.asarray(
        [
            (
                _simulated_band_objective(space, z.at[i].add(h))
                - _simulated_band_objective(space, z.at[i].add(-h))
            )
            / (2 * h)
            for i in range(len(NAMES))
        ]
    )
    assert np.all(np.abs(grad) > 0)
    np.testing.assert_allclose(grad, fd, rtol=1e-3, atol=1e-3 * np.max(np.abs(fd)))


@pytest.mark.slow(
    repeats="test_design.py::test_band_objective_gradient_against_differences_of_simulate"
)
def test_periodic_gradient_matches_central_differences(space, periodic_objective):
    _, g, fj = periodic_objective
    z = space.to_unit(jnp.asarray(START))
    value, grad, (_, _, band) = g(z, None)
    assert bool(jnp.all(band.regular))
    h = 2e-4  # of each range; the periodic objective is smooth to ~1e-11 relative
    fd = np.asarray([(fj(z.at[i].add(h)) - fj(z.at[i].add(-h))) / (2 * h) for i in range(3)])
    # All three, the helix angle included: the TVMS series is the exact Fourier integral of
    # the piecewise-smooth TVMS, so it is smooth in the helix angle.
    np.testing.assert_allclose(grad, fd, rtol=2e-5, atol=1e-6 * abs(float(value)))


@pytest.mark.slow(
    repeats="test_design.py::test_band_objective_gradient_against_differences_of_simulate"
)
def test_short_horizon_gradient_matches_central_differences(space):
    f = design_objective(
        space,
        jnp.asarray([9000.0]),
        method="transient",
        transient_periods=4,
        kept_periods=4,
        samples_per_period=16,
        stepsize_controller=diffrax.ConstantStepSize(),
    )
    g = value_and_gradient(f, "transient")
    fj = eqx.filter_jit(lambda z: f(z, None)[0])
    z = space.to_unit(jnp.asarray(START))
    value, grad, _ = g(z, None)
    # A small step: the smoothed dead zone curves on the scale of its width (0.1 um), and
    # 1e-6 of the range is 2.5e-11 m of backlash. Fixed steps keep roundoff the only noise.
    h = 1e-6
    fd = np.asarray([(fj(z.at[i].add(h)) - fj(z.at[i].add(-h))) / (2 * h) for i in range(3)])
    # Fixed steps (simulate's dt0 = T / 64) make the discrete solution smooth in the
    # design, so FD and the reverse-mode gradient of it agree, helix angle included.
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * abs(float(value)))
    memory = compiled_memory(lambda z: jax.grad(lambda z: f(z, None)[0])(z), z)
    # XLA on CPU reports all four; the gradient's work space holds at least the kept
    # window of the forward solve ((4 * 16 + 1) samples of 10 float64 states).
    assert set(memory) == {"temp", "argument", "output", "generated_code"}
    assert memory["argument"] == memory["output"] == z.nbytes
    assert memory["temp"] >= (4 * 16 + 1) * 10 * 8


BALANCE = HarmonicBalance(harmonics=32)
"""32 harmonics for a design in the helix angle: the angle moves the stiffness's high
harmonics, and the band's derivative in it is 0.8 % off with 16 (6e-3 with 8, 2e-7 with
32, against shooting's)."""


@pytest.mark.claim(
    "the design band by harmonic balance (`orbits=HarmonicBalance(24)`): its figures, spectral "
    "radii and their gradients in the backlash and the mesh damping ratio",
    reference="the band by shooting (the period map and its own implicit-function "
    "derivatives); central differences of the balance's band",
    tolerance="figures and radii rtol 1e-6 (measured 1e-9); gradients 1e-5 of each row's "
    "largest, against shooting's (measured 1.3e-7) and the differences",
)
def test_band_by_harmonic_balance_is_the_band_by_shooting(preset_v0):
    """24 harmonics: the figures sample 16 times a mesh period, which folds the 16th
    harmonic onto the mean, and with 16 the damping ratio's derivative is 7e-5 off."""
    names = ("backlash", "mesh_damping_ratio")
    space = DesignSpace(preset_v0, names, jnp.asarray(LOWER[1:]), jnp.asarray(UPPER[1:]))
    speeds = jnp.asarray(SMOOTH_SPEEDS)
    z = space.to_unit(jnp.asarray(START[1:]))

    def figures(orbits):
        """`u -> (jacobian, (figures, band))`, one compiled program."""
        terms = design_terms(space, speeds, orbits=orbits, **OPTIONS)

        def f(u):
            (values, radius, _), band = terms(u, None)
            out = jnp.concatenate([values, radius])
            return out, (out, band)

        return jax.jit(jax.jacfwd(f, has_aux=True))

    shot, balanced = figures(None), figures(HarmonicBalance(24))
    (shot_jacobian, (a, band_a)), (j, (b, band_b)) = shot(z), balanced(z)
    assert bool(jnp.all(band_b.regular))
    np.testing.assert_array_equal(band_b.stability_code, band_a.stability_code)
    np.testing.assert_allclose(b, a, rtol=1e-6)
    size = np.abs(j).max(1)[:, None]
    np.testing.assert_allclose(j / size, np.asarray(shot_jacobian) / size, rtol=0, atol=1e-5)
    h = 1e-4
    fd = np.stack(
        [
            (balanced(z.at[i].add(h))[1][0] - balanced(z.at[i].add(-h))[1][0]) / (2 * h)
            for i in range(2)
        ],
        1,
    )
    np.testing.assert_allclose(j / size, fd / size, rtol=0, atol=1e-5)
    with pytest.raises(ValueError, match="orbits apply to method='periodic' only"):
        band_response(preset_v0, speeds, method="transient", orbits=BALANCE)


@pytest.fixture(scope="module")
def optimized_by_balance(space):
    """`optimized` with each attractor's orbit solved by harmonic balance (`BALANCE`)."""
    return _optimize_from_15_degrees(space, orbits=BALANCE)


@pytest.mark.slow(repeats="test_design.py::test_band_by_harmonic_balance_is_the_band_by_shooting")
def test_optimize_by_harmonic_balance_steps_as_shooting(space, optimized, optimized_by_balance):
    """The `optimized` run with harmonic balance for its orbits takes the same steps (the
    designs within 1e-6 of each range at every step), and `simulate` from rest confirms the
    objective at its optimum."""
    a, b = optimized.history, optimized_by_balance.history
    span = np.asarray(space.upper - space.lower)
    np.testing.assert_allclose(np.asarray(b.values) / span, np.asarray(a.values) / span, atol=1e-6)
    np.testing.assert_allclose(b.objective, a.objective, rtol=1e-6)
    after = _simulated_band_objective(
        space, space.to_unit(jnp.asarray(optimized_by_balance.optimum))
    )
    assert float(optimized_by_balance.objective_optimum) == pytest.approx(after, rel=1e-6)


@pytest.mark.claim(
    "`optimize` lowers the band objective of a design",
    reference="`simulate` from the static equilibrium at the first and the final design, "
    "RMS by NumPy",
    tolerance="at least 10 % lower by both; the reported objectives rtol 1e-6 of simulate's",
)
def test_optimize_lowers_the_band_objective_as_simulate_confirms(space, optimized):
    """The `optimized` run: the objective optimize reports falls by at least 10 %, and so
    does the same figure from simulate started at rest, at the designs optimize returns
    (measured: 23 % between 15 and 30 deg)."""
    result = optimized
    assert result.status == "completed"
    first, last = (space.to_unit(jnp.asarray(v)) for v in (result.initial, result.optimum))
    before, after = (_simulated_band_objective(space, z) for z in (first, last))
    assert after <= 0.9 * before, (before, after)
    assert float(result.objective_optimum) <= 0.9 * float(result.objective_initial)
    assert float(result.objective_initial) == pytest.approx(before, rel=1e-6)
    assert float(result.objective_optimum) == pytest.approx(after, rel=1e-6)


@pytest.mark.slow(
    repeats="test_design.py::test_optimize_lowers_the_band_objective_as_simulate_confirms"
)
def test_optimisation_decreases_the_objective_within_bounds(space):
    result = optimize(
        space,
        jnp.asarray(SPEEDS),
        jnp.asarray(START),
        robust=SingleOrbit(),
        steps=4,
        optimiser=optax.adam(0.05),
        constraints=(max_axial_force(2000.0),),
        **OPTIONS,
    )
    h = result.history
    assert h.objective.shape == (5,) and h.values.shape == (5, 3) and h.gradient_norm.shape == (5,)
    assert h.spectral_radius.shape == (5,) and h.irregular.shape == (5,)
    assert result.status == "completed"
    assert float(h.objective[-1]) < float(h.objective[0])
    assert float(result.objective_optimum) <= float(result.objective_initial)
    values = np.asarray(h.values)
    assert np.all(values >= np.asarray(LOWER)) and np.all(values <= np.asarray(UPPER))
    record = result.as_dict()
    assert set(record) >= {
        "initial",
        "optimum",
        "objective_initial",
        "objective_optimum",
        "steps",
        "margin",
        "active_bounds",
        "screened",
    }
    assert record["screened"] is None
    assert len(record["steps"]) == 5


# ~90 s on two busy cores
@pytest.mark.slow(repeats="test_design_screening.py::test_margin_penalty_and_irregular_speeds")
def test_irregular_motion_is_flagged(space):
    # At the preset design, near the 3.4 kHz resonance (about 9,700 rpm), the motion at
    # 10000 and 10500 rpm is not period-1 (no orbit near the attractor, or a period-1 orbit
    # with a multiplier beyond -1, depending on the transient's end state).
    model = space.base
    options = dict(transient_periods=300, samples_per_period=16)
    band = band_response(model, jnp.asarray([10000.0, 10500.0]), **options)
    regular = np.asarray(band.regular)
    assert not regular.all()
    with pytest.raises(IrregularMotionError, match="rpm: (unstable orbit|no periodic orbit)"):
        check_regular(band)
    # the refinement's objective takes the finite-horizon average there instead


# ~2 min: compiles the optimisation step
@pytest.mark.slow(
    repeats="test_design.py::test_optimize_lowers_the_band_objective_as_simulate_confirms"
)
def test_cli_optimize_json(tmp_path):
    """`jaxgear optimize --json` prints the documented keys, the history file holds every
    step, and one step from a regular start lowers the objective."""
    import json

    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    args = [
        "optimize",
        "--preset",
        "zhang2025_v0",
        "--set",
        "mesh_damping_ratio=0.14",
        "--speeds",
        "8000,11000",
        "--steps",
        "2",
        "--screen",
        "0",
        "--json",
        "--out",
        str(tmp_path / "h.json"),
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    record = json.loads(result.stdout.strip().splitlines()[-1])
    keys = {"initial", "optimum", "objective_initial", "objective_optimum", "steps", "margin"}
    assert keys | {"active_bounds", "screened", "attractors"} <= set(record)
    assert record["robust"] == "worst" and len(record["attractors"]) == 2
    assert record["objective_optimum"] < record["objective_initial"]
    assert len(json.loads((tmp_path / "h.json").read_text())["steps"]) == 3
