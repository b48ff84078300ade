//! `lario verify`: the verification of the scenario models on the record's windows
//! (docs/scenarios.md). Writes `verification.csv`, `mean24.csv` and `report.md` into `--dir`
//! and the summary as JSON to `--out` or standard output.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::scores::Summary;
use super::{run, Origins, Source, Target, VerifyError, VerifyResults, VerifySettings};
use crate::cli_io::{counts, output};
use crate::constants::{HORIZON_STEPS, RECORD_TEST_YEARS, SCENARIO_COUNT};
use crate::data::{data_available, data_dir, LakeRecord};
use crate::forecast::{DailyArOptions, ForecasterOptions, ScenarioModel, SeasonalityChoice};

/// First and last year of the record (gym4real files, SOURCE.md §A).
const RECORD_YEARS: (i32, i32) = (1946, 2010);

/// The arguments of `lario verify`.
#[derive(Debug, Clone, clap::Args)]
pub struct VerifyArgs {
    /// Windows: `test` (the record's test years), `train` (the training years from 1947, for
    /// choosing settings), or a comma list of years.
    #[arg(long, default_value = "test")]
    pub years: String,
    /// Scenario models, comma-separated (the references climatology and persistence are
    /// always scored).
    #[arg(long, default_value = "prophet-daily-ar,prophet-hourly")]
    pub models: String,
    /// Paths per forecast K (the controller's default).
    // K >= 2 and H within the controller's horizon, as the verification checks them (src/verify).
    #[arg(long, default_value_t = SCENARIO_COUNT, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(2, counts::MAX_SCENARIOS as i128))]
    pub scenarios: usize,
    /// Forecast hours H.
    #[arg(long, default_value_t = 2 * HORIZON_STEPS, allow_negative_numbers = true,
          value_parser = counts::ranged::<usize>(1, crate::controller::HORIZON_MAX as i128))]
    pub horizon: usize,
    /// Hours between forecast origins.
    #[arg(long, default_value_t = 6)]
    pub origin_step: usize,
    /// Days of each window from Jan 1 (90: the paper's 2160 h).
    #[arg(long, default_value_t = 90)]
    pub window_days: usize,
    /// Seed of the paths.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true,
          value_parser = counts::ranged::<u64>(0, u64::MAX as i128))]
    pub seed: u64,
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
    /// prophet-daily-ar: weekly seasonality of the log fit, `auto` (Prophet's rule) or `off`.
    #[arg(long, default_value = "auto")]
    pub weekly: String,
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

fn parse_years(text: &str) -> Result<Vec<i32>, VerifyCliError> {
    if let Some(years) = named_years(text.trim()) {
        return Ok(years);
    }
    text.split(',')
        .map(|y| {
            y.trim().parse::<i32>().map_err(|_| {
                VerifyCliError::Input(format!("--years: {y:?} is not a year (or use test, train)"))
            })
        })
        .collect()
}

