"""The `jaxgear optimize` command (registered by `jaxgear._cli._app`): minimise a vibration
measure over a speed band by gradient descent on bounded design variables. A leaf of the
package."""

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from .._parameters import GROUPS, lookup
from ._options import ConfigOption, PresetOption, SetOption, check_writable


DEFAULT_BOUNDS = {
    p.name: p.design for group in GROUPS.values() for p in group.values() if p.design is not None
}
"""Default bounds (SI) of the design variables, as the parameter registry declares them
(`jaxgear._parameters`): helix angles of automotive reducers (15-30 deg), half backlash of
5-30 um, lubricated steel mesh damping ratios (0.03-0.15), tip reliefs up to 30 um (a
relief length has none: it depends on the path of contact)."""


def parse_speeds(text: str) -> list[float]:
    """`"8000:12000:9"` (start:stop:count, inclusive) or `"8000,9000,10000"`, rpm."""
    try:
        if ":" in text:
            start, stop, count = text.split(":")
            n = int(count)
            if n < 1:
                raise ValueError
            a, b = float(start), float(stop)
            speeds = [a + (b - a) * k / max(n - 1, 1) for k in range(n)]
        else:
            speeds = [float(s) for s in text.split(",") if s.strip()]
        if not speeds:
            raise ValueError
    except ValueError:
        raise ValueError(
            f"--speeds {text!r}: expected START:STOP:COUNT or a comma-separated list (rpm)"
        ) from None
    if not all(math.isfinite(v) and v > 0 for v in speeds):
        raise ValueError(f"--speeds {text!r}: every speed must be finite and > 0 (rpm)")
    return speeds


def _field(name: str) -> str:
    """The field a design variable names: `"backlash"` of `"meshes[1].backlash"`, and the
    mesh damping ratio under either of its names."""
    field = name.rpartition(".")[2].strip()
    return "mesh_damping_ratio" if field == "damping_ratio" and "meshes[" in name else field


def _unit_of(name: str) -> tuple[str, float]:
    """The unit people read a design variable in, and its factor from SI."""
    parameter = lookup(_field(name))
    return ("", 1.0) if parameter is None else parameter.display


def parse_bounds(names: list[str], items: list[str]) -> tuple[list[float], list[float]]:
    """Bounds of each varied name: `DEFAULT_BOUNDS` (by the field, so that a train's
    `meshes[1].backlash` has the backlash's), overridden by `name=low:high` items (SI; a
    `deg` suffix for angles)."""
    from .._config._pair_config import _parse_angle

    given = {}
    for item in items:
        name, sep, value = item.partition("=")
        low, colon, high = value.partition(":")
        if not sep or not colon:
            raise ValueError(f"--bounds {item!r}: expected NAME=LOW:HIGH")
        given[name.strip()] = tuple(_parse_angle(f"--bounds {name}", v, False) for v in (low, high))
    lower, upper = [], []
    for name in names:
        if name in given:
            lo, hi = given[name]
        elif _field(name) in DEFAULT_BOUNDS:
            lo, hi = DEFAULT_BOUNDS[_field(name)]
        else:
            raise ValueError(f"no default bounds for {name!r}: give --bounds {name}=LOW:HIGH")
        lower.append(lo)
        upper.append(hi)
    return lower, upper


def _held_overrides(model, optimum: dict) -> list[str] | None:
    """The `--set` overrides that give `jaxgear simulate` the optimum's model of a pair:
    the design values, and each gear's mass and inertia as the design holds them. A source
    that derives its bodies from the geometry (`zhang2025`) derives them again when the
    helix angle is set, so the design values alone give another model. `None` for a
    train (its paths are not `--set` keys of a pair)."""
    from .._dynamics._helical_pair import HelicalPairDynamics

    if not isinstance(model, HelicalPairDynamics):
        return None
    out = [f"{name}={value!r}" for name, value in optimum.items()]
    for gear in ("pinion", "gear"):
        for field in ("mass", "inertia"):
            key, value = f"{gear}.{field}", getattr(getattr(model.pair, gear), field)
            if key not in optimum and value is not None:
                out.append(f"{key}={float(value)!r}")
    return out


def _attractor_list(records: list[dict]) -> str:
    """`label value fraction` of each attractor record (`Slots.as_list`), `*` on the one
    reached from rest."""
    parts = []
    for r in records:
        key = next(k for k in r if k.endswith("_rms"))
        rest = "*" if r["from_rest"] else ""
        parts.append(f"{r['label']}{rest} {r[key]:.3g} ({r['basin_fraction']:.2f})")
    return "; ".join(parts) or "none"


