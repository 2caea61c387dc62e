"""Configuration files and `--set` overrides -> models (pairs and trains).

The public names are imported on first use (`jaxgear._lazy`)."""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports


if TYPE_CHECKING:
    from ._dynamics_config import (
        dynamics_from_config as dynamics_from_config,
        simulate_options as simulate_options,
    )
    from ._pair_config import (
        gear_bodies as gear_bodies,
        gear_pair_from_config as gear_pair_from_config,
        load_config as load_config,
        preset_names as preset_names,
        preset_path as preset_path,
    )
    from ._train_config import (
        load_train_config as load_train_config,
        train_from_config as train_from_config,
    )

__getattr__, __dir__, __all__ = lazy_exports(__name__, __file__)
