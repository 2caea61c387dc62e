"""The test run's own machinery: the heaviest files first, and the profile's file seconds."""

import json
import sys
from pathlib import Path
from types import SimpleNamespace

import conftest


ROOT = Path(__file__).parents[1]


def test_files_start_heaviest_first_and_an_unlisted_file_counts_as_heaviest(tmp_path, monkeypatch):
    table = tmp_path / "file_seconds.json"
    table.write_text(json.dumps({"tests/test_a.py": 5.0, "tests/test_b.py": 50.0}))
    monkeypatch.setattr(conftest, "FILE_SECONDS", str(table))
    ids = ["tests/test_a.py::x", "tests/test_b.py::y", "tests/test_new.py::z", "tests/test_a.py::w"]
    items = [SimpleNamespace(nodeid=i) for i in ids]
    conftest.pytest_collection_modifyitems(None, items)
    assert [i.nodeid for i in items] == [
        "tests/test_new.py::z",
        "tests/test_b.py::y",
        "tests/test_a.py::x",  # a file's tests keep their order
        "tests/test_a.py::w",
    ]


def test_the_file_seconds_table_names_test_files_that_exist():
    """A renamed file would lose its place silently: the table names only files of
    `tests/` (a file it does not list goes first)."""
    seconds = json.loads(Path(conftest.FILE_SECONDS).read_text())
    listed = set(seconds)
    present = {f"tests/{p.name}" for p in (ROOT / "tests").glob("test_*.py")}
    assert listed <= present, sorted(listed - present)
    assert all(value >= 0 for value in seconds.values())


def test_the_profile_sums_every_phase_of_a_files_tests(tmp_path):
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import test_profile
    finally:
        sys.path.pop(0)
    rows = [
        ("tests/test_a.py::x", "setup", 3.0),
        ("tests/test_a.py::x", "call", 1.5),
        ("tests/test_a.py::y", "teardown", 0.5),
        ("tests/test_b.py::z", "call", 7.0),
    ]
    lines = [json.dumps({"test": t, "phase": p, "seconds": s}) for t, p, s in rows]
    (tmp_path / "1.phases").write_text("\n".join(lines[:2]) + "\n")
    (tmp_path / "2.phases").write_text("\n".join(lines[2:]) + "\n")
    assert test_profile.file_seconds(tmp_path) == {"tests/test_b.py": 7.0, "tests/test_a.py": 5.0}
