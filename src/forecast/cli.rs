//! `lario forecast`: fit a history CSV, forecast and sample (docs/forecast.md).
//! `src/main.rs` parses the command line and writes the JSON.

use std::path::PathBuf;
use std::time::Instant;

use clap::builder::RangedU64ValueParser;
use serde::Serialize;

use super::csv::read_history_csv;
use super::error::ForecastError;
use super::features::feature_names;
use super::forecaster::{Forecaster, ForecasterOptions};
use super::history::format_epoch_s;
use crate::constants::{HORIZON_STEPS, PROPHET_UNCERTAINTY_SAMPLES};

/// The arguments of `lario forecast`. The defaults come from `crate::constants`.
#[derive(Debug, Clone, clap::Args)]
pub struct ForecastArgs {
    /// History CSV: header row, then `timestamp,value` rows (ISO-8601; Prophet's `ds,y`).
    #[arg(long)]
    pub history: PathBuf,
    /// Forecast steps H, at the history's own step (the paper's horizon).
    #[arg(long, default_value_t = HORIZON_STEPS)]
    pub horizon: usize,
    /// Simulated paths (scenarios) K (Prophet's `uncertainty_samples`).
    // `--samples`, the option's former name, is kept as a hidden alias for old scripts.
    #[arg(long, alias = "samples", default_value_t = PROPHET_UNCERTAINTY_SAMPLES)]
    pub scenarios: usize,
    /// Seed of the path simulation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output JSON file (standard output if absent).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not clip the forecast and the paths at 0 (clipping is on by default: inflow).
    #[arg(long)]
    pub no_clip: bool,
    /// Hold each row's value for every hour until the next row (a daily history becomes
    /// hourly, the forecast then runs hourly).
    #[arg(long)]
    pub hold_hourly: bool,
    /// Fit this many times and also report every fit time (`fit_times_s`); for timing.
    #[arg(long, default_value_t = 1, value_parser = RangedU64ValueParser::<usize>::new().range(1..))]
    pub repeat: usize,
}

/// True when `error` is bad input (exit status 2): a malformed or unusable history CSV or an
/// option out of its domain. An I/O failure, or a fit that failed, is exit status 1.
pub fn is_bad_input(error: &ForecastError) -> bool {
    matches!(
        error,
        ForecastError::CsvLine { .. }
            | ForecastError::CsvFile { .. }
            | ForecastError::InvalidHistory(_)
            | ForecastError::InvalidOption(_)
    )
}

/// The JSON written by `lario forecast`.
#[derive(Debug, Serialize)]
pub struct ForecastOutput {
    params: OutputParams,
    y_scale: f64,
    log_posterior: f64,
    changepoints_t: Vec<f64>,
    ds: Vec<String>,
    yhat: Vec<f64>,
    p10: Vec<f64>,
    p50: Vec<f64>,
    p90: Vec<f64>,
    samples: Vec<Vec<f64>>,
    fit_time_s: f64,
    fit_times_s: Vec<f64>,
    n_rows: usize,
    start: String,
    t_scale_days: f64,
    step_s: f64,
    feature_names: Vec<String>,
    lower_bound: Option<f64>,
    seed: u64,
    solver_outer_iterations: usize,
    solver_active_set_iterations: usize,
}

#[derive(Debug, Serialize)]
struct OutputParams {
    k: f64,
    m: f64,
    delta: Vec<f64>,
    beta: Vec<f64>,
    sigma_obs: f64,
}

/// Fits the history (`--repeat` times), forecasts and samples; returns the JSON document.
pub fn run(args: &ForecastArgs) -> Result<ForecastOutput, ForecastError> {
    let mut history = read_history_csv(&args.history)?;
    if args.hold_hourly {
        history = history.held_hourly()?;
    }
    let options = ForecasterOptions {
        lower_bound: if args.no_clip { None } else { Some(0.0) },
        ..Default::default()
    };
    let mut fit_times_s = Vec::with_capacity(args.repeat);
    let mut forecaster = None;
    for _ in 0..args.repeat.max(1) {
        let clock = Instant::now();
        let fitted = Forecaster::new(history.clone(), options.clone())?;
        fit_times_s.push(clock.elapsed().as_secs_f64());
        forecaster = Some(fitted);
    }
    let forecaster = forecaster.ok_or_else(|| ForecastError::InvalidOption("no fit".into()))?;
    let forecast = forecaster.forecast(args.horizon)?;
    let scenarios = forecaster.sample(args.horizon, args.scenarios, args.seed)?;
    let fit = forecaster.fit();
    Ok(ForecastOutput {
        params: OutputParams {
            k: fit.params.k,
            m: fit.params.m,
            delta: fit.params.delta.clone(),
            beta: fit.params.beta.clone(),
            sigma_obs: fit.params.sigma_obs,
        },
        y_scale: fit.scales.y_scale,
        log_posterior: fit.log_posterior,
        changepoints_t: fit.changepoints_t.clone(),
        ds: forecast
            .times_s
            .iter()
            .map(|&t| format_epoch_s(t))
            .collect(),
        yhat: forecast.yhat,
        p10: scenarios.p10(),
        p50: scenarios.p50(),
        p90: scenarios.p90(),
        samples: (0..scenarios.n_paths())
            .map(|k| scenarios.yhat.column(k).iter().copied().collect())
            .collect(),
        fit_time_s: fit_times_s[0],
        fit_times_s,
        n_rows: fit.rows,
        start: format_epoch_s(fit.scales.start_s),
        t_scale_days: fit.scales.t_scale_s / crate::time::SECONDS_PER_DAY,
        step_s: forecaster.step_s(),
        feature_names: feature_names(&fit.seasonalities),
        lower_bound: options.lower_bound,
        seed: args.seed,
        solver_outer_iterations: fit.stats.outer_iterations,
        solver_active_set_iterations: fit.stats.active_set_iterations,
    })
}
