"""`lario-cosim`: co-simulation commands.

An option left out keeps what the FMUs declare in their modelDescription.xml (the number of
steps, K, the start level, the solver); the help shows those values for the FMUs in dist/.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

from . import arguments, defaults, lake_data, paths
from .defaults import PAPER_REALIZATIONS, SCENARIO_MODELS, STRATEGIES

#: The file an unfinished run's folder holds, from its start until it is complete.
INCOMPLETE_MARKER = "INCOMPLETE"


def _fmu_failure(error: Exception) -> str:
    """One line for a failed FMI call: the function and the FMU's own message."""
    from . import fmu

    message = fmu.last_error()
    return f"{error} {message}" if message else str(error)


def _fresh_run_folder(out: Path) -> Path:
    """A new, empty folder beside `out` holding only the INCOMPLETE marker. A run writes there
    and `_finish_run` renames it to `out` at the end, so `out` holds one whole run, the previous
    or the new one, never a mix; an interrupted run stays behind, marked."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    (partial / INCOMPLETE_MARKER).write_text(
        f"lario-cosim is writing this run (process {os.getpid()}); it is incomplete until this file "
        f"is gone and the folder is renamed to {out.name}.\n")
    return partial


def _finish_run(partial: Path, out: Path) -> None:
    """Puts the complete run in `partial` at `out`, replacing an earlier run there."""
    (partial / INCOMPLETE_MARKER).unlink()
    previous = None
    if out.exists():
        previous = Path(tempfile.mkdtemp(prefix=f".{out.name}.previous-", dir=out.parent))
        previous.rmdir()
        out.rename(previous)
    partial.rename(out)
    if previous is not None:
        shutil.rmtree(previous, ignore_errors=True)


def _replay(args: argparse.Namespace) -> int:
    from . import replay

    fmu = Path(args.fmu)
    if not fmu.is_file():
        print(f"lario-cosim: {fmu} does not exist; run `make fmus` first", file=sys.stderr)
        return 2
    out = Path(args.out)
    if args.days < 1 or (out.exists() and not out.is_dir()):
        print(f"lario-cosim: need --days >= 1 and an --out folder (got {args.days}, {out})", file=sys.stderr)
        return 2
    if lake_data.data_available():
        result = replay.replay_2000(fmu, days=args.days)
    else:
        print(f"No Lake Como data at {paths.data_dir()} (set LARIO_DATA): running the synthetic default instead.")
        result = replay.synthetic_case(fmu, days=min(args.days, 30))
    text = replay.summary(result)
    print(text)
    out.mkdir(parents=True, exist_ok=True)
    (out / "replay_summary.txt").write_text(text + "\n")
    replay.plot(result, out / "replay_level.png", dry_level_m=defaults.start_value(fmu, "dry_level"))
    print(f"wrote {out / 'replay_level.png'} and {out / 'replay_summary.txt'}")
    return 0


def parse_strategies(text: str) -> list[str]:
    """`all`, or a comma list of strategy names (blanks dropped); the names are checked later."""
    names = [s.strip() for s in text.split(",") if s.strip()]
    return [n for s in names for n in (STRATEGIES if s == "all" else [s])]


def parse_models(text: str) -> list[str]:
    """`both`, or a comma list of scenario model names; the names are checked later."""
    return list(SCENARIO_MODELS) if text.strip() == "both" else [s.strip() for s in text.split(",") if s.strip()]


#: Options that set a ScenarioMPC parameter, and the parameter.
CONTROLLER_OPTIONS = {"scenarios": "scenario_count", "seed": "seed", "solver": "solver",
                      "retrain_interval": "retrain_interval", "dry_constraint": "dry_constraint",
                      "ensemble_augment": "ensemble_augment"}


def controller_parameters(args: argparse.Namespace, options: tuple[str, ...]) -> dict:
    """The ScenarioMPC parameters that `options` (of CONTROLLER_OPTIONS) set on the command
    line; the others keep the FMU's start values."""
    return {CONTROLLER_OPTIONS[o]: getattr(args, o) for o in options if getattr(args, o) is not None}


def _missing_fmu(*fmus: str) -> bool:
    for fmu in map(Path, fmus):
        if not fmu.is_file():
            print(f"lario-cosim: {fmu} does not exist; run `make fmus` first", file=sys.stderr)
            return True
    return False


#: The command-line option behind each ScenarioMPC parameter, for messages.
OPTION_NAMES = {"scenario_count": "--scenarios", "seed": "--seed", "retrain_interval": "--retrain-interval"}


