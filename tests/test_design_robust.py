"""Design over what the gearbox does: the attractor choices' band figures at a speed where two
orbits coexist, each against `simulate` from that attractor's state (or from rest), the
worst attractor's gradient against central differences of `simulate`, and the choices'
weights."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import simulated_dte_rms

import jaxgear as jg
from jaxgear._design._objectives import at_speed
from jaxgear._design._optimise import DesignSpace, optimize
from jaxgear._design._robust import (
    AttractorSearch,
    BasinWeighted,
    FromRest,
    SingleOrbit,
    WorstAttractor,
)


# inside the narrow hysteresis loop of zhang2025_v0 (8,750-8,800 rpm): the orbits of the up
# and down sweeps coexist here (test_attractors.py)
SPEED = 8777.5
SEARCH = AttractorSearch(members=8, seeds=0, slots=3)
OPTIONS = dict(steps=0, margin_weight=0.0, irregular_weight=0.0)
BAND = dict(transient_periods=200, samples_per_period=16)


@pytest.fixture(scope="module")
def space(preset_v0):
    lower, upper = jnp.asarray([0.03]), jnp.asarray([0.15])
    return DesignSpace(preset_v0, ("mesh_damping_ratio",), lower, upper)


def _simulated_rms(space, damping, y0=None):
    """RMS DTE at SPEED of the design `damping` by `simulate` from `y0` (SI; default the
    static equilibrium, `simulate`'s start): 600 transient periods, then 4 kept periods of
    16 samples, the RMS by NumPy. Another road than the design code's (no shooting, no
    search)."""
    model = at_speed(space.model(jnp.asarray([damping])), SPEED)
    return simulated_dte_rms(
        model, y0, transient_periods=600, kept_periods=4, samples_per_period=16
    )


@pytest.fixture(scope="module")
def worst(space):
    return optimize(space, [SPEED], robust=WorstAttractor(SEARCH), **OPTIONS, **BAND)


@pytest.mark.claim(
    "robust design: the band figure of the worst attractor found, and its gradient",
    reference="`simulate` from each attractor's state (600 transient periods) and NumPy; "
    "central differences of the same",
    tolerance="values rtol 1e-5; gradient rtol 1e-3",
)
def test_worst_attractor_is_the_loudest_state_that_simulate_settles_in(space, worst):
    """At a speed with two coexisting orbits the worst-attractor objective is the louder
    one's RMS DTE, as `simulate` from each found attractor's state gives it, and its
    gradient is the central difference of that simulation's figure."""
    start = worst.start
    records = start.attractors[0]
    assert len(records) >= 2
    states = np.asarray(start.guesses[0])
    damping = float(worst.initial[0])
    figures = [_simulated_rms(space, damping, s) for s in states[np.isfinite(states[:, 0])]]
    # two distinct motions, one louder by more than the tolerance of the comparison
    assert max(figures) > 1.01 * min(figures), figures
    assert float(start.objective) == pytest.approx(max(figures), rel=1e-5)
    assert start.irregular == 0 and float(start.penalty) == 0.0
    loud = states[int(np.argmax(figures))]
    h = 1e-3  # of the range 0.03-0.15
    step = h * 0.12
    up, down = (_simulated_rms(space, damping + s, loud) for s in (step, -step))
    fd = (up - down) / (2 * step)  # per unit damping ratio
    assert float(start.gradient[0]) / 0.12 == pytest.approx(fd, rel=1e-3)  # unit box -> SI


def test_from_rest_and_basin_weighted_figures(space, worst):
    """`FromRest` takes the motion that `simulate` reaches from rest; `BasinWeighted` the
    figures weighted by the basin fractions, between the quietest and the loudest."""
    rest = optimize(
        space,
        [SPEED],
        robust=FromRest(AttractorSearch(members=1, seeds=0, slots=3)),
        **OPTIONS,
        **BAND,
    )
    damping = float(worst.initial[0])
    assert float(rest.start.objective) == pytest.approx(_simulated_rms(space, damping), rel=1e-5)
    basin = optimize(space, [SPEED], robust=BasinWeighted(SEARCH), **OPTIONS, **BAND)
    records = basin.start.attractors[0]
    fractions = np.asarray([r["basin_fraction"] for r in records])
    figures = np.asarray([r["dte_rms"] for r in records])
    assert fractions.sum() == pytest.approx(1.0)
    assert figures.min() <= float(basin.start.objective) <= float(worst.start.objective)
    assert float(basin.start.objective) == pytest.approx(fractions @ figures, rel=1e-2)