def _show(name: str, value: float) -> str:
    unit, factor = _unit_of(name)
    return f"{value * factor:.5g} {unit}".rstrip()


def _modified_pair(model, names: list[str]):
    """A pair whose tooth modifications are designed, as its one-mesh train with the slice
    stiffness and unmodified teeth to start from (`ModifiedMeshStiffness`), and the names
    as that train's paths (`backlash` -> `meshes[0].backlash`, `pinion.mass` ->
    `gears.1.mass`)."""
    import equinox as eqx

    from .._dynamics._train import GearTrain
    from .._stiffness._modifications import PairModification
    from .._stiffness._modified_mesh import ModifiedMeshStiffness

    train = GearTrain.from_pair(model)
    stiffness = ModifiedMeshStiffness.from_pair(model.pair, PairModification())
    train = eqx.tree_at(lambda t: t.meshes[0].stiffness, train, stiffness)
    paths = []
    for name in names:
        owner, dot, field = name.partition(".")
        if dot and owner in ("pinion", "gear"):
            paths.append(f"gears.{'1' if owner == 'pinion' else '2'}.{field}")
        elif name in ("speed", "torque"):
            paths.append(name)
        else:
            paths.append(f"meshes[0].{name}")
    return train, paths


def _design_model(preset, config, overrides, names: list[str]):
    """The model to design (a pair, or a train for a source with `[[meshes]]`; a pair whose
    tooth modifications are varied becomes its one-mesh train, `_modified_pair`), the
    design variables' names for it and, for a train, the numerics its file gives in section
    periods: the orbit solves' `transient_periods` and `samples_per_period`, and the
    screening's `horizon`.

    **Raises:** `ValueError` for a model without the smooth dead zone that derivatives
    need."""
    from .._config._train_config import is_train_file
    from .._design._screening import ScreeningHorizon
    from .._stiffness._modifications import MODIFICATION_KEYS
    from ._options import load_source

    model, cfg = load_source(preset, config, overrides)
    if not is_train_file(cfg):  # a pair's numerics are the defaults
        if model.dead_zone != "smooth":
            raise ValueError("optimize needs dead_zone = 'smooth' (--set dead_zone=smooth)")
        if any(n in MODIFICATION_KEYS for n in names):
            model, names = _modified_pair(model, names)
        return model, names, {}
    exact = [k for k, m in enumerate(model.meshes) if m.contact.smoothing_width is None]
    if exact:
        raise ValueError(
            f"optimize needs the smooth dead zone on every mesh (--set "
            f"meshes[{exact[0]}].dead_zone=smooth)"
        )
    transient = int(cfg.get("transient_periods", 8))
    kept = int(cfg.get("kept_periods", 8))
    samples = int(cfg.get("samples_per_period", 16 * model.section_mesh_periods))
    horizon = ScreeningHorizon(
        transient=transient,
        kept=kept,
        samples_per_period=samples,
        lyapunov=int(cfg.get("lyapunov_periods", 4)),
        lyapunov_transient=1,
    )
    return (
        model,
        names,
        {
            "transient_periods": transient,
            "samples_per_period": samples,
            "horizon": horizon,
        },
    )


