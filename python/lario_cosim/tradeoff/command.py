"""`lario-cosim tradeoff`: the study from the command line."""

from __future__ import annotations

import sys
from pathlib import Path

from .. import arguments, defaults
from .errors import TradeoffError
from .report import combine
from .study import STUDY_EPSILONS, STUDY_MODES, run_study, study_cases


def add_parser(commands) -> None:
    """The `tradeoff` subcommand of lario-cosim."""
    parser = commands.add_parser("tradeoff", help="cost against dry hours for each epsilon and dry_constraint "
                                 "mode (scenario strategy)")
    parser.add_argument("--cases", default="paper", help="comma list of paper, record (every test year) or "
                        "record-<year> (default paper)")
    parser.add_argument("--epsilons", default=",".join(map(str, STUDY_EPSILONS)))
    parser.add_argument("--modes", default=",".join(STUDY_MODES))
    parser.add_argument("--hours", type=int, help="closed-loop steps (default: the controller's DefaultExperiment)")
    parser.add_argument("--scenario-count", type=int, default=0, help="K (default 0: K from epsilon and beta)")
    parser.add_argument("--test-scenarios", type=int, help="fresh scenarios of the per-step check "
                        "(default: the controller's test_scenarios)")
    parser.add_argument("--seed", type=int, help="seed of the controller's scenario sampler (default: its seed)")
    parser.add_argument("--scenario-model", help="the controller's scenario_model (default: its start value, "
                        "prophet-daily-ar)")
    arguments.add_fmu_options(parser)
    parser.add_argument("--out", default="out/tradeoff")
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument("--combine", nargs="+", metavar="DIR",
                        help="run nothing: join the tradeoff.csv of earlier studies (e.g. run in parallel, one "
                             "per epsilon) into --out's tradeoff.csv, tradeoff.md and tradeoff.png")
    parser.set_defaults(run=main)


def main(args) -> int:
    problem = arguments.fmi_variant(args) or arguments.missing_fmu(args.controller, args.reservoir)
    if problem:
        print(f"lario-cosim: {problem}", file=sys.stderr)
        return 2
    controller, reservoir = Path(args.controller), Path(args.reservoir)
    if args.combine:
        try:
            rows = combine([Path(d) for d in args.combine], Path(args.out), defaults.dry_level_m(controller),
                           int(defaults.start_value(controller, "horizon")))
        except TradeoffError as error:
            print(f"lario-cosim: {error}", file=sys.stderr)
            return 2
        print(f"wrote {Path(args.out) / 'tradeoff.csv'}, tradeoff.md, tradeoff.png ({len(rows)} runs)")
        return 0
    try:
        epsilons = [float(e) for e in args.epsilons.split(",") if e.strip()]
        modes = [m.strip() for m in args.modes.split(",") if m.strip()]
        hours = args.hours or defaults.default_experiment(controller).steps
        horizon = int(defaults.start_value(controller, "horizon"))
        cases = study_cases([c.strip() for c in args.cases.split(",") if c.strip()], hours, horizon, reservoir)
        parameters = {"scenario_count": args.scenario_count}
        if args.test_scenarios is not None:
            parameters["test_scenarios"] = args.test_scenarios
        if args.seed is not None:
            parameters["seed"] = args.seed
        if args.scenario_model is not None:
            parameters["scenario_model"] = args.scenario_model
        rows = run_study(cases, epsilons, modes, hours, Path(args.out), controller, reservoir, parameters,
                         progress=not args.quiet)
    except (TradeoffError, ValueError) as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        return 2
    print(f"wrote {Path(args.out) / 'tradeoff.csv'}, tradeoff.md, tradeoff.png ({len(rows)} runs)")
    return 0
