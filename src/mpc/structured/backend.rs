//! The structured solver behind the backend interface ([`Backend`]), `"structured"`: one
//! attempt of the dedicated IPM on the presolved problem, reported as it ended. Retrying a
//! failed attempt (cold, or in the other mode of the level rows) and switching to Clarabel are
//! rungs of the planner's ladder ([`crate::mpc::ReleasePlanner`]), not of this backend.

use super::{StructuredSettings, StructuredSolver, StructuredStatus};
use crate::mpc::{
    Backend, Deadline, MpcError, Presolved, RawOutcome, Residuals, SolverSettings, Termination,
};

const NAME: &str = "structured";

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

/// The dedicated structured IPM as a [`Backend`].
#[derive(Debug, Clone)]
pub struct StructuredBackend {
    settings: SolverSettings,
    solver: StructuredSolver,
    /// Whether to start from the warm start the planner hands over (the previous step's plan
    /// shifted by one step). Default true: it saves about 40 % of the iterations of a
    /// closed-loop step (module docs, "Warm start"; measured in docs/structured-solver.md).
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

/// What a structured status means for the planner.
fn termination(status: StructuredStatus) -> Termination {
    match status {
        StructuredStatus::Converged => Termination::Converged,
        StructuredStatus::MaxIterations => Termination::IterationLimit,
        StructuredStatus::Stalled => Termination::Stalled,
        StructuredStatus::TimeLimit => Termination::TimeLimit,
        StructuredStatus::NumericalError => Termination::NumericalError,
        StructuredStatus::Unsupported(_) => Termination::Unsupported,
    }
}

impl Backend for StructuredBackend {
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

    fn uses_warm_start(&self) -> bool {
        self.warm_start
    }

    fn solve(
        &mut self,
        presolved: &Presolved<'_>,
        warm_start: Option<&[f64]>,
        deadline: &Deadline,
    ) -> RawOutcome {
        let problem = presolved.problem();
        if let Err(e) = problem.check_shape() {
            return RawOutcome::without_plan(Termination::Unsupported, "none", e.to_string());
        }
        let start = warm_start.filter(|u| self.warm_start && u.len() == problem.horizon());
        let sol = self
            .solver
            .solve_presolved(presolved, start, deadline.instant());
        RawOutcome {
            termination: termination(sol.status),
            solver_status: sol.status.name().to_string(),
            release_plan_m3s: sol.release_plan_m3s,
            residuals: Residuals {
                primal: sol.primal_residual,
                dual: sol.dual_residual,
                gap: sol.gap,
            },
            iterations: sol.iterations,
            solve_time_s: sol.solve_time_s,
            detail: match sol.status {
                StructuredStatus::Unsupported(why) => Some(why.to_string()),
                _ => None,
            },
        }
    }
}
