//! The window through the Reservoir's own dynamics ([`Reservoir::advance`]), hour by hour:
//! the plan's replay and its check, and the baselines' runs.

use serde::Serialize;

use super::window::Window;
use super::BoundError;
use crate::controller::DayOfYearTable;
use crate::models::Reservoir;
use crate::objectives::{
    operating_cost, OperatingCost, OperatingObjective, Thresholds, Trajectory, HOURS_PER_DAY,
};

/// One hour's step [s].
pub const HOUR_S: f64 = 3600.0;

/// What a policy knows at the start of an hour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HourState {
    /// The day of the window.
    pub day: usize,
    /// The hour of the day, 0 … 23.
    pub hour: usize,
    /// The measured level \[m\].
    pub level_m: f64,
    /// The mean inflow of the hour that just ended [m³/s] (the day before's at the start).
    pub inflow_last_hour_m3s: f64,
}

/// Steps the Reservoir through `window` from its start level, each day's inflow held for 24
/// hours and each hour's decision `decide(state)`.
pub fn simulate(
    window: &Window,
    mut decide: impl FnMut(&HourState) -> f64,
) -> Result<Trajectory, BoundError> {
    let mut lake = Reservoir::lake_como(window.level_start_m).map_err(BoundError::Input)?;
    let days = window.days();
    let mut level_end_of_hour_m = Vec::with_capacity(HOURS_PER_DAY * days);
    let mut release_mean_m3s = Vec::with_capacity(days);
    let mut inflow_last_hour_m3s = window.inflow_before_m3s;
    for (day, &inflow) in window.inflow_m3s.iter().enumerate() {
        let mut released = 0.0;
        for hour in 0..HOURS_PER_DAY {
            let state = HourState {
                day,
                hour,
                level_m: lake.level(),
                inflow_last_hour_m3s,
            };
            let decision = decide(&state);
            released += lake.advance(decision, inflow, HOUR_S).map_err(|e| {
                BoundError::Replay(format!("{} hour {hour}: {e}", window.date(day)))
            })?;
            level_end_of_hour_m.push(lake.level());
            inflow_last_hour_m3s = inflow;
        }
        release_mean_m3s.push(released / HOURS_PER_DAY as f64);
    }
    Ok(Trajectory {
        start: window.start,
        level_start_m: window.level_start_m,
        level_end_of_hour_m,
        release_mean_m3s,
    })
}

/// How the replayed plan compares with what it claims.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReplayCheck {
    /// J of the plan's own trajectory.
    pub claimed_objective: f64,
    /// J of the Reservoir's trajectory under the plan's decisions.
    pub replayed_objective: f64,
    /// |replayed − claimed| / max(|claimed|, |replayed|) (0 when both are 0).
    pub relative_difference: f64,
    /// The largest difference of an end-of-hour level \[m\].
    pub max_level_difference_m: f64,
    /// The largest difference of a day's mean release [m³/s].
    pub max_release_difference_m3s: f64,
    /// The tolerance on the relative difference.
    pub tolerance: f64,
    /// relative_difference ≤ tolerance.
    pub passed: bool,
}

/// Compares `replayed` with `claimed` under `objective`.
pub fn check_replay(
    claimed: &Trajectory,
    replayed: &Trajectory,
    demand: &DayOfYearTable,
    thresholds: &Thresholds,
    objective: &OperatingObjective,
    tolerance: f64,
) -> Result<(ReplayCheck, OperatingCost, OperatingCost), BoundError> {
    let score = |t: &Trajectory| {
        operating_cost(t, demand, thresholds, objective)
            .map_err(|e| BoundError::Replay(e.to_string()))
    };
    let (claimed_cost, replayed_cost) = (score(claimed)?, score(replayed)?);
    let largest = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let scale = claimed_cost.total.abs().max(replayed_cost.total.abs());
    let relative_difference = if scale > 0.0 {
        (replayed_cost.total - claimed_cost.total).abs() / scale
    } else {
        0.0
    };
    let check = ReplayCheck {
        claimed_objective: claimed_cost.total,
        replayed_objective: replayed_cost.total,
        relative_difference,
        max_level_difference_m: largest(
            &claimed.level_end_of_hour_m,
            &replayed.level_end_of_hour_m,
        ),
        max_release_difference_m3s: largest(&claimed.release_mean_m3s, &replayed.release_mean_m3s),
        tolerance,
        passed: relative_difference <= tolerance,
    };
    Ok((check, claimed_cost, replayed_cost))
}
