"""Benchmark and check: the period-1 orbits of the zhang2025 pair over a speed range by
continuation against the brute-force sweeps of the same speeds.

    python benchmarks/bench_continuation.py            # 8,000-11,000 rpm, 121 speeds
    python benchmarks/bench_continuation.py --quick    # 8,000-8,800 rpm, 33 speeds
    python benchmarks/bench_continuation.py --smoothing  # the dead zone's width only
    python benchmarks/bench_continuation.py --fold       # the folds in backlash only
    python benchmarks/bench_continuation.py --figure docs/img/continuation_speed.png

It times (wall clock, compilation included, on this machine's cores):

1. the continuation: the branch from the attractor at the first speed, and from each
   `--seed` speed (the attractor there, continued down and up: a branch the first does
   not reach), then `orbits_at` for every speed of the sweep;
2. the brute-force sweep of the same speeds (independent points, the preset's 400 + 200
   mesh periods, 50 periods of Lyapunov exponent), as `jaxgear sweep` runs it;
3. the up and down continuation sweeps, one chain each (`--chains 1`), so that each
   direction follows its attractor without restarts.

It checks every period-1 point of the sweeps against the stable orbits found at that
speed (largest difference of the five displacements of the final state, m), lists the
folds, and the speeds where the up and down sweeps settle on different attractors. The
last line is machine-readable:
RESULT speeds=N continuation_s=... sweep_s=... speedup=... max_difference_m=...

`--smoothing` instead follows the orbit at 9,000 rpm with contact loss (the large-amplitude
branch) in the smoothed dead zone's width from the preset's 0.1 um down to 6.25 nm, and
prints its multipliers and state at each halving: what the smoothing does to them.
`--fold` follows each fold of the branch over 8,000-9,200 rpm in the backlash, from the
preset's 10 um down to 5 um and up to 15 um (`continue_fold`).
"""

import argparse

import numpy as np
from _bench_setup import preset_pair, timed as _timed  # before JAX starts: XLA flags, x64

import jaxgear as jg


def smoothing(cfg) -> None:
    """The orbit at 9,000 rpm, continued in the smoothing width."""
    import equinox as eqx
    import jax.numpy as jnp

    model = jg.dynamics_from_config(cfg)
    model = eqx.tree_at(lambda m: m.speed, model, jnp.asarray(9000.0))
    widths = 1e-7 / 2.0 ** np.arange(5)
    options = jg.ContinuationOptions(max_step=0.3, max_points=400)
    branch, _ = _timed(
        "branch in smoothing_width 1e-7 -> 6.25e-9 m at 9000 rpm",
        lambda: jg.continue_response(
            model, "smoothing_width", widths[0], widths[-1], options=options
        ),
    )
    print(
        f"  {branch.parameter.shape[0]} orbits, ended: {branch.status}, "
        f"bifurcations: {[(b[0], f'{b[1]:.3e}') for b in branch.bifurcations()]}"
    )
    at = jg.orbits_at(jg.ModelFamily(model, "smoothing_width"), branch, widths)
    dte = np.asarray(branch.outputs["dte"])
    print(
        f"  DTE p-p along the branch {1e6 * (dte.max(1) - dte.min(1)).min():.4f} to "
        f"{1e6 * (dte.max(1) - dte.min(1)).max():.4f} um"
    )
    previous = None
    for w, state, mu in zip(
        np.asarray(at.value), np.asarray(at.state), np.asarray(at.multipliers), strict=True
    ):
        change = (
            ""
            if previous is None
            else (
                f"  state change {np.max(np.abs(state[:5] - previous[0][:5])):.2e} m, "
                f"|mu_1| change {abs(abs(mu[0]) - abs(previous[1][0])):.2e}"
            )
        )
        print(
            f"  width {w:.3e} m: |mu| {np.abs(mu[:4]).round(5)} arg(mu_1) "
            f"{np.degrees(np.angle(mu[0])):.2f} deg{change}"
        )
        previous = (state, mu)


