"""The Monte Carlo validation campaign (paper, Section 4.2 and Fig. 5), on Dask distributed.

The paper draws 50 inflow realizations of 2160 h (the FMUs' default experiment) from the
Prophet model trained on the 1999 inflow, runs every strategy in closed loop on each, and shows
each cost J normalised by the oracle's cost on the same realization as boxplots. Here the
realizations look like Lake Como's inflow and never come from the controller's own scenario
models:

- the record's windows first: January to March of each of the record's test years (13), from
  the day in 1-7 January with the weekday of the controller's time 0 (so the weekly cycle of the
  inflow falls on the controller's weekdays), each with the level observed that day;
- then draws of a stochastic daily generator fitted on the record's training years
  (`inflow_generator.SeasonalLogAR`, a seasonal AR model on the log inflow), for the rest of
  the `--realizations`; without the data folder, fitted on the Reservoir FMU's bundled table;
- one Dask task per (realization, run), each a full closed loop of the two FMUs
  (`closed_loop.run_closed_loop`); the strategies that use a scenario model run once per model
  (`scenario@prophet-daily-ar`, `scenario@prophet-hourly`, ...); a LocalCluster of
  single-threaded worker processes by default, or any scheduler;
- each finished task is written at once to DIR/tasks/<realization>__<run>.csv (its time
  series, with a one-line JSON header); a failed task to DIR/tasks/<name>.error.json. A rerun
  skips the tasks whose .csv exists and retries the failed ones;
- the aggregates are DIR/summary.csv, DIR/realization_statistics.csv, DIR/report.md and
  DIR/boxplot.png.

Layout of DIR:
    campaign.json          the campaign's settings (a rerun must match them)
    realizations/<r>.csv   each realization's true hourly inflow (hour -1 is the hour before t = 0)
    tasks/<r>__<run>.csv   a finished task; tasks/<r>__<run>.error.json a failed one
    runs.jsonl             one line per invocation: tasks run, failed, skipped, wall time
    summary.csv, realization_statistics.csv, report.md, boxplot.png
"""

from __future__ import annotations

import csv
import datetime as dt
import hashlib
import json
import os
import socket
import tempfile
import time
import traceback
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
from tqdm import tqdm

from . import defaults, lake_data, paths
from .closed_loop import compute_metrics, run_closed_loop
from .defaults import DRY_COST_WEIGHT, PAPER_REALIZATIONS, SCENARIO_MODELS, STRATEGIES
from .inflow_generator import STATISTICS, SeasonalLogAR, window_statistics
from .report import MONTECARLO_FIELDS, montecarlo_depth_table

#: The years the gym4real data set holds out as test years (../shared/data/lake_como/SOURCE.md, section A).
RECORD_TEST_YEARS = (1950, 1952, 1961, 1966, 1970, 1971, 1974, 1994, 1996, 1998, 2007, 2009, 2010)
#: First and last year of the record (SOURCE.md, section A).
RECORD_YEARS = (1946, 2010)
#: The strategy every cost is normalised by (paper, Section 4.2).
REFERENCE = "oracle"
TASK_HEADER = "# lario-montecarlo-task "
#: A J below this (1 m3/s of deficit for one hour, summed over a run) is made of solver-rounding
#: deficits (1e-6 .. 1e-4 m3/s an hour in the runs seen): the report flags ratios of such costs.
NEGLIGIBLE_COST = 1.0
#: campaign.json keys a rerun must match: otherwise old and new results would be mixed.
IDENTITY_KEYS = ("hours", "horizon", "seed", "realizations", "record_windows", "realization_names",
                 "controller_parameters", "level_start_m")
#: Realizations' statistics within this relative distance of the record's are reported as matching.
STATISTICS_TOLERANCE = 0.15


class CampaignError(ValueError):
    """Bad campaign input or a campaign folder that does not match the command."""


# ---------------------------------------------------------------------------------------------
# Realizations


@dataclass(frozen=True)
class Realization:
    """One true inflow series: `inflow_m3s[k]` is the mean inflow of hour k from FMI time 0
    (hours + horizon values, for the oracle's look-ahead); `previous_inflow_m3s` that of hour -1;
    `level_start_m` the lake level at t = 0 (None: the campaign's)."""

    name: str
    origin: str
    inflow_m3s: np.ndarray
    previous_inflow_m3s: float
    level_start_m: float | None = None


def _training_years() -> list[int]:
    first, last = RECORD_YEARS
    return [y for y in range(first, last + 1) if y not in RECORD_TEST_YEARS]


