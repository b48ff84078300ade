//! What the step's scenarios guarantee about its plan, and the checks of it: the support
//! scenarios and the a-posteriori violation level ([`crate::mpc::guarantee`]), the violation
//! frequency on fresh paths of the same scenario model, and the plan's lowest level on the
//! caller's external path (the true future, when a master feeds it).

use std::time::Instant;

use super::{step_seed, Controller, ControllerError, StepInput, Strategy};
use crate::mpc::guarantee::{chance_report, empirical_check};
use crate::mpc::{ChanceReport, EmpiricalCheck, ScenarioProblem};

/// Mixed into a step's seed for the empirical check's fresh paths, so that they never reuse
/// the planning scenarios' stream (the planning seeds of a run are `seed·φ + step`, a range of
/// consecutive values; this flips high and low bits of every one of them).
const TEST_STREAM: u64 = 0x5DEE_CE66_D1CE_4E5B;

/// The assessment of one step's plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Assessment {
    /// Support scenarios, ε_posterior and the excess over the rows in the planned scenarios.
    pub chance: ChanceReport,
    /// The violation frequency on `test_scenarios` fresh paths (scenario strategy only).
    pub test: Option<EmpiricalCheck>,
    /// Time spent sampling and checking the fresh paths \[s\].
    pub test_time_s: f64,
    /// The lowest level over the horizon under the plan with the external inflow path of the
    /// step (`forecast[1..H]`) \[m\]; NaN without one.
    pub external_min_level_m: f64,
}

impl Controller {
    /// Assesses `plan` of the step's `problem` (see the module documentation).
    pub(super) fn assess(
        &self,
        input: &StepInput<'_>,
        problem: &ScenarioProblem,
        plan: &[f64],
    ) -> Result<Assessment, ControllerError> {
        let chance = chance_report(problem, plan, self.config.beta);
        let started = Instant::now();
        // The check is the paper problem's: it does not run for the operating objective.
        let test = if self.config.strategy == Strategy::Scenario
            && self.config.test_scenarios > 0
            && self.config.objective == super::Objective::Paper
        {
            let seed = step_seed(self.config.seed, input.time_s, input.step_s) ^ TEST_STREAM;
            let fresh = self.inflow_over_horizon(input, self.config.test_scenarios, seed)?;
            Some(empirical_check(problem, plan, &fresh, self.config.beta))
        } else {
            None
        };
        let test_time_s = started.elapsed().as_secs_f64();
        let h = problem.horizon();
        let external_min_level_m = match input.forecast_m3s {
            Some(path) if path.len() >= h => {
                let mut storage = problem.storage0_m3;
                let mut lowest = f64::INFINITY;
                for (q, u) in path[..h].iter().zip(plan) {
                    storage += problem.config.dt_s * (q - u);
                    lowest = lowest.min(storage);
                }
                self.config.lake.level_m(lowest)
            }
            _ => f64::NAN,
        };
        Ok(Assessment {
            chance,
            test,
            test_time_s,
            external_min_level_m,
        })
    }
}
