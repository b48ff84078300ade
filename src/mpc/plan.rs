//! The result of one solve: the release plan and how far it can be trusted.

use serde::{Deserialize, Serialize};

/// How a [`ReleasePlan`] was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlanStatus {
    /// The backend reported success *and* the plan passed the independent optimality check
    /// ([`crate::mpc::check_optimality`]).
    Optimal,
    /// The plan comes from the backend but is not certified: the backend reported reduced
    /// accuracy (e.g. Clarabel's `AlmostSolved`), or it reported success but the plan failed
    /// the independent check. `fallback_reason` says which.
    Degraded,
    /// The backend failed (infeasible, iteration or time limit, numerical error, panic); the
    /// plan is the documented fallback ([`FallbackSource`]) and `fallback_reason` says why.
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

/// One step's answer. Produced by a [`crate::mpc::ReleaseSolver`] (status Optimal or
/// Degraded) or by [`crate::mpc::ReleasePlanner`] (any status).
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
    /// The backend's name, e.g. `"clarabel"`.
    pub backend: String,
    /// The backend's own final status, e.g. Clarabel's `"Solved"` (`"none"` if it did not run).
    pub solver_status: String,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Wall time of the solve, including any (re)build of the solver \[s\].
    pub solve_time_s: f64,
    /// Certified bound on the relative suboptimality (J(u*) − min J)/max(|J(u*)|, J₀) from the
    /// independent check [`crate::mpc::check_optimality`], when it was computed.
    pub suboptimality_bound: Option<f64>,
    /// The plan the backend would warm-start the next step from, before the shift by one
    /// step: its own converged iterate, which differs from `release_plan_m3s` when a composite
    /// backend answered with its fallback solver. `None` starts the next step cold. The
    /// [`crate::mpc::ReleasePlanner`] keeps it with the previous plan and hands it back.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start_next_m3s: Option<Vec<f64>>,
}
