"""The Monte Carlo campaign's realizations: the record's January-March windows of the test
years and draws of the daily generator, their statistics against the record, and their files.

- record windows (`record_realizations`): January-March of each test year from the day in
  1-7 January with the weekday of the controller's time 0 (so the weekly cycle of the inflow
  falls on the controller's weekdays), each with the level observed that day; the controller
  keeps its calendar and its history;
- generator draws (`generator_realizations`): `inflow_generator.SeasonalLogAR` fitted on the
  record's training years (`fit_generator`), without the data folder on the Reservoir FMU's
  bundled table;
- `realizations/<name>.csv`: each realization's true hourly inflow, hour -1 first, with its
  origin and start level in comment lines (drawn once, read back on every rerun).
"""

from __future__ import annotations

import csv
import datetime as dt
import os
from dataclasses import replace
from pathlib import Path
from typing import Iterable

import numpy as np

from .. import lake_data
from ..campaigns.store import CampaignError, write_atomic
from ..cases import Case, bundled_inflow, record_window
from ..inflow_generator import STATISTICS, SeasonalLogAR, window_statistics

#: A realization is a case on the controller's calendar (`cases.Case` with no `start`).
Realization = Case
#: Realizations' statistics within this relative distance of the record's are reported as matching.
STATISTICS_TOLERANCE = 0.15


def fit_generator(reservoir_fmu: Path, directory: Path | None = None) -> SeasonalLogAR:
    """The generator fitted on the record's training years; without the data folder, on the
    complete years of the Reservoir FMU's bundled inflow table (the synthetic default there)."""
    if lake_data.data_available(directory):
        daily = {y: lake_data.daily("inflow", dt.date(y, 1, 1), dt.date(y, 12, 31), directory)
                 for y in lake_data.training_years(directory)}
        years = lake_data.record_years(directory)
        return SeasonalLogAR.fit(daily, f"the record's {len(daily)} training years "
                                        f"({years[0]}-{years[-1]} without the test years)")
    days, values, origin = bundled_inflow(reservoir_fmu)
    by_year: dict[int, list[float]] = {}
    for day, value in zip(days, values):
        by_year.setdefault(day.year, []).append(float(value))
    daily = {y: np.array(v) for y, v in by_year.items() if len(v) in (365, 366)}
    return SeasonalLogAR.fit(daily, f"the {len(daily)} complete years of the Reservoir FMU's bundled table ({origin})")


