"""The trade-off study of the scenario strategy's dry-level chance constraint: closed loops for
each violation level ε and constraint mode (`dry_constraint` none / scenario), on the paper's
case and on the record's test years, with the cost J against how often the lake went below the
dry level.

Why: the paper sizes K from ε and β, but its scenarios only enter an averaged cost, where the
scenario theory says nothing. With `dry_constraint = scenario` the plan keeps the storage above
the dry level in every scenario, and the theory bounds the probability that the plan's own
horizon goes dry. This study measures what that buys (dry hours) and what it costs (J), and
checks the bound against the realized future.

Per run (one case, one ε, one mode) the loop is `closed_loop`'s master (controller first, hourly)
with one addition: the controller's `forecast[1..H]` gets the true inflow of [t_k, t_k + H h) at
every step, for every strategy. The scenario strategy does not plan on it (only the oracle does,
src/controller/mod.rs); the controller only evaluates its plan on it and outputs the plan's
lowest level over the horizon, `external_min_level`. The columns measured:

- J, its dry and demand parts, dry hours (any, > 1 mm), degraded and fallback steps:
  `metrics.run_metrics` of the time series (the paper's a-posteriori cost);
- `dry_frequency` = dry hours / hours, `dry_frequency_over_1mm` the same for hours > 1 mm below,
  computed from the time series' `level_m` column (the plant's level at the end of each hour);
- the per-horizon violation frequency: over the steps k of the run, the fraction whose plan,
  applied open loop with the true inflow of the next H hours, takes the level below the dry
  level at some hour of that horizon (`external_min_level` < h_D). This is the event the
  scenario theory bounds by ε (the plan's violation of its H level rows under the true
  uncertainty). Consecutive horizons overlap by H - 1 hours, so violations come in runs and the
  steps are not independent trials. Three intervals are given, from the naive to the robust:
  the two-sided 95 % Clopper-Pearson interval with the steps as independent trials (too narrow
  under clustering, kept for comparison); a moving-block bootstrap interval (circular blocks of
  2H steps, resampled within each run, `BOOTSTRAP_DRAWS` draws), which keeps the runs of
  violations whole; and the Clopper-Pearson interval of the *block* frequency: the run cut into
  consecutive blocks of H steps, a block violating when any of its steps does. Every violating
  step lies in a violating block, so the per-step frequency is at most the block frequency, and
  the block interval's upper end bounds the per-step frequency while counting a run of
  violations once per block, not once per step (blocks are far closer to independent than
  steps; it is conservative, and the only one of the three that says something when no step
  violated). `horizon_violation_events` counts the clusters: runs of violating steps, joined
  when fewer than H steps apart;
- the means over the steps of the controller's `epsilon_posterior` (wait-and-judge level) and
  `test_violation_upper` (Clopper-Pearson upper bound of the plan's violation frequency on
  `test_scenarios` fresh scenarios of its own scenario model), and K (`scenarios_used`).

With `scenario_count = 0` (the study's default) K follows from ε and β in the controller; the
study records the K it used.
"""

from __future__ import annotations

import csv
import datetime as dt
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import defaults, lake_data, paths
from .defaults import STRATEGY_CODES
from .fmu import Slave
from .metrics import run_metrics

#: The violation levels of the study (issue: ε ∈ {0.01, 0.05, 0.1, 0.2}; the paper's is 0.2).
STUDY_EPSILONS = (0.01, 0.05, 0.1, 0.2)
#: The constraint modes compared: the paper's formulation and the hard scenario constraint.
STUDY_MODES = ("none", "scenario")
#: The confidence of the intervals on the per-horizon frequency (two-sided).
INTERVAL_CONFIDENCE = 0.95
#: Resamples of the moving-block bootstrap.
BOOTSTRAP_DRAWS = 4000
#: Bootstrap block length in horizons: blocks of 2H steps hold a whole run of violations (a run
#: is at most about H steps long, the horizons that contain one dry stretch of the true future).
BOOTSTRAP_BLOCK_HORIZONS = 2
#: The CSV's columns, in order.
COLUMNS = ("case", "epsilon", "mode", "scenarios_used", "hours", "cumulative_cost", "dry_cost", "demand_cost",
           "dry_hours", "dry_hours_over_1mm", "dry_frequency", "dry_frequency_over_1mm", "degraded_steps",
           "fallback_steps", "horizon_steps", "horizon_violations", "horizon_violation_frequency",
           "horizon_violation_low", "horizon_violation_high", "horizon_violation_events",
           "horizon_bootstrap_low", "horizon_bootstrap_high", "horizon_blocks", "horizon_block_violations",
           "horizon_block_low", "horizon_block_high", "epsilon_posterior_mean",
           "test_violation_frequency_mean", "test_violation_upper_mean", "wall_time_s")

