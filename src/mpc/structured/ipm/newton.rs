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

use super::cholesky;
use super::level::Which;
#[cfg(doc)]
use super::shard::{HVecs, Shard};
use super::shard::{Job, Partial, System};
use super::{g_apply, Solve};

/// The factorised reduced system of one iteration.
pub(super) struct Reduced {
    chol: Cholesky<f64, Dyn>,
}

/// How [`Solve::factor`] ended.
pub(super) enum Factored {
    /// The factor.
    Done(Reduced),
    /// Not positive definite even with the largest regularisation, or not finite.
    Failed,
    /// The deadline passed ([`Solve::out_of_time`]).
    OutOfTime,
}

/// The box part of a Newton direction (its `du` and `G du` are in [`HVecs`]).
#[derive(Debug, Clone, Default)]
pub(super) struct Direction {
    pub(super) dz_box: Vec<f64>,
    pub(super) ds_box: Vec<f64>,
}

impl Solve<'_> {
    /// Builds and factorises `P + D_hi + D_lo + Σ B_cᵀX_cB_c` (see the module docs) from the
    /// Schur parts of the last top pass (or of the identity scaling), within the deadline.
    #[inline(always)]
    pub(super) fn factor(&mut self) -> Factored {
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
        let mut mmat = nmat;
        mmat *= g2;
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
        // Level rows: g²·Lᵀ diag(δ) L, whose (i, j) entry is g²·Σ_{t ≥ max(i, j)} δ_t.
        if let Some(rows) = self.level_rows() {
            let delta = g.lv.schur_diagonal(rows, h);
            let mut suffix = vec![0.0; h];
            let mut acc = 0.0;
            for t in (0..h).rev() {
                acc += delta[t];
                suffix[t] = g2 * acc;
            }
            for j in 0..h {
                for i in 0..h {
                    mmat[(i, j)] += suffix[i.max(j)];
                }
            }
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
            return Factored::Failed;
        }
        // In place, (m_ij + m_ji)/2 on both sides: the same numbers as (M + Mᵀ)/2.
        for j in 0..h {
            for i in j + 1..h {
                let mean = (mmat[(i, j)] + mmat[(j, i)]) * 0.5;
                mmat[(i, j)] = mean;
                mmat[(j, i)] = mean;
            }
        }
        let sym = mmat;
        let mut reg = 0.0;
        for _ in 0..4 {
            if self.out_of_time() {
                return Factored::OutOfTime;
            }
            let mut trial = sym.clone();
            for i in 0..h {
                trial[(i, i)] += reg;
            }
            match cholesky::factor_until(trial, self.deadline) {
                cholesky::Outcome::Factor(chol) => return Factored::Done(Reduced { chol }),
                cholesky::Outcome::OutOfTime => return Factored::OutOfTime,
                cholesky::Outcome::NotPositiveDefinite => {}
            }
            reg = if reg == 0.0 {
                1e-13 * maxdiag.max(1e-300)
            } else {
                reg * 1e3
            };
        }
        Factored::Failed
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
        let level = self.level_rows();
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
        if let (Some(rows), false) = (level, refine) {
            w.lv.add_rhs(rows, gg, rhs.as_mut_slice());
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
        let level = self.level_rows();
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
        // Level rows: their dz, ds from G du, and their part of Aᵀdz in the u dual row.
        let level_aty = level.map(|rows| {
            let (_, gdu) = w.hv.dir(sys);
            let which = match sys {
                System::Predictor => Which::Aff,
                System::Corrector => Which::Cor,
            };
            let mut aty = vec![0.0; h];
            w.lv.direction(rows, which, pb.g, gdu, &mut alpha, &mut aty);
            aty
        });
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
            if let Some(aty) = &level_aty {
                w.ru_ref[i] -= aty[i];
            }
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
        let level = self.level_rows();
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
                if level.is_some() {
                    w.lv.step(alpha);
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
        // Level rows: their residuals and right-hand sides, and their part Gᵀ(σ z₁) of r_u.
        let mut level_interior = true;
        let level_dual = level.map(|rows| {
            let mut gu = vec![0.0; h];
            g_apply(pb.g, &w.hv.u, &mut gu);
            let mut dual = vec![0.0; h];
            let (lp, ld, lgap, lcost, inside) = w.lv.residuals(rows, &gu, &mut dual);
            super::gt_apply_in_place(pb.g, &mut dual);
            pinf = pinf.max(lp);
            dinf = dinf.max(ld);
            gap += lgap;
            pcost += lcost;
            cnorm = cnorm.max(w.lv.cost_norm());
            level_interior = inside;
            dual
        });
        // Dual residual r_u = P u + q + z_hi − z_lo − Σ σ M_cᵀ z_{c,1} (+ Σ_r σ_r z₁ a_r).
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
            if let Some(dual) = &level_dual {
                w.r_u[i] += dual[i];
            }
            dinf = dinf.max(w.r_u[i].abs());
            cnorm = cnorm.max(pb.q[i].abs());
            pcost += pb.q[i] * w.hv.u[i] + 0.5 * pu[i] * w.hv.u[i];
            gap += w.s_box[i] * w.z_box[i] + w.s_box[h + i] * w.z_box[h + i];
            w.rx_u[i] = -w.r_u[i];
        }
        // The predictor's row sums.
        w.take_row_sums(pb.g, &part.acc2_g, &part.acc2_i);
        let mut ok = part.interior && !part.failed && level_interior;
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
        let level = self.level_rows();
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
        if level.is_some() {
            w.lv.corrector_rhs(sigma_mu);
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
                deadline: None,
            };
            let (.., interior) = solve.top(0.0, false);
            assert!(interior);
            let Factored::Done(red) = solve.factor() else {
                panic!("factor")
            };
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

    /// The same with level rows, hard and soft (their excess eliminated in closed form): the
    /// reduced solve equals a dense solve of the KKT system with the rows' LP blocks, for
    /// x = (u, t, e) and z = (box, cones, rows, excess bounds).
    #[test]
    fn reduced_solve_with_level_rows_matches_dense_kkt() {
        use super::super::LevelRows;
        for (soft, with_p) in [(false, false), (true, false), (true, true), (false, true)] {
            let mut pb = tiny_problem(with_p, 11);
            let h = pb.h;
            // Dry rows at every hour, flood rows at hours 0 and 2.
            let hours = vec![0, 1, 2, 0, 2];
            let m_rows = hours.len();
            pb.level = Some(LevelRows {
                sign: (0..m_rows)
                    .map(|r| if r < h { 1.0 } else { -1.0 })
                    .collect(),
                bound: (0..m_rows).map(|r| 0.5 + 0.1 * r as f64).collect(),
                hour: hours.clone(),
                penalty: soft.then_some(7.0),
            });
            let st = StructuredSettings::default();
            let mut w = interior_workspace(&pb, 13);
            let mut sd = 21u64;
            {
                let lv = &mut w.g.lv;
                for r in 0..m_rows {
                    lv.s1[r] = 0.4 + lcg(&mut sd).abs();
                    lv.z1[r] = 0.4 + lcg(&mut sd).abs();
                    lv.s2[r] = 0.4 + lcg(&mut sd).abs();
                    lv.z2[r] = 0.4 + lcg(&mut sd).abs();
                    lv.e[r] = 0.3 + lcg(&mut sd).abs();
                }
            }
            let (mc, nc) = (pb.h + 1, pb.n_cones());
            let n_e = if soft { m_rows } else { 0 };
            let Workspace { g, shards } = &mut w;
            let mut solve = Solve {
                pb: &pb,
                settings: &st,
                g,
                local: &mut shards[..],
                helper: None,
                isa: Isa::Generic,
                top_failed: false,
                deadline: None,
            };
            let (.., interior) = solve.top(0.0, false);
            assert!(interior);
            let Factored::Done(red) = solve.factor() else {
                panic!("factor")
            };
            let nx = h + nc + n_e;
            let nz = 2 * h + nc * mc + m_rows + n_e;
            let rhs: Vec<f64> = (0..nx + nz).map(|_| lcg(&mut sd)).collect();
            solve.g.rx_u.copy_from_slice(&rhs[..h]);
            solve.g.bz_box.copy_from_slice(&rhs[nx..nx + 2 * h]);
            {
                let sh = &mut solve.local[0];
                sh.rx_t.copy_from_slice(&rhs[h..h + nc]);
                for c in 0..nc {
                    put(
                        &mut sh.bz0,
                        &mut sh.bz1,
                        nc,
                        c,
                        &rhs[nx + 2 * h + c * mc..][..mc],
                    );
                }
            }
            let z_rows = nx + 2 * h + nc * mc;
            {
                let lv = &mut solve.g.lv;
                for r in 0..m_rows {
                    lv.bz1[r] = rhs[z_rows + r];
                    if soft {
                        lv.bxe[r] = rhs[h + nc + r];
                        lv.bz2[r] = rhs[z_rows + m_rows + r];
                    }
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
                let r0 = 2 * h + c * mc;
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
            let rows = pb.level.as_ref().unwrap();
            for r in 0..m_rows {
                let row = 2 * h + nc * mc + r;
                for j in 0..=rows.hour[r] {
                    a[(row, j)] = rows.sign[r] * pb.g;
                }
                if soft {
                    a[(row, h + nc + r)] = -1.0;
                    a[(2 * h + nc * mc + m_rows + r, h + nc + r)] = -1.0;
                }
            }
            let mut wtw = DMatrix::<f64>::zeros(nz, nz);
            for i in 0..2 * h {
                wtw[(i, i)] = g.s_box[i] / g.z_box[i];
            }
            for c in 0..nc {
                let r0 = 2 * h + c * mc;
                let v = &scaling_point(sh, c);
                for j in 0..mc {
                    let mut e = vec![0.0; mc];
                    e[j] = 1.0;
                    let mut t = vec![0.0; mc];
                    let mut t2 = vec![0.0; mc];
                    soc::w_apply(sh.beta[c], v, &e, &mut t);
                    soc::w_apply(sh.beta[c], v, &t, &mut t2);
                    for i in 0..mc {
                        wtw[(r0 + i, r0 + j)] = t2[i];
                    }
                }
            }
            for r in 0..m_rows {
                let row = 2 * h + nc * mc + r;
                wtw[(row, row)] = g.lv.s1[r] / g.lv.z1[r];
                if soft {
                    wtw[(row + m_rows, row + m_rows)] = g.lv.s2[r] / g.lv.z2[r];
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
            for r in 0..n_e {
                err = err.max((sol[h + nc + r] - g.lv.cor.de[r]).abs());
            }
            for i in 0..2 * h {
                err = err.max((sol[nx + i] - g.cor.dz_box[i]).abs());
            }
            for c in 0..nc {
                let dz = get(&sh.cor.dz0, &sh.dz1, nc, c);
                for i in 0..mc {
                    err = err.max((sol[nx + 2 * h + c * mc + i] - dz[i]).abs());
                }
            }
            for r in 0..m_rows {
                err = err.max((sol[z_rows + r] - g.lv.cor.dz1[r]).abs());
                if soft {
                    err = err.max((sol[z_rows + m_rows + r] - g.lv.cor.dz2[r]).abs());
                }
            }
            assert!(
                err < 1e-9,
                "max difference {err} (soft = {soft}, with_p = {with_p})"
            );
        }
    }
}
