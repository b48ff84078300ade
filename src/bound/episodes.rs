//! Open days: the days the plan leaves the gate fully open, found by a feasible initial
//! plan, and their releases as a function of the level where their episode begins (the
//! module docs of [`crate::bound`] say why and how).

use super::curves::ReleaseCurves;
use super::problem::Regime;
use super::replay::simulate;
use super::window::Window;
use super::{BoundError, FULLY_OPEN_DECISION_M3S};
use crate::constants as k;
use crate::objectives::Trajectory;
use crate::time::SECONDS_PER_DAY;

/// An episode of open days, `first` to `last` included.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Episode {
    /// The first open day.
    pub first: usize,
    /// The last open day.
    pub last: usize,
}

/// Below this level the initial plan holds the level instead of releasing the most it may
/// \[m\]: it only has to be feasible, and the maximum release would drain the lake towards
/// the level where the release is no longer a decision.
const INITIAL_HOLD_LEVEL_M: f64 = -0.3;

/// The largest release r held all day from `level_m` with r ≤ max_release at both ends of the
/// day (the falling case by bisection: max_release of the end level decreases in r).
pub fn largest_controlled_release_m3s(
    curves: &ReleaseCurves,
    level_m: f64,
    inflow_m3s: f64,
) -> f64 {
    let end = |r: f64| level_m + SECONDS_PER_DAY * (inflow_m3s - r) / k::LAKE_AREA_M2;
    let top = curves.max_release_m3s(level_m);
    if curves.max_release_m3s(end(top)) >= top {
        return top;
    }
    // g(r) = max_release(end(r)) − r falls from ≥ 0 at r = inflow (end = start) to < 0 at top.
    let (mut low, mut high) = (inflow_m3s.min(top), top);
    for _ in 0..100 {
        let mid = 0.5 * (low + high);
        if curves.max_release_m3s(end(mid)) >= mid {
            low = mid;
        } else {
            high = mid;
        }
    }
    low
}

/// A plan every constraint of the first program holds for, and the episodes of open days:
/// day by day, the largest release the controlled regime allows (holding the level below
/// [`INITIAL_HOLD_LEVEL_M`]), unless the day would start or end within `guard` of the
/// free-spill level: then the day is open (the Reservoir fully open). Returns the levels at
/// the boundaries 0 … N (the first program's tangent points) and the runs of open days.
pub fn initial_plan(
    window: &Window,
    curves: &ReleaseCurves,
    guard: f64,
) -> Result<(Vec<f64>, Vec<Episode>), BoundError> {
    let limit = curves.free_spill_level_m - guard;
    let mef = curves.environmental_flow_m3s;
    let mut levels = Vec::with_capacity(window.days() + 1);
    levels.push(window.level_start_m);
    let mut runs: Vec<Episode> = Vec::new();
    for (d, &inflow) in window.inflow_m3s.iter().enumerate() {
        let level = levels[d];
        let top = largest_controlled_release_m3s(curves, level, inflow).max(mef);
        let release = if level < INITIAL_HOLD_LEVEL_M {
            inflow.clamp(mef, top)
        } else {
            top
        };
        let end = level + SECONDS_PER_DAY * (inflow - release) / k::LAKE_AREA_M2;
        if level <= limit && end <= limit {
            levels.push(end);
            continue;
        }
        let open = open_episode(window, Episode { first: d, last: d }, level)?;
        levels.push(open.level_end_of_day_m(0));
        match runs.last_mut() {
            Some(run) if run.last + 1 == d => run.last = d,
            _ => runs.push(Episode { first: d, last: d }),
        }
    }
    Ok((levels, runs))
}

/// The window from day `first` to `last` from `level_m`.
fn sub_window(window: &Window, first: usize, last: usize, level_m: f64) -> Window {
    Window {
        start: window.date(first),
        level_start_m: level_m,
        inflow_m3s: window.inflow_m3s[first..=last].to_vec(),
        inflow_before_m3s: if first == 0 {
            window.inflow_before_m3s
        } else {
            window.inflow_m3s[first - 1]
        },
        historical_release_m3s: window.historical_release_m3s[first..=last].to_vec(),
        observed_level_m: window.observed_level_m[first..=last].to_vec(),
    }
}

/// The episode fully open from `level_m`: the Reservoir's trajectory.
pub fn open_episode(
    window: &Window,
    episode: Episode,
    level_m: f64,
) -> Result<Trajectory, BoundError> {
    simulate(
        &sub_window(window, episode.first, episode.last, level_m),
        |_| FULLY_OPEN_DECISION_M3S,
    )
}

/// The step of the central difference of an episode's releases in its entry level \[m\].
const SENSITIVITY_STEP_M: f64 = 1e-4;

/// The open days' regimes, linearised at `level_m`.
pub fn open_regimes(
    window: &Window,
    episode: Episode,
    level_m: f64,
    regimes: &mut [Regime],
) -> Result<(), BoundError> {
    let at = open_episode(window, episode, level_m)?;
    let up = open_episode(window, episode, level_m + SENSITIVITY_STEP_M)?;
    let down = open_episode(window, episode, level_m - SENSITIVITY_STEP_M)?;
    for i in 0..=episode.last - episode.first {
        regimes[episode.first + i] = Regime::Open {
            entry: episode.first,
            release_m3s: at.release_mean_m3s[i],
            sensitivity: (up.release_mean_m3s[i] - down.release_mean_m3s[i])
                / (2.0 * SENSITIVITY_STEP_M),
        };
    }
    Ok(())
}
