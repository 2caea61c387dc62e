"""Faulty teeth on the command line: the `--fault` option of `tvms` and `simulate`, and the
`dataset` command (registered by `jaxgear._cli._app`). A leaf of the package."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated

import typer

from ._options import (
    ConfigOption,
    PresetOption,
    SetOption,
    check_writable,
    load_model,
    required_out,
)


FaultOption = Annotated[
    list[str] | None,
    typer.Option(
        "--fault",
        help="A tooth's condition, GEAR[TOOTH].FIELD=VALUE, e.g. pinion[0].crack_depth=1e-3 "
        "(fields of jaxgear.ToothCondition: crack_depth, crack_angle, crack_extent, "
        "crack_front, crack_slices, spall_start, spall_length, spall_face_start, spall_width, "
        "lost_height; or pinion[0].missing=true). Repeatable; lengths in m, angles in rad "
        "or with a deg suffix.",
    ),
]

_SPEC = re.compile(r"^(pinion|gear)\[(\d+)\]\.([a-z_]+)=(.+)$")


def parse_faults(specs: list[str] | None):
    """`ToothConditions` from `--fault` entries; `None` if there are none.

    **Raises:** `ValueError` naming the entry that cannot be read."""
    from .._geometry._tooth_condition import ToothCondition, ToothConditions

    if not specs:
        return None
    fields = {n for n in ToothCondition.__dataclass_fields__}
    table: dict[tuple[str, int], dict] = {}
    for spec in specs:
        match = _SPEC.match(spec.strip())
        if match is None:
            raise ValueError(
                f"--fault {spec!r}: expected GEAR[TOOTH].FIELD=VALUE, GEAR pinion or gear"
            )
        side, index, name, text = (
            match.group(1),
            int(match.group(2)),
            match.group(3),
            match.group(4),
        )
        entry = table.setdefault((side, index), {})
        if name == "missing":
            if text.lower() not in ("true", "1", "yes"):
                raise ValueError(f"--fault {spec!r}: missing takes true")
            entry["lost_height"] = math.inf
            continue
        if name not in fields:
            raise ValueError(f"--fault {spec!r}: {name} is not a field of a tooth's condition")
        if name == "crack_front":
            entry[name] = text
        elif name == "crack_slices":
            try:
                entry[name] = int(text)
            except ValueError:
                raise ValueError(f"--fault {spec!r}: crack_slices must be an integer") from None
        else:
            try:
                value = float(text[:-3]) * math.pi / 180 if text.endswith("deg") else float(text)
            except ValueError:
                raise ValueError(f"--fault {spec!r}: {text!r} is not a number") from None
            entry[name] = value
    sides: dict[str, dict[int, ToothCondition]] = {"pinion": {}, "gear": {}}
    for (side, index), entry in table.items():
        try:
            sides[side][index] = ToothCondition(**entry)
        except ValueError as error:
            raise ValueError(f"--fault {side}[{index}]: {error}") from None
    return ToothConditions(**sides)


def tvms_with_faults(pair, conditions, out: Path | None, direction: str) -> dict:
    """The TVMS over one period of the faults, healthy and faulty: figures and a record."""
    import jax.numpy as jnp
    import numpy as np

    from .._stiffness._faulty_tvms import FaultyMeshStiffness, faulty_mesh_stiffness
    from .._stiffness._tvms import mesh_stiffness

    FaultyMeshStiffness.from_pair(pair, conditions)  # refuses what a tooth cannot have
    period = conditions.period(pair.pinion.teeth, pair.gear.teeth)
    phase = jnp.linspace(0.0, period, period * 256, endpoint=False)
    faulty = np.asarray(faulty_mesh_stiffness(pair, conditions, phase, direction=direction))
    healthy = np.asarray(mesh_stiffness(pair, phase, direction=direction))
    record = {
        "period_cycles": period,
        "faulty_mean": float(faulty.mean()),
        "faulty_min": float(faulty.min()),
        "healthy_mean": float(healthy.mean()),
        "largest_loss": float(np.max(healthy - faulty)),
        "largest_relative_loss": float(np.max((healthy - faulty) / healthy)),
    }
    if out is not None:
        from .._plot._stiffness import faulty_tvms_figure

        faulty_tvms_figure(np.asarray(phase), healthy, faulty, direction).savefig(out, dpi=130)
    return record


def _grid(text: str, name: str) -> list[float]:
    """`A:B:N` (N values from A to B) or a comma-separated list."""
    import numpy as np

    try:
        if ":" in text:
            a, b, n = text.split(":")
            n = int(n)
            if n < 1:
                raise ValueError
            return [float(v) for v in np.linspace(float(a), float(b), n)]
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{name} {text!r}: expected START:STOP:COUNT or a list a,b,c") from None


def dataset(
    preset: PresetOption = None,
    config: ConfigOption = None,
    overrides: SetOption = None,
    fault: Annotated[str, typer.Option(help="crack, spall, chip or missing.")] = "crack",
    severity: Annotated[
        str, typer.Option(help="Severities, START:STOP:COUNT or a,b,c (see docs/faults.md).")
    ] = "0:0.6:7",
    speeds: Annotated[str, typer.Option(help="Speeds, rpm, START:STOP:COUNT or a,b,c.")] = (
        "3000:12000:10"
    ),
    noise: Annotated[
        float, typer.Option(help="Noise std as a fraction of each signal's RMS.")
    ] = 0.0,
    seed: Annotated[int, typer.Option(help="Seed of the noise.")] = 0,
    tooth: Annotated[int, typer.Option(help="The faulty pinion tooth.")] = 0,
    mesh: Annotated[
        int,
        typer.Option(help="The mesh whose pinion carries the fault (a train's meshes[MESH])."),
    ] = 0,
    revolutions: Annotated[int, typer.Option(help="Pinion revolutions kept.")] = 4,
    transient: Annotated[int, typer.Option(help="Pinion revolutions discarded first.")] = 8,
    samples_per_mesh: Annotated[int, typer.Option(help="Samples per mesh period.")] = 16,
    chunk_size: Annotated[int, typer.Option(help="Points simulated together.")] = 8,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="The netCDF file to write (required).")
    ] = None,
) -> None:
    """Simulate a faulty gear over severities x speeds: signals, TSAs, indicators, labels.

    Every combination is simulated in vmapped chunks, each written to OUT.chunks as it
    finishes, so an interrupted run resumes where it stopped. The result is one netCDF file
    with provenance (docs/faults.md).
    """
    import time

    import jax

    jax.config.update("jax_enable_x64", True)
    from .._sweep._dataset import fault_dataset
    from .._sweep._store import SweepStore, default_store_path

    out = required_out(out, "dataset")
    check_writable(out, "--out")
    if out.suffix != ".nc":
        raise ValueError(f"--out {out}: the dataset is written as netCDF, name it *.nc")
    model = load_model(preset, config, overrides)
    severities = _grid(severity, "--severity")
    speed_list = _grid(speeds, "--speeds")
    store = SweepStore(default_store_path(out))
    start = time.perf_counter()

    def progress(done, total):
        typer.echo(f"{done}/{total} points ({time.perf_counter() - start:.1f} s)", err=True)

    data = fault_dataset(
        model,
        fault=fault,
        severities=severities,
        speeds=speed_list,
        noise=noise,
        seed=seed,
        tooth=tooth,
        mesh=mesh,
        transient_revolutions=transient,
        revolutions=revolutions,
        samples_per_mesh=samples_per_mesh,
        chunk_size=chunk_size,
        store=store,
        progress=progress,
    )
    data.to_netcdf(out)
    store.remove()
    elapsed = time.perf_counter() - start
    n = data.sizes["point"]
    typer.echo(
        f"{n} signals ({len(severities)} severities x {len(speed_list)} speeds) in {elapsed:.1f} s"
    )
    typer.echo(f"wrote {out}")
