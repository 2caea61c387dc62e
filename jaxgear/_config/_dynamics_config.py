"""Configuration keys of the dynamic model and its solution, and the model a
configuration describes.

The keys (`jaxgear._config._pair_config.MODEL_KEYS`, declared in `jaxgear._parameters`)
are the names of the `HelicalPairDynamics` fields (SI units) plus the solution options of
`simulate`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

import diffrax
import jax.numpy as jnp

from .._dynamics._helical_pair import HelicalPairDynamics
from .._parameters import check, kinds
from .._stiffness._fourier import FourierSeries
from ._pair_config import gear_pair_from_config


# Fields of `HelicalPairDynamics` and the options of the mesh-stiffness series and of
# `simulate` (kinds, units and bounds in `jaxgear._parameters`).
DYNAMICS_KEYS: dict[str, str] = kinds("dynamics")
SOLUTION_KEYS: dict[str, str] = kinds("solution")

_REQUIRED = ("speed", "torque")


def _check_solution_keys(cfg: Mapping[str, Any]) -> None:
    check("solution", {k: cfg[k] for k in SOLUTION_KEYS if k in cfg})


def check_model_keys(cfg: Mapping[str, Any]) -> None:
    """The value checks of the model and solution keys in `cfg`, for a command that does not
    build the model (`jaxgear tvms`): the model's checks that need no mesh stiffness, so it
    is not computed.

    **Raises:** `ValueError` naming the key, as `dynamics_from_config` would.
    """
    _check_solution_keys(cfg)
    fields = {k: cfg[k] for k in DYNAMICS_KEYS if k in cfg}
    if not fields:
        return
    fields.setdefault("speed", 1000.0)
    fields.setdefault("torque", 0.0)
    unit = FourierSeries(*(jnp.asarray(x) for x in (1.0, [0.0], [0.0], 0.0)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # they depend on the mesh stiffness
        HelicalPairDynamics(gear_pair_from_config(cfg), unit, **fields)


def dynamics_from_config(
    cfg: Mapping[str, Any], *, stiffness: FourierSeries | None = None
) -> HelicalPairDynamics:
    """The `HelicalPairDynamics` a configuration (from `load_config`) describes.

    **Arguments:**

    - `cfg`: a configuration dict with the pair keys, `[pinion]`, `[gear]` and at least
      `speed` and `torque`; other model keys default as in `HelicalPairDynamics`.
    - `stiffness`: the mesh stiffness (N/m over mesh phase); default the TVMS of the pair
      with `stiffness_harmonics` (24) harmonics.

    **Raises:** `ValueError` naming a missing key or a bad value.
    """
    missing = [k for k in _REQUIRED if k not in cfg]
    if missing:
        raise ValueError(f"missing key(s): {', '.join(missing)}")
    _check_solution_keys(cfg)
    pair = gear_pair_from_config(cfg)
    if stiffness is None:
        n_harmonics = int(cfg.get("stiffness_harmonics", 24))
        fields = {k: cfg[k] for k in DYNAMICS_KEYS if k in cfg}
        return HelicalPairDynamics.from_pair(pair, n_harmonics=n_harmonics, **fields)
    fields = {k: cfg[k] for k in DYNAMICS_KEYS if k in cfg}
    return HelicalPairDynamics(pair, stiffness, **fields)


def simulate_options(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Keyword arguments of `simulate` from the solution keys of a configuration.

    **Raises:** `ValueError` naming a key out of range.
    """
    _check_solution_keys(cfg)
    options: dict[str, Any] = {
        k: int(cfg[k])
        for k in ("transient_periods", "kept_periods", "samples_per_period")
        if k in cfg
    }
    if "rtol" in cfg or "atol" in cfg:
        options["stepsize_controller"] = diffrax.PIDController(
            rtol=float(cfg.get("rtol", 1e-8)), atol=float(cfg.get("atol", 1e-10))
        )
    return options
