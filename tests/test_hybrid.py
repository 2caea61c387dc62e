"""The hybrid diagram (`jaxgear.hybrid_diagram`) against the brute-force sweep of the same
values: its shot period-1 points are the sweep's orbits, its other points the sweep's."""

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgear as jg


# Short windows and no Lyapunov exponent keep the compilation small; the 400 transient
# periods settle the period-1 motion to well below 1e-8 m. The brute-force reference takes
# the hybrid's chunk shape (32 values, chunk_size 32), so it is not compiled again.
SETTINGS = dict(
    outputs=("y1", "dte"),
    horizon=jg.Horizon(jg.FixedTransient(400), kept_periods=8, samples_per_period=8),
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
    from jaxgear._plot._sweep import plot_bifurcation

    hybrid, brute = diagrams
    assert set(brute.data_vars) <= set(hybrid.data_vars)
    assert hybrid["method"].attrs["flag_meanings"] == "brute_force shooting"
    path = tmp_path / "h.nc"
    jg.save_sweep(hybrid, path)
    again = jg.load_sweep(path)
    np.testing.assert_array_equal(again["method"].values, hybrid["method"].values)
    assert again.attrs["mode"] == "hybrid" and again.attrs["parameter"] == "speed"
    # the figure of the reloaded diagram draws every Poincare sample of every speed at its
    # stored value (in um) and speed
    fig = plot_bifurcation(again)
    points = np.concatenate([c.get_offsets() for c in fig.axes[0].collections])
    stored = again["poincare_y1"].values * 1e6
    speeds = np.repeat(again["speed"].values[:, None], stored.shape[1], 1)
    expected = np.stack([speeds.ravel(), stored.ravel()], 1)
    order = lambda a: a[np.lexsort((a[:, 1], a[:, 0]))]  # noqa: E731
    np.testing.assert_allclose(order(np.asarray(points)), order(expected), rtol=1e-12)


def _with_branch(hybrid):
    """The diagram with a made-up branch of 6 orbits over its first speeds, stable then
    unstable, and one fold on it: the variables `hybrid_diagram(..., branches=True)` adds."""
    p = SPEEDS[:6]
    stable = np.array([1, 1, 1, 0, 0, 0], np.int8)
    radius = np.where(stable == 1, 0.9, 1.2)
    flags = {"flag_values": np.arange(3, dtype=np.int8), "flag_meanings": "fold a b"}
    return hybrid.assign(
        branch_parameter=("branch_point", p, {"units": "rpm"}),
        branch_id=("branch_point", np.zeros(6, np.int64)),
        branch_poincare_y1=("branch_point", np.linspace(4e-6, 6e-6, 6), {"units": "m"}),
        branch_poincare_dte=("branch_point", np.linspace(4e-6, 6e-6, 6), {"units": "m"}),
        branch_stable=("branch_point", stable),
        branch_spectral_radius=("branch_point", radius),
        bifurcation_kind=("bifurcation", np.zeros(1, np.int8), flags),
        bifurcation_parameter=("bifurcation", p[2:3] + 1.0, {"units": "rpm"}),
        bifurcation_poincare_y1=("bifurcation", np.array([5e-6]), {"units": "m"}),
        bifurcation_poincare_dte=("bifurcation", np.array([5e-6]), {"units": "m"}),
    )


def _line_styles(fig):
    return {line.get_linestyle() for line in fig.axes[0].lines}


def test_figure_draws_branches_solid_and_dashed(diagrams):
    import matplotlib

    matplotlib.use("Agg")
    from jaxgear._plot._sweep import plot_bifurcation

    hybrid, _ = diagrams
    assert "branch_point" not in hybrid.dims  # branches=False by default
    assert _line_styles(plot_bifurcation(hybrid)) == set()
    fig = plot_bifurcation(_with_branch(hybrid))
    assert {"-", "--"} <= _line_styles(fig)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert {"stable branch", "unstable branch", "fold"} <= set(labels)
    stable_only = _with_branch(hybrid).assign(branch_stable=("branch_point", np.ones(6, np.int8)))
    assert "--" not in _line_styles(plot_bifurcation(stable_only))


def test_no_branch_gives_empty_variables(diagrams, tmp_path):
    import xarray as xr

    from jaxgear._sweep._hybrid import _branch_variables

    hybrid, _ = diagrams
    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    settings = dict(solver=SETTINGS["solver"], controller=SETTINGS["stepsize_controller"])
    empty = hybrid.assign(
        _branch_variables(
            jg.ModelFamily(model, "speed"),
            hybrid,
            [],
            SETTINGS["outputs"],
            8,
            8,
            settings=settings | {"n_devices": 1},
            batch=16,
        )
    )
    assert empty.sizes["branch_point"] == empty.sizes["bifurcation"] == empty.sizes["branch"] == 0
    path = tmp_path / "e.nc"
    jg.save_sweep(empty, path)
    xr.testing.assert_identical(jg.load_sweep(path), empty)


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

    from jaxgear._cli._app import app

    args = ["sweep", "speed", "8000", "9000", "--preset", "zhang2025_v0"]
    args += ["--method", "continuation", "--grid", "backlash", "1e-5", "2e-5"]
    result = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "h.nc")])
    assert result.exit_code == 2, result.output
    assert "--method continuation" in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_sweep_command_refuses_branches_without_continuation(tmp_path):
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    args = ["sweep", "speed", "8000", "9000", "--preset", "zhang2025_v0", "--branches"]
    result = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "h.nc")])
    assert result.exit_code == 2, result.output
    assert "--branches" in result.stderr and "--method continuation" in result.stderr
    assert list(tmp_path.iterdir()) == []