def fit_generator(reservoir_fmu: Path, directory: Path | None = None) -> SeasonalLogAR:
    """The generator fitted on the record's training years; without the data folder, on the
    complete years of the Reservoir FMU's bundled inflow table (the synthetic default there)."""
    if lake_data.data_available(directory):
        daily = {y: lake_data.daily("inflow", dt.date(y, 1, 1), dt.date(y, 12, 31), directory)
                 for y in _training_years()}
        return SeasonalLogAR.fit(daily, f"the record's {len(daily)} training years "
                                        f"({RECORD_YEARS[0]}-{RECORD_YEARS[1]} without the test years)")
    from .scenario_case import bundled_inflow

    days, values, origin = bundled_inflow(reservoir_fmu)
    by_year: dict[int, list[float]] = {}
    for day, value in zip(days, values):
        by_year.setdefault(day.year, []).append(float(value))
    daily = {y: np.array(v) for y, v in by_year.items() if len(v) in (365, 366)}
    return SeasonalLogAR.fit(daily, f"the {len(daily)} complete years of the Reservoir FMU's bundled table ({origin})")


def generator_realizations(generator: SeasonalLogAR, count: int, length: int, seed: int,
                           start: dt.date) -> list[Realization]:
    """`count` hourly realizations of `length` hours from `start` (the controller's time 0),
    each day's value held for its hours; hour -1 is the day before `start`."""
    if count < 0 or length < 1:
        raise CampaignError(f"need count >= 0 and length >= 1 (got {count}, {length})")
    rng = np.random.default_rng(seed)
    days = -(-length // 24) + 1
    realizations = []
    for i in range(count):
        daily = generator.simulate(start - dt.timedelta(days=1), days, rng)
        realizations.append(Realization(f"generator-{i:03d}", "generator", np.repeat(daily[1:], 24)[:length],
                                        float(daily[0])))
    return realizations


def record_start(year: int, weekday: int) -> dt.date:
    """The day in 1-7 January of `year` with `weekday` (Monday = 0)."""
    first = dt.date(year, 1, 1)
    return first + dt.timedelta(days=(weekday - first.weekday()) % 7)


def record_realizations(length: int, years: Iterable[int] = RECORD_TEST_YEARS, directory: Path | None = None,
                        weekday: int = dt.date(2000, 1, 1).weekday()) -> list[Realization]:
    """The observed inflow of each year from `record_start(year, weekday)` (the controller's time
    0 is a Saturday, 2000-01-01), daily values held for each hour, with the level observed that
    day.

    The controller keeps its calendar (FMI time 0 = 2000-01-01) and its 1999 history: a test
    year is used as one more plausible Jan-Mar inflow, on the controller's weekdays.
    """
    days = -(-length // 24)
    realizations = []
    for year in years:
        first = record_start(year, weekday)
        daily = lake_data.daily("inflow", first - dt.timedelta(days=1), first + dt.timedelta(days=days - 1), directory)
        level = float(lake_data.daily("level", first, first, directory)[0])
        hourly = np.repeat(daily[1:], 24)[:length]
        realizations.append(Realization(f"record-{year}", "record", hourly, float(daily[0]), level))
    return realizations


def realization_statistics(realizations: list[Realization]) -> dict[str, dict[str, float]]:
    """`window_statistics` of the first 90 days of the realizations of each origin (the day's
    value of each held day)."""
    by_origin: dict[str, list[np.ndarray]] = {}
    for r in realizations:
        if len(r.inflow_m3s) >= 90 * 24:
            by_origin.setdefault(r.origin, []).append(r.inflow_m3s[: 90 * 24 : 24])
    return {origin: window_statistics(windows) for origin, windows in by_origin.items()}


def record_statistics(years: Iterable[int], directory: Path | None = None) -> dict[str, float]:
    """`window_statistics` of the record's first 90 days from 1 January of each year."""
    return window_statistics([lake_data.daily("inflow", dt.date(y, 1, 1), dt.date(y, 3, 31), directory)[:90]
                              for y in years])


def save_realization(realization: Realization, directory: Path) -> None:
    """Writes DIR/<name>.csv: `hour,inflow_m3s`, hour -1 first; the origin and the start level
    in comment lines."""
    directory.mkdir(parents=True, exist_ok=True)
    level = "" if realization.level_start_m is None else repr(realization.level_start_m)
    lines = [f"# origin: {realization.origin}", f"# level_start_m: {level}", "hour,inflow_m3s",
             f"-1,{realization.previous_inflow_m3s!r}"]
    lines += [f"{k},{float(v)!r}" for k, v in enumerate(realization.inflow_m3s)]
    _write_atomic(directory / f"{realization.name}.csv", "\n".join(lines) + "\n")


def load_realization(path: Path) -> Realization:
    lines = path.read_text().splitlines()
    origin = lines[0].removeprefix("# origin: ")
    level = lines[1].removeprefix("# level_start_m: ").strip()
    values = [float(line.split(",")[1]) for line in lines[3:]]
    return Realization(path.stem, origin, np.asarray(values[1:]), values[0], float(level) if level else None)


# ---------------------------------------------------------------------------------------------
# Campaign settings and tasks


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
    seed: int = 1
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
        if self.seed < 0:
            raise CampaignError(f"--seed must be >= 0 (got {self.seed})")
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


@dataclass(frozen=True)
class Task:
    realization: str
    strategy: str

    @property
    def name(self) -> str:
        return f"{self.realization}__{self.strategy}"


@dataclass(frozen=True)
class FmuSource:
    """An FMU as a worker finds it: a path (shared file system) or its bytes (uploaded)."""

    name: str
    path: str
    sha256: str
    data: bytes | None = None

    def local_path(self) -> Path:
        """The FMU on this host: the shared path, or the uploaded bytes cached by hash."""
        if self.data is None:
            path = Path(self.path)
            if not path.is_file():
                raise FileNotFoundError(f"{path} is not visible on host {socket.gethostname()}; "
                                        "use --fmu-transfer upload")
            return path
        path = Path(tempfile.gettempdir()) / "lario-fmus" / self.sha256 / self.name
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            partial = path.with_suffix(f".{os.getpid()}.part")
            partial.write_bytes(self.data)
            os.replace(partial, path)
        return path


def fmu_source(path: Path, upload: bool) -> FmuSource:
    if not path.is_file():
        raise CampaignError(f"{path} does not exist; run `make fmus` first")
    data = path.read_bytes()
    return FmuSource(path.name, str(path.resolve()), hashlib.sha256(data).hexdigest(), data if upload else None)


def task_file(out: Path, task: Task) -> Path:
    return out / "tasks" / f"{task.name}.csv"


def error_file(out: Path, task: Task) -> Path:
    return out / "tasks" / f"{task.name}.error.json"


def _write_atomic(path: Path, text: str) -> None:
    """Writes via a temporary file and a rename: a file that exists is complete."""
    partial = path.with_name(path.name + ".part")
    partial.write_text(text)
    os.replace(partial, path)


# ---------------------------------------------------------------------------------------------
# One task (runs on a worker)


def run_task(task: Task, realization: Realization, controller: FmuSource, reservoir: FmuSource,
             hours: int, controller_parameters: dict, level_start_m: float) -> dict:
    """One closed loop (the task's `strategy` is a run name, `strategy@model` or a strategy),
    from the realization's start level if it has one, else `level_start_m`; never raises:
    returns the time series or the error with its traceback."""
    started = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    # A campaign runs one closed loop per core already: the controller's solver must not start
    # a helper thread per solve (StructuredSettings::threads, automatic unless LARIO_THREADS).
    os.environ.setdefault("LARIO_THREADS", "1")
    try:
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
        return {"ok": True, "columns": result.columns, "wall_time_s": time.perf_counter() - started, "worker": worker}
    except Exception as error:  # noqa: BLE001 - a task's failure is data, recorded by the caller
        return {"ok": False, "error": f"{type(error).__name__}: {error}", "traceback": traceback.format_exc(),
                "wall_time_s": time.perf_counter() - started, "worker": worker}


def record_result(out: Path, task: Task, result: dict) -> None:
    """Writes a finished task's CSV (and drops an older error file), or its error file."""
    info = {"realization": task.realization, "strategy": task.strategy, "wall_time_s": result["wall_time_s"],
            "worker": result["worker"], "finished_utc": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")}
    if not result["ok"]:
        _write_atomic(error_file(out, task), json.dumps({**info, "error": result["error"],
                                                          "traceback": result["traceback"]}, indent=1) + "\n")
        return
    columns = result["columns"]
    names = list(columns)
    lines = [TASK_HEADER + json.dumps(info), ",".join(names)]
    for i in range(len(columns[names[0]])):
        lines.append(",".join(repr(float(columns[n][i])) for n in names))
    _write_atomic(task_file(out, task), "\n".join(lines) + "\n")
    error_file(out, task).unlink(missing_ok=True)


def read_task(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """A task file's header (realization, strategy, wall time, worker) and its columns."""
    with open(path, newline="") as handle:
        info = json.loads(handle.readline().removeprefix(TASK_HEADER))
        rows = list(csv.reader(handle))
    names, values = rows[0], np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
    return info, {name: values[:, i] for i, name in enumerate(names)}


# ---------------------------------------------------------------------------------------------
# The campaign


@dataclass
class CampaignRun:
    """What one invocation did."""

    tasks_total: int
    tasks_skipped: int
    tasks_run: int = 0
    tasks_failed: int = 0
    elapsed_s: float = 0.0
    interrupted: bool = False
    executor: str = ""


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
    out.mkdir(parents=True, exist_ok=True)
    (out / "tasks").mkdir(exist_ok=True)
    horizon = int(config.controller_parameters.get("horizon", defaults.start_value(controller_fmu, "horizon")))
    settings_path = out / "campaign.json"
    if settings_path.is_file():
        saved = json.loads(settings_path.read_text())
        names = saved["realization_names"]
        wanted = {**_identity(config, horizon), "realization_names": names}
        differing = [k for k in IDENTITY_KEYS if saved.get(k) != wanted.get(k)]
        if extra_realizations and any(r.name not in names for r in extra_realizations):
            differing.append("realization_names")
        if differing:
            raise CampaignError(f"{out} holds a campaign with other settings ({', '.join(differing)}: "
                                f"{ {k: saved.get(k) for k in differing} }); use another --out or the same settings")
        saved["strategies"] = [*saved["strategies"], *[s for s in config.runs if s not in saved["strategies"]]]
        _write_atomic(settings_path, json.dumps(saved, indent=1) + "\n")
        return [load_realization(out / "realizations" / f"{name}.csv") for name in names]
    length = config.hours + horizon
    realizations: list[Realization] = []
    if config.record_windows and config.realizations:
        if lake_data.data_available():
            weekday = defaults.start_date(controller_fmu).weekday()
            realizations += record_realizations(length, RECORD_TEST_YEARS[: config.realizations], weekday=weekday)
        else:
            print(f"No Lake Como data at {paths.data_dir()} (set LARIO_DATA): the record's windows are skipped.")
    generated = config.realizations - len(realizations)
    generator = None
    if generated > 0:
        generator = fit_generator(reservoir_fmu)
        realizations += generator_realizations(generator, generated, length, config.seed,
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
                "created_utc": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")}
    _write_atomic(settings_path, json.dumps(settings, indent=1) + "\n")
    return realizations


def check_controller_parameters(controller_fmu: Path, parameters: dict) -> None:
    """Initialises the controller once with `parameters`: a bad one (an unknown solver, K out of
    range) is one clear error here instead of one failed task per realization."""
    from .fmu import Slave

    with Slave(controller_fmu, "mpc-check") as ctrl:
        try:
            ctrl.slave.setupExperiment(startTime=0.0, stopTime=defaults.default_experiment(controller_fmu).step_s)
            ctrl.set(**parameters)
            ctrl.slave.enterInitializationMode()
            ctrl.slave.exitInitializationMode()
            ctrl.slave.terminate()
        except KeyError as error:
            raise CampaignError(f"the controller FMU has no parameter {error}") from error
        except Exception as error:  # noqa: BLE001 - fmpy raises FMICallException; the log says why
            raise CampaignError(f"the controller FMU rejects the parameters {parameters}: "
                                f"{ctrl.messages().strip() or error}") from error


def _identity(config: CampaignConfig, horizon: int) -> dict:
    return {"hours": config.hours, "horizon": horizon, "seed": config.seed, "realizations": config.realizations,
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
    settings = json.loads((out / "campaign.json").read_text())
    strategies = settings["strategies"]
    tasks = [Task(r.name, s) for r in realizations for s in strategies]
    pending = [t for t in tasks if not task_file(out, t).is_file()]
    run = CampaignRun(tasks_total=len(tasks), tasks_skipped=len(tasks) - len(pending))
    upload = bool(scheduler) if upload_fmus is None else upload_fmus
    controller, reservoir = fmu_source(controller_fmu, upload), fmu_source(reservoir_fmu, upload)
    by_name = {r.name: r for r in realizations}
    if run.tasks_skipped:
        print(f"{run.tasks_skipped} of {len(tasks)} tasks already finished in {out / 'tasks'}: skipped")
        if set(_fmu_hashes(out)) - {(controller.sha256, reservoir.sha256)}:
            print("warning: the FMUs differ from those of an earlier invocation of this campaign; "
                  "the report lists the FMU versions used")
    started = time.perf_counter()
    bar = tqdm(total=len(pending), desc="tasks", unit="task", disable=not progress)

    def finished(task: Task, result: dict) -> None:
        record_result(out, task, result)
        run.tasks_run += 1
        if not result["ok"]:
            run.tasks_failed += 1
            tqdm.write(f"task {task.name} failed: {result['error']}")
        bar.set_postfix(failed=run.tasks_failed)
        bar.update()
        if on_result:
            on_result(task, result)

    arguments = (controller, reservoir, config.hours, config.controller_parameters, settings["level_start_m"])
    try:
        if workers == 0:
            run.executor = "serial"
            for task in pending:
                finished(task, run_task(task, by_name[task.realization], *arguments))
        else:
            _run_on_dask(pending, by_name, arguments, finished, run, workers, scheduler, upload)
    except KeyboardInterrupt:
        run.interrupted = True
    finally:
        bar.close()
        run.elapsed_s = time.perf_counter() - started
        with open(out / "runs.jsonl", "a") as log:
            log.write(json.dumps({**asdict(run), "finished_utc": dt.datetime.now(dt.timezone.utc).isoformat(
                timespec="seconds"), "workers": workers, "scheduler": scheduler,
                "fmu_sha256": {"controller": controller.sha256, "reservoir": reservoir.sha256}}) + "\n")
    if run.interrupted:
        done = sum(task_file(out, t).is_file() for t in tasks)
        print(f"interrupted: {done} of {len(tasks)} tasks finished are in {out / 'tasks'}; "
              "rerun the same command to resume")
        return run
    write_aggregates(out, realizations, strategies, dry_level_m=defaults.dry_level_m(controller_fmu))
    return run


def _fmu_hashes(out: Path) -> list[tuple[str, str]]:
    """The (controller, reservoir) sha256 pairs of the earlier invocations, in order."""
    path = out / "runs.jsonl"
    runs = [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []
    pairs = [(r["fmu_sha256"]["controller"], r["fmu_sha256"]["reservoir"]) for r in runs if "fmu_sha256" in r]
    return list(dict.fromkeys(pairs))


def _run_on_dask(pending: list[Task], realizations: dict[str, Realization], arguments: tuple,
                 finished: Callable[[Task, dict], None], run: CampaignRun, workers: int | None,
                 scheduler: str | None, upload: bool) -> None:
    """Submits one task per (realization, strategy) and records each as it completes."""
    import logging

    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as error:
            raise CampaignError(f"cannot reach the Dask scheduler {scheduler}: {error}") from error
        run.executor = f"dask scheduler {scheduler}"
    else:
        workers = workers or os.cpu_count() or 1
        # Processes, 1 thread each: an FMU instance lives in its process. A free HTTP port: other
        # campaigns or clusters may run on the same machine.
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
        run.executor = f"dask LocalCluster, {workers} worker processes x 1 thread"
    futures = {}
    try:
        controller, reservoir, *rest = arguments
        if upload:
            controller, reservoir = client.scatter([controller, reservoir], broadcast=True)
        for task in pending:
            future = client.submit(run_task, task, realizations[task.realization], controller, reservoir,
                                   *rest, pure=False, key=f"lario-mc-{task.name}-{time.time_ns()}")
            futures[future] = task
        for future in as_completed(futures):
            task = futures.pop(future)
            try:
                result = future.result()
            except Exception as error:  # noqa: BLE001 - e.g. a worker died (KilledWorker)
                result = {"ok": False, "error": f"{type(error).__name__}: {error}",
                          "traceback": traceback.format_exc(), "wall_time_s": float("nan"), "worker": "?"}
            finished(task, result)
    finally:
        client.cancel(list(futures))
        client.close()
        if cluster is not None:
            cluster.close()


# ---------------------------------------------------------------------------------------------
# Aggregates


SUMMARY_COLUMNS = ["realization", "origin", "strategy", "status", "cost", "normalized_cost", "dry_hours",
                   "deficit_hours", "deficit_peak_m3s", "demand_cost", "dry_cost", "min_level_m",
                   "fallback_steps", "wall_time_s", "error", *MONTECARLO_FIELDS]


def summary_rows(out: Path, realizations: list[Realization], strategies: list[str],
                 dry_level_m: float | None = None) -> list[dict]:
    """One row per (realization, strategy): the task's metrics, J/J_oracle, or its status.
    `dry_level_m` is h_D of the metrics (compute_metrics; None: the default controller's)."""
    rows = []
    for realization in realizations:
        by_strategy = {}
        for strategy in strategies:
            task = Task(realization.name, strategy)
            row = {c: "" for c in SUMMARY_COLUMNS} | {"realization": realization.name, "origin": realization.origin,
                                                     "strategy": strategy}
            if task_file(out, task).is_file():
                info, columns = read_task(task_file(out, task))
                m = compute_metrics(columns, dry_level_m=dry_level_m)
                row.update(status="ok", cost=m["cumulative_cost"], dry_hours=m["dry_hours"],
                           deficit_hours=m["deficit_hours"], deficit_peak_m3s=m["deficit_peak_m3s"],
                           demand_cost=m["demand_cost"], dry_cost=m["dry_cost"], min_level_m=m["min_level_m"],
                           fallback_steps=m["fallback_steps"], wall_time_s=info["wall_time_s"])
                row.update({key: m[key] for key in MONTECARLO_FIELDS})
            elif error_file(out, task).is_file():
                row.update(status="failed", error=json.loads(error_file(out, task).read_text())["error"])
            else:
                row.update(status="missing")
            by_strategy[strategy] = row
            rows.append(row)
        reference = by_strategy[REFERENCE]["cost"]
        for row in by_strategy.values():
            # J/J_oracle is undefined when the oracle failed or paid nothing (J_oracle = 0).
            ok = row["status"] == "ok" and reference != "" and reference > 0
            row["normalized_cost"] = row["cost"] / reference if ok else ""
    return rows


def write_summary(rows: list[dict], path: Path) -> None:
    with open(path.with_name(path.name + ".part"), "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=SUMMARY_COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    os.replace(path.with_name(path.name + ".part"), path)


def _values(rows: list[dict], strategy: str, key: str, origin: str | None = None) -> np.ndarray:
    return np.array([r[key] for r in rows if r["strategy"] == strategy and r[key] != ""
                     and (origin is None or r["origin"] == origin)], dtype=float)


def win_rate(rows: list[dict], strategy: str, other: str, origin: str | None = None) -> tuple[int, int, int]:
    """(wins, ties, compared): realizations where `strategy` costs less than / as much as `other`."""
    cost = {(r["realization"], r["strategy"]): r["cost"] for r in rows
            if r["cost"] != "" and (origin is None or r["origin"] == origin)}
    pairs = [(cost[(name, strategy)], cost[(name, other)]) for (name, s) in cost
             if s == strategy and (name, other) in cost]
    return sum(a < b for a, b in pairs), sum(a == b for a, b in pairs), len(pairs)


def plot_boxplot(rows: list[dict], strategies: list[str], path: Path) -> None:
    """J/J_oracle per strategy, one panel per realization origin (paper Fig. 5; the oracle,
    1 by definition, is not shown)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [s for s in strategies if s != REFERENCE]
    origins = _origins(rows)
    fig, axes = plt.subplots(1, len(origins), figsize=(1.1 * len(shown) * len(origins) + 1.5, 5.2), squeeze=False)
    for ax, origin in zip(axes[0], origins):
        data = [_values(rows, s, "normalized_cost", origin) for s in shown]
        ax.boxplot(data, tick_labels=[s.replace("deterministic-", "det.-\n").replace("@", "\n") for s in shown],
                   flierprops={"marker": "+", "markeredgecolor": "red"}, medianprops={"color": "tab:red"})
        jitter = np.random.default_rng(0)  # fixed: the same figure for the same results
        for i, values in enumerate(data, start=1):
            ax.plot(i + jitter.uniform(-0.12, 0.12, values.size), values, ".", color="0.5", alpha=0.5, ms=4)
        ax.axhline(1.0, color="tab:green", lw=0.8, ls="--", label="oracle = 1")
        n = max((len(d) for d in data), default=0)
        ax.set_title(f"{origin} realizations (n = {n})")
        ax.set_ylabel("J / J_oracle")
        ax.tick_params(axis="x", labelsize=7)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    fig.suptitle("Normalised closed-loop cost per realization (paper Fig. 5)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _origins(rows: list[dict]) -> list[str]:
    """The realization origins present, the record's first."""
    origins = [o for o in ("record", "generator") if any(r["origin"] == o for r in rows)]
    return origins + sorted({r["origin"] for r in rows} - set(origins))


def statistics_rows(realizations: list[Realization], directory: Path | None = None) -> list[dict]:
    """One row per statistic: the realizations' of each origin, the record's training and test
    years' (where the data folder is), and each origin's relative difference from the training
    years'."""
    by_origin = realization_statistics(realizations)
    if not by_origin:
        return []
    references = {}
    if lake_data.data_available(directory):
        references = {"record training years": record_statistics(_training_years(), directory),
                      "record test years": record_statistics(RECORD_TEST_YEARS, directory)}
    rows = []
    for key, label in STATISTICS.items():
        row = {"statistic": key, "label": label}
        row.update({name: stats[key] for name, stats in references.items()})
        for origin, stats in by_origin.items():
            row[origin] = stats[key]
            for name, reference in references.items():
                row[f"{origin} vs {name.removeprefix('record ')}"] = stats[key] / reference[key] - 1.0
        rows.append(row)
    return rows


def _windows(realizations: list[Realization], origin: str) -> list[np.ndarray]:
    """The first 90 daily values of the realizations of `origin` that are that long."""
    return [r.inflow_m3s[: 90 * 24 : 24] for r in realizations if r.origin == origin and len(r.inflow_m3s) >= 90 * 24]


def _autocorrelations(windows: list[np.ndarray], lags: range) -> list[float]:
    """Autocorrelation of daily windows at each lag, pooled within windows (as window_statistics)."""
    out = []
    for lag in lags:
        a = np.concatenate([w[:-lag] for w in windows])
        b = np.concatenate([w[lag:] for w in windows])
        out.append(float(np.corrcoef(a, b)[0, 1]))
    return out


def plot_statistics(realizations: list[Realization], path: Path, directory: Path | None = None) -> bool:
    """DIR/realization_statistics.png: the mean inflow per day of the window (the seasonal
    cycle, with the 10-90 % range of the days across windows) and the autocorrelation at lags
    1-14 days, for each origin of the realizations and the record's training and test years.
    False (nothing written) without realizations of 90 days."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = {o: _windows(realizations, o) for o in ("record", "generator")}
    groups = {o: w for o, w in groups.items() if w}
    if not groups:
        return False
    if lake_data.data_available(directory):
        for name, years in (("record training years", _training_years()), ("record test years", RECORD_TEST_YEARS)):
            groups[name] = [lake_data.daily("inflow", dt.date(y, 1, 1), dt.date(y, 3, 31), directory)[:90] for y in years]
    styles = {"record": ("tab:green", "-"), "generator": ("tab:blue", "-"),
              "record training years": ("k", "--"), "record test years": ("tab:gray", ":")}
    fig, (cycle, acf) = plt.subplots(1, 2, figsize=(11, 4.2))
    days = np.arange(1, 91)
    lags = range(1, 15)
    for name, windows in groups.items():
        color, ls = styles[name]
        stack = np.stack(windows)
        label = f"{name} (n = {len(windows)})"
        cycle.plot(days, stack.mean(axis=0), color=color, ls=ls, lw=1.3, label=label)
        if name in ("generator", "record training years"):
            cycle.fill_between(days, *np.percentile(stack, [10, 90], axis=0), color=color, alpha=0.12)
        acf.plot(list(lags), _autocorrelations(windows, lags), color=color, ls=ls, marker="o", ms=3, label=label)
    cycle.set_xlabel("day of the window (1 = first day)")
    cycle.set_ylabel("mean daily inflow [m3/s]")
    cycle.set_title("Seasonal cycle (bands: 10-90 % across windows)")
    acf.set_xlabel("lag [days]")
    acf.set_ylabel("autocorrelation")
    acf.set_title("Autocorrelation of the daily inflow")
    for ax in (cycle, acf):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Monte Carlo realizations against the record (first 90 days)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def write_statistics(rows: list[dict], path: Path) -> None:
    columns = list(dict.fromkeys(k for row in rows for k in row))
    with open(path.with_name(path.name + ".part"), "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    os.replace(path.with_name(path.name + ".part"), path)


def _statistics_table(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    columns = [c for c in rows[0] if c not in ("statistic", "label")]
    lines = ["| statistic | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    for row in rows:
        cells = []
        for c in columns:
            value = row.get(c, "")
            if " vs " in c:
                # The target is the generator's agreement with the years it was fitted on.
                outside = c == "generator vs training years" and abs(value) > STATISTICS_TOLERANCE
                cells.append(f"{100 * value:+.1f} %" + (" **(outside 15 %)**" if outside else ""))
            else:
                cells.append(f"{value:.3f}" if row["statistic"].startswith("lag") else f"{value:.1f}")
        lines.append(f"| {row['label']} | " + " | ".join(cells) + " |")
    return lines


#: What each origin of a realization is, for the report.
_SOURCES = {"record": "the record: observed Jan-Mar of a test year", "generator": "the daily generator (seasonal log-AR)"}


def _realization_level(out: Path, name: str) -> float | None:
    """The start level saved with a realization (None: the campaign's)."""
    path = out / "realizations" / f"{name}.csv"
    return load_realization(path).level_start_m if path.is_file() else None


def _stat_line(values: np.ndarray, fmt: str = "{:.3f}") -> list[str]:
    if values.size == 0:
        return ["-"] * 5
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return [str(values.size), fmt.format(median), fmt.format(q1), fmt.format(q3), fmt.format(q3 - q1)]


def write_report(out: Path, rows: list[dict], strategies: list[str], dry_level_m: float | None = None,
                 statistics: list[dict] | None = None) -> Path:
    """DIR/report.md: settings, realization statistics, J/J_oracle median and IQR, the two
    scenario models side by side, win rates, dry hours and deficits."""
    dry_level = defaults.dry_level_m() if dry_level_m is None else dry_level_m
    settings = json.loads((out / "campaign.json").read_text())
    runs = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()] if (out / "runs.jsonl").is_file() else []
    origins = _origins(rows)
    status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "failed", "missing")}
    n_origin = {o: len({r["realization"] for r in rows if r["origin"] == o}) for o in _origins(rows)}
    lines = [
        "# lario Monte Carlo validation (paper Section 4.2, Fig. 5)",
        "",
        f"- Realizations: {', '.join(f'{n} {o}' for o, n in n_origin.items())}. record: January-March of the "
        "record's test years from the day in 1-7 January with the controller's weekday of time 0, each from "
        "the level observed that day. generator: a seasonal AR model on the log daily inflow "
        f"(lario_cosim.inflow_generator) fitted on {settings.get('generator') or '-'}, seed {settings['seed']}, "
        f"from the campaign's start level. No realization comes from the controller's scenario models.",
        f"- {settings['hours']} hourly steps each from the controller's time 0 (its calendar and its 1999 history), "
        f"controller horizon {settings['horizon']} h, start level {settings['level_start_m']} m (generator), "
        f"controller parameters {settings['controller_parameters'] or '(FMU defaults)'}.",
        "- Runs: the strategies that use a scenario model run once per model (`strategy@model`): prophet-daily-ar "
        "(the controller's default) and prophet-hourly (the paper's setting).",
        f"- Tasks: {status['ok']} finished, {status['failed']} failed, {status['missing']} missing.",
        f"- Invocations: {len(runs)}; tasks run {sum(r['tasks_run'] for r in runs)}, wall time "
        f"{sum(r['elapsed_s'] for r in runs):.1f} s ({'; '.join(sorted({r['executor'] for r in runs if r['executor']}))}).",
        *([f"- **Warning: the invocations used {len(_fmu_hashes(out))} different FMU versions** (sha256 of "
             "controller/reservoir in runs.jsonl): the tasks may not all come from the same build."]
          if len(_fmu_hashes(out)) > 1 else []),
        f"- J = c_d C_dry + C_dmd summed over the run (paper eq. non-linear cost, c_d = {DRY_COST_WEIGHT:g}); J/J_oracle uses the "
        "oracle's J on the same realization (undefined where J_oracle = 0 or the oracle task failed).",
        "",
    ]
    if not statistics:
        lines += ["## Realization statistics", "", "None: the statistics need realizations of at least 90 days.", ""]
    else:
        lines += ["## Realization statistics", "",
                  "Daily values of the first 90 days of each realization against the record's first 90 days from 1 January "
                  f"(the target: the generator's statistics within {100 * STATISTICS_TOLERANCE:.0f} % of the training "
                  "years' it was fitted on; the record's windows and test years show how much 13 winters differ from "
                  "the training years by themselves; realization_statistics.csv):", "", *_statistics_table(statistics), ""]
        if (out / "realization_statistics.png").is_file():
            lines += ["![realization_statistics](realization_statistics.png)", ""]
    lines += ["## Source of each realization", "", "| realization | source | start level [m] |", "|---|---|---|"]
    for name in settings["realization_names"]:
        origin = next((r["origin"] for r in rows if r["realization"] == name), "-")
        level = _realization_level(out, name)
        level = float(settings["level_start_m"]) if level is None else level
        lines.append(f"| {name} | {_SOURCES.get(origin, origin)} | {level:.3f} |")
    lines.append("")
    for origin in origins:
        lines += [f"## {origin} realizations", "", "J/J_oracle:", "",
                  "| strategy | n | median | Q1 | Q3 | IQR | realizations with J < J_oracle | median J |",
                  "|---|---|---|---|---|---|---|---|"]
        for s in strategies:
            normalized = _values(rows, s, "normalized_cost", origin)
            cost = _values(rows, s, "cost", origin)
            median_cost = f"{np.median(cost):.4g}" if cost.size else "-"
            lines.append(f"| {s} | " + " | ".join(_stat_line(normalized)) + f" | {int((normalized < 1).sum())} | {median_cost} |")
        negligible = int((_values(rows, REFERENCE, "cost", origin) < NEGLIGIBLE_COST).sum())
        if negligible:
            lines += ["", f"On {negligible} of these realizations J_oracle < {NEGLIGIBLE_COST:g}: the oracle pays practically "
                      "nothing, J is made of solver-rounding deficits, and J/J_oracle there is a ratio of rounding noise."]
        scenario_runs = [s for s in strategies if defaults.parse_run(s)[0] == "scenario"]
        others = [s for s in strategies if defaults.parse_run(s)[0] not in ("scenario", REFERENCE)]
        if scenario_runs:
            lines += ["", "Win rate of the scenario strategy (J_scenario < J_other on the same realization):", "",
                      "| scenario run | over | wins | ties | compared | win rate |", "|---|---|---|---|---|---|"]
            for run_name in scenario_runs:
                for other in others + [s for s in scenario_runs if s != run_name]:
                    wins, ties, compared = win_rate(rows, run_name, other, origin)
                    rate = f"{wins / compared:.0%}" if compared else "-"
                    lines.append(f"| {run_name} | {other} | {wins} | {ties} | {compared} | {rate} |")
        lines += ["", f"Dry hours (h < {dry_level:g} m) and demand deficit:", "",
                  "| strategy | dry hours median | mean | max | realizations with dry hours | deficit hours median | "
                  "deficit peak median [m3/s] | demand cost median | fallback steps |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for s in strategies:
            dry = _values(rows, s, "dry_hours", origin)
            if dry.size == 0:
                lines.append(f"| {s} | - | - | - | - | - | - | - | - |")
                continue
            lines.append(f"| {s} | {np.median(dry):.0f} | {dry.mean():.1f} | {dry.max():.0f} | {int((dry > 0).sum())} of {dry.size} "
                         f"| {np.median(_values(rows, s, 'deficit_hours', origin)):.0f} "
                         f"| {np.median(_values(rows, s, 'deficit_peak_m3s', origin)):.1f} "
                         f"| {np.median(_values(rows, s, 'demand_cost', origin)):.1f} "
                         f"| {int(_values(rows, s, 'fallback_steps', origin).sum())} |")
        lines += ["", *montecarlo_depth_table(rows, strategies, origin, dry_level), ""]
    failed = [r for r in rows if r["status"] == "failed"]
    if failed:
        lines += ["## Failed tasks", "", "| realization | strategy | error |", "|---|---|---|"]
        lines += [f"| {r['realization']} | {r['strategy']} | {r['error'].replace('|', '/')} |" for r in failed]
        lines.append("")
    lines += ["The paper (Fig. 5) reports, qualitatively, that the scenario strategy's normalised cost is lower on "
              "average than both deterministic strategies', with outliers where a deterministic one does better; "
              "it gives no numbers.", "", "![boxplot](boxplot.png)", ""]
    report = out / "report.md"
    _write_atomic(report, "\n".join(lines))
    return report


def write_aggregates(out: Path, realizations: list[Realization], strategies: list[str],
                     dry_level_m: float | None = None) -> list[dict]:
    """DIR/summary.csv, DIR/boxplot.png and DIR/report.md from the task files on disk; h_D of
    the metrics is `dry_level_m` (None: the default controller's dry_level)."""
    rows = summary_rows(out, realizations, strategies, dry_level_m)
    write_summary(rows, out / "summary.csv")
    statistics = statistics_rows(realizations)
    write_statistics(statistics, out / "realization_statistics.csv")
    plot_statistics(realizations, out / "realization_statistics.png")
    plot_boxplot(rows, strategies, out / "boxplot.png")
    write_report(out, rows, strategies, dry_level_m, statistics)
    return rows
