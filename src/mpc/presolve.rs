//! What the planner does to a step's problem once, before any backend runs: drop the
//! zero-weight scenarios and choose the scaled units ([`Presolved`]). Both backends read the
//! problem and the units from here, so they solve the same reduced problem in the same units.

use std::borrow::Cow;

use super::{DryConstraint, ScenarioProblem};

/// The scaled units the backends solve in: storage in `storage_m3`, flow in `flow_m3s`.
///
/// Raw SI units make Clarabel report `Solved` with a control 15 % worse in true objective
/// (clarabel-notes §2c), so the data are scaled by powers of ten:
/// F = 10^floor(log10(max(|u_min|, |u_max|, ‖w‖∞, 1))) and S = 10^round(log10(Δt·F)). For
/// Lake Como (u_max = 491.61 m³/s, Δt = 3600 s) this is F = 100 m³/s and S = 1e6 m³, the
/// units the notes measured (§2, "Scaling"). With them the storage change of one step at the
/// flow unit is `g = Δt·F/S` = 0.36 storage units, O(1) like every other scaled datum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Units {
    /// Storage unit S \[m³\].
    pub storage_m3: f64,
    /// Flow unit F \[m³/s\].
    pub flow_m3s: f64,
}

impl Units {
    /// The units for a (valid) problem.
    pub fn for_problem(problem: &ScenarioProblem) -> Units {
        let flow_scale = problem.flow_scale_m3s();
        let flow_m3s = 10f64.powf(flow_scale.log10().floor());
        let storage_m3 = 10f64.powf((problem.config.dt_s * flow_m3s).log10().round());
        Units {
            storage_m3,
            flow_m3s,
        }
    }

    /// `g = Δt·F/S`: the storage units one step of one flow unit moves.
    pub fn step_storage(&self, dt_s: f64) -> f64 {
        dt_s * self.flow_m3s / self.storage_m3
    }
}

/// A validated step's problem as the backends take it: without its zero-weight scenarios
/// (which cost and constrain nothing, so the reduced problem has the same objective, the same
/// level rows and the same plans), with the scaled [`Units`] chosen once.
///
/// Built by [`Presolved::new`] once per step in [`crate::mpc::ReleasePlanner::plan`]; every
/// attempt of the step's ladder uses it.
#[derive(Debug, Clone)]
pub struct Presolved<'p> {
    problem: Cow<'p, ScenarioProblem>,
    units: Units,
    dropped: usize,
}

impl<'p> Presolved<'p> {
    /// Presolves a problem that has passed [`ScenarioProblem::validate`] (or at least
    /// [`ScenarioProblem::check_shape`]): borrows it when there is nothing to drop.
    pub fn new(problem: &'p ScenarioProblem) -> Presolved<'p> {
        let (problem, dropped) = match problem.without_zero_weights() {
            Some(positive) => {
                let dropped = problem.scenario_count() - positive.scenario_count();
                (Cow::Owned(positive), dropped)
            }
            None => (Cow::Borrowed(problem), 0),
        };
        let units = Units::for_problem(&problem);
        Presolved {
            problem,
            units,
            dropped,
        }
    }

    /// The reduced problem (every scenario weight positive, or no weights).
    pub fn problem(&self) -> &ScenarioProblem {
        &self.problem
    }

    /// The scaled units.
    pub fn units(&self) -> Units {
        self.units
    }

    /// How many zero-weight scenarios were dropped.
    pub fn dropped(&self) -> usize {
        self.dropped
    }

    /// The same presolved problem with the level rows in another mode (for the ladder's retry
    /// in the other mode): the mode enters neither the presolve nor the units.
    pub fn with_mode(&self, mode: DryConstraint) -> Presolved<'static> {
        let mut problem = self.problem.as_ref().clone();
        problem.config.dry_constraint = mode;
        Presolved {
            problem: Cow::Owned(problem),
            units: self.units,
            dropped: self.dropped,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::{InflowScenarios, ProblemConfig};

    fn problem(weights: Option<Vec<f64>>) -> ScenarioProblem {
        ScenarioProblem {
            storage0_m3: 1e8,
            config: ProblemConfig::default(),
            scenarios_m3s: InflowScenarios::from_rows(&[
                vec![100.0, 120.0],
                vec![80.0, 90.0],
                vec![60.0, 70.0],
            ])
            .unwrap(),
            demand_m3s: vec![150.0, 150.0],
            scenario_weights: weights,
        }
    }

    #[test]
    fn zero_weight_scenarios_are_dropped_once_and_the_rest_kept_in_order() {
        let p = problem(Some(vec![1.0, 0.0, 3.0]));
        let pre = Presolved::new(&p);
        assert_eq!(pre.dropped(), 1);
        assert_eq!(pre.problem().scenario_count(), 2);
        assert_eq!(pre.problem().scenarios_m3s.row(1), &[60.0, 70.0]);
        assert_eq!(pre.problem().scenario_weights, Some(vec![1.0, 3.0]));
        // Nothing to drop: the problem is borrowed as it is.
        for weights in [None, Some(vec![1.0, 2.0, 3.0])] {
            let p = problem(weights);
            let pre = Presolved::new(&p);
            assert_eq!(pre.dropped(), 0);
            assert!(matches!(pre.problem, Cow::Borrowed(_)));
        }
    }

    /// The powers of ten are exact: at Lake Como they are the units the structured solver
    /// used as constants (100 m³/s, 1e6 m³), to the bit.
    #[test]
    fn lake_como_units_are_exact_powers_of_ten() {
        let units = Units::for_problem(&problem(None));
        assert_eq!(units.flow_m3s.to_bits(), 100f64.to_bits());
        assert_eq!(units.storage_m3.to_bits(), 1e6f64.to_bits());
        assert_eq!(units.step_storage(3600.0), 3600.0 * 100.0 / 1e6);
    }
}
