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
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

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

/// Cones per register tile: one AVX-512 vector of f64 (two AVX2, four SSE2 vectors). Measured: 8 lanes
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
    x[c0..c0 + L]
        .try_into()
        .expect("tile inside the cone array")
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

/// Full tiles per batch of the top pass's V Vᵀ. 8 tiles of H = 24 rows are 12 KiB of f·v₁, well
/// inside L1.
const VVT_BATCH: usize = 8;

/// Adds `Σ_t X_t X_tᵀ` into the lane sums `schur` (H × H, lower triangle) for the `tiles`
/// full tiles `X_t` (H rows of `LANES` cones each) at the start of `x`.
///
/// Why a batch: summed tile by tile, every entry's lane sums are loaded and stored once per
/// tile, two stores per two multiply-adds, and the sweep was bound by the stores (the
/// largest single cost of a K = 380 solve, 15 % in `perf`). Here, blocks of four entries of a
/// row keep their lane sums in registers over the whole batch and are stored once.
#[inline(always)]
fn vvt_batch(x: &[[f64; LANES]], tiles: usize, h: usize, schur: &mut [[f64; LANES]]) {
    const JB: usize = 4;
    let x = &x[..tiles * h];
    let schur = &mut schur[..h * h];
    for i in 0..h {
        let mut j0 = 0;
        while j0 <= i {
            // Columns j0..j0 + JB, clamped to the last row (the extra ones are dropped).
            let js: [usize; JB] = std::array::from_fn(|q| (j0 + q).min(h - 1));
            let mut acc = [[0.0f64; LANES]; JB];
            for xt in x.chunks_exact(h) {
                row_loop_barrier();
                let xi = xt[i];
                for q in 0..JB {
                    let xj = xt[js[q]];
                    for l in 0..LANES {
                        acc[q][l] += xi[l] * xj[l];
                    }
                }
            }
            for (q, accq) in acc.iter().enumerate() {
                if j0 + q <= i {
                    let e = &mut schur[i * h + j0 + q];
                    for l in 0..LANES {
                        e[l] += accq[l];
                    }
                }
            }
            j0 += JB;
        }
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

/// Per-cone coefficients of one tile in [`Shard::corrector`], from which a row of `v₁`,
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
        (
            self.tau[l],
            self.eta_h[l],
            self.h0[l],
            self.kb[l],
            self.kv[l],
        ) = (tau, eta_h, h0, kb, kv);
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

/// The per-cone scalars of one Newton direction in a shard: `dt, dz₀, ds₀`, and `kdz`, which
/// with `du` determines the tails (`dz₁ = (−σ M du − bz₁)/β² + kdz·v₁`, `ds₁ = σ M du`).
#[derive(Debug, Clone, Default)]
struct DirCones {
    dt: Vec<f64>,
    dz0: Vec<f64>,
    ds0: Vec<f64>,
    kdz: Vec<f64>,
}

/// The box part of a Newton direction (its `du` and `G du` are in [`HVecs`]).
#[derive(Debug, Clone, Default)]
struct Direction {
    dz_box: Vec<f64>,
    ds_box: Vec<f64>,
}

/// The H-vectors the shard passes read (`G x` and `x` for the two maps), copied to the
/// helper thread with every job.
#[derive(Debug, Clone, Default)]
struct HVecs {
    u: Vec<f64>,
    gu: Vec<f64>,
    aff_du: Vec<f64>,
    aff_m: Vec<f64>,
    cor_du: Vec<f64>,
    cor_m: Vec<f64>,
    // a refinement step's correction (or the whole du of a first solve) and its G·
    dud: Vec<f64>,
    md: Vec<f64>,
}

impl HVecs {
    /// `(du, G du)` of a direction.
    fn dir(&self, sys: System) -> (&[f64], &[f64]) {
        match sys {
            System::Predictor => (&self.aff_du, &self.aff_m),
            System::Corrector => (&self.cor_du, &self.cor_m),
        }
    }
}

/// A contiguous, tile-aligned range of cones with everything stored per cone.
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
/// An iteration then reads the tails in four fused passes (`Shard::top`,
/// `Shard::direction` twice, `Shard::corrector`), where the code before December 2026 made
/// about fifty passes over nine stored tail matrices. The arithmetic of each rebuilt row is the
/// formula that used to produce the stored vector.
///
/// The tails of `s` are stored and updated by `α ds₁`: rebuilding them as `d + σ M u` was
/// measured to fail near a cone's apex (the demand cone at `u = w` on a K = 1 instance),
/// where the sum cancels and loses the relative accuracy the stored iterate keeps. The
/// directions take `r₁ = s₁ − d − σ M u` as 0, so rounding drift in `s₁` is not corrected;
/// `Shard::drift` measures it into the primal residual whenever the other stopping criteria
/// hold, so a drift that grew would show as a solve that does not converge (and the caller
/// falls back to Clarabel), never as a wrong plan.
///
/// # Layout (tiles of cones)
///
/// A cone vector `x_c = (x_{c,0}, x_{c,1}) ∈ R × R^H` is stored as a head array `x0[c]`
/// and a tail matrix in tiles: `LANES` adjacent cones form a tile whose `H` rows of `LANES`
/// values are stored back to back (`tail_base`; the last tile is padded with zeros). Every
/// per-cone operation is then a loop over a tile's lanes, which the compiler vectorises, with
/// per-cone dot products accumulated in registers over the rows. The row loops of a pass run
/// back to back on one tile, which stays in L1 between them.
#[derive(Debug, Clone, Default)]
struct Shard {
    h: usize,
    /// Cones of the shard, of which the first `n_g` map by `G`.
    nc: usize,
    n_g: usize,
    /// Global index of the first cone.
    first: usize,
    sigma: Vec<f64>,
    weight: Vec<f64>,
    // tails: data, iterate, the corrector's bz₁ and dz₁
    d1: Vec<f64>,
    s1: Vec<f64>,
    z1: Vec<f64>,
    bz1: Vec<f64>,
    dz1: Vec<f64>,
    // heads of the iterate
    t: Vec<f64>,
    s0: Vec<f64>,
    z0: Vec<f64>,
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
    // residuals of the heads
    r_t: Vec<f64>,
    r0: Vec<f64>,
    // right-hand side of a Newton system (bx_t, bz₀; bz₁ in bz1 or s1) and its elimination
    // coefficients (`rhs_coeffs`); rt_ref: the dual row error of the t part
    rx_t: Vec<f64>,
    bz0: Vec<f64>,
    p: Vec<f64>,
    tau: Vec<f64>,
    eta_h: Vec<f64>,
    h0: Vec<f64>,
    kb: Vec<f64>,
    kv: Vec<f64>,
    rt_ref: Vec<f64>,
    // v₁ᵀds₁, v₁ᵀdz₁ of the affine direction (for the corrector)
    vds: Vec<f64>,
    vdz: Vec<f64>,
    aff: DirCones,
    cor: DirCones,
    // per-row lane accumulators (H rows), a tile's rebuilt rows (scr_x: `VVT_BATCH` tiles of
    // H rows, the top pass's batch of f·v₁ for V Vᵀ), lane sums of V Vᵀ (H × H)
    lanes: Vec<[f64; LANES]>,
    lanes2: Vec<[f64; LANES]>,
    scr_v: Vec<[f64; LANES]>,
    scr_x: Vec<[f64; LANES]>,
    schur: Vec<[f64; LANES]>,
}

/// A shard's share of the reductions of one pass (summed, or min/max-ed, over the shards).
#[derive(Debug, Clone, Default)]
struct Partial {
    /// Row sums of the scenario cones (before `gLᵀ`) and of the identity-map cones.
    acc_g: Vec<f64>,
    acc_i: Vec<f64>,
    /// `top`: the predictor's row sums.
    acc2_g: Vec<f64>,
    acc2_i: Vec<f64>,
    /// `top`: lane sums of `V Vᵀ` (lower triangle, `i·H + j`), `Σ 1/β²` of the scenario cones,
    /// and the identity-map cones' `(β, ‖v₁‖², v₁)`.
    schur: Vec<f64>,
    diag: f64,
    id_cones: Vec<(f64, f64, Vec<f64>)>,
    gap: f64,
    pcost: f64,
    pinf: f64,
    dinf: f64,
    cnorm: f64,
    interior: bool,
    /// `direction`: largest step; dual row error of the heads.
    alpha: f64,
    err: f64,
    /// `drift`, `init_viol`.
    drift: f64,
    viol_s: f64,
    viol_z: f64,
    /// The helper thread panicked while running the job.
    failed: bool,
}

impl Partial {
    fn new(h: usize) -> Self {
        Partial {
            acc_g: vec![0.0; h],
            acc_i: vec![0.0; h],
            interior: true,
            alpha: f64::INFINITY,
            viol_s: f64::NEG_INFINITY,
            viol_z: f64::NEG_INFINITY,
            ..Partial::default()
        }
    }

    /// Combines two shards' parts.
    fn merge(mut self, o: Partial) -> Partial {
        let add = |x: &mut Vec<f64>, y: &[f64]| {
            if x.len() < y.len() {
                x.resize(y.len(), 0.0);
            }
            for (a, b) in x.iter_mut().zip(y) {
                *a += b;
            }
        };
        add(&mut self.acc_g, &o.acc_g);
        add(&mut self.acc_i, &o.acc_i);
        add(&mut self.acc2_g, &o.acc2_g);
        add(&mut self.acc2_i, &o.acc2_i);
        add(&mut self.schur, &o.schur);
        self.diag += o.diag;
        self.id_cones.extend(o.id_cones);
        self.gap += o.gap;
        self.pcost += o.pcost;
        self.pinf = self.pinf.max(o.pinf);
        self.dinf = self.dinf.max(o.dinf);
        self.cnorm = self.cnorm.max(o.cnorm);
        self.interior &= o.interior;
        self.alpha = self.alpha.min(o.alpha);
        self.err = self.err.max(o.err);
        self.drift = self.drift.max(o.drift);
        self.viol_s = self.viol_s.max(o.viol_s);
        self.viol_z = self.viol_z.max(o.viol_z);
        self.failed |= o.failed;
        self
    }
}

/// A pass over the cones of every shard.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Job {
    /// The identity scaling (initial point).
    Identity,
    /// The initial point's right-hand side `bx_t = −a`, `bz = (0, d)`, and its elimination.
    InitRhs,
    /// After the initial solve: the slack tails `d + σ M u` and the violations of `ŝ = −ẑ`.
    InitViol,
    /// The initial point's shift into the interior.
    InitShift { shift_s: f64, shift_z: f64 },
    /// A warm start's slack tails and heads.
    WarmSlack,
    /// The standalone right-hand side pass (`refine`: of a dual row error).
    Rhs { refine: bool },
    /// Back substitution and step length.
    Direction { sys: System, refine: bool },
    /// Step (if `step`), residuals, scaling, predictor right-hand side, Schur complement.
    Top { alpha: f64, step: bool },
    /// The corrector's right-hand side.
    Corrector { sigma_mu: f64 },
    /// Rounding drift of the slack tails.
    Drift,
    /// Ends the helper thread.
    Exit,
}

impl Shard {
    fn resize(&mut self, pb: &ScaledProblem, first: usize, nc: usize) {
        let h = pb.h;
        self.h = h;
        self.nc = nc;
        self.first = first;
        self.n_g = pb.n_g.saturating_sub(first).min(nc);
        reset_all(
            [
                &mut self.d1,
                &mut self.s1,
                &mut self.z1,
                &mut self.bz1,
                &mut self.dz1,
            ],
            tail_len(h, nc),
            0.0,
        );
        reset_all(
            [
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
                &mut self.rt_ref,
                &mut self.vds,
                &mut self.vdz,
                &mut self.aff.dt,
                &mut self.aff.dz0,
                &mut self.aff.ds0,
                &mut self.aff.kdz,
                &mut self.cor.dt,
                &mut self.cor.dz0,
                &mut self.cor.ds0,
                &mut self.cor.kdz,
            ],
            nc,
            0.0,
        );
        reset_all(
            [&mut self.lanes, &mut self.lanes2, &mut self.scr_v],
            h,
            [0.0; LANES],
        );
        reset_all([&mut self.scr_x], VVT_BATCH * h, [0.0; LANES]);
        reset_all([&mut self.schur], h * h, [0.0; LANES]);
    }

    /// Copies the problem's per-cone data of this shard (σ, a, and `d` into the tail layout).
    fn load(&mut self, pb: &ScaledProblem) {
        let h = pb.h;
        let range = self.first..self.first + self.nc;
        self.sigma.clear();
        self.sigma.extend_from_slice(&pb.sigma[range.clone()]);
        self.weight.clear();
        self.weight.extend_from_slice(&pb.weight[range.clone()]);
        for (lc, c) in range.enumerate() {
            let d = &pb.d[c * h..(c + 1) * h];
            let base = tail_base(lc, h);
            for (i, x) in d.iter().enumerate() {
                self.d1[base + i * LANES] = *x;
            }
        }
    }

    /// Runs one job on this shard.
    #[inline(always)]
    fn run(&mut self, hv: &HVecs, job: Job) -> Partial {
        // A pass cut short (a caught panic) may have left partial row sums.
        for acc in self.lanes.iter_mut().chain(self.lanes2.iter_mut()) {
            *acc = [0.0; LANES];
        }
        match job {
            Job::Identity => {
                // v₁ = vcs·s₁ − vcz·z₁ must vanish: the tails may still hold a failed previous
                // solve's non-finite values (0·NaN is NaN), and the initial point rewrites
                // both anyway.
                self.s1.fill(0.0);
                self.z1.fill(0.0);
                self.beta.fill(1.0);
                self.a.fill(0.0);
                self.v0.fill(1.0);
                self.vcs.fill(0.0);
                self.vcz.fill(0.0);
                let mut out = Partial::new(self.h);
                out.diag = self.n_g as f64;
                for _ in self.n_g..self.nc {
                    out.id_cones.push((1.0, 0.0, vec![0.0; self.h]));
                }
                out
            }
            Job::InitRhs => {
                for c in 0..self.nc {
                    self.rx_t[c] = -self.weight[c];
                }
                self.bz0.fill(0.0);
                self.r0.fill(0.0);
                self.bz1.copy_from_slice(&self.d1);
                self.rhs(false)
            }
            Job::InitViol => {
                self.slack_tails(hv);
                let mut out = Partial::new(self.h);
                for c in 0..self.nc {
                    let n1 = self.ss[c].sqrt();
                    out.viol_s = out.viol_s.max(n1 + self.cor.dz0[c]); // −ŝ₀ + ‖ŝ₁‖, ŝ = −ẑ
                    out.viol_z = out.viol_z.max(n1 - self.cor.dz0[c]);
                }
                out.interior = self.cor.dz0.iter().chain(&self.dz1).all(|x| x.is_finite());
                out
            }
            Job::InitShift { shift_s, shift_z } => {
                for c in 0..self.nc {
                    self.s0[c] = -self.cor.dz0[c] + shift_s;
                    self.z0[c] = self.cor.dz0[c] + shift_z;
                    self.t[c] = self.cor.dt[c];
                }
                self.z1.copy_from_slice(&self.dz1);
                Partial::new(self.h)
            }
            Job::WarmSlack => {
                self.slack_tails(hv);
                for c in 0..self.nc {
                    let t = self.ss[c].sqrt() + 1.0;
                    self.s0[c] = t;
                    self.t[c] = t;
                }
                Partial::new(self.h)
            }
            Job::Rhs { refine } => self.rhs(refine),
            Job::Direction { sys, refine } => self.direction(hv, sys, refine),
            Job::Top { alpha, step } => self.top(hv, alpha, step),
            Job::Corrector { sigma_mu } => self.corrector(hv, sigma_mu),
            Job::Drift => self.drift(hv),
            Job::Exit => Partial::new(self.h),
        }
    }

    /// Puts the slack tails on their affine set at the current u, `s_{c,1} = d_c + σ_c M_c u`,
    /// with `‖s_{c,1}‖²` into `ss`.
    #[inline(always)]
    fn slack_tails(&mut self, hv: &HVecs) {
        let (h, nc) = (self.h, self.nc);
        let (s1_t, d1_t): (&mut [f64], &[f64]) = (&mut self.s1, &self.d1);
        for (part, m, _) in parts(self.n_g, nc, &hv.gu, &hv.u) {
            let m = &m[..h];
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&self.sigma, c0);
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
                self.ss[c0..c0 + L].copy_from_slice(&ss);
            });
        }
    }

    /// Rounding drift of the slack tails, `max |s₁ − (d + σ M u)|` (one pass over `s₁, d₁`);
    /// the directions take it as 0 (see [`Shard`]).
    #[inline(always)]
    fn drift(&mut self, hv: &HVecs) -> Partial {
        let h = self.h;
        let mut pinf_l = [0.0f64; LANES];
        let (s1_t, d1_t): (&[f64], &[f64]) = (&self.s1, &self.d1);
        for (part, m, _) in parts(self.n_g, self.nc, &hv.gu, &hv.u) {
            let m = &m[..h];
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&self.sigma, c0);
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
        let mut out = Partial::new(h);
        out.drift = pinf_l.iter().fold(0.0f64, |a, &x| a.max(x));
        out
    }

    /// Right-hand side of a Newton system, standalone (the initial point, refinement steps and
    /// the tests; the predictor's and corrector's are fused into [`Self::top`] and
    /// [`Self::corrector`]): `p_c = v₁ᵀbz₁`, [`rhs_coeffs`], and the row sums `Σ_c σ ρ̄_c`.
    /// With `refine`, the right-hand side is the dual row error `rt_ref` (and `ru_ref`, used
    /// by the caller) with `bz = 0`; otherwise `(rx_t, bz0, bz1)`.
    #[inline(always)]
    fn rhs(&mut self, refine: bool) -> Partial {
        let (h, nc) = (self.h, self.nc);
        let zb = if refine { 0.0 } else { 1.0 };
        let mut out = Partial::new(h);
        let (s1_t, z1_t, bz1_t): (&[f64], &[f64], &[f64]) = (&self.s1, &self.z1, &self.bz1);
        let bx_t: &[f64] = if refine { &self.rt_ref } else { &self.rx_t };
        for (part, _, is_g) in parts(self.n_g, nc, &[], &[]) {
            tiles!(part, |c0, L| {
                let (vcs, vcz) = (tile::<L>(&self.vcs, c0), tile::<L>(&self.vcz, c0));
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
                    tile::<L>(&self.v0, c0),
                    tile::<L>(&self.a, c0),
                    tile::<L>(&self.beta, c0),
                    tile::<L>(&self.sigma, c0),
                );
                let (bxt, bz0t) = (tile::<L>(bx_t, c0), tile::<L>(&self.bz0, c0));
                let mut rc = RhsTile::<L>::default();
                for l in 0..L {
                    rc.set(
                        l,
                        rhs_coeffs(v0t[l], at[l], betat[l], sg[l], bxt[l], bz0t[l], p[l], zb),
                    );
                }
                store_rhs!(self, c0, rc, &p);
                let (kb, kv) = (rc.kb, rc.kv);
                let lanes = &mut self.lanes[..h];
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
            fold_lanes(
                &mut self.lanes,
                if is_g { &mut out.acc_g } else { &mut out.acc_i },
            );
        }
        out
    }

    /// Back substitution of a solved `du` and the step length along the direction, in one pass
    /// over the tails. Per tile: `vm = v₁ᵀM du_δ` (`du_δ` = `dud`, the whole `du` or a
    /// refinement's correction), then the scalars `dt = τ − σ η_h vm/h₀`,
    /// `dz₀` and `kdz` (added to the direction's with `refine`, so that the direction is that
    /// of the refined `du`), `ds₀ = dt − r₀`; then the rows `dz₁ = (−σ M du − bz₁)/β² + kdz·v₁`
    /// (written to `dz1` for the corrector), their row sums `Σ σ dz₁` (the dual row check),
    /// and the step-length dots `s₁ᵀds₁, ‖ds₁‖², z₁ᵀdz₁, ‖dz₁‖²` (for the predictor also
    /// `v₁ᵀds₁, v₁ᵀdz₁`). Returns the largest step keeping the cones' `s, z` inside
    /// ([`soc::max_step_scalars_branchless`] per cone) and the heads' dual row error
    /// `rt_ref = rx_t + dz₀`.
    #[inline(always)]
    fn direction(&mut self, hv: &HVecs, sys: System, refine: bool) -> Partial {
        let (h, nc) = (self.h, self.nc);
        let pred = sys == System::Predictor;
        let zb = if refine { 0.0 } else { 1.0 };
        let mut out = Partial::new(h);
        let (s1_t, z1_t): (&[f64], &[f64]) = (&self.s1, &self.z1);
        let bz1_t: &[f64] = if pred { &self.s1 } else { &self.bz1 };
        let dz1_t: &mut [f64] = &mut self.dz1;
        let DirCones { dt, dz0, ds0, kdz } = match sys {
            System::Predictor => &mut self.aff,
            System::Corrector => &mut self.cor,
        };
        let (du, m) = hv.dir(sys);
        let mut alpha = f64::INFINITY;
        for (part, (m_tot, m_del), is_g) in [
            (0..self.n_g, (m, &hv.md[..]), true),
            (self.n_g..nc, (du, &hv.dud[..]), false),
        ] {
            let (m_tot, m_del) = (&m_tot[..h], &m_del[..h]);
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&self.sigma, c0);
                let (vcs, vcz) = (tile::<L>(&self.vcs, c0), tile::<L>(&self.vcz, c0));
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
                // v₁ᵀy₁ = −σ vm − p is known. With `refine`, the correction is added to the
                // direction's scalars.
                let mut ib2 = [0.0f64; L];
                let (tau, eta_h, h0t) = (
                    tile::<L>(&self.tau, c0),
                    tile::<L>(&self.eta_h, c0),
                    tile::<L>(&self.h0, c0),
                );
                let (bz0t, pt, v0t, at, betat, r0t) = (
                    tile::<L>(&self.bz0, c0),
                    tile::<L>(&self.p, c0),
                    tile::<L>(&self.v0, c0),
                    tile::<L>(&self.a, c0),
                    tile::<L>(&self.beta, c0),
                    tile::<L>(&self.r0, c0),
                );
                let (mut dtt, mut dz0t, mut kd) =
                    (tile::<L>(dt, c0), tile::<L>(dz0, c0), tile::<L>(kdz, c0));
                let (rxt, mut rtr) = (tile::<L>(&self.rx_t, c0), [0.0f64; L]);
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
                    rtr[l] = rxt[l] + dz0t[l];
                }
                dt[c0..c0 + L].copy_from_slice(&dtt);
                dz0[c0..c0 + L].copy_from_slice(&dz0t);
                kdz[c0..c0 + L].copy_from_slice(&kd);
                ds0[c0..c0 + L].copy_from_slice(&ds0t);
                self.rt_ref[c0..c0 + L].copy_from_slice(&rtr);
                for x in rtr {
                    out.err = out.err.max(x.abs());
                }
                // (2) dz₁ rows, Σ σ dz₁ and the dots.
                let (mut sds, mut dsds, mut zdz, mut dzdz) =
                    ([0.0f64; L], [0.0f64; L], [0.0f64; L], [0.0f64; L]);
                let (mut vds, mut vdz) = ([0.0f64; L], [0.0f64; L]);
                let lanes = &mut self.lanes[..h];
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
                    self.vds[c0..c0 + L].copy_from_slice(&vds);
                    self.vdz[c0..c0 + L].copy_from_slice(&vdz);
                }
                let (s0, ss, z0, zz) = (
                    tile::<L>(&self.s0, c0),
                    tile::<L>(&self.ss, c0),
                    tile::<L>(&self.z0, c0),
                    tile::<L>(&self.zz, c0),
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
            fold_lanes(
                &mut self.lanes,
                if is_g { &mut out.acc_g } else { &mut out.acc_i },
            );
        }
        out.alpha = alpha;
        out
    }

    /// Top of an iteration, one pass over the tails. Per tile:
    /// (0) the step of the previous iteration, `s += α ds`, `z += α dz` (heads and tails; if
    /// `step`), the residuals of the heads, `‖s₁‖², ‖z₁‖², s₁ᵀz₁` and the row sums `Σ σ z₁` of
    /// the dual residual; the NT scaling ([`nt_coeffs`]);
    /// (1) `v₁` with `‖v₁‖², v₁ᵀz₁` and the predictor's `p = v₁ᵀs₁`; then `λ₀`, and the
    /// predictor's [`rhs_coeffs`] (its right-hand side is `bx = −r_x`, `bz = s − r_z`, with
    /// `bz₁ = s₁` as `r₁` is taken as 0);
    /// (2) `λ₁` with `‖λ₁‖²`, and the predictor's row sums `Σ σ ρ̄`;
    /// (3) the Schur complement's `V Vᵀ` (columns `√κ/β · v₁`), lane by lane.
    #[inline(always)]
    fn top(&mut self, hv: &HVecs, alpha: f64, step: bool) -> Partial {
        let (h, nc, n_g) = (self.h, self.nc, self.n_g);
        let mut out = Partial::new(h);
        out.acc2_g = vec![0.0; h];
        out.acc2_i = vec![0.0; h];
        // Heads: step, residuals, the predictor's right-hand side.
        for c in 0..nc {
            if step {
                self.t[c] += alpha * self.cor.dt[c];
                self.s0[c] += alpha * self.cor.ds0[c];
                self.z0[c] += alpha * self.cor.dz0[c];
            }
            self.r0[c] = self.s0[c] - self.t[c];
            out.pinf = out.pinf.max(self.r0[c].abs());
            self.r_t[c] = self.weight[c] - self.z0[c];
            out.dinf = out.dinf.max(self.r_t[c].abs());
            out.cnorm = out.cnorm.max(self.weight[c].abs());
            out.pcost += self.weight[c] * self.t[c];
            out.gap += self.s0[c] * self.z0[c];
            self.rx_t[c] = -self.r_t[c];
            self.bz0[c] = self.s0[c] - self.r0[c];
        }
        let mut ok = true;
        let mut gap_l = [0.0f64; LANES];
        let mut diag_l = [0.0f64; LANES];
        self.schur.fill([0.0; LANES]);
        let (s1_t, z1_t, dz1_t): (&mut [f64], &mut [f64], &[f64]) =
            (&mut self.s1, &mut self.z1, &self.dz1);
        for (part, mdu, is_g) in parts(n_g, nc, &hv.cor_m, &hv.cor_du) {
            let mdu = &mdu[..h];
            // Full scenario tiles whose f·v₁ wait in scr_x for the batched V Vᵀ.
            let mut batched = 0;
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&self.sigma, c0);
                // (0) Step and the dots of the new iterate.
                let (mut ss, mut zz, mut sz) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
                {
                    let sr = &mut rows_mut(s1_t, c0, h)[..h];
                    let zr = &mut rows_mut(z1_t, c0, h)[..h];
                    let dzr = &rows(dz1_t, c0, h)[..h];
                    let lanes = &mut self.lanes[..h];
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
                self.ss[c0..c0 + L].copy_from_slice(&ss);
                self.zz[c0..c0 + L].copy_from_slice(&zz);
                // Scaling.
                let (s0t, z0t) = (tile::<L>(&self.s0, c0), tile::<L>(&self.z0, c0));
                let (mut v0t, mut betat, mut vcs, mut vcz) =
                    ([0.0f64; L], [0.0f64; L], [0.0f64; L], [0.0f64; L]);
                let mut okt = [true; L];
                for l in 0..L {
                    (v0t[l], betat[l], vcs[l], vcz[l], okt[l]) =
                        nt_coeffs(s0t[l], z0t[l], ss[l], zz[l], sz[l]);
                }
                ok &= okt.iter().all(|&x| x);
                self.v0[c0..c0 + L].copy_from_slice(&v0t);
                self.beta[c0..c0 + L].copy_from_slice(&betat);
                self.vcs[c0..c0 + L].copy_from_slice(&vcs);
                self.vcz[c0..c0 + L].copy_from_slice(&vcz);
                // (1) v₁ (kept in scr_v), ‖v₁‖², v₁ᵀz₁, p = v₁ᵀs₁.
                let sr = &rows(s1_t, c0, h)[..h];
                let zr = &rows(z1_t, c0, h)[..h];
                let scr_v = &mut self.scr_v[..h];
                let scr_x = &mut self.scr_x[batched * h..(batched + 1) * h];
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
                let (rxt, bz0t) = (tile::<L>(&self.rx_t, c0), tile::<L>(&self.bz0, c0));
                let mut rc = RhsTile::<L>::default();
                for l in 0..L {
                    let vzf = v0t[l] * z0t[l] + vz[l];
                    lam0[l] = betat[l] * (2.0 * v0t[l] * vzf - z0t[l]);
                    k5[l] = 2.0 * vzf;
                    let b2 = 1.0 / (betat[l] * betat[l]);
                    let kappa = 8.0 * (1.0 + a[l]) / (1.0 + 8.0 * a[l] * (1.0 + a[l]));
                    f[l] = (kappa * b2).sqrt();
                    diag_l[l] += if is_g { b2 } else { 0.0 };
                    rc.set(
                        l,
                        rhs_coeffs(v0t[l], a[l], betat[l], sg[l], rxt[l], bz0t[l], p[l], 1.0),
                    );
                }
                store_rhs!(self, c0, rc, &p);
                let (kb, kv) = (rc.kb, rc.kv);
                self.a[c0..c0 + L].copy_from_slice(&a);
                self.k5[c0..c0 + L].copy_from_slice(&k5);
                self.lam0[c0..c0 + L].copy_from_slice(&lam0);
                // (2) λ₁ and ‖λ₁‖²; f·v₁ into scr_x; the predictor's row sums.
                let lanes2 = &mut self.lanes2[..h];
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
                    set_lanes(&mut scr_x[i], c0, fv);
                    add_lanes(&mut lanes2[i], x);
                }
                self.ll[c0..c0 + L].copy_from_slice(&ll);
                if is_g && L == LANES {
                    // (3) V Vᵀ: a full tile joins the batch, summed once it is full.
                    batched += 1;
                    if batched == VVT_BATCH {
                        vvt_batch(&self.scr_x, batched, h, &mut self.schur);
                        batched = 0;
                    }
                } else if is_g {
                    // (3) V Vᵀ of a partial tile, lower triangle, lane by lane (its columns in
                    // this batch slot of scr_x).
                    let schur = &mut self.schur[..h * h];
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
                } else {
                    for l in 0..L {
                        let v: Vec<f64> = scr_v.iter().map(|r| r[(c0 + l) % LANES]).collect();
                        out.id_cones.push((betat[l], a[l], v));
                    }
                }
            });
            if batched > 0 {
                vvt_batch(&self.scr_x, batched, h, &mut self.schur);
            }
            if is_g {
                fold_lanes(&mut self.lanes, &mut out.acc_g);
                fold_lanes(&mut self.lanes2, &mut out.acc2_g);
            } else {
                fold_lanes(&mut self.lanes, &mut out.acc_i);
                fold_lanes(&mut self.lanes2, &mut out.acc2_i);
            }
        }
        out.schur = self.schur.iter().map(|x| x.iter().sum()).collect();
        out.diag = diag_l.iter().sum();
        out.gap += gap_l.iter().sum::<f64>();
        out.interior = ok;
        out
    }

    /// Corrector right-hand side: `bx = −r_x`, `bz = −r_z − Wξ` with
    /// `ξ = λ ⧵ (−λ∘λ − (W⁻¹ds_a)∘(W dz_a) + σμe)` from the affine direction, and its
    /// [`rhs_coeffs`] and row sums. With `a₁ = W⁻¹ds`, `a₂ = W dz` (each `(scalar)·v₁ +
    /// (scalar)·ds₁`, resp. `dz₁`, rebuilt per row), per tile: (1) `a₁ᵀa₂, λ₁ᵀa₁, λ₁ᵀa₂` (with
    /// `v₁ᵀds₁, v₁ᵀdz₁` from the predictor's direction pass); (2) `ξ₁` (kept in `scr_x`) with
    /// `v₁ᵀξ₁`; (3) `bz₁ = −β(2(vᵀξ)v₁ + ξ₁)` (r₁ taken as 0) into `bz1`, with `p = v₁ᵀbz₁`;
    /// (4) the row sums `Σ σ ρ̄`.
    #[inline(always)]
    fn corrector(&mut self, hv: &HVecs, sigma_mu: f64) -> Partial {
        let (h, nc) = (self.h, self.nc);
        let mut out = Partial::new(h);
        for c in 0..nc {
            self.rx_t[c] = -self.r_t[c];
        }
        let (s1_t, z1_t): (&[f64], &[f64]) = (&self.s1, &self.z1);
        let bz1_t: &mut [f64] = &mut self.bz1;
        let aff = &self.aff;
        for (part, mdu, is_g) in parts(self.n_g, nc, &hv.aff_m, &hv.aff_du) {
            let mdu = &mdu[..h];
            tiles!(part, |c0, L| {
                let sg = tile::<L>(&self.sigma, c0);
                let (vcs, vcz) = (tile::<L>(&self.vcs, c0), tile::<L>(&self.vcz, c0));
                let (beta, v0t, k5) = (
                    tile::<L>(&self.beta, c0),
                    tile::<L>(&self.v0, c0),
                    tile::<L>(&self.k5, c0),
                );
                let (ds0t, dz0t, kdz) = (
                    tile::<L>(&aff.ds0, c0),
                    tile::<L>(&aff.dz0, c0),
                    tile::<L>(&aff.kdz, c0),
                );
                let (vds, vdz) = (tile::<L>(&self.vds, c0), tile::<L>(&self.vdz, c0));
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
                let (lam0, llt) = (tile::<L>(&self.lam0, c0), tile::<L>(&self.ll, c0));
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
                let (scr_v, scr_x) = (&mut self.scr_v[..h], &mut self.scr_x[..h]);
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
                let r0t = tile::<L>(&self.r0, c0);
                for l in 0..L {
                    let vy = v0t[l] * xi0[l] + vxi[l];
                    bz0t[l] = -r0t[l] - beta[l] * (2.0 * v0t[l] * vy - xi0[l]);
                    k6[l] = 2.0 * vy;
                }
                self.bz0[c0..c0 + L].copy_from_slice(&bz0t);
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
                let (at, rxt) = (tile::<L>(&self.a, c0), tile::<L>(&self.rx_t, c0));
                let mut rc = RhsTile::<L>::default();
                for l in 0..L {
                    rc.set(
                        l,
                        rhs_coeffs(v0t[l], at[l], beta[l], sg[l], rxt[l], bz0t[l], p[l], 1.0),
                    );
                }
                store_rhs!(self, c0, rc, &p);
                let (kb, kv) = (rc.kb, rc.kv);
                // (4) Row sums Σ σ ρ̄ = Σ (kv v₁ + kb bz₁).
                let lanes = &mut self.lanes[..h];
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
            fold_lanes(
                &mut self.lanes,
                if is_g { &mut out.acc_g } else { &mut out.acc_i },
            );
        }
        out
    }
}

/// The helper thread's mailbox: a job, the H-vectors it reads, and the result, with
/// sequence numbers the two threads spin on (a solve's passes take 10 µs to a few ms, so a
/// blocking hand-off, tens of µs per wake-up, would cost more than it saves).
struct Mailbox {
    posted: AtomicU64,
    done: AtomicU64,
    job: Mutex<(Job, HVecs)>,
    result: Mutex<Partial>,
}

impl Mailbox {
    fn new() -> Self {
        Mailbox {
            posted: AtomicU64::new(0),
            done: AtomicU64::new(0),
            job: Mutex::new((Job::Exit, HVecs::default())),
            result: Mutex::new(Partial::default()),
        }
    }

    /// Posts a job for the helper.
    fn post(&self, job: Job, hv: &HVecs) {
        {
            let mut slot = self.job.lock().unwrap_or_else(|e| e.into_inner());
            slot.0 = job;
            slot.1.clone_from(hv);
        }
        self.posted.fetch_add(1, Ordering::Release);
    }

    /// Waits for the helper to finish the last posted job and takes its result.
    fn wait(&self) -> Partial {
        let target = self.posted.load(Ordering::Relaxed);
        spin_until(|| self.done.load(Ordering::Acquire) >= target);
        std::mem::take(&mut *self.result.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

/// Posts `Exit` to the helper when dropped (see `Ipm::run`).
struct ExitOnDrop<'m>(&'m Mailbox);

impl Drop for ExitOnDrop<'_> {
    fn drop(&mut self) {
        self.0.post(Job::Exit, &HVecs::default());
    }
}

/// Spins (then yields) until `ready()`: the helper and the caller each own a core during a
/// solve; yielding after a while keeps a descheduled peer from being starved.
#[inline]
fn spin_until(ready: impl Fn() -> bool) {
    let mut spins = 0u32;
    while !ready() {
        if spins < 20_000 {
            std::hint::spin_loop();
            spins += 1;
        } else {
            std::thread::yield_now();
        }
    }
}

/// The CPU the calling thread runs on (Linux), to start the helper on another one.
fn current_cpu() -> Option<usize> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: sched_getcpu has no preconditions.
        let cpu = unsafe { libc::sched_getcpu() };
        if cpu >= 0 {
            return Some(cpu as usize);
        }
    }
    None
}

