//! Shared helpers of the structured-solver tests: instance generators and an independent
//! Clarabel reference (the "cumul" formulation of clarabel-notes.md §3, scaled units, sum
//! objective) whose tolerances can be tightened.
#![allow(dead_code)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::*;
use lario::mpc::{CostForm, InflowScenarios, ProblemConfig, ScenarioProblem, Units};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Lake Como storages: area 145.9e6 m², h0 = −0.5 m, dry −0.2 m, flood 1.24 m (constants.rs).
pub fn storage_at(level_m: f64) -> f64 {
    lario::constants::LAKE_AREA_M2 * (level_m - lario::constants::LAKE_H0_M)
}

/// A random Lake-Como-like instance: level `level_m`, K scenarios around a random mean inflow
/// with the given relative spread, demand `w` around 150–250 m³/s.
pub fn random_instance(
    seed: u64,
    h: usize,
    k: usize,
    level_m: f64,
    spread: f64,
) -> ScenarioProblem {
    let mut rng = StdRng::seed_from_u64(seed);
    let base: f64 = rng.random_range(20.0..300.0);
    let mut scen = Vec::with_capacity(h * k);
    for _ in 0..k {
        let f: f64 = 1.0 + spread * rng.random_range(-1.0..1.0);
        for t in 0..h {
            let wiggle: f64 = 1.0 + 0.2 * spread * rng.random_range(-1.0..1.0);
            scen.push((base * f * wiggle * (1.0 + 0.05 * (t as f64 * 0.3).sin())).max(0.0));
        }
    }
    let wbase: f64 = rng.random_range(150.0..250.0);
    let demand = (0..h)
        .map(|t| wbase + 20.0 * (t as f64 * 0.26).cos())
        .collect();
    ScenarioProblem {
        storage0_m3: storage_at(level_m),
        config: ProblemConfig {
            dt_s: 3600.0,
            release_min_m3s: lario::constants::RELEASE_MIN_M3S,
            release_max_m3s: lario::constants::RELEASE_MAX_M3S,
            storage_min_m3: storage_at(lario::constants::DRY_LEVEL_M),
            storage_max_m3: storage_at(lario::constants::FLOOD_LEVEL_M),
            c: lario::constants::STORAGE_WEIGHT_C,
            lambda: lario::constants::DEMAND_WEIGHT_LAMBDA,
            cost: CostForm::Norm,
            ..ProblemConfig::default()
        },
        scenarios_m3s: InflowScenarios::new(h, scen).expect("K whole scenarios of H values"),
        demand_m3s: demand,
        scenario_weights: None,
    }
}

/// The planner with one backend (`"structured"` or `"clarabel"`) and these settings: the
/// ladder with that backend alone, no previous plan.
pub fn plan_with(
    solver: &str,
    settings: lario::mpc::SolverSettings,
    problem: &ScenarioProblem,
) -> lario::mpc::ReleasePlan {
    lario::mpc::ReleasePlanner::with_solver(solver, settings)
        .expect("a valid solver name and settings")
        .plan(problem)
        .unwrap_or_else(|e| panic!("{solver}: the problem is invalid: {e}"))
}

/// [`plan_with`] the structured backend and the default settings.
pub fn structured_plan(problem: &ScenarioProblem) -> lario::mpc::ReleasePlan {
    plan_with("structured", lario::mpc::SolverSettings::default(), problem)
}

/// A backend's own answer, without the planner's ladder: one Clarabel attempt and the
/// certificate of its iterate (an `AlmostSolved` answer stays Clarabel's, uncertified).
pub struct Answer {
    pub release_plan_m3s: Vec<f64>,
    pub objective: f64,
    pub solver_status: String,
    pub certified: bool,
}

/// One Clarabel attempt with these settings, which must leave a plan (see [`Answer`]).
pub fn clarabel_attempt(problem: &ScenarioProblem, settings: lario::mpc::SolverSettings) -> Answer {
    use lario::mpc::Backend;
    let mut clarabel = lario::mpc::ClarabelSolver::new(settings).expect("valid settings");
    let out = clarabel.solve(
        &lario::mpc::Presolved::new(problem),
        None,
        &lario::mpc::Deadline::none(),
    );
    assert!(out.termination.has_plan(), "Clarabel gave no plan: {out:?}");
    let certificate = lario::mpc::certify(problem, &out.release_plan_m3s, None, &settings)
        .expect("Clarabel's iterate is a plan");
    Answer {
        certified: certificate.certified(),
        release_plan_m3s: certificate.release_plan_m3s,
        objective: certificate.objective,
        solver_status: out.solver_status,
    }
}

/// Clarabel reference result.
pub struct Reference {
    pub u: Vec<f64>,
    pub status: SolverStatus,
    pub iterations: u32,
}

