"""The trade-off study's tables and figure: tradeoff.csv, tradeoff-pooled.csv (the record's
test years pooled per (ε, mode)), tradeoff.md and tradeoff.png; `combine` joins studies run
apart (e.g. one per ε)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .. import paired
from .errors import TradeoffError
from .intervals import BOOTSTRAP_BLOCK_HORIZONS, INTERVAL_CONFIDENCE, horizon_statistics

#: The CSV's columns, in order.
COLUMNS = ("case", "epsilon", "mode", "scenarios_used", "hours", "cumulative_cost", "dry_cost", "demand_cost",
           "dry_hours", "dry_hours_over_1mm", "dry_frequency", "dry_frequency_over_1mm", "degraded_steps",
           "fallback_steps", "horizon_steps", "horizon_violations", "horizon_violation_frequency",
           "horizon_violation_low", "horizon_violation_high", "horizon_violation_events",
           "horizon_bootstrap_low", "horizon_bootstrap_high", "horizon_blocks", "horizon_block_violations",
           "horizon_block_low", "horizon_block_high", "epsilon_posterior_mean",
           "test_violation_frequency_mean", "test_violation_upper_mean", "wall_time_s", "dry_depth_sum_m_h")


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


def write_csv(rows: list[dict], path: Path, columns=COLUMNS) -> None:
    """The table as CSV, `columns` in order."""
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: row.get(k, "") for k in columns})


def read_csv(path: Path) -> list[dict]:
    """The rows of a tradeoff.csv, numbers as numbers."""
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        for key, value in row.items():
            if key not in ("case", "mode", "cases"):
                # A column an older study did not write stays empty.
                row[key] = float(value) if value != "" else ""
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
    lines += paired_lines(rows)
    path.write_text("\n".join(lines) + "\n")


#: The endpoints of the paired comparison of the modes (the closed loop's, lower better).
PAIRED_ENDPOINTS = (("cumulative_cost", "J"), ("dry_depth_sum_m_h", "dry depth-sum [m h]"), ("dry_hours", "dry hours"))


def paired_lines(rows: list[dict]) -> list[str]:
    """Each constrained mode against `none` at the same ε over the cases both ran
    (`paired.compare`), one table per endpoint, Holm-adjusted within it."""
    modes = sorted({r["mode"] for r in rows} - {"none"})
    epsilons = sorted({float(r["epsilon"]) for r in rows})
    if "none" not in {r["mode"] for r in rows} or not modes:
        return []
    lines = ["", "## Paired: each constraint mode against none, at the same ε, over the cases"]
    for key, label in PAIRED_ENDPOINTS:
        comparisons = []
        for epsilon in epsilons:
            by = {m: {r["case"]: float(r[key]) for r in rows if float(r["epsilon"]) == epsilon and r["mode"] == m
                      and key in r and r[key] not in ("", None)} for m in ["none", *modes]}
            comparisons += [paired.compare(f"{m} ε={epsilon:g}", by[m], f"none ε={epsilon:g}", by["none"], key)
                            for m in modes]
        comparisons = paired.adjust([c for c in comparisons if c.n > 0])
        if comparisons:
            lines += ["", *paired.markdown_table(comparisons, label)]
    return lines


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
