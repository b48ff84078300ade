//! One Newton system of an iteration, on the H-sized side.
//!
//! The cones' part of every step is a pass over the shards (`passes`); what is left is H-sized:
//!
//! - [`Solve::top`], [`Solve::corrector_rhs`], [`Solve::drift`]: run the top, corrector and
//!   drift passes and add the box and `u` parts (the step, the residuals, the box's right-hand
//!   side);
//! - [`Solve::factor`]: the reduced matrix `P + D_hi + D_lo + Σ B_cᵀX_cB_c` from the Schur
//!   parts of the last top pass (see the module docs of `ipm`, "Elimination"), factorised by
//!   Cholesky with a small regularisation if needed;
//! - [`Solve::solve_reduced`], [`Solve::direction`]: the solve for `du`, then the back
//!   substitution on the shards and the box, the step length and the dual row error;
//! - [`Solve::newton`]: both, then iterative refinement on the dual row.
//!
//! Why refinement and which rows are exact: near the optimum `W` is ill-conditioned and the
//! algebraically equivalent forms of the Newton equations differ numerically. `ds` is taken
//! from the primal row (exact), the dual row is refined iteratively (exact to the tolerance),
//! and the rounding is left in the linearised complementarity, which the centring absorbs.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

#[cfg(doc)]
use super::shard::{HVecs, Shard};
use super::shard::{Job, Partial, System};
use super::{g_apply, Solve};

/// The factorised reduced system of one iteration.
pub(super) struct Reduced {
    chol: Cholesky<f64, Dyn>,
}

/// The box part of a Newton direction (its `du` and `G du` are in [`HVecs`]).
#[derive(Debug, Clone, Default)]
pub(super) struct Direction {
    pub(super) dz_box: Vec<f64>,
    pub(super) ds_box: Vec<f64>,
}

impl Solve<'_> {
    /// Builds and factorises `P + D_hi + D_lo + Σ B_cᵀX_cB_c` (see the module docs) from the
    /// Schur parts of the last top pass (or of the identity scaling).
    #[inline(always)]
    pub(super) fn factor(&mut self) -> Option<Reduced> {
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
    pub(super) fn keep_schur(&mut self, part: &mut Partial) {
        self.g.diag_sum = part.diag;
        self.g.schur = std::mem::take(&mut part.schur);
        self.g.id_cones = std::mem::take(&mut part.id_cones);
    }

    /// Solves the reduced `H×H` system for the right-hand side whose row sums are in
    /// `acc, acc_i`: into the direction's `du` (or, with `refine`, the correction `dud`,
    /// added to it), and `G du` into its `m`. False if the solution is not finite.
    #[inline(always)]
    pub(super) fn solve_reduced(&mut self, red: &Reduced, sys: System, refine: bool) -> bool {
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
    pub(super) fn direction(&mut self, sys: System, refine: bool) -> Option<(f64, f64)> {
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
    pub(super) fn newton(&mut self, red: &Reduced, sys: System, cnorm: f64) -> Option<f64> {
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
    pub(super) fn top(&mut self, alpha: f64, step: bool) -> (f64, f64, f64, f64, bool) {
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
    pub(super) fn drift(&mut self) -> f64 {
        g_apply(self.pb.g, &self.g.hv.u.clone(), &mut self.g.hv.gu);
        let part = self.each(Job::Drift);
        if part.failed {
            return f64::INFINITY;
        }
        part.drift / self.g.bnorm.max(1.0)
    }

    /// The corrector's right-hand side ([`Shard::corrector`] on every shard, and the box).
    #[inline(always)]
    pub(super) fn corrector_rhs(&mut self, sigma_mu: f64) -> bool {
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
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{
        get, interior_workspace, lcg, put, scaling_point, tiny_problem,
    };
    use super::super::{Isa, Workspace};
    use super::*;
    use crate::mpc::structured::{soc, StructuredSettings};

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
}
