"""The command line for epicyclic stages: their modes (`jaxgear modes` on a stage file)."""

from __future__ import annotations

import json
from pathlib import Path

import typer


def stage_from_options(preset, config, overrides):
    """The `PlanetaryStage` of `--preset`/`--config` and `--set`."""
    from .._config._planetary_config import load_planetary_config, planetary_from_config

    cfg = load_planetary_config(preset if config is None else None, config, overrides or [])
    return planetary_from_config(cfg)


def modes_planetary(preset, config, overrides, out: Path | None, as_json: bool) -> None:
    """The stage's modes: frequency, kind (rotational, translational, planet) and
    multiplicity; `--out` draws the lowest mode of each kind."""
    import numpy as np

    from .._dynamics._planetary import planetary_modes

    stage = stage_from_options(preset, config, overrides)
    m = planetary_modes(stage)
    f = np.asarray(m.frequencies)
    if as_json:
        typer.echo(
            json.dumps(
                {
                    "frequencies": f.tolist(),
                    "kinds": list(m.kinds),
                    "multiplicities": list(m.multiplicities),
                }
            )
        )
    else:
        typer.echo(f"{stage.n_planets} planets")
        typer.echo("mode  frequency (Hz)  kind           multiplicity")
        for j in range(f.size):
            typer.echo(f"{j + 1:4d}  {f[j]:14.1f}  {m.kinds[j]:13s}  {m.multiplicities[j]:12d}")
    if out is not None:
        import matplotlib

        matplotlib.use("Agg")
        from .._plot._planetary import plot_planetary_modes

        plot_planetary_modes(stage, m).savefig(out, dpi=130)
        if not as_json:
            typer.echo(f"wrote {out}")
