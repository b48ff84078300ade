//! The `prophet-daily-ar` scenario model: Prophet's model fitted at the record's own daily
//! resolution on the log inflow, with AR(p) errors, disaggregated to the control step.
//!
//! For day d (a calendar day, its mean inflow `q_d`):
//!
//! * `ln q_d = μ_d + r_d`, where `μ_d` is the exact-MAP Prophet fit ([`Forecaster`], trend
//!   with changepoints plus Prophet's automatic seasonalities: weekly on a daily series, whose
//!   Saturday and Sunday dips are the upstream hydropower's weekly cycle) on the daily log
//!   means;
//! * `r_d = Σ_i φ_i r_{d−i} + e_d`, the residuals' own serial correlation ([`ArErrors`]: Yule–
//!   Walker on the residuals of the fit, innovations resampled from the fit's own);
//! * positivity without clipping: every path is `exp(μ_d + r_d) > 0`, and the nominal
//!   forecast is the predictive **mean** `E[q_d] = exp(μ_d + a_d) · Π_j E[exp(ψ_j e)]`
//!   (a_d the AR's conditional mean, ψ_j its MA(∞) weights, the expectation over the
//!   innovation pool: Duan's smearing, exact for the bootstrap), not the median `exp(μ_d + a_d)`;
//! * disaggregation: each hour holds its day's mean, as the daily record and the Reservoir's
//!   inflow table are held.
//!
//! Observations at the control step fill the current day ([`PartialDay`]); once its hours
//! cover it, the day's mean joins the daily history and the model refits (the log fit warm-
//! started, then the error model). A day being filled is known from the hours it has so far
//! (`partial_day = use`: under the hold model they are its mean), or simulated as if none
//! of its hours were observed (`partial_day = ignore`: what an hourly system that cannot
//! assume the hold would do). Days without any observation before the newest one take the
//! AR's conditional mean. Prophet's simulated trend changes are left out: over the one to
//! three days of the hourly part they are far below the daily innovations.
//!
//! The days after the ones the hourly part of a horizon touches (its daily steps, the
//! horizon of weeks) come from the [`SeasonalModel`], conditioned on the observed days and on
//! each path's own days before them ([`super::paths`]).

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::aggregate::{daily_means, day_start_s, PartialDay};
use super::ar::ArErrors;
use super::seasonal::SeasonalModel;
use crate::forecast::{ForecastError, Forecaster, ForecasterOptions, History, SeasonalityChoice};
use crate::time::SECONDS_PER_DAY;

/// Inflows below this are taken as this before the logarithm [m³/s]: the record has none
/// (its minimum is 3.2 m³/s), but a plant can report 0.
pub const LOG_FLOOR_M3S: f64 = 0.01;

/// Settings of the daily model. The defaults were chosen on the record's training years
/// (docs/scenarios.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DailyArOptions {
    /// Order p of the AR error model.
    pub ar_order: usize,
    /// Residuals of the last N complete days fit the error model and form the innovation
    /// pool (0: the whole history).
    pub fit_window_days: usize,
    /// The AR reverts to the mean residual of the last N days instead of 0 (0: off).
    pub level_window_days: usize,
    /// The innovation pool is scaled by this factor (1: the fit's own innovations).
    pub innovation_scale: f64,
    /// Smoothed bootstrap: each drawn innovation gets Gaussian noise of this many pool
    /// standard deviations, the sum shrunk by `1/sqrt(1 + h²)` to keep the pool's variance
    /// (Silverman 1986, §6.4.1). 0 (the default): the plain bootstrap, whose tails stop at the
    /// pool's extreme draws.
    pub innovation_smoothing: f64,
    /// What a day whose first hours are observed is: `use` (its mean so far, the default) or
    /// `ignore` (simulated as if no hour of it were observed).
    pub partial_day: PartialDayUse,
    /// The Prophet fit of the daily log means.
    pub log_fit: ForecasterOptions,
}

/// How the daily model uses a day whose first hours are observed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PartialDayUse {
    /// The rest of the day holds the mean of its hours so far (the record is daily and held
    /// hourly, so this is what its remaining hours will be).
    #[default]
    Use,
    /// The day is simulated as if none of its hours were observed.
    Ignore,
}

