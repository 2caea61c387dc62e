"""Where the default test run's seconds go: tracing, lowering, XLA compilation and the rest.

Run the tests with `JAXGEAR_TEST_PROFILE=FOLDER` (tests/conftest.py then records each
test's compile events), then `python scripts/test_profile.py FOLDER [--top N]`. It prints
the totals over every test, then the files and the tests with the most seconds, each with
its seconds tracing, lowering and compiling and the count of programs it compiled (those
over 0.5 s) and loaded from the run's compilation cache; then the programs that cost the
most compiling, over the whole run. With `--write-file-seconds PATH` it also writes each
file's seconds, set-up and tear-down included, as JSON (tests/file_seconds.json, from
which tests/conftest.py starts the heaviest files first)."""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path


FIELDS = ("wall_s", "trace_s", "lower_s", "compile_s", "programs", "cache_hits")
"""What a row of the profile holds or gives (`programs` counts its `compiled` list)."""


def read(folder: Path, pattern: str = "*.jsonl") -> list[dict]:
    """The rows of every file of `folder` matching `pattern` (one JSON object a line)."""
    rows = []
    for path in sorted(folder.glob(pattern)):
        rows.extend(json.loads(line) for line in path.read_text().splitlines() if line)
    return rows


def file_seconds(folder: Path) -> dict[str, float]:
    """Seconds of each test file over every phase of its tests (`<pid>.phases` rows)."""
    seconds = collections.defaultdict(float)
    for row in read(folder, "*.phases"):
        seconds[row["test"].split("::")[0]] += row["seconds"]
    return dict(sorted(seconds.items(), key=lambda x: -x[1]))


def _line(name: str, row: dict) -> str:
    rest = row["wall_s"] - row["trace_s"] - row["lower_s"] - row["compile_s"]
    return (
        f"{row['wall_s']:8.1f} s  trace {row['trace_s']:6.1f}  lower {row['lower_s']:5.1f}  "
        f"compile {row['compile_s']:6.1f}  rest {rest:6.1f}  programs {int(row['programs']):3d}"
        f"  hits {int(row['cache_hits']):3d}  {name}"
    )


def _sum(rows) -> dict:
    total = dict.fromkeys(FIELDS, 0.0)
    for row in rows:
        for field in FIELDS:
            total[field] += row[field]
    return total


def _with_programs(row: dict) -> dict:
    """The row with `programs`, the count of the programs it compiled in over 0.5 s."""
    return dict(row, programs=len(row["compiled"]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--top", type=int, default=30)
    parser.add_argument("--write-file-seconds", type=Path, metavar="PATH")
    args = parser.parse_args()
    rows = [_with_programs(row) for row in read(args.folder)]
    print(_line(f"all {len(rows)} tests", _sum(rows)))
    files = collections.defaultdict(list)
    for row in rows:
        files[row["test"].split("::")[0]].append(row)
    print("\nfiles:")
    by_file = sorted(((_sum(r), f) for f, r in files.items()), key=lambda x: -x[0]["wall_s"])
    for total, name in by_file[: args.top]:
        print(_line(name, total))
    per_file = file_seconds(args.folder)
    if per_file:
        print("\nfiles, set-up and tear-down included:")
        for name, seconds in list(per_file.items())[: args.top]:
            print(f"{seconds:8.1f} s  {name}")
        if args.write_file_seconds is not None:
            rounded = {name: round(seconds, 1) for name, seconds in per_file.items()}
            args.write_file_seconds.write_text(json.dumps(rounded, indent=1) + "\n")
    print("\ntests:")
    for row in sorted(rows, key=lambda r: -r["wall_s"])[: args.top]:
        print(_line(row["test"], row))
    programs = collections.defaultdict(lambda: [0, 0.0])
    for row in rows:
        for name, seconds in row.get("compiled", ()):
            programs[name][0] += 1
            programs[name][1] += seconds
    if programs:
        print("\nprograms compiled in over 0.5 s, by total seconds:")
        for name, (count, seconds) in sorted(programs.items(), key=lambda x: -x[1][1])[: args.top]:
            print(f"{seconds:8.1f} s  {count:4d} x  {name}")


if __name__ == "__main__":
    main()