/// Restricts the calling (helper) thread to the CPUs it may use except `cpu`, if any remain
/// (Linux). Measured: left to the scheduler, a helper spawned per solve started on the
/// caller's busy CPU and the two threads took turns there (K = 380: median 18 ms against
/// 8.6 ms on one thread); kept off the caller's CPU it runs beside it from the start.
fn keep_off_cpu(cpu: usize) {
    #[cfg(target_os = "linux")]
    // SAFETY: the set is a plain bit mask initialised by sched_getaffinity; the calls only
    // read and write it and this thread's affinity.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let size = std::mem::size_of::<libc::cpu_set_t>();
        if libc::sched_getaffinity(0, size, &mut set) != 0 || cpu >= libc::CPU_SETSIZE as usize {
            return;
        }
        libc::CPU_CLR(cpu, &mut set);
        if libc::CPU_COUNT(&set) > 0 {
            let _ = libc::sched_setaffinity(0, size, &set);
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = cpu;
}

/// The helper thread: runs posted jobs on its shard until `Exit`. A panic in a job is caught
/// and reported as a failed part; the solve checks every part and ends with
/// `StructuredStatus::NumericalError` on a failed one.
fn helper_loop(shard: &mut Shard, mb: &Mailbox, isa: Isa) {
    let mut seen = 0u64;
    loop {
        spin_until(|| mb.posted.load(Ordering::Acquire) > seen);
        seen = mb.posted.load(Ordering::Acquire);
        let (job, hv) = {
            let slot = mb.job.lock().unwrap_or_else(|e| e.into_inner());
            (slot.0, slot.1.clone())
        };
        let out = if job == Job::Exit {
            Partial::new(shard.h)
        } else {
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                isa.run_shard(shard, &hv, job)
            }))
            .unwrap_or_else(|_| Partial {
                failed: true,
                interior: false,
                ..Partial::new(shard.h)
            })
        };
        *mb.result.lock().unwrap_or_else(|e| e.into_inner()) = out;
        mb.done.store(seen, Ordering::Release);
        if job == Job::Exit {
            return;
        }
    }
}

