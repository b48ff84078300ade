//! `lario forecast`: fit a history CSV, forecast and sample (docs/forecast.md).
//! `src/main.rs` parses the command line and writes the JSON.

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use std::sync::Arc;

use rand::rngs::StdRng;
use rand::SeedableRng;

use super::csv::parse_history_csv;
use super::daily::{
    DailyArForecaster, DailyArOptions, PartialDayUse, SeasonalModel, SeasonalOptions,
};
use super::error::ForecastError;
use super::features::feature_names;
use super::forecaster::{Forecaster, ForecasterOptions};
use super::history::{format_epoch_s, History};
use super::horizon::Horizon;
use super::sample::{percentiles_of_rows, INTERVAL_LOWER_PERCENTILE, INTERVAL_UPPER_PERCENTILE};
use super::scenario_model::ScenarioModel;
use crate::cli_io::{counts, input};
use crate::constants::{HORIZON_STEPS, PROPHET_UNCERTAINTY_SAMPLES, RECORD_TEST_YEARS};
use crate::controller::defaults::SCENARIO_MODEL;
use crate::data::{data_available, data_dir, LakeRecord};

/// The arguments of `lario forecast`. The defaults come from `crate::constants`.
#[derive(Debug, Clone, clap::Args)]
pub struct ForecastArgs {
    /// History CSV: header row, then `timestamp,value` rows (ISO-8601; Prophet's `ds,y`);
    /// `-` reads standard input.
    #[arg(long)]
    pub history: PathBuf,
    /// Scenario model: prophet-daily-ar (Prophet on the daily log means with AR errors, hourly
    /// output; docs/scenarios.md) or prophet-hourly (Prophet's default model at the history's
    /// own step, the paper's setting).
    // `--model`, the option's former name, is kept as a hidden alias for old scripts.
    #[arg(long, alias = "model", default_value = SCENARIO_MODEL.name(), value_parser = parse_model)]
    pub scenario_model: ScenarioModel,
    /// Forecast steps H: at the history's own step for prophet-hourly, hours for
    /// prophet-daily-ar (the paper's horizon).
    #[arg(long, default_value_t = HORIZON_STEPS, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(1, counts::MAX_HORIZON_STEPS as i128))]
    pub horizon: usize,
    /// Daily steps after the H hours (prophet-daily-ar; its seasonal model is fitted on the
    /// Lake Como record's `--seasonal-years`).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(0, super::horizon::MAX_HORIZON_DAYS as i128))]
    pub horizon_days: usize,
    /// Simulated paths (scenarios) K (Prophet's `uncertainty_samples`).
    // `--scenarios` and `--samples`, the option's former names, are hidden aliases.
    #[arg(long, alias = "scenarios", alias = "samples", default_value_t = PROPHET_UNCERTAINTY_SAMPLES,
          allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(1, counts::MAX_SCENARIOS as i128))]
    pub scenario_count: usize,
    /// Seed of the path simulation.
    // `--seed`, the option's former name, is a hidden alias.
    #[arg(long, alias = "seed", default_value_t = 1, allow_negative_numbers = true,
          value_parser = counts::ranged::<u64>(0, u64::MAX as i128))]
    pub path_seed: u64,
    /// prophet-daily-ar: a day whose first hours are in the history is `use`d (the mean of
    /// those hours for the rest of it) or `ignore`d (simulated as if unobserved).
    #[arg(long, default_value = "use", value_parser = parse_partial_day)]
    pub partial_day: PartialDayUse,
    /// prophet-daily-ar with --horizon-days: the record's years its seasonal model is fitted
    /// on, `train` (the training years) or a comma list.
    #[arg(long, default_value = "train")]
    pub seasonal_years: String,
    /// Output JSON file (standard output if absent).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not clip the forecast and the paths at 0 (clipping is on by default: inflow;
    /// prophet-hourly only, prophet-daily-ar's paths are positive).
    #[arg(long)]
    pub no_clip: bool,
    /// Hold each row's value for every hour until the next row (a daily history becomes
    /// hourly, the forecast then runs hourly; prophet-hourly only).
    #[arg(long)]
    pub hold_hourly: bool,
    /// Fit this many times and also report every fit time (`fit_times_s`); for timing.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(1, counts::MAX_REPEAT as i128))]
    pub repeat: usize,
}

