//! The operating problem's own interior point: Mehrotra's predictor–corrector on
//! min ½ xᵀPx + cᵀx s.t. Gx + s = h, s ≥ 0, with x = (u′, e, t) and the rows of
//! [`OperatingRows`].
//!
//! Why it is fast: the Newton system (P + GᵀWG) Δx = r, W = diag(z/s), eliminates each t_r
//! and e_n (one diagonal entry each), and every hinge of step n touches u′ only through the
//! same row L_n = (g_1, …, g_n, 0, …) of the cumulative release, so the K scenarios' hinges of
//! a step add up to one scalar D_n: the reduced matrix is
//!
//! M = diag(w_hi + w_lo + β² w_da (P + w_db)/(P + w_da + w_db)) + Lᵀ diag(D) L,
//! D_n = Σ_{r: n_r = n} w_ar w_br / (w_ar + w_br),
//!
//! an N×N matrix that is tridiagonal in the levels' coordinates v = L u′ (see
//! `Model::newton`), factored in O(N). An iteration is O(R + N) with R the number of hinges (2·K·N + K).
//! The problem is always feasible (every t_r can grow) and bounded below (every cost ≥ 0), so
//! the only outcomes are convergence and the iteration cap.

use super::FLOW_UNIT_M3S;
use super::{OperatingError, OperatingProblem, OperatingRows, OperatingSolution, COST_UNIT};

/// Settings of the interior point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IpmSettings {
    /// Relative tolerance on the residuals and the duality gap (default 1e-9).
    pub tolerance: f64,
    /// The iteration cap (default 100).
    pub max_iterations: u32,
}

impl Default for IpmSettings {
    fn default() -> Self {
        IpmSettings {
            tolerance: 1e-9,
            max_iterations: 100,
        }
    }
}

/// Rounds of iterative refinement of each Newton solve.
const REFINEMENT_ROUNDS: usize = 3;

/// The fraction of the step to the boundary taken.
const STEP_FRACTION: f64 = 0.99;

struct Model<'a> {
    rows: &'a OperatingRows,
    n: usize,
    r: usize,
    /// The cost scale κ (the largest cost coefficient is 1 inside the solver).
    scale: f64,
}

