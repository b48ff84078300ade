"""Choose the operating objective's terminal settings on training years only (issue 26).

For each point of the grid (terminal_level x terminal_weight x surplus_value), runs
`lario-cosim benchmark` on the training years given (never the test years) for the given
strategy (the deterministic twin by default: one path per step, so the grid is affordable),
and prints the mean flood days, squared deficit and operating cost (the bound's J,
w_f = 1e5, with the squared deficit read with the water left at the end valued, the benchmark's
`squared_deficit_terminal`) per point, the best point last. The runs go to OUT/<point>/.

    .venv/bin/python scripts/tune_operating.py --years 1987,2002,2003,2005 \
        --levels 0.3,0.6,0.9 --weights 500,2000,8000 --surplus 100 --out out/tune
"""

from __future__ import annotations

import argparse
import csv
import statistics
import subprocess
import sys
from pathlib import Path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--years", required=True, help="a comma list of training years")
    parser.add_argument("--levels", default="0.3,0.6,0.9")
    parser.add_argument("--weights", default="500,2000,8000")
    parser.add_argument("--surplus", default="100")
    parser.add_argument("--horizon-days", type=int, default=30)
    parser.add_argument("--strategy", default="deterministic-forecast")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="out/tune")
    args = parser.parse_args()
    from lario_cosim import lake_data
    test = set(lake_data.record_test_years())
    years = [int(y) for y in args.years.split(",")]
    if test & set(years):
        print(f"years {sorted(test & set(years))} are test years: tune on training years only", file=sys.stderr)
        return 2
    rows = []
    for level in args.levels.split(","):
        for weight in args.weights.split(","):
            for surplus in args.surplus.split(","):
                point = f"level{level}-weight{weight}-surplus{surplus}"
                out = Path(args.out) / point
                if not (out / "benchmark.csv").is_file():
                    command = [sys.executable, "-m", "lario_cosim.cli", "benchmark", "--years", args.years, "--no-paper",
                               "--strategies", args.strategy, "--scenario-models", "prophet-daily-ar",
                               "--objective", "operating", "--horizon-days", str(args.horizon_days),
                               "--terminal-level", level, "--terminal-weight", weight, "--surplus-value", surplus,
                               "--workers", str(args.workers), "--quiet", "--out", str(out)]
                    print(" ".join(command), flush=True)
                    subprocess.run(command, check=True)
                with open(out / "benchmark.csv") as f:
                    runs = [r for r in csv.DictReader(f) if r["run"].startswith(args.strategy) and r["status"] == "ok"]
                mean = lambda key: statistics.fmean(float(r[key]) for r in runs)
                # The operating cost with the water left valued as the benchmark's terminal
                # reading of the squared deficit does.
                rows.append((mean("operating_cost") - mean("squared_deficit") + mean("squared_deficit_terminal"), point, mean("flood_days"), mean("squared_deficit"), len(runs),
                             sum(int(r["fallback_steps"]) for r in runs)))
    print(f"{'point':36} {'n':>2} {'flood days':>10} {'sq. deficit':>11} {'J, terminal':>11} {'fallback':>8}")
    for cost, point, flood, deficit, n, fallback in sorted(rows, reverse=True):
        print(f"{point:36} {n:2d} {flood:10.1f} {deficit:11.0f} {cost:11.1f} {fallback:8d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
