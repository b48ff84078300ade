"""The Lake Como record as numpy arrays (the same files the Rust side reads), and the record's
split into training and test years, read from the files themselves (the test years are the rows
of water_inflow_test.csv).

The year-by-day gym4real files have a header `year,0,...,365`, one row per year in no order,
leap years with 366 values and other years with 365 plus a trailing nan (SOURCE.md, section A).
"""

from __future__ import annotations

import csv
import datetime as dt
import functools
from pathlib import Path

import numpy as np

from .paths import data_dir

#: The quantities of the record: daily mean inflow and observed release [m3/s], daily level [m].
#: The release files are named `water_demand_*` (they close the mass balance: SOURCE.md §A).
QUANTITIES = ("inflow", "level", "demand")
SPLITS = ("train", "test")


def data_available(directory: Path | None = None) -> bool:
    """Whether the data folder (default: paths.data_dir()) holds the gym4real record."""
    return ((directory or data_dir()) / "gym4real" / "water_inflow_train.csv").is_file()


def _leap(year: int) -> bool:
    return year % 4 == 0 and (year % 100 != 0 or year % 400 == 0)


def _year_rows(path: Path) -> dict[int, np.ndarray]:
    return _read_year_rows(str(path), path.stat().st_mtime_ns)


@functools.lru_cache(maxsize=None)
def _read_year_rows(path: str, mtime_ns: int) -> dict[int, np.ndarray]:
    rows = {}
    with open(path, newline="") as handle:
        reader = csv.reader(handle)
        next(reader)
        for row in reader:
            if not row:
                continue
            year = int(float(row[0]))
            days = 366 if _leap(year) else 365
            rows[year] = np.array([float(x) for x in row[1 : 1 + days]])
    return rows


def _path(directory: Path, quantity: str, split: str) -> Path:
    if quantity not in QUANTITIES:
        raise ValueError(f"unknown quantity {quantity!r}; the record holds {', '.join(QUANTITIES)}")
    return directory / "gym4real" / f"water_{quantity}_{split}.csv"


def _require(directory: Path) -> None:
    if not data_available(directory):
        raise FileNotFoundError(f"no Lake Como record at {directory} (set LARIO_DATA)")


def record_test_years(directory: Path | None = None) -> tuple[int, ...]:
    """The gym4real test years (the rows of water_inflow_test.csv), in order."""
    directory = directory or data_dir()
    _require(directory)
    return tuple(sorted(_year_rows(_path(directory, "inflow", "test"))))


def record_years(directory: Path | None = None) -> tuple[int, ...]:
    """Every year of the record (training and test rows), in order."""
    directory = directory or data_dir()
    _require(directory)
    return tuple(sorted({y for split in SPLITS for y in _year_rows(_path(directory, "inflow", split))}))


def training_years(directory: Path | None = None) -> tuple[int, ...]:
    """The record's years that are not test years."""
    test = set(record_test_years(directory))
    return tuple(y for y in record_years(directory) if y not in test)


def daily(quantity: str, first: dt.date, last: dt.date, directory: Path | None = None) -> np.ndarray:
    """Daily values of `quantity` (inflow, level or demand = observed release) from first to
    last. KeyError naming the year when the record has no such year."""
    directory = directory or data_dir()
    rows = {}
    for split in SPLITS:
        rows.update(_year_rows(_path(directory, quantity, split)))
    values = []
    day = first
    while day <= last:
        if day.year not in rows:
            raise KeyError(day.year)
        values.append(rows[day.year][day.timetuple().tm_yday - 1])
        day += dt.timedelta(days=1)
    return np.array(values)


def finite_daily(quantity: str, first: dt.date, last: dt.date, directory: Path | None = None) -> np.ndarray:
    """`daily`, with a ValueError naming the first day the record lacks (outside its years, or
    a missing value) instead of a KeyError or a NaN."""
    try:
        values = daily(quantity, first, last, directory)
    except KeyError as missing:
        years = record_years(directory)
        raise ValueError(f"the record ({years[0]}-{years[-1]}) has no {quantity} for {missing.args[0]} "
                         f"(wanted {first} to {last})") from None
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise ValueError(f"the record has no {quantity} value on {first + dt.timedelta(days=int(bad[0]))} "
                         f"({bad.size} missing between {first} and {last})")
    return values
