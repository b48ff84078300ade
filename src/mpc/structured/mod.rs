//! A structure-exploiting interior-point solver for the scenario SOCP.
//!
//! # The problem
//!
//! The paper's problem "MPC" (§3.2): `u ∈ R^H`, `u_min ≤ u ≤ u_max`, and for K inflow
//! scenarios `s^k = s₀·1 + Δt·L(q^k − u)` (`L` lower-triangular ones), minimise
//! `(1/K)Σ_k c(‖s_max − s^k‖ + ‖s^k − s_min‖) + λ‖u − w‖`. In epigraph form it has
//! `2K + 1` second-order cones of dimension `H + 1`; the map from u to every scenario cone is
//! the same `G = Δt·L` (scenario data enter only the constants). [`scaling`] gives the scaled
//! units and weights, [`ipm`] the method and the elimination, [`soc`] the cone kernels,
//! [`backend`] the [`crate::mpc::Backend`].
//!
//! # Route chosen: a compact dedicated IPM (not a custom `KKTSystem` inside Clarabel)
//!
//! Two routes were evaluated against the source of `clarabel` 0.11.1:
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
//!   Mehrotra predictor–corrector that works directly on the structure: no matrix A is ever
//!   formed, `W`, `W⁻¹`, `W⁻²` of each cone cost `O(H)`, every scenario block and its
//!   epigraph variable are eliminated in closed form, and an iteration forms one dense `H×H`
//!   Schur complement from `2K` rank-one terms (`O(K·H²)`) and factors it with nalgebra's
//!   Cholesky. The problem is always primally and dually strictly feasible (t is free, the
//!   dual `z_c = a_c(1, 0)` is interior), so the homogeneous embedding's infeasibility
//!   detection is not needed; a non-converging run is reported as such ([`StructuredStatus`])
//!   and the caller falls back to Clarabel. The method itself is small; most of [`ipm`]
//!   (about 2 300 lines of code and 430 of unit tests in eleven files, one concern each, see
//!   its module docs) is the layout and the fused, vectorised passes over the cones that make
//!   it fast, two threads, and the run-time choice of AVX2 or AVX-512.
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
//! (`ipm::Solve::polish`, in `ipm/polish.rs`, kept only if the KKT residual drops) brings the
//! independent certificate of [`crate::mpc::check_optimality`] to 0–1e-11.
//!
//! # Verification (tests/structured_agreement.rs, tests/structured_props.rs)
//!
//! Against Clarabel (cumul formulation) with tolerances tightened to 1e-12, on random and
//! real (Lake Como record) instances with K = 1, 10, 380, 9500, u at its upper and lower
//! bounds, u = w, flood and dry starts, identical and zero-spread scenarios, the quadratic
//! cost, and 24 random property cases: objective within 1e-7 relative, u within 1e-4 m³/s,
//! with one documented exception: on the dry start Clarabel at 1e-12 ends `AlmostSolved`, and
//! the independent certificate shows Clarabel's plan is the inaccurate one. The test accepts a
//! u difference only with such a certificate. A capped run reports `MaxIterations`, and the
//! planner then switches to Clarabel in `structured+clarabel`. The unit tests beside the code
//! in `ipm/` check the fused passes cone by cone against the one-cone kernels of [`soc`], the
//! reduced solve against a dense solve of the full KKT system, two threads against one, the
//! interruptible Cholesky against nalgebra's to the bit, and that a failed solve's leftovers do
//! not reach the next solve. The measured agreement is in docs/structured-solver.md.
//!
//! # Warm start
//!
//! From the previous step's plan shifted by one step the IPM needs about 40 % fewer
//! iterations than cold over a closed-loop sequence (from the exact solution of the same
//! problem it gains less: the dual start stays the default one; docs/structured-solver.md has
//! the measurement and its command). [`StructuredBackend`] therefore uses the warm start the
//! planner hands it (field `warm_start`, on by default) through
//! [`StructuredSolver::solve_presolved`]; a warm attempt that does not converge is retried
//! cold by the planner. Clarabel 0.11 has no warm start (clarabel-notes.md §1).
//!
//! # Performance
//!
//! Per iteration: `O(K·H)` cone kernels in four fused passes over the cones, plus one `H×H`
//! Schur complement (`O(K·H²)`) and its Cholesky factorisation (`O(H³)`); from 512 cones on
//! two or more CPUs the passes run on two threads ([`StructuredSettings::threads`],
//! `LARIO_THREADS`). The dense `H×H` work is why the planner routes long horizons to Clarabel
//! ([`crate::mpc::is_long_horizon`]). The measurements against Clarabel, the performance
//! passes that led here, and the commands that reproduce each number are in
//! `docs/structured-solver.md`.
//!
//! # Time limit
//!
//! A solve stops with [`StructuredStatus::TimeLimit`] at its deadline (the planner's step
//! budget, or [`StructuredSettings::time_limit_s`]), checked before every iteration, between
//! the stages of one, and inside the dense Cholesky factorisations from 256 rows on, so a long
//! horizon cannot hold a solve past its limit by more than one pass over the cones.
//!
//! # Use
//!
//! [`StructuredSolver::solve`] takes the problem in SI units and returns a
//! [`StructuredSolution`]; anything but [`StructuredStatus::Converged`] carries no plan to
//! use. [`StructuredBackend`] puts it behind [`crate::mpc::Backend`] for the planner.

