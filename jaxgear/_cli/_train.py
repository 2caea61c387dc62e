"""`simulate` and `modes` of the command line for gear-train presets and files (the
commands hand over here when the source has `[[meshes]]`). A leaf of the package."""

from __future__ import annotations

import json
from pathlib import Path

import typer


def _train(preset, config, overrides, extra=()):
    from .._config._train_config import load_train_config, train_from_config

    cfg = load_train_config(preset, config, [*extra, *(overrides or [])])
    return cfg, train_from_config(cfg)


def simulate_train(
    preset, config, overrides, speed, out: Path | None, as_json: bool, built=None
) -> None:
    """Simulate one operating point of a train: motion class over its section period, the
    largest Lyapunov exponent, and each mesh's DTE and force figures. `built`: `(cfg,
    train, horizon)` for a train already made (a faulty pair's), `horizon` the simulate
    options that replace the configuration's (in section periods)."""
    import numpy as np

    from .._analysis._response import (
        bearing_forces,
        classify_motion,
        housing_acceleration,
        largest_lyapunov_exponent,
        mesh_deflection_and_force,
    )
    from .._config._dynamics_config import simulate_options
    from .._solve._simulate import SimulationError, simulate as run

    if built is None:
        cfg, train = _train(preset, config, overrides, [f"speed={speed!r}"] if speed else [])
        options = simulate_options(cfg)
    else:
        cfg, train, horizon = built
        options = {**simulate_options(cfg), **horizon}
    kept = options.setdefault("kept_periods", 8)
    if kept < 4:
        raise ValueError(f"kept_periods = {kept}: need at least 4 section periods to classify")
    try:
        response = run(train, **options)
    except SimulationError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(1) from None
    exponent = float(largest_lyapunov_exponent(response)[0])
    motion = classify_motion(response, exponent, max_period=kept // 2)
    delta, force = (np.asarray(a) for a in mesh_deflection_and_force(response))
    bearings = np.asarray(bearing_forces(response))
    housing = np.asarray(housing_acceleration(response))
    section = train.excitation()
    record = {
        "speed": float(train.speed),
        "mesh_frequencies": [float(f) for f in np.asarray(train.mesh_frequencies)],
        "section_input_mesh_periods": float(section.input_mesh_periods),
        "forcing_periodic_at_section": section.periodic,
        "motion": motion.label,
        "period": motion.period,
        "lyapunov": exponent,
        "meshes": [
            {
                "dte_rms": float(np.std(delta[:, k])),
                "dte_peak_to_peak": float(np.ptp(delta[:, k])),
                "mesh_force_mean": float(np.mean(force[:, k])),
                "mesh_force_rms": float(np.std(force[:, k])),
                "mesh_force_peak_to_peak": float(np.ptp(force[:, k])),
            }
            for k in range(delta.shape[1])
        ],
        "bearings": [
            {
                "body": name,
                "force_mean": [float(v) for v in np.mean(bearings[:, b], 0)],
                "force_rms": [float(v) for v in np.std(bearings[:, b], 0)],
                "force_max_abs": [float(v) for v in np.max(np.abs(bearings[:, b]), 0)],
            }
            for b, name in enumerate(train.body_names())
        ],
        "housing_acceleration_rms": float(np.std(housing)),
    }
    if out is not None:
        _response_figure(train, response, delta, motion.label).savefig(out, dpi=130)
    if as_json:
        typer.echo(json.dumps(record))
        return
    freqs = ", ".join(f"{f:.6g}" for f in record["mesh_frequencies"])
    typer.echo(f"speed {record['speed']:.6g} rpm, mesh frequencies {freqs} Hz")
    typer.echo(
        f"section period: {section.input_mesh_periods} input-mesh periods"
        + ("" if section.periodic else " (the forcing is not periodic at this section)")
    )
    period = f", {motion.period} section period(s)" if motion.period else ""
    typer.echo(f"motion: {motion.label}{period}")
    typer.echo(f"largest Lyapunov exponent: {exponent:.6g} 1/s")
    for k, m in enumerate(record["meshes"]):
        typer.echo(
            f"mesh {k + 1}: DTE RMS {m['dte_rms']:.6g} m, peak-to-peak "
            f"{m['dte_peak_to_peak']:.6g} m; force mean {m['mesh_force_mean']:.6g} N, RMS "
            f"{m['mesh_force_rms']:.6g} N, peak-to-peak {m['mesh_force_peak_to_peak']:.6g} N"
        )
    for b in record["bearings"]:
        y, z = b["force_rms"]
        typer.echo(
            f"bearings of {b['body']}: dynamic force RMS {y:.6g} N (line of action), "
            f"{z:.6g} N (axial)"
        )
    typer.echo(
        f"housing acceleration proxy RMS: {record['housing_acceleration_rms']:.6g} m/s^2 "
        "(a 20 kg housing)"
    )
    if out is not None:
        typer.echo(f"wrote {out}")


def _response_figure(train, response, delta, label):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    t = np.asarray(response.ts)
    f_in = float(train.mesh_frequencies[0])
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), layout="constrained")
    for k in range(delta.shape[1]):
        x = delta[:, k] - delta[:, k].mean()
        axes[0].plot((t - t[0]) * 1e3, x * 1e6, lw=0.7, label=f"mesh {k + 1}")
        spectrum = np.abs(np.fft.rfft(x)) * 2 / x.size
        orders = np.fft.rfftfreq(x.size, t[1] - t[0]) / f_in
        axes[1].semilogy(orders, spectrum * 1e6, lw=0.8, label=f"mesh {k + 1}")
    axes[0].set(xlabel="time (ms)", ylabel="DTE fluctuation (um)")
    axes[0].set_title(f"{float(train.speed):.0f} rpm: {label}")
    axes[1].set(xlabel="frequency / input mesh frequency", ylabel="amplitude (um)", xlim=(0, 4))
    for ax in axes:
        ax.legend()
    return fig


