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
//! The problem is always feasible (every t_r can grow) and bounded below (u′ lies in its box),
//! so the only outcomes are convergence and the iteration cap. Every vector is allocated once
//! per solve ([`Work`]): an iteration allocates nothing.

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

/// The fraction of the step to the boundary taken.
const STEP_FRACTION: f64 = 0.99;

struct Model<'a> {
    rows: &'a OperatingRows,
    n: usize,
    r: usize,
    /// The cost scale κ (the largest cost coefficient is 1 inside the solver).
    scale: f64,
}

/// The N-long buffers of a Newton solve.
struct StepBuffers {
    d: Vec<f64>,
    y: Vec<f64>,
    lty: Vec<f64>,
    curvature: Vec<f64>,
    diag: Vec<f64>,
    rhs_v: Vec<f64>,
    dv: Vec<f64>,
}

impl StepBuffers {
    fn new(n: usize) -> Self {
        StepBuffers {
            d: vec![0.0; n],
            y: vec![0.0; n],
            lty: vec![0.0; n],
            curvature: vec![0.0; n],
            diag: vec![0.0; n],
            rhs_v: vec![0.0; n],
            dv: vec![0.0; n],
        }
    }
}

impl Model<'_> {
    fn nx(&self) -> usize {
        2 * self.n + self.r
    }

    fn m(&self) -> usize {
        4 * self.n + 2 * self.r
    }

    /// out = (L u′)_n.
    fn cumulative(&self, u: &[f64], out: &mut [f64]) {
        let mut acc = 0.0;
        for j in 0..self.n {
            acc += self.rows.g[j] * u[j];
            out[j] = acc;
        }
    }

    /// out = Lᵀ y: g_j Σ_{n ≥ j} y_n.
    fn cumulative_transpose(&self, y: &[f64], out: &mut [f64]) {
        let mut acc = 0.0;
        for j in (0..self.n).rev() {
            acc += y[j];
            out[j] = self.rows.g[j] * acc;
        }
    }

    /// out = G x (`lu`: N scratch).
    fn g_times(&self, x: &[f64], out: &mut [f64], lu: &mut [f64]) {
        let (n, r) = (self.n, self.r);
        let (u, e, t) = (&x[..n], &x[n..2 * n], &x[2 * n..]);
        self.cumulative(u, lu);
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
    }

    /// out = Gᵀ z (`y`, `lty`: N scratch).
    fn gt_times(&self, z: &[f64], out: &mut [f64], y: &mut [f64], lty: &mut [f64]) {
        let (n, r) = (self.n, self.r);
        y.fill(0.0);
        for (i, hinge) in self.rows.hinges.iter().enumerate() {
            y[hinge.step] -= hinge.sign * z[4 * n + i];
        }
        self.cumulative_transpose(y, lty);
        for j in 0..n {
            out[j] = z[j] - z[n + j] - self.rows.beta[j] * z[2 * n + j] + lty[j];
            out[n + j] = -z[2 * n + j] - z[3 * n + j];
        }
        for i in 0..r {
            out[2 * n + i] = -z[4 * n + i] - z[4 * n + r + i];
        }
    }

    fn h(&self) -> Vec<f64> {
        let n = self.n;
        let mut h = vec![0.0; self.m()];
        for j in 0..n {
            h[j] = self.rows.upper[j];
            h[n + j] = -self.rows.lower[j];
            h[2 * n + j] = -self.rows.b[j];
        }
        for (i, hinge) in self.rows.hinges.iter().enumerate() {
            h[4 * n + i] = -hinge.offset_m;
        }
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

    /// Solves (P + GᵀWG) dx = rhs by the reduction of the module documentation: in the
    /// levels' coordinates v = L u′ (u′_j = (v_j − v_{j−1})/g_j) the reduced matrix is
    /// T = diag(D) + Bᵀ diag(a) B, tridiagonal, whose entries are sums of positive terms (no
    /// cancellation, unlike forming LᵀDL), factored as L·diag·Lᵀ in O(N).
    fn newton(
        &self,
        w: &[f64],
        inv_dt: &[f64],
        rhs: &[f64],
        dx: &mut [f64],
        buf: &mut StepBuffers,
    ) -> Result<(), OperatingError> {
        let (n, r) = (self.n, self.r);
        let (r_u, r_e, r_t) = (&rhs[..n], &rhs[n..2 * n], &rhs[2 * n..]);
        let g = &self.rows.g;
        buf.d.fill(0.0);
        buf.y.fill(0.0);
        for (i, hinge) in self.rows.hinges.iter().enumerate() {
            let (wa, wb) = (w[4 * n + i], w[4 * n + r + i]);
            let wa_dt = wa * inv_dt[i];
            buf.d[hinge.step] += wa_dt * wb;
            buf.y[hinge.step] += hinge.sign * wa_dt * r_t[i];
        }
        self.cumulative_transpose(&buf.y, &mut buf.lty);
        // a_j (into curvature, then divided by g²) and b_j (into rhs_v's source, du below).
        for j in 0..n {
            let (wda, wdb) = (w[2 * n + j], w[3 * n + j]);
            let de = self.p(j) + wda + wdb;
            let beta = self.rows.beta[j];
            let a = w[j] + w[n + j] + beta * beta * wda * (self.p(j) + wdb) / de;
            buf.curvature[j] = a / (g[j] * g[j]);
            // b_j / g_j, kept in dv for the next loop.
            buf.dv[j] = (r_u[j] - buf.lty[j] - beta * wda * r_e[j] / de) / g[j];
        }
        for j in 0..n {
            let next = if j + 1 < n { buf.curvature[j + 1] } else { 0.0 };
            buf.diag[j] = buf.d[j] + buf.curvature[j] + next;
            buf.rhs_v[j] = buf.dv[j] - if j + 1 < n { buf.dv[j + 1] } else { 0.0 };
        }
        let not_definite =
            || OperatingError("the interior point's Newton matrix is not positive definite".into());
        // Forward elimination (T_{j−1,j} = −curvature[j]); lower[j] = −curvature[j]/diag[j−1].
        for j in 1..n {
            if !(buf.diag[j - 1] > 0.0) {
                return Err(not_definite());
            }
            let lower = -buf.curvature[j] / buf.diag[j - 1];
            buf.diag[j] += lower * buf.curvature[j];
            buf.rhs_v[j] -= lower * buf.rhs_v[j - 1];
        }
        if !(buf.diag[n - 1] > 0.0) {
            return Err(not_definite());
        }
        for j in (0..n).rev() {
            let next = if j + 1 < n {
                -buf.curvature[j + 1] * buf.dv[j + 1]
            } else {
                0.0
            };
            buf.dv[j] = (buf.rhs_v[j] - next) / buf.diag[j];
        }
        for j in 0..n {
            let du = (buf.dv[j] - if j > 0 { buf.dv[j - 1] } else { 0.0 }) / g[j];
            dx[j] = du;
            let (wda, wdb) = (w[2 * n + j], w[3 * n + j]);
            dx[n + j] = (r_e[j] - self.rows.beta[j] * wda * du) / (self.p(j) + wda + wdb);
        }
        for (i, hinge) in self.rows.hinges.iter().enumerate() {
            let wa = w[4 * n + i];
            dx[2 * n + i] = (r_t[i] - hinge.sign * wa * buf.dv[hinge.step]) * inv_dt[i];
        }
        Ok(())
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

/// Every vector of a solve, allocated once.
struct Work {
    /// 1/s of the iteration.
    inv_s: Vec<f64>,
    /// 1/(w_a + w_b) of each hinge, of the iteration.
    inv_dt: Vec<f64>,
    gx: Vec<f64>,
    r_p: Vec<f64>,
    w: Vec<f64>,
    v: Vec<f64>,
    r_c: Vec<f64>,
    gtz: Vec<f64>,
    r_d: Vec<f64>,
    rhs: Vec<f64>,
    dx: Vec<f64>,
    lu: Vec<f64>,
    lty: Vec<f64>,
    step: StepBuffers,
}

impl Work {
    fn new(n: usize, nx: usize, m: usize) -> Self {
        Work {
            inv_s: vec![0.0; m],
            inv_dt: vec![0.0; (m - 4 * n) / 2],
            gx: vec![0.0; m],
            r_p: vec![0.0; m],
            w: vec![0.0; m],
            v: vec![0.0; m],
            r_c: vec![0.0; m],
            gtz: vec![0.0; nx],
            r_d: vec![0.0; nx],
            rhs: vec![0.0; nx],
            dx: vec![0.0; nx],
            lu: vec![0.0; n],
            lty: vec![0.0; n],
            step: StepBuffers::new(n),
        }
    }
}

/// The direction for the complementarity target in `work.r_c` (1/s in `work.inv_s`): Δx into
/// `work.dx`, Δs and Δz into `ds` and `dz`.
fn direction(
    model: &Model<'_>,
    work: &mut Work,
    ds: &mut [f64],
    dz: &mut [f64],
) -> Result<(), OperatingError> {
    let (n, r, m, nx) = (model.n, model.r, model.m(), model.nx());
    for i in 0..m {
        work.v[i] = work.w[i] * work.r_p[i] - work.r_c[i] * work.inv_s[i];
    }
    model.gt_times(&work.v, &mut work.rhs, &mut work.step.y, &mut work.lty);
    for i in 0..nx {
        work.rhs[i] = -work.r_d[i] - work.rhs[i];
    }
    model.newton(
        &work.w,
        &work.inv_dt,
        &work.rhs,
        &mut work.dx,
        &mut work.step,
    )?;
    model.g_times(&work.dx, &mut work.gx, &mut work.lu);
    for i in 0..m {
        ds[i] = -work.r_p[i] - work.gx[i];
        dz[i] = work.w[i] * (work.gx[i] + work.r_p[i]) - work.r_c[i] * work.inv_s[i];
    }
    // Each e_n and t_r has two rows whose multipliers its dual equation ties:
    // Δz_a + Δz_b = r_d (+ P Δe). The row of the larger ratio w takes its Δz from that
    // equation instead of w·(a difference of nearly equal numbers), so the dual residual of
    // the eliminated variables stays exact near the end.
    let w = &work.w;
    let mut tie = |ia: usize, ib: usize, sum: f64| {
        if w[ia] > w[ib] {
            dz[ia] = sum - dz[ib];
        } else {
            dz[ib] = sum - dz[ia];
        }
    };
    for j in 0..n {
        tie(
            2 * n + j,
            3 * n + j,
            work.r_d[n + j] + model.p(j) * work.dx[n + j],
        );
    }
    for i in 0..r {
        tie(4 * n + i, 4 * n + r + i, work.r_d[2 * n + i]);
    }
    Ok(())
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
    let mut work = Work::new(n, nx, m);
    // Start: the box's middle, e = t = 0, slacks at least 1, multipliers 1.
    let mut x = vec![0.0; nx];
    for j in 0..n {
        x[j] = 0.5 * (rows.lower[j] + rows.upper[j]);
    }
    model.g_times(&x, &mut work.gx, &mut work.lu);
    let mut s: Vec<f64> = h
        .iter()
        .zip(&work.gx)
        .map(|(h, g)| (h - g).max(1.0))
        .collect();
    let mut z = vec![1.0; m];
    let (h_norm, c_norm) = (norm_inf(&h), norm_inf(&c));
    // The affine and the combined directions' Δs and Δz (outside `work`, which `direction`
    // borrows whole).
    let (mut ds_a, mut dz_a, mut ds, mut dz) =
        (vec![0.0; m], vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    let mut iterations = 0;
    let mut converged = false;
    loop {
        model.g_times(&x, &mut work.gx, &mut work.lu);
        for i in 0..m {
            work.r_p[i] = work.gx[i] + s[i] - h[i];
        }
        model.gt_times(&z, &mut work.gtz, &mut work.step.y, &mut work.lty);
        for i in 0..nx {
            work.r_d[i] = c[i] + work.gtz[i];
        }
        for j in 0..n {
            work.r_d[n + j] += model.p(j) * x[n + j];
        }
        let gap = dot(&s, &z);
        let pobj = model.objective(&x, &c);
        if norm_inf(&work.r_p) <= settings.tolerance * (1.0 + h_norm)
            && norm_inf(&work.r_d) <= settings.tolerance * (1.0 + c_norm)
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
        for i in 0..m {
            work.inv_s[i] = 1.0 / s[i];
            work.w[i] = z[i] * work.inv_s[i];
            work.r_c[i] = s[i] * z[i];
        }
        let r = model.r;
        for i in 0..r {
            work.inv_dt[i] = 1.0 / (work.w[4 * n + i] + work.w[4 * n + r + i]);
        }
        direction(&model, &mut work, &mut ds_a, &mut dz_a)?;
        let alpha_a = max_step(&s, &ds_a).min(max_step(&z, &dz_a));
        let mu_a = (0..m)
            .map(|i| (s[i] + alpha_a * ds_a[i]) * (z[i] + alpha_a * dz_a[i]))
            .sum::<f64>()
            / m as f64;
        let sigma = (mu_a / mu).powi(3).clamp(0.0, 1.0);
        for i in 0..m {
            work.r_c[i] = s[i] * z[i] + ds_a[i] * dz_a[i] - sigma * mu;
        }
        direction(&model, &mut work, &mut ds, &mut dz)?;
        let alpha = (STEP_FRACTION * max_step(&s, &ds).min(max_step(&z, &dz))).min(1.0);
        for i in 0..nx {
            x[i] += alpha * work.dx[i];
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
