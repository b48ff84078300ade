"""The master: the ScenarioMPC controller FMU drives the Reservoir FMU, hour by hour. Every
study runs its loops here (simulate, the Monte Carlo campaign, the trade-off study, the
benchmark, the replay), on FMI 2.0 or FMI 3.0 FMUs alike (`slave.open_slave`).

Master algorithm (one communication step of the controller's DefaultExperiment stepSize, 3600 s,
k = 0 .. hours-1):
1. the controller's inputs get the plant's measurements at t_k: `level` h(t_k) and `inflow`,
   the mean inflow of the step that just ended (the controller appends it to its expanding
   history); for the oracle (`strategy` external), or every strategy with `feed_true_future`,
   `forecast[1..H]` gets the true inflow of [t_k, t_k + H h); for the ensemble strategy
   `ensemble[1..M,1..H]` and `ensemble_weights[1..M]` get the ensemble issued at t_k
   (`ensemble.SyntheticEnsemble`; in FMI 2.0 through ScenarioMPCEnsemble.fmu, the variant
   of ScenarioMPC.fmu that declares those inputs: `ensemble_controller`);
2. the controller steps over [t_k, t_k+1): it refits, samples, solves and outputs
   `release_decision` u(t_k), the first move of its plan;
3. the plant gets u(t_k) and the true inflow q(t_k) and steps over [t_k, t_k+1).
So the controller acts on the measurement at t_k without delay (Gauss-Seidel, controller first).

`order="parallel"` runs instead the schedule of co-simulation engines that step every unit at
once and exchange values afterwards (libcosim, the SSP runners): the controller's inputs get
the plant's measurements before initialization ends, so its first plan is the plant's decision
over [t_0, t_1); at each t_k both units get the other's outputs at t_k and step, so the plant
applies over [t_k, t_k+1) the decision the controller made at t_k-1 (one step late). It is the
loop `dist/LakeComo.ssp` gives such an engine, for comparing with one.

The `historical` run has no controller: the master gives the plant a release schedule (the
record's daily release, `cases.observed_release`) as its decision, and the demand column is the
controller FMU's demand table by day of the year, the same `demand_now` a controller would plan
for. `run_plant` is that loop for any schedule (the replay).

With `start` the run is on that calendar: both FMUs get it as their `start_date`. Without it
they keep theirs (the paper's 2000-01-01), and no parameter is set that the paper's case does
not set, apart from the plant's `inflow_from_table = false`: the master gives the plant its
inflow (step 3), where the Reservoir alone reads the same record from its own table.

A time-series row k describes the step [t_k, t_k+1): `time_s` is t_k+1, `level_m` and
`storage_m3` are the plant's state at its end, the flows are means over it.
"""

from __future__ import annotations

import csv
import datetime as dt
import json
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import defaults, interrupts, paths
from .cases import window_label
from .defaults import STRATEGIES, STRATEGY_CODES
from .inflow_generator import day_of_year_365
from .metrics import MetricSettings, run_metrics
from .slave import open_slave

#: The run of the record's own release, replayed by the master (no controller).
HISTORICAL = "historical"

DIAGNOSTICS = [
    ("solve_time_s", "solve_time"),
    ("refit_time_s", "refit_time"),
    ("sample_time_s", "sample_time"),
    ("solver_iterations", "solver_iterations"),
    ("plan_status", "plan_status"),
    ("scenarios_used", "scenarios_used"),
    ("inflow_next_mean_m3s", "inflow_next_mean"),
    ("inflow_next_p10_m3s", "inflow_next_p10"),
    ("inflow_next_p90_m3s", "inflow_next_p90"),
    ("predicted_min_level_m", "predicted_min_level"),
]
#: The plant's columns, every run's first.
PLANT_COLUMNS = ("time_s", "level_m", "storage_m3", "inflow_m3s", "release_m3s", "release_decision_m3s", "demand_m3s")
#: The ensemble size parameter: `ensemble_members` in the vocabulary, `members` in FMUs built
#: before it (the name is the one the FMU declares).
ENSEMBLE_SIZE_NAMES = ("ensemble_members", "members")
#: The modelIdentifier of the controller's FMI 2.0 variant with the ensemble inputs.
ENSEMBLE_VARIANT = paths.CONTROLLER_ENSEMBLE_FMU.stem


