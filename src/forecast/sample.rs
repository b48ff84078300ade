//! Predictive simulation, as Prophet's default vectorized sampler (spec §7.4,
//! `sample_model_vectorized`, `sample_predictive_trend_vectorized`).
//!
//! Per path and future step l (rows with scaled time t > 1): a new rate change happens with
//! probability `p = S·Δ` (S changepoints fitted over the unit history, Δ the mean future step
//! in scaled time), its size is `Laplace(0, mean|δ| + 1e-8)`; each change is spread half on
//! its step and half on the next, cumulated twice (slope, then level) and multiplied by Δ.
//! Observation noise `N(0, σ)` is added to every step. Everything is scaled back by y_scale.

use nalgebra::DMatrix;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use super::model::Fit;
use crate::constants::{PROPHET_INTERVAL_WIDTH, PROPHET_LAPLACE_SCALE_EPSILON};

/// Lower percentile of the predictive interval: 10 for Prophet's `interval_width = 0.8`.
pub const INTERVAL_LOWER_PERCENTILE: f64 = 50.0 - 50.0 * PROPHET_INTERVAL_WIDTH;
/// Upper percentile of the predictive interval: 90 for Prophet's `interval_width = 0.8`.
pub const INTERVAL_UPPER_PERCENTILE: f64 = 50.0 + 50.0 * PROPHET_INTERVAL_WIDTH;

/// K simulated paths over H future steps (one column per path).
#[derive(Debug, Clone, PartialEq)]
pub struct Scenarios {
    /// The H future timestamps [epoch s].
    pub times_s: Vec<f64>,
    /// Predictive paths, H×K [value units], clipped at the lower bound when one is set.
    pub yhat: DMatrix<f64>,
    /// Trend paths (simulated rate changes, no noise, never clipped), H×K [value units].
    pub trend: DMatrix<f64>,
}

impl Scenarios {
    /// Number of steps H.
    pub fn horizon(&self) -> usize {
        self.yhat.nrows()
    }

    /// Number of paths K.
    pub fn n_paths(&self) -> usize {
        self.yhat.ncols()
    }

    /// The q-th percentile (0–100) of the paths at each step, with numpy's default linear
    /// interpolation between order statistics (position q/100·(K−1)).
    pub fn percentile(&self, q: f64) -> Vec<f64> {
        percentiles_of_rows(&self.yhat, q)
    }

    /// 10th percentile per step (Prophet's `yhat_lower`).
    pub fn p10(&self) -> Vec<f64> {
        self.percentile(INTERVAL_LOWER_PERCENTILE)
    }

    /// Median per step.
    pub fn p50(&self) -> Vec<f64> {
        self.percentile(50.0)
    }

    /// 90th percentile per step (Prophet's `yhat_upper`).
    pub fn p90(&self) -> Vec<f64> {
        self.percentile(INTERVAL_UPPER_PERCENTILE)
    }
}

/// Per-row percentile of a matrix (linear interpolation, numpy's default).
pub fn percentiles_of_rows(matrix: &DMatrix<f64>, q: f64) -> Vec<f64> {
    let mut row = Vec::with_capacity(matrix.ncols());
    (0..matrix.nrows())
        .map(|r| {
            row.clear();
            row.extend(matrix.row(r).iter().copied());
            row.sort_unstable_by(f64::total_cmp);
            percentile_of_sorted(&row, q)
        })
        .collect()
}

/// Linear-interpolation percentile of sorted values (NaN if empty).
pub fn percentile_of_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let position = (q / 100.0).clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let below = position.floor() as usize;
    let above = (below + 1).min(sorted.len() - 1);
    let weight = position - below as f64;
    sorted[below] + weight * (sorted[above] - sorted[below])
}

/// A draw from Laplace(0, scale) by inverting its CDF (as numpy's legacy `laplace`):
/// u ~ U[0,1); `scale·ln(2u)` if u < ½, `−scale·ln(2 − 2u)` otherwise; u = 0 is redrawn.
fn laplace<R: Rng + ?Sized>(rng: &mut R, scale: f64) -> f64 {
    loop {
        let u: f64 = rng.random();
        if u >= 0.5 {
            return -scale * (2.0 - 2.0 * u).ln();
        }
        if u > 0.0 {
            return scale * (2.0 * u).ln();
        }
    }
}

/// Steps without a change before the next one when each step changes with probability p:
/// geometric, `floor(ln u / ln(1 − p))` with u ~ U(0,1]; 0 if p ≥ 1, never (usize::MAX) if
/// p ≤ 0.
fn steps_to_next_change<R: Rng + ?Sized>(rng: &mut R, p: f64) -> usize {
    if p >= 1.0 {
        return 0;
    }
    if p <= 0.0 || p.is_nan() {
        return usize::MAX;
    }
    let u = 1.0 - rng.random::<f64>(); // (0, 1]
    let gap = (u.ln() / (-p).ln_1p()).floor();
    if gap < usize::MAX as f64 {
        gap as usize
    } else {
        usize::MAX
    }
}

/// Probability of a new rate change per future step, `p = S·Δ`.
pub fn change_probability(n_changepoints: usize, step_t: f64) -> f64 {
    n_changepoints as f64 * step_t
}