# The branches (slow: the continuation's corrector compiles, ~25 s, and the two branches
# through 10,500-11,000 rpm take ~30 s more on two busy cores).


@pytest.fixture(scope="module")
def branched():
    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    return model, jg.hybrid_diagram(
        model, "speed", SPEEDS, every=4, batch=16, chunk_size=32, branches=True, **SETTINGS
    )


@pytest.mark.slow(repeats="test_hybrid.py::test_shot_points_are_the_sweeps_orbits")
def test_branches_start_at_the_period1_stretches(branched):
    _, ds = branched
    p1 = np.flatnonzero((ds["motion"].values == 1) & (ds["period"].values == 1))
    first = SPEEDS[p1[0]]
    # From the first period-1 point down and up; the branch up reaches the second
    # stretch (from 10,881.5 rpm, past the Neimark-Sacker point), which starts none.
    assert np.any(np.diff(p1) > 1)  # there is a second stretch
    np.testing.assert_array_equal(ds["branch_start"].values, [first, first])
    np.testing.assert_array_equal(ds["branch_stop"].values, [SPEEDS[-1], SPEEDS[0]])
    assert list(ds["branch_status"].values) == ["reached stop", "reached stop"]
    p = ds["branch_parameter"].values
    assert p.min() == SPEEDS[0] and p.max() == SPEEDS[-1]  # bounded to the sweep's range


@pytest.mark.slow(repeats="test_hybrid.py::test_shot_points_are_the_sweeps_orbits")
def test_branch_orbits_are_the_shot_orbits_and_its_bifurcations(branched):
    from jaxgear._sweep._hybrid import _default_branch_options

    model, ds = branched
    family = jg.ModelFamily(model, "speed")
    i = int(np.flatnonzero(SPEEDS == ds["branch_start"].values[0])[0])
    guess = family.from_si(jnp.asarray(SPEEDS[i]), jnp.asarray(ds["final_state"].values[i]))
    options = _default_branch_options(SPEEDS)
    # The same continuation again, by hand, from the diagram's orbit there (its guess
    # converted outside the hybrid's compiled function: equal to the last bits only, so
    # Newton ends a little elsewhere along the branch; measured 6e-9 rpm, 6e-12 m).
    again = jg.continue_orbits(family, SPEEDS[i], SPEEDS[-1], guess, options=options)
    rows = ds["branch_id"].values == 0
    np.testing.assert_allclose(ds["branch_parameter"].values[rows], again.parameter, rtol=1e-10)
    np.testing.assert_allclose(ds["branch_state"].values[rows], again.state, atol=1e-10)
    on = ds["bifurcation_branch"].values == 0
    np.testing.assert_array_equal(ds["bifurcation_kind"].values[on], again.bifurcation_kind)
    np.testing.assert_allclose(
        ds["bifurcation_parameter"].values[on], again.bifurcation_parameter, rtol=1e-10
    )
    kinds = {jg.BIFURCATION_LABELS[k] for k in ds["bifurcation_kind"].values}
    assert {"period-doubling", "neimark-sacker"} <= kinds  # 10,709 and 10,777 / 10,882 rpm
    # At the sweep's speeds: the stable orbits of the branch are the shot orbits.
    shot = np.flatnonzero(ds["method"].values == 1)
    at = jg.orbits_at(family, again, SPEEDS[shot], options=options, batch=1)
    states = np.asarray(at.state)
    for k, j in enumerate(shot):
        mine = np.asarray(at.value_index) == k
        assert mine.any(), SPEEDS[j]
        gap = np.abs(states[mine, :5] - ds["final_state"].values[j, :5]).max(1)
        assert gap.min() < 1e-9, (SPEEDS[j], gap.min())
        assert np.asarray(at.stable)[mine][np.argmin(gap)]


