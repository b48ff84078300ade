#!/usr/bin/env python3
"""Benchmark: the full scenario closed loop (the paper's case as the FMUs declare it: K = 380,
hourly refits, 2160 h) with a per-step breakdown of refit, sampling and solve, for one or more
solver backends in one run.

    .venv/bin/python scripts/bench_closed_loop.py [--hours H] [--scenario-count K] [--solvers clarabel,structured]
    .venv/bin/python scripts/bench_closed_loop.py --solvers structured+clarabel --threads auto,1 --load 1 --rounds 3

Prints medians and totals per backend and their ratios side by side. The machine is shared and
noisy: read the ratios, and the medians rather than the means.

`--threads auto,1` runs each backend twice, with the solver's automatic thread count and with
LARIO_THREADS=1, alternating in `--rounds` rounds (so that a change of the machine's load hits
both alike); `--load N` starts N busy processes (`yes > /dev/null`, one CPU each) for the
whole run and stops them at the end: the "one busy background process" case is `--load 1`.
A comma list (`--load 1,0`) measures each level in turn in the same run, one table each:

    .venv/bin/python scripts/bench_closed_loop.py --solvers structured+clarabel --threads auto,1 --load 1,0 --rounds 3
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from lario_cosim import defaults, paths  # noqa: E402
from lario_cosim.closed_loop import run_closed_loop  # noqa: E402
from lario_cosim.defaults import PLAN_STATUS  # noqa: E402
from lario_cosim.scenario_case import hourly_inflow  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    controller, reservoir = paths.require_fmu(paths.CONTROLLER_FMU), paths.require_fmu(paths.RESERVOIR_FMU)
    parser.add_argument("--hours", type=int, default=defaults.default_experiment(controller).steps,
                        help="closed-loop steps (default: the controller's DefaultExperiment)")
    parser.add_argument("--scenario-count", dest="scenarios", type=int, default=defaults.start_value(controller, "scenario_count"),
                        help="K (default: the controller's scenario_count)")
    parser.add_argument("--solvers", default="clarabel")
    parser.add_argument("--strategy", default="scenario")
    parser.add_argument("--scenario-model", default=defaults.start_value(controller, "scenario_model"),
                        help="the controller's scenario_model (default: its start value)")
    parser.add_argument("--threads", default="auto",
                        help="comma list of thread modes: auto (the solver's choice) or a LARIO_THREADS value")
    parser.add_argument("--rounds", type=int, default=1, help="alternating rounds of all runs; medians pool the rounds")
    parser.add_argument("--load", default="0",
                        help="busy background processes; a comma list measures each level in turn (e.g. 1,0)")
    args = parser.parse_args()
    try:
        loads = [int(n) for n in args.load.split(",") if n.strip()]
    except ValueError:
        parser.error(f"--load {args.load!r} is not a comma list of integers")
    if args.rounds < 1 or not loads or min(loads) < 0:
        parser.error("--rounds must be >= 1 and --load >= 0")
    inflow, previous, origin = hourly_inflow(reservoir, defaults.start_date(reservoir), args.hours + 48)
    modes = [m.strip() for m in args.threads.split(",") if m.strip()]
    runs = [(solver, mode) for solver in args.solvers.split(",") for mode in modes]
    for load in loads:
        print(f"{args.strategy} ({args.scenario_model}), K = {args.scenarios}, {args.hours} h, {origin} inflow, hourly refits, "
              f"{load} busy background process(es), {args.rounds} round(s), {os.cpu_count()} CPUs, "
              f"load average before: {os.getloadavg()[0]:.1f}")
        measure(args, controller, reservoir, inflow, previous, modes, runs, load)
        print(f"load average after: {os.getloadavg()[0]:.1f}\n")
    print("paper (MATLAB/CVX/SDPT3): ~40 s per step at K = 380, about a day for the run")
    return 0


def measure(args, controller, reservoir, inflow, previous, modes, runs, load) -> None:
    """The rounds of all runs with `load` busy processes, and their table."""
    busy = [subprocess.Popen(["sh", "-c", "exec yes > /dev/null"]) for _ in range(load)]
    columns: dict[str, list] = {}
    try:
        for _ in range(args.rounds):
            for solver, mode in runs:
                name = solver if len(modes) == 1 else f"{solver} threads={mode}"
                saved = os.environ.pop("LARIO_THREADS", None)
                if mode != "auto":
                    os.environ["LARIO_THREADS"] = mode
                try:
                    result = run_closed_loop(controller, reservoir, args.strategy, inflow, args.hours,
                                             controller_parameters={"scenario_count": args.scenarios, "solver": solver,
                                                                     "scenario_model": args.scenario_model},
                                             previous_inflow_m3s=previous, progress=False)
                finally:
                    os.environ.pop("LARIO_THREADS", None)
                    if saved is not None:
                        os.environ["LARIO_THREADS"] = saved
                columns.setdefault(name, []).append(result)
    finally:
        for process in busy:
            process.kill()
            process.wait()
    rows = {}
    for solver, results in columns.items():
        c = {key: np.concatenate([r.columns[key] for r in results]) for key in results[0].columns}
        wall_s = float(np.median([r.wall_time_s for r in results]))
        rows[solver] = {
            "wall_s": wall_s,
            "refit_ms": 1e3 * np.median(c["refit_time_s"]),
            "sample_ms": 1e3 * np.median(c["sample_time_s"]),
            "solve_ms": 1e3 * np.median(c["solve_time_s"]),
            "solve_total_s": float(np.sum(c["solve_time_s"])),
            "refit_total_s": float(np.sum(c["refit_time_s"])),
            "sample_total_s": float(np.sum(c["sample_time_s"])),
            "iterations": float(np.median(c["solver_iterations"])),
            "fallbacks": int((c["plan_status"] == PLAN_STATUS["fallback"]).sum()),
        }
    names = list(rows)
    width = max(22, *(len(n) + 2 for n in names))
    print(f"{'':28}" + "".join(f"{n:>{width}}" for n in names))
    for key, label in [("wall_s", "wall time [s]"), ("refit_ms", "refit median [ms]"), ("sample_ms", "sample median [ms]"),
                       ("solve_ms", "solve median [ms]"), ("refit_total_s", "refit total [s]"),
                       ("sample_total_s", "sample total [s]"), ("solve_total_s", "solve total [s]"),
                       ("iterations", "iterations median"), ("fallbacks", "fallback steps")]:
        print(f"{label:28}" + "".join(f"{rows[n][key]:>{width}.3f}" for n in names))
    if len(names) > 1:
        base = names[0]
        for other in names[1:]:
            # other over base, so that a faster base reads as a ratio above 1 (not "0.0x")
            print(f"ratio {other}/{base}: wall {rows[other]['wall_s'] / rows[base]['wall_s']:.2f}x, "
                  f"solve median {rows[other]['solve_ms'] / rows[base]['solve_ms']:.2f}x")


if __name__ == "__main__":
    sys.exit(main())
