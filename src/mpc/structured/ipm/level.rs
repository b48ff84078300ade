//! The level rows in the H-sized part of the iteration.
//!
//! # Rows (scaled units, see `scaling`)
//!
//! Row r bounds the cumulative release of its hour: `σ_r (G u)_{t_r} ≤ b_r` (σ = +1 the dry
//! side, −1 the flood side). As a conic row `a_r u + s_{1,r} = b_r`, `a_r = σ_r G_{t_r,·}`,
//! `s₁ ≥ 0`, it is an LP row like the box rows, only mapped through `G`. A soft row adds an
//! excess `e_r` with cost `ρ e_r`: `a_r u − e_r + s₁ = b_r`, `−e_r + s₂ = 0`, `s₂ ≥ 0`.
//!
//! # Elimination
//!
//! With `D = z/s` per LP row, the Newton equations of a hard row give `dz₁ = D₁(a du − bz₁)`,
//! so the reduced matrix gains `Σ_r D₁ a_rᵀa_r = gLᵀ diag(δ) L g`, `δ_t = Σ_{rows of hour t} D₁`,
//! and the right-hand side `Σ_r D₁ bz₁ a_rᵀ`. For a soft row the excess is eliminated in closed
//! form, as the cones' epigraph variables are: the e-row of the dual equations,
//! `−dz₁ − dz₂ = bx_e`, with `dz₁ = D₁(a du − de − bz₁)` and `dz₂ = D₂(−de − bz₂)` gives
//!
//! ```text
//! de  = (bx_e + D₁(a du − bz₁) − D₂ bz₂) / (D₁ + D₂),
//! dz₁ = D̃ (a du − b̃z),   D̃ = D₁D₂/(D₁ + D₂) = 1/(s₁/z₁ + s₂/z₂),   b̃z = bz₁ − bz₂ + bx_e/D₂,
//! ```
//!
//! so a soft row enters the reduced system exactly as a hard row with `D̃` and `b̃z`. Either way
//! the rows add one diagonal to an `H×H` sum of suffix sums: `O(H²)` per iteration, nothing per
//! cone. The e-row holds exactly by construction; `ds` comes from the primal rows, as for the
//! box.

use super::{gt_apply_in_place, LevelRows};

/// A Newton direction's part on the level rows.
#[derive(Debug, Clone, Default)]
pub(super) struct LevelDir {
    pub(super) ds1: Vec<f64>,
    pub(super) dz1: Vec<f64>,
    pub(super) ds2: Vec<f64>,
    pub(super) dz2: Vec<f64>,
    pub(super) de: Vec<f64>,
}

impl LevelDir {
    fn resize(&mut self, m: usize) {
        for v in [
            &mut self.ds1,
            &mut self.dz1,
            &mut self.ds2,
            &mut self.dz2,
            &mut self.de,
        ] {
            v.clear();
            v.resize(m, 0.0);
        }
    }
}

/// The iterate and the Newton data of the level rows (row 2 and the excess only for soft
/// rows).
#[derive(Debug, Clone, Default)]
pub(super) struct LevelState {
    /// Whether the rows take part in the Newton systems (off while the default start is
    /// computed without them, see [`LevelState::centred_start`]).
    pub(super) on: bool,
    /// The complementarity the rows start at (the box's mean s·z at the default start).
    pub(super) mu0: f64,
    pub(super) m: usize,
    pub(super) rho: Option<f64>,
    pub(super) s1: Vec<f64>,
    pub(super) z1: Vec<f64>,
    pub(super) s2: Vec<f64>,
    pub(super) z2: Vec<f64>,
    pub(super) e: Vec<f64>,
    pub(super) lam1: Vec<f64>,
    pub(super) lam2: Vec<f64>,
    pub(super) r1: Vec<f64>,
    pub(super) r2: Vec<f64>,
    pub(super) re: Vec<f64>,
    pub(super) bz1: Vec<f64>,
    pub(super) bz2: Vec<f64>,
    pub(super) bxe: Vec<f64>,
    pub(super) aff: LevelDir,
    pub(super) cor: LevelDir,
}

