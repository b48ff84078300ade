"""The closed loop: the ScenarioMPC controller FMU drives the Reservoir FMU, hour by hour.

Master algorithm (one communication step of the controller's DefaultExperiment stepSize, 3600 s,
k = 0 .. hours-1):
1. the controller's inputs get the plant's measurements at t_k: `level` h(t_k) and `inflow`,
   the mean inflow of the step that just ended (the controller appends it to its expanding
   history); for the oracle (`strategy` external) `forecast[1..H]` gets the true inflow of
   [t_k, t_k + H h); for the ensemble strategy `ensemble[1..M,1..H]` and
   `ensemble_weights[1..M]` get the ensemble issued at t_k (`ensemble.SyntheticEnsemble`);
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

A time-series row k describes the step [t_k, t_k+1): `time_s` is t_k+1, `level_m` and
`storage_m3` are the plant's state at its end, the flows are means over it.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import defaults, interrupts
from .defaults import STRATEGIES, STRATEGY_CODES
from .fmu import open_slave
from .metrics import run_metrics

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


@dataclass
class LoopResult:
    strategy: str
    columns: dict[str, np.ndarray]
    wall_time_s: float
    log: list[str] = field(default_factory=list)
    #: h_D of the metrics: the `dry_level` start value of the controller FMU that ran the loop
    #: (the metric's h_D stays the case's even when a run overrides the parameter).
    dry_level_m: float | None = None

    def metrics(self) -> dict:
        return compute_metrics(self.columns, self.wall_time_s, dry_level_m=self.dry_level_m)


def compute_metrics(columns: dict[str, np.ndarray], wall_time_s: float = float("nan"),
                    dry_level_m: float | None = None) -> dict:
    """The metrics of one run (`metrics.run_metrics`): the paper's (Table 2, and the cost J of
    eq. non-linear cost split into its dry and demand parts), dry hours by depth, deficit hours
    at thresholds, steps per plan status. h_D is `dry_level_m`, by default the controller FMU's
    `dry_level` (defaults.dry_level_m)."""
    dry_level = defaults.dry_level_m() if dry_level_m is None else dry_level_m
    return run_metrics(columns, wall_time_s, dry_level)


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
) -> LoopResult:
    """Runs `hours` hourly steps. `inflow_m3s` is the true hourly inflow from FMI time 0, at
    least `hours` values (plus the horizon, for the oracle). The step is the controller's
    DefaultExperiment stepSize; `level_start_m` None keeps the Reservoir's `level_start`;
    `order` is "controller-first" or "parallel" (see the module documentation). `run_name`
    names the run (its result, its folder in `write_run`; default the strategy). `ensemble`
    (strategy ensemble only, required there) gives each step's members and weights through its
    `forecast(k)` (`ensemble.SyntheticEnsemble`); `members` is set to its number of members."""
    if order not in ("controller-first", "parallel"):
        raise ValueError(f"unknown order {order!r}; choose controller-first or parallel")
    if strategy not in STRATEGY_CODES:
        raise ValueError(f"unknown strategy {strategy!r}; choose from {', '.join(STRATEGIES)}")
    inflow_m3s = np.asarray(inflow_m3s, dtype=float)
    if len(inflow_m3s) < hours:
        raise ValueError(f"the inflow series has {len(inflow_m3s)} hours, the run needs {hours}")
    parameters = {"strategy": STRATEGY_CODES[strategy], **(controller_parameters or {})}
    if strategy == "ensemble":
        if ensemble is None:
            raise ValueError("the ensemble strategy needs an ensemble forecast (lario_cosim.ensemble)")
        parameters.setdefault("members", len(ensemble.years))
    step_s = defaults.default_experiment(controller_fmu).step_s
    if level_start_m is None:
        level_start_m = defaults.start_value(reservoir_fmu, "level_start")
    dry_level_m = defaults.dry_level_m(controller_fmu)
    started = time.perf_counter()
    with deferred_interrupt() as check_interrupt, open_slave(controller_fmu, f"mpc-{strategy}") as ctrl, \
            open_slave(reservoir_fmu, "lake") as lake:
        stop = hours * step_s
        for slave in (ctrl, lake):
            slave.setup_experiment(0.0, stop)
        lake.set(level_start=level_start_m, **(reservoir_parameters or {}))
        ctrl.set(**parameters)
        last_inflow = inflow_m3s[0] if previous_inflow_m3s is None else previous_inflow_m3s
        for slave in (ctrl, lake):
            slave.enter_initialization_mode()
        if order == "parallel":
            lake.set(inflow=last_inflow)
            ctrl.set(level=lake.get("level"), inflow=lake.get("inflow_mean"))
        for slave in (ctrl, lake):
            slave.exit_initialization_mode()
        horizon = int(ctrl.get("horizon"))
        if strategy == "ensemble":
            members = int(ctrl.get("members"))
        rows: dict[str, list] = {name: [] for name in (
            "time_s", "level_m", "storage_m3", "inflow_m3s", "release_m3s", "release_decision_m3s", "demand_m3s",
            *[column for column, _ in DIAGNOSTICS])}
        for k in tqdm(range(hours), desc=run_name or strategy, unit="h", disable=not progress):
            check_interrupt()
            t = k * step_s
            if order == "parallel":
                decision = ctrl.get("release_decision")
            ctrl.set(level=lake.get("level"), inflow=last_inflow)
            if strategy == "oracle":
                future = inflow_m3s[k : k + horizon]
                future = np.concatenate([future, np.full(horizon - len(future), future[-1])])
                ctrl.set_array("forecast", future)
            elif strategy == "ensemble":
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
            rows["time_s"].append(t + step_s)
            rows["level_m"].append(level)
            rows["storage_m3"].append(storage)
            rows["inflow_m3s"].append(inflow_mean)
            rows["release_m3s"].append(release)
            rows["release_decision_m3s"].append(decision)
            rows["demand_m3s"].append(ctrl.get("demand_now"))
            for column, name in DIAGNOSTICS:
                rows[column].append(ctrl.get(name))
        for slave in (ctrl, lake):
            slave.terminate()
        log = [text for _, _, text in ctrl.log + lake.log]
    columns = {name: np.asarray(values, dtype=float) for name, values in rows.items()}
    return LoopResult(strategy=run_name or strategy, columns=columns, wall_time_s=time.perf_counter() - started, log=log,
                      dry_level_m=dry_level_m)


def deferred_interrupt():
    """SIGINT or SIGTERM during the loop raises `interrupts.Interrupted` (a KeyboardInterrupt)
    between two steps, through the `check` this yields (`interrupts.deferred`). Without it, the
    signal can land while Python runs the FMU's log callback, which C calls during a doStep:
    ctypes reports the exception there and drops it, and the run goes on. Outside the main
    thread, or when the signals have other handlers, nothing changes."""
    return interrupts.deferred()


def write_run(result: LoopResult, directory: Path) -> dict:
    """Writes DIR/<strategy>/timeseries.csv and metrics.json; returns the metrics."""
    out = directory / result.strategy
    out.mkdir(parents=True, exist_ok=True)
    names = list(result.columns)
    with open(out / "timeseries.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(names)
        for i in range(len(result.columns["time_s"])):
            writer.writerow([repr(float(result.columns[n][i])) for n in names])
    metrics = result.metrics()
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")
    return metrics
