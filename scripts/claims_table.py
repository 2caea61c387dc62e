"""The headline claims and what checks them, read from the test markers.

A default test that checks a headline claim of jaxgear carries
`@pytest.mark.claim(text, reference=..., tolerance=...)`; a test marked `slow` names the default
test whose claim it repeats at larger scale, `@pytest.mark.slow(repeats="test_file.py::test_x")`.
This script reads those markers from `tests/` (by parsing the files, not importing them) and
prints the claims table of docs/reliability.md; `--check` fails when the page's table differs
(tests/test_claims.py runs the same check).

    python scripts/claims_table.py            # print the table
    python scripts/claims_table.py --write    # write it into docs/reliability.md
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass, field
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests"
PAGE = ROOT / "docs" / "reliability.md"
BEGIN, END = "<!-- claims-table: begin -->", "<!-- claims-table: end -->"


@dataclass
class TestInfo:
    """One test function: where it is, its claim (if any), whether it runs by default (some
    instance of it is not marked slow) and what its slow markers say it repeats."""

    file: str
    name: str
    claim: dict[str, str] | None = None
    default: bool = True
    repeats: list[str | None] = field(default_factory=list)

    @property
    def key(self) -> str:
        return f"{self.file}::{self.name}"


def _mark(node: ast.AST, name: str) -> ast.AST | None:
    """`node` when it is `pytest.mark.NAME` or `pytest.mark.NAME(...)`."""
    target = node.func if isinstance(node, ast.Call) else node
    if (
        isinstance(target, ast.Attribute)
        and target.attr == name
        and isinstance(target.value, ast.Attribute)
        and target.value.attr == "mark"
    ):
        return node
    return None


def _text(node: ast.AST) -> str:
    value = ast.literal_eval(node)
    if not isinstance(value, str):
        raise ValueError(f"expected a string, got {value!r}")
    return value


def _repeats(mark: ast.AST) -> str | None:
    if not isinstance(mark, ast.Call):
        return None
    for keyword in mark.keywords:
        if keyword.arg == "repeats":
            return _text(keyword.value)
    return None


def _param_marks(decorator: ast.Call) -> tuple[list[ast.AST], int]:
    """The slow marks of a `parametrize` decorator's `pytest.param(..., marks=...)` entries,
    and how many of its entries have none."""
    slow, plain = [], 0
    values = decorator.args[1] if len(decorator.args) > 1 else None
    if not isinstance(values, (ast.List, ast.Tuple)):
        return slow, 1
    for entry in values.elts:
        marks = []
        if isinstance(entry, ast.Call) and getattr(entry.func, "attr", "") == "param":
            for keyword in entry.keywords:
                if keyword.arg == "marks":
                    value = keyword.value
                    items = value.elts if isinstance(value, (ast.List, ast.Tuple)) else [value]
                    marks = [m for m in items if _mark(m, "slow") is not None]
        if marks:
            slow.extend(marks)
        else:
            plain += 1
    return slow, plain


def read_tests(folder: Path = TESTS) -> dict[str, TestInfo]:
    """Every test function of `folder`'s `test_*.py` files, by `file::name`."""
    found = {}
    for path in sorted(folder.glob("test_*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in tree.body:
            if not (isinstance(node, ast.FunctionDef) and node.name.startswith("test_")):
                continue
            info = TestInfo(path.name, node.name)
            plain_params = None
            for decorator in node.decorator_list:
                if _mark(decorator, "slow") is not None:
                    info.default = False
                    info.repeats.append(_repeats(decorator))
                claim = _mark(decorator, "claim")
                if isinstance(claim, ast.Call):
                    info.claim = {
                        "text": _text(claim.args[0]) if claim.args else "",
                        **{k.arg: _text(k.value) for k in claim.keywords},
                    }
                if _mark(decorator, "parametrize") is not None and isinstance(decorator, ast.Call):
                    marks, plain = _param_marks(decorator)
                    info.repeats.extend(_repeats(m) for m in marks)
                    plain_params = plain if plain_params is None else min(plain_params, plain)
            if plain_params == 0:
                info.default = False
            found[info.key] = info
    return found


def problems(tests: dict[str, TestInfo]) -> list[str]:
    """What is wrong with the markers: a slow mark that names no default test, a claim
    without its reference or tolerance, a claim on a test that does not run by default."""
    found = []
    for info in tests.values():
        for target in info.repeats:
            if target is None:
                found.append(f"{info.key}: slow without repeats='test_file.py::test_name'")
            elif target not in tests:
                found.append(f"{info.key}: repeats {target!r}, which is not a test")
            elif not tests[target].default:
                found.append(f"{info.key}: repeats {target!r}, which is itself slow only")
        if info.claim is not None:
            missing = {"text", "reference", "tolerance"} - {k for k, v in info.claim.items() if v}
            if missing:
                found.append(f"{info.key}: claim without {', '.join(sorted(missing))}")
            if not info.default:
                found.append(f"{info.key}: a claim must be checked by a default test")
    return found


def table(tests: dict[str, TestInfo]) -> str:
    """The claims table (Markdown): claim, default test, reference, tolerance, runs by
    default, and the slow tests that repeat it at larger scale."""
    repeaters: dict[str, list[str]] = {}
    for info in tests.values():
        for target in info.repeats:
            if target is not None:
                repeaters.setdefault(target, []).append(info.key)
    rows = [
        "| claim | test | independent reference | tolerance | runs by default | repeated at "
        "larger scale by (`-m slow`) |",
        "|---|---|---|---|---|---|",
    ]
    for info in tests.values():
        if info.claim is None:
            continue
        slow = ", ".join(f"`{k}`" for k in sorted(set(repeaters.get(info.key, [])))) or "none"
        rows.append(
            f"| {info.claim['text']} | `{info.key}` | {info.claim['reference']} | "
            f"{info.claim['tolerance']} | {'yes' if info.default else 'no'} | {slow} |"
        )
    return "\n".join(rows)


def _table_span(text: str) -> tuple[int, int]:
    """Where the table lies in the page's text: between its two marker comments."""
    return text.index(BEGIN) + len(BEGIN), text.index(END)


def page_table(page: Path = PAGE) -> str:
    text = page.read_text()
    start, stop = _table_span(text)
    return text[start:stop].strip()


def main(argv: list[str]) -> int:
    tests = read_tests()
    wrong = problems(tests)
    if wrong:
        print("\n".join(wrong), file=sys.stderr)
        return 1
    generated = table(tests)
    if "--write" in argv:
        text = PAGE.read_text()
        start, stop = _table_span(text)
        PAGE.write_text(text[:start] + "\n" + generated + "\n" + text[stop:])
    elif "--check" in argv:
        if page_table() != generated:
            print(
                f"{PAGE}: the claims table is out of date; run {__file__} --write", file=sys.stderr
            )
            return 1
    else:
        print(generated)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
