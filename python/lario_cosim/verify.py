"""`lario-cosim verify`: the forecast verification of the scenario models (`lario verify`, the
Rust side, computes every score and judges the targets of docs/verify-targets.toml) with its
plots and intervals over the years.

Writes into DIR what `lario verify --dir DIR` writes (verification.csv, mean24.csv,
daily_leads.csv, report.md, summary.json), then month_lead.png (coverage and CRPS skill by month
and lead, origins at 00:00), coverage_vs_horizon.png, pit_histograms.png and crps_vs_horizon.png,
and appends to report.md the intervals over the years (a bootstrap of the verified years) of
each month-and-lead cell. It prints the headline first: the scores at origins with no hour of
the day observed and in the days not yet begun, then the targets.
"""

from __future__ import annotations

import argparse
import csv
import json
import random
import subprocess
import sys
from pathlib import Path

from . import paths

REFERENCES = ("climatology", "persistence", "last-hour")
#: The committed targets file `lario verify` is given (its built-in copy otherwise).
TARGETS_FILE = Path(__file__).resolve().parents[2] / "docs" / "verify-targets.toml"
#: Resamples of the years for the intervals.
BOOTSTRAP_RESAMPLES = 2000
MONTH_NAMES = ("Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec")


class VerifyError(Exception):
    """`lario verify` failed or could not run; `exit_code` is the command's (2: bad input)."""

    def __init__(self, message: str, exit_code: int = 2):
        super().__init__(message)
        self.exit_code = exit_code


def read_rows(path: Path, text_columns: tuple[str, ...] = ("source", "origins", "quantity")) -> list[dict]:
    """A CSV of lario verify, numbers as floats."""
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        for key, value in row.items():
            if key not in text_columns:
                row[key] = float(value)
    return rows


def read_daily(path: Path) -> list[dict]:
    """daily_leads.csv: month, year and lead as integers."""
    rows = read_rows(path, ("source", "origins", "quantity"))
    for row in rows:
        for key in ("month", "year", "lead_days", "n"):
            row[key] = int(row[key])
    return rows


def _by_lead(rows: list[dict], source: str, key: str, origins: str = "all") -> tuple[list[int], list[float]]:
    leads = sorted((int(r["quantity"][5:]), r[key]) for r in rows
                   if r["source"] == source and r["origins"] == origins and r["quantity"].startswith("lead-"))
    return [lead for lead, _ in leads], [value for _, value in leads]


def _sources(rows: list[dict]) -> list[str]:
    return list(dict.fromkeys(r["source"] for r in rows))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# ---------------------------------------------------------------------------------------------
# Leads of days: cells by month and lead, pooled over years, and intervals over the years


def pooled(rows: list[dict], source: str, origins: str, months: list[int], lead: int, quantity: str,
           years: list[int] | None = None) -> dict | None:
    """The pooled scores of a source over `months` (and `years`, with repeats: a bootstrap
    sample): n, coverage, below, above, CRPS; None without a case."""
    selected = [r for r in rows if r["source"] == source and r["origins"] == origins and r["month"] in months
                and r["lead_days"] == lead and r["quantity"] == quantity]
    weights = {}
    for year in (years if years is not None else sorted({r["year"] for r in selected})):
        weights[year] = weights.get(year, 0) + 1
    n = sum(r["n"] * weights.get(r["year"], 0) for r in selected)
    if n == 0:
        return None

    def mean(key: str) -> float:
        return sum(r[key] * r["n"] * weights.get(r["year"], 0) for r in selected) / n

    return {"n": n, "coverage": mean("coverage"), "below_p10": mean("below_p10"), "above_p90": mean("above_p90"),
            "crps": mean("crps")}