/// The settings of the arguments.
pub fn settings(args: &VerifyArgs) -> Result<VerifySettings, VerifyCliError> {
    let models = args
        .models
        .split(',')
        .map(|m| {
            ScenarioModel::from_name(m).map_err(|e| VerifyCliError::Input(format!("--models: {e}")))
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
    daily.log_fit.seasonalities[1] = match args.weekly.as_str() {
        "auto" => SeasonalityChoice::Auto,
        "off" => SeasonalityChoice::Off,
        other => {
            return Err(VerifyCliError::Input(format!(
                "--weekly: {other:?} (auto or off)"
            )))
        }
    };
    Ok(VerifySettings {
        years: parse_years(&args.years)?,
        climatology_years: named_years("train").unwrap_or_default(),
        models,
        scenarios: args.scenarios,
        horizon_h: args.horizon,
        origin_step_h: args.origin_step,
        window_days: args.window_days,
        seed: args.seed,
        daily,
        hourly: ForecasterOptions::default(),
    })
}

/// One source's summaries for the report's targets.
#[derive(Debug, Serialize)]
pub struct SourceSummary {
    /// The 24-hour mean inflow, every origin.
    pub mean24: Summary,
    /// The 24-hour mean inflow, origins at 00:00.
    pub mean24_midnight: Summary,
    /// Every lead hour pooled.
    pub hourly: Summary,
    /// The lead hours of days not yet begun at the origin, pooled.
    pub hourly_ahead: Summary,
    /// Lead hour 24.
    pub lead24: Summary,
    /// CRPS skill of the 24-hour mean against the climatology ensemble (every origin).
    pub skill_vs_climatology: f64,
    /// CRPS skill of the 24-hour mean against prophet-hourly (every origin), if verified.
    pub skill_vs_prophet_hourly: Option<f64>,
}

/// The JSON written by `lario verify`.
#[derive(Debug, Serialize)]
pub struct VerifyOutput {
    years: Vec<i32>,
    climatology_years: usize,
    scenarios: usize,
    horizon_h: usize,
    origin_step_h: usize,
    window_days: usize,
    seed: u64,
    daily_options: DailyArOptions,
    sources: std::collections::BTreeMap<String, SourceSummary>,
    model_time_s: std::collections::BTreeMap<String, f64>,
    files: Vec<String>,
}

fn summary(results: &VerifyResults, source: Source, origins: Origins, target: Target) -> Summary {
    results
        .tallies
        .get(&(source, origins, target))
        .cloned()
        .unwrap_or_default()
        .summary()
}

fn sources(settings: &VerifySettings) -> Vec<Source> {
    let mut all: Vec<Source> = settings.models.iter().map(|&m| Source::Model(m)).collect();
    all.extend([Source::Climatology, Source::Persistence]);
    all
}

/// Runs `lario verify`.
pub fn run_cli(args: &VerifyArgs) -> Result<VerifyOutput, VerifyCliError> {
    let settings = settings(args)?;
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
    let files = write_files(&args.dir, &settings, &results).map_err(VerifyCliError::Failed)?;
    let climatology = summary(&results, Source::Climatology, Origins::All, Target::Mean24).crps;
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
                    mean24,
                    mean24_midnight: summary(&results, source, Origins::Midnight, Target::Mean24),
                    hourly: summary(&results, source, Origins::All, Target::Hourly),
                    hourly_ahead: summary(&results, source, Origins::All, Target::HourlyAhead),
                    lead24: summary(&results, source, Origins::All, Target::Lead(24)),
                    skill_vs_climatology: 1.0 - mean24.crps / climatology,
                    skill_vs_prophet_hourly: hourly.map(|h| 1.0 - mean24.crps / h),
                },
            )
        })
        .collect();
    Ok(VerifyOutput {
        years: settings.years.clone(),
        climatology_years: settings.climatology_years.len(),
        scenarios: settings.scenarios,
        horizon_h: settings.horizon_h,
        origin_step_h: settings.origin_step_h,
        window_days: settings.window_days,
        seed: settings.seed,
        daily_options: settings.daily.clone(),
        sources,
        model_time_s: results
            .model_time_s
            .iter()
            .map(|(m, t)| (m.name().to_string(), *t))
            .collect(),
        files,
    })
}

fn fmt(value: f64, digits: usize) -> String {
    if value.is_nan() {
        "-".into()
    } else {
        format!("{value:.digits$}")
    }
}

fn pct(value: f64) -> String {
    if value.is_nan() {
        "-".into()
    } else {
        format!("{:.1} %", 100.0 * value)
    }
}

/// Writes verification.csv, mean24.csv and report.md into `dir` (each by
/// [`output::write_file`]'s rules); returns their paths, or the message of the first failure.
fn write_files(
    dir: &Path,
    settings: &VerifySettings,
    results: &VerifyResults,
) -> Result<Vec<String>, String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("cannot write into {}: {e}", dir.display()))?;
    let write = |path: &Path, text: String| {
        output::write_file(path, text.as_bytes())
            .map(|_| ())
            .map_err(|e| e.to_string())
    };
    let mut csv =
        String::from("source,origins,quantity,n,coverage,below_p10,above_p90,crps,mae,rmse,bias,pit_coverage,pit_below,pit_above");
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
    let verification = dir.join("verification.csv");
    write(&verification, csv)?;
    let mut cases = String::from("source,year,origin_h,truth,mean,p10,p90,pit,crps\n");
    for c in &results.mean24 {
        let _ = writeln!(
            cases,
            "{},{},{},{},{},{},{},{},{}",
            c.source, c.year, c.origin_h, c.truth, c.mean, c.p10, c.p90, c.pit, c.crps
        );
    }
    let mean24 = dir.join("mean24.csv");
    write(&mean24, cases)?;
    let report = dir.join("report.md");
    write(&report, report_text(settings, results))?;
    Ok([verification, mean24, report]
        .iter()
        .map(|p| p.display().to_string())
        .collect())
}

