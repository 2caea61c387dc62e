"""Calibration (`jaxgear._design._calibration`, `jaxgear calibrate`): the problem's checks, the
scoring, and the recovery of known inputs from landmarks and a DTE curve generated with
them, from a start far from them."""

import json
from pathlib import Path

import jax
import numpy as np
import pytest


jax.config.update("jax_enable_x64", True)

import jaxgear as jg  # noqa: E402
from jaxgear._config._dynamics_config import dynamics_from_config  # noqa: E402
from jaxgear._design._calibration import (  # noqa: E402
    CalibrationProblem,
    CalibrationSearch,
    Landmark,
    MeasuredCurve,
    UnknownInput,
    calibrate,
    evaluate_candidates,
    load_problem,
    motion_matches,
    problem_from_dict,
    score_points,
)
from jaxgear._design._screening import DesignPoints, ScreeningHorizon  # noqa: E402
from jaxgear._sweep._point import MOTION_CHAOTIC, MOTION_PERIODIC, MOTION_QUASI_PERIODIC  # noqa: E402


SHORT = ScreeningHorizon(transient=150, kept=40, samples_per_period=16, lyapunov=20)
SPEEDS = (3000.0, 5000.0, 7000.0)
TRUE_TORQUE = 30.0


def _model():
    return dynamics_from_config(jg.load_config("zhang2025_v0"))


def _points(motion, period, dte):
    shape = np.shape(motion)
    nan = np.full(shape, np.nan)
    return DesignPoints(
        dte_rms=np.asarray(dte, float),
        dte_peak_to_peak=nan,
        dte_orders=np.stack([nan] * 3, -1),
        mesh_force_rms=nan,
        mesh_force_max_abs=nan,
        motion=np.asarray(motion),
        period=np.asarray(period),
        lyapunov_per_period=nan,
        status=np.zeros(shape, int),
        final_state=np.zeros((*shape, 10)),
    )


def test_motion_classes_match():
    motion = np.asarray(
        [MOTION_PERIODIC, MOTION_PERIODIC, MOTION_CHAOTIC, MOTION_QUASI_PERIODIC, 0]
    )
    period = np.asarray([1, 2, 0, 0, 0])
    assert motion_matches(["period-1"], motion, period).tolist() == [1, 0, 0, 0, 0]
    assert motion_matches(["periodic"], motion, period).tolist() == [1, 1, 0, 0, 0]
    assert motion_matches(["aperiodic"], motion, period).tolist() == [0, 0, 1, 1, 0]
    assert motion_matches(["chaotic", "period-2"], motion, period).tolist() == [0, 1, 1, 0, 0]


def test_score_counts_interval_points_and_relative_residuals():
    problem = CalibrationProblem(
        (UnknownInput("torque", 5.0, 100.0),),
        (
            Landmark("one", "period-1", at={"speed": 3000.0}),
            Landmark("window", "period-2", parameter="speed", interval=(1e4, 1.1e4), points=4),
        ),
        (MeasuredCurve("rms", "speed", (1000.0, 2000.0), (1e-6, 3e-6), weights=(1.0, 3.0)),),
        CalibrationSearch(curve_weight=2.0),
    )
    # points: one (1), window (4), curve (2)
    motion = [[1, 1, 1, 1, 3, 1, 1]]
    period = [[1, 2, 2, 1, 0, 1, 1]]
    dte = [[0, 0, 0, 0, 0, 1.1e-6, 3e-6]]
    s = score_points(problem, _points(np.asarray(motion), np.asarray(period), dte))
    assert s.target[0, :2].tolist() == [1.0, 0.5]
    assert s.matched[0] == pytest.approx(0.75)
    scale = np.sqrt((1e-12 + 9e-12) / 2)
    misfit = 0.25 * (0.1e-6 / scale) ** 2
    assert s.misfit[0] == pytest.approx(misfit)
    assert s.score[0] == pytest.approx(0.25 + 2 * misfit)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            {"unknown": [{"name": "torque", "low": 1, "high": 2, "bounds": 3}]},
            "unknown key 'bounds'",
        ),
        ({"unknown": [{"name": "torque", "low": 1}]}, "missing key 'high'"),
        ({"unknown": [{"name": "torque", "low": 2, "high": 1}]}, "need finite low < high"),
        (
            {"unknown": [{"name": "torque", "low": 1, "high": 2}], "landmark": [{"motion": "p2"}]},
            "motion 'p2'",
        ),
        (
            {
                "unknown": [{"name": "torque", "low": 1, "high": 2}],
                "landmark": [{"motion": "period-1", "set": {"torque": 3}}],
            },
            "holds torque, which is unknown",
        ),
        (
            {
                "unknown": [{"name": "torque", "low": 1, "high": 2}],
                "curve": [{"parameter": "speed", "values": [1, 2], "measured": [1]}],
            },
            "same non-zero length",
        ),
        ({"unknown": [{"name": "torque", "low": 1, "high": 2}]}, "at least one landmark"),
        ({"search": {"shrink": 2.0}, "unknown": []}, "search.shrink"),
    ],
)
def test_bad_problems_are_refused_naming_the_field(data, message):
    with pytest.raises(ValueError, match=message):
        problem_from_dict(data)


