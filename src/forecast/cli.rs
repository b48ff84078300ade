//! `lario forecast`: fit a history CSV, forecast and sample, write JSON (docs/forecast.md).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use serde::Serialize;

use super::csv::read_history_csv;
use super::error::ForecastError;
use super::features::feature_names;
use super::forecaster::{Forecaster, ForecasterOptions};
use super::history::format_epoch_s;

/// Fit Prophet's default model to a history (exact MAP), forecast it and simulate paths.
#[derive(Debug, Parser)]
#[command(name = "lario forecast", about)]
struct Args {
    /// History CSV: header row, then `timestamp,value` rows (ISO-8601; Prophet's `ds,y`).
    #[arg(long)]
    history: PathBuf,
    /// Forecast steps H, at the history's own step.
    #[arg(long, default_value_t = 24)]
    horizon: usize,
    /// Simulated paths K.
    #[arg(long, default_value_t = 1000)]
    samples: usize,
    /// Seed of the path simulation.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output JSON file (stdout if omitted).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Do not clip the forecast and the paths at 0 (clipping is on by default: inflow).
    #[arg(long)]
    no_clip: bool,
    /// Hold each row's value for every hour until the next row (a daily history becomes
    /// hourly, the forecast then runs hourly).
    #[arg(long)]
    hold_hourly: bool,
    /// Fit this many times and also report every fit time (`fit_times_s`); for timing.
    #[arg(long, default_value_t = 1)]
    repeat: usize,
}

/// The JSON written by `lario forecast`.
#[derive(Debug, Serialize)]
struct Output {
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

/// Runs the subcommand with the arguments after its name.
pub fn main(args: &[String]) -> ExitCode {
    let args = match Args::try_parse_from(
        std::iter::once("lario forecast".to_string()).chain(args.iter().cloned()),
    ) {
        Ok(args) => args,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lario forecast: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), ForecastError> {
    if args.repeat == 0 {
        return Err(ForecastError::InvalidOption("--repeat must be ≥ 1".into()));
    }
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
    for _ in 0..args.repeat {
        let clock = Instant::now();
        let fitted = Forecaster::new(history.clone(), options.clone())?;
        fit_times_s.push(clock.elapsed().as_secs_f64());
        forecaster = Some(fitted);
    }
    let forecaster = forecaster.ok_or_else(|| ForecastError::InvalidOption("no fit".into()))?;
    let forecast = forecaster.forecast(args.horizon)?;
    let scenarios = forecaster.sample(args.horizon, args.samples, args.seed)?;
    let fit = forecaster.fit();
    let output = Output {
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
    };
    let json = serde_json::to_string(&output).map_err(|e| ForecastError::State(e.to_string()))?;
    match &args.out {
        Some(path) => std::fs::write(path, json).map_err(|source| ForecastError::Io {
            path: path.clone(),
            source,
        }),
        None => {
            println!("{json}");
            Ok(())
        }
    }
}
