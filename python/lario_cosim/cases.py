"""The cases the studies run, defined once: a case is the true inflow of a window, the hour
before it, the level the lake starts from and the calendar time of FMI time 0.

- `paper_case`: the FMUs' own case, the inflow table bundled in the Reservoir FMU from its
  `start_date` (2000-01-01), from the Reservoir's `level_start`, on the FMUs' calendar;
- `record_window`: any window of the record from a given day, from the level observed that day,
  on the calendar of that day (the FMUs get it as their `start_date`);
- `calendar_year`: `record_window` of 1 January to 31 December of a year;
- the Monte Carlo and trade-off record windows of January-March of the test years keep the
  controller's calendar (`montecarlo.realizations.record_realizations`).

Daily values of the record and of the bundled table are held for each hour. `inflow_m3s[k]`
is the mean inflow of hour k from FMI time 0; a case holds its hours plus a look-ahead (the
oracle's horizon) where the record has them.
"""

from __future__ import annotations

import datetime as dt
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import defaults, lake_data

HOURS_PER_DAY = 24


@dataclass(frozen=True)
class Case:
    """One true inflow series. `level_start_m` None: the Reservoir's `level_start`; `start` None:
    the FMUs' `start_date` (their calendar is kept); `hours` None: the study's length (a window
    of the record knows its own)."""

    name: str
    origin: str
    inflow_m3s: np.ndarray
    previous_inflow_m3s: float
    level_start_m: float | None = None
    start: dt.datetime | None = None
    hours: int | None = None


def window_label(start: dt.datetime, hours: int) -> str:
    """A window as a run names it: `2000-01-01 + 90 d` (hours when not whole days)."""
    length = f"{hours // HOURS_PER_DAY} d" if hours % HOURS_PER_DAY == 0 else f"{hours} h"
    return f"{start:%Y-%m-%d}{'' if start.hour == 0 else f' {start:%H:%M}'} + {length}"


def days_covering(hours: int) -> int:
    """Days whose hours cover `hours` from a midnight."""
    return -(-hours // HOURS_PER_DAY)


# ---------------------------------------------------------------------------------------------
# The inflow table bundled in the Reservoir FMU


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
    before `start`, and the data origin, from the table bundled in the Reservoir FMU."""
    days, values, origin = bundled_inflow(reservoir_fmu)
    by_day = dict(zip((d.date() for d in days), values))
    series = []
    for h in range(-1, hours):
        day = (start + dt.timedelta(hours=h)).date()
        if day not in by_day:
            raise ValueError(f"the bundled inflow table has no value for {day}")
        series.append(by_day[day])
    return np.array(series[1:]), float(series[0]), origin


def paper_case(reservoir_fmu: Path, hours: int, lookahead: int) -> Case:
    """The paper's case: the inflow bundled in the Reservoir FMU from its start date, the
    Reservoir's `level_start`, the FMUs' calendar."""
    inflow, previous, origin = hourly_inflow(reservoir_fmu, defaults.start_date(reservoir_fmu), hours + lookahead)
    return Case("paper-2000", "paper" if origin == "observed" else origin, inflow, previous, hours=hours)


# ---------------------------------------------------------------------------------------------
# Windows of the record


def observed_level(day: dt.date, directory: Path | None = None) -> float:
    """The level observed on `day` [m] (the record's daily level)."""
    return float(lake_data.finite_daily("level", day, day, directory)[0])


def _record_end(directory: Path | None) -> dt.date:
    return dt.date(lake_data.record_years(directory)[-1], 12, 31)


def record_window(first: dt.date, hours: int, lookahead: int = 0, name: str | None = None,
                  directory: Path | None = None) -> Case:
    """The record from 00:00 of `first` for `hours` hours plus up to `lookahead` more (as far
    as the record goes), from the level observed on `first`, with `first` as the FMUs'
    calendar. ValueError naming the day when the record lacks one of the window's days."""
    if hours < 1:
        raise ValueError(f"a window needs at least one hour (got {hours})")
    last = first + dt.timedelta(days=days_covering(hours) - 1)
    wanted = min(first + dt.timedelta(days=days_covering(hours + lookahead) - 1), max(last, _record_end(directory)))
    daily = lake_data.finite_daily("inflow", first, wanted, directory)
    try:
        previous = float(lake_data.finite_daily("inflow", first - dt.timedelta(days=1), first - dt.timedelta(days=1),
                                                directory)[0])
    except ValueError:
        # The record's first day: the hour before it is taken as its own first day.
        previous = float(daily[0])
    hourly = np.repeat(daily, HOURS_PER_DAY)[: hours + lookahead]
    start = dt.datetime.combine(first, dt.time())
    return Case(name or f"record-{first:%Y-%m-%d}", "record", hourly, previous, observed_level(first, directory), start,
                hours)


def calendar_year(year: int, lookahead: int = 0, directory: Path | None = None) -> Case:
    """1 January to 31 December of `year` (`record_window`), named `year-<year>`."""
    first = dt.date(year, 1, 1)
    days = (dt.date(year + 1, 1, 1) - first).days
    return record_window(first, days * HOURS_PER_DAY, lookahead, f"year-{year}", directory)


def observed_release(start: dt.datetime, hours: int, directory: Path | None = None) -> np.ndarray:
    """The record's daily release (the `water_demand_*` files, the lake's outflow) held for each
    hour of `hours` from `start` (a midnight): the historical operator's decisions."""
    if start.hour or start.minute or start.second:
        raise ValueError(f"the historical release is daily: the window must start at 00:00 (got {start})")
    first = start.date()
    daily = lake_data.finite_daily("demand", first, first + dt.timedelta(days=days_covering(hours) - 1), directory)
    return np.repeat(daily, HOURS_PER_DAY)[:hours]
