"""The choice of prophet-daily-ar's settings, on the record's training years only.

Runs `lario verify --years train --models prophet-daily-ar` (the 51 training-year windows from
1947, Jan-Mar, origins every 6 h, K = 380, leads 1-48 h) for each setting of the grid below and
prints, per setting, the 24-hour mean's coverage of the 10-90 % band, its tails, its CRPS and the
error of its ensemble mean, every origin and 00:00 origins, and the hourly coverage. The defaults
in src/forecast/daily/model.rs are the row chosen from this table (docs/scenarios.md says why);
the test years are never used here.

    .venv/bin/python scripts/tune_scenario_model.py [--out out/tune]

About 20 s per setting on the 2-core machine.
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

#: (AR order, error-model window [days, 0 whole history], local-level window [days, 0 off],
#: innovation scale, weekly seasonality).
GRID = [
    (1, 0, 0, 1.0, "auto"), (2, 0, 0, 1.0, "auto"), (3, 0, 0, 1.0, "auto"), (7, 0, 0, 1.0, "auto"),
    (2, 60, 0, 1.0, "auto"), (2, 120, 0, 1.0, "auto"), (2, 0, 0, 1.0, "off"), (7, 0, 0, 1.0, "off"),
    (2, 0, 7, 1.0, "auto"), (2, 0, 14, 1.0, "auto"), (2, 0, 30, 1.0, "auto"),
    (2, 0, 14, 1.05, "auto"), (2, 0, 14, 1.1, "auto"), (2, 0, 14, 1.2, "auto"), (3, 0, 14, 1.05, "auto"),
]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="out/tune")
    args = parser.parse_args()
    binary = paths.lario_binary()
    out = Path(args.out)
    print("| AR order | error window [d] | level window [d] | innovation scale | weekly | 24-h mean: coverage | "
          "below p10 | above p90 | CRPS | MAE | 00:00 CRPS | hourly coverage |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for order, window, level, scale, weekly in GRID:
        name = f"ar{order}_w{window}_l{level}_s{scale}_{weekly}"
        started = time.perf_counter()
        subprocess.run([str(binary), "verify", "--years", "train", "--models", "prophet-daily-ar", "--ar-order",
                        str(order), "--fit-window-days", str(window), "--level-window-days", str(level),
                        "--innovation-scale", str(scale), "--weekly", weekly, "--dir", str(out / name),
                        "--out", str(out / f"{name}.json"), "--quiet"], check=True)
        s = json.loads((out / f"{name}.json").read_text())["sources"]["prophet-daily-ar"]
        m, midnight, hourly = s["mean24"], s["mean24_midnight"], s["hourly"]
        print(f"| {order} | {window} | {level} | {scale} | {weekly} | {100 * m['coverage']:.1f} % | "
              f"{100 * m['below_p10']:.1f} % | {100 * m['above_p90']:.1f} % | {m['crps']:.2f} | {m['mae']:.2f} | "
              f"{midnight['crps']:.2f} | {100 * hourly['coverage']:.1f} % |", flush=True)
        print(f"  ({name}: {time.perf_counter() - started:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
