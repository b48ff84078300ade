//! The structured solver behind the issue-3 interface ([`ReleaseSolver`]), and its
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

use super::{CostKind, SiData, StructuredSettings, StructuredSolver, StructuredStatus};
use crate::mpc::{
    certify_plan, BackendRun, ClarabelSolver, CostForm, MpcError, PlanStatus, ReleasePlan,
    ReleaseSolver, ScenarioProblem, SolverSettings,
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
    flat: Vec<f64>,
    /// Whether to warm-start from the previous plan shifted by one step. Default true:
    /// measured over a 24-step sequence at K = 380, 7.3 instead of 13.1 iterations and
    /// about 40 % less time (module docs). A warm run that does not converge is retried cold.
    pub warm_start: bool,
    previous: Option<Vec<f64>>,
}

impl StructuredBackend {
    /// A backend with these settings (validated).
    pub fn new(settings: SolverSettings) -> Result<Self, MpcError> {
        settings.validate()?;
        Ok(StructuredBackend {
            settings,
            solver: StructuredSolver::new(structured_settings(&settings)),
            flat: Vec::new(),
            warm_start: true,
            previous: None,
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

    fn solve(&mut self, problem: &ScenarioProblem) -> Result<ReleasePlan, MpcError> {
        problem.validate()?;
        self.flat.clear();
        for row in &problem.scenarios_m3s {
            self.flat.extend_from_slice(row);
        }
        let data = SiData {
            storage0_m3: problem.storage0_m3,
            dt_s: problem.dt_s,
            scenarios_m3s: &self.flat,
            k: problem.scenario_count(),
            demand_m3s: &problem.demand_m3s,
            release_min_m3s: problem.release_min_m3s,
            release_max_m3s: problem.release_max_m3s,
            storage_min_m3: problem.storage_min_m3,
            storage_max_m3: problem.storage_max_m3,
            c: problem.c,
            lambda: problem.lambda,
            cost: match problem.cost {
                CostForm::Norm => CostKind::Norm,
                CostForm::Quadratic => CostKind::Quadratic,
            },
        };
        let start = self
            .previous
            .as_ref()
            .filter(|p| self.warm_start && p.len() == data.h())
            .map(|p| {
                let mut shifted = p[1..].to_vec();
                shifted.push(p[p.len() - 1]);
                shifted
            });
        let mut sol = match &start {
            Some(u0) => self.solver.solve_from(&data, u0),
            None => self.solver.solve(&data),
        };
        if start.is_some() && sol.status != StructuredStatus::Converged {
            let warm_iterations = sol.iterations;
            sol = self.solver.solve(&data);
            sol.iterations += warm_iterations;
        }
        self.previous = None;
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
        let plan = certify_plan(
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
        self.previous = Some(plan.release_plan_m3s.clone());
        Ok(plan)
    }

    fn reset(&mut self) {
        self.previous = None;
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

    fn solve(&mut self, problem: &ScenarioProblem) -> Result<ReleasePlan, MpcError> {
        let reason = match self.structured.solve(problem) {
            Ok(plan) if plan.status == PlanStatus::Optimal => return Ok(plan),
            Err(e @ MpcError::InvalidProblem { .. }) => return Err(e),
            Ok(plan) => format!(
                "structured plan not certified: {}",
                plan.fallback_reason.as_deref().unwrap_or("degraded")
            ),
            Err(e) => e.to_string(),
        };
        self.fallbacks += 1;
        self.last_fallback_reason = Some(reason);
        self.clarabel.solve(problem)
    }

    fn reset(&mut self) {
        self.structured.reset();
        self.clarabel.reset();
    }
}
