"""Bodies as calibration unknowns (`jaxgear._design._bodies`): a body rule sets the inertia
that the evaluation integrates, a candidate whose body cannot be built scores worst, the
report lists the body's dimensions, and rules outside their model's bounds are refused."""

import jax
import numpy as np
import pytest


jax.config.update("jax_enable_x64", True)

import jaxgear as jg  # noqa: E402
from jaxgear._config._dynamics_config import dynamics_from_config  # noqa: E402
from jaxgear._config._pair_config import gear_bodies, gear_pair_from_config  # noqa: E402
from jaxgear._design._bodies import GearBodies  # noqa: E402
from jaxgear._design._calibration import (  # noqa: E402
    CalibrationProblem,
    CalibrationSearch,
    Landmark,
    Scores,
    UnknownInput,
    _model_inputs,
    _worst_where_infeasible,
    assess,
    evaluate_candidates,
)
from jaxgear._design._screening import ScreeningHorizon  # noqa: E402


SHORT = ScreeningHorizon(transient=100, kept=16, samples_per_period=8, lyapunov=0)
SHAFT = ["pinion.body=shaft", "pinion.bore_radius=10.5e-3"]


@pytest.fixture(scope="module")
def config():
    return jg.load_config("zhang2025_v0", overrides=SHAFT)


@pytest.fixture(scope="module")
def bodies(config):
    return GearBodies(gear_pair_from_config(config), gear_bodies(config))


def _problem(*unknowns):
    landmarks = (
        Landmark("low speed", "period-1", at={"speed": 3000.0}),
        Landmark("resonance", "periodic", at={"speed": 9600.0}),
    )
    return CalibrationProblem(tuple(unknowns), landmarks, search=CalibrationSearch(horizon=SHORT))


def test_a_body_rule_sets_the_inertia_that_is_integrated(config, bodies):
    """The evaluation at `pinion.body_shaft_length = 0.22` equals the evaluation at the
    inertia of that body (`ShaftBody.blank`, checked by hand in test_body.py) given as
    `pinion.inertia` with no body model: the rule reaches the dynamics, and only through
    the inertia."""
    model = dynamics_from_config(config)
    by_rule = _problem(UnknownInput("pinion.body_shaft_length", 0.15, 0.25))
    pts = evaluate_candidates(model, by_rule, np.asarray([[0.22]]), bodies=bodies)
    blank = bodies.blank(["pinion.body_shaft_length"], [0.22], "pinion")
    assert float(blank.shaft_length) == 0.22
    inertia = float(blank.inertia)
    by_inertia = _problem(UnknownInput("pinion.inertia", 5e-5, 3e-4))
    ref = evaluate_candidates(model, by_inertia, np.asarray([[inertia]]))
    np.testing.assert_array_equal(pts.motion, ref.motion)
    np.testing.assert_allclose(pts.dte_rms, ref.dte_rms, rtol=1e-12)
    # and the inertia moved the response: the preset's own (default-rule) inertia differs
    assert abs(inertia / float(bodies.pair.pinion.inertia) - 1) > 0.02
    # the assessment reports the body it evaluated, with its dimensions
    result = assess(model, by_rule, bodies=bodies)
    assert result.best[0] == pytest.approx(0.2)  # the configuration's rule
    assert "pinion body of the best set (ShaftBody):" in result.report()
    dims = result.summary()["bodies"]["pinion"]
    assert dims["shaft length"] == pytest.approx(200.0) and dims["mass_kg"] == pytest.approx(0.92)
    # without bodies the model is judged with the inertias it holds: the body rules among
    # the unknowns are left out, and its verdicts are those of the other unknowns alone
    both = _problem(UnknownInput("torque", 10.0, 250.0), by_rule.unknowns[0])
    plain = assess(model, both)
    assert [u.name for u in plain.problem.unknowns] == ["torque"]
    alone = evaluate_candidates(model, _problem(both.unknowns[0]), np.asarray([[model.torque]]))
    np.testing.assert_array_equal(plain.points.motion, alone.motion)
    with pytest.raises(ValueError, match="every unknown is a body rule; give bodies="):
        assess(model, by_rule)


def test_a_body_that_cannot_be_built_scores_worst(bodies):
    """A 100 mm shaft cannot carry Table 1's 0.92 kg with a coupling no wider than it is
    round (test_body.py): that candidate is infeasible and its score is infinite, whatever
    its landmarks."""
    problem = _problem(UnknownInput("pinion.body_shaft_length", 0.06, 0.25))
    values = np.asarray([[0.1], [0.22]])
    ok = _model_inputs(problem, values, bodies)[2]
    np.testing.assert_array_equal(ok, [False, True])
    with pytest.raises(ValueError, match="needs a coupling"):
        bodies.blank(["pinion.body_shaft_length"], [0.1], "pinion")
    scores = Scores(np.zeros(2), np.ones(2), np.zeros(2), np.ones((2, 2)))
    np.testing.assert_array_equal(_worst_where_infeasible(scores, ok).score, [np.inf, 0.0])


@pytest.mark.parametrize(
    "unknown, message",
    [
        (
            UnknownInput("pinion.inertia", 5e-5, 2e-4),
            r"the pinion's inertia follows from its body model \(ShaftBody\); calibrate its "
            r"rules \(body_shaft_ratio, body_shaft_length, body_coupling_ratio\)",
        ),
        (
            UnknownInput("pinion.body_shaft_length", 0.06, 1.0),
            r"bounds 0\.06 to 1 leave the design rules of ShaftBody, 0\.06 to 0\.25",
        ),
        (
            UnknownInput("gear.body_rim_ratio", 1.2, 2.0),
            r"the configuration gives the gear no body model \(set gear\.body\)",
        ),
        (
            UnknownInput("pinion.body_density", 7000.0, 8000.0),
            r"not a design rule of ShaftBody",
        ),
    ],
)
def test_bad_body_unknowns_are_refused(bodies, unknown, message):
    with pytest.raises(ValueError, match=message):
        bodies.check([unknown])


def test_the_command_refuses_an_inertia_a_body_gives_in_one_line(tmp_path):
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    targets = tmp_path / "t.toml"
    problem = _problem(UnknownInput("pinion.inertia", 5e-5, 2e-4))
    lines = ['[[unknown]]\nname = "pinion.inertia"\nlow = 5e-5\nhigh = 2e-4\n']
    for lm in problem.landmarks:
        lines.append(
            f'[[landmark]]\nname = "{lm.name}"\nmotion = "{lm.motion[0]}"\n'
            f"set = {{ speed = {lm.at['speed']} }}\n"
        )
    targets.write_text("".join(lines))
    out = tmp_path / "c.nc"
    sets = [a for s in SHAFT for a in ("--set", s)]
    done = CliRunner().invoke(
        app, ["calibrate", str(targets), "--preset", "zhang2025_v0", *sets, "--out", str(out)]
    )
    assert done.exit_code == 2
    err = done.stderr.strip().splitlines()
    assert len(err) == 1 and "the pinion's inertia follows from its body model" in err[0]
    assert not out.exists()
