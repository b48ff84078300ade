"""The Monte Carlo campaign itself: its settings, its realizations drawn once and kept, one
task per (realization, run), run through the shared campaign store and executor."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from .. import defaults, lake_data, paths
from ..campaigns import store
from ..campaigns.execution import CampaignRun, FmuSource, fmu_source, guarded, run_tasks
from ..campaigns.store import CampaignError, Task
from ..closed_loop import metric_settings, probe_controller, run_closed_loop
from ..defaults import PAPER_REALIZATIONS, SCENARIO_MODELS, STRATEGIES
from .aggregation import REFERENCE
from .realizations import (Realization, fit_generator, generator_realizations, load_realization, record_realizations,
                           save_realization)
from .report import write_aggregates

#: campaign.json keys a rerun must match: otherwise old and new results would be mixed.
IDENTITY_KEYS = ("hours", "horizon", "generator_seed", "realizations", "record_windows", "realization_names",
                 "controller_parameters", "level_start_m")


@dataclass
class CampaignConfig:
    """What a campaign computes. `controller_parameters` go to the ScenarioMPC FMU as they are."""

    #: Realizations in all: the record's windows first (when `record_windows`), then the generator's.
    realizations: int = PAPER_REALIZATIONS
    #: Closed-loop steps per task; None: the controller's DefaultExperiment (the paper's 2160 h).
    hours: int | None = None
    strategies: list[str] = field(default_factory=lambda: list(STRATEGIES))
    #: The scenario models the strategies that use one run with, side by side.
    scenario_models: list[str] = field(default_factory=lambda: list(SCENARIO_MODELS))
    #: Seed of the generator's draws (`--generator-seed`); the controller's sampler seed is the
    #: `seed` of `controller_parameters` (`--seed`).
    generator_seed: int = 1
    #: The record's test-year windows come first (where the data folder is).
    record_windows: bool = True
    controller_parameters: dict = field(default_factory=dict)
    #: Lake level at t = 0 [m] of the generator's realizations; None: the Reservoir's
    #: `level_start` (the paper's case). The record's windows start from their observed level.
    level_start_m: float | None = None

    def validate(self) -> None:
        if self.hours is None:
            raise CampaignError("the campaign's hours are not resolved (see resolve_defaults)")
        if self.realizations < 0:
            raise CampaignError(f"--realizations must be >= 0 (got {self.realizations})")
        if self.hours < 1:
            raise CampaignError(f"--hours must be >= 1 (got {self.hours})")
        if self.generator_seed < 0:
            raise CampaignError(f"--generator-seed must be >= 0 (got {self.generator_seed})")
        unknown = [s for s in self.strategies if s not in STRATEGIES]
        if unknown:
            raise CampaignError(f"unknown strategies {unknown}; choose from {', '.join(STRATEGIES)}")
        if not self.strategies:
            raise CampaignError("no strategies given")
        unknown = [m for m in self.scenario_models if m not in SCENARIO_MODELS]
        if unknown or not self.scenario_models:
            raise CampaignError(f"unknown scenario models {unknown}; choose from {', '.join(SCENARIO_MODELS)}")
        if "scenario_model" in self.controller_parameters:
            raise CampaignError("set the scenario models with --scenario-models, not as a controller parameter")
        if REFERENCE not in self.strategies:
            # The normalised cost J/J_oracle needs the oracle on every realization.
            self.strategies = [*self.strategies, REFERENCE]

    @property
    def runs(self) -> list[str]:
        """The closed-loop runs per realization (defaults.runs)."""
        return defaults.runs(self.strategies, self.scenario_models)


def run_task(task: Task, realization: Realization, controller: FmuSource, reservoir: FmuSource,
             hours: int, controller_parameters: dict, level_start_m: float) -> dict:
    """One closed loop (the task's `strategy` is a run name, `strategy@model` or a strategy),
    from the realization's start level if it has one, else `level_start_m`; never raises:
    returns the time series or the error with its traceback (`execution.guarded`)."""

    def body() -> dict:
        bad = np.flatnonzero(~np.isfinite(realization.inflow_m3s[:hours]))
        if bad.size:
            raise ValueError(f"realization {realization.name} has {bad.size} non-finite inflow values "
                             f"(first at hour {int(bad[0])})")
        strategy, parameters = defaults.run_parameters(task.strategy, controller_parameters)
        level = level_start_m if realization.level_start_m is None else realization.level_start_m
        result = run_closed_loop(controller.local_path(), reservoir.local_path(), strategy,
                                 realization.inflow_m3s, hours, level_start_m=level,
                                 controller_parameters=parameters, progress=False,
                                 previous_inflow_m3s=realization.previous_inflow_m3s, run_name=task.strategy)
        return {"columns": result.columns}

    return guarded(body)


def resolve_defaults(config: CampaignConfig, controller_fmu: Path, reservoir_fmu: Path) -> CampaignConfig:
    """`config` with its unset values (None) taken from the FMUs' modelDescription.xml: the
    hours from the controller's DefaultExperiment, the start level from the Reservoir."""
    for fmu in (controller_fmu, reservoir_fmu):
        if not Path(fmu).is_file():
            raise CampaignError(f"{fmu} does not exist; run `make fmus` first")
    if config.hours is not None and config.level_start_m is not None:
        return config
    hours = defaults.default_experiment(controller_fmu).steps if config.hours is None else config.hours
    level = defaults.start_value(reservoir_fmu, "level_start") if config.level_start_m is None else config.level_start_m
    return replace(config, hours=hours, level_start_m=float(level))


def prepare(config: CampaignConfig, out: Path, controller_fmu: Path,
            extra_realizations: list[Realization] | None = None,
            reservoir_fmu: Path = paths.RESERVOIR_FMU) -> list[Realization]:
    """Creates or checks DIR/campaign.json and returns the realizations (drawn once, then read
    back from DIR/realizations/ on every rerun). Unset values of `config` come from the FMUs
    (resolve_defaults)."""
    config = resolve_defaults(config, controller_fmu, reservoir_fmu)
    config.validate()
    check_controller_parameters(controller_fmu, config.controller_parameters)
    horizon = int(config.controller_parameters.get("horizon", defaults.start_value(controller_fmu, "horizon")))
    saved = store.open_campaign(out, _identity(config, horizon), IDENTITY_KEYS, aliases={"generator_seed": "seed"})
    if saved is not None:
        names = saved["realization_names"]
        if extra_realizations and any(r.name not in names for r in extra_realizations):
            raise CampaignError(f"{out} holds a campaign with other settings (realization_names: {names}); "
                                "use another --out or the same settings")
        saved["strategies"] = [*saved["strategies"], *[s for s in config.runs if s not in saved["strategies"]]]
        store.save_settings(out, saved)
        return [load_realization(out / "realizations" / f"{name}.csv") for name in names]
    length = config.hours + horizon
    realizations: list[Realization] = []
    if config.record_windows and config.realizations:
        if lake_data.data_available():
            weekday = defaults.start_date(controller_fmu).weekday()
            years = lake_data.record_test_years()[: config.realizations]
            realizations += record_realizations(length, years, weekday=weekday)
        else:
            print(f"No Lake Como data at {paths.data_dir()} (set LARIO_DATA): the record's windows are skipped.")
    generated = config.realizations - len(realizations)
    generator = None
    if generated > 0:
        generator = fit_generator(reservoir_fmu)
        realizations += generator_realizations(generator, generated, length, config.generator_seed,
                                               defaults.start_date(controller_fmu).date())
    realizations += extra_realizations or []
    if not realizations:
        raise CampaignError("the campaign has no realizations")
    for realization in realizations:
        if len(realization.inflow_m3s) < config.hours:
            raise CampaignError(f"realization {realization.name} has {len(realization.inflow_m3s)} hours, "
                                f"the campaign needs {config.hours}")
        save_realization(realization, out / "realizations")
    identity = {**_identity(config, horizon), "realization_names": [r.name for r in realizations]}
    settings = {**identity, "strategies": config.runs, "scenario_models": config.scenario_models,
                "generator": generator.source if generator else None,
                "created_utc": store.now_utc()}
    store.save_settings(out, settings)
    return realizations


def check_controller_parameters(controller_fmu: Path, parameters: dict) -> None:
    """Initialises the controller once with `parameters`: a bad one (an unknown solver, K out of
    range) is one clear error here instead of one failed task per realization."""
    problem = probe_controller(controller_fmu, parameters)
    if problem:
        raise CampaignError(problem)


def _identity(config: CampaignConfig, horizon: int) -> dict:
    return {"hours": config.hours, "horizon": horizon, "generator_seed": config.generator_seed,
            "realizations": config.realizations,
            "record_windows": config.record_windows, "controller_parameters": config.controller_parameters,
            "level_start_m": float(config.level_start_m)}


def run_campaign(
    config: CampaignConfig,
    out: Path,
    controller_fmu: Path = paths.CONTROLLER_FMU,
    reservoir_fmu: Path = paths.RESERVOIR_FMU,
    workers: int | None = None,
    scheduler: str | None = None,
    upload_fmus: bool | None = None,
    progress: bool = True,
    extra_realizations: list[Realization] | None = None,
    on_result: Callable[[Task, dict], None] | None = None,
) -> CampaignRun:
    """Runs the tasks not yet finished in `out`, then writes the aggregates.

    `workers = 0` runs the tasks one after the other in this process (no Dask); otherwise a
    LocalCluster of `workers` single-threaded processes (default: one per core), or the Dask
    scheduler at `scheduler`. FMUs travel by path unless `upload_fmus` (default: upload when
    a scheduler is given). `on_result(task, result)` is called after each task is recorded.
    A KeyboardInterrupt stops the campaign; what finished is on disk and a rerun resumes.
    """
    config = resolve_defaults(config, controller_fmu, reservoir_fmu)
    realizations = prepare(config, out, controller_fmu, extra_realizations, reservoir_fmu)
    settings = store.load_settings(out)
    strategies = settings["strategies"]
    tasks = [Task(r.name, s) for r in realizations for s in strategies]
    upload = bool(scheduler) if upload_fmus is None else upload_fmus
    controller, reservoir = fmu_source(controller_fmu, upload), fmu_source(reservoir_fmu, upload)
    by_name = {r.name: r for r in realizations}
    run = run_tasks(out, tasks, run_task, lambda task: (by_name[task.realization],),
                    (controller, reservoir, config.hours, config.controller_parameters, settings["level_start_m"]),
                    {"controller": controller, "reservoir": reservoir}, workers=workers, scheduler=scheduler,
                    upload=upload, progress=progress, on_result=on_result, key_prefix="lario-mc")
    if not run.interrupted:
        write_aggregates(out, realizations, strategies, dry_level_m=defaults.dry_level_m(controller_fmu),
                         settings=metric_settings(controller_fmu, reservoir_fmu),
                         start=defaults.start_date(controller_fmu))
    return run
