//! The serially correlated error model of the daily model: an AR(p) process on the residuals
//! of the log fit,
//!
//! `r_t = φ_1 r_{t−1} + … + φ_p r_{t−p} + e_t`,
//!
//! estimated by Yule–Walker (the Levinson–Durbin recursion on the sample autocovariances,
//! which always gives a stationary process), with the innovations `e_t` kept as an empirical
//! pool: scenarios draw them with replacement (a residual bootstrap), so the skewed,
//! heavy-tailed day-to-day changes of the inflow are reproduced rather than assumed Gaussian.
//!
//! The functions mirror the equations: [`autocovariances`], [`levinson_durbin`],
//! [`innovations`], [`psi_weights`] (the MA(∞) form `r_{n+k} = a_{n+k} + Σ_j ψ_j e_{n+k−j}`)
//! and [`mean_exp_factor`] (`E[exp(c·e)]` over the pool, for the back-transformed mean).

use serde::{Deserialize, Serialize};

use crate::forecast::ForecastError;

/// The fitted error model: coefficients, the innovation pool and the newest residuals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArErrors {
    /// φ_1 … φ_p.
    pub phi: Vec<f64>,
    /// The innovations of the fit window, centred on 0 (the bootstrap pool).
    pub innovations: Vec<f64>,
    /// Standard deviation of the pool.
    pub innovation_sd: f64,
}

impl ArErrors {
    /// Fits AR(`order`) to `residuals` (oldest first, at least `order + 2` of them).
    pub fn fit(residuals: &[f64], order: usize) -> Result<ArErrors, ForecastError> {
        if residuals.len() < order + 2 {
            return Err(ForecastError::InvalidHistory(format!(
                "{} residuals cannot fit an AR({order}) error model (at least {} needed)",
                residuals.len(),
                order + 2
            )));
        }
        let gamma = autocovariances(residuals, order);
        let phi = if gamma[0] > 0.0 {
            levinson_durbin(&gamma)
        } else {
            // A constant series has no error to model.
            vec![0.0; order]
        };
        let mut pool = innovations(residuals, &phi);
        let mean = pool.iter().sum::<f64>() / pool.len() as f64;
        pool.iter_mut().for_each(|e| *e -= mean);
        let innovation_sd = (pool.iter().map(|e| e * e).sum::<f64>() / pool.len() as f64).sqrt();
        Ok(ArErrors {
            phi,
            innovations: pool,
            innovation_sd,
        })
    }

    /// The order p.
    pub fn order(&self) -> usize {
        self.phi.len()
    }

    /// The one-step conditional mean `Σ φ_i r_{t−i}` from the newest residuals (`recent`,
    /// oldest first; missing older ones count as 0).
    pub fn conditional_mean(&self, recent: &[f64]) -> f64 {
        self.phi
            .iter()
            .zip(recent.iter().rev())
            .map(|(phi, r)| phi * r)
            .sum()
    }
}

/// Sample autocovariances `γ_h = (1/n) Σ_{t=h}^{n−1} r_t r_{t−h}`, h = 0..=order, of residuals
/// taken as zero-mean (they are residuals of a fit with an intercept). The 1/n form keeps the
/// Toeplitz matrix positive semi-definite.
pub fn autocovariances(residuals: &[f64], order: usize) -> Vec<f64> {
    let n = residuals.len() as f64;
    (0..=order)
        .map(|h| {
            residuals[h..]
                .iter()
                .zip(residuals)
                .map(|(a, b)| a * b)
                .sum::<f64>()
                / n
        })
        .collect()
}

/// Yule–Walker coefficients φ_1..φ_p from γ_0..γ_p by the Levinson–Durbin recursion:
/// `φ_kk = (γ_k − Σ_j φ_{k−1,j} γ_{k−j}) / v_{k−1}`, `φ_kj = φ_{k−1,j} − φ_kk φ_{k−1,k−j}`,
/// `v_k = v_{k−1}(1 − φ_kk²)`, `v_0 = γ_0 > 0`.
pub fn levinson_durbin(gamma: &[f64]) -> Vec<f64> {
    let order = gamma.len() - 1;
    let mut phi: Vec<f64> = Vec::with_capacity(order);
    let mut variance = gamma[0];
    for k in 1..=order {
        if variance <= 0.0 {
            // The process is already determined exactly: higher coefficients are 0.
            phi.push(0.0);
            continue;
        }
        let explained: f64 = (1..k).map(|j| phi[j - 1] * gamma[k - j]).sum();
        let reflection = (gamma[k] - explained) / variance;
        let previous = phi.clone();
        for j in 1..k {
            phi[j - 1] = previous[j - 1] - reflection * previous[k - j - 1];
        }
        phi.push(reflection);
        variance *= 1.0 - reflection * reflection;
    }
    phi
}

