"""`jaxgear calibrate`: fit unknown inputs to landmarks and measured curves (registered by
`jaxgear._cli._app`). A leaf of the package."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from ._options import ConfigOption, PresetOption, SetOption, check_writable, required_out


def calibrate(
    targets: Annotated[
        Path,
        typer.Argument(help="TOML file of unknowns, landmarks and curves (docs/calibration.md)."),
    ],
    preset: PresetOption = None,
    config: ConfigOption = None,
    overrides: SetOption = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="The netCDF file to write (required).")
    ] = None,
    samples: Annotated[
        int | None, typer.Option(help="Sobol candidates (overrides the file's search.samples).")
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Seed (overrides search.seed).")] = None,
    top: Annotated[int, typer.Option(help="Best sets shown in the report.")] = 3,
    assess_only: Annotated[
        bool,
        typer.Option(
            "--assess", help="Only evaluate the configuration as it is at every target (no search)."
        ),
    ] = False,
    keep_store: Annotated[
        bool, typer.Option("--keep-store", help="Keep OUT.chunks after writing OUT.")
    ] = False,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the summary as JSON on stdout.")
    ] = False,
) -> None:
    """Find the unknown inputs that best meet regime landmarks and measured curves.

    Every candidate is evaluated at every target point in one batched, compiled program;
    each stage is written to OUT.chunks as it finishes, so an interrupted calibration
    resumes where it stopped when rerun.
    """
    import dataclasses
    import time

    from ._options import use_all_cores

    use_all_cores()
    import jax

    jax.config.update("jax_enable_x64", True)
    from .._config._dynamics_config import dynamics_from_config
    from .._config._pair_config import config_from_options, gear_bodies, gear_pair_from_config
    from .._design._bodies import GearBodies
    from .._design._calibration import assess, calibrate as run_calibration, load_problem
    from .._sweep._store import default_store_path

    out = required_out(out, "calibrate")
    check_writable(out, "--out")
    if out.suffix != ".nc":
        raise ValueError(f"--out {out}: the calibration is written as netCDF, name it *.nc")
    if top < 1:
        raise ValueError(f"--top {top}: must be at least 1")
    problem = load_problem(targets)
    changes = {}
    if samples is not None:
        changes["samples"] = samples
    if seed is not None:
        changes["seed"] = seed
    if changes:
        try:
            search = dataclasses.replace(problem.search, **changes)
        except ValueError as error:
            raise ValueError(f"--samples/--seed: {error}") from None
        problem = dataclasses.replace(problem, search=search)
    cfg = config_from_options(preset, config, overrides or [])
    model = dynamics_from_config(cfg)
    models = gear_bodies(cfg)
    bodies = GearBodies(gear_pair_from_config(cfg), models) if models else None
    store = default_store_path(out)
    start = time.perf_counter()

    def progress(stage, done, total):
        typer.echo(
            f"{stage}: {done}/{total} points ({time.perf_counter() - start:.1f} s)", err=True
        )

    if assess_only:
        result = assess(model, problem, store=store, bodies=bodies)
    else:
        result = run_calibration(model, problem, store=store, progress=progress, bodies=bodies)
    result.to_dataset().to_netcdf(out)
    if not keep_store:
        import shutil

        shutil.rmtree(store, ignore_errors=True)
    if as_json:
        typer.echo(json.dumps(result.summary(top), default=float))
        return
    typer.echo(result.report(top))
    typer.echo(f"wrote {out}")
