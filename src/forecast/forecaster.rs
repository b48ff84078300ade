//! The expanding-window forecaster: a history, its sufficient statistics and its latest fit.

use chrono::NaiveDateTime;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use super::changepoints::changepoint_rows;
use super::error::ForecastError;
use super::features::{
    choose_seasonalities, feature_count, feature_prior_scales, feature_rows, fourier_row,
    Seasonality, SeasonalityChoice,
};
use super::fit::{initial_params, log_posterior_from_ssr, map_fit, Params, Priors, SolverStats};
use super::gram::{assemble_gram, FeatureTotals};
use super::history::History;
use super::model::Fit;
use super::sample::{sample_paths, Scenarios};
use super::scaling::Scales;
use crate::constants::{
    PROPHET_CHANGEPOINT_PRIOR_SCALE, PROPHET_CHANGEPOINT_RANGE, PROPHET_CONSTANT_SERIES_SIGMA,
    PROPHET_N_CHANGEPOINTS, PROPHET_SEASONALITY_PRIOR_SCALE,
};
use crate::time::epoch_seconds;

/// Model and loop options. [`Default`] is Prophet's default model (spec §8) with refits on
/// every new point and forecasts clipped at 0 (an inflow cannot be negative).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ForecasterOptions {
    /// Potential changepoints (Prophet `n_changepoints`, 25).
    pub n_changepoints: usize,
    /// Fraction of the rows that may hold changepoints (`changepoint_range`, 0.8).
    pub changepoint_range: f64,
    /// Laplace prior scale τ of δ (`changepoint_prior_scale`, 0.05).
    pub changepoint_prior_scale: f64,
    /// Prior sd of the seasonal coefficients (`seasonality_prior_scale`, 10).
    pub seasonality_prior_scale: f64,
    /// Yearly, weekly and daily seasonality (`'auto'` each by default).
    pub seasonalities: [SeasonalityChoice; 3],
    /// Refit after every `retrain_interval` appended points (≥ 1; 1 = every point). In between,
    /// forecasts use the last fit, continued from the newest timestamp.
    pub retrain_interval: usize,
    /// Lower bound applied to the nominal forecast and to every simulated path; `Some(0.0)`
    /// by default (inflow), `None` to get Prophet's unclipped output.
    pub lower_bound: Option<f64>,
}

impl Default for ForecasterOptions {
    fn default() -> Self {
        ForecasterOptions {
            n_changepoints: PROPHET_N_CHANGEPOINTS,
            changepoint_range: PROPHET_CHANGEPOINT_RANGE,
            changepoint_prior_scale: PROPHET_CHANGEPOINT_PRIOR_SCALE,
            seasonality_prior_scale: PROPHET_SEASONALITY_PRIOR_SCALE,
            seasonalities: [SeasonalityChoice::Auto; 3],
            retrain_interval: 1,
            lower_bound: Some(0.0),
        }
    }
}

impl ForecasterOptions {
    /// Prophet's defaults without clipping (what `Prophet()` computes).
    pub fn prophet() -> Self {
        ForecasterOptions {
            lower_bound: None,
            ..Self::default()
        }
    }

    fn validate(&self) -> Result<(), ForecastError> {
        let bad = |m: String| Err(ForecastError::InvalidOption(m));
        if !(self.changepoint_range > 0.0 && self.changepoint_range <= 1.0) {
            return bad(format!(
                "changepoint_range must be in (0, 1], got {}",
                self.changepoint_range
            ));
        }
        if !(self.changepoint_prior_scale > 0.0 && self.changepoint_prior_scale.is_finite()) {
            return bad(format!(
                "changepoint_prior_scale must be > 0, got {}",
                self.changepoint_prior_scale
            ));
        }
        if !(self.seasonality_prior_scale > 0.0 && self.seasonality_prior_scale.is_finite()) {
            return bad(format!(
                "seasonality_prior_scale must be > 0, got {}",
                self.seasonality_prior_scale
            ));
        }
        if self.retrain_interval == 0 {
            return bad("retrain_interval must be ≥ 1".into());
        }
        if self.lower_bound.is_some_and(|b| !b.is_finite()) {
            return bad("lower_bound must be finite".into());
        }
        Ok(())
    }
}

