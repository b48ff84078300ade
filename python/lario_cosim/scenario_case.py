"""The paper's case: the FMUs' default experiment (2160 hourly steps) from their start date
(2000-01-01), every strategy, with a report."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import defaults, paths, report, seeds
from .cases import bundled_inflow, hourly_inflow  # noqa: F401 - their home is cases; kept importable here
from .closed_loop import LoopResult, run_closed_loop, write_run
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
) -> dict[str, dict]:
    """Runs each strategy for `hours` steps (None: the controller's DefaultExperiment, the
    paper's 2160) from the Reservoir's start_date, the strategies that use a scenario model once
    per model of `scenario_models` (None: both), and writes DIR/<run>/, DIR/report.md.
    With `seed_count` > 1 the runs that sample also run with the next seed_count - 1
    seeds (`seeds`), and their metrics gain `seed_spread`. The ensemble strategy plans on the
    synthetic ensemble of `ensemble.synthetic_ensemble` (`ensemble_members` members, None: all
    50) with `ensemble_weighting`."""
    unknown = [s for s in strategies if s not in STRATEGY_CODES]
    if unknown:
        raise ValueError(f"unknown strategies {unknown}; choose from {list(STRATEGY_CODES)}")
    models = list(SCENARIO_MODELS) if scenario_models is None else scenario_models
    unknown = [m for m in models if m not in SCENARIO_MODELS]
    if unknown or not models:
        raise ValueError(f"unknown scenario models {unknown}; choose from {SCENARIO_MODELS}")
    seed_values = seeds.seed_list(int((controller_parameters or {}).get("seed", defaults.start_value(controller_fmu, "seed"))),
                                  seed_count)
    if hours is None:
        hours = defaults.default_experiment(controller_fmu).steps
    case = case_settings(controller_fmu, reservoir_fmu, controller_parameters)
    inflow, previous, origin = hourly_inflow(reservoir_fmu, case["start"], hours + case["horizon"])
    members = None
    if "ensemble" in strategies:
        from .ensemble import synthetic_ensemble

        members = synthetic_ensemble(case["start"], hours, case["horizon"], weighting=ensemble_weighting,
                                     **({} if ensemble_members is None else {"members": ensemble_members}))
        print(f"ensemble: {len(members.years)} members, the years {members.years[0]}-{members.years[-1]} "
              f"rescaled to the current flow, {ensemble_weighting} weights (docs/ensemble.md)")
    out.mkdir(parents=True, exist_ok=True)
    results, metrics = {}, {}
    for name in defaults.runs(strategies, models):
        strategy, parameters = defaults.run_parameters(name, controller_parameters)
        result = run_closed_loop(controller_fmu, reservoir_fmu, strategy, inflow, hours,
                                 controller_parameters=parameters, progress=progress,
                                 previous_inflow_m3s=previous, run_name=name,
                                 ensemble=members if strategy == "ensemble" else None)
        results[name] = result
        metrics[name] = write_run(result, out)
        metrics[name]["mean_inflow_m3s"] = float(np.mean(result.columns["inflow_m3s"]))
        m = metrics[name]
        print(f"{name}: min level {m['min_level_m']:.3f} m, dry hours {m['dry_hours']}, "
              f"deficit hours {m['deficit_hours']}, J {m['cumulative_cost']:.1f}, "
              f"solve {m['solve_time_total_s']:.1f} s, wall {m['wall_time_s']:.1f} s")

    def another_seed(name: str, seed: int, directory: Path) -> dict:
        strategy, parameters = defaults.run_parameters(name, controller_parameters)
        result = run_closed_loop(controller_fmu, reservoir_fmu, strategy, inflow, hours,
                                 controller_parameters={**parameters, "seed": seed},
                                 progress=progress, previous_inflow_m3s=previous, run_name=name)
        m = write_run(result, directory)
        print(f"{name}, seed {seed}: dry hours {m['dry_hours']}, J {m['cumulative_cost']:.1f}")
        return m

    spreads = seeds.run_seed_spreads(list(results), seed_values, metrics, out, another_seed)
    for strategy, spread in spreads.items():
        metrics[strategy]["seed_spread"] = spread
    report_md = write_report(results, metrics, out, origin, notes or [], case, spreads)
    (out / "metrics.json").write_text(json.dumps({s: {k: v for k, v in m.items() if k != "cumulative_cost_series"} for s, m in metrics.items()}, indent=1) + "\n")
    print(f"wrote {report_md}")
    return metrics
