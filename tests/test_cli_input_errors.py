"""Bad input on the command line: every command refuses it with one line `error: ...` that
names the input, exit code 2, before computing anything and without writing its output."""

from pathlib import Path

import pytest
from helpers import assert_refused
from typer.testing import CliRunner

from jaxgear._cli._app import app


ROOT = Path(__file__).parents[1]


COMMANDS = {
    "simulate": ["simulate"],
    "modes": ["modes"],
    "sweep": ["sweep", "speed", "3000", "4000", "--points", "2"],
    "optimize": ["optimize", "--steps", "1"],
    "tvms": ["tvms"],
}
BAD_SETTINGS = [
    ("speed=0", "speed must be > 0 (rpm), got 0"),
    ("speed=-100", "speed must be > 0 (rpm), got -100"),
    ("speed=1e9", "the pitch-line speed 1.918e+06 m/s exceeds the 100 m/s"),
    ("backlash=-1e-5", "backlash must be >= 0 (m), got -1e-05"),
    ("mesh_damping_ratio=-0.1", "mesh_damping_ratio must be >= 0, got -0.1"),
    ("bearing_damping_ratio=-1", "bearing_damping_ratio must be >= 0, got -1"),
    ("bearing_stiffness=6e8,6e8,0,1.5e7", "bearing_stiffness must be > 0 (N/m)"),
    ("smoothing_width=0", "smoothing_width must be > 0 (m), got 0"),
    ("dead_zone=soft", "dead_zone must be 'exact' or 'smooth', got 'soft'"),
    ("kept_periods=0", "kept_periods must be >= 1, got 0"),
    ("rtol=0", "rtol must lie in (0, 1), got 0"),
    ("stiffness_harmonics=0", "stiffness_harmonics must be >= 1, got 0"),
    ("pinion.mass=0", "pinion: mass must be > 0 (kg), got 0"),
    ("pinion.teeth=4", "pinion: teeth must be an integer of at least 5, got 4"),
    ("gear.bore_radius=0.06", "gear.bore_radius = 0.06 m must be below the root radius"),
    ("helix_angle=50deg", "helix_angle must lie in [0, 45) deg"),
    ("normal_pressure_angle=40deg", "normal_pressure_angle must lie in (5, 35) deg"),
    ("speed=nan", "speed (--set speed=nan): expected a finite number, got 'nan'"),
]


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("setting, message", BAD_SETTINGS, ids=[s for s, _ in BAD_SETTINGS])
def test_bad_setting_is_refused_by_every_command(command, setting, message, tmp_path):
    out = tmp_path / {"sweep": "out.nc", "optimize": "out.json"}.get(command, "out.png")
    args = [*COMMANDS[command], "--preset", "zhang2025_v0", "--set", setting, "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert_refused(result, message)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["simulate", "sweep"])
@pytest.mark.parametrize(
    "speed, message",
    [
        ("0", "speed must be > 0 (rpm), got 0"),
        ("-100", "speed must be > 0 (rpm), got -100"),
        ("1e9", "speed = 1e+09 rpm: the pitch-line speed"),
    ],
)
def test_bad_speed_option(command, speed, message, tmp_path):
    out = tmp_path / ("out.nc" if command == "sweep" else "out.png")
    args = [*COMMANDS[command], "--preset", "zhang2025_v0", "--speed", speed, "--out", str(out)]
    assert_refused(CliRunner().invoke(app, args), message)
    assert list(tmp_path.iterdir()) == []


def test_simulate_refuses_fewer_kept_periods_than_the_classifier_needs(tmp_path):
    args = ["simulate", "--preset", "zhang2025_v0", "--set", "kept_periods=32"]
    result = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "r.png")])
    assert_refused(result, "kept_periods = 32: the motion classifier looks for periods of up to 32")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args, message",
    [
        (["--speeds", "nan,9000"], "--speeds 'nan,9000': every speed must be finite and > 0"),
        (["--speeds", "0:9000:3"], "every speed must be finite and > 0 (rpm)"),
        (["--speeds", "9000,1e9"], "the pitch-line speed"),
        (["--bounds", "backlash=-1e-5:1e-5"], "backlash = -1e-05: backlash must be >= 0 (m)"),
        (["--bounds", "helix_angle=10deg:50deg"], "helix_angle must lie in [0, 45) deg"),
        (["--robust", "sideways"], "--robust sideways: must be one of worst, basin, rest, orbit"),
        (["--orbits", "fourier"], "--orbits 'fourier': expected one of shooting, harmonic-balance"),
        (["--harmonics", "8"], "--harmonics: only with --orbits harmonic-balance"),
        (["--orbits", "harmonic-balance", "--harmonics", "0"], "--harmonics: "),
    ],
)
def test_optimize_refuses_bad_band_and_bounds(args, message, tmp_path):
    out = tmp_path / "h.json"
    base = ["optimize", "--preset", "zhang2025_v0", "--steps", "1", "--out", str(out)]
    assert_refused(CliRunner().invoke(app, [*base, *args]), message)
    assert list(tmp_path.iterdir()) == []


