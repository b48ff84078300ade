"""Replay the observed Jan-Mar 2000 through the Reservoir FMU (ideal actuator).

The observed daily inflow and the observed daily release (the gym4real files named
`water_demand`, which close the mass balance: SOURCE.md section A, check 1) drive the FMU hour by
hour from the observed level of 2000-01-01 (0.025 m); the simulated level is compared with the
observed level at the end of every day.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import defaults, lake_data, paths
from .closed_loop import run_plant

#: Seconds per hour: the replay steps the Reservoir hour by hour, as the record's daily values
#: are held for 24 hours.
HOUR_S = 3600.0


@dataclass
class ReplayResult:
    days: list[dt.date]
    observed_level_m: np.ndarray  # at the start of each day, plus the day after the last
    simulated_level_m: np.ndarray  # same instants
    inflow_m3s: np.ndarray
    release_m3s: np.ndarray
    synthetic: bool

    @property
    def error_m(self) -> np.ndarray:
        return self.simulated_level_m - self.observed_level_m

    def daily_increment_error_m(self) -> np.ndarray:
        """Error of each day's level change, each day restarted from the observed level."""
        observed_change = np.diff(self.observed_level_m)
        simulated_change = np.diff(self.simulated_level_m)
        return simulated_change - observed_change


def run_reservoir(
    fmu_path: Path,
    inflow_m3s: np.ndarray,
    release_m3s: np.ndarray,
    level_start_m: float,
    hours_per_value: int = 24,
    from_table: bool = False,
    progress: bool = True,
) -> np.ndarray:
    """Drives the Reservoir with ideal actuator through the master's plant loop
    (`closed_loop.run_plant`), each value held for `hours_per_value` hourly steps; returns the
    level at the start and after each value's span."""
    steps = len(release_m3s) * hours_per_value
    inflow = np.zeros(steps) if from_table else np.repeat(np.asarray(inflow_m3s, dtype=float), hours_per_value)
    columns, _, _ = run_plant(fmu_path, inflow, np.repeat(np.asarray(release_m3s, dtype=float), hours_per_value), steps,
                              level_start_m, HOUR_S,
                              reservoir_parameters={"ideal_actuator": True, "inflow_from_table": from_table},
                              bar={"desc": "replay", "unit": "h", "disable": not progress, "leave": False})
    return np.concatenate([[level_start_m], columns["level_m"][hours_per_value - 1 :: hours_per_value]])


def replay_2000(fmu_path: Path = paths.RESERVOIR_FMU, days: int = 91, progress: bool = True) -> ReplayResult:
    """The observed first `days` days of 2000 (91 = Jan-Mar, a leap year)."""
    first = dt.date(2000, 1, 1)
    last = first + dt.timedelta(days=days - 1)
    inflow = lake_data.daily("inflow", first, last)
    release = lake_data.daily("demand", first, last)
    observed = lake_data.daily("level", first, last + dt.timedelta(days=1))
    simulated = run_reservoir(fmu_path, inflow, release, float(observed[0]), progress=progress)
    return ReplayResult(
        days=[first + dt.timedelta(days=d) for d in range(days + 1)],
        observed_level_m=observed,
        simulated_level_m=simulated,
        inflow_m3s=inflow,
        release_m3s=release,
        synthetic=False,
    )


#: The synthetic replay's constant release [m3/s]: the January mean of the downstream demand
#: (src/data/synthetic.rs).
SYNTHETIC_RELEASE_M3S = 88.2


def synthetic_case(fmu_path: Path = paths.RESERVOIR_FMU, days: int = 30, progress: bool = True) -> ReplayResult:
    """Without the data folder: the bundled synthetic inflow table, a constant release
    (SYNTHETIC_RELEASE_M3S), from the Reservoir's `level_start`, no observed level."""
    release = np.full(days, SYNTHETIC_RELEASE_M3S)
    simulated = run_reservoir(fmu_path, np.zeros(days), release, defaults.start_value(fmu_path, "level_start"),
                              from_table=True, progress=progress)
    return ReplayResult(
        days=[dt.date(2000, 1, 1) + dt.timedelta(days=d) for d in range(days + 1)],
        observed_level_m=np.full(days + 1, np.nan),
        simulated_level_m=simulated,
        inflow_m3s=np.full(days, np.nan),
        release_m3s=release,
        synthetic=True,
    )


def plot(result: ReplayResult, path: Path, dry_level_m: float) -> None:
    """The simulated (and observed) level with the dry level `dry_level_m` (the Reservoir's)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(result.days, result.simulated_level_m, label="Reservoir FMU (ideal actuator)", lw=2)
    if not result.synthetic:
        ax.plot(result.days, result.observed_level_m, "k--", label="observed (Malgrate gauge)", lw=1)
    ax.axhline(dry_level_m, color="tab:red", lw=0.8, ls=":", label=f"dry level {dry_level_m:g} m")
    ax.set_ylabel("level [m]")
    title = "synthetic default (no data folder)" if result.synthetic else "replay of the observed Jan-Mar 2000"
    ax.set_title(f"Lake Como: {title}")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.autofmt_xdate()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summary(result: ReplayResult) -> str:
    sim = result.simulated_level_m
    lines = [
        f"days: {len(result.days) - 1}  ({'synthetic default' if result.synthetic else 'observed record, 2000'})",
        f"simulated level: start {sim[0]:.3f} m, min {sim.min():.3f} m, max {sim.max():.3f} m, end {sim[-1]:.3f} m",
    ]
    if not result.synthetic:
        obs = result.observed_level_m
        err = result.error_m
        inc = result.daily_increment_error_m()
        lines += [
            f"observed level:  start {obs[0]:.3f} m, min {obs.min():.3f} m, max {obs.max():.3f} m, end {obs[-1]:.3f} m",
            f"free-run error:  RMSE {1e3 * np.sqrt(np.mean(err**2)):.2f} mm, max |e| {1e3 * np.abs(err).max():.2f} mm",
            f"daily-change error: RMSE {1e3 * np.sqrt(np.mean(inc**2)):.3f} mm",
        ]
    return "\n".join(lines)
