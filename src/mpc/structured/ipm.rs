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
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    m: usize,
    nc: usize,
    // iterate
    u: Vec<f64>,
    t: Vec<f64>,
    s_box: Vec<f64>,
    z_box: Vec<f64>,
    s: Vec<f64>,
    z: Vec<f64>,
    // scaling
    beta: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    lam: Vec<f64>,
    lam_box: Vec<f64>,
    // residuals
    r_u: Vec<f64>,
    r_t: Vec<f64>,
    r_box: Vec<f64>,
    r_soc: Vec<f64>,
    // right-hand sides / directions
    bz: Vec<f64>,
    bz_box: Vec<f64>,
    xi: Vec<f64>,
    xi_box: Vec<f64>,
    du: Vec<f64>,
    dt: Vec<f64>,
    dz: Vec<f64>,
    dz_box: Vec<f64>,
    ds: Vec<f64>,
    ds_box: Vec<f64>,
    corr: Vec<f64>,
    corr_box: Vec<f64>,
    tau: Vec<f64>,
    rx_u: Vec<f64>,
    rx_t: Vec<f64>,
    du_keep: Vec<f64>,
    dt_keep: Vec<f64>,
    dz_keep: Vec<f64>,
    dz_box_keep: Vec<f64>,
    // H-vectors
    gu: Vec<f64>,
    acc: Vec<f64>,
    // Schur complement columns (H × n_g), column-major
    vs: Vec<f64>,
}

