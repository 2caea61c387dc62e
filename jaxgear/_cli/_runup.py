"""The `runup` command of the `jaxgear` command line (registered by `jaxgear._cli._app`), and
the figure `jaxgear plot` draws for a run-up dataset. A leaf of the package."""

import math
import time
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
    write_replacing,
)


def runup(
    preset: PresetOption = None,
    config: ConfigOption = None,
    overrides: SetOption = None,
    start: Annotated[
        float | None, typer.Option("--from", help="Start speed, rpm (a linear ramp).")
    ] = None,
    stop: Annotated[float | None, typer.Option("--to", help="End speed, rpm.")] = None,
    duration: Annotated[
        float | None, typer.Option(help="Duration of the ramp, s.", show_default=False)
    ] = None,
    profile: Annotated[
        Path | None,
        typer.Option(
            help="A speed profile instead of the ramp: CSV with a header, time (s) and "
            "speed (rpm) columns, piecewise linear."
        ),
    ] = None,
    torque_profile: Annotated[
        Path | None,
        typer.Option(help="A torque profile: CSV, time (s) and input torque (N m) columns."),
    ] = None,
    output: Annotated[
        list[str] | None,
        typer.Option(
            "--output",
            help="What to save and analyse: dte, mesh_force, bearing_force, acceleration "
            "(the housing-acceleration proxy); repeat the option or separate by commas. "
            "Default: dte and mesh_force.",
            show_default=False,
        ),
    ] = None,
    max_order: Annotated[
        float, typer.Option(min=1, help="Highest mesh order resolved and shown.")
    ] = 4.0,
    window_revolutions: Annotated[
        int, typer.Option(min=1, help="Input revolutions per order window (Hann).")
    ] = 8,
    overlap: Annotated[float, typer.Option(help="Overlap of the windows, in [0, 1).")] = 0.5,
    lead_in: Annotated[
        float, typer.Option(min=0, help="Input-mesh periods at the start speed before t = 0.")
    ] = 200.0,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="The netCDF file to write (required).")
    ] = None,
    plot: Annotated[Path | None, typer.Option(help="Also write the run-up figure.")] = None,
    quiet: Annotated[bool, typer.Option(help="No progress bar.")] = False,
) -> None:
    """A run-up: one solve over a speed profile, its order map and tracked orders.

    A linear ramp --from A --to B over --duration T (or --profile FILE.csv) loads the pair
    or train with its torque (or --torque-profile). The mesh phase follows the rotation
    angle. Writes the netCDF dataset (--out) and the figures (--plot): for each --output
    and channel, the order map with the natural frequencies as lines order x speed = f_n,
    the spectrogram and the tracked mesh orders against speed (docs/runup.md).
    """
    out = required_out(out, "runup")
    check_writable(out, "--out")
    check_writable(plot, "--plot", figure=True)
    if out.suffix != ".nc":
        raise ValueError(f"--out {out}: the run-up is written as netCDF, name it *.nc")
    from .._solve._profile import PiecewiseLinearProfile, SpeedRamp

    if profile is not None:
        if start is not None or stop is not None or duration is not None:
            raise ValueError("give either --profile or --from/--to/--duration, not both")
        speed = PiecewiseLinearProfile.from_csv(profile)
    else:
        missing = [
            n for n, v in (("--from", start), ("--to", stop), ("--duration", duration)) if v is None
        ]
        if missing:
            raise ValueError(f"a ramp needs {', '.join(missing)} (or give --profile)")
        for name, value in (("--from", start), ("--to", stop), ("--duration", duration)):
            if not math.isfinite(value):  # pyright: ignore[reportArgumentType]
                raise ValueError(f"{name} must be finite, got {value}")
        speed = SpeedRamp(start, stop, duration)
    speed.check_speed(f"speed profile ({profile or '--from/--to'})")
    torque = None if torque_profile is None else PiecewiseLinearProfile.from_csv(torque_profile)
    import jax

    jax.config.update("jax_enable_x64", True)
    import diffrax

    from .._sweep._runup import RUNUP_OUTPUTS, runup as run, save_runup

    names = [n.strip() for o in output or ["dte,mesh_force"] for n in o.split(",") if n.strip()]
    unknown = [n for n in names if n not in RUNUP_OUTPUTS]
    if unknown or not names:
        raise ValueError(
            f"--output {', '.join(unknown) or '(none)'}: choose from {', '.join(RUNUP_OUTPUTS)}"
        )
    if len(set(names)) != len(names):
        raise ValueError(f"--output: each output once, got {', '.join(names)}")

    model = load_model(preset, config, overrides)
    meter = diffrax.NoProgressMeter() if quiet else _meter()
    t0 = time.perf_counter()
    ds = run(
        model,
        speed,
        torque=torque,
        outputs=[RUNUP_OUTPUTS[n]() for n in names],
        max_order=max_order,
        window_revolutions=window_revolutions,
        overlap=overlap,
        lead_in=lead_in,
        progress_meter=meter,
    )
    elapsed = time.perf_counter() - t0
    write_replacing(out, lambda path: save_runup(ds, path))
    typer.echo(
        f"run-up {float(speed.value(0.0)):.6g} -> {float(speed.value(speed.duration)):.6g} rpm "
        f"over {float(speed.duration):.6g} s: {ds.attrs['num_steps']} steps, solve "
        f"{ds.attrs['solve_seconds']:.1f} s, {elapsed:.1f} s in all"
    )
    for name in names:
        _summary(ds, name)
    typer.echo(f"wrote {out}")
    if plot is not None:
        for path in write_runup_figure(ds, plot):
            typer.echo(f"wrote {path}")


