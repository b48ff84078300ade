//! A structure-exploiting interior-point solver for the scenario SOCP (issue 6).
//!
//! # The problem
//!
//! The paper's problem "MPC" (§3.2): `u ∈ R^H`, `u_min ≤ u ≤ u_max`, and for K inflow
//! scenarios `s^k = s₀·1 + Δt·L(q^k − u)` (`L` lower-triangular ones), minimise
//! `(1/K)Σ_k c(‖s_max − s^k‖ + ‖s^k − s_min‖) + λ‖u − w‖`. In epigraph form it has
//! `2K + 1` second-order cones of dimension `H + 1`; the map from u to every scenario cone is
//! the same `G = Δt·L` (scenario data enter only the constants). [`scaling`] gives the scaled
//! units and weights, [`ipm`] the method and the elimination, [`soc`] the cone kernels.
//!
//! # Route chosen: a compact dedicated IPM (not a custom `KKTSystem` inside Clarabel)
//!
//! Both routes of the issue were evaluated against the source of `clarabel` 0.11.1:
//!
//! - **Custom `KKTSystem` in `solver::core`.** `Solver`'s fields are public and `KKTSystem` is
//!   a public trait, so a solver type with a different KKT system can be assembled. But the
//!   KKT system receives the cones as a `CompositeCone`, whose list of cones is private and
//!   whose index ranges are `pub(crate)` (`solver/core/cones/compositecone.rs`); the NT
//!   scaling of an SOC (its `w`, `η`) is reachable only through `Cone::get_Hs`, a dense
//!   packed `WᵀW` block per cone. Eliminating the scenario cones from that means forming and
//!   inverting `2K` dense `(H+1)²` blocks per iteration (`O(K·H³)`), instead of using the
//!   rank-one structure of `W⁻²`. The KKT system must also reproduce the default
//!   implementation's homogeneous-embedding logic (the constant solve for `(x₁, z₁)` and the
//!   `τ, κ` combination in `implementations/default/kktsystem.rs`) and undo Ruiz
//!   equilibration, which rescales rows per cone and columns per variable, while Clarabel
//!   still allocates and updates the full `m ≈ 25·2K` row vectors. The trait set is
//!   documented as internal ("in nearly all cases there is no need for a user to implement
//!   these traits") and may change between releases.
//! - **Dedicated IPM (chosen).** An infeasible-start primal–dual method with NT scaling and
//!   Mehrotra predictor–corrector, in about 700 lines, that works directly on the structure:
//!   no matrix A is ever formed, `W`, `W⁻¹`, `W⁻²` of each cone cost `O(H)`, every scenario
//!   block and its epigraph variable are eliminated in closed form, and an iteration forms
//!   one dense `H×H` Schur complement from `2K` rank-one terms (`O(K·H²)`, a SYRK) and factors
//!   it with nalgebra's Cholesky. The problem is always primally and dually strictly feasible
//!   (t is free, the dual `z_c = a_c(1, 0)` is interior), so the homogeneous embedding's
//!   infeasibility detection is not needed; a non-converging run is reported as such
//!   ([`StructuredStatus`]) and the caller falls back to Clarabel.
//!
//! The quadratic cost is a box QP in u alone (all scenarios share `G`), solved by the same
//! IPM with no cone (see [`scaling`]).
//!
//! # Accuracy: refinement and polish
//!
//! Near the optimum `W` becomes ill-conditioned and the algebraically equivalent forms of
//! the Newton equations differ numerically. Measured: recovering `ds = W(ξ − W dz)` blew the
//! primal residual up from 1e-7 to 1e1 within three iterations; the code therefore takes
//! `ds` from the primal row (exact), refines the dual row iteratively (exact to the
//! tolerance), and leaves rounding in the linearised complementarity, which the centring
//! absorbs. The gap then reaches about 1e-10 relative. On flood and dry starts the objective
//! is so flat (curvature down to ~1e-6 per (m³/s)² in SI) that a 1e-9 gap leaves u only to
//! ~1e-3 m³/s (Clarabel's own u moves by 3e-3 m³/s between tolerance 1e-8 and 1e-10). A
//! Newton polish on the smooth reduced problem with the IPM's active bounds held fixed
//! (`ipm::Solve::polish`, kept only if the KKT residual drops) brings the independent
//! certificate of [`crate::mpc::check_optimality`] to 0–1e-11.
//!
//! # Verification (tests/structured_agreement.rs, tests/structured_props.rs)
//!
//! Against Clarabel (cumul formulation) with tolerances tightened to 1e-12, on random and
//! real (Lake Como record) instances with K = 1, 10, 380, 9500, u at its upper and lower
//! bounds, u = w, flood and dry starts, identical and zero-spread scenarios, the quadratic
//! cost, and 24 random property cases: objective within 1e-7 relative (measured ≤ 5e-11),
//! u within 1e-4 m³/s (measured ≤ 1.7e-5), with one documented exception: on the dry start
//! Clarabel at 1e-12 ends `AlmostSolved` and differs by 9.4e-4 m³/s, and the independent
//! certificate shows Clarabel's plan is the inaccurate one (certified gap 6.4e-10 against
//! 0 for the structured plan, lower objective). The test accepts a u difference only with
//! such a certificate. A capped run reports `MaxIterations` and
//! [`StructuredWithFallback`] then answers with Clarabel.
//!
//! # Warm start
//!
//! Measured over a 24-step sequence (K = 380, storage following the plan, new scenarios
//! each step): cold 13.1 iterations / 38 ms per step; from the previous plan shifted by one
//! step 7.3 iterations / 22 ms; from the exact solution of the same problem 8.7 iterations
//! (the dual start stays the default one). [`StructuredBackend`] therefore warm-starts from
//! the shifted previous plan (field `warm_start`, on by default), and retries cold if a warm
//! run does not converge. Clarabel 0.11 has no warm start (clarabel-notes.md §1).
//!
//! # Performance
//!
//! Per iteration: `O(K·H)` cone kernels plus one `H×H` Schur complement (`O(K·H²)`) and a
//! Cholesky factorisation. `cargo bench --bench structured` (criterion, both backends
//! through [`crate::mpc::ReleaseSolver`], Lake Como instances with s₀ = 1e8 m³, H = 24,
//! structured cold, Clarabel re-solving with `update_b`) measured, medians, same run, on the
//! shared 2-core machine at load average ≈ 9 (Clarabel's K = 9500 took 23 s here against
//! 5.4 s in clarabel-notes §2a, so absolute times are inflated):
//!
//! | K | structured | iterations | Clarabel | iterations | ratio |
//! |---|---|---|---|---|---|
//! | 1 | 0.30 ms | 12 | 0.65 ms | 8 | 2.2× |
//! | 10 | 0.75 ms | 13 | 7.2 ms | 9 | 9.6× |
//! | 380 | 37.8 ms | 12 | 288 ms | 12 | 7.6× |
//! | 9500 | 1.57 s | 16 | 23.2 s | 12 | 14.7× |
//!
//! A second pass (commit e0cbad3) stored the cone vectors as a head array plus a tail matrix
//! and fused the per-cone work into three or four passes per phase: callgrind counts fell
//! 38 % at K = 380 (245M → 153M instructions for two solves).
//!
//! A third pass (December 2026, commits up to b56a201): the iteration compiled a second time
//! with AVX2 + FMA and chosen at run time; tiles of 8 cones whose `H` rows are stored back to
//! back; `ds`, `r` tails implicit. Callgrind, four solves at K = 380: 270M → 151M
//! instructions; criterion 9.47 ms at K = 380 (22.7× Clarabel), 532 ms at K = 9500 (18×).
//!
//! A fourth pass (December 2026, the docs of [`ipm`] and of its `Shard`):
//! - **What the compiler made of the tiles.** The generated code showed LLVM's loop
//!   vectoriser widening the loop over a tile's *rows* with gathers of stride 8
//!   (`vgatherqpd`), not the 8 lanes of a row; an empty `asm!` in each row loop
//!   (`row_loop_barrier`) leaves that loop scalar and the lanes to the SLP vectoriser (one
//!   AVX-512 register per row). K = 9500 went from 545 to 361 ms with that alone.
//! - **Four fused passes.** Only `s₁, z₁` and the corrector's `bz₁, dz₁` tails are stored;
//!   `v₁`, `λ₁` and the affine `dz₁` are rebuilt per row from per-cone scalars, so an
//!   iteration reads the tails in four passes (top, predictor direction, corrector right-hand
//!   side, corrector direction) instead of about fifty over nine arrays. The Schur
//!   complement's `V Vᵀ` is accumulated lane-wise in the top pass while its tile is in L1 (no
//!   copy of V, no GEMM; batched in the fifth pass); per-tile scalars are computed in local
//!   arrays so they vectorise.
//! - **AVX-512** build chosen at run time before AVX2 (that VM's Xeon has AVX-512 F/VL/DQ).
//! - **Two threads** ([`StructuredSettings::threads`], automatic from 512 cones on two or more
//!   CPUs, `LARIO_THREADS` overrides): the cones split into two shards and every pass runs on
//!   both, the second on a helper thread that lives for the solve, hand-offs by spinning on a
//!   mailbox (ten to a few thousand µs per pass, so parking would cost more than it saves).
//!   Left to the scheduler, the helper started on the caller's busy CPU and the two took
//!   turns (K = 380: median 18 ms against 8.6 ms on one thread); it is now kept off the
//!   caller's CPU. The Monte Carlo tasks set `LARIO_THREADS=1`, as they run one closed loop
//!   per core already.
//!
//! Callgrind (AVX2 path; valgrind has no AVX-512), four solves at K = 380, one thread: 151M →
//! 113M instructions. Criterion on that session's VM (a Xeon with AVX-512, other tenants: the
//! same code measured 6.2 to 9 ms at K = 380 on one thread within the hour), same run: K = 380
//! 5.90 ms on two threads, 8.85 ms on one, Clarabel 252 ms (42.6×, 28.4×); K = 9500 224 and
//! 346 ms, Clarabel 8.86 s (39.5×, 25.6×). At K = 9500 the second thread gained 1.5×: the
//! passes stream about 50 MB of tails per iteration and the cores share the memory bandwidth.
//!
//! A fifth pass (16 December 2026, commit b973233): the top pass's `V Vᵀ` is summed over
//! batches of 8 full tiles (`vvt_batch`), the lane sums of each block of four entries in
//! registers for the whole batch. Tile by tile, every entry was loaded and stored once per
//! tile (two stores per two multiply-adds), and that store-bound sweep was the largest single
//! cost of a K = 380 solve (15 % in `perf`; after it, `vvt_batch` is 10 %, 8.5 % on its
//! inner line). Profile mode, old and new binaries in turn: K = 380 one thread 3.02 → 2.83 ms;
//! K = 9500 one thread 121 → 103 ms, two threads 52 → 48 ms.
//!
//! Measured on the machine of 16 December 2026: a 2-core AMD EPYC VM with AVX2 and FMA (no
//! AVX-512, so the AVX2 build runs), L2 512 KiB per core, idle apart from the bench
//! (load ≈ 1). It runs Clarabel about three times faster than the earlier VM (84–96 ms in four
//! runs, against 252 ms, at K = 380). `cargo bench --bench structured`, both backends through
//! [`crate::mpc::ReleaseSolver`], medians of the recorded samples, same run; then the medians
//! of the interleaved rounds' ratios (each round: one Clarabel solve against the median of five
//! of each structured variant, back to back, so that a burst of load hits all three):
//!
//! | K | structured, auto threads | 1 thread | iterations | Clarabel | ratio | ratio, 1 thread | interleaved ratio | interleaved, 1 thread |
//! |---|---|---|---|---|---|---|---|---|
//! | 1 | 0.25 ms | 0.39 ms | 12 | 0.63 ms | 2.5× | 1.6× | 1.7× | 1.7× |
//! | 10 | 0.57 ms | 0.38 ms | 13 | 2.08 ms | 3.6× | 5.5× | 5.5× | 5.4× |
//! | 380 | 2.04 ms | 3.41 ms | 12 | 94.4 ms | 46.2× | 27.7× | 44.2× | 28.4× |
//! | 9500 | 63.6 ms | 113 ms | 16 | 4.01 s | 63.1× | 35.4× | 49.1× | 37.0× |
//!
//! (K = 1 and 10 run the same one-thread code in both columns: the automatic setting uses one
//! thread below 512 cones, so their differences are the machine's noise between criterion's
//! windows; the interleaved ratios agree.) Against the targets, with the default
//! threads: K = 380 2.0 ms ≤ 5 ms, 44× Clarabel and about 20 000× the paper's ~40 s; K = 9500
//! 64 ms ≤ 150 ms, 49–63× Clarabel and about 14 000× the paper's ~900 s. On one thread the
//! absolute targets hold as well (3.4 and 113 ms), and so does ≥ 30× Clarabel at K = 9500
//! (37×), but not at K = 380 (28×); against the paper that is 11 700× and 7 900× (profile
//! mode's 103 ms at K = 9500 would be 8 700×). Criterion runs of the same
//! commit within the hour gave K = 380 at 2.12 and 3.23 ms on two threads (39× and 30×) and
//! 2.84 and 3.80 ms on one (29× and 25×): read the interleaved ratios. What is left for one
//! thread: the passes are now mostly arithmetic on rows rebuilt from `s₁, z₁` (direction 15 %,
//! top 12 %, corrector 9 %, `V Vᵀ` 10 %, step lengths with four square roots and five
//! divisions per cone 7 %, per solve set-up and certification about 6 %).
//!
//! In the closed loop (`scripts/bench_closed_loop.py --solvers structured,clarabel`: 2160 h,
//! K = 380, hourly refits, warm start from the shifted previous plan, no fallback step), on the
//! same machine: before the fifth pass 6.8 s wall and a median solve of 2.4 ms, against 181 s
//! and 81.5 ms with Clarabel in the same run (26.8× wall); after it 7.3 s and 2.5 ms, and
//! 10.7 s and 4.0 ms with `LARIO_THREADS=1` (the target: ≤ 60 s). The earlier VM: 22.1 s and
//! 7.3 ms (26.6 s and 9.3 ms on one thread; the third pass: 44 s and 15 ms).
//!
//! # Use
//!
//! [`StructuredSolver::solve`] takes a [`SiData`] view of the problem in SI units and returns
//! a [`StructuredSolution`]; anything but [`StructuredStatus::Converged`] carries no plan to
//! use. The Clarabel fallback composition lives with the issue-3 interface.

