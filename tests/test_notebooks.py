"""Execute every notebook in `notebooks/` (jupytext percent format) so none of them rots.

Each runs in a fresh kernel in a temporary directory with `JAXGEAR_QUICK=1`, which the
notebooks read to shorten their sweeps.
"""

import importlib
import os
from pathlib import Path

import pytest
from helpers import missing_modules


NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("*.py"))
TIMEOUT_S = 600
REQUIRED = ("jupytext", "nbclient", "ipykernel")
"""In the `tests` extra (the README's test command installs it): missing, the tests fail."""


def test_notebooks_are_found():
    assert len(NOTEBOOKS) >= 3, NOTEBOOKS


SLOW = {
    "03_bifurcation",  # 50-95 s; its sweeps are the default suite's sweep tests
    "04_design_optimisation",
    "05_gear_train",  # 55 s; the train tests cover its steps
    "06_faults_and_modifications",
}
"""Run only with `-m slow`, to keep the default suite within its budget (22.9 min with
notebooks 03 and 05 on the last clean run): the quick runs of notebooks 03-06 take 50-95 s
each, what they run (sweeps, trains, screening and gradient design, the dataset generator
and the indicators) has its own tests in the default suite, and all are rendered from full
runs in docs/notebooks."""


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.slow) if p.stem in SLOW else p for p in NOTEBOOKS],
    ids=[p.stem for p in NOTEBOOKS],
)
def test_notebook_runs(path, tmp_path, monkeypatch):
    missing = missing_modules(REQUIRED)
    assert not missing, f"install the tests extra (pip install -e '.[tests,docs]'): {missing}"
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