/// The nominal forecast over the next steps.
#[derive(Debug, Clone, PartialEq)]
pub struct Forecast {
    /// Timestamps [epoch s], continuing the history at its own step.
    pub times_s: Vec<f64>,
    /// MAP forecast [value units], clipped at the lower bound if one is set.
    pub yhat: Vec<f64>,
    /// Its trend component [value units].
    pub trend: Vec<f64>,
}

/// A Prophet-equivalent forecaster on an expanding history.
///
/// [`Forecaster::new`] fits cold; [`Forecaster::append`] adds an observation and refits,
/// warm-started from the previous fit (every [`ForecasterOptions::retrain_interval`] points). A
/// refit costs O(N·K) for the sufficient statistics plus a few small dense solves (see
/// [`super::gram`], [`super::fit`]); the result is the exact MAP, the same as a cold fit on
/// the same rows up to solver tolerance. `Clone` snapshots the whole state; [`to_bytes`] /
/// [`from_bytes`] serialize it (for `fmi2GetFMUstate`/`fmi2SerializeFMUstate`).
///
/// [`to_bytes`]: Forecaster::to_bytes
/// [`from_bytes`]: Forecaster::from_bytes
#[derive(Debug, Clone)]
pub struct Forecaster {
    options: ForecasterOptions,
    history: History,
    seasonalities: Vec<Seasonality>,
    /// Fourier features of every history row, row-major.
    features: Vec<f64>,
    totals: FeatureTotals,
    fit: Fit,
    /// Points appended since the last fit.
    pending: usize,
}

/// The serialized form: the inputs and the fit; caches are rebuilt on decoding.
#[derive(Serialize, Deserialize)]
struct ForecasterState {
    format: u32,
    options: ForecasterOptions,
    history: History,
    fit: Fit,
    pending: usize,
}

/// Version of [`ForecasterState`].
const STATE_FORMAT: u32 = 1;

impl Forecaster {
    /// Fits the model to `history` (cold start from Prophet's initial values).
    pub fn new(history: History, options: ForecasterOptions) -> Result<Forecaster, ForecastError> {
        options.validate()?;
        let mut forecaster = Forecaster::unfitted(history, options);
        forecaster.fit = forecaster.fit_rows(None)?;
        Ok(forecaster)
    }

    /// The state before any fit (the fit field holds a placeholder).
    fn unfitted(history: History, options: ForecasterOptions) -> Forecaster {
        let seasonalities = seasonalities_for(&history, &options);
        let width = feature_count(&seasonalities);
        let features = feature_rows(history.times_s(), &seasonalities);
        let totals = FeatureTotals::of_rows(&features, history.values(), width);
        let placeholder = Fit {
            params: Params {
                k: 0.0,
                m: 0.0,
                delta: vec![],
                beta: vec![],
                sigma_obs: 1.0,
            },
            scales: Scales::of_history(history.times_s(), history.values()),
            changepoints_t: vec![],
            changepoint_rows: vec![],
            seasonalities: seasonalities.clone(),
            log_posterior: f64::NEG_INFINITY,
            rows: 0,
            warm_started: false,
            stats: SolverStats::default(),
        };
        Forecaster {
            options,
            history,
            seasonalities,
            features,
            totals,
            fit: placeholder,
            pending: 0,
        }
    }

    /// Appends an observation at `time` (after the last one) and refits if due. Returns whether
    /// it refitted. A NaN value is skipped (as Prophet drops NaN rows): nothing changes and
    /// `Ok(false)` is returned. ±inf or a timestamp not after the last one is an error and
    /// leaves the forecaster unchanged. If the refit itself fails (an error, never expected),
    /// the point stays in the history, the previous fit is kept and the next append retries.
    pub fn append(&mut self, time: NaiveDateTime, value: f64) -> Result<bool, ForecastError> {
        self.append_epoch_s(epoch_seconds(time), value)
    }