#: Controller outputs recorded per step, by time-series column.
OUTPUTS = {"plan_status": "plan_status", "scenarios_used": "scenarios_used",
           "support_scenarios": "support_scenarios", "epsilon_posterior": "epsilon_posterior",
           "test_violation_frequency": "test_violation_frequency",
           "test_violation_upper": "test_violation_upper", "external_min_level_m": "external_min_level",
           "predicted_min_level_m": "predicted_min_level", "solve_time_s": "solve_time"}


class TradeoffError(ValueError):
    """Bad study input (an unknown mode, a case without data, too short an inflow series)."""


@dataclass(frozen=True)
class Case:
    """One true inflow series: `inflow_m3s[k]` is the mean inflow of hour k from FMI time 0, at
    least hours + H values (the last steps' true future); `previous_inflow_m3s` that of hour -1."""

    name: str
    inflow_m3s: np.ndarray
    previous_inflow_m3s: float


@dataclass
class StudyRun:
    """One closed loop of the study: its time series and the row of the table."""

    case: str
    epsilon: float
    mode: str
    columns: dict[str, np.ndarray]
    row: dict = field(default_factory=dict)


def clopper_pearson(successes: int, trials: int, confidence: float = INTERVAL_CONFIDENCE) -> tuple[float, float]:
    """The two-sided Clopper-Pearson interval of a binomial proportion (exact, from the beta
    quantiles). (0, 1) for no trials."""
    from scipy.stats import beta

    if trials < 0 or not 0 <= successes <= trials:
        raise TradeoffError(f"need 0 <= successes <= trials (got {successes}, {trials})")
    if trials == 0:
        return 0.0, 1.0
    alpha = 1.0 - confidence
    low = 0.0 if successes == 0 else float(beta.ppf(alpha / 2, successes, trials - successes + 1))
    high = 1.0 if successes == trials else float(beta.ppf(1 - alpha / 2, successes + 1, trials - successes))
    return low, high


def violation_events(flags: np.ndarray, horizon: int) -> int:
    """The clusters of violating steps: runs of True in `flags`, two runs joined when fewer than
    `horizon` steps apart (their horizons overlap)."""
    steps = np.flatnonzero(np.asarray(flags, dtype=bool))
    if steps.size == 0:
        return 0
    return int(1 + (np.diff(steps) >= horizon).sum())


def block_counts(flags: np.ndarray, block: int) -> tuple[int, int]:
    """(violating blocks, blocks): `flags` cut into consecutive blocks of `block` steps (a last,
    shorter block counts as one), a block violating when any of its steps does."""
    flags = np.asarray(flags, dtype=bool)
    if block < 1:
        raise TradeoffError(f"need a block of at least one step, got {block}")
    starts = range(0, len(flags), block)
    return int(sum(bool(flags[i : i + block].any()) for i in starts)), len(starts)