@pytest.mark.slow(repeats="test_hybrid.py::test_figure_draws_branches_solid_and_dashed")
def test_branch_stability_dataset_and_figure(branched, tmp_path):
    import matplotlib
    import xarray as xr

    matplotlib.use("Agg")
    from jaxgear._plot._sweep import plot_bifurcation

    _, ds = branched
    radius, stable = ds["branch_spectral_radius"].values, ds["branch_stable"].values
    np.testing.assert_array_equal(stable, (radius < 1).astype(np.int8))
    assert stable.any() and not stable.all()
    path = tmp_path / "b.nc"
    jg.save_sweep(ds, path)
    again = jg.load_sweep(path)
    xr.testing.assert_identical(again, ds)
    fig = plot_bifurcation(again)
    assert {"-", "--"} <= _line_styles(fig)


# ~60 s: compiles the preset's sweep chunks, shooting and continuation
@pytest.mark.slow(repeats="test_hybrid.py::test_diagram_is_a_sweep_dataset")
def test_sweep_command_writes_a_hybrid_diagram(tmp_path):
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    out, figure = tmp_path / "h.nc", tmp_path / "h.png"
    args = ["sweep", "speed", "8000", "8300", "--points", "13", "--preset", "zhang2025_v0"]
    args += ["--method", "continuation", "--every", "4", "--quiet"]
    result = CliRunner().invoke(app, [*args, "--out", str(out), "--plot", str(figure)])
    assert result.exit_code == 0, result.output
    assert "13 points" in result.output and "by shooting" in result.output
    ds = jg.load_sweep(out)
    assert ds.sizes["speed"] == 13 and np.all(ds["method"].values[[0, 4, 8, 12]] == 0)
    assert np.all(ds["method"].values[[1, 2, 3]] == 1)  # period-1 between coarse points
    assert ds.sizes["branch"] == 1 and "branch(es)" in result.output  # branches by default
    assert figure.stat().st_size > 10_000
    result = CliRunner().invoke(app, ["plot", str(out), "--out", str(tmp_path / "again.png")])
    assert result.exit_code == 0, result.output
    result = CliRunner().invoke(app, [*args, "--no-branches", "--out", str(tmp_path / "n.nc")])
    assert result.exit_code == 0, result.output
    assert "branch" not in jg.load_sweep(tmp_path / "n.nc").dims


# A two-stage train with a short common period: the preset with a 46-tooth stage-1 wheel,
# so that the stage-2 mesh (23 teeth on the intermediate shaft) runs at half the input
# mesh frequency and the section is 2 input-mesh periods (the preset's is 65), at 20 N m,
# where its period-1 branch folds twice near 11,060 rpm (a jump up and a jump down).
TRAIN_SETTINGS = dict(
    outputs=("y_p1", "dte"),
    horizon=jg.Horizon(jg.FixedTransient(100), kept_periods=8, samples_per_period=16),
    lyapunov_periods=0,
    max_period=4,
)
TRAIN_SPEEDS = np.linspace(11040.0, 11100.0, 13)


@pytest.fixture(scope="module")
def train_diagrams():
    """The train's hybrid diagram with its branches, and its sweeps up and down in
    continuation mode (each point from the previous one's state)."""
    from jaxgear._config._train_config import load_train_config, train_from_config

    overrides = ["gears.g1.teeth=46", "torque=20"]
    train = train_from_config(load_train_config("ev_reducer_2stage", None, overrides))
    hybrid = jg.hybrid_diagram(
        train,
        "speed",
        TRAIN_SPEEDS,
        every=3,
        batch=4,
        chunk_size=4,
        engine=jg.Queue(lanes=4),
        branches=True,
        **TRAIN_SETTINGS,
    )
    sweeps = jg.sweep(
        train, "speed", TRAIN_SPEEDS, mode="continuation", direction="both", **TRAIN_SETTINGS
    )
    return train, hybrid, sweeps


def test_a_trains_shot_points_are_its_sweeps_orbits(train_diagrams):
    """The hybrid diagram of a two-stage train: its shot points equal the up-sweep's
    orbits there (below both folds, the one attractor), mesh by mesh."""
    train, hybrid, sweeps = train_diagrams
    assert train.section_mesh_periods == 2
    shot = hybrid["method"].values == 1
    np.testing.assert_array_equal(np.flatnonzero(shot), [1, 2])
    up = sweeps.sel(direction="up")
    assert np.all(up["motion"].values[shot] == 1) and np.all(up["period"].values[shot] == 1)
    assert hybrid["dte_rms"].dims == ("speed", "mesh")
    assert hybrid["poincare_dte"].dims == ("speed", "poincare_sample", "mesh")
    for key in ("poincare_y_p1", "poincare_dte", "dte_rms", "dte_mean", "dte_peak_to_peak"):
        np.testing.assert_allclose(
            hybrid[key].values[shot], up[key].values[shot], rtol=0, atol=1e-9, err_msg=key
        )
    n = train.n_dof
    np.testing.assert_allclose(
        hybrid["final_state"].values[shot, :n], up["final_state"].values[shot, :n], atol=1e-9
    )
    assert np.all(hybrid["spectral_radius"].values[shot] < 1 - 1e-3)


