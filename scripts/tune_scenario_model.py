"""The choice of prophet-daily-ar's settings, on the record's training years only.

Two grids, each run through `lario verify --years train` (windows from the first of every month of
the 51 training years from 1947; the seasonal model and the climatology leave the window's year
out; the test years are never used here):

* `--grid seasonal` (the horizon of weeks): origins at 00:00 every day (`--origin-step 120`: every
  5 days, the quicker subset), K = 380, 24 hourly then
  60 daily steps, leads of 1, 7, 30 and 60 days on the daily mean and the cumulative volume. For
  each setting of the seasonal model (AR order, windows, innovation scale) it prints, over the 12
  months x 4 leads x 2 quantities, the mean |coverage - 80 %|, the worst cell, the cells within
  75-85 %, and the mean and lowest CRPS skill against climatology.
* `--grid short` (the hourly part, the earlier choice): Jan-Mar windows, origins every 6 h,
  leads 1-48 h, for the AR order, the error-model window, the local level, the innovation scale,
  the weekly seasonality and the innovation smoothing; it prints the 24-hour mean's band and
  CRPS at every origin and at 00:00, and the hourly coverage.

The defaults in src/forecast/daily/ are the rows chosen from these tables (docs/scenarios.md
says which and why).

    .venv/bin/python scripts/tune_scenario_model.py [--grid seasonal|short] [--out out/tune]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

from lario_cosim import paths  # noqa: E402
from lario_cosim.verify import pooled, read_daily  # noqa: E402

#: Seasonal model: (AR order, score window, AR window, innovation window, innovation scale).
SEASONAL_GRID = [
    (30, 15, 30, 30, 1.0),
    (10, 15, 30, 30, 1.0), (60, 15, 30, 30, 1.0),
    (30, 15, 0, 30, 1.0), (30, 15, 60, 30, 1.0),
    (30, 30, 30, 30, 1.0), (30, 15, 30, 60, 1.0),
    (30, 15, 30, 30, 0.9), (30, 15, 30, 30, 1.1),
    # Second round, around the two best of the first.
    (15, 15, 30, 30, 1.0), (20, 15, 30, 30, 1.0), (10, 30, 30, 30, 1.0), (20, 30, 30, 30, 1.0),
]

#: Hourly part: (AR order, error-model window [days, 0 whole history], local-level window [days,
#: 0 off], innovation scale, weekly seasonality, innovation smoothing).
SHORT_GRID = [
    (1, 0, 0, 1.0, "auto", 0.0), (2, 0, 0, 1.0, "auto", 0.0), (3, 0, 0, 1.0, "auto", 0.0),
    (7, 0, 0, 1.0, "auto", 0.0), (2, 60, 0, 1.0, "auto", 0.0), (2, 120, 0, 1.0, "auto", 0.0),
    (2, 0, 0, 1.0, "off", 0.0), (7, 0, 0, 1.0, "off", 0.0), (2, 0, 7, 1.0, "auto", 0.0),
    (2, 0, 14, 1.0, "auto", 0.0), (2, 0, 30, 1.0, "auto", 0.0), (2, 0, 14, 1.05, "auto", 0.0),
    (2, 0, 14, 1.1, "auto", 0.0), (2, 0, 14, 1.2, "auto", 0.0), (3, 0, 14, 1.05, "auto", 0.0),
    (2, 0, 14, 1.05, "auto", 0.25), (2, 0, 14, 1.05, "auto", 0.5),
]

LEADS = (1, 7, 30, 60)


def run(binary: Path, out: Path, name: str, options: list[str]) -> dict:
    started = time.perf_counter()
    subprocess.run([str(binary), "verify", "--years", "train", "--scenario-models", "prophet-daily-ar",
                    *options, "--dir", str(out / name), "--out", str(out / f"{name}.json"), "--quiet"], check=True)
    print(f"  ({name}: {time.perf_counter() - started:.0f} s)", file=sys.stderr)
    return json.loads((out / f"{name}.json").read_text())


def seasonal_grid(binary: Path, out: Path, selected: list[int] | None = None, origin_step: int = 24) -> None:
    print("| AR order | score window [d] | AR window [d] | innovation window [d] | innovation scale | "
          "mean abs(coverage - 80 %) | worst cell | cells in 75-85 % | mean skill | lowest skill |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for index, (order, score_window, ar_window, innovation_window, scale) in enumerate(SEASONAL_GRID):
        if selected is not None and index not in selected:
            continue
        name = f"seasonal_p{order}_s{score_window}_a{ar_window}_i{innovation_window}_k{scale}"
        run(binary, out, name, ["--origin-step", str(origin_step), "--horizon", "24", "--horizon-days", "60",
                                "--seasonal-ar-order", str(order), "--seasonal-score-window", str(score_window),
                                "--seasonal-ar-window", str(ar_window),
                                "--seasonal-innovation-window", str(innovation_window),
                                "--seasonal-innovation-scale", str(scale)])
        rows = read_daily(out / name / "daily_leads.csv")
        errors, skills = [], []
        for month in range(1, 13):
            for lead in LEADS:
                for quantity in ("day", "cumulative"):
                    m = pooled(rows, "prophet-daily-ar", "00:00", [month], lead, quantity)
                    c = pooled(rows, "climatology", "00:00", [month], lead, quantity)
                    errors.append(abs(m["coverage"] - 0.8))
                    skills.append(1 - m["crps"] / c["crps"])
        inside = sum(e <= 0.05 for e in errors)
        print(f"| {order} | {score_window} | {ar_window} | {innovation_window} | {scale} | "
              f"{100 * sum(errors) / len(errors):.1f} | {100 * max(errors):.1f} | {inside} of {len(errors)} | "
              f"{sum(skills) / len(skills):.3f} | {min(skills):.3f} |", flush=True)


def short_grid(binary: Path, out: Path) -> None:
    print("| AR order | error window [d] | level window [d] | innovation scale | weekly | smoothing | "
          "24-h mean: coverage | below p10 | above p90 | CRPS | 00:00 coverage | 00:00 CRPS | hourly coverage |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for order, window, level, scale, weekly, smoothing in SHORT_GRID:
        name = f"short_ar{order}_w{window}_l{level}_s{scale}_{weekly}_h{smoothing}"
        summary = run(binary, out, name, ["--months", "1", "--window-days", "90", "--horizon-days", "0",
                                          "--lead-days", "1,2", "--ar-order", str(order),
                                          "--fit-window-days", str(window), "--level-window-days", str(level),
                                          "--innovation-scale", str(scale), "--weekly", weekly,
                                          "--innovation-smoothing", str(smoothing)])
        s = summary["sources"]["prophet-daily-ar"]
        m, midnight, hourly = s["mean24"], s["mean24_midnight"], s["hourly"]
        print(f"| {order} | {window} | {level} | {scale} | {weekly} | {smoothing} | {100 * m['coverage']:.1f} % | "
              f"{100 * m['below_p10']:.1f} % | {100 * m['above_p90']:.1f} % | {m['crps']:.2f} | "
              f"{100 * midnight['coverage']:.1f} % | {midnight['crps']:.2f} | {100 * hourly['coverage']:.1f} % |",
              flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grid", choices=("seasonal", "short"), default="seasonal")
    parser.add_argument("--out", default="out/tune")
    parser.add_argument("--rows", help="only these rows of the seasonal grid (0-based, comma list)")
    parser.add_argument("--origin-step", type=int, default=24,
                        help="seasonal grid: hours between origins, a multiple of 24 (default 24: every day)")
    args = parser.parse_args()
    binary = paths.lario_binary()
    out = Path(args.out)
    if args.grid == "seasonal":
        if args.origin_step < 24 or args.origin_step % 24:
            parser.error("--origin-step: a multiple of 24 (origins at 00:00)")
        seasonal_grid(binary, out, [int(r) for r in args.rows.split(",")] if args.rows else None, args.origin_step)
    else:
        short_grid(binary, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
