#!/usr/bin/env python3
"""Time a cold fit of prophet 1.5.0 and of `lario forecast` on the same histories, in one run.

Histories: the Lake Como inflow held hourly from 1999-01-01, 8760 rows (one year, the paper's
W₀) and 10 920 rows (to 2000-03-30, the end of the paper's expanding window). Prophet's time
is `Prophet().fit(df)` (wall clock, in this process); lario's is `fit_time_s`, timed inside the
binary around `Forecaster::new` (CSV reading and process start excluded, as for Prophet).
Prints medians, the ratio, and both log posteriors.

Usage (from the repo root, after `make fmus`, which builds the `lario` binary):
    .venv/bin/python scripts/bench_forecast_vs_prophet.py [--prophet-reps 3] [--lario-reps 30]
"""
import argparse
import json
import logging
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

from lario_cosim import defaults, paths  # noqa: E402

DATA = paths.data_dir()


def daily_inflow():
    """Daily inflow [m³/s] from 1999-01-01 to 2000-12-31 (gym4real year-by-day files)."""
    values = []
    for year in (1999, 2000):
        for name in ("water_inflow_train.csv", "water_inflow_test.csv"):
            table = pd.read_csv(DATA / "gym4real" / name)
            row = table[table["year"].astype(float).astype(int) == year]
            if len(row):
                days = pd.Timestamp(year=year, month=12, day=31).day_of_year
                values.extend(row.iloc[0, 1 : 1 + days].to_numpy(dtype=float))
                break
        else:
            raise SystemExit(f"year {year} missing in {DATA}")
    return np.asarray(values)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--prophet-reps", type=int, default=3)
    parser.add_argument("--lario-reps", type=int, default=30)
    args = parser.parse_args()
    try:
        binary = paths.lario_binary()
        scenarios = defaults.start_value(paths.CONTROLLER_FMU, "scenario_count")
    except paths.MissingBuild as error:
        sys.exit(str(error))
    from prophet import Prophet

    logging.getLogger("prophet").setLevel(logging.WARNING)
    logging.getLogger("cmdstanpy").setLevel(logging.WARNING)
    hourly = np.repeat(daily_inflow(), 24)
    print(f"{'rows':>6} {'prophet fit [s]':>16} {'lario fit [ms]':>15} {'ratio':>8} {'lp prophet':>12} {'lp lario':>12}")
    with tempfile.TemporaryDirectory() as tmp:
        for rows in (8760, 10_920):
            df = pd.DataFrame({"ds": pd.date_range("1999-01-01", periods=rows, freq="h"), "y": hourly[:rows]})
            csv = Path(tmp) / f"h{rows}.csv"
            df.to_csv(csv, index=False, date_format="%Y-%m-%d %H:%M:%S", float_format="%.10g")
            df = pd.read_csv(csv)
            times, lp_prophet = [], None
            for _ in range(args.prophet_reps):
                model = Prophet()
                start = time.perf_counter()
                model.fit(df.copy())
                times.append(time.perf_counter() - start)
                lp_prophet = float(model.params["lp__"].reshape(-1)[0])
            out = Path(tmp) / "out.json"
            subprocess.run([str(binary), "forecast", "--history", str(csv), "--scenario-model", "prophet-hourly",
                            "--scenario-count", str(scenarios), "--repeat", str(args.lario_reps), "--out", str(out)],
                           check=True)
            result = json.loads(out.read_text())
            prophet_s = statistics.median(times)
            lario_s = statistics.median(result["fit_times_s"])
            print(f"{rows:>6} {prophet_s:>16.3f} {1e3 * lario_s:>15.2f} {prophet_s / lario_s:>7.0f}x"
                  f" {lp_prophet:>12.3f} {result['log_posterior']:>12.3f}")


if __name__ == "__main__":
    main()
