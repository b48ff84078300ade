//! Criterion benchmarks of the Clarabel backend at H = 24 on synthetic Lake Como instances
//! (storage about 1e8 m³, inflow 20–300 m³/s; [`lario::mpc::instances`]).
//!
//! - `mpc_resolve/K`: one MPC step with the solver already built for (H, K): the data change
//!   (new s_0 and new scenarios, alternating between two instances) and enter through
//!   `update_b`, as in the closed loop. Targets (issue 3): K = 380 ≤ 150 ms, K = 9500 ≤ 6 s.
//! - `mpc_cold/K`: build + solve from scratch (the first step).
//!
//! Run: `cargo bench --bench mpc_solve` (about 3 minutes on 2 cores; K = 9500 dominates).
//! `cargo bench --bench mpc_solve -- 'K=380'` runs one size.

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lario::mpc::instances::lake_como_instance;
use lario::mpc::{ClarabelSolver, PlanStatus, ReleaseSolver, SolverSettings};

const H: usize = 24;

fn instances(k: usize) -> [lario::mpc::ScenarioProblem; 2] {
    [
        lake_como_instance(k, H, 1.0e8, 1000 + k as u64),
        lake_como_instance(k, H, 1.3e8, 2000 + k as u64),
    ]
}

fn resolve(c: &mut Criterion) {
    let mut group = c.benchmark_group("mpc_resolve");
    for k in [1usize, 380, 9500] {
        let problems = instances(k);
        let mut solver = ClarabelSolver::new(SolverSettings::default()).unwrap();
        for p in &problems {
            let plan = solver.solve(p).unwrap();
            assert_eq!(
                plan.status,
                PlanStatus::Optimal,
                "K = {k}: {:?}",
                plan.fallback_reason
            );
            eprintln!(
                "K = {k}: {} iterations, objective {:.6}, certified gap {:.1e}",
                plan.iterations,
                plan.objective,
                plan.suboptimality_bound.unwrap_or(f64::NAN)
            );
        }
        match k {
            9500 => {
                group.sample_size(10);
                group.measurement_time(Duration::from_secs(60));
                group.warm_up_time(Duration::from_secs(1));
            }
            380 => {
                group.sample_size(30);
                group.measurement_time(Duration::from_secs(8));
                group.warm_up_time(Duration::from_secs(1));
            }
            _ => {
                group.sample_size(100);
                group.measurement_time(Duration::from_secs(3));
                group.warm_up_time(Duration::from_secs(1));
            }
        }
        let mut step = 0usize;
        group.bench_function(BenchmarkId::from_parameter(format!("K={k}")), |b| {
            b.iter(|| {
                step += 1;
                solver.solve(&problems[step % 2]).unwrap()
            })
        });
        assert_eq!(
            solver.builds(),
            1,
            "the re-solves must reuse the built solver"
        );
    }
    group.finish();
}

fn cold(c: &mut Criterion) {
    let mut group = c.benchmark_group("mpc_cold");
    group.sample_size(20);
    group.measurement_time(Duration::from_secs(6));
    group.warm_up_time(Duration::from_secs(1));
    for k in [1usize, 380] {
        let problem = instances(k)[0].clone();
        group.bench_function(BenchmarkId::from_parameter(format!("K={k}")), |b| {
            b.iter(|| {
                let mut solver = ClarabelSolver::new(SolverSettings::default()).unwrap();
                solver.solve(&problem).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, resolve, cold);
criterion_main!(benches);
