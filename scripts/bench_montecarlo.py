"""Wall time and tasks per second of the Monte Carlo campaign (paper Fig. 5; docs/montecarlo.md).

The full campaign is the paper's: 50 realizations x 4 strategies of 2160 h, K = 380
(paper Section 4.2 and Section 3.1; the hours and K as the FMUs declare them), with the strategies
that use a scenario model run once per model (6 runs per realization by default). It takes long with Clarabel; --realizations, --hours and
--scenario-count give a reduced one, and the script says what it ran (and extrapolates). It starts
from an empty output folder (a resumed campaign would time only the rest) unless --resume.

    .venv/bin/python scripts/bench_montecarlo.py                         # the full 50 x 4 campaign
    .venv/bin/python scripts/bench_montecarlo.py --realizations 4 --hours 240 --solver clarabel
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from lario_cosim import defaults, paths  # noqa: E402
from lario_cosim.defaults import PAPER_REALIZATIONS, SCENARIO_MODELS, STRATEGIES  # noqa: E402
from lario_cosim.montecarlo import CampaignConfig, Task, read_task, run_campaign, task_file  # noqa: E402


def step_breakdown(out: Path, strategy: str) -> str:
    """Mean per-step solve, refit and sampling times of a strategy's tasks (the FMU's outputs)."""
    files = sorted((out / "tasks").glob(f"*__{strategy}.csv"))
    if not files:
        return f"{strategy}: no tasks"
    parts = {key: [] for key in ("solve_time_s", "refit_time_s", "sample_time_s")}
    for path in files:
        columns = read_task(path)[1]
        for key in parts:
            parts[key].extend(columns[key])
    return f"{strategy} per step: " + ", ".join(f"{k.removesuffix('_time_s')} {1e3 * sum(v) / len(v):.1f} ms"
                                              for k, v in parts.items())


def per_strategy_times(out: Path, realizations: list[str], strategies: list[str]) -> dict[str, float]:
    """Mean task wall time per strategy, from the task files' headers."""
    times = {}
    for strategy in strategies:
        values = [read_task(task_file(out, Task(r, strategy)))[0]["wall_time_s"] for r in realizations
                  if task_file(out, Task(r, strategy)).is_file()]
        times[strategy] = sum(values) / len(values) if values else float("nan")
    return times


def extrapolation(times: dict[str, float], hours: int, full_hours: int, run, out: Path) -> str:
    """The full campaign's wall time from a reduced one: each strategy's per-step time x
    full_hours x the paper's realizations, over the parallel speed-up measured here (sum of task
    times / wall time). Linear in the hours (the fixed start-up cost per task is counted
    full_hours/hours times too), and valid only for the same K and solver."""
    busy = sum(read_task(p)[0]["wall_time_s"] for p in (out / "tasks").glob("*.csv"))
    speedup = busy / run.elapsed_s
    serial_s = sum(PAPER_REALIZATIONS * t * full_hours / hours for t in times.values())
    return (f"extrapolated full {PAPER_REALIZATIONS} x {len(times)} x {full_hours} h campaign: "
            f"~{serial_s / speedup / 60:.0f} min (serial {serial_s / 3600:.1f} h over the measured speed-up {speedup:.2f})")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    controller, reservoir = paths.require_fmu(paths.CONTROLLER_FMU), paths.require_fmu(paths.RESERVOIR_FMU)
    full_hours = defaults.default_experiment(controller).steps
    full_scenarios = defaults.start_value(controller, "scenario_count")
    parser.add_argument("--realizations", type=int, default=PAPER_REALIZATIONS)
    parser.add_argument("--hours", type=int, default=full_hours, help="default: the controller's DefaultExperiment")
    parser.add_argument("--scenario-count", dest="scenarios", type=int, default=full_scenarios, help="K (default: the controller's scenario_count)")
    parser.add_argument("--strategies", default=",".join(STRATEGIES))
    parser.add_argument("--scenario-models", default=",".join(SCENARIO_MODELS))
    parser.add_argument("--solver", help="FMU parameter solver (default: the FMU's)")
    parser.add_argument("--workers", type=int, help="LocalCluster workers (default: one per core)")
    parser.add_argument("--out", help="output folder, emptied first unless --resume (default: a new temporary folder, kept)")
    parser.add_argument("--resume", action="store_true", help="keep what --out holds")
    args = parser.parse_args()

    parameters = {"scenario_count": args.scenarios}
    if args.solver:
        parameters["solver"] = args.solver
    config = CampaignConfig(realizations=args.realizations, hours=args.hours, generator_seed=1,
                            strategies=args.strategies.split(","), scenario_models=args.scenario_models.split(","),
                            controller_parameters=parameters)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="lario-bench-mc-"))
    if out.exists() and not args.resume and args.out:
        shutil.rmtree(out)
    load = os.getloadavg()
    started = time.perf_counter()
    run = run_campaign(config, out, controller, reservoir, workers=args.workers)
    wall = time.perf_counter() - started
    settings = json.loads((out / "campaign.json").read_text())
    times = per_strategy_times(out, settings["realization_names"], settings["strategies"])
    full = args.realizations == PAPER_REALIZATIONS and args.hours == full_hours and args.scenarios == full_scenarios
    lines = [
        f"campaign: {args.realizations} realizations x {len(settings['strategies'])} runs, {args.hours} h, "
        f"K = {args.scenarios}, solver {args.solver or '(FMU default)'}{'' if full else f' (REDUCED, not the full {PAPER_REALIZATIONS} realizations x {full_hours} h)'}",
        f"executor: {run.executor}; {os.cpu_count()} cores; load average before start {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}",
        f"tasks: {run.tasks_run} run, {run.tasks_failed} failed, {run.tasks_skipped} skipped",
        f"wall time: {wall:.1f} s (campaign loop {run.elapsed_s:.1f} s, the rest is drawing realizations and aggregates)",
        f"throughput: {run.tasks_run / run.elapsed_s:.4f} tasks/s, {run.tasks_run * args.hours / run.elapsed_s:.1f} closed-loop steps/s",
        "mean task wall time per run: " + ", ".join(f"{s} {t:.1f} s ({1e3 * t / args.hours:.1f} ms/step)" for s, t in times.items()),
    ]
    lines += [step_breakdown(out, s) for s in settings["strategies"] if defaults.parse_run(s)[0] == "scenario"]
    if not full and run.tasks_run:
        lines.append(extrapolation(times, args.hours, full_hours, run, out))
    print("\n".join(lines))
    (out / "bench.txt").write_text("\n".join(lines) + "\n")
    print(f"results in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
