"""A synthetic ensemble inflow forecast from the Lake Como record, for the controller's ensemble
strategy (`strategy` = 4; docs/ensemble.md).

Member m of the ensemble issued at hour t of year Y is another year y_m's observed inflow for
the same calendar dates (t .. t + H - 1 h, daily values held hourly, as the Reservoir FMU holds
its table), rescaled to the current level of flow:

    q_m(t + i) = r_m(t) * q_{y_m}(date(t + i) shifted to year y_m),
    r_m(t) = clip(mean of q_Y over the 7 days ending with the day of the last measured hour,
                  / mean of q_{y_m} over the same 7 dates, 1/4, 4).

The 7-day means smooth the day-to-day noise of one day's ratio; the clip keeps a dry member year
with a near-zero week from blowing up. 29 February maps to 28 February in a common year. The
members are the `members` years before Y (1950-1999 for Y = 2000 with 50 members), so no member
comes from the simulated year or later; all members are equally likely (weight 1), or, with
`weighting="analog"`, weighted by how close their raw ratio is to 1 (exp(-ln(r)^2 / (2 * 0.5^2))),
so that years whose flow matched the current week count more.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import lake_data

#: The most members the controller takes (ENSEMBLE_MEMBERS_MAX in src/controller/config.rs,
#: the upper bound of its `ensemble_members` parameter).
MEMBERS_MAX = 50
#: Days of the window whose mean inflow sets a member's rescaling ratio.
RATIO_WINDOW_DAYS = 7
#: The rescaling ratio is clipped to [1/RATIO_CLIP, RATIO_CLIP].
RATIO_CLIP = 4.0
#: The spread of ln(ratio) of the analog weighting.
ANALOG_SIGMA = 0.5
WEIGHTINGS = ("equal", "analog")


def _same_date(day: dt.date, year: int) -> dt.date:
    """`day` in `year` (29 February becomes 28 February in a common year)."""
    try:
        return day.replace(year=year)
    except ValueError:
        return day.replace(year=year, day=28)


@dataclass
class SyntheticEnsemble:
    """The ensemble of a run: `forecast(k)` is the ensemble issued at hour k after `start`."""

    start: dt.datetime
    horizon: int
    years: list[int]
    #: Daily inflow of the simulated year from RATIO_WINDOW_DAYS before start [m3/s].
    current: np.ndarray
    #: Daily inflow of each member year on the same dates, members x days [m3/s].
    member_days: np.ndarray
    weighting: str = "equal"

    def _day_index(self, hour: int) -> int:
        """Index into the daily arrays of the day of hour `hour` after start."""
        first = self.start.date() - dt.timedelta(days=RATIO_WINDOW_DAYS)
        return ((self.start + dt.timedelta(hours=hour)).date() - first).days

    def ratios(self, k: int) -> np.ndarray:
        """The raw (unclipped) ratio of each member at hour k: the current 7-day mean over the
        member year's, the 7 days ending with the day of the last measured hour (k - 1)."""
        last = self._day_index(k - 1)
        window = slice(last - RATIO_WINDOW_DAYS + 1, last + 1)
        now = float(np.mean(self.current[window]))
        then = np.mean(self.member_days[:, window], axis=1)
        return now / np.maximum(then, 1e-9)

    def forecast(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(members x horizon inflow [m3/s], members weights) of the ensemble issued at hour k."""
        raw = self.ratios(k)
        ratio = np.clip(raw, 1.0 / RATIO_CLIP, RATIO_CLIP)
        days = [self._day_index(k + i) for i in range(self.horizon)]
        paths = ratio[:, None] * self.member_days[:, days]
        if self.weighting == "analog":
            weights = np.exp(-np.log(np.maximum(raw, 1e-12)) ** 2 / (2 * ANALOG_SIGMA**2))
            if not np.any(weights > 0):
                weights = np.ones(len(self.years))
        else:
            weights = np.ones(len(self.years))
        return paths, weights


def synthetic_ensemble(start: dt.datetime, hours: int, horizon: int, members: int = MEMBERS_MAX,
                       weighting: str = "equal", directory: Path | None = None) -> SyntheticEnsemble:
    """The ensemble of a run of `hours` steps from `start` with horizon `horizon`, from the
    record in `directory` (default the data folder, LARIO_DATA): `members` member years, the
    years before start's. ValueError if the record is missing or too short."""
    if not 1 <= members <= MEMBERS_MAX:
        raise ValueError(f"members must be 1 to {MEMBERS_MAX}, got {members}")
    if weighting not in WEIGHTINGS:
        raise ValueError(f"unknown ensemble weighting {weighting!r}; choose from {', '.join(WEIGHTINGS)}")
    if not lake_data.data_available(directory):
        raise ValueError("the ensemble example needs the Lake Como record (the data folder, LARIO_DATA): "
                         "its members are other years of it")
    first = start.date() - dt.timedelta(days=RATIO_WINDOW_DAYS)
    last = (start + dt.timedelta(hours=hours + horizon)).date()
    years = list(range(start.year - members, start.year))
    dates = [first + dt.timedelta(days=d) for d in range((last - first).days + 1)]
    try:
        current = lake_data.daily("inflow", first, last, directory)
        member_days = []
        for y in years:
            shift = y - start.year
            lo, hi = _same_date(first, first.year + shift), _same_date(last, last.year + shift)
            values = lake_data.daily("inflow", lo, hi, directory)
            by_date = {lo + dt.timedelta(days=i): v for i, v in enumerate(values)}
            member_days.append([by_date[_same_date(d, d.year + shift)] for d in dates])
    except KeyError as missing:
        raise ValueError(f"the record has no year {missing} for the ensemble's members "
                         f"{years[0]}-{years[-1]}") from None
    member_days = np.array(member_days)
    if not (np.all(np.isfinite(member_days)) and np.all(member_days >= 0)):
        raise ValueError("the record holds a missing or negative inflow in the member years")
    return SyntheticEnsemble(start=start, horizon=horizon, years=years, current=current,
                             member_days=member_days, weighting=weighting)
