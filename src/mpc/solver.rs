//! The backend interface: anything that turns a [`ScenarioProblem`] into a [`ReleasePlan`].

use super::{ClarabelSolver, MpcError, ReleasePlan, ScenarioProblem, SolverSettings};

/// Names accepted by [`make_solver`] (and `lario solve --solver`, the FMU's `solver`):
/// `"clarabel"` the general conic solver, `"structured"` the structure-exploiting IPM of
/// [`crate::mpc::structured`] alone, `"structured+clarabel"` that IPM with Clarabel as the
/// automatic fallback ([`crate::mpc::structured::StructuredWithFallback`]).
pub const SOLVER_NAMES: &[&str] = &["clarabel", "structured", "structured+clarabel"];

/// The backend the ScenarioMPC FMU and `lario solve` use unless told otherwise: the structured
/// IPM, with Clarabel whenever it does not certify its plan (measured 44× faster than Clarabel
/// alone at K = 380, docs/structured-solver.md).
pub const DEFAULT_SOLVER: &str = "structured+clarabel";

/// A backend for the scenario problem.
///
/// Contract for implementors:
/// - The problem has passed [`ScenarioProblem::validate`] ([`crate::mpc::ReleasePlanner`]
///   validates once per step; a backend does not validate again). A backend checks only the
///   O(1) shape ([`ScenarioProblem::check_shape`]) before it indexes, so a caller that skips
///   validation gets an error or an uncertified plan, never a panic.
/// - `warm_start`, when given, is a plan of H values inside the release bounds to start from
///   (the planner passes the previous plan shifted by one step); a backend may ignore it.
/// - On success return a plan with status [`crate::mpc::PlanStatus::Optimal`] (backend
///   success and [`crate::mpc::check_optimality`] passed) or
///   [`crate::mpc::PlanStatus::Degraded`] (reduced accuracy, or the check failed), H finite
///   values within the release bounds, and `objective` from [`crate::mpc::objective`].
///   [`crate::mpc::certify_plan`] does these steps.
/// - When there is no usable plan (infeasible, iteration/time limit, numerical failure),
///   return [`MpcError::SolveFailed`]; never a fallback plan — fallbacks need the previous
///   plan and belong to [`crate::mpc::ReleasePlanner`], the one place that keeps it.
/// - Never panic. Internal caches (e.g. a factorised KKT system kept between calls for the
///   same H and K) are allowed; [`ReleaseSolver::reset`] drops them.
pub trait ReleaseSolver: Send {
    /// The backend's name, e.g. `"clarabel"` (one of [`SOLVER_NAMES`]).
    fn name(&self) -> &'static str;
    /// The current settings.
    fn settings(&self) -> &SolverSettings;
    /// Replaces the settings (validated first); applies from the next solve.
    fn set_settings(&mut self, settings: SolverSettings) -> Result<(), MpcError>;
    /// Solves one step of a validated problem, optionally from a warm start.
    fn solve(
        &mut self,
        problem: &ScenarioProblem,
        warm_start: Option<&[f64]>,
    ) -> Result<ReleasePlan, MpcError>;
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
