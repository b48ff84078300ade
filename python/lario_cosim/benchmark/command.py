"""`lario-cosim benchmark`: the benchmark from the command line."""

from __future__ import annotations

import sys
from pathlib import Path

from .. import arguments
from ..campaigns.store import CampaignError
from ..defaults import SCENARIO_MODELS
from .bound import FLOOD_WEIGHT, FLOOD_WEIGHTS
from .campaign import run_benchmark
from .plan import BENCHMARK_STRATEGIES, SMALL_DAYS, SMALL_SCENARIO_COUNT, BenchmarkConfig, BenchmarkError

#: The benchmark's options that set a ScenarioMPC parameter (argparse dest -> parameter).
CONTROLLER_OPTIONS = {"scenario_count": "scenario_count", "seed": "seed", "solver": "solver",
                      "retrain_interval": "retrain_interval", "objective": "objective",
                      "horizon_days": "horizon_days", "terminal_level": "terminal_level",
                      "terminal_weight": "terminal_weight", "flood_weight": "flood_weight",
                      "surplus_value": "surplus_value"}
OPTION_NAMES = {"scenario_count": "--scenario-count", "seed": "--seed", "retrain_interval": "--retrain-interval",
                "objective": "--objective", "horizon_days": "--horizon-days", "terminal_level": "--terminal-level",
                "terminal_weight": "--terminal-weight", "flood_weight": "--flood-weight",
                "surplus_value": "--surplus-value"}


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "benchmark", help="every strategy over the record's test years (calendar years) and the paper's case, "
                          "against the historical release, with paired statistics (docs/benchmark.md)")
    parser.add_argument("--years", default="test", help="test (the record's test years) or a comma list of years")
    parser.add_argument("--no-paper", action="store_true", help="leave out the paper's case (Jan-Mar 2000)")
    parser.add_argument("--strategies", default="all",
                        help="all, or a comma list of " + ", ".join(BENCHMARK_STRATEGIES))
    parser.add_argument("--scenario-models", default="both",
                        help="both, or a comma list of " + ", ".join(SCENARIO_MODELS))
    parser.add_argument("--days", type=int, help="run the first N days of each year (and of the paper's case) "
                                                 "instead of the whole year")
    parser.add_argument("--small", action="store_true",
                        help=f"the CI size: --days {SMALL_DAYS} and K = {SMALL_SCENARIO_COUNT} unless given")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="LocalCluster worker processes (default: one per core; "
                                                   "0: serial, no Dask)")
    where.add_argument("--scheduler", help="an existing Dask scheduler, tcp://host:port")
    parser.add_argument("--fmu-transfer", choices=["auto", "path", "upload"], default="auto",
                        help="how the FMUs reach the workers (auto: upload with --scheduler)")
    parser.add_argument("--scenario-count", type=int, help="K (default: the controller's scenario_count)")
    parser.add_argument("--seed", type=int, help="seed of the controller's scenario sampler (default: its seed)")
    parser.add_argument("--retrain-interval", type=int, help="refit the forecaster every N hours")
    parser.add_argument("--solver", help="the controller's solver (default: its start value)")
    parser.add_argument("--objective", choices=["paper", "operating"],
                        help="what the controller's plans minimise (default: its start value, paper)")
    parser.add_argument("--horizon-days", type=int,
                        help="objective operating: daily steps after the hourly horizon (the controller's horizon_days)")
    parser.add_argument("--terminal-level", type=float,
                        help="objective operating: the level the plan values water up to at the horizon's end [m]")
    parser.add_argument("--terminal-weight", type=float,
                        help="objective operating: the weight of the terminal shortfall (per m)")
    parser.add_argument("--surplus-value", type=float,
                        help="objective operating: the value per m of the final level above --terminal-level")
    parser.add_argument("--flood-weight", type=float,
                        help="objective operating: the flood weight (per m of mean daily exceedance)")
    parser.add_argument("--bound-flood-weights",
                        help="the perfect-foresight front: lario bound's flood weights, a comma list (default "
                             + ",".join(f"{w:g}" for w in FLOOD_WEIGHTS)
                             + f"; {FLOOD_WEIGHT:g}, the run's, is always one)")
    arguments.add_fmu_options(parser)
    parser.add_argument("--out", default="out/benchmark")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.set_defaults(run=main)


def _list(text: str, every: list[str], word: str) -> list[str]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    return [n for s in names for n in (every if s == word else [s])]


def config_of(args) -> BenchmarkConfig:
    """The BenchmarkConfig of the command line; ValueError naming a bad option."""
    years = None
    if args.years.strip() != "test":
        try:
            years = [int(y) for y in args.years.split(",") if y.strip()]
        except ValueError:
            raise ValueError(f"--years = {args.years!r}: `test` or a comma list of years") from None
    weights = list(FLOOD_WEIGHTS)
    if args.bound_flood_weights is not None:
        try:
            weights = [float(w) for w in args.bound_flood_weights.split(",") if w.strip()]
        except ValueError:
            raise ValueError(f"--bound-flood-weights = {args.bound_flood_weights!r}: a comma list of numbers") from None
    days = args.days
    parameters = {CONTROLLER_OPTIONS[o]: getattr(args, o) for o in CONTROLLER_OPTIONS if getattr(args, o) is not None}
    if args.small:
        days = SMALL_DAYS if days is None else days
        parameters.setdefault("scenario_count", SMALL_SCENARIO_COUNT)
    return BenchmarkConfig(years=years, paper_case=not args.no_paper,
                           strategies=_list(args.strategies, list(BENCHMARK_STRATEGIES), "all"),
                           scenario_models=_list(args.scenario_models, list(SCENARIO_MODELS), "both"),
                           days=days, controller_parameters=parameters, bound_flood_weights=weights)


def main(args) -> int:
    if args.workers is not None and args.workers < 0:
        print("lario-cosim: --workers must be >= 0 (0 runs the tasks serially, without Dask)", file=sys.stderr)
        return 2
    problem = arguments.fmi_variant(args) or arguments.missing_fmu(args.controller, args.reservoir)
    if problem:
        print(f"lario-cosim: {problem}", file=sys.stderr)
        return 2
    try:
        config = config_of(args)
        arguments.check_parameters(args.controller, config.controller_parameters, OPTION_NAMES)
    except ValueError as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        return 2
    upload = {"auto": None, "path": False, "upload": True}[args.fmu_transfer]
    out = Path(args.out)
    try:
        run = run_benchmark(config, out, Path(args.controller), Path(args.reservoir), workers=args.workers,
                            scheduler=args.scheduler, upload_fmus=upload, progress=not args.quiet)
    except (BenchmarkError, CampaignError) as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        return 2
    print(f"{run.executor}: {run.tasks_run} tasks run ({run.tasks_failed} failed), {run.tasks_skipped} skipped, "
          f"{run.elapsed_s:.1f} s")
    if run.interrupted:
        return 130
    print(f"wrote {out / 'report.md'}, {out / 'benchmark.csv'}, {out / 'paired.csv'}, {out / 'pareto.png'}")
    return 1 if run.tasks_failed else 0
