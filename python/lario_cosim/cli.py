"""`lario-cosim`: co-simulation commands."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import DIST, lake_data


def _replay(args: argparse.Namespace) -> int:
    from . import replay

    fmu = Path(args.fmu)
    if not fmu.is_file():
        print(f"lario-cosim: {fmu} does not exist; run `make fmus` first", file=sys.stderr)
        return 2
    out = Path(args.out)
    if lake_data.data_available():
        result = replay.replay_2000(fmu, days=args.days)
    else:
        print(f"No Lake Como data at {lake_data.data_dir()} (set LARIO_DATA): running the synthetic default instead.")
        result = replay.synthetic_case(fmu, days=min(args.days, 30))
    text = replay.summary(result)
    print(text)
    out.mkdir(parents=True, exist_ok=True)
    (out / "replay_summary.txt").write_text(text + "\n")
    replay.plot(result, out / "replay_level.png")
    print(f"wrote {out / 'replay_level.png'} and {out / 'replay_summary.txt'}")
    return 0


def _simulate(args: argparse.Namespace) -> int:
    from .closed_loop import STRATEGIES
    from .scenario_case import simulate

    strategies = STRATEGIES if args.strategy == "all" else [s.strip() for s in args.strategy.split(",")]
    parameters = {}
    if args.scenarios is not None:
        parameters["scenario_count"] = args.scenarios
    if args.seed is not None:
        parameters["seed"] = args.seed
    if args.solver is not None:
        parameters["solver"] = args.solver
    if args.retrain_interval is not None:
        parameters["retrain_interval"] = args.retrain_interval
    for fmu in (Path(args.controller), Path(args.reservoir)):
        if not fmu.is_file():
            print(f"lario-cosim: {fmu} does not exist; run `make fmus` first", file=sys.stderr)
            return 2
    try:
        simulate(strategies, args.hours, Path(args.out), Path(args.controller), Path(args.reservoir),
                 controller_parameters=parameters, progress=not args.quiet)
    except ValueError as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        return 2
    return 0


def _montecarlo(args: argparse.Namespace) -> int:
    from .closed_loop import STRATEGIES
    from .montecarlo import CampaignConfig, CampaignError, run_campaign

    strategies = STRATEGIES if args.strategies == "all" else [s.strip() for s in args.strategies.split(",") if s.strip()]
    parameters = {}
    if args.scenarios is not None:
        parameters["scenario_count"] = args.scenarios
    if args.solver is not None:
        parameters["solver"] = args.solver
    config = CampaignConfig(realizations=args.realizations, hours=args.hours, strategies=strategies,
                            seed=args.seed, record_years=args.record_years, controller_parameters=parameters,
                            level_start_m=args.level_start)
    if args.workers is not None and args.workers < 0:
        print("lario-cosim: --workers must be >= 0 (0 runs the tasks serially, without Dask)", file=sys.stderr)
        return 2
    upload = {"auto": None, "path": False, "upload": True}[args.fmu_transfer]
    try:
        run = run_campaign(config, Path(args.out), Path(args.controller), Path(args.reservoir), workers=args.workers,
                           scheduler=args.scheduler, upload_fmus=upload, progress=not args.quiet)
    except CampaignError as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        return 2
    print(f"{run.executor}: {run.tasks_run} tasks run ({run.tasks_failed} failed), {run.tasks_skipped} skipped, "
          f"{run.elapsed_s:.1f} s")
    if run.interrupted:
        return 130
    print(f"wrote {Path(args.out) / 'summary.csv'}, {Path(args.out) / 'report.md'}, {Path(args.out) / 'boxplot.png'}")
    return 1 if run.tasks_failed else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="lario-cosim", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    replay = commands.add_parser("replay", help="replay observed Jan-Mar 2000 through the Reservoir FMU")
    replay.add_argument("--fmu", default=str(DIST / "Reservoir.fmu"))
    replay.add_argument("--days", type=int, default=91)
    replay.add_argument("--out", default="out/replay")
    replay.set_defaults(run=_replay)
    sim = commands.add_parser("simulate", help="closed loop ScenarioMPC + Reservoir over the paper's case")
    sim.add_argument("--strategy", default="all",
                     help="all, or a comma list of scenario, deterministic-climatology, deterministic-forecast, oracle")
    sim.add_argument("--hours", type=int, default=2160)
    sim.add_argument("--scenarios", type=int, help="K (overrides scenario_count; 0 derives it from epsilon, beta)")
    sim.add_argument("--seed", type=int)
    sim.add_argument("--solver", help="solver backend (FMU parameter solver)")
    sim.add_argument("--retrain-interval", type=int, help="refit the forecaster every N hours")
    sim.add_argument("--controller", default=str(DIST / "ScenarioMPC.fmu"))
    sim.add_argument("--reservoir", default=str(DIST / "Reservoir.fmu"))
    sim.add_argument("--out", default="out/simulate")
    sim.add_argument("--quiet", action="store_true", help="no progress bars")
    sim.set_defaults(run=_simulate)
    mc = commands.add_parser("montecarlo", help="Monte Carlo validation on Dask: every strategy on N realizations (paper Fig. 5)")
    mc.add_argument("--realizations", type=int, default=50, help="N synthetic inflow realizations (paper: 50)")
    mc.add_argument("--hours", type=int, default=2160, help="closed-loop steps per task (paper: 2160)")
    mc.add_argument("--strategies", default="all",
                    help="all, or a comma list of scenario, deterministic-climatology, deterministic-forecast, oracle "
                         "(the oracle is always added: costs are normalised by it)")
    where = mc.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="LocalCluster worker processes (default: one per core; 0: serial, no Dask)")
    where.add_argument("--scheduler", help="an existing Dask scheduler, tcp://host:port")
    mc.add_argument("--fmu-transfer", choices=["auto", "path", "upload"], default="auto",
                    help="how the FMUs reach the workers: a shared path, or uploaded (auto: upload with --scheduler)")
    mc.add_argument("--seed", type=int, default=1, help="seed of the synthetic realizations")
    mc.add_argument("--record-years", action="store_true",
                    help="add the record's test years (Jan-Mar) as realizations, where the data folder is")
    mc.add_argument("--level-start", type=float, help="lake level at t = 0 [m] (default: the paper's case, 0.025)")
    mc.add_argument("--scenarios", type=int, help="K (overrides scenario_count; 0 derives it from epsilon, beta)")
    mc.add_argument("--solver", help="solver backend (FMU parameter solver)")
    mc.add_argument("--controller", default=str(DIST / "ScenarioMPC.fmu"))
    mc.add_argument("--reservoir", default=str(DIST / "Reservoir.fmu"))
    mc.add_argument("--out", default="out/montecarlo")
    mc.add_argument("--quiet", action="store_true", help="no progress bar")
    mc.set_defaults(run=_montecarlo)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
