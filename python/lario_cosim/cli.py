"""`lario-cosim`: co-simulation commands.

An option left out keeps what the FMUs declare in their modelDescription.xml (the number of
steps, K, the start level, the solver); the help shows those values for the FMUs in dist/.
"""

from __future__ import annotations

import sys
from pathlib import Path

from . import interrupts

# First, before the slower imports: a Ctrl-C or SIGTERM while the command starts ends it with
# one line (interrupts). Only when this module is the program, not when a test imports it.
if __name__ == "__main__" or Path(sys.argv[0] if sys.argv else "").name == "lario-cosim":
    interrupts.exit_while_starting()

import argparse  # noqa: E402
import os  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
import zipfile  # noqa: E402

from . import arguments, defaults, lake_data, paths  # noqa: E402
from .defaults import PAPER_REALIZATIONS, SCENARIO_MODELS, STRATEGIES, STRATEGY_CODES  # noqa: E402

#: The file an unfinished run's folder holds, from its start until it is complete.
INCOMPLETE_MARKER = "INCOMPLETE"


def _fmu_failure(error: Exception) -> str:
    """One line for a failed FMI call: the function and the FMU's own message."""
    from .fmi_base import last_error

    message = last_error()
    return f"{error} {message}" if message else str(error)


def _fresh_run_folder(out: Path) -> Path:
    """A new, empty folder beside `out` holding only the INCOMPLETE marker. A run writes there
    and `_finish_run` renames it to `out` at the end, so `out` holds one whole run, the previous
    or the new one, never a mix. A failed or interrupted run's folder is removed; one that the
    marker still names was left by a process that was killed (SIGKILL, a crash)."""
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
    try:
        check_fmu(fmu, "--fmu", FMU_MODELS["--reservoir"])
    except ValueError as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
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


#: Options that set a ScenarioMPC parameter (by their argparse dest), and the parameter.
CONTROLLER_OPTIONS = {"scenario_count": "scenario_count", "seed": "seed", "solver": "solver",
                      "retrain_interval": "retrain_interval", "dry_constraint": "dry_constraint",
                      "ensemble_augment": "ensemble_augment"}


def controller_parameters(args: argparse.Namespace, options: tuple[str, ...]) -> dict:
    """The ScenarioMPC parameters that `options` (of CONTROLLER_OPTIONS) set on the command
    line; the others keep the FMU's start values."""
    return {CONTROLLER_OPTIONS[o]: getattr(args, o) for o in options if getattr(args, o) is not None}


def _missing_fmu(*fmus: str) -> bool:
    problem = arguments.missing_fmu(*fmus)
    if problem:
        print(f"lario-cosim: {problem}", file=sys.stderr)
    return problem is not None


#: The command-line option behind each ScenarioMPC parameter, for messages.
OPTION_NAMES = {"scenario_count": "--scenario-count", "seed": "--seed", "retrain_interval": "--retrain-interval"}


# ---------------------------------------------------------------------------------------------
# The run's arguments, checked before anything is made: each failure is one line naming the
# option, exit status 2, where the run would otherwise have failed later with a traceback.

#: The most seeds `simulate --seeds` runs: each one is another closed loop of every strategy
#: that samples (2160 steps each in the paper's case).
MAX_SEEDS = 1000
#: The most inflow realizations `montecarlo --realizations` runs: the paper's campaign has 50,
#: and each realization is one closed loop per strategy.
MAX_REALIZATIONS = 10_000
#: The most worker processes `montecarlo --workers` starts on this machine.
MAX_WORKERS = 1024
#: The model each FMU option takes (the modelName of its modelDescription.xml).
FMU_MODELS = {"--controller": "ScenarioMPC", "--reservoir": "Reservoir"}


def check_run_arguments(args: argparse.Namespace, seeded: bool) -> None:
    """ValueError naming the option, for `simulate` (`seeded`: it has --seed and --seeds) and
    `montecarlo`: a --controller or --reservoir that is not a readable FMU of its model, no or
    unknown strategy or scenario model names, a count past its cap, seeds past the controller's
    declared range. Call it before anything is instantiated or made."""
    for option, fmu in (("--controller", args.controller), ("--reservoir", args.reservoir)):
        check_fmu(fmu, option, FMU_MODELS[option])
    check_names(args)
    if seeded:
        check_seeds(args)
    else:
        check_count("--realizations", args.realizations, 1, MAX_REALIZATIONS)
        if args.workers is not None:
            check_count("--workers", args.workers, 0, MAX_WORKERS)


