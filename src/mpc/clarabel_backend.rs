//! The Clarabel backend: the scenario problem as an SOCP (norm cost) or QP (quadratic cost),
//! following `../shared/docs/clarabel-notes.md` §3.
//!
//! Formulation ("cumul" in the notes), in the scaled units the planner chose once for the step
//! ([`Units`], from [`Presolved`]; the zero-weight scenarios are already dropped there):
//! - variables x = (u, v, t⁺_1..t⁺_K, t⁻_1..t⁻_K, r), with v = L·u the cumulative release,
//!   lifted once and shared by all scenarios (24 bidiagonal equalities v_t − v_{t−1} − u_t = 0);
//! - the storage of scenario k is s^k = a^k − g·v with a^k = s_0 + Δt·cumsum(q^k), so the
//!   scenarios enter only the right-hand side b;
//! - box rows u ≤ u_max, −u ≤ −u_min; one cone (r, u − w); per scenario two cones
//!   (t⁺_k, s_max − s^k) and (t⁻_k, s^k − s_min);
//! - cost Σ_k (c·S/O)(t⁺_k + t⁻_k) + K·(λ·F/O)·r: the paper's objective times K/O, so each
//!   scenario's epigraph variable has an O(1) weight (a sum, not a mean: the mean tripled the
//!   iterations at K = 9500, notes §2b).
//!
//! Level rows ([`crate::mpc::DryConstraint`]), after every other row so that a problem without
//! them builds exactly as before: the dry bound `g·v_t ≤ V̄_t/S` and, with the flood rows,
//! `−g·v_t ≤ −V̲_t/S` (`V̄, V̲` of [`LevelBounds`]) in one nonnegative cone; soft rows get an
//! excess variable e_r ≥ 0 each (`±g·v_t − e_r ≤ b_r`, `−e_r ≤ 0`), appended to x, with the
//! penalty ρ of [`soft_penalty_per_m3`] in the same scaling as the rest of the objective.
//!
//! For the quadratic cost the scenario terms collapse exactly,
//! `(1/K) Σ_k ‖s_max − a^k + g v‖² + ‖a^k − g v − s_min‖² = 2g²‖v‖² + 2g vᵀ(s_max + s_min − 2ā) + const`,
//! with ā the mean of the a^k, so the QP has only (u, v) and the box, and the scenarios enter
//! q.
//!
//! The solver is built once per (H, K, cost, Δt, units) and re-solved with `update_b` /
//! `update_q` / `update_P` (presolve off, so updates are allowed); this halved the time at
//! K = 380 (notes §2d).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::constraint::{soft_penalty_per_m3, LevelBounds};
use super::{
    Backend, CostForm, Deadline, MpcError, Presolved, RawOutcome, Residuals, ScenarioProblem,
    SolverSettings, Termination, Units,
};

const NAME: &str = "clarabel";

/// What a built solver depends on structurally; anything else is updated in place.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key {
    horizon: usize,
    scenarios: usize,
    cost: CostForm,
    dt_s: f64,
    units: Units,
    level: Option<LevelShape>,
}

/// The structure of the level rows: which sides, hard or soft.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct LevelShape {
    flood: bool,
    soft: bool,
}

/// The level rows of one step in the solver's units: hour, sign (+1 dry, −1 flood) and the
/// right-hand side, plus the scaled penalty of soft rows.
struct LevelData {
    shape: LevelShape,
    rows: Vec<(usize, f64, f64)>,
    /// Cost of one unit of excess in the scaled objective (soft rows).
    weight: f64,
}

impl LevelData {
    /// The rows of `problem`, with the objective scaled by `objective_per_si` (what one unit of
    /// J in SI is in the solver's objective).
    fn of(problem: &ScenarioProblem, units: Units, objective_per_si: f64) -> Option<LevelData> {
        let bounds = LevelBounds::of(problem)?;
        let h = problem.horizon();
        let mut rows = Vec::with_capacity(bounds.rows());
        for t in 0..h {
            rows.push((t, 1.0, bounds.upper(t) / units.storage_m3));
        }
        if bounds.flood.is_some() {
            for t in 0..h {
                rows.push((t, -1.0, -bounds.lower(t) / units.storage_m3));
            }
        }
        Some(LevelData {
            shape: LevelShape {
                flood: bounds.flood.is_some(),
                soft: bounds.soft,
            },
            rows,
            weight: soft_penalty_per_m3(problem) * units.storage_m3 * objective_per_si,
        })
    }

