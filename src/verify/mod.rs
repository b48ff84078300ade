//! Forecast verification of the scenario models on the Lake Como record (`lario verify`,
//! docs/scenarios.md).
//!
//! For each verification window (Jan 1 of a year, `window_days` long; by default the record's
//! test years) the models start from the calendar year before (the paper's one-year training
//! window W₀) and take the record's daily values held for each hour, one hour at a time, as the
//! controller does in closed loop. Every `origin_step_h` hours they give K paths over the next
//! `horizon_h` hours, scored against what happened:
//!
//! * each lead hour 1..H (the hourly inflow, the daily value of its day),
//! * the mean over the first 24 hours (what moves the storage),
//!
//! beside two references: the **climatology** ensemble (the same calendar hours in each of the
//! training years, the window's own year left out) and **persistence** (the mean of the last
//! 24 observed hours, a point forecast whose CRPS is its absolute error). [`scores`] defines
//! CRPS, PIT and the band.

pub mod cli;
pub mod scores;

use std::collections::BTreeMap;
use std::time::Instant;

use chrono::{Datelike, Duration, NaiveDate};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::data::LakeRecord;
use crate::forecast::{
    DailyArOptions, ForecastError, ForecasterOptions, History, InflowModel, InflowModelSettings,
    ScenarioModel,
};
use crate::time::{epoch_seconds, SECONDS_PER_DAY};
use scores::{score, CaseScore, Tally};

/// Seconds per hour.
const HOUR_S: f64 = 3600.0;

/// What `lario verify` computes.
#[derive(Debug, Clone, PartialEq)]
pub struct VerifySettings {
    /// Years whose window is verified.
    pub years: Vec<i32>,
    /// Years the climatology ensemble draws from (the window's own year is left out).
    pub climatology_years: Vec<i32>,
    /// The scenario models verified.
    pub models: Vec<ScenarioModel>,
    /// Paths per forecast (K).
    pub scenarios: usize,
    /// Forecast hours (H).
    pub horizon_h: usize,
    /// Hours between forecast origins.
    pub origin_step_h: usize,
    /// Length of each window, days from Jan 1 (origins lie in it; the truth may run past it).
    pub window_days: usize,
    /// Seed of the paths.
    pub seed: u64,
    /// Options of `prophet-daily-ar`.
    pub daily: DailyArOptions,
    /// Options of `prophet-hourly` (its refit interval is set to the origin step: an exact-MAP
    /// refit at each origin is the hourly refits' result).
    pub hourly: ForecasterOptions,
}

/// A forecast being scored: a scenario model or a reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Source {
    /// A scenario model.
    Model(ScenarioModel),
    /// The climatology ensemble.
    Climatology,
    /// The last day's mean.
    Persistence,
}

impl Source {
    /// The name in the outputs.
    pub fn name(self) -> &'static str {
        match self {
            Source::Model(m) => m.name(),
            Source::Climatology => "climatology",
            Source::Persistence => "persistence",
        }
    }
}

/// Which origins a tally holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Origins {
    /// Every origin.
    All,
    /// Origins at 00:00 (no hour of the day observed yet).
    Midnight,
}

impl Origins {
    /// The name in the outputs.
    pub fn name(self) -> &'static str {
        match self {
            Origins::All => "all",
            Origins::Midnight => "00:00",
        }
    }
}

/// What is forecast.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Target {
    /// The mean inflow of the first 24 hours.
    Mean24,
    /// Every lead hour 1..H pooled.
    Hourly,
    /// The lead hours of days not yet begun at the origin, pooled (the hours of the day being
    /// filled are known to `prophet-daily-ar` from its hours so far).
    HourlyAhead,
    /// The inflow of lead hour h (1-based).
    Lead(usize),
}

impl Target {
    /// The name in the outputs: `mean24`, `hourly`, `lead-01` … `lead-48`.
    pub fn name(self) -> String {
        match self {
            Target::Mean24 => "mean24".into(),
            Target::Hourly => "hourly".into(),
            Target::HourlyAhead => "hourly-ahead".into(),
            Target::Lead(h) => format!("lead-{h:02}"),
        }
    }
}