/// Which direction a call works on (mirrors `shard::System`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Which {
    Aff,
    Cor,
}

impl LevelState {
    /// Sizes the state for the rows (every vector zeroed) and switches them on.
    pub(super) fn resize(&mut self, rows: &LevelRows) {
        let m = rows.hour.len();
        self.m = m;
        self.rho = rows.penalty;
        self.on = true;
        for v in [
            &mut self.s1,
            &mut self.z1,
            &mut self.s2,
            &mut self.z2,
            &mut self.e,
            &mut self.lam1,
            &mut self.lam2,
            &mut self.r1,
            &mut self.r2,
            &mut self.re,
            &mut self.bz1,
            &mut self.bz2,
            &mut self.bxe,
        ] {
            v.clear();
            v.resize(m, 0.0);
        }
        self.aff.resize(m);
        self.cor.resize(m);
    }

    /// The rows' share of the barrier degree (one per LP row).
    pub(super) fn degree(&self) -> usize {
        if self.rho.is_some() {
            2 * self.m
        } else {
            self.m
        }
    }

    /// The soft rows' cost ρ (0 for hard rows), for ‖c‖∞.
    pub(super) fn cost_norm(&self) -> f64 {
        self.rho.unwrap_or(0.0)
    }

    fn dir(&mut self, which: Which) -> &mut LevelDir {
        match which {
            Which::Aff => &mut self.aff,
            Which::Cor => &mut self.cor,
        }
    }

    /// `1/D̃` of row r: `s₁/z₁`, plus `s₂/z₂` for a soft row.
    fn inv_dtilde(&self, r: usize) -> f64 {
        let w1 = self.s1[r] / self.z1[r];
        if self.rho.is_some() {
            w1 + self.s2[r] / self.z2[r]
        } else {
            w1
        }
    }

    /// `D̃·b̃z` of row r (see the module docs).
    fn dtilde_bz(&self, r: usize) -> f64 {
        let w1 = self.s1[r] / self.z1[r];
        match self.rho {
            None => self.bz1[r] / w1,
            Some(_) => {
                let w2 = self.s2[r] / self.z2[r];
                ((self.bz1[r] - self.bz2[r]) + self.bxe[r] * w2) / (w1 + w2)
            }
        }
    }

    /// The rows' start from `gu = G u` of a start computed without them, centred at the
    /// complementarity `mu0`: hard rows `s₁ = b − a u` where that leaves at least 1 (a storage
    /// unit), else 1 (the start is then primal infeasible there, which the method allows), and
    /// `z₁ = mu0/s₁`; soft rows `e = max(a u − b, 0) + 1`, so `s₁ = b − a u + e ≥ 1` and
    /// `s₂ = e`, with `z₁ = mu0/s₁` and `z₂ = max(ρ − z₁, mu0/s₂)` (near the e-row's
    /// `z₁ + z₂ = ρ`). Measured against the identity-scaled start of CVXOPT for all rows, which
    /// treats the rows as least-squares targets and leaves them badly centred: K = 1 near the dry
    /// level took steps of 0.06–0.14 for six iterations and ended NumericalError.
    pub(super) fn centred_start(&mut self, rows: &LevelRows, gu: &[f64], mu0: f64) {
        self.mu0 = mu0;
        let rho = self.rho.unwrap_or(0.0);
        for r in 0..self.m {
            let slack = rows.bound[r] - rows.sign[r] * gu[rows.hour[r]];
            if self.rho.is_some() {
                self.e[r] = (-slack).max(0.0) + 1.0;
                self.s1[r] = slack + self.e[r];
                self.s2[r] = self.e[r];
                self.z1[r] = mu0 / self.s1[r];
                self.z2[r] = (rho - self.z1[r]).max(mu0 / self.s2[r]);
            } else {
                self.s1[r] = slack.max(1.0);
                self.z1[r] = mu0 / self.s1[r];
            }
        }
        self.on = true;
    }

