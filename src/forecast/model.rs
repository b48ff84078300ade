//! A fitted model: parameters, scales, changepoints and seasonalities, and the curves they
//! define (spec §5.2, §7.2).

use serde::{Deserialize, Serialize};

use super::features::{feature_count, fourier_row, Seasonality};
use super::fit::{Params, SolverStats};
use super::scaling::Scales;

/// Everything a fit produced; forecasts need nothing else.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// MAP parameters in scaled units.
    pub params: Params,
    /// Scales of the fitted history.
    pub scales: Scales,
    /// Changepoint times s_j in scaled time (`[0]`, a dummy with δ = 0, when there are none,
    /// as Prophet).
    pub changepoints_t: Vec<f64>,
    /// History rows of the changepoints (empty for the dummy).
    pub changepoint_rows: Vec<usize>,
    /// The seasonalities, in column order.
    pub seasonalities: Vec<Seasonality>,
    /// The maximised objective L (Stan's `lp__`), computed from the rows' residuals.
    pub log_posterior: f64,
    /// Number of history rows fitted.
    pub rows: usize,
    /// Whether the fit was warm-started from a previous one.
    pub warm_started: bool,
    /// Solver work.
    pub stats: SolverStats,
}

impl Fit {
    /// Piecewise-linear trend in scaled units, `k t + m + Σ_j δ_j (t − s_j)_+`.
    pub fn trend_scaled(&self, t: f64) -> f64 {
        let p = &self.params;
        let hinges: f64 = self
            .changepoints_t
            .iter()
            .zip(&p.delta)
            .map(|(&s, &d)| if t >= s { d * (t - s) } else { 0.0 })
            .sum();
        p.k * t + p.m + hinges
    }

    /// Sum of the (additive) seasonal components in scaled units, `X(τ)·β`.
    pub fn seasonal_scaled(&self, time_s: f64) -> f64 {
        let mut row = vec![0.0; feature_count(&self.seasonalities)];
        fourier_row(time_s, &self.seasonalities, &mut row);
        row.iter().zip(&self.params.beta).map(|(x, b)| x * b).sum()
    }

    /// Trend at a timestamp [value units].
    pub fn trend(&self, time_s: f64) -> f64 {
        self.trend_scaled(self.scales.scaled_time(time_s)) * self.scales.y_scale
    }

    /// Nominal (MAP) forecast at a timestamp, `(trend + seasonal)·y_scale` [value units],
    /// unclipped.
    pub fn yhat(&self, time_s: f64) -> f64 {
        (self.trend_scaled(self.scales.scaled_time(time_s)) + self.seasonal_scaled(time_s))
            * self.scales.y_scale
    }
}
