"""The Monte Carlo campaign's aggregates from the task files on disk: one summary row per
(realization, run) with the run's metrics and J/J_oracle, and the comparisons over realizations."""

from __future__ import annotations

import csv
import datetime as dt
import os
from pathlib import Path

import numpy as np

from .. import defaults, paired
from ..campaigns.store import Task, read_task, task_error, task_file, error_file
from ..closed_loop import compute_metrics
from ..metrics import MetricSettings, lake_objectives
from ..report import MONTECARLO_FIELDS
from .realizations import Realization

#: The lake's objectives the summary carries after the paper's metrics (docs/metrics.md), when
#: the campaign gives the metrics' settings and calendar.
LAKE_FIELDS = ["flood_days", "squared_deficit", "squared_deficit_terminal", "cumulative_cost_terminal", "max_level_m",
               "storage_change_m3"]
#: The strategy every cost is normalised by (paper, Section 4.2).
REFERENCE = "oracle"
#: A J below this (1 m3/s of deficit for one hour, summed over a run) is made of solver-rounding
#: deficits (1e-6 .. 1e-4 m3/s an hour in the runs seen): the report flags ratios of such costs.
NEGLIGIBLE_COST = 1.0

SUMMARY_COLUMNS = ["realization", "origin", "strategy", "status", "cost", "normalized_cost", "dry_hours",
                   "deficit_hours", "deficit_peak_m3s", "demand_cost", "dry_cost", "min_level_m",
                   "fallback_steps", "wall_time_s", "error", *MONTECARLO_FIELDS, *LAKE_FIELDS]


def summary_rows(out: Path, realizations: list[Realization], strategies: list[str],
                 dry_level_m: float | None = None, settings: MetricSettings | None = None,
                 start: dt.datetime | None = None) -> list[dict]:
    """One row per (realization, strategy): the task's metrics, J/J_oracle, or its status.
    `dry_level_m` is h_D of the metrics (compute_metrics; None: the default controller's);
    with `settings` and `start` (the realizations' calendar) the lake's objectives too."""
    rows = []
    for realization in realizations:
        by_strategy = {}
        for strategy in strategies:
            task = Task(realization.name, strategy)
            row = {c: "" for c in SUMMARY_COLUMNS} | {"realization": realization.name, "origin": realization.origin,
                                                     "strategy": strategy}
            if task_file(out, task).is_file():
                info, columns = read_task(task_file(out, task))
                m = compute_metrics(columns, dry_level_m=dry_level_m)
                if settings is not None:
                    m.update(lake_objectives(columns, settings, start))
                row.update(status="ok", cost=m["cumulative_cost"], dry_hours=m["dry_hours"],
                           deficit_hours=m["deficit_hours"], deficit_peak_m3s=m["deficit_peak_m3s"],
                           demand_cost=m["demand_cost"], dry_cost=m["dry_cost"], min_level_m=m["min_level_m"],
                           fallback_steps=m["fallback_steps"], wall_time_s=info["wall_time_s"])
                row.update({key: m[key] for key in MONTECARLO_FIELDS})
                row.update({key: m[key] for key in LAKE_FIELDS if key in m})
            elif error_file(out, task).is_file():
                row.update(status="failed", error=task_error(out, task))
            else:
                row.update(status="missing")
            by_strategy[strategy] = row
            rows.append(row)
        reference = by_strategy[REFERENCE]["cost"]
        for row in by_strategy.values():
            # J/J_oracle is undefined when the oracle failed or paid nothing (J_oracle = 0).
            ok = row["status"] == "ok" and reference != "" and reference > 0
            row["normalized_cost"] = row["cost"] / reference if ok else ""
    return rows


def write_summary(rows: list[dict], path: Path) -> None:
    with open(path.with_name(path.name + ".part"), "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=SUMMARY_COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    os.replace(path.with_name(path.name + ".part"), path)


def _values(rows: list[dict], strategy: str, key: str, origin: str | None = None) -> np.ndarray:
    return np.array([r[key] for r in rows if r["strategy"] == strategy and r[key] != ""
                     and (origin is None or r["origin"] == origin)], dtype=float)


def win_rate(rows: list[dict], strategy: str, other: str, origin: str | None = None) -> tuple[int, int, int]:
    """(wins, ties, compared): realizations where `strategy` costs less than / as much as `other`."""
    cost = {(r["realization"], r["strategy"]): r["cost"] for r in rows
            if r["cost"] != "" and (origin is None or r["origin"] == origin)}
    pairs = [(cost[(name, strategy)], cost[(name, other)]) for (name, s) in cost
             if s == strategy and (name, other) in cost]
    return sum(a < b for a, b in pairs), sum(a == b for a, b in pairs), len(pairs)


def _origins(rows: list[dict]) -> list[str]:
    """The realization origins present, the record's first."""
    origins = [o for o in ("record", "generator") if any(r["origin"] == o for r in rows)]
    return origins + sorted({r["origin"] for r in rows} - set(origins))


def paired_comparisons(rows: list[dict], strategies: list[str], origin: str, key: str) -> list:
    """Each scenario run against every other run on `key` over the realizations of `origin`
    where both finished (`paired.compare`), Holm-adjusted together."""
    def values(run: str) -> dict[str, float]:
        return {r["realization"]: float(r[key]) for r in rows
                if r["strategy"] == run and r["origin"] == origin and r["status"] == "ok" and r[key] != ""}

    scenario_runs = [s for s in strategies if defaults.parse_run(s)[0] == "scenario"]
    pairs = [(a, b) for i, a in enumerate(scenario_runs) for b in strategies
             if b != a and not (b in scenario_runs and scenario_runs.index(b) < i)]
    comparisons = [paired.compare(a, values(a), b, values(b), key) for a, b in pairs]
    return paired.adjust([c for c in comparisons if c.n > 0])
