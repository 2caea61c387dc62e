"""Progress within a chunk: with `progress_steps` the queue engine runs each chunk's queues
in several compiled calls and reports between them. Counted calls, no clock: the callback
is called more than once within the chunk, its values rise to the total, and the dataset is
identical, bit for bit, to the one of a sweep that runs each chunk in one program."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import equinox as eqx
import numpy as np
import pytest
import xarray as xr

import jaxgear as jg
from jaxgear._config._dynamics_config import dynamics_from_config
from jaxgear._sweep._sweeps import sweep


ROOT = Path(__file__).parents[1]
OPTIONS = dict(
    horizon=jg.Horizon(jg.FixedTransient(10), kept_periods=12, samples_per_period=4),
    max_period=8,
    lyapunov_periods=3,
    lyapunov_transient=1,
    outputs=("y1", "dte"),
    engine=jg.Queue(lanes=2),
)
SPEEDS = np.linspace(5000.0, 12000.0, 6)


@pytest.fixture(scope="module")
def model():
    return dynamics_from_config(jg.load_config("zhang2025_v0"))


@pytest.fixture(scope="module")
def whole(model):
    """One chunk of 6 points, run in one program (no progress within it)."""
    return sweep(model, "speed", SPEEDS, chunk_size=6, **OPTIONS)


def test_progress_within_a_chunk_gives_the_same_dataset(model, whole):
    calls = []
    ds = sweep(
        model,
        "speed",
        SPEEDS,
        chunk_size=6,
        progress=lambda done, total: calls.append((done, total)),
        progress_steps=50,
        **OPTIONS,
    )
    done = [d for d, _ in calls]
    assert {t for _, t in calls} == {6}
    assert len(calls) > 2  # one chunk: all but the last call are within it
    assert all(0 < d < 6 for d in done[:-1]) and done[-1] == 6
    assert done == sorted(set(done))  # rising, never twice the same value
    xr.testing.assert_identical(ds, whole)


# 63 s in CI; the segments' equality and the resume tests run by default
@pytest.mark.slow(
    repeats="test_sweep_progress.py::test_progress_within_a_chunk_gives_the_same_dataset"
)
def test_chunks_in_segments_and_a_resumed_store(model, whole, tmp_path):
    """Three chunks of two points in segments, the first one from a store written by a
    sweep without segments: the chunk-end calls stay integers, the dataset the same."""
    first = sweep(model, "speed", SPEEDS, chunk_size=2, store=tmp_path / "s", **OPTIONS)
    calls = []
    again = sweep(
        model,
        "speed",
        SPEEDS,
        chunk_size=2,
        store=tmp_path / "s",
        progress=lambda done, total: calls.append(done),
        progress_steps=40,
        **OPTIONS,
    )
    assert calls == []  # every chunk came from the store
    xr.testing.assert_identical(again, first)
    fresh = sweep(
        model,
        "speed",
        SPEEDS,
        chunk_size=2,
        progress=lambda done, total: calls.append(done),
        progress_steps=40,
        **OPTIONS,
    )
    assert [d for d in calls if d == int(d)][-3:] == [2, 4, 6] and len(calls) > 3
    xr.testing.assert_identical(fresh, first)
    for name in whole.data_vars:  # chunking does not change a point's values either
        np.testing.assert_array_equal(fresh[name].values, whole[name].values)


def test_progress_steps_is_checked(model):
    with pytest.raises(ValueError, match="progress_steps"):
        sweep(model, "speed", SPEEDS, progress_steps=0, **OPTIONS)


SHARDED = textwrap.dedent(
    """
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np, xarray as xr
    import jaxgear as jg
    from jaxgear._config._dynamics_config import dynamics_from_config
    from jaxgear import FixedTransient, Horizon, Queue
    from jaxgear._sweep._sweeps import sweep
    model = dynamics_from_config(jg.load_config("zhang2025_v0"))
    kw = {options}
    speeds = np.linspace(5000.0, 12000.0, 8)
    whole = sweep(model, "speed", speeds, chunk_size=8, **kw)
    calls = []
    parts = sweep(model, "speed", speeds, chunk_size=8, progress_steps=40,
                  progress=lambda d, t: calls.append(d), **kw)
    xr.testing.assert_identical(parts, whole)
    assert len(calls) > 2 and calls[-1] == 8, calls
    print("identical", len(jax.devices()), len(calls))
    """
)


@pytest.mark.slow(
    repeats="test_sweep_progress.py::test_progress_within_a_chunk_gives_the_same_dataset"
)
def test_progress_within_a_chunk_sharded_over_two_devices(tmp_path):
    """The CLI's case: the stages under `shard_map` over two host devices."""
    script = tmp_path / "sharded.py"
    script.write_text(SHARDED.format(options=eqx.tree_pformat(OPTIONS, width=10**6)))
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    run = subprocess.run(
        [sys.executable, str(script)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=600,  # a hang guard only
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout.split()[:2] == ["identical", "2"]


# 54 s in CI; the same equality through sweep() runs by default
@pytest.mark.slow(
    repeats="test_sweep_progress.py::test_progress_within_a_chunk_gives_the_same_dataset"
)
def test_cli_progress_steps_gives_the_same_dataset(tmp_path):
    """`jaxgear sweep --progress-steps N`: the bar moves within the chunk; the dataset is
    the one without the option."""
    from typer.testing import CliRunner

    from jaxgear._cli._app import app
    from jaxgear._sweep._sweeps import load_sweep

    command = "sweep speed 6000 11000 --points 4 --preset zhang2025_v0 --transient-periods 10"
    command += " --kept-periods 12 --samples-per-period 4 --lyapunov-periods 3 --lanes 2"
    runs = {}
    for name, extra in (("whole", []), ("segments", ["--progress-steps", "40"])):
        out = tmp_path / f"{name}.nc"
        result = CliRunner().invoke(app, [*command.split(), "--out", str(out), *extra])
        assert result.exit_code == 0, result.output
        runs[name] = load_sweep(out)
    xr.testing.assert_identical(runs["segments"], runs["whole"])
