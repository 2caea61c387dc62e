"""The sweep commands of the `jaxgear` command line, `sweep` and `plot` (registered by
`jaxgear._cli._app`). A leaf of the package.

`jaxgear sweep PARAM START STOP --points N --preset NAME --out FILE.nc [--plot FILE.png]`
writes each finished chunk to `FILE.nc.chunks/` as it goes; rerunning the same command
after an interruption resumes from there. The store is removed once the dataset is written
(`--keep-store` keeps it). `--method continuation` writes a hybrid diagram instead
(`jaxgear.hybrid_diagram`, with its period-1 branches unless `--no-branches`; not
resumable), and `--attractors K` an attractor diagram (`jaxgear.attractor_diagram`).
"""

from __future__ import annotations

import enum
import math
import time
from pathlib import Path
from typing import Annotated

import typer

from ._options import (
    ConfigOption,
    PresetOption,
    SetOption,
    TransientChoice,
    check_writable,
    load_source,
    required_out,
    use_all_cores,
    write_replacing,
)


class EngineChoice(str, enum.Enum):
    queue = "queue"
    diffrax = "diffrax"

    def engine(self, lanes: int):
        """The engine object (`--lanes` is the queue engine's)."""
        from .._sweep._chunk import Diffrax, Queue

        return Queue(lanes) if self is EngineChoice.queue else Diffrax()


class MethodChoice(str, enum.Enum):
    brute_force = "brute-force"
    continuation = "continuation"


class DirectionChoice(str, enum.Enum):
    up = "up"
    down = "down"
    both = "both"


def _value(name: str, text: str) -> float:
    """A sweep bound: a number, or an angle with a `deg` suffix (stored in rad)."""
    t = text.strip().lower()
    try:
        if t.endswith("deg"):
            return math.radians(float(t[:-3]))
        out = float(t)
    except ValueError:
        raise ValueError(f"{name}: expected a number, got {text!r}") from None
    if not math.isfinite(out):
        raise ValueError(f"{name}: expected a finite number, got {text!r}")
    return out


def _scenario(cfg, parameter, start, stop, points, direction):
    """The sweep the command line gives, else the one of the configuration's `[sweep]`
    table (a scenario file): `(parameter, start, stop, points, direction)`.

    **Raises:** `ValueError` when neither gives a parameter and its range."""
    table = cfg.get("sweep", {})
    given = [a is not None for a in (parameter, start, stop)]
    if any(given) and not all(given):
        raise ValueError("PARAMETER START STOP: give all three, or none to use the scenario's")
    if not any(given):
        if not table:
            raise ValueError(
                "give PARAMETER START STOP, or a --config scenario with a [sweep] table"
            )
        parameter, start, stop = table["parameter"], repr(table["start"]), repr(table["stop"])
        if direction is None and "direction" in table:
            direction = DirectionChoice(table["direction"])
    if points is None:
        points = int(table.get("points", 100)) if not any(given) else 100
    return parameter, start, stop, points, direction


