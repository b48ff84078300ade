"""The benchmark's report: DIR/report.md, benchmark.csv (every (case, run) with its metrics),
paired.csv (the paired tests), bound_check.csv (every run against the perfect-foresight bound,
`bound.check`), pareto.png (flood days against the squared deficit, with the bound's front) and
per_year.png. Nothing is bold unless it won a paired test (Holm-adjusted p < 0.05 with the
bootstrap interval of the mean difference on its side of 0)."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from .. import defaults, paired
from ..campaigns import store
from ..cases import Case, window_label
from ..closed_loop import HISTORICAL, metric_settings
from . import aggregation, bound
from .aggregation import OBJECTIVES, PAIRED_OBJECTIVES
from .plan import PAPER_CASE

#: Marker and colour per strategy of the figures (a run `strategy@model`: the model's marker).
COLORS = {"scenario": "tab:blue", "deterministic-forecast": "tab:orange", "deterministic-climatology": "tab:red",
          "oracle": "tab:green", "sop": "tab:purple", HISTORICAL: "black", "perfect-foresight": "tab:gray"}
MARKERS = {"prophet-daily-ar": "o", "prophet-hourly": "s", "": "D"}


def _look(run: str) -> tuple[str, str]:
    strategy, _, model = run.partition("@")
    return COLORS.get(strategy, "tab:brown"), MARKERS.get(model, "^")


def _cell(value, fmt: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return fmt.format(value)


def _label(name: str, cases: dict[str, Case]) -> str:
    return "paper-2000 (the FMUs' experiment)" if name == PAPER_CASE else name.removeprefix("year-")


def per_year_table(table: list[dict], cases: dict[str, Case], runs: list[str], key: str, fmt: str) -> list[str]:
    """Rows: the cases; columns: the runs; `–` where the run did not run on the case."""
    values = aggregation.by_run(table, key, years_only=False)
    lines = ["| case | " + " | ".join(runs) + " |", "|---|" + "---|" * len(runs)]
    for name in cases:
        lines.append(f"| {_label(name, cases)} | " + " | ".join(_cell(values.get(r, {}).get(name), fmt) for r in runs)
                     + " |")
    return lines


def means_table(table: list[dict], runs: list[str]) -> list[str]:
    """The mean annual objectives over the calendar years: each run over the years it ran (n),
    and every run over the years all of them ran (the only means that compare)."""
    keys = [(k, label, fmt) for k, label, fmt in OBJECTIVES if k in ("flood_days", "squared_deficit",
                                                                     "squared_deficit_terminal", "cumulative_cost",
                                                                     "dry_hours", "max_level_m",
                                                                     "operating_cost")]
    common = aggregation.common_cases(aggregation.by_run(table, "flood_days"), runs)
    lines = [f"Over the years all runs finished ({len(common)}: {', '.join(c.removeprefix('year-') for c in common) or 'none'}):",
             "", "| run | " + " | ".join(label for _, label, _ in keys) + " |", "|---|" + "---|" * len(keys)]
    for run in runs:
        cells = [_cell(aggregation.mean(aggregation.by_run(table, k).get(run, {}), common) if common else None, fmt)
                 for k, _, fmt in keys]
        lines.append(f"| {run} | " + " | ".join(cells) + " |")
    lines += ["", "Each run over the years it ran (n):", "",
              "| run | n | " + " | ".join(label for _, label, _ in keys) + " |", "|---|---|" + "---|" * len(keys)]
    for run in runs:
        own = aggregation.by_run(table, "flood_days").get(run, {})
        cells = [_cell(aggregation.mean(aggregation.by_run(table, k).get(run, {})), fmt) for k, _, fmt in keys]
        lines.append(f"| {run} | {len(own)} | " + " | ".join(cells) + " |")
    return lines


def paired_table(comparisons: list[paired.Comparison], label: str) -> list[str]:
    """One objective's pairs over the years (`paired.markdown_table`)."""
    return paired.markdown_table(comparisons, label, lambda case: case.removeprefix("year-"))


def write_paired_csv(tables: dict[str, list[paired.Comparison]], path: Path) -> None:
    rows = [c.row() for comparisons in tables.values() for c in comparisons]
    partial = path.with_name(path.name + ".part")
    with open(partial, "w", newline="") as handle:
        columns = list(rows[0]) if rows else ["a", "b", "objective"]
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    os.replace(partial, path)


