"""Benchmark: one speed sweep of the zhang2025_v0 preset three ways (SciPy solve_ivp loop, a
numba Dormand-Prince loop, jaxgear), with agreement of their Poincare samples.

    python benchmarks/bench_sweep.py            # 200 speeds, 300 + 200 mesh periods
    python benchmarks/bench_sweep.py --quick    # a smaller version, about a minute

Install its one extra dependency, numba, with the project: `pip install -e ".[bench]"`
(without numba the numba rows are skipped).
All three use rtol 1e-8, atol 1e-10 on the nondimensional state and 8th-order
Dormand-Prince: SciPy DOP853, and diffrax's Dopri8 tableau with diffrax's step control in both
jaxgear (the work-queue engine) and numba (the same tableau and controller, and the same
right-hand-side evaluation; Dormand-Prince 5(4) in numba is timed too). Like for like, every
method integrates and takes the stroboscopic samples only, over the whole fixed horizon; the
settling transient (`SettledTransient`, each point's transient ended once it has settled:
less work, so not like for like) and the full jaxgear sweep (16 samples a period,
statistics, Lyapunov exponent) are timed in further rows.
The last line is machine-readable:
RESULT points=N scipy_s=... numba_s=... jaxgear_s=... speedup_vs_scipy=... ratio_vs_numba=...
jaxgear_settled_s=...
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from jaxgear._cli._options import cpu_xla_flags  # importing jaxgear starts no JAX backend


# As the CLI does: one XLA host device per core (unless --one-device), 512-bit vectors.
os.environ["XLA_FLAGS"] = cpu_xla_flags(
    os.environ.get("XLA_FLAGS", ""), one_device_per_core="--one-device" not in sys.argv
)

import jax


jax.config.update("jax_enable_x64", True)
import diffrax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

import jaxgear as jg
from jaxgear._config._dynamics_config import dynamics_from_config
from jaxgear._solve._queue import tableau_of
from jaxgear._sweep._point import parse_parameter
from jaxgear._sweep._sweeps import sweep


sys.path.insert(0, os.path.dirname(__file__))
import numba_reference as ref  # noqa: E402


RTOL, ATOL = 1e-8, 1e-10


def batched_system(model, speeds):
    p = parse_parameter(model, "speed")

    def one(v):
        m = p.set(model, v)
        s = m.nondimensional()
        return s, s.to_nondimensional(m.static_equilibrium()), s.time_scale * m.mesh_period

    return jax.vmap(one)(jnp.asarray(speeds))


def scipy_point(a, p, u0, period, n_transient, n_kept, rtol=RTOL, atol=ATOL):
    kc, ks, rate = a["kc"][p], a["ks"][p], a["rate"][p]
    kb, cb, mc, g, load = a["kb"][p], a["cb"][p], a["mc"][p], a["g"][p], a["load"][p]
    xi2, b, w, e0, ec, es = a["xi2"][p], a["b"][p], a["w"][p], a["e0"][p], a["ec"][p], a["es"][p]
    k = np.arange(1, kc.size + 1)
    order = np.arange(1, ec.size + 1)

    def softplus(x):
        return np.logaddexp(0.0, x)

    def rhs(tau, u):
        angle = 2 * np.pi * rate * tau * k
        kappa = 1 + kc @ np.cos(angle) + ks @ np.sin(angle)
        r = 2 * np.pi * rate * order
        ang = r * tau
        e = e0 + ec @ np.cos(ang) + es @ np.sin(ang)
        de = (es * r) @ np.cos(ang) - (ec * r) @ np.sin(ang)
        delta = u[:5] @ g - e
        ddelta = u[5:] @ g - de
        f = w * (softplus((delta - b) / w) - softplus((-delta - b) / w))
        force = xi2 * ddelta + kappa * f
        return np.concatenate([u[5:], load - kb * u[:5] - cb * u[5:] - mc * force])

    taus = (n_transient + np.arange(n_kept)) * period
    sol = solve_ivp(rhs, (0.0, taus[-1]), u0, method="DOP853", rtol=rtol, atol=atol, t_eval=taus)
    return sol.y.T


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smaller version (about a minute)")
    parser.add_argument("--points", type=int, default=None)
    parser.add_argument("--transient", type=int, default=None)
    parser.add_argument("--kept", type=int, default=None)
    parser.add_argument("--scipy-points", type=int, default=None, help="points timed with SciPy")
    parser.add_argument("--chunk-size", type=int, default=None)
    parser.add_argument("--one-device", action="store_true", help="jaxgear on one XLA device")
    parser.add_argument("--scaling", default=None, help="comma-separated point counts")
    parser.add_argument("--no-diffrax", action="store_true", help="skip the diffrax-engine row")
    parser.add_argument("--no-train", action="store_true", help="skip the two-stage train row")
    args = parser.parse_args(argv)
    q = args.quick
    n = args.points or (16 if q else 200)
    n_tr = args.transient or (100 if q else 300)
    n_kept = args.kept or (50 if q else 200)
    n_scipy = args.scipy_points or (2 if q else 6)
    scaling = [int(s) for s in (args.scaling or ("16" if q else "16,64,256,1024")).split(",") if s]
    model = dynamics_from_config(jg.load_config("zhang2025_v0"))
    speeds = np.linspace(3000.0, 16000.0, n)
    print(
        f"zhang2025_v0 speed sweep: {n} speeds 3000-16000 rpm, {n_tr} transient + {n_kept} kept "
        f"mesh periods, rtol {RTOL:g}, atol {ATOL:g}; {len(jax.devices())} JAX device(s), "
        f"{os.cpu_count()} CPU cores"
    )
    system, u0, period = batched_system(model, speeds)
    a = ref.system_arrays(system)
    u0, period = np.asarray(u0), np.asarray(period)
    L = float(a["length_scale"])
    rows = []

    # jaxgear: Poincare samples only (no Lyapunov), the same work as the other two
    kw = dict(
        horizon=jg.Horizon(jg.FixedTransient(n_tr), kept_periods=n_kept, samples_per_period=1),
        lyapunov_periods=0,
        chunk_size=args.chunk_size,
    )

    def timed(name, **extra):
        """Compile (a first sweep of the same shape, the speeds in reverse order), then time
        the sweep; returns (seconds, dataset)."""
        options = {**kw, **extra}
        t = time.perf_counter()
        sweep(model, "speed", speeds[::-1].copy(), **options)
        first = time.perf_counter() - t
        t = time.perf_counter()
        ds = sweep(model, "speed", speeds, **options)
        el = time.perf_counter() - t
        compile_s = max(first - el, 0.0)
        rows.append(
            (name, el, f"compile {compile_s:.1f} s; {float(ds.num_steps.mean()):.0f} steps/point")
        )
        return el, ds

    n_dev = len(jax.devices())
    jax_s, ds = timed(f"jaxgear queue engine, {n_dev} device(s)")
    y_jax = ds["poincare_y1"].values
    if n_dev > 1:
        timed("jaxgear queue engine, 1 device", devices=1)
    # early stopping, not like for like: each point's transient ends once it has settled
    settled_s, settled = timed(
        f"jaxgear queue engine, settled transient (at most {n_tr}), {n_dev} device(s)",
        horizon=jg.Horizon(jg.SettledTransient(n_tr), kept_periods=n_kept, samples_per_period=1),
    )
    differ = int(
        np.sum(
            (settled.motion.values != ds.motion.values)
            | (settled.period.values != ds.period.values)
        )
    )
    rows[-1] = (
        rows[-1][0],
        rows[-1][1],
        rows[-1][2]
        + f"; transient {float(settled.transient_length.mean()):.0f} periods on average, "
        f"{differ} labels differ",
    )
    if not args.no_diffrax:
        timed(
            f"jaxgear diffrax engine (vmap of diffeqsolve), {n_dev} device(s)", engine=jg.Diffrax()
        )
    timed(
        f"jaxgear full sweep (16 samples/period, statistics, Lyapunov 10+50), {n_dev} device(s)",
        horizon=jg.Horizon(jg.FixedTransient(n_tr), kept_periods=n_kept, samples_per_period=16),
        lyapunov_periods=50,
    )

    # a two-stage train (the ev_reducer_2stage preset) at the pair's speeds and tolerances, its
    # horizon the whole sections nearest the pair's (a section is 65 input-mesh periods: 5 + 3
    # sections for 300 + 200), sampled once an input-mesh period as the pair once a mesh period
    if not args.no_train:
        train = jg.train_from_config(jg.load_train_config("ev_reducer_2stage"))
        section = train.section_mesh_periods
        n_sections = (max(1, round(n_tr / section)), max(1, round(n_kept / section)))
        train_kw = dict(
            horizon=jg.Horizon(
                jg.FixedTransient(n_sections[0]),
                kept_periods=n_sections[1],
                samples_per_period=section,
            ),
            lyapunov_periods=0,
            max_period=2,
            outputs=("y_p1",),
        )
        t = time.perf_counter()
        sweep(train, "speed", speeds[::-1].copy(), **train_kw)
        first = time.perf_counter() - t
        t = time.perf_counter()
        tds = sweep(train, "speed", speeds, **train_kw)
        el = time.perf_counter() - t
        rows.append(
            (
                f"jaxgear queue engine, two-stage train, {n_dev} device(s), "
                f"{n_sections[0]} + {n_sections[1]} sections",
                el,
                f"compile {max(first - el, 0):.1f} s; {float(tds.num_steps.mean()):.0f} "
                f"steps/point; {el / jax_s:.2f}x the pair's row",
            )
        )

    # numba
    numba_s = numba1_s = float("nan")
    y_numba = y_tight = None
    if ref.numba is None:
        print("numba is not installed (pip install -e '.[bench]'): skipping the compiled reference")
    else:
        dopri8 = tableau_of(diffrax.Dopri8())
        t = time.perf_counter()
        for tab in (dopri8, None):
            ref.poincare_samples(_take(system, 2), u0[:2], period[:2], 1, 2, tableau=tab)
        numba_compile = time.perf_counter() - t
        for threads in (1, 2):
            t = time.perf_counter()
            s, steps = ref.poincare_samples(
                system, u0, period, n_tr, n_kept, threads=threads, tableau=dopri8
            )
            el = time.perf_counter() - t
            if threads == 1:
                numba1_s = el
            else:
                numba_s = el
            rows.append(
                (
                    f"numba Dopri8, {threads} thread(s)",
                    el,
                    f"compile {numba_compile:.1f} s; {steps.mean():.0f} steps/point",
                )
            )
        t = time.perf_counter()
        _, steps5 = ref.poincare_samples(system, u0, period, n_tr, n_kept, threads=1)
        rows.append(
            (
                "numba Dormand-Prince 5(4), 1 thread",
                time.perf_counter() - t,
                f"{steps5.mean():.0f} steps/point",
            )
        )
        y_numba = s[:, :, 0] * L
        t = time.perf_counter()
        st, _ = ref.poincare_samples(
            system, u0, period, n_tr, n_kept, rtol=1e-10, atol=1e-12, tableau=dopri8
        )
        y_tight = st[:, :, 0] * L
        rows.append(
            ("numba, tight reference (rtol 1e-10)", time.perf_counter() - t, "for agreement")
        )

    # SciPy on a subset, extrapolated
    pick = np.unique(np.linspace(0, n - 1, n_scipy).round().astype(int))
    t = time.perf_counter()
    y_scipy = np.stack([scipy_point(a, p, u0[p], period[p], n_tr, n_kept)[:, 0] * L for p in pick])
    sc = time.perf_counter() - t
    scipy_s = sc / len(pick) * n
    rows.append(
        (
            f"SciPy solve_ivp DOP853 loop (timed {len(pick)} points, extrapolated)",
            scipy_s,
            f"{sc / len(pick):.2f} s/point measured",
        )
    )

    print(f"\n{'method':62s} {'total s':>9s} {'ms/point':>9s}  note")
    for name, el, note in rows:
        print(f"{name:62s} {el:9.2f} {1e3 * el / n:9.1f}  {note}")

    # agreement
    span = np.nanmax(y_jax) - np.nanmin(y_jax)
    tol = 1e-3 * span
    print(
        f"\nagreement of Poincare samples of y1 (tolerance {tol * 1e6:.3g} um = 1e-3 of the range):"
    )
    dj = np.nanmax(np.abs(y_jax[pick] - y_scipy), 1)
    print(
        f"  jaxgear vs SciPy on its {len(pick)} points: {np.sum(dj < tol)}/{len(pick)} agree, max "
        f"{np.nanmax(dj) * 1e6:.3g} um"
    )
    if y_tight is not None:
        robust = np.nanmax(np.abs(y_numba - y_tight), 1) < tol
        dj = np.nanmax(np.abs(y_jax - y_tight), 1)
        dn = np.nanmax(np.abs(y_numba - y_tight), 1)
        print(f"  robust points (numba at 1e-8 and 1e-10 agree): {robust.sum()}/{n}")
        print(
            f"  on robust points: jaxgear agrees with the tight reference at {np.sum(dj[robust] < tol)}"
            f"/{robust.sum()}, numba at {np.sum(dn[robust] < tol)}/{robust.sum()}"
        )

    # scaling
    print("\nscaling of jaxgear (after compilation):")
    print(f"  {'points':>7s} {'s':>8s} {'ms/point':>9s}")
    for m in scaling:
        v = np.linspace(3000.0, 16000.0, m)
        sweep(model, "speed", v[::-1].copy(), **kw)  # compiles this shape
        t = time.perf_counter()
        sweep(model, "speed", v, **kw)
        el = time.perf_counter() - t
        print(f"  {m:7d} {el:8.2f} {1e3 * el / m:9.1f}")

    ratio = numba_s / jax_s
    print(
        f"\njaxgear ({n_dev} devices) against numba Dopri8: {numba1_s / jax_s:.2f}x one thread, "
        f"{ratio:.2f}x two threads (numba time / jaxgear time)"
    )
    print(
        f"\nRESULT points={n} scipy_s={scipy_s:.3f} numba_s={numba_s:.3f} jaxgear_s={jax_s:.3f} "
        f"speedup_vs_scipy={scipy_s / jax_s:.2f} ratio_vs_numba={ratio:.3f} "
        f"jaxgear_settled_s={settled_s:.3f}"
    )


def _take(tree, k):
    return jax.tree_util.tree_map(lambda x: x[:k] if np.ndim(x) else x, tree)


if __name__ == "__main__":
    main()
