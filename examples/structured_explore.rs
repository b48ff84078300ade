//! Measurement tools for the structured IPM:
//!
//! ```text
//! cargo run --release --example structured_explore -- agreement   # agreement table (CASES=)
//! cargo run --release --example structured_explore -- detail      # u of both solvers (LEVEL=)
//! cargo run --release --example structured_explore -- speed       # time per solve (K=)
//! cargo run --release --example structured_explore -- warm-start  # warm-start measurement (K=)
//! ```
//!
//! The warm-start measurement is the one docs/structured-solver.md quotes.

#[path = "../tests/structured_common/mod.rs"]
mod structured_common;
use lario::mpc::objective;
use lario::mpc::structured::*;
use structured_common::*;

fn main() {
    match std::env::args().nth(1).as_deref() {
        Some("agreement") => explore(),
        Some("detail") => explore_detail(),
        Some("speed") => explore_speed(),
        Some("warm-start") => explore_warm_start(),
        _ => {
            eprintln!("usage: structured_explore <agreement|detail|speed|warm-start>");
            std::process::exit(2);
        }
    }
}

fn explore() {
    let cases: Vec<(usize, f64, f64)> = std::env::var("CASES")
        .ok()
        .map(|s| {
            s.split(';')
                .map(|c| {
                    let v: Vec<f64> = c.split(',').map(|x| x.parse().unwrap()).collect();
                    (v[0] as usize, v[1], v[2])
                })
                .collect()
        })
        .unwrap_or(vec![
            (1, 0.3, 0.3),
            (10, 0.3, 0.3),
            (380, 0.3, 0.5),
            (10, 1.4, 0.3),
            (10, -0.3, 0.3),
            (10, 0.6, 0.0),
        ]);
    for &(k, level, spread) in &cases {
        let inst = random_instance(7, 24, k, level, spread);
        let mut s = StructuredSolver::default();
        let t0 = std::time::Instant::now();
        let sol = s.solve(&inst);
        let el = t0.elapsed();
        let r = clarabel_reference(&inst, 1e-10);
        let fr = objective(&inst, &r.u).unwrap();
        let du = sol
            .release_plan_m3s
            .iter()
            .zip(&r.u)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!("K={k} lvl={level} st={:?} it={} obj={} ref={} ({:?} it {}) rel={:.2e} du={:.2e} t={:?} pres={:.1e} dres={:.1e} gap={:.1e}",
          sol.status, sol.iterations, sol.objective, fr, r.status, r.iterations, (sol.objective - fr)/fr.abs(), du, el, sol.primal_residual, sol.dual_residual, sol.gap);
    }
}

fn explore_detail() {
    let level: f64 = std::env::var("LEVEL")
        .unwrap_or("1.4".into())
        .parse()
        .unwrap_or(1.4);
    let inst = random_instance(7, 24, 10, level, 0.3);
    let mut s = StructuredSolver::default();
    let sol = s.solve(&inst);
    for tol in [1e-8, 1e-10, 1e-12] {
        let r = clarabel_reference(&inst, tol);
        let fr = objective(&inst, &r.u).unwrap();
        println!("tol {tol:e} {:?} obj {fr:.12} ", r.status);
        for i in 0..24 {
            print!("{:.5} ", r.u[i]);
        }
        println!();
    }
    println!("ours obj {:.12}", sol.objective);
    for i in 0..24 {
        print!("{:.5} ", sol.release_plan_m3s[i]);
    }
    println!();
}

fn explore_speed() {
    let k: usize = std::env::var("K").unwrap_or("380".into()).parse().unwrap();
    let p = lario::mpc::instances::lake_como_instance(k, 24, 1.0e8, 2026);
    let d = p;
    let mut s = StructuredSolver::default();
    let n = 20;
    let t0 = std::time::Instant::now();
    let mut it = 0;
    for _ in 0..n {
        it = s.solve(&d).iterations;
    }
    println!("K={k} {:?} per solve, {it} it", t0.elapsed() / n);
}

/// Warm-start measurement: iterations and time cold vs started from (a) the exact solution of
/// the same problem (the best case) and (b) the previous step's plan shifted by one, along a
/// 24-step sequence of instances whose storage follows the plan.
fn explore_warm_start() {
    let k: usize = std::env::var("K").unwrap_or("380".into()).parse().unwrap();
    let mut s = StructuredSolver::default();
    let (mut cold_it, mut same_it, mut shift_it) = (0u32, 0u32, 0u32);
    let (mut cold_t, mut same_t, mut shift_t) = (0.0, 0.0, 0.0);
    let mut storage = 1.0e8;
    let mut prev: Option<Vec<f64>> = None;
    let steps = 24;
    for step in 0..steps {
        let p = lario::mpc::instances::lake_como_instance(k, 24, storage, 100 + step);
        let d = &p;
        let c = s.solve(d);
        cold_it += c.iterations;
        cold_t += c.solve_time_s;
        let w = s.solve_from(d, &c.release_plan_m3s);
        assert_eq!(w.status, StructuredStatus::Converged);
        assert!((w.objective - c.objective).abs() <= 1e-7 * c.objective);
        same_it += w.iterations;
        same_t += w.solve_time_s;
        if let Some(pr) = &prev {
            let mut shifted = pr[1..].to_vec();
            shifted.push(*pr.last().unwrap());
            let w2 = s.solve_from(d, &shifted);
            assert_eq!(w2.status, StructuredStatus::Converged);
            shift_it += w2.iterations;
            shift_t += w2.solve_time_s;
        }
        storage += 3600.0 * (p.scenarios_m3s.row(0)[0] - c.release_plan_m3s[0]);
        prev = Some(c.release_plan_m3s.clone());
    }
    let n = steps as f64;
    println!("K={k}: cold {:.1} it {:.2} ms | from exact solution {:.1} it {:.2} ms | from shifted previous {:.1} it {:.2} ms",
        cold_it as f64 / n, cold_t / n * 1e3, same_it as f64 / n, same_t / n * 1e3,
        shift_it as f64 / (n - 1.0), shift_t / (n - 1.0) * 1e3);
}