@dataclass
class LoopResult:
    strategy: str
    columns: dict[str, np.ndarray]
    wall_time_s: float
    log: list[str] = field(default_factory=list)
    #: h_D of the metrics: the `dry_level` start value of the controller FMU that ran the loop
    #: (the metric's h_D stays the case's even when a run overrides the parameter).
    dry_level_m: float | None = None
    #: Calendar time of FMI time 0 (the FMUs' start_date when the run set none).
    start: dt.datetime | None = None
    #: The plant's storage at FMI time 0 [m3].
    storage_start_m3: float | None = None
    #: The metrics' thresholds from the FMUs (flood level, environmental flow, ...).
    settings: MetricSettings | None = None

    @property
    def window(self) -> str:
        return window_label(self.start, len(self.columns["time_s"])) if self.start else ""

    def metrics(self) -> dict:
        return run_metrics(self.columns, self.wall_time_s, self.settings or MetricSettings(self.dry_level_m),
                           start=self.start, storage_start_m3=self.storage_start_m3)


def compute_metrics(columns: dict[str, np.ndarray], wall_time_s: float = float("nan"),
                    dry_level_m: float | None = None) -> dict:
    """The metrics of one run (`metrics.run_metrics`): the paper's (Table 2, and the cost J of
    eq. non-linear cost split into its dry and demand parts), dry hours by depth, deficit hours
    at thresholds, steps per plan status. h_D is `dry_level_m`, by default the controller FMU's
    `dry_level` (defaults.dry_level_m)."""
    dry_level = defaults.dry_level_m() if dry_level_m is None else dry_level_m
    return run_metrics(columns, wall_time_s, MetricSettings(dry_level))


def demand_table(controller_fmu: Path) -> np.ndarray:
    """The controller's daily demand table (resources/demand.txt: 365 values, day 1 to 365)."""
    with zipfile.ZipFile(controller_fmu) as archive:
        table = np.array(archive.read("resources/demand.txt").decode().split(), dtype=float)
    if table.shape != (365,) or not np.isfinite(table).all():
        raise ValueError(f"{controller_fmu}: resources/demand.txt holds {table.size} values, expected 365 finite ones")
    return table


def hourly_demand(controller_fmu: Path, start: dt.datetime, hours: int, step_s: float) -> np.ndarray:
    """The demand w of each step from `start`: the controller's table by the day of the year
    of the step's start (day_of_year_365, 29 February read as 28 February)."""
    table = demand_table(controller_fmu)
    return np.array([table[day_of_year_365((start + dt.timedelta(seconds=k * step_s)).date()) - 1]
                     for k in range(hours)])


def metric_settings(controller_fmu: Path, reservoir_fmu: Path) -> MetricSettings:
    """The metrics' thresholds as the FMUs declare them: h_D the controller's `dry_level`, the
    flood level, the environmental flow and the lake's area and h0 the Reservoir's."""
    lake = defaults.start_values(reservoir_fmu)
    return MetricSettings(dry_level_m=defaults.dry_level_m(controller_fmu), flood_level_m=lake["flood_level"],
                          environmental_flow_m3s=lake["environmental_flow"], area_m2=lake["area"], h0_m=lake["h0"])


def _start_parameters(start: dt.datetime | None) -> dict:
    return {} if start is None else {"start_date": start.isoformat(timespec="seconds")}


def _plant_parameters(level_start_m: float, start: dt.datetime | None, reservoir_parameters: dict | None) -> dict:
    """The plant's parameters: the inflow from the master's `inflow` input (the Reservoir's
    default is its own table), unless `reservoir_parameters` say otherwise (the replay's
    `from_table`)."""
    return {"level_start": level_start_m, "inflow_from_table": False, **_start_parameters(start),
            **(reservoir_parameters or {})}