def block_bootstrap(series: list[np.ndarray], block: int, draws: int = BOOTSTRAP_DRAWS,
                    confidence: float = INTERVAL_CONFIDENCE, seed: int = 20261217) -> tuple[float, float]:
    """The percentile interval of the pooled frequency of True over `series` (one flag array per
    run), by the circular moving-block bootstrap: each run is rebuilt from ceil(n / block)
    blocks of `block` consecutive steps starting at uniform positions (wrapping at its end), runs
    resampled separately and pooled. (0, 0) when nothing violated: the bootstrap cannot see a
    rate it never observed (the block interval can)."""
    rng = np.random.default_rng(seed)
    total_steps = sum(len(f) for f in series)
    if total_steps == 0:
        return 0.0, 1.0
    counts = np.zeros(draws)
    for flags in series:
        flags = np.asarray(flags, dtype=float)
        n = len(flags)
        if n == 0 or not flags.any():
            continue
        length = min(block, n)
        wrapped = np.concatenate([flags, flags[: length - 1]])
        window = np.concatenate([[0.0], np.cumsum(wrapped)])
        block_sums = window[length : length + n] - window[:n]  # the block starting at each step
        blocks = -(-n // length)
        starts = rng.integers(0, n, size=(draws, blocks))
        sums = block_sums[starts]
        # The last block is cut so that each resample has n steps, like the run.
        last = n - (blocks - 1) * length
        if last < length:
            sums[:, -1] = window[starts[:, -1] + last] - window[starts[:, -1]]
        counts += sums.sum(axis=1)
    alpha = 1.0 - confidence
    low, high = np.quantile(counts / total_steps, [alpha / 2, 1 - alpha / 2])
    return float(low), float(high)


def horizon_statistics(flags_by_run: list[np.ndarray], horizon: int) -> dict:
    """The per-horizon violation counts and the three intervals (module doc) of one run or of
    several pooled: steps as trials, the moving-block bootstrap, blocks of H steps as trials."""
    steps = sum(len(f) for f in flags_by_run)
    violations = int(sum(int(np.count_nonzero(f)) for f in flags_by_run))
    low, high = clopper_pearson(violations, steps)
    boot_low, boot_high = block_bootstrap(flags_by_run, BOOTSTRAP_BLOCK_HORIZONS * horizon)
    block_hits, blocks = (sum(x) for x in zip(*(block_counts(f, horizon) for f in flags_by_run)))
    block_low, block_high = clopper_pearson(block_hits, blocks)
    return {"horizon_steps": steps, "horizon_violations": violations,
            "horizon_violation_frequency": violations / steps if steps else float("nan"),
            "horizon_violation_low": low, "horizon_violation_high": high,
            "horizon_violation_events": sum(violation_events(f, horizon) for f in flags_by_run),
            "horizon_bootstrap_low": boot_low, "horizon_bootstrap_high": boot_high,
            "horizon_blocks": blocks, "horizon_block_violations": block_hits,
            "horizon_block_low": block_low, "horizon_block_high": block_high}


def paper_case(reservoir_fmu: Path, hours: int, horizon: int) -> Case:
    """The paper's case: the inflow bundled in the Reservoir FMU from its start date."""
    from .scenario_case import hourly_inflow

    inflow, previous, _ = hourly_inflow(reservoir_fmu, defaults.start_date(reservoir_fmu), hours + horizon)
    return Case("paper-2000", inflow, previous)


def record_cases(years, hours: int, horizon: int) -> list[Case]:
    """The record's test years' Jan-Mar windows (`montecarlo.record_realizations`: the observed
    daily inflow from 1 January, held hourly; the controller keeps its 2000 calendar)."""
    from .montecarlo import record_realizations

    if not lake_data.data_available():
        raise TradeoffError(f"no Lake Como record at {paths.data_dir()} (set LARIO_DATA) for the test years")
    return [Case(r.name, r.inflow_m3s, r.previous_inflow_m3s) for r in record_realizations(hours + horizon, years)]


def run_loop(controller_fmu: Path, reservoir_fmu: Path, case: Case, hours: int, parameters: dict,
             progress: Callable[[int], None] | None = None) -> tuple[dict[str, np.ndarray], float]:
    """The scenario strategy's closed loop over `hours` steps of `case` (module doc: the master
    of `closed_loop` with the true future on `forecast[1..H]` at every step). Returns the time
    series and the wall time."""
    step_s = defaults.default_experiment(controller_fmu).step_s
    level_start_m = defaults.start_value(reservoir_fmu, "level_start")
    started = time.perf_counter()
    with Slave(controller_fmu, "mpc-tradeoff") as ctrl, Slave(reservoir_fmu, "lake") as lake:
        for slave in (ctrl, lake):
            slave.slave.setupExperiment(startTime=0.0, stopTime=hours * step_s)
        lake.set(level_start=level_start_m)
        ctrl.set(strategy=STRATEGY_CODES["scenario"], **parameters)
        for slave in (ctrl, lake):
            slave.slave.enterInitializationMode()
        for slave in (ctrl, lake):
            slave.slave.exitInitializationMode()
        horizon = int(ctrl.get("horizon"))
        if len(case.inflow_m3s) < hours + horizon:
            raise TradeoffError(f"case {case.name} has {len(case.inflow_m3s)} hours of inflow, the run needs "
                                f"{hours} + H = {hours + horizon}")
        forecast_vrs = [ctrl.vr(f"forecast[{i + 1}]") for i in range(horizon)]
        rows: dict[str, list] = {name: [] for name in ("time_s", "level_m", "inflow_m3s", "release_m3s",
                                                      "release_decision_m3s", "demand_m3s", *OUTPUTS)}
        last_inflow = case.previous_inflow_m3s
        for k in range(hours):
            t = k * step_s
            ctrl.set(level=lake.get("level"), inflow=last_inflow)
            ctrl.slave.setReal(forecast_vrs, [float(q) for q in case.inflow_m3s[k : k + horizon]])
            ctrl.slave.doStep(currentCommunicationPoint=t, communicationStepSize=step_s)
            decision = ctrl.get("release_decision")
            lake.set(release_decision=decision, inflow=float(case.inflow_m3s[k]))
            lake.slave.doStep(currentCommunicationPoint=t, communicationStepSize=step_s)
            level, release, inflow_mean = lake.get_reals(["level", "release", "inflow_mean"])
            last_inflow = inflow_mean
            rows["time_s"].append(t + step_s)
            rows["level_m"].append(level)
            rows["inflow_m3s"].append(inflow_mean)
            rows["release_m3s"].append(release)
            rows["release_decision_m3s"].append(decision)
            rows["demand_m3s"].append(ctrl.get("demand_now"))
            for column, name in OUTPUTS.items():
                rows[column].append(ctrl.get(name))
            if progress is not None:
                progress(k + 1)
        for slave in (ctrl, lake):
            slave.slave.terminate()
    return {n: np.asarray(v, dtype=float) for n, v in rows.items()}, time.perf_counter() - started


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
                tick = max(1, hours // 10)
                started = time.perf_counter()

                def report(k: int, label=label, tick=tick, started=started) -> None:
                    if progress and (k % tick == 0 or k == hours):
                        print(f"{label}: {k}/{hours} h, {time.perf_counter() - started:.0f} s", flush=True)

                columns, wall = run_loop(controller_fmu, reservoir_fmu, case, hours,
                                         {**base, "epsilon": epsilon, "dry_constraint": mode}, report)
                row = table_row(case.name, epsilon, mode, columns, wall, dry_level_m, horizon)
                rows.append(row)
                flags[(case.name, epsilon, mode)] = columns["external_min_level_m"] < dry_level_m
                _write_series(columns, out / "runs" / f"{case.name}__eps{epsilon:g}__{mode}.csv")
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


#: The pooled table's columns.
POOLED_COLUMNS = ("cases", "runs", "epsilon", "mode", "horizon_steps", "horizon_violations",
                  "horizon_violation_frequency", "horizon_violation_low", "horizon_violation_high",
                  "horizon_violation_events", "horizon_bootstrap_low", "horizon_bootstrap_high", "horizon_blocks",
                  "horizon_block_violations", "horizon_block_low", "horizon_block_high", "dry_hours",
                  "dry_hours_over_1mm", "cumulative_cost")


def pooled_rows(rows: list[dict], flags: dict[tuple[str, float, str], np.ndarray], horizon: int) -> list[dict]:
    """Per (ε, mode): the record's test years (cases `record-*`) pooled, the per-horizon
    violation statistics computed on the joined runs (`horizon_statistics`), dry hours and J
    summed. None when fewer than two record cases ran at that (ε, mode)."""
    groups: dict[tuple[float, str], list[dict]] = {}
    for row in rows:
        if str(row["case"]).startswith("record-"):
            groups.setdefault((float(row["epsilon"]), row["mode"]), []).append(row)
    pooled = []
    for (epsilon, mode), members in sorted(groups.items(), key=lambda g: (-g[0][0], g[0][1])):
        if len(members) < 2:
            continue
        series = [flags[(r["case"], r["epsilon"], r["mode"])] for r in members]
        pooled.append({"cases": "record (" + " ".join(str(r["case"])[7:] for r in members) + ")",
                       "runs": len(members), "epsilon": epsilon, "mode": mode,
                       **horizon_statistics(series, horizon),
                       "dry_hours": int(sum(r["dry_hours"] for r in members)),
                       "dry_hours_over_1mm": int(sum(r["dry_hours_over_1mm"] for r in members)),
                       "cumulative_cost": float(sum(r["cumulative_cost"] for r in members))})
    return pooled


def read_flags(directory: Path, row: dict, dry_level_m: float) -> np.ndarray:
    """The per-step violation flags of one run of a study directory, from its time series."""
    path = Path(directory) / "runs" / f"{row['case']}__eps{float(row['epsilon']):g}__{row['mode']}.csv"
    if not path.is_file():
        raise TradeoffError(f"{path} does not exist: the run's time series is needed for its intervals")
    with open(path, newline="") as handle:
        external = np.array([float(r["external_min_level_m"]) for r in csv.DictReader(handle)])
    return external < dry_level_m


def _write_series(columns: dict[str, np.ndarray], path: Path) -> None:
    names = list(columns)
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(names)
        for i in range(len(columns[names[0]])):
            writer.writerow([repr(float(columns[n][i])) for n in names])


def write_csv(rows: list[dict], path: Path, columns=COLUMNS) -> None:
    """The table as CSV, `columns` in order."""
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: row[k] for k in columns})


