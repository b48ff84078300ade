//! The dedicated primal–dual interior-point method on the scaled, structured problem.
//!
//! # Problem (scaled units, see [`super::scaling`])
//!
//! ```text
//! minimise   ½ uᵀPu + qᵀu + Σ_c a_c t_c
//! subject to (t_c, d_c + σ_c M_c u) ∈ Q^{H+1}     for every cone c,
//!            lo ≤ u ≤ hi,
//! ```
//! with `M_c = G = g·L` (`L` the lower-triangular matrix of ones, so `G u` is the scaled
//! cumulative release) for the scenario cones and `M_c = I` for the demand cone, `σ_c = ±1`.
//! In the conic form `min cᵀx + ½xᵀP̂x  s.t. Ax + s = b, s ∈ K` with `x = (u, t)`:
//! the box rows are `u + s_hi = hi`, `−u + s_lo = −lo`, and cone `c` is
//! `A_c x = −e₀ t_c − B_c u`, `b_c = (0, d_c)`, `B_c = σ_c [0; M_c]`.
//!
//! # Method
//!
//! Infeasible-start primal–dual path following with Nesterov–Todd scaling and Mehrotra's
//! predictor–corrector (the method of CVXOPT's `coneqp`, described in L. Vandenberghe, "The
//! CVXOPT linear and quadratic cone program solvers", 2010; written from the equations, not
//! from code). Both Newton systems of an iteration are
//!
//! ```text
//! [ P̂  Aᵀ  ] [dx]   [bx]
//! [ A  −WᵀW] [dz] = [bz]        then ds from  λ∘(W dz + W⁻ᵀ ds) = r_s.
//! ```
//!
//! # Elimination (the structure)
//!
//! With `Hc = (W_cᵀW_c)⁻¹`, `h = Hc e₀`, `h₀ = e₀ᵀh`, eliminating `dz_c` and then the scalar
//! `dt_c` of every cone gives one dense `H×H` system in `du`:
//!
//! ```text
//! (P + D_hi + D_lo + Σ_c B_cᵀ X_c B_c) du = bx_u + D_hi bz_hi − D_lo bz_lo − Σ_c B_cᵀ ρ_c,
//! X_c = Hc − h hᵀ/h₀,   ρ_c = X_c bz_c + h bx_{t,c}/h₀,   D = z/s (box),
//! dt_c = (bx_{t,c} − hᵀbz_c − hᵀB_c du)/h₀,   dz_c = Hc(−e₀ dt_c − B_c du − bz_c).
//! ```
//!
//! For the SOC scaling `W = β(2vvᵀ − J)` the trailing block of `X_c` is
//! `X̄_c = (1/β²)(I − κ v₁v₁ᵀ)` with `κ = 8(1 + a)/(1 + 8a(1 + a))`, `a = ‖v₁‖²` (the 2×2 Schur
//! complement of `(2ṽṽᵀ − J)²` on span{e₀, v₁} has determinant 1), so
//! `Σ_c B_cᵀX_cB_c = gLᵀ(Σ_{scenario c} X̄_c)L g + X̄_demand`: a sum of `2K` rank-one terms,
//! `O(K·H²)` per iteration, then one Cholesky factorisation of an `H×H` matrix.
//!
//! # Passes, shards and threads
//!
//! Everything stored per cone lives in a `Shard` (see its docs for what is stored and what
//! is rebuilt per row); the H-sized rest (u, the box, the reduced system) in `Global`. An
//! iteration is four passes over the cones, each a `Job` run on every shard
//! (`Solve::each`), with the H-sized steps between them: `Top` (step, residuals, scaling,
//! predictor right-hand side, Schur complement) → factor and solve → `Direction` (predictor)
//! → `Corrector` (its right-hand side) → solve → `Direction` (corrector). A refinement step
//! (rare: 60 in 480 solves at K = 380) adds an `Rhs` and a `Direction` pass, and the stopping
//! test, once the other criteria hold, a `Drift` pass. With two shards
//! the second runs on a helper thread for the duration of the solve; the shards' parts of
//! each reduction (`Partial`) are merged in a fixed order, so a run is deterministic for a
//! given thread count.
//!
//! # Files
//!
//! One concern per file; all of them are private to this module, whose public items are
//! [`ScaledProblem`], [`IpmOutput`], [`Workspace`] and [`Ipm`].
//!
//! | file | what |
//! |---|---|
//! | `mod.rs` (this file) | the driver: [`Ipm`] (set-up, one or two threads), the iteration and its stopping tests (`Solve::run_generic`), the H-sized state `Global` |
//! | `newton.rs` | one Newton system on the H-sized side: the H-sized parts of the top and corrector passes, the reduced matrix and its Cholesky factor, the reduced solve, the box part of a direction, iterative refinement |
//! | `start.rs` | the default initial point and a warm start's primal part |
//! | `level.rs` | the level rows (bounds on the cumulative release `G u`, hard or soft), an H-sized part like the box |
//! | `polish.rs` | the Newton polish of a converged plan on the smooth reduced problem |
//! | `shard.rs` | the per-cone storage (`Shard`), the jobs a pass runs (`Job`), the H-vectors it reads (`HVecs`) and its share of the reductions (`Partial`) |
//! | `passes.rs` | the four fused passes over a shard's tiles (standalone right-hand side, direction, top, corrector) |
//! | `kernels.rs` | the per-cone scalar formulas of the passes, branch-free so that a tile's lanes vectorise |
//! | `lanes.rs` | the tiled memory layout of the tails and its lane helpers, the batched `V Vᵀ`, the row-loop barrier |
//! | `parallel.rs` | the thread count, the split of the cones into shards, the helper thread and its mailbox |
//! | `isa.rs` | the run-time choice of AVX2 or AVX-512 and the `target_feature` entry points |
//! | `test_support.rs` | problems and accessors shared by the tests of the other files |
//!
//! # Inlining across the files
//!
//! The iteration is compiled once per instruction set (see `isa`): `Solve::run_generic` is
//! inlined into each `target_feature` entry point, and with it everything it reaches that is
//! `#[inline(always)]`: `Solve::each`, the Newton steps, `Shard::run`, the passes, the kernels
//! and the lane helpers. Those attributes, not the file a function is in, are what puts the hot
//! loops of the other files into the AVX2 and AVX-512 builds. What is not marked (the per-solve
//! set-up, the polish, the drift test, the `Partial` bookkeeping) is left to the compiler, which
//! keeps it out of line; the entry points make the same calls as when all of this was one file
//! (measured, docs/structured-solver.md).

