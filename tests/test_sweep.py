"""Sweeps: the dataset, netCDF round trip, no recompilation, agreement with `simulate`,
failed points, continuation, grids, sharding over two host devices, plots and the CLI.

Horizons are tiny (tens of mesh periods), so the motions are not settled: these tests
check the machinery, not the physics."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr
from helpers import assert_refused
from typer.testing import CliRunner

import jaxgear as jg
from jaxgear._analysis._response import mesh_deflection_and_force
from jaxgear._solve._simulate import simulate
from jaxgear._sweep import _plans, _point as _sweep
from jaxgear._sweep._point import parse_parameter
from jaxgear._sweep._store import SweepStore
from jaxgear._sweep._sweeps import load_sweep, save_sweep, sweep


QUICK = dict(
    horizon=jg.Horizon(jg.FixedTransient(10), kept_periods=12, samples_per_period=4),
    max_period=8,
    lyapunov_periods=3,
    lyapunov_transient=1,
    chunk_size=4,
)
ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def model(preset_v0):
    return preset_v0


@pytest.fixture(scope="module")
def speed_sweep(model):
    return sweep(
        model, "speed", np.linspace(3000.0, 16000.0, 5), outputs=("y1", "dte", "dx"), **QUICK
    )


def test_dataset_contents(speed_sweep, model):
    ds = speed_sweep
    assert ds.sizes["speed"] == 5 and ds.sizes["poincare_sample"] == 12
    np.testing.assert_array_equal(ds["speed"].values, np.linspace(3000.0, 16000.0, 5))
    assert ds["speed"].attrs["units"] == "rpm" and ds["dte_rms"].attrs["units"] == "m"
    np.testing.assert_array_equal(ds["poincare_sample"].values, np.arange(12))
    assert ds["poincare_y1"].dims == ("speed", "poincare_sample")
    assert ds["final_state"].dims == ("speed", "state")
    assert np.all(ds["status"].values == 0)
    motion, period = ds["motion"].values, ds["period"].values
    assert np.all(motion > 0)
    np.testing.assert_array_equal(motion == _sweep.MOTION_PERIODIC, period > 0)
    # the exponent per second is the exponent per mesh period over the mesh period
    mesh_period = 60 / (model.pair.pinion.teeth * ds["speed"].values)
    np.testing.assert_allclose(
        ds["lyapunov"].values, ds["lyapunov_per_period"].values / mesh_period, rtol=1e-12
    )
    # the statistics of one point equal those of `simulate` on the same horizons
    r = simulate(
        eqx_set(model, "speed", 9500.0), transient_periods=10, kept_periods=12, samples_per_period=4
    )
    delta, force = (np.asarray(x) for x in mesh_deflection_and_force(r))
    for name, x in (("dte", delta), ("mesh_force", force)):
        expected = {
            "mean": np.mean(x),
            "rms": np.std(x),
            "peak_to_peak": np.ptp(x),
            "max_abs": np.max(np.abs(x)),
        }
        for stat, value in expected.items():
            got = float(ds[f"{name}_{stat}"].values[2])
            assert got == pytest.approx(value, rel=1e-6), (name, stat)
    np.testing.assert_allclose(ds["poincare_dte"].values[2], delta[:-1:4], rtol=1e-6, atol=1e-11)
    # the Poincare samples are some of the samples the statistics are taken over
    dte = ds["poincare_dte"].values
    assert np.all(ds["dte_peak_to_peak"].values >= np.ptp(dte, 1) * (1 - 1e-12))
    assert np.all(ds["dte_max_abs"].values >= np.max(np.abs(dte), 1) * (1 - 1e-12))
    assert np.all(ds["dte_rms"].values <= ds["dte_peak_to_peak"].values / 2)
    assert ds.attrs["jaxgear_version"] == jg.__version__
    assert ds.attrs["model.torque"] == float(model.torque)
    np.testing.assert_array_equal(
        ds.attrs["model.bearing_stiffness"], np.asarray(model.bearing_stiffness)
    )
    spec = json.loads(ds.attrs["sweep_spec"])
    assert spec["parameters"] == ["speed"] and spec["values"] == [ds["speed"].values.tolist()]
    assert spec["kept_periods"] == 12 and spec["max_period"] == QUICK["max_period"]


def test_netcdf_round_trip_is_lossless(speed_sweep, tmp_path):
    path = tmp_path / "speed.nc"
    save_sweep(speed_sweep, path)
    loaded = load_sweep(path)
    xr.testing.assert_identical(speed_sweep, loaded)
    for name in speed_sweep.data_vars:
        assert loaded[name].dtype == speed_sweep[name].dtype
        np.testing.assert_array_equal(loaded[name].values, speed_sweep[name].values)


def test_second_sweep_does_not_recompile(speed_sweep, model):
    before = _sweep.TRACE_COUNT[0]
    other = sweep(
        model, "speed", np.linspace(4000.0, 15000.0, 5), outputs=("y1", "dte", "dx"), **QUICK
    )
    assert _sweep.TRACE_COUNT[0] == before
    assert not np.allclose(other["poincare_y1"].values, speed_sweep["poincare_y1"].values)


def test_numbers_that_size_nothing_share_the_compiled_chunk(speed_sweep, model):
    """On the queue engine the transient periods, step limit, period tolerance and chaos
    threshold are traced: a sweep that changes them runs the compiled chunk again (no
    retrace), and they take effect: a longer transient moves the Poincare samples, a step
    limit below what a point needs fails it, a tolerance as large as the motion makes
    every point period-1."""
    before = _sweep.TRACE_COUNT[0]
    speeds = np.linspace(3000.0, 16000.0, 5)
    run = lambda **kw: sweep(model, "speed", speeds, outputs=("y1", "dte", "dx"), **kw)
    longer = run(
        **dict(
            QUICK,
            horizon=jg.Horizon(jg.FixedTransient(14), kept_periods=12, samples_per_period=4),
            chaos_threshold=0.02,
        )
    )
    starved = run(max_steps=50, **QUICK)
    loose = run(period_tolerance=10.0, **QUICK)
    assert _sweep.TRACE_COUNT[0] == before
    assert np.all(loose["motion"].values == _sweep.MOTION_PERIODIC)
    assert np.all(loose["period"].values == 1)
    assert longer.attrs["transient_periods"] == 14
    assert np.all(longer["motion"].values != _sweep.MOTION_FAILED)
    assert not np.allclose(longer["poincare_y1"].values, speed_sweep["poincare_y1"].values)
    assert np.all(starved["motion"].values == _sweep.MOTION_FAILED)  # the step limit binds


def test_a_sweep_of_another_size_runs_the_same_compiled_chunk(speed_sweep, model):
    """Three points and five (in chunks of at most four) both make chunks of four points
    on the queue engine, the padding left out: no retrace, and the same values at the
    points they share."""
    before = _sweep.TRACE_COUNT[0]
    speeds = np.linspace(3000.0, 16000.0, 5)[:3]
    three = sweep(model, "speed", speeds, outputs=("y1", "dte", "dx"), **QUICK)
    assert _sweep.TRACE_COUNT[0] == before
    for name in ("poincare_y1", "dte_rms", "motion", "lyapunov"):
        np.testing.assert_allclose(
            three[name].values, speed_sweep[name].values[:3], rtol=1e-12, atol=0
        )


def test_progress_counts_every_point_once(speed_sweep, model):
    """The callback sees the points done rise to the total, once a chunk; the bar (rich)
    ends on the same count."""
    import io

    calls = []
    sweep(
        model,
        "speed",
        np.linspace(4000.0, 15000.0, 5),
        outputs=("y1", "dte", "dx"),
        progress=lambda done, total: calls.append((done, total)),
        **QUICK,
    )
    done = [d for d, _ in calls]
    assert len(calls) == 2  # one call a chunk: 5 points, at most 4 a chunk
    assert done == sorted(set(done)) and done[-1] == 5 and {t for _, t in calls} == {5}
    stream = io.StringIO()
    bar = _plans.Progress(5, done=1, stream=stream)
    bar.update(4)
    bar.close()
    assert "5/5 points" in stream.getvalue() and "(1 from store)" in stream.getvalue()


def test_points_equal_simulate(speed_sweep, model):
    for i in (0, 3):
        point = eqx_set(model, "speed", float(speed_sweep["speed"][i]))
        r = simulate(point, transient_periods=10, kept_periods=12, samples_per_period=4)
        np.testing.assert_allclose(
            speed_sweep["poincare_y1"].values[i],
            np.asarray(r.poincare_ys[:, 0]),
            rtol=1e-7,
            atol=1e-13,
        )
        np.testing.assert_allclose(
            speed_sweep["final_state"].values[i], np.asarray(r.final_state), rtol=1e-7, atol=1e-12
        )


def eqx_set(model, name, value):
    return parse_parameter(model, name).set(model, jnp.asarray(value))


def test_parameter_errors(model):
    for bad in (
        "bogus",
        "bearing_stiffness",
        "bearing_stiffness[7]",
        "shaft.mass",
        "gear.teeth",
    ):
        with pytest.raises(ValueError):
            parse_parameter(model, bad)
    with pytest.raises(ValueError, match="output"):
        sweep(model, "speed", [3000.0], outputs=("nope",), **QUICK)
    with pytest.raises(ValueError, match="1-D"):
        sweep(model, "speed", [[3000.0]], **QUICK)


def test_failed_points_are_flagged_not_raised(model):
    values = np.asarray([1e-7, 1e-10])  # a sharper dead zone needs more steps
    ok = sweep(model, "smoothing_width", values[:1], **{**QUICK, "lyapunov_periods": 0})
    steps = int(ok["num_steps"].values[0])
    ds = sweep(
        model,
        "smoothing_width",
        values,
        max_steps=int(1.5 * steps),
        **{**QUICK, "lyapunov_periods": 0},
    )
    assert ds["status"].values[0] == 0 and ds["status"].values[1] != 0
    assert ds["motion"].values[1] == _sweep.MOTION_FAILED and ds["motion"].values[0] != 0
    assert np.all(np.isnan(ds["poincare_y1"].values[1])) and np.isnan(ds["dte_rms"].values[1])


CARRIED = {
    **QUICK,
    "lyapunov_periods": 0,
    "mode": "continuation",
    "chains": 1,
    "overlap": 0,
    "chunk_steps": 2,
}
"""A continuation sweep's settings (one chain, two points a chunk); no Lyapunov run, which
the claims on carried states do not need and which doubles the compiled program."""


@pytest.fixture(scope="module")
def carried_sweep(model):
    """Speeds 3,000-6,000 rpm (3 points), carried up and down. Regular speeds: at
    8,000-11,000 rpm these unsettled 10-period motions amplify the difference between
    clipped steps (queue engine) and interpolation (simulate) to 1e-8 m."""
    values = np.linspace(3000.0, 6000.0, 3)
    return sweep(model, "speed", values, direction="both", **CARRIED)


def test_continuation_carries_the_state(model, carried_sweep):
    ds = carried_sweep
    values = ds["speed"].values
    assert ds["poincare_y1"].dims == ("direction", "speed", "poincare_sample")
    assert list(ds["direction"].values) == ["up", "down"]
    # The up chain by hand: each point starts from the last state of the one below.
    y = None
    for i, v in enumerate(values):
        r = simulate(
            eqx_set(model, "speed", v),
            y,
            transient_periods=10,
            kept_periods=12,
            samples_per_period=4,
        )
        np.testing.assert_allclose(
            ds["poincare_y1"].values[0, i], np.asarray(r.poincare_ys[:, 0]), rtol=1e-4, atol=1e-9
        )
        y = r.final_state
        if i > 0:  # carrying the state, not restarting, is what makes them agree
            restarted = simulate(
                eqx_set(model, "speed", v),
                transient_periods=10,
                kept_periods=12,
                samples_per_period=4,
            )
            gap = np.max(np.abs(ds["poincare_y1"].values[0, i] - restarted.poincare_ys[:, 0]))
            assert gap > 3e-9  # three times the agreement tolerance
    # Down starts at the top from rest: its top point equals the up chain's top only by
    # chance, its bottom point started from the continued state, not the equilibrium.
    fresh = simulate(
        eqx_set(model, "speed", values[-1]),
        transient_periods=10,
        kept_periods=12,
        samples_per_period=4,
    )
    np.testing.assert_allclose(
        ds["poincare_y1"].values[1, -1], np.asarray(fresh.poincare_ys[:, 0]), rtol=1e-4, atol=1e-9
    )
    # One direction alone is that direction of "both": the same chain, in fewer lanes (the
    # lane count changes the roundoff of the step control, measured 3e-10 relative).
    down = sweep(model, "speed", values, direction="down", **CARRIED)
    assert list(down["direction"].values) == ["down"]
    np.testing.assert_allclose(
        down["poincare_y1"].values[0], ds["poincare_y1"].values[1], rtol=1e-8, atol=1e-15
    )


def test_continuation_chains_cover_every_point_once(model):
    plan = _plans._continuation_plan(11, 2, [0, 1], chains=3, overlap=2, chunk_steps=3, n_devices=2)
    index, keep = (
        plan.index.reshape(-1, plan.index.shape[2]),
        plan.keep.reshape(-1, plan.index.shape[2]),
    )
    route = np.broadcast_to(plan.route[None], index.shape)
    counts = np.zeros((2, 22), int)
    np.add.at(counts, (route[keep], index[keep]), 1)
    assert np.all(counts == 1) and plan.index.shape[2] % 2 == 0
    # along each lane the kept points move monotonically (up for route 0, down for 1)
    for lane in range(plan.index.shape[2]):
        i1 = index[:, lane][keep[:, lane]] // 2
        step = np.diff(i1)
        assert np.all(step == (1 if plan.route[lane] == 0 else -1))


@pytest.fixture(scope="module")
def helix_grid(model):
    """Helix angles 15 and 25 deg by backlashes 10 and 20 um, with the exponents (the map
    figure draws them)."""
    return sweep(
        model, "helix_angle", np.radians([15.0, 25.0]), grid=("backlash", [1e-5, 2e-5]), **QUICK
    )


def test_grid_with_helix_angle_recomputes_stiffness(model, helix_grid):
    angles, ds = np.radians([15.0, 25.0]), helix_grid
    assert ds["poincare_y1"].dims == ("helix_angle", "backlash", "poincare_sample")
    # equal to the 1-D point with the pair and its stiffness rebuilt by hand
    pair = eqx_set(model, "helix_angle", angles[1]).pair
    from jaxgear._stiffness._tvms import mesh_stiffness_series

    rebuilt = jg.HelicalPairDynamics(
        pair,
        mesh_stiffness_series(pair, n_harmonics=model.stiffness.n_harmonics, direction="normal"),
        **_fields(model, backlash=2e-5),
    )
    r = simulate(rebuilt, transient_periods=10, kept_periods=12, samples_per_period=4)
    # the stiffness series is rebuilt under vmap: equal to a few ulps, which the adaptive
    # solver turns into about 1e-12 m
    np.testing.assert_allclose(
        ds["poincare_y1"].values[1, 1], np.asarray(r.poincare_ys[:, 0]), rtol=1e-4, atol=1e-9
    )
    assert not np.allclose(ds["dte_mean"].values[0], ds["dte_mean"].values[1])


def _fields(model, **changes):
    names = (
        "speed",
        "torque",
        "backlash",
        "mesh_damping_ratio",
        "error_amplitude",
        "error_harmonics",
        "error_phases",
        "error_mean",
        "bearing_stiffness",
        "bearing_damping_ratio",
        "smoothing_width",
        "dead_zone",
        "mesh_damping",
    )
    return {n: changes.get(n, getattr(model, n)) for n in names}


def test_store_refuses_another_sweep(model, tmp_path):
    store = SweepStore(tmp_path / "s")
    sweep(model, "speed", [3000.0, 4000.0], store=store, **{**QUICK, "lyapunov_periods": 0})
    with pytest.raises(ValueError, match="different sweep"):
        sweep(model, "speed", [3000.0, 5000.0], store=store, **{**QUICK, "lyapunov_periods": 0})
    with pytest.raises(ValueError, match="different sweep"):
        sweep(
            model,
            "speed",
            [3000.0, 4000.0],
            store=store,
            **{
                **QUICK,
                "lyapunov_periods": 0,
                "horizon": jg.Horizon(jg.FixedTransient(11), kept_periods=12, samples_per_period=4),
            },
        )
    # the sweeps, finished or refused, released the store's lock
    other = SweepStore(store.path)
    other._lock(0, 1)
    other.release()


def test_plots(speed_sweep, carried_sweep, helix_grid):
    """The figures draw the dataset's values: every Poincare sample at its parameter value
    (um), the exponent per period below, and the grid's motion classes and exponents."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxgear._plot._sweep import motion_category, plot_bifurcation, plot_map

    fig = plot_bifurcation(speed_sweep)
    top, bottom = fig.axes
    drawn = np.concatenate([c.get_offsets() for c in top.collections])
    x = np.repeat(speed_sweep["speed"].values, 12)
    expected = np.stack([x, 1e6 * speed_sweep["poincare_y1"].values.ravel()], 1)
    order = lambda a: a[np.lexsort(a.T[::-1])]
    np.testing.assert_allclose(order(drawn), order(expected), rtol=1e-12)
    line = bottom.get_lines()[0]  # then the zero and threshold guide lines
    np.testing.assert_array_equal(line.get_ydata(), speed_sweep["lyapunov_per_period"].values)
    assert top.get_ylabel() == "y1 at Poincare section (um)"
    assert bottom.get_xlabel() == "speed (rpm)"
    plt.close(fig)
    fig = plot_bifurcation(carried_sweep, output="y1")
    markers = {c.get_paths()[0].vertices.shape[0] for c in fig.axes[0].collections}
    assert len(markers) == 2  # dots up, crosses down
    assert len(fig.axes[1].get_lines()) == 2 + 2  # up and down, and the two guide lines
    plt.close(fig)
    grid = helix_grid
    fig = plot_map(grid, color="both")
    assert len(fig.axes) == 4  # two maps, two colour bars
    classes, exponents = (ax.collections[0].get_array() for ax in fig.axes[:2])
    category = motion_category(grid["motion"].values, grid["period"].values)
    np.testing.assert_array_equal(np.asarray(classes).reshape(2, 2), category.T)
    np.testing.assert_array_equal(
        np.asarray(exponents).reshape(2, 2), grid["lyapunov_per_period"].values.T
    )
    plt.close(fig)


