"""Lazy re-exports (PEP 562) for jaxgear's packages.

A package names its public objects in one `if TYPE_CHECKING:` block of imports, which type
checkers and readers take as plain re-exports; `lazy_exports` turns that block into the
package's `__getattr__`, which imports a name's module when the name is first looked up. So
`import jaxgear` and `jaxgear --version` load no JAX, and a command imports only the modules
it uses.
"""

import ast
import importlib
import sys
from collections.abc import Callable
from pathlib import Path


def exports(file: str) -> dict[str, str]:
    """Public name -> its relative module (`"._sweeps"`), from the imports in the first
    `if` block of the `__init__.py` at `file`."""
    tree = ast.parse(Path(file).read_text(encoding="utf-8"))
    block = next(node for node in tree.body if isinstance(node, ast.If))
    return {
        alias.asname or alias.name: "." * node.level + (node.module or "")
        for node in block.body
        if isinstance(node, ast.ImportFrom)
        for alias in node.names
    }


def lazy_exports(package: str, file: str) -> tuple[Callable, Callable, list[str]]:
    """`(__getattr__, __dir__, __all__)` of `package` (its `__name__`), from `exports`."""
    names = exports(file)

    def __getattr__(name: str):
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module, package), name)
        setattr(sys.modules[package], name, value)  # found directly from now on
        return value

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *names})

    return __getattr__, __dir__, sorted(names)
