"""Sweeps and files: outputs that cannot be written are refused before any computing; a
store written by another jaxgear version, or in use by another process, is refused; NaN
swept values are refused up front. Nothing here computes a sweep point."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_refused
from typer.testing import CliRunner

import jaxgear as jg
from jaxgear._cli._app import app
from jaxgear._sweep._store import SweepStore
from jaxgear._sweep._sweeps import sweep


ROOT = Path(__file__).parents[1]
SPEC = {"parameters": ["speed"], "values": [[3000.0, 4000.0]], "mode": "independent"}
SWEEP = ["sweep", "speed", "3000", "4000", "--points", "2", "--preset", "zhang2025_v0"]


@pytest.mark.parametrize(
    "args, option",
    [
        ([*SWEEP, "--out", "{missing}/s.nc"], "--out"),
        ([*SWEEP, "--out", "{dir}"], "--out"),
        ([*SWEEP, "--out", "{tmp}/s.nc", "--plot", "{missing}/s.png"], "--plot"),
        ([*SWEEP, "--out", "{tmp}/s.nc", "--plot", "{tmp}/s.nc4"], "--plot"),
        (["simulate", "--preset", "zhang2025_v0", "--out", "{missing}/r.png"], "--out"),
        (["simulate", "--preset", "zhang2025_v0", "--out", "{tmp}/r"], "--out"),
        (["modes", "--preset", "zhang2025_v0", "--out", "{dir}"], "--out"),
        (["tvms", "--preset", "zhang2025_v0", "--parts", "{missing}/p.png"], "--parts"),
        (["optimize", "--preset", "zhang2025_v0", "--out", "{missing}/h.json"], "--out"),
        (["optimize", "--preset", "zhang2025_v0", "--plot", "{tmp}/h.txt"], "--plot"),
    ],
)
def test_unwritable_output_is_refused_before_computing(args, option, tmp_path):
    (tmp_path / "adir").mkdir()
    where = {"missing": tmp_path / "no" / "such", "dir": tmp_path / "adir", "tmp": tmp_path}
    args = [a.format(**where) for a in args]
    assert_refused(CliRunner().invoke(app, args), option)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir"]  # nothing written


def test_store_written_by_another_version_isassert_refused(tmp_path):
    store = SweepStore(tmp_path / "s")
    store.open(SPEC)
    store.release()
    manifest = json.loads(store.manifest_path.read_text())
    assert manifest["jaxgear_version"] == jg.__version__
    store.open(SPEC)  # the same version and spec: accepted
    store.release()
    manifest["jaxgear_version"] = "0.0.1"
    store.manifest_path.write_text(json.dumps(manifest))
    with pytest.raises(
        ValueError, match=f"written by jaxgear 0.0.1, this is jaxgear {jg.__version__}"
    ):
        store.open(SPEC)
    del manifest["jaxgear_version"]  # a store from before the version was recorded
    store.manifest_path.write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"written by jaxgear \(an unknown version\)"):
        store.open(SPEC)
    # a refusal releases the lock
    other = SweepStore(store.path)
    other._lock(0, 1)
    other.release()


def test_a_store_in_use_isassert_refused(tmp_path):
    """Two openings of one store's lock conflict even within one process (`flock` locks
    belong to the open file), so this needs no second process and no waiting."""
    first, second = SweepStore(tmp_path / "s"), SweepStore(tmp_path / "s")
    first.open(SPEC)
    with pytest.raises(ValueError, match="is in use by another process"):
        second.open(SPEC)
    first.release()
    second.open(SPEC)  # free again
    second.release()


def test_a_store_in_use_is_refused_to_another_process(tmp_path):
    store = SweepStore(tmp_path / "s")
    store.open(SPEC)
    child = textwrap.dedent(
        f"""
        from jaxgear._sweep._store import SweepStore
        try:
            SweepStore({str(store.path)!r}).open({SPEC!r})
        except ValueError as error:
            print("refused:", error)
        """
    )
    try:
        done = subprocess.run(
            [sys.executable, "-c", child], capture_output=True, text=True, timeout=300, cwd=ROOT
        )
    finally:
        store.release()
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.startswith(f"refused: store {store.path} is in use by another process")


def test_the_processes_of_one_multi_process_run_share_a_store(tmp_path):
    path = tmp_path / "s"
    zero, one = SweepStore(path), SweepStore(path)
    zero.open(SPEC, process_index=0, process_count=2)
    one.open(SPEC, process_index=1, process_count=2)  # the documented multi-host case
    with pytest.raises(ValueError, match=r"in use by another process \(it holds .*lock\)"):
        SweepStore(path).open(SPEC)  # a one-process run meanwhile
    with pytest.raises(ValueError, match=r"in use by another process \(it holds .*lock\.0\)"):
        SweepStore(path).open(SPEC, process_index=0, process_count=2)  # index 0 twice
    zero.release()
    one.release()
    SweepStore(path).open(SPEC)


def test_nan_swept_value_is_refused_up_front(tmp_path):
    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    with pytest.raises(ValueError, match="values of 'speed' must be finite, got nan at index 1"):
        sweep(model, "speed", [3000.0, np.nan, 5000.0], store=tmp_path / "s")
    with pytest.raises(ValueError, match="values of 'backlash' must be finite, got inf"):
        sweep(model, "speed", [3000.0], grid=("backlash", [0.0, np.inf]))
    assert not (tmp_path / "s").exists()
    out = tmp_path / "s.nc"
    for args, message in (
        (["sweep", "speed", "nan", "4000"], "START: expected a finite number, got 'nan'"),
        (["sweep", "speed", "3000", "4000", "--grid", "backlash", "0", "inf"], "--grid STOP"),
    ):
        result = CliRunner().invoke(app, [*args, "--preset", "zhang2025_v0", "--out", str(out)])
        assert_refused(result, message)
    assert list(tmp_path.iterdir()) == []
