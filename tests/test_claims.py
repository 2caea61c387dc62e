"""The test markers that docs/reliability.md's claims table is made from: every `slow` test
names the default test whose claim it repeats, every headline claim is checked by a default
test with its reference and tolerance, and the page's table is the one the markers give."""

import importlib.util
import sys
from pathlib import Path


ROOT = Path(__file__).parents[1]


def _claims_table():
    path = ROOT / "scripts" / "claims_table.py"
    spec = importlib.util.spec_from_file_location("claims_table", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("claims_table", module)  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_every_slow_test_repeats_a_default_test_and_every_claim_runs_by_default():
    claims = _claims_table()
    tests = claims.read_tests()
    assert not claims.problems(tests)
    assert sum(info.claim is not None for info in tests.values()) >= 7
    assert all(info.default for info in tests.values() if info.claim is not None)
    assert any(info.repeats for info in tests.values())  # the markers were read


def test_the_checker_catches_bad_markers(tmp_path):
    """A slow test without `repeats`, one naming a missing or slow-only test, and a claim
    without its tolerance are each reported."""
    (tmp_path / "test_example.py").write_text(
        "import pytest\n\n"
        "def test_default():\n    pass\n\n"
        "@pytest.mark.slow\ndef test_bare():\n    pass\n\n"
        "@pytest.mark.slow(repeats='test_example.py::test_missing')\ndef test_names_none():\n"
        "    pass\n\n"
        "@pytest.mark.slow(repeats='test_example.py::test_bare')\ndef test_names_slow():\n"
        "    pass\n\n"
        "@pytest.mark.slow(repeats='test_example.py::test_default')\ndef test_good():\n"
        "    pass\n\n"
        "@pytest.mark.claim('a claim', reference='a reference')\ndef test_claimed():\n"
        "    pass\n"
    )
    claims = _claims_table()
    found = claims.problems(claims.read_tests(tmp_path))
    assert len(found) == 4, found
    assert any("test_bare: slow without repeats" in f for f in found)
    assert any("test_missing', which is not a test" in f for f in found)
    assert any("test_bare', which is itself slow only" in f for f in found)
    assert any("test_claimed: claim without tolerance" in f for f in found)


def test_the_reliability_page_carries_the_claims_table_of_the_markers():
    claims = _claims_table()
    assert claims.page_table() == claims.table(claims.read_tests()), (
        "run python scripts/claims_table.py --write"
    )
