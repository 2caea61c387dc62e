"""Benchmark and check: the settling transient (`SettledTransient`, what `jaxgear sweep`
uses by default) against the fixed one (`FixedTransient`, the reference) on the same sweep.

    python benchmarks/bench_transient.py                     # the README's job: zhang2025,
                                                             # 3,000-16,000 rpm, 400 speeds
    python benchmarks/bench_transient.py --preset zhang2025_v0 --points 200
    python benchmarks/bench_transient.py --tolerance 1e-9    # another settling tolerance

Each sweep runs twice in one process (wall clock): first compiling, then compiled. It
prints the periods each point integrated before its kept window (the settled sweep's
`transient_length`), the solver steps of the two, every point whose label (motion class and
period) differs, and at the points both call period-1 the largest change of the Poincare
samples of `y1`, relative to their largest value. The last line is machine-readable:
RESULT points=N fixed_s=... settled_s=... speedup=... steps_ratio=... mean_transient=...
full_transient=... label_differences=... period1_max_relative_change=...
"""

import argparse

import numpy as np
from _bench_setup import preset_pair, timed  # before JAX starts: XLA flags, x64

import jaxgear as jg


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="zhang2025")
    parser.add_argument("--range", nargs=2, type=float, default=(3000.0, 16000.0))
    parser.add_argument("--points", type=int, default=400)
    parser.add_argument("--tolerance", type=float, default=jg.SettledTransient().tolerance)
    args = parser.parse_args(argv)
    speeds = np.linspace(*args.range, args.points)
    _, model, kw = preset_pair(args.preset)
    fixed_horizon = kw.pop("horizon")
    settled_horizon = jg.Horizon(
        jg.SettledTransient(fixed_horizon.transient_periods, tolerance=args.tolerance),
        kept_periods=fixed_horizon.kept_periods,
        samples_per_period=fixed_horizon.samples_per_period,
    )
    print(
        f"{args.preset}, {args.range[0]:.0f}-{args.range[1]:.0f} rpm, {args.points} speeds, "
        f"at most {fixed_horizon.transient_periods} + {fixed_horizon.kept_periods} periods, "
        f"settling tolerance {args.tolerance:g}",
        flush=True,
    )
    runs, seconds = {}, {}
    for name, horizon in (("fixed", fixed_horizon), ("settled", settled_horizon)):
        timed(
            f"{name} (compiling)",
            lambda h=horizon: jg.sweep(model, "speed", speeds, horizon=h, **kw),
        )
        runs[name], seconds[name] = timed(
            f"{name} (compiled)",
            lambda h=horizon: jg.sweep(model, "speed", speeds, horizon=h, **kw),
        )
    fixed, settled = runs["fixed"], runs["settled"]
    length = settled.transient_length.values
    full = int(np.sum(length == fixed_horizon.transient_periods))
    steps = float(settled.num_steps.values.sum() / fixed.num_steps.values.sum())
    print(
        f"settled transient: mean {length.mean():.0f} periods, median {np.median(length):.0f}, "
        f"range {length.min()}-{length.max()}; {full} points ran the full transient; "
        f"solver steps {steps:.3f} of the fixed sweep's"
    )
    differ = np.flatnonzero(
        (settled.motion.values != fixed.motion.values)
        | (settled.period.values != fixed.period.values)
    )
    names = jg.MOTION_NAMES
    for i in differ:
        print(
            f"  label differs at {speeds[i]:.1f} rpm: fixed {names[fixed.motion.values[i]]} "
            f"(period {fixed.period.values[i]}), settled {names[settled.motion.values[i]]} "
            f"(period {settled.period.values[i]})"
        )
    both = (fixed.period.values == 1) & (settled.period.values == 1)
    a, b = settled.poincare_y1.values[both], fixed.poincare_y1.values[both]
    change = float(np.max(np.abs(a - b).max(1) / np.abs(b).max(1))) if both.any() else 0.0
    print(
        f"{differ.size} of {args.points} labels differ ({100 * differ.size / args.points:.1f} "
        f"%); at the {int(both.sum())} period-1 points the Poincare samples change by at most "
        f"{change:.2e} relative"
    )
    print(
        f"RESULT points={args.points} fixed_s={seconds['fixed']:.2f} "
        f"settled_s={seconds['settled']:.2f} speedup={seconds['fixed'] / seconds['settled']:.2f} "
        f"steps_ratio={steps:.3f} mean_transient={length.mean():.1f} full_transient={full} "
        f"label_differences={differ.size} period1_max_relative_change={change:.2e}"
    )


if __name__ == "__main__":
    main()
