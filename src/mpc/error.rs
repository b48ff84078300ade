//! The error type of the optimisation core.

/// Everything that can go wrong in [`crate::mpc`]. No function of the module panics; they
/// return one of these instead.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MpcError {
    /// A field of a [`crate::mpc::ScenarioProblem`] is wrong. Nothing was solved.
    #[error("invalid problem: {field} = {value}: {reason}")]
    InvalidProblem {
        /// The field, with an index where it helps, e.g. `scenarios_m3s[3][7]`.
        field: String,
        /// The offending value as text (e.g. `NaN`, `24`).
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A [`crate::mpc::SolverSettings`] value is out of range.
    #[error("invalid solver setting: {field} = {value}: {reason}")]
    InvalidSettings {
        /// The setting.
        field: &'static str,
        /// The offending value as text.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An argument of a helper function (e.g. [`crate::mpc::scenario_count()`]) is out of range.
    #[error("invalid argument: {name} = {value}: {reason}")]
    InvalidArgument {
        /// The argument.
        name: &'static str,
        /// The offending value as text.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The backend could not set the problem up (e.g. the solver library rejected the data).
    #[error("solver setup failed ({backend}): {reason}")]
    Setup {
        /// Backend name.
        backend: String,
        /// The library's message.
        reason: String,
    },
    /// The backend ran but produced no usable plan: infeasible, iteration or time limit,
    /// numerical failure, or an answer that is not finite. [`crate::mpc::ReleasePlanner`]
    /// turns this into a flagged fallback plan.
    #[error("solve failed ({backend}, status {solver_status}, {iterations} iterations): {reason}")]
    SolveFailed {
        /// Backend name.
        backend: String,
        /// The backend's own status, e.g. Clarabel's `MaxIterations`.
        solver_status: String,
        /// Iterations performed.
        iterations: u32,
        /// Wall time spent \[s\].
        solve_time_s: f64,
        /// Why the answer is not usable.
        reason: String,
    },
    /// No backend of this name exists (see [`crate::mpc::SOLVER_NAMES`]).
    #[error("unknown solver {0:?} (available: {names})", names = crate::mpc::SOLVER_NAMES.join(", "))]
    UnknownSolver(String),
}

impl MpcError {
    /// Shorthand for [`MpcError::InvalidProblem`].
    pub(crate) fn invalid(
        field: impl Into<String>,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Self {
        MpcError::InvalidProblem {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}
