import json

import jax.numpy as jnp
import pytest
from helpers import assert_refused
from typer.testing import CliRunner

from jaxgear._analysis import _response as _analysis
from jaxgear._analysis._response import ContactFractions, Motion, ResponseSummary, SignalStats
from jaxgear._cli._app import app
from jaxgear._solve import _simulate as _solve


def test_simulate_json_and_figure(tmp_path):
    out = tmp_path / "response.png"
    result = CliRunner().invoke(
        app,
        [
            "simulate",
            "--preset",
            "zhang2025_v0",
            "--speed",
            "3000",
            "--set",
            "backlash=3e-5",
            "--set",
            "transient_periods=150",
            "--set",
            "kept_periods=40",
            "--out",
            str(out),
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    record = json.loads(result.output.strip().splitlines()[-1])
    assert record["motion"] == "period" and record["period"] == 1
    assert record["lyapunov"] < 0
    assert record["mesh_force_max_abs"] > record["mesh_force_peak_to_peak"] / 2
    assert record["mesh_force_peak_to_peak"] > 2 * record["mesh_force_rms"] > 0
    # at 3,000 rpm the DTE fluctuates by far less than the 30 um half backlash it carries
    assert record["dte_max_abs"] > 3e-5 > 10 * record["dte_peak_to_peak"] > 0
    assert out.stat().st_size > 10_000


def test_modes_prints_frequencies(tmp_path):
    out = tmp_path / "campbell.png"
    result = CliRunner().invoke(app, ["modes", "--preset", "zhang2025_v0", "--out", str(out)])
    assert result.exit_code == 0, result.output
    rows = [line.split() for line in result.output.splitlines()[1:6]]
    frequencies = [float(r[1]) for r in rows]
    crossing = float(rows[2][-1])  # the preset's inertias put the 3.6 kHz mode past 10,000 rpm
    assert frequencies == sorted(frequencies) and 3400 < frequencies[2] < 3800
    assert 10000 < crossing < 10600 and out.is_file()


def test_unknown_key_is_an_input_error():
    result = CliRunner().invoke(app, ["simulate", "--preset", "zhang2025_v0", "--set", "backlsh=1"])
    assert_refused(result, "unknown key 'backlsh' in --set backlsh=1; known keys: atol, backlash")


@pytest.mark.parametrize(
    "motion, period_line",
    [
        (Motion("chaotic", None, 1008.4), "period: none (chaotic)"),
        (Motion("quasi-periodic", None, 0.5), "period: none (quasi-periodic)"),
        (Motion("period", 2, -80.0), "period: 2 mesh periods"),
    ],
)
def test_simulate_prints_the_class_where_there_is_no_period(monkeypatch, motion, period_line):
    """The printing alone, with the solve and the analysis replaced (no integration)."""
    stats = SignalStats(*(jnp.asarray(x) for x in (3.1e-5, 1.4e-6, 4.6e-5, 5.5e-6)))
    monkeypatch.setattr(_solve, "simulate", lambda model, kept_periods=200, **options: None)
    contact = ContactFractions(0.75, 0.2, 0.05)
    monkeypatch.setattr(
        _analysis, "summarise", lambda r: ResponseSummary(motion, stats, stats, contact)
    )
    result = CliRunner().invoke(app, ["simulate", "--preset", "zhang2025_v0"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[1] == f"motion: {motion.label}"
    assert lines[2] == period_line
    assert lines[4] == (
        "dynamic transmission error: RMS 1.4e-06 m, peak-to-peak 5.5e-06 m "
        "(largest absolute value 4.6e-05 m)"
    )
    assert lines[6] == (
        "teeth: on the drive flank 75.0 % of the time, apart 20.0 %, on the back flank 5.0 %"
    )