/// One forecast of the 24-hour mean inflow, for plots and inspection.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mean24Case {
    /// The forecast's source.
    pub source: String,
    /// Window year.
    pub year: i32,
    /// Hours from Jan 1 00:00.
    pub origin_h: usize,
    /// What happened.
    pub truth: f64,
    /// Ensemble mean.
    pub mean: f64,
    /// 10th percentile.
    pub p10: f64,
    /// 90th percentile.
    pub p90: f64,
    /// PIT (NaN for persistence).
    pub pit: f64,
    /// CRPS.
    pub crps: f64,
}

/// Everything a verification run produced.
#[derive(Debug, Clone, Default)]
pub struct VerifyResults {
    /// Score sums by source, origins and target.
    pub tallies: BTreeMap<(Source, Origins, Target), Tally>,
    /// The 24-hour mean forecasts, case by case.
    pub mean24: Vec<Mean24Case>,
    /// Wall time per scenario model, summed over the windows \[s\].
    pub model_time_s: BTreeMap<ScenarioModel, f64>,
}

impl VerifyResults {
    fn add(&mut self, source: Source, midnight: bool, target: Target, case: &CaseScore) {
        for origins in [Origins::All, Origins::Midnight] {
            if origins == Origins::Midnight && !midnight {
                continue;
            }
            self.tallies
                .entry((source, origins, target))
                .or_default()
                .add(case);
        }
    }
}

/// Why a verification cannot run.
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    /// A setting is out of range or the record does not cover a window.
    #[error("{0}")]
    Input(String),
    /// A model failed on a window.
    #[error("{model} on the {year} window: {source}")]
    Model {
        /// The model.
        model: ScenarioModel,
        /// The window.
        year: i32,
        /// What went wrong.
        source: ForecastError,
    },
}

/// One window of the record: the training year before it and the hourly truth from Jan 1.
struct Window {
    year: i32,
    /// FMI-time origin: Jan 1 00:00 of the year [epoch s].
    start_s: f64,
    /// The daily record of the calendar year before (W₀).
    history: History,
    /// The record's value of each hour from 24 hours before Jan 1, daily values held; index
    /// `i + 24` is hour i from Jan 1.
    hourly: Vec<f64>,
}

impl Window {
    fn value(&self, hour: usize) -> f64 {
        self.hourly[hour + 24]
    }

    fn last_day_mean(&self, origin_h: usize) -> f64 {
        self.hourly[origin_h..origin_h + 24].iter().sum::<f64>() / 24.0
    }
}

fn date(year: i32, month: u32, day: u32) -> Result<NaiveDate, VerifyError> {
    NaiveDate::from_ymd_opt(year, month, day)
        .ok_or_else(|| VerifyError::Input(format!("no date {year}-{month}-{day}")))
}

fn window(
    record: &LakeRecord,
    year: i32,
    settings: &VerifySettings,
) -> Result<Window, VerifyError> {
    let jan1 = date(year, 1, 1)?;
    let previous = date(year - 1, 1, 1)?;
    let days = settings.window_days + settings.horizon_h.div_ceil(24) + 1;
    let missing = || {
        VerifyError::Input(format!(
            "the record ({} to {}) does not cover the {year} window and the year before",
            record.inflow_m3s.start,
            record.inflow_m3s.end()
        ))
    };
    let w0 = record
        .inflow_m3s
        .between(previous, jan1 - Duration::days(1))
        .ok_or_else(missing)?;
    let truth = record
        .inflow_m3s
        .between(jan1 - Duration::days(1), jan1 + Duration::days(days as i64))
        .ok_or_else(missing)?;
    if truth.values.iter().any(|v| !v.is_finite()) {
        return Err(VerifyError::Input(format!(
            "the record has a gap in the {year} window"
        )));
    }
    let start_s = epoch_seconds(jan1.and_time(chrono::NaiveTime::MIN));
    let w0_start = epoch_seconds(previous.and_time(chrono::NaiveTime::MIN));
    let history = History::new(
        (0..w0.values.len())
            .map(|d| w0_start + d as f64 * SECONDS_PER_DAY)
            .collect(),
        w0.values.clone(),
    )
    .map_err(|e| VerifyError::Input(format!("the {} record: {e}", year - 1)))?;
    let hourly = truth
        .values
        .iter()
        .flat_map(|&v| std::iter::repeat_n(v, 24))
        .collect();
    Ok(Window {
        year,
        start_s,
        history,
        hourly,
    })
}

