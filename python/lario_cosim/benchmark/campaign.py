"""The benchmark as a resumable campaign: one task per (case, run), each a closed loop of the
master (`closed_loop.run_closed_loop`), in the campaign folder of the Monte Carlo campaign
(`campaigns.store`), serially or on Dask (`campaigns.execution`). The perfect-foresight bound
of each case is computed first, in this process (`bound.compute`, kept in DIR/bound/); its
plans are then tasks like the historical release: a release schedule played into the
Reservoir."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from tqdm import tqdm

from .. import defaults, paths
from ..campaigns import store
from ..campaigns.execution import CampaignRun, FmuSource, fmu_source, guarded, run_tasks
from ..campaigns.store import CampaignError, Task
from ..cases import Case, observed_release
from ..closed_loop import HISTORICAL, run_closed_loop
from . import bound, plan
from .plan import BenchmarkConfig, BenchmarkError
from .report import write_report

#: campaign.json keys a rerun must match.
IDENTITY_KEYS = ("years", "paper_case", "days", "controller_parameters", "horizon")


def run_task(task: Task, case: Case, hours: int, release_m3s, controller: FmuSource, reservoir: FmuSource,
             controller_parameters: dict) -> dict:
    """One closed loop of the benchmark (`task.strategy` is a run name, `historical` or one of
    the bound's plans); never raises (`execution.guarded`). `release_m3s`: the hourly schedule
    of the historical release or of a bound's plan, or for a plan, why there is none (a str,
    the task's error). The task's header keeps the storage at FMI time 0 and the calendar,
    which the metrics' terminal reading and daily objectives need."""

    def body() -> dict:
        if isinstance(release_m3s, str):
            raise BenchmarkError(release_m3s)
        if task.strategy == HISTORICAL or bound.is_bound_run(task.strategy):
            strategy, parameters = HISTORICAL, {}
        else:
            strategy, parameters = defaults.run_parameters(task.strategy, controller_parameters)
        result = run_closed_loop(controller.local_path(), reservoir.local_path(), strategy, case.inflow_m3s, hours,
                                 level_start_m=case.level_start_m, controller_parameters=parameters, progress=False,
                                 previous_inflow_m3s=case.previous_inflow_m3s, run_name=task.strategy,
                                 start=case.start, release_schedule_m3s=release_m3s)
        return {"columns": result.columns,
                "info": {"storage_start_m3": result.storage_start_m3, "start": result.start.isoformat(),
                         "window": result.window}}

    return guarded(body)


def prepare(config: BenchmarkConfig, out: Path, controller_fmu: Path, reservoir_fmu: Path,
            progress: bool = True) -> tuple[dict, dict[str, Case], list[Task]]:
    """Creates or checks DIR/campaign.json; asks the FMUs which (case, run) they can run (once
    per pair: the answers are kept); returns the settings, the cases and the tasks to run."""
    config.validate()
    horizon = int(config.controller_parameters.get("horizon", defaults.start_value(controller_fmu, "horizon")))
    identity = {"years": config.resolved_years(), "paper_case": config.paper_case, "days": config.days,
                "controller_parameters": config.controller_parameters, "horizon": horizon}
    settings = store.open_campaign(out, identity, IDENTITY_KEYS)
    if settings is None:
        settings = {**identity, "runs": [], "scenario_models": [], "not_run": {}, "probed": [],
                    "created_utc": store.now_utc()}
    checked_with = fmu_source(controller_fmu, False).sha256
    if settings.get("probed_with") != checked_with:
        # Another controller build may run what this one refused: ask it again.
        settings.update(probed=[], not_run={}, probed_with=checked_with)
    runs = [*settings["runs"], *[r for r in plan.runs(config) if r not in settings["runs"]]]
    settings["runs"] = runs
    if plan.front_runs(config):
        # The front a rerun draws is every weight any invocation asked for.
        settings["bound_flood_weights"] = sorted({*settings.get("bound_flood_weights", []),
                                                  *bound.weights_of(config.bound_flood_weights)})
    front = [r for r in (bound.run_name(w) for w in settings.get("bound_flood_weights", [])) if r != bound.BOUND]
    settings["scenario_models"] = sorted({*settings["scenario_models"], *config.scenario_models})
    # What an earlier build lacked and this one runs is no longer absent.
    settings["absent"] = {name: reason for name, reason in {**settings.get("absent", {}), **plan.absent(config)}.items()
                          if name not in runs}
    cases = {name: plan.build_case(config, name, controller_fmu, reservoir_fmu, horizon)
             for name in plan.case_names(config)}
    probed = set(settings["probed"])
    unchecked = [(name, case, run) for name, case in cases.items() for run in runs if Task(name, run).name not in probed]
    for name, case, run in tqdm(unchecked, desc="which runs the FMUs take", unit="run", disable=not progress):
        reason = plan.probe(config, case, run, controller_fmu)
        if reason:
            settings["not_run"][Task(name, run).name] = reason
        settings["probed"].append(Task(name, run).name)
    settings["history_gap_days"] = plan.history_gaps(list(cases.values()), controller_fmu)
    store.save_settings(out, settings)
    tasks = [Task(name, run) for name in cases for run in runs if Task(name, run).name not in settings["not_run"]]
    # The front's plans run where the bound's plan does.
    tasks += [Task(t.realization, r) for t in tasks if t.strategy == bound.BOUND for r in front]
    return settings, cases, tasks


def bound_schedules(out: Path, settings: dict, cases: dict[str, Case], hours: dict[str, int], reservoir_fmu: Path,
                    progress: bool = True) -> dict[tuple[str, str], object]:
    """(case, bound run) -> the plan's hourly release schedule, or why there is none: each
    case's `lario bound` on its window (kept in DIR/bound/, computed if absent), its inflow
    checked against the case's."""
    names = [n for n in cases if bound.BOUND in settings["runs"] and f"{n}__{bound.BOUND}" not in settings["not_run"]]
    weights = bound.weights_of(settings.get("bound_flood_weights", [bound.FLOOD_WEIGHT]))
    schedules: dict[tuple[str, str], object] = {}
    for name in tqdm(names, desc="lario bound", unit="case", disable=not progress):
        case = cases[name]
        start = (case.start or defaults.start_date(reservoir_fmu)).date()
        level = case.level_start_m if case.level_start_m is not None else defaults.start_value(reservoir_fmu,
                                                                                                "level_start")
        try:
            bound.compute(out, name, start, hours[name] // 24, level, weights)
            found = bound.load(out, name)
            problem = bound.same_inflow(found, case.inflow_m3s)
        except (bound.BoundFailure, ValueError, OSError) as error:
            found, problem = None, str(error)
        for weight in weights:
            run = bound.run_name(weight)
            schedules[(name, run)] = (f"{name}: {problem}" if problem else
                                      found.release_schedule_m3s(weight, hours[name]))
    return schedules


def run_benchmark(config: BenchmarkConfig, out: Path, controller_fmu: Path = paths.CONTROLLER_FMU,
                  reservoir_fmu: Path = paths.RESERVOIR_FMU, workers: int | None = None,
                  scheduler: str | None = None, upload_fmus: bool | None = None, progress: bool = True,
                  on_result: Callable[[Task, dict], None] | None = None) -> CampaignRun:
    """Runs the benchmark's tasks not yet finished in `out`, then writes its report
    (`benchmark.report.write_report`). `workers = 0`: serially in this process; otherwise a
    LocalCluster of `workers` single-threaded processes, or the Dask scheduler at `scheduler`
    (FMUs uploaded by default then). A KeyboardInterrupt stops it; a rerun resumes."""
    for fmu in (controller_fmu, reservoir_fmu):
        if not Path(fmu).is_file():
            raise CampaignError(f"{fmu} does not exist; run `make fmus` first")
    settings, cases, tasks = prepare(config, out, controller_fmu, reservoir_fmu, progress)
    hours = {name: plan.hours_of(config, name, controller_fmu) for name in cases}
    calendar = {name: case.start or defaults.start_date(reservoir_fmu) for name, case in cases.items()}
    releases = {}
    for name in cases:
        if HISTORICAL in settings["runs"] and f"{name}__{HISTORICAL}" not in settings["not_run"]:
            try:
                releases[name] = observed_release(calendar[name], hours[name])
            except ValueError as error:
                raise BenchmarkError(f"{name}: {error}") from error
    schedules = bound_schedules(out, settings, cases, hours, reservoir_fmu, progress)
    upload = bool(scheduler) if upload_fmus is None else upload_fmus
    controller, reservoir = fmu_source(controller_fmu, upload), fmu_source(reservoir_fmu, upload)

    def payload(task: Task) -> tuple:
        if bound.is_bound_run(task.strategy):
            release = schedules.get((task.realization, task.strategy), "no bound was computed for this case")
        else:
            release = releases.get(task.realization) if task.strategy == HISTORICAL else None
        return cases[task.realization], hours[task.realization], release

    run = run_tasks(out, tasks, run_task, payload, (controller, reservoir, config.controller_parameters),
                    {"controller": controller, "reservoir": reservoir}, workers=workers, scheduler=scheduler,
                    upload=upload, progress=progress, on_result=on_result, key_prefix="lario-bench")
    if not run.interrupted:
        write_report(out, cases, settings, controller_fmu, reservoir_fmu)
    return run
