"""Design over gear trains: design variables by the sweep's paths, the vibration measures
of a train against the pair's and against an independent statement of the combined
meshes, the command's train numerics; slow: the gradient of a two-mesh train's band
objective against central differences, and `jaxgear optimize` on the two-stage preset."""

import functools
import json
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _dynamics_reference import preset_model

import jaxgear as jg
from jaxgear._cli._design import _design_model, parse_bounds
from jaxgear._config._train_config import load_train_config, train_from_config
from jaxgear._design._objectives import combine_meshes, vibration_measures
from jaxgear._design._optimise import DesignSpace, design_objective, value_and_gradient
from jaxgear._dynamics._train import GearTrain
from jaxgear._geometry._involute import pair_geometry
from jaxgear._sweep._point import parse_parameter, set_parameters


@functools.lru_cache(maxsize=1)
def ev_train() -> GearTrain:
    return train_from_config(load_train_config("ev_reducer_2stage"))


def test_a_design_space_takes_a_trains_paths():
    train = ev_train()
    names = ("meshes[1].backlash", "meshes[0].helix_angle")
    space = DesignSpace(train, names, jnp.asarray([5e-6, 0.3]), jnp.asarray([30e-6, 0.5]))
    np.testing.assert_array_equal(
        space.initial(), [train.meshes[1].backlash, train.meshes[0].pair.helix_angle]
    )
    model = space.model(jnp.asarray([2e-5, 0.45]))
    assert float(model.meshes[1].backlash) == 2e-5
    assert float(model.meshes[0].pair.helix_angle) == 0.45
    # the changed stage's slice stiffness is rebuilt from its new pair; the other is kept
    rebuilt = jg.SliceMeshStiffness.from_pair(
        model.meshes[0].pair, n_nodes=train.meshes[0].stiffness.coefficients.shape[1]
    )
    np.testing.assert_allclose(model.meshes[0].stiffness.mean, rebuilt.mean, rtol=1e-13)
    assert abs(float(model.meshes[0].stiffness.mean / train.meshes[0].stiffness.mean) - 1) > 1e-3
    np.testing.assert_array_equal(
        model.meshes[1].stiffness.coefficients, train.meshes[1].stiffness.coefficients
    )
    with pytest.raises(ValueError, match=r"design variable 'meshes\[5\]\.backlash'"):
        DesignSpace(train, ("meshes[5].backlash",), jnp.zeros(1), jnp.ones(1))
    with pytest.raises(ValueError, match="error_amplitudes"):
        DesignSpace(train, ("meshes[0].error_amplitudes",), jnp.zeros(1), jnp.ones(1))


def test_two_geometry_fields_rebuild_the_stiffness_once_and_alike():
    pair = preset_model()
    parameters = [parse_parameter(pair, n) for n in ("helix_angle", "face_width")]
    values = [jnp.asarray(0.4), jnp.asarray(0.9 * float(pair.pair.face_width))]
    once = set_parameters(pair, parameters, values)
    one_by_one = parameters[1].set(parameters[0].set(pair, values[0]), values[1])
    np.testing.assert_allclose(once.stiffness.mean, one_by_one.stiffness.mean, rtol=1e-14)
    np.testing.assert_allclose(once.stiffness.cos, one_by_one.stiffness.cos, rtol=1e-12)


def _states_near_equilibrium(model, samples, seed=0):
    """Times over one period and states scattered about the static equilibrium (a few um,
    a few mm/s): the measures are functions of any states, so no solve is needed."""
    rng = np.random.default_rng(seed)
    y0 = np.asarray(model.static_equilibrium())
    n = y0.size // 2
    scale = np.concatenate([np.full(n, 2e-6), np.full(n, 5e-3)])
    ts = np.arange(samples) * float(model.mesh_period) / samples
    return jnp.asarray(ts), jnp.asarray(y0 + scale * rng.standard_normal((samples, y0.size)))


