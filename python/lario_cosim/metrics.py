"""What happened in one closed-loop run, as numbers: the paper's a-posteriori cost J split into
its dry and demand parts, dry hours by depth, deficit hours at thresholds, the plan status of
every step, and the spread of these numbers over sampler seeds.

Why: the paper's Table 2 counts "dry hours" and "demand deficit hours" without saying how deep
or how large they are. An hour 0.1 mm below the dry level counts as much as one 10 cm below, and
a deficit of 1e-6 m3/s (solver rounding) as much as one of 50 m3/s. The counts here are the same
numbers at stated depths and thresholds, so that a result can be read, and a difference between
two runs can be told from rounding.

Definitions (one row k of a run describes the step [t_k, t_k+1); see `closed_loop`):

- the cost (paper, eq. non-linear cost): J(t) = c_d C_dry(t) + C_dmd(t), with
  C_dry(t) = max(h_D - h(t), 0) [m], h the level at the end of the step, and
  C_dmd(t) = max(w(t) - r(t), 0) [m3/s], w the demand and r the actual mean release of the step
  (the paper writes u, the release; the plant may clip the decision u to its release curves, so
  `release_clipped_hours` counts the hours where r differs from u). c_d = DRY_COST_WEIGHT (1e3).
  The cumulative J is the sum over the hours; `dry_cost` = c_d sum C_dry and `demand_cost` =
  sum C_dmd are its two parts, so `cumulative_cost` = `dry_cost` + `demand_cost`;
- dry hours: the hours with h < h_D (`dry_hours`), with h < h_D - 1 mm (`dry_hours_over_1mm`)
  and with h < h_D - 1 cm (`dry_hours_over_1cm`); the deepest excursion is
  max(h_D - h, 0) over the run (`deepest_dry_excursion_m`, 0 when the lake never went below);
- deficit: the signed quantity is w - r, positive when the release falls short of the demand
  (DEFICIT_CONVENTION). Deficit hours are the hours with w - r > 1e-6 m3/s (`deficit_hours`;
  below that it is solver rounding), > 1 m3/s and > 5 m3/s; the peak is max(w - r, 0). The
  paper's Table 2 writes the peak as u - w, a negative number: its -92.4 is a deficit of 92.4;
- rows: `deepest_dry_row` and `deficit_peak_row` are row indices k of the time series (the step
  from hour k to k + 1), None when the lake never went below h_D / there was no deficit;
- plan status: the controller's `plan_status` output of each step, counted per code
  (`plan_status_steps`, names from defaults.PLAN_STATUS, which a test checks against the FMU's
  description of the output). `degraded_steps` counts the code named "degraded" and
  `fallback_steps` the code named "fallback"; a code the table does not know is counted as
  "code_<n>" rather than dropped, so a status a newer controller adds is seen in the counts.
"""

from __future__ import annotations

import numpy as np

from .defaults import DRY_COST_WEIGHT, PLAN_STATUS

#: Depths below the dry level h_D [m] at which dry hours are counted, by metric-name suffix.
DRY_DEPTHS_M = {"": 0.0, "_over_1mm": 1e-3, "_over_1cm": 1e-2}
#: Deficit thresholds [m3/s] at which deficit hours are counted, by metric-name suffix. The
#: first is the rounding floor: the interior-point plans meet the demand to about 1e-6 m3/s.
DEFICIT_THRESHOLDS_M3S = {"": 1e-6, "_over_1m3s": 1.0, "_over_5m3s": 5.0}
#: A release differing from the decision by more than this [m3/s] was clipped by the plant.
RELEASE_CLIP_TOLERANCE_M3S = 1e-6

#: The sign convention of the deficit numbers, as metrics.json states it.
DEFICIT_CONVENTION = ("deficit = w - r [m3/s], demand minus the actual mean release of the step, positive when the "
                      "release falls short; the peak is max(w - r, 0). The paper's Table 2 writes the peak as u - w "
                      "(negative)")

#: Strategies whose closed loop depends on the controller's `seed`: only the scenario strategy
#: samples (the deterministic-forecast strategy uses the forecaster's nominal forecast, the
#: climatology and the oracle no forecaster; src/controller/mod.rs, inflow_over_horizon).
SEEDED_STRATEGIES = ("scenario",)

#: The metrics the seed spread and the Monte Carlo summary carry (scalars).
SPREAD_KEYS = ("cumulative_cost", "dry_cost", "demand_cost", "min_level_m", "dry_hours", "dry_hours_over_1mm",
               "dry_hours_over_1cm", "deepest_dry_excursion_m", "deficit_hours", "deficit_hours_over_1m3s",
               "deficit_hours_over_5m3s", "deficit_peak_m3s", "degraded_steps", "fallback_steps")


def _column(columns: dict[str, np.ndarray], name: str, length: int | None = None) -> np.ndarray:
    """A column as floats; a ValueError naming it when it is missing, of the wrong length or
    holds a non-finite value (no silent NaN in a metric)."""
    if name not in columns:
        raise ValueError(f"the run has no column {name!r} (columns: {', '.join(columns)})")
    values = np.asarray(columns[name], dtype=float)
    if length is not None and values.shape != (length,):
        raise ValueError(f"column {name!r} has shape {values.shape}, expected ({length},)")
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise ValueError(f"column {name!r} has {bad.size} non-finite values (first at row {int(bad[0])})")
    return values


def status_name(code: int) -> str:
    """The name of a `plan_status` code (defaults.PLAN_STATUS), or `code_<n>` for one it does not know."""
    names = {value: name for name, value in PLAN_STATUS.items()}
    return names.get(code, f"code_{code}")