def front_points(front_table: list[dict], weights: list[float], cases: list[str] | None = None
                 ) -> list[tuple[float, float, float]]:
    """(flood weight, flood days, squared deficit) of the bound's plans: means over `cases`
    (None: each weight's own finished years; a weight missing one of `cases` is left out)."""
    flood, deficit = (aggregation.by_run(front_table, k) for k in ("flood_days", "squared_deficit"))
    points = []
    for weight in weights:
        run = bound.run_name(weight)
        if run not in flood or (cases is not None and not all(c in flood[run] for c in cases)):
            continue
        points.append((weight, aggregation.mean(flood[run], cases), aggregation.mean(deficit[run], cases)))
    return points


def plot_pareto(table: list[dict], runs: list[str], path: Path, front_table: list[dict] | None = None,
                weights: list[float] | None = None) -> bool:
    """Left: each run's mean flood days per year against its mean daily squared deficit over
    the years every plotted run finished (the historical release and every strategy), and the
    perfect-foresight front (the bound's plans over its sweep of the flood weight, over the
    same years). Right: every (year, run), and each year's front. False without a finished
    calendar year."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    flood, deficit = aggregation.by_run(table, "flood_days"), aggregation.by_run(table, "squared_deficit")
    shown = [r for r in runs if r in flood and r in deficit]
    if not shown:
        return False
    common = aggregation.common_cases(flood, shown)
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 5.5))
    for run in shown:
        colour, marker = _look(run)
        if common:
            left.scatter(aggregation.mean(flood[run], common), aggregation.mean(deficit[run], common), color=colour,
                         marker=marker, s=70, label=run, edgecolors="k" if run == HISTORICAL else None)
        cases = list(flood[run])
        right.scatter([flood[run][c] for c in cases], [deficit[run].get(c, math.nan) for c in cases], color=colour,
                      marker=marker, s=28, alpha=0.7, label=run)
    left.set_title(f"Mean over the {len(common)} year{'s' if len(common) != 1 else ''} every run finished"
                   + (f" ({', '.join(c.removeprefix('year-') for c in common)})" if 0 < len(common) <= 6 else ""),
                   fontsize=10)
    if front_table and weights:
        points = front_points(front_table, weights, common) if common else []
        if len(points) > 1:
            left.plot([p[1] for p in points], [p[2] for p in points], color=COLORS[bound.BOUND], lw=1.2, ls="--",
                      marker=".", label="perfect-foresight front (w_f " + ", ".join(f"{p[0]:g}" for p in points) + ")")
        every = aggregation.by_run(front_table, "flood_days"), aggregation.by_run(front_table, "squared_deficit")
        for number, case in enumerate(sorted({c for v in every[0].values() for c in v})):
            line = [(every[0][r][case], every[1][r][case]) for r in (bound.run_name(w) for w in weights)
                    if case in every[0].get(r, {})]
            if len(line) > 1:
                right.plot(*zip(*line), color=COLORS[bound.BOUND], lw=0.8, ls="--", alpha=0.6,
                           label="perfect-foresight front of each year" if number == 0 else None)
    right.set_title("Every calendar year of every run", fontsize=10)
    for ax in (left, right):
        ax.set_xlabel("flood days of the window, a calendar year (end-of-day level above the flood level)")
        ax.set_ylabel("daily average squared deficit (Polimi)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Lake Como benchmark: flood control against water supply (both minimised)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def plot_per_year(table: list[dict], runs: list[str], path: Path) -> bool:
    """The squared deficit and the flood days of each calendar year, one line per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("squared_deficit", "daily average squared deficit"), ("flood_days", "flood days")]
    data = {key: aggregation.by_run(table, key) for key, _ in panels}
    if not any(data["flood_days"].values()):
        return False
    years = sorted({c for values in data["flood_days"].values() for c in values})
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    x = np.arange(len(years))
    for ax, (key, label) in zip(axes, panels):
        for run in runs:
            values = data[key].get(run, {})
            if not values:
                continue
            colour, marker = _look(run)
            ax.plot(x, [values.get(y, math.nan) for y in years], marker=marker, color=colour, lw=1, label=run)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[-1].set_xticks(x, [y.removeprefix("year-") for y in years])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _not_run_lines(settings: dict) -> list[str]:
    """The (case, run) pairs not run, grouped by run and reason."""
    lines = []
    for name, reason in settings.get("absent", {}).items():
        lines.append(f"- `{name}`: not run on any case: {reason}.")
    grouped: dict[tuple[str, str], list[str]] = {}
    for task_name, reason in settings.get("not_run", {}).items():
        case, _, run = task_name.partition("__")
        # The temporary resource path differs per probe; the reason is the same.
        short = reason.split("resources/")[-1] if "resources/" in reason else reason
        grouped.setdefault((run, short), []).append(case.removeprefix("year-"))
    for (run, reason), names in sorted(grouped.items()):
        lines.append(f"- `{run}` on {', '.join(names)}: the FMU refuses it: {reason}")
    return lines or ["- Every strategy ran on every case."]


