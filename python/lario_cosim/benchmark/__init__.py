"""`lario-cosim benchmark`: every strategy over the record's 13 test years as full calendar years
(every season, from the level observed on 1 January, on the year's own calendar) and over the
paper's case, against the historical regulation (the record's release replayed by the master),
with the lake's objectives and paired statistics over the years (docs/benchmark.md).

The package: `plan` (cases, runs, which pairs the FMUs can run and why not), `campaign` (the
resumable campaign on the Monte Carlo campaign's folder and executor), `aggregation` (the
metrics of every task, means, the paired comparisons), `report` (report.md, benchmark.csv,
bound_check.csv, paired.csv, pareto.png, per_year.png), `bound` (`lario bound` on each case, its
plans as runs, the check that no run beats it).
"""

from __future__ import annotations

from .campaign import IDENTITY_KEYS, prepare, run_benchmark, run_task
from .plan import (BENCHMARK_STRATEGIES, PAPER_CASE, SMALL_DAYS, SMALL_SCENARIO_COUNT, SOP, BenchmarkConfig,
                   BenchmarkError)

__all__ = ["BENCHMARK_STRATEGIES", "BenchmarkConfig", "BenchmarkError", "IDENTITY_KEYS", "PAPER_CASE", "SMALL_DAYS",
           "SMALL_SCENARIO_COUNT", "SOP", "prepare", "run_benchmark", "run_task"]