mod cholesky;
mod isa;
mod kernels;
mod lanes;
mod level;
mod newton;
mod parallel;
mod passes;
mod polish;
mod shard;
mod start;
#[cfg(test)]
mod test_support;

use std::time::Instant;

use nalgebra::DMatrix;

use super::{StructuredSettings, StructuredStatus};
use isa::Isa;
use newton::{Direction, Factored};
use parallel::Mailbox;
use shard::{HVecs, Job, Partial, Shard, System};

/// The scaled, structured problem the IPM solves (see the module docs for the equations).
#[derive(Debug, Clone)]
pub struct ScaledProblem {
    /// Horizon H.
    pub h: usize,
    /// `g`: the factor of the cumulative-sum map, `G = g·L`.
    pub g: f64,
    /// Lower bounds on u (scaled).
    pub lo: Vec<f64>,
    /// Upper bounds on u (scaled).
    pub hi: Vec<f64>,
    /// Optional quadratic term P (H×H, symmetric PSD).
    pub p: Option<DMatrix<f64>>,
    /// Linear term q on u.
    pub q: Vec<f64>,
    /// Number of cones whose map is `G` (the scenario cones); they come first.
    pub n_g: usize,
    /// Number of cones whose map is `I` (the demand cone: 0 or 1); they come after.
    pub n_i: usize,
    /// Constant trailing parts `d_c` (n_cones × H, row-major).
    pub d: Vec<f64>,
    /// Signs σ_c.
    pub sigma: Vec<f64>,
    /// Cost weights a_c > 0 of the epigraph variables.
    pub weight: Vec<f64>,
    /// Rows on the cumulative release `G u` (the level constraints), if any.
    pub level: Option<LevelRows>,
}

