mod structured_common;
use lario::mpc::structured::*;
use structured_common::*;

#[test]
#[ignore]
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
        let sol = s.solve(&inst.view());
        let el = t0.elapsed();
        let r = clarabel_reference(&inst, 1e-10);
        let fr = objective_si(&inst.view(), &r.u);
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

#[test]
#[ignore]
fn explore_detail() {
    let level: f64 = std::env::var("LEVEL").unwrap().parse().unwrap();
    let inst = random_instance(7, 24, 10, level, 0.3);
    let mut s = StructuredSolver::default();
    let sol = s.solve(&inst.view());
    for tol in [1e-8, 1e-10, 1e-12] {
        let r = clarabel_reference(&inst, tol);
        let fr = objective_si(&inst.view(), &r.u);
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
