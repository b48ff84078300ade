//! Property tests: on random instances the structured IPM's certified plan agrees with the
//! tightened Clarabel reference (objective to 1e-7 relative, u to 1e-4 m³/s).

mod structured_common;

use lario::mpc::{objective, PlanStatus};
use proptest::prelude::*;
use structured_common::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]
    #[test]
    fn agrees_with_clarabel(seed in 0u64..1_000_000, k in 1usize..30, h in 2usize..30,
                            level in -0.45f64..1.6, spread in 0.0f64..0.8) {
        let p = random_instance(seed, h, k, level, spread);
        let plan = structured_plan(&p);
        prop_assert_eq!(plan.status, PlanStatus::Optimal);
        let r = clarabel_reference(&p, 1e-12);
        let j_ref = objective(&p, &r.u).unwrap();
        let rel = (plan.objective - j_ref).abs() / j_ref.abs();
        let du = plan.release_plan_m3s.iter().zip(&r.u).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        prop_assert!(rel <= 1e-7, "objective rel {}", rel);
        if du > 1e-4 {
            // As in structured_agreement: only if the independent certificate shows the
            // reference to be the inaccurate side.
            let cert = lario::mpc::check_optimality(&p, &plan.release_plan_m3s).unwrap();
            let cert_ref = lario::mpc::check_optimality(&p, &r.u).unwrap();
            prop_assert!(cert <= 1e-12 && cert < cert_ref && plan.objective <= j_ref,
                "u differs by {} m³/s (certified gaps {} vs ref {})", du, cert, cert_ref);
        }
    }
}
