//! The operating problem: the interior point against Clarabel on the same rows and against the
//! cost evaluated from its definition.

use super::*;
use crate::objectives::OperatingObjective;

/// A small reproducible generator (xorshift), enough for test instances.
struct Draw(u64);

impl Draw {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// 24 hourly steps and `days` daily steps, K scenarios around `inflow_m3s`.
fn instance(seed: u64, k: usize, days: usize, level0_m: f64, inflow_m3s: f64) -> OperatingProblem {
    let mut draw = Draw(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut step_s = vec![3600.0; 24];
    step_s.extend(std::iter::repeat_n(86_400.0, days));
    let n = step_s.len();
    let mut scenarios = Vec::with_capacity(k * n);
    for _ in 0..k {
        let level = inflow_m3s * (0.3 + 1.4 * draw.next());
        for _ in 0..n {
            scenarios.push(level * (0.7 + 0.6 * draw.next()));
        }
    }
    let mut objective = OperatingObjective::with_terminal_level(0.6);
    objective.terminal_weight = 2e4;
    OperatingProblem {
        level0_m,
        demand_m3s: (0..n).map(|_| 120.0 + 100.0 * draw.next()).collect(),
        summer_factor: (0..n).map(|j| if j % 3 == 0 { 2.0 } else { 1.0 }).collect(),
        step_s,
        release_min_m3s: 0.0,
        release_max_m3s: 491.61,
        environmental_flow_m3s: 5.0,
        area_m2: crate::constants::LAKE_AREA_M2,
        flood_threshold_m: 1.239,
        dry_threshold_m: -0.199,
        objective,
        scenarios_m3s: scenarios,
        scenario_weights: None,
        surplus_value: 300.0,
    }
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1.0)
}

#[test]
fn the_interior_point_agrees_with_clarabel_on_dry_wet_and_mid_instances() {
    let cases = [
        (1, 20, 30, -0.1, 60.0), // dry spell: deficit against the dry and terminal terms
        (2, 20, 30, 1.1, 600.0), // flood: release at the maximum
        (3, 50, 10, 0.4, 180.0), // in the band
        (4, 1, 30, 0.2, 150.0),  // one scenario (the deterministic twin)
        (5, 30, 60, 0.9, 250.0), // the longest horizon
        (6, 10, 0, 0.3, 100.0),  // hourly only
    ];
    for (seed, k, days, level, inflow) in cases {
        let problem = instance(seed, k, days, level, inflow);
        let ipm = ipm::solve(&problem, &ipm::IpmSettings::default()).unwrap();
        let reference = clarabel_reference::solve(&problem, 1e-9).unwrap();
        assert!(
            ipm.converged,
            "seed {seed}: ipm did not converge in {}",
            ipm.iterations
        );
        assert!(
            reference.converged,
            "seed {seed}: clarabel did not converge"
        );
        let (c_ipm, c_ref) = (
            problem.cost(&ipm.release_m3s).total,
            problem.cost(&reference.release_m3s).total,
        );
        assert!(
            relative(ipm.cost, reference.cost) < 1e-7,
            "seed {seed}: optimal costs {} (ipm) and {} (clarabel)",
            ipm.cost,
            reference.cost
        );
        // The solver's objective is the cost of its plan, read from the definition.
        assert!(
            relative(ipm.cost, c_ipm) < 1e-7,
            "seed {seed}: {} vs C(u) = {c_ipm}",
            ipm.cost
        );
        assert!(
            relative(c_ipm, c_ref) < 1e-7,
            "seed {seed}: C(u) {c_ipm} vs {c_ref}"
        );
    }
}

#[test]
fn weighted_scenarios_weigh_as_repeated_ones() {
    let mut twice = instance(7, 3, 5, 0.5, 300.0);
    let n = twice.steps();
    let mut weighted = twice.clone();
    weighted.scenario_weights = Some(vec![2.0, 1.0, 1.0]);
    let first = twice.scenarios_m3s[..n].to_vec();
    twice.scenarios_m3s.extend(first);
    let a = ipm::solve(&twice, &Default::default()).unwrap();
    let b = ipm::solve(&weighted, &Default::default()).unwrap();
    assert!(relative(a.cost, b.cost) < 1e-8, "{} vs {}", a.cost, b.cost);
}

#[test]
fn a_flood_releases_the_maximum_and_a_calm_lake_the_demand() {
    let flood = instance(8, 5, 5, 1.2, 2000.0);
    let plan = ipm::solve(&flood, &Default::default()).unwrap();
    assert!(
        plan.release_m3s.iter().all(|u| (u - 491.61).abs() < 1e-3),
        "{:?}",
        plan.release_m3s
    );
    // No inflow variation, the level mid-band, no terminal term: the demand costs nothing.
    let mut calm = instance(9, 1, 2, 0.5, 0.0);
    calm.objective.terminal_weight = 0.0;
    calm.surplus_value = 0.0;
    let plan = ipm::solve(&calm, &Default::default()).unwrap();
    // J is of the order of 1e2 to 1e4; 1e-3 is zero to the tolerance.
    assert!(plan.cost.abs() < 1e-3, "{}", plan.cost);
    for (u, w) in plan.release_m3s.iter().zip(&calm.demand_m3s) {
        assert!(*u >= w + 5.0 - 1e-4, "release {u} below demand {w} + MEF");
    }
}

#[test]
fn bad_problems_are_refused_naming_what_is_wrong() {
    let mut p = instance(10, 2, 3, 0.5, 100.0);
    p.demand_m3s[3] = f64::NAN;
    assert!(ipm::solve(&p, &Default::default())
        .unwrap_err()
        .0
        .contains("demand"));
    let mut p = instance(10, 2, 3, 0.5, 100.0);
    p.step_s = vec![3600.0; MAX_STEPS + 1];
    assert!(ipm::solve(&p, &Default::default())
        .unwrap_err()
        .0
        .contains("steps"));
    let mut p = instance(10, 2, 3, 0.5, 100.0);
    p.scenarios_m3s.pop();
    assert!(ipm::solve(&p, &Default::default())
        .unwrap_err()
        .0
        .contains("whole paths"));
}
