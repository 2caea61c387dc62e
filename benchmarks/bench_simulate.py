"""Time one simulation of the zhang2025 preset at 10,000 rpm (300 transient and 200 kept
mesh periods): jaxgear (Dopri8, rtol 1e-8, after compilation) against SciPy's DOP853 at
the same tolerances on an independent numpy statement of the same equations.

Run: `python benchmarks/bench_simulate.py [--speed 10000] [--repeats 3]`.
"""

import argparse
import sys
import time
from pathlib import Path

import jax


jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402


sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _dynamics_reference import numpy_model_like, preset_config  # noqa: E402

from jaxgear._config._dynamics_config import dynamics_from_config  # noqa: E402
from jaxgear._config._pair_config import load_config  # noqa: E402
from jaxgear._solve._simulate import simulate  # noqa: E402


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--speed", type=float, default=10000.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--transient", type=int, default=300)
    parser.add_argument("--kept", type=int, default=200)
    parser.add_argument("--scipy-rtol", type=float, default=1e-8)
    args = parser.parse_args()

    cfg = load_config("zhang2025")
    model = dynamics_from_config(cfg)
    model = eqx.tree_at(lambda m: m.speed, model, jnp.asarray(args.speed))
    options = dict(transient_periods=args.transient, kept_periods=args.kept)

    start = time.perf_counter()
    response = simulate(model, **options)
    response.ys.block_until_ready()
    first = time.perf_counter() - start
    times = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        response = simulate(model, **options)
        response.ys.block_until_ready()
        times.append(time.perf_counter() - start)
    print(
        f"jaxgear simulate, {args.speed:.0f} rpm, {args.transient}+{args.kept} mesh periods, "
        f"Dopri8 rtol 1e-8: {min(times) * 1e3:.0f} ms after compilation "
        f"(first call with compilation {first:.1f} s), {int(response.num_steps)} steps"
    )

    from scipy.integrate import solve_ivp

    ref = numpy_model_like(model, preset_config())
    period = float(model.mesh_period)
    total = args.transient + args.kept
    ts = (args.transient + np.arange(args.kept * 32 + 1) / 32) * period
    omega = float(np.sqrt(ref.k_mean / ref.me))
    atol = np.concatenate([np.full(5, 1e-6), np.full(5, 1e-6 * omega)]) * 1e-10
    start = time.perf_counter()
    sol = solve_ivp(
        ref.rhs,
        (0.0, total * period),
        np.asarray(model.static_equilibrium()),
        method="DOP853",
        t_eval=ts,
        rtol=args.scipy_rtol,
        atol=atol,
    )
    elapsed = time.perf_counter() - start
    print(
        f"SciPy solve_ivp DOP853 (numpy right-hand side), rtol {args.scipy_rtol:g}: "
        f"{elapsed * 1e3:.0f} ms, {sol.nfev} evaluations, success={sol.success}"
    )
    print(f"ratio SciPy / jaxgear: {elapsed / min(times):.1f}")


if __name__ == "__main__":
    main()
