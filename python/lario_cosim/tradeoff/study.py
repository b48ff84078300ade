"""The trade-off study's runs: the cases, one closed loop per (case, ε, mode), a table row each."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import defaults, lake_data, paths
from ..cases import Case
from ..cases import paper_case as _paper_case
from ..closed_loop import run_closed_loop, write_series
from ..metrics import run_metrics
from ..montecarlo.realizations import record_realizations
from .errors import TradeoffError
from .intervals import horizon_statistics
from .report import POOLED_COLUMNS, plot, pooled_rows, write_csv, write_markdown

#: The violation levels of the study (the paper's is 0.2).
STUDY_EPSILONS = (0.01, 0.05, 0.1, 0.2)
#: The constraint modes compared: the paper's formulation and the hard scenario constraint.
STUDY_MODES = ("none", "scenario")
#: Controller outputs recorded per step beyond the closed loop's own, by time-series column.
OUTPUTS = {"support_scenarios": "support_scenarios", "epsilon_posterior": "epsilon_posterior",
           "test_violation_frequency": "test_violation_frequency",
           "test_violation_upper": "test_violation_upper", "external_min_level_m": "external_min_level"}


def paper_case(reservoir_fmu: Path, hours: int, horizon: int) -> Case:
    """The paper's case (`cases.paper_case`)."""
    return _paper_case(reservoir_fmu, hours, horizon)


def record_cases(years, hours: int, horizon: int) -> list[Case]:
    """The record's test years' Jan-Mar windows (`montecarlo.record_realizations`: the observed
    daily inflow from the Saturday in 1-7 January, held hourly; the controller keeps its 2000
    calendar), from the Reservoir's `level_start` (not the observed level: the study's protocol)."""
    if not lake_data.data_available():
        raise TradeoffError(f"no Lake Como record at {paths.data_dir()} (set LARIO_DATA) for the test years")
    return [replace(r, level_start_m=None) for r in record_realizations(hours + horizon, years)]


def study_cases(names: list[str], hours: int, horizon: int, reservoir_fmu: Path) -> list[Case]:
    """The cases by name: `paper` (the paper's 2000 case) and `record` (every test year) or
    `record-<year>`."""
    found = []
    for name in names:
        if name == "paper":
            found.append(paper_case(reservoir_fmu, hours, horizon))
        elif name == "record":
            found += record_cases(None, hours, horizon)
        elif name.startswith("record-") and name[7:].isdigit():
            found += record_cases([int(name[7:])], hours, horizon)
        else:
            raise TradeoffError(f"unknown case {name!r}; choose paper, record or record-<year>")
    return found


def run_loop(controller_fmu: Path, reservoir_fmu: Path, case: Case, hours: int, parameters: dict,
             progress: bool = False, label: str | None = None) -> tuple[dict[str, np.ndarray], float]:
    """The scenario strategy's closed loop over `hours` steps of `case`: the master
    (`closed_loop.run_closed_loop`) with the true future on `forecast[1..H]` at every step and
    the chance-constraint outputs recorded. Returns the time series and the wall time."""
    horizon = int(parameters.get("horizon", defaults.start_value(controller_fmu, "horizon")))
    if len(case.inflow_m3s) < hours + horizon:
        raise TradeoffError(f"case {case.name} has {len(case.inflow_m3s)} hours of inflow, the run needs "
                            f"{hours} + H = {hours + horizon}")
    result = run_closed_loop(controller_fmu, reservoir_fmu, "scenario", case.inflow_m3s, hours,
                             level_start_m=case.level_start_m, controller_parameters=parameters, progress=progress,
                             previous_inflow_m3s=case.previous_inflow_m3s, run_name=label or case.name,
                             start=case.start, feed_true_future=True, outputs=OUTPUTS)
    return result.columns, result.wall_time_s


def _mean(values: np.ndarray) -> float:
    """The mean of the finite values (NaN marks "not computed", e.g. ε_posterior with mode none);
    NaN when there is none."""
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else float("nan")