def test_cli_sweep_and_plot(tmp_path):
    from jaxgear._cli._app import app

    out, png = tmp_path / "b.nc", tmp_path / "b.png"
    args = [
        "sweep",
        "backlash",
        "0",
        "5e-5",
        "--points",
        "3",
        "--speed",
        "10000",
        "--preset",
        "zhang2025_v0",
        "--transient-periods",
        "10",
        "--kept-periods",
        "12",
        "--samples-per-period",
        "4",
        "--lyapunov-periods",
        "3",
        "--chunk-size",
        "4",
        "--out",
        str(out),
        "--plot",
        str(png),
        "--quiet",
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    ds = load_sweep(out)
    assert ds.sizes["backlash"] == 3 and float(ds.attrs["model.speed"]) == 10000.0
    assert ds.attrs["transient"] == "SettledTransient"  # the command's default
    assert png.stat().st_size > 10_000
    assert not (tmp_path / "b.nc.chunks").exists()
    result = CliRunner().invoke(app, ["plot", str(out), "--out", str(tmp_path / "c.png")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "c.png").stat().st_size > 10_000
    assert result.output.strip() == f"wrote {tmp_path / 'c.png'}"
    d = str(tmp_path / "d.nc")
    for bad, message in (
        (
            [
                "sweep",
                "speed",
                "1",
                "2",
                "--preset",
                "zhang2025_v0",
                "--set",
                "torqe=1",
                "--out",
                d,
            ],
            "unknown key 'torqe'",
        ),
        (["sweep", "nothing", "1", "2", "--preset", "zhang2025_v0", "--out", d], "nothing"),
        (["sweep", "speed", "a", "2", "--preset", "zhang2025_v0", "--out", d], "START"),
        (["sweep", "speed", "1", "2", "--preset", "zhang2025_v0"], "--out is required"),
        (["plot", str(tmp_path / "missing.nc"), "--out", str(png)], "no such file"),
        (["plot", str(out)], "--out is required"),
        (
            [*["sweep", "speed", "1", "2", "--preset", "zhang2025_v0", "--out", d]]
            + ["--engine", "diffrax", "--transient", "settled"],
            "FixedTransient",
        ),
    ):
        assert_refused(CliRunner().invoke(app, bad), message)
        assert not (tmp_path / "d.nc").exists()


SHARDED = textwrap.dedent(
    """
    import os, sys, time, resource
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import jaxgear as jg
    from jaxgear._config._dynamics_config import dynamics_from_config
    from jaxgear._sweep._sweeps import sweep
    assert len(jax.devices()) == 2, jax.devices()
    model = dynamics_from_config(jg.load_config("zhang2025_v0"))
    kw = dict(horizon=jg.Horizon(jg.FixedTransient(10), kept_periods=12, samples_per_period=4),
              lyapunov_periods=3, lyapunov_transient=1, chunk_size=4)
    values = np.linspace(3000.0, 16000.0, 4)
    one = sweep(model, "speed", values, devices=1, **kw)
    t, c = time.perf_counter(), time.process_time()
    two = sweep(model, "speed", values, devices=2, **kw)
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    # other batch shapes per device fuse differently: equal to roundoff, which the
    # adaptive solver turns into up to about 1e-12 m (1e-7 of the motion) here
    for name in one.data_vars:
        a, b = one[name].values, two[name].values
        if name in ("status", "motion"):
            np.testing.assert_array_equal(a, b, err_msg=name)
        elif a.dtype.kind == "f":
            scale = np.nanmax(np.abs(a))
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6 * scale, err_msg=name)
    cont1 = sweep(model, "speed", values, mode="continuation", direction="both", chains=2,
                  devices=1, **kw)
    cont2 = sweep(model, "speed", values, mode="continuation", direction="both", chains=2,
                  devices=2, **kw)
    np.testing.assert_allclose(cont1["poincare_y1"].values, cont2["poincare_y1"].values,
                               rtol=1e-4, atol=1e-9)
    print(f"OK cpu/wall={cpu / wall:.2f}")
    """
)


SHARDED_POINTS = textwrap.dedent(
    """
    import sys
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import jaxgear as jg
    from jaxgear._sweep._sweeps import save_sweep, sweep
    assert len(jax.devices()) == 2, jax.devices()
    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    from jaxgear import FixedTransient, Horizon
    options = {options}
    ds = sweep(model, "speed", np.linspace(3000.0, 16000.0, 7), devices=2,
               outputs=("y1",), **options)
    save_sweep(ds, sys.argv[1])
    """
)


@pytest.mark.claim(
    "a sweep sharded over two devices computes every point asked for, each the point's "
    "own simulation",
    reference="`simulate` at each speed in this process (an independent solve)",
    tolerance="Poincare samples and final state rtol 1e-7",
)
def test_sharded_sweep_in_a_subprocess_equals_simulate_at_every_point(model, tmp_path):
    """7 speeds in chunks of 2 over 2 host devices (4 chunks, the last one short, so a
    dropped or misplaced chunk shows), in a process of its own with 2 XLA host devices:
    the dataset has all 7 points, and each equals `simulate` here at that speed."""
    script, out = tmp_path / "sharded.py", tmp_path / "sharded.nc"
    options = {**QUICK, "chunk_size": 2}
    script.write_text(SHARDED_POINTS.format(options=eqx.tree_pformat(options, width=10**6)))
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    proc = subprocess.run(
        [sys.executable, str(script), str(out)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,  # a hang guard only
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    ds = load_sweep(out)
    speeds = np.linspace(3000.0, 16000.0, 7)
    np.testing.assert_array_equal(ds["speed"].values, speeds)
    assert np.all(ds["status"].values == 0) and np.all(ds["motion"].values > 0)
    # The queue engine's clipped steps against simulate's interpolation, both at rtol 1e-8:
    # measured up to 6e-13 m at 16,000 rpm, 3e-8 of the motion's 1e-5 m.
    for i, speed in enumerate(speeds):
        r = simulate(
            eqx_set(model, "speed", speed),
            transient_periods=10,
            kept_periods=12,
            samples_per_period=4,
        )
        expected = np.asarray(r.poincare_ys[:, 0])
        np.testing.assert_allclose(
            ds["poincare_y1"].values[i],
            expected,
            rtol=1e-7,
            atol=1e-7 * np.max(np.abs(expected)),
            err_msg=f"{speed} rpm",
        )
        expected = np.asarray(r.final_state)
        np.testing.assert_allclose(
            ds["final_state"].values[i],
            expected,
            rtol=1e-7,
            atol=1e-7 * np.max(np.abs(expected)),
            err_msg=f"{speed} rpm",
        )


@pytest.mark.slow(
    repeats="test_sweep.py::test_sharded_sweep_in_a_subprocess_equals_simulate_at_every_point"
)
def test_sharded_over_two_host_devices_equals_one_device(tmp_path):
    script = tmp_path / "sharded.py"
    script.write_text(SHARDED)
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    proc = subprocess.run(
        [sys.executable, str(script)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "OK" in proc.stdout
    print(proc.stdout.strip())


def test_motion_codes_from_period_and_exponent():
    """Period-n first; otherwise the exponent per period decides: chaotic above the
    threshold, unsettled below minus it, quasi-periodic between; failed points are 0."""
    from types import SimpleNamespace

    from jaxgear._analysis._response import SignalStats

    numerics = SimpleNamespace(lyapunov_periods=50, chaos_threshold=0.01)
    stats = SignalStats(*(jnp.zeros(()) for _ in range(4)))
    codes = []
    for ok, period, per_period in [
        (True, 2, -0.08),
        (True, 0, 0.3),
        (True, 0, -0.05),
        (True, 0, 0.002),
        (False, 1, -0.1),
    ]:
        out = _sweep._point_outputs(
            numerics,
            ok=jnp.asarray(ok),
            sampled={},
            period=jnp.asarray(period),
            per_period=jnp.asarray(per_period),
            mesh_period=jnp.asarray(1e-3),
            dte=stats,
            mesh_force=stats,
            status=0,
            num_steps=0,
            final_state=jnp.zeros(10),
            transient=jnp.asarray(400),
        )
        codes.append(_sweep.MOTION_NAMES[int(out["motion"])])
    assert codes == ["periodic", "chaotic", "unsettled", "quasi-periodic", "failed"]


# 54 s in CI; opt-in outputs, used by the default calibration test
@pytest.mark.slow(repeats="test_sweep.py::test_dataset_contents")
def test_dte_order_amplitudes_match_a_fourier_transform_in_both_engines():
    """`dte_order_k` of a sweep point is the amplitude of the DTE's component at k times the
    mesh frequency over the kept window: both engines agree with the discrete Fourier
    transform of the same window from `simulate` (the queue engine samples the window with
    both ends and must leave the end out of its sums: with a mean DTE of 12 um an extra
    sample would add 37 nm to every order)."""
    from jaxgear._analysis._response import mesh_deflection_and_force
    from jaxgear._design._objectives import at_speed

    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    options = dict(transient_periods=60, kept_periods=24, samples_per_period=16)
    r = jg.simulate(at_speed(model, 3000.0), **options)
    horizon = jg.Horizon(jg.FixedTransient(60), kept_periods=24, samples_per_period=16)
    dte = np.asarray(mesh_deflection_and_force(r)[0])[:-1]
    spectrum = np.abs(np.fft.rfft(dte)) / dte.size * 2
    reference = [spectrum[24 * k] for k in (1, 2, 3)]
    for engine in (jg.Queue(), jg.Diffrax()):
        ds = jg.sweep(
            model,
            "speed",
            [3000.0],
            engine=engine,
            lyapunov_periods=0,
            dte_orders=True,
            horizon=horizon,
        )
        found = [float(ds[f"dte_order_{k}"][0]) for k in (1, 2, 3)]
        np.testing.assert_allclose(found, reference, rtol=1e-5, atol=1e-12)
        assert ds["dte_order_1"].attrs["units"] == "m"
    plain = jg.sweep(
        model, "speed", [3000.0], engine=jg.Diffrax(), lyapunov_periods=0, horizon=horizon
    )
    assert "dte_order_1" not in plain and plain.dte_rms.item() == ds.dte_rms.item()


@pytest.mark.claim(
    "a settling transient changes no label and no periodic orbit of a sweep, and ends "
    "early only where the motion has settled",
    reference="the same sweep with the fixed transient (the reference horizon)",
    tolerance="labels and periods equal; period-1 Poincare samples rtol 1e-6; chaotic "
    "points run the full transient",
)
def test_a_settled_sweep_keeps_the_fixed_sweeps_labels_and_orbits(model):
    """Three speeds of the v0 preset: two period-1 points (3,000 and 6,000 rpm) and a
    chaotic one (10,400 rpm), at most 400 periods of transient. The settled sweep labels
    them as the fixed one does, its period-1 samples agree to 1e-6 of their largest, and
    it runs fewer periods at the period-1 points and all 400 at the chaotic one, whose
    Poincare samples are another stretch of the same attractor."""
    speeds = np.array([3000.0, 6000.0, 10400.0])
    options = dict(lyapunov_periods=10, lyapunov_transient=1, max_period=8, chunk_size=3)
    runs = {
        kind: sweep(
            model,
            "speed",
            speeds,
            horizon=jg.Horizon(kind(400), kept_periods=24, samples_per_period=4),
            **options,
        )
        for kind in (jg.FixedTransient, jg.SettledTransient)
    }
    fixed, settled = runs[jg.FixedTransient], runs[jg.SettledTransient]
    assert list(fixed.motion.values) == [1, 1, 3]  # periodic, periodic, chaotic
    np.testing.assert_array_equal(settled.motion.values, fixed.motion.values)
    np.testing.assert_array_equal(settled.period.values, fixed.period.values)
    a, b = settled.poincare_y1.values[:2], fixed.poincare_y1.values[:2]
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-6 * np.abs(b).max())
    assert list(fixed.transient_length.values) == [400] * 3
    length = settled.transient_length.values
    assert length[0] < 400 and length[1] < 400 and length[2] == 400, length
    assert settled.attrs["transient"] == "SettledTransient"


def test_the_diffrax_engine_refuses_a_settling_transient(model):
    with pytest.raises(ValueError, match="FixedTransient"):
        sweep(
            model,
            "speed",
            [3000.0],
            engine=jg.Diffrax(),
            horizon=jg.Horizon(jg.SettledTransient(10), kept_periods=4),
        )
