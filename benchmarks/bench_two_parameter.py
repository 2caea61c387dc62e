"""Check: two-parameter curves of the zhang2025 pair (zhang2025_v0) against the brute-force
speed x backlash map.

    python benchmarks/bench_two_parameter.py                   # both regions
    python benchmarks/bench_two_parameter.py --region lower    # or --region upper
    python benchmarks/bench_two_parameter.py --figure docs/img/two_parameter_map.png

The large-amplitude period-1 orbit (DTE peak to peak about 27 um at 10 um backlash, contact
lost on both flanks) is stable at 10 um between its lower fold (8,493.4 rpm) and its period
doubling (9,132.4 rpm). Its bifurcations move with the backlash once it meets the back
flank (below about 7.3 um; at 7.5 um it has two more flips, near 8,590 and 8,664 rpm). The
script

1. continues the period-1 orbits over 8,000-9,200 rpm at the preset's 10 um
   (`continue_response`) and over 8,600-8,400 rpm at 7.5 um from the large orbit, and follows
   in the backlash the large orbit's lower fold (`continue_fold`), its flip at 9,132 rpm and
   the lower flip at 7.5 um (`continue_period_doubling`, both ways);
2. computes the brute-force map at each backlash row of two speed x backlash grids: a
   continuation sweep along the speed (`jaxgear.sweep(..., mode="continuation",
   chains=1)`, the preset's 400 transient and 200 kept periods), down from 8,750 rpm
   ("lower") or up from 9,040 rpm ("upper"), started on the large orbit (its state at 10 um
   moved with the static equilibrium to the row's backlash: exact while the orbit does not
   touch the back flank), so that each row follows that attractor;
3. classes every point as small period-1 (DTE peak to peak below 15 um), large period-1 or
   not period-1, takes the map's boundaries in each row (the cells between neighbouring
   speeds of different classes), and for every crossing of a curve with the row gives its
   offset from the nearest boundary cell in cells (0: inside one), and counts the
   boundaries that no curve crosses within one cell.

The last line is machine-readable:
RESULT crossings=N in_cell=K within_one_cell=J boundaries=B unexplained_boundaries=U ...
"""

import argparse
import os
import time

from jaxgear._cli._options import cpu_xla_flags  # importing jaxgear starts no JAX backend


os.environ["XLA_FLAGS"] = cpu_xla_flags(os.environ.get("XLA_FLAGS", ""))

import jax


jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxgear as jg  # noqa: E402
from _bench_setup import sweep_options  # noqa: E402


BASE = 1e-5  # the preset's backlash, m
LARGE = 15e-6  # DTE peak to peak above which a point is on the large orbit's side, m
CLASSES = ("small period-1", "large period-1", "not period-1")
REGIONS = {
    # speeds (rpm), backlash rows (m), the sweep's direction along the speed
    "lower": (np.arange(8450.0, 8750.0 + 1, 10.0), np.arange(5.5e-6, 8.01e-6, 0.5e-6), "down"),
    "upper": (np.arange(9040.0, 9400.0 + 1, 20.0), np.arange(7.5e-6, 8.51e-6, 0.25e-6), "up"),
}


def _timed(label, fn):
    t0 = time.perf_counter()
    out = fn()
    elapsed = time.perf_counter() - t0
    print(f"{label}: {elapsed:.1f} s", flush=True)
    return out, elapsed


def _crossings(curve, backlash):
    """Every speed where the curve (a polyline through its points) has `backlash`."""
    p, b = np.asarray(curve.parameter), np.asarray(curve.parameter2)
    out = []
    for i in range(b.size - 1):
        lo, hi = sorted((b[i], b[i + 1]))
        if lo <= backlash <= hi and hi > lo:
            w = (backlash - b[i]) / (b[i + 1] - b[i])
            out.append(float(p[i] + w * (p[i + 1] - p[i])))
    return sorted(set(np.round(out, 6)))


