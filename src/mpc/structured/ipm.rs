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

/// One Newton direction: `du` (and `G du`), the per-cone scalars `dt, dz₀, ds₀`, the
/// coefficient `kdz` that with `du` determines the tails (`dz₁ = (−σ M du − bz₁)/β² + kdz·v₁`,
/// `ds₁ = σ M du`), and the box parts.
#[derive(Debug, Clone, Default)]
struct Direction {
    du: Vec<f64>,
    m: Vec<f64>,
    dt: Vec<f64>,
    dz0: Vec<f64>,
    ds0: Vec<f64>,
    kdz: Vec<f64>,
    dz_box: Vec<f64>,
    ds_box: Vec<f64>,
}

impl Direction {
    fn resize(&mut self, h: usize, nc: usize) {
        for (v, n) in [
            (&mut self.du, h),
            (&mut self.m, h),
            (&mut self.dt, nc),
            (&mut self.dz0, nc),
            (&mut self.ds0, nc),
            (&mut self.kdz, nc),
            (&mut self.dz_box, 2 * h),
            (&mut self.ds_box, 2 * h),
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
    }
}

/// Work arrays, sized once per (H, number of cones) and reused.
///
/// # What is stored per cone, and what is rebuilt
///
/// Only four tail matrices (`H` values per cone) are stored besides the data `d₁`: the
/// iterate `s₁, z₁`, the corrector's right-hand side `bz₁` and its direction `dz₁`. Every other
/// cone vector of an iteration is a combination of these and of H-vectors shared by all cones,
/// and is rebuilt row by row where it is used, from per-cone scalars:
///
/// - the NT scaling point `v₁ = vcs·s₁ − vcz·z₁` and `λ₁ = β(k5·v₁ + z₁)`;
/// - slack directions `ds₁ = σ M du` (`M du` is `G du` for the scenario cones, `du` for the
///   demand cone), from the primal row with `r₁ = 0`;
/// - the affine direction `dz₁ = (−σ M du − s₁)/β² + kdz·v₁` (its right-hand side is `bz₁ = s₁`).
///
/// An iteration then reads the tails in four fused passes (`Ipm::top_pass`,
/// `Ipm::direction_pass` twice, `Ipm::corrector_rhs`), where the previous code made about
/// fifty passes over nine stored tail matrices: at K = 9500 each is 3.6 MB, so the passes were
/// bound by memory bandwidth. The arithmetic of each rebuilt row is the formula that used to
/// produce the stored vector, so the rounding of the rows is unchanged.
///
/// The tails of `s` are stored and updated by `α ds₁`: rebuilding them as `d + σ M u` was
/// measured to fail near a cone's apex (the demand cone at `u = w` on a K = 1 instance),
/// where the sum cancels and loses the relative accuracy the stored iterate keeps. The
/// directions take `r₁ = s₁ − d − σ M u` as 0, so rounding drift in `s₁` is not corrected;
/// `Ipm::drift` measures it into the primal residual whenever the other stopping criteria
/// hold, so a drift that grew would show as a solve that does not converge (and the caller
/// falls back to Clarabel), never as a wrong plan.
///
/// # Layout (tiles of cones)
///
/// A cone vector `x_c = (x_{c,0}, x_{c,1}) ∈ R × R^H` is stored as a head array `x0[c]`
/// (length `nc`) and a tail matrix in tiles: `LANES` adjacent cones form a tile whose `H`
/// rows of `LANES` values are stored back to back (`tail_base`; the last tile is padded
/// with zeros). Every per-cone operation is then a loop over a tile's lanes, which the
/// compiler vectorises, with per-cone dot products accumulated in registers over the rows.
/// The row loops of a pass run back to back on one tile, which stays in L1 between them.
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
    // NT scaling W_c = β_c(2v_cv_cᵀ − J): v₁ = vcs·s₁ − vcz·z₁, a = ‖v₁‖², λ = W z with
    // λ₁ = β(k5·v₁ + z₁); ss, zz = ‖s₁‖², ‖z₁‖²; ll = ‖λ₁‖²
    beta: Vec<f64>,
    v0: Vec<f64>,
    vcs: Vec<f64>,
    vcz: Vec<f64>,
    a: Vec<f64>,
    k5: Vec<f64>,
    lam0: Vec<f64>,
    ss: Vec<f64>,
    zz: Vec<f64>,
    ll: Vec<f64>,
    lam_box: Vec<f64>,
    // Σ_{scenario c} 1/β_c² (the diagonal of the Schur complement's cone part)
    diag_sum: f64,
    // residuals
    r_u: Vec<f64>,
    r_t: Vec<f64>,
    r_box: Vec<f64>,
    r0: Vec<f64>,
    // right-hand side of a Newton system (bx_u, bx_t, bz_box, bz₀, bz₁)
    rx_u: Vec<f64>,
    rx_t: Vec<f64>,
    bz_box: Vec<f64>,
    bz0: Vec<f64>,
    bz1: Vec<f64>,
    // its per-cone elimination coefficients (`rhs_coeffs`)
    p: Vec<f64>,
    tau: Vec<f64>,
    eta_h: Vec<f64>,
    h0: Vec<f64>,
    kb: Vec<f64>,
    kv: Vec<f64>,
    // v₁ᵀds₁, v₁ᵀdz₁ of the affine direction (for the corrector)
    vds: Vec<f64>,
    vdz: Vec<f64>,
    // the affine and the combined direction; the corrector's dz₁ tails are stored in dz1
    aff: Direction,
    cor: Direction,
    dz1: Vec<f64>,
    // refinement: dual row errors, and the correction's du and G du
    ru_ref: Vec<f64>,
    rt_ref: Vec<f64>,
    dud: Vec<f64>,
    md: Vec<f64>,
    // H-vectors
    gu: Vec<f64>,
    acc: Vec<f64>,
    acc_i: Vec<f64>,
    // per-row lane accumulators of row sums (H rows), and a tile's rebuilt rows
    lanes: Vec<[f64; LANES]>,
    lanes2: Vec<[f64; LANES]>,
    scr_v: Vec<[f64; LANES]>,
    scr_x: Vec<[f64; LANES]>,
    // lane sums of the Schur complement's V Vᵀ (V with columns √κ_c/β_c·v_{c,1} over the
    // scenario cones; element (i, j ≤ i) at i·H + j); `polish`'s rank-one columns (nc × H);
    // the identity-map cones' v₁ (n_i × H)
    schur: Vec<[f64; LANES]>,
    vs: Vec<f64>,
    v_id: Vec<f64>,
}