#: The other FMUs of a model: ScenarioMPC's FMI 2.0 variant with the ensemble inputs.
MODEL_VARIANTS = {"ScenarioMPC": (paths.CONTROLLER_ENSEMBLE_FMU.stem,)}


def check_fmu(fmu: str | Path, option: str, model: str) -> None:
    """ValueError unless `fmu` is a zip archive whose members are intact and whose
    modelDescription.xml describes `model` (or one of its MODEL_VARIANTS)."""
    import zlib

    try:
        with zipfile.ZipFile(fmu) as archive:
            damaged = archive.testzip()
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, OSError) as error:
        raise ValueError(f"{option} {fmu} is not an FMU: not a readable zip archive ({error})") from None
    if damaged is not None:
        raise ValueError(f"{option} {fmu} is damaged: its member {damaged} fails its checksum")
    try:
        description = defaults.model_description(fmu)
    except Exception as error:  # fmpy raises KeyError, XML and validation errors alike
        raise ValueError(f"{option} {fmu} is not an FMU: {type(error).__name__}: {error}") from None
    if description.modelName != model and description.modelName not in MODEL_VARIANTS.get(model, ()):
        raise ValueError(f"{option} {fmu} is the {description.modelName} model; {option} takes the {model} FMU")


def check_names(args: argparse.Namespace) -> None:
    """ValueError unless --strategies and --scenario-models name at least one known name each."""
    from .closed_loop import HISTORICAL

    strategies = parse_strategies(args.strategies)
    known = [*STRATEGY_CODES, HISTORICAL] if args.command == "simulate" else list(STRATEGY_CODES)
    unknown = [s for s in strategies if s not in known]
    if not strategies or unknown:
        what = " names no strategy" if not strategies else f": unknown strategies {unknown}"
        raise ValueError(f"--strategies {args.strategies!r}{what}; choose all or from {', '.join(known)}")
    models = parse_models(args.scenario_models)
    unknown = [m for m in models if m not in SCENARIO_MODELS]
    if not models or unknown:
        what = " names no model" if not models else f": unknown scenario models {unknown}"
        raise ValueError(f"--scenario-models {args.scenario_models!r}{what}; choose both or from "
                         f"{', '.join(SCENARIO_MODELS)}")


def check_count(option: str, value: int, low: int, high: int) -> None:
    """ValueError unless `low <= value <= high`."""
    if not low <= value <= high:
        raise ValueError(f"{option} = {value} is outside the range [{low}, {high}]")


def check_seeds(args: argparse.Namespace) -> None:
    """ValueError unless --seeds is 1 to MAX_SEEDS and the seeds it runs, --seed (or the
    controller's seed) to --seed + --seeds - 1, are within the controller's declared range
    (an fmi2Integer past it would wrap)."""
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1 (got {args.seeds})")
    if args.seeds > MAX_SEEDS:
        raise ValueError(f"--seeds must be <= {MAX_SEEDS} (got {args.seeds}): each seed is one more closed loop of "
                         "every strategy that samples")
    first = args.seed if args.seed is not None else defaults.start_value(args.controller, "seed")
    last = first + args.seeds - 1
    _, highest = arguments.declared_range(args.controller, "seed")
    if highest is not None and last > highest:
        raise ValueError(f"--seed {first} --seeds {args.seeds} runs the seeds {first} to {last}, past the largest "
                         f"seed {highest:.0f} that {Path(args.controller).name} declares")