    /// [`Forecaster::append`] with the timestamp in epoch seconds.
    pub fn append_epoch_s(&mut self, time_s: f64, value: f64) -> Result<bool, ForecastError> {
        if !self.history.push(time_s, value)? {
            return Ok(false);
        }
        let seasonalities = seasonalities_for(&self.history, &self.options);
        if seasonalities != self.seasonalities {
            // The span or the smallest gap switched a seasonality: rebuild the features.
            let width = feature_count(&seasonalities);
            self.features = feature_rows(self.history.times_s(), &seasonalities);
            self.totals = FeatureTotals::of_rows(&self.features, self.history.values(), width);
            self.seasonalities = seasonalities;
        } else {
            let width = feature_count(&self.seasonalities);
            let start = self.features.len();
            self.features.resize(start + width, 0.0);
            fourier_row(time_s, &self.seasonalities, &mut self.features[start..]);
            self.totals.add_row(&self.features[start..], value);
        }
        self.pending += 1;
        if self.pending >= self.options.retrain_interval {
            self.refit()?;
            return Ok(true);
        }
        Ok(false)
    }

    /// Refits now on the whole history, warm-started from the current fit.
    pub fn refit(&mut self) -> Result<(), ForecastError> {
        self.fit = self.fit_rows(Some(&self.fit))?;
        self.pending = 0;
        Ok(())
    }

    /// Refits now from Prophet's initial values (ignoring the current fit).
    pub fn refit_cold(&mut self) -> Result<(), ForecastError> {
        self.fit = self.fit_rows(None)?;
        self.pending = 0;
        Ok(())
    }

    /// The MAP fit of the rows in the history, warm-started from `previous` if given.
    fn fit_rows(&self, previous: Option<&Fit>) -> Result<Fit, ForecastError> {
        let times = self.history.times_s();
        let values = self.history.values();
        let rows = times.len();
        let scales = Scales::of_history(times, values);
        let cp_rows = changepoint_rows(
            rows,
            self.options.n_changepoints,
            self.options.changepoint_range,
        );
        let n_delta = cp_rows.len();
        let priors = Priors {
            changepoint_scale: self.options.changepoint_prior_scale,
            beta_sd: feature_prior_scales(&self.seasonalities),
        };
        let width = feature_count(&self.seasonalities);
        let cps_t: Vec<f64> = cp_rows
            .iter()
            .map(|&r| scales.scaled_time(times[r]))
            .collect();
        let direct_ssr = |params: &Params| {
            residual_sum_of_squares(
                times,
                values,
                &self.features,
                width,
                &cps_t,
                &scales,
                params,
            )
        };
        let first = values[0] / scales.y_scale;
        let last = values[rows - 1] / scales.y_scale;
        let constant = values.iter().all(|&v| v == values[0]);
        let warm = previous.filter(|p| p.rows >= 2 && p.params.beta.len() == width);
        let (mut params, stats) = if constant {
            // Prophet skips the optimisation for a constant series (spec §2.3).
            let mut params = initial_params(first, last, n_delta, width);
            params.sigma_obs = PROPHET_CONSTANT_SERIES_SIGMA;
            (params, SolverStats::default())
        } else {
            let system = assemble_gram(
                times,
                values,
                &self.features,
                &self.totals,
                &cp_rows,
                &scales,
            );
            let (start, start_sigma) = match warm {
                Some(previous) => {
                    let start = rescaled(&previous.params, &previous.scales, &scales, n_delta);
                    let sigma = start.sigma_obs;
                    (start, Some(sigma))
                }
                None => (initial_params(first, last, n_delta, width), None),
            };
            map_fit(&system, &priors, n_delta, &start, start_sigma, &direct_ssr)?
        };
        let (changepoints_t, lp_delta) = if n_delta == 0 {
            // No changepoints: Prophet's dummy s = [0] with δ folded into k (= 0 here, the
            // t column and the dummy's column being the same, the MAP puts nothing on δ).
            params.delta = vec![0.0];
            (vec![0.0], vec![0.0])
        } else {
            (cps_t.clone(), params.delta.clone())
        };
        let for_lp = Params {
            delta: lp_delta,
            ..params.clone()
        };
        let ssr = direct_ssr(&Params {
            delta: params.delta[..n_delta].to_vec(),
            ..params.clone()
        });
        let log_posterior = log_posterior_from_ssr(&for_lp, &priors, ssr, rows);
        if !log_posterior.is_finite() {
            return Err(ForecastError::Fit(format!(
                "log posterior is {log_posterior}"
            )));
        }
        Ok(Fit {
            params,
            scales,
            changepoints_t,
            changepoint_rows: cp_rows,
            seasonalities: self.seasonalities.clone(),
            log_posterior,
            rows,
            warm_started: warm.is_some() && !constant,
            stats,
        })
    }

