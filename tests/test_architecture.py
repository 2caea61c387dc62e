"""The package's layout: every private module sits in the subpackage of its domain, data
flows one way (no module imports a higher layer, not even inside a function), only the leaves
import matplotlib, and each core subpackage re-exports what `jaxgear` exports from it."""

import ast
from pathlib import Path

import pytest

import jaxgear


PACKAGE = Path(jaxgear.__file__).parent
LAYERS = {
    "_parameters": 0,
    "_custom_types": 0,
    "_elementary": 0,
    "_lazy": 0,
    "_geometry": 1,
    "_stiffness": 2,
    "_dynamics": 3,
    "_config": 4,
    "planetary": 5,
    "_solve": 4,
    "_analysis": 5,
    "_sweep": 6,
    "_multistability": 7,
    "_design": 8,
    "_plot": 9,
    "plot": 9,
    "_cli": 10,
}
LEAVES = {"_plot", "plot", "_cli"}


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts[0] in ("__init__", "__main__"):
            continue
        yield path, parts


def _imports(path: Path, parts: tuple[str, ...]):
    """(top-level part of jaxgear it imports, line) for every import, nested ones too."""
    package = parts[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(package[: len(package) - (node.level - 1)])
                target = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == "jaxgear":
                target = node.module.split(".")[1:]
            else:
                yield node.module.split(".")[0] if node.module else "", node.lineno, False
                continue
            if not target:  # `from . import __version__`
                continue
            yield target[0], node.lineno, True
        elif isinstance(node, ast.Import):
            for alias in node.names:
                top = alias.name.split(".")
                if top[0] == "jaxgear" and len(top) > 1:
                    yield top[1], node.lineno, True
                else:
                    yield top[0], node.lineno, False


def test_every_private_module_is_in_a_subpackage():
    flat = [parts[0] for _, parts in _modules() if len(parts) == 1]
    assert set(flat) <= {
        "_parameters",
        "_custom_types",
        "_elementary",
        "_lazy",
        "plot",
        "planetary",
    }
    assert {parts[0] for _, parts in _modules()} <= set(LAYERS)


@pytest.mark.parametrize(
    "path, parts", list(_modules()), ids=lambda x: "/".join(x) if isinstance(x, tuple) else ""
)
def test_no_module_imports_a_higher_layer_or_matplotlib_outside_the_leaves(path, parts):
    layer = LAYERS[parts[0]]
    for target, line, internal in _imports(path, parts):
        where = f"{path.relative_to(PACKAGE)}:{line}"
        if internal:
            assert LAYERS[target] <= layer, f"{where} imports the higher layer {target}"
        elif target == "matplotlib":
            assert parts[0] in LEAVES, f"{where} imports matplotlib outside the plots and the CLI"


def test_core_subpackages_re_export_what_jaxgear_exports_from_them():
    init = ast.parse((PACKAGE / "__init__.py").read_text())
    for node in init.body:
        if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module in LAYERS:
            sub = __import__(f"jaxgear.{node.module}", fromlist=["_"])
            for alias in node.names:
                assert getattr(sub, alias.name) is getattr(jaxgear, alias.name)


# --- dispatch on a model's class ---

MODEL_NAMES = {"model", "base", "train", "pair", "system", "systems", "vector_field"}
"""The names a model or its nondimensional system goes by above the model layer."""

OPTION_NAMES = {"engine", "method", "contact", "damping", "target", "robust", "choice"}
"""The names an option object goes by above the model layer (sweep engines, orbit methods,
dead zones and mesh damping, calibration targets, attractor choices): their methods carry
their behaviour, so no code above the models tests their classes either."""

ABOVE_THE_MODELS = ("_solve", "_analysis", "_sweep", "_multistability", "_design")

STILL_DISPATCHING: dict[str, int] = {}
"""The modules that still test a model's class, and how many times: the list may only
shrink (the model interface of docs/architecture.md replaces each test)."""


def _refusals(tree: ast.AST) -> set[int]:
    """The ids of the calls that are the whole test of an `if` that only raises (`if not
    isinstance(x, T): raise ValueError(...)`), and of `type(x)` in `type(x).__name__`:
    refusing bad input, or naming a class in a message, is not dispatch."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and len(node.body) == 1 and isinstance(node.body[0], ast.Raise):
            test = node.test.operand if isinstance(node.test, ast.UnaryOp) else node.test
            out.add(id(test))
        elif isinstance(node, ast.Attribute) and node.attr == "__name__":
            out.add(id(node.value))  # `type(x).__name__` names a class in a message
    return out


def _dispatches(path: Path, names=MODEL_NAMES | OPTION_NAMES) -> list[str]:
    """`isinstance`, `type`, `hasattr` and `getattr(..., default)` applied to a model, its
    system or an option (a name in `names`, or `self.<name>`), as `line: call`; refusals
    of bad input (`_refusals`) are not counted."""
    found = []
    tree = ast.parse(path.read_text())
    refusals = _refusals(tree)
    for node in ast.walk(tree):
        if id(node) in refusals:
            continue
        if not (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in ("isinstance", "type", "hasattr", "getattr")
            and node.args
        ):
            continue
        if node.func.id == "getattr" and len(node.args) < 3:
            continue  # getattr(model, name) without a default reads a member every model has
        target = node.args[0]
        if isinstance(target, ast.Attribute) and isinstance(target.value, ast.Name):
            name = target.attr if target.value.id == "self" else None
        else:
            name = target.id if isinstance(target, ast.Name) else None
        if name in names:
            found.append(f"{node.lineno}: {node.func.id}({name}, ...)")
    return found


def test_no_layer_above_the_models_dispatches_on_a_model_or_option_class():
    found = {}
    for sub in ABOVE_THE_MODELS:
        for path in sorted((PACKAGE / sub).glob("*.py")):
            calls = _dispatches(path)
            if calls:
                found[str(path.relative_to(PACKAGE))] = calls
    new = {m: c for m, c in found.items() if len(c) > STILL_DISPATCHING.get(m, 0)}
    assert not new, f"new tests of a model's or an option's class (use its methods): {new}"
    assert {m: len(c) for m, c in found.items()} == STILL_DISPATCHING, (
        "a module stopped testing a model's class: take it off STILL_DISPATCHING"
    )


def test_the_dispatch_check_finds_a_test_of_a_model_class(tmp_path):
    path = tmp_path / "m.py"
    path.write_text(
        "def f(model, self=None):\n"
        "    if isinstance(model, GearTrain):\n"
        "        return getattr(self.base, 'excitation', None)\n"
        "    return getattr(model, 'speed'), hasattr(system, 'rate')\n"
    )
    assert _dispatches(path) == [
        "2: isinstance(model, ...)",
        "3: getattr(base, ...)",
        "4: hasattr(system, ...)",
    ]


def test_the_dispatch_check_finds_a_test_of_an_option_class_but_not_a_refusal(tmp_path):
    path = tmp_path / "m.py"
    path.write_text(
        "def f(engine, method):\n"
        "    if not isinstance(engine, AbstractEngine):\n"
        "        raise ValueError('engine')\n"
        "    if isinstance(method, Shooting):\n"
        "        return 1\n"
    )
    assert _dispatches(path) == ["4: isinstance(method, ...)"]


def test_a_model_must_give_every_member_of_the_interface():
    """`AbstractGearModel` declares the interface: the pair, the train and the planetary
    stage subclass it, and a model that leaves a member out cannot be built."""
    import equinox as eqx

    from jaxgear._dynamics._helical_pair import HelicalPairDynamics
    from jaxgear._dynamics._model import AbstractGearModel
    from jaxgear._dynamics._planetary_dynamics import PlanetaryDynamics
    from jaxgear._dynamics._train import GearTrain

    for model in (HelicalPairDynamics, GearTrain, PlanetaryDynamics):
        assert issubclass(model, AbstractGearModel) and not model.__abstractmethods__

    class HalfModel(AbstractGearModel):
        speed: float = eqx.field(static=True, default=1.0)

        def state_names(self):
            return ("y",)

    with pytest.raises(TypeError, match="nondimensional"):
        HalfModel()