    /// Extra variables (one excess per soft row).
    fn variables(&self) -> usize {
        if self.shape.soft {
            self.rows.len()
        } else {
            0
        }
    }

    /// Extra rows (the rows, and `−e ≤ 0` for soft rows).
    fn constraint_rows(&self) -> usize {
        self.rows.len() + self.variables()
    }

    /// Appends the rows to A's triplets (from row `first`; v at column `h + t`, the excesses
    /// from column `first_e`) and their cone.
    fn push_structure(
        &self,
        h: usize,
        g: f64,
        first: usize,
        first_e: usize,
        triplets: (&mut Vec<usize>, &mut Vec<usize>, &mut Vec<f64>),
        cones: &mut Vec<SupportedConeT<f64>>,
    ) {
        let (rows, cols, vals) = triplets;
        for (r, &(t, sign, _)) in self.rows.iter().enumerate() {
            rows.push(first + r);
            cols.push(h + t);
            vals.push(sign * g);
            if self.shape.soft {
                rows.push(first + r);
                cols.push(first_e + r);
                vals.push(-1.0);
                rows.push(first + self.rows.len() + r);
                cols.push(first_e + r);
                vals.push(-1.0);
            }
        }
        cones.push(SupportedConeT::NonnegativeConeT(self.constraint_rows()));
    }

    /// Appends the rows' right-hand sides to b.
    fn push_b(&self, b: &mut Vec<f64>) {
        b.extend(self.rows.iter().map(|&(_, _, rhs)| rhs));
        b.extend(std::iter::repeat_n(0.0, self.variables()));
    }
}

/// The scaled problem data of one step.
struct Data {
    p: CscMatrix<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    /// A and the cones: only needed (and only built) when the solver is (re)built.
    structure: Option<(CscMatrix<f64>, Vec<SupportedConeT<f64>>)>,
}

struct Built {
    key: Key,
    solver: DefaultSolver<f64>,
}

/// The Clarabel backend (see the module documentation). Keeps the built solver between calls.
pub struct ClarabelSolver {
    settings: SolverSettings,
    built: Option<Built>,
    builds: usize,
}

impl std::fmt::Debug for ClarabelSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClarabelSolver")
            .field("settings", &self.settings)
            .field("built", &self.built.as_ref().map(|b| b.key))
            .field("builds", &self.builds)
            .finish()
    }
}

impl ClarabelSolver {
    /// A backend with these settings (validated).
    pub fn new(settings: SolverSettings) -> Result<Self, MpcError> {
        settings.validate()?;
        Ok(ClarabelSolver {
            settings,
            built: None,
            builds: 0,
        })
    }

    /// How many times a Clarabel solver has been built (set up) so far; re-solves of the same
    /// (H, K, cost, Δt, units) reuse it and do not count.
    pub fn builds(&self) -> usize {
        self.builds
    }

    fn clarabel_settings(&self, time_limit_s: f64) -> Result<DefaultSettings<f64>, String> {
        let s = &self.settings;
        DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(s.max_iterations)
            .time_limit(time_limit_s)
            .tol_gap_abs(s.tolerance)
            .tol_gap_rel(s.tolerance)
            .tol_feas(s.tolerance)
            .direct_solve_method("qdldl".to_string())
            .presolve_enable(false)
            .build()
            .map_err(|e| e.to_string())
    }