/// The seed of the paths of one forecast.
fn case_seed(seed: u64, year: i32, origin_h: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add((year as u64) << 20)
        .wrapping_add(origin_h as u64)
}

/// Scores K paths (path after path, `horizon` values each) at one origin.
fn score_paths(
    results: &mut VerifyResults,
    source: Source,
    window: &Window,
    origin_h: usize,
    paths: &[f64],
    horizon: usize,
    rng: &mut StdRng,
) {
    let midnight = origin_h % 24 == 0;
    let mut members = Vec::with_capacity(paths.len() / horizon);
    for lead in 0..horizon {
        members.clear();
        members.extend(paths.chunks(horizon).map(|p| p[lead]));
        let case = score(&mut members, window.value(origin_h + lead), rng.random());
        results.add(source, midnight, Target::Lead(lead + 1), &case);
        results.add(source, midnight, Target::Hourly, &case);
        let day_begun = origin_h % 24 != 0 && (origin_h + lead) / 24 == origin_h / 24;
        if !day_begun {
            results.add(source, midnight, Target::HourlyAhead, &case);
        }
    }
    if horizon >= 24 {
        members.clear();
        members.extend(
            paths
                .chunks(horizon)
                .map(|p| p[..24].iter().sum::<f64>() / 24.0),
        );
        let truth = (0..24).map(|h| window.value(origin_h + h)).sum::<f64>() / 24.0;
        let case = score(&mut members, truth, rng.random());
        results.add(source, midnight, Target::Mean24, &case);
        results.mean24.push(Mean24Case {
            source: source.name().into(),
            year: window.year,
            origin_h,
            truth,
            mean: case.mean,
            p10: case.p10,
            p90: case.p90,
            pit: case.pit,
            crps: case.crps,
        });
    }
}

/// The climatology ensemble's paths at an origin: the record at the same calendar hours in
/// each climatology year (29 February reads 28 February).
fn climatology_paths(
    record: &LakeRecord,
    years: &[i32],
    window: &Window,
    origin_h: usize,
    horizon: usize,
) -> Result<Vec<f64>, VerifyError> {
    let mut paths = Vec::with_capacity(years.len() * horizon);
    for &year in years {
        for lead in 0..horizon {
            let time_s = window.start_s + (origin_h + lead) as f64 * HOUR_S;
            let day = chrono::DateTime::from_timestamp((time_s).floor() as i64, 0)
                .map(|t| t.naive_utc().date())
                .ok_or_else(|| VerifyError::Input(format!("bad time {time_s}")))?;
            let same_day = NaiveDate::from_ymd_opt(year, day.month(), day.day())
                .or_else(|| NaiveDate::from_ymd_opt(year, day.month(), 28))
                .ok_or_else(|| VerifyError::Input(format!("no {day} in {year}")))?;
            let value = record
                .inflow_m3s
                .on(same_day)
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    VerifyError::Input(format!("the record has no value on {same_day}"))
                })?;
            paths.push(value);
        }
    }
    Ok(paths)
}

