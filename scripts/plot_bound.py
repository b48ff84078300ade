"""Figures of docs/bound.md from the output of `lario bound`.

    python scripts/plot_bound.py --csv out/bound/years-terminal.csv --year 2010 --flood-weight 100000 \
        --json "out/bound/years-terminal.json=end level >= start" --json "out/bound/years.json=no terminal term" \
        --out-year docs/bound-2010.png --out-pareto docs/bound-pareto.png

- the year figure: the level and the release of one window, the bound (at one flood weight)
  beside the historical regulation and the sop rule, with the flood and dry levels;
- the Pareto figure: mean flood days per year against mean squared deficit over the windows,
  one point per flood weight of the sweep, beside the historical regulation and the sop rule.
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

FLOOD_LEVEL_M = 1.24  # lake-como-model.md §3.4 (MG h_flo)
DRY_LEVEL_M = -0.2  # lake-como-model.md §3.4 (EI-23 s_low)


def read_rows(path: Path, year: int, flood_weight: float) -> list[dict]:
    with open(path, newline="") as handle:
        rows = [
            row
            for row in csv.DictReader(handle)
            if row["window_start"].startswith(f"{year}-") and float(row["flood_weight"]) == flood_weight
        ]
    if not rows:
        raise SystemExit(f"no rows of {year} at flood weight {flood_weight} in {path}")
    return rows


def plot_year(rows: list[dict], title: str, out: Path) -> None:
    days = [dt.date.fromisoformat(r["date"]) for r in rows]
    series = {
        "bound": ("release_m3s", "level_end_m", "tab:blue"),
        "historical": ("historical_release_m3s", "historical_level_end_m", "tab:gray"),
        "sop": ("sop_release_m3s", "sop_level_end_m", "tab:orange"),
    }
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    for name, (release, level, colour) in series.items():
        top.plot(days, [float(r[level]) for r in rows], color=colour, label=name, lw=1.2)
        bottom.plot(days, [float(r[release]) for r in rows], color=colour, label=name, lw=1.0)
    bottom.plot(days, [float(r["inflow_m3s"]) for r in rows], color="tab:green", lw=0.6, alpha=0.6, label="inflow")
    bottom.plot(days, [float(r["demand_m3s"]) + 5.0 for r in rows], color="black", lw=0.8, ls=":", label="demand + MEF")
    top.axhline(FLOOD_LEVEL_M, color="tab:red", lw=0.8, ls="--", label="flood level 1.24 m")
    top.axhline(DRY_LEVEL_M, color="tab:brown", lw=0.8, ls="--", label="dry level -0.2 m")
    top.set_ylabel("level at 24:00 [m]")
    bottom.set_ylabel("daily mean release [m³/s]")
    bottom.set_ylim(0, min(900, max(float(r["inflow_m3s"]) for r in rows) * 1.05))
    top.set_title(title)
    top.legend(loc="upper right", fontsize=8, ncol=3)
    bottom.legend(loc="upper right", fontsize=8, ncol=5)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def plot_pareto(results: list[tuple[dict, str]], out: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 5))
    for index, ((result, label), colour) in enumerate(zip(results, ("tab:blue", "tab:purple", "tab:cyan"))):
        rows = result["summary"]
        ax.plot(
            [r["bound_squared_deficit"] for r in rows],
            [r["bound_flood_days_per_year"] for r in rows],
            "o-",
            color=colour,
            label=f"perfect-foresight bound, {label} (flood weight sweep)",
        )
        if index == 0:
            for r in rows:
                ax.annotate(f"w_f = {r['flood_weight']:g}", (r["bound_squared_deficit"], r["bound_flood_days_per_year"]),
                            fontsize=7, xytext=(8, -2), textcoords="offset points")
    result = results[0][0]
    for name, colour in (("historical", "tab:gray"), ("sop", "tab:orange")):
        flood, deficit, _ = result[f"{name}_means"]
        ax.plot([deficit], [flood], "s", color=colour, label=name)
    # Flood days from 0 to about 100: linear below 1, logarithmic above.
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylim(-0.2, 200)
    ax.set_xlabel("mean daily squared deficit [(m³/s)²]")
    ax.set_ylabel("mean flood days per year")
    ax.set_title(f"{len(result['windows'])} windows: means over the windows")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--csv", type=Path, required=True)
    parser.add_argument("--json", action="append", required=True,
                        help="PATH=LABEL, one per sweep to draw (the first gives the baselines)")
    parser.add_argument("--year", type=int, required=True)
    parser.add_argument("--flood-weight", type=float, required=True)
    parser.add_argument("--out-year", type=Path, required=True)
    parser.add_argument("--out-pareto", type=Path)
    args = parser.parse_args()
    rows = read_rows(args.csv, args.year, args.flood_weight)
    plot_year(rows, f"{args.year}: perfect-foresight bound (flood weight {args.flood_weight:g}) "
              "beside the historical regulation and sop", args.out_year)
    if args.out_pareto:
        results = []
        for item in args.json:
            path, _, label = item.partition("=")
            results.append((json.loads(Path(path).read_text()), label or path))
        plot_pareto(results, args.out_pareto)


if __name__ == "__main__":
    main()
