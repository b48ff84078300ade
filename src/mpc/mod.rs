//! The paper's scenario SOCP (Section 3.2), its solvers and strategies. Independent of FMI.
//!
//! - [`problem`]: [`ScenarioProblem`] (SI units): its step-invariant [`ProblemConfig`], the
//!   [`InflowScenarios`] in one contiguous buffer, [`ScenarioProblem::validate`], the
//!   solver-independent [`objective`], and the [`LakeGeometry`] that turns levels into
//!   storages.
//! - [`plan`]: the result, [`ReleasePlan`] with [`PlanStatus`] Optimal / Degraded / Fallback.
//! - [`solver`]: the backend trait [`ReleaseSolver`] and [`make_solver`].
//! - [`settings`]: [`SolverSettings`] (tolerance, iteration and time limits).
//! - [`clarabel_backend`]: [`ClarabelSolver`], the SOCP/QP on Clarabel.
//! - [`constraint`]: the level constraints (storage above the dry level in every scenario):
//!   [`DryConstraint`], their rows on the cumulative release [`LevelBounds`], feasibility and
//!   the exact penalty of the soft version.
//! - [`guarantee`]: what the scenarios guarantee about a plan: the support scenarios, the
//!   a-posteriori violation level of the wait-and-judge theorem, the empirical check on fresh
//!   scenarios with its Clopper–Pearson bound.
//! - [`check`]: the independent optimality check [`check_optimality`] and [`certify_plan`],
//!   which every backend uses to turn its raw answer into a [`ReleasePlan`].
//! - [`planner`]: [`ReleasePlanner`], backend plus previous plan: it validates each problem
//!   once, hands the backend its warm start and owns the fallback.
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
pub mod plan;
pub mod planner;
pub mod problem;
pub mod scenario_count;
pub mod settings;
pub mod solver;
pub mod structured;

pub use check::{certify_plan, check_optimality, BackendRun};
pub use clarabel_backend::{ClarabelSolver, Units};
pub use constraint::{DryConstraint, LevelBounds};
pub use error::MpcError;
pub use guarantee::{ChanceReport, EmpiricalCheck};
pub use plan::{FallbackSource, PlanStatus, ReleasePlan};
pub use planner::ReleasePlanner;
pub(crate) use problem::objective_unchecked;
pub use problem::{
    objective, CostForm, InflowScenarios, LakeGeometry, ProblemConfig, ScenarioProblem,
};
pub use scenario_count::{binomial_tail, scenario_count, ScenarioBound};
pub use settings::SolverSettings;
pub use solver::{make_solver, ReleaseSolver, DEFAULT_SOLVER, SOLVER_NAMES};