def test_smoothing_width_warning_is_one_line(tmp_path):
    """An input the model accepts but is not good at warns, on one line, and runs on (here
    `modes`, which integrates nothing)."""
    args = ["modes", "--preset", "zhang2025_v0", "--set", "smoothing_width=1e-6", "--json"]
    result = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "c.png")])
    assert result.exit_code == 0, result.output
    warning = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(warning) == 1 and warning[0].startswith("warning: smoothing_width = 1e-06 m")
    assert "not well below the static mesh deflection" in warning[0]


@pytest.mark.parametrize(
    "args, message",
    [
        (["simulate", "--bogus"], "jaxgear simulate: No such option: --bogus"),
        (["sweep", "speed", "3000", "4000", "5000"], "Got unexpected extra argument(s) (5000)"),
        (["sweep", "speed", "3000", "4000", "--points", "x"], "Invalid value for '--points'"),
    ],
)
def test_usage_errors_are_one_line_with_exit_code_2(args, message, monkeypatch, capsys):
    """The entry point reports what the argument parser refuses as the commands report bad
    values: one line `error: ...`, exit code 2 (no box, no traceback)."""
    from jaxgear._cli._app import main

    monkeypatch.setattr("sys.argv", ["jaxgear", *args])
    with pytest.raises(SystemExit) as exit_:
        main()
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], err


# --- commands write only what they are asked to ---


@pytest.mark.parametrize(
    "args",
    [
        ["sweep", "speed", "3000", "4000", "--points", "2", "--preset", "zhang2025_v0"],
        ["runup", "--preset", "zhang2025_v0", "--from", "3000", "--to", "4000", "--duration", "1"],
        ["dataset", "--preset", "zhang2025_v0", "--severity", "0,0.5", "--speeds", "5000"],
        ["calibrate", str(ROOT / "examples" / "zhang2025_targets.toml"), "--preset", "zhang2025"],
        ["basins", "--preset", "zhang2025_v0", "--speed", "6000", "--grid", "3x3"],
    ],
    ids=["sweep", "runup", "dataset", "calibrate", "basins"],
)
def test_commands_that_make_a_file_need_out(args, tmp_path, monkeypatch):
    """A command whose product is a file writes it only where `--out` says: without it, one
    line naming the option and exit 2, and nothing in the working directory."""
    monkeypatch.chdir(tmp_path)
    assert_refused(CliRunner().invoke(app, args), "--out is required")
    assert list(tmp_path.iterdir()) == []


def test_plot_needs_out(tmp_path, monkeypatch):
    import xarray as xr

    monkeypatch.chdir(tmp_path)
    xr.Dataset({"motion": ("speed", [1])}, attrs={"parameter": "speed"}).to_netcdf("s.nc")
    assert_refused(CliRunner().invoke(app, ["plot", "s.nc"]), "--out is required")
    assert [p.name for p in tmp_path.iterdir()] == ["s.nc"]


@pytest.mark.parametrize(
    "args", [["modes", "--preset", "zhang2025_v0"], ["tvms", "--preset", "zhang2025_v0"]]
)
def test_commands_without_out_print_and_write_nothing(args, tmp_path, monkeypatch):
    """`modes` and `tvms` without `--out` print their results and write no file (`modes`
    used to write campbell.png into the working directory unasked)."""
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() and "wrote" not in result.stdout
    assert list(tmp_path.iterdir()) == []
