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
