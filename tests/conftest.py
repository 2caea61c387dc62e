import os

import jax
import pytest


jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")
# No persistent compilation cache in the tests, in this process or the commands they start:
# a program cached by an earlier run (of the README job, say, with the command line's XLA
# flags) would be loaded instead of compiled, and its results differ in the last digits
# from a fresh compilation; the tests must not depend on what this machine ran before.
os.environ["JAXGEAR_CACHE"] = ""


@pytest.fixture(autouse=True)
def _process_settings_restored():
    """Tests that run a command in this process (typer's CliRunner) let it set `XLA_FLAGS`
    (one device per core, 512-bit vectors) and a persistent compilation cache, as the
    command does for itself. Restored after each test: otherwise a later test's
    subprocesses (distributed workers, notebook kernels) inherit those flags, compile other
    programs and differ from this process in the last digits, and later compilations here
    go through a cache."""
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
