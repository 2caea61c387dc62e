"""Tooth modifications as design variables: a mesh's relief in train files and as a
parameter path, its checks, the pair made its one-mesh train for the command; slow: the
gradient of the band objective in the relief amount and length against central
differences."""

import functools

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from typer.testing import CliRunner

from jaxgear._cli._app import app
from jaxgear._cli._design import _design_model
from jaxgear._config._train_config import load_train_config, train_from_config
from jaxgear._design._optimise import DesignSpace, design_objective, value_and_gradient
from jaxgear._geometry._involute import pair_geometry
from jaxgear._stiffness._modifications import PairModification, ToothModification
from jaxgear._stiffness._modified_mesh import ModifiedMeshStiffness
from jaxgear._sweep._point import _check_values, parse_parameter


RELIEF = ("meshes[0].pinion_tip_relief=1e-5", "meshes[0].pinion_tip_relief_length=2e-3")


@functools.lru_cache(maxsize=1)
def relieved_train():
    return train_from_config(load_train_config("ev_reducer_2stage", None, RELIEF))


def test_a_train_file_gives_a_mesh_its_relief():
    train = relieved_train()
    stiffness = train.meshes[0].stiffness
    assert isinstance(stiffness, ModifiedMeshStiffness)
    assert float(stiffness.modification.pinion.tip_relief) == 1e-5
    assert float(stiffness.modification.gear.tip_relief) == 0.0
    want = ModifiedMeshStiffness.from_pair(
        train.meshes[0].pair, PairModification(ToothModification(1e-5, 2e-3))
    )
    np.testing.assert_allclose(stiffness.deficit, want.deficit, rtol=1e-13, atol=0)
    assert not isinstance(train.meshes[1].stiffness, ModifiedMeshStiffness)


def test_a_relief_is_a_parameter_path_and_rebuilds_its_mesh():
    train = relieved_train()
    p = parse_parameter(train, "meshes[0].pinion_tip_relief")
    assert float(p.value(train)) == 1e-5
    changed = p.set(train, jnp.asarray(2e-5))
    assert float(changed.meshes[0].stiffness.modification.pinion.tip_relief) == 2e-5
    # the deficit table is rebuilt: twice the amount, a larger gap to close
    assert float(changed.meshes[0].stiffness.step) > 1.5 * float(train.meshes[0].stiffness.step)
    space = DesignSpace(
        train,
        ("meshes[0].pinion_tip_relief", "meshes[1].backlash"),
        jnp.asarray([0.0, 5e-6]),
        jnp.asarray([3e-5, 3e-5]),
    )
    np.testing.assert_array_equal(space.initial(), [1e-5, float(train.meshes[1].backlash)])


def test_bad_reliefs_are_refused_naming_them():
    with pytest.raises(ValueError, match=r"meshes\[0\]\.pinion_tip_relief_length must be positive"):
        train_from_config(
            load_train_config("ev_reducer_2stage", None, ["meshes[0].pinion_tip_relief=1e-5"])
        )
    with pytest.raises(ValueError, match=r"meshes\[0\]\.gear_crowning must be >= 0 \(m\)"):
        train_from_config(
            load_train_config("ev_reducer_2stage", None, ["meshes[0].gear_crowning=-1e-6"])
        )
    with pytest.raises(ValueError, match="need the slice stiffness"):
        train_from_config(
            load_train_config("ev_reducer_2stage", None, [*RELIEF, "meshes[0].stiffness=fourier"])
        )
    with pytest.raises(ValueError, match=r"mesh 1 has unmodified teeth"):
        parse_parameter(relieved_train(), "meshes[1].pinion_tip_relief")
    train = relieved_train()
    path = pair_geometry(train.meshes[0].pair)
    longer = float(path.path_end - path.path_start) * 1.1
    p = parse_parameter(train, "meshes[0].pinion_tip_relief_length")
    with pytest.raises(ValueError, match="pinion_tip_relief_length"):
        _check_values(train, p, np.asarray([1e-3, longer]))


def test_the_command_designs_a_pairs_relief_on_its_one_mesh_train():
    names = ["pinion_tip_relief", "pinion_tip_relief_length", "backlash", "pinion.mass"]
    model, paths, numerics = _design_model("zhang2025_v0", None, [], names)
    assert paths == [
        "meshes[0].pinion_tip_relief",
        "meshes[0].pinion_tip_relief_length",
        "meshes[0].backlash",
        "gears.1.mass",
    ]
    assert isinstance(model.meshes[0].stiffness, ModifiedMeshStiffness) and numerics == {}
    # a relief with no length is refused at the bounds, one line, exit 2
    result = CliRunner().invoke(
        app, ["optimize", "--preset", "zhang2025_v0", "--vary", "pinion_tip_relief"]
    )
    assert result.exit_code == 2
    assert "tip_relief_length must be positive" in result.output
    assert len(result.output.strip().splitlines()) == 1


# ~4 min: the deficit table and the orbit compiled under forward mode
@pytest.mark.slow(
    repeats="test_design.py::test_band_objective_gradient_against_differences_of_simulate"
)
def test_the_relief_gradient_matches_central_differences():
    """Amount and length of the pinion's tip relief at 3,000 rpm and 100 N m, a stable
    period-1 design (the relief is sized near this load). Central differences of the
    slice model are noisy at about 5e-5 (the kinks; see test_design_trains)."""
    names = ["pinion_tip_relief", "pinion_tip_relief_length"]
    model, paths, _ = _design_model("zhang2025_v0", None, ["torque=100"], names)
    geo = pair_geometry(model.meshes[0].pair)
    path = float(geo.path_end - geo.path_start)
    space = DesignSpace(
        model, tuple(paths), jnp.asarray([0.0, 0.2 * path]), jnp.asarray([20e-6, 0.6 * path])
    )
    f = design_objective(space, jnp.asarray([3000.0]), transient_periods=100, samples_per_period=32)
    u, h = jnp.asarray([0.4, 0.5]), 1e-4
    value, grad, (_, _, band) = value_and_gradient(f, "periodic")(u, None)
    assert bool(jnp.all(band.regular))
    fj = eqx.filter_jit(lambda z: f(z, None)[0])
    fd = np.asarray([(fj(u.at[i].add(h)) - fj(u.at[i].add(-h))) / (2 * h) for i in range(2)])
    np.testing.assert_allclose(grad, fd, rtol=2e-4)
    assert abs(float(grad[0])) > 0.1 * float(value)  # the relief counts