/// The innovations `e_t = r_t − Σ_i φ_i r_{t−i}` for t = p..n−1.
pub fn innovations(residuals: &[f64], phi: &[f64]) -> Vec<f64> {
    let p = phi.len();
    (p..residuals.len())
        .map(|t| {
            let predicted: f64 = phi
                .iter()
                .enumerate()
                .map(|(i, f)| f * residuals[t - 1 - i])
                .sum();
            residuals[t] - predicted
        })
        .collect()
}

/// MA(∞) weights ψ_0..ψ_{count−1}: `ψ_0 = 1`, `ψ_j = Σ_{i=1}^{min(j,p)} φ_i ψ_{j−i}`.
pub fn psi_weights(phi: &[f64], count: usize) -> Vec<f64> {
    let mut psi = Vec::with_capacity(count);
    for j in 0..count {
        let value = if j == 0 {
            1.0
        } else {
            phi.iter()
                .enumerate()
                .take(j)
                .map(|(i, f)| f * psi[j - 1 - i])
                .sum()
        };
        psi.push(value);
    }
    psi
}

/// `E[exp(c·e)]` for e drawn uniformly from the pool: `(1/m) Σ_i exp(c·e_i)` (the smearing
/// factor of Duan's back-transform, exact for the bootstrap).
pub fn mean_exp_factor(pool: &[f64], c: f64) -> f64 {
    pool.iter().map(|e| (c * e).exp()).sum::<f64>() / pool.len() as f64
}

/// The shrink factor `1/sqrt(1 + h²)` of the smoothed bootstrap with bandwidth h (in pool
/// standard deviations): `e* = (e_i + h·sd·ε)/sqrt(1 + h²)`, ε standard normal, has the
/// pool's mean (0) and variance.
pub fn smoothing_shrink(h: f64) -> f64 {
    1.0 / (1.0 + h * h).sqrt()
}