pub mod backend;
pub mod ipm;
pub mod scaling;
pub mod soc;

use std::time::Instant;

pub use backend::{structured_settings, StructuredBackend, StructuredWithFallback};
pub use scaling::{FLOW_UNIT_M3S, STORAGE_UNIT_M3};

use crate::mpc::{objective_unchecked, ScenarioProblem};

/// Settings of the structured IPM. Tolerances refer to the scaled problem (storage 1e6 m³,
/// flow 100 m³/s, scenario epigraph cost 1).
#[derive(Debug, Clone, PartialEq)]
pub struct StructuredSettings {
    /// Iteration cap; reaching it reports [`StructuredStatus::MaxIterations`]. Default 60.
    pub max_iter: u32,
    /// Relative primal and dual residual tolerance (∞-norms). Default 1e-9.
    pub tol_feas: f64,
    /// Absolute complementarity tolerance `sᵀz ≤ tol`. Default 1e-9.
    pub tol_gap_abs: f64,
    /// Relative complementarity tolerance `sᵀz / max(1, |pcost|) ≤ tol`. Default 1e-9.
    pub tol_gap_rel: f64,
    /// Fraction of the step to the cone boundary. Default 0.99.
    pub step_fraction: f64,
    /// Steps shorter than this for three iterations in a row report
    /// [`StructuredStatus::Stalled`]. Default 1e-8.
    pub min_step: f64,
    /// Iterative-refinement steps on the dual row of each Newton solve. Default 3.
    pub refine_steps: u32,
    /// Newton polish of the converged plan on the smooth reduced problem (see
    /// `ipm::Solve::polish`). Default true.
    pub polish: bool,
    /// Wall-time limit per solve \[s\]; exceeding it reports [`StructuredStatus::TimeLimit`].
    /// Default +∞.
    pub time_limit_s: f64,
    /// Threads for the passes over the cones: 1, or 2 (the cones split in two shards, the
    /// second run by a helper thread that lives for the solve; larger values mean 2). Default
    /// 0, automatic: the environment variable `LARIO_THREADS` if set (a positive integer),
    /// else 2 if the machine has two or more CPUs and the problem at least 512 cones
    /// (K ≥ 256), else 1. Campaigns that already run one solve per core should use 1 (the
    /// Monte Carlo tasks set `LARIO_THREADS=1`).
    pub threads: usize,
}

