//! The structured solver behind the backend interface ([`ReleaseSolver`]), and its
//! composition with the Clarabel reference as automatic fallback.
//!
//! - [`StructuredBackend`] (`"structured"`): the dedicated IPM alone. A run that does not
//!   converge returns [`MpcError::SolveFailed`]; a converged plan goes through
//!   [`certify_plan`] like every backend (independent optimality check).
//! - [`StructuredWithFallback`] (`"structured+clarabel"`): the dedicated IPM first, and
//!   Clarabel whenever it reports anything other than a certified optimal plan (not
//!   converged, an error, or a plan the independent check marks Degraded).
//!
//! Choosing it is one line: `Box::new(StructuredWithFallback::new(settings)?)` in place of
//! `Box::new(ClarabelSolver::new(settings)?)`, or `make_solver("structured+clarabel", ..)`.

use super::{StructuredSettings, StructuredSolver, StructuredStatus};
use crate::mpc::constraint::room_slack_m3;
use crate::mpc::{
    certify_plan, BackendRun, ClarabelSolver, DryConstraint, LevelBounds, MpcError, PlanStatus,
    ReleasePlan, ReleaseSolver, ScenarioProblem, SolverSettings,
};

const NAME: &str = "structured";
const NAME_FALLBACK: &str = "structured+clarabel";

/// The structured IPM's settings for the shared [`SolverSettings`]: the iteration and time
/// limits are taken as they are; the stopping tolerances are `tolerance/10` (1e-9 at the
/// default 1e-8), because the IPM's gap sums over all `2K + 1` cones and its feasibility
/// measures are ∞-norms.
pub fn structured_settings(settings: &SolverSettings) -> StructuredSettings {
    let tol = settings.tolerance / 10.0;
    StructuredSettings {
        max_iter: settings.max_iterations,
        tol_feas: tol,
        tol_gap_abs: tol,
        tol_gap_rel: tol,
        time_limit_s: settings.time_limit_s,
        ..StructuredSettings::default()
    }
}

/// The dedicated structured IPM as a [`ReleaseSolver`] (no fallback of its own).
#[derive(Debug, Clone)]
pub struct StructuredBackend {
    settings: SolverSettings,
    solver: StructuredSolver,
    /// Whether to use the warm start the planner hands over (the previous plan shifted by one
    /// step). Default true: measured over a 24-step sequence at K = 380, 7.3 instead of 13.1
    /// iterations and about 40 % less time (module docs). A warm run that does not converge
    /// is retried cold.
    pub warm_start: bool,
}

impl StructuredBackend {
    /// A backend with these settings (validated).
    pub fn new(settings: SolverSettings) -> Result<Self, MpcError> {
        settings.validate()?;
        Ok(StructuredBackend {
            settings,
            solver: StructuredSolver::new(structured_settings(&settings)),
            warm_start: true,
        })
    }

    /// The underlying solver (e.g. to adjust [`StructuredSettings`] beyond the shared ones).
    pub fn solver_mut(&mut self) -> &mut StructuredSolver {
        &mut self.solver
    }
}

impl ReleaseSolver for StructuredBackend {
    fn name(&self) -> &'static str {
        NAME
    }

    fn settings(&self) -> &SolverSettings {
        &self.settings
    }

    fn set_settings(&mut self, settings: SolverSettings) -> Result<(), MpcError> {
        settings.validate()?;
        self.settings = settings;
        self.solver.settings = structured_settings(&settings);
        Ok(())
    }

    /// A converged plan comes back with itself as [`ReleasePlan::warm_start_next_m3s`].
    fn solve(
        &mut self,
        problem: &ScenarioProblem,
        warm_start: Option<&[f64]>,
    ) -> Result<ReleasePlan, MpcError> {
        problem.check_shape()?;
        let start = warm_start.filter(|u| self.warm_start && u.len() == problem.horizon());
        let mut sol = match start {
            Some(u0) => self.solver.solve_from(problem, u0),
            None => self.solver.solve(problem),
        };
        if start.is_some() && sol.status != StructuredStatus::Converged {
            let warm_iterations = sol.iterations;
            sol = self.solver.solve(problem);
            sol.iterations += warm_iterations;
        }
        if sol.status != StructuredStatus::Converged {
            // A failed solve with level rows is retried in the other mode where both give the
            // same plan: hard rows as soft (exact wherever the hard ones hold, and the planner
            // hands hard rows over only when they have room), soft rows as hard when the hard
            // rows have room. The two paths differ near the dry level: at K = 1, 10 of 100
            // instances there ended uncertified with hard rows and 4 with soft ones (3 without
            // rows); with the retry, 0 and 0 (`failure_rates` in tests/chance_agreement.rs).
            // The plan is certified against the problem as given below.
            if let Some(other) = other_mode(problem) {
                let mut alt = problem.clone();
                alt.config.dry_constraint = other;
                let (first_iterations, first_time_s) = (sol.iterations, sol.solve_time_s);
                sol = self.solver.solve(&alt);
                sol.iterations += first_iterations;
                sol.solve_time_s += first_time_s;
            }
        }
        let status_text = format!("{:?}", sol.status);
        if sol.status != StructuredStatus::Converged {
            return Err(MpcError::SolveFailed {
                backend: NAME.into(),
                solver_status: status_text,
                iterations: sol.iterations,
                solve_time_s: sol.solve_time_s,
                reason: "the structured interior-point method did not converge".into(),
            });
        }
        let mut plan = certify_plan(
            problem,
            &sol.release_plan_m3s,
            BackendRun {
                backend: NAME,
                solver_status: status_text,
                converged: true,
                iterations: sol.iterations,
                solve_time_s: sol.solve_time_s,
            },
            &self.settings,
        )?;
        plan.warm_start_next_m3s = Some(plan.release_plan_m3s.clone());
        Ok(plan)
    }
}

