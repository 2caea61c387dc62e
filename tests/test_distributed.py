"""A sweep split between two JAX processes (`jax.distributed`, on this CPU machine): each
computes its share of the chunks into a shared store and both return the dataset of a
single-process run."""

import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import equinox as eqx
import numpy as np
import pytest

import jaxgear as jg
from jaxgear._sweep._sweeps import sweep


ROOT = Path(__file__).parents[1]
SPEEDS = np.linspace(3000.0, 16000.0, 8)
OPTIONS = dict(
    chunk_size=2,
    horizon=jg.Horizon(jg.FixedTransient(10), kept_periods=12, samples_per_period=4),
    lyapunov_periods=3,
    lyapunov_transient=1,
)
SOURCE = eqx.tree_pformat(OPTIONS, width=10**6)  # on one line: the worker's source
WORKER = textwrap.dedent(
    f"""
    import sys
    import jax

    port, pid, store, out = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
    jax.distributed.initialize(
        coordinator_address=f"127.0.0.1:{{port}}", num_processes=2, process_id=pid
    )
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import jaxgear as jg
    from jaxgear import FixedTransient, Horizon

    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    computed = []
    ds = jg.sweep(
        model, "speed", np.array({SPEEDS.tolist()}), store=store,
        progress=lambda done, total: computed.append(done), **{SOURCE}
    )
    jg.save_sweep(ds, out)
    index, count = jax.process_index(), jax.process_count()
    print(f"process {{index}} of {{count}} computed {{len(computed)}} chunks")
    """
)


def _port_taken(stderr: str) -> bool:
    """Whether a worker failed because the coordinator's port was in use."""
    return "Address already in use" in stderr or "Failed to add port" in stderr


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# 33 s: two processes and their start-up
@pytest.mark.slow(
    repeats="test_sweep.py::test_sharded_sweep_in_a_subprocess_equals_simulate_at_every_point"
)
def test_two_processes_share_a_sweep(tmp_path):
    script = tmp_path / "worker.py"
    script.write_text(WORKER)
    # the workers compile the same programs as this process: no XLA flags of their own
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    out = [tmp_path / f"out{i}.nc" for i in range(2)]
    for attempt in range(3):  # a fresh port when another process took the free one first
        store, port = tmp_path / f"store{attempt}", str(_free_port())
        procs = [
            subprocess.Popen(
                [sys.executable, str(script), port, str(i), str(store), str(out[i])],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                cwd=ROOT,
                env=env,
            )
            for i in range(2)
        ]
        logs = [p.communicate(timeout=600) for p in procs]  # a hang guard only
        if not any(_port_taken(err) for _, err in logs):
            break
    for p, (_, err) in zip(procs, logs, strict=True):
        assert p.returncode == 0, err[-3000:]
    # 4 chunks: each process computed 2 of them and read the other 2 from the store
    assert [log[0].strip().splitlines()[-1] for log in logs] == [
        "process 0 of 2 computed 2 chunks",
        "process 1 of 2 computed 2 chunks",
    ]
    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0"))
    alone = sweep(model, "speed", SPEEDS, **OPTIONS)
    for i in range(2):
        shared = jg.load_sweep(tmp_path / f"out{i}.nc")
        np.testing.assert_array_equal(shared["motion"].values, alone["motion"].values)
        np.testing.assert_allclose(
            shared["poincare_y1"].values, alone["poincare_y1"].values, rtol=1e-12, atol=1e-18
        )
