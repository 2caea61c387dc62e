"""Benchmark: the cost of an attractor search's initial state against a plain sweep point.

    python benchmarks/bench_attractors.py              # 64 states, 64 speeds
    python benchmarks/bench_attractors.py --members 128 --transient 600

Both integrate `zhang2025_v0` through the work-queue engine over the same horizon (transient
and kept mesh periods, samples a period, no Lyapunov run) at the same tolerances, on one
XLA device: the sweep at `--members` speeds spread over 8,000-10,000 rpm (`jaxgear.sweep`,
independent points from the static equilibrium) and the search at 8,775 rpm from that many
initial states in the default box (`jaxgear.find_attractors`, shooting refinement off, so
that both time the integration and its analysis only). Each is timed after a first call
that compiles it; the best of `--repeats` runs is reported.
The last line is machine-readable:
RESULT members=N sweep_ms_per_point=... search_ms_per_state=... ratio=...
"""

from __future__ import annotations

import argparse
import time

import jax


jax.config.update("jax_enable_x64", True)
import numpy as np

import jaxgear as jg


def best_of(repeats: int, run) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=64)
    parser.add_argument("--transient", type=int, default=400)
    parser.add_argument("--kept", type=int, default=32)
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    speeds = np.linspace(8000.0, 10000.0, args.members)
    sweep = lambda: jg.sweep(
        model,
        "speed",
        speeds,
        horizon=jg.Horizon(
            jg.FixedTransient(args.transient),
            kept_periods=args.kept,
            samples_per_period=args.samples,
        ),
        lyapunov_periods=0,
        max_period=16,
        chunk_size=args.members,
        devices=1,
    )
    settling = jg.Settling(
        jg.Horizon(
            jg.FixedTransient(args.transient),
            kept_periods=args.kept,
            samples_per_period=args.samples,
        ),
        lyapunov_periods=0,
    )
    search = lambda: jg.find_attractors(
        model, 8775.0, ensemble=jg.Ensemble(members=args.members), settling=settling, refine=False
    )
    for run in (sweep, search):
        run()  # compile
    sweep_s = best_of(args.repeats, sweep)
    search_s = best_of(args.repeats, search)
    found = search()
    print(
        f"zhang2025_v0, {args.transient} + {args.kept} mesh periods, {args.samples} samples a "
        f"period, one device, best of {args.repeats}"
    )
    print(f"sweep of {args.members} speeds:            {sweep_s:8.3f} s")
    print(f"search from {args.members} initial states: {search_s:8.3f} s ({found.count} groups)")
    sweep_ms, search_ms = 1e3 * sweep_s / args.members, 1e3 * search_s / args.members
    print(
        f"\nRESULT members={args.members} sweep_ms_per_point={sweep_ms:.2f} "
        f"search_ms_per_state={search_ms:.2f} ratio={search_ms / sweep_ms:.3f}"
    )


if __name__ == "__main__":
    main()