/// Linear rows on the scaled cumulative release: row r is `sign_r·(G u)_{hour_r} ≤ bound_r`,
/// hard, or, with `penalty = Some(ρ)`, softened by an excess `e_r ≥ 0` of cost `ρ e_r`
/// (`level.rs` has the equations).
#[derive(Debug, Clone)]
pub struct LevelRows {
    /// The hour (0-based) each row bounds.
    pub hour: Vec<usize>,
    /// +1 for an upper bound on `G u` (the dry side), −1 for a lower bound (the flood side).
    pub sign: Vec<f64>,
    /// The right-hand sides.
    pub bound: Vec<f64>,
    /// ρ of the soft rows; `None` for hard rows.
    pub penalty: Option<f64>,
}

impl ScaledProblem {
    /// Number of second-order cones.
    pub fn n_cones(&self) -> usize {
        self.n_g + self.n_i
    }
}

/// What the IPM returns (scaled units).
#[derive(Debug, Clone)]
pub struct IpmOutput {
    /// Final status.
    pub status: StructuredStatus,
    /// u (scaled units), clamped to the box.
    pub u: Vec<f64>,
    /// Epigraph variables t_c.
    pub t: Vec<f64>,
    /// Iterations taken.
    pub iterations: u32,
    /// Primal cost at the last iterate (scaled).
    pub pcost: f64,
    /// Relative primal residual ‖r_z‖∞ / max(1, ‖b‖∞) at the last iterate.
    pub pres: f64,
    /// Relative dual residual ‖r_x‖∞ / max(1, ‖c‖∞) at the last iterate.
    pub dres: f64,
    /// Complementarity sᵀz at the last iterate.
    pub gap: f64,
}

/// Work arrays, sized once per (H, number of cones, shards) and reused: the cones in one or
/// two `Shard`s (one per thread, see [`StructuredSettings::threads`]) and the H-sized
/// rest of the iteration.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    g: Global,
    shards: Vec<Shard>,
}

/// One solver instance: a problem plus reusable work arrays.
pub struct Ipm<'a> {
    pb: &'a ScaledProblem,
    settings: &'a StructuredSettings,
    w: &'a mut Workspace,
    warm: Option<Vec<f64>>,
    /// Whether a second shard runs on a helper thread (`parallel::ThreadPlan::helper`).
    helper: bool,
    deadline: Option<Instant>,
}

impl<'a> Ipm<'a> {
    /// Wraps a problem and a workspace (resized here if needed), and copies the per-cone
    /// data into the shards' layout.
    pub fn new(
        pb: &'a ScaledProblem,
        settings: &'a StructuredSettings,
        w: &'a mut Workspace,
    ) -> Self {
        let (h, nc) = (pb.h, pb.n_cones());
        let plan = parallel::thread_plan(settings.threads, nc);
        let ranges = parallel::shard_ranges(plan.shards, nc);
        if w.g.h != h || w.g.nc != nc {
            w.g.resize(h, nc);
        }
        w.shards.resize_with(ranges.len(), Shard::default);
        for (sh, &(first, n)) in w.shards.iter_mut().zip(&ranges) {
            if sh.h != h
                || sh.nc != n
                || sh.first != first
                || sh.n_g != pb.n_g.saturating_sub(first).min(n)
            {
                sh.resize(pb, first, n);
            }
            sh.load(pb);
        }
        // ‖b‖∞ of the conic form (box bounds and d), constant over the iteration.
        w.g.bnorm = pb
            .hi
            .iter()
            .chain(&pb.lo)
            .fold(max_abs(&pb.d), |m, x| m.max(x.abs()));
        if let Some(rows) = &pb.level {
            w.g.lv.resize(rows);
            w.g.bnorm = w.g.bnorm.max(max_abs(&rows.bound));
        }
        Ipm {
            pb,
            settings,
            w,
            warm: None,
            helper: plan.helper,
            deadline: None,
        }
    }