    /// Applies a step along the corrector direction.
    pub(super) fn step(&mut self, alpha: f64) {
        let soft = self.rho.is_some();
        for r in 0..self.m {
            self.s1[r] += alpha * self.cor.ds1[r];
            self.z1[r] += alpha * self.cor.dz1[r];
            if soft {
                self.s2[r] += alpha * self.cor.ds2[r];
                self.z2[r] += alpha * self.cor.dz2[r];
                self.e[r] += alpha * self.cor.de[r];
            }
        }
    }

    /// Residuals at the current iterate (`gu = G u`): sets `r₁, r₂, r_e`, the predictor's
    /// right-hand side (`bz = s − r`, `bx_e = −r_e`) and `λ = √(s z)`; adds `Σ_r σ_r z₁ a_r`
    /// (hourly, before `gLᵀ`) to `dual_hourly`. Returns (‖r_primal‖∞, ‖r_e‖∞, Σ s z, ρ Σ e,
    /// interior).
    pub(super) fn residuals(
        &mut self,
        rows: &LevelRows,
        gu: &[f64],
        dual_hourly: &mut [f64],
    ) -> (f64, f64, f64, f64, bool) {
        let soft = self.rho.is_some();
        let rho = self.rho.unwrap_or(0.0);
        let (mut pinf, mut dinf, mut gap, mut pcost, mut interior) =
            (0.0f64, 0.0f64, 0.0, 0.0, true);
        for r in 0..self.m {
            let au = rows.sign[r] * gu[rows.hour[r]];
            let e = if soft { self.e[r] } else { 0.0 };
            self.r1[r] = au - e + self.s1[r] - rows.bound[r];
            self.bz1[r] = self.s1[r] - self.r1[r];
            pinf = pinf.max(self.r1[r].abs());
            gap += self.s1[r] * self.z1[r];
            interior &= self.s1[r] > 0.0 && self.z1[r] > 0.0;
            self.lam1[r] = (self.s1[r] * self.z1[r]).sqrt();
            dual_hourly[rows.hour[r]] += rows.sign[r] * self.z1[r];
            if soft {
                self.r2[r] = self.s2[r] - e;
                self.bz2[r] = self.s2[r] - self.r2[r];
                self.re[r] = rho - self.z1[r] - self.z2[r];
                self.bxe[r] = -self.re[r];
                pinf = pinf.max(self.r2[r].abs());
                dinf = dinf.max(self.re[r].abs());
                gap += self.s2[r] * self.z2[r];
                pcost += rho * e;
                interior &= self.s2[r] > 0.0 && self.z2[r] > 0.0;
                self.lam2[r] = (self.s2[r] * self.z2[r]).sqrt();
            }
        }
        (pinf, dinf, gap, pcost, interior)
    }

    /// The corrector's right-hand side (LP rows: `W = √(s/z)`, `ξ = r_s/λ`,
    /// `r_s = −λ² − (W⁻¹ds_a)(W dz_a) + σμ`), from the affine direction; `bx_e = −r_e`.
    pub(super) fn corrector_rhs(&mut self, sigma_mu: f64) {
        let soft = self.rho.is_some();
        let lp = |s: f64, z: f64, l: f64, r: f64, ds: f64, dz: f64| {
            let wi = (s / z).sqrt();
            let rs = -l * l - (ds / wi) * (dz * wi) + sigma_mu;
            -r - wi * (rs / l)
        };
        for r in 0..self.m {
            self.bz1[r] = lp(
                self.s1[r],
                self.z1[r],
                self.lam1[r],
                self.r1[r],
                self.aff.ds1[r],
                self.aff.dz1[r],
            );
            if soft {
                self.bz2[r] = lp(
                    self.s2[r],
                    self.z2[r],
                    self.lam2[r],
                    self.r2[r],
                    self.aff.ds2[r],
                    self.aff.dz2[r],
                );
                self.bxe[r] = -self.re[r];
            }
        }
    }

