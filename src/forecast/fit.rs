//! The exact MAP fit of Prophet's model (spec §5.5, §6).
//!
//! Prophet maximises, over θ = (k, m, δ, β) and σ > 0 (Stan's `lp__`, constants dropped),
//!
//! `L = −k²/(2·5²) − m²/(2·5²) − Σ|δ_j|/τ − σ²/(2·0.5²) − Σ β_c²/(2 σ_β,c²) − N ln σ − SSR/(2σ²)`,
//!
//! `SSR = ‖ỹ − Zθ‖² = ỹᵀỹ − 2 θᵀZᵀỹ + θᵀZᵀZθ`. Its L-BFGS stops short of the maximum (§6.3);
//! this module finds the maximum itself, on the Gram matrix ([`super::gram`]), by block
//! coordinate ascent that is exact in each block:
//! * σ given θ: the positive root of `σ⁴/s² + Nσ² − SSR = 0` (s = 0.5), [`sigma_given_ssr`];
//! * θ given σ: the lasso `min ½θᵀ(ZᵀZ + σ²P)θ − θᵀZᵀỹ + (σ²/τ)‖δ‖₁` (P the prior
//!   precisions), solved exactly by a primal active-set method ([`lasso_active_set`]).
//!
//! Each block step cannot decrease L, the θ-problem is strictly convex and the σ-problem has a
//! unique root, so the iteration converges (by a factor ~1e-3 per step on the reference
//! series); it stops when σ² changes by < [`SIGMA_TOLERANCE`] relatively, or when the change
//! stops shrinking (the rounding floor of the Gram-form SSR).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::error::ForecastError;
use super::gram::GramSystem;
use crate::constants::{
    PROPHET_CONSTANT_SERIES_SIGMA, PROPHET_SIGMA_PRIOR_SD, PROPHET_TREND_PRIOR_SD,
};

/// Relative change of σ² between block iterations at which the fit stops.
pub const SIGMA_TOLERANCE: f64 = 1e-12;

/// Fitted parameters in Prophet's scaled units (`params` of a MAP fit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Base growth rate k [ỹ per unit scaled time].
    pub k: f64,
    /// Offset m \[ỹ\].
    pub m: f64,
    /// Rate changes δ_j at the changepoints [ỹ per unit scaled time].
    pub delta: Vec<f64>,
    /// Seasonal coefficients β_c \[ỹ\].
    pub beta: Vec<f64>,
    /// Observation noise sd σ \[ỹ\].
    pub sigma_obs: f64,
}

impl Params {
    /// mean |δ_j| (0 when there are no changepoints).
    pub fn mean_abs_delta(&self) -> f64 {
        if self.delta.is_empty() {
            0.0
        } else {
            self.delta.iter().map(|d| d.abs()).sum::<f64>() / self.delta.len() as f64
        }
    }

    /// θ = (k, m, δ, β) as one vector.
    fn theta(&self) -> DVector<f64> {
        let mut v = vec![self.k, self.m];
        v.extend_from_slice(&self.delta);
        v.extend_from_slice(&self.beta);
        DVector::from_vec(v)
    }

    fn from_theta(theta: &DVector<f64>, n_delta: usize, sigma_obs: f64) -> Params {
        Params {
            k: theta[0],
            m: theta[1],
            delta: theta.rows(2, n_delta).iter().copied().collect(),
            beta: theta
                .rows(2 + n_delta, theta.len() - 2 - n_delta)
                .iter()
                .copied()
                .collect(),
            sigma_obs,
        }
    }
}

/// The priors: `k, m ~ N(0, 5)`, `δ_j ~ Laplace(0, τ)`, `β_c ~ N(0, σ_β,c)`, `σ ~ N⁺(0, 0.5)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Priors {
    /// Laplace scale τ of δ (`changepoint_prior_scale`).
    pub changepoint_scale: f64,
    /// Prior sd σ_β of each seasonal column.
    pub beta_sd: Vec<f64>,
}

impl Priors {
    /// Diagonal prior precisions P of θ (0 for δ, whose prior is the L1 term).
    fn precisions(&self, n_delta: usize) -> DVector<f64> {
        let trend = 1.0 / (PROPHET_TREND_PRIOR_SD * PROPHET_TREND_PRIOR_SD);
        let mut p = vec![trend, trend];
        p.extend(std::iter::repeat_n(0.0, n_delta));
        p.extend(self.beta_sd.iter().map(|s| 1.0 / (s * s)));
        DVector::from_vec(p)
    }
}