def cell_intervals(rows: list[dict], model: str, months: list[int], lead: int, quantity: str,
                   origins: str = "00:00", resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 1) -> dict | None:
    """Coverage and CRPS skill of a cell with 90 % intervals from resampling the years (the
    years are the independent units: the origins of one year share its weather)."""
    years = sorted({r["year"] for r in rows if r["source"] == model and r["month"] in months})
    # The cell's rows once, so that each resample scans only them.
    rows = [r for r in rows if r["source"] in (model, "climatology") and r["origins"] == origins
            and r["month"] in months and r["lead_days"] == lead and r["quantity"] == quantity]
    point = pooled(rows, model, origins, months, lead, quantity)
    climatology = pooled(rows, "climatology", origins, months, lead, quantity)
    if point is None or climatology is None:
        return None
    rng = random.Random(seed)
    coverage, skill = [], []
    for _ in range(resamples):
        sample = [rng.choice(years) for _ in years]
        m = pooled(rows, model, origins, months, lead, quantity, sample)
        c = pooled(rows, "climatology", origins, months, lead, quantity, sample)
        if m is None or c is None or c["crps"] == 0:
            continue
        coverage.append(m["coverage"])
        skill.append(1 - m["crps"] / c["crps"])
    coverage.sort()
    skill.sort()

    def interval(values: list[float]) -> tuple[float, float]:
        return values[int(0.05 * (len(values) - 1))], values[int(0.95 * (len(values) - 1))]

    return {"n": point["n"], "years": len(years), "coverage": point["coverage"], "below_p10": point["below_p10"],
            "above_p90": point["above_p90"], "skill": 1 - point["crps"] / climatology["crps"],
            "coverage_90": interval(coverage), "skill_90": interval(skill)}


def intervals_lines(rows: list[dict], models: list[str], lead_days: list[int]) -> list[str]:
    """The report's tables of the month-and-lead cells with their 90 % intervals over the years."""
    months = sorted({r["month"] for r in rows})
    lines = ["## Leads of days: 90 % intervals over the years (origins at 00:00)", "",
             "Coverage of the 10-90 % band and CRPS skill against climatology, each with the 5-95 % range of "
             f"{BOOTSTRAP_RESAMPLES} resamples of the verified years (the years are the independent cases: the "
             "origins of one year share its weather, so a month of 13 years has about 13 independent cases at a "
             "lead of a month).", ""]
    for model in models:
        for quantity, label in (("day", "mean inflow of the lead's day"),
                                ("cumulative", "mean inflow over the lead's days")):
            if not any(r["source"] == model and r["quantity"] == quantity for r in rows):
                continue
            lines += [f"### {model}: {label}", "",
                      "| month | " + " | ".join(f"{lead} d: coverage | skill" for lead in lead_days) + " |",
                      "|---|" + "---|---|" * len(lead_days)]
            for month in months + [None]:
                selection = months if month is None else [month]
                cells = []
                for lead in lead_days:
                    c = cell_intervals(rows, model, selection, lead, quantity)
                    if c is None:
                        cells += ["-", "-"]
                        continue
                    lo, hi = c["coverage_90"]
                    slo, shi = c["skill_90"]
                    cells += [f"{100 * c['coverage']:.0f} % ({100 * lo:.0f}-{100 * hi:.0f})",
                              f"{c['skill']:.2f} ({slo:.2f} to {shi:.2f})"]
                name = "all" if month is None else MONTH_NAMES[month - 1]
                lines.append(f"| {name} | " + " | ".join(cells) + " |")
            lines.append("")
    return lines