def bound_lines(check: list[dict], front_table: list[dict], weights: list[float], cases: dict[str, Case]) -> list[str]:
    """The bound's section: the front (means per flood weight) and the check of every run
    against it (`bound.check`)."""
    lines = ["## The perfect-foresight bound", "",
             f"`lario bound` (docs/bound.md) on each case's window with the true inflow, for the flood weights "
             f"{', '.join(f'{w:g}' for w in weights)} (w_i = 1, w_dry = 1e5, no terminal term, margin 1 mm: its "
             f"defaults); each plan replayed through the Reservoir FMU by the master. The run `{bound.BOUND}` of the "
             f"tables is the plan at w_f = {bound.FLOOD_WEIGHT:g}; the bound minimises its own objective, not the "
             "paper's J. Every finished run of every case is scored with the bound's objective at each weight "
             "(same weights and convex forms, `metrics.operating_cost`) against the J the bound claims; "
             "bound_check.csv has every number.", ""]
    points = front_points(front_table, weights)
    if points:
        lines += ["| flood weight w_f | years | flood days | squared deficit |", "|---|---|---|---|"]
        flood = aggregation.by_run(front_table, "flood_days")
        lines += [f"| {w:g} | {len(flood[bound.run_name(w)])} | {f:.2f} | {d:.0f} |" for w, f, d in points] + [""]
    if not check:
        return lines + ["No bound was checked (none computed, or no finished run).", ""]
    replays = [r for r in check if bound.is_bound_run(r["run"])]
    others = [r for r in check if not bound.is_bound_run(r["run"])]
    beaten = [r for r in others if r["verdict"] == "BEATS THE BOUND"]
    differs = [r for r in replays if r["verdict"] != "replay gives the claim"]
    # The same trajectory: the plan's replay and the historical release (lario bound's sop is its
    # own simulation of the rule, beside the FMU's sop run in bound_check.csv, not the same run).
    scored = [r for r in check if r["lario_bound_relative_difference"] is not None and r["run"] != "sop"]
    pairs = sorted({(r["case"], r["flood_weight"]) for r in check})
    lines += [f"- {len(pairs)} (case, flood weight) pairs checked over {len({c for c, _ in pairs})} cases.",
              f"- The bound's plans replayed through the Reservoir FMU: {len(replays) - len(differs)} of "
              f"{len(replays)} "
              f"give the J the bound claims to {bound.TOLERANCE:g} (relative; largest difference "
              f"{max((abs(r['relative_difference']) for r in replays), default=math.nan):.1e})."]
    if scored:
        largest = max(r["lario_bound_relative_difference"] for r in scored)
        lines.append("- The same trajectories scored by lario bound (its replay of the plan, the historical release): "
                     f"largest relative difference from this scoring {largest:.1e}.")
    lines.append(f"- Runs scored against the bound: {len(others)}; at or above it: {len(others) - len(beaten)}; "
                 f"below it (a bug to look at: the bound is the best plan of its program): {len(beaten)}.")
    flagged = [f"| {_label(r['case'], cases)} | {r['flood_weight']:g} | {r['run']} | {r['objective']:.6g} | "
               f"{r['bound_objective']:.6g} | {r['relative_difference']:.2e} |" for r in beaten + differs]
    lines += [""]
    if flagged:
        lines += ["| case | w_f | run | J | bound J | relative difference |", "|---|---|---|---|---|---|", *flagged, ""]
    return lines


