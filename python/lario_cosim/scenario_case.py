"""The paper's case: the FMUs' default experiment (2160 hourly steps) from their start date
(2000-01-01), every strategy, with a report."""

from __future__ import annotations

import datetime as dt
import json
import zipfile
from pathlib import Path

import numpy as np

from . import defaults, paths
from .closed_loop import LoopResult, compute_metrics, run_closed_loop, write_run
from .defaults import PAPER_TABLE2, SCENARIO_MODELS, STRATEGIES


def bundled_inflow(reservoir_fmu: Path) -> tuple[list[dt.datetime], np.ndarray, str]:
    """The daily inflow table bundled in the Reservoir FMU and what it is (observed/synthetic)."""
    with zipfile.ZipFile(reservoir_fmu) as archive:
        lines = archive.read("resources/inflow.csv").decode().splitlines()[1:]
        note = archive.read("resources/DATA_SOURCE.txt").decode()
    origin = "synthetic" if "origin: synthetic" in note else "observed"
    days = [dt.datetime.fromisoformat(line.split(",")[0]) for line in lines]
    return days, np.array([float(line.split(",")[1]) for line in lines]), origin


def hourly_inflow(reservoir_fmu: Path, start: dt.datetime, hours: int) -> tuple[np.ndarray, float, str]:
    """Hourly true inflow from `start` (daily values held for each hour), the inflow of the hour
    before `start`, and the data origin."""
    days, values, origin = bundled_inflow(reservoir_fmu)
    by_day = dict(zip((d.date() for d in days), values))
    series = []
    for h in range(-1, hours):
        day = (start + dt.timedelta(hours=h)).date()
        if day not in by_day:
            raise ValueError(f"the bundled inflow table has no value for {day}")
        series.append(by_day[day])
    return np.array(series[1:]), float(series[0]), origin