/// Counts of the solver's work.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SolverStats {
    /// σ/θ block iterations.
    pub outer_iterations: usize,
    /// Active-set iterations (linear solves) over all θ blocks.
    pub active_set_iterations: usize,
}

/// Log prior of the parameters (Stan's `lp__` terms without the likelihood).
pub fn log_prior(params: &Params, priors: &Priors) -> f64 {
    let trend_var = PROPHET_TREND_PRIOR_SD * PROPHET_TREND_PRIOR_SD;
    let sigma_var = PROPHET_SIGMA_PRIOR_SD * PROPHET_SIGMA_PRIOR_SD;
    -params.k * params.k / (2.0 * trend_var)
        - params.m * params.m / (2.0 * trend_var)
        - params.delta.iter().map(|d| d.abs()).sum::<f64>() / priors.changepoint_scale
        - params.sigma_obs * params.sigma_obs / (2.0 * sigma_var)
        - params
            .beta
            .iter()
            .zip(&priors.beta_sd)
            .map(|(b, s)| b * b / (2.0 * s * s))
            .sum::<f64>()
}

/// The objective L of spec §5.5 (equals Stan's `lp__`) from the residual sum of squares.
pub fn log_posterior_from_ssr(params: &Params, priors: &Priors, ssr: f64, rows: usize) -> f64 {
    let sigma = params.sigma_obs;
    log_prior(params, priors) - rows as f64 * sigma.ln() - ssr / (2.0 * sigma * sigma)
}

/// SSR of θ from the normal equations: `ỹᵀỹ − 2θᵀZᵀỹ + θᵀ(ZᵀZ)θ` (clamped at 0).
fn ssr_from_gram(system: &GramSystem, theta: &DVector<f64>) -> f64 {
    let quad = theta.dot(&(&system.gram * theta));
    (system.yty - 2.0 * theta.dot(&system.zty) + quad).max(0.0)
}

/// σ maximising L for a given SSR: the positive root of `σ⁴/s² + Nσ² − SSR = 0`,
/// `σ² = 2·SSR / (N + sqrt(N² + 4·SSR/s²))` (s = 0.5), floored at Prophet's 1e-9.
pub fn sigma_given_ssr(ssr: f64, rows: usize) -> f64 {
    let n = rows as f64;
    let s2 = PROPHET_SIGMA_PRIOR_SD * PROPHET_SIGMA_PRIOR_SD;
    let variance = 2.0 * ssr / (n + (n * n + 4.0 * ssr / s2).sqrt());
    variance.sqrt().max(PROPHET_CONSTANT_SERIES_SIGMA)
}

/// Prophet's initial values (`linear_growth_init`): the line through the first and last rows.
pub fn initial_params(
    first_scaled_y: f64,
    last_scaled_y: f64,
    n_delta: usize,
    n_beta: usize,
) -> Params {
    Params {
        k: last_scaled_y - first_scaled_y,
        m: first_scaled_y,
        delta: vec![0.0; n_delta],
        beta: vec![0.0; n_beta],
        sigma_obs: 1.0,
    }
}

