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

The lake's own objectives (the Polimi Lake Como simulator, `mxgiuliani00/LakeComo`
`src/model_lakecomo.cpp`, `floodDays` and `avgDeficitBeta`; ../shared/docs/operations.md), on
the days of the run (24 steps of an hour from its start; a last partial day is left out), with
h_F the Reservoir's `flood_level` (1.24 m) and MEF its `environmental_flow` (5 m3/s):

- flood days: days whose level at the end of their last hour is above h_F (`flood_days`), and
  `flood_days_per_year` = flood days / (days / 365), the simulator's years of 365 days; flood
  hours (`flood_hours`, h > h_F at the end of the hour), the flood depth-sum
  sum max(h - h_F, 0) [m h] (`flood_depth_sum_m_h`) and the highest level (`max_level_m`);
- the daily average squared deficit (`squared_deficit`): with r the day's mean release and w
  the day's demand (the mean of the run's hourly `demand_m3s`, the controller's table by day of
  the year, comoDemand.txt), d = max(w - max(r - MEF, 0), 0), doubled on days 121-243 of the
  365-day year (May to August), squared and averaged over the days;
- dry hours and the dry depth-sum at h_D (above), and `dry_days` (end-of-day level below h_D);
- storage: `final_storage_m3` (the plant's at the end) and `storage_change_m3` = final storage
  less the storage at FMI time 0;
- the terminal reading: a run that ends with more water than it started with has kept water
  back that a longer run could still release, and one that ends with less has borrowed it. The
  reading credits (or charges) that water as if it had been released (or withheld) evenly over
  the run: every step's release r becomes r + delta, delta = storage_change_m3 / (steps x step
  length) [m3/s], and the deficit terms are recomputed with it: `cumulative_cost_terminal` is J
  with C_dmd = max(w - (r + delta), 0) (its dry part unchanged) and `squared_deficit_terminal`
  the daily squared deficit with r + delta. The same rule for every run of a window, so two runs
  from the same start compare on the water they delivered and the water they left. It is a
  lower value of kept water than its best use (released where the deficit is largest) and needs
  no price.

The operating objective of the perfect-foresight bound (`OperatingObjective`,
`operating_cost`; docs/bound.md): the weighted sum of the mean daily flood exceedance, the
squared deficit, the mean daily dry depth (end-of-day levels, thresholds 1 mm inside the band)
and a terminal shortfall, which `lario bound` minimises; the benchmark scores every run with it
to compare with the bound.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass

import numpy as np

from .defaults import DRY_COST_WEIGHT, PLAN_STATUS
from .inflow_generator import day_of_year_365

#: Depths below the dry level h_D [m] at which dry hours are counted, by metric-name suffix.
DRY_DEPTHS_M = {"": 0.0, "_over_1mm": 1e-3, "_over_1cm": 1e-2}
#: Deficit thresholds [m3/s] at which deficit hours are counted, by metric-name suffix. The
#: first is the rounding floor: the interior-point plans meet the demand to about 1e-6 m3/s.
DEFICIT_THRESHOLDS_M3S = {"": 1e-6, "_over_1m3s": 1.0, "_over_5m3s": 5.0}
#: A release differing from the decision by more than this [m3/s] was clipped by the plant.
RELEASE_CLIP_TOLERANCE_M3S = 1e-6

#: Days of the 365-day year on which the simulator doubles the deficit before squaring ("from
#: May to August", MG `avgDeficitBeta`: doy > 120 && doy <= 243; operations.md).
DOUBLED_DEFICIT_DAYS = (121, 243)
#: The factor of those days.
SUMMER_DEFICIT_FACTOR = 2.0
#: The simulator's year for the objectives per year.
DAYS_PER_YEAR = 365
SECONDS_PER_DAY = 86_400.0


@dataclass(frozen=True)
class MetricSettings:
    """The thresholds and lake constants of the metrics (closed_loop.metric_settings reads them
    from the FMUs). Without the flood level, the environmental flow or the lake's area and h0,
    the metrics that need them are left out."""

    dry_level_m: float
    flood_level_m: float | None = None
    environmental_flow_m3s: float | None = None
    area_m2: float | None = None
    h0_m: float | None = None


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


