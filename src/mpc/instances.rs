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
