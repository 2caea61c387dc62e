"""Resuming: a sweep killed (SIGKILL) after its first chunk reaches the store is rerun by the
same command, and the result equals an uninterrupted run, with no chunk lost, recomputed
or duplicated. Both an independent and a continuation sweep (whose chunks carry state).

The kill is deterministic: the child's progress callback, which the sweep calls once a chunk
is on disk, sends SIGKILL to its own process after the first chunk. Nothing polls or waits
on the clock, so the result does not depend on the machine's speed or load."""

import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import xarray as xr

from jaxgear._sweep._store import SweepStore
from jaxgear._sweep._sweeps import load_sweep


ROOT = Path(__file__).parents[1]
SCRIPT = textwrap.dedent(
    """
    import os, signal, sys
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import jaxgear as jg
    from jaxgear._config._dynamics_config import dynamics_from_config
    from jaxgear._sweep._sweeps import save_sweep, sweep
    store, out, mode, action = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
    kill_after_first = action == ["kill-after-first-chunk"]
    model = dynamics_from_config(jg.load_config("zhang2025_v0"))
    horizon = jg.Horizon(jg.FixedTransient(10), kept_periods=12, samples_per_period=4)
    kw = dict(horizon=horizon, lyapunov_periods=2, lyapunov_transient=1, chunk_size=2,
              chains=1, chunk_steps=1, overlap=1)
    if mode == "continuation":
        kw.update(mode="continuation", direction="both")
    done = []

    def progress(d, t):
        done.append(d)
        if kill_after_first:
            os.kill(os.getpid(), signal.SIGKILL)  # a real kill, mid-way through the sweep

    speeds = np.linspace(8000.0, 12000.0, 6)
    ds = sweep(model, "speed", speeds, store=store, progress=progress, **kw)
    save_sweep(ds, out)
    print("computed", len(done))
    if action[:1] == ["then-uninterrupted"]:  # into a new store, with the compiled program
        save_sweep(sweep(model, "speed", speeds, store=action[1], **kw), action[2])
    """
)


def _run(script, store, out, mode, *extra):
    return subprocess.run(
        [sys.executable, str(script), str(store), str(out), mode, *extra],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )


@pytest.mark.parametrize(
    "mode",
    [
        "independent",
        pytest.param(
            "continuation",
            marks=pytest.mark.slow(
                repeats="test_sweep_resume.py::test_killed_sweep_resumes_to_the_same_result"
            ),
        ),
    ],
)
def test_killed_sweep_resumes_to_the_same_result(tmp_path, mode):
    script = tmp_path / "run.py"
    script.write_text(SCRIPT)
    store = SweepStore(tmp_path / "store")
    killed = _run(script, store.path, tmp_path / "x.nc", mode, "kill-after-first-chunk")
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    assert not (tmp_path / "x.nc").exists()
    before = {k: store.chunk_path(k).stat().st_mtime_ns for k in store.finished()}
    n_chunks = 3 if mode == "independent" else 6
    assert list(before) == [0]  # killed mid-way, after exactly one chunk
    fresh = ("then-uninterrupted", tmp_path / "fresh_store", tmp_path / "fresh.nc")
    resumed = _run(script, store.path, tmp_path / "resumed.nc", mode, *fresh)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    # the chunks found were not recomputed; exactly the missing ones were
    assert {k: store.chunk_path(k).stat().st_mtime_ns for k in before} == before
    assert store.finished() == list(range(n_chunks))
    assert f"computed {n_chunks - len(before)}" in resumed.stdout
    # the same sweep uninterrupted, run after the resumed one in its process
    assert SweepStore(tmp_path / "fresh_store").finished() == list(range(n_chunks))
    xr.testing.assert_identical(
        load_sweep(tmp_path / "resumed.nc"), load_sweep(tmp_path / "fresh.nc")
    )
