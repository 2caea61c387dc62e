"""The global stage of the design optimisation and its exact bounds: the projected step
and the active bounds, the stability margin's gradient against central differences, the
Sobol screening against a coarser brute-force grid, resuming a screening from its store,
and optimisation from a start that is not period-1 everywhere."""

import json

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

import jaxgear as jg
from jaxgear._config._dynamics_config import dynamics_from_config
from jaxgear._design._objectives import band_response
from jaxgear._design._optimise import (
    DEFAULT_MARGIN,
    DesignSpace,
    margin_penalty,
    optimize,
    penalised_objective,
)
from jaxgear._design._robust import SingleOrbit
from jaxgear._design._screening import (
    ScreeningHorizon,
    band_score,
    evaluate_designs,
    grid_designs,
    screen,
    sobol_designs,
)


NAMES = ("helix_angle", "backlash", "mesh_damping_ratio")
LOWER = (np.radians(15.0), 5e-6, 0.03)
UPPER = (np.radians(30.0), 30e-6, 0.15)
SHORT = ScreeningHorizon(
    transient=120, kept=12, samples_per_period=8, lyapunov=8, lyapunov_transient=2
)


@pytest.fixture(scope="module")
def model():
    return dynamics_from_config(jg.load_config("zhang2025_v0"))


@pytest.fixture(scope="module")
def space(model):
    return DesignSpace(model, NAMES, jnp.asarray(LOWER), jnp.asarray(UPPER))


def test_projected_step_sits_on_the_bound(space):
    unit = jnp.asarray([-0.3, 0.4, 1.7])
    np.testing.assert_array_equal(space.project(unit), [0.0, 0.4, 1.0])
    x = jnp.asarray((np.radians(22.0), 10e-6, 0.15))
    np.testing.assert_allclose(space.to_values(space.to_unit(x)), x, rtol=1e-14)
    # The damping ratio on its upper bound with the gradient pointing down past it is
    # active; the helix angle on its lower bound with the gradient pointing inside is not.
    at = jnp.asarray((np.radians(15.0), 10e-6, 0.15))
    assert space.active_bounds(at, jnp.asarray([-1.0, 0.0, -2.0])) == {
        "mesh_damping_ratio": "upper"
    }
    assert space.active_bounds(at, jnp.asarray([1.0, 0.0, 2.0])) == {"helix_angle": "lower"}
    # Adam on the unit box, projected, stops exactly on the bound (the sigmoid never did).
    opt = optax.adam(0.2)
    u = jnp.asarray([0.5])
    state = opt.init(u)
    for _ in range(10):
        with jax.numpy_dtype_promotion("standard"):  # optax mixes int counts and floats
            updates, state = opt.update(jnp.asarray([-1.0]), state, u)
        u = space.project(optax.apply_updates(u, updates))
    assert float(u[0]) == 1.0


def test_margin_penalty_and_irregular_speeds():
    v = jnp.asarray([-1.0, 0.5, 1.0, 3.0])
    np.testing.assert_allclose(margin_penalty(v), [0.0, 0.25, 1.0, 1 + 2 * np.log(3.0)])
    # smooth to first order at v = 1
    d = jax.vmap(jax.grad(lambda t: margin_penalty(t)))(jnp.asarray([1 - 1e-9, 1 + 1e-9]))
    np.testing.assert_allclose(d, [2.0, 2.0], rtol=1e-6)
    values = jnp.asarray([1.0, 2.0, 3.0])
    radius = jnp.asarray([0.5, 0.995, 1.5])
    use = jnp.asarray([True, True, False])
    value, (objective, extra) = penalised_objective(
        values,
        radius,
        jnp.asarray(0.0),
        use=use,
        successful=jnp.asarray([True, True, True]),
        fallback=jnp.asarray([0.0, 0.0, 9.0]),
    )
    # the finite-horizon value replaces the unstable orbit's; the margin counts at the
    # two speeds beyond 1 - margin, the irregular speed by its fraction
    assert float(objective) == pytest.approx((1 + 2 + 9) / 3)
    v2 = (0.995 - (1 - DEFAULT_MARGIN)) / DEFAULT_MARGIN
    v3 = (1.5 - (1 - DEFAULT_MARGIN)) / DEFAULT_MARGIN
    expected = v2**2 + 1 + 2 * np.log(v3) + 1 / 3
    assert float(extra) == pytest.approx(expected)
    assert float(value) == pytest.approx(float(objective) * (1 + expected))