    /// Builds (or updates) the solver and runs it within `time_limit_s`; returns the raw
    /// scaled x, the status, the iterations and the residuals, or the outcome of a failed
    /// set-up or a panic.
    fn run(&mut self, key: Key, data: Data, time_limit_s: f64) -> Result<Run, RawOutcome> {
        let setup_failed =
            |detail: String| RawOutcome::without_plan(Termination::SetupFailed, "none", detail);
        if let Some(Built { solver, .. }) = self.built.as_mut().filter(|b| b.key == key) {
            let updated = solver
                .update_b(&data.b)
                .and_then(|_| solver.update_q(&data.q))
                .and_then(|_| {
                    if key.cost == CostForm::Quadratic {
                        solver.update_P(&data.p.nzval)
                    } else {
                        Ok(())
                    }
                });
            if let Err(e) = updated {
                self.built = None;
                return Err(setup_failed(format!("data update rejected: {e}")));
            }
            // The step's remaining time: the only setting that changes between solves.
            if solver.settings().time_limit != time_limit_s {
                let mut settings = solver.settings().clone();
                settings.time_limit = time_limit_s;
                if let Err(e) = solver.update_settings(settings) {
                    self.built = None;
                    return Err(setup_failed(format!("time limit update rejected: {e}")));
                }
            }
        } else {
            self.built = None;
            let settings = self.clarabel_settings(time_limit_s).map_err(setup_failed)?;
            let (a, cones) = data
                .structure
                .as_ref()
                .ok_or_else(|| setup_failed("internal: constraint matrix missing".into()))?;
            let solver = catch_unwind(AssertUnwindSafe(|| {
                DefaultSolver::new(&data.p, &data.q, a, &data.b, cones, settings)
            }))
            .map_err(|_| setup_failed("Clarabel panicked during setup".into()))?
            .map_err(|e| setup_failed(e.to_string()))?;
            self.builds += 1;
            self.built = Some(Built { key, solver });
        }
        let Some(built) = self.built.as_mut() else {
            return Err(setup_failed("internal: no solver after setup".into()));
        };
        let solved = catch_unwind(AssertUnwindSafe(|| {
            built.solver.solve();
            let info = &built.solver.info;
            Run {
                x: built.solver.solution.x.clone(),
                status: built.solver.solution.status,
                iterations: built.solver.solution.iterations,
                residuals: Residuals {
                    primal: info.res_primal,
                    dual: info.res_dual,
                    gap: info.gap_abs,
                },
            }
        }));
        solved.map_err(|_| {
            self.built = None;
            RawOutcome::without_plan(
                Termination::Panicked,
                "panic",
                "Clarabel panicked during the solve".into(),
            )
        })
    }
}

/// One run of the built solver: the raw scaled x and how it ended.
struct Run {
    x: Vec<f64>,
    status: SolverStatus,
    iterations: u32,
    residuals: Residuals,
}

/// What a Clarabel status means for the planner.
fn termination(status: SolverStatus) -> Termination {
    match status {
        SolverStatus::Solved => Termination::Converged,
        SolverStatus::AlmostSolved => Termination::ReducedAccuracy,
        SolverStatus::MaxIterations => Termination::IterationLimit,
        SolverStatus::MaxTime => Termination::TimeLimit,
        SolverStatus::PrimalInfeasible
        | SolverStatus::AlmostPrimalInfeasible
        | SolverStatus::DualInfeasible
        | SolverStatus::AlmostDualInfeasible => Termination::Infeasible,
        SolverStatus::InsufficientProgress => Termination::Stalled,
        _ => Termination::NumericalError,
    }
}

