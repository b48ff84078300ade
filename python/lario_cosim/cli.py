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
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