def test_the_measures_of_a_one_mesh_train_are_the_pairs():
    pair = eqx.tree_at(lambda m: m.speed, preset_model(), jnp.asarray(9000.0))
    ts, ys = _states_near_equilibrium(pair, 64)
    want = vibration_measures(pair, ts, ys)
    got = vibration_measures(GearTrain.from_pair(pair), ts, ys)
    for name in want.__dataclass_fields__:
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=1e-9)


def test_a_two_stage_trains_measures_combine_its_meshes():
    """Each figure against an independent statement: the meshes' RMS of their per-mesh
    figures, static mesh forces from the torque and the base radii, the input bearing's
    axial force from its stiffness and damping ratio."""
    train = ev_train()
    ts, ys = _states_near_equilibrium(train, 256)
    m = vibration_measures(train, ts, ys)
    system = train.nondimensional()
    delta, force = jax.vmap(system.mesh)(ts * system.time_scale, system.to_nondimensional(ys))
    delta = np.asarray(delta) * float(system.length_scale)
    force = np.asarray(force) * float(system.force_scale)
    assert delta.shape == (256, 2)
    rms = lambda x: np.sqrt(np.mean((x - x.mean(0)) ** 2, 0))  # noqa: E731
    np.testing.assert_allclose(m.dte_rms, np.sqrt(np.mean(rms(delta) ** 2)), rtol=1e-12)
    np.testing.assert_allclose(m.mesh_force_rms, np.sqrt(np.mean(rms(force) ** 2)), rtol=1e-12)
    np.testing.assert_allclose(
        m.dte_peak_to_peak, np.sqrt(np.mean(np.ptp(delta, 0) ** 2)), rtol=1e-12
    )
    # static mesh forces: the input torque through stage 1, the stage-1 wheel's torque
    # (ratio 65/21) through stage 2, each over its base radius and cos(beta_b)
    geo = [pair_geometry(mesh.pair) for mesh in train.meshes]
    t_in = float(train.torque)
    f1 = t_in / (float(geo[0].pinion.base_radius) * math.cos(float(geo[0].base_helix_angle)))
    t_mid = t_in * 65 / 21
    f2 = t_mid / (float(geo[1].pinion.base_radius) * math.cos(float(geo[1].base_helix_angle)))
    factor = max(force[:, 0].max() / f1, force[:, 1].max() / f2)
    np.testing.assert_allclose(m.dynamic_factor, factor, rtol=1e-10)
    body = train.bodies[0]
    kz = float(body.bearing_stiffness[1])
    cz = (
        2
        * float(np.broadcast_to(body.bearing_damping_ratio, (2,))[1])
        * math.sqrt(kz * float(body.mass))
    )
    n = train.n_dof
    axial = kz * np.asarray(ys)[:, 1] + cz * np.asarray(ys)[:, n + 1]
    np.testing.assert_allclose(m.axial_force_max_abs, np.max(np.abs(axial)), rtol=1e-12)
    # a pair passes unchanged, a largest value is the largest
    assert float(combine_meshes(jnp.asarray(2.5))) == 2.5
    assert float(combine_meshes(jnp.asarray([1.0, 3.0]), largest=True)) == 3.0


def test_the_command_designs_a_train_with_its_files_numerics():
    names = ["meshes[1].backlash"]
    model, paths, numerics = _design_model("ev_reducer_2stage", None, ["torque=15"], names)
    assert paths == names
    assert isinstance(model, GearTrain) and float(model.torque) == 15.0
    h = numerics["horizon"]
    assert (h.transient, h.kept, h.samples_per_period, h.lyapunov) == (8, 8, 1040, 4)
    assert numerics["transient_periods"] == 8 and numerics["samples_per_period"] == 1040
    with pytest.raises(ValueError, match=r"smooth dead zone.*meshes\[1\]\.dead_zone"):
        _design_model("ev_reducer_2stage", None, ["meshes[1].dead_zone=exact"], names)
    lower, upper = parse_bounds(["meshes[1].backlash", "meshes[0].mesh_damping_ratio"], [])
    assert (lower, upper) == ([5e-6, 0.03], [30e-6, 0.15])
    _, _, pair_numerics = _design_model("zhang2025", None, [], ["backlash"])
    assert pair_numerics == {}


