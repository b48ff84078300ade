//! The per-cone scalar formulas of the fused passes, one cone at a time but written so that a
//! loop over a tile's lanes vectorises: branch-free (a tile's square roots and divisions run
//! side by side), results kept in per-tile arrays and stored at once.
//!
//! - [`v_row`]: a row of the NT scaling point `v₁ = vcs·s₁ − vcz·z₁`, rebuilt where it is
//!   used instead of stored (see `Shard`).
//! - [`nt_coeffs`]: the NT scaling of a cone from its heads and three dot products of its tails.
//! - [`rhs_coeffs`], [`RhsTile`], [`store_rhs!`]: the elimination coefficients of a Newton
//!   right-hand side, per cone, and their store into the shard.
//! - [`CorrectorTile`]: the rows of `v₁, λ₁, W⁻¹ds, W dz` the corrector pass rebuilds.
//!
//! They are the formulas of the one-cone kernels of [`soc`], which stay the tested reference
//! (the tests of `passes` compare the passes with them cone by cone).

use super::lanes::{get_lanes, LANES};
#[cfg(doc)]
use super::shard::Shard;
use crate::mpc::structured::soc;

/// One row of `v₁ = vcs·s₁ − vcz·z₁`.
#[inline(always)]
pub(super) fn v_row<const L: usize>(
    s: &[f64; L],
    z: &[f64; L],
    vcs: &[f64; L],
    vcz: &[f64; L],
) -> [f64; L] {
    let mut v = [0.0f64; L];
    for l in 0..L {
        v[l] = s[l] * vcs[l] - z[l] * vcz[l];
    }
    v
}

/// NT scaling of one cone from `s₀, z₀, ‖s₁‖², ‖z₁‖², s₁ᵀz₁` (the formulas of
/// [`soc::nt_scaling`]): returns `(v₀, β, vcs, vcz, interior)` with `v₁ = vcs·s₁ − vcz·z₁`.
/// Branch-free, so a tile's square roots and divisions vectorise.
#[inline(always)]
pub(super) fn nt_coeffs(s0: f64, z0: f64, ss: f64, zz: f64, sz: f64) -> (f64, f64, f64, f64, bool) {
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
pub(super) fn rhs_coeffs(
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
pub(super) struct CorrectorTile<const L: usize> {
    pub(super) sg: [f64; L],
    pub(super) vcs: [f64; L],
    pub(super) vcz: [f64; L],
    pub(super) beta: [f64; L],
    pub(super) ib: [f64; L],
    pub(super) ib2: [f64; L],
    pub(super) k5: [f64; L],
    pub(super) kdz: [f64; L],
    pub(super) k1: [f64; L],
    pub(super) k2: [f64; L],
}

impl<const L: usize> CorrectorTile<L> {
    /// Row `(v₁, λ₁, a₁₁, a₂₁)` from the tile rows of `s₁, z₁` and `(M du_aff)_i`.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    pub(super) fn row(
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
pub(super) struct RhsTile<const L: usize> {
    pub(super) tau: [f64; L],
    pub(super) eta_h: [f64; L],
    pub(super) h0: [f64; L],
    pub(super) kb: [f64; L],
    pub(super) kv: [f64; L],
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
    pub(super) fn set(&mut self, l: usize, (tau, eta_h, h0, kb, kv): (f64, f64, f64, f64, f64)) {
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
pub(super) use store_rhs;
