"""Benchmark and check: the branch of period-1 orbits of `zhang2025_v0` in speed by
harmonic balance against the same branch by shooting.

    python benchmarks/bench_harmonic_balance.py                   # 8,000-11,000 rpm, H = 8
    python benchmarks/bench_harmonic_balance.py --quick           # 8,000-8,800 rpm
    python benchmarks/bench_harmonic_balance.py --start 3000 --stop 16000
    python benchmarks/bench_harmonic_balance.py --harmonics 16 --stability hill
    python benchmarks/bench_harmonic_balance.py --convergence 8000 9500 10000
    python benchmarks/bench_harmonic_balance.py --convergence 9500 --smoothing 1e-7 3e-8 1e-8
    python benchmarks/bench_harmonic_balance.py --family mesh_damping_ratio 0.04 0.05 0.06 0.07

Both follow the branch from the same settled state at the first speed with the same
`ContinuationOptions` (`jaxgear continue`'s defaults): by shooting (`Shooting()`, Dopri8 at
rtol 1e-10, the reference) and by harmonic balance (`HarmonicBalance(harmonics,
stability)`, the monodromy along the series by default). Each is run twice and timed
twice (wall clock on this machine's cores: the first run compiles). Then it compares them:

- the folds and period doublings each locates, paired by speed (rpm apart; a bifurcation
  with none of its kind within `--pair-within` rpm stays unpaired);
- at `--compare` speeds across the range, every orbit of each branch there (`orbits_at`):
  the largest difference of the section states relative to the largest state, and
  whether the stability labels (Floquet multipliers by shooting, by the `--stability`
  option for harmonic balance) agree, orbit by orbit.

`--convergence SPEED ...` instead solves the orbit at each speed (from the state after 600
mesh periods) by shooting at rtol 1e-12 and by harmonic balance with 4 to 128 harmonics,
and prints the relative error of the section state and of the RMS DTE over the orbit
(512 samples) at each count: the convergence study of the docs. With `--smoothing WIDTH
...` the study is repeated for each smoothing width of the contact's corners (m; the
preset's is 1e-7).

`--family PARAMETER VALUE ...` instead follows the branch over the range for each value of
the sweep parameter, stepped side by side (`continue_response_family`) and one after another
(`continue_response`), and prints both times and the largest difference of the speeds
(`RESULT curves=... points=... family_s=... alone_s=... speedup=...`).

The last line is machine-readable:
RESULT harmonics=H shooting_points=N shooting_s=... balance_points=N balance_s=...
speedup=... folds_paired=K/M fold_difference_rpm=... state_difference=... labels_agree=K/M
"""

import argparse
import time

import numpy as np
from _bench_setup import preset_pair  # before JAX starts: XLA flags, x64

import jaxgear as jg


def timed_twice(label, run):
    times, result = [], None
    for _ in range(2):
        t0 = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - t0)
    print(f"{label}: {times[0]:.1f} s first run, {times[1]:.2f} s compiled")
    return result, times[1]


def paired(a, b, within):
    """Each bifurcation of `a` with the nearest of the same kind in `b` not yet paired,
    when one lies within `within` of it: (label, pa, pb)."""
    rows, taken = [], set()
    for label, p, _ in a.bifurcations():
        same = [
            (abs(q - p), i, q)
            for i, (lab, q, _) in enumerate(b.bifurcations())
            if lab == label and i not in taken and abs(q - p) <= within
        ]
        if same:
            _, i, q = min(same)
            taken.add(i)
            rows.append((label, p, q))
    return rows


