"""The plan of a sweep, `plan[chunk, step, lane]` of point indices (independent points, or
continuation chains up and down the range with warm-up points), and its progress bar.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence

import numpy as np


# ----------------------------------------------------------------------------------------
# Plans
# ----------------------------------------------------------------------------------------


@dataclasses.dataclass
class _Plan:
    """`index[chunk, step, lane]`: flat point index (into the grid), `keep` whether that
    evaluation is a result (not padding or warm-up), `restart` whether the lane starts
    afresh, `route[lane]`: the position of the lane's direction in the sweep's directions
    (`[up]`, `[down]` or `[up, down]`; 0 for independent points)."""

    index: np.ndarray
    keep: np.ndarray
    restart: np.ndarray
    route: np.ndarray
    continued: bool  # carry states from one chunk to the next

    @property
    def n_chunks(self) -> int:
        return self.index.shape[0]


def _round_up(n: int, m: int) -> int:
    return -(-n // m) * m


def _independent_plan(
    n_points: int, chunk_size: int, n_devices: int, *, rounded: bool = False
) -> _Plan:
    """Chunks of equal size; within a chunk, device `d` (a contiguous block of lanes under
    `shard_map`) takes points `d, d + n_devices, ...`, so each device gets a like share of
    slow and fast points. `rounded` (for the queue engine, which leaves the padding out):
    the points of a chunk rounded up to a power of two, but not past `chunk_size`, so that
    sweeps of other sizes share one compiled chunk."""
    n_chunks = -(-n_points // max(1, min(chunk_size, n_points)))
    lanes = -(-n_points // n_chunks)
    if rounded:
        lanes = min(1 << (lanes - 1).bit_length(), chunk_size)  # lanes <= chunk_size
        n_chunks = -(-n_points // lanes)
    lanes = _round_up(lanes, n_devices)
    flat = np.arange(n_chunks * lanes).reshape(n_chunks, lanes // n_devices, n_devices)
    flat = np.swapaxes(flat, 1, 2).reshape(n_chunks, 1, lanes)
    keep = flat < n_points
    index = np.minimum(flat, n_points - 1)
    return _Plan(
        index=index,
        keep=keep,
        restart=np.ones_like(index, dtype=bool),
        route=np.zeros(lanes, dtype=np.int64),
        continued=False,
    )


def _continuation_plan(
    n1: int,
    n2: int,
    directions: Sequence[int],
    chains: int,
    overlap: int,
    chunk_steps: int,
    n_devices: int,
) -> _Plan:
    """Chains along the first parameter, one set per value of the second and per
    direction. Each chain covers a contiguous segment and starts `overlap` points before
    it (warm-up points, not kept), continuing from a fresh start at its first point."""
    chains = max(1, min(chains, n1))
    length = -(-n1 // chains)
    chains = -(-n1 // length)
    overlap = max(0, min(overlap, n1 - length))
    sequences, keeps, routes = [], [], []
    for route, d in enumerate(directions):
        order = np.arange(n1) if d == 0 else np.arange(n1)[::-1]
        for i2 in range(n2):
            for c in range(chains):
                lo, hi = c * length, min((c + 1) * length, n1)
                pos = np.arange(lo - overlap, lo + length)
                keep = (pos >= lo) & (pos < hi)
                pos = np.clip(pos, 0, n1 - 1)
                sequences.append(order[pos] * n2 + i2)
                keeps.append(keep)
                routes.append(route)
    lanes = _round_up(len(sequences), n_devices)
    while len(sequences) < lanes:  # padding lanes repeat the last one, nothing kept
        sequences.append(sequences[-1])
        keeps.append(np.zeros_like(keeps[-1]))
        routes.append(routes[-1])
    seq = np.stack(sequences, 1)  # (steps, lanes)
    keep = np.stack(keeps, 1)
    steps = seq.shape[0]
    chunk_steps = max(1, min(chunk_steps, steps))
    total = _round_up(steps, chunk_steps)
    pad = total - steps  # padding steps repeat the last point, nothing kept
    seq = np.concatenate([seq, np.repeat(seq[-1:], pad, 0)])
    keep = np.concatenate([keep, np.zeros((pad, lanes), bool)])
    restart = np.zeros_like(keep)
    restart[0] = True
    n_chunks = total // chunk_steps
    shape = (n_chunks, chunk_steps, lanes)
    return _Plan(
        seq.reshape(shape), keep.reshape(shape), restart.reshape(shape), np.asarray(routes), True
    )


# ----------------------------------------------------------------------------------------
# Progress
# ----------------------------------------------------------------------------------------


class Progress:
    """A progress bar of the points done on `stream` (stderr by default), with the rate,
    the time taken and the time left (`rich.progress`; on a stream that is not a terminal,
    one line when it closes)."""

    def __init__(self, total: int, *, done: int = 0, stream=None, label: str = "sweep"):
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress as Bar,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        resumed = f" ({done} from store)" if done else ""
        self._bar = Bar(
            TextColumn(f"{label}{resumed}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("points, {task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
            console=Console(file=sys.stderr if stream is None else stream),
        )
        self._task = self._bar.add_task(label, total=total, completed=done, rate="")
        self._bar.start()

    def update(self, n: int) -> None:
        """`n` more points done."""
        self._bar.advance(self._task, n)
        speed = self._bar.tasks[0].speed
        self._bar.update(self._task, rate=f"{speed:.3g} points/s" if speed else "")

    def close(self) -> None:
        self._bar.stop()