/// The instruction set the passes were compiled for, chosen once per solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Isa {
    Generic,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Isa {
    fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f")
                && has!("avx512vl")
                && has!("avx512dq")
                && has!("avx2")
                && has!("fma")
            {
                return Isa::Avx512;
            }
            if has!("avx2") && has!("fma") {
                return Isa::Avx2;
            }
        }
        Isa::Generic
    }

    /// One job on one shard, in this instruction set (the helper thread's entry).
    fn run_shard(self, shard: &mut Shard, hv: &HVecs, job: Job) -> Partial {
        match self {
            Isa::Generic => shard.run(hv, job),
            // SAFETY: `detect` chose these only if the CPU supports their features.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { shard_avx2(shard, hv, job) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { shard_avx512(shard, hv, job) },
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn shard_avx2(shard: &mut Shard, hv: &HVecs, job: Job) -> Partial {
    shard.run(hv, job)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
unsafe fn shard_avx512(shard: &mut Shard, hv: &HVecs, job: Job) -> Partial {
    shard.run(hv, job)
}

/// Work arrays, sized once per (H, number of cones, shards) and reused: the cones in one or
/// two `Shard`s (one per thread, see [`StructuredSettings::threads`]) and the H-sized
/// rest of the iteration.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    g: Global,
    shards: Vec<Shard>,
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

/// Cones per shard below which a second thread is not used by the automatic setting (the
/// performance section of the `structured` module docs has the measurements: one thread at
/// K = 1, 10; two at K = 380, 9500).
const MIN_CONES_PER_THREAD: usize = 256;

/// CPUs this process may use, read once: `available_parallelism` reads cgroup files on
/// Linux, which has no place in every solve of a control step.
fn cpu_count() -> usize {
    static CPUS: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *CPUS.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// `LARIO_THREADS`, if set to a positive integer: the thread count the automatic setting
/// (`StructuredSettings::threads = 0`) uses (for campaigns that already run one solve per
/// core, and FMU hosts, which cannot set the solver's settings).
fn threads_from_env() -> Option<usize> {
    std::env::var("LARIO_THREADS")
        .ok()
        .and_then(|x| x.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
}

/// One solver instance: a problem plus reusable work arrays.
pub struct Ipm<'a> {
    pb: &'a ScaledProblem,
    settings: &'a StructuredSettings,
    w: &'a mut Workspace,
    warm: Option<Vec<f64>>,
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
        let parallel = cpu_count();
        let threads = match settings.threads {
            0 => match threads_from_env() {
                Some(n) => n.clamp(1, 2),
                None if parallel >= 2 && nc >= 2 * MIN_CONES_PER_THREAD => 2,
                None => 1,
            },
            n => n.min(2),
        };
        // Shard boundaries on tiles, the first shard the larger.
        let cut = if threads == 2 && nc > LANES {
            (nc / 2).div_ceil(LANES) * LANES
        } else {
            nc
        };
        let ranges: Vec<(usize, usize)> = if cut < nc {
            vec![(0, cut), (cut, nc - cut)]
        } else {
            vec![(0, nc)]
        };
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
        Ipm {
            pb,
            settings,
            w,
            warm: None,
        }
    }

    /// Runs the interior-point iteration from the given primal start (see `warm_primal`).
    pub fn run_from(&mut self, u_start: &[f64]) -> IpmOutput {
        self.warm = Some(u_start.to_vec());
        self.run()
    }

    /// Runs the interior-point iteration, on one thread or, with two shards, on this thread
    /// and a helper thread that lives for the solve.
    pub fn run(&mut self) -> IpmOutput {
        let isa = Isa::detect();
        let (pb, settings, warm) = (self.pb, self.settings, self.warm.take());
        let Workspace { g, shards } = &mut *self.w;
        let threaded = if shards.len() == 2 {
            let (first, rest) = shards.split_at_mut(1);
            let mb = Mailbox::new();
            let caller_cpu = current_cpu();
            std::thread::scope(|scope| {
                let helper_shard = &mut rest[0];
                let mbr = &mb;
                let spawned = std::thread::Builder::new()
                    .name("lario-ipm-helper".into())
                    .spawn_scoped(scope, move || {
                        if let Some(cpu) = caller_cpu {
                            keep_off_cpu(cpu);
                        }
                        helper_loop(helper_shard, mbr, isa)
                    });
                if spawned.is_err() {
                    // No thread to be had: both shards on this thread, below.
                    return None;
                }
                // Ends the helper however this thread leaves the scope: on a panic here the
                // scope would otherwise wait for a helper that never gets its `Exit`.
                let _exit = ExitOnDrop(&mb);
                let mut solve = Solve {
                    pb,
                    settings,
                    g: &mut *g,
                    local: first,
                    helper: Some(&mb),
                    isa,
                    top_failed: false,
                };
                Some(solve.run(warm.as_deref()))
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
                };
                solve.run(warm.as_deref())
            }
        };
        out.t = shards.iter().flat_map(|s| s.t.iter().copied()).collect();
        out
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

    /// Dispatches to the iteration compiled for the chosen instruction set.
    fn run(&mut self, warm: Option<&[f64]>) -> IpmOutput {
        match self.isa {
            Isa::Generic => self.run_generic(warm),
            // SAFETY: `Isa::detect` chose these only if the CPU supports their features.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { self.run_avx2(warm) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { self.run_avx512(warm) },
        }
    }

    /// [`Self::run_generic`] compiled with AVX2 and FMA enabled.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_avx2(&mut self, warm: Option<&[f64]>) -> IpmOutput {
        self.run_generic(warm)
    }

    /// [`Self::run_generic`] compiled with AVX-512 (F, VL, DQ), AVX2 and FMA enabled: a tile
    /// row of `LANES = 8` cones is one register.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
    unsafe fn run_avx512(&mut self, warm: Option<&[f64]>) -> IpmOutput {
        self.run_generic(warm)
    }

    /// Builds and factorises `P + D_hi + D_lo + Σ B_cᵀX_cB_c` (see the module docs) from the
    /// Schur parts of the last top pass (or of the identity scaling).
    #[inline(always)]
    fn factor(&mut self) -> Option<Reduced> {
        let h = self.pb.h;
        let g = &*self.g;
        // N = Σ_{scenario c} X̄_c = (Σ 1/β²) I − V Vᵀ, V with columns √κ_c/β_c · v₁.
        let mut nmat = DMatrix::<f64>::zeros(h, h);
        if g.schur.len() == h * h {
            for i in 0..h {
                for j in 0..=i {
                    let x = -g.schur[i * h + j];
                    nmat[(i, j)] = x;
                    nmat[(j, i)] = x;
                }
            }
        }
        for i in 0..h {
            nmat[(i, i)] += g.diag_sum;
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
        for (beta, a, v) in &g.id_cones {
            let b2 = 1.0 / (beta * beta);
            let kappa = 8.0 * (1.0 + a) / (1.0 + 8.0 * a * (1.0 + a));
            for j in 0..h {
                for i in 0..h {
                    mmat[(i, j)] -= kappa * b2 * v[i] * v[j];
                }
                mmat[(j, j)] += b2;
            }
        }
        // Box: D = z/s.
        for i in 0..h {
            mmat[(i, i)] += g.z_box[i] / g.s_box[i] + g.z_box[h + i] / g.s_box[h + i];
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

    /// Keeps the Schur parts of a top pass (or of the identity scaling) for [`Self::factor`].
    fn keep_schur(&mut self, part: &mut Partial) {
        self.g.diag_sum = part.diag;
        self.g.schur = std::mem::take(&mut part.schur);
        self.g.id_cones = std::mem::take(&mut part.id_cones);
    }

    /// Solves the reduced `H×H` system for the right-hand side whose row sums are in
    /// `acc, acc_i`: into the direction's `du` (or, with `refine`, the correction `dud`,
    /// added to it), and `G du` into its `m`. False if the solution is not finite.
    #[inline(always)]
    fn solve_reduced(&mut self, red: &Reduced, sys: System, refine: bool) -> bool {
        let (h, gg) = (self.pb.h, self.pb.g);
        let w = &mut *self.g;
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
        let hv = &mut w.hv;
        let (du, m) = match sys {
            System::Predictor => (&mut hv.aff_du, &mut hv.aff_m),
            System::Corrector => (&mut hv.cor_du, &mut hv.cor_m),
        };
        if refine {
            hv.dud.copy_from_slice(rhs.as_slice());
            for (x, d) in du.iter_mut().zip(&hv.dud) {
                *x += d;
            }
        } else {
            du.copy_from_slice(rhs.as_slice());
            hv.dud.copy_from_slice(du);
        }
        g_apply(gg, &hv.dud, &mut hv.md);
        g_apply(gg, du, m);
        true
    }

    /// The cone part of a direction ([`Shard::direction`] on every shard), then its box part
    /// and the dual row error `(ru_ref, rt_ref)`. Returns the largest step to the cone
    /// boundaries and the error's ∞-norm; `None` if a shard failed.
    #[inline(always)]
    fn direction(&mut self, sys: System, refine: bool) -> Option<(f64, f64)> {
        let (h, pb) = (self.pb.h, self.pb);
        let part = self.each(Job::Direction { sys, refine });
        if part.failed {
            return None;
        }
        let w = &mut *self.g;
        w.take_row_sums(pb.g, &part.acc_g, &part.acc_i);
        let (du, _) = w.hv.dir(sys);
        let dir = match sys {
            System::Predictor => &mut w.aff,
            System::Corrector => &mut w.cor,
        };
        // Box: dz = D(±du − bz), ds = −r ∓ du.
        let mut alpha = part.alpha;
        for i in 0..h {
            let dhi = w.z_box[i] / w.s_box[i];
            let dlo = w.z_box[h + i] / w.s_box[h + i];
            dir.dz_box[i] = dhi * (du[i] - w.bz_box[i]);
            dir.dz_box[h + i] = dlo * (-du[i] - w.bz_box[h + i]);
            dir.ds_box[i] = -w.r_box[i] - du[i];
            dir.ds_box[h + i] = -w.r_box[h + i] + du[i];
        }
        for i in 0..2 * h {
            if dir.ds_box[i] < 0.0 {
                alpha = alpha.min(-w.s_box[i] / dir.ds_box[i]);
            }
            if dir.dz_box[i] < 0.0 {
                alpha = alpha.min(-w.z_box[i] / dir.dz_box[i]);
            }
        }
        // Dual row error P̂dx + Aᵀdz − bx (u part; the t part is the shards' rt_ref).
        let mut err = part.err;
        for i in 0..h {
            let mut pdu = 0.0;
            if let Some(p) = &pb.p {
                for j in 0..h {
                    pdu += p[(i, j)] * du[j];
                }
            }
            w.ru_ref[i] =
                w.rx_u[i] - (pdu + dir.dz_box[i] - dir.dz_box[h + i] - w.acc[i] - w.acc_i[i]);
            err = err.max(w.ru_ref[i].abs());
        }
        Some((alpha, err))
    }

    /// Solves a Newton system whose right-hand side (row sums in `acc, acc_i`, per-cone
    /// coefficients) has been formed, then refines it on the dual row: at most `refine_steps`
    /// steps while the error exceeds `tol_feas·max(1, ‖c‖∞)/100` (a step along such a direction
    /// leaves a dual residual two orders below the stopping tolerance) and halves each step.
    /// The primal row holds exactly through `ds = σ M du` (with `r₁` taken as 0, see
    /// [`Shard`]). Returns the largest step to the cone boundaries, `None` if the solve was
    /// not finite.
    #[inline(always)]
    fn newton(&mut self, red: &Reduced, sys: System, cnorm: f64) -> Option<f64> {
        if !self.solve_reduced(red, sys, false) {
            return None;
        }
        let (mut alpha, mut err) = self.direction(sys, false)?;
        let threshold = 0.01 * self.settings.tol_feas * cnorm.max(1.0);
        let mut prev = f64::INFINITY;
        for _ in 0..self.settings.refine_steps {
            if err.is_nan() || err <= threshold || err >= 0.5 * prev {
                break;
            }
            prev = err;
            let part = self.each(Job::Rhs { refine: true });
            if part.failed {
                return None;
            }
            self.g.take_row_sums(self.pb.g, &part.acc_g, &part.acc_i);
            if !self.solve_reduced(red, sys, true) {
                return None;
            }
            (alpha, err) = self.direction(sys, true)?;
        }
        Some(alpha)
    }

    /// The top pass ([`Shard::top`] on every shard) plus the box and u parts: returns the
    /// residuals `(pres, dres, pcost, gap)` at the stepped iterate (without the drift of
    /// `r₁`, see [`Shard::drift`]) and whether every iterate is interior; leaves the
    /// predictor's right-hand side and the Schur parts.
    #[inline(always)]
    fn top(&mut self, alpha: f64, step: bool) -> (f64, f64, f64, f64, bool) {
        let (h, pb) = (self.pb.h, self.pb);
        {
            let w = &mut *self.g;
            if step {
                for i in 0..h {
                    w.hv.u[i] += alpha * w.hv.cor_du[i];
                }
                for i in 0..2 * h {
                    w.s_box[i] += alpha * w.cor.ds_box[i];
                    w.z_box[i] += alpha * w.cor.dz_box[i];
                }
            }
        }
        let mut part = self.each(Job::Top { alpha, step });
        self.top_failed = part.failed;
        self.keep_schur(&mut part);
        let w = &mut *self.g;
        let mut pinf = part.pinf;
        for i in 0..h {
            w.r_box[i] = w.s_box[i] + w.hv.u[i] - pb.hi[i];
            w.r_box[h + i] = w.s_box[h + i] - w.hv.u[i] + pb.lo[i];
            pinf = pinf.max(w.r_box[i].abs()).max(w.r_box[h + i].abs());
        }
        for i in 0..2 * h {
            w.bz_box[i] = w.s_box[i] - w.r_box[i];
        }
        let (mut pcost, mut gap, mut dinf, mut cnorm) =
            (part.pcost, part.gap, part.dinf, part.cnorm);
        // Dual residual r_u = P u + q + z_hi − z_lo − Σ σ M_cᵀ z_{c,1}.
        w.take_row_sums(pb.g, &part.acc_g, &part.acc_i);
        let mut pu = vec![0.0; h];
        if let Some(p) = &pb.p {
            for j in 0..h {
                for i in 0..h {
                    pu[i] += p[(i, j)] * w.hv.u[j];
                }
            }
        }
        for i in 0..h {
            w.r_u[i] = pu[i] + pb.q[i] + w.z_box[i] - w.z_box[h + i] - w.acc[i] - w.acc_i[i];
            dinf = dinf.max(w.r_u[i].abs());
            cnorm = cnorm.max(pb.q[i].abs());
            pcost += pb.q[i] * w.hv.u[i] + 0.5 * pu[i] * w.hv.u[i];
            gap += w.s_box[i] * w.z_box[i] + w.s_box[h + i] * w.z_box[h + i];
            w.rx_u[i] = -w.r_u[i];
        }
        // The predictor's row sums.
        w.take_row_sums(pb.g, &part.acc2_g, &part.acc2_i);
        let mut ok = part.interior && !part.failed;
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

    /// Rounding drift of the slack tails relative to `max(1, ‖b‖∞)` (see [`Shard::drift`]);
    /// +∞ if a shard failed.
    fn drift(&mut self) -> f64 {
        g_apply(self.pb.g, &self.g.hv.u.clone(), &mut self.g.hv.gu);
        let part = self.each(Job::Drift);
        if part.failed {
            return f64::INFINITY;
        }
        part.drift / self.g.bnorm.max(1.0)
    }

    /// The corrector's right-hand side ([`Shard::corrector`] on every shard, and the box).
    #[inline(always)]
    fn corrector_rhs(&mut self, sigma_mu: f64) -> bool {
        let h = self.pb.h;
        let part = self.each(Job::Corrector { sigma_mu });
        let w = &mut *self.g;
        w.take_row_sums(self.pb.g, &part.acc_g, &part.acc_i);
        for (d, r) in w.rx_u.iter_mut().zip(&w.r_u) {
            *d = -r;
        }
        // Box (LP cone): W = √(s/z), ξ = r_s/λ.
        for i in 0..2 * h {
            let wi = (w.s_box[i] / w.z_box[i]).sqrt();
            let a1 = w.aff.ds_box[i] / wi;
            let a2 = w.aff.dz_box[i] * wi;
            let l = w.lam_box[i];
            let rs = -l * l - a1 * a2 + sigma_mu;
            w.bz_box[i] = -w.r_box[i] - wi * (rs / l);
        }
        !part.failed
    }

    /// Initial point: solve the system with W = I for (x, ẑ), set ŝ = −ẑ, then shift both
    /// into the interior by (1 + max violation)·e.
    #[inline(always)]
    fn initial_point(&mut self) -> bool {
        let (h, pb) = (self.pb.h, self.pb);
        {
            let w = &mut *self.g;
            w.s_box.fill(1.0);
            w.z_box.fill(1.0);
            w.lam_box.fill(1.0);
        }
        let mut part = self.each(Job::Identity);
        if part.failed {
            return false;
        }
        self.keep_schur(&mut part);
        let Some(red) = self.factor() else {
            return false;
        };
        {
            let w = &mut *self.g;
            for i in 0..h {
                w.rx_u[i] = -pb.q[i];
                w.bz_box[i] = pb.hi[i];
                w.bz_box[h + i] = -pb.lo[i];
                w.r_box[i] = 0.0;
                w.r_box[h + i] = 0.0;
            }
        }
        let part = self.each(Job::InitRhs);
        if part.failed {
            return false;
        }
        self.g.take_row_sums(pb.g, &part.acc_g, &part.acc_i);
        if !self.solve_reduced(&red, System::Corrector, false) {
            return false;
        }
        // Writes ẑ₁ into dz1 (the step length is meaningless here).
        if self.direction(System::Corrector, false).is_none() {
            return false;
        }
        {
            let w = &mut *self.g;
            w.hv.u.copy_from_slice(&w.hv.cor_du);
            g_apply(pb.g, &w.hv.u.clone(), &mut w.hv.gu);
        }
        // ŝ = −ẑ (its tails stored as d + σ M u, which ŝ₁ equals); z = ẑ.
        let part = self.each(Job::InitViol);
        if part.failed || !part.interior {
            return false;
        }
        let (mut viol_s, mut viol_z) = (part.viol_s, part.viol_z);
        let w = &mut *self.g;
        let dz_box = &w.cor.dz_box;
        for i in 0..2 * h {
            viol_s = viol_s.max(dz_box[i]);
            viol_z = viol_z.max(-dz_box[i]);
        }
        let shift_s = if viol_s >= 0.0 { 1.0 + viol_s } else { 0.0 };
        let shift_z = if viol_z >= 0.0 { 1.0 + viol_z } else { 0.0 };
        for i in 0..2 * h {
            w.s_box[i] = -dz_box[i] + shift_s;
            w.z_box[i] = dz_box[i] + shift_z;
        }
        let finite =
            w.hv.u.iter().all(|x| x.is_finite()) && shift_s.is_finite() && shift_z.is_finite();
        let part = self.each(Job::InitShift { shift_s, shift_z });
        finite && !part.failed
    }

    /// Replaces the primal part of the default initial point by a given `u` (scaled): u is
    /// pulled 1 % of the box width inside the bounds, `t_c = ‖d_c + σ_c M_c u‖ + 1` and the
    /// slacks are `s = b − Ax` (primal feasible and interior); the duals keep the default
    /// start.
    #[inline(always)]
    fn warm_primal(&mut self, u_start: &[f64]) -> bool {
        let (h, pb) = (self.pb.h, self.pb);
        {
            let w = &mut *self.g;
            for i in 0..h {
                let margin = 0.01 * (pb.hi[i] - pb.lo[i]);
                w.hv.u[i] = u_start[i].clamp(pb.lo[i] + margin, pb.hi[i] - margin);
                w.s_box[i] = pb.hi[i] - w.hv.u[i];
                w.s_box[h + i] = w.hv.u[i] - pb.lo[i];
            }
            g_apply(pb.g, &w.hv.u.clone(), &mut w.hv.gu);
        }
        // The slack tails follow u (d + σ M u); the heads t_c = ‖tail‖ + 1.
        !self.each(Job::WarmSlack).failed
    }

    /// Gradient of the scaled objective `f(u) = ½uᵀPu + qᵀu + Σ_c a_c‖d_c + σ_c M_c u‖` at
    /// `u` (writes `grad`), and the columns `√(a_c/r_c)·ŷ_c` of its Hessian's rank-one part
    /// into `vs`; returns `Σ_{G cones} a_c/r_c`, or `None` if some `r_c = ‖y_c‖` is so small
    /// that f is not smooth there.
    fn smooth_grad(&mut self, u: &[f64], grad: &mut [f64]) -> Option<f64> {
        let h = self.pb.h;
        let pb = self.pb;
        let w = &mut *self.g;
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
                w.polish_dw[c] = a / r;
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
            at_hi[i] = self.g.z_box[i] > self.g.s_box[i];
            at_lo[i] = self.g.z_box[h + i] > self.g.s_box[h + i];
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
                let vmat = nalgebra::DMatrixView::from_slice(&self.g.vs[..h * n_g], h, n_g);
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
                let v = &self.g.vs[c * h..(c + 1) * h];
                let dw = self.g.polish_dw[c];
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

    /// The iteration itself (see [`Ipm::run`]). The step is applied at the top of the next
    /// iteration: the u and box parts in [`Self::top`], the cones' in the same pass that
    /// evaluates the residuals and the scaling there ([`Shard::top`]).
    #[inline(always)]
    fn run_generic(&mut self, warm: Option<&[f64]>) -> IpmOutput {
        let h = self.pb.h;
        let st = self.settings;
        let deg = (2 * h + self.pb.n_cones()) as f64;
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
        let started = std::time::Instant::now();
        if !self.initial_point() {
            return fail(StructuredStatus::NumericalError, 0, self);
        }
        if let Some(u_start) = warm {
            if u_start.len() == h
                && u_start.iter().all(|x| x.is_finite())
                && !self.warm_primal(u_start)
            {
                return fail(StructuredStatus::NumericalError, 0, self);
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
            if started.elapsed().as_secs_f64() > st.time_limit_s {
                let mut out = fail(StructuredStatus::TimeLimit, iter, self);
                out.pcost = pcost;
                return out;
            }
            iter += 1;
            if !interior {
                return fail(StructuredStatus::NumericalError, iter, self);
            }
            let Some(red) = self.factor() else {
                return fail(StructuredStatus::NumericalError, iter, self);
            };
            let mu = gap / deg;

            // ---- Predictor (affine) step: r_s = −λ∘λ, so ξ = −λ and Wξ = −s (its right-hand
            // side was formed by the top pass).
            let Some(alpha_aff) = self.newton(&red, System::Predictor, cnorm) else {
                return fail(StructuredStatus::NumericalError, iter, self);
            };
            let sigma = (1.0 - alpha_aff.min(1.0)).max(0.0).powi(3);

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
    fn slack(sh: &Shard, c: usize) -> Vec<f64> {
        get(&sh.s0, &sh.s1, sh.nc, c)
    }

    /// Cone `c`'s slack direction `(ds₀, σ_c M_c du)` of a direction.
    fn slack_step(sh: &Shard, dir: &DirCones, du: &[f64], m: &[f64], c: usize) -> Vec<f64> {
        let m = if c < sh.n_g { m } else { du };
        let mut ds = vec![dir.ds0[c]];
        ds.extend(m.iter().map(|x| sh.sigma[c] * x));
        ds
    }

    /// Cone `c`'s NT point `v = (v₀, vcs·s₁ − vcz·z₁)` as [`Shard::top`] leaves it.
    fn scaling_point(sh: &Shard, c: usize) -> Vec<f64> {
        let h = sh.h;
        let mut v = vec![sh.v0[c]];
        v.extend((0..h).map(|i| {
            let o = tail_base(c, h) + i * LANES;
            sh.vcs[c] * sh.s1[o] - sh.vcz[c] * sh.z1[o]
        }));
        v
    }

    /// Cone `c`'s affine `dz = (dz₀, (−σ M du − s₁)/β² + kdz·v₁)` (`bz₁ = s₁`).
    fn affine_dz(sh: &Shard, hv: &HVecs, c: usize) -> Vec<f64> {
        let h = sh.h;
        let m = if c < sh.n_g { &hv.aff_m } else { &hv.aff_du };
        let (v, s) = (scaling_point(sh, c), slack(sh, c));
        let ib2 = 1.0 / (sh.beta[c] * sh.beta[c]);
        let mut dz = vec![sh.aff.dz0[c]];
        dz.extend(
            (0..h).map(|i| ib2 * (-sh.sigma[c] * m[i] - s[1 + i]) + sh.aff.kdz[c] * v[1 + i]),
        );
        dz
    }

    /// A workspace for the problem with all cones in one shard, at a random strictly interior
    /// point (cones and box), after a top pass.
    fn interior_workspace(pb: &ScaledProblem, seed: u64) -> Workspace {
        let st = StructuredSettings {
            threads: 1,
            ..StructuredSettings::default()
        };
        let mut w = Workspace::default();
        let _ = Ipm::new(pb, &st, &mut w);
        let (h, nc) = (pb.h, pb.n_cones());
        let mut sd = seed;
        let g = &mut w.g;
        // A random u; the slack tails are then d + σ M u, the heads above their norm.
        for i in 0..h {
            g.hv.u[i] = lcg(&mut sd);
        }
        g_apply(pb.g, &g.hv.u.clone(), &mut g.hv.gu);
        let sh = &mut w.shards[0];
        sh.slack_tails(&g.hv);
        for c in 0..nc {
            let s = slack(sh, c);
            sh.s0[c] = soc::dot(&s[1..], &s[1..]).sqrt() + 0.3 + lcg(&mut sd).abs();
            sh.t[c] = sh.s0[c];
            let mut z: Vec<f64> = (0..=h).map(|_| lcg(&mut sd)).collect();
            z[0] = soc::dot(&z[1..], &z[1..]).sqrt() + 0.2 + lcg(&mut sd).abs();
            put(&mut sh.z0, &mut sh.z1, nc, c, &z);
        }
        for i in 0..2 * h {
            g.s_box[i] = 0.5 + lcg(&mut sd).abs();
            g.z_box[i] = 0.5 + lcg(&mut sd).abs();
        }
        w
    }

    /// The fused passes equal the one-cone kernels of `soc` applied cone by cone: the
    /// scaling and the predictor's right-hand side of `Shard::top` (against `Shard::rhs` with
    /// `bz₁ = s₁`), `Shard::corrector`, and the step length of `Shard::direction`.
    #[test]
    fn fused_passes_match_the_cone_kernels() {
        for n_g in [4, 11, 16] {
            fused_passes_case(n_g);
        }
    }

    fn fused_passes_case(n_g: usize) {
        let pb = tiny_problem(false, n_g);
        let mut w = interior_workspace(&pb, 21);
        let (h, m, nc) = (pb.h, pb.h + 1, pb.n_cones());
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-11 * (1.0 + a.abs().max(b.abs()));
        let Workspace { g, shards } = &mut w;
        let sh = &mut shards[0];
        let top = sh.top(&g.hv, 0.0, false);
        assert!(top.interior);
        // The predictor's right-hand side fused into top equals the standalone pass.
        sh.bz1.copy_from_slice(&sh.s1);
        let (tau, kv) = (sh.tau.clone(), sh.kv.clone());
        let alone = sh.rhs(false);
        for (x, y) in [
            (&top.acc2_g, &alone.acc_g),
            (&top.acc2_i, &alone.acc_i),
            (&tau, &sh.tau),
            (&kv, &sh.kv),
        ] {
            for (a, b) in x.iter().zip(y.iter()) {
                assert!(close(*a, *b), "{a} vs {b}");
            }
        }
        // A random affine direction (du, ds₀, dz₀, kdz, box) and residual r₀.
        let mut sd = 22u64;
        for x in
            g.hv.aff_du
                .iter_mut()
                .chain(sh.aff.ds0.iter_mut())
                .chain(sh.aff.dz0.iter_mut())
                .chain(sh.aff.kdz.iter_mut())
                .chain(g.aff.ds_box.iter_mut())
                .chain(g.aff.dz_box.iter_mut())
                .chain(sh.r0.iter_mut())
        {
            *x = lcg(&mut sd);
        }
        g_apply(pb.g, &g.hv.aff_du.clone(), &mut g.hv.aff_m);
        for c in 0..nc {
            // v₁ᵀds₁, v₁ᵀdz₁ as the predictor's direction pass leaves them.
            let (v, ds, dz) = (
                scaling_point(sh, c),
                slack_step(sh, &sh.aff, &g.hv.aff_du, &g.hv.aff_m, c),
                affine_dz(sh, &g.hv, c),
            );
            sh.vds[c] = soc::dot(&v[1..], &ds[1..]);
            sh.vdz[c] = soc::dot(&v[1..], &dz[1..]);
        }
        let sigma_mu = 0.37;
        let corr = sh.corrector(&g.hv, sigma_mu);
        let mut zs: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
        for c in 0..nc {
            let (s, z) = (slack(sh, c), get(&sh.z0, &sh.z1, nc, c));
            let mut v = vec![0.0; m];
            let beta = soc::nt_scaling(&s, &z, &mut v).expect("interior");
            assert!(close(beta, sh.beta[c]));
            let vv = scaling_point(sh, c);
            let mut lam = vec![0.0; m];
            soc::w_apply(beta, &v, &z, &mut lam);
            assert!(close(lam[0], sh.lam0[c]));
            assert!(close(soc::dot(&lam[1..], &lam[1..]), sh.ll[c]));
            for i in 0..m {
                assert!(close(v[i], vv[i]), "cone {c} v[{i}]: {} vs {}", v[i], vv[i]);
            }
            let ds = slack_step(sh, &sh.aff, &g.hv.aff_du, &g.hv.aff_m, c);
            let dz = affine_dz(sh, &g.hv, c);
            let (mut a1, mut a2, mut jp, mut ll, mut xi, mut wxi) = (
                vec![0.0; m],
                vec![0.0; m],
                vec![0.0; m],
                vec![0.0; m],
                vec![0.0; m],
                vec![0.0; m],
            );
            soc::winv_apply(beta, &v, &ds, &mut a1);
            soc::w_apply(beta, &v, &dz, &mut a2);
            soc::jordan_prod(&a1, &a2, &mut jp);
            soc::jordan_prod(&lam, &lam, &mut ll);
            for i in 0..m {
                ll[i] = -ll[i] - jp[i];
            }
            ll[0] += sigma_mu;
            soc::jordan_div(&lam, &ll, &mut xi);
            soc::w_apply(beta, &v, &xi, &mut wxi);
            let mut r = vec![0.0; m]; // r₁ taken as 0 by the method (see Shard)
            r[0] = sh.r0[c];
            let bz = get(&sh.bz0, &sh.bz1, nc, c);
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
        let st = StructuredSettings::default();
        let mut solve = Solve {
            pb: &pb,
            settings: &st,
            g,
            local: &mut shards[..],
            helper: None,
            isa: Isa::Generic,
            top_failed: false,
        };
        let mut top = top;
        solve.keep_schur(&mut top);
        solve.g.take_row_sums(pb.g, &corr.acc_g, &corr.acc_i);
        let red = solve.factor().expect("factor");
        assert!(solve.solve_reduced(&red, System::Corrector, false));
        let (alpha, _) = solve
            .direction(System::Corrector, false)
            .expect("direction");
        let (g, sh) = (&*solve.g, &solve.local[0]);
        let mut alpha_ref = f64::INFINITY;
        for (c, (s, z)) in zs.iter().enumerate() {
            let ds = slack_step(sh, &sh.cor, &g.hv.cor_du, &g.hv.cor_m, c);
            let dz = get(&sh.cor.dz0, &sh.dz1, nc, c);
            alpha_ref = alpha_ref
                .min(soc::max_step(s, &ds))
                .min(soc::max_step(z, &dz));
        }
        for i in 0..2 * h {
            if g.cor.ds_box[i] < 0.0 {
                alpha_ref = alpha_ref.min(-g.s_box[i] / g.cor.ds_box[i]);
            }
            if g.cor.dz_box[i] < 0.0 {
                alpha_ref = alpha_ref.min(-g.z_box[i] / g.cor.dz_box[i]);
            }
        }
        assert!(close(alpha, alpha_ref), "{alpha} vs {alpha_ref}");
    }

    /// The reduced solve (with refinement) equals a dense solve of
    /// [P̂ Aᵀ; A −WᵀW][dx; dz] = [bx; bz].
    #[test]
    fn reduced_solve_matches_dense_kkt() {
        // 157 scenario cones: two full batches of the top pass's V Vᵀ, a partial one and five
        // cones of a partial tile.
        for (with_p, n_g) in [(false, 4), (true, 4), (false, 11), (true, 16), (true, 157)] {
            let pb = tiny_problem(with_p, n_g);
            let st = StructuredSettings::default();
            let mut w = interior_workspace(&pb, 11);
            let (h, m, nc) = (pb.h, pb.h + 1, pb.n_cones());
            let mut sd = 12u64;
            let Workspace { g, shards } = &mut w;
            let mut solve = Solve {
                pb: &pb,
                settings: &st,
                g,
                local: &mut shards[..],
                helper: None,
                isa: Isa::Generic,
                top_failed: false,
            };
            let (.., interior) = solve.top(0.0, false);
            assert!(interior);
            let red = solve.factor().expect("factor");
            // Right-hand side.
            let nx = h + nc;
            let nz = 2 * h + nc * m;
            let rhs: Vec<f64> = (0..nx + nz).map(|_| lcg(&mut sd)).collect();
            solve.g.rx_u.copy_from_slice(&rhs[..h]);
            solve.g.bz_box.copy_from_slice(&rhs[nx..nx + 2 * h]);
            {
                let sh = &mut solve.local[0];
                sh.rx_t.copy_from_slice(&rhs[h..nx]);
                for c in 0..nc {
                    put(
                        &mut sh.bz0,
                        &mut sh.bz1,
                        nc,
                        c,
                        &rhs[nx + 2 * h + c * m..][..m],
                    );
                }
            }
            let part = solve.each(Job::Rhs { refine: false });
            solve.g.take_row_sums(pb.g, &part.acc_g, &part.acc_i);
            assert!(solve.newton(&red, System::Corrector, 1.0).is_some());
            let (g, sh) = (&*solve.g, &solve.local[0]);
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
                wtw[(i, i)] = g.s_box[i] / g.z_box[i];
            }
            for c in 0..nc {
                let r0 = 2 * h + c * m;
                let v = &scaling_point(sh, c);
                for j in 0..m {
                    let mut e = vec![0.0; m];
                    e[j] = 1.0;
                    let mut t = vec![0.0; m];
                    let mut t2 = vec![0.0; m];
                    soc::w_apply(sh.beta[c], v, &e, &mut t);
                    soc::w_apply(sh.beta[c], v, &t, &mut t2);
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
                err = err.max((sol[i] - g.hv.cor_du[i]).abs());
            }
            for c in 0..nc {
                err = err.max((sol[h + c] - sh.cor.dt[c]).abs());
            }
            for i in 0..2 * h {
                err = err.max((sol[nx + i] - g.cor.dz_box[i]).abs());
            }
            for c in 0..nc {
                let dz = get(&sh.cor.dz0, &sh.dz1, nc, c);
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

    /// Two shards (the second on the helper thread) give the one-shard result: the same plan
    /// and cost up to the rounding of the reductions' order.
    #[test]
    fn two_threads_match_one() {
        for n_g in [11, 40, 203] {
            let pb = tiny_problem(false, n_g);
            let solve = |threads: usize| {
                let st = StructuredSettings {
                    threads,
                    ..StructuredSettings::default()
                };
                let mut w = Workspace::default();
                let out = Ipm::new(&pb, &st, &mut w).run();
                (out, w.shards.len())
            };
            let ((one, n1), (two, n2)) = (solve(1), solve(2));
            assert_eq!((n1, n2), (1, 2), "shards for n_g = {n_g}");
            assert_eq!(one.status, StructuredStatus::Converged, "n_g = {n_g}");
            assert_eq!(two.status, StructuredStatus::Converged, "n_g = {n_g}");
            assert_eq!(one.t.len(), two.t.len());
            let du = one
                .u
                .iter()
                .zip(&two.u)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(du < 1e-8, "n_g = {n_g}: max |Δu| = {du}");
            assert!(
                (one.pcost - two.pcost).abs() <= 1e-9 * one.pcost.abs().max(1.0),
                "n_g = {n_g}: {} vs {}",
                one.pcost,
                two.pcost
            );
        }
    }
}