def run_closed_loop(
    controller_fmu: Path,
    reservoir_fmu: Path,
    strategy: str,
    inflow_m3s: np.ndarray,
    hours: int,
    level_start_m: float | None = None,
    controller_parameters: dict | None = None,
    reservoir_parameters: dict | None = None,
    progress: bool = True,
    previous_inflow_m3s: float | None = None,
    run_name: str | None = None,
    order: str = "controller-first",
    ensemble=None,
    start: dt.datetime | None = None,
    release_schedule_m3s: np.ndarray | None = None,
    feed_true_future: bool = False,
    outputs: dict[str, str] | None = None,
) -> LoopResult:
    """Runs `hours` hourly steps. `inflow_m3s` is the true hourly inflow from FMI time 0, at
    least `hours` values (plus the horizon, for the oracle). The step is the controller's
    DefaultExperiment stepSize; `level_start_m` None keeps the Reservoir's `level_start`;
    `order` is "controller-first" or "parallel" (see the module documentation). `run_name`
    names the run (its result, its folder in `write_run`; default the strategy). `ensemble`
    (strategy ensemble only, required there) gives each step's members and weights through its
    `forecast(k)` (`ensemble.SyntheticEnsemble`); the ensemble size is set to its number of
    members. `start` sets both FMUs' start_date. Strategy `historical` runs the plant alone on
    `release_schedule_m3s` (hourly decisions). `feed_true_future` gives every strategy the true
    future on `forecast`; `outputs` adds controller outputs as columns (column: variable)."""
    if order not in ("controller-first", "parallel"):
        raise ValueError(f"unknown order {order!r}; choose controller-first or parallel")
    if strategy != HISTORICAL and strategy not in STRATEGY_CODES:
        raise ValueError(f"unknown strategy {strategy!r}; choose from {', '.join([*STRATEGIES, HISTORICAL])}")
    inflow_m3s = np.asarray(inflow_m3s, dtype=float)
    if hours < 1:
        raise ValueError(f"a run needs at least one step (got {hours})")
    if len(inflow_m3s) < hours:
        raise ValueError(f"the inflow series has {len(inflow_m3s)} hours, the run needs {hours}")
    step_s = defaults.default_experiment(controller_fmu).step_s
    if level_start_m is None:
        level_start_m = defaults.start_value(reservoir_fmu, "level_start")
    if strategy == "ensemble":
        controller_fmu = ensemble_controller(controller_fmu)
    settings = metric_settings(controller_fmu, reservoir_fmu)
    calendar = start or defaults.start_date(reservoir_fmu)
    name = run_name or strategy
    bar = {"desc": f"{name} {window_label(calendar, hours)}", "unit": "h", "disable": not progress}
    started = time.perf_counter()
    if strategy == HISTORICAL:
        if release_schedule_m3s is None:
            raise ValueError("the historical run needs the release schedule (cases.observed_release)")
        demand = hourly_demand(controller_fmu, calendar, hours, step_s)
        columns, storage_start, log = run_plant(reservoir_fmu, inflow_m3s, release_schedule_m3s, hours, level_start_m,
                                                step_s, start=start, reservoir_parameters=reservoir_parameters,
                                                demand_m3s=demand, bar=bar)
    else:
        columns, storage_start, log = _controlled(controller_fmu, reservoir_fmu, strategy, inflow_m3s, hours,
                                                  level_start_m, controller_parameters, reservoir_parameters,
                                                  previous_inflow_m3s, order, ensemble, start, feed_true_future,
                                                  outputs or {}, step_s, bar)
    return LoopResult(strategy=name, columns=columns, wall_time_s=time.perf_counter() - started, log=log,
                      dry_level_m=settings.dry_level_m, start=calendar, storage_start_m3=storage_start,
                      settings=settings)


def has_ensemble_inputs(controller_fmu: Path) -> bool:
    """Whether the controller FMU declares the ensemble inputs: FMI 3.0's `ensemble` array, or
    the FMI 2.0 scalars `ensemble[m,h]` (ScenarioMPCEnsemble.fmu; ScenarioMPC.fmu leaves them
    out)."""
    names = {v.name for v in defaults.model_description(controller_fmu).modelVariables}
    return "ensemble" in names or "ensemble[1,1]" in names


def ensemble_controller(controller_fmu: str | Path) -> Path:
    """The controller FMU strategy ensemble runs through: `controller_fmu` when it declares the
    ensemble inputs (FMI 3.0, or the FMI 2.0 variant), else, for the FMI 2.0 ScenarioMPC.fmu
    (which leaves them out so that importers that list or log every variable can use it), the
    variant ScenarioMPCEnsemble.fmu beside it, the same controller with them. MissingBuild
    when that is not there, ValueError when it is no FMI 2.0 FMU with the inputs."""
    controller_fmu = paths.require_fmu(controller_fmu)
    if has_ensemble_inputs(controller_fmu):
        return controller_fmu
    variant = controller_fmu.with_name(f"{ENSEMBLE_VARIANT}.fmu")
    if not variant.is_file():
        raise paths.MissingBuild(f"{controller_fmu} has no ensemble inputs (the FMI 2.0 ScenarioMPC leaves them "
                                 f"out); the ensemble strategy runs through {variant}, which does not exist: "
                                 f"run `make fmus` first")
    version = defaults.model_description(variant).fmiVersion
    if not version.startswith("2.") or not has_ensemble_inputs(variant):
        raise ValueError(f"{variant} is no FMI 2.0 controller with the ensemble inputs (FMI {version})")
    return variant


