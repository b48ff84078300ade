"""`lario-cosim simulate`: the paper's case (the FMUs' default experiment, 2160 hourly steps from
their start date, 2000-01-01) or any window of the record (`--start`, `--days`/`--hours`), every
strategy and the historical release, with a report. Without `--start` the run is the paper's
case exactly as before: no start date or level is set on the FMUs."""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

import numpy as np

from . import defaults, lake_data, paths, report, seeds
from .cases import bundled_inflow, hourly_inflow  # noqa: F401 - their home is cases; kept importable here
from .cases import Case, observed_release, paper_case, record_window, window_label
from .closed_loop import HISTORICAL, LoopResult, run_closed_loop, write_run
from .defaults import SCENARIO_MODELS, STRATEGY_CODES


def write_report(results: dict[str, LoopResult], metrics: dict[str, dict], out: Path, origin: str, notes: list[str],
                 case: dict, spreads: dict[str, dict] | None = None) -> Path:
    """DIR/report.md and its figures (`report.write_case_report`). `case` holds the run's
    settings from the FMUs (`case_settings`)."""
    return report.write_case_report({s: r.columns for s, r in results.items()}, metrics, out, origin, notes, case, spreads)


def case_settings(controller_fmu: Path, reservoir_fmu: Path, controller_parameters: dict | None = None) -> dict:
    """What the report states about the run, from the FMUs' modelDescription.xml (and the
    controller parameters the run overrides)."""
    controller = {**defaults.start_values(controller_fmu), **(controller_parameters or {})}
    return {
        "start": defaults.start_date(reservoir_fmu),
        "step_s": defaults.default_experiment(controller_fmu).step_s,
        "level_start_m": defaults.start_value(reservoir_fmu, "level_start"),
        "dry_level_m": defaults.dry_level_m(controller_fmu),
        "release_min_m3s": float(controller["release_min"]),
        "release_max_m3s": float(controller["release_max"]),
        "horizon": int(controller["horizon"]),
        # For the report's list of choices (report.choices).
        "controller": controller,
        "declared": defaults.start_values(controller_fmu),
        "reservoir": defaults.start_values(reservoir_fmu),
        "paper_hours": defaults.default_experiment(controller_fmu).steps,
        "demand_table_m3s": report.bundled_table(controller_fmu, "demand.txt"),
        "data_origin": report.bundled_origin(controller_fmu),
    }


def window_case(start: dt.date | None, hours: int, horizon: int, reservoir_fmu: Path) -> tuple[Case, str, list[str]]:
    """The case of a run: the paper's (`start` None: the Reservoir's start date, its bundled
    table, its `level_start`) or the record's window from `start` with the level observed that
    day; without the data folder, the bundled table from `start` and the Reservoir's
    `level_start`. Returns the case, the data origin and notes for the report."""
    if start is None:
        case = paper_case(reservoir_fmu, hours, horizon)
        return case, "synthetic" if case.origin == "synthetic" else "observed", []
    if lake_data.data_available():
        return record_window(start, hours, horizon), "observed", [
            f"Window from {start}: the record's daily inflow from that day, the level observed on it "
            "(the Reservoir's level_start), both FMUs' start_date set to it."]
    first = dt.datetime.combine(start, dt.time())
    inflow, previous, origin = hourly_inflow(reservoir_fmu, first, hours + horizon)
    return (Case(f"window-{start}", origin, inflow, previous, None, first, hours), origin,
            [f"No data folder: the inflow is the Reservoir FMU's bundled table ({origin}) from {start}, from the "
             "Reservoir's level_start (no observed level to start from)."])