def generator_realizations(generator: SeasonalLogAR, count: int, length: int, seed: int,
                           start: dt.date) -> list[Realization]:
    """`count` hourly realizations of `length` hours from `start` (the controller's time 0),
    each day's value held for its hours; hour -1 is the day before `start`."""
    if count < 0 or length < 1:
        raise CampaignError(f"need count >= 0 and length >= 1 (got {count}, {length})")
    rng = np.random.default_rng(seed)
    days = -(-length // 24) + 1
    realizations = []
    for i in range(count):
        daily = generator.simulate(start - dt.timedelta(days=1), days, rng)
        realizations.append(Realization(f"generator-{i:03d}", "generator", np.repeat(daily[1:], 24)[:length],
                                        float(daily[0])))
    return realizations


def record_start(year: int, weekday: int) -> dt.date:
    """The day in 1-7 January of `year` with `weekday` (Monday = 0)."""
    first = dt.date(year, 1, 1)
    return first + dt.timedelta(days=(weekday - first.weekday()) % 7)


def record_realizations(length: int, years: Iterable[int] | None = None, directory: Path | None = None,
                        weekday: int = dt.date(2000, 1, 1).weekday()) -> list[Realization]:
    """The observed inflow of each year (default: the record's test years) from
    `record_start(year, weekday)` (the controller's time 0 is a Saturday, 2000-01-01), daily
    values held for each hour, with the level observed that day.

    The controller keeps its calendar (FMI time 0 = 2000-01-01) and its 1999 history: a test
    year is used as one more plausible Jan-Mar inflow, on the controller's weekdays.
    """
    # The record's window from that day (cases.record_window), on the controller's calendar.
    return [replace(record_window(record_start(year, weekday), length, 0, f"record-{year}", directory), start=None,
                    hours=None)
            for year in (lake_data.record_test_years(directory) if years is None else years)]


def realization_statistics(realizations: list[Realization]) -> dict[str, dict[str, float]]:
    """`window_statistics` of the first 90 days of the realizations of each origin (the day's
    value of each held day)."""
    by_origin: dict[str, list[np.ndarray]] = {}
    for r in realizations:
        if len(r.inflow_m3s) >= 90 * 24:
            by_origin.setdefault(r.origin, []).append(r.inflow_m3s[: 90 * 24 : 24])
    return {origin: window_statistics(windows) for origin, windows in by_origin.items()}


def record_statistics(years: Iterable[int], directory: Path | None = None) -> dict[str, float]:
    """`window_statistics` of the record's first 90 days from 1 January of each year."""
    return window_statistics([lake_data.daily("inflow", dt.date(y, 1, 1), dt.date(y, 3, 31), directory)[:90]
                              for y in years])


def save_realization(realization: Realization, directory: Path) -> None:
    """Writes DIR/<name>.csv: `hour,inflow_m3s`, hour -1 first; the origin and the start level
    in comment lines."""
    directory.mkdir(parents=True, exist_ok=True)
    level = "" if realization.level_start_m is None else repr(realization.level_start_m)
    lines = [f"# origin: {realization.origin}", f"# level_start_m: {level}", "hour,inflow_m3s",
             f"-1,{realization.previous_inflow_m3s!r}"]
    lines += [f"{k},{float(v)!r}" for k, v in enumerate(realization.inflow_m3s)]
    write_atomic(directory / f"{realization.name}.csv", "\n".join(lines) + "\n")


def load_realization(path: Path) -> Realization:
    lines = path.read_text().splitlines()
    origin = lines[0].removeprefix("# origin: ")
    level = lines[1].removeprefix("# level_start_m: ").strip()
    values = [float(line.split(",")[1]) for line in lines[3:]]
    return Realization(path.stem, origin, np.asarray(values[1:]), values[0], float(level) if level else None)



def statistics_rows(realizations: list[Realization], directory: Path | None = None) -> list[dict]:
    """One row per statistic: the realizations' of each origin, the record's training and test
    years' (where the data folder is), and each origin's relative difference from the training
    years'."""
    by_origin = realization_statistics(realizations)
    if not by_origin:
        return []
    references = {}
    if lake_data.data_available(directory):
        references = {"record training years": record_statistics(lake_data.training_years(directory), directory),
                      "record test years": record_statistics(lake_data.record_test_years(directory), directory)}
    rows = []
    for key, label in STATISTICS.items():
        row = {"statistic": key, "label": label}
        row.update({name: stats[key] for name, stats in references.items()})
        for origin, stats in by_origin.items():
            row[origin] = stats[key]
            for name, reference in references.items():
                row[f"{origin} vs {name.removeprefix('record ')}"] = stats[key] / reference[key] - 1.0
        rows.append(row)
    return rows


def _windows(realizations: list[Realization], origin: str) -> list[np.ndarray]:
    """The first 90 daily values of the realizations of `origin` that are that long."""
    return [r.inflow_m3s[: 90 * 24 : 24] for r in realizations if r.origin == origin and len(r.inflow_m3s) >= 90 * 24]


def _autocorrelations(windows: list[np.ndarray], lags: range) -> list[float]:
    """Autocorrelation of daily windows at each lag, pooled within windows (as window_statistics)."""
    out = []
    for lag in lags:
        a = np.concatenate([w[:-lag] for w in windows])
        b = np.concatenate([w[lag:] for w in windows])
        out.append(float(np.corrcoef(a, b)[0, 1]))
    return out


def write_statistics(rows: list[dict], path: Path) -> None:
    columns = list(dict.fromkeys(k for row in rows for k in row))
    with open(path.with_name(path.name + ".part"), "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    os.replace(path.with_name(path.name + ".part"), path)
