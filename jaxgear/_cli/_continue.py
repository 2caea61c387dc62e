"""The `jaxgear continue` command (registered by `jaxgear._cli._app`): a branch of periodic
orbits of a pair or train in one parameter by pseudo-arclength continuation, with its
stability and bifurcation points. A leaf of the package.

`jaxgear continue PARAM START STOP --preset NAME --out FILE.nc [--plot FILE.png]
[--method shooting|harmonic-balance --harmonics H --stability hill|monodromy]
[--family PARAM2 V1,V2,...]
[--fold PARAM2 START2 STOP2]
[--flip PARAM2 START2 STOP2]`
"""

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
    write_replacing,
)
from ._sweep import _value


def continue_branch(
    parameter: Annotated[
        str, typer.Argument(help="Continued model parameter (speed, backlash, ...).")
    ],
    start: Annotated[str, typer.Argument(help="Start value (SI; speed in rpm; deg for angles).")],
    stop: Annotated[str, typer.Argument(help="Stop value.")],
    preset: PresetOption = None,
    config: ConfigOption = None,
    overrides: SetOption = None,
    speed: Annotated[float | None, typer.Option(help="Base speed, rpm (--set speed=).")] = None,
    n_periods: Annotated[
        int, typer.Option("--n-periods", min=1, help="Continue period-n orbits.")
    ] = 1,
    transient_periods: Annotated[
        int, typer.Option(min=0, help="Mesh periods simulated at START for the first guess.")
    ] = 300,
    step: Annotated[float, typer.Option(help="First arclength step (scaled).")] = 0.02,
    max_step: Annotated[float, typer.Option(help="Largest arclength step (scaled).")] = 0.3,
    max_points: Annotated[int, typer.Option(min=2, help="Most points on the branch.")] = 1000,
    state_scale: Annotated[
        float, typer.Option(help="State unit in the arclength (nondimensional, um).")
    ] = 1.0,
    samples: Annotated[int, typer.Option(min=0, help="Samples over each orbit.")] = 64,
    method: Annotated[
        str,
        typer.Option(
            help="How each orbit is solved for: shooting (the period map) or harmonic-balance "
            "(a Fourier series balanced by AFT; its stability by --stability)."
        ),
    ] = "shooting",
    harmonics: Annotated[
        int | None,
        typer.Option(
            help="Harmonics of the series (harmonic-balance; default 16).", show_default=False
        ),
    ] = None,
    aft_samples: Annotated[
        int | None,
        typer.Option(
            help="AFT time samples a period (harmonic-balance; default 4 (2 H + 1)).",
            show_default=False,
        ),
    ] = None,
    stability: Annotated[
        str | None,
        typer.Option(
            help="The series' Floquet multipliers (harmonic-balance): hill (the balance's "
            "Jacobian, the default) or monodromy (integrated along the series; faster).",
            show_default=False,
        ),
    ] = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="The netCDF dataset.")] = None,
    plot: Annotated[Path | None, typer.Option(help="Also write the branch figure.")] = None,
    fold: Annotated[
        tuple[str, str, str] | None,
        typer.Option(
            help="Follow every fold of the branch in a second parameter, from its base value "
            "to START2 and to STOP2: PARAM2 START2 STOP2 (figure: --plot's name + _folds).",
            show_default=False,
        ),
    ] = None,
    family: Annotated[
        tuple[str, str] | None,
        typer.Option(
            help="A family of branches, one for each value of a second parameter, followed "
            "side by side: PARAM2 V1,V2,... (one dataset over curve; one figure).",
            show_default=False,
        ),
    ] = None,
    flip: Annotated[
        tuple[str, str, str] | None,
        typer.Option(
            help="Follow every period doubling of the branch in a second parameter, as --fold "
            "does folds: PARAM2 START2 STOP2 (figure: --plot's name + _flips).",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Continue the periodic orbits of a gear pair or train in one parameter.

    Pseudo-arclength continuation of the period-n orbits of the mesh-period (section)
    map from START to STOP, through folds, with the Floquet multipliers of every orbit and
    the folds, period doublings and Neimark-Sacker points located. Writes the branch as
    netCDF (--out) and its figure (--plot): stable orbits solid, unstable dashed. --fold and
    --flip follow its folds and period doublings in a second parameter.
    """
    check_writable(out, "--out")
    check_writable(plot, "--plot", figure=True)
    a, b = _value("START", start), _value("STOP", stop)
    if a == b:
        raise ValueError(f"START and STOP must differ, got {start} and {stop}")
    for option, value in (
        ("--step", step),
        ("--max-step", max_step),
        ("--state-scale", state_scale),
    ):
        if not value > 0:
            raise ValueError(f"{option} {value!r}: must be > 0")
    if step > max_step:
        raise ValueError(f"--step {step!r}: larger than --max-step {max_step!r}")
    orbit_method = _orbit_method(method, harmonics, aft_samples, stability)
    if family is not None and (fold is not None or flip is not None):
        raise ValueError("--family: not with --fold or --flip (follow them on one branch)")
    if family is not None:
        values2 = [_value(f"--family {family[0]}", v) for v in family[1].split(",") if v.strip()]
        if not values2:
            raise ValueError(f"--family {family[0]}: give the values as V1,V2,...")
    import jax

    jax.config.update("jax_enable_x64", True)

    from .._sweep._continuation import ContinuationOptions, continue_response
    from .._sweep._sweeps import save_sweep

    model = load_model(preset, config, overrides, speed)
    second = None
    curve_options = [(o, v) for o, v in (("--fold", fold), ("--flip", flip)) if v is not None]
    if len(curve_options) == 2 and fold[0] != flip[0]:
        raise ValueError(
            f"--fold {fold[0]} and --flip {flip[0]}: follow both in the same second parameter"
        )
    ends2_of = {}
    for option, (name2, first2, last2) in curve_options:
        from .._sweep._continuation import ModelParameter, parameter_value
        from .._sweep._point import _check_values, parse_parameter

        ends2 = (_value(f"{option} START2", first2), _value(f"{option} STOP2", last2))
        base2 = parameter_value(model, name2)
        if not min(ends2) <= base2 <= max(ends2):
            raise ValueError(
                f"{option} {name2}: the branch is at {name2} = {base2:g}; START2 and STOP2 "
                "must bracket it"
            )
        _check_values(model, parse_parameter(model, name2), list(ends2))
        second = ModelParameter(name2)
        ends2_of["fold" if option == "--fold" else "period-doubling"] = ends2
    options = ContinuationOptions(
        step=step,
        max_step=max_step,
        min_step=min(1e-6, step),
        max_points=max_points,
        state_scale=state_scale,
        samples=samples,
    )
    if family is not None:
        _write_family(
            model,
            parameter,
            a,
            b,
            family[0],
            values2,
            out,
            plot,
            transient_periods=transient_periods,
            options=options,
            n_periods=n_periods,
            method=orbit_method,
        )
        return
    t0 = time.perf_counter()
    branch = continue_response(
        model,
        parameter,
        a,
        b,
        transient_periods=transient_periods,
        options=options,
        n_periods=n_periods,
        method=orbit_method,
    )
    elapsed = time.perf_counter() - t0
    unit = branch.parameter_unit
    stable = int(branch.stable.sum())
    typer.echo(
        f"{branch.parameter.shape[0]} orbits in {elapsed:.1f} s ({stable} stable), "
        f"{parameter} {float(branch.parameter.min()):.6g} to "
        f"{float(branch.parameter.max()):.6g} {unit}; ended: {branch.status}"
    )
    _echo_bifurcations(branch, parameter)
    ds = branch.to_dataset()
    for kind, ends2 in ends2_of.items():
        ds = _with_curves(ds, model, branch, second, base2, ends2, parameter, kind)
    if out is None:
        out = Path(f"continuation_{branch.parameter_name}.nc".replace("[", "_").replace("]", ""))
    write_replacing(out, lambda path: save_sweep(ds, path))
    typer.echo(f"wrote {out}")
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .._plot._continuation import plot_branch, plot_flip_curves, plot_fold_curves

        figures = [(plot, plot_branch)]
        if "fold_curve" in ds.dims:
            figures.append((plot.with_name(f"{plot.stem}_folds{plot.suffix}"), plot_fold_curves))
        if "flip_curve" in ds.dims:
            figures.append((plot.with_name(f"{plot.stem}_flips{plot.suffix}"), plot_flip_curves))
        for path, draw in figures:
            fig = draw(ds)
            fig.savefig(path, dpi=140)
            plt.close(fig)
            typer.echo(f"wrote {path}")


def _echo_bifurcations(branch, parameter: str) -> None:
    """A line for each located bifurcation of `branch`: its kind, parameter and largest
    multipliers."""
    from .._solve._periodic import describe_multipliers

    for label, value, mu in branch.bifurcations():
        typer.echo(
            f"  {label:16s} {parameter} = {value:.8g} {branch.parameter_unit}  "
            f"mu: {describe_multipliers(mu, 3)}"
        )


def _write_family(model, parameter, a, b, name2, values2, out, plot, **continuation):
    """`--family`: the branches of `continue_response_family`, a line each, written as one
    dataset (`CurveFamily.to_dataset`) and one figure of all of them."""
    from .._sweep._curve_family import continue_response_family
    from .._sweep._point import _check_values, parse_parameter
    from .._sweep._sweeps import save_sweep

    try:
        _check_values(model, parse_parameter(model, name2), values2)
    except ValueError as error:
        raise ValueError(f"--family {error}") from None
    t0 = time.perf_counter()
    curves = continue_response_family(model, parameter, a, b, name2, values2, **continuation)
    typer.echo(f"{len(values2)} branches in {time.perf_counter() - t0:.1f} s")
    for value, branch in zip(values2, curves.branches, strict=True):
        typer.echo(
            f"{name2} = {value:g}: {branch.parameter.shape[0]} orbits "
            f"({int(branch.stable.sum())} stable); ended: {branch.status}"
        )
        _echo_bifurcations(branch, parameter)
    if out is None:
        out = Path(f"continuation_{parameter}_family.nc".replace("[", "_").replace("]", ""))
    write_replacing(out, lambda path: save_sweep(curves.to_dataset(), path))
    typer.echo(f"wrote {out}")
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .._plot._continuation import plot_branch

        fig = plot_branch([branch.to_dataset() for branch in curves.branches])
        fig.axes[0].set_title(
            f"{name2} = " + ", ".join(f"{v:g}" for v in values2) + " (C0, C1, ...)"
        )
        fig.savefig(plot, dpi=140)
        plt.close(fig)
        typer.echo(f"wrote {plot}")


METHODS = ("shooting", "harmonic-balance")
STABILITIES = ("hill", "monodromy")


def _orbit_method(
    name: str,
    harmonics: int | None,
    samples: int | None,
    stability: str | None,
    *,
    flag: str = "--method",
    default_harmonics: int = 16,
):
    """The `AbstractOrbitMethod` that `flag` (`--method`), `--harmonics`, `--aft-samples`
    and `--stability` name; `default_harmonics` without `--harmonics`.

    **Raises:** `ValueError` naming the option at fault."""
    if name not in METHODS:
        raise ValueError(f"{flag} {name!r}: expected one of {', '.join(METHODS)}")
    if name == "shooting":
        for option, value in (
            ("--harmonics", harmonics),
            ("--aft-samples", samples),
            ("--stability", stability),
        ):
            if value is not None:
                raise ValueError(f"{option}: only with {flag} harmonic-balance")
        from .._sweep._orbit_method import Shooting

        return Shooting()
    from .._sweep._harmonic_balance import HarmonicBalance
    from .._sweep._series_stability import HillStability, MonodromyStability

    if stability is not None and stability not in STABILITIES:
        raise ValueError(f"--stability {stability!r}: expected one of {', '.join(STABILITIES)}")
    option = MonodromyStability() if stability == "monodromy" else HillStability()
    try:
        return HarmonicBalance(
            harmonics=default_harmonics if harmonics is None else harmonics,
            samples=samples,
            stability=option,
        )
    except ValueError as error:  # the field's message, named by its option
        field, _, why = str(error).partition(": ")
        option = {"harmonics": "--harmonics", "samples": "--aft-samples"}.get(field, field)
        raise ValueError(f"{option}: {why}") from None


def _with_curves(ds, model, branch, second, base2, ends2, parameter, kind):
    """`ds` with every fold (`kind` "fold") or period doubling ("period-doubling") of
    `branch` followed in the second parameter: variables `fold_curve_parameter`,
    `fold_curve_parameter2` over `fold_curve, fold_point` (`flip_curve_...` over `flip_curve,
    flip_point` for period doublings), NaN padded."""
    import numpy as np

    from .._sweep._continuation import (
        ContinuationOptions,
        continue_fold,
        continue_period_doubling,
    )
    from .._sweep._sweeps import _unit

    follow = continue_fold if kind == "fold" else continue_period_doubling
    prefix = "fold" if kind == "fold" else "flip"
    family = model.forced_family(parameter)
    options = ContinuationOptions(step=0.02, max_step=0.2, max_points=200)
    curves = []
    for k, (label, value, _) in enumerate(branch.bifurcations()):
        if label != kind:
            continue
        halves = [
            follow(family, second, branch, k, base2, end, options=options)
            for end in ends2
            if end != base2
        ]
        parts = [(np.asarray(h.parameter), np.asarray(h.parameter2)) for h in halves]
        if len(parts) == 2:  # from START2 through the base value to STOP2
            (p0, q0), (p1, q1) = parts
            p, q = np.concatenate([p0[::-1], p1[1:]]), np.concatenate([q0[::-1], q1[1:]])
        else:
            p, q = parts[0]
        curves.append((p, q))
        typer.echo(
            f"  {kind} at {value:.6g}: {second.name} {q.min():.6g} to {q.max():.6g}, "
            f"{parameter} {p.min():.8g} to {p.max():.8g} ({'; '.join(h.status for h in halves)})"
        )
    if not curves:
        typer.echo(f"  no {kind.replace('-', ' ')} on the branch to follow")
        return ds
    size = max(p.size for p, _ in curves)

    def pad(a):
        return np.concatenate([a, np.full(size - a.size, np.nan)])

    unit2 = _unit(model, second.name)
    dims = (f"{prefix}_curve", f"{prefix}_point")
    ds = ds.assign(
        {
            f"{prefix}_curve_parameter": (
                dims,
                np.stack([pad(p) for p, _ in curves]),
                {"units": branch.parameter_unit, "long_name": parameter},
            ),
            f"{prefix}_curve_parameter2": (
                dims,
                np.stack([pad(q) for _, q in curves]),
                {"units": unit2, "long_name": second.name},
            ),
        }
    )
    ds.attrs["parameter2"] = second.name
    return ds


continue_branch.__name__ = "continue"  # the command's name (`continue` is a keyword)