def test_an_unknown_the_model_lacks_is_refused():
    problem = CalibrationProblem(
        (UnknownInput("no_such_field", 0.0, 1.0),), (Landmark("x", "period-1"),)
    )
    with pytest.raises(ValueError, match="no_such_field"):
        calibrate(_model(), problem)


def test_the_paper_targets_parse():
    problem = load_problem(Path(__file__).parents[1] / "examples" / "zhang2025_targets.toml")
    assert len(problem.landmarks) == 16 and not problem.curves
    assert problem.columns()[:2] == ("torque", "bearing_damping_ratio")


def _synthetic(unknowns, search, truth, speeds=SPEEDS):
    """Landmarks, an RMS DTE curve and a first-mesh-order DTE amplitude curve at `speeds`
    generated by the model at `truth`."""
    model = _model()
    landmarks = (
        Landmark("low speed", "period-1", at={"speed": 3000.0}),
        Landmark("b = 30 um at 10,000 rpm", "period-1", at={"speed": 1e4, "backlash": 3e-5}),
    )
    ones = (1.0,) * len(speeds)
    curves = (
        MeasuredCurve("rms", "speed", speeds, ones),
        MeasuredCurve("order 1", "speed", speeds, ones, output="dte_order_1"),
    )
    draft = CalibrationProblem(unknowns, landmarks, curves, search)
    pts = evaluate_candidates(model, draft, np.asarray([truth]))
    found = [
        f"period-{p}" if m == MOTION_PERIODIC else "aperiodic"
        for m, p in zip(pts.motion[0, :2], pts.period[0, :2], strict=True)
    ]
    landmarks = tuple(
        Landmark(lm.name, motion, at=lm.at) for lm, motion in zip(landmarks, found, strict=True)
    )
    n = len(speeds)
    curves = (
        MeasuredCurve("rms", "speed", speeds, tuple(pts.dte_rms[0, 2 : 2 + n])),
        MeasuredCurve(
            "order 1", "speed", speeds, tuple(pts.dte_orders[0, 2 + n :, 0]), output="dte_order_1"
        ),
    )
    return model, CalibrationProblem(unknowns, landmarks, curves, search)


def test_calibration_recovers_the_torque_from_a_far_start(tmp_path):
    """One unknown, Sobol + local rounds only (no gradient stage): the torque is found
    within 2 % from bounds 5-100 N m whose log-centre (22 N m) and base (20 N m) are far
    from the truth; the stages resume from the store."""
    search = CalibrationSearch(
        samples=8, rounds=2, keep=2, local_samples=4, gradient_steps=0, horizon=SHORT, chunk_size=32
    )
    model, problem = _synthetic((UnknownInput("torque", 5.0, 100.0, "log"),), search, [TRUE_TORQUE])
    result = calibrate(model, problem, store=tmp_path / "store")
    assert result.best[0] == pytest.approx(TRUE_TORQUE, rel=0.02)
    assert result.scores.matched[result.best_index] == 1.0
    rows = result.target_report()
    assert all(r["met"] for r in rows if r["kind"] == "landmark")
    # the base candidate (20 N m) misses the curve by far more than the best set
    base = int(np.flatnonzero(result.stage == 0)[0])
    assert result.scores.misfit[base] > 100 * result.scores.misfit[result.best_index]
    # the sensitivity: moving the torque either way worsens the score
    assert np.all(result.sensitivity[0] > result.scores.score[result.best_index])
    again = calibrate(model, problem, store=tmp_path / "store")
    np.testing.assert_array_equal(again.candidates, result.candidates)
    np.testing.assert_array_equal(again.scores.score, result.scores.score)
    ds = result.to_dataset()
    assert json.loads(ds.attrs["best"])["torque"] == pytest.approx(result.best[0])
    assert ds.sizes["candidate"] == result.candidates.shape[0]