def read_csv(path: Path) -> list[dict]:
    """The rows of a tradeoff.csv, numbers as numbers."""
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        for key, value in row.items():
            if key not in ("case", "mode", "cases"):
                row[key] = float(value)
    return rows


def _fmt(value, digits: int = 3) -> str:
    if isinstance(value, float) and math.isnan(value):
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}g}" if abs(value) < 1 else f"{value:.1f}"
    return str(value)


def _interval(row: dict, key: str) -> str:
    return f"[{row[key + '_low']:.4f}, {row[key + '_high']:.4f}]"


def write_markdown(rows: list[dict], path: Path, dry_level_m: float, pooled: list[dict] | None = None) -> None:
    """The table in markdown, one line per run, then the record's test years pooled per
    (ε, mode), with the definitions' short form."""
    lines = [f"# Trade-off: cost J against dry hours, dry level h_D = {dry_level_m} m", "",
             "Horizon violation: steps whose plan, applied with the true inflow of the next H hours, goes below "
             f"h_D (`external_min_level`). Intervals, two-sided {INTERVAL_CONFIDENCE:.0%}: *steps*, Clopper-Pearson "
             "with the steps as independent trials (too narrow: violations come in runs); *bootstrap*, moving "
             f"blocks of {BOOTSTRAP_BLOCK_HORIZONS}H steps; *blocks*, Clopper-Pearson on blocks of H steps, a block "
             "violating when any of its steps does (its upper end bounds the per-step frequency). Events: runs of "
             "violating steps, joined when fewer than H steps apart. Means are over the steps; – where the "
             "controller does not compute the value.", "",
             "| case | ε | mode | K | J | J dry | J demand | dry h | dry h > 1 mm | dry freq | degraded | "
             "horizon viol. | events | freq | steps CI | bootstrap CI | blocks viol. | blocks CI | mean ε_post | "
             "mean test upper | wall s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['epsilon']:g} | {r['mode']} | {int(r['scenarios_used'])} | {r['cumulative_cost']:.1f} | "
            f"{r['dry_cost']:.1f} | {r['demand_cost']:.1f} | {int(r['dry_hours'])} | {int(r['dry_hours_over_1mm'])} | "
            f"{r['dry_frequency']:.4f} | {int(r['degraded_steps'])} | {int(r['horizon_violations'])}/"
            f"{int(r['horizon_steps'])} | {int(r['horizon_violation_events'])} | "
            f"{r['horizon_violation_frequency']:.4f} | {_interval(r, 'horizon_violation')} | "
            f"{_interval(r, 'horizon_bootstrap')} | {int(r['horizon_block_violations'])}/{int(r['horizon_blocks'])} | "
            f"{_interval(r, 'horizon_block')} | {_fmt(r['epsilon_posterior_mean'])} | "
            f"{_fmt(r['test_violation_upper_mean'])} | {r['wall_time_s']:.0f} |")
    if pooled:
        lines += ["", "## The record's test years pooled", "",
                  "| ε | mode | runs | horizon viol. | events | freq | steps CI | bootstrap CI | blocks viol. | "
                  "blocks CI | dry h | dry h > 1 mm | J total |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in pooled:
            lines.append(
                f"| {r['epsilon']:g} | {r['mode']} | {int(r['runs'])} | {int(r['horizon_violations'])}/"
                f"{int(r['horizon_steps'])} | {int(r['horizon_violation_events'])} | "
                f"{r['horizon_violation_frequency']:.5f} | {_interval(r, 'horizon_violation')} | "
                f"{_interval(r, 'horizon_bootstrap')} | {int(r['horizon_block_violations'])}/{int(r['horizon_blocks'])}"
                f" | {_interval(r, 'horizon_block')} | {int(r['dry_hours'])} | {int(r['dry_hours_over_1mm'])} | "
                f"{r['cumulative_cost']:.1f} |")
        lines += ["", "Cases pooled: " + "; ".join(f"ε {r['epsilon']:g} {r['mode']}: {r['cases']}" for r in pooled)]
    path.write_text("\n".join(lines) + "\n")


#: Above this many cases the figure draws the record's test years pooled, not one line each.
PLOT_CASES_MAX = 4


def _plot_series(rows: list[dict], pooled: list[dict] | None) -> list[tuple[str, str, list[dict]]]:
    """(label, mode, rows by ε) for each line of the figure: every case when there are few,
    else the cases that are not test years and the test years pooled (`pooled_rows`)."""
    cases = sorted({r["case"] for r in rows})
    if pooled and len(cases) > PLOT_CASES_MAX:
        cases = [c for c in cases if not str(c).startswith("record-")]
    series = []
    for case in cases:
        for mode in ("none", "scenario", "soft-scenario"):
            chosen = [r for r in rows if r["case"] == case and r["mode"] == mode]
            if chosen:
                series.append((str(case), mode, chosen))
    if pooled and len(sorted({r["case"] for r in rows})) > PLOT_CASES_MAX:
        for mode in ("none", "scenario", "soft-scenario"):
            chosen = [{**r, "dry_frequency": r["dry_hours"] / r["horizon_steps"]} for r in pooled if r["mode"] == mode]
            if chosen:
                series.append((f"test years pooled ({int(chosen[0]['runs'])})", mode, chosen))
    return [(label, mode, sorted(chosen, key=lambda r: r["epsilon"])) for label, mode, chosen in series]


def plot(rows: list[dict], path: Path, pooled: list[dict] | None = None) -> None:
    """Left: cost J against the measured frequency of hours below the dry level, one marker per
    run (shape by mode, colour by case), each labelled with its ε. Right: the per-horizon
    violation frequency against ε, with the bootstrap's lower and the block interval's upper
    end. With more than PLOT_CASES_MAX cases the test years are drawn pooled."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, right) = plt.subplots(1, 2, figsize=(14, 5.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    markers = {"none": "o", "scenario": "s", "soft-scenario": "^"}
    series = _plot_series(rows, pooled)
    labels = sorted({label for label, _, _ in series})
    for label, mode, chosen in series:
        colour = colours[labels.index(label) % len(colours)]
        style = "-" if mode == "scenario" else ":"
        x = [r["dry_frequency"] for r in chosen]
        y = [r["cumulative_cost"] for r in chosen]
        ax.plot(x, y, marker=markers[mode], linestyle=style, color=colour, label=f"{label}, {mode}")
        for r, xi, yi in zip(chosen, x, y):
            ax.annotate(f"ε={r['epsilon']:g}", (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=7)
        # Each line shifted right by 3 % of ε per line, so that equal-ε points do not overlap.
        shift = 1 + 0.03 * series.index((label, mode, chosen))
        eps = np.array([r["epsilon"] for r in chosen])
        freq = np.array([r["horizon_violation_frequency"] for r in chosen])
        # From the bootstrap's lower end to the block interval's upper end (module doc): the
        # robust intervals, not the steps' one, which clustering makes too narrow.
        errors = np.array([np.maximum(0.0, freq - [r["horizon_bootstrap_low"] for r in chosen]),
                           np.maximum(0.0, [r["horizon_block_high"] for r in chosen] - freq)])
        right.errorbar(eps * shift, freq, yerr=errors, marker=markers[mode], capsize=3, linestyle=style,
                       color=colour, label=f"{label}, {mode}")
    ax.set_xlabel("measured frequency of hours below the dry level")
    ax.set_ylabel("cost J (paper's a-posteriori cost)")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_title("Cost against dry-hour frequency, by ε and dry_constraint", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    grid = np.array(sorted({r["epsilon"] for r in rows}))
    right.plot(grid, grid, color="black", linewidth=1, label="frequency = ε")
    right.set_xscale("log")
    right.set_yscale("symlog", linthresh=1e-3)
    right.set_ylim(bottom=0.0)
    right.set_xlabel("ε")
    right.set_ylabel("per-horizon violation frequency")
    right.set_title(f"Plans whose true next H hours go below the dry level\n(bars: {INTERVAL_CONFIDENCE:.0%} "
                    "bootstrap lower end to block-interval upper end)", fontsize=10)
    right.grid(True, alpha=0.3)
    right.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def study_cases(names: list[str], hours: int, horizon: int, reservoir_fmu: Path) -> list[Case]:
    """The cases by name: `paper` (the paper's 2000 case) and `record` (every test year) or
    `record-<year>`."""
    from .montecarlo import RECORD_TEST_YEARS

    cases = []
    for name in names:
        if name == "paper":
            cases.append(paper_case(reservoir_fmu, hours, horizon))
        elif name == "record":
            cases += record_cases(RECORD_TEST_YEARS, hours, horizon)
        elif name.startswith("record-") and name[7:].isdigit():
            cases += record_cases([int(name[7:])], hours, horizon)
        else:
            raise TradeoffError(f"unknown case {name!r}; choose paper, record or record-<year>")
    return cases


def add_parser(commands) -> None:
    """The `tradeoff` subcommand of lario-cosim."""
    parser = commands.add_parser("tradeoff", help="cost against dry hours for each epsilon and dry_constraint "
                                 "mode (scenario strategy)")
    parser.add_argument("--cases", default="paper", help="comma list of paper, record (every test year) or "
                        "record-<year> (default paper)")
    parser.add_argument("--epsilons", default=",".join(map(str, STUDY_EPSILONS)))
    parser.add_argument("--modes", default=",".join(STUDY_MODES))
    parser.add_argument("--hours", type=int, help="closed-loop steps (default: the controller's DefaultExperiment)")
    parser.add_argument("--scenarios", type=int, default=0, help="K (default 0: K from epsilon and beta)")
    parser.add_argument("--test-scenarios", type=int, help="fresh scenarios of the per-step check "
                        "(default: the controller's test_scenarios)")
    parser.add_argument("--seed", type=int)
    parser.add_argument("--scenario-model", help="the controller's scenario_model (default: its start value, "
                        "prophet-daily-ar)")
    parser.add_argument("--controller", default=str(paths.CONTROLLER_FMU))
    parser.add_argument("--reservoir", default=str(paths.RESERVOIR_FMU))
    parser.add_argument("--out", default="out/tradeoff")
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument("--combine", nargs="+", metavar="DIR",
                        help="run nothing: join the tradeoff.csv of earlier studies (e.g. run in parallel, one "
                             "per epsilon) into --out's tradeoff.csv, tradeoff.md and tradeoff.png")
    parser.set_defaults(run=main)


def combine(directories: list[Path], out: Path, dry_level_m: float, horizon: int) -> list[dict]:
    """Joins the tradeoff.csv of `directories` (in order) into DIR/tradeoff.csv, .md, .png and
    the pooled table; every run's intervals are recomputed from its time series in
    `<directory>/runs/`, so studies written before a statistic existed join too."""
    rows = []
    flags: dict[tuple[str, float, str], np.ndarray] = {}
    for directory in directories:
        table = Path(directory) / "tradeoff.csv"
        if not table.is_file():
            raise TradeoffError(f"{table} does not exist (an unfinished or failed study?)")
        for row in read_csv(table):
            key = (row["case"], row["epsilon"], row["mode"])
            if key in flags:
                raise TradeoffError(f"run {key} appears twice among the studies joined")
            flags[key] = read_flags(Path(directory), row, dry_level_m)
            rows.append({**row, **horizon_statistics([flags[key]], horizon)})
    out.mkdir(parents=True, exist_ok=True)
    pooled = pooled_rows(rows, flags, horizon)
    write_csv(rows, out / "tradeoff.csv")
    write_csv(pooled, out / "tradeoff-pooled.csv", POOLED_COLUMNS)
    write_markdown(rows, out / "tradeoff.md", dry_level_m, pooled)
    plot(rows, out / "tradeoff.png", pooled)
    return rows


def main(args) -> int:
    import sys

    controller, reservoir = Path(args.controller), Path(args.reservoir)
    for fmu in (controller, reservoir):
        if not fmu.is_file():
            print(f"lario-cosim: {fmu} does not exist; run `make fmus` first", file=sys.stderr)
            return 2
    if args.combine:
        try:
            rows = combine([Path(d) for d in args.combine], Path(args.out), defaults.dry_level_m(controller),
                           int(defaults.start_value(controller, "horizon")))
        except TradeoffError as error:
            print(f"lario-cosim: {error}", file=sys.stderr)
            return 2
        print(f"wrote {Path(args.out) / 'tradeoff.csv'}, tradeoff.md, tradeoff.png ({len(rows)} runs)")
        return 0
    try:
        epsilons = [float(e) for e in args.epsilons.split(",") if e.strip()]
        modes = [m.strip() for m in args.modes.split(",") if m.strip()]
        hours = args.hours or defaults.default_experiment(controller).steps
        horizon = int(defaults.start_value(controller, "horizon"))
        cases = study_cases([c.strip() for c in args.cases.split(",") if c.strip()], hours, horizon, reservoir)
        parameters = {"scenario_count": args.scenarios}
        if args.test_scenarios is not None:
            parameters["test_scenarios"] = args.test_scenarios
        if args.seed is not None:
            parameters["seed"] = args.seed
        if args.scenario_model is not None:
            parameters["scenario_model"] = args.scenario_model
        rows = run_study(cases, epsilons, modes, hours, Path(args.out), controller, reservoir, parameters,
                         progress=not args.quiet)
    except (TradeoffError, ValueError) as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        return 2
    print(f"wrote {Path(args.out) / 'tradeoff.csv'}, tradeoff.md, tradeoff.png ({len(rows)} runs)")
    return 0
