//! The Prophet-equivalent inflow forecaster and scenario generator (the paper's §3.2).
//!
//! A Rust re-implementation of Prophet's default model (`../shared/docs/prophet-model.md`):
//! linear trend with 25 changepoints in the first 80 % of the rows, automatic Fourier
//! seasonalities on absolute epoch days, absmax scaling, Prophet's priors; the **exact** MAP
//! (Prophet's L-BFGS stops short of it); and Prophet's vectorized predictive sampler.
//!
//! - [`history`], [`csv`]: the observed series (NaN rows skipped, strict time order) and its
//!   CSV reader; daily → hourly holding.
//! - [`scaling`], [`changepoints`], [`features`]: the model set-up, as Prophet's.
//! - [`gram`]: normal equations from sufficient statistics (cheap refits).
//! - [`fit`]: the objective and its exact maximiser.
//! - [`model`]: a fitted model and its curves; [`sample`]: predictive paths.
//! - [`forecaster`]: the expanding-window [`Forecaster`] used by the ScenarioMPC FMU.
//! - [`horizon`]: the multi-resolution [`Horizon`] (H control steps, then D daily steps).
//! - [`climatology`]: the daily cyclostationary mean (the deterministic benchmark).
//! - [`daily`]: the `prophet-daily-ar` model (daily log means, AR errors, held hourly);
//!   [`scenario_model`]: both scenario models behind one type ([`InflowModel`]).
//! - [`cli`]: `lario forecast`.

pub mod changepoints;
pub mod cli;
pub mod climatology;
pub mod csv;
pub mod daily;
pub mod error;
pub mod features;
pub mod fit;
pub mod forecaster;
pub mod gram;
pub mod history;
pub mod horizon;
pub mod model;
pub mod sample;
pub mod scaling;
pub mod scenario_model;

pub use climatology::Climatology;
pub use csv::read_history_csv;
pub use daily::{DailyArForecaster, DailyArOptions, PartialDayUse, SeasonalModel, SeasonalOptions};
pub use error::ForecastError;
pub use features::{Seasonality, SeasonalityChoice};
pub use fit::Params;
pub use forecaster::{Forecast, Forecaster, ForecasterOptions};
pub use history::History;
pub use horizon::Horizon;
pub use model::Fit;
pub use sample::Scenarios;
pub use scaling::Scales;
pub use scenario_model::{InflowModel, InflowModelSettings, ScenarioModel};
