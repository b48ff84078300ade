//! The controller wrapper that owns the fallback: it remembers the last plan, so a failed solve
//! can fall back to it shifted by one step.

use std::panic::{catch_unwind, AssertUnwindSafe};

use super::{
    objective_unchecked, FallbackSource, MpcError, PlanStatus, ReleasePlan, ReleaseSolver,
    ScenarioProblem,
};

/// A backend plus the last plan it produced.
///
/// [`ReleasePlanner::plan`] never panics. It returns `Err` only for an invalid problem
/// (nothing is solved then, and the remembered plan is kept). Any backend failure —
/// infeasible, failed, iteration- or time-limited, a panic inside the backend, or a plan that
/// is not H finite values — gives `Ok` with status [`PlanStatus::Fallback`]:
/// 1. the previous plan shifted by one step (u_prev[1..], then its last value repeated),
///    clamped to the current bounds, if a previous plan of length H exists;
/// 2. else the demand w clamped to [u_min, u_max].
///
/// A [`PlanStatus::Degraded`] answer from the backend is used as it is, unless the fallback
/// has a lower objective, in which case the fallback is returned (flagged, with both reasons).
pub struct ReleasePlanner {
    solver: Box<dyn ReleaseSolver>,
    previous_plan_m3s: Option<Vec<f64>>,
}

impl ReleasePlanner {
    /// A planner around `solver`, with no previous plan.
    pub fn new(solver: Box<dyn ReleaseSolver>) -> Self {
        ReleasePlanner {
            solver,
            previous_plan_m3s: None,
        }
    }

    /// The backend (e.g. to change its settings).
    pub fn solver_mut(&mut self) -> &mut dyn ReleaseSolver {
        self.solver.as_mut()
    }

    /// The backend.
    pub fn solver(&self) -> &dyn ReleaseSolver {
        self.solver.as_ref()
    }

    /// The last plan returned (of any status), if any.
    pub fn previous_plan_m3s(&self) -> Option<&[f64]> {
        self.previous_plan_m3s.as_deref()
    }

    /// Forgets the previous plan (e.g. on an FMU reset) and the backend's cached state.
    pub fn reset(&mut self) {
        self.previous_plan_m3s = None;
        self.solver.reset();
    }

    /// Replaces the remembered plan (e.g. when restoring a saved FMU state).
    pub fn set_previous_plan(&mut self, plan_m3s: Option<Vec<f64>>) {
        self.previous_plan_m3s = plan_m3s;
    }

    /// The fallback plan for `problem` now (see the type's documentation) and its source.
    /// The problem must be valid.
    pub fn fallback_plan(&self, problem: &ScenarioProblem) -> (Vec<f64>, FallbackSource) {
        let h = problem.horizon();
        match &self.previous_plan_m3s {
            Some(prev) if prev.len() == h && prev.iter().all(|u| u.is_finite()) => {
                let mut shifted: Vec<f64> = prev[1..].to_vec();
                shifted.push(prev[h - 1]);
                (
                    problem.clamp_plan(&shifted),
                    FallbackSource::ShiftedPrevious,
                )
            }
            _ => (
                problem.clamp_plan(&problem.demand_m3s),
                FallbackSource::ClampedDemand,
            ),
        }
    }

    /// Solves one step (see the type's documentation) and remembers the plan returned.
    pub fn plan(&mut self, problem: &ScenarioProblem) -> Result<ReleasePlan, MpcError> {
        problem.validate()?;
        let backend = self.solver.name();
        let outcome = catch_unwind(AssertUnwindSafe(|| self.solver.solve(problem)));
        let result = match outcome {
            Ok(Ok(plan))
                if plan.status != PlanStatus::Fallback
                    && problem.check_plan(&plan.release_plan_m3s).is_ok() =>
            {
                let (fallback, source) = self.fallback_plan(problem);
                let fallback_objective = objective_unchecked(problem, &fallback);
                if plan.status == PlanStatus::Degraded && fallback_objective < plan.objective {
                    let reason = format!(
                        "{}; the fallback ({}) has a lower objective ({fallback_objective:.6e} < {:.6e})",
                        plan.fallback_reason.as_deref().unwrap_or("degraded answer"),
                        source_name(source),
                        plan.objective
                    );
                    ReleasePlan {
                        release_plan_m3s: fallback,
                        objective: fallback_objective,
                        status: PlanStatus::Fallback,
                        fallback_reason: Some(reason),
                        fallback_source: Some(source),
                        ..plan
                    }
                } else {
                    plan
                }
            }
            Ok(Ok(plan)) => self.fallback(
                problem,
                backend,
                &plan.solver_status,
                plan.iterations,
                plan.solve_time_s,
                "backend returned a plan that is not H finite values".into(),
            ),
            Ok(Err(MpcError::InvalidProblem {
                field,
                value,
                reason,
            })) => {
                return Err(MpcError::InvalidProblem {
                    field,
                    value,
                    reason,
                })
            }
            Ok(Err(MpcError::SolveFailed {
                solver_status,
                iterations,
                solve_time_s,
                reason,
                ..
            })) => self.fallback(
                problem,
                backend,
                &solver_status,
                iterations,
                solve_time_s,
                reason,
            ),
            Ok(Err(other)) => self.fallback(problem, backend, "none", 0, 0.0, other.to_string()),
            Err(_) => {
                self.solver.reset();
                self.fallback(
                    problem,
                    backend,
                    "panic",
                    0,
                    0.0,
                    "the backend panicked".into(),
                )
            }
        };
        self.previous_plan_m3s = Some(result.release_plan_m3s.clone());
        Ok(result)
    }

    fn fallback(
        &self,
        problem: &ScenarioProblem,
        backend: &str,
        solver_status: &str,
        iterations: u32,
        solve_time_s: f64,
        reason: String,
    ) -> ReleasePlan {
        let (plan, source) = self.fallback_plan(problem);
        ReleasePlan {
            objective: objective_unchecked(problem, &plan),
            release_plan_m3s: plan,
            status: PlanStatus::Fallback,
            fallback_reason: Some(format!("{reason}; using the {}", source_name(source))),
            fallback_source: Some(source),
            backend: backend.to_string(),
            solver_status: solver_status.to_string(),
            iterations,
            solve_time_s,
            suboptimality_bound: None,
        }
    }
}

fn source_name(source: FallbackSource) -> &'static str {
    match source {
        FallbackSource::ShiftedPrevious => "previous plan shifted by one step",
        FallbackSource::ClampedDemand => "demand clamped to the release bounds",
    }
}