    /// Stops the run with [`StructuredStatus::TimeLimit`] at `deadline` or after
    /// [`StructuredSettings::time_limit_s`], whichever comes first (see `Solve::out_of_time`
    /// for where it is checked).
    pub fn until(mut self, deadline: Option<Instant>) -> Self {
        self.deadline = deadline;
        self
    }

    /// Runs the interior-point iteration from the given primal start (see `warm_primal`).
    pub fn run_from(&mut self, u_start: &[f64]) -> IpmOutput {
        self.warm = Some(u_start.to_vec());
        self.run()
    }

    /// Runs the interior-point iteration, on one thread or, with two shards and a helper, on
    /// this thread and a helper thread that lives for the solve.
    pub fn run(&mut self) -> IpmOutput {
        let isa = Isa::detect();
        let (pb, settings, warm) = (self.pb, self.settings, self.warm.take());
        // The earlier of the caller's deadline and the settings' own time limit.
        let own = std::time::Duration::try_from_secs_f64(settings.time_limit_s)
            .ok()
            .and_then(|d| Instant::now().checked_add(d));
        let deadline = match (self.deadline, own) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let Workspace { g, shards } = &mut *self.w;
        let threaded = if shards.len() == 2 && self.helper {
            let (first, rest) = shards.split_at_mut(1);
            // `None` if no thread was to be had: both shards on this thread, below.
            parallel::with_helper(&mut rest[0], isa, |mb| {
                let mut solve = Solve {
                    pb,
                    settings,
                    g: &mut *g,
                    local: first,
                    helper: Some(mb),
                    isa,
                    top_failed: false,
                    deadline,
                };
                solve.run(warm.as_deref())
            })
        } else {
            None
        };
        let mut out = match threaded {
            Some(out) => out,
            None => {
                let mut solve = Solve {
                    pb,
                    settings,
                    g: &mut *g,
                    local: &mut shards[..],
                    helper: None,
                    isa,
                    top_failed: false,
                    deadline,
                };
                solve.run(warm.as_deref())
            }
        };
        out.t = shards.iter().flat_map(|s| s.t.iter().copied()).collect();
        out
    }
}

/// The running iteration: the problem, the H-sized state, the shard(s) this thread runs,
/// and the helper thread's mailbox if the other shard runs there.
struct Solve<'x> {
    pb: &'x ScaledProblem,
    settings: &'x StructuredSettings,
    g: &'x mut Global,
    local: &'x mut [Shard],
    helper: Option<&'x Mailbox>,
    isa: Isa,
    /// The last top pass did not finish on some shard (a caught panic).
    top_failed: bool,
    /// When the run must stop ([`Solve::out_of_time`]).
    deadline: Option<Instant>,
}

impl<'x> Solve<'x> {
    /// The level rows, while they take part in the Newton systems.
    #[inline(always)]
    fn level_rows(&self) -> Option<&'x LevelRows> {
        self.pb.level.as_ref().filter(|_| self.g.lv.on)
    }

    /// Whether the deadline has passed. Checked before every iteration and between the stages
    /// of one (after the top pass, after the factorisation, after the predictor), and inside
    /// the dense Cholesky factorisations of `H×H` matrices from `cholesky::CHECKED_FROM` rows
    /// on (`O(H³)`, the one stage whose length grows faster than a pass over the cones): the
    /// longest stretch without a check is one pass over the cones or one `O(H²)` loop.
    #[inline(always)]
    fn out_of_time(&self) -> bool {
        self.deadline.is_some_and(|d| Instant::now() > d)
    }
}