impl Backend for ClarabelSolver {
    fn name(&self) -> &'static str {
        NAME
    }

    fn settings(&self) -> &SolverSettings {
        &self.settings
    }

    fn set_settings(&mut self, settings: SolverSettings) -> Result<(), MpcError> {
        settings.validate()?;
        if settings != self.settings {
            self.settings = settings;
            self.built = None;
        }
        Ok(())
    }

    /// Clarabel 0.11 has no warm start (clarabel-notes.md §1): `warm_start` is ignored. The
    /// time limit is the step's remaining time, which Clarabel checks after every iteration
    /// (its iterations factor a sparse system of O(K·H) entries, so none is long).
    fn solve(
        &mut self,
        presolved: &Presolved<'_>,
        _warm_start: Option<&[f64]>,
        deadline: &Deadline,
    ) -> RawOutcome {
        let start = Instant::now();
        let problem = presolved.problem();
        if let Err(e) = problem.check_shape() {
            return RawOutcome::without_plan(Termination::Unsupported, "none", e.to_string());
        }
        let units = presolved.units();
        let level = LevelData::of(problem, units, objective_per_si(problem, units));
        let key = Key {
            horizon: problem.horizon(),
            scenarios: problem.scenario_count(),
            cost: problem.config.cost,
            dt_s: problem.config.dt_s,
            units,
            level: level.as_ref().map(|l| l.shape),
        };
        let reuse = matches!(&self.built, Some(b) if b.key == key);
        let data = match problem.config.cost {
            CostForm::Norm => {
                let (b, q) = norm_vectors(problem, units, level.as_ref());
                let n = q.len();
                let g = units.step_storage(problem.config.dt_s);
                Data {
                    p: CscMatrix::zeros((n, n)),
                    q,
                    b,
                    structure: (!reuse)
                        .then(|| norm_structure(key.horizon, key.scenarios, g, level.as_ref())),
                }
            }
            CostForm::Quadratic => quadratic_data(problem, units, level.as_ref()),
        };
        let time_limit_s = deadline.remaining_s().min(self.settings.time_limit_s);
        let mut outcome = match self.run(key, data, time_limit_s) {
            Ok(run) => {
                let h = problem.horizon();
                RawOutcome {
                    termination: termination(run.status),
                    solver_status: format!("{:?}", run.status),
                    release_plan_m3s: run.x.iter().take(h).map(|u| u * units.flow_m3s).collect(),
                    residuals: run.residuals,
                    iterations: run.iterations,
                    solve_time_s: 0.0,
                    detail: None,
                }
            }
            Err(failed) => failed,
        };
        outcome.solve_time_s = start.elapsed().as_secs_f64();
        outcome
    }

    fn reset(&mut self) {
        self.built = None;
    }
}

/// a'^k_t = (s_0 + Δt Σ_{j ≤ t} q^k_j) / S for every scenario, row-major.
fn open_loop_storage(problem: &ScenarioProblem, units: Units) -> Vec<f64> {
    let h = problem.horizon();
    let mut a = Vec::with_capacity(h * problem.scenario_count());
    for row in problem.scenarios_m3s.rows() {
        let mut s = problem.storage0_m3;
        for q in row {
            s += problem.config.dt_s * q;
            a.push(s / units.storage_m3);
        }
    }
    a
}

/// Triplets of the rows shared by both forms: the H equalities v_t − v_{t−1} − u_t = 0 and the
/// 2H box rows. Columns: u = 0..H, v = H..2H.
fn push_common_rows(h: usize, rows: &mut Vec<usize>, cols: &mut Vec<usize>, vals: &mut Vec<f64>) {
    for t in 0..h {
        rows.extend([t, t]);
        cols.extend([h + t, t]);
        vals.extend([1.0, -1.0]);
        if t > 0 {
            rows.push(t);
            cols.push(h + t - 1);
            vals.push(-1.0);
        }
    }
    for t in 0..h {
        rows.extend([h + 2 * t, h + 2 * t + 1]);
        cols.extend([t, t]);
        vals.extend([1.0, -1.0]);
    }
}

fn common_b(problem: &ScenarioProblem, units: Units, b: &mut Vec<f64>) {
    let h = problem.horizon();
    b.extend(std::iter::repeat_n(0.0, h));
    for _ in 0..h {
        b.push(problem.config.release_max_m3s / units.flow_m3s);
        b.push(-problem.config.release_min_m3s / units.flow_m3s);
    }
}

