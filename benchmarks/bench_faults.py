# ruff: noqa: E402 (x64 is switched on before jaxgear is imported)
"""Benchmark: the cost of a faulty-tooth point against a healthy one, and the throughput of
the fault dataset generator.

    python benchmarks/bench_faults.py            # 16 points each
    python benchmarks/bench_faults.py --points 32

Each point is the one-mesh train of the zhang2025 pair over 8 + 4 pinion revolutions
(21 mesh periods each), 16 samples per mesh period, simulated in one vmapped batch: with the
healthy slice stiffness (`SliceMeshStiffness`), with a cracked pinion tooth
(`FaultyMeshStiffness`, rebuilt per point from its traced depth) and with a tip relief on
both gears sized for the preset torque (`ModifiedMeshStiffness`). Times are of the second
call (compiled); the compile time is printed apart. The last line is machine-readable:
RESULT points=N healthy_ms=... crack_ms=... relief_ms=... ratio=... dataset_signals_per_s=...
"""

from __future__ import annotations

import argparse
import time

import jax


jax.config.update("jax_enable_x64", True)
import equinox as eqx
import jax.numpy as jnp
import numpy as np

import jaxgear as jg
from jaxgear._sweep._dataset import fault_conditions, fault_dataset


def batch(model, stiffness_of, transient=8, kept=4, samples=21 * 16):
    def one(severity, speed):
        m = eqx.tree_at(lambda x: x.speed, model, speed)
        train = jg.GearTrain.from_pair(m)
        train = eqx.tree_at(lambda t: t.meshes[0].stiffness, train, stiffness_of(m.pair, severity))
        r = jg.simulate(
            train,
            transient_periods=transient,
            kept_periods=kept,
            samples_per_period=samples,
            throw=False,
        )
        return r.ys[-1], r.num_steps

    return eqx.filter_jit(jax.vmap(one))


def timed(f, *args):
    t = time.perf_counter()
    out = jax.block_until_ready(f(*args))
    first = time.perf_counter() - t
    t = time.perf_counter()
    out = jax.block_until_ready(f(*args))
    return first, time.perf_counter() - t, out


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=16)
    args = parser.parse_args()
    n = args.points
    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    speeds = jnp.linspace(3000.0, 12000.0, n)
    severity = jnp.full(n, 0.3)
    # the healthy train's section is one mesh period: the same 8 + 4 revolutions in those
    healthy = batch(
        model, lambda pair, s: jg.SliceMeshStiffness.from_pair(pair), 8 * 21, 4 * 21, 16
    )
    crack = batch(
        model,
        lambda pair, s: jg.FaultyMeshStiffness.from_pair(pair, fault_conditions(pair, "crack", s)),
    )
    # a linear tip relief on both gears sized for the preset torque (the static deflection)
    geo = model.pair.geometry()
    force = float(model.torque) / float(geo.pinion.base_radius)
    amount = force / (float(model.pair.face_width) * float(jg.mean_slice_stiffness(model.pair)))
    length = 0.4 * float(geo.path_end - geo.path_start)
    tip = jg.ToothModification(tip_relief=amount, tip_relief_length=length)
    relief = batch(
        model,
        lambda pair, s: jg.ModifiedMeshStiffness.from_pair(pair, jg.PairModification(tip, tip)),
        8 * 21,
        4 * 21,
        16,
    )
    rows = {}
    for name, f in (("healthy", healthy), ("crack", crack), ("relief", relief)):
        first, second, (_, steps) = timed(f, severity, speeds)
        rows[name] = second
        print(
            f"{name:8s} {n} points: {second:.2f} s ({second / n * 1e3:.0f} ms a point), "
            f"compile+first {first:.1f} s, mean steps {float(np.mean(steps)):.0f}"
        )
    # the dataset generator: severities x speeds, the signals and indicators
    t = time.perf_counter()
    ds = fault_dataset(
        model,
        fault="crack",
        severities=np.linspace(0, 0.6, 4),
        speeds=np.linspace(3000, 12000, n // 4 or 1),
        noise=0.05,
        transient_revolutions=8,
        revolutions=4,
        samples_per_mesh=16,
        chunk_size=8,
    )
    elapsed = time.perf_counter() - t
    count = ds.sizes["point"]
    print(
        f"dataset  {count} signals in {elapsed:.1f} s including compilation: "
        f"{count / elapsed:.2f} signals/s"
    )
    print(
        f"RESULT points={n} healthy_ms={rows['healthy'] / n * 1e3:.1f} "
        f"crack_ms={rows['crack'] / n * 1e3:.1f} relief_ms={rows['relief'] / n * 1e3:.1f} "
        f"ratio={rows['crack'] / rows['healthy']:.3f} dataset_signals_per_s={count / elapsed:.3f}"
    )


if __name__ == "__main__":
    main()
