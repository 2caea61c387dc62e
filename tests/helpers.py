"""Shared fixtures-as-functions for the tests."""

import importlib.util

import equinox as eqx
import jax.numpy as jnp

import jaxgear as jg


def zhang_pair(**overrides) -> jg.GearPair:
    """The zhang2025 preset pair, with `key=value` overrides as on the command line."""
    cfg = jg.load_config("zhang2025_v0", overrides=[f"{k}={v}" for k, v in overrides.items()])
    return jg.gear_pair_from_config(cfg)


def with_field(pair, where, value):
    """`pair` with the leaf `where(pair)` replaced by the array `value`."""
    return eqx.tree_at(where, pair, jnp.asarray(value, jnp.float64))


HELIX = lambda p: p.helix_angle
FACE_WIDTH = lambda p: p.face_width
MODULE = lambda p: p.normal_module
PRESSURE_ANGLE = lambda p: p.normal_pressure_angle


def missing_modules(names) -> list[str]:
    """The modules of `names` that cannot be imported."""
    missing = []
    for name in names:
        try:
            found = importlib.util.find_spec(name) is not None
        except ModuleNotFoundError:  # a parent package is missing
            found = False
        if not found:
            missing.append(name)
    return missing


def require_extra(names, extra: str) -> None:
    """Fail (not skip) when a module of `names` is missing: the README's test command installs
    the `extra` that holds them."""
    missing = missing_modules(names)
    assert not missing, f"install the {extra} extra (pip install -e '.[tests,docs]'): {missing}"