def _large_orbit_at(family, branch, speed, segments):
    """The state of the orbit of `branch` at `speed` on the segments `segments` (lo, hi)."""
    at = jg.orbits_at(family, branch, [speed])
    segment = np.asarray(at.segment)
    pick = np.flatnonzero((segment >= segments[0]) & (segment <= segments[1]))
    if pick.size != 1:
        raise RuntimeError(f"not one orbit on segments {segments} at {speed} rpm: {segment}")
    return np.asarray(at.state[pick[0]])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--region", choices=["lower", "upper", "both"], default="both")
    parser.add_argument("--figure", help="write the map and the curves here (PNG)")
    args = parser.parse_args(argv)
    regions = ["lower", "upper"] if args.region == "both" else [args.region]
    cfg = jg.load_config("zhang2025_v0")
    model = jg.dynamics_from_config(cfg)
    family = jg.ModelFamily(model, "speed")
    second = jg.ModelParameter("backlash")

    def at_backlash(b):
        return second(family, jnp.asarray(b)).base

    def shifted(y, b):  # a state at BASE moved with the static equilibrium to backlash b
        return (
            y
            + np.asarray(at_backlash(b).static_equilibrium())
            - np.asarray(model.static_equilibrium())
        )

    options = jg.ContinuationOptions(max_step=0.3, max_points=2000, samples=0)
    curve_options = jg.ContinuationOptions(step=0.02, max_step=0.2, max_points=200)
    t_curves = 0.0
    branch, t = _timed(
        "branch 8000 -> 9200 rpm at 10 um",
        lambda: jg.continue_response(model, "speed", 8000.0, 9200.0, options=options),
    )
    t_curves += t
    found = branch.bifurcations()
    # The large orbit: from its lower fold (the lowest fold) to the flip that follows it.
    fold = min(
        (k for k, (label, _, _) in enumerate(found) if label == "fold"), key=lambda k: found[k][1]
    )
    flip = next(k for k in range(fold + 1, len(found)) if found[k][0] == "period-doubling")
    large = tuple(int(branch.bifurcation_index[k]) for k in (fold, flip))
    print(f"  large orbit at 10 um: fold {found[fold][1]:.3f} rpm, flip {found[flip][1]:.3f} rpm")
    curves = {region: [] for region in regions}

    def follow(label, fn, *a):
        curve, t = _timed(label, lambda: fn(*a, options=curve_options))
        critical = 1.0 if curve.kind == "fold" else -1.0
        worst = np.max(np.min(np.abs(np.asarray(curve.multipliers) - critical), 1))
        p, b = np.asarray(curve.parameter), 1e6 * np.asarray(curve.parameter2)
        print(
            f"  {curve.status}, {p.size} points, max |mu - ({critical:+g})| {worst:.1e}; "
            f"backlash {b.min():.3f}-{b.max():.3f} um, speed {p.min():.3f}-{p.max():.3f} rpm "
            f"(last point {p[-1]:.3f} rpm at {b[-1]:.3f} um)"
        )
        return curve, t

    if "lower" in regions:
        c, t = follow(
            f"fold at {found[fold][1]:.3f} rpm in backlash 10 -> 5.25 um",
            jg.continue_fold,
            family,
            second,
            branch,
            fold,
            BASE,
            5.25e-6,
        )
        curves["lower"].append(c)
        t_curves += t
        # At 7.5 um the large orbit has a flip below 8,600 rpm that it has not at 10 um:
        # find it on the branch at 7.5 um (from the large orbit at 8,600 rpm, down).
        b75 = 7.5e-6
        y = shifted(_large_orbit_at(family, branch, 8600.0, large), b75)
        branch75, t = _timed(
            "branch 8600 -> 8400 rpm at 7.5 um",
            lambda: jg.continue_response(
                at_backlash(b75), "speed", 8600.0, 8400.0, y, options=options
            ),
        )
        t_curves += t
        found75 = branch75.bifurcations()
        print("  " + ", ".join(f"{label} {p:.3f} rpm" for label, p, _ in found75))
        k75 = next(k for k, b in enumerate(found75) if b[0] == "period-doubling")
        family75 = jg.ModelFamily(at_backlash(b75), "speed")
        for stop2 in (5.25e-6, 8.25e-6):
            c, t = follow(
                f"flip at {found75[k75][1]:.3f} rpm (7.5 um) in backlash 7.5 -> {stop2 * 1e6:g} um",
                jg.continue_period_doubling,
                family75,
                second,
                branch75,
                k75,
                b75,
                stop2,
            )
            curves["lower"].append(c)
            t_curves += t
    if "upper" in regions:
        c, t = follow(
            f"flip at {found[flip][1]:.3f} rpm in backlash 10 -> 7.25 um",
            jg.continue_period_doubling,
            family,
            second,
            branch,
            flip,
            BASE,
            7.25e-6,
        )
        curves["upper"].append(c)
        t_curves += t
        # Below 8 um the flip leaves the orbit the sweeps follow: the branch at 7.5 um from
        # the large orbit at 8,600 rpm, up.
        b75 = 7.5e-6
        y = shifted(_large_orbit_at(family, branch, 8600.0, large), b75)
        up75, t = _timed(
            "branch 8600 -> 9400 rpm at 7.5 um",
            lambda: jg.continue_response(
                at_backlash(b75), "speed", 8600.0, 9400.0, y, options=options
            ),
        )
        t_curves += t
        p75, stable75 = np.asarray(up75.parameter), np.asarray(up75.stable)
        above = p75 > 8700.0
        print(
            f"  {up75.status}; "
            + ", ".join(f"{label} {p:.3f} rpm" for label, p, _ in up75.bifurcations())
            + f"; stable at all its {int(above.sum())} orbits above 8,700 rpm: "
            f"{bool(stable75[above].all())}, speeds {p75[above].min():.1f}-"
            f"{p75[above].max():.1f} rpm"
        )

    sweep_kw = dict(
        outputs=["y1"],
        lyapunov_periods=int(cfg.get("lyapunov_periods", 50)),
        **sweep_options(cfg),
    )
    maps, t_map = {}, 0.0
    totals = {"crossings": 0, "in_cell": 0, "within_one": 0, "unexplained": 0, "boundaries": 0}
    for region in regions:
        speeds, rows, direction = REGIONS[region]
        first = speeds[-1] if direction == "down" else speeds[0]
        y_large = _large_orbit_at(family, branch, first, large)
        classes = np.zeros((rows.size, speeds.size), int)
        step = float(speeds[1] - speeds[0])
        print(
            f"{region}: speeds {speeds[0]:.0f}-{speeds[-1]:.0f} step {step:g} rpm, sweep "
            f"{direction} from the large orbit; per row the map's boundaries (cells) and the "
            "curves' crossings (offset in cells, 0 inside a boundary cell)"
        )
        for i, b in enumerate(rows):
            # A chain through the speeds in the order given: descending for "down" (the
            # sweep's own direction="down" alone fails in its assembly at this version).
            order = slice(None, None, -1) if direction == "down" else slice(None)
            ds, t = _timed(
                f"  row {b * 1e6:g} um ({speeds.size} speeds)",
                lambda b=b, order=order, speeds=speeds, y_large=y_large: jg.sweep(
                    at_backlash(b),
                    "speed",
                    speeds[order],
                    mode="continuation",
                    direction="up",
                    chains=1,
                    y0=shifted(y_large, b),
                    **sweep_kw,
                ).isel(direction=0, speed=order),
            )
            t_map += t
            periodic = (ds["motion"].values == 1) & (ds["period"].values == 1)
            dte = ds["dte_peak_to_peak"].values
            big = dte > LARGE
            classes[i] = np.where(periodic, np.where(big, 1, 0), 2)
            cells = [
                (speeds[j], speeds[j + 1], classes[i, j], classes[i, j + 1])
                for j in range(speeds.size - 1)
                if classes[i, j] != classes[i, j + 1]
            ]
            crossings = [
                (c.kind, s)
                for c in curves[region]
                for s in _crossings(c, b)
                if speeds[0] <= s <= speeds[-1]
            ]
            crossings = sorted(set(crossings), key=lambda x: x[1])
            marks = []
            for kind, s in crossings:
                offsets = [
                    0.0 if lo <= s <= hi else min(abs(s - lo), abs(s - hi)) / step
                    for lo, hi, _, _ in cells
                ]
                offset = min(offsets, default=float("inf"))
                totals["crossings"] += 1
                totals["in_cell"] += int(offset == 0)
                totals["within_one"] += int(offset <= 1)
                marks.append(f"{kind} {s:.2f} ({offset:.2f})")
            for lo, hi, _, _ in cells:
                totals["boundaries"] += 1
                near = [s for _, s in crossings if lo - step <= s <= hi + step]
                totals["unexplained"] += int(not near)
            print(
                f"    {b * 1e6:5.2f} um: map "
                + (
                    "; ".join(
                        f"{lo:.0f}-{hi:.0f} {CLASSES[a]} | {CLASSES[c]}" for lo, hi, a, c in cells
                    )
                    or f"no boundary (all {CLASSES[classes[i, 0]]})"
                )
                + "  curves: "
                + ("; ".join(marks) or "none")
                + (
                    f"  (large period-1 DTE p-p {1e6 * dte[classes[i] == 1].min():.1f}-"
                    f"{1e6 * dte[classes[i] == 1].max():.1f} um)"
                    if np.any(classes[i] == 1)
                    else ""
                ),
                flush=True,
            )
        maps[region] = (speeds, rows, classes)

    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, len(regions), figsize=(6 * len(regions), 4.6), squeeze=False)
        cmap = matplotlib.colors.ListedColormap(["#b8d4ea", "#f4c78e", "0.75"])
        for ax, region in zip(axes[0], regions, strict=True):
            speeds, rows, classes = maps[region]
            step, db = speeds[1] - speeds[0], rows[1] - rows[0]
            ax.pcolormesh(
                np.append(speeds - step / 2, speeds[-1] + step / 2),
                1e6 * np.append(rows - db / 2, rows[-1] + db / 2),
                classes,
                cmap=cmap,
                vmin=-0.5,
                vmax=2.5,
            )
            for c in curves[region]:
                style = "k-" if c.kind == "fold" else "k--"
                ax.plot(np.asarray(c.parameter), 1e6 * np.asarray(c.parameter2), style, lw=1.5)
            ax.plot([], [], "k-", label="fold curve")
            ax.plot([], [], "k--", label="period-doubling curve")
            ax.set_xlim(speeds[0] - step / 2, speeds[-1] + step / 2)
            ax.set_ylim(1e6 * (rows[0] - db / 2), 1e6 * (rows[-1] + db / 2))
            ax.set_xlabel("speed (rpm)")
            ax.set_ylabel("backlash (um)")
            ax.set_title(
                f"sweep {REGIONS[region][2]} on the large orbit: orange large period-1,\n"
                "blue small period-1, grey not period-1",
                fontsize=9,
            )
            ax.legend(loc="lower right", fontsize=8)
        fig.tight_layout()
        fig.savefig(args.figure, dpi=120)
        print(f"wrote {args.figure}")
    print(
        f"RESULT crossings={totals['crossings']} in_cell={totals['in_cell']} "
        f"within_one_cell={totals['within_one']} boundaries={totals['boundaries']} "
        f"unexplained_boundaries={totals['unexplained']} map_s={t_map:.1f} "
        f"curves_s={t_curves:.1f}"
    )


if __name__ == "__main__":
    main()
