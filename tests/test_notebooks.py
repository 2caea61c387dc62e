"""Execute every notebook in `notebooks/` (jupytext percent format) so none of them rots.

Each runs in a fresh kernel in a temporary directory with `JAXGEAR_QUICK=1`, which the
notebooks read to shorten their sweeps. All run only with `-m slow`: their quick runs take
60-100 s each on the 2-core CI machine (about 5.5 min for 01, 02, 07 and 08 alone), and what
they call (the stiffness, responses, sweeps, trains, faults, design, run-ups, continuation)
has its own tests in the default suite.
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
