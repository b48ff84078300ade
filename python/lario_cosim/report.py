"""The report of the paper's case (`lario-cosim simulate`): DIR/report.md and its figures.

What it says, and why each part is there:

- the metrics of every strategy (`metrics`): dry hours by depth and the deepest excursion,
  deficit hours at thresholds and the peak with its sign, the cost J with its dry and demand
  parts, steps per plan status; so that "4 dry hours" can be read as "4 hours less than 1 mm
  below the dry level" and a cost difference can be told to come from the lake or the demand;
- with `--seeds N`, the spread (min, median, max) over N sampler seeds of the strategies that
  sample (`metrics.SEEDED_STRATEGIES`): one seed is one draw, not a result;
- every choice of the run that the paper does not state or that differs from it, next to what
  the paper says (`choices`), read from the FMUs and the run, never re-typed;
- the paper's Table 2 beside lario's, and where it cannot be matched and why (`table2_findings`),
  each statement computed from the run (e.g. the largest deficit the run's demand allows);
- figures: level and release (paper Fig. 3), the level zoomed on the band where the strategies
  differ (`metrics.differing_band`), the cumulative cost (paper Fig. 4).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from . import metrics as run_metrics
from .defaults import DRY_COST_WEIGHT, PAPER_TABLE2, PLAN_STATUS

#: Line colour per strategy; the scenario model of a run `strategy@model` sets the line style
#: (the paper's prophet-hourly dashed).
COLORS = {"scenario": "tab:blue", "deterministic-climatology": "tab:red",
          "deterministic-forecast": "tab:orange", "oracle": "tab:green", "ensemble": "tab:purple"}

#: Rows of the metrics table: label, key (of `metrics.run_metrics`), format (None: seconds shown in ms).
METRIC_ROWS = [
    ("minimum level [m]", "min_level_m", "{:.3f}"),
    ("dry hours, h < h_D", "dry_hours", "{}"),
    ("dry hours, h < h_D - 1 mm", "dry_hours_over_1mm", "{}"),
    ("dry hours, h < h_D - 1 cm", "dry_hours_over_1cm", "{}"),
    ("deepest excursion below h_D [mm]", "deepest_dry_excursion_m", "mm"),
    ("deficit hours, w - r > 1e-6 m3/s", "deficit_hours", "{}"),
    ("deficit hours, w - r > 1 m3/s", "deficit_hours_over_1m3s", "{}"),
    ("deficit hours, w - r > 5 m3/s", "deficit_hours_over_5m3s", "{}"),
    ("deficit peak max(w - r) [m3/s]", "deficit_peak_m3s", "{:.1f}"),
    ("cumulative cost J", "cumulative_cost", "{:.1f}"),
    ("  dry part c_d sum C_dry", "dry_cost", "{:.1f}"),
    ("  demand part sum C_dmd", "demand_cost", "{:.1f}"),
    ("J with the terminal storage value", "cumulative_cost_terminal", "{:.1f}"),
    ("flood days (end-of-day level > h_F)", "flood_days", "{}"),
    ("flood hours, h > h_F", "flood_hours", "{}"),
    ("flood depth-sum [m h]", "flood_depth_sum_m_h", "{:.3f}"),
    ("maximum level [m]", "max_level_m", "{:.3f}"),
    ("daily squared deficit (Polimi)", "squared_deficit", "{:.1f}"),
    ("  with the terminal storage value", "squared_deficit_terminal", "{:.1f}"),
    ("dry depth-sum [m h]", "dry_depth_sum_m_h", "{:.4f}"),
    ("final storage [hm3]", "final_storage_m3", "hm3"),
    ("storage change from the start [hm3]", "storage_change_m3", "hm3"),
    *[(f"{name} steps", f"status:{name}", "{}") for name in PLAN_STATUS],
    ("solve time total [s]", "solve_time_total_s", "{:.2f}"),
    ("solve time per step [ms]", "solve_time_per_step_s", None),
    ("wall time [s]", "wall_time_s", "{:.1f}"),
]

#: The metrics of the seed-spread table.
SPREAD_ROWS = [
    ("cumulative cost J", "cumulative_cost", "{:.1f}"),
    ("  dry part", "dry_cost", "{:.1f}"),
    ("  demand part", "demand_cost", "{:.1f}"),
    ("minimum level [m]", "min_level_m", "{:.4f}"),
    ("dry hours, h < h_D", "dry_hours", "{:.0f}"),
    ("dry hours, h < h_D - 1 mm", "dry_hours_over_1mm", "{:.0f}"),
    ("dry hours, h < h_D - 1 cm", "dry_hours_over_1cm", "{:.0f}"),
    ("deepest excursion below h_D [mm]", "deepest_dry_excursion_m", "mm"),
    ("deficit hours, > 1e-6 m3/s", "deficit_hours", "{:.0f}"),
    ("deficit hours, > 1 m3/s", "deficit_hours_over_1m3s", "{:.0f}"),
    ("deficit hours, > 5 m3/s", "deficit_hours_over_5m3s", "{:.0f}"),
    ("deficit peak [m3/s]", "deficit_peak_m3s", "{:.1f}"),
    ("degraded steps", "degraded_steps", "{:.0f}"),
    ("fallback steps", "fallback_steps", "{:.0f}"),
]


def _look(name: str) -> dict:
    """Matplotlib colour and line style of a run name (`strategy` or `strategy@model`)."""
    strategy, _, model = name.partition("@")
    return {"color": COLORS.get(strategy), "ls": "--" if model == "prophet-hourly" else "-"}


def paper_view(metrics: dict) -> dict:
    """The runs under the paper's strategy names: its scenario strategy is lario's
    scenario@prophet-hourly (the paper's hourly Prophet), when that run is there."""
    view = {name: m for name, m in metrics.items() if "@" not in name}
    for name, m in metrics.items():
        strategy, _, model = name.partition("@")
        if model == "prophet-hourly" and strategy not in view:
            view[strategy] = m
    return view


def _format(value, fmt: str | None) -> str:
    if value is None:
        return "-"
    if fmt is None:
        return f"{1e3 * value:.2f}"
    if fmt == "mm":
        return f"{1e3 * value:.2f}"
    if fmt == "hm3":
        return f"{1e-6 * value:.2f}"
    return fmt.format(value)


def _metric(m: dict, key: str):
    if key.startswith("status:"):
        return m.get("plan_status_steps", {}).get(key.removeprefix("status:"), 0)
    return m.get(key)


def metrics_table(metrics: dict[str, dict]) -> list[str]:
    """The markdown table of every strategy's metrics (rows METRIC_ROWS), and a row for any
    plan status code the run has that defaults.PLAN_STATUS does not name."""
    lines = ["| metric | " + " | ".join(metrics) + " |", "|---|" + "---|" * len(metrics)]
    extra = sorted({name for m in metrics.values() for name in m.get("plan_status_steps", {})} - set(PLAN_STATUS))
    rows = METRIC_ROWS + [(f"{name} steps (status not in defaults.PLAN_STATUS)", f"status:{name}", "{}") for name in extra]
    for label, key, fmt in rows:
        lines.append(f"| {label} | " + " | ".join(_format(_metric(m, key), fmt) for m in metrics.values()) + " |")
    return lines


def spread_table(spreads: dict[str, dict]) -> list[str]:
    """One table per seeded strategy: min, median, max over the seeds of SPREAD_ROWS."""
    lines = []
    for strategy, spread in spreads.items():
        lines += [f"**{strategy}**, seeds {', '.join(map(str, spread['seeds']))}:", "",
                  "| metric | min | median | max |", "|---|---|---|---|"]
        for label, key, fmt in SPREAD_ROWS:
            s = spread[key]
            lines.append(f"| {label} | {_format(s['min'], fmt)} | {_format(s['median'], fmt)} | {_format(s['max'], fmt)} |")
        lines.append("")
    return lines


# ---------------------------------------------------------------------------------------------
# What the run chose where the paper is silent or says otherwise


def bundled_table(fmu: Path, name: str) -> np.ndarray:
    """A whitespace-separated numeric table from the FMU's resources/ (e.g. demand.txt)."""
    with zipfile.ZipFile(fmu) as archive:
        return np.array(archive.read(f"resources/{name}").decode().split(), dtype=float)


def bundled_origin(fmu: Path) -> str:
    """`observed` or `synthetic`: what the FMU's resources/DATA_SOURCE.txt says its data are."""
    with zipfile.ZipFile(fmu) as archive:
        note = archive.read("resources/DATA_SOURCE.txt").decode()
    return "synthetic" if "origin: synthetic" in note else "observed"


def choices(case: dict, results_columns: dict[str, dict[str, np.ndarray]], metrics: dict[str, dict]) -> list[tuple[str, str, str, str]]:
    """(choice, what the paper says, what this run used, verdict) for the choices the paper
    leaves open or the run changes. `case` is scenario_case.case_settings'; the verdict is
    "not stated", "as the paper", or "differs". Parameters the paper states are compared with
    the controller's declared start value, which is the paper's (src/constants.rs, each with its
    source), so an override on the command line shows as "differs"."""
    controller, declared, reservoir = case["controller"], case["declared"], case["reservoir"]
    columns = next(iter(results_columns.values()))
    demand = columns["demand_m3s"]
    table = case.get("demand_table_m3s")
    origin = case.get("data_origin", "observed")
    demand_source = ("the Polimi model's downstream demand comoDemand.txt (lake-como-model.md §2)" if origin == "observed"
                     else "lario's synthetic demand (monthly means of comoDemand.txt)")
    table_text = f", 365 daily values, mean {table.mean():.1f} m3/s" if table is not None else ""

    def stated(label: str, paper: str, key: str, fmt: str = "{}") -> tuple[str, str, str, str]:
        value = controller[key]
        return (label, paper, fmt.format(value) + ("" if value == declared[key] else f" (FMU default {fmt.format(declared[key])})"),
                "as the paper" if value == declared[key] else "differs")

    # K of the strategies that sample (the others plan on one path).
    k_used = sorted({int(v) for s, c in results_columns.items() if s.partition("@")[0] in run_metrics.SEEDED_STRATEGIES
                     and "scenarios_used" in c for v in c["scenarios_used"]})
    rows = [
        ("demand series w", "not stated (\"the agricultural water demand\")",
         f"the controller's resources/demand.txt: {demand_source}{table_text}; in this run "
         f"{demand.min():.3f} .. {demand.max():.3f} m3/s", "not stated"),
        ("dry level h_D (of J, the dry hours and s_min)", "not stated (\"a relative dry threshold\")",
         f"{case['dry_level_m']:g} m, the Polimi simulator's static low-level threshold (controller dry_level)", "not stated"),
        ("flood level (s_max)", "not stated", f"{controller['flood_level']:g} m (controller flood_level)", "not stated"),
        ("release bounds u_min .. u_max", "not stated",
         f"{case['release_min_m3s']:g} .. {case['release_max_m3s']:g} m3/s (Polimi EMODPS decision range)", "not stated"),
        ("plant release", "the release is u(t)",
         "the Polimi minimum/maximum release curves clip the decision" if not reservoir.get("ideal_actuator")
         else "the decision, clipped at 0 and by the water available (ideal_actuator)",
         "not stated"),
        ("environmental flow", "not stated",
         f"{reservoir.get('environmental_flow', float('nan')):g} m3/s minimum release while "
         f"{reservoir.get('h0', float('nan')):g} m < h <= {reservoir.get('free_spill_level', float('nan')):g} m", "not stated"),
        ("scenario model", "Prophet (Meta, Python 3.7) trained on 1999, expanding window, refit every step (Algorithm 1)",
         (f"{controller['scenario_model']} (controller scenario_model)" if "scenario_model" in controller
          else "lario's Prophet-equivalent on the hourly series (docs/forecast.md); this build has no scenario_model parameter"),
         "differs"),
        ("scenario clipping", "not stated",
         "forecasts and scenarios clipped at 0" if controller.get("clip_scenarios") else "not clipped", "not stated"),
        ("constraint mode", "none: the scenarios enter the averaged cost only (eq. MPC)",
         (f"{controller['dry_constraint']} (controller dry_constraint)" if "dry_constraint" in controller
          else "none (the paper's formulation; this build has no dry_constraint parameter)"),
         "as the paper" if controller.get("dry_constraint", "none") == "none" else "differs"),
        stated("horizon H", "24 h (eq. MPC)", "horizon"),
        ("scenario count K", "K* = 380 (eq. MPC; epsilon = 0.2, beta = 1e-6)",
         f"{', '.join(map(str, k_used)) or controller['scenario_count']} (controller scenario_count "
         f"{controller['scenario_count']}, FMU default {declared['scenario_count']})",
         "as the paper" if controller["scenario_count"] == declared["scenario_count"] else "differs"),
        stated("storage weight c", "1e-4 (eq. MPC)", "storage_weight", "{:g}"),
        stated("demand weight lambda", "none in eq. MPC (1)", "demand_weight", "{:g}"),
        stated("cost form", "norms (eq. MPC; eq. (1)/(3) square them)", "cost_form", "cost_form {}"),
        stated("forecaster refit", "every step (Algorithm 1)", "retrain_interval", "every {} step(s)"),
        ("sampler seed", "not stated", f"{controller['seed']}", "not stated"),
        ("solver", "CVX with SDPT3 (Matlab)", f"{controller['solver']}", "differs"),
        ("dry cost weight c_d", "1e3 (eq. non-linear cost)", f"{DRY_COST_WEIGHT:g} (defaults.DRY_COST_WEIGHT)", "as the paper"),
        ("release in C_dmd", "u(t)", "the plant's actual mean release r(t) of the step; r differs from the decision u in "
         + ", ".join(f"{m.get('release_clipped_hours', '-')} h ({s})" for s, m in metrics.items()), "not stated"),
        ("a deficit hour", "not stated", "an hour with w - r > 1e-6 m3/s (below that it is solver rounding); also counted "
         "at > 1 and > 5 m3/s", "not stated"),
        ("a dry hour", "not stated", "an hour ending with h < h_D; also counted at > 1 mm and > 1 cm below", "not stated"),
        ("start level", "not stated", f"{case['level_start_m']:g} m (observed on {case['start']:%Y-%m-%d}, Reservoir level_start)",
         "not stated"),
        ("inflow", "the nominal (true) inflow from 01-01-2000, T = 2160 h", f"{case.get('inflow_text', '')}", "not stated"),
    ]
    return rows


def choices_table(rows: list[tuple[str, str, str, str]]) -> list[str]:
    lines = ["| choice | the paper | this run | verdict |", "|---|---|---|---|"]
    lines += [f"| {' | '.join(cell.replace('|', '/') for cell in row)} |" for row in rows]
    return lines


# ---------------------------------------------------------------------------------------------
# The paper's Table 2


def deficit_bound_m3s(results_columns: dict[str, dict[str, np.ndarray]], reservoir: dict) -> tuple[float, str]:
    """The largest deficit w - r any of the runs could have, and why: the largest demand, less
    the environmental flow when the plant applies it at every hour of every run (the level
    between h0 and the free-spill level at the end of every step, and the actuator not ideal)."""
    demand_max = max(float(np.max(c["demand_m3s"])) for c in results_columns.values())
    low = min(float(np.min(c["level_m"])) for c in results_columns.values())
    high = max(float(np.max(c["level_m"])) for c in results_columns.values())
    smallest = min(float(np.min(c["release_m3s"])) for c in results_columns.values())
    flow = reservoir.get("environmental_flow")
    h0, spill = reservoir.get("h0"), reservoir.get("free_spill_level")
    if (flow and h0 is not None and spill is not None and not reservoir.get("ideal_actuator")
            and h0 < low and high <= spill and h0 < reservoir.get("level_start", low) <= spill):
        return demand_max - flow, (f"the demand never exceeds {demand_max:.3f} m3/s, and the plant releases at least the "
                                   f"environmental flow {flow:g} m3/s while {h0:g} m < h <= {spill:g} m, which holds at every "
                                   f"hour of every strategy's run (levels {low:.3f} .. {high:.3f} m; smallest release "
                                   f"{smallest:.1f} m3/s)")
    return demand_max, f"the demand never exceeds {demand_max:.3f} m3/s and the release is never negative"


def table2_findings(metrics: dict[str, dict], results_columns: dict[str, dict[str, np.ndarray]], case: dict) -> list[str]:
    """Where this run cannot match the paper's Table 2, and why; each statement computed from
    the run (markdown bullets). Only a run of the paper's length is compared."""
    shared = [s for s in PAPER_TABLE2 if s in metrics]
    if not shared:
        return ["- None of the paper's Table 2 strategies ran: nothing to compare."]
    hours = metrics[shared[0]]["hours"]
    if hours != case.get("paper_hours"):
        return [f"- This run has {hours} hours, the paper's case {case.get('paper_hours')}: it is not compared with "
                "Table 2 (run the default length for that)."]
    lines = []
    bound, why = deficit_bound_m3s(results_columns, case["reservoir"])
    paper_peak = {s: -PAPER_TABLE2[s]["deficit_peak_m3s"] for s in shared}
    beyond = {s: v for s, v in paper_peak.items() if v > bound}
    ours = ", ".join(f"{metrics[s]['deficit_peak_m3s']:.1f} ({s})" for s in shared)
    if beyond:
        lines.append(
            "- **Deficit peak.** The paper's peaks (written u - w) are deficits of "
            + ", ".join(f"{v:g} m3/s ({s})" for s, v in paper_peak.items())
            + f". In this run no deficit can exceed {bound:.3f} m3/s: {why}. So "
            + ", ".join(f"{v:g} ({s})" for s, v in beyond.items())
            + " cannot be matched with this demand series: a deficit that large needs a demand above it at some hour "
              "(unless the paper's release could be negative; its u_min is not stated), so the paper's demand over these "
              f"hours is not lario's. lario's peaks: {ours} m3/s.")
    else:
        lines.append(f"- **Deficit peak.** Every paper peak is within the largest deficit this run allows ({bound:.3f} m3/s: "
                     f"{why}); lario's peaks: {ours} m3/s.")
    counts = {s: [metrics[s][f"deficit_hours{suffix}"] for suffix in run_metrics.DEFICIT_THRESHOLDS_M3S] for s in shared}
    fewer = all(max(c) < PAPER_TABLE2[s]["deficit_hours"] for s, c in counts.items())
    lines.append(
        "- **Deficit hours.** The paper: " + ", ".join(f"{PAPER_TABLE2[s]['deficit_hours']} ({s})" for s in shared)
        + " of " + str(hours) + " hours, with no threshold stated. lario at > 1e-6 / > 1 / > 5 m3/s: "
        + "; ".join(" / ".join(map(str, c)) + f" ({s})" for s, c in counts.items()) + ". "
        + ("lario has fewer at every threshold for every strategy, so no choice of threshold matches them: in the paper the "
           "release falls short of the demand in more hours than in this run, and the paper does not give its demand "
           "series. " if fewer else "The paper does not give its demand series. ")
        + _order_sentence(metrics, shared, "deficit_hours", "most deficit hours"))
    dry = case["dry_level_m"]
    near = {s: int((np.asarray(results_columns[s]["level_m"]) < dry + run_metrics.DRY_DEPTHS_M["_over_1mm"]).sum())
            for s in shared}
    lines.append(
        "- **Dry hours.** The paper: " + ", ".join(f"{PAPER_TABLE2[s]['dry_hours']} ({s})" for s in shared)
        + f", with h_D not stated. lario below h_D = {dry:g} m / deeper than 1 mm / deeper than 1 cm: "
        + "; ".join(f"{metrics[s]['dry_hours']} / {metrics[s]['dry_hours_over_1mm']} / {metrics[s]['dry_hours_over_1cm']} ({s})"
                    for s in shared)
        + "; counted on the same level paths with h_D 1 mm higher: " + ", ".join(f"{near[s]} ({s})" for s in shared)
        + ". A count that moves this much with 1 mm of h_D cannot be matched without the paper's h_D."
        + (f" The paper's 0 dry hours of the scenario strategy: lario's has {metrics['scenario']['dry_hours']} hours below "
           f"h_D, {metrics['scenario']['dry_hours_over_1mm']} of them deeper than 1 mm." if "scenario" in shared else ""))
    level_text = "; lario: " + ", ".join(f"{metrics[s]['min_level_m']:.3f} m ({s})" for s in shared) + "."
    if "scenario" in shared:
        gap_paper = (PAPER_TABLE2["scenario"]["min_level_m"] - dry) * 1e3
        gap_ours = (metrics["scenario"]["min_level_m"] - dry) * 1e3
        level_text += (f" The paper's scenario minimum is {gap_paper:+.1f} mm from lario's h_D, lario's {gap_ours:+.1f} mm"
                       + (": lario's scenario strategy goes closer to the dry level than the paper's" if gap_ours < gap_paper - 1
                          else "") + "; the scenario model, the seed and the unstated h_D all enter this number.")
    lines.append("- **Minimum level.** The paper: "
                 + ", ".join(f"{PAPER_TABLE2[s]['min_level_m']:g} m ({s})" for s in shared) + level_text)
    ranked = sorted(shared, key=lambda s: metrics[s]["cumulative_cost"], reverse=True)
    paper_order = [s for s in ("deterministic-climatology", "scenario", "oracle") if s in shared]
    lines.append("- **Cost ordering (paper Fig. 4).** The paper: deterministic-climatology > scenario > oracle at the end. lario: "
                 + " > ".join(f"{s} ({metrics[s]['cumulative_cost']:.1f})" for s in ranked)
                 + (", the same order." if ranked == paper_order else ", another order."))
    return lines


def _order_sentence(metrics: dict[str, dict], shared: list[str], key: str, what: str) -> str:
    ours = max(shared, key=lambda s: metrics[s][key])
    paper = max(shared, key=lambda s: PAPER_TABLE2[s][key])
    return f"The {what}: the paper's {paper}, lario's {ours}" + (" (the same)." if ours == paper else ".")


def paper_table(strategies: list[str] | None = None) -> list[str]:
    lines = ["| metric | " + " | ".join(PAPER_TABLE2) + " |", "|---|" + "---|" * len(PAPER_TABLE2)]
    for label, key in [("minimum level [m]", "min_level_m"), ("dry hours", "dry_hours"),
                       ("demand deficit peak [m3/s]", "deficit_peak_m3s"), ("demand deficit hours", "deficit_hours")]:
        lines.append(f"| {label} | " + " | ".join(str(PAPER_TABLE2[s][key]) for s in PAPER_TABLE2) + " |")
    return lines


# ---------------------------------------------------------------------------------------------
# Figures


def level_zoom_window(levels: dict[str, np.ndarray], dry_level_m: float,
                      pad_fraction: float = 0.05) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The axes of the zoomed level figure: hours (from the start of the first step where the
    strategies' levels differ by more than 1 mm, hour k, to the end of the last, hour k' + 1) and
    levels (the band of
    `metrics.differing_band`, extended down to h_D - 1 cm so the depth lines show, padded by
    `pad_fraction`). None when the strategies do not differ."""
    band = run_metrics.differing_band(levels, tolerance_m=run_metrics.DRY_DEPTHS_M["_over_1mm"])
    if band is None:
        return None
    first, last, low, high = band
    low = min(low, dry_level_m - run_metrics.DRY_DEPTHS_M["_over_1cm"])
    high = max(high, dry_level_m)
    pad = pad_fraction * (high - low)
    return (float(first), float(last + 1)), (low - pad, high + pad)


def plot_runs(results_columns: dict[str, dict[str, np.ndarray]], metrics: dict[str, dict], out: Path, origin: str,
              case: dict) -> list[Path]:
    """level_release.png (paper Fig. 3), level_zoom.png (the band where the strategies
    differ; omitted when they do not) and cumulative_cost.png (paper Fig. 4)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    step_s, start, dry = case["step_s"], case["start"], case["dry_level_m"]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for name, columns in results_columns.items():
        hours = columns["time_s"] / step_s
        top.plot(hours, columns["level_m"], label=name, **_look(name), lw=1.2)
        bottom.plot(hours, columns["release_m3s"], label=name, **_look(name), lw=0.9)
    any_columns = next(iter(results_columns.values()))
    bottom.plot(any_columns["time_s"] / step_s, any_columns["demand_m3s"], "k:", lw=1, label="demand w")
    top.axhline(dry, color="k", lw=0.8, ls="--", label=f"dry level h_D = {dry:g} m")
    top.set_ylabel("level [m]")
    bottom.set_ylabel("release [m3/s]")
    bottom.set_xlabel(f"hour from {start:%Y-%m-%d}")
    top.set_title(f"Lake Como, {case.get('window') or f'{start:%Y-%m-%d}'} ({origin} inflow): level and release"
                  + (" (paper Fig. 3)" if case.get("paper", True) else ""))
    top.legend(fontsize=8)
    bottom.legend(fontsize=8)
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    pngs = [out / "level_release.png"]
    fig.savefig(pngs[-1], dpi=110)
    plt.close(fig)

    window = level_zoom_window({s: c["level_m"] for s, c in results_columns.items()}, dry)
    if window is not None:
        (first, last), (low, high) = window
        fig, ax = plt.subplots(figsize=(12, 4.5))
        for name, columns in results_columns.items():
            ax.plot(columns["time_s"] / step_s, columns["level_m"], label=name, **_look(name), lw=1.0)
        for suffix, depth, style in (("", 0.0, "--"), ("_over_1mm", run_metrics.DRY_DEPTHS_M["_over_1mm"], ":"),
                                     ("_over_1cm", run_metrics.DRY_DEPTHS_M["_over_1cm"], "-.")):
            ax.axhline(dry - depth, color="k", lw=0.8, ls=style,
                       label=f"h_D = {dry:g} m" if not depth else f"h_D - {depth * 1e3:g} mm")
        ax.set_xlim(first, last)
        ax.set_ylim(low, high)
        ax.set_xlabel(f"hour from {start:%Y-%m-%d}")
        ax.set_ylabel("level [m]")
        ax.set_title(f"Level where the strategies differ by > 1 mm (hours {first:g}-{last:g}; levels above the "
                     "95th percentile of that window are cut)", fontsize=10)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        ax.grid(alpha=0.3)
        fig.tight_layout()
        pngs.append(out / "level_zoom.png")
        fig.savefig(pngs[-1], dpi=110)
        plt.close(fig)

    fig, ax = plt.subplots(figsize=(10, 4))
    for name, columns in results_columns.items():
        ax.plot(columns["time_s"] / step_s, metrics[name]["cumulative_cost_series"], label=name, **_look(name))
    ax.set_xlabel(f"hour from {start:%Y-%m-%d}")
    ax.set_ylabel("cumulative J")
    ax.set_title("Cumulative cost J = c_d C_dry + C_dmd (paper Fig. 4)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    pngs.append(out / "cumulative_cost.png")
    fig.savefig(pngs[-1], dpi=110)
    plt.close(fig)
    return pngs


# ---------------------------------------------------------------------------------------------
# The Monte Carlo summary

#: The metrics the Monte Carlo summary.csv carries beyond its first columns (one per task).
MONTECARLO_FIELDS = ["dry_hours_over_1mm", "dry_hours_over_1cm", "deepest_dry_excursion_m", "deficit_hours_over_1m3s",
                     "deficit_hours_over_5m3s", "dry_depth_sum_m_h", "degraded_steps"]


def montecarlo_depth_table(rows: list[dict], strategies: list[str], origin: str, dry_level_m: float) -> list[str]:
    """The Monte Carlo report's table of dry hours by depth, deficit hours at thresholds, the cost
    split and the status counts: medians over the realizations of `origin` (maximum of the depth),
    totals of the status counts."""
    def values(strategy: str, key: str) -> np.ndarray:
        return np.array([r[key] for r in rows if r["strategy"] == strategy and r["origin"] == origin
                         and r["status"] == "ok"], dtype=float)

    lines = [f"By depth below h_D = {dry_level_m:g} m, deficit threshold (w - r, positive when the release falls short), "
             "and the cost's two parts (medians over the realizations; the deepest excursion is the maximum; status "
             "counts are totals):", "",
             "| strategy | n | dry h | > 1 mm | > 1 cm | deepest [mm] | deficit h > 1e-6 | > 1 m3/s | > 5 m3/s | "
             "dry cost | demand cost | degraded steps | fallback steps |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in strategies:
        n = values(s, "cost").size
        if n == 0:
            lines.append(f"| {s} | 0 |" + " - |" * 11)
            continue
        median = {k: float(np.median(values(s, k))) for k in ("dry_hours", "dry_hours_over_1mm", "dry_hours_over_1cm",
                                                              "deficit_hours", "deficit_hours_over_1m3s",
                                                              "deficit_hours_over_5m3s", "dry_cost", "demand_cost")}
        lines.append(f"| {s} | {n} | {median['dry_hours']:.0f} | {median['dry_hours_over_1mm']:.0f} | "
                     f"{median['dry_hours_over_1cm']:.0f} | {1e3 * values(s, 'deepest_dry_excursion_m').max():.2f} | "
                     f"{median['deficit_hours']:.0f} | {median['deficit_hours_over_1m3s']:.0f} | "
                     f"{median['deficit_hours_over_5m3s']:.0f} | {median['dry_cost']:.1f} | {median['demand_cost']:.1f} | "
                     f"{int(values(s, 'degraded_steps').sum())} | {int(values(s, 'fallback_steps').sum())} |")
    return lines


# ---------------------------------------------------------------------------------------------
# The report


def write_case_report(results_columns: dict[str, dict[str, np.ndarray]], metrics: dict[str, dict], out: Path, origin: str,
                      notes: list[str], case: dict, spreads: dict[str, dict] | None = None) -> Path:
    """DIR/report.md and its figures. `metrics` are `metrics.run_metrics`' (with the cumulative
    cost series), `case` scenario_case.case_settings', `spreads` the seed spread of each seeded
    strategy (`metrics.seed_spread`), if the run had several seeds."""
    case = {**case, "inflow_text": f"{origin} daily values held for each hour"}
    pngs = plot_runs(results_columns, metrics, out, origin, case)
    first = next(iter(metrics.values()))
    window = case.get("window") or f"{case['start']:%Y-%m-%d}"
    source = (f"the Lake Como record from {case['start']:%Y-%m-%d}" if origin == "observed"
              else "no data folder: the synthetic Lake-Como-like default")
    lines = [
        f"# lario closed loop: {window}" + (" (the paper's case)" if case.get("paper", True) else ""),
        "",
        f"- Inflow: **{origin}** ({source}), daily values held for each hour.",
        f"- Window {window}: {first['hours']} hourly steps from {case['start']:%Y-%m-%d}, start level {case['level_start_m']:g} m.",
        "- Runs: the strategies that use a scenario model (scenario, deterministic-forecast) run once per model, "
        "`strategy@model`: prophet-daily-ar (Prophet on the daily log means with AR errors, held hourly; the "
        "controller's default, docs/scenarios.md) and prophet-hourly (the paper's Prophet on the hourly series).",
        *[f"- {note}" for note in notes],
        "",
        "## Metrics",
        "",
        f"Dry level h_D = {case['dry_level_m']:g} m; h is the level at the end of each hour. The deficit is w - r [m3/s], "
        "the demand minus the actual mean release of the hour, positive when the release falls short (the paper's Table 2 "
        f"writes the peak as u - w, a negative number). J = c_d C_dry + C_dmd summed over the hours (paper eq. non-linear "
        f"cost, c_d = {DRY_COST_WEIGHT:g}): its dry part c_d sum max(h_D - h, 0) [m h] and its demand part sum max(w - r, 0) "
        "[m3/s h] add up to J. Steps per plan status count the controller's `plan_status` output (src/mpc/plan.rs, "
        "PlanStatus: optimal = certified by the independent check, degraded = a solver plan that is not certified, "
        "fallback = the documented fallback plan; a code the table does not know gets a row of its own).",
        "",
        *metrics_table({s: m for s, m in metrics.items()}),
        "",
    ]
    if spreads:
        lines += ["## Spread over sampler seeds", "",
                  "The strategies that sample (" + ", ".join(spreads) + ") run once per seed; the other strategies do not "
                  "depend on the seed. Each seed's time series are in seeds/seed-<n>/<strategy>/ (the first seed's are "
                  "the ones above).", "", *spread_table(spreads)]
    lines += ["## Choices the paper does not state, or where this run differs", "",
              *choices_table(choices(case, results_columns, metrics)), "",
              "## The paper's Table 2", "",
              "Its deterministic strategy is the climatology one, its scenario strategy lario's "
              "scenario@prophet-hourly (the paper's hourly Prophet); it writes the deficit peak as u - w.", "",
              *paper_table(), "",
              "Where it cannot be matched, and why:", "",
              *table2_findings(paper_view(metrics), paper_view(results_columns), case), "",
              "See ../shared/docs/lake-como-model.md for the sources of the lake model's numbers.", "",
              *[f"![{p.stem}]({p.name})" for p in pngs], ""]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return report
