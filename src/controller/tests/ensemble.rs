//! The ensemble strategy: weighted external members, their weights' effect on the plan, the
//! augmentation rule, and bad inputs.

use super::*;

/// An ensemble input of `rows` (H values each, stride H) with `weights`.
fn ensemble_step<'a>(k: usize, rows: &'a [f64], h: usize, weights: &'a [f64]) -> StepInput<'a> {
    StepInput {
        ensemble: Some(EnsembleInput {
            inflow_m3s: rows,
            stride: h,
            weights,
        }),
        ..input(k, None)
    }
}

fn ensemble_config(members: usize, augment: usize) -> ControllerConfig {
    ControllerConfig {
        ensemble_members: members,
        ensemble_augment: augment,
        ..config(Strategy::Ensemble)
    }
}

/// A wet and a dry path over the default horizon.
fn wet_and_dry() -> (Vec<f64>, Vec<f64>) {
    let h = ControllerConfig::default().horizon_steps;
    let wet = (0..h).map(|i| 400.0 + 5.0 * i as f64).collect();
    let dry = (0..h).map(|i| 20.0 + 0.5 * i as f64).collect();
    (wet, dry)
}

#[test]
fn two_members_with_weights_1_and_0_give_the_one_member_plan() {
    let h = ControllerConfig::default().horizon_steps;
    let (wet, dry) = wet_and_dry();
    for dry_constraint in [
        crate::mpc::DryConstraint::None,
        crate::mpc::DryConstraint::Scenario,
    ] {
        let with = |mut c: ControllerConfig| {
            c.problem.dry_constraint = dry_constraint;
            c
        };
        let both: Vec<f64> = wet.iter().chain(&dry).copied().collect();
        let two = build(with(ensemble_config(2, 0)))
            .step(&ensemble_step(0, &both, h, &[1.0, 0.0]))
            .unwrap();
        let one = build(with(ensemble_config(1, 0)))
            .step(&ensemble_step(0, &wet, h, &[1.0]))
            .unwrap();
        // The external strategy on the same path: the unweighted one-scenario problem.
        let external = build(with(config(Strategy::External)))
            .step(&input(0, Some(&wet)))
            .unwrap();
        assert_eq!(two.plan.status, PlanStatus::Optimal);
        assert_eq!(two.plan.release_plan_m3s, one.plan.release_plan_m3s);
        assert_eq!(two.plan.release_plan_m3s, external.plan.release_plan_m3s);
        assert_eq!(two.plan.objective, one.plan.objective);
        assert_eq!(two.scenarios_used, 2);
        // The zero-weight member is in no output: not in the lowest level, not in the mean.
        assert_eq!(two.predicted_min_level_m, one.predicted_min_level_m);
        assert_eq!(two.next_inflow, one.next_inflow);
        // No ε with weights; the weighted violation frequency instead.
        assert!(two.assessment.chance.epsilon_posterior.is_nan());
    }
    // The dry member alone gives another plan: the weights are what decide.
    let both: Vec<f64> = wet.iter().chain(&dry).copied().collect();
    let flipped = build(ensemble_config(2, 0))
        .step(&ensemble_step(0, &both, h, &[0.0, 1.0]))
        .unwrap();
    let one = build(ensemble_config(1, 0))
        .step(&ensemble_step(0, &wet, h, &[1.0]))
        .unwrap();
    assert_ne!(flipped.plan.release_plan_m3s, one.plan.release_plan_m3s);
}

#[test]
fn weight_on_the_wetter_member_raises_the_planned_release() {
    // The documented direction: more weight on a wetter member plans more release. Inside
    // the band the norm cost hardly depends on the storage (the two distances add up to
    // about the band), so the start is near the flood level, where the wet member's storage
    // would leave the band and its storage terms grow.
    let h = ControllerConfig::default().horizon_steps;
    let (wet, dry) = wet_and_dry();
    let both: Vec<f64> = wet.iter().chain(&dry).copied().collect();
    let near_flood = |weights: &'static [f64; 2]| StepInput {
        level_m: 1.15,
        ..ensemble_step(0, &both, h, weights)
    };
    let totals: Vec<f64> = [
        &[0.0, 1.0],
        &[0.25, 0.75],
        &[0.5, 0.5],
        &[0.75, 0.25],
        &[1.0, 0.0],
    ]
    .iter()
    .map(|weights| {
        let report = build(ensemble_config(2, 0))
            .step(&near_flood(weights))
            .unwrap();
        assert_eq!(report.plan.status, PlanStatus::Optimal);
        report.plan.release_plan_m3s.iter().sum()
    })
    .collect();
    for pair in totals.windows(2) {
        assert!(pair[1] >= pair[0] - 1e-6, "{totals:?}");
    }
    assert!(totals[4] > totals[0] + 100.0, "{totals:?}");
    // Scaling all weights changes nothing (they are relative).
    let a = build(ensemble_config(2, 0))
        .step(&near_flood(&[1.0, 3.0]))
        .unwrap();
    let b = build(ensemble_config(2, 0))
        .step(&near_flood(&[0.25, 0.75]))
        .unwrap();
    for (x, y) in a.plan.release_plan_m3s.iter().zip(&b.plan.release_plan_m3s) {
        assert!((x - y).abs() < 1e-6, "{x} vs {y}");
    }
}

