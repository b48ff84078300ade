"""The lake's objectives of a run (lario_cosim.metrics) on the record: the historical release
of test years replayed by the master through the Reservoir FMU reproduces the reference rows of
../shared/docs/operations.md, and the same year recomputed from the record alone (the mass
balance and the release curves of ../shared/docs/lake-como-model.md, with no FMU) gives the
same objectives as the FMU run."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from lario_cosim import cases, defaults, lake_data, paths
from lario_cosim.closed_loop import HISTORICAL, run_closed_loop

# ../shared/docs/lake-como-model.md §1 and §3.3 (MG src/lakecomo.cpp, src/model_lakecomo.cpp):
AREA_M2 = 145.9e6
H0_M = -0.5
RATING = (33.37, -2.5, 2.015)  # C_r, alpha, beta
LINEAR = (1488.1, 744.05, -0.40)  # slope, intercept, top of the linear maximum-release branch
FREE_SPILL_M = 1.25
MEF_M3S = 5.0
FLOOD_M = 1.24
DRY_M = -0.2

#: ../shared/docs/operations.md, "Reference numbers (measured)": historical flood days, squared
#: deficit and dry hours of the non-leap test years the current controller runs (a leap year's
#: row there indexes the demand by the 366-day year; lario reads 29 February as 28 February).
REFERENCE = {2007: (0, 4886, 1548), 2009: (0, 843, 2789), 2010: (3, 1021, 0)}
#: The same table's "no-forecast rule" columns (flood days, squared deficit, dry hours), the rule
#: the controller's `sop` strategy is, with its 2 mm margin.
RULE_REFERENCE = {2007: (0, 6161, 2), 2009: (136, 487, 0), 2010: (140, 191, 0)}
SOP_MARGIN_M = 0.002


def _curves(level: float) -> tuple[float, float]:
    """(minimum, maximum) release at `level` (lake-como-model.md §3.3)."""
    c, alpha, beta = RATING
    rating = c * max(level - alpha, 0.0) ** beta
    slope, intercept, top = LINEAR
    low = 0.0 if level <= H0_M else (MEF_M3S if level <= FREE_SPILL_M else rating)
    high = 0.0 if level <= H0_M else (slope * level + intercept if level <= top else rating)
    return low, high


def _from_the_record(year: int, data_dir) -> dict:
    """The historical year from the record alone: s += 3600 (q - r) in hourly sub-steps with
    r = min(max_release, max(min_release, u)) re-clipped every hour, u the day's release and q
    the day's inflow; the objectives as the Polimi simulator defines them."""
    first, last = dt.date(year, 1, 1), dt.date(year, 12, 31)
    inflow = lake_data.daily("inflow", first, last, data_dir)
    release = lake_data.daily("demand", first, last, data_dir)
    storage = AREA_M2 * (lake_data.daily("level", first, first, data_dir)[0] - H0_M)
    demand = np.loadtxt(data_dir / "lakecomo_polimi" / "comoDemand.txt")
    levels, squared = [], []
    for day, (q, u) in enumerate(zip(inflow, release)):
        released = []
        for _ in range(24):
            low, high = _curves(storage / AREA_M2 + H0_M)
            r = min(high, max(low, u))
            storage += 3600.0 * (q - r)
            released.append(r)
            levels.append(storage / AREA_M2 + H0_M)
        date = first + dt.timedelta(days=day)
        cumulative = (0, 31, 59, 90, 120, 151, 181, 212, 243, 273, 304, 334)[date.month - 1]
        doy = cumulative + (min(date.day, 28) if date.month == 2 else date.day)
        deficit = max(demand[doy - 1] - max(np.mean(released) - MEF_M3S, 0.0), 0.0)
        squared.append(((2.0 if 121 <= doy <= 243 else 1.0) * deficit) ** 2)
    levels = np.array(levels)
    return {"levels": levels, "flood_days": int((levels[23::24] > FLOOD_M).sum()),
            "squared_deficit": float(np.mean(squared)), "dry_hours": int((levels < DRY_M).sum()),
            "flood_hours": int((levels > FLOOD_M).sum())}