def plan_status_steps(plan_status: np.ndarray) -> dict[str, int]:
    """Steps per plan status: every known status (0 when absent), then any unknown code found."""
    codes = np.asarray(plan_status, dtype=float)
    if codes.size and (codes != np.round(codes)).any():
        raise ValueError("column 'plan_status' holds non-integer codes")
    counts = {name: int((codes == value).sum()) for name, value in PLAN_STATUS.items()}
    for code in sorted(set(codes.astype(int).tolist()) - set(PLAN_STATUS.values())):
        counts[status_name(code)] = int((codes == code).sum())
    return counts


def run_metrics(columns: dict[str, np.ndarray], wall_time_s: float, dry_level_m: float) -> dict:
    """The metrics of one run (module doc) from its time-series columns: `level_m`,
    `demand_m3s`, `release_m3s` are needed; `release_decision_m3s`, `plan_status` and the
    timing columns are used where present. `dry_level_m` is h_D."""
    level = _column(columns, "level_m")
    hours = len(level)
    if hours == 0:
        raise ValueError("the run has no hours")
    demand = _column(columns, "demand_m3s", hours)
    release = _column(columns, "release_m3s", hours)
    signed_deficit = demand - release
    deficit = np.maximum(signed_deficit, 0.0)
    depth = np.maximum(dry_level_m - level, 0.0)
    cost = DRY_COST_WEIGHT * depth + deficit
    solve = columns.get("solve_time_s", np.zeros(hours))
    status = plan_status_steps(columns["plan_status"]) if "plan_status" in columns else plan_status_steps(np.zeros(hours))
    metrics = {
        "hours": int(hours),
        "min_level_m": float(level.min()),
        "dry_hours": int((level < dry_level_m).sum()),
        "deficit_hours": int((deficit > DEFICIT_THRESHOLDS_M3S[""]).sum()),
        "deficit_peak_m3s": float(deficit.max()),
        "cumulative_cost": float(cost.sum()),
        "cumulative_cost_series": np.cumsum(cost).tolist(),
        "dry_cost": float(DRY_COST_WEIGHT * depth.sum()),
        "demand_cost": float(deficit.sum()),
        "solve_time_total_s": float(np.sum(solve)),
        "solve_time_per_step_s": float(np.mean(solve)),
        "refit_time_total_s": float(np.sum(columns.get("refit_time_s", 0.0))),
        "sample_time_total_s": float(np.sum(columns.get("sample_time_s", 0.0))),
        "fallback_steps": status["fallback"],
        "degraded_steps": status["degraded"],
        "wall_time_s": float(wall_time_s),
    }
    # Depths: `dry_hours` (depth 0) is above, counted as level < h_D, as the paper's count.
    for suffix, below_m in DRY_DEPTHS_M.items():
        if suffix:
            metrics[f"dry_hours{suffix}"] = int((dry_level_m - level > below_m).sum())
    deepest = int(np.argmax(dry_level_m - level))
    metrics["deepest_dry_excursion_m"] = float(depth[deepest])
    metrics["deepest_dry_row"] = deepest if depth[deepest] > 0 else None
    for suffix, threshold in DEFICIT_THRESHOLDS_M3S.items():
        if suffix:
            metrics[f"deficit_hours{suffix}"] = int((deficit > threshold).sum())
    metrics["deficit_peak_row"] = int(np.argmax(deficit)) if deficit.max() > 0 else None
    metrics["deficit_convention"] = DEFICIT_CONVENTION
    metrics["dry_level_m"] = float(dry_level_m)
    metrics["dry_cost_weight"] = float(DRY_COST_WEIGHT)
    metrics["dry_depth_sum_m_h"] = float(depth.sum())
    total = metrics["cumulative_cost"]
    metrics["dry_cost_share"] = metrics["dry_cost"] / total if total > 0 else None
    if "release_decision_m3s" in columns:
        decision = _column(columns, "release_decision_m3s", hours)
        metrics["release_clipped_hours"] = int((np.abs(release - decision) > RELEASE_CLIP_TOLERANCE_M3S).sum())
    metrics["plan_status_steps"] = status
    return metrics


def spread(values) -> dict[str, float]:
    """min, median and max of a non-empty sequence of numbers."""
    array = np.asarray(list(values), dtype=float)
    if array.size == 0:
        raise ValueError("no values to spread")
    return {"min": float(array.min()), "median": float(np.median(array)), "max": float(array.max())}


def seed_spread(by_seed: dict[int, dict], keys: tuple[str, ...] = SPREAD_KEYS) -> dict:
    """The spread (min, median, max) over seeds of each metric in `keys`, from the metrics of
    one strategy's runs by seed; `seeds` lists the seeds in order."""
    if not by_seed:
        raise ValueError("no runs to spread over")
    return {"seeds": sorted(by_seed), **{key: spread(m[key] for m in by_seed.values()) for key in keys}}


def differing_band(levels: dict[str, np.ndarray], tolerance_m: float = 1e-3,
                   upper_percentile: float = 95.0) -> tuple[int, int, float, float] | None:
    """Where the strategies' level paths differ: the first and last row at which the levels of
    any two strategies differ by more than `tolerance_m`, and a level band over those rows from
    the lowest level to the `upper_percentile` of the levels (the zoom of the level figure).
    None when fewer than two strategies or they never differ."""
    if len(levels) < 2:
        return None
    stacked = np.vstack([np.asarray(v, dtype=float) for v in levels.values()])
    rows = np.flatnonzero(stacked.max(axis=0) - stacked.min(axis=0) > tolerance_m)
    if rows.size == 0:
        return None
    inside = stacked[:, rows]
    return int(rows[0]), int(rows[-1]), float(inside.min()), float(np.percentile(inside, upper_percentile))