def _ensemble_size_name(ctrl) -> str:
    return next(n for n in ENSEMBLE_SIZE_NAMES if ctrl.has(n))


def _controlled(controller_fmu, reservoir_fmu, strategy, inflow_m3s, hours, level_start_m, controller_parameters,
                reservoir_parameters, previous_inflow_m3s, order, ensemble, start, feed_true_future, outputs, step_s,
                bar) -> tuple[dict[str, np.ndarray], float, list[str]]:
    """The loop of the module documentation with the controller."""
    parameters = {"strategy": STRATEGY_CODES[strategy], **_start_parameters(start), **(controller_parameters or {})}
    with deferred_interrupt() as check_interrupt, open_slave(controller_fmu, f"mpc-{strategy}") as ctrl, \
            open_slave(reservoir_fmu, "lake") as lake:
        if strategy == "ensemble":
            if ensemble is None:
                raise ValueError("the ensemble strategy needs an ensemble forecast (lario_cosim.ensemble)")
            parameters.setdefault(_ensemble_size_name(ctrl), len(ensemble.years))
        stop = hours * step_s
        for slave in (ctrl, lake):
            slave.setup_experiment(0.0, stop)
        lake.set(**_plant_parameters(level_start_m, start, reservoir_parameters))
        ctrl.set(**parameters)
        last_inflow = inflow_m3s[0] if previous_inflow_m3s is None else previous_inflow_m3s
        for slave in (ctrl, lake):
            slave.enter_initialization_mode()
        if order == "parallel":
            lake.set(inflow=last_inflow)
            ctrl.set(level=lake.get("level"), inflow=lake.get("inflow_mean"))
        for slave in (ctrl, lake):
            slave.exit_initialization_mode()
        storage_start = lake.get("storage")
        horizon = int(ctrl.get("horizon"))
        if strategy == "ensemble":
            members = int(ctrl.get(_ensemble_size_name(ctrl)))
        feed = strategy == "oracle" or feed_true_future
        rows: dict[str, list] = {name: [] for name in (*PLANT_COLUMNS, *[column for column, _ in DIAGNOSTICS],
                                                       *outputs)}
        for k in tqdm(range(hours), **bar):
            check_interrupt()
            t = k * step_s
            if order == "parallel":
                decision = ctrl.get("release_decision")
            ctrl.set(level=lake.get("level"), inflow=last_inflow)
            if feed:
                future = inflow_m3s[k : k + horizon]
                future = np.concatenate([future, np.full(horizon - len(future), future[-1])])
                ctrl.set_array("forecast", future)
            if strategy == "ensemble":
                paths, weights = ensemble.forecast(k)
                ctrl.set_matrix("ensemble", np.asarray(paths)[:members, :horizon])
                ctrl.set_array("ensemble_weights", np.asarray(weights)[:members])
            ctrl.do_step(t, step_s)
            if order == "controller-first":
                decision = ctrl.get("release_decision")
            lake.set(release_decision=decision, inflow=float(inflow_m3s[k]))
            lake.do_step(t, step_s)
            level, storage, release, inflow_mean = lake.get_reals(["level", "storage", "release", "inflow_mean"])
            last_inflow = inflow_mean
            for column, value in zip(PLANT_COLUMNS, (t + step_s, level, storage, inflow_mean, release, decision,
                                                     ctrl.get("demand_now"))):
                rows[column].append(value)
            for column, name in (*DIAGNOSTICS, *outputs.items()):
                rows[column].append(ctrl.get(name))
        for slave in (ctrl, lake):
            slave.terminate()
        log = [text for _, _, text in ctrl.log + lake.log]
    return {name: np.asarray(values, dtype=float) for name, values in rows.items()}, storage_start, log


