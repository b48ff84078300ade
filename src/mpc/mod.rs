//! The paper's scenario SOCP (Section 3.2), its solvers and strategies. Independent of FMI.
//!
//! - [`problem`]: [`ScenarioProblem`] (SI units): its step-invariant [`ProblemConfig`], the
//!   [`InflowScenarios`] in one contiguous buffer, [`ScenarioProblem::validate`], the
//!   solver-independent [`objective`], and the [`LakeGeometry`] that turns levels into
//!   storages.
//! - [`plan`]: the result, [`ReleasePlan`] with [`PlanStatus`] Optimal / Degraded / Fallback
//!   and the [`Attempt`]s that led to it.
//! - [`planner`]: [`ReleasePlanner`], the backends plus the previous plan: the one place that
//!   decides a step's answer, in one documented ladder (validate, soften, presolve, route,
//!   attempt, retry, certify, switch, judge, remember).
//! - [`presolve`]: [`Presolved`], the step's problem without its zero-weight scenarios and its
//!   scaled [`Units`], made once before any backend.
//! - [`solver`]: the backend interface [`Backend`] and its [`RawOutcome`], the chain
//!   [`Backends`] and [`make_solver`].
//! - [`settings`]: [`SolverSettings`] (tolerance, iteration and time limits).
//! - [`clarabel_backend`]: [`ClarabelSolver`], the SOCP/QP on Clarabel.
//! - [`constraint`]: the level constraints (storage above the dry level in every scenario):
//!   [`DryConstraint`], their rows on the cumulative release [`LevelBounds`], feasibility and
//!   the exact penalty of the soft version.
//! - [`guarantee`]: what the scenarios guarantee about a plan: the support scenarios, the
//!   a-posteriori violation level of the wait-and-judge theorem, the empirical check on fresh
//!   scenarios with its Clopper–Pearson bound.
//! - [`check`]: the independent optimality check [`check_optimality`] and [`certify`], the
//!   judgement of a backend's iterate the planner makes before it decides the status.
//! - [`structured`]: the structure-exploiting interior-point backend.
//! - [`scenario_count`](mod@scenario_count): the number of scenarios K.
//! - `instances` (feature `fixtures`, on for the tests and benchmarks): reproducible synthetic
//!   Lake Como instances.
//! - [`cli`]: `lario solve`.
//!
//! The strategies (which inflow a step plans for) are the controller's business:
//! [`crate::controller`].

pub mod check;
pub mod clarabel_backend;
pub mod cli;
pub mod constraint;
pub mod error;
pub mod guarantee;
#[cfg(feature = "fixtures")]
pub mod instances;
pub mod operating;
pub mod plan;
pub mod planner;
pub mod presolve;
pub mod problem;
pub mod scenario_count;
pub mod settings;
pub mod solver;
pub mod structured;

pub use check::{certify, check_optimality, Certificate};
pub use clarabel_backend::ClarabelSolver;
pub use constraint::{DryConstraint, LevelBounds};
pub use error::MpcError;
pub use guarantee::{ChanceReport, EmpiricalCheck};
pub use plan::{Attempt, FallbackSource, PlanStatus, ReleasePlan, Rung};
pub use planner::{is_long_horizon, ReleasePlanner, LONG_HORIZON_STEPS_PER_SCENARIO};
pub use presolve::{Presolved, Units};
pub(crate) use problem::objective_unchecked;
pub use problem::{
    objective, CostForm, InflowScenarios, LakeGeometry, ProblemConfig, ScenarioProblem,
};
pub use scenario_count::{binomial_tail, scenario_count, ScenarioBound};
pub use settings::SolverSettings;
pub use solver::{
    make_solver, Backend, Backends, Deadline, RawOutcome, Residuals, Termination, DEFAULT_SOLVER,
    SOLVER_NAMES,
};
