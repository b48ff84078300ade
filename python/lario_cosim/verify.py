"""`lario-cosim verify`: the forecast verification of the scenario models (`lario verify`, the
Rust side, computes every score) with its plots and the check of the targets.

Writes into DIR what `lario verify --dir DIR` writes (verification.csv, mean24.csv, report.md,
summary.json), then coverage_vs_horizon.png, pit_histograms.png and crps_vs_horizon.png, and
appends to report.md the targets (coverage of the 10-90 % band between 75 % and 85 % with each
tail between 5 % and 15 %, CRPS skill >= 0.1 against climatology and > 0 against
prophet-hourly, an ensemble-mean error at 24 h below persistence's) with what was measured.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

from . import paths

#: The targets the report checks.
COVERAGE_RANGE = (0.75, 0.85)
TAIL_RANGE = (0.05, 0.15)
MIN_SKILL_VS_CLIMATOLOGY = 0.1
REFERENCES = ("climatology", "persistence")


class VerifyError(Exception):
    """`lario verify` failed or could not run; `exit_code` is the command's (2: bad input)."""

    def __init__(self, message: str, exit_code: int = 2):
        super().__init__(message)
        self.exit_code = exit_code


def read_rows(path: Path) -> list[dict]:
    """verification.csv, numbers as floats."""
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        for key, value in row.items():
            if key not in ("source", "origins", "quantity"):
                row[key] = float(value)
    return rows


def _by_lead(rows: list[dict], source: str, key: str, origins: str = "all") -> tuple[list[int], list[float]]:
    leads = sorted((int(r["quantity"][5:]), r[key]) for r in rows
                   if r["source"] == source and r["origins"] == origins and r["quantity"].startswith("lead-"))
    return [lead for lead, _ in leads], [value for _, value in leads]


def _sources(rows: list[dict]) -> list[str]:
    return list(dict.fromkeys(r["source"] for r in rows))