def write_report(out: Path, cases: dict[str, Case], settings: dict, controller_fmu: Path, reservoir_fmu: Path) -> Path:
    """DIR/report.md and its files from the task files on disk."""
    runs = settings["runs"]
    table = aggregation.rows(out, list(cases), runs, settings.get("not_run", {}), controller_fmu, reservoir_fmu)
    aggregation.write_csv(table, out / "benchmark.csv")
    tables = aggregation.paired_tables(table, runs, settings["scenario_models"])
    write_paired_csv(tables, out / "paired.csv")
    weights = sorted(settings.get("bound_flood_weights", [])) if bound.BOUND in runs else []
    front_table = aggregation.rows(out, list(cases), [bound.run_name(w) for w in weights], {}, controller_fmu,
                                   reservoir_fmu)
    check = bound.check(out, list(cases), runs, weights, metric_settings(controller_fmu, reservoir_fmu))
    bound.write_check(check, out / "bound_check.csv")
    pngs = [p for p, ok in ((out / "pareto.png", plot_pareto(table, runs, out / "pareto.png", front_table, weights)),
                            (out / "per_year.png", plot_per_year(table, runs, out / "per_year.png"))) if ok]
    status = {s: sum(r["status"] == s for r in table) for s in ("ok", "failed", "missing", "not run")}
    invocations = store.invocations(out)
    gaps = settings.get("history_gap_days", {})
    history_days = (defaults.start_value(controller_fmu, "history_days")
                    if "history_days" in defaults.start_values(controller_fmu) else None)
    thresholds = metric_settings(controller_fmu, reservoir_fmu)
    lines = [
        "# lario benchmark: the record's test years and the paper's case",
        "",
        "- Cases: " + ", ".join(
            f"{_label(n, cases)} ({window_label(c.start or defaults.start_date(reservoir_fmu), c.hours)}, from "
            + (f"{c.level_start_m:.3f} m" if c.level_start_m is not None else "the Reservoir's level_start") + ")"
            for n, c in cases.items()),
        "- Runs: " + ", ".join(runs) + ". historical: the record's daily release (the lake's outflow, "
        "../shared/data/lake_como/SOURCE.md) replayed into the Reservoir by the master; the others: the controller FMU's "
        "strategies (the oracle is the external strategy fed the true inflow)"
        + (f"; {bound.BOUND}: the plan of `lario bound` with the true inflow of the whole window (below), replayed "
           "into the Reservoir by the master" if bound.BOUND in runs else "") + ".",
        f"- Controller parameters: {settings['controller_parameters'] or '(FMU defaults)'}; horizon {settings['horizon']} h.",
        f"- Tasks: {status['ok']} finished, {status['failed']} failed, {status['missing']} missing, "
        f"{status['not run']} not run (below).",
        f"- Invocations: {len(invocations)}, tasks run {sum(r['tasks_run'] for r in invocations)}, wall time "
        f"{sum(r['elapsed_s'] for r in invocations):.0f} s ({'; '.join(sorted({r['executor'] for r in invocations if r['executor']}))}).",
        *([f"- Warning: the invocations used {len(store.fmu_hashes(out))} different FMU versions."]
          if len(store.fmu_hashes(out)) > 1 else []),
        *([f"- The scenario and deterministic-forecast runs fit the controller's scenario model on the history "
           "bundled in it (its `history_file`), which ends before the runs' starts by "
           + ", ".join(f"{n} days ({c.removeprefix('year-')})" for c, n in gaps.items() if n >= 0)
           + ": the forecaster bridges that gap. The climatology strategy's daily climatology is the FMU's "
           "(its `climatology_file`), whatever years it was computed from."]
          if any(n >= 0 for n in gaps.values()) else []),
        *(["- The scenario and deterministic-forecast runs fit the controller's scenario model on the record's "
           f"{'calendar year' if not history_days else f'{history_days} days'} before each start (its `history_days`; "
           "README, any start date of the record), and the climatology strategy's climatology is the record's "
           "day-of-year mean over 1946-1999 less the simulated year."]
          if history_days is not None else []),
        f"- Objectives (docs/metrics.md): flood days (end-of-day level > {thresholds.flood_level_m:g} m, the Reservoir's "
        "flood_level), the Polimi simulator's daily average squared deficit (and its terminal reading), the paper's J "
        f"(and its terminal reading), dry hours (h < {thresholds.dry_level_m:g} m, the controller's dry_level).",
        "",
        "## Not run, and why",
        "",
        *_not_run_lines(settings),
        "",
        "## Mean annual objectives (calendar years)",
        "",
        *means_table(table, runs),
        "",
    ]
    if pngs:
        lines += [f"![{p.stem}]({p.name})" for p in pngs] + [""]
    if weights:
        lines += bound_lines(check, front_table, weights, cases)
    lines += ["## Paired statistics over the calendar years", "",
              "Each scenario run against its deterministic twin (the same scenario model's deterministic-forecast), the "
              "climatology, sop and the historical release, on the years both finished; Holm's correction across the "
              "pairs of each table; a run is bold only where it wins the test (Holm p < 0.05 and the bootstrap "
              "interval on its side of 0). paired.csv has every number.", ""]
    for key in PAIRED_OBJECTIVES:
        label = next(label for k, label, _ in OBJECTIVES if k == key)
        lines += [*paired_table(tables[key], label), ""] if tables[key] else [f"### {label}", "", "No pair ran.", ""]
    lines += ["## Per case", ""]
    for key, label, fmt in OBJECTIVES:
        lines += [f"### {label}", "", *per_year_table(table, cases, runs, key, fmt), ""]
    failed = [r for r in table if r["status"] == "failed"]
    if failed:
        lines += ["## Failed tasks", "", "| case | run | error |", "|---|---|---|"]
        lines += [f"| {r['case']} | {r['run']} | {r['reason'].replace('|', '/')} |" for r in failed] + [""]
    report = out / "report.md"
    store.write_atomic(report, "\n".join(lines))
    return report
