//! Solver settings shared by the backends.

use serde::{Deserialize, Serialize};

use super::MpcError;

/// Settings of a [`crate::mpc::Backend`] (and of the planner's step). The defaults follow
/// `../shared/docs/clarabel-notes.md` §3 item 5.
///
/// It is read back only from an FMU state (postcard, which is not self-describing, behind the
/// state's GUID check), so it has no `#[serde(default)]`: every field is always present.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolverSettings {
    /// Interior-point stopping tolerance (absolute and relative gap, feasibility), in the
    /// backend's scaled units, in [`SolverSettings::TOLERANCE_RANGE`]. Default 1e-8 (Clarabel's default; 1e-6 saves about 3
    /// iterations, clarabel-notes §2d).
    pub tolerance: f64,
    /// Iteration limit. Default 200 (Clarabel's default; the scaled problem needs 11–26,
    /// clarabel-notes §3 item 6). Setting 1 makes a backend fail deliberately (for tests of the
    /// fallback).
    pub max_iterations: u32,
    /// Wall-time limit of one step \[s\]: the budget of every attempt of the planner's ladder
    /// together, checked by the backends inside their long loops (see
    /// [`crate::mpc::ReleasePlanner`]). Default 300 s: a safety bound well inside the 1 h control
    /// step; K = 9500 takes about 6 s with Clarabel.
    pub time_limit_s: f64,
    /// Largest certified relative suboptimality of [`crate::mpc::check_optimality`] for which
    /// a plan is reported [`crate::mpc::PlanStatus::Optimal`]. Default 1e-5: the bound is
    /// conservative (at K = 100 in the flood case Clarabel's 1e-8 answer had a bound of 1.1e-6
    /// while its true gap, against a 1e-12 solve, was 3e-10).
    pub check_tolerance: f64,
}

impl SolverSettings {
    /// The closed range of `tolerance`, stated once: the declared bounds of the ScenarioMPC's
    /// `solver_tolerance` (its settings table, so its XML), the range of `lario solve
    /// --tolerance` and of [`SolverSettings::validate`].
    pub const TOLERANCE_RANGE: (f64, f64) = (1e-14, 0.1);

    /// The defaults (see each field): the one source of the ScenarioMPC FMU's start values of
    /// `solver_tolerance`, `solver_max_iterations` and `step_time_limit`, and of `lario solve`.
    pub const DEFAULT: SolverSettings = SolverSettings {
        tolerance: 1e-8,
        max_iterations: 200,
        time_limit_s: 300.0,
        check_tolerance: 1e-5,
    };
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings::DEFAULT
    }
}

impl SolverSettings {
    /// Checks the ranges: tolerance in [`SolverSettings::TOLERANCE_RANGE`], check_tolerance in
    /// (0, 1), max_iterations ≥ 1, time_limit_s > 0 (may be +∞).
    pub fn validate(&self) -> Result<(), MpcError> {
        let bad = |field, value: f64, reason: &str| MpcError::InvalidSettings {
            field,
            value: value.to_string(),
            reason: reason.to_string(),
        };
        let (min, max) = SolverSettings::TOLERANCE_RANGE;
        if !(min..=max).contains(&self.tolerance) {
            return Err(bad(
                "tolerance",
                self.tolerance,
                &format!("must be in [{min:e}, {max}]"),
            ));
        }
        if !(self.check_tolerance > 0.0 && self.check_tolerance < 1.0) {
            return Err(bad(
                "check_tolerance",
                self.check_tolerance,
                "must be in (0, 1)",
            ));
        }
        if self.max_iterations == 0 {
            return Err(bad("max_iterations", 0.0, "must be at least 1"));
        }
        if self.time_limit_s.is_nan() || self.time_limit_s <= 0.0 {
            return Err(bad("time_limit_s", self.time_limit_s, "must be positive"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tolerance_range_is_closed_and_refused_outside_naming_the_field() {
        let (min, max) = SolverSettings::TOLERANCE_RANGE;
        let with = |tolerance| SolverSettings {
            tolerance,
            ..SolverSettings::DEFAULT
        };
        for ok in [min, max, SolverSettings::DEFAULT.tolerance] {
            assert!(with(ok).validate().is_ok(), "{ok}");
        }
        for bad in [
            min / 2.0,
            max * 1.5,
            0.5,
            0.0,
            -1e-8,
            f64::NAN,
            f64::INFINITY,
        ] {
            let err = with(bad).validate().unwrap_err().to_string();
            assert!(
                err.contains("tolerance") && err.contains("[1e-14, 0.1]"),
                "{err}"
            );
        }
    }
}