impl Solve<'_> {
    /// Runs a job on every shard (the helper's in parallel) and merges their parts.
    #[inline(always)]
    fn each(&mut self, job: Job) -> Partial {
        if let Some(mb) = self.helper {
            mb.post(job, &self.g.hv);
        }
        let mut out: Option<Partial> = None;
        for sh in self.local.iter_mut() {
            let part = sh.run(&self.g.hv, job);
            out = Some(match out {
                None => part,
                Some(o) => o.merge(part),
            });
        }
        let mut out = out.unwrap_or_else(|| Partial::new(self.pb.h));
        if let Some(mb) = self.helper {
            out = out.merge(mb.wait());
        }
        out
    }

    /// The iteration itself (see [`Ipm::run`]). The step is applied at the top of the next
    /// iteration: the u and box parts in [`Self::top`], the cones' in the same pass that
    /// evaluates the residuals and the scaling there ([`Shard::top`]).
    #[inline(always)]
    fn run_generic(&mut self, warm: Option<&[f64]>) -> IpmOutput {
        let h = self.pb.h;
        let st = self.settings;
        let level_degree = if self.pb.level.is_some() {
            self.g.lv.degree()
        } else {
            0
        };
        let deg = (2 * h + self.pb.n_cones() + level_degree) as f64;
        let fail = |status, it, this: &Self| IpmOutput {
            status,
            u: this.g.hv.u.clone(),
            t: Vec::new(),
            iterations: it,
            pcost: f64::NAN,
            pres: f64::NAN,
            dres: f64::NAN,
            gap: f64::NAN,
        };
        if !self.initial_point() {
            // Its factorisation may have stopped at the deadline.
            let status = if self.out_of_time() {
                StructuredStatus::TimeLimit
            } else {
                StructuredStatus::NumericalError
            };
            return fail(status, 0, self);
        }
        if let Some(u_start) = warm {
            if u_start.len() == h
                && u_start.iter().all(|x| x.is_finite())
                && !self.warm_primal(u_start)
            {
                return fail(StructuredStatus::NumericalError, 0, self);
            }
        }
        let mut cnorm = self
            .pb
            .weight
            .iter()
            .chain(&self.pb.q)
            .fold(1.0f64, |a, x| a.max(x.abs()));
        if self.pb.level.is_some() {
            cnorm = cnorm.max(self.g.lv.cost_norm());
        }
        let mut small_steps = 0u32;
        let mut iter = 0u32;
        let (mut alpha, mut step) = (0.0, false);
        loop {
            let (mut pres, dres, pcost, gap, interior) = self.top(alpha, step);
            if self.top_failed {
                // A shard's pass did not finish: its residuals are missing.
                return fail(StructuredStatus::NumericalError, iter, self);
            }
            if !(pres.is_finite() && dres.is_finite() && pcost.is_finite() && gap.is_finite()) {
                return fail(StructuredStatus::NumericalError, iter, self);
            }
            let relgap = gap / pcost.abs().max(1.0);
            let mut converged = pres <= st.tol_feas
                && dres <= st.tol_feas
                && (gap <= st.tol_gap_abs || relgap <= st.tol_gap_rel);
            if converged {
                pres = pres.max(self.drift());
                converged = pres <= st.tol_feas;
            }
            if converged {
                let u_ipm = self.g.hv.u.clone();
                // The polish holds the box's active bounds only: with a level row active it
                // would leave the row, so the interior-point answer stands.
                let level_active = self.pb.level.is_some() && self.g.lv.any_active();
                // Out of time, the interior-point answer stands unpolished.
                let mut u = if st.polish && !level_active && !self.out_of_time() {
                    self.polish(&u_ipm)
                } else {
                    u_ipm
                };
                for i in 0..h {
                    u[i] = u[i].clamp(self.pb.lo[i], self.pb.hi[i]);
                }
                return IpmOutput {
                    status: StructuredStatus::Converged,
                    u,
                    t: Vec::new(),
                    iterations: iter,
                    pcost,
                    pres,
                    dres,
                    gap,
                };
            }
            if iter >= st.max_iter {
                let mut out = fail(StructuredStatus::MaxIterations, iter, self);
                out.pcost = pcost;
                out.pres = pres;
                out.dres = dres;
                out.gap = gap;
                return out;
            }
            if self.out_of_time() {
                let mut out = fail(StructuredStatus::TimeLimit, iter, self);
                out.pcost = pcost;
                return out;
            }
            iter += 1;
            if !interior {
                return fail(StructuredStatus::NumericalError, iter, self);
            }
            let red = match self.factor() {
                Factored::Done(red) => red,
                Factored::Failed => return fail(StructuredStatus::NumericalError, iter, self),
                Factored::OutOfTime => return fail(StructuredStatus::TimeLimit, iter, self),
            };
            if self.out_of_time() {
                return fail(StructuredStatus::TimeLimit, iter, self);
            }
            let mu = gap / deg;

            // ---- Predictor (affine) step: r_s = −λ∘λ, so ξ = −λ and Wξ = −s (its right-hand
            // side was formed by the top pass).
            let Some(alpha_aff) = self.newton(&red, System::Predictor, cnorm) else {
                return fail(StructuredStatus::NumericalError, iter, self);
            };
            let sigma = (1.0 - alpha_aff.min(1.0)).max(0.0).powi(3);
            if self.out_of_time() {
                return fail(StructuredStatus::TimeLimit, iter, self);
            }

            // ---- Corrector: r_s = −λ∘λ − (W⁻¹ds_a)∘(W dz_a) + σμe.
            if !self.corrector_rhs(sigma * mu) {
                return fail(StructuredStatus::NumericalError, iter, self);
            }
            let Some(alpha_max) = self.newton(&red, System::Corrector, cnorm) else {
                return fail(StructuredStatus::NumericalError, iter, self);
            };
            alpha = (st.step_fraction * alpha_max).min(1.0);
            if !(alpha.is_finite() && alpha >= 0.0) {
                return fail(StructuredStatus::NumericalError, iter, self);
            }
            if alpha < st.min_step {
                small_steps += 1;
                if small_steps >= 3 {
                    return fail(StructuredStatus::Stalled, iter, self);
                }
            } else {
                small_steps = 0;
            }
            step = true;
        }
    }
}