    /// The objective L (Stan's `lp__`, spec §5.5) of `params` on the whole current history,
    /// in its scales and changepoints; e.g. to evaluate Prophet's own parameters.
    pub fn log_posterior_at(&self, params: &Params) -> Result<f64, ForecastError> {
        let times = self.history.times_s();
        let values = self.history.values();
        let scales = Scales::of_history(times, values);
        let cp_rows = changepoint_rows(
            times.len(),
            self.options.n_changepoints,
            self.options.changepoint_range,
        );
        let width = feature_count(&self.seasonalities);
        let cps_t: Vec<f64> = if cp_rows.is_empty() {
            vec![0.0]
        } else {
            cp_rows
                .iter()
                .map(|&r| scales.scaled_time(times[r]))
                .collect()
        };
        if params.delta.len() != cps_t.len() || params.beta.len() != width {
            return Err(ForecastError::InvalidOption(format!(
                "params have {} δ and {} β; the model has {} and {width}",
                params.delta.len(),
                params.beta.len(),
                cps_t.len()
            )));
        }
        let priors = Priors {
            changepoint_scale: self.options.changepoint_prior_scale,
            beta_sd: feature_prior_scales(&self.seasonalities),
        };
        let ssr = residual_sum_of_squares(
            times,
            values,
            &self.features,
            width,
            &cps_t,
            &scales,
            params,
        );
        Ok(log_posterior_from_ssr(params, &priors, ssr, times.len()))
    }

    /// The latest fit.
    pub fn fit(&self) -> &Fit {
        &self.fit
    }

    /// The history (all appended points, fitted or not yet).
    pub fn history(&self) -> &History {
        &self.history
    }

    /// The options.
    pub fn options(&self) -> &ForecasterOptions {
        &self.options
    }

    /// Points appended since the last fit (0 right after a fit).
    pub fn pending(&self) -> usize {
        self.pending
    }

    /// The forecast step \[s\]: the history's own step (its smallest gap).
    pub fn step_s(&self) -> f64 {
        self.history.step_s()
    }

    /// The `horizon` timestamps after the last observation, at the history's step [epoch s].
    pub fn future_times_s(&self, horizon: usize) -> Vec<f64> {
        let (last, step) = (self.history.last_time_s(), self.step_s());
        (1..=horizon).map(|h| last + h as f64 * step).collect()
    }

    /// The nominal (MAP) forecast over the next `horizon` steps (≥ 1).
    pub fn forecast(&self, horizon: usize) -> Result<Forecast, ForecastError> {
        check_horizon(horizon)?;
        let times_s = self.future_times_s(horizon);
        let clip = |v: f64| self.options.lower_bound.map_or(v, |b| v.max(b));
        let yhat = times_s.iter().map(|&t| clip(self.fit.yhat(t))).collect();
        let trend = times_s.iter().map(|&t| self.fit.trend(t)).collect();
        Ok(Forecast {
            times_s,
            yhat,
            trend,
        })
    }

    /// `n_paths` predictive paths over the next `horizon` steps, reproducible from `seed`
    /// (within a build: the generator is rand's `StdRng`, pinned by Cargo.lock).
    pub fn sample(
        &self,
        horizon: usize,
        n_paths: usize,
        seed: u64,
    ) -> Result<Scenarios, ForecastError> {
        self.sample_with_rng(horizon, n_paths, &mut StdRng::seed_from_u64(seed))
    }

    /// [`Forecaster::sample`] drawing from the caller's generator.
    pub fn sample_with_rng<R: Rng + ?Sized>(
        &self,
        horizon: usize,
        n_paths: usize,
        rng: &mut R,
    ) -> Result<Scenarios, ForecastError> {
        check_horizon(horizon)?;
        if n_paths == 0 {
            return Err(ForecastError::InvalidOption(
                "the number of paths must be ≥ 1".into(),
            ));
        }
        Ok(sample_paths(
            &self.fit,
            &self.future_times_s(horizon),
            n_paths,
            self.options.lower_bound,
            rng,
        ))
    }

