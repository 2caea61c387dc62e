"""The `jaxgear basins` command (registered by `jaxgear._cli._app`): a basin map of a pair
or train at one operating point. A leaf of the package.

`jaxgear basins --preset NAME --speed RPM --grid 200x200 --out FILE.nc [--plot FILE.png]`

The chunks go to a store beside `--out` (`FILE.nc.chunks`) as they finish, so a rerun after
an interruption resumes; the store is removed once the dataset is written.
"""

from pathlib import Path
from typing import Annotated

import typer

from ._options import (
    ConfigOption,
    PresetOption,
    SetOption,
    TransientChoice,
    check_writable,
    load_model,
    required_out,
    write_replacing,
)


def _grid(text: str) -> tuple[int, int]:
    """`200x200` -> (200, 200)."""
    parts = text.lower().split("x")
    try:
        grid = tuple(int(p) for p in parts)
    except ValueError:
        raise ValueError(f"--grid {text!r}: expected N1xN2, for example 200x200") from None
    if len(grid) != 2 or min(grid) < 2:
        raise ValueError(f"--grid {text!r}: expected N1xN2 with at least 2 points along each axis")
    return grid


def basins(
    preset: PresetOption = None,
    config: ConfigOption = None,
    overrides: SetOption = None,
    speed: Annotated[float | None, typer.Option(help="Speed, rpm (--set speed=).")] = None,
    grid: Annotated[
        str, typer.Option(help="Grid points along the two coordinates, N1xN2.")
    ] = "64x64",
    coordinates: Annotated[
        str, typer.Option(help="The two states the grid spans, comma-separated (x,dx).")
    ] = "x,dx",
    transient_periods: Annotated[
        int,
        typer.Option(
            min=1,
            help="Mesh (section) periods each state settles over (at most, when settled).",
        ),
    ] = 400,
    transient: Annotated[
        TransientChoice,
        typer.Option(
            help="settled: a state's transient ends once its Poincare sequence has settled; "
            "fixed: always --transient-periods."
        ),
    ] = TransientChoice.settled,
    kept_periods: Annotated[
        int, typer.Option(min=3, help="Periods kept for the period test and the figures.")
    ] = 32,
    max_period: Annotated[int, typer.Option(min=1, help="Longest period detected.")] = 16,
    chunk_size: Annotated[int, typer.Option(min=1, help="States integrated together.")] = 256,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="The netCDF dataset.")] = None,
    plot: Annotated[Path | None, typer.Option(help="Also write the basin figure.")] = None,
    quiet: Annotated[bool, typer.Option(help="No progress bar.")] = False,
) -> None:
    """Map the basins of attraction of a gear pair or train at one operating point.

    A grid of initial states across the default box (centred on the static equilibrium,
    displacements and velocities scaled by the static deflection, the backlash and the
    quasi-static response) in two state coordinates, the other states at the static
    equilibrium; each state settled, the settled states grouped into attractors by their
    Poincare signature, the periodic ones refined by shooting. Writes the map as netCDF
    (--out) and its figure (--plot); resumes from its chunk store after an interruption.
    """
    out = required_out(out, "basins")
    check_writable(out, "--out")
    check_writable(plot, "--plot", figure=True)
    shape = _grid(grid)
    names = [c.strip() for c in coordinates.split(",")]
    if len(names) != 2 or names[0] == names[1]:
        raise ValueError(f"--coordinates {coordinates!r}: name two distinct states, such as x,dx")
    if max_period >= kept_periods:
        raise ValueError(f"--max-period {max_period}: must be below --kept-periods {kept_periods}")
    import jax

    jax.config.update("jax_enable_x64", True)

    from .._multistability._attractors import Grouping
    from .._multistability._basins import basin_map
    from .._multistability._settle import Settling
    from .._sweep._plans import Progress
    from .._sweep._store import SweepStore, default_store_path
    from .._sweep._sweeps import save_sweep

    model = load_model(preset, config, overrides, speed)
    states = tuple(model.state_names())
    for name in names:
        if name not in states:
            raise ValueError(
                f"--coordinates {name!r}: not a state of the model (states: {', '.join(states)})"
            )
    store = SweepStore(default_store_path(out))
    if store.path.exists() and not store.path.is_dir():
        raise ValueError(f"the chunk store {store.path} of --out {out} is a file, not a directory")
    total = shape[0] * shape[1] + 1
    bar = None if quiet else Progress(total)
    shown = [0]

    def advance(done: int, n: int) -> None:
        bar.update(done - shown[0])
        shown[0] = done

    ds = basin_map(
        model,
        coordinates=(names[0], names[1]),
        grid=shape,
        settling=Settling(
            transient.horizon(dict(transient_periods=transient_periods, kept_periods=kept_periods)),
            lyapunov_periods=0,
        ),
        grouping=Grouping(max_period=max_period),
        chunk_size=chunk_size,
        store=store,
        progress=None if bar is None else advance,
    )
    if bar is not None:
        bar.close()
    write_replacing(out, lambda path: save_sweep(ds, path))
    store.remove()
    for k in range(ds.sizes["attractor"]):
        rest = " (from rest)" if bool(ds["from_rest"].values[k]) else ""
        typer.echo(
            f"  {ds['label'].values[k]}: basin {float(ds['basin_fraction'].values[k]):.3f}"
            f" [{float(ds['basin_low'].values[k]):.3f}, {float(ds['basin_high'].values[k]):.3f}]"
            f", {ds['contact'].values[k] or '-'}{rest}"
        )
    typer.echo(f"wrote {out}")
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .._plot._multistability import plot_basins

        fig = plot_basins(ds)
        fig.savefig(plot, dpi=140)
        plt.close(fig)
        typer.echo(f"wrote {plot}")
