//! The scenario models, behind one type: what the controller samples, what `lario forecast
//! --model` fits, and what `lario verify` scores.
//!
//! - `prophet-hourly` ([`Forecaster`]): the paper's literal setting, Prophet's default model
//!   on the hourly series (the daily record held for each hour), paths clipped at 0;
//! - `prophet-daily-ar` ([`DailyArForecaster`]): Prophet's model on the daily log means with
//!   AR errors, disaggregated to hours ([`super::daily`]).
//!
//! Both take the plant's measurements at the control step ([`InflowModel::observe`]) and give
//! the nominal forecast and K paths over a horizon that starts at any time after their
//! history ([`InflowModel::nominal`], [`InflowModel::scenarios`]).
//!
//! A multi-resolution horizon ([`Horizon`]: H control steps, then D daily steps) is asked
//! for with [`InflowModel::nominal_over`] and [`InflowModel::scenarios_over`]; each path is
//! then its H values, then its D daily means. `prophet-daily-ar` continues its paths with its
//! seasonal model ([`InflowModelSettings::seasonal`]); `prophet-hourly` stays at the paper's
//! horizon (D = 0): it has no model of the weeks ahead (one year of hourly history gives
//! Prophet no yearly seasonality).

use std::sync::Arc;

use rand::rngs::StdRng;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::daily::{DailyArForecaster, DailyArOptions, SeasonalModel};
use super::{ForecastError, Forecaster, ForecasterOptions, History, Horizon};

/// Which scenario model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScenarioModel {
    /// Prophet's default model on the hourly series (the paper's setting).
    ProphetHourly,
    /// Prophet's model on the daily log means with AR(p) errors, held hourly.
    ProphetDailyAr,
}

impl ScenarioModel {
    /// Every model.
    pub const ALL: [ScenarioModel; 2] =
        [ScenarioModel::ProphetDailyAr, ScenarioModel::ProphetHourly];

    /// The model's name, as the FMU parameter `scenario_model` and `--model` take it.
    pub const fn name(self) -> &'static str {
        match self {
            ScenarioModel::ProphetHourly => "prophet-hourly",
            ScenarioModel::ProphetDailyAr => "prophet-daily-ar",
        }
    }

    /// The model of a name; the error lists the names.
    pub fn from_name(name: &str) -> Result<ScenarioModel, ForecastError> {
        ScenarioModel::ALL
            .into_iter()
            .find(|m| m.name() == name.trim())
            .ok_or_else(|| {
                ForecastError::InvalidOption(format!(
                    "unknown scenario model {name:?} (available: {})",
                    ScenarioModel::names()
                ))
            })
    }

    /// The names, comma-separated.
    pub fn names() -> String {
        ScenarioModel::ALL.map(ScenarioModel::name).join(", ")
    }
}

impl std::fmt::Display for ScenarioModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How a model is built.
#[derive(Debug, Clone, PartialEq)]
pub struct InflowModelSettings {
    /// The model.
    pub model: ScenarioModel,
    /// Options of `prophet-hourly` (refit interval, clipping).
    pub hourly: ForecasterOptions,
    /// Options of `prophet-daily-ar`.
    pub daily: DailyArOptions,
    /// The seasonal model of `prophet-daily-ar`'s daily steps (fitted on the record's
    /// training years, [`SeasonalModel::fit`]); `None`: no daily steps.
    pub seasonal: Option<Arc<SeasonalModel>>,
}

impl InflowModelSettings {
    /// `model` with its default options.
    pub fn of(model: ScenarioModel) -> Self {
        InflowModelSettings {
            model,
            hourly: ForecasterOptions::default(),
            daily: DailyArOptions::default(),
            seasonal: None,
        }
    }
}

/// A fitted scenario model.
#[derive(Debug, Clone)]
pub enum InflowModel {
    /// `prophet-hourly`.
    ProphetHourly(Forecaster),
    /// `prophet-daily-ar`.
    ProphetDailyAr(DailyArForecaster),
}

/// The serialized form: the model and its own state bytes.
#[derive(Serialize, Deserialize)]
struct InflowModelState {
    model: ScenarioModel,
    state: Vec<u8>,
}

impl InflowModel {
    /// Fits the model on `history`. `prophet-hourly` holds a history coarser than the control
    /// step `step_s` for each hour (the paper's hourly loop on the daily record);
    /// `prophet-daily-ar` takes daily means of any history.
    pub fn fit(
        settings: &InflowModelSettings,
        history: History,
        step_s: f64,
    ) -> Result<InflowModel, ForecastError> {
        match settings.model {
            ScenarioModel::ProphetHourly => {
                let history = if history.step_s() > step_s {
                    history.held_hourly()?
                } else {
                    history
                };
                Ok(InflowModel::ProphetHourly(Forecaster::new(
                    history,
                    settings.hourly.clone(),
                )?))
            }
            ScenarioModel::ProphetDailyAr => {
                let model = DailyArForecaster::new(history, settings.daily.clone())?;
                Ok(InflowModel::ProphetDailyAr(match &settings.seasonal {
                    Some(seasonal) => model.with_seasonal(Arc::clone(seasonal)),
                    None => model,
                }))
            }
        }
    }