def convergence(model, speeds, widths=None) -> None:
    """The harmonic-balance orbit's error against tight shooting, count by count; with
    `widths`, for each smoothing width of the contact in turn (m)."""
    import diffrax
    import jax.numpy as jnp

    for width in widths or ():
        smoothing = model.parameter("smoothing_width")
        print(f"smoothing width {width * 1e6:g} um")
        convergence(smoothing.set(model, jnp.asarray(width)), speeds)
    if widths:
        return
    family = jg.ModelFamily(model, "speed")
    tight = jg.Shooting(stepsize_controller=diffrax.PIDController(rtol=1e-12, atol=1e-14))
    newton = jg.ContinuationOptions(max_points=1, samples=512, rtol=1e-12, atol=1e-14)
    newton = eqx_replace(newton, max_newton_steps=30)

    def rms(branch):
        dte = np.asarray(branch.outputs["dte"][0])
        return float(np.sqrt(np.mean((dte - dte.mean()) ** 2)))

    for speed in speeds:
        at = family.at(speed)
        guess = jg.simulate(at, transient_periods=600, kept_periods=1, samples_per_period=1)
        guess = guess.poincare_ys[0]
        u = family.from_si(jnp.asarray(speed), guess)
        reference = jg.continue_orbits(family, speed, speed + 1.0, u, options=newton, method=tight)
        state, figure = np.asarray(reference.state[0]), rms(reference)
        dte = np.asarray(reference.outputs["dte"][0])
        contact = "in contact" if dte.min() > 0 else "separating"
        print(f"{speed:.0f} rpm ({contact}): RMS DTE {figure * 1e6:.5f} um by shooting")
        for harmonics in (4, 8, 16, 24, 32, 48, 64, 96, 128):
            t0 = time.perf_counter()
            try:
                branch = jg.continue_orbits(
                    family,
                    speed,
                    speed + 1.0,
                    u,
                    options=newton,
                    method=jg.HarmonicBalance(harmonics=harmonics),
                )
            except RuntimeError as error:
                print(f"  H = {harmonics:3d}: {error}")
                continue
            seconds = time.perf_counter() - t0
            error_state = np.max(np.abs(np.asarray(branch.state[0]) - state)) / np.max(
                np.abs(state)
            )
            error_rms = abs(rms(branch) - figure) / figure
            mu = np.max(
                np.abs(
                    np.sort_complex(np.asarray(branch.multipliers[0]))
                    - np.sort_complex(np.asarray(reference.multipliers[0]))
                )
            )
            print(
                f"  H = {harmonics:3d}: state {error_state:.1e}, RMS DTE {error_rms:.1e}, "
                f"multipliers {mu:.1e}, stable {bool(branch.stable[0])} "
                f"(shooting {bool(reference.stable[0])}); {seconds:.1f} s with compilation"
            )


def family_of_curves(model, parameter, values, args) -> None:
    """A family of curves in speed, one per value of `parameter`, stepped side by side
    (`continue_response_family`) against the same curves followed one after another
    (`continue_response`), each timed twice; and how far apart the two are."""
    import jax.numpy as jnp

    options = jg.ContinuationOptions(step=0.02, max_step=0.3, max_points=1000)
    stability = {"hill": jg.HillStability(), "monodromy": jg.MonodromyStability()}
    method = jg.HarmonicBalance(harmonics=args.harmonics, stability=stability[args.stability])
    setter = jg.ModelParameter(parameter)
    models = [setter(model.forced_family("speed"), jnp.asarray(v)).base for v in values]
    guesses = [
        jg.simulate(
            m.forced_family("speed").at(args.start),
            transient_periods=300,
            kept_periods=1,
            samples_per_period=1,
        ).poincare_ys[0]
        for m in models
    ]
    family, family_s = timed_twice(
        "side by side    ",
        lambda: jg.continue_response_family(
            model,
            "speed",
            args.start,
            args.stop,
            parameter,
            values,
            np.stack(guesses),
            options=options,
            method=method,
        ),
    )
    alone, alone_s = timed_twice(
        "one after another",
        lambda: [
            jg.continue_response(
                m, "speed", args.start, args.stop, g, options=options, method=method
            )
            for m, g in zip(models, guesses, strict=True)
        ],
    )
    difference, points = 0.0, 0
    for value, a, b, folds in zip(values, family.branches, alone, family.folds(), strict=True):
        points += a.parameter.shape[0]
        same = a.parameter.shape == b.parameter.shape
        if same:
            difference = max(difference, float(np.max(np.abs(a.parameter - b.parameter))))
        print(
            f"  {parameter} = {value:g}: {a.parameter.shape[0]} orbits ({a.status}), "
            f"same points alone: {same}; folds at {np.round(np.sort(folds), 1).tolist()} rpm"
        )
    print(
        f"RESULT curves={len(values)} points={points} family_s={family_s:.2f} "
        f"alone_s={alone_s:.2f} speedup={alone_s / family_s:.2f} "
        f"speed_difference_rpm={difference:.1e}"
    )