    /// The rows' part of the reduced matrix, `δ_t = Σ_{rows of hour t} D̃_r` (to be mapped by
    /// `gLᵀ · L g`).
    pub(super) fn schur_diagonal(&self, rows: &LevelRows, h: usize) -> Vec<f64> {
        let mut delta = vec![0.0; h];
        for r in 0..self.m {
            delta[rows.hour[r]] += 1.0 / self.inv_dtilde(r);
        }
        delta
    }

    /// The rows' part of the reduced right-hand side, `gLᵀ(Σ_r σ_r D̃_r b̃z_r e_{t_r})`, added to
    /// `rhs`.
    pub(super) fn add_rhs(&self, rows: &LevelRows, g: f64, rhs: &mut [f64]) {
        let mut w = vec![0.0; rhs.len()];
        for r in 0..self.m {
            w[rows.hour[r]] += rows.sign[r] * self.dtilde_bz(r);
        }
        gt_apply_in_place(g, &mut w);
        for (x, y) in rhs.iter_mut().zip(&w) {
            *x += y;
        }
    }

    /// The rows' part of a direction from `gdu = G du`: dz, ds (and de) per row, the largest
    /// step to their boundaries folded into `alpha`, and `Σ_r σ_r dz₁ a_r` mapped by `gLᵀ`
    /// (the rows' part of `Aᵀdz` in the u dual row) into `aty`.
    pub(super) fn direction(
        &mut self,
        rows: &LevelRows,
        which: Which,
        g: f64,
        gdu: &[f64],
        alpha: &mut f64,
        aty: &mut [f64],
    ) {
        let soft = self.rho.is_some();
        aty.iter_mut().for_each(|x| *x = 0.0);
        for r in 0..self.m {
            let adu = rows.sign[r] * gdu[rows.hour[r]];
            let d1 = self.z1[r] / self.s1[r];
            let (ds1, dz1, ds2, dz2, de);
            if soft {
                let d2 = self.z2[r] / self.s2[r];
                de = (self.bxe[r] + d1 * (adu - self.bz1[r]) - d2 * self.bz2[r]) / (d1 + d2);
                dz1 = d1 * (adu - de - self.bz1[r]);
                dz2 = d2 * (-de - self.bz2[r]);
                ds1 = -self.r1[r] - adu + de;
                ds2 = -self.r2[r] + de;
            } else {
                de = 0.0;
                dz1 = d1 * (adu - self.bz1[r]);
                dz2 = 0.0;
                ds1 = -self.r1[r] - adu;
                ds2 = 0.0;
            }
            let checks: &[(f64, f64)] = if soft {
                &[
                    (self.s1[r], ds1),
                    (self.z1[r], dz1),
                    (self.s2[r], ds2),
                    (self.z2[r], dz2),
                ]
            } else {
                &[(self.s1[r], ds1), (self.z1[r], dz1)]
            };
            for &(x, dx) in checks {
                if dx < 0.0 {
                    *alpha = alpha.min(-x / dx);
                }
            }
            aty[rows.hour[r]] += rows.sign[r] * dz1;
            let d = self.dir(which);
            d.ds1[r] = ds1;
            d.dz1[r] = dz1;
            d.ds2[r] = ds2;
            d.dz2[r] = dz2;
            d.de[r] = de;
        }
        gt_apply_in_place(g, aty);
    }

    /// Whether some row is active (`z₁ > s₁`): the polish, which holds only the box's active
    /// bounds, is then skipped.
    pub(super) fn any_active(&self) -> bool {
        (0..self.m).any(|r| self.z1[r] > self.s1[r])
    }
}