impl PartialDayUse {
    /// Both choices.
    pub const ALL: [PartialDayUse; 2] = [PartialDayUse::Use, PartialDayUse::Ignore];

    /// The setting's name: `use` or `ignore`.
    pub const fn name(self) -> &'static str {
        match self {
            PartialDayUse::Use => "use",
            PartialDayUse::Ignore => "ignore",
        }
    }

    /// The choice of a name; the error lists the names.
    pub fn from_name(name: &str) -> Result<PartialDayUse, ForecastError> {
        PartialDayUse::ALL
            .into_iter()
            .find(|c| c.name() == name.trim())
            .ok_or_else(|| {
                ForecastError::InvalidOption(format!(
                    "partial_day: {name:?} is neither use nor ignore"
                ))
            })
    }
}

/// AR order of the default model (chosen on the training years, docs/scenarios.md).
pub const DEFAULT_AR_ORDER: usize = 2;
/// Error-model window of the default model, days (0: the whole history).
pub const DEFAULT_FIT_WINDOW_DAYS: usize = 0;
/// Local-level window of the default model, days (0: off).
pub const DEFAULT_LEVEL_WINDOW_DAYS: usize = 14;
/// Innovation scale of the default model.
pub const DEFAULT_INNOVATION_SCALE: f64 = 1.05;

impl Default for DailyArOptions {
    fn default() -> Self {
        DailyArOptions {
            ar_order: DEFAULT_AR_ORDER,
            fit_window_days: DEFAULT_FIT_WINDOW_DAYS,
            level_window_days: DEFAULT_LEVEL_WINDOW_DAYS,
            innovation_scale: DEFAULT_INNOVATION_SCALE,
            innovation_smoothing: 0.0,
            partial_day: PartialDayUse::Use,
            log_fit: log_fit_options(),
        }
    }
}

/// Prophet's defaults for the log fit, unclipped (a logarithm may be negative), refitted on
/// every new day, with Prophet's automatic seasonality rules (weekly on, daily off for daily
/// rows, yearly from two years of history).
pub fn log_fit_options() -> ForecasterOptions {
    ForecasterOptions {
        seasonalities: [SeasonalityChoice::Auto; 3],
        retrain_interval: 1,
        lower_bound: None,
        ..ForecasterOptions::default()
    }
}

impl DailyArOptions {
    pub(super) fn validate(&self) -> Result<(), ForecastError> {
        if !(self.innovation_scale > 0.0 && self.innovation_scale.is_finite()) {
            return Err(ForecastError::InvalidOption(format!(
                "the innovation scale must be > 0, got {}",
                self.innovation_scale
            )));
        }
        if !(self.innovation_smoothing >= 0.0 && self.innovation_smoothing.is_finite()) {
            return Err(ForecastError::InvalidOption(format!(
                "the innovation smoothing must be >= 0, got {}",
                self.innovation_smoothing
            )));
        }
        if self.ar_order == 0 {
            return Err(ForecastError::InvalidOption(
                "the AR order must be >= 1".into(),
            ));
        }
        if self.fit_window_days != 0 && self.fit_window_days < self.ar_order + 2 {
            return Err(ForecastError::InvalidOption(format!(
                "the error-model window of {} days is too short for AR({}) (0 or >= {})",
                self.fit_window_days,
                self.ar_order,
                self.ar_order + 2
            )));
        }
        Ok(())
    }
}

/// `ln q`, with q floored at [`LOG_FLOOR_M3S`].
pub fn log_inflow(q: f64) -> f64 {
    q.max(LOG_FLOOR_M3S).ln()
}

/// The daily model on an expanding history (see the module documentation).
#[derive(Debug, Clone)]
pub struct DailyArForecaster {
    pub(super) options: DailyArOptions,
    pub(super) log_fit: Forecaster,
    pub(super) partial: Option<PartialDay>,
    pub(super) errors: ArErrors,
    /// The newest p residuals of the complete days less `level`, oldest first.
    pub(super) recent: Vec<f64>,
    /// The level c the residuals revert to (0 unless `level_window_days`).
    pub(super) level: f64,
    /// The model of the daily steps (shared: it does not change with the history).
    pub(super) seasonal: Option<Arc<SeasonalModel>>,
}