def test_the_choices_weights():
    """Worst: the largest valid figure; basin: the valid fractions normalised; rest: the slot
    reached from rest; padding never weighs."""
    figures = np.asarray([[1.0, 3.0, 9.0], [2.0, np.nan, 1.0]])
    fraction = np.asarray([[0.5, 0.5, 0.0], [0.25, 0.0, 0.75]])
    rest = np.asarray([[True, False, False], [False, False, True]])
    valid = np.asarray([[True, True, False], [True, False, True]])
    np.testing.assert_array_equal(
        WorstAttractor().weights(figures, fraction, rest, valid), [[0, 1, 0], [1, 0, 0]]
    )
    np.testing.assert_allclose(
        BasinWeighted().weights(figures, fraction, rest, valid), [[0.5, 0.5, 0], [0.25, 0, 0.75]]
    )
    np.testing.assert_array_equal(
        FromRest().weights(figures, fraction, rest, valid), [[1, 0, 0], [0, 0, 1]]
    )
    assert SingleOrbit().search is None and FromRest().search.members == 1


def test_bad_choices_are_refused(space):
    with pytest.raises(ValueError, match="robust must be an attractor choice"):
        optimize(space, [SPEED], robust="worst", steps=0)
    with pytest.raises(ValueError, match="needs method='periodic'"):
        optimize(space, [SPEED], robust=WorstAttractor(), method="transient", steps=0)
    with pytest.raises(ValueError, match="measure 'dynamic_factor'"):
        optimize(space, [SPEED], robust=WorstAttractor(), measure="dynamic_factor", steps=0)
    with pytest.raises(ValueError, match="members must be an integer >= 1"):
        AttractorSearch(members=0)
    with pytest.raises(ValueError, match="seeds must be an integer >= 0"):
        AttractorSearch(seeds=-1)


def test_a_screening_integrates_each_member_from_its_own_start(space):
    """Screening members: each row of `evaluate_designs(members=4)` is the finite-horizon
    motion from its own initial state (the static equilibrium first, then the box's draws),
    as `simulate` from that state gives it; `WorstAttractor` ranks a design by its loudest
    member, `FromRest` by the first."""
    from jaxgear._design._screening import (
        ScreeningHorizon,
        _drawn_starts,
        band_score,
        evaluate_designs,
    )

    horizon = ScreeningHorizon(transient=200, kept=16, lyapunov=0)  # the RMS needs no exponent
    design = np.asarray([[0.05]])
    points = evaluate_designs(space, design, [SPEED], members=4, horizon=horizon)
    dte = np.asarray(points.dte_rms)
    assert dte.shape == (1, 1, 4)
    starts = _drawn_starts(space.base, [SPEED], 4, 0)[0]
    assert np.all(np.isnan(starts[0])) and np.all(np.isfinite(starts[1:]))
    model = at_speed(space.model(jnp.asarray(design[0])), SPEED)
    for k, y0 in enumerate(starts):
        rms = simulated_dte_rms(
            model,
            None if k == 0 else y0,
            transient_periods=200,
            kept_periods=16,
            samples_per_period=16,
            with_end=True,  # as the engine's statistics
        )
        assert dte[0, 0, k] == pytest.approx(rms, rel=2e-3), k
    _, worst, _ = band_score(points, robust=WorstAttractor())
    _, rest, _ = band_score(points, robust=FromRest())
    assert worst[0] == pytest.approx(dte.max()) and rest[0] == pytest.approx(dte[0, 0, 0])


def test_the_optimum_is_given_as_the_design_holds_its_bodies():
    """`zhang2025` derives its gears' inertias from the geometry when its file is read, so
    `--set helix_angle=...` alone gives `simulate` other inertias than the design held;
    the overrides the command reports give the design's model: the same leaves."""
    import jax

    from jaxgear._cli._design import _held_overrides

    base = jg.dynamics_from_config(jg.load_config("zhang2025"))
    optimum = {"helix_angle": float(np.radians(30.0)), "backlash": 3e-5}
    space = DesignSpace(base, tuple(optimum), jnp.zeros(2), jnp.asarray([1.0, 1e-4]))
    designed = space.model(jnp.asarray(list(optimum.values())))
    overrides = _held_overrides(base, optimum)
    held = jg.dynamics_from_config(jg.load_config("zhang2025", overrides=overrides))
    plain = jg.dynamics_from_config(
        jg.load_config("zhang2025", overrides=[f"{k}={v!r}" for k, v in optimum.items()])
    )
    same = lambda a, b: all(  # noqa: E731
        np.allclose(x, y, rtol=1e-12, atol=0)
        for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True)
    )
    assert same(designed, held) and not same(designed, plain)