def test_a_trains_branch_folds_where_its_sweeps_jump(train_diagrams):
    """The continued period-1 branch of the train: stable, then unstable between two
    folds (at f_up > f_down), then stable again; the sweep up follows its lower stable
    segment to f_up and then the upper one, the sweep down the upper segment to f_down
    and then the lower one: the RMS DTE of each mesh, at the values 4 rpm or more from
    the fold each sweep jumps at (where its 100 transient periods have settled), within
    1 % of the branch's (interpolated linearly between its points)."""
    _, hybrid, sweeps = train_diagrams
    kinds = hybrid["bifurcation_kind"].values
    folds = np.sort(hybrid["bifurcation_parameter"].values)
    assert list(kinds) == [0, 0]  # BIFURCATION_LABELS[0]: fold
    f_down, f_up = folds
    assert TRAIN_SPEEDS[0] < f_down < f_up - 5 and f_up < TRAIN_SPEEDS[-1]
    assert list(hybrid["branch_status"].values) == ["reached stop"]
    p = hybrid["branch_parameter"].values
    stable = hybrid["branch_stable"].values.astype(bool)
    runs = np.split(np.arange(p.size), np.flatnonzero(np.diff(stable.astype(int))) + 1)
    assert [bool(stable[r[0]]) for r in runs] == [True, False, True]
    lower, upper = runs[0], runs[2]
    rms = hybrid["branch_dte_rms"].values  # (branch_point, mesh)

    def along(segment):
        return np.stack(
            [np.interp(TRAIN_SPEEDS, p[segment], rms[segment, m]) for m in range(2)], -1
        )

    lo, hi = along(lower), along(upper)
    settled = {}
    for direction, fold in (("up", f_up), ("down", f_down)):
        swept = sweeps["dte_rms"].sel(direction=direction).values  # (speed, mesh)
        far = np.abs(TRAIN_SPEEDS - fold) >= 4  # settled: away from the fold it jumps at
        on_lower = TRAIN_SPEEDS < fold
        nearer_lower = np.abs(swept - lo).sum(1) < np.abs(swept - hi).sum(1)
        np.testing.assert_array_equal(nearer_lower[far], on_lower[far], err_msg=direction)
        target = np.where(on_lower[:, None], lo, hi)
        np.testing.assert_allclose(swept[far], target[far], rtol=1e-2, err_msg=direction)
        settled[direction] = far
    # hysteresis: between the folds the sweep up is on the lower segment, the sweep down
    # on the upper one
    assert np.any(settled["up"] & settled["down"] & (f_down < TRAIN_SPEEDS) & (TRAIN_SPEEDS < f_up))


@pytest.mark.slow(repeats="test_hybrid.py::test_a_trains_shot_points_are_its_sweeps_orbits")
def test_the_two_stage_presets_shot_points_are_its_sweeps_orbits():
    """The same on `ev_reducer_2stage` itself, whose section is 65 input-mesh periods: each
    Newton iteration integrates the orbit and its 22 x 22 monodromy matrix over the 65
    periods. The shot points equal a brute-force sweep from rest (8 sections of transient,
    520 input-mesh periods) to 1e-5 relative."""
    from jaxgear._config._train_config import load_train_config, train_from_config

    train = train_from_config(load_train_config("ev_reducer_2stage"))
    speeds = np.linspace(11000.0, 12000.0, 5)
    kw = dict(
        outputs=("y_p1", "dte"),
        horizon=jg.Horizon(jg.FixedTransient(8), kept_periods=3, samples_per_period=130),
        lyapunov_periods=0,
        max_period=2,
        chunk_size=2,
        engine=jg.Queue(lanes=2),
    )
    hybrid = jg.hybrid_diagram(train, "speed", speeds, every=4, batch=2, **kw)
    shot = hybrid["method"].values == 1
    np.testing.assert_array_equal(np.flatnonzero(shot), [1, 2, 3])
    brute = jg.sweep(train, "speed", speeds[shot], **kw)
    assert np.all(brute["motion"].values == 1) and np.all(brute["period"].values == 1)
    for key in ("poincare_y_p1", "poincare_dte", "dte_rms", "dte_peak_to_peak"):
        np.testing.assert_allclose(
            hybrid[key].values[shot], brute[key].values, rtol=1e-5, err_msg=key
        )
    assert np.all(hybrid["spectral_radius"].values[shot] < 1 - 1e-3)