def _summary(ds, name: str) -> None:
    """The largest tracked amplitude of mesh orders 1 to 3 of each mesh in `name`."""
    import numpy as np

    from .._plot._runup import _scaled, channel_labels

    tracked, unit = _scaled(ds, f"{name}_tracked")
    speeds = ds["window_speed"].values
    labels = channel_labels(ds, name)
    per_mesh = ds[f"{name}_tracked"].ndim == 3
    for k, z in enumerate(ds["mesh_order"].values):
        for j, h in enumerate(ds["harmonic"].values[:3]):
            # each mesh's own channel, or the largest over the channels
            values = tracked[k, :, j][None] if per_mesh else tracked[:, :, k, j]
            c, i = np.unravel_index(int(values.argmax()), values.shape)
            where = "" if per_mesh else f" ({labels[c]})"
            typer.echo(
                f"mesh {k + 1} order {h} ({h * z:g}/rev): largest {name} amplitude "
                f"{values[c, i]:.4g} {unit}{where} at {speeds[i]:.0f} rpm"
            )


def _meter():
    import diffrax

    try:
        import tqdm  # noqa: F401
    except ModuleNotFoundError:
        return diffrax.TextProgressMeter()
    return diffrax.TqdmProgressMeter()


def write_runup_figure(ds, path: Path) -> list[Path]:
    """Draw the run-up figures of `ds`, one for each stored output and channel: the first
    output's first channel to `path`, the others to `NAME[.OUTPUT][.CHANNEL].SUFFIX` (the
    output named unless it is the first, the channel unless it is the first: `.mesh2` for
    mesh 2, `.1y` for body 1 along the line of action). **Returns:** the paths written."""
    import re

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._plot._runup import channel_labels, plot_runup, stored_outputs

    path = Path(path)
    stem, suffix = path.with_suffix(""), path.suffix
    written = []
    outputs = stored_outputs(ds)
    for n, output in enumerate(outputs):
        per_mesh = ds[f"{output}_order_map"].dims[0] == "mesh"
        for c, label in enumerate(channel_labels(ds, output)):
            if per_mesh:
                fig, tag = plot_runup(ds, output=output, mesh=int(label)), f"mesh{label}"
            else:
                fig, tag = plot_runup(ds, output=output, channel=label), label
            parts = ([output] if n else []) + ([re.sub(r"[^A-Za-z0-9_-]", "", tag)] if c else [])
            target = Path(".".join([str(stem), *parts]) + suffix)
            fig.savefig(target, dpi=130)
            plt.close(fig)
            written.append(target)
    return written
