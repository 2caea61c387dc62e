"""The `jaxgear` command line: `jaxgear tvms`, `jaxgear presets` and the dynamics commands.

A leaf of the package. It turns on float64 (`jax_enable_x64`) before any command runs;
the library itself never does. Errors in the inputs (`ValueError` from a configuration,
an override, the geometry or the model's value checks) are printed as one line naming the
input, with exit code 2; warnings (an input the model accepts but that is outside what it
is good at) as one line `warning: ...`.
"""

from __future__ import annotations

import enum
import functools
import inspect
import json
import math
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import equinox as eqx
import jax
import jax.numpy as jnp
import typer

from .._config._pair_config import config_from_options
from ._faults import FaultOption, parse_faults, tvms_with_faults
from ._options import ConfigOption, PresetOption, SetOption, check_writable


app = typer.Typer(
    name="jaxgear",
    help="Differentiable helical-gear dynamics on JAX.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

F = TypeVar("F", bound=Callable[..., Any])


def main() -> None:
    """The `jaxgear` entry point: the commands, with a usage error (an unknown option, a
    missing argument, a value of the wrong type) reported as one line `error: ...` and exit
    code 2, as the commands report bad values."""
    import sys

    try:  # typer vendors click from 0.24 on
        from typer._click import exceptions
    except ImportError:  # pragma: no cover
        from click import exceptions

    try:
        code = app(standalone_mode=False)
    except exceptions.NoArgsIsHelpError as error:  # `jaxgear` alone: the help
        typer.echo(error.ctx.get_help() if error.ctx else str(error))
        code = 0
    except exceptions.UsageError as error:
        where = error.ctx.command_path if error.ctx is not None else "jaxgear"
        message = " ".join(error.format_message().split())
        typer.echo(f"error: {where}: {message} (see {where} --help)", err=True)
        code = 2
    except typer.Abort:  # Ctrl-C at a prompt (typer's own class: `exceptions` lacks it)
        typer.echo("aborted", err=True)
        code = 1
    sys.exit(code if isinstance(code, int) else 0)


def unwrapped_help(doc: str | None) -> str:
    """A docstring as `--help` text: each paragraph on one line, so that the help reflows
    it to the terminal instead of keeping the docstring's line breaks."""
    paragraphs = inspect.cleandoc(doc or "").split("\n\n")
    return "\n\n".join(" ".join(p.split()) for p in paragraphs if p.strip())


def command(function: F) -> F:
    """Register `function` as a command, its docstring as the help text."""
    return app.command(help=unwrapped_help(function.__doc__))(function)


def _print_version(value: bool) -> None:
    if value:
        from .. import __version__

        typer.echo(f"jaxgear {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Differentiable helical-gear dynamics on JAX (float64 throughout)."""
    jax.config.update("jax_enable_x64", True)


def _one_line(text) -> str:
    return " ".join(str(text).split())


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    typer.echo(f"warning: {_one_line(message)}", err=True)


def input_errors(command: F) -> F:
    """Report a `ValueError` raised by `command` as `error: ...` on stderr, exit code 2, and
    each warning as `warning: ...`, one line each."""

    @functools.wraps(command)
    def wrapped(*args, **kwargs):
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            try:
                return command(*args, **kwargs)
            except ValueError as error:
                typer.echo(f"error: {_one_line(error)}", err=True)
                raise typer.Exit(2) from None

    return wrapped  # type: ignore[return-value]


class DirectionChoice(str, enum.Enum):
    transverse = "transverse"
    normal = "normal"


@command
@input_errors
def tvms(
    preset: PresetOption = None,
    config: ConfigOption = None,
    overrides: SetOption = None,
    periods: Annotated[float, typer.Option(min=0.1, help="Mesh cycles shown in the figure.")] = 3.0,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write the TVMS figure (PNG, PDF, SVG).")
    ] = None,
    parts: Annotated[
        Path | None,
        typer.Option(help="Also write the figure of the stiffness parts along the path."),
    ] = None,
    direction: Annotated[
        DirectionChoice,
        typer.Option(help="Stiffness along the transverse line of action or normal to flanks."),
    ] = DirectionChoice.transverse,
    samples: Annotated[
        int, typer.Option(min=16, help="Phases per mesh cycle for min and max.")
    ] = 1024,
    as_json: Annotated[bool, typer.Option("--json", help="Print the figures as JSON.")] = False,
    faults: FaultOption = None,
) -> None:
    """Time-varying mesh stiffness of a gear pair, with the ISO 6336-1 comparison.

    With --fault, the figure and the "faults" record show the TVMS over one revolution of
    the gear with the faulty tooth, healthy and faulty.
    """
    from .._config._dynamics_config import check_model_keys
    from .._config._pair_config import gear_pair_from_config

    check_writable(out, "--out", figure=True)
    check_writable(parts, "--parts", figure=True)
    cfg = config_from_options(preset, config, overrides or [])
    pair = gear_pair_from_config(cfg)
    check_model_keys(cfg)
    conditions = parse_faults(faults)
    figures = _tvms_figures(pair, samples, direction.value)
    mean, k_min, k_max = (float(figures[key]) for key in ("mean", "min", "max"))
    geo, iso = figures["geometry"], figures["iso"]
    result = {
        "mean": mean,
        "min": k_min,
        "max": k_max,
        "peak_to_peak": k_max - k_min,
        "iso_c_prime": float(iso.c_prime_total),
        "iso_c_gamma": float(iso.c_gamma_total),
        "single_pair_max": float(figures["single_max"]),
        "eps_alpha": float(geo.contact_ratio),
        "eps_beta": float(geo.overlap_ratio),
        "r_b1": float(geo.pinion.base_radius),
        "r_b2": float(geo.gear.base_radius),
        "r_f1": float(geo.pinion.root_radius),
        "r_f2": float(geo.gear.root_radius),
        "r_a1": float(geo.pinion.tip_radius),
        "r_a2": float(geo.gear.tip_radius),
        "helix_angle": float(pair.helix_angle),
        "foundation_fit": _foundation_fit(pair),
        "direction": direction.value,
        "samples_per_cycle": samples,
    }
    fault_figure = out if conditions is not None else None
    if conditions is not None:
        result["faults"] = tvms_with_faults(pair, conditions, out, direction.value)
        out = None  # the figure is the faulty TVMS's
    for path, write in ((out, _write_tvms_figure), (parts, _write_parts_figure)):
        if path is not None:
            write(pair, path, periods=periods, direction=direction.value)
            result.setdefault("figures", []).append(str(path))

    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    source = ", ".join(
        s for s in (preset and f"preset {preset}", config and str(config)) if s
    ) + "".join(f", {o}" for o in overrides or [])
    mm = 1e3
    lines = [
        f"TVMS of {source} ({direction.value}, {samples} phases per mesh cycle)",
        f"  mean           {mean:.5g} N/m",
        f"  min            {k_min:.5g} N/m",
        f"  max            {k_max:.5g} N/m",
        f"  peak-to-peak   {k_max - k_min:.5g} N/m ({(k_max - k_min) / mean:.2%} of mean)",
        f"  single pair    {result['single_pair_max']:.5g} N/m (largest, spur-equivalent: "
        "b max k along the path)",
        "ISO 6336-1 method B (face width)",
        f"  c'             {result['iso_c_prime']:.5g} N/m (single pair "
        f"/ c' = {result['single_pair_max'] / result['iso_c_prime']:.4f})",
        f"  c_gamma        {result['iso_c_gamma']:.5g} N/m (mean / c_gamma = "
        f"{mean / result['iso_c_gamma']:.4f})",
        "Geometry",
        f"  helix angle    {math.degrees(result['helix_angle']):.4g} deg",
        f"  eps_alpha      {result['eps_alpha']:.4f}",
        f"  eps_beta       {result['eps_beta']:.4f}",
        f"  r_b1, r_b2     {result['r_b1'] * mm:.4f}, {result['r_b2'] * mm:.4f} mm",
        f"  r_f1, r_f2     {result['r_f1'] * mm:.4f}, {result['r_f2'] * mm:.4f} mm",
        "Fillet-foundation fit (Sainsot et al. 2004)",
    ]
    fit = result["foundation_fit"]
    for name, label, unit in (
        ("theta_f", "theta_f", " rad"),
        ("root_bore_ratio", "r_f / bore", ""),
    ):
        low, high = fit["range"][name]
        values = ", ".join(f"{v:.4g}" for v in fit[name])
        lines.append(f"  {label:14s} {values}{unit} (fitted over {low:g} to {high:g})")
    lines += [f"  note: {text}, so the foundation term is extrapolated" for text in fit["outside"]]
    if conditions is not None:
        f = result["faults"]
        lines += [
            f"With the faulty teeth (over {f['period_cycles']} mesh cycles)",
            f"  mean           {f['faulty_mean']:.5g} N/m (healthy {f['healthy_mean']:.5g})",
            f"  min            {f['faulty_min']:.5g} N/m",
            f"  largest loss   {f['largest_loss']:.5g} N/m ({f['largest_relative_loss']:.2%})",
        ]
        if fault_figure is not None:
            lines.append(f"wrote {fault_figure}")
    lines += [f"wrote {p}" for p in result.get("figures", [])]
    typer.echo("\n".join(lines))


def _foundation_fit(pair) -> dict[str, Any]:
    """The two arguments of the fillet-foundation fit for pinion and gear, the ranges it
    was fitted over, and a line for each value outside them."""
    from .._stiffness._slice import (
        FOUNDATION_FIT_RANGE,
        foundation_fit_outside,
        foundation_parameters,
    )

    parameters = foundation_parameters(pair)
    out: dict[str, Any] = {"range": {k: list(v) for k, v in FOUNDATION_FIT_RANGE.items()}}
    for name in FOUNDATION_FIT_RANGE:
        out[name] = [float(v) for v in getattr(parameters, name)]
    out["outside"] = foundation_fit_outside(parameters)
    return out


@eqx.filter_jit
def _tvms_figures(pair, samples: int, direction: str) -> dict[str, Any]:
    """Mean, min and max of the TVMS, the ISO figures and the geometry, in one jit."""
    from .._geometry._involute import pair_geometry
    from .._stiffness._iso6336 import iso_mesh_stiffness
    from .._stiffness._tvms import (
        mean_mesh_stiffness,
        mesh_stiffness,
        spur_equivalent_pair_stiffness,
    )

    geo = pair_geometry(pair)
    phase = jnp.arange(samples, dtype=pair.face_width.dtype) / samples
    k = mesh_stiffness(pair, phase, direction=direction)
    return {
        "mean": mean_mesh_stiffness(pair, direction=direction),
        "min": jnp.min(k),
        "max": jnp.max(k),
        "single_max": spur_equivalent_pair_stiffness(pair, direction=direction),
        "iso": iso_mesh_stiffness(pair),
        "geometry": geo,
    }


def _write_tvms_figure(pair, path: Path, *, periods: float, direction: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._plot._stiffness import plot_mesh_stiffness

    fig = plot_mesh_stiffness(pair, periods=periods, direction=direction)
    fig.savefig(path, dpi=150)
    plt.close(fig)


def _write_parts_figure(pair, path: Path, *, periods: float, direction: str) -> None:
    del periods, direction  # the parts are per unit width along the transverse path
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._plot._stiffness import plot_stiffness_parts

    fig = plot_stiffness_parts(pair)
    fig.savefig(path, dpi=150)
    plt.close(fig)


@command
def presets() -> None:
    """List the presets shipped with jaxgear, with the first line of each file."""
    from .._config._pair_config import preset_names, preset_path

    for name in preset_names():
        text = preset_path(name).read_text(encoding="utf-8")
        comments = [ln.lstrip("# ").strip() for ln in text.splitlines() if ln.startswith("#")]
        typer.echo(f"{name:16s} {comments[0] if comments else ''}".rstrip())


# ----------------------------------------------------------------------------------------
# Dynamics commands: `simulate` and `modes` live in `jaxgear/_cli/_dynamics.py` and are
# registered here, as are `sweep`/`plot` (`_cli_sweep.py`) and `optimize` (`_cli_design.py`).
# Until a module exists the CLI works without its commands.
# ----------------------------------------------------------------------------------------
try:
    from ._dynamics import modes, simulate
except ModuleNotFoundError as error:  # only a missing `_cli_dynamics` is tolerated
    if error.name != f"{__package__}._cli_dynamics":
        raise
else:
    command(input_errors(simulate))
    command(input_errors(modes))
try:
    from ._sweep import plot, sweep
except ModuleNotFoundError as error:  # only a missing `_cli_sweep` is tolerated
    if error.name != f"{__package__}._cli_sweep":
        raise
else:
    command(input_errors(sweep))
    command(input_errors(plot))
try:
    from ._design import optimize
except ModuleNotFoundError as error:  # only a missing `_cli_design` is tolerated
    if error.name != f"{__package__}._cli_design":
        raise
else:
    command(input_errors(optimize))
from ._ste import ste  # noqa: E402  (the static transmission error, `_cli_ste.py`)


command(input_errors(ste))
from ._faults import dataset  # noqa: E402  (simulated datasets of faulty gears)


command(input_errors(dataset))
from ._continue import continue_branch  # noqa: E402  (continuation of periodic orbits)


command(input_errors(continue_branch))
from ._runup import runup  # noqa: E402  (run-ups and order maps, `_cli_runup.py`)


command(input_errors(runup))
from ._calibrate import calibrate  # noqa: E402  (calibration, `_cli_calibrate.py`)


command(input_errors(calibrate))
from ._basins import basins  # noqa: E402  (basin maps, `_cli/_basins.py`)


command(input_errors(basins))
