"""Benchmark and check: the hybrid diagram (`jaxgear.hybrid_diagram`: brute force on every
`--every`-th speed and where the motion is irregular, batched shooting on the period-1
stretches) against the brute-force sweep of the same speeds.

    python benchmarks/bench_hybrid.py            # zhang2025_v0, 8,000-11,000 rpm, 301 speeds
    python benchmarks/bench_hybrid.py --quick    # 8,000-8,400 rpm, 41 speeds

Both are timed twice in one process (wall clock): first with compilation (each compiles its
own chunk shape; the hybrid also its shooting batch), then compiled. At every shot point it
compares the orbit with the brute-force point: where the sweep is period-1 too, the largest
difference of the Poincare samples of y1, of the five displacements of the final state (m)
and of `dte_rms` (m); elsewhere, or where the states differ by more than 1e-6 m, the sweep
settled on another attractor than the one continued from the coarse neighbour (a window
where attractors coexist). The last line is machine-readable:
RESULT speeds=N brute_s=... hybrid_s=... speedup=... brute_warm_s=... hybrid_warm_s=...
speedup_warm=... shooting=... brute_force=... max_difference_m=... other_attractor=...
"""

import argparse
import os
import time

from jaxgear._cli_options import cpu_xla_flags  # importing jaxgear starts no JAX backend


os.environ["XLA_FLAGS"] = cpu_xla_flags(os.environ.get("XLA_FLAGS", ""))

import jax


jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import jaxgear as jg  # noqa: E402
from jaxgear._dynamics_config import simulate_options  # noqa: E402


def _timed(label, fn):
    t0 = time.perf_counter()
    out = fn()
    elapsed = time.perf_counter() - t0
    print(f"{label}: {elapsed:.1f} s", flush=True)
    return out, elapsed


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--points", type=int, default=None)
    parser.add_argument("--every", type=int, default=5)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--chunk-size", type=int, default=None)
    parser.add_argument("--preset", default="zhang2025_v0")
    args = parser.parse_args(argv)
    lo, hi, n = (8000.0, 8400.0, 41) if args.quick else (8000.0, 11000.0, 301)
    n = args.points or n
    speeds = np.linspace(lo, hi, n)
    cfg = jg.load_config(args.preset)
    model = jg.dynamics_from_config(cfg)
    kw = dict(
        outputs=["y1"],
        lyapunov_periods=int(cfg.get("lyapunov_periods", 50)),
        **simulate_options(cfg),
    )
    print(
        f"{args.preset}, {lo:.0f}-{hi:.0f} rpm, {n} speeds, every {args.every}-th brute force "
        f"first, shooting batches of {args.batch}; {len(jax.devices())} devices, load "
        f"{os.getloadavg()[0]:.1f}",
        flush=True,
    )

    def hybrid():
        return jg.hybrid_diagram(
            model,
            "speed",
            speeds,
            every=args.every,
            batch=args.batch,
            chunk_size=args.chunk_size,
            **kw,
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
    speedup, speedup_warm = t_brute / t_hybrid, t_brute_warm / t_hybrid_warm
    print(
        f"RESULT speeds={n} brute_s={t_brute:.1f} hybrid_s={t_hybrid:.1f} "
        f"speedup={speedup:.2f} brute_warm_s={t_brute_warm:.1f} "
        f"hybrid_warm_s={t_hybrid_warm:.1f} speedup_warm={speedup_warm:.2f} "
        f"shooting={int(shot.sum())} brute_force={int((~shot).sum())} "
        f"max_difference_m={max_difference:.2e} other_attractor={int(other.sum())}"
    )


if __name__ == "__main__":
    main()
