//! Rungs 2 and 10 of the ladder (module documentation of [`super`]): the softening of hard
//! rows without room, and the judgement of the step's answer: its status ([`plan_status`]),
//! the fallback, the reasons.

use crate::mpc::check::Certificate;
use crate::mpc::constraint::{room_slack_m3, soft_penalty_per_m3};
use crate::mpc::plan::Attempt;
use crate::mpc::{
    objective_unchecked, DryConstraint, FallbackSource, LevelBounds, PlanStatus, ReleasePlan,
    ScenarioProblem,
};

/// The backend that gave an answer: its name, its last status and its iterations, retries
/// included.
#[derive(Debug, Clone)]
pub(super) struct Run {
    pub backend: &'static str,
    pub solver_status: String,
    pub iterations: u32,
}

/// A backend's answer after rungs 5–8.
#[derive(Debug, Clone)]
pub(super) enum Answer {
    /// A plan and its certificate.
    Plan { certificate: Certificate, run: Run },
    /// No plan, and why.
    NoPlan { reason: String, run: Run },
}

impl Answer {
    /// Whether the answer is a plan.
    pub fn has_plan(&self) -> bool {
        matches!(self, Answer::Plan { .. })
    }

    /// Whether the answer is a certified plan (nothing for the switch backend to do).
    pub fn certified(&self) -> bool {
        matches!(self, Answer::Plan { certificate, .. } if certificate.certified())
    }
}

/// The status of a step's plan: the one function that decides it (rung 10).
///
/// - `certified`: `None` if no backend gave a plan, else whether its plan is certified
///   ([`Certificate::certified`]);
/// - `rows_hold`: false when rung 2 found that the hard level rows cannot hold;
/// - `fallback_is_better`: whether the fallback's merit is below the answer's (asked only of an
///   uncertified plan).
///
/// No plan: [`PlanStatus::Fallback`]. An uncertified plan: Fallback if the fallback is better,
/// else [`PlanStatus::Degraded`]. A certified plan: [`PlanStatus::Optimal`], or Degraded if the
/// rows cannot hold.
pub fn plan_status(
    certified: Option<bool>,
    rows_hold: bool,
    fallback_is_better: bool,
) -> PlanStatus {
    match certified {
        None => PlanStatus::Fallback,
        Some(false) if fallback_is_better => PlanStatus::Fallback,
        Some(false) => PlanStatus::Degraded,
        Some(true) if !rows_hold => PlanStatus::Degraded,
        Some(true) => PlanStatus::Optimal,
    }
}

/// What the verdict needs besides the problem and the answer.
pub(super) struct Context<'a> {
    pub previous_plan_m3s: Option<&'a [f64]>,
    pub solver_name: &'a str,
    pub attempts: Vec<Attempt>,
    pub warm_start_next_m3s: Option<Vec<f64>>,
}