def _simulate(args: argparse.Namespace) -> int:
    from fmpy.fmi1 import FMICallException

    from .closed_loop import ensemble_controller
    from .scenario_case import simulate

    arguments.fmi_paths(args)
    if _missing_fmu(args.controller, args.reservoir):
        return 2
    out = Path(args.out)
    parameters = controller_parameters(args, ("scenario_count", "seed", "solver", "retrain_interval", "dry_constraint",
                                              "ensemble_augment"))
    try:
        check_run_arguments(args, seeded=True)
        mismatch = arguments.fmi_variant(args)
        if mismatch:
            raise ValueError(mismatch)
        start, hours = arguments.window(args.start, args.days, args.hours)
        arguments.check_hours(hours)
        arguments.check_parameters(args.controller, parameters, OPTION_NAMES)
        if out.exists() and not out.is_dir():
            raise ValueError(f"--out {out} exists and is not a folder")
        if "ensemble" in parse_strategies(args.strategies):
            # In FMI 2.0 the ensemble runs through ScenarioMPCEnsemble.fmu beside the controller.
            ensemble_controller(Path(args.controller))
    except (ValueError, OSError) as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        return 2
    partial, finished = None, False
    try:
        with interrupts.deferred():
            partial = _fresh_run_folder(out)
        simulate(parse_strategies(args.strategies), hours, partial, Path(args.controller),
                 Path(args.reservoir), controller_parameters=parameters, progress=not args.quiet,
                 seed_count=args.seeds, scenario_models=parse_models(args.scenario_models),
                 ensemble_weighting=args.ensemble_weighting, ensemble_members=args.ensemble_members, start=start)
        with interrupts.deferred():
            _finish_run(partial, out)
            finished = True
    except KeyboardInterrupt as error:
        return _interrupted(error, out, partial, finished)
    except FMICallException as error:
        print(f"lario-cosim: {_fmu_failure(error)}", file=sys.stderr)
        _remove_run_folder(partial)
        return 1
    except (ValueError, OSError) as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        _remove_run_folder(partial)
        return 2
    print(f"wrote {out}")
    return 0


def _remove_run_folder(partial: Path | None) -> None:
    """Removes an unfinished run's folder, holding SIGINT and SIGTERM until it is gone."""
    if partial is not None:
        with interrupts.held():
            shutil.rmtree(partial, ignore_errors=True)


def _interrupted(error: KeyboardInterrupt, out: Path, partial: Path | None, finished: bool) -> int:
    """One line for a run that SIGINT or SIGTERM stopped, its folder removed; 130 or 143."""
    if finished:
        print(f"lario-cosim: interrupted by {interrupts.name(error)} after the run was written to {out}",
              file=sys.stderr)
    else:
        _remove_run_folder(partial)
        print(f"lario-cosim: interrupted by {interrupts.name(error)}; the unfinished run was removed and "
              f"{out} is unchanged", file=sys.stderr)
    return interrupts.exit_code(error)


