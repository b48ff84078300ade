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

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

use super::soc;
use super::{StructuredSettings, StructuredStatus};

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

/// Work arrays, sized once per (H, number of cones) and reused.
///
/// # Slack directions are implicit
///
/// The start point puts the cone slacks' tails on their affine set, `s_{c,1} = d_c + σ_c M_c u`
/// (cold and warm starts alike, `Ipm::set_slack_tails`), and the Newton direction keeps them
/// there: `ds_{c,1} = σ_c M_c du` from the primal row with `r₁ = 0`. So the tails of `ds` and
/// `r` are never stored; every pass rebuilds a row of `ds₁` from the H-vector `M du` (`G du`,
/// or `du` for the demand cone)
/// (`slack_step_row`). The tails of `s` are stored and updated by `α ds₁`: rebuilding them
/// as `d + σ M u` was measured to fail near a cone's apex (the demand cone at `u = w` on a
/// K = 1 instance), where the sum cancels and loses the relative accuracy the stored iterate
/// keeps. The directions take `r₁` as 0, so rounding drift in `s₁` is not corrected (the
/// pre-December code carried `r₁` and shrank it by `1 − α` per step); `Ipm::residuals`
/// measures it into the primal residual, so a drift that grew would show as a solve that
/// does not converge (and the caller falls back to Clarabel), never as a wrong plan.
///
/// # Layout (tiles of cones)
///
/// A cone vector `x_c = (x_{c,0}, x_{c,1}) ∈ R × R^H` is stored as a head array `x0[c]`
/// (length `nc`) and a tail matrix in tiles: `LANES` adjacent cones form a tile whose `H`
/// rows of `LANES` values are stored back to back (`tail_base`; the last tile is padded
/// with zeros). Every per-cone operation is then a loop over a tile's lanes, which the
/// compiler vectorises, with per-cone dot products accumulated in registers over the rows,
/// instead of `2K + 1` calls on 25-element slices (the per-call overhead was most of the
/// time). The passes of a phase run one tile at a time (see the functions below, each says
/// which equations it evaluates). The earlier layout, one row of all `nc` cones per time
/// step, put a tile's rows 6 KB apart at K = 380; the contiguous tiles measured a few
/// percent faster (noisy machine, not separated from the other changes of that commit).
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    h: usize,
    nc: usize,
    // problem data in the tail layout
    d1: Vec<f64>,
    bnorm: f64,
    // iterate
    u: Vec<f64>,
    t: Vec<f64>,
    s_box: Vec<f64>,
    z_box: Vec<f64>,
    s0: Vec<f64>,
    s1: Vec<f64>,
    z0: Vec<f64>,
    z1: Vec<f64>,
    // scaling: W_c = β_c(2v_cv_cᵀ − J), a_c = ‖v_{c,1}‖², λ = W z
    beta: Vec<f64>,
    v0: Vec<f64>,
    v1: Vec<f64>,
    a: Vec<f64>,
    lam0: Vec<f64>,
    lam1: Vec<f64>,
    lam_box: Vec<f64>,
    // ‖s₁‖², ‖z₁‖², ‖λ₁‖² of the current iterate (per cone)
    ss: Vec<f64>,
    zz: Vec<f64>,
    ll: Vec<f64>,
    // residuals
    r_u: Vec<f64>,
    r_t: Vec<f64>,
    r_box: Vec<f64>,
    r0: Vec<f64>,
    // right-hand sides / directions
    rx_u: Vec<f64>,
    rx_t: Vec<f64>,
    bz_box: Vec<f64>,
    bz0: Vec<f64>,
    bz1: Vec<f64>,
    xi_box: Vec<f64>,
    xi0: Vec<f64>,
    xi1: Vec<f64>,
    du: Vec<f64>,
    dt: Vec<f64>,
    dz_box: Vec<f64>,
    dz0: Vec<f64>,
    dz1: Vec<f64>,
    ds_box: Vec<f64>,
    ds0: Vec<f64>,
    du_keep: Vec<f64>,
    dt_keep: Vec<f64>,
    dz_box_keep: Vec<f64>,
    dz0_keep: Vec<f64>,
    dz1_keep: Vec<f64>,
    // per-cone scalars of one pass (length nc)
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    k5: Vec<f64>,
    k6: Vec<f64>,
    tau: Vec<f64>,
    // H-vectors
    gu: Vec<f64>,
    gdu: Vec<f64>,
    acc: Vec<f64>,
    acc_i: Vec<f64>,
    // per-row lane accumulators of the row sums (H rows)
    lanes: Vec<[f64; LANES]>,
    // Schur complement factors (n_g × H, row i at [i·n_g..]); `polish` uses it as H × nc
    vs: Vec<f64>,
}