def _rule_from_the_record(first: dt.date, days: int, level_start_m: float, data_dir, by_366: bool = False) -> dict:
    """The no-forecast rule from the record alone: each hour u = clip(max(min(w, q_last +
    A (h - h_D - margin)/3600), MEF), min_release(h), max_release(h)) from the level h at the hour's
    start and the last hour's inflow q_last (the day before's at the start), then the hour's mass
    balance with r = min(max_release, max(min_release, u)); J of the paper's eq. non-linear cost
    (c_d = 1000). The demand is comoDemand.txt by the 365-day year (29 February read as 28
    February, as lario does), or by the 366-day year (`by_366`, as operations.md's reference)."""
    inflow = lake_data.daily("inflow", first, first + dt.timedelta(days=days - 1), data_dir)
    q_last = lake_data.daily("inflow", first - dt.timedelta(days=1), first - dt.timedelta(days=1), data_dir)[0]
    storage = AREA_M2 * (level_start_m - H0_M)
    demand = np.loadtxt(data_dir / "lakecomo_polimi" / "comoDemand.txt")
    levels, decisions, cost = [], [], 0.0
    for day, q in enumerate(inflow):
        date = first + dt.timedelta(days=day)
        cumulative = (0, 31, 59, 90, 120, 151, 181, 212, 243, 273, 304, 334)[date.month - 1]
        doy = (min(date.timetuple().tm_yday, 365) if by_366
               else cumulative + (min(date.day, 28) if date.month == 2 else date.day))
        w = demand[doy - 1]
        for _ in range(24):
            level = storage / AREA_M2 + H0_M
            low, high = _curves(level)
            cap = q_last + AREA_M2 * (level - DRY_M - SOP_MARGIN_M) / 3600.0
            u = min(high, max(low, max(min(w, cap), MEF_M3S)))
            r = min(high, max(low, u))
            storage += 3600.0 * (q - r)
            decisions.append(u)
            levels.append(storage / AREA_M2 + H0_M)
            cost += 1000.0 * max(DRY_M - levels[-1], 0.0) + max(w - r, 0.0)
            q_last = q
    return {"levels": np.array(levels), "decisions": np.array(decisions), "cost": cost}


def _sop(year: int, controller_fmu, reservoir_fmu):
    case = cases.calendar_year(year)
    return run_closed_loop(controller_fmu, reservoir_fmu, "sop", case.inflow_m3s, case.hours,
                           level_start_m=case.level_start_m, start=case.start, progress=False,
                           previous_inflow_m3s=case.previous_inflow_m3s)


@pytest.mark.parametrize("year", sorted(RULE_REFERENCE))
def test_the_sop_strategy_reproduces_the_no_forecast_rule_rows(year, controller_fmu, reservoir_fmu, lake_data_dir):
    assert defaults.start_value(controller_fmu, "sop_margin") == SOP_MARGIN_M
    m = _sop(year, controller_fmu, reservoir_fmu).metrics()
    flood_days, squared_deficit, dry_hours = RULE_REFERENCE[year]
    assert m["days"] == 365 and m["flood_days"] == flood_days and m["dry_hours"] == dry_hours
    assert round(m["squared_deficit"]) == squared_deficit


def test_a_sop_year_recomputed_from_the_record_alone_matches_the_fmu_run(controller_fmu, reservoir_fmu,
                                                                          lake_data_dir):
    year = 2009  # a flood year (136 flood days under the rule) with the rule near the dry level in spring
    first = dt.date(year, 1, 1)
    independent = _rule_from_the_record(first, 365, cases.observed_level(first), lake_data_dir)
    result = _sop(year, controller_fmu, reservoir_fmu)
    assert np.allclose(result.columns["release_decision_m3s"], independent["decisions"], rtol=0, atol=1e-7)
    assert np.allclose(result.columns["level_m"], independent["levels"], rtol=0, atol=1e-9)