def _fmi_variant(args: argparse.Namespace) -> str | None:
    """`--fmi 3` runs the FMI 3.0 FMUs (dist/*3.fmu) unless --controller/--reservoir name others;
    the FMUs must be of the version asked for. Returns a message when they are not."""
    if args.fmi == "3":
        if args.controller == str(paths.CONTROLLER_FMU):
            args.controller = str(paths.CONTROLLER_FMU3)
        if args.reservoir == str(paths.RESERVOIR_FMU):
            args.reservoir = str(paths.RESERVOIR_FMU3)
    for fmu in (args.controller, args.reservoir):
        if Path(fmu).is_file() and not defaults.model_description(fmu).fmiVersion.startswith(args.fmi):
            return f"--fmi {args.fmi}: {fmu} is an FMI {defaults.model_description(fmu).fmiVersion} FMU"
    return None


def _simulate(args: argparse.Namespace) -> int:
    from fmpy.fmi1 import FMICallException

    from .scenario_case import simulate

    mismatch = _fmi_variant(args)
    if mismatch:
        print(f"lario-cosim: {mismatch}", file=sys.stderr)
        return 2
    if _missing_fmu(args.controller, args.reservoir):
        return 2
    out = Path(args.out)
    parameters = controller_parameters(args, ("scenarios", "seed", "solver", "retrain_interval", "dry_constraint",
                                              "ensemble_augment"))
    try:
        arguments.check_hours(args.hours)
        arguments.check_parameters(args.controller, parameters, OPTION_NAMES)
        partial = _fresh_run_folder(out)
    except (ValueError, OSError) as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        return 2
    try:
        simulate(parse_strategies(args.strategies), args.hours, partial, Path(args.controller),
                 Path(args.reservoir), controller_parameters=parameters, progress=not args.quiet,
                 seed_count=args.seeds, scenario_models=parse_models(args.scenario_models),
                 ensemble_weighting=args.ensemble_weighting)
        _finish_run(partial, out)
    except KeyboardInterrupt:
        print(f"lario-cosim: interrupted; the unfinished run is in {partial} (marked {INCOMPLETE_MARKER}), "
              f"{out} is unchanged", file=sys.stderr)
        return 130
    except FMICallException as error:
        print(f"lario-cosim: {_fmu_failure(error)}", file=sys.stderr)
        shutil.rmtree(partial, ignore_errors=True)
        return 1
    except ValueError as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        shutil.rmtree(partial, ignore_errors=True)
        return 2
    print(f"wrote {out}")
    return 0


def _montecarlo(args: argparse.Namespace) -> int:
    from .montecarlo import CampaignConfig, CampaignError, run_campaign

    if args.workers is not None and args.workers < 0:
        print("lario-cosim: --workers must be >= 0 (0 runs the tasks serially, without Dask)", file=sys.stderr)
        return 2
    if _missing_fmu(args.controller, args.reservoir):
        return 2
    try:
        arguments.check_hours(args.hours)
        arguments.check_parameters(args.controller, controller_parameters(args, ("scenarios", "solver")), OPTION_NAMES)
        if args.level_start is not None:
            arguments.check_parameter(args.reservoir, "level_start", args.level_start, "--level-start")
    except ValueError as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        return 2
    config = CampaignConfig(realizations=args.realizations, hours=args.hours, strategies=parse_strategies(args.strategies),
                            scenario_models=parse_models(args.scenario_models), seed=args.seed,
                            record_windows=not args.no_record,
                            controller_parameters=controller_parameters(args, ("scenarios", "solver")),
                            level_start_m=args.level_start)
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


def _declared(read) -> str:
    """What the FMUs in dist/ declare, for a help text; a placeholder when they are not built."""
    try:
        return str(read())
    except (OSError, KeyError, ValueError):
        return "not built yet"