def run_metrics(columns: dict[str, np.ndarray], wall_time_s: float, settings: MetricSettings | float,
                start: dt.datetime | None = None, storage_start_m3: float | None = None) -> dict:
    """The metrics of one run (module doc) from its time-series columns: `level_m`,
    `demand_m3s`, `release_m3s` are needed; `release_decision_m3s`, `plan_status`, `time_s`,
    `storage_m3` and the timing columns are used where present. `settings` holds h_D (a number:
    h_D alone). The daily objectives need `start` (the calendar of FMI time 0) and `time_s`; the
    terminal reading `storage_start_m3` (else the storage at FMI time 0 from the first step's
    mass balance, where the area is known)."""
    if not isinstance(settings, MetricSettings):
        settings = MetricSettings(float(settings))
    dry_level_m = settings.dry_level_m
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
    metrics.update(lake_objectives(columns, settings, start, storage_start_m3))
    return metrics


def _step_s(columns: dict[str, np.ndarray]) -> float | None:
    """The step length [s] from `time_s` (row k ends at t_k+1 = (k + 1) step), or None."""
    if "time_s" not in columns:
        return None
    time_s = _column(columns, "time_s")
    step = float(time_s[0])
    if step <= 0 or not np.allclose(np.diff(time_s), step, rtol=1e-9, atol=1e-6):
        raise ValueError("column 'time_s' is not evenly stepped from 0")
    return step


def daily_squared_deficit(release_m3s: np.ndarray, demand_m3s: np.ndarray, days_of_year: np.ndarray,
                          environmental_flow_m3s: float) -> float:
    """The simulator's daily average squared deficit (module doc) of daily mean releases and
    demands on the given days of the 365-day year."""
    deficit = np.maximum(demand_m3s - np.maximum(release_m3s - environmental_flow_m3s, 0.0), 0.0)
    first, last = DOUBLED_DEFICIT_DAYS
    factor = np.where((days_of_year >= first) & (days_of_year <= last), SUMMER_DEFICIT_FACTOR, 1.0)
    return float(np.mean((factor * deficit) ** 2))


@dataclass(frozen=True)
class RunDays:
    """The whole days of a run (a last partial day left out): the level at the end of each
    day's last step, the day's mean release and mean demand, its day of the 365-day year."""

    level_end_of_day_m: np.ndarray
    release_m3s: np.ndarray
    demand_m3s: np.ndarray
    days_of_year: np.ndarray


