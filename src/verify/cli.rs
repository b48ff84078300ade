//! `lario verify`: the verification of the scenario models on the record's windows
//! (docs/scenarios.md). Writes `verification.csv`, `mean24.csv`, `daily_leads.csv` and
//! `report.md` into `--dir` and the summary as JSON to `--out` or standard output.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::low_flow::LowFlowRow;
use super::report::{low_flow_rows, report_text, sources, summary};
use super::scores::Summary;
use super::targets::{self, Outcome};
use super::{run, Origins, Source, Target, VerifyError, VerifyResults, VerifySettings};
use crate::cli_io::{counts, input, output};
use crate::constants::{HORIZON_STEPS, RECORD_TEST_YEARS, SCENARIO_COUNT};
use crate::controller::defaults::SCENARIO_MODEL;
use crate::data::{data_available, data_dir, LakeRecord};
use crate::forecast::{
    DailyArOptions, ForecasterOptions, PartialDayUse, ScenarioModel, SeasonalOptions,
    SeasonalityChoice,
};

/// First and last year of the record (gym4real files, SOURCE.md §A).
const RECORD_YEARS: (i32, i32) = (1946, 2010);

/// The leads of days verified by default (the seasonal-scenario targets).
pub const DEFAULT_LEAD_DAYS: &str = "1,7,30,60";

/// Daily steps of the default horizon: with the 48 hourly steps, leads up to 61 days.
pub const DEFAULT_HORIZON_DAYS: usize = 59;

/// The arguments of `lario verify`.
#[derive(Debug, Clone, clap::Args)]
pub struct VerifyArgs {
    /// Windows: `test` (the record's test years), `train` (the training years from 1947, for
    /// choosing settings), or a comma list of years.
    #[arg(long, default_value = "test")]
    pub years: String,
    /// Months whose windows are verified: `all` or a comma list of 1-12 (a window starts on the
    /// month's first day).
    #[arg(long, default_value = "all")]
    pub months: String,
    /// Scenario models, comma-separated (the references climatology, persistence and last-hour
    /// are always scored).
    #[arg(long, alias = "models", default_value = SCENARIO_MODEL.name())]
    pub scenario_models: String,
    /// Paths per forecast K (the controller's default).
    // K >= 2 and H within the controller's horizon, as the verification checks them (src/verify).
    // `--scenarios`, the option's former name, is a hidden alias.
    #[arg(long, alias = "scenarios", default_value_t = SCENARIO_COUNT, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(2, counts::MAX_SCENARIOS as i128))]
    pub scenario_count: usize,
    /// Hourly steps of the horizon H.
    #[arg(long, default_value_t = 2 * HORIZON_STEPS, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(1, crate::controller::HORIZON_MAX as i128))]
    pub horizon: usize,
    /// Daily steps after the hourly ones (prophet-daily-ar; prophet-hourly has none).
    #[arg(long, default_value_t = DEFAULT_HORIZON_DAYS, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(0, crate::forecast::horizon::MAX_HORIZON_DAYS as i128))]
    pub horizon_days: usize,
    /// Leads verified on daily means and cumulative volumes, days (comma list).
    #[arg(long, default_value = DEFAULT_LEAD_DAYS)]
    pub lead_days: String,
    /// Hours between forecast origins.
    #[arg(long, default_value_t = 6, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(1, counts::MAX_HORIZON_STEPS as i128))]
    pub origin_step: usize,
    /// Days of each window (default: its month; 90 from January: the paper's 2160 h).
    #[arg(long, allow_negative_numbers = true, value_parser = counts::ranged::<usize>(1, 366))]
    pub window_days: Option<usize>,
    /// Seed of the paths.
    // `--seed`, the option's former name, is a hidden alias.
    #[arg(long, alias = "seed", default_value_t = 1, allow_negative_numbers = true,
          value_parser = counts::ranged::<u64>(0, u64::MAX as i128))]
    pub path_seed: u64,
    /// prophet-daily-ar: a day whose first hours are observed is `use`d (their mean for its
    /// rest) or `ignore`d (simulated as if unobserved).
    #[arg(long, default_value = "use")]
    pub partial_day: String,
    /// prophet-daily-ar: AR order p.
    #[arg(long, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(1, counts::MAX_AR_ORDER as i128))]
    pub ar_order: Option<usize>,
    /// prophet-daily-ar: residual window of the error model, days (0: the whole history).
    #[arg(long, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(0, counts::MAX_WINDOW_DAYS as i128))]
    pub fit_window_days: Option<usize>,
    /// prophet-daily-ar: local-level window, days (0: off).
    #[arg(long, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(0, counts::MAX_WINDOW_DAYS as i128))]
    pub level_window_days: Option<usize>,
    /// prophet-daily-ar: scale of the innovation pool.
    #[arg(long)]
    pub innovation_scale: Option<f64>,
    /// prophet-daily-ar: smoothed bootstrap bandwidth, pool standard deviations (0: off).
    #[arg(long)]
    pub innovation_smoothing: Option<f64>,
    /// prophet-daily-ar: weekly seasonality of the log fit, `auto` (Prophet's rule) or `off`.
    #[arg(long, default_value = "auto")]
    pub weekly: String,
    /// The seasonal model's years (the window's year left out): `train` or a comma list.
    #[arg(long, default_value = "train")]
    pub seasonal_years: String,
    /// Seasonal model: AR order of the scores.
    #[arg(long, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(1, crate::forecast::daily::seasonal::MAX_AR_ORDER as i128))]
    pub seasonal_ar_order: Option<usize>,
    /// Seasonal model: days on either side pooled into a day's distribution.
    #[arg(long, allow_negative_numbers = true, value_parser = seasonal_window())]
    pub seasonal_score_window: Option<usize>,
    /// Seasonal model: days on either side for a day's AR coefficients (0: one AR).
    #[arg(long, allow_negative_numbers = true, value_parser = seasonal_window())]
    pub seasonal_ar_window: Option<usize>,
    /// Seasonal model: days on either side for a day's innovation standard deviation.
    #[arg(long, allow_negative_numbers = true, value_parser = seasonal_window())]
    pub seasonal_innovation_window: Option<usize>,
    /// Seasonal model: factor on the innovation standard deviation.
    #[arg(long)]
    pub seasonal_innovation_scale: Option<f64>,
    /// The targets file (default: docs/verify-targets.toml, built in).
    #[arg(long)]
    pub targets: Option<PathBuf>,
    /// Folder of the CSV files and the report.
    #[arg(long, default_value = "out/verify")]
    pub dir: PathBuf,
    /// Summary JSON file (standard output if absent).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress lines on standard error.
    #[arg(long)]
    pub quiet: bool,
}

