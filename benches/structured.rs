//! Structured IPM vs Clarabel on the same realistic Lake Como instances, same run.
//!
//! `cargo bench --bench structured` (set `STRUCTURED_BENCH_K=1,10,380` to choose the sizes).
//! Each timed solve is the backend's part of a planner step (`step`): the presolve, one attempt
//! through the [`Backend`] interface and the independent certificate of its iterate (the
//! planner's validation of the problem and its bookkeeping are not included): the structured
//! backend cold (warm start off); Clarabel re-solving its
//! built solver with `update_b`/`update_q` (its fastest mode, clarabel-notes §2d). After each
//! K, the medians of the recorded samples and their ratio are printed, then the ratios of
//! interleaved rounds (see `interleaved`), which the shared machine's bursts of load move less.
//!
//! The level constraints (`dry_constraint`) are timed on an instance that starts near the dry
//! level (s₀ = 5e7 m³, where the rows bind): the structured backend with the rows hard and
//! soft against the same instance without them, same run (`constrained`); set
//! `STRUCTURED_BENCH_CONSTRAINED=0` to skip. The profile mode takes `STRUCTURED_DRY` (none,
//! scenario, soft-scenario) and `STRUCTURED_S0` (the start storage, default 1e8 m³).
//!
//! `STRUCTURED_LONG=K,...` (no criterion) times both backends at long horizons for each K
//! (H from 24 to `STRUCTURED_LONG_H_MAX`, default 768, or the list `STRUCTURED_LONG_H`),
//! interleaved, and prints the ratio: the measurement behind the planner's
//! `LONG_HORIZON_STEPS_PER_SCENARIO`.

use std::cell::RefCell;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lario::mpc::instances::lake_como_instance;
use lario::mpc::structured::StructuredBackend;
use lario::mpc::{
    certify, Backend, ClarabelSolver, Deadline, DryConstraint, PlanStatus, Presolved,
    ScenarioProblem, SolverSettings,
};

/// What one step's solve gave: iterations, J, the status the planner would give it and the
/// plan.
struct Solved {
    iterations: u32,
    objective: f64,
    status: PlanStatus,
    plan: Vec<f64>,
}

/// The backend's part of a planner step: the presolve, one attempt, the certificate of the
/// iterate. `None` if the attempt left no plan.
fn step(backend: &mut dyn Backend, problem: &ScenarioProblem) -> Option<Solved> {
    let out = backend.solve(&Presolved::new(problem), None, &Deadline::none());
    if !out.termination.has_plan() {
        return None;
    }
    let certificate = certify(problem, &out.release_plan_m3s, None, backend.settings()).ok()?;
    Some(Solved {
        iterations: out.iterations,
        objective: certificate.objective,
        status: if certificate.certified() {
            PlanStatus::Optimal
        } else {
            PlanStatus::Degraded
        },
        plan: certificate.release_plan_m3s,
    })
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn sizes() -> Vec<usize> {
    std::env::var("STRUCTURED_BENCH_K")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![1, 10, 380, 9500])
}

fn timed(
    samples: &RefCell<Vec<f64>>,
    solver: &mut dyn Backend,
    problem: &lario::mpc::ScenarioProblem,
    iters: u64,
) -> Duration {
    let mut total = Duration::ZERO;
    for _ in 0..iters {
        let t = Instant::now();
        let plan = step(solver, problem);
        let el = t.elapsed();
        assert!(plan.is_some());
        samples.borrow_mut().push(el.as_secs_f64());
        total += el;
    }
    total
}