def optimize(
    preset: PresetOption = None,
    config: ConfigOption = None,
    overrides: SetOption = None,
    vary: Annotated[
        str,
        typer.Option(
            help="Comma-separated design variables, named as sweep parameters: model or "
            "pair fields, a train's paths (meshes[1].backlash), tooth modifications "
            "(pinion_tip_relief, pinion_tip_relief_length, ...)."
        ),
    ] = "helix_angle,backlash,mesh_damping_ratio",
    speeds: Annotated[
        str, typer.Option(help="Speed band, rpm: START:STOP:COUNT or a list.")
    ] = "8000:12000:9",
    steps: Annotated[int, typer.Option(min=0, help="Optimiser steps per refinement.")] = 25,
    learning_rate: Annotated[
        float,
        typer.Option("--learning-rate", help="Adam step, as a fraction of each range."),
    ] = 0.02,
    margin: Annotated[
        float,
        typer.Option(help="Stability margin: largest Floquet multiplier at most 1 - MARGIN."),
    ] = 0.01,
    robust: Annotated[
        str,
        typer.Option(
            help="The attractors each speed's figure takes: worst (the loudest found), "
            "basin (weighted by basin fraction), rest (reached from rest), orbit (one orbit "
            "followed from the start, no search)."
        ),
    ] = "worst",
    orbits: Annotated[
        str,
        typer.Option(
            help="How each periodic orbit is solved for: shooting (the period map) or "
            "harmonic-balance (a Fourier series; --harmonics)."
        ),
    ] = "shooting",
    harmonics: Annotated[
        int | None,
        typer.Option(
            help="Harmonics of the series (--orbits harmonic-balance; default 24: the "
            "helix angle's derivative needs more than 16).",
            show_default=False,
        ),
    ] = None,
    screen: Annotated[
        int,
        typer.Option(min=0, help="Designs of the global Sobol screening (0: start only)."),
    ] = 256,
    refine: Annotated[
        int, typer.Option(min=1, help="Refinements from the best screened designs.")
    ] = 2,
    seed: Annotated[int, typer.Option(help="Seed of the scrambled Sobol sample.")] = 0,
    store: Annotated[
        Path | None,
        typer.Option(help="Directory of the screening's chunks (rerun to resume)."),
    ] = None,
    measure: Annotated[
        str, typer.Option(help="dte_rms, dte_peak_to_peak, mesh_force_rms, ...")
    ] = "dte_rms",
    bounds: Annotated[
        list[str] | None,
        typer.Option(help="NAME=LOW:HIGH (SI; angles may end in deg); repeatable."),
    ] = None,
    max_axial_force: Annotated[
        float | None, typer.Option(help="Penalise a pinion axial bearing force above this, N.")
    ] = None,
    transient_periods: Annotated[
        int | None,
        typer.Option(
            help="Periods simulated to start the orbit solves (default 300 mesh periods; "
            "for a train its file's transient_periods, in section periods)."
        ),
    ] = None,
    samples_per_period: Annotated[
        int | None,
        typer.Option(
            help="Samples per period (default 32 a mesh period; for a train its file's "
            "samples_per_period a section period)."
        ),
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write the history (JSON).")
    ] = None,
    plot: Annotated[Path | None, typer.Option(help="Write the loss curves figure.")] = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the result as JSON on stdout.")
    ] = False,
) -> None:
    """Minimise a vibration measure over a speed band: screening, then gradient descent.

    A scrambled Sobol screening of the bounds (finite-horizon motion at every speed), then
    projected gradient steps from its best designs, the measure (default the RMS dynamic
    transmission error) differentiated through the periodic steady state, with a stability
    margin; irregular speeds count by their finite-horizon average. Prints each step and
    the result table, and writes the history.
    """
    import jax

    jax.config.update("jax_enable_x64", True)
    import equinox as eqx
    import jax.numpy as jnp
    import numpy as np
    import optax

    from .._design._objectives import IrregularMotionError
    from .._design._optimise import DesignSpace, max_axial_force as axial_limit, optimize as run
    from .._design._robust import ROBUST_CHOICES
    from .._design._screening import DEFAULT_HORIZON
    from .._sweep._point import _check_values, parse_parameter
    from ._continue import _orbit_method

    if not 0 < margin < 1:
        raise ValueError(f"--margin {margin}: must lie in (0, 1)")
    if robust not in ROBUST_CHOICES:
        raise ValueError(f"--robust {robust}: must be one of {', '.join(ROBUST_CHOICES)}")
    method = _orbit_method(orbits, harmonics, None, None, flag="--orbits", default_harmonics=24)
    band_orbits = None if orbits == "shooting" else method  # shooting: periodic_response
    check_writable(out, "--out")
    check_writable(plot, "--plot", figure=True)
    names = [n.strip() for n in vary.split(",") if n.strip()]
    band = parse_speeds(speeds)
    lower, upper = parse_bounds(names, bounds or [])
    model, names, numerics = _design_model(preset, config, overrides, names)
    horizon = numerics.pop("horizon", DEFAULT_HORIZON)
    numerics = {
        "transient_periods": 300,
        "samples_per_period": 32,
        **numerics,
        **{
            k: v
            for k, v in (
                ("transient_periods", transient_periods),
                ("samples_per_period", samples_per_period),
            )
            if v is not None
        },
    }
    for v in (min(band), max(band)):
        try:
            eqx.tree_at(lambda m: m.speed, model, jnp.asarray(v)).check_values()
        except ValueError as error:
            raise ValueError(f"--speeds {speeds}: {error}") from None
    space = DesignSpace(model, tuple(names), jnp.asarray(lower), jnp.asarray(upper))
    for name, lo, hi in zip(names, lower, upper, strict=True):  # the model at the bounds
        try:
            _check_values(model, parse_parameter(model, name), np.asarray([lo, hi]))
        except ValueError as error:
            raise ValueError(f"--bounds of {error}") from None
    start = jnp.clip(space.initial(), space.lower, space.upper)
    log = (lambda text: typer.echo(text, err=True)) if as_json else typer.echo

    def progress(step, record):
        values = ", ".join(_show(k, v) for k, v in record["values"].items())
        log(
            f"step {step:4d}  objective {record['objective']:.6g}  penalty "
            f"{record['penalty']:.3g}  max|mu| {record['spectral_radius']:.4f}  irregular "
            f"{record['irregular']}  |grad| {record['gradient_norm']:.3g}  [{values}]  "
            f"{record['seconds']:.2f} s"
        )

    constraints = () if max_axial_force is None else (axial_limit(max_axial_force),)
    try:
        result = run(
            space,
            jnp.asarray(band),
            start,
            measure=measure,
            robust=ROBUST_CHOICES[robust](),
            optimiser=optax.adam(learning_rate, eps=1e-3),
            steps=steps,
            margin=margin,
            screen_samples=screen,
            refine=refine,
            seed=seed,
            store=store,
            constraints=constraints,
            callback=progress,
            progress=not as_json,
            horizon=horizon,
            orbits=band_orbits,
            **numerics,
        )
    except IrregularMotionError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(1) from None
    record = result.as_dict()
    record["speeds"] = band
    record["measure"] = measure
    record["robust"] = robust
    record["orbits"] = orbits
    record["harmonics"] = None if band_orbits is None else band_orbits.harmonics
    record["bounds"] = {n: [lo, hi] for n, lo, hi in zip(names, lower, upper, strict=True)}
    record["simulate_overrides"] = _held_overrides(model, record["optimum"])
    if out is not None:
        out.write_text(json.dumps(record, indent=1))
    if plot is not None:
        from .._plot._design import design_figure

        design_figure(result).savefig(plot, dpi=130)
    if as_json:
        keys = (
            "initial",
            "optimum",
            "objective_initial",
            "objective_optimum",
            "steps",
            "status",
            "margin",
            "active_bounds",
            "screened",
            "robust",
            "attractors",
            "simulate_overrides",
        )
        typer.echo(json.dumps({k: record[k] for k in keys}))
        return
    typer.echo(f"\n{measure} over {len(band)} speeds {band[0]:.6g}-{band[-1]:.6g} rpm")
    typer.echo(f"{'variable':22s} {'initial':>14s} {'optimum':>14s} {'bounds':>24s}")
    for i, name in enumerate(names):
        typer.echo(
            f"{name:22s} {_show(name, float(result.initial[i])):>14s} "
            f"{_show(name, float(result.optimum[i])):>14s} "
            f"{_show(name, lower[i]) + ' - ' + _show(name, upper[i]):>24s}"
        )
    typer.echo(
        f"{'objective':22s} {float(result.objective_initial):14.6g} "
        f"{float(result.objective_optimum):14.6g}   reduction {result.reduction:.1%}"
    )
    m = record["margin"]
    typer.echo(
        f"{'max |mu| (<= ' + format(m['limit'], '.3g') + ')':22s} "
        f"{m['spectral_radius_initial']:14.4f} {m['spectral_radius_optimum']:14.4f}   "
        f"margin met: {m['met_initial']} -> {m['met_optimum']}"
    )
    if record["attractors"]:
        typer.echo("attractors found (RMS of the first signal, basin fraction; * from rest):")
        for row in record["attractors"]:
            start, best = (_attractor_list(row[k]) for k in ("initial", "optimum"))
            typer.echo(f"  {row['speed']:8.6g} rpm  start {start}  optimum {best}")
    irregular = [r["speed"] for r in record["speeds_initial"] if not r["stable_orbit"]]
    if irregular:
        typer.echo(
            "start without a stable orbit at "
            + ", ".join(f"{v:.6g}" for v in irregular)
            + " rpm (finite-horizon average used)"
        )
    if record["simulate_overrides"] is not None:
        typer.echo(
            "the optimum as the design holds it (its bodies' masses and inertias kept): "
            + " ".join(f"--set {o}" for o in record["simulate_overrides"])
        )
    bounds_text = ", ".join(f"{k} ({v})" for k, v in record["active_bounds"].items())
    typer.echo(f"active bounds: {bounds_text or 'none'}")
    for stage, seconds in record["stages"].items():
        typer.echo(f"{stage}: {seconds:.1f} s")
    typer.echo(f"status: {result.status}")
    for path in (out, plot):
        if path is not None:
            typer.echo(f"wrote {path}")
