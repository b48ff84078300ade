//! Criterion benchmarks of the Clarabel backend at H = 24 on synthetic Lake Como instances
//! (storage about 1e8 m³, inflow 20–300 m³/s; [`lario::mpc::instances`]).
//!
//! Each timed call is one Clarabel attempt on the presolved problem and the certificate of its
//! iterate (`step`): the backend's part of a planner step.
//!
//! - `mpc_resolve/K`: one MPC step with the solver already built for (H, K): the data change
//!   (new s_0 and new scenarios, alternating between two instances) and enter through
//!   `update_b`, as in the closed loop. Targets: K = 380 ≤ 150 ms, K = 9500 ≤ 6 s.
//! - `mpc_cold/K`: build + solve from scratch (the first step).
//! - `mpc_resolve_cpu/K`: the re-solve again, measured in CPU time of the benchmark thread
//!   (`CLOCK_THREAD_CPUTIME_ID`) instead of wall time. Clarabel with QDLDL is single-threaded,
//!   so this is the work of one solve, and it is far less sensitive than wall time to other
//!   processes competing for the two cores (the machine is shared with other builds).
//!
//! Run: `cargo bench --bench mpc_solve` (about 5 minutes on 2 idle cores; K = 9500
//! dominates).
//! `cargo bench --bench mpc_solve -- 'K=380'` runs one size.

use std::time::Duration;

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lario::mpc::instances::lake_como_instance;
use lario::mpc::{
    certify, Backend, Certificate, ClarabelSolver, Deadline, Presolved, ScenarioProblem,
    SolverSettings, Termination,
};

const H: usize = 24;

/// One attempt and the certificate of its iterate, which must converge.
fn step(solver: &mut ClarabelSolver, problem: &ScenarioProblem) -> (u32, Certificate) {
    let out = solver.solve(&Presolved::new(problem), None, &Deadline::none());
    assert_eq!(out.termination, Termination::Converged, "{out:?}");
    let certificate = certify(problem, &out.release_plan_m3s, None, solver.settings())
        .expect("the iterate is a plan");
    (out.iterations, certificate)
}

fn instances(k: usize) -> [lario::mpc::ScenarioProblem; 2] {
    [
        lake_como_instance(k, H, 1.0e8, 1000 + k as u64),
        lake_como_instance(k, H, 1.3e8, 2000 + k as u64),
    ]
}

/// CPU time of the calling thread, reported in the same units (ns) as wall time.
struct ThreadCpuTime {
    wall: WallTime,
}

fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own; the clock id is a constant.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

impl Measurement for ThreadCpuTime {
    type Intermediate = u64;
    type Value = Duration;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, start: u64) -> Duration {
        Duration::from_nanos(thread_cpu_ns().saturating_sub(start))
    }
    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, value: &Duration) -> f64 {
        value.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        self.wall.formatter()
    }
}

fn resolve(c: &mut Criterion) {
    resolve_group(c, "mpc_resolve");
}

fn resolve_cpu(c: &mut Criterion<ThreadCpuTime>) {
    resolve_group(c, "mpc_resolve_cpu");
}

fn resolve_group<M: Measurement>(c: &mut Criterion<M>, name: &str) {
    let mut group = c.benchmark_group(name);
    for k in [1usize, 380, 9500] {
        let problems = instances(k);
        let mut solver = ClarabelSolver::new(SolverSettings::default()).unwrap();
        for p in &problems {
            let (iterations, certificate) = step(&mut solver, p);
            assert!(
                certificate.certified(),
                "K = {k}: {:?}",
                certificate.shortfalls
            );
            eprintln!(
                "K = {k}: {iterations} iterations, objective {:.6}, certified gap {:.1e}",
                certificate.objective, certificate.suboptimality_bound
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
        let mut round = 0usize;
        group.bench_function(BenchmarkId::from_parameter(format!("K={k}")), |b| {
            b.iter(|| {
                round += 1;
                step(&mut solver, &problems[round % 2])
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
                step(&mut solver, &problem)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, resolve, cold);
criterion_group! {
    name = cpu;
    config = Criterion::default().with_measurement(ThreadCpuTime { wall: WallTime });
    targets = resolve_cpu
}
criterion_main!(benches, cpu);
