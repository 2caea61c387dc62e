"""The parameter registry (`jaxgear._parameters`): it covers every field of the models and
every configuration key, its ranges are the ones the models enforce, and its design bounds
and units are the ones the sweeps and the design use."""

import dataclasses
import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgear as jg
from jaxgear import _parameters as registry
from jaxgear._cli._design import DEFAULT_BOUNDS, _unit_of
from jaxgear._dynamics._pair_parameters import parameter_units
from jaxgear._dynamics._train_parameters import parse_train_parameter


def _fields(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls) if f.init}


def test_every_model_field_is_declared():
    assert _fields(jg.Gear) == set(registry.GEAR)
    assert _fields(jg.GearPair) - {"pinion", "gear"} == set(registry.PAIR)
    pair_model = _fields(jg.HelicalPairDynamics) - {"pair", "stiffness", "stiffness_from_pair"}
    options = {"contact": {"dead_zone", "smoothing_width"}, "damping": {"mesh_damping"}}
    for option, keys in options.items():  # the option objects, by their configuration keys
        pair_model.remove(option)
        pair_model |= keys
    assert pair_model == set(registry.DYNAMICS)
    body = _fields(jg.Body)
    assert body <= set(registry.BODY)
    mesh = _fields(jg.Mesh) - {"pair", "stiffness", "contact", "damping"}
    aliases = {"damping_ratio": "mesh_damping_ratio", "driver": "driver", "driven": "driven"}
    assert {aliases.get(f, f) for f in mesh} <= set(registry.MESH)
    assert _fields(jg.Shaft) == set(registry.SHAFT)


def test_bounds_hold_and_read_as_words():
    positive = registry.Bound(0.0, strict_low=True)
    assert positive.holds(np.array([1e-9, 0.0, -1.0, np.nan])).tolist() == [
        True,
        False,
        False,
        False,
    ]
    assert positive.text("rpm") == "> 0 (rpm)"
    assert registry.Bound(0.0, 1.0, True, True).text() == "in (0, 1)"
    assert registry.PAIR["helix_angle"].requirement() == "in [0, 45) deg"
    assert registry.Bound(5).text() == ">= 5"


@pytest.mark.parametrize(
    "group, name",
    [(g, n) for g, ps in registry.GROUPS.items() for n, p in ps.items() if p.bound is not None],
)
def test_a_value_outside_the_range_is_refused_naming_it(group, name):
    parameter = registry.GROUPS[group][name]
    bound = parameter.bound
    outside = (bound.low - 1.0) if bound.low is not None else (bound.high + 1.0)
    with pytest.raises(ValueError, match=f"^{name} must "):
        parameter.check(outside)
    with pytest.raises(ValueError, match=f"^{name} must be finite"):
        parameter.check(math.nan)
    inside = bound.low if bound.low is not None and not bound.strict_low else None
    if inside is not None:
        parameter.check(inside)  # a closed end is admissible


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("speed", 0.0, "speed must be > 0 (rpm)"),
        ("backlash", -1e-6, "backlash must be >= 0 (m)"),
        ("mesh_damping_ratio", -0.1, "mesh_damping_ratio must be >= 0"),
    ],
)
def test_the_models_enforce_the_declared_ranges(field, value, message):
    model = jg.dynamics_from_config(jg.load_config("zhang2025"))
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        eqx.tree_at(lambda m: getattr(m, field), model, value).check_values()
    train = jg.train_from_config(jg.load_train_config("ev_reducer_2stage"))
    path = field if field == "speed" else f"meshes[1].{field}"
    parameter = parse_train_parameter(train, path)
    with pytest.raises(
        ValueError, match=field.replace("mesh_", "") if "damping" in field else field
    ):
        parameter.check(train, value)


def test_design_bounds_are_admissible_and_shown_in_their_units():
    for name, (low, high) in DEFAULT_BOUNDS.items():
        parameter = registry.lookup(name)
        assert low < high
        parameter.check(low)
        parameter.check(high)
    assert DEFAULT_BOUNDS["backlash"] == (5e-6, 30e-6)
    assert _unit_of("meshes[1].backlash") == ("um", 1e6)
    assert _unit_of("helix_angle") == ("deg", math.degrees(1.0))
    assert _unit_of("meshes[0].damping_ratio") == ("", 1.0)


def test_sweep_units_come_from_the_registry():
    for name, expected in [
        ("speed", "rpm"),
        ("pinion.inertia", "kg m^2"),
        ("bearing_stiffness[2]", "N/m"),
        ("helix_angle", "rad"),
        ("gear.poisson_ratio", ""),
    ]:
        assert parameter_units(name) == expected
    train = jg.train_from_config(jg.load_train_config("ev_reducer_2stage"))
    assert parse_train_parameter(train, "shafts[0].torsional_stiffness").unit == "N m/rad"
    assert parse_train_parameter(train, "meshes[0].phase").unit == "cycles"
    assert parse_train_parameter(train, "meshes[1].damping_ratio").unit == ""


def test_a_field_set_to_a_python_number_is_checked_under_jit():
    """`eqx.tree_at(..., 4.5e-5)` leaves a Python float in the model: `simulate` checks it
    as it checks an array (it once raised for every such value, valid or not)."""
    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    short = dict(transient_periods=4, kept_periods=2, samples_per_period=8)
    plain = jg.simulate(eqx.tree_at(lambda m: m.backlash, model, 4.5e-5), **short)
    array = jg.simulate(eqx.tree_at(lambda m: m.backlash, model, jnp.asarray(4.5e-5)), **short)
    np.testing.assert_array_equal(plain.ys, array.ys)
    with pytest.raises(Exception, match="backlash must be >= 0"):
        jg.simulate(eqx.tree_at(lambda m: m.backlash, model, -1e-6), **short)
