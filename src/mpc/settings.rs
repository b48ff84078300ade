//! Solver settings shared by the backends.

use serde::{Deserialize, Serialize};

use super::MpcError;

/// Settings of a [`crate::mpc::Backend`] (and of the planner's step). The defaults follow
/// `../shared/docs/clarabel-notes.md` §3 item 5.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SolverSettings {
    /// Interior-point stopping tolerance (absolute and relative gap, feasibility), in the
    /// backend's scaled units. Default 1e-8 (Clarabel's default; 1e-6 saves about 3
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
    /// Checks the ranges: tolerance and check_tolerance in (0, 1), max_iterations ≥ 1,
    /// time_limit_s > 0 (may be +∞).
    pub fn validate(&self) -> Result<(), MpcError> {
        let bad = |field, value: f64, reason: &str| MpcError::InvalidSettings {
            field,
            value: value.to_string(),
            reason: reason.to_string(),
        };
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(bad("tolerance", self.tolerance, "must be in (0, 1)"));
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