fn parse_model(text: &str) -> Result<ScenarioModel, String> {
    ScenarioModel::from_name(text).map_err(|e| e.to_string())
}

fn parse_partial_day(text: &str) -> Result<PartialDayUse, String> {
    PartialDayUse::from_name(text).map_err(|e| e.to_string())
}

/// The record's training years, or the years of a comma list.
fn seasonal_years(text: &str) -> Result<Vec<i32>, ForecastError> {
    if text.trim() == "train" {
        return Ok((1946..=2010)
            .filter(|y| !RECORD_TEST_YEARS.contains(y))
            .collect());
    }
    text.split(',')
        .map(|y| {
            y.trim().parse::<i32>().map_err(|_| {
                ForecastError::InvalidOption(format!("--seasonal-years: {y:?} is not a year"))
            })
        })
        .collect()
}

/// The seasonal model of `--horizon-days`, fitted on the Lake Como record.
fn seasonal_model(args: &ForecastArgs) -> Result<SeasonalModel, ForecastError> {
    let dir = data_dir();
    if !data_available(&dir) {
        return Err(ForecastError::InvalidOption(format!(
            "--horizon-days needs the Lake Como record for the seasonal model: none at {} \
             (set LARIO_DATA)",
            dir.display()
        )));
    }
    let record =
        LakeRecord::load(&dir).map_err(|e| ForecastError::InvalidHistory(e.to_string()))?;
    SeasonalModel::fit(
        &record.inflow_m3s,
        &seasonal_years(&args.seasonal_years)?,
        SeasonalOptions::default(),
    )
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

/// The JSON written by `lario forecast`: one document per model.
#[derive(Debug, Serialize)]
#[serde(untagged)]
pub enum ForecastDocument {
    /// `prophet-hourly`.
    Prophet(ForecastOutput),
    /// `prophet-daily-ar`.
    Daily(DailyForecastOutput),
}

/// The JSON of `prophet-hourly`.
#[derive(Debug, Serialize)]
pub struct ForecastOutput {
    model: &'static str,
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

/// The JSON of `prophet-daily-ar`.
#[derive(Debug, Serialize)]
pub struct DailyForecastOutput {
    model: &'static str,
    /// The timestamps of the H hourly steps, then of the D daily steps, from the end of the
    /// observed time.
    ds: Vec<String>,
    /// Daily steps D after the hourly ones.
    horizon_days: usize,
    /// The predictive mean of each hour (the nominal forecast).
    yhat: Vec<f64>,
    p10: Vec<f64>,
    p50: Vec<f64>,
    p90: Vec<f64>,
    samples: Vec<Vec<f64>>,
    fit_time_s: f64,
    fit_times_s: Vec<f64>,
    /// Complete days fitted.
    n_rows: usize,
    start: String,
    step_s: f64,
    seed: u64,
    options: DailyArOptions,
    /// AR coefficients φ_1..φ_p of the residuals.
    ar_phi: Vec<f64>,
    /// Standard deviation of the (scaled) innovation pool, log units.
    innovation_sd: f64,
    innovation_count: usize,
    /// The log fit (Prophet's parameters in its scaled units, on `ln q`).
    log_fit: OutputParams,
    log_fit_y_scale: f64,
    log_fit_log_posterior: f64,
    log_fit_feature_names: Vec<String>,
}

/// The history CSV at `path` (or standard input for `-`), read by [`input::read_text`]'s
/// rules: a regular file or standard input, at most [`input::MAX_INPUT_BYTES`].
fn read_history(path: &std::path::Path) -> Result<History, ForecastError> {
    let text = input::read_text(path).map_err(|error| match error {
        input::TextError::Read(source) => ForecastError::Io {
            path: path.to_path_buf(),
            source,
        },
        not_text => ForecastError::CsvFile {
            path: path.to_path_buf(),
            message: not_text.to_string(),
        },
    })?;
    parse_history_csv(&text, path)
}

/// Fits the history (`--repeat` times), forecasts and samples; returns the JSON document.
pub fn run(args: &ForecastArgs) -> Result<ForecastDocument, ForecastError> {
    match args.scenario_model {
        ScenarioModel::ProphetHourly => run_prophet(args).map(ForecastDocument::Prophet),
        ScenarioModel::ProphetDailyAr => run_daily(args).map(ForecastDocument::Daily),
    }
}

fn run_daily(args: &ForecastArgs) -> Result<DailyForecastOutput, ForecastError> {
    if args.no_clip || args.hold_hourly {
        return Err(ForecastError::InvalidOption(
            "--no-clip and --hold-hourly apply to --scenario-model prophet-hourly only".into(),
        ));
    }
    let history: History = read_history(&args.history)?;
    let options = DailyArOptions {
        partial_day: args.partial_day,
        ..DailyArOptions::default()
    };
    let seasonal = (args.horizon_days > 0)
        .then(|| seasonal_model(args).map(Arc::new))
        .transpose()?;
    let mut fit_times_s = Vec::with_capacity(args.repeat);
    let mut model = None;
    for _ in 0..args.repeat.max(1) {
        let clock = Instant::now();
        let fitted = DailyArForecaster::new(history.clone(), options.clone())?;
        fit_times_s.push(clock.elapsed().as_secs_f64());
        model = Some(match &seasonal {
            Some(s) => fitted.with_seasonal(Arc::clone(s)),
            None => fitted,
        });
    }
    let model = model.ok_or_else(|| ForecastError::InvalidOption("no fit".into()))?;
    let step_s = 3600.0;
    let start_s = model.covered_until_s();
    let horizon = Horizon::new(args.horizon, step_s, args.horizon_days);
    let yhat = model.mean_over(start_s, &horizon)?;
    let paths = model.sample_over(
        start_s,
        &horizon,
        args.scenario_count,
        &mut StdRng::seed_from_u64(args.path_seed),
    )?;
    let steps = horizon.len();
    let matrix = nalgebra::DMatrix::from_column_slice(steps, args.scenario_count, &paths);
    let fit = model.log_fit().fit();
    Ok(DailyForecastOutput {
        model: ScenarioModel::ProphetDailyAr.name(),
        ds: (0..steps)
            .map(|i| format_epoch_s(horizon.step(start_s, i).0))
            .collect(),
        horizon_days: args.horizon_days,
        yhat,
        p10: percentiles_of_rows(&matrix, INTERVAL_LOWER_PERCENTILE),
        p50: percentiles_of_rows(&matrix, 50.0),
        p90: percentiles_of_rows(&matrix, INTERVAL_UPPER_PERCENTILE),
        samples: paths.chunks(steps).map(<[f64]>::to_vec).collect(),
        fit_time_s: fit_times_s[0],
        fit_times_s,
        n_rows: model.days(),
        start: format_epoch_s(model.log_fit().history().times_s()[0]),
        step_s,
        seed: args.path_seed,
        options,
        ar_phi: model.errors().phi.clone(),
        innovation_sd: model.errors().innovation_sd,
        innovation_count: model.errors().innovations.len(),
        log_fit: OutputParams {
            k: fit.params.k,
            m: fit.params.m,
            delta: fit.params.delta.clone(),
            beta: fit.params.beta.clone(),
            sigma_obs: fit.params.sigma_obs,
        },
        log_fit_y_scale: fit.scales.y_scale,
        log_fit_log_posterior: fit.log_posterior,
        log_fit_feature_names: feature_names(&fit.seasonalities),
    })
}

fn run_prophet(args: &ForecastArgs) -> Result<ForecastOutput, ForecastError> {
    if args.horizon_days > 0 {
        return Err(ForecastError::InvalidOption(
            "--horizon-days applies to prophet-daily-ar only: prophet-hourly stays at the \
             paper's horizon"
                .into(),
        ));
    }
    if args.partial_day != PartialDayUse::Use {
        return Err(ForecastError::InvalidOption(
            "--partial-day applies to prophet-daily-ar only".into(),
        ));
    }
    let mut history = read_history(&args.history)?;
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
    let scenarios = forecaster.sample(args.horizon, args.scenario_count, args.path_seed)?;
    let fit = forecaster.fit();
    Ok(ForecastOutput {
        model: ScenarioModel::ProphetHourly.name(),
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
        seed: args.path_seed,
        solver_outer_iterations: fit.stats.outer_iterations,
        solver_active_set_iterations: fit.stats.active_set_iterations,
    })
}
