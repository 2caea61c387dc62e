"""Benchmark and check: the hybrid diagram (`jaxgear.hybrid_diagram`: brute force on every
`--every`-th speed and where the motion is irregular, batched shooting on the period-1
stretches) against the brute-force sweep of the same speeds.

    python benchmarks/bench_hybrid.py            # zhang2025_v0, 8,000-11,000 rpm, 301 speeds
    python benchmarks/bench_hybrid.py --quick    # 8,000-8,400 rpm, 41 speeds
    python benchmarks/bench_hybrid.py --range 3000 16000 --points 521   # the issue's range
    python benchmarks/bench_hybrid.py --quick --branches   # also time the branches

Both are timed twice in one process (wall clock): first with compilation (each compiles its
own chunk shape; the hybrid also its shooting batch), then compiled. At every shot point it
compares the orbit with the brute-force point: where the sweep is period-1 too, the largest
difference of the Poincare samples of y1, of the five displacements of the final state (m)
and of `dte_rms` (m); elsewhere, or where the states differ by more than 1e-6 m, the sweep
settled on another attractor than the one continued from the coarse neighbour (a window
where attractors coexist). It also counts the points where both diagrams are periodic
and their labels (motion class and period) differ. `--branches` then runs the hybrid twice
more with `branches=True` (its sweep and shooting compiled; the continuation compiling,
then compiled) and reports the branches' cost, orbits and bifurcations. The last line is
machine-readable:
RESULT speeds=N brute_s=... hybrid_s=... speedup=... brute_warm_s=... hybrid_warm_s=...
speedup_warm=... shooting=... brute_force=... max_difference_m=... other_attractor=...
label_differences=... (and with --branches: branches_s=... branches_warm_s=... branch_orbits=...
bifurcations=...)
"""

import argparse
import os

import jax
import numpy as np
from _bench_setup import preset_pair, timed as _timed  # before JAX starts: XLA flags, x64