/// What one unit of J (SI) is in the solver's objective: K/O for the norm form (the objective
/// is J·K/O, see [`norm_vectors`]), 1/O for the quadratic form.
fn objective_per_si(problem: &ScenarioProblem, units: Units) -> f64 {
    let c = &problem.config;
    match c.cost {
        CostForm::Norm => {
            let storage_weight = c.c * units.storage_m3;
            let demand_weight = c.lambda * units.flow_m3s;
            let o = if storage_weight > 0.0 {
                storage_weight
            } else if demand_weight > 0.0 {
                demand_weight
            } else {
                1.0
            };
            problem.scenario_count() as f64 / o
        }
        CostForm::Quadratic => {
            let o = (c.c * units.storage_m3 * units.storage_m3)
                .max(c.lambda * units.flow_m3s * units.flow_m3s);
            1.0 / if o > 0.0 { o } else { 1.0 }
        }
    }
}

/// The parts of the norm-form data that depend only on (H, K, g) and the level rows' shape:
/// A and the cones.
fn norm_structure(
    h: usize,
    k: usize,
    g: f64,
    level: Option<&LevelData>,
) -> (CscMatrix<f64>, Vec<SupportedConeT<f64>>) {
    let n_base = 2 * h + 2 * k + 1;
    let m_base = 3 * h + (2 * k + 1) * (h + 1);
    let n = n_base + level.map_or(0, LevelData::variables);
    let m = m_base + level.map_or(0, LevelData::constraint_rows);
    let nnz = 6 * h + (h + 1) + 2 * k * (h + 1);
    let (mut rows, mut cols, mut vals) = (
        Vec::with_capacity(nnz),
        Vec::with_capacity(nnz),
        Vec::with_capacity(nnz),
    );
    push_common_rows(h, &mut rows, &mut cols, &mut vals);
    let mut cones = Vec::with_capacity(2 * k + 3);
    cones.push(SupportedConeT::ZeroConeT(h));
    cones.push(SupportedConeT::NonnegativeConeT(2 * h));
    // Demand cone (r, u − w): rows r and then −u (b carries −w).
    let mut row = 3 * h;
    let col_r = 2 * h + 2 * k;
    rows.push(row);
    cols.push(col_r);
    vals.push(-1.0);
    for t in 0..h {
        rows.push(row + 1 + t);
        cols.push(t);
        vals.push(-1.0);
    }
    cones.push(SupportedConeT::SecondOrderConeT(h + 1));
    row += h + 1;
    for j in 0..k {
        // (t⁺_k, s_max − a^k + g v) and (t⁻_k, a^k − s_min − g v); b carries the a^k.
        for (col_t, sign) in [(2 * h + j, -1.0), (2 * h + k + j, 1.0)] {
            rows.push(row);
            cols.push(col_t);
            vals.push(-1.0);
            for t in 0..h {
                rows.push(row + 1 + t);
                cols.push(h + t);
                vals.push(sign * g);
            }
            row += h + 1;
            cones.push(SupportedConeT::SecondOrderConeT(h + 1));
        }
    }
    debug_assert_eq!(row, m_base);
    if let Some(level) = level {
        level.push_structure(
            h,
            g,
            m_base,
            n_base,
            (&mut rows, &mut cols, &mut vals),
            &mut cones,
        );
    }
    (CscMatrix::new_from_triplets(m, n, rows, cols, vals), cones)
}

