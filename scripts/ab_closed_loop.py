#!/usr/bin/env python3
"""A/B benchmark of two builds' FMUs in the closed loop: the same master runs the scenario
strategy with each build's dist/ in turn, the order swapped every round, and prints the medians
of wall time, solve time and refit + sample + solve per step, with the per-round new/old ratios.

    .venv/bin/python scripts/ab_closed_loop.py OLD_DIST NEW_DIST [--hours 2160] [--rounds 6] [--strategy scenario]

Set LARIO_THREADS=1 to compare the one-thread solver. The machine is shared and noisy: quote the
ratios.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from lario_cosim import defaults  # noqa: E402
from lario_cosim.closed_loop import run_closed_loop  # noqa: E402
from lario_cosim.scenario_case import hourly_inflow  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("old", type=Path, help="the first build's dist/ (Reservoir.fmu, ScenarioMPC.fmu)")
    parser.add_argument("new", type=Path, help="the second build's dist/")
    parser.add_argument("--hours", type=int, default=2160)
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--strategy", default="scenario")
    args = parser.parse_args()
    reservoir = args.new / "Reservoir.fmu"
    inflow, previous, _ = hourly_inflow(reservoir, defaults.start_date(reservoir), args.hours + 48)
    runs: dict[str, list[tuple[float, float, float]]] = {"old": [], "new": []}
    for r in range(args.rounds):
        for name in (("old", "new") if r % 2 == 0 else ("new", "old")):
            dist = getattr(args, name)
            started = time.perf_counter()
            result = run_closed_loop(dist / "ScenarioMPC.fmu", dist / "Reservoir.fmu", args.strategy, inflow, args.hours,
                                     progress=False, previous_inflow_m3s=previous)
            wall = time.perf_counter() - started
            c = result.columns
            step = c["solve_time_s"] + c["refit_time_s"] + c["sample_time_s"]
            runs[name].append((wall, float(np.median(c["solve_time_s"])), float(np.median(step))))
            print(f"round {r + 1}/{args.rounds} {name}: wall {wall:.2f} s, median solve {1e3 * runs[name][-1][1]:.2f} ms",
                  flush=True)
    for i, (label, scale) in enumerate([("wall [s]", 1.0), ("median solve [ms]", 1e3), ("median refit+sample+solve [ms]", 1e3)]):
        old = [run[i] for run in runs["old"]]
        new = [run[i] for run in runs["new"]]
        ratio = statistics.median(b / a for a, b in zip(old, new))
        print(f"{label}: old {scale * statistics.median(old):.3f}, new {scale * statistics.median(new):.3f}, "
              f"per-round new/old median {ratio:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