impl Workspace {
    fn resize(&mut self, h: usize, nc: usize) {
        self.h = h;
        self.nc = nc;
        let n = nc * h;
        for v in [
            &mut self.d1,
            &mut self.s1,
            &mut self.z1,
            &mut self.v1,
            &mut self.lam1,
            &mut self.bz1,
            &mut self.xi1,
            &mut self.dz1,
            &mut self.dz1_keep,
        ] {
            v.clear();
            v.resize(tail_len(h, nc), 0.0);
        }
        self.vs.clear();
        self.vs.resize(n, 0.0);
        for v in [
            &mut self.t,
            &mut self.s0,
            &mut self.z0,
            &mut self.beta,
            &mut self.v0,
            &mut self.a,
            &mut self.lam0,
            &mut self.ss,
            &mut self.zz,
            &mut self.ll,
            &mut self.r_t,
            &mut self.r0,
            &mut self.rx_t,
            &mut self.bz0,
            &mut self.xi0,
            &mut self.dt,
            &mut self.dz0,
            &mut self.ds0,
            &mut self.dt_keep,
            &mut self.dz0_keep,
            &mut self.k1,
            &mut self.k2,
            &mut self.k3,
            &mut self.k4,
            &mut self.k5,
            &mut self.k6,
            &mut self.tau,
        ] {
            v.clear();
            v.resize(nc, 0.0);
        }
        for v in [
            &mut self.s_box,
            &mut self.z_box,
            &mut self.lam_box,
            &mut self.r_box,
            &mut self.bz_box,
            &mut self.xi_box,
            &mut self.dz_box,
            &mut self.ds_box,
            &mut self.dz_box_keep,
        ] {
            v.clear();
            v.resize(2 * h, 0.0);
        }
        for v in [
            &mut self.u,
            &mut self.r_u,
            &mut self.du,
            &mut self.gu,
            &mut self.gdu,
            &mut self.acc,
            &mut self.acc_i,
            &mut self.rx_u,
            &mut self.du_keep,
        ] {
            v.clear();
            v.resize(h, 0.0);
        }
        self.lanes.clear();
        self.lanes.resize(h, [0.0; LANES]);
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

/// Cones per register tile: two AVX2 vectors of f64 (four SSE2 vectors). Measured: 8 lanes
/// beat 4 (177M against 214M instructions for four K = 380 solves), the per-row slicing of
/// a tile being amortised over more cones.
///
/// The tail passes run over tiles of `LANES` adjacent cones and all `H` rows: per-cone
/// accumulators then stay in registers (instead of a load and a store of an accumulator
/// array per row), and the few passes between two global steps of the method (a reduction
/// or the Cholesky solve) run back to back on a tile that sits in L1.
const LANES: usize = 8;

/// Runs `$body` for the cones of `$range` in tiles: with `$l` a constant `LANES` while a full,
/// aligned tile fits, then with `$l = 1` for the remaining cones. `$c0` is the tile's first
/// cone.
macro_rules! tiles {
    ($range:expr, |$c0:ident, $l:ident| $body:block) => {{
        let range: std::ops::Range<usize> = $range;
        let mut $c0 = range.start;
        {
            const $l: usize = LANES;
            while $c0 % LANES == 0 && $c0 + $l <= range.end {
                $body
                $c0 += $l;
            }
        }
        {
            const $l: usize = 1;
            while $c0 < range.end {
                $body
                $c0 += $l;
            }
        }
    }};
}

/// Length of a tail matrix in the tiled layout: `⌈nc/LANES⌉` tiles of `H × LANES` values.
fn tail_len(h: usize, nc: usize) -> usize {
    nc.div_ceil(LANES) * LANES * h
}

/// Offset of element (row 0, cone c) of a tail matrix. Tiles of `LANES` adjacent cones are
/// stored one after the other, each row-major (`H` rows of `LANES` values), so a tile's
/// passes read contiguous memory; element (i, c) is at `tail_base(c, h) + i·LANES`.
#[inline(always)]
fn tail_base(c: usize, h: usize) -> usize {
    (c / LANES) * LANES * h + c % LANES
}

/// The `L` values of a tail matrix at flat offset `o` (one row of one tile).
#[inline(always)]
fn tile<const L: usize>(x: &[f64], o: usize) -> &[f64; L] {
    x[o..o + L].try_into().expect("tile inside the tail matrix")
}

/// Mutable [`tile`].
#[inline(always)]
fn tile_mut<const L: usize>(x: &mut [f64], o: usize) -> &mut [f64; L] {
    (&mut x[o..o + L])
        .try_into()
        .expect("tile inside the tail matrix")
}

/// One tile row of the cone slacks' tails on their affine set, `d + σ·m_i` (`m = G u` for the
/// scenario cones, `u` for the demand cone), see [`Workspace`].
#[inline(always)]
fn slack_row<const L: usize>(d: &[f64; L], sg: &[f64; L], mi: f64) -> [f64; L] {
    let mut s = [0.0f64; L];
    for l in 0..L {
        s[l] = d[l] + sg[l] * mi;
    }
    s
}

/// One tile row of a slack direction's tails, `ds₁ = σ·(M du)_i`.
#[inline(always)]
fn slack_step_row<const L: usize>(sg: &[f64; L], mi: f64) -> [f64; L] {
    let mut ds = [0.0f64; L];
    for l in 0..L {
        ds[l] = sg[l] * mi;
    }
    ds
}

/// Adds the lanes of one tile row into that row's lane accumulators `acc`.
#[inline(always)]
fn add_lanes<const L: usize>(acc: &mut [f64; LANES], x: [f64; L]) {
    for l in 0..L {
        acc[l] += x[l];
    }
}

/// Sums each row's lane accumulators into `out` and clears them.
#[inline(always)]
fn fold_lanes(acc: &mut [[f64; LANES]], out: &mut [f64]) {
    for (o, a) in out.iter_mut().zip(acc.iter_mut()) {
        *o = a.iter().sum();
        *a = [0.0; LANES];
    }
}

/// Per-cone dot products of two tails, `out[c] = x_{c,1}ᵀ y_{c,1}`.
#[inline(always)]
fn tail_dots(nc: usize, x: &[f64], y: &[f64], out: &mut [f64]) {
    let h = if nc == 0 {
        0
    } else {
        x.len() / tail_len(1, nc)
    };
    tiles!(0..nc, |c0, L| {
        let mut acc = [0.0f64; L];
        for i in 0..h {
            let o = tail_base(c0, h) + i * LANES;
            let (a, b) = (tile::<L>(x, o), tile::<L>(y, o));
            for l in 0..L {
                acc[l] += a[l] * b[l];
            }
        }
        out[c0..c0 + L].copy_from_slice(&acc);
    });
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

/// The factorised reduced system of one iteration.
struct Reduced {
    chol: Cholesky<f64, Dyn>,
}

/// One solver instance: a problem plus reusable work arrays.
pub struct Ipm<'a> {
    pb: &'a ScaledProblem,
    settings: &'a StructuredSettings,
    w: &'a mut Workspace,
    warm: Option<Vec<f64>>,
}

impl<'a> Ipm<'a> {
    /// Wraps a problem and a workspace (resized here if needed), and copies the constants
    /// `d_c` into the tail layout.
    pub fn new(
        pb: &'a ScaledProblem,
        settings: &'a StructuredSettings,
        w: &'a mut Workspace,
    ) -> Self {
        let (h, nc) = (pb.h, pb.n_cones());
        if w.h != h || w.nc != nc || w.u.len() != h || w.d1.len() != tail_len(h, nc) {
            w.resize(h, nc);
        }
        for c in 0..nc {
            for i in 0..h {
                w.d1[tail_base(c, h) + i * LANES] = pb.d[c * h + i];
            }
        }
        // ‖b‖∞ of the conic form (box bounds and d), constant over the iteration.
        w.bnorm = pb
            .hi
            .iter()
            .chain(&pb.lo)
            .fold(max_abs(&w.d1), |m, x| m.max(x.abs()));
        Ipm {
            pb,
            settings,
            w,
            warm: None,
        }
    }

    /// Sets all scalings to the identity (used for the initial point).
    #[inline(always)]
    fn identity_scaling(&mut self) {
        let w = &mut *self.w;
        w.beta.fill(1.0);
        w.a.fill(0.0);
        w.v0.fill(1.0);
        w.v1.fill(0.0);
        w.lam_box.fill(1.0);
    }

    /// Builds and factorises `P + D_hi + D_lo + Σ B_cᵀX_cB_c` (see the module docs).
    #[inline(always)]
    fn factor(&mut self) -> Option<Reduced> {
        let h = self.pb.h;
        let nc = self.w.nc;
        let n_g = self.pb.n_g;
        let w = &mut *self.w;
        // N = Σ_{scenario c} X̄_c = (Σ 1/β²) I − V Vᵀ with columns √κ_c/β_c · v₁:
        // f_c = √(κ_c)/β_c into k1, then V (H × n_g) as a scaled copy of v₁ and one GEMM.
        {
            // Sliced to n_g so the loop (divisions, square roots) vectorises; the sum after.
            let (beta, av) = (&w.beta[..n_g], &w.a[..n_g]);
            let (k1, k2) = (&mut w.k1[..n_g], &mut w.k2[..n_g]);
            for c in 0..n_g {
                let b2 = 1.0 / (beta[c] * beta[c]);
                let a = av[c];
                let kappa = 8.0 * (1.0 + a) / (1.0 + 8.0 * a * (1.0 + a));
                k2[c] = b2;
                k1[c] = (kappa * b2).sqrt();
            }
        }
        let diag_sum: f64 = w.k2[..n_g].iter().sum();
        let mut nmat = DMatrix::<f64>::zeros(h, h);
        if n_g > 0 {
            tiles!(0..n_g, |c0, L| {
                let f: [f64; L] = *tile::<L>(&w.k1, c0);
                for i in 0..h {
                    let v = tile::<L>(&w.v1, tail_base(c0, h) + i * LANES);
                    let mut x = [0.0f64; L];
                    for l in 0..L {
                        x[l] = f[l] * v[l];
                    }
                    w.vs[i * n_g + c0..i * n_g + c0 + L].copy_from_slice(&x);
                }
            });
            // Vᵀ (n_g × H, column-major: element (c, i) at i·n_g + c) as written above; V as
            // an owned transpose. (A strided view of the same memory would avoid the copy,
            // but nalgebra 0.33's small-matrix gemm path reads out of bounds on views with a
            // row stride ≠ 1: valgrind, reduced_solve_matches_dense_kkt.)
            let vtmat = nalgebra::DMatrixView::from_slice(&w.vs[..h * n_g], n_g, h);
            let vmat = vtmat.transpose();
            nmat.gemm(-1.0, &vmat, &vtmat, 0.0);
        }
        for i in 0..h {
            nmat[(i, i)] += diag_sum;
        }
        // gLᵀ N L g: suffix sums over rows, then over columns.
        for j in 0..h {
            for i in (0..h - 1).rev() {
                let below = nmat[(i + 1, j)];
                nmat[(i, j)] += below;
            }
        }
        for i in 0..h {
            for j in (0..h - 1).rev() {
                let right = nmat[(i, j + 1)];
                nmat[(i, j)] += right;
            }
        }
        let g2 = self.pb.g * self.pb.g;
        let mut mmat = nmat * g2;
        // Identity-map cones (demand): X̄_c directly.
        for c in n_g..nc {
            let b2 = 1.0 / (w.beta[c] * w.beta[c]);
            let a = w.a[c];
            let kappa = 8.0 * (1.0 + a) / (1.0 + 8.0 * a * (1.0 + a));
            for j in 0..h {
                let vj = w.v1[tail_base(c, h) + j * LANES];
                for i in 0..h {
                    mmat[(i, j)] -= kappa * b2 * w.v1[tail_base(c, h) + i * LANES] * vj;
                }
                mmat[(j, j)] += b2;
            }
        }
        // Box: D = z/s.
        for i in 0..h {
            mmat[(i, i)] += w.z_box[i] / w.s_box[i] + w.z_box[h + i] / w.s_box[h + i];
        }
        if let Some(p) = &self.pb.p {
            mmat += p;
        }
        // Symmetrise (rounding) and factor; on failure add a small, growing regularisation.
        let mut maxdiag: f64 = 0.0;
        for i in 0..h {
            maxdiag = maxdiag.max(mmat[(i, i)].abs());
        }
        if !maxdiag.is_finite() {
            return None;
        }
        let sym = (&mmat + mmat.transpose()) * 0.5;
        let mut reg = 0.0;
        for _ in 0..4 {
            let mut trial = sym.clone();
            for i in 0..h {
                trial[(i, i)] += reg;
            }
            if let Some(chol) = Cholesky::new(trial) {
                return Some(Reduced { chol });
            }
            reg = if reg == 0.0 {
                1e-13 * maxdiag.max(1e-300)
            } else {
                reg * 1e3
            };
        }
        None
    }

    /// Solves the Newton system for the right-hand side `(bx_u, bx_t, bz_box, bz)` =
    /// `(rx_u, rx_t, bz_box, bz0/bz1)` of the workspace (`bz = 0` if `zero_bz`), writing
    /// `du, dt, dz_box, dz0/dz1`. Four passes over the tails:
    /// `p_c = v₁ᵀbz₁`; `Σ_c B_cᵀρ_c` (row sums); `v₁ᵀM_c du`; `dz_c = W⁻²(−e₀dt − B_c du − bz)`.
    #[inline(always)]
    fn solve_once(&mut self, red: &Reduced, zero_bz: bool) -> bool {
        let h = self.pb.h;
        let n_g = self.pb.n_g;
        let sigma = &self.pb.sigma;
        let w = &mut *self.w;
        let nc = w.nc;
        let zb = if zero_bz { 0.0 } else { 1.0 };
        // rhs_u = bx_u + D_hi bz_hi − D_lo bz_lo − Σ B_cᵀ ρ_c
        for i in 0..h {
            let dhi = w.z_box[i] / w.s_box[i];
            let dlo = w.z_box[h + i] / w.s_box[h + i];
            w.du[i] = w.rx_u[i] + zb * (dhi * w.bz_box[i] - dlo * w.bz_box[h + i]);
        }
        // p_c = v₁ᵀbz₁ (k1)
        if zero_bz {
            w.k1.fill(0.0);
        } else {
            tail_dots(nc, &w.v1, &w.bz1, &mut w.k1);
        }
        // Per cone: h₀ = e₀ᵀW⁻²e₀, h̄ = η_h v₁, τ = (bx_t − hᵀbz)/h₀, and
        // ρ̄ = (1/β²) bz₁ + ((c₁/β²) + η_h τ) v₁, weighted by σ: coefficients k2 (of bz₁), k3
        // (of v₁). k4 = η_h, k5 = h₀ are kept for the back substitution.
        {
            // Every array sliced to nc: no bounds checks, so the loop vectorises.
            let (beta, av, v0v) = (&w.beta[..nc], &w.a[..nc], &w.v0[..nc]);
            let (bz0v, pv, rxt, sgv) = (&w.bz0[..nc], &w.k1[..nc], &w.rx_t[..nc], &sigma[..nc]);
            let (tauv, k2, k3) = (&mut w.tau[..nc], &mut w.k2[..nc], &mut w.k3[..nc]);
            let (k4, k5) = (&mut w.k4[..nc], &mut w.k5[..nc]);
            for c in 0..nc {
                let (beta, a, v0) = (beta[c], av[c], v0v[c]);
                let ib2 = 1.0 / (beta * beta);
                let h0 = (1.0 + 8.0 * a * (1.0 + a)) * ib2;
                let n2 = v0 * v0 + a;
                let eta_h = -4.0 * n2 * v0 * ib2;
                let bz0 = zb * bz0v[c];
                let p = pv[c];
                let hbz = h0 * bz0 + eta_h * p;
                let tau = (rxt[c] - hbz) / h0;
                tauv[c] = tau;
                let (_, c1) = soc::hinv_coeffs(v0, a, bz0, p);
                let sg = sgv[c];
                k2[c] = zb * sg * ib2;
                k3[c] = sg * (c1 * ib2 + eta_h * tau);
                k4[c] = eta_h;
                k5[c] = h0;
            }
        }
        // Row sums Σ_c (k3 v₁ + k2 bz₁), the G cones into acc, the I cone into acc_i (k2 = 0
        // when bz = 0).
        // The tail matrices as slices: their pointers and lengths stay in registers.
        let bz1_t: &[f64] = &w.bz1;
        let dz1_t: &mut [f64] = &mut w.dz1;
        let v1_t: &[f64] = &w.v1;
        for (part, is_g) in [(0..n_g, true), (n_g..nc, false)] {
            tiles!(part, |c0, L| {
                let (k2, k3): ([f64; L], [f64; L]) = (*tile::<L>(&w.k2, c0), *tile::<L>(&w.k3, c0));
                for i in 0..h {
                    let o = tail_base(c0, h) + i * LANES;
                    let (v, bz) = (tile::<L>(v1_t, o), tile::<L>(bz1_t, o));
                    let mut x = [0.0f64; L];
                    for l in 0..L {
                        x[l] = k3[l] * v[l] + k2[l] * bz[l];
                    }
                    add_lanes(&mut w.lanes[i], x);
                }
            });
            fold_lanes(&mut w.lanes, if is_g { &mut w.acc } else { &mut w.acc_i });
        }
        gt_apply_in_place(self.pb.g, &mut w.acc);
        for i in 0..h {
            w.du[i] -= w.acc[i] + w.acc_i[i];
        }
        let mut rhs = DVector::from_column_slice(&w.du);
        red.chol.solve_mut(&mut rhs);
        if rhs.iter().any(|x| !x.is_finite()) {
            return false;
        }
        w.du.copy_from_slice(rhs.as_slice());
        g_apply(self.pb.g, &w.du, &mut w.gdu);
        // vm_c = v₁ᵀ M_c du (k6)
        for (part, is_g) in [(0..n_g, true), (n_g..nc, false)] {
            let m: &[f64] = if is_g { &w.gdu } else { &w.du };
            tiles!(part, |c0, L| {
                let mut vm = [0.0f64; L];
                for i in 0..h {
                    let v = tile::<L>(&w.v1, tail_base(c0, h) + i * LANES);
                    for l in 0..L {
                        vm[l] += v[l] * m[i];
                    }
                }
                w.k6[c0..c0 + L].copy_from_slice(&vm);
            });
        }
        // dt_c = τ_c − σ η_h vm/h₀; dz_c = W⁻² y with y = (−dt − bz₀, −σM du − bz₁), whose
        // v₁ᵀy₁ = −σ vm − p is known: dz₀ = r₀/β², dz₁ = (y₁ + c₁ v₁)/β² (k1 ← c₁/β², k2 ← 1/β²).
        {
            let (sgv, tauv, k4, k5, k6) = (
                &sigma[..nc],
                &w.tau[..nc],
                &w.k4[..nc],
                &w.k5[..nc],
                &w.k6[..nc],
            );
            let (bz0v, v0v, av, beta) = (&w.bz0[..nc], &w.v0[..nc], &w.a[..nc], &w.beta[..nc]);
            let (dtv, dz0v, k1, k2) = (
                &mut w.dt[..nc],
                &mut w.dz0[..nc],
                &mut w.k1[..nc],
                &mut w.k2[..nc],
            );
            for c in 0..nc {
                let sg = sgv[c];
                let dt = tauv[c] - sg * k4[c] * k6[c] / k5[c];
                dtv[c] = dt;
                let y0 = -dt - zb * bz0v[c];
                let py = -sg * k6[c] - zb * k1[c];
                let (r0, c1) = soc::hinv_coeffs(v0v[c], av[c], y0, py);
                let ib2 = 1.0 / (beta[c] * beta[c]);
                dz0v[c] = ib2 * r0;
                k1[c] = ib2 * c1;
                k2[c] = ib2;
            }
        }
        for (part, is_g) in [(0..n_g, true), (n_g..nc, false)] {
            let m: &[f64] = if is_g { &w.gdu } else { &w.du };
            tiles!(part, |c0, L| {
                let (k1, k2): ([f64; L], [f64; L]) = (*tile::<L>(&w.k1, c0), *tile::<L>(&w.k2, c0));
                let sg: [f64; L] = *tile::<L>(sigma, c0);
                for i in 0..h {
                    let o = tail_base(c0, h) + i * LANES;
                    let (v, bz) = (tile::<L>(v1_t, o), tile::<L>(bz1_t, o));
                    let mut dz = [0.0f64; L];
                    for l in 0..L {
                        dz[l] = k2[l] * (-sg[l] * m[i] - zb * bz[l]) + k1[l] * v[l];
                    }
                    *tile_mut::<L>(dz1_t, o) = dz;
                }
            });
        }
        for i in 0..h {
            let dhi = w.z_box[i] / w.s_box[i];
            let dlo = w.z_box[h + i] / w.s_box[h + i];
            w.dz_box[i] = dhi * (w.du[i] - zb * w.bz_box[i]);
            w.dz_box[h + i] = dlo * (-w.du[i] - zb * w.bz_box[h + i]);
        }
        true
    }

    /// Error of the dual row `P̂dx + Aᵀdz = bx` of the current solution, written into
    /// `rx_u, rx_t` (which must hold bx on entry); returns its ∞-norm.
    #[inline(always)]
    fn dual_row_error(&mut self) -> f64 {
        let h = self.pb.h;
        let pb = self.pb;
        let n_g = pb.n_g;
        let w = &mut *self.w;
        let nc = w.nc;
        let mut err: f64 = 0.0;
        for c in 0..nc {
            w.rx_t[c] += w.dz0[c];
            err = err.max(w.rx_t[c].abs());
        }
        for (part, is_g) in [(0..n_g, true), (n_g..nc, false)] {
            tiles!(part, |c0, L| {
                let sg: [f64; L] = *tile::<L>(&pb.sigma, c0);
                for i in 0..h {
                    let dz = tile::<L>(&w.dz1, tail_base(c0, h) + i * LANES);
                    let mut x = [0.0f64; L];
                    for l in 0..L {
                        x[l] = sg[l] * dz[l];
                    }
                    add_lanes(&mut w.lanes[i], x);
                }
            });
            fold_lanes(&mut w.lanes, if is_g { &mut w.acc } else { &mut w.acc_i });
        }
        gt_apply_in_place(pb.g, &mut w.acc);
        for i in 0..h {
            let mut pdu = 0.0;
            if let Some(p) = &pb.p {
                for j in 0..h {
                    pdu += p[(i, j)] * w.du[j];
                }
            }
            w.rx_u[i] -= pdu + w.dz_box[i] - w.dz_box[h + i] - w.acc[i] - w.acc_i[i];
            err = err.max(w.rx_u[i].abs());
        }
        err
    }

    /// [`Self::solve_once`] followed by up to `refine_steps` steps of iterative refinement of
    /// the dual row (the primal row holds through `ds`, see [`Self::recover_ds`]; for the
    /// scenario tails with `r₁` taken as 0, see [`Workspace`]). Keeps `rx_u, rx_t, bz, bz_box`
    /// intact.
    ///
    /// Refinement stops once the error is below `tol_feas·max(1, ‖c‖∞)/100`: a step along
    /// such a direction leaves a dual residual two orders below the stopping tolerance.
    #[inline(always)]
    fn solve(&mut self, red: &Reduced, cnorm: f64) -> bool {
        if !self.solve_once(red, false) {
            return false;
        }
        let steps = self.settings.refine_steps;
        if steps == 0 {
            return true;
        }
        let w = &mut *self.w;
        let bx_u = w.rx_u.clone();
        let bx_t = w.rx_t.clone();
        let threshold = 0.01 * self.settings.tol_feas * cnorm.max(1.0);
        let mut prev = f64::INFINITY;
        for _ in 0..steps {
            let err = self.dual_row_error();
            if !(err > threshold) || err >= 0.5 * prev {
                break;
            }
            prev = err;
            let w = &mut *self.w;
            w.du_keep.copy_from_slice(&w.du);
            w.dt_keep.copy_from_slice(&w.dt);
            w.dz0_keep.copy_from_slice(&w.dz0);
            w.dz1_keep.copy_from_slice(&w.dz1);
            w.dz_box_keep.copy_from_slice(&w.dz_box);
            if !self.solve_once(red, true) {
                return false;
            }
            let w = &mut *self.w;
            for (x, k) in w.du.iter_mut().zip(&w.du_keep) {
                *x += k;
            }
            for (x, k) in w.dt.iter_mut().zip(&w.dt_keep) {
                *x += k;
            }
            for (x, k) in w.dz0.iter_mut().zip(&w.dz0_keep) {
                *x += k;
            }
            for (x, k) in w.dz1.iter_mut().zip(&w.dz1_keep) {
                *x += k;
            }
            for (x, k) in w.dz_box.iter_mut().zip(&w.dz_box_keep) {
                *x += k;
            }
            w.rx_u.copy_from_slice(&bx_u);
            w.rx_t.copy_from_slice(&bx_t);
        }
        let w = &mut *self.w;
        w.rx_u.copy_from_slice(&bx_u);
        w.rx_t.copy_from_slice(&bx_t);
        true
    }

    /// Residuals at the current iterate; returns (pres, dres, pcost, gap). One pass over the
    /// tails: `r₁ = s₁ − (d + σ M u)` (rounding drift, into pres), `Σ σ M_cᵀ z_{c,1}` (row sums)
    /// and `s₁ᵀz₁`.
    #[inline(always)]
    fn residuals(&mut self) -> (f64, f64, f64, f64) {
        let h = self.pb.h;
        let pb = self.pb;
        let n_g = pb.n_g;
        let w = &mut *self.w;
        let nc = w.nc;
        g_apply(pb.g, &w.u, &mut w.gu);
        let mut pinf: f64 = 0.0;
        // box: r = s + Ax − b
        for i in 0..h {
            w.r_box[i] = w.s_box[i] + w.u[i] - pb.hi[i];
            w.r_box[h + i] = w.s_box[h + i] - w.u[i] + pb.lo[i];
            pinf = pinf.max(w.r_box[i].abs()).max(w.r_box[h + i].abs());
        }
        let mut pcost = 0.0;
        let mut gap = 0.0;
        let mut dinf: f64 = 0.0;
        let mut cnorm: f64 = 0.0;
        for c in 0..nc {
            w.r0[c] = w.s0[c] - w.t[c];
            pinf = pinf.max(w.r0[c].abs());
            w.r_t[c] = pb.weight[c] - w.z0[c];
            dinf = dinf.max(w.r_t[c].abs());
            cnorm = cnorm.max(pb.weight[c].abs());
            pcost += pb.weight[c] * w.t[c];
            gap += w.s0[c] * w.z0[c];
        }
        // Scenario cones map by G, the demand cone by I.
        let (mut gap_l, mut pinf_l) = ([0.0f64; LANES], [0.0f64; LANES]);
        // The tail matrices as slices: their pointers and lengths stay in registers.
        let d1_t: &[f64] = &w.d1;
        let s1_t: &[f64] = &w.s1;
        let z1_t: &[f64] = &w.z1;
        for (part, is_g) in [(0..n_g, true), (n_g..nc, false)] {
            let m: &[f64] = if is_g { &w.gu } else { &w.u };
            tiles!(part, |c0, L| {
                let sg: [f64; L] = *tile::<L>(&pb.sigma, c0);
                let (mut gp, mut pm) = ([0.0f64; L], [0.0f64; L]);
                for i in 0..h {
                    let o = tail_base(c0, h) + i * LANES;
                    let (s, z, d) = (tile::<L>(s1_t, o), tile::<L>(z1_t, o), tile::<L>(d1_t, o));
                    // r₁ = s₁ − (d + σ M u): rounding drift only (the directions keep it).
                    let on_set = slack_row(d, &sg, m[i]);
                    let mut zs = [0.0f64; L];
                    for l in 0..L {
                        zs[l] = sg[l] * z[l];
                        gp[l] += s[l] * z[l];
                        pm[l] = pm[l].max((s[l] - on_set[l]).abs());
                    }
                    add_lanes(&mut w.lanes[i], zs);
                }
                for l in 0..L {
                    gap_l[l] += gp[l];
                    pinf_l[l] = pinf_l[l].max(pm[l]);
                }
            });
            fold_lanes(&mut w.lanes, if is_g { &mut w.acc } else { &mut w.acc_i });
        }
        gap += gap_l.iter().sum::<f64>();
        pinf = pinf_l.iter().fold(pinf, |a, &x| a.max(x));
        gt_apply_in_place(pb.g, &mut w.acc);
        let mut pu = vec![0.0; h];
        if let Some(p) = &pb.p {
            for j in 0..h {
                for i in 0..h {
                    pu[i] += p[(i, j)] * w.u[j];
                }
            }
        }
        for i in 0..h {
            w.r_u[i] = pu[i] + pb.q[i] + w.z_box[i] - w.z_box[h + i] - w.acc[i] - w.acc_i[i];
            dinf = dinf.max(w.r_u[i].abs());
            cnorm = cnorm.max(pb.q[i].abs());
            pcost += pb.q[i] * w.u[i] + 0.5 * pu[i] * w.u[i];
            gap += w.s_box[i] * w.z_box[i] + w.s_box[h + i] * w.z_box[h + i];
        }
        (pinf / w.bnorm.max(1.0), dinf / cnorm.max(1.0), pcost, gap)
    }

    /// NT scalings of every cone and λ = W z (the formulas of [`soc::nt_scaling`] and
    /// [`soc::w_apply`], evaluated for all cones at once). Three passes over the tails:
    /// `‖s₁‖², ‖z₁‖², s₁ᵀz₁`; `v₁ = (s₁/‖s‖_J − z₁/‖z‖_J)/(2γ√(2(w̄₀+1)))` with `‖v₁‖², v₁ᵀz₁`;
    /// `λ₁ = β(2(vᵀz) v₁ + z₁)` with `‖λ₁‖²`. False if an iterate left the interior.
    #[inline(always)]
    fn scale(&mut self) -> bool {
        let h = self.pb.h;
        let w = &mut *self.w;
        let nc = w.nc;
        let mut ok = true;
        // The tail matrices as slices: their pointers and lengths stay in registers.
        let lam1_t: &mut [f64] = &mut w.lam1;
        let s1_t: &[f64] = &w.s1;
        let v1_t: &mut [f64] = &mut w.v1;
        let z1_t: &[f64] = &w.z1;
        tiles!(0..nc, |c0, L| {
            // (1) ‖s₁‖², ‖z₁‖², s₁ᵀz₁.
            let (mut ss, mut zz, mut sz) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
            for i in 0..h {
                let o = tail_base(c0, h) + i * LANES;
                let (s, z) = (tile::<L>(s1_t, o), tile::<L>(z1_t, o));
                for l in 0..L {
                    ss[l] += s[l] * s[l];
                    zz[l] += z[l] * z[l];
                    sz[l] += s[l] * z[l];
                }
            }
            // Per cone: k2 = 1/(‖s‖_J·2γ√(2(w̄₀+1))), k3 likewise with ‖z‖_J (v₁ = k2 s₁ − k3 z₁).
            // Loads and stores by tile and a branch-free body, so the lanes vectorise.
            let (mut k2, mut k3) = ([0.0f64; L], [0.0f64; L]);
            let (s0t, z0t): ([f64; L], [f64; L]) = (*tile::<L>(&w.s0, c0), *tile::<L>(&w.z0, c0));
            let (mut v0t, mut betat) = ([0.0f64; L], [0.0f64; L]);
            let mut okt = [true; L];
            for l in 0..L {
                let (s0, z0) = (s0t[l], z0t[l]);
                let ns = ss[l].sqrt();
                let nz = zz[l].sqrt();
                let sres = (s0 - ns) * (s0 + ns);
                let zres = (z0 - nz) * (z0 + nz);
                let mut ok_l = sres > 0.0 && zres > 0.0 && s0 > 0.0 && z0 > 0.0;
                let sn = sres.sqrt();
                let zn = zres.sqrt();
                let szn = (s0 * z0 + sz[l]) / (sn * zn);
                let gamma = ((1.0 + szn) * 0.5).max(0.0).sqrt();
                ok_l &= gamma > 0.0 && gamma.is_finite();
                let w0 = (s0 / sn + z0 / zn) / (2.0 * gamma);
                let root = (2.0 * (w0 + 1.0)).sqrt();
                let scale = 1.0 / root / (2.0 * gamma);
                let v0 = (w0 + 1.0) / root;
                let beta = (sn / zn).sqrt();
                ok_l &= beta.is_finite() && v0.is_finite();
                okt[l] = ok_l;
                v0t[l] = v0;
                betat[l] = beta;
                k2[l] = scale / sn;
                k3[l] = scale / zn;
            }
            ok &= okt.iter().all(|&x| x);
            w.v0[c0..c0 + L].copy_from_slice(&v0t);
            w.beta[c0..c0 + L].copy_from_slice(&betat);
            w.ss[c0..c0 + L].copy_from_slice(&ss);
            w.zz[c0..c0 + L].copy_from_slice(&zz);
            // (2) v₁ = k2 s₁ − k3 z₁, with ‖v₁‖² and v₁ᵀz₁.
            let (mut a, mut vz) = ([0.0f64; L], [0.0f64; L]);
            for i in 0..h {
                let o = tail_base(c0, h) + i * LANES;
                let (s, z) = (tile::<L>(s1_t, o), tile::<L>(z1_t, o));
                let mut v = [0.0f64; L];
                for l in 0..L {
                    let x = s[l] * k2[l] - z[l] * k3[l];
                    v[l] = x;
                    a[l] += x * x;
                    vz[l] += x * z[l];
                }
                *tile_mut::<L>(v1_t, o) = v;
            }
            // λ = W z = β(2v(vᵀz) − Jz): λ₀ = β(2v₀vᵀz − z₀), λ₁ = β(2vᵀz v₁ + z₁); k5 = 2vᵀz.
            let beta: [f64; L] = *tile::<L>(&w.beta, c0);
            let mut k5 = [0.0f64; L];
            let mut lam0t = [0.0f64; L];
            for l in 0..L {
                let vzf = v0t[l] * z0t[l] + vz[l];
                lam0t[l] = beta[l] * (2.0 * v0t[l] * vzf - z0t[l]);
                k5[l] = 2.0 * vzf;
            }
            w.a[c0..c0 + L].copy_from_slice(&a);
            w.lam0[c0..c0 + L].copy_from_slice(&lam0t);
            // (3) λ₁ and ‖λ₁‖².
            let mut ll = [0.0f64; L];
            for i in 0..h {
                let o = tail_base(c0, h) + i * LANES;
                let (v, z) = (tile::<L>(v1_t, o), tile::<L>(z1_t, o));
                let mut lam = [0.0f64; L];
                for l in 0..L {
                    let x = beta[l] * (k5[l] * v[l] + z[l]);
                    lam[l] = x;
                    ll[l] += x * x;
                }
                *tile_mut::<L>(lam1_t, o) = lam;
            }
            w.ll[c0..c0 + L].copy_from_slice(&ll);
        });
        if !ok {
            return false;
        }
        for i in 0..2 * h {
            if !(w.s_box[i] > 0.0 && w.z_box[i] > 0.0) {
                return false;
            }
            w.lam_box[i] = (w.s_box[i] * w.z_box[i]).sqrt();
        }
        true
    }

    /// Predictor right-hand side: `bx = −r_x`, `bz = −r_z − Wξ` with `ξ = −λ`, so `Wξ = −s`
    /// exactly (`Wλ = W²z = s` by the NT property) and `bz = s − r_z`.
    #[inline(always)]
    fn predictor_rhs(&mut self) {
        let h = self.pb.h;
        let w = &mut *self.w;
        for (d, r) in w.rx_u.iter_mut().zip(&w.r_u) {
            *d = -r;
        }
        for (d, r) in w.rx_t.iter_mut().zip(&w.r_t) {
            *d = -r;
        }
        for ((b, s), r) in w.bz0.iter_mut().zip(&w.s0).zip(&w.r0) {
            *b = s - r;
        }
        // bz₁ = s₁ − r₁ = s₁ (r₁ taken as 0: its drift is rounding only, see Workspace).
        w.bz1.copy_from_slice(&w.s1);
        for i in 0..2 * h {
            w.bz_box[i] = w.s_box[i] - w.r_box[i];
        }
    }

    /// Corrector right-hand side: `bx = −r_x`, `bz = −r_z − Wξ` with
    /// `ξ = λ ⧵ (−λ∘λ − (W⁻¹ds_a)∘(W dz_a) + σμe)` from the affine direction in `ds`, `dz`.
    /// With `a₁ = W⁻¹ds`, `a₂ = W dz` (never stored: each is `(scalar)·v₁ + (scalar)·ds₁`),
    /// four passes over the tails: `v₁ᵀds₁, v₁ᵀdz₁`; `a₁ᵀa₂, λ₁ᵀa₁, λ₁ᵀa₂`; `ξ₁` with `v₁ᵀξ₁`;
    /// `bz₁ = −r₁ − β(2(vᵀξ)v₁ + ξ₁)`.
    #[inline(always)]
    fn corrector_rhs(&mut self, sigma_mu: f64) {
        let h = self.pb.h;
        let w = &mut *self.w;
        let nc = w.nc;
        for (d, r) in w.rx_u.iter_mut().zip(&w.r_u) {
            *d = -r;
        }
        for (d, r) in w.rx_t.iter_mut().zip(&w.r_t) {
            *d = -r;
        }
        // One tile of cones at a time, the four passes back to back (the tile stays in L1):
        // The tail matrices as slices: their pointers and lengths stay in registers.
        let bz1_t: &mut [f64] = &mut w.bz1;
        let dz1_t: &[f64] = &w.dz1;
        let lam1_t: &[f64] = &w.lam1;
        let v1_t: &[f64] = &w.v1;
        let xi1_t: &mut [f64] = &mut w.xi1;
        let (n_g, sigma) = (self.pb.n_g, &self.pb.sigma);
        // The affine direction's ds₁ = σ M du (from gdu, du of the predictor).
        for (part, is_g) in [(0..n_g, true), (n_g..nc, false)] {
            let mdu: &[f64] = if is_g { &w.gdu } else { &w.du };
            tiles!(part, |c0, L| {
                let sg: [f64; L] = *tile::<L>(sigma, c0);
                // (1) v₁ᵀds₁, v₁ᵀdz₁.
                let (mut vds, mut vdz) = ([0.0f64; L], [0.0f64; L]);
                for i in 0..h {
                    let o = tail_base(c0, h) + i * LANES;
                    let (v, ds, dz) = (
                        tile::<L>(v1_t, o),
                        &slack_step_row(&sg, mdu[i]),
                        tile::<L>(dz1_t, o),
                    );
                    for l in 0..L {
                        vds[l] += v[l] * ds[l];
                        vdz[l] += v[l] * dz[l];
                    }
                }
                // W⁻¹ds = (1/β)(2ṽ(ṽᵀds) − J ds): a₁₀ = (2v₀ṽᵀds − ds₀)/β, a₁₁ = (−2ṽᵀds v₁ + ds₁)/β.
                // W dz = β(2v(vᵀdz) − J dz):     a₂₀ = β(2v₀vᵀdz − dz₀),  a₂₁ = β(2vᵀdz v₁ + dz₁).
                // k1 = −2ṽᵀds (coefficient of v₁ in β·a₁₁), k2 = 2vᵀdz; heads a₁₀ (k3), a₂₀ (k4).
                let beta: [f64; L] = *tile::<L>(&w.beta, c0);
                let (mut k1, mut k2, mut k3, mut k4, mut ib) = (
                    [0.0f64; L],
                    [0.0f64; L],
                    [0.0f64; L],
                    [0.0f64; L],
                    [0.0f64; L],
                );
                let (v0t, ds0t, dz0t): ([f64; L], [f64; L], [f64; L]) = (
                    *tile::<L>(&w.v0, c0),
                    *tile::<L>(&w.ds0, c0),
                    *tile::<L>(&w.dz0, c0),
                );
                for l in 0..L {
                    let v0 = v0t[l];
                    let vty = v0 * ds0t[l] - vds[l];
                    let vy = v0 * dz0t[l] + vdz[l];
                    ib[l] = 1.0 / beta[l];
                    k3[l] = (2.0 * v0 * vty - ds0t[l]) * ib[l];
                    k4[l] = beta[l] * (2.0 * v0 * vy - dz0t[l]);
                    k1[l] = -2.0 * vty;
                    k2[l] = 2.0 * vy;
                }
                // (2) a₁₁ᵀa₂₁, λ₁ᵀa₁₁, λ₁ᵀa₂₁.
                let (mut q12, mut l1, mut l2) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
                for i in 0..h {
                    let o = tail_base(c0, h) + i * LANES;
                    let (v, ds, dz) = (
                        tile::<L>(v1_t, o),
                        &slack_step_row(&sg, mdu[i]),
                        tile::<L>(dz1_t, o),
                    );
                    let lam = tile::<L>(lam1_t, o);
                    for l in 0..L {
                        let a1 = (k1[l] * v[l] + ds[l]) * ib[l];
                        let a2 = beta[l] * (k2[l] * v[l] + dz[l]);
                        q12[l] += a1 * a2;
                        l1[l] += lam[l] * a1;
                        l2[l] += lam[l] * a2;
                    }
                }
                // r_s = −λ∘λ − a₁∘a₂ + σμe:
                //   r₀ = −(λ₀² + ‖λ₁‖²) − (a₁₀a₂₀ + a₁₁ᵀa₂₁) + σμ,  r₁ = −2λ₀λ₁ − a₁₀a₂₁ − a₂₀a₁₁;
                // ξ = λ ⧵ r_s: ξ₀ = (λ₀r₀ − λ₁ᵀr₁)/‖λ‖_J², ξ₁ = (r₁ − ξ₀λ₁)/λ₀.
                let (lam0, llt): ([f64; L], [f64; L]) =
                    (*tile::<L>(&w.lam0, c0), *tile::<L>(&w.ll, c0));
                let (mut xi0, mut il0) = ([0.0f64; L], [0.0f64; L]);
                for l in 0..L {
                    let (l0, ll) = (lam0[l], llt[l]);
                    let r0 = -(l0 * l0 + ll) - (k3[l] * k4[l] + q12[l]) + sigma_mu;
                    let lr1 = -2.0 * l0 * ll - k3[l] * l2[l] - k4[l] * l1[l];
                    let nl = ll.sqrt();
                    let den = (l0 - nl) * (l0 + nl);
                    xi0[l] = (l0 * r0 - lr1) / den;
                    il0[l] = 1.0 / l0;
                }
                w.xi0[c0..c0 + L].copy_from_slice(&xi0);
                // (3) ξ₁ and v₁ᵀξ₁.
                let mut vxi = [0.0f64; L];
                for i in 0..h {
                    let o = tail_base(c0, h) + i * LANES;
                    let (v, ds, dz) = (
                        tile::<L>(v1_t, o),
                        &slack_step_row(&sg, mdu[i]),
                        tile::<L>(dz1_t, o),
                    );
                    let lam = tile::<L>(lam1_t, o);
                    let mut xi = [0.0f64; L];
                    for l in 0..L {
                        let a1 = (k1[l] * v[l] + ds[l]) * ib[l];
                        let a2 = beta[l] * (k2[l] * v[l] + dz[l]);
                        let r1 = -2.0 * lam0[l] * lam[l] - k3[l] * a2 - k4[l] * a1;
                        let x = (r1 - xi0[l] * lam[l]) * il0[l];
                        xi[l] = x;
                        vxi[l] += v[l] * x;
                    }
                    *tile_mut::<L>(xi1_t, o) = xi;
                }
                // W ξ = β(2v(vᵀξ) − Jξ); bz = −r − Wξ, with k6 = 2vᵀξ.
                let mut k6 = [0.0f64; L];
                let r0t: [f64; L] = *tile::<L>(&w.r0, c0);
                let mut bz0t = [0.0f64; L];
                for l in 0..L {
                    let v0 = v0t[l];
                    let vy = v0 * xi0[l] + vxi[l];
                    bz0t[l] = -r0t[l] - beta[l] * (2.0 * v0 * vy - xi0[l]);
                    k6[l] = 2.0 * vy;
                }
                w.bz0[c0..c0 + L].copy_from_slice(&bz0t);
                // (4) bz₁ = −r₁ − β(k6 v₁ + ξ₁) with r₁ taken as 0.
                for i in 0..h {
                    let o = tail_base(c0, h) + i * LANES;
                    let (v, xi) = (tile::<L>(v1_t, o), tile::<L>(xi1_t, o));
                    let mut bz = [0.0f64; L];
                    for l in 0..L {
                        bz[l] = -beta[l] * (k6[l] * v[l] + xi[l]);
                    }
                    *tile_mut::<L>(bz1_t, o) = bz;
                }
            });
        }
        // Box (LP cone): W = √(s/z), ξ = r_s/λ.
        for i in 0..2 * h {
            let wi = (w.s_box[i] / w.z_box[i]).sqrt();
            let a1 = w.ds_box[i] / wi;
            let a2 = w.dz_box[i] * wi;
            let l = w.lam_box[i];
            let rs = -l * l - a1 * a2 + sigma_mu;
            w.xi_box[i] = rs / l;
            w.bz_box[i] = -w.r_box[i] - wi * w.xi_box[i];
        }
    }

    /// `ds` from the primal row of the Newton system, `A dx + ds = −r_z`:
    /// `ds_c = (dt_c − r_{c,0}, σ_c M_c du)` (tails implicit through `gdu`), `ds_hi = −r_hi − du`,
    /// `ds_lo = −r_lo + du`. (The algebraically equal `ds = W(ξ − W dz)` cancels
    /// catastrophically once `W` is ill-conditioned near the optimum.)
    #[inline(always)]
    fn recover_ds(&mut self) {
        let h = self.pb.h;
        let pb = self.pb;
        let w = &mut *self.w;
        let nc = w.nc;
        g_apply(pb.g, &w.du, &mut w.gdu);
        for c in 0..nc {
            w.ds0[c] = w.dt[c] - w.r0[c];
        }
        // The tails ds₁ = σ M du are never stored (gdu = G du is their data).
        for i in 0..h {
            w.ds_box[i] = -w.r_box[i] - w.du[i];
            w.ds_box[h + i] = -w.r_box[h + i] + w.du[i];
        }
    }

    /// Largest step in (ds, dz) keeping s, z in the cone: one pass for `s₁ᵀds₁, ‖ds₁‖²,
    /// z₁ᵀdz₁, ‖dz₁‖²` (`‖s₁‖², ‖z₁‖²` are those of [`Self::scale`]), then
    /// [`soc::max_step_scalars_branchless`] per cone.
    #[inline(always)]
    fn max_step(&mut self) -> f64 {
        let w = &mut *self.w;
        let nc = w.nc;
        let h = self.pb.h;
        let mut alpha = f64::INFINITY;
        // The tail matrices as slices: their pointers and lengths stay in registers.
        let s1_t: &[f64] = &w.s1;
        let dz1_t: &[f64] = &w.dz1;
        let z1_t: &[f64] = &w.z1;
        let (n_g, sigma) = (self.pb.n_g, &self.pb.sigma);
        for (part, is_g) in [(0..n_g, true), (n_g..nc, false)] {
            let mdu: &[f64] = if is_g { &w.gdu } else { &w.du };
            tiles!(part, |c0, L| {
                let sg: [f64; L] = *tile::<L>(sigma, c0);
                let (mut sds, mut dsds) = ([0.0f64; L], [0.0f64; L]);
                let (mut zdz, mut dzdz) = ([0.0f64; L], [0.0f64; L]);
                for i in 0..h {
                    let o = tail_base(c0, h) + i * LANES;
                    let (s, ds) = (tile::<L>(s1_t, o), &slack_step_row(&sg, mdu[i]));
                    let (z, dz) = (tile::<L>(z1_t, o), tile::<L>(dz1_t, o));
                    for l in 0..L {
                        sds[l] += s[l] * ds[l];
                        dsds[l] += ds[l] * ds[l];
                        zdz[l] += z[l] * dz[l];
                        dzdz[l] += dz[l] * dz[l];
                    }
                }
                // Per cone, branch-free so the tile's square roots and divisions vectorise.
                let (s0, ss, ds0): ([f64; L], [f64; L], [f64; L]) = (
                    *tile::<L>(&w.s0, c0),
                    *tile::<L>(&w.ss, c0),
                    *tile::<L>(&w.ds0, c0),
                );
                let (z0, zz, dz0): ([f64; L], [f64; L], [f64; L]) = (
                    *tile::<L>(&w.z0, c0),
                    *tile::<L>(&w.zz, c0),
                    *tile::<L>(&w.dz0, c0),
                );
                let mut a = [0.0f64; L];
                for l in 0..L {
                    let a_s =
                        soc::max_step_scalars_branchless(s0[l], ss[l], sds[l], ds0[l], dsds[l]);
                    let a_z =
                        soc::max_step_scalars_branchless(z0[l], zz[l], zdz[l], dz0[l], dzdz[l]);
                    a[l] = a_s.min(a_z);
                }
                for x in a {
                    alpha = alpha.min(x);
                }
            });
        }
        for i in 0..w.s_box.len() {
            if w.ds_box[i] < 0.0 {
                alpha = alpha.min(-w.s_box[i] / w.ds_box[i]);
            }
            if w.dz_box[i] < 0.0 {
                alpha = alpha.min(-w.z_box[i] / w.dz_box[i]);
            }
        }
        alpha
    }

    /// Initial point: solve the system with W = I for (x, ẑ), set ŝ = −ẑ, then shift both
    /// into the interior by (1 + max violation)·e.
    #[inline(always)]
    fn initial_point(&mut self) -> bool {
        let h = self.pb.h;
        let pb = self.pb;
        self.w.s_box.fill(1.0);
        self.w.z_box.fill(1.0);
        self.identity_scaling();
        let Some(red) = self.factor() else {
            return false;
        };
        {
            let w = &mut *self.w;
            for i in 0..h {
                w.rx_u[i] = -pb.q[i];
                w.bz_box[i] = pb.hi[i];
                w.bz_box[h + i] = -pb.lo[i];
            }
            for c in 0..pb.n_cones() {
                w.rx_t[c] = -pb.weight[c];
            }
            w.bz0.fill(0.0);
            w.bz1.copy_from_slice(&w.d1);
        }
        if !self.solve_once(&red, false) {
            return false;
        }
        self.w.u.copy_from_slice(&self.w.du);
        self.w.t.copy_from_slice(&self.w.dt);
        // ŝ = −ẑ (its tails stored as d + σ M u, which ŝ₁ equals); z = ẑ.
        self.set_slack_tails();
        let w = &mut *self.w;
        let nc = w.nc;
        let mut viol_s: f64 = f64::NEG_INFINITY;
        let mut viol_z: f64 = f64::NEG_INFINITY;
        for c in 0..nc {
            let n1 = w.k1[c].sqrt();
            viol_s = viol_s.max(n1 + w.dz0[c]); // −ŝ₀ + ‖ŝ₁‖ with ŝ = −ẑ
            viol_z = viol_z.max(n1 - w.dz0[c]);
        }
        for i in 0..2 * h {
            viol_s = viol_s.max(w.dz_box[i]);
            viol_z = viol_z.max(-w.dz_box[i]);
        }
        let shift_s = if viol_s >= 0.0 { 1.0 + viol_s } else { 0.0 };
        let shift_z = if viol_z >= 0.0 { 1.0 + viol_z } else { 0.0 };
        for c in 0..nc {
            w.s0[c] = -w.dz0[c] + shift_s;
            w.z0[c] = w.dz0[c] + shift_z;
        }
        w.z1.copy_from_slice(&w.dz1);
        for i in 0..2 * h {
            w.s_box[i] = -w.dz_box[i] + shift_s;
            w.z_box[i] = w.dz_box[i] + shift_z;
        }
        w.s0.iter()
            .chain(&w.z0)
            .chain(&w.z1)
            .chain(&w.u)
            .all(|x| x.is_finite())
    }

    /// Puts the slack tails on their affine set at the current u, `s_{c,1} = d_c + σ_c M_c u`,
    /// with `‖s_{c,1}‖²` into `k1`; also sets `gu = G u`.
    #[inline(always)]
    fn set_slack_tails(&mut self) {
        let (h, pb) = (self.pb.h, self.pb);
        let w = &mut *self.w;
        let nc = w.nc;
        g_apply(pb.g, &w.u, &mut w.gu);
        for (part, is_g) in [(0..pb.n_g, true), (pb.n_g..nc, false)] {
            let m: &[f64] = if is_g { &w.gu } else { &w.u };
            tiles!(part, |c0, L| {
                let sg: [f64; L] = *tile::<L>(&pb.sigma, c0);
                let mut ss = [0.0f64; L];
                for i in 0..h {
                    let o = tail_base(c0, h) + i * LANES;
                    let s = slack_row(tile::<L>(&w.d1, o), &sg, m[i]);
                    for l in 0..L {
                        ss[l] += s[l] * s[l];
                    }
                    *tile_mut::<L>(&mut w.s1, o) = s;
                }
                w.k1[c0..c0 + L].copy_from_slice(&ss);
            });
        }
    }

    /// Gradient of the scaled objective `f(u) = ½uᵀPu + qᵀu + Σ_c a_c‖d_c + σ_c M_c u‖` at
    /// `u` (writes `grad`), and the columns `√(a_c/r_c)·ŷ_c` of its Hessian's rank-one part
    /// into `vs`; returns `Σ_{G cones} a_c/r_c`, or `None` if some `r_c = ‖y_c‖` is so small
    /// that f is not smooth there.
    fn smooth_grad(&mut self, u: &[f64], grad: &mut [f64]) -> Option<f64> {
        let h = self.pb.h;
        let pb = self.pb;
        let w = &mut *self.w;
        let mut gu = vec![0.0; h];
        g_apply(pb.g, u, &mut gu);
        w.acc.fill(0.0);
        let mut acc_i = vec![0.0; h];
        let mut y = vec![0.0; h];
        let mut diag = 0.0;
        for c in 0..pb.n_cones() {
            let d = &pb.d[c * h..(c + 1) * h];
            let sg = pb.sigma[c];
            let mu: &[f64] = if c < pb.n_g { &gu } else { u };
            let mut scale: f64 = 0.0;
            for i in 0..h {
                y[i] = d[i] + sg * mu[i];
                scale = scale.max(d[i].abs()).max(mu[i].abs());
            }
            let r = soc::dot(&y, &y).sqrt();
            if !(r > 1e-7 * scale.max(1e-3)) {
                return None;
            }
            let a = pb.weight[c];
            let target = if c < pb.n_g { &mut w.acc } else { &mut acc_i };
            for i in 0..h {
                target[i] += a * sg * y[i] / r;
            }
            let f = (a / r).sqrt() / r;
            if c < pb.n_g {
                diag += a / r;
                for i in 0..h {
                    w.vs[c * h + i] = f * y[i];
                }
            } else {
                // Identity-map cones are few (the demand cone): stored after the G columns.
                for i in 0..h {
                    w.vs[c * h + i] = f * y[i];
                }
                w.beta[c] = a / r; // reused as the cone's diagonal weight
            }
        }
        gt_apply_in_place(pb.g, &mut w.acc);
        for i in 0..h {
            let mut pu = 0.0;
            if let Some(p) = &pb.p {
                for j in 0..h {
                    pu += p[(i, j)] * u[j];
                }
            }
            grad[i] = pu + pb.q[i] + w.acc[i] + acc_i[i];
        }
        Some(diag)
    }

    /// Newton polish of a converged iterate. The IPM's gap leaves u accurate only to about
    /// 1e-3 m³/s where the objective is flat (flood and dry starts with bounds active); with
    /// the bounds the IPM identifies as active (`z > s`) held fixed, f is smooth in the free
    /// components (unless some norm vanishes, e.g. u = w) and Newton's method on them
    /// converges quadratically. A step is kept only if the point stays in the box and the
    /// KKT residual `max(|∇f_i| free, (∇f_i)₊ at u_max, (−∇f_i)₊ at u_min)` decreases.
    fn polish(&mut self, u0: &[f64]) -> Vec<f64> {
        let h = self.pb.h;
        let n_g = self.pb.n_g;
        let (lo, hi) = (self.pb.lo.clone(), self.pb.hi.clone());
        let mut at_hi = vec![false; h];
        let mut at_lo = vec![false; h];
        for i in 0..h {
            at_hi[i] = self.w.z_box[i] > self.w.s_box[i];
            at_lo[i] = self.w.z_box[h + i] > self.w.s_box[h + i];
        }
        let mut u: Vec<f64> = (0..h)
            .map(|i| {
                if at_hi[i] {
                    hi[i]
                } else if at_lo[i] {
                    lo[i]
                } else {
                    u0[i]
                }
            })
            .collect();
        let kkt = |g: &[f64]| {
            (0..h).fold(0.0f64, |m, i| {
                let e = if at_hi[i] {
                    g[i].max(0.0)
                } else if at_lo[i] {
                    (-g[i]).max(0.0)
                } else {
                    g[i].abs()
                };
                m.max(e)
            })
        };
        let mut grad = vec![0.0; h];
        let Some(mut diag) = self.smooth_grad(&u0.to_vec(), &mut grad) else {
            return u0.to_vec();
        };
        let mut best = u0.to_vec();
        let mut best_kkt = kkt(&grad);
        if u != best {
            match self.smooth_grad(&u, &mut grad) {
                Some(d) => diag = d,
                None => return best,
            }
        }
        let free: Vec<usize> = (0..h).filter(|&i| !at_hi[i] && !at_lo[i]).collect();
        if free.is_empty() {
            return if kkt(&grad) <= best_kkt { u } else { best };
        }
        for _ in 0..4 {
            // Hessian: g²·Lᵀ(diag·I − V Vᵀ)L + Σ_I (a/r)(I − ŷŷᵀ) + P.
            let mut nmat = DMatrix::<f64>::zeros(h, h);
            if n_g > 0 {
                let vmat = nalgebra::DMatrixView::from_slice(&self.w.vs[..h * n_g], h, n_g);
                nmat.gemm(-1.0, &vmat, &vmat.transpose(), 0.0);
            }
            for i in 0..h {
                nmat[(i, i)] += diag;
            }
            for j in 0..h {
                for i in (0..h - 1).rev() {
                    let below = nmat[(i + 1, j)];
                    nmat[(i, j)] += below;
                }
            }
            for i in 0..h {
                for j in (0..h - 1).rev() {
                    let right = nmat[(i, j + 1)];
                    nmat[(i, j)] += right;
                }
            }
            let mut hess = nmat * (self.pb.g * self.pb.g);
            for c in n_g..self.pb.n_cones() {
                let v = &self.w.vs[c * h..(c + 1) * h];
                let dw = self.w.beta[c];
                for j in 0..h {
                    for i in 0..h {
                        hess[(i, j)] -= v[i] * v[j];
                    }
                    hess[(j, j)] += dw;
                }
            }
            if let Some(p) = &self.pb.p {
                hess += p;
            }
            let nf = free.len();
            let hf = DMatrix::from_fn(nf, nf, |a, b| {
                0.5 * (hess[(free[a], free[b])] + hess[(free[b], free[a])])
            });
            let Some(chol) = Cholesky::new(hf) else {
                break;
            };
            let mut step = DVector::from_fn(nf, |a, _| -grad[free[a]]);
            chol.solve_mut(&mut step);
            let mut trial = u.clone();
            for (a, &i) in free.iter().enumerate() {
                trial[i] += step[a];
            }
            if trial
                .iter()
                .zip(&lo)
                .zip(&hi)
                .any(|((x, l), u)| !(x >= l && x <= u))
            {
                break;
            }
            let Some(d) = self.smooth_grad(&trial, &mut grad) else {
                break;
            };
            diag = d;
            let e = kkt(&grad);
            u = trial;
            if e < best_kkt {
                best_kkt = e;
                best = u.clone();
            } else {
                break;
            }
        }
        best
    }

    /// Replaces the primal part of the default initial point by a given `u` (scaled): u is
    /// pulled 1 % of the box width inside the bounds, `t_c = ‖d_c + σ_c M_c u‖ + 1` and the
    /// slacks are `s = b − Ax` (primal feasible and interior); the duals keep the default
    /// start.
    #[inline(always)]
    fn warm_primal(&mut self, u_start: &[f64]) {
        let h = self.pb.h;
        let pb = self.pb;
        {
            let w = &mut *self.w;
            for i in 0..h {
                let margin = 0.01 * (pb.hi[i] - pb.lo[i]);
                w.u[i] = u_start[i].clamp(pb.lo[i] + margin, pb.hi[i] - margin);
                w.s_box[i] = pb.hi[i] - w.u[i];
                w.s_box[h + i] = w.u[i] - pb.lo[i];
            }
        }
        // The slack tails follow u (d + σ M u); the heads t_c = ‖tail‖ + 1.
        self.set_slack_tails();
        let w = &mut *self.w;
        for c in 0..w.nc {
            let t = w.k1[c].sqrt() + 1.0;
            w.s0[c] = t;
            w.t[c] = t;
        }
    }

    /// Runs the interior-point iteration from the given primal start (see `warm_primal`).
    pub fn run_from(&mut self, u_start: &[f64]) -> IpmOutput {
        self.warm = Some(u_start.to_vec());
        self.run()
    }

    /// Runs the interior-point iteration.
    ///
    /// The whole iteration (every pass is inlined into it) is compiled twice: for the
    /// baseline x86-64 target and with AVX2 + FMA, chosen at run time. Rust never contracts
    /// `a * b + c` into an FMA nor reorders sums, so both give bit-identical results; the
    /// AVX2 build processes 4 cones of a tile per instruction instead of 2.
    pub fn run(&mut self) -> IpmOutput {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe { self.run_avx2() };
            }
        }
        self.run_generic()
    }