impl Default for StructuredSettings {
    fn default() -> Self {
        StructuredSettings {
            max_iter: 60,
            tol_feas: 1e-9,
            tol_gap_abs: 1e-9,
            tol_gap_rel: 1e-9,
            step_fraction: 0.99,
            min_step: 1e-8,
            refine_steps: 3,
            polish: true,
            time_limit_s: f64::INFINITY,
            threads: 0,
        }
    }
}

/// Outcome of a structured solve. Only `Converged` carries a usable plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StructuredStatus {
    /// The stopping criteria were met.
    Converged,
    /// The iteration cap was reached first.
    MaxIterations,
    /// Steps became too short to make progress.
    Stalled,
    /// The wall-time limit was reached first.
    TimeLimit,
    /// A factorisation failed, an iterate left the cone, or a value became non-finite.
    NumericalError,
    /// The input cannot be handled by this solver (the message says why).
    Unsupported(&'static str),
}

/// Result of a structured solve, in SI units.
#[derive(Debug, Clone)]
pub struct StructuredSolution {
    /// Status; the plan is meaningful only for `Converged`.
    pub status: StructuredStatus,
    /// Release plan u [m³/s] (empty unless converged).
    pub release_plan_m3s: Vec<f64>,
    /// Objective recomputed in SI units from the plan (NaN unless converged).
    pub objective: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Wall time of the solve \[s\].
    pub solve_time_s: f64,
    /// Final relative primal residual (scaled problem).
    pub primal_residual: f64,
    /// Final relative dual residual (scaled problem).
    pub dual_residual: f64,
    /// Final complementarity sᵀz (scaled problem).
    pub gap: f64,
}

