//! The operating problem's interior point against Clarabel on the same rows, same run
//! (issue 26's target: K = 380 scenarios, 24 hourly + 30 daily steps, median ≤ 10 ms on one
//! thread and ≥ 20× faster than Clarabel).
//!
//! `cargo bench --bench operating` (set `OPERATING_BENCH_K=1,100,380` and
//! `OPERATING_BENCH_DAYS=30` to choose the sizes). Each sample is one cold solve from the
//! problem (rows built, solved); the instances start mid-band (0.3 m), near the dry level
//! (−0.1 m) and near the flood level (1.1 m). After each size the medians and their ratio are
//! printed, then the ratio of interleaved rounds (the two backends alternating, so a burst
//! of load on the shared machine hits both).

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lario::mpc::instances::operating_instance;
use lario::mpc::operating::{clarabel_reference, ipm};

fn sizes(var: &str, default: &[usize]) -> Vec<usize> {
    std::env::var(var)
        .ok()
        .map(|v| v.split(',').filter_map(|s| s.trim().parse().ok()).collect())
        .unwrap_or_else(|| default.to_vec())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn bench(c: &mut Criterion) {
    let days = sizes("OPERATING_BENCH_DAYS", &[30])[0];
    let mut group = c.benchmark_group("operating");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(5));
    for k in sizes("OPERATING_BENCH_K", &[1, 100, 380]) {
        for level in [0.3, -0.1, 1.1] {
            let problem = operating_instance(k, days, level, 7);
            let id = format!("K{k}-D{days}-h{level}");
            let ipm_plan = ipm::solve(&problem, &Default::default()).unwrap();
            let reference = clarabel_reference::solve(&problem, 1e-8).unwrap();
            assert!(ipm_plan.converged && reference.converged, "{id}");
            let agreement = (ipm_plan.cost - reference.cost).abs() / reference.cost.abs().max(1.0);
            group.bench_function(BenchmarkId::new("ipm", &id), |b| {
                b.iter(|| ipm::solve(&problem, &Default::default()).unwrap())
            });
            group.bench_function(BenchmarkId::new("clarabel", &id), |b| {
                b.iter(|| clarabel_reference::solve(&problem, 1e-8).unwrap())
            });
            // Interleaved rounds, ratio of medians.
            let (mut a, mut r) = (Vec::new(), Vec::new());
            for _ in 0..7 {
                let t = Instant::now();
                std::hint::black_box(ipm::solve(&problem, &Default::default()).unwrap());
                a.push(t.elapsed().as_secs_f64());
                let t = Instant::now();
                std::hint::black_box(clarabel_reference::solve(&problem, 1e-8).unwrap());
                r.push(t.elapsed().as_secs_f64());
            }
            let (ma, mr) = (median(a), median(r));
            println!(
                "{id}: ipm {:.3} ms ({} it), clarabel {:.3} ms ({} it), clarabel/ipm {:.1}x, \
                 costs agree to {agreement:.1e}",
                ma * 1e3,
                ipm_plan.iterations,
                mr * 1e3,
                reference.iterations,
                mr / ma
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