def eqx_replace(options, **fields):
    import equinox as eqx

    return eqx.tree_at(lambda o: [getattr(o, k) for k in fields], options, list(fields.values()))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--start", type=float, default=8000.0)
    parser.add_argument("--stop", type=float, default=11000.0)
    parser.add_argument("--quick", action="store_true", help="8,000-8,800 rpm")
    parser.add_argument("--harmonics", type=int, default=8)
    parser.add_argument(
        "--stability",
        choices=("hill", "monodromy"),
        default="monodromy",
        help="the harmonic balance's multipliers: Hill's method or the monodromy along the series",
    )
    parser.add_argument("--compare", type=int, default=31, help="speeds compared")
    parser.add_argument(
        "--pair-within", type=float, default=20.0, help="rpm within which bifurcations pair"
    )
    parser.add_argument("--convergence", type=float, nargs="+", default=None, metavar="SPEED")
    parser.add_argument(
        "--smoothing",
        type=float,
        nargs="+",
        default=None,
        metavar="WIDTH",
        help="with --convergence: the study at each smoothing width of the contact (m)",
    )
    parser.add_argument(
        "--family",
        nargs="+",
        default=None,
        metavar=("PARAMETER", "VALUE"),
        help="a family of curves, one per value of a sweep parameter, side by side",
    )
    args = parser.parse_args(argv)
    if args.family:
        values = [float(v) for v in args.family[1:]]
        family_of_curves(preset_pair("zhang2025_v0")[1], args.family[0], values, args)
        return
    if args.convergence:
        convergence(preset_pair("zhang2025_v0")[1], args.convergence, args.smoothing)
        return
    if args.quick:
        args.start, args.stop = 8000.0, 8800.0
    _, model, _ = preset_pair("zhang2025_v0")
    options = jg.ContinuationOptions(step=0.02, max_step=0.3, max_points=1000)
    family = jg.ModelFamily(model, "speed")
    at_start = family.at(args.start)
    guess = jg.simulate(at_start, transient_periods=300, kept_periods=1, samples_per_period=1)
    guess = guess.poincare_ys[0]
    stability = {"hill": jg.HillStability(), "monodromy": jg.MonodromyStability()}
    balance = jg.HarmonicBalance(harmonics=args.harmonics, stability=stability[args.stability])
    branches = {}
    seconds = {}
    for name, method in (("shooting", jg.Shooting()), ("harmonic balance", balance)):
        branches[name], seconds[name] = timed_twice(
            f"{name:16s}",
            lambda method=method: jg.continue_response(
                model, "speed", args.start, args.stop, guess, options=options, method=method
            ),
        )
        b = branches[name]
        print(f"  {b.parameter.shape[0]} orbits, ended: {b.status}")
    shooting, hb = branches["shooting"], branches["harmonic balance"]
    rows = paired(shooting, hb, args.pair_within)
    print("bifurcations (shooting -> harmonic balance, rpm):")
    for label, p, q in rows:
        print(f"  {label:16s} {p:10.3f} {q:10.3f}  {q - p:+.3f}")
    unmatched = len(shooting.bifurcations()) - len(rows), len(hb.bifurcations()) - len(rows)
    print(f"  unpaired: {unmatched[0]} by shooting, {unmatched[1]} by harmonic balance")
    speeds = np.linspace(args.start, args.stop, args.compare)
    a = jg.orbits_at(family, shooting, speeds, options=options)
    b = jg.orbits_at(family, hb, speeds, options=options)
    worst, agree, total = 0.0, 0, 0
    for k in range(speeds.size):
        sa = np.asarray(a.state)[np.asarray(a.value_index) == k]
        sb = np.asarray(b.state)[np.asarray(b.value_index) == k]
        la = np.asarray(a.stable)[np.asarray(a.value_index) == k]
        lb = np.asarray(b.stable)[np.asarray(b.value_index) == k]
        for i, state in enumerate(sa):
            total += 1
            if sb.shape[0] == 0:
                continue
            distance = np.max(np.abs(sb - state), 1) / np.max(np.abs(state))
            j = int(np.argmin(distance))
            worst = max(worst, float(distance[j]))
            agree += bool(la[i] == lb[j])
    print(
        f"orbits compared at {speeds.size} speeds: {total}; largest relative state "
        f"difference {worst:.2e}; stability labels agree at {agree} of {total}"
    )
    fold = max((abs(q - p) for label, p, q in rows if label == "fold"), default=float("nan"))
    folds = sum(label == "fold" for label, _, _ in shooting.bifurcations())
    found = sum(label == "fold" for label, _, _ in rows)
    print(
        f"RESULT harmonics={args.harmonics} shooting_points={shooting.parameter.shape[0]} "
        f"shooting_s={seconds['shooting']:.2f} balance_points={hb.parameter.shape[0]} "
        f"balance_s={seconds['harmonic balance']:.2f} "
        f"speedup={seconds['shooting'] / seconds['harmonic balance']:.2f} "
        f"folds_paired={found}/{folds} fold_difference_rpm={fold:.3f} "
        f"state_difference={worst:.2e} "
        f"labels_agree={agree}/{total}"
    )


if __name__ == "__main__":
    main()