def modes_train(preset, config, overrides, out: Path | None, max_speed: float, as_json) -> None:
    """Linear modes of a train, each mesh's share of their strain energy, the speeds at
    which each mesh order meets them, and a Campbell chart of every mesh order."""
    import numpy as np

    from .._dynamics._train import train_modes

    _, train = _train(preset, config, overrides)
    m = train_modes(train)
    f, zeta, share = (np.asarray(a) for a in (m.frequencies, m.damping_ratios, m.mesh_energy_share))
    orders = [float(o) for o in train.mesh_orders()]
    crossings = 60 * f[None, :] / np.asarray(orders)[:, None]  # rpm, (mesh, mode)
    if as_json:
        typer.echo(
            json.dumps(
                {
                    "frequencies": f.tolist(),
                    "damping_ratios": zeta.tolist(),
                    "mesh_energy_share": share.tolist(),
                    "mesh_orders": orders,
                    "primary_resonance_speeds": crossings.tolist(),
                }
            )
        )
    else:
        head = "".join(f"  mesh {k + 1} share" for k in range(len(orders)))
        speeds = "".join(f"  mesh {k + 1} order rpm" for k in range(len(orders)))
        typer.echo(f"mode  frequency (Hz)  damping ratio{head}{speeds}")
        for j in range(f.size):
            cells = "".join(f"  {100 * share[k, j]:11.1f} %" for k in range(len(orders)))
            rpm = "".join(f"  {crossings[k, j]:17.0f}" for k in range(len(orders)))
            typer.echo(f"{j + 1:4d}  {f[j]:14.1f}  {zeta[j]:13.4f}{cells}{rpm}")
    if out is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        speed = np.linspace(0.0, max_speed, 161)
        fig, ax = plt.subplots(figsize=(8, 5.5), layout="constrained")
        for j in range(f.size):
            ax.axhline(f[j], color="0.6", lw=0.8)
        for k, o in enumerate(orders):
            for h in (1, 2):
                ax.plot(speed, h * o * speed / 60, lw=1.2, label=f"mesh {k + 1}, order {h}")
        ax.set(xlabel="input speed (rpm)", ylabel="frequency (Hz)", ylim=(0, 1.1 * f.max()))
        ax.set_title("Campbell chart: mesh orders against the natural frequencies")
        ax.legend(fontsize=8)
        fig.savefig(out, dpi=130)
        if not as_json:
            typer.echo(f"wrote {out}")
