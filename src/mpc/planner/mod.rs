//! The planner: the backends plus the previous plan, and the one place that decides what a
//! step's answer is. Backends only report raw outcomes ([`crate::mpc::RawOutcome`]); every
//! decision about retrying, softening, switching backend, and calling a plan Optimal,
//! Degraded or a fallback is made here, in this order.
//!
//! # The ladder of one step ([`ReleasePlanner::plan`])
//!
//! 1. **Validate** the problem ([`ScenarioProblem::validate`]). An invalid problem is an
//!    `Err`: nothing is solved and the remembered plans are kept. Everything below answers
//!    `Ok`.
//! 2. **Soften** hard level rows (`dry_constraint = "scenario"`) that no plan in the box can
//!    satisfy (the lake at the dry level with the worst scenario's inflow below the minimum
//!    release) or that leave no room for an interior-point method
//!    ([`crate::mpc::constraint::room_slack_m3`]): the step solves their soft version, whose
//!    exact penalty gives the hard plan wherever one exists. When the rows cannot hold, the
//!    plan is at most Degraded and `fallback_reason` says at which hour, in which scenario and
//!    by how much.
//! 3. **Presolve and scale, once** ([`crate::mpc::Presolved`]): drop the zero-weight
//!    scenarios and choose the scaled units. Every attempt below solves that problem in those
//!    units.
//! 4. **Route** a long horizon: with H ≥ 48·K ([`LONG_HORIZON_STEPS_PER_SCENARIO`], K after
//!    the presolve) and a switch backend in the chain (`structured+clarabel`), the step starts
//!    with the switch backend ([`is_long_horizon`]). Every iteration of the structured method
//!    forms and factors a dense `H×H` matrix (`O(K·H² + H³)` work, `O(H²)` memory), Clarabel a
//!    sparse one of `O(K·H)` entries, so the structured method's lead shrinks as H grows and
//!    grows with K. The threshold is where Clarabel became the faster at K = 1; at K = 10 and
//!    100 the rule routes no problem on which the structured method was the faster
//!    (docs/structured-solver.md, "Long horizons"). The paper's H = 24 is below it for every K.
//! 5. **Attempt**: the backend runs once, from the warm start (the previous step's certified
//!    plan of the warm-starting backend, shifted by one step) if it uses one
//!    ([`crate::mpc::Backend::uses_warm_start`]).
//! 6. **Retry cold**: a warm attempt that leaves no plan is repeated cold on the same backend.
//! 7. **Retry in the other mode**: an attempt with level rows that still leaves no plan is
//!    repeated in the mode whose plan is the same: hard rows as soft (exact wherever the hard
//!    ones hold; rung 2 hands hard rows over only when they have room), soft rows as hard when
//!    the hard rows have room. The interior-point paths differ near the dry level, so one
//!    mode may converge where the other does not (docs/structured-solver.md counts them).
//! 8. **Certify** the last iterate of a backend that converged or stopped at reduced
//!    accuracy ([`crate::mpc::check::certify`]): clamp it to the box, recompute J in SI, bound
//!    its suboptimality independently. An iterate that is not H finite values, or whose J is
//!    not finite, is no plan.
//! 9. **Switch**: when the first backend's answer is not a certified plan, the switch backend
//!    (Clarabel in `structured+clarabel`) runs rungs 5–8 (it has no warm start) and its
//!    answer, plan or not, is the step's. The first backend's uncertified plan then only
//!    remains its warm start for the next step.
//! 10. **Judge** ([`plan_status`], the one function that decides a plan's status): Optimal
//!     for a certified plan of rows that can hold; Degraded for an uncertified plan or rows
//!     that cannot hold, unless the fallback's merit (J, plus ρ·total excess over the level
//!     rows, ρ of [`crate::mpc::constraint::soft_penalty_per_m3`]) is lower than an
//!     uncertified plan's, which makes it a Fallback; Fallback when no backend gave a plan.
//!     The fallback is (a) the previous plan shifted by one step (its last value repeated),
//!     clamped to the current bounds, if one of length H exists; else (b) the demand w clamped
//!     to [u_min, u_max].
//! 11. **Remember** the plan returned as the previous plan, and the warm-starting backend's
//!     certified plan as the next warm start (none after a fallback for failure: the next
//!     step starts cold).
//!
//! Two rules hold on every rung. The time limit ([`SolverSettings::time_limit_s`]) is the
//! step's whole budget: every attempt gets what is left of it, the backends check it inside
//! their long loops, and a rung after an attempt that ran out of time, or after the budget is
//! spent, is not climbed (the first attempt always runs, so a spent budget still reports the
//! backend's time-limit status). A backend that panics is caught, reset and not retried; the
//! ladder goes on with the switch backend.
//!
//! The plan records every attempt ([`ReleasePlan::attempts`]): why a plan is what it is can be
//! read from the plan alone.

mod ladder;
mod verdict;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::{
    make_solver, Backend, Backends, FallbackSource, MpcError, ReleasePlan, ScenarioProblem,
    SolverSettings,
};
pub use verdict::plan_status;

/// Rung 4 of the ladder: a step whose horizon has at least this many steps per scenario
/// (H ≥ 48·K) starts with the switch backend (Clarabel), when the planner has one. Measured
/// (docs/structured-solver.md, "Long horizons"): at K = 1 the structured solver was 1.08× the
/// faster at H = 40 and Clarabel 1.18× the faster at H = 48; at K = 10 the crossover lay
/// between H = 96 and 128, and at K = 100 beyond H = 512, so H ≥ 48·K routes no problem the
/// structured solver solved faster there.
pub const LONG_HORIZON_STEPS_PER_SCENARIO: usize = 48;