pub mod backend;
pub mod ipm;
pub mod scaling;
pub mod soc;

use std::time::Instant;

pub use backend::{structured_settings, StructuredBackend};
pub use scaling::MAX_HORIZON;

use crate::mpc::{objective_unchecked, Presolved, ScenarioProblem};

/// Settings of the structured IPM. Tolerances refer to the scaled problem (the step's
/// [`crate::mpc::Units`], 1e6 m³ and 100 m³/s at Lake Como; scenario epigraph cost 1).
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

impl StructuredStatus {
    /// The status's name (`"Converged"`, `"MaxIterations"`, ..., `"Unsupported"`), without the
    /// reason an `Unsupported` carries.
    pub fn name(self) -> &'static str {
        match self {
            StructuredStatus::Converged => "Converged",
            StructuredStatus::MaxIterations => "MaxIterations",
            StructuredStatus::Stalled => "Stalled",
            StructuredStatus::TimeLimit => "TimeLimit",
            StructuredStatus::NumericalError => "NumericalError",
            StructuredStatus::Unsupported(_) => "Unsupported",
        }
    }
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

    /// Solves one problem given in SI units (valid: [`ScenarioProblem::validate`]): presolves
    /// it ([`Presolved`]) and solves cold. Never panics; any failure is in the status.
    pub fn solve(&mut self, problem: &ScenarioProblem) -> StructuredSolution {
        self.solve_presolved(&Presolved::new(problem), None, None)
    }

    /// [`Self::solve`] warm-started from a plan `u_start_m3s` (the previous step's plan
    /// shifted by one): the primal start is built around it, the dual start is the default.
    pub fn solve_from(
        &mut self,
        problem: &ScenarioProblem,
        u_start_m3s: &[f64],
    ) -> StructuredSolution {
        self.solve_presolved(&Presolved::new(problem), Some(u_start_m3s), None)
    }

    /// Solves a presolved problem in its units, from `u_start_m3s` if given, stopping with
    /// [`StructuredStatus::TimeLimit`] at `deadline` or after
    /// [`StructuredSettings::time_limit_s`], whichever comes first (checked between the
    /// stages of every iteration and inside the dense factorisations, see [`ipm`]).
    pub fn solve_presolved(
        &mut self,
        presolved: &Presolved<'_>,
        u_start_m3s: Option<&[f64]>,
        deadline: Option<Instant>,
    ) -> StructuredSolution {
        let start = Instant::now();
        let problem = presolved.problem();
        let units = presolved.units();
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
        let pb = match scaling::build(problem, units) {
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
        let mut ipm = ipm::Ipm::new(&pb, &self.settings, &mut self.work).until(deadline);
        let res = match u_start_m3s {
            Some(u0) => {
                let scaled: Vec<f64> = u0.iter().map(|x| x / units.flow_m3s).collect();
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
                .map(|x| (x * units.flow_m3s).clamp(lo, hi))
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