def days_of_run(columns: dict[str, np.ndarray], start: dt.datetime | None) -> RunDays | None:
    """The whole days of a run from FMI time 0 at `start` (`time_s` gives the step), or None
    without a calendar, a step that divides a day or a whole day."""
    step_s = _step_s(columns)
    if start is None or step_s is None or SECONDS_PER_DAY % step_s:
        return None
    level = _column(columns, "level_m")
    hours = len(level)
    per_day = int(SECONDS_PER_DAY // step_s)
    days = hours // per_day
    if days == 0:
        return None
    whole = slice(0, days * per_day)
    release, demand = _column(columns, "release_m3s", hours), _column(columns, "demand_m3s", hours)
    return RunDays(level_end_of_day_m=level[whole][per_day - 1 :: per_day],
                   release_m3s=release[whole].reshape(days, per_day).mean(axis=1),
                   demand_m3s=demand[whole].reshape(days, per_day).mean(axis=1),
                   days_of_year=np.array([day_of_year_365((start + dt.timedelta(days=d)).date())
                                          for d in range(days)]))


def lake_objectives(columns: dict[str, np.ndarray], settings: MetricSettings, start: dt.datetime | None = None,
                    storage_start_m3: float | None = None) -> dict:
    """The lake's objectives of the module doc that `settings`, `start` and the columns allow."""
    level = _column(columns, "level_m")
    hours = len(level)
    out: dict = {"max_level_m": float(level.max())}
    if settings.flood_level_m is not None:
        above = np.maximum(level - settings.flood_level_m, 0.0)
        out["flood_level_m"] = float(settings.flood_level_m)
        out["flood_hours"] = int((level > settings.flood_level_m).sum())
        out["flood_depth_sum_m_h"] = float(above.sum())
    step_s = _step_s(columns)
    storage = _column(columns, "storage_m3", hours) if "storage_m3" in columns else None
    release = _column(columns, "release_m3s", hours)
    demand = _column(columns, "demand_m3s", hours)
    if storage is not None:
        out["final_storage_m3"] = float(storage[-1])
        if storage_start_m3 is None and step_s is not None and settings.area_m2 is not None:
            inflow = _column(columns, "inflow_m3s", hours)
            storage_start_m3 = float(storage[0] - step_s * (inflow[0] - release[0]))
    delta_m3s = None
    if storage is not None and storage_start_m3 is not None and step_s is not None:
        out["storage_start_m3"] = float(storage_start_m3)
        out["storage_change_m3"] = float(storage[-1] - storage_start_m3)
        delta_m3s = out["storage_change_m3"] / (hours * step_s)
        out["terminal_release_shift_m3s"] = delta_m3s
        depth = np.maximum(settings.dry_level_m - level, 0.0)
        out["cumulative_cost_terminal"] = float(DRY_COST_WEIGHT * depth.sum()
                                                + np.maximum(demand - (release + delta_m3s), 0.0).sum())
    daily = days_of_run(columns, start)
    if daily is None:
        return out
    days = len(daily.days_of_year)
    end_of_day, doy = daily.level_end_of_day_m, daily.days_of_year
    out["days"] = days
    out["dry_days"] = int((end_of_day < settings.dry_level_m).sum())
    if settings.flood_level_m is not None:
        out["flood_days"] = int((end_of_day > settings.flood_level_m).sum())
        out["flood_days_per_year"] = out["flood_days"] / (days / DAYS_PER_YEAR)
    if settings.environmental_flow_m3s is not None:
        daily_release, daily_demand = daily.release_m3s, daily.demand_m3s
        mef = settings.environmental_flow_m3s
        out["environmental_flow_m3s"] = float(mef)
        out["squared_deficit"] = daily_squared_deficit(daily_release, daily_demand, doy, mef)
        if delta_m3s is not None:
            out["squared_deficit_terminal"] = daily_squared_deficit(daily_release + delta_m3s, daily_demand, doy, mef)
    return out


@dataclass(frozen=True)
class OperatingObjective:
    """The weighted objective the perfect-foresight bound minimises (`lario bound`,
    docs/bound.md, `OperatingObjective` of src/objectives.rs), on the end-of-day levels h_d of
    N whole days: J = w_f (1/N) sum (h_d - h_F')+ + w_i squared deficit
    + w_dry (1/N) sum (h_D' - h_d)+ + w_T (h_T - h_N)+, with h_F' = h_F - margin and
    h_D' = h_D + margin. The field names are lario bound's JSON keys."""

    flood_weight: float
    deficit_weight: float
    dry_weight: float
    terminal_weight: float
    terminal_level_m: float
    margin_m: float

    @classmethod
    def from_json(cls, values: dict) -> "OperatingObjective":
        """From the `objective` of a lario bound run; a ValueError naming a missing key."""
        names = [f for f in cls.__dataclass_fields__]
        missing = [n for n in names if n not in values]
        if missing:
            raise ValueError(f"the objective lacks {', '.join(missing)} (keys: {', '.join(values)})")
        return cls(**{n: float(values[n]) for n in names})


def operating_cost(days: RunDays, objective: OperatingObjective, settings: MetricSettings) -> dict:
    """J of `objective` on whole days of a run (`days_of_run`), term by term with the keys of
    lario bound's `OperatingCost`: the raw terms (`mean_flood_exceedance_m`,
    `squared_deficit`, `mean_dry_depth_m`, `terminal_shortfall_m`), each times its weight
    (`flood_cost`, `deficit_cost`, `dry_cost`, `terminal_cost`) and their sum `total`."""
    if settings.flood_level_m is None or settings.environmental_flow_m3s is None:
        raise ValueError("the operating objective needs the flood level and the environmental flow")
    level = np.asarray(days.level_end_of_day_m, dtype=float)
    if level.size == 0:
        raise ValueError("the operating objective needs at least one whole day")
    flood = settings.flood_level_m - objective.margin_m
    dry = settings.dry_level_m + objective.margin_m
    terms = {
        "mean_flood_exceedance_m": float(np.mean(np.maximum(level - flood, 0.0))),
        "squared_deficit": daily_squared_deficit(days.release_m3s, days.demand_m3s, days.days_of_year,
                                                 settings.environmental_flow_m3s),
        "mean_dry_depth_m": float(np.mean(np.maximum(dry - level, 0.0))),
        "terminal_shortfall_m": max(objective.terminal_level_m - float(level[-1]), 0.0),
    }
    costs = {"flood_cost": objective.flood_weight * terms["mean_flood_exceedance_m"],
             "deficit_cost": objective.deficit_weight * terms["squared_deficit"],
             "dry_cost": objective.dry_weight * terms["mean_dry_depth_m"],
             "terminal_cost": objective.terminal_weight * terms["terminal_shortfall_m"]}
    return {**terms, **costs, "total": sum(costs.values())}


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
