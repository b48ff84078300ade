//! Newton polish of a converged plan on the smooth reduced problem.
//!
//! Why: on flood and dry starts the objective is so flat (curvature down to ~1e-6 per
//! (m³/s)² in SI) that a gap of 1e-9 at the IPM's stopping point leaves u accurate only to
//! about 1e-3 m³/s. With the bounds the IPM identifies as active held fixed, the objective
//! `f(u) = ½uᵀPu + qᵀu + Σ_c a_c‖d_c + σ_c M_c u‖` is smooth in the free components (unless a
//! norm vanishes), and a few Newton steps on it ([`Solve::polish`], the gradient and Hessian
//! parts from `Solve::smooth_grad`) bring the independent certificate of
//! `crate::mpc::check_optimality` to 0–1e-11. A step is kept only if the KKT residual drops,
//! so the polish never makes a plan worse by that measure.

use nalgebra::{DMatrix, DVector};

use super::{g_apply, gt_apply_in_place, Solve};
use crate::mpc::structured::soc;

impl Solve<'_> {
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
    pub(super) fn polish(&mut self, u0: &[f64]) -> Vec<f64> {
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
            // Out of time: the best point so far stands (the IPM's, or a polished one).
            let super::cholesky::Outcome::Factor(chol) =
                super::cholesky::factor_until(hf, self.deadline)
            else {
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
}