def plot_runs(results: dict[str, LoopResult], out: Path, origin: str, case: dict) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"scenario": "tab:blue", "deterministic-climatology": "tab:red",
              "deterministic-forecast": "tab:orange", "oracle": "tab:green"}
    # The paper's hourly Prophet dashed, the daily model solid, in the strategy's colour.
    styles = {model: style for model, style in zip(SCENARIO_MODELS, ("-", "--"))}
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    step_s, start = case["step_s"], case["start"]
    for name, result in results.items():
        strategy, model = defaults.parse_run(name)
        look = {"color": colors.get(strategy), "ls": styles.get(model, "-")}
        hours = result.columns["time_s"] / step_s
        top.plot(hours, result.columns["level_m"], label=name, lw=1.2, **look)
        bottom.plot(hours, result.columns["release_m3s"], label=name, lw=0.9, **look)
    any_result = next(iter(results.values()))
    bottom.plot(any_result.columns["time_s"] / step_s, any_result.columns["demand_m3s"], "k:", lw=1, label="demand w")
    top.axhline(case["dry_level_m"], color="k", lw=0.8, ls="--", label=f"dry level h_D = {case['dry_level_m']:g} m")
    top.set_ylabel("level [m]")
    bottom.set_ylabel("release [m3/s]")
    bottom.set_xlabel(f"hour from {start:%Y-%m-%d}")
    top.set_title(f"Lake Como, Jan-Mar 2000 ({origin} inflow): level and release (paper Fig. 3)")
    top.legend(fontsize=8)
    bottom.legend(fontsize=8)
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    level_png = out / "level_release.png"
    fig.savefig(level_png, dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(10, 4))
    for name, result in results.items():
        strategy, model = defaults.parse_run(name)
        series = compute_metrics(result.columns, dry_level_m=result.dry_level_m)["cumulative_cost_series"]
        ax.plot(result.columns["time_s"] / step_s, series, label=name, color=colors.get(strategy),
                ls=styles.get(model, "-"))
    ax.set_xlabel(f"hour from {start:%Y-%m-%d}")
    ax.set_ylabel("cumulative J")
    ax.set_title("Cumulative cost J = c_d C_dry + C_dmd (paper Fig. 4)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    cost_png = out / "cumulative_cost.png"
    fig.savefig(cost_png, dpi=110)
    plt.close(fig)
    return [level_png, cost_png]


def write_report(results: dict[str, LoopResult], metrics: dict[str, dict], out: Path, origin: str, notes: list[str],
                 case: dict) -> Path:
    """DIR/report.md and its two plots. `case` holds the run's settings from the FMUs
    (`case_settings`): start, step_s, level_start_m, dry_level_m, release_min_m3s, release_max_m3s."""
    pngs = plot_runs(results, out, origin, case)
    lines = [
        "# lario closed loop: the paper's case",
        "",
        f"- Inflow: **{origin}** ({'the Lake Como record, 2000' if origin == 'observed' else 'no data folder: the synthetic Lake-Como-like default'}), daily values held for each hour.",
        f"- {next(iter(metrics.values()))['hours']} hourly steps from {case['start']:%Y-%m-%d}, start level {case['level_start_m']:g} m.",
        "- Runs: the strategies that use a scenario model (scenario, deterministic-forecast) run once per model, "
        "`strategy@model`: prophet-daily-ar (Prophet on the daily log means with AR errors, held hourly; the "
        "controller's default) and prophet-hourly (the paper's Prophet on the hourly series, clipped at 0).",
        *[f"- {note}" for note in notes],
        "",
        "| metric | " + " | ".join(metrics) + " |",
        "|---|" + "---|" * len(metrics),
    ]
    rows = [
        ("minimum level [m]", "min_level_m", "{:.3f}"),
        (f"dry hours (h < {case['dry_level_m']:g} m)", "dry_hours", "{}"),
        ("demand deficit peak [m3/s]", "deficit_peak_m3s", "{:.1f}"),
        ("demand deficit hours", "deficit_hours", "{}"),
        ("cumulative cost J", "cumulative_cost", "{:.1f}"),
        ("solve time total [s]", "solve_time_total_s", "{:.2f}"),
        ("solve time per step [ms]", "solve_time_per_step_s", None),
        ("fallback steps", "fallback_steps", "{}"),
        ("wall time [s]", "wall_time_s", "{:.1f}"),
    ]
    for label, key, fmt in rows:
        cells = []
        for name in metrics:
            value = metrics[name][key]
            cells.append(f"{1e3 * value:.2f}" if fmt is None else fmt.format(value))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "The paper's Table 2, for comparison (its scenario strategy is lario's scenario@prophet-hourly, its "
        "deterministic strategy the climatology one; it writes the deficit peak as u - w, a negative number):",
        "",
        "| metric | " + " | ".join(PAPER_TABLE2) + " |",
        "|---|" + "---|" * len(PAPER_TABLE2),
    ]
    for label, key in [("minimum level [m]", "min_level_m"), ("dry hours", "dry_hours"),
                       ("demand deficit peak [m3/s]", "deficit_peak_m3s"), ("demand deficit hours", "deficit_hours")]:
        lines.append(f"| {label} | " + " | ".join(str(PAPER_TABLE2[s][key]) for s in PAPER_TABLE2) + " |")
    lines += [
        "",
        "Where the setup may differ from the paper's: the paper does not state the dry level h_D, the "
        f"release bounds or the demand series. lario uses h_D = {case['dry_level_m']:g} m (Polimi simulator), release "
        f"bounds {case['release_min_m3s']:g}..{case['release_max_m3s']:g} m3/s (Polimi EMODPS settings) and the Polimi downstream demand "
        "`comoDemand.txt` (mean 140 m3/s); the plant applies the Polimi minimum/maximum release "
        "curves to the decision. See ../shared/docs/lake-como-model.md.",
        "",
        *[f"![{p.stem}]({p.name})" for p in pngs],
        "",
    ]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return report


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
    scenario_models: list[str] | None = None,
) -> dict[str, dict]:
    """Runs each strategy for `hours` steps (None: the controller's DefaultExperiment, the
    paper's 2160) from the Reservoir's start_date, the strategies that use a scenario model once
    per model of `scenario_models` (None: both), and writes DIR/<run>/, DIR/report.md."""
    unknown = [s for s in strategies if s not in STRATEGIES]
    if unknown:
        raise ValueError(f"unknown strategies {unknown}; choose from {STRATEGIES}")
    models = list(SCENARIO_MODELS) if scenario_models is None else scenario_models
    unknown = [m for m in models if m not in SCENARIO_MODELS]
    if unknown or not models:
        raise ValueError(f"unknown scenario models {unknown}; choose from {SCENARIO_MODELS}")
    if hours is None:
        hours = defaults.default_experiment(controller_fmu).steps
    case = case_settings(controller_fmu, reservoir_fmu, controller_parameters)
    inflow, previous, origin = hourly_inflow(reservoir_fmu, case["start"], hours + case["horizon"])
    out.mkdir(parents=True, exist_ok=True)
    results, metrics = {}, {}
    for name in defaults.runs(strategies, models):
        strategy, parameters = defaults.run_parameters(name, controller_parameters)
        result = run_closed_loop(controller_fmu, reservoir_fmu, strategy, inflow, hours,
                                 controller_parameters=parameters, progress=progress,
                                 previous_inflow_m3s=previous, run_name=name)
        results[name] = result
        metrics[name] = write_run(result, out)
        metrics[name]["mean_inflow_m3s"] = float(np.mean(result.columns["inflow_m3s"]))
        m = metrics[name]
        print(f"{name}: min level {m['min_level_m']:.3f} m, dry hours {m['dry_hours']}, "
              f"deficit hours {m['deficit_hours']}, J {m['cumulative_cost']:.1f}, "
              f"solve {m['solve_time_total_s']:.1f} s, wall {m['wall_time_s']:.1f} s")
    report = write_report(results, metrics, out, origin, notes or [], case)
    (out / "metrics.json").write_text(json.dumps({s: {k: v for k, v in m.items() if k != "cumulative_cost_series"} for s, m in metrics.items()}, indent=1) + "\n")
    print(f"wrote {report}")
    return metrics