/// Rung 10: the step's plan from the answer. `cannot_hold` is rung 2's reason when the hard
/// rows cannot hold (`problem` is then their soft version).
pub(super) fn conclude(
    problem: &ScenarioProblem,
    answer: Answer,
    cannot_hold: Option<&str>,
    context: Context<'_>,
) -> ReleasePlan {
    let solve_time_s: f64 = context.attempts.iter().map(|a| a.solve_time_s).sum();
    let (fallback, source) = fallback_plan(context.previous_plan_m3s, problem);
    let mut plan = match answer {
        Answer::Plan { certificate, run } => {
            let merits = (!certificate.certified()).then(|| {
                let fallback_objective = objective_unchecked(problem, &fallback);
                (
                    merit(problem, &fallback, fallback_objective),
                    merit(
                        problem,
                        &certificate.release_plan_m3s,
                        certificate.objective,
                    ),
                )
            });
            let status = plan_status(
                Some(certificate.certified()),
                cannot_hold.is_none(),
                merits.is_some_and(|(fallback, plan)| fallback < plan),
            );
            let shortfalls =
                (!certificate.shortfalls.is_empty()).then(|| certificate.shortfalls.join("; "));
            let mut plan = ReleasePlan {
                release_plan_m3s: certificate.release_plan_m3s,
                objective: certificate.objective,
                status,
                fallback_reason: shortfalls.clone(),
                fallback_source: None,
                backend: run.backend.to_string(),
                solver_status: run.solver_status,
                iterations: run.iterations,
                solve_time_s,
                suboptimality_bound: Some(certificate.suboptimality_bound),
                warm_start_next_m3s: context.warm_start_next_m3s,
                attempts: context.attempts,
            };
            if status == PlanStatus::Fallback {
                let (fallback_merit, plan_merit) = merits.unwrap_or_default();
                plan.fallback_reason = Some(format!(
                    "{}; the fallback ({}) has a lower objective ({fallback_merit:.6e} < {plan_merit:.6e})",
                    shortfalls.as_deref().unwrap_or("degraded answer"),
                    source_name(source),
                ));
                plan.objective = objective_unchecked(problem, &fallback);
                plan.release_plan_m3s = fallback;
                plan.fallback_source = Some(source);
            }
            plan
        }
        Answer::NoPlan { reason, run } => ReleasePlan {
            objective: objective_unchecked(problem, &fallback),
            release_plan_m3s: fallback,
            status: plan_status(None, cannot_hold.is_none(), false),
            fallback_reason: Some(format!("{reason}; using the {}", source_name(source))),
            fallback_source: Some(source),
            backend: context.solver_name.to_string(),
            solver_status: run.solver_status,
            iterations: run.iterations,
            solve_time_s,
            suboptimality_bound: None,
            warm_start_next_m3s: None,
            attempts: context.attempts,
        },
    };
    if let Some(reason) = cannot_hold {
        let excess = LevelBounds::of(problem)
            .map(|b| b.excess(problem.config.dt_s, &plan.release_plan_m3s))
            .unwrap_or_default();
        let note = format!(
            "{reason}; the soft version's plan minimises the excess: {:.3e} m³ at most, at hour {}",
            excess.max_m3,
            excess.hour + 1
        );
        plan.fallback_reason = Some(match plan.fallback_reason.take() {
            Some(other) => format!("{note}; {other}"),
            None => note,
        });
    }
    plan
}

/// The fallback of rung 10 and its source: the previous plan shifted by one step, else the
/// demand clamped to the bounds. The problem must be valid.
pub(super) fn fallback_plan(
    previous_plan_m3s: Option<&[f64]>,
    problem: &ScenarioProblem,
) -> (Vec<f64>, FallbackSource) {
    match shifted(previous_plan_m3s, problem) {
        Some(plan) => (plan, FallbackSource::ShiftedPrevious),
        None => (
            problem.clamp_plan(&problem.demand_m3s),
            FallbackSource::ClampedDemand,
        ),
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

/// Rung 2: for hard rows without room, the soft version of the problem, and, if the rows
/// cannot hold at all, why.
pub(super) fn soften_if_without_room(
    problem: &ScenarioProblem,
) -> Option<(ScenarioProblem, Option<String>)> {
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
pub(super) fn shifted(plan: Option<&[f64]>, problem: &ScenarioProblem) -> Option<Vec<f64>> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Every combination of the evidence, and the status it gives.
    #[test]
    fn the_status_table() {
        use PlanStatus::*;
        for rows_hold in [true, false] {
            for better in [true, false] {
                assert_eq!(plan_status(None, rows_hold, better), Fallback);
            }
            assert_eq!(plan_status(Some(false), rows_hold, true), Fallback);
            assert_eq!(plan_status(Some(false), rows_hold, false), Degraded);
            // The fallback's merit is not asked of a certified plan.
            for better in [true, false] {
                assert_eq!(
                    plan_status(Some(true), rows_hold, better),
                    if rows_hold { Optimal } else { Degraded }
                );
            }
        }
    }
}
