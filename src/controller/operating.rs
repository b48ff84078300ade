//! The step's plan under the operating objective ([`crate::mpc::operating`]): the strategy's
//! inflow paths over the hourly horizon and `horizon_days` days after it, the daily part as
//! the paths' daily means, solved by the operating interior point with Clarabel behind it.
//!
//! The step reports the hourly part as it would under the paper's objective (the same
//! [`ScenarioProblem`] over H hours, so the chance report, the next-hour inflow and the
//! predicted lowest level mean what they mean there); the plan's `objective` is the operating
//! cost C(u) of the whole horizon, its `suboptimality_bound` the interior point's duality gap.
//! The empirical check on fresh scenarios is the paper problem's and does not run.

use std::time::Instant;

use super::{Controller, ControllerError, StepInput};
use crate::mpc::operating::{clarabel_reference, ipm, OperatingProblem, OperatingSolution};
use crate::mpc::{InflowScenarios, PlanStatus, ProblemConfig, ReleasePlan, ScenarioProblem};
use crate::objectives::summer_factor;
use crate::time::{day_of_year_365, SECONDS_PER_DAY};

/// Clarabel's tolerance when the interior point has not converged.
const REFERENCE_TOLERANCE: f64 = 1e-8;

impl Controller {
    /// The problem over the hourly horizon, the plan and the sampling time.
    pub(super) fn operating_plan(
        &mut self,
        input: &StepInput<'_>,
        seed: u64,
    ) -> Result<(ScenarioProblem, ReleasePlan, f64), ControllerError> {
        let dt_s = input.step_s;
        let h = self.config.horizon_steps;
        let per_day = (SECONDS_PER_DAY / dt_s).round() as usize;
        let days = self.config.horizon_days;
        let steps = h + per_day * days;
        let sampling = Instant::now();
        let paths = self.inflow_over_steps(
            self.config.strategy,
            input,
            self.scenario_count,
            seed,
            steps,
        )?;
        let sample_time_s = sampling.elapsed().as_secs_f64();
        let demand = self.demand_over_steps(input, steps);
        let values = paths.as_slice();
        let k = values.len() / steps;
        // The plan's steps: the H control steps, then whole days.
        let mut step_s = vec![dt_s; h];
        step_s.extend(std::iter::repeat_n(SECONDS_PER_DAY, days));
        let block = |j: usize| -> std::ops::Range<usize> {
            if j < h {
                j..j + 1
            } else {
                let start = h + (j - h) * per_day;
                start..start + per_day
            }
        };
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let n = step_s.len();
        let mut scenarios_m3s = Vec::with_capacity(k * n);
        for path in values.chunks_exact(steps) {
            scenarios_m3s.extend((0..n).map(|j| mean(&path[block(j)])));
        }
        let demand_m3s: Vec<f64> = (0..n).map(|j| mean(&demand[block(j)])).collect();
        let summer: Vec<f64> = (0..n)
            .map(|j| {
                let start_s = input.time_s + block(j).start as f64 * dt_s;
                summer_factor(day_of_year_365(self.calendar.date_at(start_s)))
            })
            .collect();
        let lake = self.config.lake;
        let p = &self.config.problem;
        let o = &self.config.operating;
        let operating = OperatingProblem {
            level0_m: input.level_m,
            step_s,
            demand_m3s,
            summer_factor: summer,
            release_min_m3s: p.release_min_m3s,
            release_max_m3s: p.release_max_m3s,
            environmental_flow_m3s: crate::constants::ENVIRONMENTAL_FLOW_M3S,
            area_m2: lake.area_m2,
            flood_threshold_m: lake.level_m(p.storage_max_m3) - o.margin_m,
            dry_threshold_m: lake.level_m(p.storage_min_m3) + o.margin_m,
            objective: *o,
            scenarios_m3s,
            scenario_weights: None,
            surplus_value: self.config.surplus_value,
        };
        let plan = solve(&operating, self.config.solver_settings.max_iterations, h)
            .map_err(|e| ControllerError::Step(format!("the step's operating problem: {e}")))?;
        let hourly: Vec<f64> = values
            .chunks_exact(steps)
            .flat_map(|path| path[..h].iter().copied())
            .collect();
        let problem = ScenarioProblem {
            storage0_m3: lake.storage_m3(input.level_m),
            config: ProblemConfig { dt_s, ..*p },
            scenarios_m3s: InflowScenarios::new(h, hourly)
                .map_err(|e| ControllerError::Step(e.to_string()))?,
            demand_m3s: demand[..h].to_vec(),
            scenario_weights: None,
        };
        Ok((problem, plan, sample_time_s))
    }
}

/// The interior point, then Clarabel on the same rows if it has not converged, then the
/// demand plus MEF within the bounds as the fallback; the plan's first `hours` entries.
fn solve(
    problem: &OperatingProblem,
    max_iterations: u32,
    hours: usize,
) -> Result<ReleasePlan, crate::mpc::operating::OperatingError> {
    let started = Instant::now();
    let settings = ipm::IpmSettings {
        max_iterations: max_iterations.clamp(1, ipm::IpmSettings::default().max_iterations),
        ..Default::default()
    };
    let first = ipm::solve(problem, &settings);
    let solved: Result<OperatingSolution, String> = match first {
        Ok(s) if s.converged => Ok(s),
        other => {
            let why = match other {
                Ok(s) => format!(
                    "the interior point stopped after {} iterations",
                    s.iterations
                ),
                Err(e) => e.to_string(),
            };
            match clarabel_reference::solve(problem, REFERENCE_TOLERANCE) {
                Ok(s) if s.converged => Ok(s),
                Ok(_) => Err(format!("{why}; Clarabel did not converge either")),
                Err(e) => Err(format!("{why}; {e}")),
            }
        }
    };
    let solve_time_s = started.elapsed().as_secs_f64();
    Ok(match solved {
        Ok(s) => ReleasePlan {
            release_plan_m3s: s.release_m3s[..hours].to_vec(),
            objective: s.cost,
            status: PlanStatus::Optimal,
            fallback_reason: None,
            fallback_source: None,
            backend: s.backend.into(),
            solver_status: "converged".into(),
            iterations: s.iterations,
            solve_time_s,
            suboptimality_bound: Some(s.gap),
            warm_start_next_m3s: None,
            attempts: Vec::new(),
        },
        Err(reason) => {
            let full: Vec<f64> = problem
                .demand_m3s
                .iter()
                .map(|w| {
                    (w + problem.environmental_flow_m3s)
                        .clamp(problem.release_min_m3s, problem.release_max_m3s)
                })
                .collect();
            ReleasePlan {
                release_plan_m3s: full[..hours].to_vec(),
                objective: problem.cost(&full).total,
                status: PlanStatus::Fallback,
                fallback_reason: Some(reason),
                fallback_source: None,
                backend: "operating-fallback".into(),
                solver_status: "failed".into(),
                iterations: 0,
                solve_time_s,
                suboptimality_bound: None,
                warm_start_next_m3s: None,
                attempts: Vec::new(),
            }
        }
    })
}