    /// [`Self::run`] compiled with AVX2 and FMA enabled.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_avx2(&mut self) -> IpmOutput {
        self.run_generic()
    }

    /// The iteration itself (see [`Self::run`]).
    #[inline(always)]
    fn run_generic(&mut self) -> IpmOutput {
        let h = self.pb.h;
        let st = self.settings;
        let deg = (2 * h + self.w.nc) as f64;
        let fail = |status, it, this: &Self| IpmOutput {
            status,
            u: this.w.u.clone(),
            t: this.w.t.clone(),
            iterations: it,
            pcost: f64::NAN,
            pres: f64::NAN,
            dres: f64::NAN,
            gap: f64::NAN,
        };
        let started = std::time::Instant::now();
        if !self.initial_point() {
            return fail(StructuredStatus::NumericalError, 0, self);
        }
        if let Some(u_start) = self.warm.take() {
            if u_start.len() == h && u_start.iter().all(|x| x.is_finite()) {
                self.warm_primal(&u_start);
            }
        }
        let cnorm = self
            .pb
            .weight
            .iter()
            .chain(&self.pb.q)
            .fold(1.0f64, |a, x| a.max(x.abs()));
        let mut small_steps = 0u32;
        let mut iter = 0u32;
        loop {
            let (pres, dres, pcost, gap) = self.residuals();
            if !(pres.is_finite() && dres.is_finite() && pcost.is_finite() && gap.is_finite()) {
                return fail(StructuredStatus::NumericalError, iter, self);
            }
            let relgap = gap / pcost.abs().max(1.0);
            if pres <= st.tol_feas
                && dres <= st.tol_feas
                && (gap <= st.tol_gap_abs || relgap <= st.tol_gap_rel)
            {
                let u_ipm = self.w.u.clone();
                let mut u = if st.polish {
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
                    t: self.w.t.clone(),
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
            if started.elapsed().as_secs_f64() > st.time_limit_s {
                let mut out = fail(StructuredStatus::TimeLimit, iter, self);
                out.pcost = pcost;
                return out;
            }
            iter += 1;
            if !self.scale() {
                return fail(StructuredStatus::NumericalError, iter, self);
            }
            let Some(red) = self.factor() else {
                return fail(StructuredStatus::NumericalError, iter, self);
            };
            let mu = gap / deg;

            // ---- Predictor (affine) step: r_s = −λ∘λ, so ξ = −λ and Wξ = −s.
            self.predictor_rhs();
            if !self.solve(&red, cnorm) {
                return fail(StructuredStatus::NumericalError, iter, self);
            }
            self.recover_ds();
            let alpha_aff = self.max_step().min(1.0);
            let sigma = (1.0 - alpha_aff).max(0.0).powi(3);

            // ---- Corrector: r_s = −λ∘λ − (W⁻¹ds_a)∘(W dz_a) + σμe.
            self.corrector_rhs(sigma * mu);
            if !self.solve(&red, cnorm) {
                return fail(StructuredStatus::NumericalError, iter, self);
            }
            self.recover_ds();
            let alpha = (st.step_fraction * self.max_step()).min(1.0);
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
            let w = &mut *self.w;
            let step = |x: &mut [f64], d: &[f64]| {
                for (x, d) in x.iter_mut().zip(d) {
                    *x += alpha * d;
                }
            };
            step(&mut w.u, &w.du);
            step(&mut w.t, &w.dt);
            step(&mut w.s0, &w.ds0);
            // s₁ += α σ M du (stored, so that it keeps its relative accuracy near a cone's apex,
            // where d + σ M u would cancel).
            let (n_g, nc, sigma) = (self.pb.n_g, w.nc, &self.pb.sigma);
            for (part, is_g) in [(0..n_g, true), (n_g..nc, false)] {
                let mdu: &[f64] = if is_g { &w.gdu } else { &w.du };
                tiles!(part, |c0, L| {
                    let sg: [f64; L] = *tile::<L>(sigma, c0);
                    for i in 0..h {
                        let o = tail_base(c0, h) + i * LANES;
                        let ds = slack_step_row(&sg, mdu[i]);
                        let s1 = tile_mut::<L>(&mut w.s1, o);
                        for l in 0..L {
                            s1[l] += alpha * ds[l];
                        }
                    }
                });
            }
            step(&mut w.z0, &w.dz0);
            step(&mut w.z1, &w.dz1);
            step(&mut w.s_box, &w.ds_box);
            step(&mut w.z_box, &w.dz_box);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    /// `n_g` scenario cones and one demand cone (n_g = 4: remainder tiles only; 11: one full
    /// tile, then the demand cone at lane 3 of the second; 16: two full tiles).
    fn tiny_problem(with_p: bool, n_g: usize) -> ScaledProblem {
        let h = 3;
        let mut sd = 5u64;
        let nc = n_g + 1;
        let d: Vec<f64> = (0..nc * h).map(|_| lcg(&mut sd)).collect();
        let p = with_p.then(|| {
            let b = DMatrix::from_fn(h, h, |_, _| lcg(&mut sd));
            &b * b.transpose()
        });
        ScaledProblem {
            h,
            g: 0.36,
            lo: vec![-1.0; h],
            hi: vec![2.0; h],
            p,
            q: (0..h).map(|_| lcg(&mut sd)).collect(),
            n_g,
            n_i: 1,
            d,
            sigma: (0..nc)
                .map(|c| if c % 2 == 0 { 1.0 } else { -1.0 })
                .collect(),
            weight: (0..nc).map(|c| if c < n_g { 1.0 } else { 3.0 }).collect(),
        }
    }

    /// Cone `c` of a (head, tail) pair as one vector `(x₀, x₁)`.
    fn get(x0: &[f64], x1: &[f64], nc: usize, c: usize) -> Vec<f64> {
        let h = x1.len() / nc.div_ceil(LANES) / LANES;
        let mut out = vec![x0[c]];
        out.extend((0..h).map(|i| x1[tail_base(c, h) + i * LANES]));
        out
    }

    /// Writes cone `c` of a (head, tail) pair from one vector `(x₀, x₁)`.
    fn put(x0: &mut [f64], x1: &mut [f64], nc: usize, c: usize, x: &[f64]) {
        let h = x1.len() / nc.div_ceil(LANES) / LANES;
        x0[c] = x[0];
        for i in 0..h {
            x1[tail_base(c, h) + i * LANES] = x[1 + i];
        }
    }

    /// Cone `c`'s slack `(s₀, s₁)` as stored.
    fn slack(ipm: &Ipm<'_>, c: usize) -> Vec<f64> {
        let (h, pb, w) = (ipm.pb.h, ipm.pb, &*ipm.w);
        let _ = pb;
        let mut s = vec![w.s0[c]];
        s.extend((0..h).map(|i| w.s1[tail_base(c, h) + i * LANES]));
        s
    }

    /// Cone `c`'s slack direction `(ds₀, σ_c M_c du)` (`gdu` must be `G du`).
    fn slack_step(ipm: &Ipm<'_>, c: usize) -> Vec<f64> {
        let (h, pb, w) = (ipm.pb.h, ipm.pb, &*ipm.w);
        let m = if c < pb.n_g { &w.gdu } else { &w.du };
        let mut ds = vec![w.ds0[c]];
        ds.extend((0..h).map(|i| pb.sigma[c] * m[i]));
        ds
    }

    /// Random strictly interior s, z (cones and box).
    fn random_interior(ipm: &mut Ipm<'_>, seed: u64) {
        let (h, nc) = (ipm.pb.h, ipm.pb.n_cones());
        let mut sd = seed;
        // A random u; the slack tails are then set to d + σ M u, the heads above their norm.
        for i in 0..h {
            ipm.w.u[i] = lcg(&mut sd);
        }
        ipm.set_slack_tails();
        for c in 0..nc {
            let s = slack(ipm, c);
            ipm.w.s0[c] = soc::dot(&s[1..], &s[1..]).sqrt() + 0.3 + lcg(&mut sd).abs();
            let mut z: Vec<f64> = (0..=h).map(|_| lcg(&mut sd)).collect();
            z[0] = soc::dot(&z[1..], &z[1..]).sqrt() + 0.2 + lcg(&mut sd).abs();
            put(&mut ipm.w.z0, &mut ipm.w.z1, nc, c, &z);
        }
        for i in 0..2 * h {
            ipm.w.s_box[i] = 0.5 + lcg(&mut sd).abs();
            ipm.w.z_box[i] = 0.5 + lcg(&mut sd).abs();
        }
    }

    /// The fused all-cone passes (`scale`, `corrector_rhs`, `max_step`) equal the
    /// one-cone kernels of `soc` applied cone by cone.
    #[test]
    fn fused_passes_match_the_cone_kernels() {
        for n_g in [4, 11, 16] {
            fused_passes_case(n_g);
        }
    }

    fn fused_passes_case(n_g: usize) {
        let pb = tiny_problem(false, n_g);
        let st = StructuredSettings::default();
        let mut w = Workspace::default();
        let mut ipm = Ipm::new(&pb, &st, &mut w);
        let (h, m, nc) = (pb.h, pb.h + 1, pb.n_cones());
        random_interior(&mut ipm, 21);
        assert!(ipm.scale());
        // Random directions and residuals.
        let mut sd = 22u64;
        for x in ipm.w.ds0.iter_mut().chain(ipm.w.du.iter_mut()) {
            *x = lcg(&mut sd);
        }
        g_apply(pb.g, &ipm.w.du, &mut ipm.w.gdu);
        for c in 0..nc {
            let dz: Vec<f64> = (0..m).map(|_| lcg(&mut sd)).collect();
            put(&mut ipm.w.dz0, &mut ipm.w.dz1, nc, c, &dz); // real lanes only, not padding
        }
        for x in ipm.w.r0.iter_mut() {
            *x = lcg(&mut sd);
        }
        for x in ipm.w.ds_box.iter_mut().chain(ipm.w.dz_box.iter_mut()) {
            *x = lcg(&mut sd);
        }
        let sigma_mu = 0.37;
        ipm.corrector_rhs(sigma_mu);
        let alpha = ipm.max_step();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-11 * (1.0 + a.abs().max(b.abs()));
        let mut alpha_ref = f64::INFINITY;
        for c in 0..nc {
            let w = &*ipm.w;
            let (s, z) = (slack(&ipm, c), get(&w.z0, &w.z1, nc, c));
            let mut v = vec![0.0; m];
            let beta = soc::nt_scaling(&s, &z, &mut v).expect("interior");
            assert!(close(beta, w.beta[c]));
            let vv = get(&w.v0, &w.v1, nc, c);
            let mut lam = vec![0.0; m];
            soc::w_apply(beta, &v, &z, &mut lam);
            let lam_f = get(&w.lam0, &w.lam1, nc, c);
            for i in 0..m {
                assert!(close(v[i], vv[i]) && close(lam[i], lam_f[i]));
            }
            let (ds, dz) = (slack_step(&ipm, c), get(&w.dz0, &w.dz1, nc, c));
            let (mut a1, mut a2, mut corr, mut ll, mut xi, mut wxi) = (
                vec![0.0; m],
                vec![0.0; m],
                vec![0.0; m],
                vec![0.0; m],
                vec![0.0; m],
                vec![0.0; m],
            );
            soc::winv_apply(beta, &v, &ds, &mut a1);
            soc::w_apply(beta, &v, &dz, &mut a2);
            soc::jordan_prod(&a1, &a2, &mut corr);
            soc::jordan_prod(&lam, &lam, &mut ll);
            for i in 0..m {
                ll[i] = -ll[i] - corr[i];
            }
            ll[0] += sigma_mu;
            soc::jordan_div(&lam, &ll, &mut xi);
            soc::w_apply(beta, &v, &xi, &mut wxi);
            let mut r = vec![0.0; m]; // r₁ taken as 0 by the method (see Workspace)
            r[0] = w.r0[c];
            let bz = get(&w.bz0, &w.bz1, nc, c);
            for i in 0..m {
                assert!(
                    close(bz[i], -r[i] - wxi[i]),
                    "cone {c} entry {i}: {} vs {}",
                    bz[i],
                    -r[i] - wxi[i]
                );
            }
            alpha_ref = alpha_ref
                .min(soc::max_step(&s, &ds))
                .min(soc::max_step(&z, &dz));
        }
        for i in 0..2 * h {
            let w = &*ipm.w;
            if w.ds_box[i] < 0.0 {
                alpha_ref = alpha_ref.min(-w.s_box[i] / w.ds_box[i]);
            }
            if w.dz_box[i] < 0.0 {
                alpha_ref = alpha_ref.min(-w.z_box[i] / w.dz_box[i]);
            }
        }
        assert!(close(alpha, alpha_ref), "{alpha} vs {alpha_ref}");
    }

    /// The reduced solve equals a dense solve of [P̂ Aᵀ; A −WᵀW][dx; dz] = [bx; bz].
    #[test]
    fn reduced_solve_matches_dense_kkt() {
        for (with_p, n_g) in [(false, 4), (true, 4), (false, 11), (true, 16)] {
            let pb = tiny_problem(with_p, n_g);
            let st = StructuredSettings::default();
            let mut w = Workspace::default();
            let mut ipm = Ipm::new(&pb, &st, &mut w);
            let (h, m, nc) = (pb.h, pb.h + 1, pb.n_cones());
            random_interior(&mut ipm, 11);
            let mut sd = 12u64;
            assert!(ipm.scale());
            let red = ipm.factor().expect("factor");
            // Right-hand side.
            let nx = h + nc;
            let nz = 2 * h + nc * m;
            let rhs: Vec<f64> = (0..nx + nz).map(|_| lcg(&mut sd)).collect();
            ipm.w.rx_u.copy_from_slice(&rhs[..h]);
            ipm.w.rx_t.copy_from_slice(&rhs[h..nx]);
            ipm.w.bz_box.copy_from_slice(&rhs[nx..nx + 2 * h]);
            for c in 0..nc {
                put(
                    &mut ipm.w.bz0,
                    &mut ipm.w.bz1,
                    nc,
                    c,
                    &rhs[nx + 2 * h + c * m..][..m],
                );
            }
            assert!(ipm.solve(&red, 1.0));
            // Dense system.
            let mut a = DMatrix::<f64>::zeros(nz, nx);
            for i in 0..h {
                a[(i, i)] = 1.0;
                a[(h + i, i)] = -1.0;
            }
            for c in 0..nc {
                let r0 = 2 * h + c * m;
                a[(r0, h + c)] = -1.0;
                for i in 0..h {
                    if c < pb.n_g {
                        for j in 0..=i {
                            a[(r0 + 1 + i, j)] = -pb.sigma[c] * pb.g;
                        }
                    } else {
                        a[(r0 + 1 + i, i)] = -pb.sigma[c];
                    }
                }
            }
            let mut wtw = DMatrix::<f64>::zeros(nz, nz);
            for i in 0..2 * h {
                wtw[(i, i)] = ipm.w.s_box[i] / ipm.w.z_box[i];
            }
            for c in 0..nc {
                let r0 = 2 * h + c * m;
                let v = &get(&ipm.w.v0, &ipm.w.v1, nc, c);
                for j in 0..m {
                    let mut e = vec![0.0; m];
                    e[j] = 1.0;
                    let mut t = vec![0.0; m];
                    let mut t2 = vec![0.0; m];
                    soc::w_apply(ipm.w.beta[c], v, &e, &mut t);
                    soc::w_apply(ipm.w.beta[c], v, &t, &mut t2);
                    for i in 0..m {
                        wtw[(r0 + i, r0 + j)] = t2[i];
                    }
                }
            }
            let mut kkt = DMatrix::<f64>::zeros(nx + nz, nx + nz);
            if let Some(p) = &pb.p {
                kkt.view_mut((0, 0), (h, h)).copy_from(p);
            }
            kkt.view_mut((0, nx), (nx, nz)).copy_from(&a.transpose());
            kkt.view_mut((nx, 0), (nz, nx)).copy_from(&a);
            kkt.view_mut((nx, nx), (nz, nz)).copy_from(&(-wtw));
            let sol = kkt
                .lu()
                .solve(&DVector::from_vec(rhs))
                .expect("dense solve");
            let mut err: f64 = 0.0;
            for i in 0..h {
                err = err.max((sol[i] - ipm.w.du[i]).abs());
            }
            for c in 0..nc {
                err = err.max((sol[h + c] - ipm.w.dt[c]).abs());
            }
            for i in 0..2 * h {
                err = err.max((sol[nx + i] - ipm.w.dz_box[i]).abs());
            }
            for c in 0..nc {
                let dz = get(&ipm.w.dz0, &ipm.w.dz1, nc, c);
                for i in 0..m {
                    err = err.max((sol[nx + 2 * h + c * m + i] - dz[i]).abs());
                }
            }
            assert!(
                err < 1e-9,
                "max difference {err} (with_p = {with_p}, n_g = {n_g})"
            );
        }
    }
}
