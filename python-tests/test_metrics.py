"""The run metrics (lario_cosim.metrics) on small synthetic columns whose answers are worked out
by hand, the Monte Carlo summary's new fields, and the report's findings against the paper's
Table 2 on columns built to cross (or not) the largest possible deficit."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from lario_cosim import metrics, report
from lario_cosim.defaults import DRY_COST_WEIGHT, PAPER_TABLE2, PLAN_STATUS
from lario_cosim.montecarlo import Realization, Task, record_result, summary_rows

H_D = -0.2


def _columns():
    """Six hours. Levels: depths below h_D 0, 0.5 mm, 1.5 mm, 15 mm, 0 (h = h_D exactly, not
    dry), 0 (10 um above). Deficits w - r: 0, 5e-7 (rounding), 0.5, 4, 10, -1 (a surplus)."""
    return {
        "time_s": 3600.0 * np.arange(1, 7),
        "level_m": np.array([-0.1, -0.2005, -0.2015, -0.215, -0.2, -0.19999]),
        "demand_m3s": np.full(6, 80.0),
        "release_m3s": np.array([80.0, 80.0 - 5e-7, 79.5, 76.0, 70.0, 81.0]),
        "release_decision_m3s": np.array([80.0, 80.0 - 5e-7, 79.5, 76.0, 70.0, 90.0]),
        "plan_status": np.array([PLAN_STATUS["optimal"], PLAN_STATUS["degraded"], PLAN_STATUS["fallback"],
                                 PLAN_STATUS["degraded"], PLAN_STATUS["optimal"], 7]),
    }


def test_dry_hours_by_depth_and_the_deepest_excursion():
    m = metrics.run_metrics(_columns(), 1.0, H_D)
    assert (m["dry_hours"], m["dry_hours_over_1mm"], m["dry_hours_over_1cm"]) == (3, 2, 1)
    assert m["deepest_dry_excursion_m"] == pytest.approx(0.015, abs=1e-12)
    assert m["min_level_m"] == -0.215
    assert m["deepest_dry_row"] == 3
    # A lake that never goes below h_D has no excursion and no row for it.
    above = {**_columns(), "level_m": np.full(6, -0.1)}
    m = metrics.run_metrics(above, 1.0, H_D)
    assert (m["dry_hours"], m["deepest_dry_excursion_m"], m["deepest_dry_row"]) == (0, 0.0, None)


def test_deficit_hours_at_the_thresholds_and_the_peak_with_its_sign():
    m = metrics.run_metrics(_columns(), 1.0, H_D)
    assert (m["deficit_hours"], m["deficit_hours_over_1m3s"], m["deficit_hours_over_5m3s"]) == (3, 2, 1)
    # The peak is w - r = 80 - 70 (positive: the release fell short), in row 4; the surplus of
    # row 5 (w - r = -1) is no deficit.
    assert m["deficit_peak_m3s"] == pytest.approx(10.0)
    assert m["deficit_peak_row"] == 4
    assert "w - r" in m["deficit_convention"] and "u - w" in m["deficit_convention"]


def test_the_cost_splits_into_its_dry_and_demand_parts():
    m = metrics.run_metrics(_columns(), 1.0, H_D)
    # C_dry summed: 0.5 + 1.5 + 15 mm = 0.017 m h; C_dmd summed: 5e-7 + 0.5 + 4 + 10 m3/s h.
    assert m["dry_depth_sum_m_h"] == pytest.approx(0.017, abs=1e-12)
    assert m["dry_cost"] == pytest.approx(DRY_COST_WEIGHT * 0.017, abs=1e-9)
    assert m["demand_cost"] == pytest.approx(14.5000005, abs=1e-9)
    assert m["cumulative_cost"] == pytest.approx(m["dry_cost"] + m["demand_cost"], rel=1e-15)
    assert m["cumulative_cost_series"][-1] == pytest.approx(m["cumulative_cost"], rel=1e-15)
    assert m["dry_cost_share"] == pytest.approx(m["dry_cost"] / m["cumulative_cost"])
    assert m["dry_cost_weight"] == DRY_COST_WEIGHT
    # The plant released 81 where the decision was 90: one clipped hour.
    assert m["release_clipped_hours"] == 1


def test_steps_are_counted_per_plan_status_and_an_unknown_code_is_kept():
    m = metrics.run_metrics(_columns(), 1.0, H_D)
    assert m["plan_status_steps"] == {"optimal": 2, "degraded": 2, "fallback": 1, "code_7": 1}
    assert (m["degraded_steps"], m["fallback_steps"]) == (2, 1)
    # Without the column (a plant-only series), every step is counted optimal.
    columns = {k: v for k, v in _columns().items() if k != "plan_status"}
    assert metrics.run_metrics(columns, 1.0, H_D)["plan_status_steps"]["optimal"] == 6


@pytest.mark.parametrize("column, value, needle", [
    ("level_m", np.nan, "'level_m' has 1 non-finite"),
    ("release_m3s", np.inf, "'release_m3s' has 1 non-finite"),
])
def test_a_non_finite_value_is_an_error_naming_the_column(column, value, needle):
    columns = _columns()
    columns[column] = columns[column].copy()
    columns[column][2] = value
    with pytest.raises(ValueError, match=needle):
        metrics.run_metrics(columns, 1.0, H_D)


def test_missing_or_short_columns_and_an_empty_run_are_errors():
    with pytest.raises(ValueError, match="no column 'demand_m3s'"):
        metrics.run_metrics({k: v for k, v in _columns().items() if k != "demand_m3s"}, 1.0, H_D)
    with pytest.raises(ValueError, match="'release_m3s' has shape"):
        metrics.run_metrics({**_columns(), "release_m3s": np.zeros(5)}, 1.0, H_D)
    with pytest.raises(ValueError, match="no hours"):
        metrics.run_metrics({k: np.zeros(0) for k in _columns()}, 1.0, H_D)


def test_the_seed_spread_is_min_median_max():
    by_seed = {3: {"cumulative_cost": 30.0, "dry_hours": 7}, 1: {"cumulative_cost": 10.0, "dry_hours": 4},
               2: {"cumulative_cost": 20.0, "dry_hours": 4}, 4: {"cumulative_cost": 25.0, "dry_hours": 5}}
    spread = metrics.seed_spread(by_seed, ("cumulative_cost", "dry_hours"))
    assert spread["seeds"] == [1, 2, 3, 4]
    assert spread["cumulative_cost"] == {"min": 10.0, "median": 22.5, "max": 30.0}
    assert spread["dry_hours"] == {"min": 4.0, "median": 4.5, "max": 7.0}
    with pytest.raises(ValueError):
        metrics.seed_spread({})


def test_the_band_where_the_level_paths_differ():
    a = np.array([0.0, -0.1, -0.2, -0.2, -0.19, 0.0])
    b = np.array([0.0, -0.1, -0.205, -0.2002, -0.2, 0.0])
    # Rows 2 (5 mm) and 4 (10 mm) differ by more than 1 mm; row 3 (0.2 mm) does not.
    first, last, low, high = metrics.differing_band({"a": a, "b": b}, tolerance_m=1e-3, upper_percentile=100.0)
    assert (first, last) == (2, 4)
    assert low == -0.205
    assert high == -0.19
    assert metrics.differing_band({"a": a}) is None
    assert metrics.differing_band({"a": a, "b": a.copy()}) is None


def test_the_montecarlo_summary_carries_the_new_metrics(tmp_path):
    columns = _columns()
    realization = Realization("synthetic-000", "synthetic", np.zeros(6), 0.0)
    for strategy in ("scenario", "oracle"):
        (tmp_path / "tasks").mkdir(exist_ok=True)
        record_result(tmp_path, Task(realization.name, strategy),
                      {"ok": True, "columns": columns, "wall_time_s": 1.0, "worker": "test"})
    rows = summary_rows(tmp_path, [realization], ["scenario", "oracle"], dry_level_m=H_D)
    expected = metrics.run_metrics(columns, 1.0, H_D)
    for row in rows:
        for key in report.MONTECARLO_FIELDS:
            assert row[key] == expected[key], key
    table = "\n".join(report.montecarlo_depth_table(rows, ["scenario", "oracle"], "synthetic", H_D))
    # dry h, > 1 mm, > 1 cm, deepest [mm], deficit hours at the three thresholds.
    assert "| scenario | 1 | 3 | 2 | 1 | 15.00 | 3 | 2 | 1 |" in table


def _case(hours: int, environmental_flow: float = 5.0) -> dict:
    return {"paper_hours": hours, "dry_level_m": H_D, "start": dt.datetime(2000, 1, 1),
            "reservoir": {"environmental_flow": environmental_flow, "h0": -0.5, "free_spill_level": 1.25,
                          "ideal_actuator": False, "level_start": 0.025}}


def _paper_columns(demand_max: float) -> dict[str, dict[str, np.ndarray]]:
    columns = {**_columns(), "demand_m3s": np.array([60.0, 70.0, demand_max, 80.0, 80.0, 80.0])}
    return {s: columns for s in PAPER_TABLE2}


def test_the_paper_peaks_beyond_the_largest_possible_deficit_are_named():
    # A demand of at most 88.234 m3/s (lario's Jan-Mar) less the 5 m3/s environmental flow:
    # no deficit can exceed 83.234, so 86.4 and 92.4 cannot be matched and 82.9 can.
    results = _paper_columns(88.234)
    bound, why = report.deficit_bound_m3s(results, _case(6)["reservoir"])
    assert bound == pytest.approx(83.234)
    assert "environmental flow 5" in why
    m = {s: metrics.run_metrics(results[s], 1.0, H_D) for s in PAPER_TABLE2}
    findings = "\n".join(report.table2_findings(m, results, _case(6)))
    peak_line = next(line for line in findings.splitlines() if "**Deficit peak.**" in line)
    assert "no deficit can exceed 83.234 m3/s" in peak_line
    assert "So 86.4 (scenario), 92.4 (deterministic-climatology) cannot be matched" in peak_line
    # Without the environmental flow (an ideal actuator), the bound is the demand itself.
    bound, _ = report.deficit_bound_m3s(results, {**_case(6)["reservoir"], "ideal_actuator": True})
    assert bound == 88.234
    # A demand that allows every paper peak: no "cannot be matched".
    results = _paper_columns(100.0)
    m = {s: metrics.run_metrics(results[s], 1.0, H_D) for s in PAPER_TABLE2}
    findings = "\n".join(report.table2_findings(m, results, _case(6)))
    assert "cannot be matched with this demand series" not in findings
    assert "Every paper peak is within the largest deficit this run allows (95.000 m3/s" in findings


def test_a_run_of_another_length_is_not_compared_with_table_2():
    results = _paper_columns(88.234)
    m = {s: metrics.run_metrics(results[s], 1.0, H_D) for s in PAPER_TABLE2}
    findings = report.table2_findings(m, results, _case(2160))
    assert len(findings) == 1 and "not compared" in findings[0]


def test_the_dry_hour_finding_counts_the_hours_within_a_millimetre():
    results = _paper_columns(88.234)
    m = {s: metrics.run_metrics(results[s], 1.0, H_D) for s in PAPER_TABLE2}
    findings = "\n".join(report.table2_findings(m, results, _case(6)))
    dry_line = next(line for line in findings.splitlines() if "**Dry hours.**" in line)
    # Below h_D / deeper than 1 mm / deeper than 1 cm: 3 / 2 / 1; with h_D 1 mm higher the
    # level -0.2 and -0.19999 (rows 4, 5) count too: 5.
    assert "3 / 2 / 1 (scenario)" in dry_line
    assert "with h_D 1 mm higher: 5 (scenario)" in dry_line


def test_one_seed_is_no_spread_and_runs_nothing_more(tmp_path):
    from lario_cosim import seeds

    def run(name, seed, directory):
        raise AssertionError("a single seed runs no further loop")

    assert seeds.run_seed_spreads(["scenario@prophet-daily-ar"], [11], {"scenario@prophet-daily-ar": {}}, tmp_path,
                                  run) == {}


# ---------------------------------------------------------------------------------------------
# The lake's objectives (metrics.lake_objectives), on two days worked out by hand


def _two_days(start_month: int) -> tuple[dict, metrics.MetricSettings, dt.datetime]:
    """48 hourly steps from 00:00 of the 1st of `start_month` 2001. Day 1 ends at 1.30 m (above
    h_F = 1.24) after 3 hours above it; day 2 ends at 1.20 m. Releases: day 1 100 m3/s, day 2
    50 m3/s; demand 80 both days; MEF 5. Storage from A = 1e6 m2, h0 = -0.5."""
    level = np.concatenate([np.full(21, 1.0), [1.25, 1.26, 1.30], np.full(23, 1.1), [1.20]])
    area, h0 = 1e6, -0.5
    columns = {"time_s": 3600.0 * np.arange(1, 49), "level_m": level, "storage_m3": area * (level - h0),
               "demand_m3s": np.full(48, 80.0), "release_m3s": np.concatenate([np.full(24, 100.0), np.full(24, 50.0)])}
    columns["inflow_m3s"] = columns["release_m3s"].copy()
    settings = metrics.MetricSettings(dry_level_m=H_D, flood_level_m=1.24, environmental_flow_m3s=5.0, area_m2=area,
                                      h0_m=h0)
    return columns, settings, dt.datetime(2001, start_month, 1)


def test_flood_days_hours_and_depth_are_counted_at_the_flood_level():
    columns, settings, start = _two_days(1)
    m = metrics.run_metrics(columns, 1.0, settings, start=start, storage_start_m3=1e6 * 1.5)
    # Only day 1 ends above 1.24 m; hours above: 1.25, 1.26, 1.30.
    assert (m["days"], m["flood_days"], m["flood_hours"]) == (2, 1, 3)
    assert m["flood_depth_sum_m_h"] == pytest.approx(0.01 + 0.02 + 0.06)
    assert m["flood_days_per_year"] == pytest.approx(1 / (2 / 365))
    assert m["max_level_m"] == 1.30 and m["dry_days"] == 0


@pytest.mark.parametrize("month, factor", [(1, 1.0), (5, 2.0), (8, 2.0), (9, 1.0)])
def test_the_squared_deficit_is_the_simulators_with_may_to_august_doubled(month, factor):
    columns, settings, start = _two_days(month)
    m = metrics.run_metrics(columns, 1.0, settings, start=start)
    # Day 1: r - MEF = 95 >= w = 80, no deficit. Day 2: d = 80 - (50 - 5) = 35, doubled in May-August.
    assert m["squared_deficit"] == pytest.approx(((factor * 35.0) ** 2 + 0.0) / 2)


def test_the_terminal_reading_spreads_the_storage_change_over_the_run():
    columns, settings, start = _two_days(1)
    # The run ends at 1.20 m from a start of 1.0 m: 0.2 m x 1e6 m2 kept, 2e5 m3 over 48 h.
    m = metrics.run_metrics(columns, 1.0, settings, start=start, storage_start_m3=1e6 * 1.5)
    delta = 2e5 / (48 * 3600.0)
    assert m["storage_change_m3"] == pytest.approx(2e5)
    assert m["terminal_release_shift_m3s"] == pytest.approx(delta)
    assert m["squared_deficit_terminal"] == pytest.approx((35.0 - delta) ** 2 / 2)
    # J's demand part: 24 hours of w - r = 30, each less delta.
    assert m["cumulative_cost"] == pytest.approx(24 * 30.0)
    assert m["cumulative_cost_terminal"] == pytest.approx(24 * (30.0 - delta))
    # Without the start storage it is the first step's mass balance (inflow = release here).
    again = metrics.run_metrics(columns, 1.0, settings, start=start)
    assert again["storage_start_m3"] == pytest.approx(columns["storage_m3"][0])
    # Without a calendar, no daily objectives (and no silent guess of the day of the year).
    assert "squared_deficit" not in metrics.run_metrics(columns, 1.0, settings)


def test_the_summer_days_are_121_to_243_of_the_365_day_year():
    from lario_cosim.inflow_generator import day_of_year_365

    assert metrics.DOUBLED_DEFICIT_DAYS == (day_of_year_365(dt.date(2001, 5, 1)), day_of_year_365(dt.date(2001, 8, 31)))
    # 29 February is read as 28 February, so a leap year's May still starts on day 121.
    assert day_of_year_365(dt.date(2000, 5, 1)) == 121