def simulate(
    strategies: list[str],
    hours: int | None,
    out: Path,
    controller_fmu: Path = paths.CONTROLLER_FMU,
    reservoir_fmu: Path = paths.RESERVOIR_FMU,
    controller_parameters: dict | None = None,
    progress: bool = True,
    notes: list[str] | None = None,
    seed_count: int = 1,
    scenario_models: list[str] | None = None,
    ensemble_weighting: str = "equal",
    ensemble_members: int | None = None,
    start: dt.date | None = None,
) -> dict[str, dict]:
    """Runs each strategy for `hours` steps (None: the controller's DefaultExperiment, the
    paper's 2160) from the Reservoir's start_date, or from `start` (`window_case`), the
    strategies that use a scenario model once per model of `scenario_models` (None: both), and
    writes DIR/<run>/, DIR/report.md. `historical` is the record's release replayed by the
    master. With `seed_count` > 1 the runs that sample also run with the next seed_count - 1
    seeds (`seeds`), and their metrics gain `seed_spread`. The ensemble strategy plans on the
    synthetic ensemble of `ensemble.synthetic_ensemble` (`ensemble_members` members, None: all
    50) with `ensemble_weighting`."""
    unknown = [s for s in strategies if s not in STRATEGY_CODES and s != HISTORICAL]
    if unknown:
        raise ValueError(f"unknown strategies {unknown}; choose from {[*STRATEGY_CODES, HISTORICAL]}")
    models = list(SCENARIO_MODELS) if scenario_models is None else scenario_models
    unknown = [m for m in models if m not in SCENARIO_MODELS]
    if unknown or not models:
        raise ValueError(f"unknown scenario models {unknown}; choose from {SCENARIO_MODELS}")
    seed_values = seeds.seed_list(int((controller_parameters or {}).get("seed", defaults.start_value(controller_fmu, "seed"))),
                                  seed_count)
    if hours is None:
        hours = defaults.default_experiment(controller_fmu).steps
    case = case_settings(controller_fmu, reservoir_fmu, controller_parameters)
    window, origin, window_notes = window_case(start, hours, case["horizon"], reservoir_fmu)
    calendar = window.start or case["start"]
    if window.level_start_m is not None:
        case["level_start_m"] = window.level_start_m
    case.update(start=calendar, window=window_label(calendar, hours), paper=start is None)
    release = None
    if HISTORICAL in strategies:
        if not lake_data.data_available():
            raise ValueError(f"the historical run replays the record's release: no Lake Como record at "
                             f"{paths.data_dir()} (set LARIO_DATA)")
        release = observed_release(calendar, hours)
    members = None
    if "ensemble" in strategies:
        from .ensemble import synthetic_ensemble

        members = synthetic_ensemble(calendar, hours, case["horizon"], weighting=ensemble_weighting,
                                     **({} if ensemble_members is None else {"members": ensemble_members}))
        print(f"ensemble: {len(members.years)} members, the years {members.years[0]}-{members.years[-1]} "
              f"rescaled to the current flow, {ensemble_weighting} weights (docs/ensemble.md)")
    out.mkdir(parents=True, exist_ok=True)
    results, metrics = {}, {}

    def run(name: str, parameters: dict, progress: bool) -> LoopResult:
        strategy, parameters = (HISTORICAL, {}) if name == HISTORICAL else defaults.run_parameters(name, parameters)
        return run_closed_loop(controller_fmu, reservoir_fmu, strategy, window.inflow_m3s, hours,
                               level_start_m=window.level_start_m, controller_parameters=parameters,
                               progress=progress, previous_inflow_m3s=window.previous_inflow_m3s, run_name=name,
                               ensemble=members if strategy == "ensemble" else None, start=window.start,
                               release_schedule_m3s=release)

    for name in defaults.runs(strategies, models):
        result = run(name, controller_parameters or {}, progress)
        results[name] = result
        metrics[name] = write_run(result, out)
        metrics[name]["mean_inflow_m3s"] = float(np.mean(result.columns["inflow_m3s"]))
        metrics[name]["window"] = case["window"]
        m = metrics[name]
        print(f"{name} ({case['window']}): min level {m['min_level_m']:.3f} m, dry hours {m['dry_hours']}, "
              f"deficit hours {m['deficit_hours']}, J {m['cumulative_cost']:.1f}, "
              f"solve {m['solve_time_total_s']:.1f} s, wall {m['wall_time_s']:.1f} s")

    def another_seed(name: str, seed: int, directory: Path) -> dict:
        result = run(name, {**(controller_parameters or {}), "seed": seed}, progress)
        m = write_run(result, directory)
        print(f"{name}, seed {seed}: dry hours {m['dry_hours']}, J {m['cumulative_cost']:.1f}")
        return m

    spreads = seeds.run_seed_spreads(list(results), seed_values, metrics, out, another_seed)
    for strategy, spread in spreads.items():
        metrics[strategy]["seed_spread"] = spread
    report_md = write_report(results, metrics, out, origin, [*window_notes, *(notes or [])], case, spreads)
    (out / "metrics.json").write_text(json.dumps({s: {k: v for k, v in m.items() if k != "cumulative_cost_series"} for s, m in metrics.items()}, indent=1) + "\n")
    print(f"wrote {report_md}")
    return metrics