/// The H-sized part of the iteration (u, the box, the reduced system's right-hand sides).
#[derive(Debug, Clone, Default)]
struct Global {
    h: usize,
    nc: usize,
    bnorm: f64,
    hv: HVecs,
    s_box: Vec<f64>,
    z_box: Vec<f64>,
    lam_box: Vec<f64>,
    r_u: Vec<f64>,
    r_box: Vec<f64>,
    rx_u: Vec<f64>,
    bz_box: Vec<f64>,
    ru_ref: Vec<f64>,
    acc: Vec<f64>,
    acc_i: Vec<f64>,
    aff: Direction,
    cor: Direction,
    // the last top pass's Schur parts: Σ 1/β², lane sums of V Vᵀ, identity-map cones
    diag_sum: f64,
    schur: Vec<f64>,
    id_cones: Vec<(f64, f64, Vec<f64>)>,
    // polish: rank-one columns (nc × H) and the identity-map cones' weights
    vs: Vec<f64>,
    polish_dw: Vec<f64>,
    // the level rows (sized by `Ipm::new` when the problem has them)
    lv: level::LevelState,
}

impl Global {
    fn resize(&mut self, h: usize, nc: usize) {
        self.h = h;
        self.nc = nc;
        reset_all(
            [
                &mut self.s_box,
                &mut self.z_box,
                &mut self.lam_box,
                &mut self.r_box,
                &mut self.bz_box,
                &mut self.aff.dz_box,
                &mut self.aff.ds_box,
                &mut self.cor.dz_box,
                &mut self.cor.ds_box,
            ],
            2 * h,
            0.0,
        );
        reset_all(
            [
                &mut self.r_u,
                &mut self.rx_u,
                &mut self.ru_ref,
                &mut self.acc,
                &mut self.acc_i,
                &mut self.hv.u,
                &mut self.hv.gu,
                &mut self.hv.aff_du,
                &mut self.hv.aff_m,
                &mut self.hv.cor_du,
                &mut self.hv.cor_m,
                &mut self.hv.dud,
                &mut self.hv.md,
            ],
            h,
            0.0,
        );
        self.vs.clear();
        self.vs.resize(nc * h, 0.0);
        self.polish_dw.clear();
        self.polish_dw.resize(nc, 0.0);
    }