/// `E[exp(c·e*)]` for the smoothed bootstrap of bandwidth `h` over a pool of standard
/// deviation `sd`: `mean_exp_factor(pool, c·a) · exp((c·a·h·sd)²/2)`, a = the shrink factor
/// (the draw and the Gaussian noise are independent). h = 0 is [`mean_exp_factor`].
pub fn smoothed_mean_exp_factor(pool: &[f64], sd: f64, h: f64, c: f64) -> f64 {
    if h == 0.0 {
        return mean_exp_factor(pool, c);
    }
    let a = smoothing_shrink(h);
    mean_exp_factor(pool, c * a) * (0.5 * (c * a * h * sd).powi(2)).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    /// An AR(2) series with Gaussian innovations of sd 0.2.
    fn ar2(n: usize, phi: [f64; 2], seed: u64) -> Vec<f64> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut r = vec![0.0, 0.0];
        for _ in 0..n + 200 {
            let e: f64 = StandardNormal.sample(&mut rng);
            let next = phi[0] * r[r.len() - 1] + phi[1] * r[r.len() - 2] + 0.2 * e;
            r.push(next);
        }
        r.split_off(202)
    }

    #[test]
    fn yule_walker_recovers_an_ar2() {
        let series = ar2(50_000, [0.6, -0.25], 11);
        let fit = ArErrors::fit(&series, 2).unwrap();
        // Standard error of Yule–Walker estimates ~ 1/sqrt(n) ≈ 0.0045; 5 of them.
        assert!((fit.phi[0] - 0.6).abs() < 0.025, "{:?}", fit.phi);
        assert!((fit.phi[1] + 0.25).abs() < 0.025, "{:?}", fit.phi);
        assert!(
            (fit.innovation_sd - 0.2).abs() < 0.005,
            "{}",
            fit.innovation_sd
        );
        assert_eq!(fit.innovations.len(), series.len() - 2);
        let mean = fit.innovations.iter().sum::<f64>() / fit.innovations.len() as f64;
        assert!(mean.abs() < 1e-12);
    }

    #[test]
    fn levinson_durbin_solves_the_yule_walker_equations() {
        let gamma = [2.0, 1.2, 0.5, 0.1];
        let phi = levinson_durbin(&gamma);
        // Σ_j φ_j γ_{|i−j|} = γ_i for i = 1..p.
        for i in 1..=3 {
            let lhs: f64 = (1..=3)
                .map(|j| phi[j - 1] * gamma[(i as i64 - j as i64).unsigned_abs() as usize])
                .sum();
            assert!((lhs - gamma[i]).abs() < 1e-12, "equation {i}: {lhs}");
        }
    }

    #[test]
    fn psi_weights_of_an_ar1_are_powers() {
        let psi = psi_weights(&[0.5], 4);
        assert_eq!(psi, vec![1.0, 0.5, 0.25, 0.125]);
        let psi = psi_weights(&[0.5, 0.2], 3);
        assert_eq!(psi, vec![1.0, 0.5, 0.5 * 0.5 + 0.2]);
    }

    #[test]
    fn innovations_and_the_conditional_mean_agree() {
        let r = [0.3, -0.1, 0.4, 0.2];
        let errors = ArErrors {
            phi: vec![0.5, 0.25],
            innovations: vec![],
            innovation_sd: 0.0,
        };
        let e = innovations(&r, &errors.phi);
        assert_eq!(e.len(), 2);
        assert!((e[0] - (0.4 - (0.5 * -0.1 + 0.25 * 0.3))).abs() < 1e-15);
        assert!((errors.conditional_mean(&r[..3]) - (0.2 - e[1])).abs() < 1e-15);
    }

    #[test]
    fn the_smearing_factor_is_the_pool_mean_of_exp() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let pool: Vec<f64> = (0..200_000)
            .map(|_| {
                let z: f64 = StandardNormal.sample(&mut rng);
                0.3 * z
            })
            .collect();
        // For Gaussian e with sd 0.3: E[exp(c e)] = exp(c² 0.09 / 2).
        let factor = mean_exp_factor(&pool, 2.0);
        assert!((factor - (0.18f64).exp()).abs() < 0.01, "{factor}");
        assert_eq!(mean_exp_factor(&pool, 0.0), 1.0);
    }

    #[test]
    fn the_smoothed_bootstrap_keeps_the_variance_and_its_mean_factor_is_exact() {
        let pool = [-0.3, -0.1, 0.0, 0.05, 0.35];
        let sd = (pool.iter().map(|e| e * e).sum::<f64>() / 5.0).sqrt();
        let h = 0.5;
        let a = smoothing_shrink(h);
        let mut rng = rand::rngs::StdRng::seed_from_u64(8);
        let n = 400_000;
        let (mut sum, mut squares, mut exps) = (0.0, 0.0, 0.0);
        let mut below = 0;
        for i in 0..n {
            let z: f64 = StandardNormal.sample(&mut rng);
            let e = (pool[i % 5] + h * sd * z) * a;
            sum += e;
            squares += e * e;
            exps += (1.5 * e).exp();
            below += usize::from(e < pool[0]);
        }
        let mean = sum / n as f64;
        assert!(mean.abs() < 2e-3, "{mean}");
        assert!(((squares / n as f64).sqrt() / sd - 1.0).abs() < 0.01);
        let factor = smoothed_mean_exp_factor(&pool, sd, h, 1.5);
        assert!((exps / n as f64 / factor - 1.0).abs() < 2e-3, "{factor}");
        // No floor: draws below the pool's lowest innovation.
        assert!(below > n / 100, "{below}");
        assert_eq!(
            smoothed_mean_exp_factor(&pool, sd, 0.0, 1.5),
            mean_exp_factor(&pool, 1.5)
        );
    }

    #[test]
    fn too_few_residuals_is_an_error_and_a_constant_series_has_no_error() {
        assert!(ArErrors::fit(&[0.1, 0.2], 1).is_err());
        let fit = ArErrors::fit(&[0.0; 10], 2).unwrap();
        assert_eq!(fit.phi, vec![0.0, 0.0]);
        assert_eq!(fit.innovation_sd, 0.0);
    }
}
