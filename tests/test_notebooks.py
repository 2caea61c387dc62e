"""Every notebook in `notebooks/` (jupytext percent format), so none of them rots.

The default suite checks that every notebook reads as a notebook and that its code
compiles. Executing them (each in a fresh kernel in a temporary directory, with
`JAXGEAR_QUICK=1`, which the notebooks read to shorten their sweeps) runs only with
`-m slow`: their quick runs take 60-300 s each on a 2-core machine. No default test runs a
notebook's cells; what they call has its own default tests.
"""

import importlib
import os
from pathlib import Path

import pytest
from helpers import require_extra


NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("*.py"))
TIMEOUT_S = 600
REQUIRED = ("jupytext", "nbclient", "ipykernel")
"""In the `tests` extra (the README's test command installs it): missing, the tests fail."""


def test_notebooks_are_found_and_compile():
    """In the default suite: every notebook reads as a jupytext notebook with code cells, and
    its code compiles (the executed runs are below, with `-m slow`)."""
    assert len(NOTEBOOKS) >= 3, NOTEBOOKS
    require_extra(REQUIRED, "tests")
    jupytext = importlib.import_module("jupytext")
    for path in NOTEBOOKS:
        cells = [c.source for c in jupytext.read(path).cells if c.cell_type == "code"]
        assert cells, path
        compile("\n\n".join(cells), str(path), "exec")


# each notebook is rendered from a full run in docs/notebooks
@pytest.mark.slow(repeats="test_notebooks.py::test_notebooks_are_found_and_compile")
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    require_extra(REQUIRED, "tests")
    jupytext, nbclient = (importlib.import_module(name) for name in REQUIRED[:2])
    monkeypatch.setenv("JAXGEAR_QUICK", "1")
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's inline backend
    notebook = jupytext.read(path)
    client = nbclient.NotebookClient(
        notebook,
        timeout=TIMEOUT_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute(cwd=str(tmp_path), env=dict(os.environ))
    errors = [
        output
        for cell in notebook.cells
        if cell.cell_type == "code"
        for output in cell.get("outputs", [])
        if output.get("output_type") == "error"
    ]
    assert not errors