/// Rung 4: whether a presolved problem of horizon `horizon` and `scenarios` scenarios is long
/// enough to start with the switch backend.
pub fn is_long_horizon(horizon: usize, scenarios: usize) -> bool {
    horizon >= LONG_HORIZON_STEPS_PER_SCENARIO.saturating_mul(scenarios)
}

/// The backends plus the last plan they produced: the one place that keeps the previous plan
/// and decides a step's answer (the ladder of the module documentation).
///
/// [`ReleasePlanner::plan`] never panics. It returns `Err` only for an invalid problem.
///
/// `Clone` and serde keep the solver's name and settings and the remembered plans; the
/// backends themselves are built afresh (their caches are not state).
pub struct ReleasePlanner {
    backends: Backends,
    previous_plan_m3s: Option<Vec<f64>>,
    warm_start_m3s: Option<Vec<f64>>,
}

impl ReleasePlanner {
    /// A planner over these backends (one backend, or a [`Backends`] chain), with no previous
    /// plan.
    pub fn new(backends: impl Into<Backends>) -> Self {
        ReleasePlanner {
            backends: backends.into(),
            previous_plan_m3s: None,
            warm_start_m3s: None,
        }
    }

    /// A planner over the backends of this solver name (see [`crate::mpc::SOLVER_NAMES`]).
    pub fn with_solver(name: &str, settings: SolverSettings) -> Result<Self, MpcError> {
        Ok(ReleasePlanner::new(make_solver(name, settings)?))
    }

    /// The solver's name: the backends of the chain joined by `+` (`"structured+clarabel"`).
    pub fn solver_name(&self) -> String {
        self.backends.name()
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

    /// The first backend of the chain (e.g. to change its settings alone).
    pub fn solver_mut(&mut self) -> &mut dyn Backend {
        self.backends.first.as_mut()
    }

    /// The first backend of the chain.
    pub fn solver(&self) -> &dyn Backend {
        self.backends.first.as_ref()
    }

    /// The backend the planner switches to (rung 9), if any.
    pub fn switch_solver_mut(&mut self) -> Option<&mut dyn Backend> {
        match &mut self.backends.switch {
            Some(b) => Some(b.as_mut()),
            None => None,
        }
    }

    /// The settings of the first backend (the time limit of a step, the tolerances).
    pub fn settings(&self) -> &SolverSettings {
        self.backends.first.settings()
    }

    /// Replaces the settings of every backend (validated first).
    pub fn set_settings(&mut self, settings: SolverSettings) -> Result<(), MpcError> {
        settings.validate()?;
        self.backends.first.set_settings(settings)?;
        if let Some(switch) = &mut self.backends.switch {
            switch.set_settings(settings)?;
        }
        Ok(())
    }

    /// The last plan returned (of any status), if any.
    pub fn previous_plan_m3s(&self) -> Option<&[f64]> {
        self.previous_plan_m3s.as_deref()
    }

    /// Forgets the previous plan (e.g. on an FMU reset) and the backends' cached state.
    pub fn reset(&mut self) {
        self.previous_plan_m3s = None;
        self.warm_start_m3s = None;
        self.backends.first.reset();
        if let Some(switch) = &mut self.backends.switch {
            switch.reset();
        }
    }

    /// Replaces the remembered plan; the next solve starts cold.
    pub fn set_previous_plan(&mut self, plan_m3s: Option<Vec<f64>>) {
        self.previous_plan_m3s = plan_m3s;
        self.warm_start_m3s = None;
    }

    /// The fallback plan for `problem` now (rung 10) and its source. The problem must be
    /// valid.
    pub fn fallback_plan(&self, problem: &ScenarioProblem) -> (Vec<f64>, FallbackSource) {
        verdict::fallback_plan(self.previous_plan_m3s.as_deref(), problem)
    }

    /// Solves one step: climbs the ladder of the module documentation and remembers the plan
    /// returned.
    pub fn plan(&mut self, problem: &ScenarioProblem) -> Result<ReleasePlan, MpcError> {
        problem.validate()?;
        let plan = ladder::climb(self, problem);
        self.previous_plan_m3s = Some(plan.release_plan_m3s.clone());
        self.warm_start_m3s = plan.warm_start_next_m3s.clone();
        Ok(plan)
    }
}

/// What a planner is, apart from its backends' caches.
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
            solver: self.backends.name(),
            settings: *self.settings(),
            previous_plan_m3s: self.previous_plan_m3s.clone(),
            warm_start_m3s: self.warm_start_m3s.clone(),
        }
    }

    fn from_state(state: PlannerState) -> Result<Self, MpcError> {
        Ok(ReleasePlanner {
            backends: make_solver(&state.solver, state.settings)?,
            previous_plan_m3s: state.previous_plan_m3s,
            warm_start_m3s: state.warm_start_m3s,
        })
    }
}

impl Clone for ReleasePlanner {
    /// The same backends (by name and settings, built afresh) and the same remembered plans.
    fn clone(&self) -> Self {
        ReleasePlanner::from_state(self.state()).unwrap_or_else(|_| {
            // Only a chain built by hand from backends without a solver name gets here (a
            // test's); keep the plans all the same, with the default backends.
            ReleasePlanner {
                backends: make_solver(super::DEFAULT_SOLVER, SolverSettings::DEFAULT)
                    .expect("the default backends with the default settings build"),
                previous_plan_m3s: self.previous_plan_m3s.clone(),
                warm_start_m3s: self.warm_start_m3s.clone(),
            }
        })
    }
}

impl std::fmt::Debug for ReleasePlanner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReleasePlanner")
            .field("solver", &self.backends.name())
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