def plot_month_lead(rows: list[dict], models: list[str], lead_days: list[int], path: Path) -> None:
    """Coverage and CRPS skill by month (rows) and lead (columns), origins at 00:00: one row of
    panels per model and quantity."""
    plt = _pyplot()
    import numpy as np

    months = sorted({r["month"] for r in rows})
    panels = [(m, q) for m in models for q in ("day", "cumulative")
              if any(r["source"] == m and r["quantity"] == q for r in rows)]
    fig, axes = plt.subplots(len(panels), 2, figsize=(9.5, 3.2 * len(panels) + 0.6), squeeze=False)
    for i, (model, quantity) in enumerate(panels):
        coverage = np.full((len(months), len(lead_days)), np.nan)
        skill = np.full_like(coverage, np.nan)
        for a, month in enumerate(months):
            for b, lead in enumerate(lead_days):
                m = pooled(rows, model, "00:00", [month], lead, quantity)
                c = pooled(rows, "climatology", "00:00", [month], lead, quantity)
                if m is not None and c is not None:
                    coverage[a, b] = 100 * m["coverage"]
                    skill[a, b] = 1 - m["crps"] / c["crps"]
        for ax, values, title, cmap, bounds in (
                (axes[i][0], coverage, "coverage of the 10-90 % band [%]", "RdBu", (60, 100)),
                (axes[i][1], skill, "CRPS skill vs climatology", "RdYlGn", (-0.3, 0.3))):
            image = ax.imshow(values, cmap=cmap, vmin=bounds[0], vmax=bounds[1], aspect="auto")
            for a in range(len(months)):
                for b in range(len(lead_days)):
                    if not np.isnan(values[a, b]):
                        text = f"{values[a, b]:.0f}" if values is coverage else f"{values[a, b]:.2f}"
                        ax.text(b, a, text, ha="center", va="center", fontsize=7)
            ax.set_xticks(range(len(lead_days)), [f"{lead} d" for lead in lead_days])
            ax.set_yticks(range(len(months)), [MONTH_NAMES[m - 1] for m in months])
            ax.set_title(f"{model}, {quantity}: {title}", fontsize=8)
            fig.colorbar(image, ax=ax, fraction=0.046)
    fig.suptitle("Leads of days, origins at 00:00 (coverage target 75-85 %, skill target > 0)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# The hourly part


def plot_coverage(rows: list[dict], path: Path) -> None:
    """Coverage and both tails of the 10-90 % band against the lead hour, per ensemble."""
    plt = _pyplot()
    ensembles = [s for s in _sources(rows) if s not in ("persistence", "last-hour")]
    fig, axes = plt.subplots(1, len(ensembles), figsize=(4.4 * len(ensembles), 4.2), sharey=True, squeeze=False)
    for ax, source in zip(axes[0], ensembles):
        for key, label, style in (("coverage", "inside [p10, p90]", "-"), ("below_p10", "below p10", "--"),
                                  ("above_p90", "above p90", ":"),
                                  ("pit_coverage", "inside, ties at random (PIT)", "-.")):
            leads, values = _by_lead(rows, source, key, "00:00")
            ax.plot(leads, [100 * v for v in values], style, label=label)
        ax.axhspan(75, 85, color="tab:green", alpha=0.12, label="coverage target")
        ax.axhspan(5, 15, color="tab:orange", alpha=0.12, label="tail target")
        ax.set_title(source)
        ax.set_xlabel("lead [h]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("share of forecasts [%]")
    axes[0][0].legend(fontsize=7)
    fig.suptitle("Hourly inflow: the 10-90 % band against the lead hour (origins at 00:00)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_pit(rows: list[dict], path: Path) -> None:
    """PIT histograms of the 24-hour mean at 00:00 origins, lead 24 h and the hours of days not
    begun, per ensemble."""
    plt = _pyplot()
    ensembles = [s for s in _sources(rows) if s not in ("persistence", "last-hour")]
    targets = [("mean24", "00:00", "24-hour mean, 00:00"), ("lead-24", "00:00", "lead 24 h, 00:00"),
               ("hourly-ahead", "all", "hours of days not begun")]
    fig, axes = plt.subplots(len(targets), len(ensembles), figsize=(3.6 * len(ensembles), 2.6 * len(targets)),
                             sharex=True, squeeze=False)
    for i, (target, origins, label) in enumerate(targets):
        for j, source in enumerate(ensembles):
            row = next((r for r in rows if r["source"] == source and r["origins"] == origins
                        and r["quantity"] == target), None)
            ax = axes[i][j]
            if row is None:
                ax.set_visible(False)
                continue
            shares = [row[f"pit_{b:02d}"] for b in range(1, 11)]
            ax.bar([0.05 + 0.1 * b for b in range(10)], shares, width=0.09, color="tab:blue")
            ax.axhline(0.1, color="k", lw=0.8, ls="--")
            ax.set_title(f"{source}: {label}", fontsize=9)
            ax.set_ylim(0, max(0.35, max(shares) * 1.1))
    for ax in axes[-1]:
        ax.set_xlabel("PIT")
    fig.suptitle("PIT histograms (flat at 0.1 = calibrated)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_crps(rows: list[dict], path: Path) -> None:
    """CRPS against the lead hour at 00:00 origins, every source (a point forecast's is its
    absolute error)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for source in _sources(rows):
        leads, values = _by_lead(rows, source, "crps", "00:00")
        ax.plot(leads, values, label=source)
    ax.set_xlabel("lead [h]")
    ax.set_ylabel("CRPS [m3/s]")
    ax.set_title("CRPS of the hourly inflow against the lead hour (origins at 00:00)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# The headline and the targets


def headline_lines(summary: dict) -> list[str]:
    """The scores at origins with no hour of the day observed and in the days not yet begun,
    for every source (first in what `lario-cosim verify` prints)."""
    sources = summary["sources"]
    lines = ["24-hour mean, origins at 00:00 | hours of days not begun, every origin:"]
    for name, s in sources.items():
        m, ahead = s["mean24_midnight"], s["hourly_ahead"]
        band = (f"coverage {100 * m['coverage']:.1f} % ({100 * m['below_p10']:.1f} / {100 * m['above_p90']:.1f}), "
                if m["coverage"] == m["coverage"] else "")
        ahead_band = (f"coverage {100 * ahead['coverage']:.1f} %, " if ahead["coverage"] == ahead["coverage"] else "")
        lines.append(f"  {name}: {band}CRPS {m['crps']:.2f}, skill {s['skill_vs_climatology_midnight']:.3f}, "
                     f"MAE {m['mae']:.2f} (n {m['n']}) | {ahead_band}CRPS {ahead['crps']:.2f} (n {ahead['n']})")
    return lines


def targets_lines(summary: dict) -> list[str]:
    """What `lario verify` judged, one line per target and model."""
    lines = [f"targets ({summary['targets_file']}):"]
    for outcome in summary["targets"]:
        mark = "met" if outcome["pass"] else "NOT met"
        lines.append(f"  {outcome['target']} ({outcome['model']}): {outcome['passed']} of "
                     f"{len(outcome['cells'])} cells, {mark}")
    return lines


def verify(out: Path, years: str = "test", models: str = "prophet-daily-ar,prophet-hourly",
           scenario_count: int | None = None, horizon: int | None = None, horizon_days: int | None = None,
           lead_days: str | None = None, months: str | None = None, origin_step: int | None = None,
           window_days: int | None = None, path_seed: int | None = None, partial_day: str | None = None,
           targets: Path | None = None, extra: list[str] | None = None, quiet: bool = False,
           binary: Path | None = None) -> dict:
    """Runs `lario verify` into `out`, draws the plots, appends the intervals; returns the
    summary. `extra` passes further options (e.g. the models' settings) through."""
    try:
        binary = binary or paths.lario_binary()
    except paths.MissingBuild as error:
        raise VerifyError(str(error)) from error
    out.mkdir(parents=True, exist_ok=True)
    targets = targets if targets is not None else (TARGETS_FILE if TARGETS_FILE.is_file() else None)
    command = [str(binary), "verify", "--dir", str(out), "--out", str(out / "summary.json"), "--years", years,
               "--scenario-models", models]
    for option, value in (("--scenario-count", scenario_count), ("--horizon", horizon),
                          ("--horizon-days", horizon_days), ("--lead-days", lead_days), ("--months", months),
                          ("--origin-step", origin_step), ("--window-days", window_days),
                          ("--path-seed", path_seed), ("--partial-day", partial_day), ("--targets", targets)):
        if value is not None:
            command += [option, str(value)]
    command += list(extra or [])
    if quiet:
        command.append("--quiet")
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    last = ""
    for line in process.stderr:
        last = line.strip() or last
        if not quiet and not line.startswith("lario verify:"):
            print(line, end="", file=sys.stderr)
    if process.wait() != 0:
        raise VerifyError(last or f"`{' '.join(command)}` failed", process.returncode)
    summary = json.loads((out / "summary.json").read_text())
    rows = read_rows(out / "verification.csv")
    daily = read_daily(out / "daily_leads.csv")
    model_names = [m for m in summary["sources"] if m not in REFERENCES]
    pngs = []
    if daily:
        pngs.append(out / "month_lead.png")
        plot_month_lead(daily, model_names, summary["lead_days"], pngs[-1])
    for plot, name in ((plot_coverage, "coverage_vs_horizon.png"), (plot_pit, "pit_histograms.png"),
                       (plot_crps, "crps_vs_horizon.png")):
        pngs.append(out / name)
        plot(rows, pngs[-1])
    report = out / "report.md"
    text = report.read_text().rstrip("\n") + "\n\n"
    if daily:
        text += "\n".join(intervals_lines(daily, model_names, summary["lead_days"])) + "\n"
    text += "\n".join(f"![{p.stem}]({p.name})" for p in pngs) + "\n"
    report.write_text(text)
    if not quiet:
        print("\n".join(headline_lines(summary) + targets_lines(summary)))
        print(f"wrote {report} and {', '.join(p.name for p in pngs)}")
    return summary


def add_parser(commands) -> None:
    """The `verify` subcommand of lario-cosim."""
    ver = commands.add_parser("verify", help="verify the scenario models' forecasts on the record (lario verify): "
                                             "every month, leads of hours and days, the committed targets, plots")
    ver.add_argument("--years", default="test", help="test (the record's test years), train, or a comma list")
    ver.add_argument("--months", help="all (default) or a comma list of 1-12: windows start on the month's first day")
    ver.add_argument("--scenario-models", dest="models", default="prophet-daily-ar,prophet-hourly",
                     help="scenario models, comma-separated")
    ver.add_argument("--models", dest="models", help=argparse.SUPPRESS)
    ver.add_argument("--scenario-count", dest="scenario_count", type=int,
                     help="paths per forecast K (default: lario verify's, 380)")
    ver.add_argument("--scenarios", dest="scenario_count", type=int, help=argparse.SUPPRESS)
    ver.add_argument("--horizon", type=int, help="hourly steps (default: lario verify's, 48)")
    ver.add_argument("--horizon-days", type=int, help="daily steps after them (default: lario verify's, 59)")
    ver.add_argument("--lead-days", help="leads of days verified (default: 1,7,30,60)")
    ver.add_argument("--origin-step", type=int, help="hours between origins (default: 6)")
    ver.add_argument("--window-days", type=int, help="days of each window (default: its month)")
    ver.add_argument("--path-seed", dest="path_seed", type=int, help="seed of the paths (default: 1)")
    ver.add_argument("--seed", dest="path_seed", type=int, help=argparse.SUPPRESS)
    ver.add_argument("--partial-day", choices=("use", "ignore"),
                     help="prophet-daily-ar: a begun day's hours used (their mean for its rest, default) or ignored")
    ver.add_argument("--targets", type=Path, help=f"targets file (default: {TARGETS_FILE.name} of the repository)")
    ver.add_argument("--out", default="out/verify")
    ver.add_argument("--quiet", action="store_true", help="no progress lines")
    ver.set_defaults(run=main)


def main(args) -> int:
    """Runs the subcommand."""
    try:
        verify(Path(args.out), years=args.years, months=args.months, models=args.models,
               scenario_count=args.scenario_count, horizon=args.horizon, horizon_days=args.horizon_days,
               lead_days=args.lead_days, origin_step=args.origin_step, window_days=args.window_days,
               path_seed=args.path_seed, partial_day=args.partial_day, targets=args.targets, quiet=args.quiet)
    except VerifyError as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        return error.exit_code
    return 0