/// The serialized form.
#[derive(Serialize, Deserialize)]
struct DailyArState {
    format: u32,
    options: DailyArOptions,
    log_fit: Vec<u8>,
    partial: Option<PartialDay>,
    errors: ArErrors,
    recent: Vec<f64>,
    level: f64,
    seasonal: Option<SeasonalModel>,
}

/// Version of [`DailyArState`].
const STATE_FORMAT: u32 = 2;

impl DailyArForecaster {
    /// Fits the model on `history` (daily or finer rows; see [`daily_means`]).
    pub fn new(history: History, options: DailyArOptions) -> Result<Self, ForecastError> {
        options.validate()?;
        let (days, partial) = daily_means(&history);
        let needed = options.ar_order + 2;
        if days.len() < needed {
            return Err(ForecastError::InvalidHistory(format!(
                "{} complete days; the daily model needs at least {needed}",
                days.len()
            )));
        }
        let log_history = History::new(
            days.iter().map(|d| d.0).collect(),
            days.iter().map(|d| log_inflow(d.1)).collect(),
        )?;
        let log_fit = Forecaster::new(log_history, options.log_fit.clone())?;
        let mut model = DailyArForecaster {
            options,
            log_fit,
            partial,
            errors: ArErrors {
                phi: vec![],
                innovations: vec![],
                innovation_sd: 0.0,
            },
            recent: vec![],
            level: 0.0,
            seasonal: None,
        };
        model.refit_errors()?;
        Ok(model)
    }

    /// The model with `seasonal` for the daily steps of its horizons.
    pub fn with_seasonal(mut self, seasonal: Arc<SeasonalModel>) -> Self {
        self.seasonal = Some(seasonal);
        self
    }

    /// The model of the daily steps, if any.
    pub fn seasonal(&self) -> Option<&SeasonalModel> {
        self.seasonal.as_deref()
    }

    /// The options.
    pub fn options(&self) -> &DailyArOptions {
        &self.options
    }

    /// The Prophet fit of the daily log means (its history holds `ln q_d`).
    pub fn log_fit(&self) -> &Forecaster {
        &self.log_fit
    }

    /// The fitted error model.
    pub fn errors(&self) -> &ArErrors {
        &self.errors
    }

    /// The day being filled, if any.
    pub fn partial_day(&self) -> Option<&PartialDay> {
        self.partial.as_ref()
    }

    /// Complete days in the history.
    pub fn days(&self) -> usize {
        self.log_fit.history().len()
    }

    /// The end of the observed time [epoch s]: of the day being filled, else of the last
    /// complete day.
    pub fn covered_until_s(&self) -> f64 {
        match &self.partial {
            Some(day) => day.end_s,
            None => self.log_fit.history().last_time_s() + SECONDS_PER_DAY,
        }
    }

    /// Adds the mean inflow over `[start_s, start_s + duration_s)`; returns whether a day was
    /// completed (and the model refitted). A NaN value is skipped. The observation must start
    /// at or after [`covered_until_s`](Self::covered_until_s).
    pub fn observe(
        &mut self,
        start_s: f64,
        duration_s: f64,
        value: f64,
    ) -> Result<bool, ForecastError> {
        if !(duration_s > 0.0 && duration_s.is_finite()) {
            return Err(ForecastError::InvalidOption(format!(
                "an observation must last > 0 s, got {duration_s}"
            )));
        }
        if value.is_infinite() || !start_s.is_finite() {
            return Err(ForecastError::InvalidHistory(format!(
                "observation {value} at {start_s} s is not finite"
            )));
        }
        if value.is_nan() {
            return Ok(false);
        }
        let covered = self.covered_until_s();
        if start_s < covered - 1e-6 {
            return Err(ForecastError::InvalidHistory(format!(
                "an observation at {} starts before the observed time ends ({})",
                crate::forecast::history::format_epoch_s(start_s),
                crate::forecast::history::format_epoch_s(covered)
            )));
        }
        let day = day_start_s(start_s);
        let mut completed = false;
        match self.partial.as_mut() {
            Some(partial) if partial.day_start_s == day => partial.add(start_s, duration_s, value),
            _ => {
                if let Some(previous) = self.partial.take() {
                    self.close_day(previous)?;
                    completed = true;
                }
                self.partial = Some(PartialDay::first(start_s, duration_s, value));
            }
        }
        if self.partial.is_some_and(|p| p.is_complete()) {
            if let Some(day) = self.partial.take() {
                self.close_day(day)?;
            }
            completed = true;
        }
        Ok(completed)
    }