def sweep(
    parameter: Annotated[
        str | None,
        typer.Argument(
            help="Swept model parameter (speed, backlash, ...); default the [sweep] table of "
            "--config (a scenario).",
            show_default=False,
        ),
    ] = None,
    start: Annotated[
        str | None,
        typer.Argument(
            help="First value (SI; speed in rpm; angles may end in deg).", show_default=False
        ),
    ] = None,
    stop: Annotated[str | None, typer.Argument(help="Last value.", show_default=False)] = None,
    points: Annotated[
        int | None,
        typer.Option(
            "--points", "-n", min=1, help="Number of values (default the scenario's, or 100)."
        ),
    ] = None,
    preset: PresetOption = None,
    config: ConfigOption = None,
    overrides: SetOption = None,
    speed: Annotated[float | None, typer.Option(help="Base speed, rpm (--set speed=).")] = None,
    grid: Annotated[
        tuple[str, str, str] | None,
        typer.Option(
            help="A second parameter for a 2-D map: PARAM2 START STOP.", show_default=False
        ),
    ] = None,
    points2: Annotated[
        int, typer.Option("--points2", min=1, help="Values of the grid parameter.")
    ] = 20,
    direction: Annotated[
        DirectionChoice | None,
        typer.Option(help="Continuation up, down or both (default: independent points)."),
    ] = None,
    transient_periods: Annotated[
        int | None, typer.Option(min=0, help="Mesh periods discarded (at most, when settled).")
    ] = None,
    transient: Annotated[
        TransientChoice | None,
        typer.Option(
            help="settled: a point's transient ends once its Poincare sequence has settled "
            "on a period-1 to 4 orbit (default with the queue engine); fixed: always "
            "--transient-periods (the diffrax engine's only choice).",
            show_default=False,
        ),
    ] = None,
    kept_periods: Annotated[int | None, typer.Option(min=2, help="Mesh periods kept.")] = None,
    samples_per_period: Annotated[
        int | None, typer.Option(min=1, help="Dense samples per period.")
    ] = None,
    lyapunov_periods: Annotated[
        int | None,
        typer.Option(
            min=0,
            help="Periods averaged for the Lyapunov exponent (0: skip; default 50, or the "
            "preset's lyapunov_periods).",
            show_default=False,
        ),
    ] = None,
    outputs: Annotated[
        str | None,
        typer.Option(
            help="Poincare outputs, comma-separated (states, dte, mesh_force); default the "
            "first state (y1 of a pair, y_<first gear> of a train).",
            show_default=False,
        ),
    ] = None,
    chunk_size: Annotated[
        int | None, typer.Option(min=1, help="Points per compiled chunk (the unit of resuming).")
    ] = None,
    engine: Annotated[
        EngineChoice,
        typer.Option(help="queue (work-queue lanes) or diffrax (vmap of diffeqsolve)."),
    ] = EngineChoice.queue,
    lanes: Annotated[int, typer.Option(min=1, help="Queue engine: lanes per device.")] = 32,
    devices: Annotated[
        int | None,
        typer.Option(min=1, help="Devices to shard over (default all; on CPU, the cores)."),
    ] = None,
    chains: Annotated[
        int | None, typer.Option(min=1, help="Continuation chains per direction.")
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="The netCDF dataset (required).")
    ] = None,
    plot: Annotated[
        Path | None, typer.Option(help="Also write the bifurcation diagram / map.")
    ] = None,
    keep_store: Annotated[
        bool, typer.Option(help="Keep the chunk store after writing --out.")
    ] = False,
    quiet: Annotated[bool, typer.Option(help="No progress line.")] = False,
    progress_steps: Annotated[
        int | None,
        typer.Option(
            min=1,
            help="Also move the progress bar within each chunk, every N steps of the queue's "
            "lanes (independent sweeps on the queue engine; the same results; on the README "
            "job 37 updates instead of 2, and 3-9 % longer: docs/benchmarks.md).",
            show_default=False,
        ),
    ] = None,
    method: Annotated[
        MethodChoice,
        typer.Option(
            help="brute-force, or continuation: a hybrid diagram, shooting on the period-1 "
            "stretches of a coarse brute-force pass (docs/continuation.md)."
        ),
    ] = MethodChoice.brute_force,
    every: Annotated[
        int, typer.Option(min=1, help="--method continuation: every N-th value brute force.")
    ] = 5,
    branches: Annotated[
        bool | None,
        typer.Option(
            "--branches/--no-branches",
            help="--method continuation: also continue the period-1 branches, stable and "
            "unstable, with their bifurcations (default on; --no-branches for the faster "
            "diagram alone).",
            show_default=False,
        ),
    ] = None,
    attractors: Annotated[
        int | None,
        typer.Option(
            help="An attractor diagram instead: K initial states a value (the static "
            "equilibrium and draws in the default box) and states on the neighbouring "
            "values' attractors, every attractor found with its basin fraction "
            "(docs/multistability.md; not resumable).",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Sweep a model parameter, or a grid of two: the dataset and its diagram.

    Writes the netCDF dataset (--out) and the bifurcation diagram or 2-D map (--plot).
    Rerunning an interrupted command resumes it from its chunk store.
    """
    hybrid = method is MethodChoice.continuation
    if attractors is not None and attractors < 1:
        raise ValueError(f"--attractors {attractors}: must be at least 1")
    if attractors is not None and (grid is not None or direction is not None or hybrid):
        raise ValueError(
            "--attractors: a 1-D sweep by attractor search (no --grid, --direction or "
            "--method continuation)"
        )
    if hybrid and (grid is not None or direction is not None):
        raise ValueError("--method continuation: a 1-D sweep (no --grid, no --direction)")
    if branches is not None and not hybrid:
        raise ValueError("--branches/--no-branches: only with --method continuation")
    out = required_out(out, "sweep")
    check_writable(out, "--out")
    check_writable(plot, "--plot", figure=True)
    import jax

    use_all_cores()
    jax.config.update("jax_enable_x64", True)
    import numpy as np

    from .._config._dynamics_config import simulate_options
    from .._sweep._point import MOTION_NAMES
    from .._sweep._store import SweepStore, default_store_path
    from .._sweep._sweeps import save_sweep, sweep as run

    model, cfg = load_source(preset, config, overrides, speed)
    options = simulate_options(cfg)
    for key, value in (
        ("transient_periods", transient_periods),
        ("kept_periods", kept_periods),
        ("samples_per_period", samples_per_period),
    ):
        if value is not None:
            options[key] = value
    if transient is None:
        transient = (
            TransientChoice.fixed if engine is EngineChoice.diffrax else TransientChoice.settled
        )
    attractor_options = dict(options)
    horizon = transient.horizon(options)
    parameter, start, stop, points, direction = _scenario(
        cfg, parameter, start, stop, points, direction
    )
    values = np.linspace(_value("START", start), _value("STOP", stop), points)
    grid_arg = None
    if grid is not None:
        name2, a, b = grid
        grid_arg = (
            name2,
            np.linspace(_value("--grid START", a), _value("--grid STOP", b), points2),
        )
    if attractors is not None:
        _attractor_diagram(
            model,
            parameter,
            values,
            attractors,
            attractor_options,
            transient,
            lyapunov_periods,
            cfg,
            out,
            plot,
        )
        return
    if hybrid:
        from .._sweep._hybrid import hybrid_diagram

        t0 = time.perf_counter()
        ds = hybrid_diagram(
            model,
            parameter,
            values,
            every=every,
            outputs=[o.strip() for o in outputs.split(",") if o.strip()]
            if outputs is not None
            else [model.state_names()[0]],
            lyapunov_periods=lyapunov_periods
            if lyapunov_periods is not None
            else int(cfg.get("lyapunov_periods", 50)),
            **({"chunk_size": chunk_size} if chunk_size is not None else {}),
            engine=engine.engine(lanes),
            devices=devices,
            progress=not quiet,
            branches=branches is not False,
            horizon=horizon,
            **options,
        )
        elapsed = time.perf_counter() - t0
        write_replacing(out, lambda path: save_sweep(ds, path))
        shots = int((ds["method"].values == 1).sum())
        typer.echo(f"{ds['method'].size} points in {elapsed:.1f} s ({shots} by shooting)")
        if "branch" in ds.dims:
            typer.echo(
                f"{ds.sizes['branch']} branch(es), {ds.sizes['branch_point']} orbits "
                f"({int(ds['branch_stable'].values.sum())} stable), "
                f"{ds.sizes['bifurcation']} bifurcation(s) in "
                f"{float(ds.attrs['seconds_branches']):.1f} s"
            )
        typer.echo(f"wrote {out}")
        if plot is not None:
            _write_plot(ds, plot)
            typer.echo(f"wrote {plot}")
        return
    store = SweepStore(default_store_path(out))
    if store.path.exists() and not store.path.is_dir():
        raise ValueError(f"the chunk store {store.path} of --out {out} is a file, not a directory")
    resumed = len(store.finished())
    t0 = time.perf_counter()
    ds = run(
        model,
        parameter,
        values,
        grid=grid_arg,
        mode="independent" if direction is None else "continuation",
        direction="up" if direction is None else direction.value,
        outputs=[o.strip() for o in outputs.split(",") if o.strip()]
        if outputs is not None
        else [model.state_names()[0]],
        lyapunov_periods=lyapunov_periods
        if lyapunov_periods is not None
        else int(cfg.get("lyapunov_periods", 50)),
        chunk_size=chunk_size,
        chains=chains,
        engine=engine.engine(lanes),
        devices=devices,
        store=store,
        progress=not quiet,
        progress_steps=progress_steps,
        horizon=horizon,
        **options,
    )
    elapsed = time.perf_counter() - t0
    write_replacing(out, lambda path: save_sweep(ds, path))
    if not keep_store:
        store.remove()
    if resumed:
        typer.echo(f"resumed from {resumed} finished chunk(s) in {store.path}")
    codes = np.asarray(ds["motion"].values).ravel()
    counts = ", ".join(
        f"{name} {int(np.sum(codes == c))}"
        for c, name in enumerate(MOTION_NAMES)
        if np.any(codes == c)
    )
    typer.echo(f"{codes.size} points in {elapsed:.1f} s ({counts})")
    typer.echo(f"wrote {out}")
    if plot is not None:
        _write_plot(ds, plot)
        typer.echo(f"wrote {plot}")


class ColorChoice(str, enum.Enum):
    motion = "motion"
    lyapunov = "lyapunov"
    both = "both"


def plot(
    dataset: Annotated[
        Path, typer.Argument(help="A netCDF file of `jaxgear sweep` or `jaxgear runup`.")
    ],
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="The figure to write (required).")
    ] = None,
    output: Annotated[
        str | None, typer.Option(help="Poincare output drawn (default the first).")
    ] = None,
    color: Annotated[
        ColorChoice, typer.Option(help="2-D maps: colour by motion, lyapunov or both.")
    ] = ColorChoice.both,
) -> None:
    """Redraw a saved sweep: the bifurcation diagram of a 1-D sweep or the map of a grid.

    A run-up dataset gets its order map, spectrogram and tracked orders.
    """
    if not dataset.is_file():
        raise ValueError(f"{dataset}: no such file")
    out = required_out(out, "plot")
    check_writable(out, "--out", figure=True)
    from .._sweep._sweeps import load_sweep

    try:
        ds = load_sweep(dataset)
    except Exception as error:  # not a netCDF file, or not readable
        raise ValueError(f"{dataset}: not a sweep dataset ({type(error).__name__})") from None
    if ds.attrs.get("kind") == "runup":  # written by `jaxgear runup` (`_cli_runup.py`)
        from ._runup import write_runup_figure

        for path in write_runup_figure(ds, out):
            typer.echo(f"wrote {path}")
        return
    if "parameter" not in ds.attrs or "motion" not in ds:
        raise ValueError(f"{dataset}: not a sweep dataset written by jaxgear sweep")
    _write_plot(ds, out, output=output, color=color.value)
    typer.echo(f"wrote {out}")


def _attractor_diagram(
    model, parameter, values, members, options, transient, lyapunov_periods, cfg, out, plot
) -> None:
    """`sweep --attractors K`: `jaxgear.attractor_diagram` over `values` (ascending), the
    dataset written to `out` and its figure to `plot`."""
    from .._multistability._attractors import Ensemble, Grouping
    from .._multistability._diagram import attractor_diagram, coexistence_windows
    from .._multistability._settle import Settling

    if values.size < 2 or not values[-1] > values[0]:
        raise ValueError("--attractors: START below STOP and --points at least 2")
    kept = int(options.get("kept_periods", 64))
    settling = Settling(
        transient.horizon(dict(options, kept_periods=kept)),
        lyapunov_periods=lyapunov_periods
        if lyapunov_periods is not None
        else int(cfg.get("lyapunov_periods", 50)),
    )
    t0 = time.perf_counter()
    ds = attractor_diagram(
        model,
        values,
        parameter=parameter,
        ensemble=Ensemble(members=members),
        settling=settling,
        grouping=Grouping(max_period=min(16, kept - 1)),
    )
    elapsed = time.perf_counter() - t0
    write_replacing(out, lambda path: ds.to_netcdf(path))
    windows = ", ".join(f"{a:g}-{b:g}" for a, b in coexistence_windows(ds)) or "none"
    typer.echo(
        f"{values.size} values, {members} initial states each, in {elapsed:.1f} s; at most "
        f"{int(ds['count'].max())} attractors; coexistence: {windows}"
    )
    typer.echo(f"wrote {out}")
    if plot is not None:
        from .._plot._multistability import plot_attractor_diagram

        plot_attractor_diagram(ds).savefig(plot, dpi=140)
        typer.echo(f"wrote {plot}")


def _write_plot(ds, path: Path, *, output: str | None = None, color: str = "both") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._plot._sweep import plot_bifurcation, plot_map

    if "parameter2" in ds.attrs:
        fig = plot_map(ds, color=color)
    else:
        fig = plot_bifurcation(ds, output=output)
    fig.savefig(path, dpi=140)
    plt.close(fig)