/// Maximises L exactly. `n_delta` δ's follow k and m in θ. `start` (in the current scaled
/// units) seeds θ and the sign pattern of δ: Prophet's [`initial_params`] for a cold fit, the
/// previous fit for a warm one. `start_sigma` is the previous σ for a warm fit; `None` starts
/// from the σ that is best for `start`'s θ. `direct_ssr` recomputes SSR from the rows, used
/// only when the Gram form loses precision (SSR < 1e-8·ỹᵀỹ, a near-perfect fit).
pub fn map_fit(
    system: &GramSystem,
    priors: &Priors,
    n_delta: usize,
    start: &Params,
    start_sigma: Option<f64>,
    direct_ssr: &dyn Fn(&Params) -> f64,
) -> Result<(Params, SolverStats), ForecastError> {
    let p = system.gram.nrows();
    if start.delta.len() != n_delta
        || 2 + n_delta + start.beta.len() != p
        || priors.beta_sd.len() != start.beta.len()
    {
        return Err(ForecastError::Fit(format!(
            "parameter layout does not match the {p} columns"
        )));
    }
    let precision = priors.precisions(n_delta);
    let ssr_of = |theta: &DVector<f64>, sigma: f64| {
        let ssr = ssr_from_gram(system, theta);
        if ssr < 1e-8 * system.yty {
            direct_ssr(&Params::from_theta(theta, n_delta, sigma))
        } else {
            ssr
        }
    };
    let mut theta = start.theta();
    let mut sign: Vec<i8> = start
        .delta
        .iter()
        .map(|&d| {
            if d > 0.0 {
                1
            } else if d < 0.0 {
                -1
            } else {
                0
            }
        })
        .collect();
    let mut stats = SolverStats::default();
    let mut sigma = match start_sigma {
        Some(s) if s.is_finite() && s > 0.0 => s,
        _ => sigma_given_ssr(ssr_of(&theta, 1.0), system.rows),
    };
    const MAX_OUTER: usize = 500;
    let mut previous_change = f64::INFINITY;
    loop {
        let variance = sigma * sigma;
        let mut q = system.gram.clone();
        for i in 0..p {
            q[(i, i)] += variance * precision[i];
        }
        stats.active_set_iterations += lasso_active_set(
            &q,
            &system.zty,
            2..2 + n_delta,
            variance / priors.changepoint_scale,
            &mut theta,
            &mut sign,
        )?;
        stats.outer_iterations += 1;
        let new_sigma = sigma_given_ssr(ssr_of(&theta, sigma), system.rows);
        let change = (new_sigma * new_sigma - variance).abs() / variance;
        // Converged, or at the rounding floor of the Gram-form SSR (~1e-13 here): the
        // iteration contracts by ~1e-3 per step, so a change that stops shrinking is noise.
        let converged =
            change <= SIGMA_TOLERANCE || (stats.outer_iterations > 3 && change >= previous_change);
        previous_change = change;
        sigma = new_sigma;
        if converged {
            break;
        }
        if stats.outer_iterations >= MAX_OUTER {
            return Err(ForecastError::Fit(format!(
                "σ did not settle in {MAX_OUTER} iterations (σ = {sigma})"
            )));
        }
    }
    if !theta.iter().all(|v| v.is_finite()) || !sigma.is_finite() {
        return Err(ForecastError::Fit("non-finite parameters".into()));
    }
    Ok((Params::from_theta(&theta, n_delta, sigma), stats))
}

/// Solves `min ½θᵀQθ − bᵀθ + λ Σ_{j∈l1} |θ_j|` exactly (Q symmetric positive definite) by the
/// primal active-set method on the sign-constrained form: each l1 coordinate is fixed at 0,
/// or free with a sign s_j (constraint s_j θ_j ≥ 0, linear term λ s_j θ_j).
///
/// Iteration: solve the equality problem on the free set; step towards its solution until the
/// first free coordinate reaches 0 (it is then fixed at 0); when the free-set solution is
/// reached, check the optimality condition `|∇_j| ≤ λ` of the fixed coordinates and free the
/// worst violator with the sign that decreases the objective. `theta`/`sign` carry the warm
/// start in and the solution out. Returns the number of linear solves.
pub fn lasso_active_set(
    q: &DMatrix<f64>,
    b: &DVector<f64>,
    l1: std::ops::Range<usize>,
    lambda: f64,
    theta: &mut DVector<f64>,
    sign: &mut [i8],
) -> Result<usize, ForecastError> {
    let p = q.nrows();
    // Make the start feasible: fixed coordinates at 0, free ones on their sign's side.
    for (j, s) in l1.clone().zip(sign.iter_mut()) {
        if *s == 0 || theta[j] * f64::from(*s) <= 0.0 {
            *s = 0;
            theta[j] = 0.0;
        }
    }
    let tol = 1e-9 * lambda + 1e-13 * b.amax();
    let max_iterations = 50 * p + 100;
    let mut just_freed: Option<usize> = None;
    for iteration in 1..=max_iterations {
        let free: Vec<usize> = (0..p)
            .filter(|&i| !l1.contains(&i) || sign[i - l1.start] != 0)
            .collect();
        let target = free_set_solution(q, b, &l1, lambda, sign, &free)?;
        // Longest step towards `target` keeping every free l1 coordinate on its side.
        let mut step = 1.0;
        let mut blocking = None;
        for (&i, &x) in free.iter().zip(target.iter()) {
            if l1.contains(&i) && x * f64::from(sign[i - l1.start]) <= 0.0 {
                if Some(i) == just_freed {
                    // Freed at 0 yet its optimum is on the wrong side: the violation that
                    // freed it was rounding noise. Fix it again and stop (nothing else violates
                    // more, since it was the worst).
                    sign[i - l1.start] = 0;
                    theta[i] = 0.0;
                    return Ok(iteration);
                }
                let ratio = theta[i] / (theta[i] - x);
                if ratio < step {
                    step = ratio;
                    blocking = Some(i);
                }
            }
        }
        for (&i, &x) in free.iter().zip(target.iter()) {
            theta[i] += step * (x - theta[i]);
        }
        just_freed = None;
        if let Some(i) = blocking {
            theta[i] = 0.0;
            sign[i - l1.start] = 0;
            continue;
        }
        // At the free-set optimum: optimality of the fixed coordinates.
        let gradient = q * &*theta - b;
        let worst = l1
            .clone()
            .filter(|&j| sign[j - l1.start] == 0)
            .map(|j| (j, gradient[j].abs() - lambda))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        match worst {
            Some((j, violation)) if violation > tol => {
                sign[j - l1.start] = if gradient[j] > 0.0 { -1 } else { 1 };
                just_freed = Some(j);
            }
            _ => return Ok(iteration),
        }
    }
    Err(ForecastError::Fit(format!(
        "active-set lasso did not converge in {max_iterations} iterations"
    )))
}