/// The range of a seasonal window option: 0 to half the year's slots.
fn seasonal_window() -> clap::builder::ValueParser {
    counts::ranged::<usize>(0, (crate::forecast::daily::seasonal::SLOTS / 2) as i128)
}

/// How `lario verify` failed.
#[derive(Debug, thiserror::Error)]
pub enum VerifyCliError {
    /// Bad arguments, no record, a window it does not cover (exit status 2).
    #[error("{0}")]
    Input(String),
    /// A model failed or a file could not be written (exit status 1).
    #[error("{0}")]
    Failed(String),
}

impl VerifyCliError {
    /// Exit status 2 rather than 1.
    pub fn is_bad_input(&self) -> bool {
        matches!(self, VerifyCliError::Input(_))
    }
}

/// The test years, or the training years from 1947 (the first with a year before it).
fn named_years(name: &str) -> Option<Vec<i32>> {
    let training = || {
        (RECORD_YEARS.0 + 1..=RECORD_YEARS.1)
            .filter(|y| !RECORD_TEST_YEARS.contains(y))
            .collect()
    };
    match name {
        "test" => Some(RECORD_TEST_YEARS.to_vec()),
        "train" => Some(training()),
        _ => None,
    }
}

/// The record's training years, all of them (1946 too: the climatology and the seasonal model
/// need no year before).
fn all_training_years() -> Vec<i32> {
    (RECORD_YEARS.0..=RECORD_YEARS.1)
        .filter(|y| !RECORD_TEST_YEARS.contains(y))
        .collect()
}

fn parse_list<T: std::str::FromStr>(option: &str, text: &str) -> Result<Vec<T>, VerifyCliError> {
    text.split(',')
        .map(|item| {
            item.trim()
                .parse::<T>()
                .map_err(|_| VerifyCliError::Input(format!("{option}: {item:?} is not a number")))
        })
        .collect()
}

