//! Reproducible synthetic Lake Como instances, for tests and benchmarks.
//!
//! The shape follows the benchmark instances of clarabel-notes §2 ("Problem instance"),
//! adapted to the Lake Como bounds of [`ProblemConfig::default`]: each scenario is an AR(1)
//! process (coefficient 0.9, innovation σ = 15 m³/s) around its own mean drawn uniformly from
//! [40, 280] m³/s, clipped to [20, 300] m³/s; the demand is w_t = 180 + 60 sin(2πt/24) m³/s.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

use super::{InflowScenarios, ProblemConfig, ScenarioProblem};

/// A K-scenario, H-step Lake Como instance starting from `storage0_m3` (about 1e8 m³ is a
/// typical winter storage), the same for the same arguments.
pub fn lake_como_instance(
    scenarios: usize,
    horizon: usize,
    storage0_m3: f64,
    seed: u64,
) -> ScenarioProblem {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 15.0).expect("constant, valid standard deviation");
    let rows: Vec<Vec<f64>> = (0..scenarios)
        .map(|_| {
            let mean: f64 = rng.random_range(40.0..280.0);
            let mut deviation = 0.0;
            (0..horizon)
                .map(|_| {
                    deviation = 0.9 * deviation + noise.sample(&mut rng);
                    (mean + deviation).clamp(20.0, 300.0)
                })
                .collect()
        })
        .collect();
    let demand_m3s = (0..horizon)
        .map(|t| 180.0 + 60.0 * (2.0 * std::f64::consts::PI * t as f64 / 24.0).sin())
        .collect();
    ScenarioProblem {
        storage0_m3,
        config: ProblemConfig::default(),
        scenarios_m3s: InflowScenarios::from_rows(&rows)
            .expect("every generated scenario has the same horizon"),
        demand_m3s,
        scenario_weights: None,
    }
}

/// A K-scenario operating problem ([`super::operating`]) of 24 hourly and `days` daily steps
/// from `level0_m`: the inflows of [`lake_como_instance`] over 24 + 24·days hours, the daily
/// part their daily means; the demand as there; the objective's defaults with a terminal
/// target of 0.6 m at weight 2e3 and a surplus value of 100.
pub fn operating_instance(
    scenarios: usize,
    days: usize,
    level0_m: f64,
    seed: u64,
) -> super::operating::OperatingProblem {
    let hours = 24 + 24 * days;
    let hourly = lake_como_instance(scenarios, hours, 0.0, seed);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let aggregate = |path: &[f64]| -> Vec<f64> {
        let mut steps = path[..24].to_vec();
        steps.extend(path[24..].chunks_exact(24).map(mean));
        steps
    };
    let scenarios_m3s = hourly
        .scenarios_m3s
        .as_slice()
        .chunks_exact(hours)
        .flat_map(aggregate)
        .collect();
    let mut step_s = vec![3600.0; 24];
    step_s.extend(std::iter::repeat_n(86_400.0, days));
    let objective = crate::objectives::OperatingObjective {
        terminal_weight: 2e3,
        ..crate::objectives::OperatingObjective::with_terminal_level(0.6)
    };
    let thresholds = crate::objectives::Thresholds::default();
    super::operating::OperatingProblem {
        level0_m,
        summer_factor: vec![1.0; step_s.len()],
        step_s,
        demand_m3s: aggregate(&hourly.demand_m3s),
        release_min_m3s: crate::constants::RELEASE_MIN_M3S,
        release_max_m3s: crate::constants::RELEASE_MAX_M3S,
        environmental_flow_m3s: thresholds.environmental_flow_m3s,
        area_m2: crate::constants::LAKE_AREA_M2,
        flood_threshold_m: objective.flood_threshold_m(&thresholds),
        dry_threshold_m: objective.dry_threshold_m(&thresholds),
        objective,
        scenarios_m3s,
        scenario_weights: None,
        surplus_value: 100.0,
    }
}
