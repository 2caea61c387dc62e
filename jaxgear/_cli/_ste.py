"""The `jaxgear ste` command (registered by `jaxgear._cli._app`): the static transmission error of
a pair under a torque, with and without a tip relief. A leaf of the package."""

import enum
import json
import math
from pathlib import Path
from typing import Annotated

import typer

from ._options import ConfigOption, PresetOption, SetOption, check_writable


class ReliefShape(str, enum.Enum):
    linear = "linear"
    parabolic = "parabolic"


class SteDirection(str, enum.Enum):
    transverse = "transverse"
    normal = "normal"


def _check_option(option: str, value: float, *, positive: bool = False) -> None:
    ok = math.isfinite(value) and (value > 0 if positive else value >= 0)
    if not ok:
        raise ValueError(f"{option} {value!r}: must be {'> 0' if positive else '>= 0'}")


def ste(
    preset: PresetOption = None,
    config: ConfigOption = None,
    overrides: SetOption = None,
    torque: Annotated[
        float | None,
        typer.Option(help="Pinion torque, N m (default: the configuration's torque)."),
    ] = None,
    tip_relief: Annotated[
        float, typer.Option("--tip-relief", help="Tip relief C_a of pinion and gear, m.")
    ] = 0.0,
    relief_length: Annotated[
        float | None,
        typer.Option(
            "--relief-length",
            help="Relief length along the path of contact, m (default: the long relief, "
            "(eps_alpha - 1) p_bt).",
        ),
    ] = None,
    relief_shape: Annotated[
        ReliefShape, typer.Option("--relief-shape", help="Profile of the relief.")
    ] = ReliefShape.linear,
    crowning: Annotated[
        float, typer.Option(help="Lead crowning C_b of the pinion, m (parabolic).")
    ] = 0.0,
    direction: Annotated[
        SteDirection,
        typer.Option(help="Along the transverse line of action or normal to the flanks."),
    ] = SteDirection.transverse,
    samples: Annotated[int, typer.Option(min=16, help="Phases per mesh cycle.")] = 256,
    periods: Annotated[float, typer.Option(min=0.1, help="Mesh cycles shown in the figure.")] = 3.0,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write the STE figure (PNG, PDF, SVG).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the figures as JSON.")] = False,
) -> None:
    """Static transmission error of a gear pair under load, with and without a tip relief.

    Quasi-static load sharing between the slices of all tooth pairs in contact; the relief
    (on the tips of pinion and gear) and the crowning (on the pinion) are the modified case.
    """
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    from .._config._dynamics_config import check_model_keys
    from .._config._pair_config import config_from_options, gear_pair_from_config
    from .._geometry._involute import pair_geometry
    from .._stiffness._modifications import PairModification, ToothModification
    from .._stiffness._transmission_error import loaded_contact

    check_writable(out, "--out", figure=True)
    cfg = config_from_options(preset, config, overrides or [])
    pair = gear_pair_from_config(cfg)
    check_model_keys(cfg)
    if torque is None:
        if "torque" not in cfg:
            raise ValueError("give --torque (N m): the configuration has no torque")
        torque = float(cfg["torque"])
    _check_option("--torque", torque)
    _check_option("--tip-relief", tip_relief)
    _check_option("--crowning", crowning)
    geo = pair_geometry(pair)
    path = float(geo.path_end - geo.path_start)
    if relief_length is None:
        relief_length = float((geo.contact_ratio - 1) * geo.transverse_base_pitch)
    else:
        _check_option("--relief-length", relief_length, positive=True)
        if relief_length > path:
            raise ValueError(
                f"--relief-length {relief_length!r}: longer than the path of contact, {path:.6g} m"
            )
    exponent = 1 if relief_shape == ReliefShape.linear else 2
    length = relief_length if tip_relief > 0 else 0.0

    def tooth(crown: float) -> ToothModification:
        return ToothModification(
            tip_relief=tip_relief,
            tip_relief_length=length,
            tip_relief_exponent=exponent,
            crowning=crown,
        )

    modification = PairModification(tooth(crowning), tooth(0.0))
    phase = (jnp.arange(samples, dtype=pair.face_width.dtype) + 0.5) / samples
    result = {
        "torque": torque,
        "direction": direction.value,
        "samples_per_cycle": samples,
        "tip_relief": tip_relief,
        "relief_length": relief_length,
        "relief_shape": relief_shape.value,
        "crowning": crowning,
        "helix_angle": float(pair.helix_angle),
    }
    for name, mod in (("unmodified", None), ("modified", modification)):
        contact = loaded_contact(pair, torque, phase, modification=mod, direction=direction.value)
        ste, k = contact.transmission_error, contact.stiffness
        result["force"] = float(contact.force)
        result[name] = {
            "ste_mean": float(jnp.mean(ste)),
            "ste_peak_to_peak": float(jnp.max(ste) - jnp.min(ste)),
            "ste_rms": float(jnp.sqrt(jnp.mean((ste - jnp.mean(ste)) ** 2))),
            "unloaded_peak_to_peak": float(
                jnp.max(contact.kinematic_error) - jnp.min(contact.kinematic_error)
            ),
            "stiffness_mean": float(jnp.mean(k)),
            "stiffness_min": float(jnp.min(k)),
            "stiffness_max": float(jnp.max(k)),
        }
    if out is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .._plot._ste import plot_transmission_error

        fig = plot_transmission_error(
            pair,
            torque,
            modification=modification,
            periods=periods,
            samples_per_period=samples,
            direction=direction.value,
        )
        fig.savefig(out, dpi=150)
        plt.close(fig)
        result["figures"] = [str(out)]

    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    um = 1e6
    lines = [
        f"STE at {torque:.5g} N m (mesh force {result['force']:.5g} N, {direction.value}, "
        f"{samples} phases per mesh cycle)",
        f"  modified: tip relief {tip_relief * um:.4g} um over {relief_length * 1e3:.4g} mm "
        f"({relief_shape.value}), pinion crowning {crowning * um:.4g} um",
        f"{'':24s}{'unmodified':>14s}{'modified':>14s}",
    ]
    rows = (
        ("mean (um)", "ste_mean", um),
        ("peak-to-peak (um)", "ste_peak_to_peak", um),
        ("RMS (um)", "ste_rms", um),
        ("unloaded p-p (um)", "unloaded_peak_to_peak", um),
        ("mean stiffness (N/m)", "stiffness_mean", 1.0),
    )
    for label, key, scale in rows:
        a, b = (result[n][key] * scale for n in ("unmodified", "modified"))
        lines.append(f"  {label:22s}{a:14.5g}{b:14.5g}")
    lines += [f"wrote {p}" for p in result.get("figures", [])]
    typer.echo("\n".join(lines))
