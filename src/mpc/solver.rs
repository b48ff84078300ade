//! The backend interface: anything that turns a [`ScenarioProblem`] into a [`ReleasePlan`].

use super::{ClarabelSolver, MpcError, ReleasePlan, ScenarioProblem, SolverSettings};

/// Names accepted by [`make_solver`] (and `lario solve --solver`).
/// `"structured"` is the issue-6 IPM alone; `"structured+clarabel"` is it with Clarabel as the
/// automatic fallback ([`crate::mpc::structured::StructuredWithFallback`]).
pub const SOLVER_NAMES: &[&str] = &["clarabel", "structured", "structured+clarabel"];

/// The backend the ScenarioMPC FMU and `lario solve` use unless told otherwise: the structured
/// IPM, with Clarabel whenever it does not certify its plan (measured 44× faster than Clarabel
/// alone at K = 380, docs/structured-solver.md).
pub const DEFAULT_SOLVER: &str = "structured+clarabel";

/// A backend for the scenario problem.
///
/// Contract for implementors:
/// - Validate the problem first ([`ScenarioProblem::validate`]) and return its error
///   unchanged, solving nothing.
/// - On success return a plan with status [`crate::mpc::PlanStatus::Optimal`] (backend
///   success and [`crate::mpc::check_optimality`] passed) or
///   [`crate::mpc::PlanStatus::Degraded`] (reduced accuracy, or the check failed), H finite
///   values within the release bounds, and `objective` from [`crate::mpc::objective`].
///   [`crate::mpc::certify_plan`] does these steps.
/// - When there is no usable plan (infeasible, iteration/time limit, numerical failure),
///   return [`MpcError::SolveFailed`]; never a fallback plan — fallbacks need the previous
///   plan and belong to [`crate::mpc::ReleasePlanner`].
/// - Never panic. Internal state (e.g. a factorised KKT system kept between calls for the
///   same H and K) is allowed; [`ReleaseSolver::reset`] drops it.
pub trait ReleaseSolver: Send {
    /// The backend's name, e.g. `"clarabel"`.
    fn name(&self) -> &'static str;
    /// The current settings.
    fn settings(&self) -> &SolverSettings;
    /// Replaces the settings (validated first); applies from the next solve.
    fn set_settings(&mut self, settings: SolverSettings) -> Result<(), MpcError>;
    /// Solves one step.
    fn solve(&mut self, problem: &ScenarioProblem) -> Result<ReleasePlan, MpcError>;
    /// Drops any cached state; the next solve starts from scratch.
    fn reset(&mut self) {}
}

/// A backend by name (see [`SOLVER_NAMES`]).
pub fn make_solver(
    name: &str,
    settings: SolverSettings,
) -> Result<Box<dyn ReleaseSolver>, MpcError> {
    settings.validate()?;
    match name {
        "clarabel" => Ok(Box::new(ClarabelSolver::new(settings)?)),
        "structured" => Ok(Box::new(super::structured::StructuredBackend::new(
            settings,
        )?)),
        "structured+clarabel" => Ok(Box::new(super::structured::StructuredWithFallback::new(
            settings,
        )?)),
        other => Err(MpcError::UnknownSolver(other.to_string())),
    }
}