def _montecarlo(args: argparse.Namespace) -> int:
    from .montecarlo import CampaignConfig, CampaignError, run_campaign

    if args.workers is not None and args.workers < 0:
        print("lario-cosim: --workers must be >= 0 (0 runs the tasks serially, without Dask)", file=sys.stderr)
        return 2
    arguments.fmi_paths(args)
    if _missing_fmu(args.controller, args.reservoir):
        return 2
    parameters = controller_parameters(args, MONTECARLO_OPTIONS)
    try:
        check_run_arguments(args, seeded=False)
        mismatch = arguments.fmi_variant(args)
        if mismatch:
            raise ValueError(mismatch)
        arguments.check_hours(args.hours)
        arguments.check_parameters(args.controller, parameters, OPTION_NAMES)
        if args.level_start is not None:
            arguments.check_parameter(args.reservoir, "level_start", args.level_start, "--level-start")
    except ValueError as error:
        print(f"lario-cosim: {error}", file=sys.stderr)
        return 2
    config = CampaignConfig(realizations=args.realizations, hours=args.hours, strategies=parse_strategies(args.strategies),
                            scenario_models=parse_models(args.scenario_models), generator_seed=args.generator_seed,
                            record_windows=not args.no_record, controller_parameters=parameters,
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
        return interrupts.exit_code()
    print(f"wrote {Path(args.out) / 'summary.csv'}, {Path(args.out) / 'report.md'}, {Path(args.out) / 'boxplot.png'}")
    return 1 if run.tasks_failed else 0


#: The ScenarioMPC options of montecarlo (it has no --dry-constraint or ensemble options).
MONTECARLO_OPTIONS = ("scenario_count", "seed", "solver", "retrain_interval")


def _declared(read) -> str:
    """What the FMUs in dist/ declare, for a help text; a placeholder when they are not built."""
    try:
        return str(read())
    except (OSError, KeyError, ValueError):
        return "not built yet"


def _add_common(parser: argparse.ArgumentParser, out: str, strategies_help: str) -> None:
    """The options simulate and montecarlo share, with the same names and meanings."""
    parser.add_argument("--strategies", default="all",
                        help="all (every strategy of the controller FMU but ensemble), or a comma list of " + ", ".join(STRATEGIES)
                             + strategies_help)
    # The older name, kept for existing commands (`simulate --strategy all`).
    parser.add_argument("--strategy", dest="strategies", help=argparse.SUPPRESS)
    parser.add_argument("--hours", type=int,
                        help="closed-loop steps (default: the controller FMU's DefaultExperiment, "
                             f"{_declared(lambda: defaults.default_experiment(paths.CONTROLLER_FMU).steps)})")
    parser.add_argument("--scenario-count", type=int,
                        help="K, the number of inflow scenarios (default: the controller's scenario_count, "
                             f"{_declared(lambda: defaults.start_value(paths.CONTROLLER_FMU, 'scenario_count'))}; "
                             "0 derives K from epsilon and beta)")
    # The older name, kept hidden for existing commands.
    parser.add_argument("--scenarios", type=int, dest="scenario_count", help=argparse.SUPPRESS)
    parser.add_argument("--seed", type=int, help="seed of the controller's scenario sampler (default: its seed, "
                        f"{_declared(lambda: defaults.start_value(paths.CONTROLLER_FMU, 'seed'))})")
    parser.add_argument("--retrain-interval", type=int, help="refit the forecaster every N hours (the controller's "
                        "retrain_interval)")
    parser.add_argument("--solver", help="solver backend, the controller's parameter solver (default: "
                        f"{_declared(lambda: defaults.start_value(paths.CONTROLLER_FMU, 'solver'))})")
    parser.add_argument("--scenario-models", default="both",
                        help="both, or a comma list of " + ", ".join(SCENARIO_MODELS) + ": the strategies that use a "
                             "scenario model (scenario, deterministic-forecast) run once per model, side by side")
    arguments.add_fmu_options(parser)
    parser.add_argument("--out", default=out)
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def build_parser() -> argparse.ArgumentParser:
    from .ensemble import MEMBERS_MAX

    parser = argparse.ArgumentParser(prog="lario-cosim", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    replay = commands.add_parser("replay", help="replay observed Jan-Mar 2000 through the Reservoir FMU")
    replay.add_argument("--fmu", default=str(paths.RESERVOIR_FMU))
    replay.add_argument("--days", type=int, default=91)
    replay.add_argument("--out", default="out/replay")
    replay.set_defaults(run=_replay)

    sim = commands.add_parser("simulate", help="closed loop ScenarioMPC + Reservoir over the paper's case or a window "
                                               "of the record")
    _add_common(sim, "out/simulate", "; ensemble, a synthetic 50-member ensemble from the record (docs/ensemble.md); "
                                     "historical, the record's release replayed (no controller): all,ensemble,historical "
                                     "runs every one")
    sim.add_argument("--start", help="YYYY-MM-DD: run from that day of the record, from its observed level, with both "
                                     "FMUs' start_date set to it (default: the paper's case, the FMUs' own start date)")
    sim.add_argument("--days", type=int, help="the window's length in days (instead of --hours)")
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
    sim.add_argument("--ensemble-members", type=int,
                     help="members M of the ensemble strategy's synthetic ensemble (default: all of it, "
                          f"{MEMBERS_MAX})")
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
    mc.add_argument("--generator-seed", type=int, default=1, help="seed of the inflow generator's realizations "
                    "(default 1)")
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
    from .benchmark import command as benchmark

    tradeoff.add_parser(commands)
    benchmark.add_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """The command; SIGINT and SIGTERM end it with one line and 130 or 143 (`interrupts`): while
    the arguments are parsed (which reads the FMUs' descriptions for the help) at once, as
    while starting; from then on by an exception, so that what the command made is removed."""
    args = build_parser().parse_args(argv)
    with interrupts.raising():
        try:
            code = args.run(args)
            if code not in interrupts.EXIT_CODES.values():
                # A signal whose exception was swallowed on the way still ends the command so.
                interrupts.checkpoint()
            return code
        except KeyboardInterrupt as error:
            print(f"lario-cosim: interrupted by {interrupts.name(error)}", file=sys.stderr)
            return interrupts.exit_code(error)


if __name__ == "__main__":
    sys.exit(main())