    /// Appends a finished day's mean to the daily history and refits.
    fn close_day(&mut self, day: PartialDay) -> Result<(), ForecastError> {
        self.log_fit
            .append_epoch_s(day.day_start_s, log_inflow(day.mean()))?;
        self.refit_errors()
    }

    /// The residuals `ln q_d − μ_d` of the complete days in the error-model window.
    fn window_residuals(&self) -> Vec<f64> {
        let history = self.log_fit.history();
        let fit = self.log_fit.fit();
        let rows = history.len();
        let first = match self.options.fit_window_days {
            0 => 0,
            w => rows.saturating_sub(w),
        };
        history.times_s()[first..]
            .iter()
            .zip(&history.values()[first..])
            .map(|(&t, &y)| y - fit.yhat(t))
            .collect()
    }

    fn refit_errors(&mut self) -> Result<(), ForecastError> {
        let residuals = self.window_residuals();
        self.errors = ArErrors::fit(&residuals, self.options.ar_order)?;
        let scale = self.options.innovation_scale;
        self.errors.innovations.iter_mut().for_each(|e| *e *= scale);
        self.errors.innovation_sd *= scale;
        let n = residuals.len();
        self.level = match self.options.level_window_days {
            0 => 0.0,
            w => {
                let recent = &residuals[n.saturating_sub(w)..];
                recent.iter().sum::<f64>() / recent.len() as f64
            }
        };
        let p = self.options.ar_order;
        self.recent = residuals[n - p..].iter().map(|r| r - self.level).collect();
        Ok(())
    }

    /// The whole state as bytes (JSON; floats round-trip exactly).
    pub fn to_bytes(&self) -> Result<Vec<u8>, ForecastError> {
        let state = DailyArState {
            format: STATE_FORMAT,
            options: self.options.clone(),
            log_fit: self.log_fit.to_bytes()?,
            partial: self.partial,
            errors: self.errors.clone(),
            recent: self.recent.clone(),
            level: self.level,
            seasonal: self.seasonal.as_deref().cloned(),
        };
        serde_json::to_vec(&state).map_err(|e| ForecastError::State(e.to_string()))
    }