impl Model<'_> {
    fn nx(&self) -> usize {
        2 * self.n + self.r
    }

    fn m(&self) -> usize {
        4 * self.n + 2 * self.r
    }

    /// (L u′)_n.
    fn cumulative(&self, u: &[f64]) -> Vec<f64> {
        let mut acc = 0.0;
        u.iter()
            .zip(&self.rows.g)
            .map(|(u, g)| {
                acc += g * u;
                acc
            })
            .collect()
    }

    /// Lᵀ y: g_j Σ_{n ≥ j} y_n.
    fn cumulative_transpose(&self, y: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.n];
        let mut acc = 0.0;
        for j in (0..self.n).rev() {
            acc += y[j];
            out[j] = self.rows.g[j] * acc;
        }
        out
    }

    fn g_times(&self, x: &[f64]) -> Vec<f64> {
        let (n, r) = (self.n, self.r);
        let (u, e, t) = (&x[..n], &x[n..2 * n], &x[2 * n..]);
        let lu = self.cumulative(u);
        let mut out = vec![0.0; self.m()];
        for j in 0..n {
            out[j] = u[j];
            out[n + j] = -u[j];
            out[2 * n + j] = -self.rows.beta[j] * u[j] - e[j];
            out[3 * n + j] = -e[j];
        }
        for (i, hinge) in self.rows.hinges.iter().enumerate() {
            out[4 * n + i] = -hinge.sign * lu[hinge.step] - t[i];
            out[4 * n + r + i] = -t[i];
        }
        out
    }

    fn gt_times(&self, z: &[f64]) -> Vec<f64> {
        let (n, r) = (self.n, self.r);
        let mut y = vec![0.0; n];
        for (i, hinge) in self.rows.hinges.iter().enumerate() {
            y[hinge.step] -= hinge.sign * z[4 * n + i];
        }
        let lty = self.cumulative_transpose(&y);
        let mut out = vec![0.0; self.nx()];
        for j in 0..n {
            out[j] = z[j] - z[n + j] - self.rows.beta[j] * z[2 * n + j] + lty[j];
            out[n + j] = -z[2 * n + j] - z[3 * n + j];
        }
        for i in 0..r {
            out[2 * n + i] = -z[4 * n + i] - z[4 * n + r + i];
        }
        out
    }

    fn h(&self) -> Vec<f64> {
        let (n, r) = (self.n, self.r);
        let mut h = vec![0.0; self.m()];
        for j in 0..n {
            h[j] = self.rows.upper[j];
            h[n + j] = -self.rows.lower[j];
            h[2 * n + j] = -self.rows.b[j];
        }
        for (i, hinge) in self.rows.hinges.iter().enumerate() {
            h[4 * n + i] = -hinge.offset_m;
        }
        let _ = r;
        h
    }

    fn c(&self) -> Vec<f64> {
        let mut c = vec![0.0; self.nx()];
        for (j, l) in self.rows.linear.iter().enumerate() {
            c[j] = l * self.scale;
        }
        for (i, hinge) in self.rows.hinges.iter().enumerate() {
            c[2 * self.n + i] = hinge.cost * self.scale;
        }
        c
    }

    fn p(&self, j: usize) -> f64 {
        self.rows.p[j] * self.scale
    }

    /// P x.
    fn p_times(&self, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.nx()];
        for j in 0..self.n {
            out[self.n + j] = self.p(j) * x[self.n + j];
        }
        out
    }

    /// Solves (P + GᵀWG) Δx = rhs by the reduction of the module documentation.
    fn newton(&self, w: &[f64], rhs: &[f64]) -> Result<Vec<f64>, OperatingError> {
        let (n, r) = (self.n, self.r);
        let (r_u, r_e, r_t) = (&rhs[..n], &rhs[n..2 * n], &rhs[2 * n..]);
        let mut d = vec![0.0; n];
        let mut y = vec![0.0; n];
        for (i, hinge) in self.rows.hinges.iter().enumerate() {
            let (wa, wb) = (w[4 * n + i], w[4 * n + r + i]);
            let dt = wa + wb;
            d[hinge.step] += wa * wb / dt;
            y[hinge.step] += hinge.sign * wa * r_t[i] / dt;
        }
        let lty = self.cumulative_transpose(&y);
        // M Δu = b with M = diag(a) + Lᵀ diag(D) L, in the levels' coordinates v = L u′
        // (u′_j = (v_j − v_{j−1})/g_j): T Δv = Bᵀ b with T = diag(D) + Bᵀ diag(a) B
        // tridiagonal, whose entries are sums of positive terms (no cancellation, unlike
        // forming LᵀDL), factored as L·diag·Lᵀ in O(N).
        let g = &self.rows.g;
        let mut a = vec![0.0; n];
        let mut b = vec![0.0; n];
        for i in 0..n {
            let (wda, wdb) = (w[2 * n + i], w[3 * n + i]);
            let de = self.p(i) + wda + wdb;
            let beta = self.rows.beta[i];
            a[i] = w[i] + w[n + i] + beta * beta * wda * (self.p(i) + wdb) / de;
            b[i] = r_u[i] - lty[i] - beta * wda * r_e[i] / de;
        }
        let curvature: Vec<f64> = (0..n).map(|j| a[j] / (g[j] * g[j])).collect();
        let mut diag: Vec<f64> = (0..n)
            .map(|j| d[j] + curvature[j] + if j + 1 < n { curvature[j + 1] } else { 0.0 })
            .collect();
        let mut rhs_v: Vec<f64> = (0..n)
            .map(|j| b[j] / g[j] - if j + 1 < n { b[j + 1] / g[j + 1] } else { 0.0 })
            .collect();
        // Forward elimination (T_{j,j+1} = −curvature[j+1]).
        let mut lower = vec![0.0; n];
        for j in 1..n {
            if !(diag[j - 1] > 0.0) {
                return Err(OperatingError(
                    "the interior point's Newton matrix is not positive definite".into(),
                ));
            }
            lower[j] = -curvature[j] / diag[j - 1];
            diag[j] -= lower[j] * -curvature[j];
            rhs_v[j] -= lower[j] * rhs_v[j - 1];
        }
        if !(diag[n - 1] > 0.0) {
            return Err(OperatingError(
                "the interior point's Newton matrix is not positive definite".into(),
            ));
        }
        let mut dv = vec![0.0; n];
        for j in (0..n).rev() {
            let next = if j + 1 < n {
                -curvature[j + 1] * dv[j + 1]
            } else {
                0.0
            };
            dv[j] = (rhs_v[j] - next) / diag[j];
        }
        let du: Vec<f64> = (0..n)
            .map(|j| (dv[j] - if j > 0 { dv[j - 1] } else { 0.0 }) / g[j])
            .collect();
        let ldu = dv;
        let mut dx = vec![0.0; self.nx()];
        for j in 0..n {
            dx[j] = du[j];
            let (wda, wdb) = (w[2 * n + j], w[3 * n + j]);
            dx[n + j] = (r_e[j] - self.rows.beta[j] * wda * du[j]) / (self.p(j) + wda + wdb);
        }
        for (i, hinge) in self.rows.hinges.iter().enumerate() {
            let (wa, wb) = (w[4 * n + i], w[4 * n + r + i]);
            dx[2 * n + i] = (r_t[i] - hinge.sign * wa * ldu[hinge.step]) / (wa + wb);
        }
        Ok(dx)
    }

    /// (P + GᵀWG) x, applied row by row.
    fn newton_times(&self, w: &[f64], x: &[f64]) -> Vec<f64> {
        let wgx: Vec<f64> = self.g_times(x).iter().zip(w).map(|(g, w)| g * w).collect();
        let px = self.p_times(x);
        self.gt_times(&wgx)
            .iter()
            .zip(&px)
            .map(|(a, b)| a + b)
            .collect()
    }

    /// [`Model::newton`] with iterative refinement against the operator itself: the
    /// multipliers' ratios w span many orders of magnitude near the end, where one solve of
    /// the reduced system alone loses the digits the dual residual needs.
    fn refined_newton(&self, w: &[f64], rhs: &[f64]) -> Result<Vec<f64>, OperatingError> {
        let mut dx = self.newton(w, rhs)?;
        let scale = norm_inf(rhs).max(f64::MIN_POSITIVE);
        for _ in 0..REFINEMENT_ROUNDS {
            let kdx = self.newton_times(w, &dx);
            let residual: Vec<f64> = rhs.iter().zip(&kdx).map(|(r, k)| r - k).collect();
            if norm_inf(&residual) <= 1e-14 * scale {
                break;
            }
            let correction = self.newton(w, &residual)?;
            for (d, c) in dx.iter_mut().zip(&correction) {
                *d += c;
            }
        }
        Ok(dx)
    }

    fn objective(&self, x: &[f64], c: &[f64]) -> f64 {
        let n = self.n;
        let quad: f64 = (0..n).map(|j| 0.5 * self.p(j) * x[n + j] * x[n + j]).sum();
        quad + dot(c, x)
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm_inf(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// The largest α ≤ 1 with v + α dv ≥ 0.
fn max_step(v: &[f64], dv: &[f64]) -> f64 {
    v.iter()
        .zip(dv)
        .filter(|(_, d)| **d < 0.0)
        .fold(1.0, |a: f64, (v, d)| a.min(-v / d))
}

/// Solves `problem` (validated here) with the structured interior point.
pub fn solve(
    problem: &OperatingProblem,
    settings: &IpmSettings,
) -> Result<OperatingSolution, OperatingError> {
    problem.validate()?;
    let rows = OperatingRows::of(problem);
    solve_rows(&rows, settings)
}

/// Solves the rows of a validated problem.
pub fn solve_rows(
    rows: &OperatingRows,
    settings: &IpmSettings,
) -> Result<OperatingSolution, OperatingError> {
    let n = rows.steps();
    let largest = rows
        .hinges
        .iter()
        .map(|h| h.cost)
        .chain(rows.p.iter().copied())
        .chain(rows.linear.iter().copied())
        .fold(0.0, f64::max);
    let model = Model {
        rows,
        n,
        r: rows.hinges.len(),
        scale: if largest > 0.0 { 1.0 / largest } else { 1.0 },
    };
    let (nx, m) = (model.nx(), model.m());
    let h = model.h();
    let c = model.c();
    // Start: the box's middle, e = t = 0, slacks at least 1, multipliers 1.
    let mut x = vec![0.0; nx];
    for j in 0..n {
        x[j] = 0.5 * (rows.lower[j] + rows.upper[j]);
    }
    let gx = model.g_times(&x);
    let mut s: Vec<f64> = h.iter().zip(&gx).map(|(h, g)| (h - g).max(1.0)).collect();
    let mut z = vec![1.0; m];
    let (h_norm, c_norm) = (norm_inf(&h), norm_inf(&c));
    let mut iterations = 0;
    let mut converged = false;
    loop {
        let gx = model.g_times(&x);
        let r_p: Vec<f64> = (0..m).map(|i| gx[i] + s[i] - h[i]).collect();
        let gtz = model.gt_times(&z);
        let px = model.p_times(&x);
        let r_d: Vec<f64> = (0..nx).map(|i| px[i] + c[i] + gtz[i]).collect();
        let gap = dot(&s, &z);
        let pobj = model.objective(&x, &c);
        if norm_inf(&r_p) <= settings.tolerance * (1.0 + h_norm)
            && norm_inf(&r_d) <= settings.tolerance * (1.0 + c_norm)
            && gap <= settings.tolerance * pobj.abs().max(1.0)
        {
            converged = true;
            break;
        }
        if iterations >= settings.max_iterations {
            break;
        }
        iterations += 1;
        let mu = gap / m as f64;
        let w: Vec<f64> = (0..m).map(|i| z[i] / s[i]).collect();
        // Δx for the complementarity target r_c, then Δs and Δz from it.
        let direction = |r_c: &[f64]| -> Result<(Vec<f64>, Vec<f64>, Vec<f64>), OperatingError> {
            let v: Vec<f64> = (0..m).map(|i| w[i] * r_p[i] - r_c[i] / s[i]).collect();
            let gtv = model.gt_times(&v);
            let rhs: Vec<f64> = (0..nx).map(|i| -r_d[i] - gtv[i]).collect();
            let dx = model.refined_newton(&w, &rhs)?;
            let gdx = model.g_times(&dx);
            let ds: Vec<f64> = (0..m).map(|i| -r_p[i] - gdx[i]).collect();
            let mut dz: Vec<f64> = (0..m)
                .map(|i| w[i] * (gdx[i] + r_p[i]) - r_c[i] / s[i])
                .collect();
            // Each e_n and t_r has two rows whose multipliers its dual equation ties:
            // Δz_a + Δz_b = r_d (+ P Δe). The row of the larger ratio w takes its Δz from
            // that equation instead of w·(a difference of nearly equal numbers), so the
            // dual residual of the eliminated variables stays exact near the end.
            let mut tie = |ia: usize, ib: usize, sum: f64| {
                if w[ia] > w[ib] {
                    dz[ia] = sum - dz[ib];
                } else {
                    dz[ib] = sum - dz[ia];
                }
            };
            for j in 0..n {
                tie(2 * n + j, 3 * n + j, r_d[n + j] + model.p(j) * dx[n + j]);
            }
            for i in 0..model.r {
                tie(4 * n + i, 4 * n + model.r + i, r_d[2 * n + i]);
            }
            Ok((dx, ds, dz))
        };
        let r_c: Vec<f64> = (0..m).map(|i| s[i] * z[i]).collect();
        let (_, ds_a, dz_a) = direction(&r_c)?;
        let alpha_a = max_step(&s, &ds_a).min(max_step(&z, &dz_a));
        let mu_a = (0..m)
            .map(|i| (s[i] + alpha_a * ds_a[i]) * (z[i] + alpha_a * dz_a[i]))
            .sum::<f64>()
            / m as f64;
        let sigma = (mu_a / mu).powi(3).clamp(0.0, 1.0);
        let r_c: Vec<f64> = (0..m)
            .map(|i| s[i] * z[i] + ds_a[i] * dz_a[i] - sigma * mu)
            .collect();
        let (dx, ds, dz) = direction(&r_c)?;
        let alpha = (STEP_FRACTION * max_step(&s, &ds).min(max_step(&z, &dz))).min(1.0);
        for i in 0..nx {
            x[i] += alpha * dx[i];
        }
        for i in 0..m {
            s[i] += alpha * ds[i];
            z[i] += alpha * dz[i];
        }
        if !x.iter().chain(&s).chain(&z).all(|v| v.is_finite()) {
            return Err(OperatingError(
                "the interior point's iterate is not finite".into(),
            ));
        }
    }
    let release_m3s: Vec<f64> = (0..n)
        .map(|j| {
            (x[j] * FLOW_UNIT_M3S)
                .clamp(rows.lower[j] * FLOW_UNIT_M3S, rows.upper[j] * FLOW_UNIT_M3S)
        })
        .collect();
    Ok(OperatingSolution {
        release_m3s,
        cost: (model.objective(&x, &c) / model.scale + rows.constant) * COST_UNIT,
        converged,
        iterations,
        backend: "operating-ipm",
        gap: dot(&s, &z) / model.scale * COST_UNIT,
    })
}
