"""Trade-off of the dry-level chance constraint on the paper's case (observed 2000, 2160 h).

For each epsilon and each `dry_constraint` mode the scenario strategy runs the closed loop with
K derived from epsilon (`scenario_count = 0`, beta = 1e-6, the paper's closed form), and the
table gives the cost J, the dry hours (any, > 1 mm below h_D) and the measured frequency of
hours below the dry level; the PNG plots cost against that frequency, with epsilon on each
point. The empirical check of the controller is off (`test_scenarios = 0`) to keep the runs
short; it does not change the plan.

    PYTHONPATH=python /work/main/.venv/bin/python scripts/tradeoff.py \
        --epsilons 0.01,0.05,0.1,0.2 --modes none,scenario --out out/tradeoff

Only the paper's case (the observed record of 2000) is run here; the test years of the
issue need the calibrated-scenario branch's windows and are not part of this script.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lario_cosim import defaults, paths
from lario_cosim.scenario_case import simulate


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--epsilons", default="0.01,0.05,0.1,0.2")
    parser.add_argument("--modes", default="none,scenario")
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--hours", type=int)
    parser.add_argument("--controller", default=str(paths.CONTROLLER_FMU))
    parser.add_argument("--reservoir", default=str(paths.RESERVOIR_FMU))
    parser.add_argument("--out", default="out/tradeoff")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dry_level = defaults.dry_level_m(Path(args.controller))
    rows = []
    for eps in [float(x) for x in args.epsilons.split(",")]:
        for mode in args.modes.split(","):
            cell = out / f"eps{eps:g}_{mode}"
            params = {"scenario_count": 0, "epsilon": eps, "dry_constraint": mode,
                      "test_scenarios": 0, "seed": args.seed}
            print(f"epsilon {eps:g}, dry_constraint {mode}: running", flush=True)
            simulate(["scenario"], args.hours, cell, Path(args.controller), Path(args.reservoir),
                     controller_parameters=params, progress=False)
            metrics = json.loads((cell / "metrics.json").read_text())["scenario"]
            level = np.loadtxt(cell / "scenario" / "timeseries.csv", delimiter=",", skiprows=1,
                               usecols=_column(cell / "scenario" / "timeseries.csv", "level_m"))
            k = np.loadtxt(cell / "scenario" / "timeseries.csv", delimiter=",", skiprows=1,
                           usecols=_column(cell / "scenario" / "timeseries.csv", "scenarios_used"))
            row = {
                "epsilon": eps, "mode": mode, "K": int(k[0]),
                "cost": metrics["cumulative_cost"], "dry_cost": metrics["dry_cost"],
                "demand_cost": metrics["demand_cost"],
                "dry_hours": int((level < dry_level).sum()),
                "dry_hours_1mm": int((level < dry_level - 1e-3).sum()),
                "dry_frequency": float((level < dry_level).mean()),
                "min_level_m": float(level.min()),
                "degraded_steps": metrics["degraded_steps"], "fallback_steps": metrics["fallback_steps"],
            }
            print(row, flush=True)
            rows.append(row)
    (out / "tradeoff.json").write_text(json.dumps(rows, indent=1) + "\n")
    lines = ["| epsilon | mode | K | cost J | dry cost | demand cost | dry hours | > 1 mm | frequency | min level [m] | degraded | fallback |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['epsilon']:g} | {r['mode']} | {r['K']} | {r['cost']:.1f} | {r['dry_cost']:.2f} | "
                     f"{r['demand_cost']:.1f} | {r['dry_hours']} | {r['dry_hours_1mm']} | {r['dry_frequency']:.4f} | "
                     f"{r['min_level_m']:.4f} | {r['degraded_steps']} | {r['fallback_steps']} |")
    (out / "tradeoff.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for mode, marker in [("none", "o"), ("scenario", "s"), ("soft-scenario", "^")]:
        pts = [r for r in rows if r["mode"] == mode]
        if not pts:
            continue
        ax.plot([r["dry_frequency"] for r in pts], [r["cost"] for r in pts], marker, label=mode)
        for r in pts:
            ax.annotate(f"ε={r['epsilon']:g}", (r["dry_frequency"], r["cost"]), textcoords="offset points",
                        xytext=(4, 4), fontsize=8)
    ax.set_xlabel(f"measured frequency of hours below the dry level ({dry_level:g} m)")
    ax.set_ylabel("cumulative cost J")
    ax.set_title("Scenario MPC on the paper's case: cost against dry hours")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "tradeoff.png", dpi=120)
    print(f"wrote {out / 'tradeoff.md'} and {out / 'tradeoff.png'}")
    return 0


def _column(csv_path: Path, name: str) -> int:
    header = csv_path.read_text().split("\n", 1)[0].split(",")
    return header.index(name)


if __name__ == "__main__":
    raise SystemExit(main())