def fold_curves(cfg) -> None:
    """The folds of the branch over 8,000-9,200 rpm followed in the backlash."""
    import equinox as eqx

    from jaxgear._sweep._point import parse_parameter

    model = jg.dynamics_from_config(cfg)
    options = jg.ContinuationOptions(max_step=0.3, max_points=2000, samples=0)
    branch, _ = _timed(
        "branch 8000 -> 9200 rpm",
        lambda: jg.continue_response(model, "speed", 8000.0, 9200.0, options=options),
    )
    family = jg.ModelFamily(model, "speed")
    backlash = parse_parameter(model, "backlash")

    def second(family, value):
        return eqx.tree_at(lambda f: f.base, family, backlash.set(family.base, value))

    folds = [k for k, (label, _, _) in enumerate(branch.bifurcations()) if label == "fold"]
    curve_options = jg.ContinuationOptions(step=0.02, max_step=0.2, max_points=80)
    for k in folds:
        start = float(branch.bifurcation_parameter[k])
        for stop2 in (5e-6, 1.5e-5):
            curve, _ = _timed(
                f"fold at {start:.3f} rpm followed in backlash 10 -> {stop2 * 1e6:g} um",
                lambda k=k, stop2=stop2: jg.continue_fold(
                    family, second, branch, k, 1e-5, stop2, options=curve_options
                ),
            )
            p, b = np.asarray(curve.parameter), np.asarray(curve.parameter2)
            order = np.argsort(b)
            worst = np.max(np.min(np.abs(np.asarray(curve.multipliers) - 1), 1))
            values = ", ".join(
                f"{q * 1e6:g} um: {np.interp(q, b[order], p[order]):.3f}"
                for q in (5e-6, 6e-6, 7e-6, 7.5e-6, 8e-6, 1e-5, 1.25e-5, 1.5e-5)
                if b.min() <= q <= b.max()
            )
            print(
                f"  {curve.status}, {p.size} points, max |mu - 1| {worst:.1e}; fold speed "
                f"(rpm) at backlash {values}"
            )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seed", type=float, action="append", help="extra start speeds, rpm")
    parser.add_argument("--max-step", type=float, default=0.3)
    parser.add_argument("--smoothing", action="store_true")
    parser.add_argument("--figure", help="write the branches' figure here (PNG)")
    parser.add_argument("--fold", action="store_true", help="only the fold curves in backlash")
    args = parser.parse_args(argv)
    if args.smoothing:
        smoothing(jg.load_config("zhang2025_v0"))
        return
    if args.fold:
        fold_curves(jg.load_config("zhang2025_v0"))
        return
    lo, hi, n = (8000.0, 8800.0, 33) if args.quick else (8000.0, 11000.0, 121)
    seeds = args.seed if args.seed is not None else ([] if args.quick else [9500.0])
    speeds = np.linspace(lo, hi, n)
    cfg = jg.load_config("zhang2025_v0")
    model = jg.dynamics_from_config(cfg)
    options = jg.ContinuationOptions(max_step=args.max_step, max_points=2000)
    family = jg.ModelFamily(model, "speed")

    # 1. Continuation.
    branches, t_branches, branch_times = [], 0.0, []
    runs = [(lo, hi)] + [(s, e) for s in seeds for e in (lo, hi)]
    for a, b in runs:
        branch, t = _timed(
            f"branch {a:.0f} -> {b:.0f} rpm",
            lambda a=a, b=b: jg.continue_response(model, "speed", a, b, options=options),
        )
        print(
            f"  {branch.parameter.shape[0]} orbits ({int(branch.stable.sum())} stable), "
            f"ended: {branch.status}"
        )
        branches.append(branch)
        branch_times.append(t)
        t_branches += t
    crossings, t_at = _timed(
        f"orbits_at {n} speeds",
        lambda: [jg.orbits_at(family, br, speeds) for br in branches],
    )
    t_continuation = t_branches + t_at
    stable_at = {k: [] for k in range(n)}
    for c in crossings:
        for k, state, ok in zip(
            np.asarray(c.value_index), np.asarray(c.state), np.asarray(c.stable), strict=True
        ):
            if ok:
                stable_at[int(k)].append(state)
    n_orbits = sum(len(v) for v in stable_at.values())
    print(
        f"  {n_orbits} stable period-1 orbits at {sum(1 for v in stable_at.values() if v)} "
        f"of {n} speeds"
    )

    _, t_branch_warm = _timed(
        f"branch {lo:.0f} -> {hi:.0f} rpm again (compiled)",
        lambda: jg.continue_response(model, "speed", lo, hi, options=options),
    )
    _, t_at_warm = _timed(
        f"orbits_at {n} speeds again (compiled)",
        lambda: [jg.orbits_at(family, br, speeds) for br in branches],
    )

    # 2 and 3. Brute force.
    _, _, sweep_kw = preset_pair("zhang2025_v0")
    independent, t_sweep = _timed(
        f"sweep, {n} independent points",
        lambda: jg.sweep(model, "speed", speeds, **sweep_kw),
    )
    _, t_sweep_warm = _timed(
        f"sweep, {n} independent points again (compiled)",
        lambda: jg.sweep(model, "speed", speeds, **sweep_kw),
    )
    updown, t_updown = _timed(
        f"sweep, up and down continuation, one chain each ({2 * n} points)",
        lambda: jg.sweep(
            model, "speed", speeds, mode="continuation", direction="both", chains=1, **sweep_kw
        ),
    )

    # Checks.
    worst = 0.0
    for label, motion, period, final in [
        (
            "independent",
            independent["motion"].values,
            independent["period"].values,
            independent["final_state"].values,
        ),
        *[
            (
                f"continuation {d}",
                updown["motion"].values[i],
                updown["period"].values[i],
                updown["final_state"].values[i],
            )
            for i, d in enumerate(updown["direction"].values)
        ],
    ]:
        periodic = np.flatnonzero((motion == 1) & (period == 1))
        missing, differences = [], []
        for k in periodic:
            if not stable_at[k]:
                missing.append(speeds[k])
                continue
            d = min(float(np.max(np.abs(s[:5] - final[k, :5]))) for s in stable_at[k])
            differences.append(d)
            if d > 1e-9:
                missing.append(speeds[k])
        top = max(differences, default=float("nan"))
        worst = max(worst, top)
        print(
            f"{label}: {periodic.size} period-1 points, {len(differences)} on a stable "
            f"orbit of the continuation, largest difference {top:.2e} m; not matched "
            f"to 1e-9 m: {', '.join(f'{v:.0f}' for v in missing) or 'none'}"
        )
    # Hysteresis: speeds where both directions settle on period-1 orbits, different ones.
    motion, period = updown["motion"].values, updown["period"].values
    final = updown["final_state"].values[..., :5]
    both = np.all((motion == 1) & (period == 1), 0)
    apart = both & (np.max(np.abs(final[0] - final[1]), -1) > 1e-8)
    windows, run = [], []
    for k in range(n):
        if apart[k]:
            run.append(speeds[k])
        elif run:
            windows.append((run[0], run[-1]))
            run = []
    if run:
        windows.append((run[0], run[-1]))
    print(
        "up and down sweeps on different period-1 orbits at: "
        + (", ".join(f"{a:.0f}-{b:.0f} rpm" for a, b in windows) or "none")
    )
    for br in branches:
        for label, value, mu in br.bifurcations():
            print(f"  {label:16s} {value:10.3f} rpm  |mu| {np.abs(mu[:2]).round(4)}")
    warm = t_branch_warm + (t_branches - branch_times[0]) + t_at_warm
    print(
        f"compiled: continuation about {warm:.1f} s (the first branch rerun, the others "
        f"as timed, orbits_at rerun) against the sweep {t_sweep_warm:.1f} s: "
        f"{t_sweep_warm / warm:.2f}x"
    )
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        from jaxgear._plot._continuation import plot_branch

        plot_branch([br.to_dataset() for br in branches]).savefig(args.figure, dpi=110)
        print(f"wrote {args.figure}")
    speedup = t_sweep / t_continuation
    print(
        f"continuation {t_continuation:.1f} s (branches {t_branches:.1f} s, orbits_at "
        f"{t_at:.1f} s) against the independent sweep {t_sweep:.1f} s: {speedup:.2f}x"
    )
    print(
        f"RESULT speeds={n} continuation_s={t_continuation:.1f} sweep_s={t_sweep:.1f} "
        f"updown_s={t_updown:.1f} speedup={speedup:.2f} max_difference_m={worst:.2e}"
    )


if __name__ == "__main__":
    main()
