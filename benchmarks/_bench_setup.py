"""Set-up shared by the benchmark scripts: XLA on every CPU core and float64, before JAX
starts (import this module first), a wall-clock timer, and a preset's pair with the
options a sweep of it takes (`jaxgear sweep`'s: the preset's periods, solver and Lyapunov
periods)."""

import os
import time

from jaxgear._cli._options import cpu_xla_flags  # importing jaxgear starts no JAX backend


os.environ["XLA_FLAGS"] = cpu_xla_flags(os.environ.get("XLA_FLAGS", ""))

import jax


jax.config.update("jax_enable_x64", True)


def timed(label, fn):
    """`fn()` and its wall-clock seconds, printed after `label`."""
    t0 = time.perf_counter()
    out = fn()
    elapsed = time.perf_counter() - t0
    print(f"{label}: {elapsed:.1f} s", flush=True)
    return out, elapsed


def sweep_options(cfg) -> dict:
    """The keyword arguments of a `jaxgear.sweep` of the configuration `cfg` at its own
    horizon, integrated in full (a fixed transient: the reference work a benchmark times)."""
    import jaxgear as jg
    from jaxgear._config._dynamics_config import simulate_options

    options = simulate_options(cfg)
    return dict(horizon=jg.Horizon.pop_from(options), **options)


def preset_pair(preset: str, outputs=("y1",)):
    """The preset's config, its `HelicalPairDynamics` and the keyword arguments of a
    `jaxgear.sweep` of it as `jaxgear sweep --transient fixed` runs it."""
    import jaxgear as jg

    cfg = jg.load_config(preset)
    kw = dict(
        outputs=list(outputs),
        lyapunov_periods=int(cfg.get("lyapunov_periods", 50)),
        **sweep_options(cfg),
    )
    return cfg, jg.dynamics_from_config(cfg), kw
