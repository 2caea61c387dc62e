"""The documentation builds with `mkdocs build --strict` (broken references fail it).

The `docs` extra is part of the README's test command (`pip install -e ".[tests,docs]"`), so
a missing one fails the test instead of skipping it."""

import os
import subprocess
import sys
from pathlib import Path

from helpers import missing_modules


ROOT = Path(__file__).parents[1]
REQUIRED = ("mkdocs", "material", "mkdocstrings_handlers.python")


def test_docs_build_strict(tmp_path):
    missing = missing_modules(REQUIRED)
    assert not missing, f"install the docs extra (pip install -e '.[tests,docs]'): {missing}"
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


def test_a_missing_extra_is_reported():
    """The check that this test and the notebook tests rely on finds what is missing."""
    names = ["mkdocs", "no_such_module_jaxgear", "no_such_package_jaxgear.sub"]
    assert missing_modules(names) == names[1:]
