"""The hybrid diagram (`jaxgear.hybrid_diagram`) against the brute-force sweep of the same
values: its shot period-1 points are the sweep's orbits, its other points the sweep's."""

import diffrax
import numpy as np
import pytest

import jaxgear as jg


# Short windows and no Lyapunov exponent keep the compilation small; the 400 transient
# periods settle the period-1 motion to well below 1e-8 m. The brute-force reference takes
# the hybrid's chunk shape (32 values, chunk_size 32), so it is not compiled again.
SETTINGS = dict(
    outputs=("y1", "dte"),
    transient_periods=400,
    kept_periods=8,
    samples_per_period=8,
    lyapunov_periods=0,
    max_period=4,
    solver=diffrax.Dopri5(),
    stepsize_controller=diffrax.PIDController(rtol=1e-8, atol=1e-10),
)
SPEEDS = np.linspace(10500.0, 11000.0, 32)  # period-1, then not, then period-1 again


@pytest.fixture(scope="module")
def diagrams():
    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    hybrid = jg.hybrid_diagram(model, "speed", SPEEDS, every=4, batch=16, chunk_size=32, **SETTINGS)
    brute = jg.sweep(model, "speed", SPEEDS, chunk_size=32, **SETTINGS)
    return hybrid, brute


def test_shot_points_are_the_sweeps_orbits(diagrams):
    hybrid, brute = diagrams
    shot = hybrid["method"].values == 1
    assert shot.sum() >= 8 and (~shot).sum() >= 8  # both methods are exercised
    assert np.all(hybrid["motion"].values[shot] == 1) and np.all(hybrid["period"].values[shot] == 1)
    assert np.all(brute["motion"].values[shot] == 1) and np.all(brute["period"].values[shot] == 1)
    for key in ("poincare_y1", "poincare_dte", "dte_rms", "dte_mean", "dte_peak_to_peak"):
        np.testing.assert_allclose(
            hybrid[key].values[shot], brute[key].values[shot], rtol=0, atol=1e-8, err_msg=key
        )
    np.testing.assert_allclose(
        hybrid["final_state"].values[shot, :5], brute["final_state"].values[shot, :5], atol=1e-8
    )
    assert np.all(hybrid["spectral_radius"].values[shot] < 1 - 1e-3)
    assert np.all(hybrid["newton_steps"].values[shot] >= 1)


def test_other_points_are_brute_force(diagrams):
    hybrid, brute = diagrams
    rest = hybrid["method"].values == 0
    assert np.any(brute["motion"].values[rest] != 1)  # irregular points are among them
    for key in ("motion", "period", "poincare_y1", "dte_rms", "final_state"):
        np.testing.assert_allclose(
            hybrid[key].values[rest], brute[key].values[rest], rtol=1e-12, atol=0, err_msg=key
        )
    assert np.all(hybrid["newton_steps"].values[rest] == 0)
    assert np.all(np.isnan(hybrid["spectral_radius"].values[rest]))


def test_diagram_is_a_sweep_dataset(diagrams, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from jaxgear._plot_sweep import plot_bifurcation

    hybrid, brute = diagrams
    assert set(brute.data_vars) <= set(hybrid.data_vars)
    assert hybrid["method"].attrs["flag_meanings"] == "brute_force shooting"
    path = tmp_path / "h.nc"
    jg.save_sweep(hybrid, path)
    again = jg.load_sweep(path)
    np.testing.assert_array_equal(again["method"].values, hybrid["method"].values)
    assert again.attrs["mode"] == "hybrid" and again.attrs["parameter"] == "speed"
    plot_bifurcation(again)


@pytest.mark.parametrize(
    ("values", "options", "message"),
    [
        ([8000.0, 9000.0, 8500.0], {}, "strictly monotonic"),
        ([8000.0], {}, "at least 2"),
        ([8000.0, 9000.0], {"every": 0}, "every >= 1"),
        ([8000.0, 9000.0], {"parameter": "no_such"}, "no_such"),
    ],
)
def test_refuses_bad_input(values, options, message):
    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    parameter = options.pop("parameter", "speed")
    with pytest.raises(ValueError, match=message):
        jg.hybrid_diagram(model, parameter, values, **options)


def test_sweep_command_refuses_a_grid_with_continuation(tmp_path):
    from typer.testing import CliRunner

    from jaxgear._cli import app

    args = ["sweep", "speed", "8000", "9000", "--preset", "zhang2025_v0"]
    args += ["--method", "continuation", "--grid", "backlash", "1e-5", "2e-5"]
    result = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "h.nc")])
    assert result.exit_code == 2, result.output
    assert "--method continuation" in result.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow  # ~30 s: compiles the preset's sweep chunks and shooting
def test_sweep_command_writes_a_hybrid_diagram(tmp_path):
    from typer.testing import CliRunner

    from jaxgear._cli import app

    out, figure = tmp_path / "h.nc", tmp_path / "h.png"
    args = ["sweep", "speed", "8000", "8300", "--points", "13", "--preset", "zhang2025_v0"]
    args += ["--method", "continuation", "--every", "4", "--quiet"]
    result = CliRunner().invoke(app, [*args, "--out", str(out), "--plot", str(figure)])
    assert result.exit_code == 0, result.output
    assert "13 points" in result.output and "by shooting" in result.output
    ds = jg.load_sweep(out)
    assert ds.sizes["speed"] == 13 and np.all(ds["method"].values[[0, 4, 8, 12]] == 0)
    assert np.all(ds["method"].values[[1, 2, 3]] == 1)  # period-1 between coarse points
    assert figure.stat().st_size > 10_000
    result = CliRunner().invoke(app, ["plot", str(out), "--out", str(tmp_path / "again.png")])
    assert result.exit_code == 0, result.output