/// Solves the instance with Clarabel, cumul form: variables `(u′, v, t_1..t_2K, t_d)` in
/// scaled units, `v = g·L u′` as H equalities, box as 2H nonnegative rows, each scenario cone
/// `(t, d + σv)`, demand cone `(t_d, u′ − w′)`, cost `Σ t_c + (λFK/(cS)) t_d`.
pub fn clarabel_reference(inst: &ScenarioProblem, tol: f64) -> Reference {
    assert_eq!(inst.config.cost, CostForm::Norm);
    let h = inst.horizon();
    let k = inst.scenario_count();
    let units = Units::for_problem(inst);
    let (su, fu) = (units.storage_m3, units.flow_m3s);
    let config = &inst.config;
    let g = config.dt_s * fu / su;
    let n = 2 * h + 2 * k + 1; // u, v, t, t_d
    let iu = |i: usize| i;
    let iv = |i: usize| h + i;
    let it = |c: usize| 2 * h + c;
    let itd = 2 * h + 2 * k;
    let (mut ri, mut ci, mut vi) = (vec![], vec![], vec![]);
    let mut b = vec![];
    let mut row = 0;
    // v − g L u = 0  →  A = [−gL, I], b = 0, zero cone.
    for i in 0..h {
        ri.push(row);
        ci.push(iv(i));
        vi.push(1.0);
        for j in 0..=i {
            ri.push(row);
            ci.push(iu(j));
            vi.push(-g);
        }
        b.push(0.0);
        row += 1;
    }
    // u ≤ hi, −u ≤ −lo.
    for i in 0..h {
        ri.push(row);
        ci.push(iu(i));
        vi.push(1.0);
        b.push(config.release_max_m3s / fu);
        row += 1;
    }
    for i in 0..h {
        ri.push(row);
        ci.push(iu(i));
        vi.push(-1.0);
        b.push(-config.release_min_m3s / fu);
        row += 1;
    }
    let c1 = (config.storage_max_m3 - inst.storage0_m3) / su;
    let c2 = (inst.storage0_m3 - config.storage_min_m3) / su;
    let mut cones = vec![ZeroConeT(h), NonnegativeConeT(2 * h)];
    for kk in 0..k {
        let q = inst.scenarios_m3s.row(kk);
        let mut cum = vec![0.0; h];
        let mut acc = 0.0;
        for i in 0..h {
            acc += q[i] / fu;
            cum[i] = g * acc;
        }
        for (cone, sg) in [(2 * kk, 1.0), (2 * kk + 1, -1.0)] {
            // s = (t, d + σ v) = b − A x: A = [−1 on t; −σ on v], b = (0, d)
            ri.push(row);
            ci.push(it(cone));
            vi.push(-1.0);
            b.push(0.0);
            row += 1;
            for i in 0..h {
                ri.push(row);
                ci.push(iv(i));
                vi.push(-sg);
                b.push(if sg > 0.0 { c1 - cum[i] } else { c2 + cum[i] });
                row += 1;
            }
            cones.push(SecondOrderConeT(h + 1));
        }
    }
    ri.push(row);
    ci.push(itd);
    vi.push(-1.0);
    b.push(0.0);
    row += 1;
    for i in 0..h {
        ri.push(row);
        ci.push(iu(i));
        vi.push(-1.0);
        b.push(-inst.demand_m3s[i] / fu);
        row += 1;
    }
    cones.push(SecondOrderConeT(h + 1));
    let a = CscMatrix::new_from_triplets(row, n, ri, ci, vi);
    let p = CscMatrix::<f64>::zeros((n, n));
    let mut q = vec![0.0; n];
    for c in 0..2 * k {
        q[it(c)] = 1.0;
    }
    q[itd] = config.lambda * fu * k as f64 / (config.c * su);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(400)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .tol_ktratio(tol.min(1e-6))
        .build()
        .unwrap();
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).unwrap();
    solver.solve();
    let u = (0..h)
        .map(|i| {
            (solver.solution.x[iu(i)] * fu).clamp(config.release_min_m3s, config.release_max_m3s)
        })
        .collect();
    Reference {
        u,
        status: solver.solution.status,
        iterations: solver.solution.iterations,
    }
}

/// A real Lake Como instance: K scenarios taken from the observed daily inflow record
/// (1946–2010) on the days around `day` of successive years (each day's mean inflow held for
/// the 24 hourly steps of the horizon), start level `level_m`, demand the simulator's
/// day-of-year table. `None` when the data folder is absent.
pub fn real_instance(k: usize, level_m: f64, day_of_year: usize) -> Option<ScenarioProblem> {
    let dir = lario::data::data_dir();
    if !lario::data::data_available(&dir) {
        eprintln!(
            "Lake Como data not found in {}; real-data case skipped",
            dir.display()
        );
        return None;
    }
    let rec = lario::data::LakeRecord::load(&dir).ok()?;
    let inflow = &rec.inflow_m3s.values;
    let demand_table = lario::data::load_demand(&dir).ok()?;
    let w = demand_table[day_of_year % demand_table.len()];
    let h = 24;
    let mut scen = Vec::with_capacity(k * h);
    let years = inflow.len() / 365;
    let mut j = 0usize;
    while scen.len() < k * h {
        // Year j % years, day offset j / years (so K > 65 draws neighbouring days).
        let idx = (j % years) * 365 + day_of_year + j / years;
        j += 1;
        match inflow.get(idx) {
            Some(q) if q.is_finite() => scen.extend(std::iter::repeat(*q).take(h)),
            _ => {}
        }
        if j > 100 * k + 1000 {
            return None;
        }
    }
    let mut inst = random_instance(0, h, k, level_m, 0.0);
    inst.scenarios_m3s = InflowScenarios::new(h, scen).ok()?;
    inst.demand_m3s = vec![w; h];
    Some(inst)
}