/// Simulates `n_paths` paths of `fit` at `times_s` (sorted, after the fitted history).
/// `lower_bound` clips the predictive paths (e.g. 0 for an inflow).
pub fn sample_paths<R: Rng + ?Sized>(
    fit: &Fit,
    times_s: &[f64],
    n_paths: usize,
    lower_bound: Option<f64>,
    rng: &mut R,
) -> Scenarios {
    let horizon = times_s.len();
    let t: Vec<f64> = times_s.iter().map(|&s| fit.scales.scaled_time(s)).collect();
    let expected_trend: Vec<f64> = t.iter().map(|&t| fit.trend_scaled(t)).collect();
    let seasonal: Vec<f64> = times_s.iter().map(|&s| fit.seasonal_scaled(s)).collect();
    let first_future = t.iter().position(|&t| t > 1.0).unwrap_or(horizon);
    let future = horizon - first_future;
    let step_t = if future > 1 {
        (t[horizon - 1] - t[first_future]) / (future - 1) as f64
    } else {
        1.0 / (fit.rows.max(2) - 1) as f64
    };
    let p_change = change_probability(fit.changepoints_t.len(), step_t);
    let laplace_scale = fit.params.mean_abs_delta() + PROPHET_LAPLACE_SCALE_EPSILON;
    let sigma = fit.params.sigma_obs;
    let y_scale = fit.scales.y_scale;
    let mut yhat = DMatrix::<f64>::zeros(horizon, n_paths);
    let mut trend = DMatrix::<f64>::zeros(horizon, n_paths);
    let mut shocks = vec![0.0; future];
    for path in 0..n_paths {
        // Prophet draws u ~ U[0,1) and a Laplace size for every step and keeps the size where
        // u < p: independent Bernoulli(p) steps. Drawing the gaps between changes from the
        // geometric law instead, and a size only where a change is, gives exactly the same
        // distribution at a fraction of the cost (p ≈ 0.003 per hour: ~1 draw per path).
        shocks.iter_mut().for_each(|s| *s = 0.0);
        let mut step = steps_to_next_change(rng, p_change);
        while step < future {
            shocks[step] = laplace(rng, laplace_scale);
            step = step
                .saturating_add(1)
                .saturating_add(steps_to_next_change(rng, p_change));
        }
        let (mut previous_shock, mut slope, mut level) = (0.0, 0.0, 0.0);
        for l in 0..horizon {
            let deviation = if l >= first_future {
                let shock = shocks[l - first_future];
                slope += 0.5 * (shock + previous_shock);
                previous_shock = shock;
                level += slope;
                step_t * level
            } else {
                0.0
            };
            let noise: f64 = StandardNormal.sample(rng);
            let trend_value = expected_trend[l] + deviation;
            let mut value = (trend_value + seasonal[l] + sigma * noise) * y_scale;
            if let Some(bound) = lower_bound {
                value = value.max(bound);
            }
            trend[(l, path)] = trend_value * y_scale;
            yhat[(l, path)] = value;
        }
    }
    Scenarios {
        times_s: times_s.to_vec(),
        yhat,
        trend,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interval_is_the_10th_to_90th_percentile() {
        assert_eq!(INTERVAL_LOWER_PERCENTILE, 10.0);
        assert_eq!(INTERVAL_UPPER_PERCENTILE, 90.0);
    }

    #[test]
    fn percentiles_interpolate_like_numpy() {
        let sorted = [1.0, 2.0, 3.0, 4.0, 10.0];
        assert_eq!(percentile_of_sorted(&sorted, 50.0), 3.0);
        assert_eq!(percentile_of_sorted(&sorted, 10.0), 1.4);
        assert!((percentile_of_sorted(&sorted, 90.0) - 7.6).abs() < 1e-12);
        assert_eq!(percentile_of_sorted(&sorted, 100.0), 10.0);
    }

    #[test]
    fn geometric_gaps_are_bernoulli_steps() {
        use rand::SeedableRng;
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        for p in [0.003, 0.2, 0.7] {
            let (mut changes, steps) = (0usize, 2_000_000usize);
            let mut step = steps_to_next_change(&mut rng, p);
            while step < steps {
                changes += 1;
                step = step.saturating_add(1 + steps_to_next_change(&mut rng, p));
            }
            // Binomial(steps, p) count: 5 sd.
            let sd = (steps as f64 * p * (1.0 - p)).sqrt();
            assert!(
                (changes as f64 - steps as f64 * p).abs() < 5.0 * sd,
                "p={p}: {changes}"
            );
        }
        assert_eq!(steps_to_next_change(&mut rng, 1.5), 0);
        assert_eq!(steps_to_next_change(&mut rng, 0.0), usize::MAX);
    }

    #[test]
    fn laplace_has_the_right_scale() {
        use rand::SeedableRng;
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let n = 200_000;
        let draws: Vec<f64> = (0..n).map(|_| laplace(&mut rng, 0.3)).collect();
        let mean_abs = draws.iter().map(|d| d.abs()).sum::<f64>() / n as f64;
        // E|X| = scale; sd of |X| is scale, so the mean's sd is 0.3/√n ≈ 6.7e-4; 5 sd.
        assert!(
            (mean_abs - 0.3).abs() < 5.0 * 0.3 / (n as f64).sqrt(),
            "{mean_abs}"
        );
        let mean = draws.iter().sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 5.0 * 0.3 * 2f64.sqrt() / (n as f64).sqrt(),
            "{mean}"
        );
    }
}
