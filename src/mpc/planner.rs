//! The backend wrapper that owns the previous plan: it validates each step's problem once,
//! hands the backend its warm start, and falls back to the previous plan shifted by one step
//! when the backend fails. With hard level rows that no plan can satisfy it solves their soft
//! version instead (see [`ReleasePlanner::plan`]).

use std::panic::{catch_unwind, AssertUnwindSafe};

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::constraint::{room_slack_m3, soft_penalty_per_m3};
use super::{
    make_solver, objective_unchecked, DryConstraint, FallbackSource, LevelBounds, MpcError,
    PlanStatus, ReleasePlan, ReleaseSolver, ScenarioProblem, SolverSettings,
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
/// With level rows the comparison is of J + ρ·(total excess over the rows), ρ of
/// [`crate::mpc::constraint::soft_penalty_per_m3`], so a plan that breaks the rows does not win
/// by its cost alone.
///
/// Hard level rows (`dry_constraint = "scenario"`) that no plan in the box can satisfy (the
/// lake at the dry level with the worst scenario's inflow below the minimum release), or that
/// leave no room for an interior-point method
/// ([`crate::mpc::constraint::room_slack_m3`]), are solved as their soft version, whose exact
/// penalty gives the hard plan wherever one exists. When the rows cannot hold, the plan is at
/// most [`PlanStatus::Degraded`] and `fallback_reason` says at which hour, in which scenario and
/// by how much; the step never fails for it.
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
        let softened = soften_if_without_room(problem);
        let (problem, infeasible) = match &softened {
            Some((soft, reason)) => (soft, reason.as_deref()),
            None => (problem, None),
        };
        let mut result = self.solve_valid(problem)?;
        if let Some(reason) = infeasible {
            if result.status == PlanStatus::Optimal {
                result.status = PlanStatus::Degraded;
            }
            let excess = LevelBounds::of(problem)
                .map(|b| b.excess(problem.config.dt_s, &result.release_plan_m3s))
                .unwrap_or_default();
            let note = format!(
                "{reason}; the soft version's plan minimises the excess: {:.3e} m³ at most, at hour {}",
                excess.max_m3,
                excess.hour + 1
            );
            result.fallback_reason = Some(match result.fallback_reason.take() {
                Some(other) => format!("{note}; {other}"),
                None => note,
            });
        }
        Ok(result)
    }

    /// [`Self::plan`] for a validated problem whose rows (if any) the backend can take as they
    /// are.
    fn solve_valid(&mut self, problem: &ScenarioProblem) -> Result<ReleasePlan, MpcError> {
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
                let (fallback_merit, plan_merit) = (
                    merit(problem, &fallback, fallback_objective),
                    merit(problem, &plan.release_plan_m3s, plan.objective),
                );
                if plan.status == PlanStatus::Degraded && fallback_merit < plan_merit {
                    let reason = format!(
                        "{}; the fallback ({}) has a lower objective ({fallback_merit:.6e} < {plan_merit:.6e})",
                        plan.fallback_reason.as_deref().unwrap_or("degraded answer"),
                        source_name(source),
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

/// J(u) (given as `objective`), plus ρ·(total excess over the level rows) when the problem has
/// rows: what the planner compares plans by.
fn merit(problem: &ScenarioProblem, plan: &[f64], objective: f64) -> f64 {
    match LevelBounds::of(problem) {
        None => objective,
        Some(b) => {
            objective + soft_penalty_per_m3(problem) * b.excess(problem.config.dt_s, plan).total_m3
        }
    }
}

/// For hard rows without room (see [`ReleasePlanner`]): the soft version of the problem, and,
/// if the rows cannot hold at all, why.
fn soften_if_without_room(problem: &ScenarioProblem) -> Option<(ScenarioProblem, Option<String>)> {
    if problem.config.dry_constraint != DryConstraint::Scenario {
        return None;
    }
    let bounds = LevelBounds::of(problem)?;
    let feasibility = bounds.feasibility(problem);
    if feasibility.has_room(room_slack_m3(problem)) {
        return None;
    }
    let mut soft = problem.clone();
    soft.config.dry_constraint = DryConstraint::SoftScenario;
    let reason = (feasibility.margin_m3 < 0.0).then(|| {
        let t = feasibility.hour;
        let which = match (&bounds.dry, &bounds.flood) {
            (Some(dry), Some(flood)) => format!(
                "the dry bound of scenario {} and the flood bound of scenario {}",
                dry.scenario[t], flood.scenario[t]
            ),
            (Some(dry), None) => format!(
                "even the minimum release leaves scenario {} below the dry level",
                dry.scenario[t]
            ),
            _ => "the bounds".to_string(),
        };
        format!(
            "the dry constraint cannot hold in every scenario: at hour {} {which} (the reachable \
             cumulative release misses the rows by {:.3e} m³)",
            t + 1,
            -feasibility.margin_m3
        )
    });
    Some((soft, reason))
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