def plot_coverage(rows: list[dict], path: Path) -> None:
    """Coverage and both tails of the 10-90 % band against the lead hour, per ensemble."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ensembles = [s for s in _sources(rows) if s != "persistence"]
    fig, axes = plt.subplots(1, len(ensembles), figsize=(4.4 * len(ensembles), 4.2), sharey=True, squeeze=False)
    for ax, source in zip(axes[0], ensembles):
        for key, label, style in (("coverage", "inside [p10, p90]", "-"), ("below_p10", "below p10", "--"),
                                  ("above_p90", "above p90", ":"),
                                  ("pit_coverage", "inside, ties at random (PIT)", "-.")):
            leads, values = _by_lead(rows, source, key)
            ax.plot(leads, [100 * v for v in values], style, label=label)
        ax.axhspan(100 * COVERAGE_RANGE[0], 100 * COVERAGE_RANGE[1], color="tab:green", alpha=0.12,
                   label="coverage target")
        ax.axhspan(100 * TAIL_RANGE[0], 100 * TAIL_RANGE[1], color="tab:orange", alpha=0.12, label="tail target")
        ax.set_title(source)
        ax.set_xlabel("lead [h]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("share of forecasts [%]")
    axes[0][0].legend(fontsize=7)
    fig.suptitle("Hourly inflow: the 10-90 % band against the lead hour (every origin)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_pit(rows: list[dict], path: Path) -> None:
    """PIT histograms of the 24-hour mean and of lead 24 h, per ensemble."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ensembles = [s for s in _sources(rows) if s != "persistence"]
    targets = [("mean24", "24-hour mean"), ("lead-24", "lead 24 h"), ("hourly-ahead", "hours of days not begun")]
    fig, axes = plt.subplots(len(targets), len(ensembles), figsize=(3.6 * len(ensembles), 2.6 * len(targets)),
                             sharex=True, squeeze=False)
    for i, (target, label) in enumerate(targets):
        for j, source in enumerate(ensembles):
            row = next((r for r in rows if r["source"] == source and r["origins"] == "all" and r["quantity"] == target),
                       None)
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
    """CRPS against the lead hour, every source (persistence's is its absolute error)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for source in _sources(rows):
        leads, values = _by_lead(rows, source, "crps")
        ax.plot(leads, values, label=source)
    ax.set_xlabel("lead [h]")
    ax.set_ylabel("CRPS [m3/s]")
    ax.set_title("CRPS of the hourly inflow against the lead hour (every origin)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _within(value: float, bounds: tuple[float, float]) -> bool:
    return bounds[0] <= value <= bounds[1]


def _mark(ok: bool) -> str:
    return "met" if ok else "**not met**"


def targets_lines(summary: dict) -> list[str]:
    """The report's check of the targets, one table row per model and target."""
    sources = summary["sources"]
    lines = ["## Targets", "",
             "| model | target | measured | |", "|---|---|---|---|"]
    for model, s in sources.items():
        if model in REFERENCES:
            continue

        def band(name: str, summary_key: str, prefix: str = "") -> None:
            x = s[summary_key]
            inside, below, above = ((x["coverage"], x["below_p10"], x["above_p90"]) if not prefix
                                    else (x["pit_coverage"], x["pit_below"], x["pit_above"]))
            lines.append(f"| {model} | {name}: coverage in 75-85 %, each tail in 5-15 % | coverage "
                         f"{100 * inside:.1f} %, below p10 {100 * below:.1f} %, above p90 "
                         f"{100 * above:.1f} % | "
                         + _mark(_within(inside, COVERAGE_RANGE) and _within(below, TAIL_RANGE)
                                 and _within(above, TAIL_RANGE)) + " |")

        band("24-hour mean", "mean24")
        band("hourly, leads pooled", "hourly")
        # Ties read on the randomized PIT (src/verify/scores.rs): the hours a model already knows
        # (the rest of a day whose daily value is observed) count inside at the nominal 80 %.
        band("hourly, leads pooled, ties at random (PIT)", "hourly", prefix="pit")
        band("hourly, days not yet begun", "hourly_ahead")
        skill = s["skill_vs_climatology"]
        lines.append(f"| {model} | CRPS skill of the 24-hour mean vs climatology >= {MIN_SKILL_VS_CLIMATOLOGY} | "
                     f"{skill:.3f} | {_mark(skill >= MIN_SKILL_VS_CLIMATOLOGY)} |")
        if model != "prophet-hourly" and s.get("skill_vs_prophet_hourly") is not None:
            skill = s["skill_vs_prophet_hourly"]
            lines.append(f"| {model} | CRPS of the 24-hour mean below prophet-hourly's | skill {skill:.3f} | "
                         f"{_mark(skill > 0)} |")
        for label, key in (("every origin", "mean24"), ("origins at 00:00", "mean24_midnight")):
            mae, persistence = s[key]["mae"], sources["persistence"][key]["mae"]
            lines.append(f"| {model} | MAE of the ensemble mean of the 24-hour mean below persistence's ({label}) | "
                         f"{mae:.2f} vs {persistence:.2f} m3/s | {_mark(mae < persistence)} |")
    return lines + [""]


def verify(out: Path, years: str = "test", models: str = "prophet-daily-ar,prophet-hourly",
           scenarios: int | None = None, horizon: int | None = None, origin_step: int | None = None,
           window_days: int | None = None, seed: int | None = None, quiet: bool = False,
           binary: Path | None = None) -> dict:
    """Runs `lario verify` into `out`, draws the plots, appends the targets; returns the summary."""
    try:
        binary = binary or paths.lario_binary()
    except paths.MissingBuild as error:
        raise VerifyError(str(error)) from error
    out.mkdir(parents=True, exist_ok=True)
    command = [str(binary), "verify", "--dir", str(out), "--out", str(out / "summary.json"), "--years", years,
               "--models", models]
    for option, value in (("--scenarios", scenarios), ("--horizon", horizon), ("--origin-step", origin_step),
                          ("--window-days", window_days), ("--seed", seed)):
        if value is not None:
            command += [option, str(value)]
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
    pngs = [out / "coverage_vs_horizon.png", out / "pit_histograms.png", out / "crps_vs_horizon.png"]
    for plot, png in zip((plot_coverage, plot_pit, plot_crps), pngs):
        plot(rows, png)
    report = out / "report.md"
    text = report.read_text().rstrip("\n") + "\n\n" + "\n".join(targets_lines(summary))
    text += "\n" + "\n".join(f"![{p.stem}]({p.name})" for p in pngs) + "\n"
    report.write_text(text)
    if not quiet:
        print(f"wrote {report} and {', '.join(p.name for p in pngs)}")
    return summary
