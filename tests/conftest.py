import os
import shutil
import tempfile

import jax
import numpy as np
import pytest


jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")

CACHE_VARIABLE = "JAXGEAR_TEST_RUN_CACHE"
"""The environment variable that hands the run's compilation cache to its worker processes
and to the commands the tests start."""


def pytest_configure(config):
    """One persistent compilation cache per test run, shared by its processes.

    The first process of a run (pytest itself, or the xdist controller before it starts its
    workers) makes an empty temporary folder and names it in `JAXGEAR_TEST_RUN_CACHE`; the
    workers and every command a test starts inherit it (`JAXGEAR_CACHE`, which the commands
    read) and, through JAX's own variables, every Python process a test starts (notebook
    kernels, the sharded and distributed sweeps' scripts). So a program that two test
    files compile (the preset's simulation, say) is compiled once per run, and every run
    starts from an empty cache: nothing that this machine compiled before (the README job,
    an earlier run) is loaded. The folder is removed when the first process ends, unless
    it was given (`.ci/run` gives one folder to both tiers)."""
    if CACHE_VARIABLE not in os.environ:
        folder = tempfile.mkdtemp(prefix="jaxgear-tests-xla-")
        os.environ[CACHE_VARIABLE] = folder
        config._jaxgear_cache_folder = folder
    folder = os.environ[CACHE_VARIABLE]
    os.environ["JAXGEAR_CACHE"] = folder
    os.environ["JAX_COMPILATION_CACHE_DIR"] = folder
    os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def pytest_unconfigure(config):
    folder = getattr(config, "_jaxgear_cache_folder", None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)
        os.environ.pop(CACHE_VARIABLE, None)


@pytest.fixture(autouse=True)
def _process_settings_restored():
    """Tests that run a command in this process (typer's CliRunner) let it set `XLA_FLAGS`
    (one device per core) and its compilation-cache settings, as the command does for
    itself. Restored after each test: otherwise a later test's subprocesses (distributed
    workers, notebook kernels) inherit those flags and compile other programs."""
    flags = os.environ.get("XLA_FLAGS")
    cache_dir = jax.config.jax_compilation_cache_dir
    min_time = jax.config.jax_persistent_cache_min_compile_time_secs
    yield
    if flags is None:
        os.environ.pop("XLA_FLAGS", None)
    else:
        os.environ["XLA_FLAGS"] = flags
    jax.config.update("jax_compilation_cache_dir", cache_dir)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", min_time)


# --- models that many test files use, built once per process ---


@pytest.fixture(scope="session")
def preset_v0():
    """The `zhang2025_v0` pair model (`dynamics_from_config`), the tests' standard gear
    model: most claims are checked on it because its regimes are documented and stable."""
    import jaxgear as jg

    return jg.dynamics_from_config(jg.load_config("zhang2025_v0"))


@pytest.fixture(scope="session")
def hysteresis_sweeps(preset_v0):
    """`(speeds, up, down)`: brute-force sweeps of `zhang2025_v0` on a 2.5 rpm grid over
    8,750-8,800 rpm round its narrow hysteresis loop, the state carried from point to
    point and settled by 300 mesh periods at each: `up` from the static equilibrium at
    8,750 rpm, `down` from where `up` ended (8,800 rpm, on the other orbit). Each is the
    sweep's dataset (`direction` dropped), `down` in descending speed."""
    import jaxgear as jg

    speeds = np.arange(8750.0, 8800.1, 2.5)
    options = dict(
        mode="continuation",
        direction="up",  # through the values in the order given
        chains=1,
        horizon=jg.Horizon(jg.FixedTransient(300), kept_periods=20, samples_per_period=8),
        lyapunov_periods=0,
        max_period=8,
    )
    up = jg.sweep(preset_v0, "speed", speeds, **options).isel(direction=0)
    top = up["final_state"].values[-1]
    down = jg.sweep(preset_v0, "speed", speeds[::-1], y0=top, **options).isel(direction=0)
    return speeds, up, down


