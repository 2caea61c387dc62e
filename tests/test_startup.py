"""Start-up: `import jaxgear` and `jaxgear --version` load no JAX (the public names are
imported on first use), and every public name resolves to the object of its module."""

import importlib
import subprocess
import sys

import jaxgear
from jaxgear._lazy import exports


def _modules_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", f"{code}\nimport sys; print(' '.join(sys.modules))"],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,  # a hang guard only
    ).stdout.split("\n")
    return set(out[-2].split())


def test_import_jaxgear_loads_no_jax():
    modules = _modules_after("import jaxgear")
    assert "jaxgear" in modules and "jax" not in modules and "numpy" not in modules


def test_version_loads_no_jax():
    code = (
        "import sys; sys.argv = ['jaxgear', '--version']\nfrom jaxgear.__main__ import main; main()"
    )
    run = subprocess.run(
        [sys.executable, "-c", f"{code}\nprint('jax' in sys.modules, 'typer' in sys.modules)"],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,  # a hang guard only
    )
    assert run.stdout.split("\n")[:2] == [f"jaxgear {jaxgear.__version__}", "False False"]


def test_every_public_name_is_its_module_object():
    assert len(jaxgear.__all__) > 200 and set(jaxgear.__all__) <= set(dir(jaxgear))
    names = exports(jaxgear.__file__)  # name -> subpackage (`._sweep`)
    for name in jaxgear.__all__:
        subpackage = importlib.import_module(names[name], "jaxgear")
        module = importlib.import_module(exports(subpackage.__file__)[name], subpackage.__name__)
        assert getattr(jaxgear, name) is getattr(subpackage, name) is getattr(module, name), name
    try:
        jaxgear.no_such_name  # noqa: B018
    except AttributeError as error:
        assert "no_such_name" in str(error)
    else:
        raise AssertionError("an unknown name was found")