/// Ratios from interleaved rounds. Criterion times each backend in its own window of seconds,
/// and on this shared VM a burst of load in one window moves a ratio by half (measured: 29.6×
/// to 47× at K = 380 within an hour). Here every round solves with all three back to back: one
/// Clarabel solve against the median of `PER_ROUND` solves of each structured variant, so that
/// a burst hits them alike; returns the medians over the rounds of clarabel/structured (auto
/// threads) and clarabel/structured (one thread), and the number of rounds
/// (`STRUCTURED_BENCH_ROUNDS`, default 40, or 6 from K = 2000).
fn interleaved(
    k: usize,
    problem: &lario::mpc::ScenarioProblem,
    s: &mut dyn Backend,
    s1: &mut dyn Backend,
    cl: &mut dyn Backend,
) -> (f64, f64, usize) {
    const PER_ROUND: usize = 5;
    let rounds = std::env::var("STRUCTURED_BENCH_ROUNDS")
        .ok()
        .and_then(|x| x.trim().parse().ok())
        .unwrap_or(if k >= 2000 { 6 } else { 40 });
    let time = |solver: &mut dyn Backend| {
        let t = Instant::now();
        assert!(step(solver, problem).is_some());
        t.elapsed().as_secs_f64()
    };
    let (mut ratio2, mut ratio1) = (Vec::new(), Vec::new());
    for _ in 0..rounds {
        let mut t2: Vec<f64> = (0..PER_ROUND).map(|_| time(&mut *s)).collect();
        let tc = time(&mut *cl);
        let mut t1: Vec<f64> = (0..PER_ROUND).map(|_| time(&mut *s1)).collect();
        ratio2.push(tc / median(&mut t2));
        ratio1.push(tc / median(&mut t1));
    }
    (median(&mut ratio2), median(&mut ratio1), rounds)
}

/// `STRUCTURED_PROFILE=K,N`: run N structured solves at K and exit, without criterion or
/// Clarabel (for `valgrind --tool=callgrind` / `perf`, whose instruction counts are immune
/// to the shared machine's load). Prints iterations and the mean, median and minimum wall
/// time per solve.
fn profile_mode() -> bool {
    let Ok(spec) = std::env::var("STRUCTURED_PROFILE") else {
        return false;
    };
    let mut it = spec
        .split(',')
        .filter_map(|x| x.trim().parse::<usize>().ok());
    let k = it.next().unwrap_or(380);
    let n = it.next().unwrap_or(10);
    let s0 = std::env::var("STRUCTURED_S0")
        .ok()
        .and_then(|x| x.trim().parse().ok())
        .unwrap_or(1.0e8);
    let mut problem = lake_como_instance(k, 24, s0, 2026);
    if let Some(mode) = std::env::var("STRUCTURED_DRY")
        .ok()
        .and_then(|x| DryConstraint::from_name(x.trim()))
    {
        problem.config.dry_constraint = mode;
    }
    let mut s = StructuredBackend::new(SolverSettings::default()).unwrap();
    s.warm_start = false;
    // STRUCTURED_THREADS=n sets StructuredSettings::threads (default 0: automatic).
    if let Some(n) = std::env::var("STRUCTURED_THREADS")
        .ok()
        .and_then(|x| x.trim().parse().ok())
    {
        s.solver_mut().settings.threads = n;
    }
    let mut times = Vec::with_capacity(n);
    let mut iters = 0;
    for _ in 0..n {
        let t = Instant::now();
        let plan = step(&mut s, &problem).expect("structured solves the profile instance");
        times.push(t.elapsed().as_secs_f64());
        iters = plan.iterations;
    }
    let mean = times.iter().sum::<f64>() / n.max(1) as f64;
    let min = times.iter().cloned().fold(f64::INFINITY, f64::min);
    println!(
        "profile K={k} s0={s0:e} {}: {n} solves, {iters} it, mean {:.3} ms, median {:.3} ms, min {:.3} ms",
        problem.config.dry_constraint.as_str(),
        mean * 1e3,
        median(&mut times) * 1e3,
        min * 1e3
    );
    true
}