import jaxgear as jg


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--points", type=int, default=None)
    parser.add_argument("--every", type=int, default=5)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--chunk-size", type=int, default=None)
    parser.add_argument("--preset", default="zhang2025_v0")
    parser.add_argument("--range", nargs=2, type=float, metavar=("START", "STOP"))
    parser.add_argument("--branches", action="store_true")
    parser.add_argument(
        "--out", help="also write the diagram (with --branches, the one with branches) here"
    )
    args = parser.parse_args(argv)
    lo, hi, n = (8000.0, 8400.0, 41) if args.quick else (8000.0, 11000.0, 301)
    if args.range:
        lo, hi = args.range
    n = args.points or n
    speeds = np.linspace(lo, hi, n)
    _, model, kw = preset_pair(args.preset)
    print(
        f"{args.preset}, {lo:.0f}-{hi:.0f} rpm, {n} speeds, every {args.every}-th brute force "
        f"first, shooting batches of {args.batch}; {len(jax.devices())} devices, load "
        f"{os.getloadavg()[0]:.1f}",
        flush=True,
    )

    def hybrid(**more):
        return jg.hybrid_diagram(
            model,
            "speed",
            speeds,
            every=args.every,
            batch=args.batch,
            chunk_size=args.chunk_size,
            **kw,
            **more,
        )

    def phases(ds):
        return ", ".join(
            f"{k[len('seconds_') :]} {v:.1f} s"
            for k, v in ds.attrs.items()
            if k.startswith("seconds_")
        )

    h, t_hybrid = _timed("hybrid (compiling)", hybrid)
    print(f"  {phases(h)}")
    b, t_brute = _timed("brute force (compiling)", lambda: jg.sweep(model, "speed", speeds, **kw))
    h2, t_hybrid_warm = _timed("hybrid again (compiled)", hybrid)
    print(f"  {phases(h2)}")
    _, t_brute_warm = _timed(
        "brute force again (compiled)", lambda: jg.sweep(model, "speed", speeds, **kw)
    )

    method = h["method"].values
    shot = method == 1
    p1 = (b["motion"].values == 1) & (b["period"].values == 1)
    y_h, y_b = h["final_state"].values[:, :5], b["final_state"].values[:, :5]
    state_difference = np.max(np.abs(y_h - y_b), 1)
    same = shot & p1 & (state_difference <= 1e-6)
    other = shot & ~same
    worst = {
        "poincare_y1": np.abs(h["poincare_y1"].values - b["poincare_y1"].values).max(1),
        "displacements": state_difference,
        "dte_rms": np.abs(h["dte_rms"].values - b["dte_rms"].values),
    }
    max_difference = max(float(np.max(v[same], initial=0.0)) for v in worst.values())
    for key, v in worst.items():
        print(
            f"  shot and brute-force period-1 points: largest {key} difference "
            f"{np.max(v[same], initial=0.0):.2e} m"
        )
    brute_rest = ~shot
    same_rest = np.all(
        [
            np.array_equal(h[k].values[brute_rest], b[k].values[brute_rest], equal_nan=True)
            for k in ("motion", "period")
        ]
    )
    print(
        f"  {int(shot.sum())} points shot ({int(same.sum())} on the sweep's orbit, "
        f"{int(other.sum())} on another attractor: "
        f"{', '.join(f'{v:.0f}' for v in speeds[other]) or 'none'}), "
        f"{int((~shot).sum())} brute force (motion and period as the sweep's: {same_rest}); "
        f"the sweep has {int(p1.sum())} period-1 points, "
        f"{int((p1 & ~shot).sum())} of them brute force in the hybrid"
    )
    steps = h["newton_steps"].values[shot]
    print(f"  Newton: Jacobian evaluations {np.bincount(steps).tolist()} (count by number)")
    periodic = (h["motion"].values == 1) & (b["motion"].values == 1)
    relabelled = periodic & (h["period"].values != b["period"].values)
    print(
        f"  {int(periodic.sum())} points periodic in both; their periods differ at "
        f"{int(relabelled.sum())} ({', '.join(f'{v:.0f}' for v in speeds[relabelled]) or 'none'})"
        f"; motion classes differ at {int((h['motion'].values != b['motion'].values).sum())} "
        "points in all"
    )
    speedup, speedup_warm = t_brute / t_hybrid, t_brute_warm / t_hybrid_warm
    extra = ""
    if args.branches:
        from jaxgear._sweep._continuation import BIFURCATION_LABELS

        hb, t_branches = _timed(
            "hybrid with branches (continuation compiling)", lambda: hybrid(branches=True)
        )
        print(f"  {phases(hb)}")
        hb2, _ = _timed("hybrid with branches again (compiled)", lambda: hybrid(branches=True))
        print(f"  {phases(hb2)}")
        for k in range(hb.sizes["branch"]):
            rows = hb["branch_id"].values == k
            print(
                f"  branch {k}: {hb['branch_start'].values[k]:.1f} -> "
                f"{hb['branch_stop'].values[k]:.1f} rpm, {int(rows.sum())} orbits "
                f"({int(hb['branch_stable'].values[rows].sum())} stable), "
                f"{hb['branch_status'].values[k]}"
            )
        kinds = hb["bifurcation_kind"].values
        located = sorted(
            zip(hb["bifurcation_parameter"].values, kinds, strict=True), key=lambda t: t[0]
        )
        print(
            "  bifurcations: " + ", ".join(f"{BIFURCATION_LABELS[k]} {p:.2f}" for p, k in located)
        )
        extra = (
            f" branches_s={float(hb.attrs['seconds_branches']):.1f} "
            f"branches_warm_s={float(hb2.attrs['seconds_branches']):.1f} "
            f"branch_orbits={hb.sizes['branch_point']} bifurcations={kinds.size}"
        )
        h = hb
    if args.out:
        jg.save_sweep(h, args.out)
        print(f"wrote {args.out}")
    print(
        f"RESULT speeds={n} brute_s={t_brute:.1f} hybrid_s={t_hybrid:.1f} "
        f"speedup={speedup:.2f} brute_warm_s={t_brute_warm:.1f} "
        f"hybrid_warm_s={t_hybrid_warm:.1f} speedup_warm={speedup_warm:.2f} "
        f"shooting={int(shot.sum())} brute_force={int((~shot).sum())} "
        f"max_difference_m={max_difference:.2e} other_attractor={int(other.sum())} "
        f"label_differences={int(relabelled.sum())}{extra}"
    )


if __name__ == "__main__":
    main()
