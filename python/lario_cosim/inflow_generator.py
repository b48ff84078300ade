"""A stochastic daily inflow generator for the Monte Carlo campaign, fitted on the record's
training years and independent of the controller's scenario models.

A seasonal AR model on the log daily inflow (the 365-day year of the Polimi tables: 29 February
is read as 28 February):

    ln q_t = mu(d_t) + sigma(d_t) * (z_t + w(m_t, k_t)),
    z_t    = phi_1 z_{t-1} + ... + phi_p z_{t-p} + e_t,

- mu(d), sigma(d)^2: Fourier series in the day of the year d (4 and 3 harmonics), fitted by least
  squares to ln q and to its squared deviation from mu;
- w(m, k): the mean standardized anomaly per month m and weekday k (the upstream hydropower's
  weekly cycle, Saturday and Sunday lower, strongest in winter);
- z: AR(p) by Yule-Walker on the contiguous runs of training years, p = 5;
- e_t: drawn from the fit's own innovations within +-15 days of the calendar day (a seasonal
  bootstrap: the innovations are skewed and heavy-tailed), scaled per month so that the
  simulated z has that month's variance (one AR over the year is more persistent than winter's
  noisier days: unscaled, the Jan-Mar standard deviation came out 15 % high).

The choices were made on the Jan-Mar statistics of the training years the model is fitted on
(4 seeds x 60 realizations each): AR(3) gave a lag-7 autocorrelation 15 % low, AR(6) 11 % high,
AR(5) every statistic within 5 %; a periodic AR (coefficients per month) matched the log-space
statistics but gave a lag-1 autocorrelation 26 % low in m3/s.

A realization starts from z = 0 sixty days before its first day (a burn-in to the model's
stationary state) and holds each day's value for its 24 hours, as the record and the Reservoir's
table are held. `window_statistics` gives the statistics the report compares with the record.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass

import numpy as np

#: Cumulative days before each month of the 365-day year.
_CUMULATIVE_DAYS = (0, 31, 59, 90, 120, 151, 181, 212, 243, 273, 304, 334)
#: Harmonics of the seasonal mean and variance.
MEAN_HARMONICS = 4
VARIANCE_HARMONICS = 3
#: AR order of the standardized anomalies.
DEFAULT_ORDER = 5
#: Half-width of the seasonal innovation pool, days.
POOL_HALF_WIDTH_DAYS = 15
#: Days simulated before a realization's first day.
BURN_IN_DAYS = 60


def day_of_year_365(date: dt.date) -> int:
    """1..365, 29 February as 28 February (lario::time::day_of_year_365)."""
    day = min(date.day, 28) if date.month == 2 else date.day
    return _CUMULATIVE_DAYS[date.month - 1] + day


def _month_of_day(day: int) -> int:
    """The month (1..12) of a day of the 365-day year."""
    return int(np.searchsorted(_CUMULATIVE_DAYS, day, side="left"))


def _fourier(days: np.ndarray, harmonics: int) -> np.ndarray:
    angle = 2.0 * np.pi * (np.asarray(days, dtype=float) - 1.0) / 365.0
    columns = [np.ones_like(angle)]
    for k in range(1, harmonics + 1):
        columns += [np.sin(k * angle), np.cos(k * angle)]
    return np.stack(columns, axis=1)


def _yule_walker(runs: list[np.ndarray], order: int) -> np.ndarray:
    """phi from the autocovariances pooled over runs (zero-mean series, 1/n form)."""
    n = sum(len(r) for r in runs)
    gamma = np.array([sum(float(np.dot(r[h:], r[: len(r) - h])) for r in runs) / n for h in range(order + 1)])
    toeplitz = np.array([[gamma[abs(i - j)] for j in range(order)] for i in range(order)])
    return np.linalg.solve(toeplitz, gamma[1:])


@dataclass(frozen=True)
class SeasonalLogAR:
    """The fitted generator (see the module docstring)."""

    mean_coefficients: np.ndarray
    variance_coefficients: np.ndarray
    #: w(m, k): 12 months x 7 weekdays (Monday = 0).
    weekday_effect: np.ndarray
    phi: np.ndarray
    innovations: np.ndarray
    #: Day of the year of each innovation.
    innovation_days: np.ndarray
    #: The factor of the innovations drawn in each month (see `fit`).
    innovation_scale: np.ndarray
    #: The years it was fitted on.
    years: tuple[int, ...]
    #: What the years are ("the record's training years", ...).
    source: str

    @classmethod
    def fit(cls, daily: dict[int, np.ndarray], source: str, order: int = DEFAULT_ORDER) -> "SeasonalLogAR":
        """Fits the model on whole calendar years: `daily[year]` holds 365 or 366 values from
        1 January. Consecutive years form one run (the AR spans the new year); a missing year
        starts a new run."""
        if len(daily) < 2:
            raise ValueError("the generator needs at least 2 years of daily inflow")
        years = sorted(daily)
        dates, values = [], []
        for year in years:
            series = np.asarray(daily[year], dtype=float)
            if series.size not in (365, 366) or not np.isfinite(series).all() or (series <= 0).any():
                raise ValueError(f"year {year}: need 365 or 366 positive finite daily values")
            dates += [dt.date(year, 1, 1) + dt.timedelta(days=i) for i in range(series.size)]
            values.append(series)
        log_q = np.log(np.concatenate(values))
        doy = np.array([day_of_year_365(d) for d in dates])
        month = np.array([d.month for d in dates])
        weekday = np.array([d.weekday() for d in dates])
        mean_coefficients = np.linalg.lstsq(_fourier(doy, MEAN_HARMONICS), log_q, rcond=None)[0]
        deviation = log_q - _fourier(doy, MEAN_HARMONICS) @ mean_coefficients
        variance_coefficients = np.linalg.lstsq(_fourier(doy, VARIANCE_HARMONICS), deviation**2, rcond=None)[0]
        sigma = np.sqrt(np.maximum(_fourier(doy, VARIANCE_HARMONICS) @ variance_coefficients, 1e-6))
        standardized = deviation / sigma
        weekday_effect = np.zeros((12, 7))
        for m in range(12):
            for k in range(7):
                selected = (month == m + 1) & (weekday == k)
                weekday_effect[m, k] = standardized[selected].mean() if selected.any() else 0.0
        anomaly = standardized - weekday_effect[month - 1, weekday]
        # Runs of consecutive years.
        year_of = np.array([d.year for d in dates])
        runs, start = [], 0
        for i in range(1, len(dates) + 1):
            if i == len(dates) or year_of[i] - year_of[i - 1] > 1:
                runs.append(np.arange(start, i))
                start = i
        phi = _yule_walker([anomaly[r] for r in runs], order)
        innovations, innovation_days = [], []
        for r in runs:
            x = anomaly[r]
            for t in range(order, len(x)):
                innovations.append(x[t] - phi @ x[t - order : t][::-1])
                innovation_days.append(doy[r][t])
        innovations, innovation_days = np.array(innovations), np.array(innovation_days)
        innovations -= innovations.mean()
        # One AR over the year, but each month's innovations scaled so that the simulated
        # anomalies have that month's variance: Var(z) = Σψ_j² Var(e) for a stationary AR.
        psi = np.zeros(400)
        psi[0] = 1.0
        for j in range(1, psi.size):
            psi[j] = sum(phi[i] * psi[j - 1 - i] for i in range(min(order, j)))
        gain = float(np.sum(psi**2))
        scale = np.ones(12)
        innovation_month = np.array([_month_of_day(d) for d in innovation_days])
        for m in range(12):
            wanted = anomaly[month == m + 1].var()
            scale[m] = np.sqrt(wanted / (gain * innovations[innovation_month == m + 1].var()))
        return cls(mean_coefficients, variance_coefficients, weekday_effect, phi, innovations, innovation_days,
                   scale, tuple(years), source)

    def simulate(self, first_day: dt.date, days: int, rng: np.random.Generator) -> np.ndarray:
        """`days` daily inflows from `first_day` [m3/s]."""
        order = len(self.phi)
        dates = [first_day + dt.timedelta(days=i) for i in range(-BURN_IN_DAYS, days)]
        doy = np.array([day_of_year_365(d) for d in dates])
        month = np.array([d.month for d in dates])
        weekday = np.array([d.weekday() for d in dates])
        pools = {}
        z = np.zeros(len(dates) + order)
        for i, d in enumerate(doy):
            if d not in pools:
                distance = np.abs((self.innovation_days - d + 182) % 365 - 182)
                pools[d] = self.innovations[distance <= POOL_HALF_WIDTH_DAYS]
            pool = pools[d]
            e = pool[rng.integers(pool.size)] * self.innovation_scale[month[i] - 1]
            z[order + i] = self.phi @ z[i : order + i][::-1] + e
        mu = _fourier(doy, MEAN_HARMONICS) @ self.mean_coefficients
        sigma = np.sqrt(np.maximum(_fourier(doy, VARIANCE_HARMONICS) @ self.variance_coefficients, 1e-6))
        q = np.exp(mu + sigma * (z[order:] + self.weekday_effect[month - 1, weekday]))
        return q[BURN_IN_DAYS:]


#: The statistics of a set of daily windows the report compares, with their labels.
STATISTICS = {"mean": "mean [m3/s]", "sd": "standard deviation [m3/s]", "lag1": "lag-1 day autocorrelation",
              "lag7": "lag-7 day autocorrelation", "month1": "mean of days 1-31 [m3/s]",
              "month2": "mean of days 32-59 [m3/s]", "month3": "mean of days 60-90 [m3/s]"}


def window_statistics(windows: list[np.ndarray]) -> dict[str, float]:
    """Mean, standard deviation, lag-1 and lag-7 autocorrelation (pooled within windows) and the
    seasonal cycle (means of days 1-31, 32-59 and 60-90: January to March from 1 January) of
    daily windows of at least 90 days."""
    if not windows or any(len(w) < 90 for w in windows):
        raise ValueError("the statistics need windows of at least 90 days")
    windows = [np.asarray(w[:90], dtype=float) for w in windows]
    values = np.concatenate(windows)

    def autocorrelation(lag: int) -> float:
        a = np.concatenate([w[:-lag] for w in windows])
        b = np.concatenate([w[lag:] for w in windows])
        return float(np.corrcoef(a, b)[0, 1])

    return {"mean": float(values.mean()), "sd": float(values.std()), "lag1": autocorrelation(1),
            "lag7": autocorrelation(7), "month1": float(np.concatenate([w[:31] for w in windows]).mean()),
            "month2": float(np.concatenate([w[31:59] for w in windows]).mean()),
            "month3": float(np.concatenate([w[59:90] for w in windows]).mean())}