/// The structured backend with the dry rows (hard, soft) against the same instance without them,
/// on an instance near the dry level where they bind: criterion for each, then the medians of
/// interleaved rounds (each round the median of five solves of every variant, the order
/// rotating) of the ratios with/without. Returns the summary lines.
fn constrained(c: &mut Criterion, k: usize) -> Vec<String> {
    let base = lake_como_instance(k, 24, 5.0e7, 2026);
    let variants: Vec<(DryConstraint, ScenarioProblem)> = DryConstraint::ALL
        .into_iter()
        .map(|mode| {
            let mut p = base.clone();
            p.config.dry_constraint = mode;
            (mode, p)
        })
        .collect();
    let mut solvers: Vec<StructuredBackend> = variants
        .iter()
        .map(|_| {
            let mut s = StructuredBackend::new(SolverSettings::default()).unwrap();
            s.warm_start = false;
            s
        })
        .collect();
    let mut group = c.benchmark_group(format!("dry_K{k}"));
    let slow = k >= 2000;
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(if slow { 10 } else { 300 }));
    group.measurement_time(Duration::from_secs(if slow { 20 } else { 3 }));
    let samples: Vec<RefCell<Vec<f64>>> =
        variants.iter().map(|_| RefCell::new(Vec::new())).collect();
    let mut iterations = Vec::new();
    for (i, (mode, problem)) in variants.iter().enumerate() {
        let plan = step(&mut solvers[i], problem).expect("the dry instance solves");
        iterations.push((plan.iterations, plan.status));
        let solver = &mut solvers[i];
        group.bench_function(BenchmarkId::new(mode.as_str(), k), |b| {
            b.iter_custom(|iters| timed(&samples[i], solver, problem, iters))
        });
    }
    group.finish();
    const PER_ROUND: usize = 5;
    let rounds = std::env::var("STRUCTURED_BENCH_ROUNDS")
        .ok()
        .and_then(|x| x.trim().parse().ok())
        .unwrap_or(if slow { 6 } else { 40 });
    let mut ratios = vec![Vec::new(); variants.len()];
    for round in 0..rounds {
        let mut medians = vec![0.0; variants.len()];
        for j in 0..variants.len() {
            let i = (j + round) % variants.len();
            let mut t: Vec<f64> = (0..PER_ROUND)
                .map(|_| {
                    let start = Instant::now();
                    assert!(step(&mut solvers[i], &variants[i].1).is_some());
                    start.elapsed().as_secs_f64()
                })
                .collect();
            medians[i] = median(&mut t);
        }
        for i in 0..variants.len() {
            ratios[i].push(medians[i] / medians[0]);
        }
    }
    let mut lines = Vec::new();
    for (i, (mode, _)) in variants.iter().enumerate() {
        let ms = median(&mut samples[i].borrow_mut()) * 1e3;
        lines.push(format!(
            "K={k:5} s0=5e7 dry_constraint={:13}: structured {ms:9.3} ms ({} it, {:?});              interleaved, {rounds} rounds: time / time without rows, median {:.3}",
            mode.as_str(),
            iterations[i].0,
            iterations[i].1,
            median(&mut ratios[i])
        ));
        println!("{}", lines.last().unwrap());
    }
    lines
}

/// `STRUCTURED_LONG=K,...`: for each K and H = 24, 48, ... up to `STRUCTURED_LONG_H_MAX`
/// (default 768), or the horizons of `STRUCTURED_LONG_H=24,32,...`, the median of `STRUCTURED_LONG_ROUNDS` (default 5) interleaved rounds of one
/// cold structured solve and one Clarabel re-solve of its built solver (a closed-loop step of
/// each), on `lake_como_instance(K, H, 1e8, 2026)`; prints the medians and their ratio. Where
/// the ratio falls below 1 Clarabel is the faster.
fn long_horizon_mode() -> bool {
    let Ok(spec) = std::env::var("STRUCTURED_LONG") else {
        return false;
    };
    let env = |name: &str, default: usize| {
        std::env::var(name)
            .ok()
            .and_then(|x| x.trim().parse().ok())
            .unwrap_or(default)
    };
    let h_max = env("STRUCTURED_LONG_H_MAX", 768);
    let rounds = env("STRUCTURED_LONG_ROUNDS", 5);
    let horizons: Vec<usize> = match std::env::var("STRUCTURED_LONG_H") {
        Ok(list) => list
            .split(',')
            .filter_map(|x| x.trim().parse().ok())
            .collect(),
        Err(_) => [24, 48, 96, 144, 192, 256, 384, 512, 768, 1000, 1500, 2000]
            .into_iter()
            .filter(|&h| h <= h_max)
            .collect(),
    };
    for k in spec
        .split(',')
        .filter_map(|x| x.trim().parse::<usize>().ok())
    {
        for &h in &horizons {
            let problem = lake_como_instance(k, h, 1.0e8, 2026);
            let mut s = StructuredBackend::new(SolverSettings::default()).unwrap();
            s.warm_start = false;
            let mut cl = ClarabelSolver::new(SolverSettings::default()).unwrap();
            // Clarabel's first solve builds its solver; the closed loop re-solves it.
            let first = step(&mut cl, &problem);
            let (mut ts, mut tc) = (Vec::new(), Vec::new());
            let (mut its, mut itc, mut ok) = (0, 0, first.is_some());
            for _ in 0..rounds {
                let t = Instant::now();
                let a = step(&mut s, &problem);
                ts.push(t.elapsed().as_secs_f64());
                let t = Instant::now();
                let b = step(&mut cl, &problem);
                tc.push(t.elapsed().as_secs_f64());
                its = a.as_ref().map_or(0, |x| x.iterations);
                itc = b.as_ref().map_or(0, |x| x.iterations);
                ok &= a.is_some() && b.is_some();
            }
            let (ms, mc) = (median(&mut ts) * 1e3, median(&mut tc) * 1e3);
            println!(
                "long K={k:4} H={h:5}: structured {ms:10.3} ms ({its:2} it)  clarabel {mc:10.3} ms \
                 ({itc:2} it)  clarabel/structured {:7.3}{}",
                mc / ms,
                if ok { "" } else { "  (a solve gave no plan)" }
            );
        }
    }
    true
}

