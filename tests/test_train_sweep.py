"""Sweeps of gear trains: the one-mesh train sweeps like the pair (both engines); a
two-stage sweep equals `simulate` point by point and the two engines agree; the CLI sweeps
the two-stage preset with a path override."""

import functools

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import fixed_horizon

import jaxgear as jg
from jaxgear._sweep._point import parse_parameter
from jaxgear._sweep._sweeps import load_sweep, sweep


@functools.lru_cache(maxsize=1)
def ev_train():
    return jg.train_from_config(jg.load_train_config("ev_reducer_2stage"))


# The default run checks the links of this chain one by one: the one-mesh train's
# response is the pair's (test_train.py), and a train's sweep (test_cli_sweeps_the_two_stage_preset)
# and the pair's (test_sweep.py's sharded sweep) each equal `simulate` at their points.
# Here the two sweeps are compared whole, on both engines (about 45 s each, two chunk
# programs and, on the diffrax engine, the Lyapunov run).
@pytest.mark.slow(repeats="test_train.py::test_one_mesh_train_response_equals_the_pairs")
@pytest.mark.parametrize("engine", [jg.Queue(), jg.Diffrax()], ids=["queue", "diffrax"])
def test_one_mesh_train_sweeps_like_the_pair(engine):
    from _dynamics_reference import preset_model

    pair = preset_model()
    train = jg.GearTrain.from_pair(pair)
    speeds = np.linspace(3000.0, 14000.0, 6)
    kw = dict(
        horizon=jg.Horizon(jg.FixedTransient(100), kept_periods=40, samples_per_period=8),
        lyapunov_periods=10 if engine == jg.Diffrax() else 0,
        lyapunov_transient=2,
        max_period=16,
        engine=engine,
    )
    a, b = sweep(pair, "speed", speeds, **kw), sweep(train, "speed", speeds, **kw)
    np.testing.assert_array_equal(b.motion.values, a.motion.values)
    np.testing.assert_array_equal(b.period.values, a.period.values)
    periodic = a.motion.values == 1
    assert periodic.sum() >= 3
    scale = np.nanmax(np.abs(a.poincare_y1.values))
    np.testing.assert_allclose(
        b.poincare_y1.values[periodic], a.poincare_y1.values[periodic], atol=1e-6 * scale
    )
    np.testing.assert_allclose(b.dte_rms.values[periodic, 0], a.dte_rms.values[periodic], rtol=1e-5)
    assert b.dte_rms.dims == ("speed", "mesh") and a.dte_rms.dims == ("speed",)


TWO_STAGE = dict(
    outputs=("y_p1", "dte"),
    horizon=jg.Horizon(jg.FixedTransient(2), kept_periods=3, samples_per_period=130),
    lyapunov_periods=2,
    lyapunov_transient=0,
    max_period=2,
    chunk_size=2,
)
"""The small configuration of the two-stage sweeps: 2 + 3 forcing periods (65 stage-1 mesh
periods each) at 2 samples a stage-1 mesh period; enough to compare engines point by point,
not to settle the motion."""


@pytest.mark.slow(repeats="test_train_sweep.py::test_cli_sweeps_the_two_stage_preset")
def test_two_stage_sweep_engines_agree():
    train = ev_train()
    speeds = np.asarray([9000.0, 12000.0])
    ds = sweep(train, "speed", speeds, engine=jg.Queue(lanes=2), **TWO_STAGE)
    other = sweep(train, "speed", speeds, engine=jg.Diffrax(), **TWO_STAGE)
    np.testing.assert_allclose(other.poincare_y_p1.values, ds.poincare_y_p1.values, rtol=1e-7)
    np.testing.assert_allclose(other.dte_rms.values, ds.dte_rms.values, rtol=1e-6)