def _add_common(parser: argparse.ArgumentParser, out: str, strategies_help: str) -> None:
    """The options simulate and montecarlo share, with the same names and meanings."""
    parser.add_argument("--strategies", default="all",
                        help="all (the paper's four), or a comma list of " + ", ".join(STRATEGIES)
                             + strategies_help)
    # The older name, kept for existing commands (`simulate --strategy all`).
    parser.add_argument("--strategy", dest="strategies", help=argparse.SUPPRESS)
    parser.add_argument("--hours", type=int,
                        help="closed-loop steps (default: the controller FMU's DefaultExperiment, "
                             f"{_declared(lambda: defaults.default_experiment(paths.CONTROLLER_FMU).steps)})")
    parser.add_argument("--scenarios", type=int,
                        help="K, the number of inflow scenarios (default: the controller's scenario_count, "
                             f"{_declared(lambda: defaults.start_value(paths.CONTROLLER_FMU, 'scenario_count'))}; "
                             "0 derives K from epsilon and beta)")
    parser.add_argument("--solver", help="solver backend, the controller's parameter solver (default: "
                        f"{_declared(lambda: defaults.start_value(paths.CONTROLLER_FMU, 'solver'))})")
    parser.add_argument("--scenario-models", default="both",
                        help="both, or a comma list of " + ", ".join(SCENARIO_MODELS) + ": the strategies that use a "
                             "scenario model (scenario, deterministic-forecast) run once per model, side by side")
    parser.add_argument("--controller", default=str(paths.CONTROLLER_FMU))
    parser.add_argument("--reservoir", default=str(paths.RESERVOIR_FMU))
    parser.add_argument("--out", default=out)
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lario-cosim", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    replay = commands.add_parser("replay", help="replay observed Jan-Mar 2000 through the Reservoir FMU")
    replay.add_argument("--fmu", default=str(paths.RESERVOIR_FMU))
    replay.add_argument("--days", type=int, default=91)
    replay.add_argument("--out", default="out/replay")
    replay.set_defaults(run=_replay)

    sim = commands.add_parser("simulate", help="closed loop ScenarioMPC + Reservoir over the paper's case")
    _add_common(sim, "out/simulate", "; and ensemble, a synthetic 50-member ensemble from the record (docs/ensemble.md): all,ensemble runs all five")
    sim.add_argument("--seed", type=int, help="seed of the scenario sampler (default: the controller's seed, "
                     f"{_declared(lambda: defaults.start_value(paths.CONTROLLER_FMU, 'seed'))})")
    sim.add_argument("--retrain-interval", type=int, help="refit the forecaster every N hours")
    sim.add_argument("--seeds", type=int, default=1,
                     help="run the strategies that sample (scenario) with N seeds, --seed and the next N-1, and "
                          "report the spread (min, median, max); default 1")
    sim.add_argument("--dry-constraint", choices=["none", "scenario", "soft-scenario"],
                     help="the controller's dry_constraint (default: its start value, none)")
    sim.add_argument("--ensemble-weighting", choices=["equal", "analog"], default="equal",
                     help="the ensemble strategy's member weights (docs/ensemble.md; default equal)")
    sim.add_argument("--ensemble-augment", type=int,
                     help="own scenarios the ensemble strategy adds to the members (the controller's "
                          "ensemble_augment; default 0)")
    sim.add_argument("--fmi", choices=["2", "3"], default="2",
                     help="the FMI version of the FMUs: 2 (dist/ScenarioMPC.fmu, Reservoir.fmu) or 3 (dist/ScenarioMPC3.fmu, "
                          "Reservoir3.fmu: the same models through the FMI 3.0 layer); default 2")
    sim.set_defaults(run=_simulate)

    mc = commands.add_parser("montecarlo", help="Monte Carlo validation on Dask: every strategy on N realizations (paper Fig. 5)")
    _add_common(mc, "out/montecarlo", " (the oracle is always added: costs are normalised by it)")
    mc.add_argument("--realizations", type=int, default=PAPER_REALIZATIONS,
                    help="N inflow realizations: the record's 13 test-year windows first, the rest from the daily "
                         f"generator fitted on the training years (default: the paper's {PAPER_REALIZATIONS})")
    where = mc.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="LocalCluster worker processes (default: one per core; 0: serial, no Dask)")
    where.add_argument("--scheduler", help="an existing Dask scheduler, tcp://host:port")
    mc.add_argument("--fmu-transfer", choices=["auto", "path", "upload"], default="auto",
                    help="how the FMUs reach the workers: a shared path, or uploaded (auto: upload with --scheduler)")
    mc.add_argument("--seed", type=int, default=1, help="seed of the generator's realizations")
    mc.add_argument("--no-record", action="store_true",
                    help="draw every realization from the generator (no record windows)")
    mc.add_argument("--level-start", type=float,
                    help="lake level at t = 0 of the generator's realizations [m] (the record's windows start from "
                         "their observed level; default: the Reservoir's level_start, "
                         f"{_declared(lambda: defaults.start_value(paths.RESERVOIR_FMU, 'level_start'))})")
    mc.set_defaults(run=_montecarlo)

    from . import verify
    verify.add_parser(commands)

    from . import tradeoff
    tradeoff.add_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
