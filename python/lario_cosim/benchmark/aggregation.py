"""The benchmark's numbers from the task files on disk: the metrics of every (case, run)
(`metrics.run_metrics`, on the case's calendar, with the storage the run started from; and J
under the perfect-foresight bound's objective, where the case has a bound), the objectives by
run and case, their means over years, and the paired comparisons."""

from __future__ import annotations

import csv
import datetime as dt
import math
import os
from pathlib import Path

import numpy as np

from .. import defaults, paired
from ..campaigns import store
from ..campaigns.store import Task
from ..closed_loop import HISTORICAL, metric_settings
from ..metrics import days_of_run, operating_cost, run_metrics
from . import bound
from .plan import PAPER_CASE, SOP

#: The objectives of the tables (metric key, label, format), all to be minimised.
OBJECTIVES = [
    ("flood_days", "flood days", "{:.0f}"),
    ("squared_deficit", "squared deficit", "{:.0f}"),
    ("squared_deficit_terminal", "squared deficit, terminal value", "{:.0f}"),
    ("cumulative_cost", "J (paper)", "{:.0f}"),
    ("cumulative_cost_terminal", "J, terminal value", "{:.0f}"),
    ("dry_hours", "dry hours", "{:.0f}"),
    ("dry_depth_sum_m_h", "dry depth-sum [m h]", "{:.2f}"),
    ("flood_hours", "flood hours", "{:.0f}"),
    ("flood_depth_sum_m_h", "flood depth-sum [m h]", "{:.2f}"),
    ("max_level_m", "maximum level [m]", "{:.2f}"),
    ("operating_cost", f"J, the bound's objective (w_f = {bound.FLOOD_WEIGHT:g})", "{:.1f}"),
]
#: The objectives of the paired tests, one table each.
PAIRED_OBJECTIVES = ("flood_days", "squared_deficit", "squared_deficit_terminal", "cumulative_cost", "dry_hours")
#: The long table's columns after (case, run, status).
CSV_METRICS = [key for key, _, _ in OBJECTIVES] + ["final_storage_m3", "storage_change_m3", "days", "hours",
                                                   "fallback_steps", "degraded_steps", "wall_time_s"]


def rows(out: Path, case_names: list[str], runs: list[str], not_run: dict[str, str], controller_fmu: Path,
         reservoir_fmu: Path) -> list[dict]:
    """One row per (case, run): status (ok, failed, missing, not run) and, when ok, the metrics."""
    settings = metric_settings(controller_fmu, reservoir_fmu)
    table = []
    for name in case_names:
        objective = (bound.load(out, name).objective(bound.FLOOD_WEIGHT) if bound.result_file(out, name).is_file()
                     else bound.DEFAULT_OBJECTIVE)
        for run in runs:
            task = Task(name, run)
            row = {"case": name, "run": run, "status": store.task_status(out, task), "reason": ""}
            if task.name in not_run:
                row.update(status="not run", reason=not_run[task.name])
            elif row["status"] == "ok":
                info, columns = store.read_task(store.task_file(out, task))
                start = dt.datetime.fromisoformat(info["start"]) if "start" in info else None
                metrics = run_metrics(columns, info["wall_time_s"], settings, start=start,
                                      storage_start_m3=info.get("storage_start_m3"))
                row.update({key: metrics.get(key) for key in CSV_METRICS if key != "wall_time_s"},
                           wall_time_s=info["wall_time_s"], window=info.get("window", ""))
                days = days_of_run(columns, start)
                if objective is not None and days is not None:
                    row["operating_cost"] = operating_cost(days, objective, settings)["total"]
            elif row["status"] == "failed":
                row["reason"] = store.task_error(out, task)
            table.append(row)
    return table


def write_csv(table: list[dict], path: Path) -> None:
    columns = ["case", "run", "status", *CSV_METRICS, "window", "reason"]
    partial = path.with_name(path.name + ".part")
    with open(partial, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        for row in table:
            writer.writerow({k: repr(v) if isinstance(v, float) else ("" if v is None else v) for k, v in row.items()})
    os.replace(partial, path)


def by_run(table: list[dict], key: str, years_only: bool = True) -> dict[str, dict[str, float]]:
    """run -> case -> value of `key` over the finished tasks (the calendar years only, unless
    `years_only` is False)."""
    values: dict[str, dict[str, float]] = {}
    for row in table:
        if row["status"] != "ok" or row.get(key) is None or (years_only and row["case"] == PAPER_CASE):
            continue
        values.setdefault(row["run"], {})[row["case"]] = float(row[key])
    return values


def common_cases(values: dict[str, dict[str, float]], runs: list[str]) -> list[str]:
    """The cases every one of `runs` finished, in the first run's order."""
    present = [values[r] for r in runs if r in values]
    if not present:
        return []
    return [c for c in present[0] if all(c in v for v in present)]


def mean(values: dict[str, float], cases: list[str] | None = None) -> float:
    chosen = [values[c] for c in (cases if cases is not None else values) if c in values]
    return float(np.mean(chosen)) if chosen else math.nan


def pairs(runs: list[str], models: list[str]) -> list[tuple[str, str, str]]:
    """(a, b, what b is) of the paired tests: each scenario run against its deterministic twin
    (the same scenario model's deterministic-forecast), the climatology, sop and the historical
    release, where both ran."""
    found = []
    for model in models:
        scenario = f"scenario{defaults.RUN_SEPARATOR}{model}"
        if scenario not in runs:
            continue
        for other, role in ((f"deterministic-forecast{defaults.RUN_SEPARATOR}{model}", "deterministic twin"),
                            ("deterministic-climatology", "climatology"), (SOP, "sop"),
                            (HISTORICAL, "historical")):
            if other in runs:
                found.append((scenario, other, role))
    return found


def paired_tables(table: list[dict], runs: list[str], models: list[str]) -> dict[str, list[paired.Comparison]]:
    """objective -> the comparisons of every pair over the calendar years, Holm-adjusted within
    the objective's table."""
    tables = {}
    for key in PAIRED_OBJECTIVES:
        values = by_run(table, key)
        comparisons = [paired.compare(a, values.get(a, {}), b, values.get(b, {}), key) for a, b, _ in pairs(runs, models)]
        tables[key] = paired.adjust([c for c in comparisons if c.n > 0])
    return tables
