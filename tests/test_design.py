"""Design gradients against central finite differences (periodic steady state and short
horizons), the optimisation loop, bounds, and the flagging of irregular motion."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

import jaxgear as jg
from jaxgear._config._dynamics_config import dynamics_from_config
from jaxgear._design._objectives import (
    IrregularMotionError,
    band_response,
    check_regular,
    compiled_memory,
)
from jaxgear._design._optimise import (
    DesignSpace,
    design_objective,
    max_axial_force,
    optimize,
    value_and_gradient,
)


NAMES = ("helix_angle", "backlash", "mesh_damping_ratio")
LOWER = (np.radians(15.0), 5e-6, 0.03)
UPPER = (np.radians(30.0), 30e-6, 0.15)
# 9000 rpm: period-1 with back-flank contact (backlash matters); 11000 rpm: period-1
# without.
SPEEDS = (9000.0, 11000.0)
START = (np.radians(22.0), 10e-6, 0.05)
OPTIONS = dict(transient_periods=200, samples_per_period=16)


@pytest.fixture(scope="module")
def space():
    model = dynamics_from_config(jg.load_config("zhang2025_v0"))
    return DesignSpace(model, NAMES, jnp.asarray(LOWER), jnp.asarray(UPPER))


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


@pytest.mark.slow  # 47 s; the margin penalty runs in the default suite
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


@pytest.mark.slow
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


@pytest.mark.slow  # ~80 s on two busy cores, mostly compiling the step
def test_optimisation_decreases_the_objective_within_bounds(space):
    result = optimize(
        space,
        jnp.asarray(SPEEDS),
        jnp.asarray(START),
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


@pytest.mark.slow  # ~90 s on two busy cores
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


@pytest.mark.slow  # ~2 min: compiles the optimisation step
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
    assert keys | {"active_bounds", "screened"} <= set(record)
    assert record["objective_optimum"] < record["objective_initial"]
    assert len(json.loads((tmp_path / "h.json").read_text())["steps"]) == 3
