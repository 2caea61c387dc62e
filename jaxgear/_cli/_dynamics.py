"""The dynamics commands of the `jaxgear` command line, `simulate` and `modes` (registered
by `jaxgear._cli._app`). A leaf of the package."""

from __future__ import annotations

import inspect
import json
from pathlib import Path
from typing import Annotated

import typer

from .._config._pair_config import config_from_options
from .._dynamics._train import faulty_train
from ._faults import FaultOption, parse_faults
from ._options import ConfigOption, PresetOption, SetOption, check_writable


def _is_train(preset, config) -> bool:
    """Whether the source is a gear train (`[[meshes]]`), which `_cli_train` handles."""
    from .._config._train_config import is_train_source

    return is_train_source(preset, config)


def _is_planetary(preset, config) -> bool:
    """Whether the source is an epicyclic stage (`[sun]` and `[ring]` tables)."""
    from .._config._planetary_config import is_planetary_source

    return is_planetary_source(preset, config)


def _number(x) -> str:
    return "-" if x is None else f"{x:.6g}"


def simulate(
    preset: PresetOption = None,
    config: ConfigOption = None,
    overrides: SetOption = None,
    speed: Annotated[
        float | None, typer.Option(help="Input speed, rpm (same as --set speed=).")
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write the four-panel response figure.")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the results as JSON.")] = False,
    faults: FaultOption = None,
) -> None:
    """Simulate one operating point and print its motion and vibration figures.

    The motion class, its period, the largest Lyapunov exponent, and the RMS and
    peak-to-peak of the dynamic transmission error and of the mesh force (SI), with their
    largest absolute values.
    """
    import jax

    jax.config.update("jax_enable_x64", True)
    from .._analysis._response import MAX_PERIOD, summarise
    from .._config._dynamics_config import dynamics_from_config, simulate_options
    from .._solve._simulate import SimulationError, simulate as run

    check_writable(out, "--out", figure=True)
    if _is_planetary(preset, config):
        from ._planetary import modes_planetary

        return modes_planetary(preset, config, overrides, out, as_json)
    if _is_train(preset, config):
        from ._train import simulate_train

        return simulate_train(preset, config, overrides, speed, out, as_json)
    cfg = config_from_options(
        preset, config, overrides, [f"speed={speed!r}"] if speed is not None else []
    )
    model = dynamics_from_config(cfg)
    options = simulate_options(cfg)
    conditions = parse_faults(faults)
    if conditions is not None:  # a faulty pair: its one-mesh train, over revolutions
        from ._train import simulate_train

        train = faulty_train(model, conditions)
        section = train.section_mesh_periods
        # the pair's horizons are in mesh periods, the train's in revolutions
        horizon = {k: max(4, -(-options[k] // section)) for k in options if k.endswith("periods")}
        horizon["samples_per_period"] = options.get("samples_per_period", 32) * section
        return simulate_train(
            preset, config, overrides, speed, out, as_json, built=(cfg, train, horizon)
        )
    kept = options.get("kept_periods", inspect.signature(run).parameters["kept_periods"].default)
    if kept <= MAX_PERIOD:
        raise ValueError(
            f"kept_periods = {kept}: the motion classifier looks for periods of up to "
            f"{MAX_PERIOD} mesh periods and needs more kept periods than that"
        )
    try:
        response = run(model, **options)
    except SimulationError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(1) from None
    summary = summarise(response)
    record = summary.as_dict()
    if out is not None:
        import matplotlib

        matplotlib.use("Agg")
        from .._plot._response import response_figure

        response_figure(response, summary.motion).savefig(out, dpi=130)
    if as_json:
        typer.echo(json.dumps(record))
        return
    motion = summary.motion
    typer.echo(
        f"speed {float(model.speed):.6g} rpm, mesh frequency {float(model.mesh_frequency):.6g} Hz"
    )
    typer.echo(f"motion: {motion.label}")
    if motion.period:
        typer.echo(f"period: {motion.period} mesh periods")
    else:
        typer.echo(f"period: none ({motion.label})")
    typer.echo(f"largest Lyapunov exponent: {_number(motion.lyapunov)} 1/s")
    typer.echo(
        f"dynamic transmission error: RMS {record['dte_rms']:.6g} m, "
        f"peak-to-peak {record['dte_peak_to_peak']:.6g} m "
        f"(largest absolute value {record['dte_max_abs']:.6g} m)"
    )
    typer.echo(
        f"dynamic mesh force: RMS {record['mesh_force_rms']:.6g} N, "
        f"peak-to-peak {record['mesh_force_peak_to_peak']:.6g} N "
        f"(largest {record['mesh_force_max_abs']:.6g} N)"
    )
    typer.echo(
        f"teeth: on the drive flank {100 * record['drive_flank_fraction']:.1f} % of the time, "
        f"apart {100 * record['apart_fraction']:.1f} %, "
        f"on the back flank {100 * record['back_flank_fraction']:.1f} %"
    )
    if out is not None:
        typer.echo(f"wrote {out}")


def modes(
    preset: PresetOption = None,
    config: ConfigOption = None,
    overrides: SetOption = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Write the Campbell chart (none unless asked)."),
    ] = None,
    max_speed: Annotated[float, typer.Option(help="Top of the speed axis, rpm.")] = 16000.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the modes as JSON.")] = False,
) -> None:
    """Linear modes about the static equilibrium, and the Campbell chart.

    Natural frequencies, damping ratios, the mesh's share of the strain energy and the
    primary-resonance speeds; --out writes the Campbell chart.
    """
    import jax

    jax.config.update("jax_enable_x64", True)
    import numpy as np

    from .._config._dynamics_config import dynamics_from_config
    from .._dynamics._modal import campbell, modes as linear_modes

    check_writable(out, "--out", figure=True)
    if _is_planetary(preset, config):
        from ._planetary import modes_planetary

        return modes_planetary(preset, config, overrides, out, as_json)
    if _is_train(preset, config):
        from ._train import modes_train

        return modes_train(preset, config, overrides, out, max_speed, as_json)
    model = dynamics_from_config(config_from_options(preset, config, overrides))
    m = linear_modes(model)
    data = campbell(model, speeds=np.linspace(0.0, max_speed, 161))
    f, zeta, share = (np.asarray(a) for a in (m.frequencies, m.damping_ratios, m.mesh_energy_share))
    primary = np.asarray(m.resonance_speeds((1,)))[0]
    if as_json:
        typer.echo(
            json.dumps(
                {
                    "frequencies": f.tolist(),
                    "damping_ratios": zeta.tolist(),
                    "mesh_energy_share": share.tolist(),
                    "resonance_speeds": primary.tolist(),
                }
            )
        )
    else:
        typer.echo("mode  frequency (Hz)  damping ratio  mesh energy  order-1 speed (rpm)")
        for j in range(len(f)):
            typer.echo(
                f"{j + 1:4d}  {f[j]:14.1f}  {zeta[j]:13.4f}  {100 * share[j]:10.1f} %  "
                f"{primary[j]:19.0f}"
            )
    if out is not None:
        import matplotlib

        matplotlib.use("Agg")
        from .._plot._response import campbell_figure

        campbell_figure(data).savefig(out, dpi=130)
        if not as_json:
            typer.echo(f"wrote {out}")