/// The mode whose plan equals the plan of `problem`'s mode, for the retry of a failed solve:
/// soft rows for hard ones, hard rows for soft ones that leave room for a plan
/// ([`room_slack_m3`]); `None` without rows.
fn other_mode(problem: &ScenarioProblem) -> Option<DryConstraint> {
    match problem.config.dry_constraint {
        DryConstraint::None => None,
        DryConstraint::Scenario => Some(DryConstraint::SoftScenario),
        DryConstraint::SoftScenario => {
            let bounds = LevelBounds::of(problem)?;
            bounds
                .feasibility(problem)
                .has_room(room_slack_m3(problem))
                .then_some(DryConstraint::Scenario)
        }
    }
}

/// The structured IPM with Clarabel as the automatic fallback (see the module docs).
#[derive(Debug)]
pub struct StructuredWithFallback {
    structured: StructuredBackend,
    clarabel: ClarabelSolver,
    fallbacks: usize,
    last_fallback_reason: Option<String>,
}

impl StructuredWithFallback {
    /// Both backends with the same settings (validated).
    pub fn new(settings: SolverSettings) -> Result<Self, MpcError> {
        Ok(StructuredWithFallback {
            structured: StructuredBackend::new(settings)?,
            clarabel: ClarabelSolver::new(settings)?,
            fallbacks: 0,
            last_fallback_reason: None,
        })
    }

    /// How many solves so far went to Clarabel.
    pub fn fallbacks(&self) -> usize {
        self.fallbacks
    }

    /// Why the last solve that went to Clarabel did so.
    pub fn last_fallback_reason(&self) -> Option<&str> {
        self.last_fallback_reason.as_deref()
    }

    /// The structured backend (e.g. to adjust its own settings).
    pub fn structured_mut(&mut self) -> &mut StructuredBackend {
        &mut self.structured
    }
}

impl ReleaseSolver for StructuredWithFallback {
    fn name(&self) -> &'static str {
        NAME_FALLBACK
    }

    fn settings(&self) -> &SolverSettings {
        self.structured.settings()
    }

    fn set_settings(&mut self, settings: SolverSettings) -> Result<(), MpcError> {
        self.structured.set_settings(settings)?;
        self.clarabel.set_settings(settings)
    }

    /// When Clarabel answers, the structured plan (if it converged) stays the warm start of
    /// the next step: the structured solver starts from its own last iterate.
    fn solve(
        &mut self,
        problem: &ScenarioProblem,
        warm_start: Option<&[f64]>,
    ) -> Result<ReleasePlan, MpcError> {
        let (reason, structured_plan) = match self.structured.solve(problem, warm_start) {
            Ok(plan) if plan.status == PlanStatus::Optimal => return Ok(plan),
            Err(e @ MpcError::InvalidProblem { .. }) => return Err(e),
            Ok(plan) => (
                format!(
                    "structured plan not certified: {}",
                    plan.fallback_reason.as_deref().unwrap_or("degraded")
                ),
                plan.warm_start_next_m3s,
            ),
            Err(e) => (e.to_string(), None),
        };
        self.fallbacks += 1;
        self.last_fallback_reason = Some(reason);
        let mut plan = self.clarabel.solve(problem, None)?;
        plan.warm_start_next_m3s = structured_plan;
        Ok(plan)
    }

    fn reset(&mut self) {
        self.structured.reset();
        self.clarabel.reset();
    }
}