fn parse_years(option: &str, text: &str) -> Result<Vec<i32>, VerifyCliError> {
    match named_years(text.trim()) {
        Some(years) => Ok(years),
        None => parse_list(option, text)
            .map_err(|e| VerifyCliError::Input(format!("{e} (or use test, train)"))),
    }
}

fn parse_months(text: &str) -> Result<Vec<u32>, VerifyCliError> {
    if text.trim() == "all" {
        return Ok((1..=12).collect());
    }
    let months: Vec<u32> = parse_list("--months", text)?;
    if months.iter().any(|m| !(1..=12).contains(m)) {
        return Err(VerifyCliError::Input(format!(
            "--months: {months:?} (months are 1 to 12, or all)"
        )));
    }
    Ok(months)
}

/// The settings of the arguments.
pub fn settings(args: &VerifyArgs) -> Result<VerifySettings, VerifyCliError> {
    let models = args
        .scenario_models
        .split(',')
        .map(|m| {
            ScenarioModel::from_name(m)
                .map_err(|e| VerifyCliError::Input(format!("--scenario-models: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut daily = DailyArOptions::default();
    if let Some(p) = args.ar_order {
        daily.ar_order = p;
    }
    if let Some(w) = args.fit_window_days {
        daily.fit_window_days = w;
    }
    if let Some(w) = args.level_window_days {
        daily.level_window_days = w;
    }
    if let Some(k) = args.innovation_scale {
        daily.innovation_scale = k;
    }
    if let Some(h) = args.innovation_smoothing {
        daily.innovation_smoothing = h;
    }
    daily.partial_day = PartialDayUse::from_name(&args.partial_day)
        .map_err(|e| VerifyCliError::Input(format!("--partial-day: {e}")))?;
    daily.log_fit.seasonalities[1] = match args.weekly.as_str() {
        "auto" => SeasonalityChoice::Auto,
        "off" => SeasonalityChoice::Off,
        other => {
            return Err(VerifyCliError::Input(format!(
                "--weekly: {other:?} (auto or off)"
            )))
        }
    };
    let mut seasonal = SeasonalOptions::default();
    if let Some(p) = args.seasonal_ar_order {
        seasonal.ar_order = p;
    }
    if let Some(w) = args.seasonal_score_window {
        seasonal.score_window_days = w;
    }
    if let Some(w) = args.seasonal_ar_window {
        seasonal.ar_window_days = w;
    }
    if let Some(w) = args.seasonal_innovation_window {
        seasonal.innovation_window_days = w;
    }
    if let Some(s) = args.seasonal_innovation_scale {
        seasonal.innovation_scale = s;
    }
    seasonal
        .validate()
        .map_err(|e| VerifyCliError::Input(e.to_string()))?;
    let seasonal_years = if args.seasonal_years.trim() == "train" {
        all_training_years()
    } else {
        parse_years("--seasonal-years", &args.seasonal_years)?
    };
    Ok(VerifySettings {
        years: parse_years("--years", &args.years)?,
        months: parse_months(&args.months)?,
        climatology_years: named_years("train").unwrap_or_default(),
        seasonal_years,
        models,
        scenario_count: args.scenario_count,
        horizon_h: args.horizon,
        horizon_days: args.horizon_days,
        lead_days: parse_list("--lead-days", &args.lead_days)?,
        origin_step_h: args.origin_step,
        window_days: args.window_days,
        path_seed: args.path_seed,
        daily,
        seasonal,
        hourly: ForecasterOptions::default(),
    })
}

/// One source's summaries of the hourly part.
#[derive(Debug, Serialize)]
pub struct SourceSummary {
    /// The 24-hour mean inflow, origins at 00:00.
    pub mean24_midnight: Summary,
    /// The lead hours of days not yet begun at the origin, every origin.
    pub hourly_ahead: Summary,
    /// The 24-hour mean inflow, every origin.
    pub mean24: Summary,
    /// Every lead hour pooled, every origin.
    pub hourly: Summary,
    /// Lead hour 24, every origin.
    pub lead24: Summary,
    /// CRPS skill of the 24-hour mean against climatology, origins at 00:00.
    pub skill_vs_climatology_midnight: f64,
    /// CRPS skill of the 24-hour mean against climatology, every origin.
    pub skill_vs_climatology: f64,
    /// CRPS skill of the 24-hour mean against prophet-hourly (every origin), if verified.
    pub skill_vs_prophet_hourly: Option<f64>,
}

/// The JSON written by `lario verify`.
#[derive(Debug, Serialize)]
pub struct VerifyOutput {
    years: Vec<i32>,
    months: Vec<u32>,
    windows: usize,
    climatology_years: usize,
    seasonal_years: usize,
    scenario_count: usize,
    horizon_h: usize,
    horizon_days: usize,
    lead_days: Vec<usize>,
    origin_step_h: usize,
    window_days: Option<usize>,
    path_seed: u64,
    daily_options: DailyArOptions,
    seasonal_options: SeasonalOptions,
    /// Where the targets were read from.
    targets_file: String,
    /// Every target judged, for each model it applies to.
    targets: Vec<Outcome>,
    sources: std::collections::BTreeMap<String, SourceSummary>,
    /// The lower tail against the record's low flows.
    low_flow: Vec<LowFlowRow>,
    model_time_s: std::collections::BTreeMap<String, f64>,
    beyond_record: usize,
    files: Vec<String>,
}

/// Reads the targets: `--targets FILE`, or the committed file built in.
fn read_targets(args: &VerifyArgs) -> Result<(targets::TargetsFile, String), VerifyCliError> {
    let (text, source) = match &args.targets {
        Some(path) => (
            input::read_text(path).map_err(|e| {
                VerifyCliError::Input(format!("cannot read {}: {e}", path.display()))
            })?,
            path.display().to_string(),
        ),
        None => (targets::BUILT_IN.to_string(), targets::BUILT_IN_PATH.into()),
    };
    let file = targets::parse(&text)
        .map_err(|e| VerifyCliError::Input(format!("targets {source}: {e}")))?;
    Ok((file, source))
}

/// Runs `lario verify`.
pub fn run_cli(args: &VerifyArgs) -> Result<VerifyOutput, VerifyCliError> {
    let settings = settings(args)?;
    let (targets_file, targets_source) = read_targets(args)?;
    let dir = data_dir();
    if !data_available(&dir) {
        return Err(VerifyCliError::Input(format!(
            "no Lake Como record at {} (set LARIO_DATA): the verification needs it",
            dir.display()
        )));
    }
    let record = LakeRecord::load(&dir).map_err(|e| VerifyCliError::Input(e.to_string()))?;
    let quiet = args.quiet;
    let results = run(&record, &settings, &mut |line| {
        if !quiet {
            eprintln!("{line}");
        }
    })
    .map_err(|e| match e {
        VerifyError::Input(m) => VerifyCliError::Input(m),
        other => VerifyCliError::Failed(other.to_string()),
    })?;
    let outcomes = targets::evaluate(&targets_file, &settings, &results)
        .map_err(|e| VerifyCliError::Input(format!("targets {targets_source}: {e}")))?;
    let report = report_text(&settings, &results, &targets_source, &outcomes);
    let files = write_files(&args.dir, &results, &report).map_err(VerifyCliError::Failed)?;
    let skill = |source: Source, origins: Origins| {
        let clim = summary(&results, Source::Climatology, origins, Target::Mean24).crps;
        1.0 - summary(&results, source, origins, Target::Mean24).crps / clim
    };
    let hourly = settings
        .models
        .contains(&ScenarioModel::ProphetHourly)
        .then(|| {
            summary(
                &results,
                Source::Model(ScenarioModel::ProphetHourly),
                Origins::All,
                Target::Mean24,
            )
            .crps
        });
    let sources = sources(&settings)
        .into_iter()
        .map(|source| {
            let mean24 = summary(&results, source, Origins::All, Target::Mean24);
            (
                source.name().to_string(),
                SourceSummary {
                    mean24_midnight: summary(&results, source, Origins::Midnight, Target::Mean24),
                    hourly_ahead: summary(&results, source, Origins::All, Target::HourlyAhead),
                    mean24,
                    hourly: summary(&results, source, Origins::All, Target::Hourly),
                    lead24: summary(&results, source, Origins::All, Target::Lead(24)),
                    skill_vs_climatology_midnight: skill(source, Origins::Midnight),
                    skill_vs_climatology: skill(source, Origins::All),
                    skill_vs_prophet_hourly: hourly.map(|h| 1.0 - mean24.crps / h),
                },
            )
        })
        .collect();
    Ok(VerifyOutput {
        years: settings.years.clone(),
        months: settings.months.clone(),
        windows: results.windows,
        climatology_years: settings.climatology_years.len(),
        seasonal_years: settings.seasonal_years.len(),
        scenario_count: settings.scenario_count,
        horizon_h: settings.horizon_h,
        horizon_days: settings.horizon_days,
        lead_days: settings.lead_days.clone(),
        origin_step_h: settings.origin_step_h,
        window_days: settings.window_days,
        path_seed: settings.path_seed,
        daily_options: settings.daily.clone(),
        seasonal_options: settings.seasonal.clone(),
        targets_file: targets_source,
        targets: outcomes,
        sources,
        low_flow: low_flow_rows(&settings, &results),
        model_time_s: results
            .model_time_s
            .iter()
            .map(|(m, t)| (m.name().to_string(), *t))
            .collect(),
        beyond_record: results.beyond_record,
        files,
    })
}

/// verification.csv: the hourly part's scores by source, origins and quantity.
fn verification_csv(results: &VerifyResults) -> String {
    let mut csv = String::from(
        "source,origins,quantity,n,coverage,below_p10,above_p90,crps,mae,rmse,bias,pit_coverage,pit_below,pit_above",
    );
    for b in 1..=super::scores::PIT_BINS {
        let _ = write!(csv, ",pit_{b:02}");
    }
    csv.push('\n');
    for ((source, origins, target), tally) in &results.tallies {
        let s = tally.summary();
        let _ = write!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            source.name(),
            origins.name(),
            target.name(),
            s.n,
            s.coverage,
            s.below_p10,
            s.above_p90,
            s.crps,
            s.mae,
            s.rmse,
            s.bias,
            s.pit_coverage,
            s.pit_below,
            s.pit_above
        );
        for p in s.pit {
            let _ = write!(csv, ",{p}");
        }
        csv.push('\n');
    }
    csv
}

/// daily_leads.csv: the scores at leads of days by source, origins, month, year, lead and
/// quantity (the shares and means of each year's cases, for intervals over years).
fn daily_leads_csv(results: &VerifyResults) -> String {
    let mut csv = String::from(
        "source,origins,month,year,lead_days,quantity,n,coverage,below_p10,above_p90,crps,mae,bias\n",
    );
    for (key, tally) in &results.daily {
        let s = tally.summary();
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            key.source.name(),
            key.origins.name(),
            key.month,
            key.year,
            key.lead_days,
            key.quantity.name(),
            s.n,
            s.coverage,
            s.below_p10,
            s.above_p90,
            s.crps,
            s.mae,
            s.bias
        );
    }
    csv
}

/// Writes verification.csv, mean24.csv, daily_leads.csv and report.md into `dir` (each by
/// [`output::write_file`]'s rules); returns their paths, or the message of the first failure.
fn write_files(dir: &Path, results: &VerifyResults, report: &str) -> Result<Vec<String>, String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("cannot write into {}: {e}", dir.display()))?;
    let write = |path: &Path, text: &str| {
        output::write_file(path, text.as_bytes())
            .map(|_| ())
            .map_err(|e| e.to_string())
    };
    let verification = dir.join("verification.csv");
    write(&verification, &verification_csv(results))?;
    let mut cases = String::from("source,year,month,origin_h,truth,mean,p10,p90,pit,crps\n");
    for c in &results.mean24 {
        let _ = writeln!(
            cases,
            "{},{},{},{},{},{},{},{},{},{}",
            c.source, c.year, c.month, c.origin_h, c.truth, c.mean, c.p10, c.p90, c.pit, c.crps
        );
    }
    let mean24 = dir.join("mean24.csv");
    write(&mean24, &cases)?;
    let daily = dir.join("daily_leads.csv");
    write(&daily, &daily_leads_csv(results))?;
    let report_path = dir.join("report.md");
    write(&report_path, report)?;
    Ok([verification, mean24, daily, report_path]
        .iter()
        .map(|p| p.display().to_string())
        .collect())
}
