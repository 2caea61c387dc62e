"""Command-line options shared by every `jaxgear` command that reads a configuration."""

import enum
from pathlib import Path
from typing import Annotated

import typer


PresetOption = Annotated[
    str | None, typer.Option("--preset", "-p", help="Name of a shipped preset (`jaxgear presets`).")
]
ConfigOption = Annotated[
    Path | None,
    typer.Option("--config", "-c", help="A TOML file, read after the preset (overrides it)."),
]
SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        "-s",
        help="Override KEY=VALUE (e.g. backlash=3e-5, helix_angle=25deg, "
        "pinion.bore_radius=9e-3); repeatable.",
    ),
]


def cpu_xla_flags(flags: str, *, one_device_per_core: bool = True) -> str:
    """`flags` (an `XLA_FLAGS` value) with one XLA host device per core (so a sweep is
    sharded over them), unless `flags` already sets it.

    (512-bit vectors, `--xla_cpu_prefer_vector_width=512`, made the sweep's right-hand side
    about 20 % faster on AVX-512, but XLA then miscompiles some fused geometry under `vmap`:
    the contact ratio of a batch of helix angles came out 4.07 instead of 1.72. They are not
    set; `tests/test_cli.py` checks the geometry under the flags this function gives.)"""
    import os

    if one_device_per_core and "xla_force_host_platform_device_count" not in flags:
        flags += f" --xla_force_host_platform_device_count={os.cpu_count() or 1}"
    return flags.strip()


def use_all_cores() -> None:
    """Before JAX starts its backend: set `XLA_FLAGS` by `cpu_xla_flags`; and keep compiled
    programs in a persistent cache (`JAXGEAR_CACHE`, default `~/.cache/jaxgear/xla`; empty
    to disable), so that a rerun of the same command skips compilation."""
    import os

    import jax

    os.environ["XLA_FLAGS"] = cpu_xla_flags(os.environ.get("XLA_FLAGS", ""))
    cache = os.environ.get("JAXGEAR_CACHE", os.path.expanduser("~/.cache/jaxgear/xla"))
    if cache:
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


FIGURE_FORMATS = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp")
"""File suffixes the commands write figures in (matplotlib's Agg and vector back ends)."""


def required_out(out: Path | None, command: str) -> Path:
    """`out`, which the file-producing `command` needs: jaxgear writes files only where it is
    asked to (`--out`, `--plot`), never under a default name in the working directory.

    **Raises:** `ValueError` naming the option when `out` is missing.
    """
    if out is None:
        raise ValueError(f"--out is required: jaxgear {command} writes its result only where asked")
    return out


def check_writable(path: Path | None, option: str, *, figure: bool = False) -> None:
    """Refuse, before any computing, an output `path` (given by `option`) that cannot be
    written: an existing directory, a missing or read-only parent directory, a read-only
    file, or for a `figure` a format matplotlib does not write.

    **Raises:** `ValueError` naming the option and the path.
    """
    import os

    if path is None:
        return
    if path.is_dir():
        raise ValueError(f"{option} {path}: is a directory, not a file")
    parent = path.parent
    if not parent.is_dir():
        raise ValueError(f"{option} {path}: no such directory {parent}")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ValueError(f"{option} {path}: not writable")
    suffix = path.suffix.lower().lstrip(".")
    if figure and suffix not in FIGURE_FORMATS:
        raise ValueError(
            f"{option} {path}: a figure needs one of the suffixes "
            f"{', '.join('.' + s for s in FIGURE_FORMATS)}"
        )


def load_source(preset, config, overrides, speed: float | None = None):
    """`(model, configuration)` of the command line's source: the pair or the train (a
    train when the source has `[[meshes]]`), with `--set` `overrides` after `--speed`
    (`speed=...`, rpm), and the configuration it was built from (its numerics and
    scenarios).

    **Raises:** `ValueError` naming a missing source, an unknown key or a bad value."""
    from .._config._train_config import is_train_source

    extra = [f"speed={speed!r}"] if speed is not None else []
    if is_train_source(preset, config):
        from .._config._train_config import load_train_config, train_from_config

        cfg = load_train_config(preset, config, [*extra, *(overrides or [])])
        return train_from_config(cfg), cfg
    from .._config._dynamics_config import dynamics_from_config
    from .._config._pair_config import config_from_options

    cfg = config_from_options(preset, config, overrides, extra)
    return dynamics_from_config(cfg), cfg


def load_model(preset, config, overrides, speed: float | None = None):
    """The model of the command line's source (`load_source` without the configuration)."""
    return load_source(preset, config, overrides, speed)[0]


def write_replacing(out: Path, write) -> None:
    """Write a result file whole or not at all: `write(tmp)` to a temporary name beside
    `out`, then rename it over `out`, so an interrupted run leaves no partial file."""
    import os

    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    write(tmp)
    os.replace(tmp, out)


class TransientChoice(str, enum.Enum):
    """`--transient`: a settling or a fixed transient (`SettledTransient`,
    `FixedTransient`)."""

    settled = "settled"
    fixed = "fixed"

    def horizon(self, options: dict):
        """The `Horizon` of the run, its periods taken out of `options` (the preset's and
        the command line's `transient_periods`, `kept_periods`, `samples_per_period`)."""
        from .._solve._horizon import FixedTransient, Horizon, SettledTransient

        kind = SettledTransient if self is TransientChoice.settled else FixedTransient
        return Horizon.pop_from(options, kind)
