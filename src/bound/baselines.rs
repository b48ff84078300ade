//! The baselines a bound is compared with, run through the Reservoir hour by hour: the
//! historical regulation (the record's release, SOURCE.md §A: the `water_demand_*` files are
//! the lake's outflow) and the `sop` rule ([`crate::controller::sop`]).

use super::curves::ReleaseCurves;
use super::replay::{simulate, HOUR_S};
use super::window::Window;
use super::BoundError;
use crate::controller::sop::{SopInput, SopRule};
use crate::controller::DayOfYearTable;
use crate::objectives::Trajectory;

/// The record's release of each day as the decision of its 24 hours, clipped by the
/// Reservoir's release curves as any decision is.
pub fn historical(window: &Window) -> Result<Trajectory, BoundError> {
    simulate(window, |state| window.historical_release_m3s[state.day])
}

/// The `sop` rule deciding every hour from the measured level, the last hour's inflow and
/// the day's demand, with the curves at the measured level.
pub fn sop(
    window: &Window,
    demand: &DayOfYearTable,
    rule: &SopRule,
    curves: &ReleaseCurves,
) -> Result<Trajectory, BoundError> {
    rule.check().map_err(BoundError::Input)?;
    simulate(window, |state| {
        rule.decision_m3s(&SopInput {
            level_m: state.level_m,
            inflow_last_m3s: state.inflow_last_hour_m3s,
            demand_m3s: window.demand_m3s(demand, state.day),
            step_s: HOUR_S,
            min_release_m3s: curves.min_release_m3s(state.level_m),
            max_release_m3s: curves.max_release_m3s(state.level_m),
        })
    })
}