def table_row(case: str, epsilon: float, mode: str, columns: dict[str, np.ndarray], wall_time_s: float,
              dry_level_m: float, horizon: int) -> dict:
    """The table's row of one run, from its time series (module doc for the definitions)."""
    metrics = run_metrics(columns, wall_time_s, dry_level_m)
    level = np.asarray(columns["level_m"], dtype=float)
    hours = len(level)
    external = np.asarray(columns["external_min_level_m"], dtype=float)
    if not np.isfinite(external).all():
        raise TradeoffError(f"{case}, eps {epsilon}, {mode}: external_min_level is not finite at "
                            f"{int((~np.isfinite(external)).sum())} steps (was the true future fed?)")
    flags = external < dry_level_m
    used = np.asarray(columns["scenarios_used"], dtype=float)
    return {
        "case": case, "epsilon": epsilon, "mode": mode,
        "scenarios_used": int(np.median(used)),
        "hours": hours,
        "cumulative_cost": metrics["cumulative_cost"], "dry_cost": metrics["dry_cost"],
        "demand_cost": metrics["demand_cost"],
        "dry_hours": metrics["dry_hours"], "dry_hours_over_1mm": metrics["dry_hours_over_1mm"],
        "dry_frequency": float((level < dry_level_m).sum() / hours),
        "dry_frequency_over_1mm": float((dry_level_m - level > 1e-3).sum() / hours),
        "degraded_steps": metrics["degraded_steps"], "fallback_steps": metrics["fallback_steps"],
        **horizon_statistics([flags], horizon),
        "epsilon_posterior_mean": _mean(np.asarray(columns["epsilon_posterior"], dtype=float)),
        "test_violation_frequency_mean": _mean(np.asarray(columns["test_violation_frequency"], dtype=float)),
        "test_violation_upper_mean": _mean(np.asarray(columns["test_violation_upper"], dtype=float)),
        "wall_time_s": wall_time_s,
        "dry_depth_sum_m_h": metrics["dry_depth_sum_m_h"],
    }


def run_study(cases: list[Case], epsilons, modes, hours: int, out: Path,
              controller_fmu: Path = paths.CONTROLLER_FMU, reservoir_fmu: Path = paths.RESERVOIR_FMU,
              controller_parameters: dict | None = None, progress: bool = True) -> list[dict]:
    """Runs every (case, ε, mode) and writes DIR/tradeoff.csv, DIR/tradeoff.md, DIR/tradeoff.png
    and each run's time series DIR/runs/<case>__eps<ε>__<mode>.csv. The CSV is rewritten after
    each run, so an interrupted study keeps the rows it finished. Returns the rows."""
    for mode in modes:
        if mode not in ("none", "scenario", "soft-scenario"):
            raise TradeoffError(f"unknown mode {mode!r}; choose from none, scenario, soft-scenario")
    for epsilon in epsilons:
        if not 0 < epsilon < 1:
            raise TradeoffError(f"epsilon must lie in (0, 1), got {epsilon}")
    if hours < 1:
        raise TradeoffError(f"need hours >= 1, got {hours}")
    dry_level_m = defaults.dry_level_m(controller_fmu)
    horizon = int((controller_parameters or {}).get("horizon", defaults.start_value(controller_fmu, "horizon")))
    base = {"scenario_count": 0, **(controller_parameters or {})}
    out.mkdir(parents=True, exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)
    rows: list[dict] = []
    flags: dict[tuple[str, float, str], np.ndarray] = {}
    total = len(cases) * len(epsilons) * len(modes)
    for case in cases:
        for epsilon in epsilons:
            for mode in modes:
                index = len(rows) + 1
                label = f"[{index}/{total}] {case.name} eps={epsilon} {mode}"
                columns, wall = run_loop(controller_fmu, reservoir_fmu, case, hours,
                                         {**base, "epsilon": epsilon, "dry_constraint": mode}, progress, label)
                row = table_row(case.name, epsilon, mode, columns, wall, dry_level_m, horizon)
                rows.append(row)
                flags[(case.name, epsilon, mode)] = columns["external_min_level_m"] < dry_level_m
                write_series(columns, out / "runs" / f"{case.name}__eps{epsilon:g}__{mode}.csv")
                write_csv(rows, out / "tradeoff.csv")
                print(f"{label}: K {row['scenarios_used']}, J {row['cumulative_cost']:.1f} "
                      f"(dry {row['dry_cost']:.1f}, demand {row['demand_cost']:.1f}), dry hours {row['dry_hours']} "
                      f"(> 1 mm {row['dry_hours_over_1mm']}), horizon violations {row['horizon_violations']}/"
                      f"{row['horizon_steps']}, degraded {row['degraded_steps']}, {wall:.0f} s", flush=True)
    pooled = pooled_rows(rows, flags, horizon)
    write_csv(pooled, out / "tradeoff-pooled.csv", POOLED_COLUMNS)
    write_markdown(rows, out / "tradeoff.md", dry_level_m, pooled)
    plot(rows, out / "tradeoff.png", pooled)
    return rows