@pytest.mark.slow(
    repeats="test_calibration.py::test_calibration_recovers_the_torque_from_a_far_start"
)
def test_calibration_with_gradients_recovers_two_inputs():
    """Torque and bearing damping ratio from a DTE curve through the resonance of the gear
    on its bearing (512 Hz, met by the mesh frequency at about 1,460 rpm), with the
    Levenberg-Marquardt stage on the periodic orbits' implicit gradients."""
    search = CalibrationSearch(
        samples=16,
        rounds=1,
        keep=2,
        local_samples=8,
        gradient_steps=6,
        horizon=SHORT,
        chunk_size=64,
    )
    unknowns = (
        UnknownInput("torque", 5.0, 100.0, "log"),
        UnknownInput("bearing_damping_ratio", 0.005, 0.1, "log"),
    )
    model, problem = _synthetic(
        unknowns, search, [TRUE_TORQUE, 0.02], speeds=(1300.0, 1450.0, 1600.0, 5000.0)
    )
    result = calibrate(model, problem)
    assert "steps kept" in result.gradient_note
    assert result.best[0] == pytest.approx(TRUE_TORQUE, rel=0.01)
    assert result.best[1] == pytest.approx(0.02, rel=0.1)


def test_cli_refuses_a_bad_targets_file_in_one_line(tmp_path, monkeypatch, capsys):
    from jaxgear._cli._app import main

    bad = tmp_path / "t.toml"
    bad.write_text('[[unknown]]\nname = "torque"\nlow = 1.0\n')
    out = tmp_path / "c.nc"
    monkeypatch.setattr(
        "sys.argv",
        ["jaxgear", "calibrate", str(bad), "--preset", "zhang2025_v0", "--out", str(out)],
    )
    with pytest.raises(SystemExit) as exit_:
        main()
    assert exit_.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "missing key 'high'" in lines[0]
    assert not out.exists()


def test_a_held_value_must_be_finite():
    with pytest.raises(ValueError, match="the held backlash must be finite"):
        Landmark("x", "period-1", at={"backlash": float("nan")})


def test_the_gradient_stage_calibrates_a_two_stage_train():
    """The Levenberg-Marquardt stage on a two-stage train (the preset with a 46-tooth
    stage-1 wheel: a 2-period section): from 0.7 of the stage-2 mesh error's true first
    harmonic, two steps on the forward-mode gradients of the periodic orbits through both
    meshes recover it within 0.5 %, against a first-mesh-order DTE curve (each mesh's
    amplitude at its own mesh frequency, the meshes combined) that the batched brute-force
    evaluation computed at the truth. (An RMS curve goes through the same orbits; it is
    left out to halve the cost.)"""
    from jaxgear._config._train_config import load_train_config, train_from_config
    from jaxgear._design._calibration import _gradient_proposals

    train = train_from_config(load_train_config("ev_reducer_2stage", None, ["gears.g1.teeth=46"]))
    truth, speeds = 5e-6, (9000.0, 11000.0)
    search = CalibrationSearch(
        gradient_steps=2,
        horizon=ScreeningHorizon(transient=100, kept=8, samples_per_period=16, lyapunov=0),
        lanes=4,
        chunk_size=4,
    )
    ones = (1.0,) * len(speeds)
    draft = CalibrationProblem(
        (UnknownInput("meshes[1].error_amplitudes[0]", 1e-6, 2e-5, "log"),),
        (Landmark("low speed", "period-1", at={"speed": 9000.0}),),
        (MeasuredCurve("order 1", "speed", speeds, ones, output="dte_order_1"),),
        search,
    )
    pts = evaluate_candidates(train, draft, np.asarray([[truth]]))
    assert np.all(pts.motion == MOTION_PERIODIC) and np.all(pts.period == 1)
    curves = (
        MeasuredCurve(
            "order 1", "speed", speeds, tuple(pts.dte_orders[0, 1:3, 0]), output="dte_order_1"
        ),
    )
    problem = CalibrationProblem(draft.unknowns, draft.landmarks, curves, search)
    steps, note = _gradient_proposals(train, problem, np.asarray([0.7 * truth]))
    assert "steps kept" in note and steps.shape[0] >= 1, note
    assert steps[-1, 0] == pytest.approx(truth, rel=5e-3), note