impl Workspace {
    fn resize(&mut self, h: usize, nc: usize) {
        let m = h + 1;
        self.m = m;
        self.nc = nc;
        let n = nc * m;
        for v in [
            &mut self.s,
            &mut self.z,
            &mut self.v,
            &mut self.lam,
            &mut self.r_soc,
            &mut self.bz,
            &mut self.xi,
            &mut self.dz,
            &mut self.ds,
            &mut self.corr,
            &mut self.dz_keep,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
        for v in [
            &mut self.t,
            &mut self.beta,
            &mut self.a,
            &mut self.r_t,
            &mut self.dt,
            &mut self.tau,
            &mut self.rx_t,
            &mut self.dt_keep,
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
            &mut self.corr_box,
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
            &mut self.acc,
            &mut self.rx_u,
            &mut self.du_keep,
        ] {
            v.clear();
            v.resize(h, 0.0);
        }
        self.vs.clear();
        self.vs.resize(h * nc, 0.0);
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
    /// Wraps a problem and a workspace (resized here if needed).
    pub fn new(
        pb: &'a ScaledProblem,
        settings: &'a StructuredSettings,
        w: &'a mut Workspace,
    ) -> Self {
        if w.m != pb.h + 1 || w.nc != pb.n_cones() || w.u.len() != pb.h {
            w.resize(pb.h, pb.n_cones());
        }
        Ipm {
            pb,
            settings,
            w,
            warm: None,
        }
    }

    /// Sets all scalings to the identity (used for the initial point).
    fn identity_scaling(&mut self) {
        let m = self.w.m;
        for c in 0..self.w.nc {
            self.w.beta[c] = 1.0;
            self.w.a[c] = 0.0;
            let v = &mut self.w.v[c * m..(c + 1) * m];
            v.fill(0.0);
            v[0] = 1.0;
        }
        self.w.lam_box.fill(1.0);
    }

    /// Builds and factorises `P + D_hi + D_lo + Σ B_cᵀX_cB_c` (see the module docs).
    fn factor(&mut self) -> Option<Reduced> {
        let h = self.pb.h;
        let m = self.w.m;
        let n_g = self.pb.n_g;
        // N = Σ_{scenario c} X̄_c = (Σ 1/β²) I − V Vᵀ with columns √κ_c/β_c · v₁.
        let mut diag_sum = 0.0;
        for c in 0..n_g {
            let b2 = 1.0 / (self.w.beta[c] * self.w.beta[c]);
            let a = self.w.a[c];
            let kappa = 8.0 * (1.0 + a) / (1.0 + 8.0 * a * (1.0 + a));
            diag_sum += b2;
            let f = (kappa * b2).sqrt();
            let v1 = &self.w.v[c * m + 1..(c + 1) * m];
            let col = &mut self.w.vs[c * h..(c + 1) * h];
            for (o, vi) in col.iter_mut().zip(v1) {
                *o = f * vi;
            }
        }
        let mut nmat = DMatrix::<f64>::zeros(h, h);
        if n_g > 0 {
            let vmat = nalgebra::DMatrixView::from_slice(&self.w.vs[..h * n_g], h, n_g);
            nmat.gemm(-1.0, &vmat, &vmat.transpose(), 0.0);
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
        for c in n_g..self.pb.n_cones() {
            let b2 = 1.0 / (self.w.beta[c] * self.w.beta[c]);
            let a = self.w.a[c];
            let kappa = 8.0 * (1.0 + a) / (1.0 + 8.0 * a * (1.0 + a));
            let v1 = &self.w.v[c * m + 1..(c + 1) * m];
            for j in 0..h {
                for i in 0..h {
                    mmat[(i, j)] -= kappa * b2 * v1[i] * v1[j];
                }
                mmat[(j, j)] += b2;
            }
        }
        // Box: D = z/s.
        for i in 0..h {
            mmat[(i, i)] +=
                self.w.z_box[i] / self.w.s_box[i] + self.w.z_box[h + i] / self.w.s_box[h + i];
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
    /// `(rx_u, rx_t, bz_box, bz)` of the workspace (`bz = 0` if `zero_bz`), writing
    /// `du, dt, dz_box, dz`.
    fn solve_once(&mut self, red: &Reduced, zero_bz: bool) -> bool {
        let h = self.pb.h;
        let m = self.w.m;
        let w = &mut *self.w;
        let zb = if zero_bz { 0.0 } else { 1.0 };
        w.dt.copy_from_slice(&w.rx_t);
        // rhs_u = bx_u + D_hi bz_hi − D_lo bz_lo − Σ B_cᵀ ρ_c
        for i in 0..h {
            let dhi = w.z_box[i] / w.s_box[i];
            let dlo = w.z_box[h + i] / w.s_box[h + i];
            w.du[i] = w.rx_u[i] + zb * (dhi * w.bz_box[i] - dlo * w.bz_box[h + i]);
        }
        w.acc.fill(0.0);
        let mut acc_i = vec![0.0; h];
        for c in 0..self.pb.n_cones() {
            let beta = w.beta[c];
            let a = w.a[c];
            let v = &w.v[c * m..(c + 1) * m];
            let bz = &w.bz[c * m..(c + 1) * m];
            let v0 = v[0];
            let ib2 = 1.0 / (beta * beta);
            let h0 = (1.0 + 8.0 * a * (1.0 + a)) * ib2;
            let n2 = v0 * v0 + a;
            let eta_h = -4.0 * n2 * v0 * ib2; // h̄ = η_h v₁
            let (bz0, p) = if zero_bz {
                (0.0, 0.0)
            } else {
                (bz[0], soc::dot(&v[1..], &bz[1..]))
            };
            let hbz = h0 * bz0 + eta_h * p;
            let tau = (w.dt[c] - hbz) / h0;
            w.tau[c] = tau;
            let (_, c1) = soc::hinv_coeffs(v0, a, bz0, p);
            // ρ̄ = (1/β²) bz₁ + ((c₁/β²) + η_h τ) v₁, weighted by σ
            let sg = self.pb.sigma[c];
            let cb = zb * sg * ib2;
            let cv = sg * (c1 * ib2 + eta_h * tau);
            let target = if c < self.pb.n_g {
                &mut w.acc
            } else {
                &mut acc_i
            };
            for i in 0..h {
                target[i] += cb * bz[1 + i] + cv * v[1 + i];
            }
        }
        gt_apply_in_place(self.pb.g, &mut w.acc);
        for i in 0..h {
            w.du[i] -= w.acc[i] + acc_i[i];
        }
        let mut rhs = DVector::from_column_slice(&w.du);
        red.chol.solve_mut(&mut rhs);
        if rhs.iter().any(|x| !x.is_finite()) {
            return false;
        }
        w.du.copy_from_slice(rhs.as_slice());
        // G du
        let mut gdu = vec![0.0; h];
        g_apply(self.pb.g, &w.du, &mut gdu);
        let mut y = vec![0.0; m];
        for c in 0..self.pb.n_cones() {
            let beta = w.beta[c];
            let a = w.a[c];
            let v = &w.v[c * m..(c + 1) * m];
            let ib2 = 1.0 / (beta * beta);
            let h0 = (1.0 + 8.0 * a * (1.0 + a)) * ib2;
            let v0 = v[0];
            let n2 = v0 * v0 + a;
            let eta_h = -4.0 * n2 * v0 * ib2;
            let sg = self.pb.sigma[c];
            let mdu: &[f64] = if c < self.pb.n_g { &gdu } else { &w.du };
            let vm = soc::dot(&v[1..], mdu);
            let dt = w.tau[c] - sg * eta_h * vm / h0;
            w.dt[c] = dt;
            let bz = &w.bz[c * m..(c + 1) * m];
            y[0] = -dt - zb * bz[0];
            for i in 0..h {
                y[1 + i] = -sg * mdu[i] - zb * bz[1 + i];
            }
            soc::hinv_apply(beta, v, a, &y, &mut w.dz[c * m..(c + 1) * m]);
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
    fn dual_row_error(&mut self) -> f64 {
        let h = self.pb.h;
        let m = self.w.m;
        let pb = self.pb;
        let w = &mut *self.w;
        let mut err: f64 = 0.0;
        w.acc.fill(0.0);
        let mut acc_i = vec![0.0; h];
        for c in 0..w.nc {
            let dz = &w.dz[c * m..(c + 1) * m];
            w.rx_t[c] += dz[0];
            err = err.max(w.rx_t[c].abs());
            let sg = pb.sigma[c];
            let target = if c < pb.n_g { &mut w.acc } else { &mut acc_i };
            for i in 0..h {
                target[i] += sg * dz[1 + i];
            }
        }
        gt_apply_in_place(pb.g, &mut w.acc);
        for i in 0..h {
            let mut pdu = 0.0;
            if let Some(p) = &pb.p {
                for j in 0..h {
                    pdu += p[(i, j)] * w.du[j];
                }
            }
            w.rx_u[i] -= pdu + w.dz_box[i] - w.dz_box[h + i] - w.acc[i] - acc_i[i];
            err = err.max(w.rx_u[i].abs());
        }
        err
    }

    /// [`Self::solve_once`] followed by up to `refine_steps` steps of iterative refinement of
    /// the dual row (the primal row is enforced exactly through `ds`, see
    /// [`Self::recover_ds`]). Keeps `rx_u, rx_t, bz, bz_box` intact.
    ///
    /// Refinement stops once the error is below `tol_feas·max(1, ‖c‖∞)/100`: a step along
    /// such a direction leaves a dual residual two orders below the stopping tolerance.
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
            w.dz_keep.copy_from_slice(&w.dz);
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
            for (x, k) in w.dz.iter_mut().zip(&w.dz_keep) {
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

    /// Residuals at the current iterate; returns (pres, dres, pcost, gap).
    fn residuals(&mut self) -> (f64, f64, f64, f64) {
        let h = self.pb.h;
        let m = self.w.m;
        let pb = self.pb;
        let w = &mut *self.w;
        g_apply(pb.g, &w.u, &mut w.gu);
        let mut pinf: f64 = 0.0;
        let mut bnorm: f64 = 0.0;
        // box: r = s + Ax − b
        for i in 0..h {
            w.r_box[i] = w.s_box[i] + w.u[i] - pb.hi[i];
            w.r_box[h + i] = w.s_box[h + i] - w.u[i] + pb.lo[i];
            pinf = pinf.max(w.r_box[i].abs()).max(w.r_box[h + i].abs());
            bnorm = bnorm.max(pb.hi[i].abs()).max(pb.lo[i].abs());
        }
        // dual: r_u = Pu + q + z_hi − z_lo − Σ σ M'z̄
        w.acc.fill(0.0);
        let mut acc_i = vec![0.0; h];
        let mut pcost = 0.0;
        let mut gap = 0.0;
        let mut dinf: f64 = 0.0;
        let mut cnorm: f64 = 0.0;
        for c in 0..pb.n_cones() {
            let s = &w.s[c * m..(c + 1) * m];
            let z = &w.z[c * m..(c + 1) * m];
            let r = &mut w.r_soc[c * m..(c + 1) * m];
            let d = &pb.d[c * h..(c + 1) * h];
            let sg = pb.sigma[c];
            let mu: &[f64] = if c < pb.n_g { &w.gu } else { &w.u };
            r[0] = s[0] - w.t[c];
            pinf = pinf.max(r[0].abs());
            for i in 0..h {
                let ri = s[1 + i] - (d[i] + sg * mu[i]);
                r[1 + i] = ri;
                pinf = pinf.max(ri.abs());
                bnorm = bnorm.max(d[i].abs());
            }
            let target = if c < pb.n_g { &mut w.acc } else { &mut acc_i };
            for i in 0..h {
                target[i] += sg * z[1 + i];
            }
            w.r_t[c] = pb.weight[c] - z[0];
            dinf = dinf.max(w.r_t[c].abs());
            cnorm = cnorm.max(pb.weight[c].abs());
            pcost += pb.weight[c] * w.t[c];
            gap += soc::dot(s, z);
        }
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
            w.r_u[i] = pu[i] + pb.q[i] + w.z_box[i] - w.z_box[h + i] - w.acc[i] - acc_i[i];
            dinf = dinf.max(w.r_u[i].abs());
            cnorm = cnorm.max(pb.q[i].abs());
            pcost += pb.q[i] * w.u[i] + 0.5 * pu[i] * w.u[i];
            gap += w.s_box[i] * w.z_box[i] + w.s_box[h + i] * w.z_box[h + i];
        }
        (pinf / bnorm.max(1.0), dinf / cnorm.max(1.0), pcost, gap)
    }

    /// NT scalings of every cone and λ = W z. False if an iterate left the interior.
    fn scale(&mut self) -> bool {
        let m = self.w.m;
        let h = self.pb.h;
        let w = &mut *self.w;
        for c in 0..w.nc {
            let rng = c * m..(c + 1) * m;
            let Some(beta) =
                soc::nt_scaling(&w.s[rng.clone()], &w.z[rng.clone()], &mut w.v[rng.clone()])
            else {
                return false;
            };
            w.beta[c] = beta;
            w.a[c] = soc::dot(&w.v[c * m + 1..(c + 1) * m], &w.v[c * m + 1..(c + 1) * m]);
            soc::w_apply(beta, &w.v[rng.clone()], &w.z[rng.clone()], &mut w.lam[rng]);
        }
        for i in 0..2 * h {
            if !(w.s_box[i] > 0.0 && w.z_box[i] > 0.0) {
                return false;
            }
            w.lam_box[i] = (w.s_box[i] * w.z_box[i]).sqrt();
        }
        true
    }

    /// Given ξ (= λ⧵r_s) in `xi`/`xi_box` and the residual part of bz already in `bz`/`bz_box`,
    /// subtracts W ξ from bz.
    fn bz_minus_w_xi(&mut self) {
        let m = self.w.m;
        let h = self.pb.h;
        let w = &mut *self.w;
        let mut tmp = vec![0.0; m];
        for c in 0..w.nc {
            let rng = c * m..(c + 1) * m;
            soc::w_apply(w.beta[c], &w.v[rng.clone()], &w.xi[rng.clone()], &mut tmp);
            for (b, t) in w.bz[rng].iter_mut().zip(&tmp) {
                *b -= t;
            }
        }
        for i in 0..2 * h {
            let wi = (w.s_box[i] / w.z_box[i]).sqrt();
            w.bz_box[i] -= wi * w.xi_box[i];
        }
    }

    /// `ds` from the primal row of the Newton system, `A dx + ds = −r_z`:
    /// `ds_c = (dt_c − r_{c,0}, σ_c M_c du − r_{c,1})`, `ds_hi = −r_hi − du`,
    /// `ds_lo = −r_lo + du`. (The algebraically equal `ds = W(ξ − W dz)` cancels
    /// catastrophically once `W` is ill-conditioned near the optimum.)
    fn recover_ds(&mut self) {
        let m = self.w.m;
        let h = self.pb.h;
        let pb = self.pb;
        let w = &mut *self.w;
        g_apply(pb.g, &w.du, &mut w.acc);
        for c in 0..w.nc {
            let sg = pb.sigma[c];
            let mdu: &[f64] = if c < pb.n_g { &w.acc } else { &w.du };
            let r = &w.r_soc[c * m..(c + 1) * m];
            let ds = &mut w.ds[c * m..(c + 1) * m];
            ds[0] = w.dt[c] - r[0];
            for i in 0..h {
                ds[1 + i] = sg * mdu[i] - r[1 + i];
            }
        }
        for i in 0..h {
            w.ds_box[i] = -w.r_box[i] - w.du[i];
            w.ds_box[h + i] = -w.r_box[h + i] + w.du[i];
        }
    }

    /// Largest step in (ds, dz) keeping s, z in the cone.
    fn max_step(&self) -> f64 {
        let m = self.w.m;
        let w = &*self.w;
        let mut alpha = f64::INFINITY;
        for c in 0..w.nc {
            let rng = c * m..(c + 1) * m;
            alpha = alpha
                .min(soc::max_step(&w.s[rng.clone()], &w.ds[rng.clone()]))
                .min(soc::max_step(&w.z[rng.clone()], &w.dz[rng]));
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

    /// Loads bx = −r_x and bz = −r_z into the solve inputs.
    fn load_neg_residuals(&mut self) {
        let w = &mut *self.w;
        for (d, r) in w.rx_u.iter_mut().zip(&w.r_u) {
            *d = -r;
        }
        for (d, r) in w.rx_t.iter_mut().zip(&w.r_t) {
            *d = -r;
        }
        for (d, r) in w.bz.iter_mut().zip(&w.r_soc) {
            *d = -r;
        }
        for (d, r) in w.bz_box.iter_mut().zip(&w.r_box) {
            *d = -r;
        }
    }

    /// Initial point: solve the system with W = I for (x, ẑ), set ŝ = −ẑ, then shift both
    /// into the interior by (1 + max violation)·e.
    fn initial_point(&mut self) -> bool {
        let h = self.pb.h;
        let m = self.w.m;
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
                w.bz[c * m] = 0.0;
                w.bz[c * m + 1..(c + 1) * m].copy_from_slice(&pb.d[c * h..(c + 1) * h]);
            }
        }
        if !self.solve_once(&red, false) {
            return false;
        }
        let w = &mut *self.w;
        w.u.copy_from_slice(&w.du);
        w.t.copy_from_slice(&w.dt);
        // ŝ = −ẑ; z = ẑ.
        let mut viol_s: f64 = f64::NEG_INFINITY;
        let mut viol_z: f64 = f64::NEG_INFINITY;
        for c in 0..w.nc {
            let z = &w.dz[c * m..(c + 1) * m];
            let n1 = soc::dot(&z[1..], &z[1..]).sqrt();
            viol_s = viol_s.max(n1 + z[0]); // −ŝ₀ + ‖ŝ₁‖ with ŝ = −ẑ
            viol_z = viol_z.max(n1 - z[0]);
        }
        for i in 0..2 * h {
            viol_s = viol_s.max(w.dz_box[i]);
            viol_z = viol_z.max(-w.dz_box[i]);
        }
        let shift_s = if viol_s >= 0.0 { 1.0 + viol_s } else { 0.0 };
        let shift_z = if viol_z >= 0.0 { 1.0 + viol_z } else { 0.0 };
        for c in 0..w.nc {
            for i in 0..m {
                let zi = w.dz[c * m + i];
                let e = if i == 0 { 1.0 } else { 0.0 };
                w.s[c * m + i] = -zi + shift_s * e;
                w.z[c * m + i] = zi + shift_z * e;
            }
        }
        for i in 0..2 * h {
            w.s_box[i] = -w.dz_box[i] + shift_s;
            w.z_box[i] = w.dz_box[i] + shift_z;
        }
        w.s.iter().chain(&w.z).chain(&w.u).all(|x| x.is_finite())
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
    /// start. Used by the warm-start measurement only.
    fn warm_primal(&mut self, u_start: &[f64]) {
        let h = self.pb.h;
        let m = self.w.m;
        let pb = self.pb;
        let w = &mut *self.w;
        for i in 0..h {
            let margin = 0.01 * (pb.hi[i] - pb.lo[i]);
            w.u[i] = u_start[i].clamp(pb.lo[i] + margin, pb.hi[i] - margin);
            w.s_box[i] = pb.hi[i] - w.u[i];
            w.s_box[h + i] = w.u[i] - pb.lo[i];
        }
        g_apply(pb.g, &w.u, &mut w.gu);
        for c in 0..w.nc {
            let d = &pb.d[c * h..(c + 1) * h];
            let sg = pb.sigma[c];
            let mu: &[f64] = if c < pb.n_g { &w.gu } else { &w.u };
            let s = &mut w.s[c * m..(c + 1) * m];
            for i in 0..h {
                s[1 + i] = d[i] + sg * mu[i];
            }
            let t = soc::dot(&s[1..], &s[1..]).sqrt() + 1.0;
            s[0] = t;
            w.t[c] = t;
        }
    }

    /// Runs the interior-point iteration from the given primal start (see `warm_primal`).
    pub fn run_from(&mut self, u_start: &[f64]) -> IpmOutput {
        self.warm = Some(u_start.to_vec());
        self.run()
    }

    /// Runs the interior-point iteration.
    pub fn run(&mut self) -> IpmOutput {
        let h = self.pb.h;
        let m = self.w.m;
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
            self.load_neg_residuals();
            {
                let w = &mut *self.w;
                for (x, l) in w.xi.iter_mut().zip(&w.lam) {
                    *x = -l;
                }
                for (x, l) in w.xi_box.iter_mut().zip(&w.lam_box) {
                    *x = -l;
                }
            }
            self.bz_minus_w_xi();
            if !self.solve(&red, cnorm) {
                return fail(StructuredStatus::NumericalError, iter, self);
            }
            self.recover_ds();
            let alpha_aff = self.max_step().min(1.0);
            let sigma = (1.0 - alpha_aff).max(0.0).powi(3);

            // ---- Corrector: r_s = −λ∘λ − (W⁻¹ds_a)∘(W dz_a) + σμe.
            {
                let w = &mut *self.w;
                let mut a1 = vec![0.0; m];
                let mut a2 = vec![0.0; m];
                let mut ll = vec![0.0; m];
                for c in 0..w.nc {
                    let rng = c * m..(c + 1) * m;
                    let v = &w.v[rng.clone()];
                    soc::winv_apply(w.beta[c], v, &w.ds[rng.clone()], &mut a1);
                    soc::w_apply(w.beta[c], v, &w.dz[rng.clone()], &mut a2);
                    soc::jordan_prod(&a1, &a2, &mut w.corr[rng.clone()]);
                    let lam = &w.lam[rng.clone()];
                    soc::jordan_prod(lam, lam, &mut ll);
                    for i in 0..m {
                        ll[i] = -ll[i] - w.corr[c * m + i];
                    }
                    ll[0] += sigma * mu;
                    soc::jordan_div(lam, &ll, &mut w.xi[rng]);
                }
                for i in 0..2 * h {
                    let wi = (w.s_box[i] / w.z_box[i]).sqrt();
                    let a1 = w.ds_box[i] / wi;
                    let a2 = w.dz_box[i] * wi;
                    let l = w.lam_box[i];
                    let rs = -l * l - a1 * a2 + sigma * mu;
                    w.xi_box[i] = rs / l;
                }
            }
            self.load_neg_residuals();
            self.bz_minus_w_xi();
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
            for i in 0..h {
                w.u[i] += alpha * w.du[i];
            }
            for (x, d) in w.t.iter_mut().zip(&w.dt) {
                *x += alpha * d;
            }
            for (x, d) in w.s.iter_mut().zip(&w.ds) {
                *x += alpha * d;
            }
            for (x, d) in w.z.iter_mut().zip(&w.dz) {
                *x += alpha * d;
            }
            for (x, d) in w.s_box.iter_mut().zip(&w.ds_box) {
                *x += alpha * d;
            }
            for (x, d) in w.z_box.iter_mut().zip(&w.dz_box) {
                *x += alpha * d;
            }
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

    fn tiny_problem(with_p: bool) -> ScaledProblem {
        let h = 3;
        let mut sd = 5u64;
        let n_g = 4;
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
            sigma: vec![1.0, -1.0, 1.0, -1.0, 1.0],
            weight: vec![1.0, 1.0, 1.0, 1.0, 3.0],
        }
    }

    /// The reduced solve equals a dense solve of [P̂ Aᵀ; A −WᵀW][dx; dz] = [bx; bz].
    #[test]
    fn reduced_solve_matches_dense_kkt() {
        for with_p in [false, true] {
            let pb = tiny_problem(with_p);
            let st = StructuredSettings::default();
            let mut w = Workspace::default();
            let mut ipm = Ipm::new(&pb, &st, &mut w);
            let (h, m, nc) = (pb.h, pb.h + 1, pb.n_cones());
            let mut sd = 11u64;
            // Random interior s, z.
            for c in 0..nc {
                for i in 1..m {
                    ipm.w.s[c * m + i] = lcg(&mut sd);
                    ipm.w.z[c * m + i] = lcg(&mut sd);
                }
                let ns = soc::dot(
                    &ipm.w.s[c * m + 1..(c + 1) * m],
                    &ipm.w.s[c * m + 1..(c + 1) * m],
                );
                let nz = soc::dot(
                    &ipm.w.z[c * m + 1..(c + 1) * m],
                    &ipm.w.z[c * m + 1..(c + 1) * m],
                );
                ipm.w.s[c * m] = ns.sqrt() + 0.3 + lcg(&mut sd).abs();
                ipm.w.z[c * m] = nz.sqrt() + 0.2 + lcg(&mut sd).abs();
            }
            for i in 0..2 * h {
                ipm.w.s_box[i] = 0.5 + lcg(&mut sd).abs();
                ipm.w.z_box[i] = 0.5 + lcg(&mut sd).abs();
            }
            assert!(ipm.scale());
            let red = ipm.factor().expect("factor");
            // Right-hand side.
            let nx = h + nc;
            let nz = 2 * h + nc * m;
            let rhs: Vec<f64> = (0..nx + nz).map(|_| lcg(&mut sd)).collect();
            ipm.w.rx_u.copy_from_slice(&rhs[..h]);
            ipm.w.rx_t.copy_from_slice(&rhs[h..nx]);
            ipm.w.bz_box.copy_from_slice(&rhs[nx..nx + 2 * h]);
            ipm.w.bz.copy_from_slice(&rhs[nx + 2 * h..]);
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
                let v = &ipm.w.v[c * m..(c + 1) * m];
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
            for i in 0..nc * m {
                err = err.max((sol[nx + 2 * h + i] - ipm.w.dz[i]).abs());
            }
            assert!(err < 1e-9, "max difference {err} (with_p = {with_p})");
        }
    }
}