#[test]
fn bad_ensemble_inputs_are_refused_by_name() {
    let h = ControllerConfig::default().horizon_steps;
    let (wet, dry) = wet_and_dry();
    let both: Vec<f64> = wet.iter().chain(&dry).copied().collect();
    let mut controller = build(ensemble_config(2, 0));
    for (weights, name) in [
        (vec![1.0, f64::NAN], "ensemble_weights[2] = NaN"),
        (vec![-1.0, 1.0], "ensemble_weights[1] = -1"),
        (vec![1.0, 2e12], "ensemble_weights[2]"),
        (vec![0.0, 0.0], "ensemble_weights[1..2] are all 0"),
        (vec![1.0], "do not hold members = 2"),
    ] {
        let err = controller
            .step(&ensemble_step(0, &both, h, &weights))
            .unwrap_err()
            .to_string();
        assert!(err.contains(name), "{weights:?}: {err}");
    }
    for (at, value, name) in [
        (h + 4, f64::NAN, "ensemble[2,5] = NaN"),
        (2, -1.0, "ensemble[1,3] = -1"),
        (h, f64::INFINITY, "ensemble[2,1] = inf"),
    ] {
        let mut bad = both.clone();
        bad[at] = value;
        let err = controller
            .step(&ensemble_step(0, &bad, h, &[1.0, 1.0]))
            .unwrap_err()
            .to_string();
        assert!(err.contains(name), "{err}");
    }
    let err = controller.step(&input(0, None)).unwrap_err().to_string();
    assert!(err.contains("no ensemble forecast"), "{err}");
    // members and ensemble_augment are checked when the controller is built.
    for (members, augment, name) in [
        (0, 0, "ensemble_members"),
        (ENSEMBLE_MEMBERS_MAX + 1, 0, "ensemble_members"),
        (1, ENSEMBLE_AUGMENT_MAX + 1, "ensemble_augment"),
    ] {
        let err = Controller::new(ensemble_config(members, augment), data())
            .unwrap_err()
            .to_string();
        assert!(err.contains(&format!("parameter {name}")), "{err}");
    }
}

#[test]
fn augmentation_adds_own_scenarios_with_the_documented_weights() {
    let h = ControllerConfig::default().horizon_steps;
    let (wet, dry) = wet_and_dry();
    let both: Vec<f64> = wet.iter().chain(&dry).copied().collect();
    // No augmentation: no forecaster, no history needed.
    let plain = build(ensemble_config(2, 0));
    assert!(plain.inflow_model().is_none());
    let mut controller = build(ensemble_config(2, 5));
    assert!(controller.inflow_model().is_some());
    assert_eq!(controller.scenarios_per_step(), 7);
    let step = ensemble_step(0, &both, h, &[1.0, 3.0]);
    let (scenarios, weights) = controller.ensemble_over_horizon(&step, 7).unwrap();
    assert_eq!(scenarios.count(), 7);
    assert_eq!(scenarios.row(0), &wet[..]);
    assert_eq!(scenarios.row(1), &dry[..]);
    // The members share 2/7 in the proportions 1:3, each own scenario has 1/7.
    let expected = [0.25 * 2.0 / 7.0, 0.75 * 2.0 / 7.0];
    for (w, e) in weights.iter().zip(expected) {
        assert!((w - e).abs() < 1e-15, "{weights:?}");
    }
    for w in &weights[2..] {
        assert!((w - 1.0 / 7.0).abs() < 1e-15, "{weights:?}");
    }
    assert!((weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let report = controller.step(&step).unwrap();
    assert_eq!(report.scenarios_used, 7);
    assert_eq!(report.plan.status, PlanStatus::Optimal);
}