def probe_controller(controller_fmu: Path, parameters: dict, start: dt.datetime | None = None) -> str | None:
    """Initialises the controller once with `parameters` (and `start` as its start_date): None
    when it accepts them, else why not, in the FMU's own words. A campaign asks before it
    starts tasks that would all fail the same way."""
    values = {**_start_parameters(start), **parameters}
    step_s = defaults.default_experiment(controller_fmu).step_s
    with open_slave(controller_fmu, "mpc-check") as ctrl:
        try:
            ctrl.initialize(0.0, step_s, **values)
            ctrl.terminate()
        except KeyError as error:
            return f"the controller FMU has no parameter {error}"
        except Exception as error:  # noqa: BLE001 - fmpy raises FMICallException; the log says why
            return f"the controller FMU rejects the parameters {values}: {ctrl.messages().strip() or error}"
    return None


def run_plant(reservoir_fmu: Path, inflow_m3s: np.ndarray, release_m3s: np.ndarray, hours: int, level_start_m: float,
              step_s: float, start: dt.datetime | None = None, reservoir_parameters: dict | None = None,
              demand_m3s: np.ndarray | None = None,
              bar: dict | None = None) -> tuple[dict[str, np.ndarray], float, list[str]]:
    """The plant alone on a decision schedule: step k gets `release_m3s[k]` as its decision and
    `inflow_m3s[k]` as its inflow. Returns the plant's columns (and `demand_m3s` when given),
    the storage at FMI time 0 and the log."""
    release_m3s = np.asarray(release_m3s, dtype=float)
    if len(release_m3s) < hours:
        raise ValueError(f"the release schedule has {len(release_m3s)} steps, the run needs {hours}")
    bad = np.flatnonzero(~np.isfinite(release_m3s[:hours]))
    if bad.size:
        raise ValueError(f"the release schedule is not finite at step {int(bad[0])}")
    bar = bar or {"disable": True}
    with deferred_interrupt() as check_interrupt, open_slave(reservoir_fmu, "lake") as lake:
        lake.setup_experiment(0.0, hours * step_s)
        lake.set(**_plant_parameters(level_start_m, start, reservoir_parameters))
        lake.enter_initialization_mode()
        lake.exit_initialization_mode()
        storage_start = lake.get("storage")
        rows: dict[str, list] = {name: [] for name in PLANT_COLUMNS}
        for k in tqdm(range(hours), **bar):
            check_interrupt()
            t = k * step_s
            lake.set(release_decision=float(release_m3s[k]), inflow=float(inflow_m3s[k]))
            lake.do_step(t, step_s)
            level, storage, release, inflow_mean = lake.get_reals(["level", "storage", "release", "inflow_mean"])
            demand = float(demand_m3s[k]) if demand_m3s is not None else float("nan")
            for column, value in zip(PLANT_COLUMNS, (t + step_s, level, storage, inflow_mean, release,
                                                     float(release_m3s[k]), demand)):
                rows[column].append(value)
        lake.terminate()
        log = [text for _, _, text in lake.log]
    columns = {name: np.asarray(values, dtype=float) for name, values in rows.items()}
    if demand_m3s is None:
        del columns["demand_m3s"]
    return columns, storage_start, log


def deferred_interrupt():
    """SIGINT or SIGTERM during the loop raises `interrupts.Interrupted` (a KeyboardInterrupt)
    between two steps, through the `check` this yields (`interrupts.deferred`). Without it, the
    signal can land while Python runs the FMU's log callback, which C calls during a doStep:
    ctypes reports the exception there and drops it, and the run goes on. Outside the main
    thread, or when the signals have other handlers, nothing changes."""
    return interrupts.deferred()


def write_series(columns: dict[str, np.ndarray], path: Path) -> None:
    """A time series as CSV: a header of column names, every value as Python's repr of the float."""
    names = list(columns)
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(names)
        for i in range(len(columns[names[0]])):
            writer.writerow([repr(float(columns[n][i])) for n in names])


def write_run(result: LoopResult, directory: Path) -> dict:
    """Writes DIR/<strategy>/timeseries.csv and metrics.json; returns the metrics."""
    out = directory / result.strategy
    out.mkdir(parents=True, exist_ok=True)
    write_series(result.columns, out / "timeseries.csv")
    metrics = result.metrics()
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")
    return metrics
