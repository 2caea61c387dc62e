import os
import shutil
import tempfile

import jax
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
    read). So a program that two test files compile (the preset's simulation, say) is
    compiled once per run, and every run starts from an empty cache: nothing that this
    machine compiled before (the README job, an earlier run) is loaded. The folder is
    removed when the first process ends."""
    if CACHE_VARIABLE not in os.environ:
        folder = tempfile.mkdtemp(prefix="jaxgear-tests-xla-")
        os.environ[CACHE_VARIABLE] = folder
        config._jaxgear_cache_folder = folder
    folder = os.environ[CACHE_VARIABLE]
    os.environ["JAXGEAR_CACHE"] = folder
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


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