impl Workspace {
    fn resize(&mut self, h: usize, nc: usize) {
        self.h = h;
        self.nc = nc;
        for v in [
            &mut self.d1,
            &mut self.s1,
            &mut self.z1,
            &mut self.bz1,
            &mut self.dz1,
        ] {
            v.clear();
            v.resize(tail_len(h, nc), 0.0);
        }
        self.vs.clear();
        self.vs.resize(nc * h, 0.0);
        self.schur.clear();
        self.schur.resize(h * h, [0.0; LANES]);
        self.v_id.clear();
        self.v_id.resize(nc * h, 0.0);
        for v in [
            &mut self.t,
            &mut self.s0,
            &mut self.z0,
            &mut self.beta,
            &mut self.v0,
            &mut self.vcs,
            &mut self.vcz,
            &mut self.a,
            &mut self.k5,
            &mut self.lam0,
            &mut self.ss,
            &mut self.zz,
            &mut self.ll,
            &mut self.r_t,
            &mut self.r0,
            &mut self.rx_t,
            &mut self.bz0,
            &mut self.p,
            &mut self.tau,
            &mut self.eta_h,
            &mut self.h0,
            &mut self.kb,
            &mut self.kv,
            &mut self.vds,
            &mut self.vdz,
            &mut self.rt_ref,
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
        ] {
            v.clear();
            v.resize(2 * h, 0.0);
        }
        for v in [
            &mut self.u,
            &mut self.r_u,
            &mut self.rx_u,
            &mut self.ru_ref,
            &mut self.dud,
            &mut self.md,
            &mut self.gu,
            &mut self.acc,
            &mut self.acc_i,
        ] {
            v.clear();
            v.resize(h, 0.0);
        }
        self.aff.resize(h, nc);
        self.cor.resize(h, nc);
        for v in [
            &mut self.lanes,
            &mut self.lanes2,
            &mut self.scr_v,
            &mut self.scr_x,
        ] {
            v.clear();
            v.resize(h, [0.0; LANES]);
        }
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

/// The two parts of the cones with the H-vector their map gives for `x`: the scenario cones
/// (`0..n_g`, map `G`: `gx = G x`) and the identity-map cones (`n_g..nc`: `x` itself). The
/// flag says which part it is.
#[inline(always)]
fn parts<'m>(
    n_g: usize,
    nc: usize,
    gx: &'m [f64],
    x: &'m [f64],
) -> [(std::ops::Range<usize>, &'m [f64], bool); 2] {
    [(0..n_g, gx, true), (n_g..nc, x, false)]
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

/// The `H` rows of the tile holding cone `c0`, each `LANES` values.
#[inline(always)]
fn rows(x: &[f64], c0: usize, h: usize) -> &[[f64; LANES]] {
    let start = (c0 / LANES) * LANES * h;
    x[start..start + LANES * h].as_chunks::<LANES>().0
}

/// Mutable [`rows`].
#[inline(always)]
fn rows_mut(x: &mut [f64], c0: usize, h: usize) -> &mut [[f64; LANES]] {
    let start = (c0 / LANES) * LANES * h;
    x[start..start + LANES * h].as_chunks_mut::<LANES>().0
}

/// The `L` lanes of a tile row that belong to the cones `c0..c0 + L`.
#[inline(always)]
fn get_lanes<const L: usize>(row: &[f64; LANES], c0: usize) -> [f64; L] {
    let o = if L == LANES { 0 } else { c0 % LANES };
    row[o..o + L].try_into().expect("lanes inside a tile row")
}

/// Writes the `L` lanes of cones `c0..c0 + L` into a tile row.
#[inline(always)]
fn set_lanes<const L: usize>(row: &mut [f64; LANES], c0: usize, x: [f64; L]) {
    let o = if L == LANES { 0 } else { c0 % LANES };
    row[o..o + L].copy_from_slice(&x);
}

/// The values of a per-cone array for cones `c0..c0 + L`.
#[inline(always)]
fn tile<const L: usize>(x: &[f64], c0: usize) -> [f64; L] {
    x[c0..c0 + L].try_into().expect("tile inside the cone array")
}

/// Adds `x` into the first `L` lane accumulators.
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

/// Marks the body of a loop over a tile's rows. LLVM's loop vectoriser otherwise vectorises
/// that loop across rows, with gathers of stride `LANES` (measured in the generated code,
/// `vgatherqpd`), instead of the lanes within each row (the SLP vectoriser's job once the
/// row loop stays scalar). An empty `asm!` with side effects is a call the loop vectoriser
/// cannot widen; it emits no instruction and, with `nomem`, lets every value stay in
/// registers.
#[inline(always)]
fn row_loop_barrier() {
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    // SAFETY: an empty assembly block: no instruction, no memory, stack or flags touched.
    unsafe {
        std::arch::asm!("", options(nomem, nostack, preserves_flags));
    }
}

/// One row of `v₁ = vcs·s₁ − vcz·z₁`.
#[inline(always)]
fn v_row<const L: usize>(s: &[f64; L], z: &[f64; L], vcs: &[f64; L], vcz: &[f64; L]) -> [f64; L] {
    let mut v = [0.0f64; L];
    for l in 0..L {
        v[l] = s[l] * vcs[l] - z[l] * vcz[l];
    }
    v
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

/// NT scaling of one cone from `s₀, z₀, ‖s₁‖², ‖z₁‖², s₁ᵀz₁` (the formulas of
/// [`soc::nt_scaling`]): returns `(v₀, β, vcs, vcz, interior)` with `v₁ = vcs·s₁ − vcz·z₁`.
/// Branch-free, so a tile's square roots and divisions vectorise.
#[inline(always)]
fn nt_coeffs(s0: f64, z0: f64, ss: f64, zz: f64, sz: f64) -> (f64, f64, f64, f64, bool) {
    let ns = ss.sqrt();
    let nz = zz.sqrt();
    let sres = (s0 - ns) * (s0 + ns);
    let zres = (z0 - nz) * (z0 + nz);
    let mut ok = sres > 0.0 && zres > 0.0 && s0 > 0.0 && z0 > 0.0;
    let sn = sres.sqrt();
    let zn = zres.sqrt();
    let szn = (s0 * z0 + sz) / (sn * zn);
    let gamma = ((1.0 + szn) * 0.5).max(0.0).sqrt();
    ok &= gamma > 0.0 && gamma.is_finite();
    let w0 = (s0 / sn + z0 / zn) / (2.0 * gamma);
    let root = (2.0 * (w0 + 1.0)).sqrt();
    let scale = 1.0 / root / (2.0 * gamma);
    let v0 = (w0 + 1.0) / root;
    let beta = (sn / zn).sqrt();
    ok &= beta.is_finite() && v0.is_finite();
    (v0, beta, scale / sn, scale / zn, ok)
}

/// Per-cone elimination coefficients of a right-hand side `(bx_t, bz₀, bz₁)` with
/// `p = v₁ᵀbz₁` (the module docs' `h₀ = e₀ᵀW⁻²e₀`, `h = η_h v₁` on the tail,
/// `τ = (bx_t − hᵀbz)/h₀`, and `ρ̄ = (1/β²) bz₁ + (c₁/β² + η_h τ) v₁`): returns
/// `(τ, η_h, h₀, kb, kv)` with `σ ρ̄ = kb·bz₁ + kv·v₁`. `zb = 0` drops bz.
#[inline(always)]
fn rhs_coeffs(
    v0: f64,
    a: f64,
    beta: f64,
    sg: f64,
    bx_t: f64,
    bz0: f64,
    p: f64,
    zb: f64,
) -> (f64, f64, f64, f64, f64) {
    let ib2 = 1.0 / (beta * beta);
    let h0 = (1.0 + 8.0 * a * (1.0 + a)) * ib2;
    let n2 = v0 * v0 + a;
    let eta_h = -4.0 * n2 * v0 * ib2;
    let bz0 = zb * bz0;
    let p = zb * p;
    let hbz = h0 * bz0 + eta_h * p;
    let tau = (bx_t - hbz) / h0;
    let (_, c1) = soc::hinv_coeffs(v0, a, bz0, p);
    (tau, eta_h, h0, zb * sg * ib2, sg * (c1 * ib2 + eta_h * tau))
}

/// Per-cone coefficients of one tile in [`Ipm::corrector_rhs`], from which a row of `v₁`,
/// `λ₁ = β(k5 v₁ + z₁)`, `a₁₁ = (k1 v₁ + ds₁)/β` and `a₂₁ = β(k2 v₁ + dz₁)` is rebuilt (`ds₁`,
/// `dz₁` those of the affine direction).
struct CorrectorTile<const L: usize> {
    sg: [f64; L],
    vcs: [f64; L],
    vcz: [f64; L],
    beta: [f64; L],
    ib: [f64; L],
    ib2: [f64; L],
    k5: [f64; L],
    kdz: [f64; L],
    k1: [f64; L],
    k2: [f64; L],
}

impl<const L: usize> CorrectorTile<L> {
    /// Row `(v₁, λ₁, a₁₁, a₂₁)` from the tile rows of `s₁, z₁` and `(M du_aff)_i`.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    fn row(
        &self,
        s_row: &[f64; LANES],
        z_row: &[f64; LANES],
        mi: f64,
        c0: usize,
    ) -> ([f64; L], [f64; L], [f64; L], [f64; L]) {
        let (s, z) = (get_lanes::<L>(s_row, c0), get_lanes::<L>(z_row, c0));
        let v = v_row(&s, &z, &self.vcs, &self.vcz);
        let (mut lam, mut a1, mut a2) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
        for l in 0..L {
            let ds = self.sg[l] * mi;
            let dz = self.ib2[l] * (-self.sg[l] * mi - s[l]) + self.kdz[l] * v[l];
            lam[l] = self.beta[l] * (self.k5[l] * v[l] + z[l]);
            a1[l] = (self.k1[l] * v[l] + ds) * self.ib[l];
            a2[l] = self.beta[l] * (self.k2[l] * v[l] + dz);
        }
        (v, lam, a1, a2)
    }
}

/// [`rhs_coeffs`] of one tile, stored to the workspace at once (so the per-lane loop that
/// computes them vectorises).
struct RhsTile<const L: usize> {
    tau: [f64; L],
    eta_h: [f64; L],
    h0: [f64; L],
    kb: [f64; L],
    kv: [f64; L],
}

impl<const L: usize> Default for RhsTile<L> {
    fn default() -> Self {
        RhsTile {
            tau: [0.0; L],
            eta_h: [0.0; L],
            h0: [0.0; L],
            kb: [0.0; L],
            kv: [0.0; L],
        }
    }
}

impl<const L: usize> RhsTile<L> {
    #[inline(always)]
    fn set(&mut self, l: usize, (tau, eta_h, h0, kb, kv): (f64, f64, f64, f64, f64)) {
        (self.tau[l], self.eta_h[l], self.h0[l], self.kb[l], self.kv[l]) = (tau, eta_h, h0, kb, kv);
    }

}

/// Stores an [`RhsTile`] and `p` of cones `c0..c0 + L` into the workspace's fields (a macro,
/// so that the other fields of the workspace may stay borrowed).
macro_rules! store_rhs {
    ($w:expr, $c0:expr, $rc:expr, $p:expr) => {{
        let (c0, rc) = ($c0, &$rc);
        let n = rc.tau.len();
        $w.tau[c0..c0 + n].copy_from_slice(&rc.tau);
        $w.eta_h[c0..c0 + n].copy_from_slice(&rc.eta_h);
        $w.h0[c0..c0 + n].copy_from_slice(&rc.h0);
        $w.kb[c0..c0 + n].copy_from_slice(&rc.kb);
        $w.kv[c0..c0 + n].copy_from_slice(&rc.kv);
        $w.p[c0..c0 + n].copy_from_slice($p);
    }};
}

/// The factorised reduced system of one iteration.
struct Reduced {
    chol: Cholesky<f64, Dyn>,
}

/// Which Newton system a direction pass serves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum System {
    /// The affine (predictor) direction: `bz₁ = s₁`, `dz₁` not stored (rebuilt from `kdz`).
    Predictor,
    /// The combined direction and the initial point: `bz₁` in `bz1`, `dz₁` written to `dz1`.
    Corrector,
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
        w.vcs.fill(0.0);
        w.vcz.fill(0.0);
        w.v_id.fill(0.0);
        w.lam_box.fill(1.0);
        w.diag_sum = self.pb.n_g as f64;
    }

    /// Builds and factorises `P + D_hi + D_lo + Σ B_cᵀX_cB_c` (see the module docs) from the
    /// `V Vᵀ` that [`Self::top_pass`] accumulated (`with_v = false` for the identity scaling,
    /// whose `v₁` vanish).
    #[inline(always)]
    fn factor(&mut self, with_v: bool) -> Option<Reduced> {
        let h = self.pb.h;
        let nc = self.w.nc;
        let n_g = self.pb.n_g;
        let w = &mut *self.w;
        // N = Σ_{scenario c} X̄_c = (Σ 1/β²) I − V Vᵀ, V (H × n_g) with columns √κ_c/β_c · v₁.
        let mut nmat = DMatrix::<f64>::zeros(h, h);
        if with_v {
            // −V Vᵀ from the lane sums of its lower triangle (accumulated by top_pass).
            for i in 0..h {
                for j in 0..=i {
                    let x: f64 = -w.schur[i * h + j].iter().sum::<f64>();
                    nmat[(i, j)] = x;
                    nmat[(j, i)] = x;
                }
            }
        }
        for i in 0..h {
            nmat[(i, i)] += w.diag_sum;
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
            let v = &w.v_id[(c - n_g) * h..(c - n_g + 1) * h];
            for j in 0..h {
                for i in 0..h {
                    mmat[(i, j)] -= kappa * b2 * v[i] * v[j];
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

    /// Right-hand side of a Newton system, standalone (the initial point, refinement steps and
    /// the tests; the predictor's and corrector's are fused into [`Self::top_pass`] and
    /// [`Self::corrector_rhs`]): `p_c = v₁ᵀbz₁`, [`rhs_coeffs`], and the row sums
    /// `Σ_c σ ρ̄_c` into `acc` (scenario cones, after `gLᵀ`) and `acc_i`. With `refine`, the
    /// right-hand side is the dual row error `(ru_ref, rt_ref)` with `bz = 0`; otherwise
    /// `(rx_t, bz0, bz1)`.
    #[inline(always)]
    fn rhs_pass(&mut self, refine: bool) {
        let (h, pb) = (self.pb.h, self.pb);
        let w = &mut *self.w;
        let nc = w.nc;
        let zb = if refine { 0.0 } else { 1.0 };
        let (s1_t, z1_t, bz1_t): (&[f64], &[f64], &[f64]) = (&w.s1, &w.z1, &w.bz1);
        let bx_t: &[f64] = if refine { &w.rt_ref } else { &w.rx_t };
        for (part, _, is_g) in parts(pb.n_g, nc, &[], &[]) {
            tiles!(part, |c0, L| {
                let (vcs, vcz) = (tile::<L>(&w.vcs, c0), tile::<L>(&w.vcz, c0));
                let (sr, zr, br) = (
                    &rows(s1_t, c0, h)[..h],
                    &rows(z1_t, c0, h)[..h],
                    &rows(bz1_t, c0, h)[..h],
                );
                let mut p = [0.0f64; L];
                if !refine {
                    for i in 0..h {
                        row_loop_barrier();
                        let (s, z) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                        let (v, b) = (v_row(&s, &z, &vcs, &vcz), get_lanes::<L>(&br[i], c0));
                        for l in 0..L {
                            p[l] += v[l] * b[l];
                        }
                    }
                }
                let (v0t, at, betat, sg) = (
                    tile::<L>(&w.v0, c0),
                    tile::<L>(&w.a, c0),
                    tile::<L>(&w.beta, c0),
                    tile::<L>(&pb.sigma, c0),
                );
                let (bxt, bz0t) = (tile::<L>(bx_t, c0), tile::<L>(&w.bz0, c0));
                let mut rc = RhsTile::<L>::default();
                for l in 0..L {
                    rc.set(l, rhs_coeffs(v0t[l], at[l], betat[l], sg[l], bxt[l], bz0t[l], p[l], zb));
                }
                store_rhs!(w, c0, rc, &p);
                let (kb, kv) = (rc.kb, rc.kv);
                let lanes = &mut w.lanes[..h];
                for i in 0..h {
                    row_loop_barrier();
                    let (s, z) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                    let (v, b) = (v_row(&s, &z, &vcs, &vcz), get_lanes::<L>(&br[i], c0));
                    let mut x = [0.0f64; L];
                    for l in 0..L {
                        x[l] = kv[l] * v[l] + kb[l] * b[l];
                    }
                    add_lanes(&mut lanes[i], x);
                }
            });
            fold_lanes(&mut w.lanes, if is_g { &mut w.acc } else { &mut w.acc_i });
        }
        gt_apply_in_place(pb.g, &mut w.acc);
    }

    /// Solves the reduced `H×H` system for the right-hand side whose row sums are in
    /// `acc, acc_i`: into the direction's `du` (or, with `refine`, the correction `dud`,
    /// added to it), and `G du` into its `m`. False if the solution is not finite.
    #[inline(always)]
    fn solve_reduced(&mut self, red: &Reduced, sys: System, refine: bool) -> bool {
        let (h, g) = (self.pb.h, self.pb.g);
        let w = &mut *self.w;
        let mut rhs = DVector::<f64>::zeros(h);
        for i in 0..h {
            rhs[i] = if refine {
                w.ru_ref[i]
            } else {
                let dhi = w.z_box[i] / w.s_box[i];
                let dlo = w.z_box[h + i] / w.s_box[h + i];
                w.rx_u[i] + dhi * w.bz_box[i] - dlo * w.bz_box[h + i]
            } - (w.acc[i] + w.acc_i[i]);
        }
        red.chol.solve_mut(&mut rhs);
        if rhs.iter().any(|x| !x.is_finite()) {
            return false;
        }
        let dir = match sys {
            System::Predictor => &mut w.aff,
            System::Corrector => &mut w.cor,
        };
        if refine {
            w.dud.copy_from_slice(rhs.as_slice());
            for (x, d) in dir.du.iter_mut().zip(&w.dud) {
                *x += d;
            }
        } else {
            dir.du.copy_from_slice(rhs.as_slice());
            w.dud.copy_from_slice(&dir.du);
        }
        g_apply(g, &w.dud, &mut w.md);
        g_apply(g, &dir.du, &mut dir.m);
        true
    }

    /// Back substitution of a solved `du` and the step length along the direction, in one pass
    /// over the tails. Per tile: `vm = v₁ᵀM du_δ` (`du_δ` = `dud`, the whole `du` or a
    /// refinement's correction), then the scalars `dt = τ − σ η_h vm/h₀`,
    /// `dz₀ = W⁻²`'s head and `kdz` (added to the direction's with `refine`, so that the
    /// direction is that of the refined `du`), `ds₀ = dt − r₀`; then the rows
    /// `dz₁ = (−σ M du − bz₁)/β² + kdz·v₁` (written to `dz1` for the corrector), their row sums
    /// `Σ σ dz₁` (the dual row check, into `acc, acc_i`), and the step-length dots
    /// `s₁ᵀds₁, ‖ds₁‖², z₁ᵀdz₁, ‖dz₁‖²` (for the predictor also `v₁ᵀds₁, v₁ᵀdz₁`). Returns the
    /// largest step keeping `s, z` in their cones ([`soc::max_step_scalars_branchless`] per
    /// cone, the box directly).
    #[inline(always)]
    fn direction_pass(&mut self, sys: System, refine: bool) -> f64 {
        let (h, pb) = (self.pb.h, self.pb);
        let w = &mut *self.w;
        let nc = w.nc;
        let pred = sys == System::Predictor;
        let zb = if refine { 0.0 } else { 1.0 };
        let (s1_t, z1_t): (&[f64], &[f64]) = (&w.s1, &w.z1);
        let bz1_t: &[f64] = if pred { &w.s1 } else { &w.bz1 };
        let dz1_t: &mut [f64] = &mut w.dz1;
        let dir = match sys {
            System::Predictor => &mut w.aff,
            System::Corrector => &mut w.cor,
        };
        let Direction {
            du,
            m,
            dt,
            dz0,
            ds0,
            kdz,
            dz_box,
            ds_box,
        } = dir;
        let mut alpha = f64::INFINITY;
        for (part, (m_tot, m_del), is_g) in [
            (0..pb.n_g, (&m[..], &w.md[..]), true),
            (pb.n_g..nc, (&du[..], &w.dud[..]), false),
        ] {
            let (m_tot, m_del) = (&m_tot[..h], &m_del[..h]);
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&pb.sigma, c0);
                let (vcs, vcz) = (tile::<L>(&w.vcs, c0), tile::<L>(&w.vcz, c0));
                let (sr, zr, br) = (
                    &rows(s1_t, c0, h)[..h],
                    &rows(z1_t, c0, h)[..h],
                    &rows(bz1_t, c0, h)[..h],
                );
                // (1) vm = v₁ᵀ M du_δ.
                let mut vm = [0.0f64; L];
                for i in 0..h {
                    row_loop_barrier();
                    let (s, z) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                    let v = v_row(&s, &z, &vcs, &vcz);
                    for l in 0..L {
                        vm[l] += v[l] * m_del[i];
                    }
                }
                // dt, dz₀ and kdz: dz = W⁻² y with y = (−dt − bz₀, −σ M du − bz₁), whose
                // v₁ᵀy₁ = −σ vm − p is known.
                let mut ib2 = [0.0f64; L];
                let (tau, eta_h, h0t) = (
                    tile::<L>(&w.tau, c0),
                    tile::<L>(&w.eta_h, c0),
                    tile::<L>(&w.h0, c0),
                );
                let (bz0t, pt, v0t, at, betat, r0t) = (
                    tile::<L>(&w.bz0, c0),
                    tile::<L>(&w.p, c0),
                    tile::<L>(&w.v0, c0),
                    tile::<L>(&w.a, c0),
                    tile::<L>(&w.beta, c0),
                    tile::<L>(&w.r0, c0),
                );
                // With `refine`, the correction is added to the direction's scalars.
                let (mut dtt, mut dz0t, mut kd) =
                    (tile::<L>(dt, c0), tile::<L>(dz0, c0), tile::<L>(kdz, c0));
                let mut ds0t = [0.0f64; L];
                for l in 0..L {
                    let dt_c = tau[l] - sg[l] * eta_h[l] * vm[l] / h0t[l];
                    let y0 = -dt_c - zb * bz0t[l];
                    let py = -sg[l] * vm[l] - zb * pt[l];
                    let (r0, c1) = soc::hinv_coeffs(v0t[l], at[l], y0, py);
                    ib2[l] = 1.0 / (betat[l] * betat[l]);
                    let (dz0_c, kd_c) = (ib2[l] * r0, ib2[l] * c1);
                    (dtt[l], dz0t[l], kd[l]) = if refine {
                        (dtt[l] + dt_c, dz0t[l] + dz0_c, kd[l] + kd_c)
                    } else {
                        (dt_c, dz0_c, kd_c)
                    };
                    ds0t[l] = dtt[l] - r0t[l];
                }
                dt[c0..c0 + L].copy_from_slice(&dtt);
                dz0[c0..c0 + L].copy_from_slice(&dz0t);
                kdz[c0..c0 + L].copy_from_slice(&kd);
                ds0[c0..c0 + L].copy_from_slice(&ds0t);
                // (2) dz₁ rows, Σ σ dz₁ and the dots.
                let (mut sds, mut dsds, mut zdz, mut dzdz) =
                    ([0.0f64; L], [0.0f64; L], [0.0f64; L], [0.0f64; L]);
                let (mut vds, mut vdz) = ([0.0f64; L], [0.0f64; L]);
                let lanes = &mut w.lanes[..h];
                let dzr = &mut rows_mut(dz1_t, c0, h)[..h];
                for i in 0..h {
                    row_loop_barrier();
                    let (s, z) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                    let (v, b) = (v_row(&s, &z, &vcs, &vcz), get_lanes::<L>(&br[i], c0));
                    let (mut dz, mut sdz) = ([0.0f64; L], [0.0f64; L]);
                    for l in 0..L {
                        let ds = sg[l] * m_tot[i];
                        dz[l] = ib2[l] * (-sg[l] * m_tot[i] - b[l]) + kd[l] * v[l];
                        sdz[l] = sg[l] * dz[l];
                        sds[l] += s[l] * ds;
                        dsds[l] += ds * ds;
                        zdz[l] += z[l] * dz[l];
                        dzdz[l] += dz[l] * dz[l];
                        vds[l] += v[l] * ds;
                        vdz[l] += v[l] * dz[l];
                    }
                    if !pred {
                        set_lanes(&mut dzr[i], c0, dz);
                    }
                    add_lanes(&mut lanes[i], sdz);
                }
                if pred {
                    w.vds[c0..c0 + L].copy_from_slice(&vds);
                    w.vdz[c0..c0 + L].copy_from_slice(&vdz);
                }
                let (s0, ss, z0, zz) = (
                    tile::<L>(&w.s0, c0),
                    tile::<L>(&w.ss, c0),
                    tile::<L>(&w.z0, c0),
                    tile::<L>(&w.zz, c0),
                );
                let mut a = [0.0f64; L];
                for l in 0..L {
                    let a_s =
                        soc::max_step_scalars_branchless(s0[l], ss[l], sds[l], ds0t[l], dsds[l]);
                    let a_z =
                        soc::max_step_scalars_branchless(z0[l], zz[l], zdz[l], dz0t[l], dzdz[l]);
                    a[l] = a_s.min(a_z);
                }
                for x in a {
                    alpha = alpha.min(x);
                }
            });
            fold_lanes(&mut w.lanes, if is_g { &mut w.acc } else { &mut w.acc_i });
        }
        gt_apply_in_place(pb.g, &mut w.acc);
        // Box: dz = D(±du − bz), ds = −r ∓ du.
        for i in 0..h {
            let dhi = w.z_box[i] / w.s_box[i];
            let dlo = w.z_box[h + i] / w.s_box[h + i];
            dz_box[i] = dhi * (du[i] - w.bz_box[i]);
            dz_box[h + i] = dlo * (-du[i] - w.bz_box[h + i]);
            ds_box[i] = -w.r_box[i] - du[i];
            ds_box[h + i] = -w.r_box[h + i] + du[i];
        }
        for i in 0..2 * h {
            if ds_box[i] < 0.0 {
                alpha = alpha.min(-w.s_box[i] / ds_box[i]);
            }
            if dz_box[i] < 0.0 {
                alpha = alpha.min(-w.z_box[i] / dz_box[i]);
            }
        }
        alpha
    }

    /// Error of the dual row `P̂dx + Aᵀdz = bx` of a direction whose row sums `Σ σ dz₁` are in
    /// `acc, acc_i` (as [`Self::direction_pass`] leaves them), into `ru_ref, rt_ref`; returns
    /// its ∞-norm.
    #[inline(always)]
    fn dual_row_error(&mut self, sys: System) -> f64 {
        let (h, pb) = (self.pb.h, self.pb);
        let w = &mut *self.w;
        let dir = match sys {
            System::Predictor => &w.aff,
            System::Corrector => &w.cor,
        };
        let mut err: f64 = 0.0;
        for c in 0..w.nc {
            w.rt_ref[c] = w.rx_t[c] + dir.dz0[c];
            err = err.max(w.rt_ref[c].abs());
        }
        for i in 0..h {
            let mut pdu = 0.0;
            if let Some(p) = &pb.p {
                for j in 0..h {
                    pdu += p[(i, j)] * dir.du[j];
                }
            }
            w.ru_ref[i] = w.rx_u[i]
                - (pdu + dir.dz_box[i] - dir.dz_box[h + i] - w.acc[i] - w.acc_i[i]);
            err = err.max(w.ru_ref[i].abs());
        }
        err
    }

    /// Solves a Newton system whose right-hand side (row sums in `acc, acc_i`, per-cone
    /// coefficients) has been formed, then refines it on the dual row: at most `refine_steps`
    /// steps while the error exceeds `tol_feas·max(1, ‖c‖∞)/100` (a step along such a direction
    /// leaves a dual residual two orders below the stopping tolerance) and halves each step.
    /// The primal row holds exactly through `ds = σ M du` (with `r₁` taken as 0, see
    /// [`Workspace`]). Returns the largest step to the cone boundaries, `None` if the solve
    /// was not finite.
    #[inline(always)]
    fn newton(&mut self, red: &Reduced, sys: System, cnorm: f64) -> Option<f64> {
        if !self.solve_reduced(red, sys, false) {
            return None;
        }
        let mut alpha = self.direction_pass(sys, false);
        let threshold = 0.01 * self.settings.tol_feas * cnorm.max(1.0);
        let mut prev = f64::INFINITY;
        for _ in 0..self.settings.refine_steps {
            let err = self.dual_row_error(sys);
            if !(err > threshold) || err >= 0.5 * prev {
                break;
            }
            prev = err;
            self.rhs_pass(true);
            if !self.solve_reduced(red, sys, true) {
                return None;
            }
            alpha = self.direction_pass(sys, true);
        }
        Some(alpha)
    }

    /// Top of an iteration, one pass over the tails. Per tile:
    /// (0) the step of the previous iteration, `s₁ += α σ M du`, `z₁ += α dz₁` (if `step`),
    /// then `‖s₁‖², ‖z₁‖², s₁ᵀz₁` and the row sums `Σ σ z₁` of the dual residual;
    /// the NT scaling ([`nt_coeffs`]);
    /// (1) `v₁` with `‖v₁‖², v₁ᵀz₁` and the predictor's `p = v₁ᵀs₁`; then `λ₀`, and the
    /// predictor's [`rhs_coeffs`] (its right-hand side is `bx = −r_x`, `bz = s − r_z`, with
    /// `bz₁ = s₁` as `r₁` is taken as 0);
    /// (2) `λ₁` with `‖λ₁‖²`, the Schur complement's scaled `V` into `vs`, and the predictor's
    /// row sums `Σ σ ρ̄` (into `lanes2`).
    /// Returns the residuals `(pres, dres, pcost, gap)` at the (stepped) iterate, without the
    /// drift of `r₁` (see [`Self::drift`]), and whether every iterate was interior.
    #[inline(always)]
    fn top_pass(&mut self, alpha: f64, step: bool) -> (f64, f64, f64, f64, bool) {
        let (h, pb) = (self.pb.h, self.pb);
        let (n_g, nc) = (pb.n_g, self.w.nc);
        let w = &mut *self.w;
        // Heads and box: residuals, the predictor's right-hand side.
        let mut pinf: f64 = 0.0;
        for i in 0..h {
            w.r_box[i] = w.s_box[i] + w.u[i] - pb.hi[i];
            w.r_box[h + i] = w.s_box[h + i] - w.u[i] + pb.lo[i];
            pinf = pinf.max(w.r_box[i].abs()).max(w.r_box[h + i].abs());
        }
        for i in 0..2 * h {
            w.bz_box[i] = w.s_box[i] - w.r_box[i];
        }
        let (mut pcost, mut gap, mut dinf, mut cnorm) = (0.0, 0.0, 0.0f64, 0.0f64);
        for c in 0..nc {
            w.r0[c] = w.s0[c] - w.t[c];
            pinf = pinf.max(w.r0[c].abs());
            w.r_t[c] = pb.weight[c] - w.z0[c];
            dinf = dinf.max(w.r_t[c].abs());
            cnorm = cnorm.max(pb.weight[c].abs());
            pcost += pb.weight[c] * w.t[c];
            gap += w.s0[c] * w.z0[c];
            w.rx_t[c] = -w.r_t[c];
            w.bz0[c] = w.s0[c] - w.r0[c];
        }
        let mut ok = true;
        let mut gap_l = [0.0f64; LANES];
        let mut diag_l = [0.0f64; LANES];
        w.schur.fill([0.0; LANES]);
        let (s1_t, z1_t, dz1_t): (&mut [f64], &mut [f64], &[f64]) = (&mut w.s1, &mut w.z1, &w.dz1);
        let (cor_m, cor_du): (&[f64], &[f64]) = (&w.cor.m, &w.cor.du);
        for (part, mdu, is_g) in parts(n_g, nc, cor_m, cor_du) {
            let mdu = &mdu[..h];
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&pb.sigma, c0);
                // (0) Step and the dots of the new iterate.
                let (mut ss, mut zz, mut sz) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
                {
                    let sr = &mut rows_mut(s1_t, c0, h)[..h];
                    let zr = &mut rows_mut(z1_t, c0, h)[..h];
                    let dzr = &rows(dz1_t, c0, h)[..h];
                    let lanes = &mut w.lanes[..h];
                    for i in 0..h {
                        row_loop_barrier();
                        let (mut s, mut z) =
                            (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                        if step {
                            let dz = get_lanes::<L>(&dzr[i], c0);
                            for l in 0..L {
                                s[l] += alpha * (sg[l] * mdu[i]);
                                z[l] += alpha * dz[l];
                            }
                            set_lanes(&mut sr[i], c0, s);
                            set_lanes(&mut zr[i], c0, z);
                        }
                        let mut zs = [0.0f64; L];
                        for l in 0..L {
                            ss[l] += s[l] * s[l];
                            zz[l] += z[l] * z[l];
                            sz[l] += s[l] * z[l];
                            zs[l] = sg[l] * z[l];
                        }
                        add_lanes(&mut lanes[i], zs);
                    }
                }
                for l in 0..L {
                    gap_l[l] += sz[l];
                }
                w.ss[c0..c0 + L].copy_from_slice(&ss);
                w.zz[c0..c0 + L].copy_from_slice(&zz);
                // Scaling.
                let (s0t, z0t) = (tile::<L>(&w.s0, c0), tile::<L>(&w.z0, c0));
                let (mut v0t, mut betat, mut vcs, mut vcz) =
                    ([0.0f64; L], [0.0f64; L], [0.0f64; L], [0.0f64; L]);
                let mut okt = [true; L];
                for l in 0..L {
                    (v0t[l], betat[l], vcs[l], vcz[l], okt[l]) =
                        nt_coeffs(s0t[l], z0t[l], ss[l], zz[l], sz[l]);
                }
                ok &= okt.iter().all(|&x| x);
                w.v0[c0..c0 + L].copy_from_slice(&v0t);
                w.beta[c0..c0 + L].copy_from_slice(&betat);
                w.vcs[c0..c0 + L].copy_from_slice(&vcs);
                w.vcz[c0..c0 + L].copy_from_slice(&vcz);
                // (1) v₁ (kept in scr_v), ‖v₁‖², v₁ᵀz₁, p = v₁ᵀs₁.
                let sr = &rows(s1_t, c0, h)[..h];
                let zr = &rows(z1_t, c0, h)[..h];
                let (scr_v, scr_x) = (&mut w.scr_v[..h], &mut w.scr_x[..h]);
                let (mut a, mut vz, mut p) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
                for i in 0..h {
                    row_loop_barrier();
                    let (s, z) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                    let v = v_row(&s, &z, &vcs, &vcz);
                    for l in 0..L {
                        a[l] += v[l] * v[l];
                        vz[l] += v[l] * z[l];
                        p[l] += v[l] * s[l];
                    }
                    set_lanes(&mut scr_v[i], c0, v);
                }
                // λ₀ = β(2v₀vᵀz − z₀), k5 = 2vᵀz; the Schur weight f = √κ/β; the predictor's
                // coefficients.
                let (mut k5, mut lam0, mut f) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
                let (rxt, bz0t) = (tile::<L>(&w.rx_t, c0), tile::<L>(&w.bz0, c0));
                let mut rc = RhsTile::<L>::default();
                for l in 0..L {
                    let vzf = v0t[l] * z0t[l] + vz[l];
                    lam0[l] = betat[l] * (2.0 * v0t[l] * vzf - z0t[l]);
                    k5[l] = 2.0 * vzf;
                    let b2 = 1.0 / (betat[l] * betat[l]);
                    let kappa = 8.0 * (1.0 + a[l]) / (1.0 + 8.0 * a[l] * (1.0 + a[l]));
                    f[l] = (kappa * b2).sqrt();
                    diag_l[l] += if is_g { b2 } else { 0.0 };
                    rc.set(l, rhs_coeffs(v0t[l], a[l], betat[l], sg[l], rxt[l], bz0t[l], p[l], 1.0));
                }
                store_rhs!(w, c0, rc, &p);
                let (kb, kv) = (rc.kb, rc.kv);
                w.a[c0..c0 + L].copy_from_slice(&a);
                w.k5[c0..c0 + L].copy_from_slice(&k5);
                w.lam0[c0..c0 + L].copy_from_slice(&lam0);
                // (2) λ₁ and ‖λ₁‖²; V; the predictor's row sums.
                let lanes2 = &mut w.lanes2[..h];
                let mut ll = [0.0f64; L];
                for i in 0..h {
                    row_loop_barrier();
                    let (s, z) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&zr[i], c0));
                    let v = get_lanes::<L>(&scr_v[i], c0);
                    let (mut fv, mut x) = ([0.0f64; L], [0.0f64; L]);
                    for l in 0..L {
                        let lam = betat[l] * (k5[l] * v[l] + z[l]);
                        ll[l] += lam * lam;
                        fv[l] = f[l] * v[l];
                        x[l] = kv[l] * v[l] + kb[l] * s[l];
                    }
                    if is_g {
                        set_lanes(&mut scr_x[i], c0, fv);
                    } else {
                        for l in 0..L {
                            w.v_id[(c0 + l - n_g) * h + i] = v[l];
                        }
                    }
                    add_lanes(&mut lanes2[i], x);
                }
                w.ll[c0..c0 + L].copy_from_slice(&ll);
                // (3) The Schur complement's −V Vᵀ, lower triangle, lane by lane (the columns
                // f·v₁ of this tile are in scr_x, in L1).
                if is_g {
                    let schur = &mut w.schur[..h * h];
                    for i in 0..h {
                        let fi = get_lanes::<L>(&scr_x[i], c0);
                        let acc_row = &mut schur[i * h..i * h + i + 1];
                        for (acc, xj) in acc_row.iter_mut().zip(scr_x.iter()) {
                            row_loop_barrier();
                            let fj = get_lanes::<L>(xj, c0);
                            for l in 0..L {
                                acc[l] += fi[l] * fj[l];
                            }
                        }
                    }
                }
            });
            // Σ σ z₁ into acc / acc_i (dual residual), the predictor's Σ σ ρ̄ into gu / md
            // (moved to acc / acc_i below).
            if is_g {
                fold_lanes(&mut w.lanes, &mut w.acc);
                fold_lanes(&mut w.lanes2, &mut w.gu);
            } else {
                fold_lanes(&mut w.lanes, &mut w.acc_i);
                fold_lanes(&mut w.lanes2, &mut w.md);
            }
        }
        w.diag_sum = diag_l.iter().sum();
        gap += gap_l.iter().sum::<f64>();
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
            w.rx_u[i] = -w.r_u[i];
        }
        // The predictor's row sums.
        w.acc.copy_from_slice(&w.gu);
        gt_apply_in_place(pb.g, &mut w.acc);
        w.acc_i.copy_from_slice(&w.md);
        for i in 0..2 * h {
            ok &= w.s_box[i] > 0.0 && w.z_box[i] > 0.0;
            w.lam_box[i] = (w.s_box[i] * w.z_box[i]).sqrt();
        }
        (
            pinf / w.bnorm.max(1.0),
            dinf / cnorm.max(1.0),
            pcost,
            gap,
            ok,
        )
    }

    /// Rounding drift of the slack tails, `max |s₁ − (d + σ M u)|` relative to `max(1, ‖b‖∞)`
    /// (one pass over `s₁, d₁`); the directions take it as 0 (see [`Workspace`]).
    #[inline(always)]
    fn drift(&mut self) -> f64 {
        let (h, pb) = (self.pb.h, self.pb);
        let w = &mut *self.w;
        let nc = w.nc;
        g_apply(pb.g, &w.u, &mut w.gu);
        let mut pinf_l = [0.0f64; LANES];
        let (s1_t, d1_t): (&[f64], &[f64]) = (&w.s1, &w.d1);
        for (part, m, _) in parts(pb.n_g, nc, &w.gu, &w.u) {
            let m = &m[..h];
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&pb.sigma, c0);
                let (sr, dr) = (&rows(s1_t, c0, h)[..h], &rows(d1_t, c0, h)[..h]);
                for i in 0..h {
                    row_loop_barrier();
                    let (s, d) = (get_lanes::<L>(&sr[i], c0), get_lanes::<L>(&dr[i], c0));
                    for l in 0..L {
                        pinf_l[l] = pinf_l[l].max((s[l] - (d[l] + sg[l] * m[i])).abs());
                    }
                }
            });
        }
        pinf_l.iter().fold(0.0f64, |a, &x| a.max(x)) / w.bnorm.max(1.0)
    }

    /// Corrector right-hand side: `bx = −r_x`, `bz = −r_z − Wξ` with
    /// `ξ = λ ⧵ (−λ∘λ − (W⁻¹ds_a)∘(W dz_a) + σμe)` from the affine direction, and its
    /// [`rhs_coeffs`] and row sums. With `a₁ = W⁻¹ds`, `a₂ = W dz` (each `(scalar)·v₁ +
    /// (scalar)·ds₁`, resp. `dz₁`, rebuilt per row), per tile: (1) `a₁ᵀa₂, λ₁ᵀa₁, λ₁ᵀa₂` (with
    /// `v₁ᵀds₁, v₁ᵀdz₁` from the predictor's direction pass); (2) `ξ₁` (kept in `scr_x`) with
    /// `v₁ᵀξ₁`; (3) `bz₁ = −β(2(vᵀξ)v₁ + ξ₁)` (r₁ taken as 0) into `bz1`, with `p = v₁ᵀbz₁`;
    /// (4) the row sums `Σ σ ρ̄`.
    #[inline(always)]
    fn corrector_rhs(&mut self, sigma_mu: f64) {
        let (h, pb) = (self.pb.h, self.pb);
        let w = &mut *self.w;
        let nc = w.nc;
        for (d, r) in w.rx_u.iter_mut().zip(&w.r_u) {
            *d = -r;
        }
        for (d, r) in w.rx_t.iter_mut().zip(&w.r_t) {
            *d = -r;
        }
        let (s1_t, z1_t): (&[f64], &[f64]) = (&w.s1, &w.z1);
        let bz1_t: &mut [f64] = &mut w.bz1;
        let aff = &w.aff;
        for (part, mdu, is_g) in parts(pb.n_g, nc, &aff.m, &aff.du) {
            let mdu = &mdu[..h];
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&pb.sigma, c0);
                let (vcs, vcz) = (tile::<L>(&w.vcs, c0), tile::<L>(&w.vcz, c0));
                let (beta, v0t, k5) = (
                    tile::<L>(&w.beta, c0),
                    tile::<L>(&w.v0, c0),
                    tile::<L>(&w.k5, c0),
                );
                let (ds0t, dz0t, kdz) = (
                    tile::<L>(&aff.ds0, c0),
                    tile::<L>(&aff.dz0, c0),
                    tile::<L>(&aff.kdz, c0),
                );
                let (vds, vdz) = (tile::<L>(&w.vds, c0), tile::<L>(&w.vdz, c0));
                let sr = &rows(s1_t, c0, h)[..h];
                let zr = &rows(z1_t, c0, h)[..h];
                // W⁻¹ds = (1/β)(2ṽ(ṽᵀds) − J ds): a₁₀ = (2v₀ṽᵀds − ds₀)/β, a₁₁ = (−2ṽᵀds v₁ + ds₁)/β.
                // W dz = β(2v(vᵀdz) − J dz):     a₂₀ = β(2v₀vᵀdz − dz₀),  a₂₁ = β(2vᵀdz v₁ + dz₁).
                // k1 = −2ṽᵀds (coefficient of v₁ in β·a₁₁), k2 = 2vᵀdz; heads a₁₀ (k3), a₂₀ (k4).
                let (mut k1, mut k2, mut k3, mut k4, mut ib, mut ib2) = (
                    [0.0f64; L],
                    [0.0f64; L],
                    [0.0f64; L],
                    [0.0f64; L],
                    [0.0f64; L],
                    [0.0f64; L],
                );
                for l in 0..L {
                    let v0 = v0t[l];
                    let vty = v0 * ds0t[l] - vds[l];
                    let vy = v0 * dz0t[l] + vdz[l];
                    ib[l] = 1.0 / beta[l];
                    ib2[l] = 1.0 / (beta[l] * beta[l]);
                    k3[l] = (2.0 * v0 * vty - ds0t[l]) * ib[l];
                    k4[l] = beta[l] * (2.0 * v0 * vy - dz0t[l]);
                    k1[l] = -2.0 * vty;
                    k2[l] = 2.0 * vy;
                }
                // One row of v₁, λ₁, a₁₁, a₂₁ (the affine dz₁ rebuilt from kdz).
                let coef = CorrectorTile {
                    sg,
                    vcs,
                    vcz,
                    beta,
                    ib,
                    ib2,
                    k5,
                    kdz,
                    k1,
                    k2,
                };
                macro_rules! row {
                    ($i:expr) => {
                        coef.row(&sr[$i], &zr[$i], mdu[$i], c0)
                    };
                }
                // (1) a₁₁ᵀa₂₁, λ₁ᵀa₁₁, λ₁ᵀa₂₁.
                let (mut q12, mut l1, mut l2) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
                for i in 0..h {
                    row_loop_barrier();
                    let (_, lam, a1, a2) = row!(i);
                    for l in 0..L {
                        q12[l] += a1[l] * a2[l];
                        l1[l] += lam[l] * a1[l];
                        l2[l] += lam[l] * a2[l];
                    }
                }
                // r_s = −λ∘λ − a₁∘a₂ + σμe:
                //   r₀ = −(λ₀² + ‖λ₁‖²) − (a₁₀a₂₀ + a₁₁ᵀa₂₁) + σμ,  r₁ = −2λ₀λ₁ − a₁₀a₂₁ − a₂₀a₁₁;
                // ξ = λ ⧵ r_s: ξ₀ = (λ₀r₀ − λ₁ᵀr₁)/‖λ‖_J², ξ₁ = (r₁ − ξ₀λ₁)/λ₀.
                let (lam0, llt) = (tile::<L>(&w.lam0, c0), tile::<L>(&w.ll, c0));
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
                // (2) ξ₁ and v₁ᵀξ₁ (v₁, ξ₁ kept for (3), (4)).
                let (scr_v, scr_x) = (&mut w.scr_v[..h], &mut w.scr_x[..h]);
                let mut vxi = [0.0f64; L];
                for i in 0..h {
                    row_loop_barrier();
                    let (v, lam, a1, a2) = row!(i);
                    let mut xi = [0.0f64; L];
                    for l in 0..L {
                        let r1 = -2.0 * lam0[l] * lam[l] - k3[l] * a2[l] - k4[l] * a1[l];
                        xi[l] = (r1 - xi0[l] * lam[l]) * il0[l];
                        vxi[l] += v[l] * xi[l];
                    }
                    set_lanes(&mut scr_v[i], c0, v);
                    set_lanes(&mut scr_x[i], c0, xi);
                }
                // W ξ = β(2v(vᵀξ) − Jξ); bz = −r − Wξ, with k6 = 2vᵀξ.
                let (mut k6, mut bz0t) = ([0.0f64; L], [0.0f64; L]);
                let r0t = tile::<L>(&w.r0, c0);
                for l in 0..L {
                    let vy = v0t[l] * xi0[l] + vxi[l];
                    bz0t[l] = -r0t[l] - beta[l] * (2.0 * v0t[l] * vy - xi0[l]);
                    k6[l] = 2.0 * vy;
                }
                w.bz0[c0..c0 + L].copy_from_slice(&bz0t);
                // (3) bz₁ = −β(k6 v₁ + ξ₁) and p = v₁ᵀbz₁.
                let br = &mut rows_mut(bz1_t, c0, h)[..h];
                let mut p = [0.0f64; L];
                for i in 0..h {
                    row_loop_barrier();
                    let (v, xi) = (get_lanes::<L>(&scr_v[i], c0), get_lanes::<L>(&scr_x[i], c0));
                    let mut bz = [0.0f64; L];
                    for l in 0..L {
                        bz[l] = -beta[l] * (k6[l] * v[l] + xi[l]);
                        p[l] += v[l] * bz[l];
                    }
                    set_lanes(&mut br[i], c0, bz);
                }
                let (at, rxt) = (tile::<L>(&w.a, c0), tile::<L>(&w.rx_t, c0));
                let mut rc = RhsTile::<L>::default();
                for l in 0..L {
                    rc.set(l, rhs_coeffs(v0t[l], at[l], beta[l], sg[l], rxt[l], bz0t[l], p[l], 1.0));
                }
                store_rhs!(w, c0, rc, &p);
                let (kb, kv) = (rc.kb, rc.kv);
                // (4) Row sums Σ σ ρ̄ = Σ (kv v₁ + kb bz₁).
                let lanes = &mut w.lanes[..h];
                for i in 0..h {
                    row_loop_barrier();
                    let (v, bz) = (get_lanes::<L>(&scr_v[i], c0), get_lanes::<L>(&br[i], c0));
                    let mut x = [0.0f64; L];
                    for l in 0..L {
                        x[l] = kv[l] * v[l] + kb[l] * bz[l];
                    }
                    add_lanes(&mut lanes[i], x);
                }
            });
            fold_lanes(&mut w.lanes, if is_g { &mut w.acc } else { &mut w.acc_i });
        }
        gt_apply_in_place(pb.g, &mut w.acc);
        // Box (LP cone): W = √(s/z), ξ = r_s/λ.
        for i in 0..2 * h {
            let wi = (w.s_box[i] / w.z_box[i]).sqrt();
            let a1 = aff.ds_box[i] / wi;
            let a2 = aff.dz_box[i] * wi;
            let l = w.lam_box[i];
            let rs = -l * l - a1 * a2 + sigma_mu;
            w.bz_box[i] = -w.r_box[i] - wi * (rs / l);
        }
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
        let Some(red) = self.factor(false) else {
            return false;
        };
        {
            let w = &mut *self.w;
            for i in 0..h {
                w.rx_u[i] = -pb.q[i];
                w.bz_box[i] = pb.hi[i];
                w.bz_box[h + i] = -pb.lo[i];
                w.r_box[i] = 0.0;
                w.r_box[h + i] = 0.0;
            }
            for c in 0..pb.n_cones() {
                w.rx_t[c] = -pb.weight[c];
            }
            w.bz0.fill(0.0);
            w.r0.fill(0.0);
            w.bz1.copy_from_slice(&w.d1);
        }
        self.rhs_pass(false);
        if !self.solve_reduced(&red, System::Corrector, false) {
            return false;
        }
        // Writes ẑ₁ into dz1 (the step length it returns is meaningless here).
        let _ = self.direction_pass(System::Corrector, false);
        self.w.u.copy_from_slice(&self.w.cor.du);
        self.w.t.copy_from_slice(&self.w.cor.dt);
        // ŝ = −ẑ (its tails stored as d + σ M u, which ŝ₁ equals); z = ẑ.
        self.set_slack_tails();
        let w = &mut *self.w;
        let nc = w.nc;
        let mut viol_s: f64 = f64::NEG_INFINITY;
        let mut viol_z: f64 = f64::NEG_INFINITY;
        let (dz0, dz_box) = (&w.cor.dz0, &w.cor.dz_box);
        for c in 0..nc {
            let n1 = w.ss[c].sqrt();
            viol_s = viol_s.max(n1 + dz0[c]); // −ŝ₀ + ‖ŝ₁‖ with ŝ = −ẑ
            viol_z = viol_z.max(n1 - dz0[c]);
        }
        for i in 0..2 * h {
            viol_s = viol_s.max(dz_box[i]);
            viol_z = viol_z.max(-dz_box[i]);
        }
        let shift_s = if viol_s >= 0.0 { 1.0 + viol_s } else { 0.0 };
        let shift_z = if viol_z >= 0.0 { 1.0 + viol_z } else { 0.0 };
        for c in 0..nc {
            w.s0[c] = -dz0[c] + shift_s;
            w.z0[c] = dz0[c] + shift_z;
        }
        w.z1.copy_from_slice(&w.dz1);
        for i in 0..2 * h {
            w.s_box[i] = -dz_box[i] + shift_s;
            w.z_box[i] = dz_box[i] + shift_z;
        }
        w.s0.iter()
            .chain(&w.z0)
            .chain(&w.z1)
            .chain(&w.u)
            .all(|x| x.is_finite())
    }

    /// Puts the slack tails on their affine set at the current u, `s_{c,1} = d_c + σ_c M_c u`,
    /// with `‖s_{c,1}‖²` into `ss`; also sets `gu = G u`.
    #[inline(always)]
    fn set_slack_tails(&mut self) {
        let (h, pb) = (self.pb.h, self.pb);
        let w = &mut *self.w;
        let nc = w.nc;
        g_apply(pb.g, &w.u, &mut w.gu);
        let (s1_t, d1_t): (&mut [f64], &[f64]) = (&mut w.s1, &w.d1);
        for (part, m, _) in parts(pb.n_g, nc, &w.gu, &w.u) {
            let m = &m[..h];
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&pb.sigma, c0);
                let (sr, dr) = (&mut rows_mut(s1_t, c0, h)[..h], &rows(d1_t, c0, h)[..h]);
                let mut ss = [0.0f64; L];
                for i in 0..h {
                    row_loop_barrier();
                    let d = get_lanes::<L>(&dr[i], c0);
                    let mut s = [0.0f64; L];
                    for l in 0..L {
                        s[l] = d[l] + sg[l] * m[i];
                        ss[l] += s[l] * s[l];
                    }
                    set_lanes(&mut sr[i], c0, s);
                }
                w.ss[c0..c0 + L].copy_from_slice(&ss);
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
            let t = w.ss[c].sqrt() + 1.0;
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
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl")
                && std::arch::is_x86_feature_detected!("avx512dq")
                && std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe { self.run_avx512() };
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe { self.run_avx2() };
            }
        }
        self.run_generic()
    }

    /// [`Self::run`] compiled with AVX-512 (F, VL, DQ), AVX2 and FMA enabled: a tile row of
    /// `LANES = 8` cones is one register.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
    unsafe fn run_avx512(&mut self) -> IpmOutput {
        self.run_generic()
    }

    /// [`Self::run`] compiled with AVX2 and FMA enabled.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_avx2(&mut self) -> IpmOutput {
        self.run_generic()
    }

    /// The iteration itself (see [`Self::run`]). The step of the cone tails is applied at
    /// the top of the next iteration, in the same pass that evaluates the residuals and the
    /// scaling there ([`Self::top_pass`]); heads, box and u are stepped at once.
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
        let (mut alpha, mut step) = (0.0, false);
        loop {
            let (mut pres, dres, pcost, gap, interior) = self.top_pass(alpha, step);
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
            if !interior {
                return fail(StructuredStatus::NumericalError, iter, self);
            }
            let Some(red) = self.factor(true) else {
                return fail(StructuredStatus::NumericalError, iter, self);
            };
            let mu = gap / deg;

            // ---- Predictor (affine) step: r_s = −λ∘λ, so ξ = −λ and Wξ = −s (its right-hand
            // side was formed by top_pass).
            let Some(alpha_aff) = self.newton(&red, System::Predictor, cnorm) else {
                return fail(StructuredStatus::NumericalError, iter, self);
            };
            let sigma = (1.0 - alpha_aff.min(1.0)).max(0.0).powi(3);

            // ---- Corrector: r_s = −λ∘λ − (W⁻¹ds_a)∘(W dz_a) + σμe.
            self.corrector_rhs(sigma * mu);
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
            let w = &mut *self.w;
            let step_by = |x: &mut [f64], d: &[f64]| {
                for (x, d) in x.iter_mut().zip(d) {
                    *x += alpha * d;
                }
            };
            step_by(&mut w.u, &w.cor.du);
            step_by(&mut w.t, &w.cor.dt);
            step_by(&mut w.s0, &w.cor.ds0);
            step_by(&mut w.z0, &w.cor.dz0);
            step_by(&mut w.s_box, &w.cor.ds_box);
            step_by(&mut w.z_box, &w.cor.dz_box);
            step = true;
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

    /// Cone `c`'s slack direction `(ds₀, σ_c M_c du)` of a direction.
    fn slack_step(ipm: &Ipm<'_>, dir: &Direction, c: usize) -> Vec<f64> {
        let pb = ipm.pb;
        let m = if c < pb.n_g { &dir.m } else { &dir.du };
        let mut ds = vec![dir.ds0[c]];
        ds.extend(m.iter().map(|x| pb.sigma[c] * x));
        ds
    }

    /// Cone `c`'s NT point `v = (v₀, vcs·s₁ − vcz·z₁)` as [`Ipm::top_pass`] leaves it.
    fn scaling_point(ipm: &Ipm<'_>, c: usize) -> Vec<f64> {
        let (h, w) = (ipm.pb.h, &*ipm.w);
        let mut v = vec![w.v0[c]];
        v.extend((0..h).map(|i| {
            let o = tail_base(c, h) + i * LANES;
            w.vcs[c] * w.s1[o] - w.vcz[c] * w.z1[o]
        }));
        v
    }

    /// Cone `c`'s affine `dz = (dz₀, (−σ M du − s₁)/β² + kdz·v₁)` (`bz₁ = s₁`).
    fn affine_dz(ipm: &Ipm<'_>, c: usize) -> Vec<f64> {
        let (h, pb, w) = (ipm.pb.h, ipm.pb, &*ipm.w);
        let m = if c < pb.n_g { &w.aff.m } else { &w.aff.du };
        let (v, s) = (scaling_point(ipm, c), slack(ipm, c));
        let ib2 = 1.0 / (w.beta[c] * w.beta[c]);
        let mut dz = vec![w.aff.dz0[c]];
        dz.extend((0..h).map(|i| ib2 * (-pb.sigma[c] * m[i] - s[1 + i]) + w.aff.kdz[c] * v[1 + i]));
        dz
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

    /// The fused all-cone passes equal the one-cone kernels of `soc` applied cone by cone:
    /// the scaling and the predictor's right-hand side of `top_pass` (against `rhs_pass` with
    /// `bz₁ = s₁`), `corrector_rhs`, and the step length of `direction_pass`.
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
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-11 * (1.0 + a.abs().max(b.abs()));
        let (.., interior) = ipm.top_pass(0.0, false);
        assert!(interior);
        // The predictor's right-hand side fused into top_pass equals the standalone pass.
        let fused = (
            ipm.w.acc.clone(),
            ipm.w.acc_i.clone(),
            ipm.w.tau.clone(),
            ipm.w.kv.clone(),
        );
        ipm.w.bz1.copy_from_slice(&ipm.w.s1);
        ipm.rhs_pass(false);
        let alone = (&ipm.w.acc, &ipm.w.acc_i, &ipm.w.tau, &ipm.w.kv);
        for (x, y) in [
            (&fused.0, alone.0),
            (&fused.1, alone.1),
            (&fused.2, alone.2),
            (&fused.3, alone.3),
        ] {
            for (a, b) in x.iter().zip(y.iter()) {
                assert!(close(*a, *b), "{a} vs {b}");
            }
        }
        // A random affine direction (du, ds₀, dz₀, kdz, box) and residual r₀.
        let mut sd = 22u64;
        for x in ipm
            .w
            .aff
            .du
            .iter_mut()
            .chain(ipm.w.aff.ds0.iter_mut())
            .chain(ipm.w.aff.dz0.iter_mut())
            .chain(ipm.w.aff.kdz.iter_mut())
            .chain(ipm.w.aff.ds_box.iter_mut())
            .chain(ipm.w.aff.dz_box.iter_mut())
            .chain(ipm.w.r0.iter_mut())
        {
            *x = lcg(&mut sd);
        }
        g_apply(pb.g, &ipm.w.aff.du.clone(), &mut ipm.w.aff.m);
        for c in 0..nc {
            // v₁ᵀds₁, v₁ᵀdz₁ as the predictor's direction pass leaves them.
            let (v, ds, dz) = (
                scaling_point(&ipm, c),
                slack_step(&ipm, &ipm.w.aff, c),
                affine_dz(&ipm, c),
            );
            ipm.w.vds[c] = soc::dot(&v[1..], &ds[1..]);
            ipm.w.vdz[c] = soc::dot(&v[1..], &dz[1..]);
        }
        let sigma_mu = 0.37;
        ipm.corrector_rhs(sigma_mu);
        let mut zs: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
        for c in 0..nc {
            let w = &*ipm.w;
            let (s, z) = (slack(&ipm, c), get(&w.z0, &w.z1, nc, c));
            let mut v = vec![0.0; m];
            let beta = soc::nt_scaling(&s, &z, &mut v).expect("interior");
            assert!(close(beta, w.beta[c]));
            let vv = scaling_point(&ipm, c);
            let mut lam = vec![0.0; m];
            soc::w_apply(beta, &v, &z, &mut lam);
            assert!(close(lam[0], w.lam0[c]));
            assert!(close(soc::dot(&lam[1..], &lam[1..]), w.ll[c]));
            for i in 0..m {
                assert!(close(v[i], vv[i]), "cone {c} v[{i}]: {} vs {}", v[i], vv[i]);
            }
            let (ds, dz) = (slack_step(&ipm, &w.aff, c), affine_dz(&ipm, c));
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
            zs.push((s, z));
        }
        // The corrector's Newton direction and its step length against soc::max_step.
        let red = ipm.factor(true).expect("factor");
        assert!(ipm.solve_reduced(&red, System::Corrector, false));
        let alpha = ipm.direction_pass(System::Corrector, false);
        let mut alpha_ref = f64::INFINITY;
        for (c, (s, z)) in zs.iter().enumerate() {
            let w = &*ipm.w;
            let ds = slack_step(&ipm, &w.cor, c);
            let dz = get(&w.cor.dz0, &w.dz1, nc, c);
            alpha_ref = alpha_ref
                .min(soc::max_step(s, &ds))
                .min(soc::max_step(z, &dz));
        }
        for i in 0..2 * h {
            let w = &*ipm.w;
            if w.cor.ds_box[i] < 0.0 {
                alpha_ref = alpha_ref.min(-w.s_box[i] / w.cor.ds_box[i]);
            }
            if w.cor.dz_box[i] < 0.0 {
                alpha_ref = alpha_ref.min(-w.z_box[i] / w.cor.dz_box[i]);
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
            let (.., interior) = ipm.top_pass(0.0, false);
            assert!(interior);
            let red = ipm.factor(true).expect("factor");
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
            ipm.rhs_pass(false);
            assert!(ipm.newton(&red, System::Corrector, 1.0).is_some());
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
                let v = &scaling_point(&ipm, c);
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
                err = err.max((sol[i] - ipm.w.cor.du[i]).abs());
            }
            for c in 0..nc {
                err = err.max((sol[h + c] - ipm.w.cor.dt[c]).abs());
            }
            for i in 0..2 * h {
                err = err.max((sol[nx + i] - ipm.w.cor.dz_box[i]).abs());
            }
            for c in 0..nc {
                let dz = get(&ipm.w.cor.dz0, &ipm.w.dz1, nc, c);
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
