//! The backend wrapper that owns the previous plan: it validates each step's problem once,
//! hands the backend its warm start, and falls back to the previous plan shifted by one step
//! when the backend fails.

use std::panic::{catch_unwind, AssertUnwindSafe};

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::{
    make_solver, objective_unchecked, FallbackSource, MpcError, PlanStatus, ReleasePlan,
    ReleaseSolver, ScenarioProblem, SolverSettings,
};

/// A backend plus the last plan it produced: the one place that keeps the previous plan.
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
///
/// The warm start handed to the backend is the previous step's
/// [`ReleasePlan::warm_start_next_m3s`] shifted by one step the same way (the backend's own
/// converged iterate; a step whose backend did not converge starts the next one cold).
///
/// `Clone` and serde keep the backend's name and settings and the remembered plans; the
/// backend itself is built afresh (its caches are not state).
pub struct ReleasePlanner {
    solver: Box<dyn ReleaseSolver>,
    previous_plan_m3s: Option<Vec<f64>>,
    warm_start_m3s: Option<Vec<f64>>,
}

impl ReleasePlanner {
    /// A planner around `solver`, with no previous plan.
    pub fn new(solver: Box<dyn ReleaseSolver>) -> Self {
        ReleasePlanner {
            solver,
            previous_plan_m3s: None,
            warm_start_m3s: None,
        }
    }

    /// A planner around the backend of this name (see [`crate::mpc::SOLVER_NAMES`]).
    pub fn with_solver(name: &str, settings: SolverSettings) -> Result<Self, MpcError> {
        Ok(ReleasePlanner::new(make_solver(name, settings)?))
    }

    /// Checks that the remembered plans (the previous plan, the warm start) have `horizon`
    /// values each, for a planner read back from an FMU state: the fallback shifts the
    /// previous plan and the backend starts from the warm start, both over the horizon.
    pub fn check_horizon(&self, horizon: usize) -> Result<(), String> {
        for (name, plan) in [
            ("previous plan", &self.previous_plan_m3s),
            ("warm start", &self.warm_start_m3s),
        ] {
            if let Some(plan) = plan {
                if plan.len() != horizon || plan.iter().any(|u| !u.is_finite()) {
                    return Err(format!(
                        "the {name} has {} values or a non-finite one; the horizon is {horizon}",
                        plan.len()
                    ));
                }
            }
        }
        Ok(())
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
        self.warm_start_m3s = None;
        self.solver.reset();
    }

    /// Replaces the remembered plan; the next solve starts cold.
    pub fn set_previous_plan(&mut self, plan_m3s: Option<Vec<f64>>) {
        self.previous_plan_m3s = plan_m3s;
        self.warm_start_m3s = None;
    }

    /// The fallback plan for `problem` now (see the type's documentation) and its source.
    /// The problem must be valid.
    pub fn fallback_plan(&self, problem: &ScenarioProblem) -> (Vec<f64>, FallbackSource) {
        match shifted(self.previous_plan_m3s.as_deref(), problem) {
            Some(plan) => (plan, FallbackSource::ShiftedPrevious),
            None => (
                problem.clamp_plan(&problem.demand_m3s),
                FallbackSource::ClampedDemand,
            ),
        }
    }

    /// Solves one step (see the type's documentation) and remembers the plan returned.
    pub fn plan(&mut self, problem: &ScenarioProblem) -> Result<ReleasePlan, MpcError> {
        problem.validate()?;
        let backend = self.solver.name();
        let warm_start = shifted(self.warm_start_m3s.as_deref(), problem);
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            self.solver.solve(problem, warm_start.as_deref())
        }));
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
        self.warm_start_m3s = result.warm_start_next_m3s.clone();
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
            warm_start_next_m3s: None,
        }
    }
}

/// `plan` shifted by one step (its last value repeated) and clamped to the problem's bounds,
/// if it has H finite values.
fn shifted(plan: Option<&[f64]>, problem: &ScenarioProblem) -> Option<Vec<f64>> {
    let h = problem.horizon();
    let plan = plan?;
    if plan.len() != h || h == 0 || !plan.iter().all(|u| u.is_finite()) {
        return None;
    }
    let mut shifted: Vec<f64> = plan[1..].to_vec();
    shifted.push(plan[h - 1]);
    Some(problem.clamp_plan(&shifted))
}

fn source_name(source: FallbackSource) -> &'static str {
    match source {
        FallbackSource::ShiftedPrevious => "previous plan shifted by one step",
        FallbackSource::ClampedDemand => "demand clamped to the release bounds",
    }
}

/// What a planner is, apart from its backend's caches.
#[derive(Serialize, Deserialize)]
struct PlannerState {
    solver: String,
    settings: SolverSettings,
    previous_plan_m3s: Option<Vec<f64>>,
    warm_start_m3s: Option<Vec<f64>>,
}

impl ReleasePlanner {
    fn state(&self) -> PlannerState {
        PlannerState {
            solver: self.solver.name().to_string(),
            settings: *self.solver.settings(),
            previous_plan_m3s: self.previous_plan_m3s.clone(),
            warm_start_m3s: self.warm_start_m3s.clone(),
        }
    }

    fn from_state(state: PlannerState) -> Result<Self, MpcError> {
        Ok(ReleasePlanner {
            solver: make_solver(&state.solver, state.settings)?,
            previous_plan_m3s: state.previous_plan_m3s,
            warm_start_m3s: state.warm_start_m3s,
        })
    }
}

impl Clone for ReleasePlanner {
    /// The same backend (by name and settings, built afresh) and the same remembered plans.
    fn clone(&self) -> Self {
        ReleasePlanner::from_state(self.state()).unwrap_or_else(|_| {
            // Unreachable: the state comes from a built backend, so its name and settings are
            // valid. Keep the plans all the same, with the default backend.
            ReleasePlanner {
                solver: make_solver(super::DEFAULT_SOLVER, SolverSettings::DEFAULT)
                    .expect("the default backend with the default settings builds"),
                previous_plan_m3s: self.previous_plan_m3s.clone(),
                warm_start_m3s: self.warm_start_m3s.clone(),
            }
        })
    }
}

impl std::fmt::Debug for ReleasePlanner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReleasePlanner")
            .field("solver", &self.solver.name())
            .field("previous_plan_m3s", &self.previous_plan_m3s)
            .field("warm_start_m3s", &self.warm_start_m3s)
            .finish()
    }
}

impl Serialize for ReleasePlanner {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.state().serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for ReleasePlanner {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        ReleasePlanner::from_state(PlannerState::deserialize(deserializer)?)
            .map_err(serde::de::Error::custom)
    }
}