/// The markdown report (docs/scenarios.md explains the columns).
pub fn report_text(settings: &VerifySettings, results: &VerifyResults) -> String {
    let all_sources = sources(settings);
    let crps_of = |source: Source, origins: Origins, target: Target| {
        summary(results, source, origins, target).crps
    };
    let mut text = String::new();
    let _ = writeln!(text, "# Forecast verification of the scenario models\n");
    let _ = writeln!(
        text,
        "- Windows: {} days from 1 January of {} ({} years); origins every {} h ({} per window); \
         K = {} paths, horizon {} h. Each model starts from the calendar year before the window \
         (the paper's one-year training window) and takes the record's daily values held hourly, \
         one hour at a time.",
        settings.window_days,
        settings
            .years
            .iter()
            .map(|y| y.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        settings.years.len(),
        settings.origin_step_h,
        settings.window_days * 24 / settings.origin_step_h,
        settings.scenarios,
        settings.horizon_h
    );
    let _ = writeln!(
        text,
        "- References: climatology, the same calendar hours in each of the {} training years of the \
         record (the window's own year left out), and persistence, the mean of the last 24 observed \
         hours (a point forecast: its CRPS is its absolute error).",
        settings.climatology_years.len()
    );
    let d = &settings.daily;
    let _ = writeln!(
        text,
        "- prophet-daily-ar: AR({}), error-model window {}, local level over the last {} days, \
         innovations scaled by {}, weekly seasonality {:?}.\n",
        d.ar_order,
        if d.fit_window_days == 0 {
            "the whole history".to_string()
        } else {
            format!("{} days", d.fit_window_days)
        },
        d.level_window_days,
        d.innovation_scale,
        d.log_fit.seasonalities[1]
    );
    let table = |text: &mut String, title: &str, origins: Origins, target: Target| {
        let clim = crps_of(Source::Climatology, origins, target);
        let hourly = crps_of(Source::Model(ScenarioModel::ProphetHourly), origins, target);
        let _ = writeln!(text, "## {title}\n");
        let _ = writeln!(
            text,
            "| source | n | coverage 10-90 % | below p10 | above p90 | on the PIT, ties at random: inside / below / above | CRPS [m3/s] | skill vs climatology | skill vs prophet-hourly | MAE of mean [m3/s] | RMSE | bias |"
        );
        let _ = writeln!(text, "|---|---|---|---|---|---|---|---|---|---|---|---|");
        for &source in &all_sources {
            let s = summary(results, source, origins, target);
            let skill_hourly = if settings.models.contains(&ScenarioModel::ProphetHourly) {
                fmt(1.0 - s.crps / hourly, 3)
            } else {
                "-".into()
            };
            let _ = writeln!(
                text,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                source.name(),
                s.n,
                pct(s.coverage),
                pct(s.below_p10),
                pct(s.above_p90),
                if s.pit_coverage.is_nan() {
                    "-".to_string()
                } else {
                    format!(
                        "{} / {} / {}",
                        pct(s.pit_coverage),
                        pct(s.pit_below),
                        pct(s.pit_above)
                    )
                },
                fmt(s.crps, 2),
                fmt(1.0 - s.crps / clim, 3),
                skill_hourly,
                fmt(s.mae, 2),
                fmt(s.rmse, 2),
                fmt(s.bias, 2)
            );
        }
        let _ = writeln!(text);
    };
    table(
        &mut text,
        "24-hour mean inflow, every origin",
        Origins::All,
        Target::Mean24,
    );
    table(
        &mut text,
        "24-hour mean inflow, origins at 00:00 (no hour of the day observed)",
        Origins::Midnight,
        Target::Mean24,
    );
    table(
        &mut text,
        &format!("Hourly inflow, leads 1-{} h pooled", settings.horizon_h),
        Origins::All,
        Target::Hourly,
    );
    table(
        &mut text,
        &format!(
            "Hourly inflow, leads 1-{} h in days not yet begun at the origin (the hours of the \
             day being filled left out)",
            settings.horizon_h
        ),
        Origins::All,
        Target::HourlyAhead,
    );
    if settings.horizon_h >= 24 {
        table(
            &mut text,
            "Hourly inflow at lead 24 h",
            Origins::All,
            Target::Lead(24),
        );
    }
    let _ = writeln!(
        text,
        "## PIT histograms of the 24-hour mean (share per tenth, every origin)\n"
    );
    let _ = writeln!(
        text,
        "| source | {} |",
        (1..=10)
            .map(|b| format!("{:.1}", b as f64 / 10.0))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(text, "|---|{}", "---|".repeat(10));
    for &source in all_sources.iter().filter(|s| **s != Source::Persistence) {
        let s = summary(results, source, Origins::All, Target::Mean24);
        let _ = writeln!(
            text,
            "| {} | {} |",
            source.name(),
            s.pit
                .iter()
                .map(|p| fmt(*p, 3))
                .collect::<Vec<_>>()
                .join(" | ")
        );
    }
    let _ = writeln!(text);
    let times: Vec<String> = results
        .model_time_s
        .iter()
        .map(|(m, t)| format!("{m} {t:.1} s"))
        .collect();
    let _ = writeln!(
        text,
        "Wall time of the models over all windows: {}.",
        times.join(", ")
    );
    text
}