    /// Restores a model from [`to_bytes`](Self::to_bytes); it behaves bit-identically.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ForecastError> {
        let state: DailyArState =
            serde_json::from_slice(bytes).map_err(|e| ForecastError::State(e.to_string()))?;
        if state.format != STATE_FORMAT {
            return Err(ForecastError::State(format!(
                "daily model format {} (expected {STATE_FORMAT})",
                state.format
            )));
        }
        state.options.validate()?;
        if state.errors.phi.len() != state.options.ar_order
            || state.recent.len() != state.options.ar_order
            || state.errors.innovations.is_empty()
        {
            return Err(ForecastError::State(
                "the error model does not match the options".into(),
            ));
        }
        Ok(DailyArForecaster {
            options: state.options,
            log_fit: Forecaster::from_bytes(&state.log_fit)?,
            partial: state.partial,
            errors: state.errors,
            recent: state.recent,
            level: state.level,
            seasonal: state.seasonal.map(Arc::new),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    const H: f64 = 3600.0;
    const D: f64 = SECONDS_PER_DAY;
    /// 2000-01-01T00:00 [epoch s].
    const T2000: f64 = 946_684_800.0;

    /// A year of daily log-AR(1) inflow with a weekly dip on day 6 of each week.
    fn daily_history(days: usize, seed: u64) -> History {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut r = 0.0;
        let mut values = Vec::new();
        for d in 0..days {
            let e: f64 = StandardNormal.sample(&mut rng);
            r = 0.7 * r + 0.25 * e;
            let weekly = if d % 7 == 6 { -0.4 } else { 0.0 };
            values.push((4.5 + weekly + r).exp());
        }
        let start = T2000 - days as f64 * D;
        History::new((0..days).map(|d| start + d as f64 * D).collect(), values).unwrap()
    }

    fn model() -> DailyArForecaster {
        DailyArForecaster::new(daily_history(365, 3), DailyArOptions::default()).unwrap()
    }

    #[test]
    fn the_fit_finds_the_ar_coefficient_of_the_residuals() {
        let m = DailyArForecaster::new(
            daily_history(730, 9),
            DailyArOptions {
                ar_order: 1,
                ..DailyArOptions::default()
            },
        )
        .unwrap();
        // The Prophet trend absorbs part of the slow AR component: φ a little below 0.7.
        assert!(
            (0.45..0.8).contains(&m.errors().phi[0]),
            "{:?}",
            m.errors().phi
        );
        assert!((0.2..0.3).contains(&m.errors().innovation_sd));
        assert_eq!(m.days(), 730);
        assert_eq!(m.covered_until_s(), T2000);
    }

    #[test]
    fn paths_are_positive_and_their_mean_is_the_nominal_forecast() {
        let m = model();
        let horizon = 48;
        let paths = m.sample(T2000, H, horizon, 20_000, 1).unwrap();
        assert!(paths.iter().all(|&v| v > 0.0));
        let nominal = m.mean_forecast(T2000, H, horizon).unwrap();
        for j in [0, 23, 24, 47] {
            let column: Vec<f64> = paths.chunks(horizon).map(|p| p[j]).collect();
            let mean = column.iter().sum::<f64>() / column.len() as f64;
            let sd = (column.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / column.len() as f64)
                .sqrt();
            // Monte Carlo error of the mean of 20 000 paths: 5 standard errors.
            assert!(
                (mean - nominal[j]).abs() < 5.0 * sd / (column.len() as f64).sqrt(),
                "hour {j}: paths {mean}, nominal {}",
                nominal[j]
            );
        }
        // Hours hold their day's value.
        assert_eq!(nominal[0], nominal[23]);
        assert_ne!(nominal[23], nominal[24]);
        assert!(paths[..24].iter().all(|&v| v == paths[0]));
    }

    #[test]
    fn hours_fill_the_day_which_is_then_known() {
        let mut m = model();
        for h in 0..6 {
            assert!(!m.observe(T2000 + h as f64 * H, H, 80.0 + h as f64).unwrap());
        }
        assert_eq!(m.covered_until_s(), T2000 + 6.0 * H);
        let paths = m.sample(T2000 + 6.0 * H, H, 24, 50, 2).unwrap();
        // The rest of the day (18 h) is the day's mean so far in every path; the next day varies.
        for path in paths.chunks(24) {
            assert!(path[..18].iter().all(|&v| v == 82.5));
        }
        let next: Vec<f64> = paths.chunks(24).map(|p| p[18]).collect();
        assert!(next.iter().any(|&v| v != next[0]));
        let days = m.days();
        for h in 6..24 {
            let completed = m.observe(T2000 + h as f64 * H, H, 90.0).unwrap();
            assert_eq!(completed, h == 23);
        }
        assert_eq!(m.days(), days + 1);
        assert!(m.partial_day().is_none());
        let last = *m.log_fit().history().values().last().unwrap();
        let mean: f64 = (80.0 + 81.0 + 82.0 + 83.0 + 84.0 + 85.0 + 18.0 * 90.0) / 24.0;
        assert!((last - mean.ln()).abs() < 1e-12, "{last} vs {}", mean.ln());
        // Observations before the observed time are refused; NaN is skipped.
        assert!(m.observe(T2000 + 3.0 * H, H, 1.0).is_err());
        assert!(!m.observe(T2000 + D, H, f64::NAN).unwrap());
        assert_eq!(m.covered_until_s(), T2000 + D);
    }

    #[test]
    fn a_later_day_closes_a_day_with_a_gap() {
        let mut m = model();
        m.observe(T2000, H, 50.0).unwrap();
        // The next observation is two days later: day 1 closes with its one hour, day 2 has
        // nothing and is filled with the AR's conditional mean.
        assert!(m.observe(T2000 + 2.0 * D, H, 70.0).unwrap());
        assert_eq!(*m.log_fit().history().values().last().unwrap(), 50f64.ln());
        let nominal = m.mean_forecast(T2000 + 2.0 * D + H, H, 3).unwrap();
        assert_eq!(nominal, vec![70.0; 3]);
    }

    #[test]
    fn the_level_and_the_innovation_scale_act_as_documented() {
        let options = |level_window_days, innovation_scale| DailyArOptions {
            level_window_days,
            innovation_scale,
            ..DailyArOptions::default()
        };
        let plain = DailyArForecaster::new(daily_history(365, 3), options(0, 1.0)).unwrap();
        let wide = DailyArForecaster::new(daily_history(365, 3), options(0, 2.0)).unwrap();
        assert!((wide.errors().innovation_sd - 2.0 * plain.errors().innovation_sd).abs() < 1e-12);
        assert_eq!(wide.errors().phi, plain.errors().phi);
        // Far ahead the AR forgets the last residuals: the forecast's log reverts to μ_d + c,
        // c the mean residual of the last 14 days; without the level, to μ_d.
        let level = DailyArForecaster::new(daily_history(365, 3), options(14, 1.0)).unwrap();
        let residuals = plain.window_residuals();
        let c = residuals[residuals.len() - 14..].iter().sum::<f64>() / 14.0;
        assert!((level.level - c).abs() < 1e-12 && c.abs() > 1e-3, "{c}");
        let far = T2000 + 40.0 * D;
        let m_plain = plain.mean_forecast(far, H, 1).unwrap()[0];
        let m_level = level.mean_forecast(far, H, 1).unwrap()[0];
        assert!(
            ((m_level / m_plain).ln() - c).abs() < 1e-6,
            "{m_level} {m_plain} {c}"
        );
    }

    #[test]
    fn the_same_seed_gives_the_same_paths() {
        let m = model();
        let a = m.sample(T2000, H, 24, 10, 7).unwrap();
        assert_eq!(a, m.sample(T2000, H, 24, 10, 7).unwrap());
        assert_ne!(a, m.sample(T2000, H, 24, 10, 8).unwrap());
    }

    #[test]
    fn the_state_round_trips_bit_identically() {
        let mut m = model();
        for h in 0..30 {
            m.observe(T2000 + h as f64 * H, H, 60.0 + (h % 5) as f64)
                .unwrap();
        }
        let restored = DailyArForecaster::from_bytes(&m.to_bytes().unwrap()).unwrap();
        let start = T2000 + 30.0 * H;
        assert_eq!(
            m.sample(start, H, 48, 20, 4).unwrap(),
            restored.sample(start, H, 48, 20, 4).unwrap()
        );
        let (mut a, mut b) = (m.clone(), restored);
        for h in 30..60 {
            a.observe(T2000 + h as f64 * H, H, 70.0).unwrap();
            b.observe(T2000 + h as f64 * H, H, 70.0).unwrap();
        }
        let start = T2000 + 60.0 * H;
        assert_eq!(
            a.mean_forecast(start, H, 24).unwrap(),
            b.mean_forecast(start, H, 24).unwrap()
        );
        assert!(DailyArForecaster::from_bytes(b"{}").is_err());
    }

    #[test]
    fn bad_input_is_refused() {
        let history = daily_history(3, 1);
        assert!(DailyArForecaster::new(history, DailyArOptions::default())
            .unwrap_err()
            .to_string()
            .contains("at least 4"));
        let bad = DailyArOptions {
            ar_order: 0,
            ..DailyArOptions::default()
        };
        assert!(DailyArForecaster::new(daily_history(30, 1), bad).is_err());
        let m = model();
        assert!(m.sample(T2000 - D, H, 24, 10, 1).is_err());
        assert!(m.sample(T2000, H, 0, 10, 1).is_err());
        assert!(m.sample(T2000, H, 24, 0, 1).is_err());
        let mut m = model();
        assert!(m.observe(T2000, 0.0, 1.0).is_err());
        assert!(m.observe(T2000, H, f64::INFINITY).is_err());
        // Zero inflow is floored before the logarithm, not an error.
        for h in 0..24 {
            m.observe(T2000 + h as f64 * H, H, 0.0).unwrap();
        }
        assert_eq!(
            *m.log_fit().history().values().last().unwrap(),
            LOG_FLOOR_M3S.ln()
        );
    }
}
