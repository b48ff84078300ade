//! The backend interface: one attempt at a presolved problem, and its raw outcome.
//!
//! A backend ([`Backend`]) runs one solve and reports how it ended ([`RawOutcome`]: its
//! [`Termination`], its last iterate, its residuals). It decides nothing: whether to retry,
//! soften, switch to another backend, or call the answer Optimal, Degraded or a fallback is
//! the ladder of [`crate::mpc::ReleasePlanner`], the one place that does.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{ClarabelSolver, MpcError, Presolved, SolverSettings};

/// Names accepted by [`make_solver`] (and `lario solve --solver`, the FMU's `solver`):
/// `"clarabel"` the general conic solver, `"structured"` the structure-exploiting IPM of
/// [`crate::mpc::structured`] alone, `"structured+clarabel"` that IPM with Clarabel as the
/// backend the planner switches to when the IPM does not give a certified plan.
pub const SOLVER_NAMES: &[&str] = &["clarabel", "structured", "structured+clarabel"];

/// The backends the ScenarioMPC FMU and `lario solve` use unless told otherwise: the structured
/// IPM, with Clarabel whenever it does not certify its plan (measured 44× faster than Clarabel
/// alone at K = 380, docs/structured-solver.md).
pub const DEFAULT_SOLVER: &str = "structured+clarabel";

/// How a backend's attempt ended. Only [`Termination::Converged`] and
/// [`Termination::ReducedAccuracy`] leave an iterate the planner may use as a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The stopping criteria were met at full accuracy.
    Converged,
    /// The solver stopped at reduced accuracy (Clarabel's `AlmostSolved`): a usable iterate
    /// that cannot be certified Optimal by the solver's own account.
    ReducedAccuracy,
    /// The iteration limit was reached first.
    IterationLimit,
    /// The step's wall-time limit was reached first.
    TimeLimit,
    /// The steps became too short to make progress.
    Stalled,
    /// The solver reported the problem infeasible or unbounded.
    Infeasible,
    /// A factorisation failed, an iterate left the cone or a value became non-finite.
    NumericalError,
    /// The backend cannot take this problem (its `detail` says why).
    Unsupported,
    /// The solver could not be set up for the problem (its `detail` has the library's message).
    SetupFailed,
    /// The backend panicked; the planner caught it and reset the backend.
    Panicked,
}

impl Termination {
    /// Whether the attempt left an iterate that may become a plan.
    pub fn has_plan(self) -> bool {
        matches!(self, Termination::Converged | Termination::ReducedAccuracy)
    }

    /// Why an attempt without a plan gave none, in words.
    pub fn describe(self) -> &'static str {
        match self {
            Termination::Converged => "converged",
            Termination::ReducedAccuracy => "reduced accuracy",
            Termination::IterationLimit => "iteration limit reached",
            Termination::TimeLimit => "time limit reached",
            Termination::Stalled => "the steps stalled",
            Termination::Infeasible => "reported infeasible or unbounded",
            Termination::NumericalError => "numerical failure",
            Termination::Unsupported => "the problem is not supported",
            Termination::SetupFailed => "solver setup failed",
            Termination::Panicked => "the backend panicked",
        }
    }
}

/// A backend's final residuals, in its own scaled units (NaN where it does not report one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Residuals {
    /// Relative primal residual.
    pub primal: f64,
    /// Relative dual residual.
    pub dual: f64,
    /// Duality gap (the structured IPM: complementarity sᵀz).
    pub gap: f64,
}

impl Residuals {
    /// No residual known.
    pub const UNKNOWN: Residuals = Residuals {
        primal: f64::NAN,
        dual: f64::NAN,
        gap: f64::NAN,
    };
}

/// What one attempt of a backend produced, before any judgement.
#[derive(Debug, Clone, PartialEq)]
pub struct RawOutcome {
    /// How the attempt ended.
    pub termination: Termination,
    /// The backend's own status, e.g. Clarabel's `"Solved"` or the IPM's `"MaxIterations"`.
    pub solver_status: String,
    /// The last iterate's release plan in SI units \[m³/s\] (H values; may be empty when the
    /// attempt ended before it had one). Meaningful as a plan only if
    /// [`Termination::has_plan`].
    pub release_plan_m3s: Vec<f64>,
    /// The final residuals.
    pub residuals: Residuals,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Wall time of the attempt, including any (re)build of the solver \[s\].
    pub solve_time_s: f64,
    /// More than the status says, when the backend knows it (a library's error message).
    pub detail: Option<String>,
}

impl RawOutcome {
    /// An attempt that ended without a plan or iterations (set-up failures, refusals).
    pub fn without_plan(termination: Termination, solver_status: &str, detail: String) -> Self {
        RawOutcome {
            termination,
            solver_status: solver_status.to_string(),
            release_plan_m3s: Vec::new(),
            residuals: Residuals::UNKNOWN,
            iterations: 0,
            solve_time_s: 0.0,
            detail: Some(detail),
        }
    }
}

/// The wall-time budget of one step: every attempt of the planner's ladder draws on it, and
/// the backends check it inside their long loops ([`SolverSettings::time_limit_s`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Deadline {
    start: Instant,
    limit_s: f64,
}