fn bench(c: &mut Criterion) {
    if profile_mode() || long_horizon_mode() {
        return;
    }
    let with_rows = std::env::var("STRUCTURED_BENCH_CONSTRAINED").map_or(true, |x| x.trim() != "0");
    let mut summary = Vec::new();
    for k in sizes() {
        // Storage about 1e8 m³ (a typical winter storage); seed fixed.
        let problem = lake_como_instance(k, 24, 1.0e8, 2026);
        let mut group = c.benchmark_group(format!("step_K{k}"));
        let slow = k >= 2000;
        group.sample_size(10);
        group.warm_up_time(Duration::from_millis(if slow { 10 } else { 300 }));
        group.measurement_time(Duration::from_secs(if slow { 20 } else { 3 }));
        let samples_s: RefCell<Vec<f64>> = RefCell::new(Vec::new());
        let samples_c: RefCell<Vec<f64>> = RefCell::new(Vec::new());
        let samples_1: RefCell<Vec<f64>> = RefCell::new(Vec::new());
        let mut s = StructuredBackend::new(SolverSettings::default()).unwrap();
        // Re-solving the same problem: time cold solves (a warm start from the shifted
        // previous plan of the same problem is not a real MPC step; see the warm-start
        // measurement in the module docs).
        s.warm_start = false;
        // The same with one thread (StructuredSettings::threads = 1); `s` keeps the default
        // (automatic: two threads from K = 256 on a machine with two CPUs).
        let mut s1 = s.clone();
        s1.solver_mut().settings.threads = 1;
        let mut cl = ClarabelSolver::new(SolverSettings::default()).unwrap();
        let ps = step(&mut s, &problem).expect("structured solves the bench instance");
        let pc = step(&mut cl, &problem).expect("clarabel solves the bench instance");
        group.bench_function(BenchmarkId::new("structured", k), |b| {
            b.iter_custom(|iters| timed(&samples_s, &mut s, &problem, iters))
        });
        group.bench_function(BenchmarkId::new("structured_1thread", k), |b| {
            b.iter_custom(|iters| timed(&samples_1, &mut s1, &problem, iters))
        });
        group.bench_function(BenchmarkId::new("clarabel", k), |b| {
            b.iter_custom(|iters| timed(&samples_c, &mut cl, &problem, iters))
        });
        group.finish();
        let (r2, r1, rounds) = interleaved(k, &problem, &mut s, &mut s1, &mut cl);
        let ms = median(&mut samples_s.borrow_mut()) * 1e3;
        let mc = median(&mut samples_c.borrow_mut()) * 1e3;
        let m1 = median(&mut samples_1.borrow_mut()) * 1e3;
        let du = ps
            .plan
            .iter()
            .zip(&pc.plan)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        summary.push(format!(
            "K={k:5}: structured {ms:9.3} ms ({} it, {:?})  1 thread {m1:9.3} ms  clarabel \
             {mc:10.3} ms ({} it, {:?})  ratio {:6.1}x (1 thread {:6.1}x)  |Δobj|/obj {:.1e}  \
             max|Δu| {du:.1e} m³/s",
            ps.iterations,
            ps.status,
            pc.iterations,
            pc.status,
            mc / ms,
            mc / m1,
            (ps.objective - pc.objective).abs() / pc.objective.abs()
        ));
        summary.push(format!(
            "K={k:5}: interleaved, {rounds} rounds: clarabel/structured median {r2:6.1}x, \
             clarabel/structured_1thread median {r1:6.1}x"
        ));
        println!("{}", summary[summary.len() - 2]);
        println!("{}", summary.last().unwrap());
        if with_rows {
            summary.extend(constrained(c, k));
        }
    }
    println!("\nsummary (medians of the recorded samples, same run; then the interleaved ratios):");
    for line in &summary {
        println!("  {line}");
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
