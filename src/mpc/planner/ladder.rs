//! Rungs 2–9 of the ladder (module documentation of [`super`]): soften, presolve, route,
//! attempt, retry, certify, switch. What the step's answer then is, is [`super::verdict`]'s.

use std::panic::{catch_unwind, AssertUnwindSafe};

use super::verdict::{self, Answer, Run};
use super::{is_long_horizon, ReleasePlanner};
use crate::mpc::check::certify;
use crate::mpc::constraint::room_slack_m3;
use crate::mpc::plan::{Attempt, Rung};
use crate::mpc::{
    Backend, Deadline, DryConstraint, LevelBounds, Presolved, RawOutcome, ReleasePlan,
    ScenarioProblem, Termination,
};

/// One step of a validated problem: rungs 2 to 11.
pub(super) fn climb(planner: &mut ReleasePlanner, problem: &ScenarioProblem) -> ReleasePlan {
    let deadline = Deadline::after(planner.settings().time_limit_s);
    let softened = verdict::soften_if_without_room(problem);
    let (problem, cannot_hold) = match &softened {
        Some((soft, reason)) => (soft, reason.as_deref()),
        None => (problem, None),
    };
    let presolved = Presolved::new(problem);
    let warm = verdict::shifted(planner.warm_start_m3s.as_deref(), problem);
    let chain_name = planner.backends.name();
    let chain = &mut planner.backends;
    let mut attempts = Vec::new();
    let mut warm_next = None;
    let mut step = Step {
        problem,
        presolved: &presolved,
        deadline: &deadline,
        attempts: &mut attempts,
    };
    let answer = match chain.switch.as_mut() {
        Some(switch)
            if is_long_horizon(
                presolved.problem().horizon(),
                presolved.problem().scenario_count(),
            ) =>
        {
            step.run_backend(switch.as_mut(), Rung::LongHorizon, None, &mut warm_next)
        }
        switch => {
            let first = step.run_backend(
                chain.first.as_mut(),
                Rung::First,
                warm.as_deref(),
                &mut warm_next,
            );
            match switch {
                Some(switch) if !first.certified() && !deadline.expired() => {
                    step.run_backend(switch.as_mut(), Rung::Switch, None, &mut warm_next)
                }
                _ => first,
            }
        }
    };
    if !answer.has_plan() {
        // After a fallback for failure the next step starts cold.
        warm_next = None;
    }
    verdict::conclude(
        problem,
        answer,
        cannot_hold,
        verdict::Context {
            previous_plan_m3s: planner.previous_plan_m3s.as_deref(),
            solver_name: &chain_name,
            attempts,
            warm_start_next_m3s: warm_next,
        },
    )
}

/// What every attempt of one step shares.
struct Step<'s, 'p> {
    /// The problem after rung 2: what plans are certified and judged against.
    problem: &'s ScenarioProblem,
    /// The same, presolved (rung 3): what the backends solve.
    presolved: &'s Presolved<'p>,
    deadline: &'s Deadline,
    attempts: &'s mut Vec<Attempt>,
}

impl Step<'_, '_> {
    /// Rungs 5–8 on one backend: the attempt (warm if the backend uses a warm start and one
    /// is given), the cold retry, the retry in the other mode, and the certificate of the last
    /// iterate. The iterations add up over the retries. When the backend uses warm
    /// starts and gave a plan, that plan becomes `warm_next`.
    fn run_backend(
        &mut self,
        backend: &mut dyn Backend,
        rung: Rung,
        warm: Option<&[f64]>,
        warm_next: &mut Option<Vec<f64>>,
    ) -> Answer {
        let warm = warm.filter(|_| backend.uses_warm_start());
        let mut outcome = self.attempt(backend, rung, self.presolved, warm);
        let mut iterations = outcome.iterations;
        if warm.is_some() && self.may_retry(&outcome) {
            outcome = self.attempt(backend, Rung::ColdRetry, self.presolved, None);
            iterations += outcome.iterations;
        }
        if self.may_retry(&outcome) {
            if let Some(mode) = other_mode(self.problem) {
                let other = self.presolved.with_mode(mode);
                outcome = self.attempt(backend, Rung::OtherMode, &other, None);
                iterations += outcome.iterations;
            }
        }
        let name = backend.name();
        let run = Run {
            backend: name,
            solver_status: outcome.solver_status.clone(),
            iterations,
        };
        if !outcome.termination.has_plan() {
            let detail = outcome
                .detail
                .as_deref()
                .map(|d| format!(": {d}"))
                .unwrap_or_default();
            return Answer::NoPlan {
                reason: format!(
                    "{name} gave no plan: {} (status {}, {iterations} iterations){detail}",
                    outcome.termination.describe(),
                    outcome.solver_status
                ),
                run,
            };
        }
        let reduced = (outcome.termination == Termination::ReducedAccuracy)
            .then_some(outcome.solver_status.as_str());
        match certify(
            self.problem,
            &outcome.release_plan_m3s,
            reduced,
            backend.settings(),
        ) {
            Ok(certificate) => {
                if backend.uses_warm_start() {
                    *warm_next = Some(certificate.release_plan_m3s.clone());
                }
                Answer::Plan { certificate, run }
            }
            Err(why) => Answer::NoPlan {
                reason: format!("{name} gave an iterate that is no plan: {why}"),
                run,
            },
        }
    }

    /// One attempt, a panic caught (the backend is then reset), recorded.
    fn attempt(
        &mut self,
        backend: &mut dyn Backend,
        rung: Rung,
        presolved: &Presolved<'_>,
        warm: Option<&[f64]>,
    ) -> RawOutcome {
        let solved = catch_unwind(AssertUnwindSafe(|| {
            backend.solve(presolved, warm, self.deadline)
        }));
        let outcome = solved.unwrap_or_else(|_| {
            backend.reset();
            RawOutcome::without_plan(
                Termination::Panicked,
                "panic",
                "the backend panicked".into(),
            )
        });
        self.attempts.push(Attempt {
            backend: backend.name().to_string(),
            rung,
            dry_constraint: presolved.problem().config.dry_constraint,
            warm: warm.is_some(),
            termination: outcome.termination,
            solver_status: outcome.solver_status.clone(),
            iterations: outcome.iterations,
            solve_time_s: outcome.solve_time_s,
        });
        outcome
    }

    /// Whether a retry (rungs 6, 7) follows `outcome`: it left no plan, it neither ran out of
    /// time nor panicked, and time is left.
    fn may_retry(&self, outcome: &RawOutcome) -> bool {
        !outcome.termination.has_plan()
            && !matches!(
                outcome.termination,
                Termination::TimeLimit | Termination::Panicked
            )
            && !self.deadline.expired()
    }
}

/// Rung 7: the mode whose plan equals the plan of `problem`'s mode: soft rows for hard ones,
/// hard rows for soft ones that leave room for a plan ([`room_slack_m3`]); `None` without
/// rows.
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