def test_train_sweep_parameters_are_paths():
    train = ev_train()
    with pytest.raises(ValueError, match="the train has 2 meshes"):
        sweep(train, "meshes[2].backlash", [1e-5, 2e-5])
    with pytest.raises(ValueError, match=r"meshes\[1\].backlash = -1e-05: meshes\[1\]: backlash"):
        sweep(train, "meshes[1].backlash", [-1e-5, 2e-5])
    with pytest.raises(ValueError, match="unknown field of a gear"):
        sweep(train, "gears.p1.colour", [1.0, 2.0])
    p = parse_parameter(train, "meshes[0].helix_angle")
    changed = p.set(train, jnp.asarray(0.40))
    # the stiffness follows the geometry (the slice TVMS is rebuilt); the other mesh does not
    assert float(changed.meshes[0].stiffness.mean) != float(train.meshes[0].stiffness.mean)
    np.testing.assert_array_equal(
        changed.meshes[1].stiffness.coefficients, train.meshes[1].stiffness.coefficients
    )
    q = parse_parameter(train, "gears.g2.bearing_stiffness[0]")
    assert float(q.set(train, jnp.asarray(2e9)).bodies[3].bearing_stiffness[0]) == 2e9


@pytest.mark.claim(
    "a gear train's sweep equals `simulate` of the train at the same points",
    reference="`simulate` (diffrax, dense interpolation) at each speed, DTE RMS by NumPy",
    tolerance="Poincare samples rtol 1e-7; DTE RMS per mesh rtol 1e-6",
)
def test_cli_sweeps_the_two_stage_preset(tmp_path):
    """`jaxgear sweep` of the two-stage preset with a changed stage-2 backlash (the small
    configuration of TWO_STAGE: 2 + 3 forcing periods of 65 stage-1 mesh periods, 2 samples
    a stage-1 period; no Lyapunov run, which would double the compiled program and which
    `test_one_mesh_train_sweeps_like_the_pair` checks on a train): the dataset and figure,
    and each point equal to `simulate` of the same train at that speed."""
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    out = tmp_path / "s.nc"
    result = CliRunner().invoke(
        app,
        [
            "sweep",
            "speed",
            "9000",
            "12000",
            "--points",
            "2",
            "--preset",
            "ev_reducer_2stage",
            "--set",
            "meshes[1].backlash=2e-5",
            "--transient-periods",
            "2",
            "--kept-periods",
            "3",
            "--samples-per-period",
            "130",
            "--lyapunov-periods",
            "0",
            "--out",
            str(out),
            "--plot",
            str(tmp_path / "s.png"),
            "--quiet",
        ],
    )
    assert result.exit_code == 0, result.output
    ds = load_sweep(out)
    assert ds.attrs["model.meshes[1].backlash"] == 2e-5
    assert ds.poincare_y_p1.shape == (2, 3) and ds.dte_rms.shape == (2, 2)
    assert ds.attrs["section_input_mesh_periods"] == 65.0
    assert (tmp_path / "s.png").stat().st_size > 10_000
    train = ev_train()
    train = parse_parameter(train, "meshes[1].backlash").set(train, jnp.asarray(2e-5))
    for i, v in enumerate((9000.0, 12000.0)):
        r = jg.simulate(
            eqx.tree_at(lambda t: t.speed, train, jnp.asarray(v)),
            transient_periods=2,
            kept_periods=3,
            samples_per_period=130,
        )
        y = np.asarray(r.poincare_ys[:, 0])
        np.testing.assert_allclose(ds.poincare_y_p1.values[i], y, rtol=1e-7)
        delta, _ = jg.mesh_deflection_and_force(r)
        np.testing.assert_allclose(ds.dte_rms.values[i], np.std(np.asarray(delta), 0), rtol=1e-6)


def _assert_queue_sweep_equals_simulate(train, speeds, kw, controller, *, atol, max_steps=None):
    """The queue engine's Poincare samples of `y1` equal `simulate`'s at each speed, to
    `atol` of their largest value."""
    ds = sweep(
        train,
        "speed",
        speeds,
        lyapunov_periods=0,
        max_period=2,
        stepsize_controller=controller,
        max_steps=max_steps,
        horizon=fixed_horizon(**kw),
    )
    for i, v in enumerate(speeds):
        r = jg.simulate(
            eqx.tree_at(lambda t: t.speed, train, jnp.asarray(v)),
            stepsize_controller=controller,
            max_steps=max_steps,
            **kw,
        )
        y = np.asarray(r.poincare_ys[:, 0])
        np.testing.assert_allclose(ds.poincare_y1.values[i], y, rtol=0, atol=atol * np.abs(y).max())