    /// The whole state as bytes (JSON): options, history, fit and the refit counter.
    pub fn to_bytes(&self) -> Result<Vec<u8>, ForecastError> {
        let state = ForecasterState {
            format: STATE_FORMAT,
            options: self.options.clone(),
            history: self.history.clone(),
            fit: self.fit.clone(),
            pending: self.pending,
        };
        serde_json::to_vec(&state).map_err(|e| ForecastError::State(e.to_string()))
    }

    /// Restores a forecaster from [`Forecaster::to_bytes`]; it behaves bit-identically.
    pub fn from_bytes(bytes: &[u8]) -> Result<Forecaster, ForecastError> {
        let state: ForecasterState =
            serde_json::from_slice(bytes).map_err(|e| ForecastError::State(e.to_string()))?;
        if state.format != STATE_FORMAT {
            return Err(ForecastError::State(format!(
                "format {} (expected {STATE_FORMAT})",
                state.format
            )));
        }
        state.options.validate()?;
        let history = state.history.validated()?;
        let mut forecaster = Forecaster::unfitted(history, state.options);
        if state.fit.rows + state.pending != forecaster.history.len()
            || state.fit.params.beta.len() != feature_count(&state.fit.seasonalities)
            || state.fit.params.delta.len() != state.fit.changepoints_t.len()
        {
            return Err(ForecastError::State(
                "the fit does not match the history".into(),
            ));
        }
        forecaster.fit = state.fit;
        forecaster.pending = state.pending;
        Ok(forecaster)
    }
}

fn check_horizon(horizon: usize) -> Result<(), ForecastError> {
    if horizon == 0 {
        return Err(ForecastError::InvalidOption(
            "the horizon must be ≥ 1 step".into(),
        ));
    }
    Ok(())
}

/// The seasonalities Prophet's rules give for this history.
fn seasonalities_for(history: &History, options: &ForecasterOptions) -> Vec<Seasonality> {
    let times = history.times_s();
    choose_seasonalities(
        times[times.len() - 1] - times[0],
        history.step_s(),
        options.seasonalities,
        options.seasonality_prior_scale,
    )
}

/// A previous fit's parameters in new scales: slopes scale with the time span, everything
/// with 1/y_scale; δ is padded with zeros or cut if the number of changepoints changed.
fn rescaled(params: &Params, old: &Scales, new: &Scales, n_delta: usize) -> Params {
    let value = old.y_scale / new.y_scale;
    let slope = value * new.t_scale_s / old.t_scale_s;
    let mut delta: Vec<f64> = params.delta.iter().map(|d| d * slope).collect();
    delta.resize(n_delta, 0.0);
    Params {
        k: params.k * slope,
        m: params.m * value,
        delta,
        beta: params.beta.iter().map(|b| b * value).collect(),
        sigma_obs: params.sigma_obs * value,
    }
}

/// `Σ_i (ỹ_i − μ_i)²` computed from the rows (the trend by one pass over the sorted rows).
fn residual_sum_of_squares(
    times_s: &[f64],
    values: &[f64],
    features: &[f64],
    width: usize,
    changepoints_t: &[f64],
    scales: &Scales,
    params: &Params,
) -> f64 {
    let (mut rate, mut offset, mut next) = (params.k, params.m, 0);
    let inv_y = 1.0 / scales.y_scale;
    let mut ssr = 0.0;
    for (i, (&time, &y)) in times_s.iter().zip(values).enumerate() {
        let t = scales.scaled_time(time);
        while next < changepoints_t.len() && t >= changepoints_t[next] {
            rate += params.delta[next];
            offset -= params.delta[next] * changepoints_t[next];
            next += 1;
        }
        let x = &features[i * width..(i + 1) * width];
        let seasonal: f64 = x.iter().zip(&params.beta).map(|(x, b)| x * b).sum();
        let residual = y * inv_y - (rate * t + offset + seasonal);
        ssr += residual * residual;
    }
    ssr
}