impl Deadline {
    /// A budget of `limit_s` seconds (may be +∞) from now.
    pub fn after(limit_s: f64) -> Deadline {
        Deadline {
            start: Instant::now(),
            limit_s,
        }
    }

    /// No limit.
    pub fn none() -> Deadline {
        Deadline::after(f64::INFINITY)
    }

    /// Seconds left (0 once expired; +∞ without a limit).
    pub fn remaining_s(&self) -> f64 {
        (self.limit_s - self.start.elapsed().as_secs_f64()).max(0.0)
    }

    /// Whether the budget is spent.
    pub fn expired(&self) -> bool {
        self.start.elapsed().as_secs_f64() > self.limit_s
    }

    /// The instant the budget ends, if it is finite and representable.
    pub fn instant(&self) -> Option<Instant> {
        if !self.limit_s.is_finite() {
            return None;
        }
        std::time::Duration::try_from_secs_f64(self.limit_s.max(0.0))
            .ok()
            .and_then(|d| self.start.checked_add(d))
    }
}

/// One solver behind the planner.
///
/// Contract for implementors:
/// - The problem comes presolved ([`Presolved`]: validated, zero-weight scenarios dropped,
///   units chosen) from [`crate::mpc::ReleasePlanner`]; a backend solves it in those units and
///   does not validate again. It checks only the O(1) shape
///   ([`crate::mpc::ScenarioProblem::check_shape`]) before it indexes, so a caller that skips
///   validation gets an outcome without a plan, never a panic.
/// - `warm_start`, when given, is a plan of H values inside the release bounds to start from
///   (the planner passes it only to a backend whose [`Backend::uses_warm_start`] is true).
/// - The attempt stops by `deadline` ([`Termination::TimeLimit`]), checked inside the long
///   loops as well as between iterations.
/// - Report the outcome as it is: the termination, the backend's own status, the last iterate
///   in SI units and the residuals. No retry, no fallback, no certification: those are the
///   planner's.
/// - Never panic. Internal caches (e.g. a factorised KKT system kept between calls for the
///   same H and K) are allowed; [`Backend::reset`] drops them.
pub trait Backend: Send {
    /// The backend's name, e.g. `"clarabel"`.
    fn name(&self) -> &'static str;
    /// The current settings.
    fn settings(&self) -> &SolverSettings;
    /// Replaces the settings (validated first); applies from the next solve.
    fn set_settings(&mut self, settings: SolverSettings) -> Result<(), MpcError>;
    /// Whether the backend starts from a warm start when it is given one.
    fn uses_warm_start(&self) -> bool {
        false
    }
    /// One attempt at a presolved problem, optionally from a warm start, within `deadline`.
    fn solve(
        &mut self,
        problem: &Presolved<'_>,
        warm_start: Option<&[f64]>,
        deadline: &Deadline,
    ) -> RawOutcome;
    /// Drops any cached state; the next solve starts from scratch.
    fn reset(&mut self) {}
}

/// The backends of a planner, in the order of its ladder: the one it starts with, and the one
/// it switches to when the first gives no certified plan (Clarabel in `structured+clarabel`).
pub struct Backends {
    pub(crate) first: Box<dyn Backend>,
    pub(crate) switch: Option<Box<dyn Backend>>,
}

impl Backends {
    /// One backend, nothing to switch to.
    pub fn single(backend: Box<dyn Backend>) -> Backends {
        Backends {
            first: backend,
            switch: None,
        }
    }

    /// `first`, and `switch` when `first` gives no certified plan.
    pub fn with_switch(first: Box<dyn Backend>, switch: Box<dyn Backend>) -> Backends {
        Backends {
            first,
            switch: Some(switch),
        }
    }

    /// The name of the chain: the first backend's, then `+` and the switch's
    /// (`"structured+clarabel"`).
    pub fn name(&self) -> String {
        match &self.switch {
            Some(switch) => format!("{}+{}", self.first.name(), switch.name()),
            None => self.first.name().to_string(),
        }
    }
}

impl<B: Backend + 'static> From<Box<B>> for Backends {
    fn from(backend: Box<B>) -> Backends {
        Backends::single(backend)
    }
}

impl From<Box<dyn Backend>> for Backends {
    fn from(backend: Box<dyn Backend>) -> Backends {
        Backends::single(backend)
    }
}

/// The backends of a solver name (see [`SOLVER_NAMES`]).
pub fn make_solver(name: &str, settings: SolverSettings) -> Result<Backends, MpcError> {
    settings.validate()?;
    let structured = || super::structured::StructuredBackend::new(settings);
    match name {
        "clarabel" => Ok(Backends::single(Box::new(ClarabelSolver::new(settings)?))),
        "structured" => Ok(Backends::single(Box::new(structured()?))),
        "structured+clarabel" => Ok(Backends::with_switch(
            Box::new(structured()?),
            Box::new(ClarabelSolver::new(settings)?),
        )),
        other => Err(MpcError::UnknownSolver(other.to_string())),
    }
}