/// The structured solver: settings plus work arrays reused across solves of the same size.
#[derive(Debug, Clone, Default)]
pub struct StructuredSolver {
    /// Settings used by every solve.
    pub settings: StructuredSettings,
    work: ipm::Workspace,
}

impl StructuredSolver {
    /// A solver with the given settings.
    pub fn new(settings: StructuredSettings) -> Self {
        StructuredSolver {
            settings,
            work: ipm::Workspace::default(),
        }
    }

    /// Solves one problem given in SI units (valid: [`ScenarioProblem::validate`]). Never
    /// panics; any failure is in the status.
    pub fn solve(&mut self, problem: &ScenarioProblem) -> StructuredSolution {
        self.solve_impl(problem, None)
    }

    /// [`Self::solve`] warm-started from a plan `u_start_m3s` (the previous step's plan
    /// shifted by one, as [`StructuredBackend`] passes it): the primal start is built around
    /// it, the dual start is the default.
    pub fn solve_from(
        &mut self,
        problem: &ScenarioProblem,
        u_start_m3s: &[f64],
    ) -> StructuredSolution {
        self.solve_impl(problem, Some(u_start_m3s))
    }

    fn solve_impl(
        &mut self,
        problem: &ScenarioProblem,
        u_start_m3s: Option<&[f64]>,
    ) -> StructuredSolution {
        let start = Instant::now();
        let mut out = StructuredSolution {
            status: StructuredStatus::NumericalError,
            release_plan_m3s: Vec::new(),
            objective: f64::NAN,
            iterations: 0,
            solve_time_s: 0.0,
            primal_residual: f64::NAN,
            dual_residual: f64::NAN,
            gap: f64::NAN,
        };
        let pb = match scaling::build(problem) {
            Ok(pb) => pb,
            Err(why) => {
                out.status = StructuredStatus::Unsupported(why);
                out.solve_time_s = start.elapsed().as_secs_f64();
                return out;
            }
        };
        let (lo, hi) = (
            problem.config.release_min_m3s,
            problem.config.release_max_m3s,
        );
        if lo == hi {
            // The box is a single point: that point is the only feasible plan.
            let u = vec![lo; problem.horizon()];
            out.objective = objective_unchecked(problem, &u);
            out.release_plan_m3s = u;
            out.status = StructuredStatus::Converged;
            out.primal_residual = 0.0;
            out.dual_residual = 0.0;
            out.gap = 0.0;
            out.solve_time_s = start.elapsed().as_secs_f64();
            return out;
        }
        let mut ipm = ipm::Ipm::new(&pb, &self.settings, &mut self.work);
        let res = match u_start_m3s {
            Some(u0) => {
                let scaled: Vec<f64> = u0.iter().map(|x| x / FLOW_UNIT_M3S).collect();
                ipm.run_from(&scaled)
            }
            None => ipm.run(),
        };
        out.status = res.status;
        out.iterations = res.iterations;
        out.primal_residual = res.pres;
        out.dual_residual = res.dres;
        out.gap = res.gap;
        if res.status == StructuredStatus::Converged {
            let u: Vec<f64> = res
                .u
                .iter()
                .map(|x| (x * FLOW_UNIT_M3S).clamp(lo, hi))
                .collect();
            let obj = objective_unchecked(problem, &u);
            if u.iter().all(|x| x.is_finite()) && obj.is_finite() {
                out.objective = obj;
                out.release_plan_m3s = u;
            } else {
                out.status = StructuredStatus::NumericalError;
            }
        }
        out.solve_time_s = start.elapsed().as_secs_f64();
        out
    }
}