# --- the heaviest files first, so that the two workers of `--dist loadfile` end together ---

FILE_SECONDS = os.path.join(os.path.dirname(__file__), "file_seconds.json")
"""Seconds each test file took in a profiled run (set-up included), written by
`scripts/test_profile.py FOLDER --write-file-seconds`. Only the order of the files depends
on it: a stale or missing table changes how long the run takes, never what it checks."""


def pytest_collection_modifyitems(config, items):
    """Files in decreasing order of their seconds in `FILE_SECONDS` (a file it does not
    list first, as if the heaviest), tests in their order within a file. xdist hands the
    files to the workers in this order (the README's command has
    `--no-loadscope-reorder`), so the longest files start first and the workers finish
    within about the shortest file of each other."""
    import json

    try:
        with open(FILE_SECONDS) as f:
            seconds = json.load(f)
    except FileNotFoundError:
        return
    heaviest = max(seconds.values(), default=0.0) + 1.0
    weight = lambda item: -seconds.get(item.nodeid.split("::")[0], heaviest)
    items.sort(key=weight)  # stable: a file's tests keep their order


# --- where a test's seconds go, when JAXGEAR_TEST_PROFILE names a folder ---

PROFILE_VARIABLE = "JAXGEAR_TEST_PROFILE"
_COMPILE_EVENTS = {
    "/jax/core/compile/jaxpr_trace_duration": "trace_s",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
    "/jax/core/compile/backend_compile_duration": "compile_s",
}


def pytest_runtest_logreport(report):
    """With `JAXGEAR_TEST_PROFILE=FOLDER`, each phase of a test (set-up, call, tear-down)
    and its seconds, appended to `FOLDER/<pid>.phases`: the set-up counts the module and
    session fixtures that `_compile_profile` (itself a set-up step) does not see."""
    folder = os.environ.get(PROFILE_VARIABLE)
    if folder and not hasattr(report, "node"):  # not the xdist controller's copy
        import json

        os.makedirs(folder, exist_ok=True)
        with open(os.path.join(folder, f"{os.getpid()}.phases"), "a") as f:
            row = {"test": report.nodeid, "phase": report.when, "seconds": report.duration}
            f.write(json.dumps(row) + "\n")


@pytest.fixture(autouse=True)
def _compile_profile(request):
    """With `JAXGEAR_TEST_PROFILE=FOLDER`, each test's tracing, lowering and XLA
    compilation seconds (a load from the compilation cache counts as compiling), the
    programs it compiled in over 0.5 s (name, seconds) and its compilation-cache hits are
    appended to `FOLDER/<pid>.jsonl` (summarised by `scripts/test_profile.py`). Off by
    default: it only listens."""
    folder = os.environ.get(PROFILE_VARIABLE)
    if not folder:
        yield
        return
    import json
    import time

    import jax.monitoring

    totals = dict.fromkeys([*_COMPILE_EVENTS.values(), "cache_hits"], 0.0)
    compiled = []

    def on_duration(event, seconds, fun_name=None, **kwargs):
        key = _COMPILE_EVENTS.get(event)
        if key is not None:
            totals[key] += seconds
            if key == "compile_s" and seconds > 0.5:
                compiled.append((fun_name, round(seconds, 2)))

    def on_event(event, **kwargs):
        if event == "/jax/compilation_cache/cache_hits":
            totals["cache_hits"] += 1

    jax.monitoring.register_event_duration_secs_listener(on_duration)
    jax.monitoring.register_event_listener(on_event)
    start = time.perf_counter()
    try:
        yield
    finally:
        totals["wall_s"] = time.perf_counter() - start
        jax.monitoring.unregister_event_duration_listener(on_duration)
        jax.monitoring.unregister_event_listener(on_event)
        os.makedirs(folder, exist_ok=True)
        with open(os.path.join(folder, f"{os.getpid()}.jsonl"), "a") as f:
            row = {"test": request.node.nodeid, **totals, "compiled": compiled}
            f.write(json.dumps(row) + "\n")
