"""Compiled programs kept on disk, so that a later process neither traces nor compiles them.

JAX's persistent compilation cache (`jax_compilation_cache_dir`) skips compiling a program
it has seen, but its key is a hash of the lowered program, so every process still traces
and lowers the program first: for the sweep's chunk, about 1.5 s of a warm start of the
README's main job. A `ProgramCache` keeps the compiled executable itself
(`jax.experimental.serialize_executable`) under a key that names everything the program is
made from: the caller's description of its static parts, the shapes and dtypes of its
arguments, the source of jaxgear, the versions of jax, jaxlib, equinox and diffrax, the
backend, the devices and `XLA_FLAGS`. Any change to one of these gives another key, so a
stale program is never run; an entry that cannot be read is compiled again and replaced.

The entries are pickles holding executables, as trusted as the cache directory they are in:
load none from a directory that others can write to.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from collections.abc import Callable
from pathlib import Path

import jax


class ProgramCache:
    """Compiled programs in `directory`, loaded or compiled and kept there by `compiled`."""

    def __init__(self, directory: str | os.PathLike):
        self.directory = Path(directory)
        self._programs: dict[str, jax.stages.Compiled] = {}

    def compiled(self, name: str, key: str, function: Callable, *args) -> jax.stages.Compiled:
        """`jax.jit(function)` compiled for `args`, from the directory if it holds it.

        **Arguments:**

        - `name`: the program's name (the start of its file name).
        - `key`: a text naming everything `function` depends on besides the shapes and
          dtypes of `args` (its static options and structure), the same in every process.
        - `function`, `args`: the program and arguments of the shapes it is compiled for.

        **Returns:** a `jax.stages.Compiled`, to be called with arguments like `args`.
        """
        digest = hashlib.sha256(_full_key(name, key, args).encode()).hexdigest()[:40]
        if digest in self._programs:
            return self._programs[digest]
        path = self.directory / f"{name}-{digest}.pickle"
        compiled = _load(path)
        if compiled is None:
            compiled = jax.jit(function).lower(*args).compile()
            _save(compiled, path)
        self._programs[digest] = compiled
        return compiled


def _load(path: Path) -> jax.stages.Compiled | None:
    from jax.experimental.serialize_executable import deserialize_and_load

    try:
        data, in_tree, out_tree = pickle.loads(path.read_bytes())
        return deserialize_and_load(data, in_tree, out_tree)
    except FileNotFoundError:
        return None
    except Exception:  # written by a process that was killed, or unreadable: compile again
        return None


def _save(compiled: jax.stages.Compiled, path: Path) -> None:
    """Write `compiled` to `path` atomically; a program that cannot be serialised or a
    directory that cannot be written is skipped (the program still runs)."""
    from jax.experimental.serialize_executable import serialize

    try:
        data = pickle.dumps(serialize(compiled))
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except (OSError, ValueError, NotImplementedError, pickle.PicklingError, TypeError):
        pass


def _full_key(name: str, key: str, args) -> str:
    import importlib.metadata

    leaves, treedef = jax.tree_util.tree_flatten(args)
    avals = [(tuple(x.shape), str(x.dtype), bool(getattr(x, "weak_type", False))) for x in leaves]
    devices = jax.local_devices()
    versions = {}
    for package in ("jax", "jaxlib", "equinox", "diffrax"):
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:  # pragma: no cover
            versions[package] = None
    return json.dumps(
        {
            "name": name,
            "key": key,
            "arguments": [str(treedef), avals],
            "source": _source_hash(),
            "versions": versions,
            "backend": [devices[0].client.platform, devices[0].client.platform_version],
            "devices": [[d.id, d.device_kind] for d in devices],
            "x64": bool(jax.config.jax_enable_x64),
            "xla_flags": os.environ.get("XLA_FLAGS", ""),
        },
        sort_keys=True,
    )


_SOURCE_HASH: list[str] = []


def _source_hash() -> str:
    """SHA-256 of jaxgear's Python source files (an edited checkout gives another key)."""
    if not _SOURCE_HASH:
        h = hashlib.sha256()
        root = Path(__file__).parent
        for file in sorted(root.rglob("*.py")):
            h.update(str(file.relative_to(root)).encode())
            h.update(file.read_bytes())
        _SOURCE_HASH.append(h.hexdigest())
    return _SOURCE_HASH[0]


def describes_reliably(text: str) -> bool:
    """Whether `text` (a repr of a program's static parts) names them the same in every
    process and for no other values: not when it shows a function or an object by its
    address, whose code or state a repr does not show."""
    return "<function" not in text and " at 0x" not in text and "<lambda" not in text
