"""The Monte Carlo campaign's report: DIR/summary.csv, realization_statistics.csv and .png,
boxplot.png (paper Fig. 5) and report.md, from the task files on disk."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np

from .. import defaults, lake_data
from ..campaigns import store
from ..defaults import DRY_COST_WEIGHT
from ..report import montecarlo_depth_table
from .. import paired
from .aggregation import (NEGLIGIBLE_COST, REFERENCE, _origins, _values, paired_comparisons, summary_rows, win_rate,
                          write_summary)
from .realizations import (STATISTICS_TOLERANCE, Realization, _autocorrelations, _windows, load_realization,
                           statistics_rows, write_statistics)


def plot_boxplot(rows: list[dict], strategies: list[str], path: Path) -> None:
    """J/J_oracle per strategy, one panel per realization origin (paper Fig. 5; the oracle,
    1 by definition, is not shown)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [s for s in strategies if s != REFERENCE]
    origins = _origins(rows)
    fig, axes = plt.subplots(1, len(origins), figsize=(1.1 * len(shown) * len(origins) + 1.5, 5.2), squeeze=False)
    for ax, origin in zip(axes[0], origins):
        data = [_values(rows, s, "normalized_cost", origin) for s in shown]
        ax.boxplot(data, tick_labels=[s.replace("deterministic-", "det.-\n").replace("@", "\n") for s in shown],
                   flierprops={"marker": "+", "markeredgecolor": "red"}, medianprops={"color": "tab:red"})
        jitter = np.random.default_rng(0)  # fixed: the same figure for the same results
        for i, values in enumerate(data, start=1):
            ax.plot(i + jitter.uniform(-0.12, 0.12, values.size), values, ".", color="0.5", alpha=0.5, ms=4)
        ax.axhline(1.0, color="tab:green", lw=0.8, ls="--", label="oracle = 1")
        n = max((len(d) for d in data), default=0)
        ax.set_title(f"{origin} realizations (n = {n})")
        ax.set_ylabel("J / J_oracle")
        ax.tick_params(axis="x", labelsize=7)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    fig.suptitle("Normalised closed-loop cost per realization (paper Fig. 5)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_statistics(realizations: list[Realization], path: Path, directory: Path | None = None) -> bool:
    """DIR/realization_statistics.png: the mean inflow per day of the window (the seasonal
    cycle, with the 10-90 % range of the days across windows) and the autocorrelation at lags
    1-14 days, for each origin of the realizations and the record's training and test years.
    False (nothing written) without realizations of 90 days."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = {o: _windows(realizations, o) for o in ("record", "generator")}
    groups = {o: w for o, w in groups.items() if w}
    if not groups:
        return False
    if lake_data.data_available(directory):
        for name, years in (("record training years", lake_data.training_years(directory)),
                            ("record test years", lake_data.record_test_years(directory))):
            groups[name] = [lake_data.daily("inflow", dt.date(y, 1, 1), dt.date(y, 3, 31), directory)[:90] for y in years]
    styles = {"record": ("tab:green", "-"), "generator": ("tab:blue", "-"),
              "record training years": ("k", "--"), "record test years": ("tab:gray", ":")}
    fig, (cycle, acf) = plt.subplots(1, 2, figsize=(11, 4.2))
    days = np.arange(1, 91)
    lags = range(1, 15)
    for name, windows in groups.items():
        color, ls = styles[name]
        stack = np.stack(windows)
        label = f"{name} (n = {len(windows)})"
        cycle.plot(days, stack.mean(axis=0), color=color, ls=ls, lw=1.3, label=label)
        if name in ("generator", "record training years"):
            cycle.fill_between(days, *np.percentile(stack, [10, 90], axis=0), color=color, alpha=0.12)
        acf.plot(list(lags), _autocorrelations(windows, lags), color=color, ls=ls, marker="o", ms=3, label=label)
    cycle.set_xlabel("day of the window (1 = first day)")
    cycle.set_ylabel("mean daily inflow [m3/s]")
    cycle.set_title("Seasonal cycle (bands: 10-90 % across windows)")
    acf.set_xlabel("lag [days]")
    acf.set_ylabel("autocorrelation")
    acf.set_title("Autocorrelation of the daily inflow")
    for ax in (cycle, acf):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Monte Carlo realizations against the record (first 90 days)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _statistics_table(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    columns = [c for c in rows[0] if c not in ("statistic", "label")]
    lines = ["| statistic | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    for row in rows:
        cells = []
        for c in columns:
            value = row.get(c, "")
            if " vs " in c:
                # The target is the generator's agreement with the years it was fitted on.
                outside = c == "generator vs training years" and abs(value) > STATISTICS_TOLERANCE
                cells.append(f"{100 * value:+.1f} %" + (" (outside 15 %)" if outside else ""))
            else:
                cells.append(f"{value:.3f}" if row["statistic"].startswith("lag") else f"{value:.1f}")
        lines.append(f"| {row['label']} | " + " | ".join(cells) + " |")
    return lines


#: What each origin of a realization is, for the report.
_SOURCES = {"record": "the record: observed Jan-Mar of a test year", "generator": "the daily generator (seasonal log-AR)"}


def _realization_level(out: Path, name: str) -> float | None:
    """The start level saved with a realization (None: the campaign's)."""
    path = out / "realizations" / f"{name}.csv"
    return load_realization(path).level_start_m if path.is_file() else None


def _stat_line(values: np.ndarray, fmt: str = "{:.3f}") -> list[str]:
    if values.size == 0:
        return ["-"] * 5
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return [str(values.size), fmt.format(median), fmt.format(q1), fmt.format(q3), fmt.format(q3 - q1)]


def write_report(out: Path, rows: list[dict], strategies: list[str], dry_level_m: float | None = None,
                 statistics: list[dict] | None = None) -> Path:
    """DIR/report.md: settings, realization statistics, J/J_oracle median and IQR, the two
    scenario models side by side, win rates, dry hours and deficits."""
    dry_level = defaults.dry_level_m() if dry_level_m is None else dry_level_m
    settings = store.load_settings(out)
    runs = store.invocations(out)
    origins = _origins(rows)
    status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "failed", "missing")}
    n_origin = {o: len({r["realization"] for r in rows if r["origin"] == o}) for o in _origins(rows)}
    lines = [
        "# lario Monte Carlo validation (paper Section 4.2, Fig. 5)",
        "",
        f"- Realizations: {', '.join(f'{n} {o}' for o, n in n_origin.items())}. record: January-March of the "
        "record's test years from the day in 1-7 January with the controller's weekday of time 0, each from "
        "the level observed that day. generator: a seasonal AR model on the log daily inflow "
        f"(lario_cosim.inflow_generator) fitted on {settings.get('generator') or '-'}, seed {settings.get('generator_seed', settings.get('seed'))}, "
        f"from the campaign's start level. No realization comes from the controller's scenario models.",
        f"- {settings['hours']} hourly steps each from the controller's time 0 (its calendar and its 1999 history), "
        f"controller horizon {settings['horizon']} h, start level {settings['level_start_m']} m (generator), "
        f"controller parameters {settings['controller_parameters'] or '(FMU defaults)'}.",
        "- Runs: the strategies that use a scenario model run once per model (`strategy@model`): prophet-daily-ar "
        "(the controller's default) and prophet-hourly (the paper's setting).",
        f"- Tasks: {status['ok']} finished, {status['failed']} failed, {status['missing']} missing.",
        f"- Invocations: {len(runs)}; tasks run {sum(r['tasks_run'] for r in runs)}, wall time "
        f"{sum(r['elapsed_s'] for r in runs):.1f} s ({'; '.join(sorted({r['executor'] for r in runs if r['executor']}))}).",
        *([f"- Warning: the invocations used {len(store.fmu_hashes(out))} different FMU versions (sha256 of "
             "controller/reservoir in runs.jsonl): the tasks may not all come from the same build."]
          if len(store.fmu_hashes(out)) > 1 else []),
        f"- J = c_d C_dry + C_dmd summed over the run (paper eq. non-linear cost, c_d = {DRY_COST_WEIGHT:g}); J/J_oracle uses the "
        "oracle's J on the same realization (undefined where J_oracle = 0 or the oracle task failed).",
        "",
    ]
    if not statistics:
        lines += ["## Realization statistics", "", "None: the statistics need realizations of at least 90 days.", ""]
    else:
        lines += ["## Realization statistics", "",
                  "Daily values of the first 90 days of each realization against the record's first 90 days from 1 January "
                  f"(the target: the generator's statistics within {100 * STATISTICS_TOLERANCE:.0f} % of the training "
                  "years' it was fitted on; the record's windows and test years show how much 13 winters differ from "
                  "the training years by themselves; realization_statistics.csv):", "", *_statistics_table(statistics), ""]
        if (out / "realization_statistics.png").is_file():
            lines += ["![realization_statistics](realization_statistics.png)", ""]
    lines += ["## Source of each realization", "", "| realization | source | start level [m] |", "|---|---|---|"]
    for name in settings["realization_names"]:
        origin = next((r["origin"] for r in rows if r["realization"] == name), "-")
        level = _realization_level(out, name)
        level = float(settings["level_start_m"]) if level is None else level
        lines.append(f"| {name} | {_SOURCES.get(origin, origin)} | {level:.3f} |")
    lines.append("")
    for origin in origins:
        lines += [f"## {origin} realizations", "", "J/J_oracle:", "",
                  "| strategy | n | median | Q1 | Q3 | IQR | realizations with J < J_oracle | median J |",
                  "|---|---|---|---|---|---|---|---|"]
        for s in strategies:
            normalized = _values(rows, s, "normalized_cost", origin)
            cost = _values(rows, s, "cost", origin)
            median_cost = f"{np.median(cost):.4g}" if cost.size else "-"
            lines.append(f"| {s} | " + " | ".join(_stat_line(normalized)) + f" | {int((normalized < 1).sum())} | {median_cost} |")
        negligible = int((_values(rows, REFERENCE, "cost", origin) < NEGLIGIBLE_COST).sum())
        if negligible:
            lines += ["", f"On {negligible} of these realizations J_oracle < {NEGLIGIBLE_COST:g}: the oracle pays practically "
                      "nothing, J is made of solver-rounding deficits, and J/J_oracle there is a ratio of rounding noise."]
        scenario_runs = [s for s in strategies if defaults.parse_run(s)[0] == "scenario"]
        others = [s for s in strategies if defaults.parse_run(s)[0] not in ("scenario", REFERENCE)]
        if scenario_runs:
            lines += ["", "Win rate of the scenario strategy (J_scenario < J_other on the same realization):", "",
                      "| scenario run | over | wins | ties | compared | win rate |", "|---|---|---|---|---|---|"]
            for run_name in scenario_runs:
                for other in others + [s for s in scenario_runs if s != run_name]:
                    wins, ties, compared = win_rate(rows, run_name, other, origin)
                    rate = f"{wins / compared:.0%}" if compared else "-"
                    lines.append(f"| {run_name} | {other} | {wins} | {ties} | {compared} | {rate} |")
            for key, label in (("cost", "J"), ("dry_hours", "dry hours")):
                comparisons = paired_comparisons(rows, strategies, origin, key)
                if comparisons:
                    lines += ["", *paired.markdown_table(comparisons, f"Paired statistics over the {origin} "
                                                                      f"realizations: {label}")]
        lines += ["", f"Dry hours (h < {dry_level:g} m) and demand deficit:", "",
                  "| strategy | dry hours median | mean | max | realizations with dry hours | deficit hours median | "
                  "deficit peak median [m3/s] | demand cost median | fallback steps |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for s in strategies:
            dry = _values(rows, s, "dry_hours", origin)
            if dry.size == 0:
                lines.append(f"| {s} | - | - | - | - | - | - | - | - |")
                continue
            lines.append(f"| {s} | {np.median(dry):.0f} | {dry.mean():.1f} | {dry.max():.0f} | {int((dry > 0).sum())} of {dry.size} "
                         f"| {np.median(_values(rows, s, 'deficit_hours', origin)):.0f} "
                         f"| {np.median(_values(rows, s, 'deficit_peak_m3s', origin)):.1f} "
                         f"| {np.median(_values(rows, s, 'demand_cost', origin)):.1f} "
                         f"| {int(_values(rows, s, 'fallback_steps', origin).sum())} |")
        lines += ["", *montecarlo_depth_table(rows, strategies, origin, dry_level), ""]
    failed = [r for r in rows if r["status"] == "failed"]
    if failed:
        lines += ["## Failed tasks", "", "| realization | strategy | error |", "|---|---|---|"]
        lines += [f"| {r['realization']} | {r['strategy']} | {r['error'].replace('|', '/')} |" for r in failed]
        lines.append("")
    lines += ["The paper (Fig. 5) reports, qualitatively, that the scenario strategy's normalised cost is lower on "
              "average than both deterministic strategies', with outliers where a deterministic one does better; "
              "it gives no numbers.", "", "![boxplot](boxplot.png)", ""]
    report = out / "report.md"
    store.write_atomic(report, "\n".join(lines))
    return report


def write_aggregates(out: Path, realizations: list[Realization], strategies: list[str],
                     dry_level_m: float | None = None, settings=None, start=None) -> list[dict]:
    """DIR/summary.csv, DIR/boxplot.png and DIR/report.md from the task files on disk; h_D of
    the metrics is `dry_level_m` (None: the default controller's dry_level); `settings` and
    `start` (the realizations' calendar) add the lake's objectives to the summary."""
    rows = summary_rows(out, realizations, strategies, dry_level_m, settings, start)
    write_summary(rows, out / "summary.csv")
    statistics = statistics_rows(realizations)
    write_statistics(statistics, out / "realization_statistics.csv")
    plot_statistics(realizations, out / "realization_statistics.png")
    plot_boxplot(rows, strategies, out / "boxplot.png")
    write_report(out, rows, strategies, dry_level_m, statistics)
    return rows