@pytest.mark.slow(
    repeats="test_train_sweep.py::test_a_table_with_a_jump_sweeps_on_the_queue_engine_like_simulate"
)
def test_queue_engine_lands_on_the_jumps_of_a_spur_pair():
    """A spur pair with its exact (jumping) stiffness: the queue engine ends its steps on the
    jumps as `simulate` does (diffrax jump times), and the two agree to the tolerance."""
    import diffrax

    from jaxgear._config._dynamics_config import dynamics_from_config

    cfg = jg.load_config("zhang2025_v0", overrides=["helix_angle=0", "speed=3000"])
    model = dynamics_from_config(cfg)
    train = jg.GearTrain.from_pair(model)
    train = eqx.tree_at(
        lambda t: t.meshes[0].stiffness, train, jg.SliceMeshStiffness.from_pair(model.pair)
    )
    assert train.nondimensional().has_jumps
    speeds = np.asarray([3000.0, 4000.0])
    kw = dict(transient_periods=30, kept_periods=4, samples_per_period=4)
    controller = diffrax.PIDController(rtol=1e-10, atol=1e-12)
    _assert_queue_sweep_equals_simulate(train, speeds, kw, controller, atol=1e-7)


def test_a_table_with_a_jump_sweeps_on_the_queue_engine_like_simulate():
    """A user's table with a repeated phase (a jump): the jump is declared, the queue engine
    runs the table per lane and lands on the jump, and agrees with `simulate`."""
    import diffrax

    from jaxgear._config._dynamics_config import dynamics_from_config

    cfg = jg.load_config("zhang2025_v0", overrides=["helix_angle=0", "speed=3000"])
    model = dynamics_from_config(cfg)
    exact = jg.SliceMeshStiffness.from_pair(model.pair)
    jump = float(np.unique(np.asarray(exact.jump_phases()))[1])
    grid = np.linspace(0.0, 1.0, 257)[:-1]
    grid = np.sort(np.concatenate([grid[np.abs(grid - jump) > 1e-3], [jump, jump]]))
    values = np.array(exact(jnp.asarray(grid)))
    i = int(np.flatnonzero(grid == jump)[0])
    values[i] = float(exact(jnp.asarray(jump - 1e-12)))  # the value from the left
    table = jg.TabulatedMeshStiffness(grid, values)
    np.testing.assert_allclose(table.jump_phases(), [jump])
    train = eqx.tree_at(lambda t: t.meshes[0].stiffness, jg.GearTrain.from_pair(model), table)
    kw = dict(transient_periods=20, kept_periods=4, samples_per_period=4)
    # a linear table has a slope kink at every row, which costs an adaptive solver steps
    controller = diffrax.PIDController(rtol=1e-9, atol=1e-11)
    speeds = np.asarray([3000.0, 3500.0])
    _assert_queue_sweep_equals_simulate(train, speeds, kw, controller, atol=1e-6, max_steps=400_000)


def test_a_train_whose_forcing_has_no_short_common_period():
    train = ev_train()
    short = jg.GearTrain(
        train.bodies,
        train.meshes,
        train.shafts,
        train.speed,
        train.torque,
        train.names,
        max_section_periods=10,
    )
    section = short.excitation()
    assert not section.periodic and section.input_mesh_periods == 1
    with pytest.raises(ValueError, match="not periodic at its section"):
        jg.periodic_response(short, transient_periods=0)
    from jaxgear._sweep._point import _no_period_unless_periodic_forcing

    assert int(_no_period_unless_periodic_forcing(short, jnp.asarray(1))) == 0
    assert int(_no_period_unless_periodic_forcing(train, jnp.asarray(1))) == 1