    /// Which model this is.
    pub fn model(&self) -> ScenarioModel {
        match self {
            InflowModel::ProphetHourly(_) => ScenarioModel::ProphetHourly,
            InflowModel::ProphetDailyAr(_) => ScenarioModel::ProphetDailyAr,
        }
    }

    /// Rows fitted, in the model's own unit.
    pub fn rows(&self) -> usize {
        match self {
            InflowModel::ProphetHourly(f) => f.history().len(),
            InflowModel::ProphetDailyAr(m) => m.days(),
        }
    }

    /// "8760 hourly points" or "365 daily means", for logs.
    pub fn rows_description(&self) -> String {
        match self {
            InflowModel::ProphetHourly(f) => format!("{} hourly points", f.history().len()),
            InflowModel::ProphetDailyAr(m) => format!("{} daily means", m.days()),
        }
    }

    /// The end of the observed time [epoch s].
    pub fn covered_until_s(&self) -> f64 {
        match self {
            InflowModel::ProphetHourly(f) => f.history().last_time_s() + f.step_s(),
            InflowModel::ProphetDailyAr(m) => m.covered_until_s(),
        }
    }

    /// Adds the mean inflow over `[start_s, start_s + step_s)` unless the history already
    /// covers that time (a repeated step); returns whether it was added. A NaN value is
    /// skipped by both models.
    pub fn observe(
        &mut self,
        start_s: f64,
        step_s: f64,
        value: f64,
    ) -> Result<bool, ForecastError> {
        match self {
            InflowModel::ProphetHourly(f) => {
                if start_s > f.history().last_time_s() {
                    f.append_epoch_s(start_s, value)?;
                    Ok(!value.is_nan())
                } else {
                    Ok(false)
                }
            }
            InflowModel::ProphetDailyAr(m) => {
                if start_s < m.covered_until_s() - 1e-6 {
                    Ok(false)
                } else {
                    m.observe(start_s, step_s, value)?;
                    Ok(!value.is_nan())
                }
            }
        }
    }

    /// The steps of the hourly forecaster from its newest observation to `start_s` (0 when the
    /// history is current).
    fn skipped_steps(forecaster: &Forecaster, start_s: f64) -> usize {
        let next = forecaster.history().last_time_s() + forecaster.step_s();
        ((start_s - next) / forecaster.step_s()).round().max(0.0) as usize
    }

    /// The nominal forecast of `horizon` steps of `step_s` from `start_s` [m³/s]:
    /// `prophet-hourly`'s MAP curve (clipped as configured; at the history's own step),
    /// `prophet-daily-ar`'s predictive mean.
    pub fn nominal(
        &self,
        start_s: f64,
        step_s: f64,
        horizon: usize,
    ) -> Result<Vec<f64>, ForecastError> {
        match self {
            InflowModel::ProphetHourly(f) => {
                let skip = Self::skipped_steps(f, start_s);
                Ok(f.forecast(skip + horizon)?.yhat[skip..].to_vec())
            }
            InflowModel::ProphetDailyAr(m) => m.mean_forecast(start_s, step_s, horizon),
        }
    }

    /// `n_paths` paths of `horizon` steps of `step_s` from `start_s`, path after path
    /// (`n_paths × horizon` values) [m³/s], reproducible from `seed`.
    pub fn scenarios(
        &self,
        start_s: f64,
        step_s: f64,
        horizon: usize,
        n_paths: usize,
        seed: u64,
    ) -> Result<Vec<f64>, ForecastError> {
        match self {
            InflowModel::ProphetHourly(f) => {
                let skip = Self::skipped_steps(f, start_s);
                let sampled = f.sample(skip + horizon, n_paths, seed)?;
                // The sampler's matrix is column-major with one column per path: its buffer is
                // already path after path when no step is skipped.
                Ok(if skip == 0 {
                    sampled.yhat.data.into()
                } else {
                    sampled
                        .yhat
                        .column_iter()
                        .flat_map(|path| path.iter().skip(skip).copied().collect::<Vec<_>>())
                        .collect()
                })
            }
            InflowModel::ProphetDailyAr(m) => m.sample(start_s, step_s, horizon, n_paths, seed),
        }
    }

    /// Refuses daily steps for `prophet-hourly`.
    fn check_horizon(&self, horizon: &Horizon) -> Result<(), ForecastError> {
        horizon.validate()?;
        if horizon.days > 0 && matches!(self, InflowModel::ProphetHourly(_)) {
            return Err(ForecastError::InvalidOption(
                "prophet-hourly stays at the paper's horizon: it has no daily steps (use \
                 prophet-daily-ar for a horizon of days)"
                    .into(),
            ));
        }
        Ok(())
    }

