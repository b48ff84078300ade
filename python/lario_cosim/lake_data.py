"""The Lake Como record as numpy arrays (the same files the Rust side reads).

The year-by-day gym4real files have a header `year,0,...,365`, one row per year in no order,
leap years with 366 values and other years with 365 plus a trailing nan (SOURCE.md, section A).
"""

from __future__ import annotations

import csv
import datetime as dt
from pathlib import Path

import numpy as np

from .paths import data_dir


def data_available(directory: Path | None = None) -> bool:
    """Whether the data folder (default: paths.data_dir()) holds the gym4real record."""
    return ((directory or data_dir()) / "gym4real" / "water_inflow_train.csv").is_file()


def _year_rows(path: Path) -> dict[int, np.ndarray]:
    rows = {}
    with open(path, newline="") as handle:
        reader = csv.reader(handle)
        next(reader)
        for row in reader:
            if not row:
                continue
            year = int(float(row[0]))
            days = 366 if (year % 4 == 0 and (year % 100 != 0 or year % 400 == 0)) else 365
            rows[year] = np.array([float(x) for x in row[1 : 1 + days]])
    return rows


def daily(quantity: str, first: dt.date, last: dt.date, directory: Path | None = None) -> np.ndarray:
    """Daily values of `quantity` (inflow, level or demand = observed release) from first to last."""
    directory = directory or data_dir()
    rows = {}
    for split in ("train", "test"):
        rows.update(_year_rows(directory / "gym4real" / f"water_{quantity}_{split}.csv"))
    values = []
    day = first
    while day <= last:
        values.append(rows[day.year][day.timetuple().tm_yday - 1])
        day += dt.timedelta(days=1)
    return np.array(values)