/// The step data of the norm form: b (s_0, scenarios, demand, bounds, level rows) and q
/// (weights).
fn norm_vectors(
    problem: &ScenarioProblem,
    units: Units,
    level: Option<&LevelData>,
) -> (Vec<f64>, Vec<f64>) {
    let h = problem.horizon();
    let k = problem.scenario_count();
    let n_base = 2 * h + 2 * k + 1;
    let m = 3 * h + (2 * k + 1) * (h + 1);
    let mut b = Vec::with_capacity(m);
    common_b(problem, units, &mut b);
    b.push(0.0);
    b.extend(problem.demand_m3s.iter().map(|w| -w / units.flow_m3s));
    let a_open = open_loop_storage(problem, units);
    let s_max = problem.config.storage_max_m3 / units.storage_m3;
    let s_min = problem.config.storage_min_m3 / units.storage_m3;
    for a_k in a_open.chunks_exact(h) {
        b.push(0.0);
        b.extend(a_k.iter().map(|a| s_max - a));
        b.push(0.0);
        b.extend(a_k.iter().map(|a| a - s_min));
    }
    debug_assert_eq!(b.len(), m);
    if let Some(level) = level {
        level.push_b(&mut b);
    }

    // Objective × K / O, O = c·S (or λ·F when c = 0): epigraph weights O(1), not 1/K.
    let storage_weight = problem.config.c * units.storage_m3;
    let demand_weight = problem.config.lambda * units.flow_m3s;
    let o = if storage_weight > 0.0 {
        storage_weight
    } else if demand_weight > 0.0 {
        demand_weight
    } else {
        1.0
    };
    let mut q = vec![0.0; n_base];
    q[2 * h..2 * h + 2 * k].fill(storage_weight / o);
    // Weighted: scenario j's two epigraph variables cost K·p_j times as much (Σ = K as before).
    if let Some(p) = problem.scenario_probabilities() {
        for (j, p_j) in p.iter().enumerate() {
            let weight = storage_weight / o * (k as f64 * p_j);
            q[2 * h + j] = weight;
            q[2 * h + k + j] = weight;
        }
    }
    q[2 * h + 2 * k] = k as f64 * demand_weight / o;
    if let Some(level) = level {
        q.extend(std::iter::repeat_n(level.weight, level.variables()));
    }
    (b, q)
}

fn quadratic_data(problem: &ScenarioProblem, units: Units, level: Option<&LevelData>) -> Data {
    let h = problem.horizon();
    let k = problem.scenario_count();
    let g = units.step_storage(problem.config.dt_s);
    let n_base = 2 * h;
    let m_base = 3 * h;
    let n = n_base + level.map_or(0, LevelData::variables);
    let m = m_base + level.map_or(0, LevelData::constraint_rows);
    let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    push_common_rows(h, &mut rows, &mut cols, &mut vals);
    let mut cones = vec![
        SupportedConeT::ZeroConeT(h),
        SupportedConeT::NonnegativeConeT(2 * h),
    ];
    if let Some(level) = level {
        level.push_structure(
            h,
            g,
            m_base,
            n_base,
            (&mut rows, &mut cols, &mut vals),
            &mut cones,
        );
    }
    let mut b = Vec::with_capacity(m);
    common_b(problem, units, &mut b);
    if let Some(level) = level {
        level.push_b(&mut b);
    }

    // ā_t, the mean open-loop storage.
    let a_open = open_loop_storage(problem, units);
    let mut a_mean = vec![0.0; h];
    if let Some(p) = problem.scenario_probabilities() {
        // The weighted mean Σ_j p_j a^j.
        for j in 0..k {
            for t in 0..h {
                a_mean[t] += p[j] * a_open[j * h + t];
            }
        }
    } else {
        for j in 0..k {
            for t in 0..h {
                a_mean[t] += a_open[j * h + t];
            }
        }
        a_mean.iter_mut().for_each(|a| *a /= k as f64);
    }

    let storage_weight = problem.config.c * units.storage_m3 * units.storage_m3;
    let demand_weight = problem.config.lambda * units.flow_m3s * units.flow_m3s;
    let o = storage_weight.max(demand_weight);
    let o = if o > 0.0 { o } else { 1.0 };
    let (ws, wd) = (storage_weight / o, demand_weight / o);
    let s_sum = (problem.config.storage_max_m3 + problem.config.storage_min_m3) / units.storage_m3;
    let mut q = vec![0.0; n];
    let mut diag = vec![0.0; n];
    for t in 0..h {
        diag[t] = 2.0 * wd;
        q[t] = -2.0 * wd * problem.demand_m3s[t] / units.flow_m3s;
        diag[h + t] = 4.0 * ws * g * g;
        q[h + t] = 2.0 * ws * g * (s_sum - 2.0 * a_mean[t]);
    }
    if let Some(level) = level {
        // The penalty per unit of excess; P stays zero on the excesses.
        q[n_base..].fill(level.weight);
    }
    // Diagonal P with every entry stored (zeros included) so its pattern never changes.
    let p = CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), diag);
    Data {
        p,
        q,
        b,
        structure: Some((CscMatrix::new_from_triplets(m, n, rows, cols, vals), cones)),
    }
}