/// Minimiser of the quadratic on the free set with the other coordinates at 0:
/// `Q_FF x = b_F − λ s_F` (Cholesky; a tiny diagonal shift if Q_FF is numerically singular).
fn free_set_solution(
    q: &DMatrix<f64>,
    b: &DVector<f64>,
    l1: &std::ops::Range<usize>,
    lambda: f64,
    sign: &[i8],
    free: &[usize],
) -> Result<DVector<f64>, ForecastError> {
    let n = free.len();
    let sub = DMatrix::from_fn(n, n, |r, c| q[(free[r], free[c])]);
    let rhs = DVector::from_fn(n, |r, _| {
        let i = free[r];
        if l1.contains(&i) {
            b[i] - lambda * f64::from(sign[i - l1.start])
        } else {
            b[i]
        }
    });
    if let Some(chol) = sub.clone().cholesky() {
        return Ok(chol.solve(&rhs));
    }
    let shift = 1e-12 * (0..n).map(|i| sub[(i, i)]).sum::<f64>() / n.max(1) as f64;
    let shifted = DMatrix::from_fn(n, n, |r, c| sub[(r, c)] + if r == c { shift } else { 0.0 });
    shifted
        .cholesky()
        .map(|chol| chol.solve(&rhs))
        .ok_or_else(|| ForecastError::Fit("the normal equations are singular".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force check of the lasso solver on a small random-ish problem: the result meets
    /// the optimality (subgradient) conditions.
    #[test]
    fn active_set_meets_the_kkt_conditions() {
        let n = 8;
        let a = DMatrix::from_fn(20, n, |i, j| {
            (((i * 7 + j * 13) % 17) as f64 - 8.0) / 5.0 + if i == j { 2.0 } else { 0.0 }
        });
        let q = a.transpose() * &a + DMatrix::identity(n, n) * 0.01;
        let b = DVector::from_fn(n, |i, _| (i as f64 - 3.5) * 3.0);
        for lambda in [0.0, 1.0, 5.0, 30.0, 1e3] {
            let mut theta = DVector::zeros(n);
            let mut sign = vec![0i8; 6];
            lasso_active_set(&q, &b, 1..7, lambda, &mut theta, &mut sign).unwrap();
            let g = &q * &theta - &b;
            for j in 0..n {
                if (1..7).contains(&j) && theta[j] == 0.0 {
                    assert!(g[j].abs() <= lambda + 1e-9, "λ={lambda} j={j} g={}", g[j]);
                } else if (1..7).contains(&j) {
                    assert!(
                        (g[j] + lambda * theta[j].signum()).abs() < 1e-9,
                        "λ={lambda} j={j}"
                    );
                } else {
                    assert!(g[j].abs() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn sigma_root_solves_its_equation() {
        let (ssr, n) = (6.0, 8760);
        let s = sigma_given_ssr(ssr, n);
        let residual = s.powi(4) / 0.25 + n as f64 * s * s - ssr;
        assert!(residual.abs() < 1e-12 * ssr);
        assert_eq!(sigma_given_ssr(0.0, 10), PROPHET_CONSTANT_SERIES_SIGMA);
    }
}
