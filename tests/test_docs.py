"""The documentation builds with `mkdocs build --strict` (broken references fail it).

The `docs` extra is part of the README's test command (`pip install -e ".[tests,docs]"`), so
a missing one fails the test instead of skipping it."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import missing_modules, require_extra


ROOT = Path(__file__).parents[1]
REQUIRED = ("mkdocs", "material", "mkdocstrings_handlers.python", "mkdocs_jupyter")
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.py"))


def test_docs_build_strict(tmp_path):
    require_extra(REQUIRED, "docs")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert (tmp_path / "api" / "stiffness" / "index.html").is_file()


def test_every_public_name_is_on_an_api_page():
    """Each name that `jaxgear` exports has its entry (`::: jaxgear.NAME`) on a page of
    docs/api (the strict build above then checks that the entry resolves)."""
    import jaxgear

    pages = " ".join(p.read_text() for p in (ROOT / "docs" / "api").glob("*.md"))
    missing = [n for n in jaxgear.__all__ if f"::: jaxgear.{n}\n" not in pages + "\n"]
    assert not missing, f"public names without an API entry: {missing}"


def test_a_missing_extra_is_reported():
    """The check that this test and the notebook tests rely on finds what is missing."""
    names = ["mkdocs", "no_such_module_jaxgear", "no_such_package_jaxgear.sub"]
    assert missing_modules(names) == names[1:]


def _nav_pages(entry):
    if isinstance(entry, str):
        yield entry
    elif isinstance(entry, list):
        for item in entry:
            yield from _nav_pages(item)
    elif isinstance(entry, dict):
        for value in entry.values():
            yield from _nav_pages(value)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_rendered_and_listed(path):
    """Each notebook has a stored, executed counterpart in `docs/notebooks/` (written by
    `scripts/render_notebooks.py`), and the site's navigation lists it."""
    import yaml

    rendered = ROOT / "docs" / "notebooks" / f"{path.stem}.ipynb"
    assert rendered.is_file(), f"run: python scripts/render_notebooks.py {path.stem[:2]}"
    notebook = json.loads(rendered.read_text())
    assert notebook["metadata"]["jaxgear_render"]["source"] == path.name
    outputs = [o for c in notebook["cells"] if c["cell_type"] == "code" for o in c["outputs"]]
    assert outputs, f"{rendered.name} holds no outputs"
    assert not [o for o in outputs if o["output_type"] == "error"], rendered.name
    figures = [o for o in outputs if "image/png" in o.get("data", {})]
    assert figures or "plt." not in path.read_text(), f"{rendered.name} holds no figures"
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    assert f"notebooks/{path.stem}.ipynb" in set(_nav_pages(config["nav"])), (
        f"list notebooks/{path.stem}.ipynb in mkdocs.yml's nav"
    )