    /// Moves a pass's row sums into `acc` (scenario cones, after `gLᵀ`) and `acc_i`.
    fn take_row_sums(&mut self, g: f64, acc_g: &[f64], acc_i: &[f64]) {
        self.acc.copy_from_slice(acc_g);
        gt_apply_in_place(g, &mut self.acc);
        self.acc_i.copy_from_slice(acc_i);
    }
}

/// Clears each vector and fills it with `n` copies of `x` (work arrays sized per problem).
fn reset_all<'v, T: Clone + 'v>(vs: impl IntoIterator<Item = &'v mut Vec<T>>, n: usize, x: T) {
    for v in vs {
        v.clear();
        v.resize(n, x.clone());
    }
}

/// `out = g·L x` (scaled cumulative sum).
#[inline]
fn g_apply(g: f64, x: &[f64], out: &mut [f64]) {
    let mut acc = 0.0;
    for (o, xi) in out.iter_mut().zip(x) {
        acc += xi;
        *o = g * acc;
    }
}

/// `x ← g·Lᵀ x` (scaled reverse cumulative sum), in place.
#[inline]
fn gt_apply_in_place(g: f64, x: &mut [f64]) {
    let mut acc = 0.0;
    for xi in x.iter_mut().rev() {
        acc += *xi;
        *xi = g * acc;
    }
}

/// `max |x_j|` (four partial maxima, so the loop vectorises).
fn max_abs(x: &[f64]) -> f64 {
    let mut m = [0.0f64; 4];
    let mut ch = x.chunks_exact(4);
    for c in &mut ch {
        for j in 0..4 {
            m[j] = m[j].max(c[j].abs());
        }
    }
    let tail = ch.remainder().iter().fold(0.0f64, |a, x| a.max(x.abs()));
    m[0].max(m[1]).max(m[2]).max(m[3]).max(tail)
}

#[cfg(test)]
mod tests {
    use super::test_support::tiny_problem;
    use super::*;

    /// A solve on a reused workspace does not depend on what the last solve left in the
    /// tails: non-finite `s₁, z₁` (as a failed solve may leave them) change nothing.
    #[test]
    fn stale_tails_do_not_leak_into_the_next_solve() {
        let pb = tiny_problem(true, 11);
        let st = StructuredSettings::default();
        let mut w = Workspace::default();
        let first = Ipm::new(&pb, &st, &mut w).run();
        assert_eq!(first.status, StructuredStatus::Converged);
        for sh in &mut w.shards {
            sh.s1.fill(f64::NAN);
            sh.z1.fill(f64::INFINITY);
        }
        let again = Ipm::new(&pb, &st, &mut w).run();
        assert_eq!(again.status, StructuredStatus::Converged);
        assert_eq!(first.u, again.u);
        assert_eq!(first.iterations, again.iterations);
    }
}