# --- slow ---------------------------------------------------------------------------

SMALL_TRAIN = (  # stage 1 21/42, stage 2 21/42: a section of two input-mesh periods
    "gears.g1.teeth=42",
    "gears.p2.teeth=21",
    "gears.g2.teeth=42",
    "meshes[0].stiffness=fourier",
    "meshes[1].stiffness=fourier",
)


# ~2 min: the two-mesh shooting compiled under forward mode
@pytest.mark.slow(
    repeats="test_design.py::test_band_objective_gradient_against_differences_of_simulate"
)
def test_a_trains_design_gradient_matches_central_differences():
    """Both helix angles of a two-stage train (each rebuilds its mesh's TVMS series and
    moves its force projection) on a stable design at two speeds. The Fourier stiffness
    keeps the objective smooth to roundoff; with the slice model's kinks the adaptive
    solver's step choices make central differences noisy at about 3e-4."""
    train = train_from_config(load_train_config("ev_reducer_2stage", None, SMALL_TRAIN))
    names = ("meshes[0].helix_angle", "meshes[1].helix_angle")
    space = DesignSpace(train, names, jnp.asarray([0.3, 0.3]), jnp.asarray([0.5, 0.5]))
    speeds = jnp.asarray([9000.0, 10000.0])
    f = design_objective(space, speeds, transient_periods=100, samples_per_period=32)
    u, h = space.to_unit(space.initial()), 2e-4
    value, grad, (_, _, band) = value_and_gradient(f, "periodic")(u, None)
    assert bool(jnp.all(band.regular))
    fj = eqx.filter_jit(lambda z: f(z, None)[0])

    def central(h):
        return np.asarray([(fj(u.at[i].add(h)) - fj(u.at[i].add(-h))) / (2 * h) for i in range(2)])

    # Central differences are off by O(h^2): on the first helix angle, measured 1.1e-3,
    # 2.7e-4, 7.6e-5 and 1.6e-5 relative at h = 8, 4, 2 and 1e-4 (the gradient is right;
    # the objective curves in it). Richardson's extrapolation of h and h / 2 cancels that
    # term (measured 4.5e-6).
    fd = (4 * central(h / 2) - central(h)) / 3
    np.testing.assert_allclose(grad, fd, rtol=2e-5, atol=1e-6 * abs(float(value)))


@pytest.mark.slow(
    repeats="test_design_trains.py::test_the_command_designs_a_train_with_its_files_numerics"
)
def test_cli_optimizes_the_two_stage_backlashes(tmp_path):
    """Screening and one step of a two-stage train by the command. The preset's own tooth
    counts (21/65, 23/67) make a section of 65 input-mesh periods, whose forward-mode
    shooting took 28 minutes on 2 cores: `SMALL_TRAIN`'s section is 2 periods (same
    bodies, shafts and meshes otherwise)."""
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    out = tmp_path / "design.json"
    args = [
        "optimize",
        "--preset",
        "ev_reducer_2stage",
        "--set",
        "torque=15",
        *(word for setting in SMALL_TRAIN for word in ("--set", setting)),
        "--vary",
        "meshes[0].backlash,meshes[1].backlash",
        "--speeds",
        "10500",
        "--screen",
        "4",
        "--refine",
        "1",
        "--steps",
        "1",
        "--json",
        "--out",
        str(out),
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    record = json.loads(result.stdout.strip().splitlines()[-1])
    for key in (
        "initial",
        "optimum",
        "objective_initial",
        "objective_optimum",
        "steps",
        "margin",
        "active_bounds",
        "screened",
    ):
        assert key in record
    assert set(record["optimum"]) == {"meshes[0].backlash", "meshes[1].backlash"}
    # the default --robust worst searched the train's attractors at the start and optimum
    assert record["robust"] == "worst" and len(record["attractors"]) == 1
    assert record["attractors"][0]["initial"] and record["attractors"][0]["optimum"]
    assert record["objective_optimum"] <= record["objective_initial"]
    assert json.loads(out.read_text())["bounds"]["meshes[1].backlash"] == [5e-6, 30e-6]