def test_the_sop_paper_case_is_the_reference_rule_up_to_the_leap_day(controller_fmu, reservoir_fmu, lake_data_dir):
    # operations.md: on the paper's case the no-forecast rule has J = 29 529 and 0 dry hours, with
    # the demand by the 366-day year; lario reads 29 February as 28 February (as for the historical
    # paper case below), and the rule follows the demand, so its J is the recomputation by lario's
    # calendar.
    case = cases.paper_case(reservoir_fmu, defaults.default_experiment(controller_fmu).steps, 0)
    m = run_closed_loop(controller_fmu, reservoir_fmu, "sop", case.inflow_m3s, case.hours, progress=False,
                        previous_inflow_m3s=case.previous_inflow_m3s).metrics()
    start, level_start = defaults.start_date(reservoir_fmu).date(), defaults.start_value(reservoir_fmu, "level_start")
    ours = _rule_from_the_record(start, case.hours // 24, level_start, lake_data_dir)
    reference = _rule_from_the_record(start, case.hours // 24, level_start, lake_data_dir, by_366=True)
    assert m["dry_hours"] == 0
    assert m["cumulative_cost"] == pytest.approx(ours["cost"], rel=1e-9)
    assert round(reference["cost"]) == 29529


def _historical(year: int, controller_fmu, reservoir_fmu):
    case = cases.calendar_year(year)
    release = cases.observed_release(case.start, case.hours)
    return run_closed_loop(controller_fmu, reservoir_fmu, HISTORICAL, case.inflow_m3s, case.hours,
                           level_start_m=case.level_start_m, start=case.start, release_schedule_m3s=release,
                           progress=False, previous_inflow_m3s=case.previous_inflow_m3s)


@pytest.mark.parametrize("year", sorted(REFERENCE))
def test_the_historical_release_reproduces_the_reference_rows(year, controller_fmu, reservoir_fmu, lake_data_dir):
    result = _historical(year, controller_fmu, reservoir_fmu)
    m = result.metrics()
    flood_days, squared_deficit, dry_hours = REFERENCE[year]
    assert m["days"] == 365 and m["flood_days"] == flood_days and m["dry_hours"] == dry_hours
    assert round(m["squared_deficit"]) == squared_deficit
    # The run names its window and started from the level observed on 1 January.
    assert result.window == f"{year}-01-01 + 365 d"
    assert m["storage_start_m3"] == pytest.approx(
        defaults.start_value(reservoir_fmu, "area") * (cases.observed_level(dt.date(year, 1, 1)) - H0_M))


def test_a_year_recomputed_from_the_record_alone_matches_the_fmu_run(controller_fmu, reservoir_fmu, lake_data_dir):
    # 2010: flood days, deficits and no dry hour.
    year = 2010
    independent = _from_the_record(year, lake_data_dir)
    result = _historical(year, controller_fmu, reservoir_fmu)
    m = result.metrics()
    assert np.allclose(result.columns["level_m"], independent["levels"], rtol=0, atol=1e-9)
    for key in ("flood_days", "dry_hours", "flood_hours"):
        assert m[key] == independent[key], key
    assert m["squared_deficit"] == pytest.approx(independent["squared_deficit"], rel=1e-9)
    # The demand the metric used is comoDemand.txt by day of the year, as the controller's.
    demand = np.loadtxt(lake_data_dir / "lakecomo_polimi" / "comoDemand.txt")
    assert result.columns["demand_m3s"][24 * 150] == demand[150]
    assert paths.data_dir() == lake_data_dir


def test_the_historical_paper_case_reproduces_the_reference_up_to_the_leap_day(controller_fmu, reservoir_fmu,
                                                                               lake_data_dir):
    # operations.md: on the paper's case the historical regulation has J = 123 972 and 1 424 dry
    # hours. Jan-Mar 2000 holds 29 February: lario reads it as 28 February (the controller's
    # demand table by day_of_year_365), the reference's demand by the 366-day year is one day
    # later from 1 March. The dry hours do not depend on it; J with that demand is the reference's.
    case = cases.paper_case(reservoir_fmu, defaults.default_experiment(controller_fmu).steps, 0)
    start = defaults.start_date(reservoir_fmu)
    result = run_closed_loop(controller_fmu, reservoir_fmu, HISTORICAL, case.inflow_m3s, case.hours,
                             release_schedule_m3s=cases.observed_release(start, case.hours), progress=False,
                             previous_inflow_m3s=case.previous_inflow_m3s)
    m = result.metrics()
    assert m["dry_hours"] == 1424
    table = np.loadtxt(lake_data_dir / "lakecomo_polimi" / "comoDemand.txt")
    by_366 = np.array([table[min((start + dt.timedelta(hours=k)).timetuple().tm_yday, 365) - 1]
                       for k in range(case.hours)])
    columns = result.columns
    j_366 = m["dry_cost"] + np.maximum(by_366 - columns["release_m3s"], 0.0).sum()
    assert round(j_366) == 123972
    assert m["cumulative_cost"] > j_366  # lario's demand from 1 March is the day before's