/// Runs the verification; `progress` gets one line per window and source.
pub fn run(
    record: &LakeRecord,
    settings: &VerifySettings,
    progress: &mut dyn FnMut(&str),
) -> Result<VerifyResults, VerifyError> {
    check(settings)?;
    let mut results = VerifyResults::default();
    let horizon = settings.horizon_h;
    let origins: Vec<usize> = (0..settings.window_days * 24)
        .step_by(settings.origin_step_h)
        .collect();
    for (index, &year) in settings.years.iter().enumerate() {
        let window = window(record, year, settings)?;
        let mut line = format!(
            "verify: window {year} ({} of {})",
            index + 1,
            settings.years.len()
        );
        for &model in &settings.models {
            let clock = Instant::now();
            let failed = |source| VerifyError::Model {
                model,
                year,
                source,
            };
            let model_settings = InflowModelSettings {
                model,
                hourly: ForecasterOptions {
                    refit_every: settings.origin_step_h,
                    ..settings.hourly.clone()
                },
                daily: settings.daily.clone(),
            };
            let mut fitted = InflowModel::fit(&model_settings, window.history.clone(), HOUR_S)
                .map_err(failed)?;
            let mut rng = StdRng::seed_from_u64(case_seed(settings.seed, year, usize::MAX));
            let mut observed = 0;
            for &origin_h in &origins {
                while observed < origin_h {
                    let start_s = window.start_s + observed as f64 * HOUR_S;
                    fitted
                        .observe(start_s, HOUR_S, window.value(observed))
                        .map_err(failed)?;
                    observed += 1;
                }
                let paths = fitted
                    .scenarios(
                        window.start_s + origin_h as f64 * HOUR_S,
                        HOUR_S,
                        horizon,
                        settings.scenarios,
                        case_seed(settings.seed, year, origin_h),
                    )
                    .map_err(failed)?;
                score_paths(
                    &mut results,
                    Source::Model(model),
                    &window,
                    origin_h,
                    &paths,
                    horizon,
                    &mut rng,
                );
            }
            let elapsed = clock.elapsed().as_secs_f64();
            *results.model_time_s.entry(model).or_default() += elapsed;
            line += &format!(", {model} {elapsed:.1} s");
        }
        let years: Vec<i32> = settings
            .climatology_years
            .iter()
            .copied()
            .filter(|&y| y != year)
            .collect();
        let mut rng = StdRng::seed_from_u64(case_seed(settings.seed ^ 1, year, usize::MAX));
        for &origin_h in &origins {
            let paths = climatology_paths(record, &years, &window, origin_h, horizon)?;
            score_paths(
                &mut results,
                Source::Climatology,
                &window,
                origin_h,
                &paths,
                horizon,
                &mut rng,
            );
            let last_day = vec![window.last_day_mean(origin_h); horizon];
            score_paths(
                &mut results,
                Source::Persistence,
                &window,
                origin_h,
                &last_day,
                horizon,
                &mut rng,
            );
        }
        progress(&line);
    }
    Ok(results)
}

