"""Compare two `lario-cosim simulate` output folders run by run: every `timeseries.csv` cell by
cell (as written, so bit for bit) apart from the timing columns (`*_time_s`), and every
`metrics.json` apart from its timing keys. Exit status 0 when identical, 1 otherwise.

    python scripts/compare_runs.py BEFORE AFTER

Used for the architecture change's rule "the same seed gives the same CSVs as before, apart from
timing columns" (docs/architecture.md).
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path


def is_timing(key: str) -> bool:
    """A column or metrics key that measures time taken, not the run's result."""
    return key.endswith("_time_s") or "time_total" in key or "time_per_step" in key or key == "wall_time_s"


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def without_timing(value):
    if isinstance(value, dict):
        return {k: without_timing(v) for k, v in value.items() if not is_timing(k)}
    if isinstance(value, list):
        return [without_timing(v) for v in value]
    return value


def compare_run(before: Path, after: Path) -> list[str]:
    """The differences of one run's folder, as lines (none when identical)."""
    a, b = rows(before / "timeseries.csv"), rows(after / "timeseries.csv")
    problems = []
    if not a or not b or list(a[0]) != list(b[0]):
        return [f"columns differ: {list(a[0]) if a else []} vs {list(b[0]) if b else []}"]
    if len(a) != len(b):
        problems.append(f"{len(a)} rows vs {len(b)}")
    columns = [c for c in a[0] if not is_timing(c)]
    cells = [(i, c, x[c], y[c]) for i, (x, y) in enumerate(zip(a, b)) for c in columns if x[c] != y[c]]
    if cells:
        problems.append(f"{len(cells)} differing cells, the first {cells[:3]}")
    ma = without_timing(json.loads((before / "metrics.json").read_text()))
    mb = without_timing(json.loads((after / "metrics.json").read_text()))
    if ma != mb:
        problems.append(f"metrics.json differs in {sorted(k for k in ma.keys() | mb.keys() if ma.get(k) != mb.get(k))}")
    return problems


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    before, after = (Path(p) for p in argv)
    runs_a = sorted(p.name for p in before.iterdir() if (p / "timeseries.csv").exists())
    runs_b = sorted(p.name for p in after.iterdir() if (p / "timeseries.csv").exists())
    if runs_a != runs_b or not runs_a:
        print(f"the runs differ: {runs_a} vs {runs_b}")
        return 1
    different = 0
    for run in runs_a:
        problems = compare_run(before / run, after / run)
        different += bool(problems)
        print(f"{run}: " + ("; ".join(problems) if problems else "identical apart from timing"))
    print("IDENTICAL" if not different else f"{different} of {len(runs_a)} runs differ")
    return 1 if different else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
