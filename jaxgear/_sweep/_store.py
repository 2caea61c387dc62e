"""A chunked on-disk store of a running sweep, for resuming and for sharing a sweep between
hosts.

Layout of a store directory:

    manifest.json         {"format": 1, "jaxgear_version": "...", "spec": {...},
                           "spec_hash": "..."}
    lock                  held (flock) by the process that is running the sweep
    chunk_000000.npz      the arrays of finished chunk 0 (written atomically)
    chunk_000001.npz      ...

`SweepStore.open(spec)` takes the store's lock, then creates the manifest or checks that an
existing one was written by the same jaxgear version and holds the same spec (parameter
names and values, mode, horizons, tolerances, solver, the fingerprint of the model); another
version or spec is refused with `ValueError` naming what differs, rather than mixed in. The
lock refuses a second process on the same store; only the processes of one multi-process
(`jax.distributed`) run share it, each holding the lock of its own process index. The
operating system releases a lock when its process ends, killed or not. A chunk file appears
only once it is complete (written to a temporary name, then renamed), so a killed process
leaves either a whole chunk or none, and a rerun computes exactly the missing chunks.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np


FORMAT = 1
_CHUNK = re.compile(r"chunk_(\d{6})\.npz$")


def jaxgear_version() -> str:
    """The installed jaxgear version (package metadata)."""
    import importlib.metadata

    try:
        return importlib.metadata.version("jaxgear")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover
        return "0.0.0+unknown"


def spec_hash(spec: dict[str, Any]) -> str:
    """SHA-256 of the canonical JSON text of a sweep spec."""
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


def default_store_path(out: str | os.PathLike) -> Path:
    """The store directory that belongs to an output file: `speed.nc` -> `speed.nc.chunks`."""
    out = Path(out)
    return out.with_name(out.name + ".chunks")


class SweepStore:
    """A directory of finished sweep chunks with a manifest (see the module docstring).

    **Arguments:**

    - `path`: the directory (created when needed).
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._locks: list[int] = []

    @property
    def manifest_path(self) -> Path:
        return self.path / "manifest.json"

    def chunk_path(self, k: int) -> Path:
        return self.path / f"chunk_{k:06d}.npz"

    def open(self, spec: dict[str, Any], *, process_index: int = 0, process_count: int = 1) -> None:
        """Take the lock, then create the store for `spec` or check that it already holds
        `spec`, written by this jaxgear version. The lock is held until `release` (or the
        end of the process); the `process_count` processes of one multi-process run share
        it.

        **Raises:** `ValueError` if another process holds the store, or if it was written
        by another jaxgear version or holds another sweep, naming what differs.
        """
        self._lock(process_index, process_count)
        try:
            self._open(spec)
        except BaseException:
            self.release()
            raise

    def _open(self, spec: dict[str, Any]) -> None:
        digest = spec_hash(spec)
        version = jaxgear_version()
        if self.manifest_path.is_file():
            old = json.loads(self.manifest_path.read_text())
            theirs = old.get("jaxgear_version")
            if theirs != version:
                raise ValueError(
                    f"store {self.path} was written by jaxgear "
                    f"{theirs or '(an unknown version)'}, this is jaxgear {version}; delete it "
                    "or write elsewhere"
                )
            if old.get("spec_hash") != digest or old.get("format") != FORMAT:
                theirs = old.get("spec", {})
                differ = sorted(k for k in {*spec, *theirs} if spec.get(k) != theirs.get(k))
                raise ValueError(
                    f"store {self.path} holds a different sweep (differs in: "
                    f"{', '.join(differ) or 'format'}); delete it or write elsewhere"
                )
            return
        self.path.mkdir(parents=True, exist_ok=True)
        manifest = {"format": FORMAT, "jaxgear_version": version, "spec_hash": digest}
        text = json.dumps({**manifest, "spec": spec}, sort_keys=True)
        tmp = self.path / f".manifest.{os.getpid()}.tmp"
        tmp.write_text(text)
        if self.manifest_path.exists():  # another process got there first
            tmp.unlink()
            return self._open(spec)
        os.replace(tmp, self.manifest_path)

    def _lock(self, process_index: int, process_count: int) -> None:
        """`flock` the lock file: exclusively for one process; shared, plus the lock of its
        own index exclusively, for each process of a multi-process run."""
        import fcntl

        if self._locks:
            return
        self.path.mkdir(parents=True, exist_ok=True)
        wanted = [("lock", fcntl.LOCK_EX if process_count == 1 else fcntl.LOCK_SH)]
        if process_count > 1:
            wanted.append((f"lock.{process_index}", fcntl.LOCK_EX))
        for name, mode in wanted:
            fd = os.open(self.path / name, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, mode | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                self.release()
                raise ValueError(
                    f"store {self.path} is in use by another process (it holds "
                    f"{self.path / name}); wait for it to finish or write elsewhere"
                ) from None
            except OSError:  # a file system without flock: run unlocked
                os.close(fd)
                continue
            self._locks.append(fd)

    def release(self) -> None:
        """Release the lock taken by `open` (the process's end releases it too)."""
        while self._locks:
            os.close(self._locks.pop())

    def finished(self) -> list[int]:
        """Indices of the chunks on disk, sorted."""
        if not self.path.is_dir():
            return []
        found = (_CHUNK.match(p.name) for p in self.path.iterdir())
        return sorted(int(m.group(1)) for m in found if m)

    def write(self, k: int, arrays: dict[str, np.ndarray]) -> None:
        """Write chunk `k` atomically (temporary file, then rename)."""
        tmp = self.path / f".chunk_{k:06d}.{os.getpid()}.tmp.npz"
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.chunk_path(k))

    def read(self, k: int) -> dict[str, np.ndarray]:
        """The arrays of chunk `k`."""
        with np.load(self.chunk_path(k), allow_pickle=False) as z:
            return {name: z[name] for name in z.files}

    def wait_for(self, chunks: list[int], *, poll_s: float = 0.5, timeout_s: float | None = None):
        """Block until the chunks (computed by other processes) are on disk; returns them."""
        start = time.monotonic()
        while True:
            have = set(self.finished())
            if all(k in have for k in chunks):
                return chunks
            if timeout_s is not None and time.monotonic() - start > timeout_s:
                raise TimeoutError(f"store {self.path}: chunks still missing after {timeout_s} s")
            time.sleep(poll_s)

    def remove(self) -> None:
        """Delete the store directory."""
        shutil.rmtree(self.path, ignore_errors=True)
