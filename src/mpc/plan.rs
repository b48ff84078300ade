//! The result of one solve: the release plan and how far it can be trusted.

use serde::{Deserialize, Serialize};

use super::{DryConstraint, Termination};

/// How a [`ReleasePlan`] was obtained. Decided by one function, the planner's
/// [`crate::mpc::planner::plan_status`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlanStatus {
    /// A backend converged *and* the plan passed the independent optimality check
    /// ([`crate::mpc::check_optimality`]).
    Optimal,
    /// The plan comes from a backend but is not certified: the backend reported reduced
    /// accuracy (e.g. Clarabel's `AlmostSolved`), or the plan failed the independent check, or
    /// the hard level rows cannot hold. `fallback_reason` says which.
    Degraded,
    /// No backend gave a plan (infeasible, iteration or time limit, numerical error, panic),
    /// or an uncertified one was worse than the fallback; the plan is the documented fallback
    /// ([`FallbackSource`]) and `fallback_reason` says why.
    Fallback,
}

impl PlanStatus {
    /// `"optimal"`, `"degraded"` or `"fallback"`.
    pub fn as_str(self) -> &'static str {
        match self {
            PlanStatus::Optimal => "optimal",
            PlanStatus::Degraded => "degraded",
            PlanStatus::Fallback => "fallback",
        }
    }
}

/// Where a fallback plan came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FallbackSource {
    /// The previous plan shifted by one step (its last value repeated), clamped to the bounds.
    ShiftedPrevious,
    /// The demand w clamped to [u_min, u_max] (no previous plan of the right length).
    ClampedDemand,
}

/// Which rung of the planner's ladder an [`Attempt`] was (see [`crate::mpc::ReleasePlanner`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rung {
    /// The first backend's first attempt (warm when it uses a warm start and one is held).
    First,
    /// A long horizon routed straight to the switch backend.
    LongHorizon,
    /// The same backend again, cold, after a warm attempt without a plan.
    ColdRetry,
    /// The same backend again, the level rows in the other mode (hard ↔ soft).
    OtherMode,
    /// The switch backend, after the first gave no certified plan.
    Switch,
}

/// One attempt of the planner's ladder, as the plan records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Attempt {
    /// The backend that ran, e.g. `"structured"`.
    pub backend: String,
    /// Which rung it was.
    pub rung: Rung,
    /// The mode of the level rows it solved.
    pub dry_constraint: DryConstraint,
    /// Whether it started from the warm start.
    pub warm: bool,
    /// How it ended.
    pub termination: Termination,
    /// The backend's own status.
    pub solver_status: String,
    /// Its iterations.
    pub iterations: u32,
    /// Its wall time \[s\].
    pub solve_time_s: f64,
}

/// One step's answer, from [`crate::mpc::ReleasePlanner::plan`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReleasePlan {
    /// The release plan u* over the horizon, H values \[m³/s\]; `u*[0]` is applied now.
    pub release_plan_m3s: Vec<f64>,
    /// J(u*), recomputed in SI units from the plan by [`crate::mpc::objective`].
    pub objective: f64,
    /// How the plan was obtained.
    pub status: PlanStatus,
    /// Why the plan is degraded or a fallback; `None` when optimal.
    pub fallback_reason: Option<String>,
    /// The fallback used, when `status` is [`PlanStatus::Fallback`].
    pub fallback_source: Option<FallbackSource>,
    /// The backend that answered, e.g. `"clarabel"`; for a fallback after every backend failed,
    /// the planner's solver name (e.g. `"structured+clarabel"`).
    pub backend: String,
    /// That backend's own final status, e.g. Clarabel's `"Solved"` (`"none"` if it did not
    /// run).
    pub solver_status: String,
    /// Interior-point iterations of that backend, its retries included.
    pub iterations: u32,
    /// Wall time of every attempt of the step, all backends, including any (re)build of a
    /// solver \[s\].
    pub solve_time_s: f64,
    /// Certified bound on the relative suboptimality (J(u*) − min J)/max(|J(u*)|, J₀) from the
    /// independent check [`crate::mpc::check_optimality`], when it was computed.
    pub suboptimality_bound: Option<f64>,
    /// The plan the warm-starting backend would start the next step from, before the shift by
    /// one step: its own certified plan, which differs from `release_plan_m3s` when the switch
    /// backend answered. `None` starts the next step cold. The [`crate::mpc::ReleasePlanner`]
    /// keeps it with the previous plan and hands it back.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start_next_m3s: Option<Vec<f64>>,
    /// The attempts of the step's ladder, in order: why the plan is what it is.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub attempts: Vec<Attempt>,
}