fn check(settings: &VerifySettings) -> Result<(), VerifyError> {
    let bad = |m: String| Err(VerifyError::Input(m));
    if settings.years.is_empty() {
        return bad("no verification years".into());
    }
    if settings.models.is_empty() {
        return bad("no scenario models".into());
    }
    if settings.scenarios < 2 {
        return bad(format!(
            "--scenarios must be >= 2 (got {})",
            settings.scenarios
        ));
    }
    if !(1..=crate::controller::HORIZON_MAX).contains(&settings.horizon_h) {
        return bad(format!(
            "--horizon must be 1 to {} (got {})",
            crate::controller::HORIZON_MAX,
            settings.horizon_h
        ));
    }
    if settings.origin_step_h == 0 {
        return bad("--origin-step must be >= 1 hour".into());
    }
    if !(1..=366).contains(&settings.window_days) {
        return bad(format!(
            "--window-days must be 1 to 366 (got {})",
            settings.window_days
        ));
    }
    if settings.climatology_years.len() < 2 {
        return bad("the climatology needs at least 2 years".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{synthetic, DailySeries};

    /// A record of the synthetic default over 1990–1995.
    fn record() -> LakeRecord {
        let start = NaiveDate::from_ymd_opt(1990, 1, 1).unwrap();
        let days = (NaiveDate::from_ymd_opt(1995, 12, 31).unwrap() - start).num_days() as usize + 1;
        let inflow = synthetic::synthetic_daily_inflow(start, days, 4);
        LakeRecord {
            level_m: DailySeries {
                start,
                values: vec![0.0; days],
            },
            release_m3s: DailySeries {
                start,
                values: vec![0.0; days],
            },
            inflow_m3s: inflow,
        }
    }

    fn settings() -> VerifySettings {
        VerifySettings {
            years: vec![1993, 1994],
            climatology_years: vec![1990, 1991, 1992, 1993, 1995],
            models: ScenarioModel::ALL.to_vec(),
            scenarios: 50,
            horizon_h: 30,
            origin_step_h: 12,
            window_days: 5,
            seed: 1,
            daily: DailyArOptions::default(),
            hourly: ForecasterOptions::default(),
        }
    }

    #[test]
    fn every_source_is_scored_on_every_origin() {
        let mut lines = Vec::new();
        let results = run(&record(), &settings(), &mut |l| lines.push(l.to_string())).unwrap();
        assert_eq!(lines.len(), 2);
        assert!(lines[0].contains("prophet-daily-ar") && lines[0].contains("prophet-hourly"));
        // 2 windows × 10 origins, 5 of them at 00:00 per window.
        let sources = [
            Source::Model(ScenarioModel::ProphetDailyAr),
            Source::Model(ScenarioModel::ProphetHourly),
            Source::Climatology,
            Source::Persistence,
        ];
        for source in sources {
            let all = &results.tallies[&(source, Origins::All, Target::Mean24)];
            assert_eq!(all.n, 20, "{source:?}");
            assert_eq!(
                results.tallies[&(source, Origins::Midnight, Target::Mean24)].n,
                10
            );
            assert_eq!(
                results.tallies[&(source, Origins::All, Target::Hourly)].n,
                20 * 30
            );
            assert_eq!(
                results.tallies[&(source, Origins::All, Target::Lead(30))].n,
                20
            );
            let summary = all.summary();
            assert!(summary.crps.is_finite() && summary.crps >= 0.0);
            if source == Source::Persistence {
                assert!(summary.coverage.is_nan());
                // A point forecast's CRPS is its absolute error.
                assert!((summary.crps - summary.mae).abs() < 1e-9);
            } else {
                assert!(
                    (summary.coverage + summary.below_p10 + summary.above_p90 - 1.0).abs() < 1e-12
                );
                assert!(
                    (summary.pit_coverage + summary.pit_below + summary.pit_above - 1.0).abs()
                        < 1e-12
                );
            }
        }
        assert_eq!(results.mean24.len(), 4 * 20);
        // The 1994 window's climatology leaves 1994 out but 1993 in; 1993's leaves itself out.
        let again = run(&record(), &settings(), &mut |_| {}).unwrap();
        let key = |r: &VerifyResults| -> Vec<(String, usize, u64, u64)> {
            r.mean24
                .iter()
                .map(|c| {
                    (
                        c.source.clone(),
                        c.origin_h,
                        c.crps.to_bits(),
                        c.p90.to_bits(),
                    )
                })
                .collect()
        };
        assert!(key(&again) == key(&results), "a run is reproducible");
    }

    #[test]
    fn persistence_is_the_last_days_mean() {
        let rec = record();
        let w = window(&rec, 1994, &settings()).unwrap();
        let dec31 = rec
            .inflow_m3s
            .on(NaiveDate::from_ymd_opt(1993, 12, 31).unwrap())
            .unwrap();
        let jan1 = rec
            .inflow_m3s
            .on(NaiveDate::from_ymd_opt(1994, 1, 1).unwrap())
            .unwrap();
        assert!((w.last_day_mean(0) - dec31).abs() < 1e-9);
        assert!((w.last_day_mean(6) - (18.0 * dec31 + 6.0 * jan1) / 24.0).abs() < 1e-9);
        assert_eq!(w.value(0), jan1);
        assert_eq!(w.history.len(), 365);
    }

    #[test]
    fn bad_settings_and_uncovered_windows_are_refused() {
        let rec = record();
        let run_with = |s: VerifySettings| run(&rec, &s, &mut |_| {}).unwrap_err().to_string();
        assert!(run_with(VerifySettings {
            years: vec![1990],
            ..settings()
        })
        .contains("does not cover"));
        assert!(run_with(VerifySettings {
            horizon_h: 0,
            ..settings()
        })
        .contains("--horizon"));
        assert!(run_with(VerifySettings {
            scenarios: 1,
            ..settings()
        })
        .contains("--scenarios"));
        assert!(run_with(VerifySettings {
            models: vec![],
            ..settings()
        })
        .contains("no scenario models"));
    }
}