    /// The nominal forecast over a multi-resolution horizon from `start_s`: its H values, then
    /// its D daily means [m³/s]. With D = 0 it is [`nominal`](Self::nominal).
    pub fn nominal_over(&self, start_s: f64, horizon: &Horizon) -> Result<Vec<f64>, ForecastError> {
        self.check_horizon(horizon)?;
        match self {
            InflowModel::ProphetHourly(_) => self.nominal(start_s, horizon.step_s, horizon.steps),
            InflowModel::ProphetDailyAr(m) => m.mean_over(start_s, horizon),
        }
    }

    /// `n_paths` paths over a multi-resolution horizon from `start_s`, path after path
    /// (`n_paths × (H + D)` values: each path's H values, then its D daily means) [m³/s],
    /// reproducible from `seed`. With D = 0 it is [`scenarios`](Self::scenarios), bit for bit;
    /// with D > 0 the first H values of each path are still those.
    pub fn scenarios_over(
        &self,
        start_s: f64,
        horizon: &Horizon,
        n_paths: usize,
        seed: u64,
    ) -> Result<Vec<f64>, ForecastError> {
        self.check_horizon(horizon)?;
        match self {
            InflowModel::ProphetHourly(_) => {
                self.scenarios(start_s, horizon.step_s, horizon.steps, n_paths, seed)
            }
            InflowModel::ProphetDailyAr(m) => {
                m.sample_over(start_s, horizon, n_paths, &mut StdRng::seed_from_u64(seed))
            }
        }
    }

    /// The whole state as bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, ForecastError> {
        let state = InflowModelState {
            model: self.model(),
            state: match self {
                InflowModel::ProphetHourly(f) => f.to_bytes()?,
                InflowModel::ProphetDailyAr(m) => m.to_bytes()?,
            },
        };
        serde_json::to_vec(&state).map_err(|e| ForecastError::State(e.to_string()))
    }

    /// Restores a model from [`to_bytes`](Self::to_bytes); it behaves bit-identically.
    pub fn from_bytes(bytes: &[u8]) -> Result<InflowModel, ForecastError> {
        let state: InflowModelState =
            serde_json::from_slice(bytes).map_err(|e| ForecastError::State(e.to_string()))?;
        Ok(match state.model {
            ScenarioModel::ProphetHourly => {
                InflowModel::ProphetHourly(Forecaster::from_bytes(&state.state)?)
            }
            ScenarioModel::ProphetDailyAr => {
                InflowModel::ProphetDailyAr(DailyArForecaster::from_bytes(&state.state)?)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::SECONDS_PER_DAY;

    const H: f64 = 3600.0;
    const D: f64 = SECONDS_PER_DAY;
    const T2000: f64 = 946_684_800.0;

    fn daily_history() -> History {
        let days = 120;
        let start = T2000 - days as f64 * D;
        History::new(
            (0..days).map(|d| start + d as f64 * D).collect(),
            (0..days)
                .map(|d| 60.0 + 20.0 * ((d as f64) * 0.9).sin() + (d % 7) as f64)
                .collect(),
        )
        .unwrap()
    }

    #[test]
    fn names_round_trip_and_unknown_names_are_listed() {
        for model in ScenarioModel::ALL {
            assert_eq!(ScenarioModel::from_name(model.name()).unwrap(), model);
        }
        let err = ScenarioModel::from_name("arima").unwrap_err().to_string();
        assert!(
            err.contains("prophet-daily-ar") && err.contains("prophet-hourly"),
            "{err}"
        );
    }

    #[test]
    fn both_models_give_positive_paths_from_the_same_history() {
        for model in ScenarioModel::ALL {
            let m = InflowModel::fit(&InflowModelSettings::of(model), daily_history(), H).unwrap();
            assert_eq!(m.model(), model);
            assert_eq!(m.covered_until_s(), T2000, "{model}");
            let paths = m.scenarios(T2000, H, 24, 30, 1).unwrap();
            assert_eq!(paths.len(), 30 * 24);
            assert!(paths.iter().all(|&v| v >= 0.0), "{model}");
            assert_eq!(m.nominal(T2000, H, 24).unwrap().len(), 24);
            let restored = InflowModel::from_bytes(&m.to_bytes().unwrap()).unwrap();
            assert_eq!(
                restored.scenarios(T2000, H, 24, 30, 1).unwrap(),
                paths,
                "{model}"
            );
        }
    }

    #[test]
    fn an_observation_already_covered_is_skipped() {
        for model in ScenarioModel::ALL {
            let mut m =
                InflowModel::fit(&InflowModelSettings::of(model), daily_history(), H).unwrap();
            // The last day of the history already covers 23:00–24:00 of 31 December.
            assert!(!m.observe(T2000 - H, H, 99.0).unwrap(), "{model}");
            assert!(m.observe(T2000, H, 99.0).unwrap(), "{model}");
            assert!(!m.observe(T2000, H, 99.0).unwrap(), "{model}");
            assert!(!m.observe(T2000 + H, H, f64::NAN).unwrap(), "{model}");
            assert_eq!(m.covered_until_s(), T2000 + H, "{model}");
        }
    }
}
