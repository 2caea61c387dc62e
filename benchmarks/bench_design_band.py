"""Benchmark: the design's periodic band of `zhang2025_v0` (the RMS DTE at each speed and
its Jacobian in the helix angle, backlash and mesh damping ratio) with each orbit solved by
shooting and by harmonic balance (`band_response(orbits=HarmonicBalance(H))`).

    python benchmarks/bench_design_band.py                    # 8 speeds, 6,000-8,000 rpm
    python benchmarks/bench_design_band.py --speeds 16 --harmonics 8 16 24 32

The orbits start from the band's own states (the warm start that `optimize` gives each
step), so neither side pays for a transient. Each figure is a compiled second run (wall
clock, this machine's cores); the errors are relative to shooting's, the Jacobian's per
speed relative to its largest entry. One line per method:

RESULT orbits=... value_s=... jacobian_s=... value_error=... jacobian_error=...
"""

import argparse
import time

import numpy as np
from _bench_setup import preset_pair  # before JAX starts: XLA flags, x64

import jax
import jax.numpy as jnp

import jaxgear as jg
from jaxgear._design._objectives import band_response
from jaxgear._design._optimise import DesignSpace


def compiled_seconds(fn, x):
    jax.block_until_ready(fn(x))
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(x))
    return out, time.perf_counter() - t0


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=int, default=8)
    parser.add_argument("--start", type=float, default=6000.0)
    parser.add_argument("--stop", type=float, default=8000.0)
    parser.add_argument("--harmonics", type=int, nargs="+", default=[8, 16, 24, 32])
    args = parser.parse_args(argv)
    _, model, _ = preset_pair("zhang2025_v0")
    names = ("helix_angle", "backlash", "mesh_damping_ratio")
    values = jnp.asarray([float(np.asarray(model.parameter(n).value(model))) for n in names])
    space = DesignSpace(model, names, 0.8 * values, 1.2 * values)
    speeds = jnp.linspace(args.start, args.stop, args.speeds)
    guesses = band_response(model, speeds, samples_per_period=16).states
    z = space.to_unit(values)
    reference = None
    for orbits in [None] + [jg.HarmonicBalance(harmonics=h) for h in args.harmonics]:

        def figures(u, orbits=orbits):
            band = band_response(
                space.model(space.to_values(u)),
                speeds,
                guesses=guesses,
                samples_per_period=16,
                orbits=orbits,
                radius_derivatives=False,
            )
            return band.values

        value, value_s = compiled_seconds(jax.jit(figures), z)
        jacobian, jacobian_s = compiled_seconds(jax.jit(jax.jacfwd(figures)), z)
        value, jacobian = np.asarray(value), np.asarray(jacobian)
        if reference is None:
            reference = value, jacobian
        value_error = np.max(np.abs(value - reference[0]) / np.abs(reference[0]))
        size = np.abs(reference[1]).max(1)[:, None]
        jacobian_error = np.max(np.abs(jacobian - reference[1]) / size)
        name = "shooting" if orbits is None else f"harmonic-balance-{orbits.harmonics}"
        print(
            f"RESULT orbits={name} speeds={args.speeds} value_s={value_s:.4f} "
            f"jacobian_s={jacobian_s:.4f} value_error={value_error:.1e} "
            f"jacobian_error={jacobian_error:.1e}",
            flush=True,
        )


if __name__ == "__main__":
    main()