# ~4 min on two busy cores: compiles second-order forward mode
@pytest.mark.slow(
    repeats="test_design.py::test_band_objective_gradient_against_differences_of_simulate"
)
def test_margin_gradient_matches_central_differences(space):
    """The largest Floquet multiplier modulus, differentiated through the shooting (the
    orbit by the implicit function theorem, the multiplier by its eigenvectors), against
    central differences on a stable design."""
    speeds = jnp.asarray([11000.0])
    x0 = jnp.asarray((np.radians(22.0), 10e-6, 0.10))
    band0 = band_response(space.model(x0), speeds, transient_periods=200, samples_per_period=8)
    assert bool(band0.regular.all())
    guesses = band0.states
    np.testing.assert_allclose(
        band0.spectral_radius, np.abs(np.asarray(band0.multipliers[:, 0])), rtol=1e-12
    )

    # without derivatives (optimize's choice when no margin penalty uses them): the same
    # value, and no derivative
    def plain(u):
        band = band_response(
            space.model(space.to_values(u)),
            speeds,
            guesses=guesses,
            samples_per_period=8,
            radius_derivatives=False,
        )
        return band.spectral_radius[0]

    def radius(u):
        band = band_response(
            space.model(space.to_values(u)), speeds, guesses=guesses, samples_per_period=8
        )
        return band.spectral_radius[0]

    u0 = space.to_unit(x0)
    grad = np.asarray(eqx.filter_jit(jax.jacfwd(radius))(u0))
    h = 1e-4  # of each range; the orbit is smooth to ~1e-11
    pm = jnp.stack([u0 + h * e for e in jnp.eye(3)] + [u0 - h * e for e in jnp.eye(3)])
    r = eqx.filter_jit(jax.vmap(radius))(pm)
    fd = np.asarray((r[:3] - r[3:]) / (2 * h))
    # the helix angle and damping ratio move the multiplier; the backlash (no separation
    # at this speed) does not, to roundoff
    np.testing.assert_allclose(grad[[0, 2]], fd[[0, 2]], rtol=1e-4)
    assert abs(float(grad[1])) < 1e-6 * abs(float(grad[2]))
    assert abs(fd[1]) < 1e-6
    value, derivative = eqx.filter_jit(lambda u: jax.jvp(plain, (u,), (jnp.ones(3),)))(u0)
    assert float(value) == pytest.approx(float(eqx.filter_jit(radius)(u0)), rel=1e-12)
    assert float(derivative) == 0.0


def test_screening_is_not_worse_than_a_coarser_grid_and_resumes(model, tmp_path):
    """A scrambled Sobol sample (16 designs and the box's 4 vertices) against the 3 x 3
    grid of the same box, both through one compiled program of the queue engine; then the
    same evaluation resumed from its store after a chunk is lost."""
    space = DesignSpace(
        model,
        ("helix_angle", "mesh_damping_ratio"),
        jnp.asarray([np.radians(18.0), 0.06]),
        jnp.asarray([np.radians(28.0), 0.14]),
    )
    speeds = np.asarray([9000.0, 11000.0])
    sobol = sobol_designs(space, 16, seed=3)
    grid = grid_designs(space, 3)
    designs = np.concatenate([sobol, grid])  # 29 designs, 58 points
    store = tmp_path / "screen"
    points = evaluate_designs(space, designs, speeds, horizon=SHORT, chunk_size=29, store=store)
    score, objective, irregular = band_score(points)
    assert np.all(np.isfinite(objective)) and np.all(np.asarray(points.status) == 0)
    best_sobol, best_grid = score[: len(sobol)].min(), score[len(sobol) :].min()
    # never worse, to the engine's tolerance (the shared vertex differs by ~1e-8 between
    # the lanes it ran in)
    assert best_sobol <= best_grid * (1 + 1e-6)
    chunks = sorted(store.glob("chunk_*.npz"))
    assert len(chunks) == 2
    chunks[1].unlink()
    again = evaluate_designs(space, designs, speeds, horizon=SHORT, chunk_size=29, store=store)
    np.testing.assert_array_equal(again.dte_rms, points.dte_rms)
    np.testing.assert_array_equal(again.motion, points.motion)
    # screen() ranks by the same score
    result = screen(space, speeds, designs, horizon=SHORT, chunk_size=29, store=store)
    assert result.order[0] == int(np.argmin(score))
    record = result.as_dict()
    assert record["designs"] == 29 and record["points"] == 58
    json.dumps(record)


# ~3 min on two busy cores: compiles the screening and the step
@pytest.mark.slow(
    repeats="test_design.py::test_optimize_lowers_the_band_objective_as_simulate_confirms"
)
def test_optimize_from_an_irregular_start(space):
    """The preset start is not period-1 near the resonance: it is evaluated (finite-horizon
    average and Lyapunov exponent there), screened and refined, not refused."""
    speeds = jnp.asarray([10000.0, 10500.0])
    result = optimize(
        space,
        speeds,
        robust=SingleOrbit(),
        steps=2,
        screen_samples=8,
        refine=1,
        horizon=SHORT,
        transient_periods=120,
        samples_per_period=8,
    )
    start = result.start
    assert start.irregular >= 1
    lyap = np.asarray(start.lyapunov)
    assert np.all(np.isfinite(lyap[~np.asarray(start.use)]))
    assert float(result.objective_optimum) < float(result.objective_initial)
    record = result.as_dict()
    assert {"margin", "active_bounds", "screened"} <= set(record)
    assert record["screened"]["designs"] == 8 + 8
    json.dumps(record)
