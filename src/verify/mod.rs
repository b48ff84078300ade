//! Forecast verification of the scenario models on the Lake Como record (`lario verify`,
//! docs/scenarios.md).
//!
//! Windows start on the first day of each verified month of each verified year (by default
//! every month of the record's test years) and last the month (or `window_days`). For each
//! window the models start from the year of the record before its first day (the paper's
//! one-year training window W₀) and take the record's daily values held for each hour, one
//! hour at a time, as the controller does in closed loop. Every `origin_step_h` hours they
//! give K paths over a multi-resolution horizon (H hours, then D days: `prophet-hourly` stays
//! at the H hours of the paper), scored against what happened:
//!
//! * each lead hour 1..H, the hours pooled, the hours of days not yet begun at the origin, and
//!   the mean of the first 24 hours;
//! * for each lead of `lead_days` days, by month: the mean inflow of that lead's day (the 24
//!   hours from `origin + 24 (L − 1)` h) and the mean over the lead's days 1..L (the lead's
//!   cumulative volume divided by its duration).
//!
//! Every score is kept for all origins and for the origins at 00:00 (no hour of the day
//! observed: the hold of the daily record tells a model nothing there), which the report
//! gives first. References: the **climatology** ensemble (the same calendar days in each
//! climatology year, the window's own year left out), and two point forecasts whose CRPS is
//! their absolute error: **persistence** of the last observed day (the mean of the last 24
//! hours) and of the last observed hour. [`scores`] defines CRPS, PIT and the band; [`targets`]
//! reads the committed targets and judges them.

pub mod cli;
pub mod low_flow;
pub mod report;
pub mod scores;
pub mod targets;
mod window;

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::data::LakeRecord;
use crate::forecast::{
    DailyArOptions, ForecastError, ForecasterOptions, Horizon, InflowModel, InflowModelSettings,
    ScenarioModel, SeasonalModel, SeasonalOptions,
};
use low_flow::{season_of, RecordLowFlow, TailTally, LOW_FLOW_LEADS};
use scores::{score, CaseScore, Tally};
use window::{climatology_paths, hour_start_s, window, ClimatologyPaths, Window};

/// Seconds per hour.
const HOUR_S: f64 = 3600.0;

/// The most paths per forecast `lario verify` takes.
pub const MAX_SCENARIO_COUNT: usize = 100_000;

/// What `lario verify` computes.
#[derive(Debug, Clone, PartialEq)]
pub struct VerifySettings {
    /// Years whose windows are verified.
    pub years: Vec<i32>,
    /// Months whose windows are verified (1–12).
    pub months: Vec<u32>,
    /// Years the climatology ensemble draws from (the window's own year is left out).
    pub climatology_years: Vec<i32>,
    /// Years the seasonal model of `prophet-daily-ar`'s daily steps is fitted on (the window's
    /// own year is left out).
    pub seasonal_years: Vec<i32>,
    /// The scenario models verified.
    pub models: Vec<ScenarioModel>,
    /// Paths per forecast (K).
    pub scenario_count: usize,
    /// Hourly steps of the horizon (H).
    pub horizon_h: usize,
    /// Daily steps after them (D; `prophet-hourly` has none).
    pub horizon_days: usize,
    /// Leads verified on daily means, days.
    pub lead_days: Vec<usize>,
    /// Hours between forecast origins.
    pub origin_step_h: usize,
    /// Length of each window in days (None: its month).
    pub window_days: Option<usize>,
    /// Seed of the paths.
    pub path_seed: u64,
    /// Options of `prophet-daily-ar`.
    pub daily: DailyArOptions,
    /// Options of its seasonal model.
    pub seasonal: SeasonalOptions,
    /// Options of `prophet-hourly` (its refit interval is set to the origin step: an exact-MAP
    /// refit at each origin is the hourly refits' result).
    pub hourly: ForecasterOptions,
}

impl VerifySettings {
    /// Hours from an origin to the end of the longest horizon.
    pub fn span_h(&self) -> usize {
        self.horizon_h + 24 * self.horizon_days
    }

    /// The horizon of `model`.
    pub fn horizon(&self, model: ScenarioModel) -> Horizon {
        let days = match model {
            ScenarioModel::ProphetHourly => 0,
            ScenarioModel::ProphetDailyAr => self.horizon_days,
        };
        Horizon::new(self.horizon_h, HOUR_S, days)
    }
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
    /// The last hour's value.
    LastHour,
}

impl Source {
    /// The name in the outputs.
    pub fn name(self) -> &'static str {
        match self {
            Source::Model(m) => m.name(),
            Source::Climatology => "climatology",
            Source::Persistence => "persistence",
            Source::LastHour => "last-hour",
        }
    }

    /// A point forecast (no band, no PIT).
    pub fn is_point(self) -> bool {
        matches!(self, Source::Persistence | Source::LastHour)
    }
}

/// Which origins a tally holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Origins {
    /// Origins at 00:00 (no hour of the day observed yet).
    Midnight,
    /// Every origin.
    All,
}

impl Origins {
    /// The name in the outputs.
    pub fn name(self) -> &'static str {
        match self {
            Origins::All => "all",
            Origins::Midnight => "00:00",
        }
    }

    /// The origins of a name.
    pub fn from_name(name: &str) -> Option<Origins> {
        [Origins::Midnight, Origins::All]
            .into_iter()
            .find(|o| o.name() == name)
    }
}

/// What is forecast, over the hourly part.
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
    /// The name in the outputs: `mean24`, `hourly`, `hourly-ahead`, `lead-01` … `lead-48`.
    pub fn name(self) -> String {
        match self {
            Target::Mean24 => "mean24".into(),
            Target::Hourly => "hourly".into(),
            Target::HourlyAhead => "hourly-ahead".into(),
            Target::Lead(h) => format!("lead-{h:02}"),
        }
    }
}

/// What is forecast at a lead of days.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DailyQuantity {
    /// The mean inflow of the lead's day.
    Day,
    /// The mean inflow over the lead's days 1..L (its cumulative volume / duration).
    Cumulative,
}

impl DailyQuantity {
    /// Both.
    pub const ALL: [DailyQuantity; 2] = [DailyQuantity::Day, DailyQuantity::Cumulative];

    /// The name in the outputs: `day`, `cumulative`.
    pub fn name(self) -> &'static str {
        match self {
            DailyQuantity::Day => "day",
            DailyQuantity::Cumulative => "cumulative",
        }
    }

    /// The quantity of a name.
    pub fn from_name(name: &str) -> Option<DailyQuantity> {
        DailyQuantity::ALL.into_iter().find(|q| q.name() == name)
    }
}

/// The tally of one source's forecasts at one lead of days, in one month of one year.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct DailyKey {
    /// The forecast's source.
    pub source: Source,
    /// Which origins.
    pub origins: Origins,
    /// The window's month.
    pub month: u32,
    /// The window's year.
    pub year: i32,
    /// Lead, days.
    pub lead_days: usize,
    /// Day or cumulative.
    pub quantity: DailyQuantity,
}

/// One forecast of the 24-hour mean inflow, for plots and inspection.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mean24Case {
    /// The forecast's source.
    pub source: String,
    /// Window year.
    pub year: i32,
    /// Window month.
    pub month: u32,
    /// Hours from the window's first day 00:00.
    pub origin_h: usize,
    /// What happened.
    pub truth: f64,
    /// Ensemble mean.
    pub mean: f64,
    /// 10th percentile.
    pub p10: f64,
    /// 90th percentile.
    pub p90: f64,
    /// PIT (NaN for a point forecast).
    pub pit: f64,
    /// CRPS.
    pub crps: f64,
}

/// Everything a verification run produced.
#[derive(Debug, Clone, Default)]
pub struct VerifyResults {
    /// Score sums of the hourly part by source, origins and target (every window pooled).
    pub tallies: BTreeMap<(Source, Origins, Target), Tally>,
    /// Score sums at leads of days, by source, origins, month, year, lead and quantity.
    pub daily: BTreeMap<DailyKey, Tally>,
    /// The 24-hour mean forecasts, case by case.
    pub mean24: Vec<Mean24Case>,
    /// Wall time per scenario model, summed over the windows \[s\].
    pub model_time_s: BTreeMap<ScenarioModel, f64>,
    /// Windows verified.
    pub windows: usize,
    /// Forecasts of a lead of days left out because the record ends before the lead does.
    pub beyond_record: usize,
    /// The lower tail of the cumulative means of 7 and 30 days at 00:00 origins, by source,
    /// season and lead.
    pub low_tail: BTreeMap<(Source, usize, usize), TailTally>,
    /// The record's low flows by season and lead (the climatology years).
    pub record_low_flows: Vec<(usize, usize, RecordLowFlow)>,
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

    fn add_daily(&mut self, key: DailyKey, midnight: bool, case: &CaseScore) {
        for origins in [Origins::All, Origins::Midnight] {
            if origins == Origins::Midnight && !midnight {
                continue;
            }
            self.daily
                .entry(DailyKey { origins, ..key })
                .or_default()
                .add(case);
        }
    }

    /// The tally of a source at a lead of days over the given months and every year.
    pub fn daily_tally(
        &self,
        source: Source,
        origins: Origins,
        months: &[u32],
        lead_days: usize,
        quantity: DailyQuantity,
    ) -> Tally {
        let mut total = Tally::default();
        for (key, tally) in &self.daily {
            if key.source == source
                && key.origins == origins
                && key.lead_days == lead_days
                && key.quantity == quantity
                && months.contains(&key.month)
            {
                total.merge(tally);
            }
        }
        total
    }
}

/// Why a verification cannot run.
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    /// A setting is out of range or the record does not cover a window.
    #[error("{0}")]
    Input(String),
    /// A model failed on a window.
    #[error("{model} on the {year}-{month:02} window: {source}")]
    Model {
        /// The model.
        model: ScenarioModel,
        /// The window's year.
        year: i32,
        /// The window's month.
        month: u32,
        /// What went wrong.
        source: ForecastError,
    },
}

/// The seed of the paths of one forecast.
fn case_seed(seed: u64, year: i32, month: u32, origin_h: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add((year as u64) << 24)
        .wrapping_add((month as u64) << 16)
        .wrapping_add(origin_h as u64)
}

/// The members of a forecast at an origin: K paths of a model, the climatology's years, or a
/// point forecast, each with its values by lead hour and by block of 24 hours.
enum Members<'a> {
    /// Paths, path after path, over `horizon`.
    Paths { values: &'a [f64], horizon: Horizon },
    /// The climatology ensemble.
    Climatology(&'a ClimatologyPaths),
    /// One value at every lead.
    Point(f64),
}

impl Members<'_> {
    fn count(&self) -> usize {
        match self {
            Members::Paths { values, horizon } => values.len() / horizon.len(),
            Members::Climatology(c) => c.members.len(),
            Members::Point(_) => 1,
        }
    }

    /// Hours of lead covered (by hour).
    fn hours(&self) -> Option<usize> {
        match self {
            Members::Paths { horizon, .. } => Some(horizon.steps),
            _ => None,
        }
    }

    /// Member m's value at lead hour `lead` (0-based), within the hourly part.
    fn hour(&self, m: usize, lead: usize) -> f64 {
        match self {
            Members::Paths { values, horizon } => values[m * horizon.len() + lead],
            Members::Climatology(c) => c.value(m, lead),
            Members::Point(v) => *v,
        }
    }

    /// Member m's mean over lead hours `[24 (l − 1), 24 l)`, if its horizon reaches it.
    fn block(&self, m: usize, l: usize) -> Option<f64> {
        match self {
            Members::Paths { values, horizon } => {
                let path = &values[m * horizon.len()..(m + 1) * horizon.len()];
                if 24 * l <= horizon.steps {
                    Some(path[24 * (l - 1)..24 * l].iter().sum::<f64>() / 24.0)
                } else if horizon.steps % 24 == 0 && l - horizon.steps / 24 <= horizon.days {
                    Some(path[horizon.steps + l - horizon.steps / 24 - 1])
                } else {
                    None
                }
            }
            Members::Climatology(c) => Some(c.block_mean(m, 24 * (l - 1))),
            Members::Point(v) => Some(*v),
        }
    }
}

/// Where a forecast is scored.
struct Case<'a> {
    window: &'a Window,
    origin_h: usize,
    source: Source,
}

/// Scores one forecast's members at one origin on every target.
fn score_members(
    results: &mut VerifyResults,
    settings: &VerifySettings,
    case: &Case,
    members: &Members,
    rng: &mut StdRng,
) {
    let (window, origin_h, source) = (case.window, case.origin_h, case.source);
    let midnight = origin_h % 24 == 0;
    let count = members.count();
    let hours = members.hours().unwrap_or(settings.horizon_h);
    let mut values = Vec::with_capacity(count);
    for lead in 0..hours.min(settings.horizon_h) {
        if !window.covers(origin_h + lead + 1) {
            break;
        }
        values.clear();
        values.extend((0..count).map(|m| members.hour(m, lead)));
        let scored = score(&mut values, window.value(origin_h + lead), rng.random());
        results.add(source, midnight, Target::Lead(lead + 1), &scored);
        results.add(source, midnight, Target::Hourly, &scored);
        let day_begun = !midnight && (origin_h + lead) / 24 == origin_h / 24;
        if !day_begun {
            results.add(source, midnight, Target::HourlyAhead, &scored);
        }
    }
    if hours >= 24 && window.covers(origin_h + 24) {
        values.clear();
        values.extend((0..count).filter_map(|m| members.block(m, 1)));
        let truth = window.block_mean(origin_h);
        let scored = score(&mut values, truth, rng.random());
        results.add(source, midnight, Target::Mean24, &scored);
        results.mean24.push(Mean24Case {
            source: source.name().into(),
            year: window.year,
            month: window.month,
            origin_h,
            truth,
            mean: scored.mean,
            p10: scored.p10,
            p90: scored.p90,
            pit: scored.pit,
            crps: scored.crps,
        });
    }
    // Leads of days: the mean of each block of 24 hours, and their running mean.
    let longest = settings.lead_days.iter().copied().max().unwrap_or(0);
    let mut blocks: Vec<Vec<f64>> = vec![Vec::with_capacity(longest); count];
    let mut truths = Vec::with_capacity(longest);
    for l in 1..=longest {
        if !window.covers(origin_h + 24 * l) {
            break;
        }
        let block: Option<Vec<f64>> = (0..count).map(|m| members.block(m, l)).collect();
        let Some(block) = block else { break };
        for (path, v) in blocks.iter_mut().zip(block) {
            path.push(v);
        }
        truths.push(window.block_mean(origin_h + 24 * (l - 1)));
    }
    for &lead_days in &settings.lead_days {
        if lead_days > truths.len() {
            if source == Source::Climatology && !window.covers(origin_h + 24 * lead_days) {
                results.beyond_record += 1;
            }
            continue;
        }
        for quantity in DailyQuantity::ALL {
            let truth = match quantity {
                DailyQuantity::Day => truths[lead_days - 1],
                DailyQuantity::Cumulative => {
                    truths[..lead_days].iter().sum::<f64>() / lead_days as f64
                }
            };
            values.clear();
            values.extend(blocks.iter().map(|path| match quantity {
                DailyQuantity::Day => path[lead_days - 1],
                DailyQuantity::Cumulative => {
                    path[..lead_days].iter().sum::<f64>() / lead_days as f64
                }
            }));
            let low_tail = midnight
                && !source.is_point()
                && quantity == DailyQuantity::Cumulative
                && LOW_FLOW_LEADS.contains(&lead_days);
            let drawn = if low_tail { values.clone() } else { Vec::new() };
            let scored = score(&mut values, truth, rng.random());
            if low_tail {
                results
                    .low_tail
                    .entry((source, season_of(window.month), lead_days))
                    .or_default()
                    .add(&drawn, &values, truth);
            }
            let key = DailyKey {
                source,
                origins: Origins::All,
                month: window.month,
                year: window.year,
                lead_days,
                quantity,
            };
            results.add_daily(key, midnight, &scored);
        }
    }
}

/// The seasonal models, one per set of years (the window's year left out), fitted once.
struct SeasonalCache {
    fitted: BTreeMap<Vec<i32>, Arc<SeasonalModel>>,
}

impl SeasonalCache {
    fn get(
        &mut self,
        record: &LakeRecord,
        settings: &VerifySettings,
        year: i32,
    ) -> Result<Arc<SeasonalModel>, VerifyError> {
        let years: Vec<i32> = settings
            .seasonal_years
            .iter()
            .copied()
            .filter(|&y| y != year)
            .collect();
        if let Some(model) = self.fitted.get(&years) {
            return Ok(Arc::clone(model));
        }
        let model = SeasonalModel::fit(&record.inflow_m3s, &years, settings.seasonal.clone())
            .map_err(|e| VerifyError::Input(format!("the seasonal model: {e}")))?;
        let model = Arc::new(model);
        self.fitted.insert(years, Arc::clone(&model));
        Ok(model)
    }
}

/// Runs one model over a window's origins.
fn run_model(
    results: &mut VerifyResults,
    settings: &VerifySettings,
    window: &Window,
    origins: &[usize],
    model_settings: &InflowModelSettings,
) -> Result<(), ForecastError> {
    let model = model_settings.model;
    let horizon = settings.horizon(model);
    let mut fitted = InflowModel::fit(model_settings, window.history.clone(), HOUR_S)?;
    let mut rng = StdRng::seed_from_u64(case_seed(
        settings.path_seed,
        window.year,
        window.month,
        usize::MAX,
    ));
    let mut observed = 0;
    for &origin_h in origins {
        while observed < origin_h {
            fitted.observe(
                hour_start_s(window, observed),
                HOUR_S,
                window.value(observed),
            )?;
            observed += 1;
        }
        let paths = fitted.scenarios_over(
            hour_start_s(window, origin_h),
            &horizon,
            settings.scenario_count,
            case_seed(settings.path_seed, window.year, window.month, origin_h),
        )?;
        let case = Case {
            window,
            origin_h,
            source: Source::Model(model),
        };
        let members = Members::Paths {
            values: &paths,
            horizon,
        };
        score_members(results, settings, &case, &members, &mut rng);
    }
    Ok(())
}

/// Scores the references over a window's origins.
fn run_references(
    results: &mut VerifyResults,
    record: &LakeRecord,
    settings: &VerifySettings,
    window: &Window,
    origins: &[usize],
) -> Result<(), VerifyError> {
    let years: Vec<i32> = settings
        .climatology_years
        .iter()
        .copied()
        .filter(|&y| y != window.year)
        .collect();
    let mut rng = StdRng::seed_from_u64(case_seed(
        settings.path_seed ^ 1,
        window.year,
        window.month,
        usize::MAX,
    ));
    for &origin_h in origins {
        let climatology = climatology_paths(record, &years, window, origin_h, settings.span_h())?;
        for (source, members) in [
            (Source::Climatology, Members::Climatology(&climatology)),
            (
                Source::Persistence,
                Members::Point(window.last_day_mean(origin_h)),
            ),
            (Source::LastHour, Members::Point(window.last_hour(origin_h))),
        ] {
            let case = Case {
                window,
                origin_h,
                source,
            };
            score_members(results, settings, &case, &members, &mut rng);
        }
    }
    Ok(())
}

/// Runs the verification; `progress` gets one line per window.
pub fn run(
    record: &LakeRecord,
    settings: &VerifySettings,
    progress: &mut dyn FnMut(&str),
) -> Result<VerifyResults, VerifyError> {
    check(settings)?;
    let mut results = VerifyResults {
        record_low_flows: low_flow::record_low_flows(record, &settings.climatology_years),
        ..VerifyResults::default()
    };
    let mut seasonal = SeasonalCache {
        fitted: BTreeMap::new(),
    };
    let count = settings.years.len() * settings.months.len();
    for (index, (&year, &month)) in settings
        .years
        .iter()
        .flat_map(|y| settings.months.iter().map(move |m| (y, m)))
        .enumerate()
    {
        let window = window(record, year, month, settings)?;
        let origins: Vec<usize> = (0..window.hours).step_by(settings.origin_step_h).collect();
        let mut line = format!(
            "verify: window {year}-{month:02} ({} of {count})",
            index + 1
        );
        for &model in &settings.models {
            let clock = Instant::now();
            let model_settings = InflowModelSettings {
                model,
                hourly: ForecasterOptions {
                    retrain_interval: settings.origin_step_h,
                    ..settings.hourly.clone()
                },
                daily: settings.daily.clone(),
                seasonal: (model == ScenarioModel::ProphetDailyAr && settings.horizon_days > 0)
                    .then(|| seasonal.get(record, settings, year))
                    .transpose()?,
            };
            run_model(&mut results, settings, &window, &origins, &model_settings).map_err(
                |source| VerifyError::Model {
                    model,
                    year,
                    month,
                    source,
                },
            )?;
            let elapsed = clock.elapsed().as_secs_f64();
            *results.model_time_s.entry(model).or_default() += elapsed;
            line += &format!(", {model} {elapsed:.1} s");
        }
        run_references(&mut results, record, settings, &window, &origins)?;
        results.windows += 1;
        progress(&line);
    }
    Ok(results)
}

fn check(settings: &VerifySettings) -> Result<(), VerifyError> {
    let bad = |m: String| Err(VerifyError::Input(m));
    if settings.years.is_empty() {
        return bad("no verification years".into());
    }
    if settings.months.is_empty() || settings.months.iter().any(|m| !(1..=12).contains(m)) {
        return bad(format!(
            "--months must list months 1 to 12 (got {:?})",
            settings.months
        ));
    }
    if settings.models.is_empty() {
        return bad("no scenario models".into());
    }
    if !(2..=MAX_SCENARIO_COUNT).contains(&settings.scenario_count) {
        return bad(format!(
            "--scenario-count must be 2 to {MAX_SCENARIO_COUNT} (got {})",
            settings.scenario_count
        ));
    }
    if !(1..=crate::controller::HORIZON_MAX).contains(&settings.horizon_h) {
        return bad(format!(
            "--horizon must be 1 to {} (got {})",
            crate::controller::HORIZON_MAX,
            settings.horizon_h
        ));
    }
    if settings.horizon_days > crate::forecast::horizon::MAX_HORIZON_DAYS {
        return bad(format!(
            "--horizon-days must be 0 to {} (got {})",
            crate::forecast::horizon::MAX_HORIZON_DAYS,
            settings.horizon_days
        ));
    }
    if settings.horizon_days > 0 && settings.horizon_h % 24 != 0 {
        return bad(format!(
            "with daily steps --horizon must be whole days (got {} h)",
            settings.horizon_h
        ));
    }
    let reach = settings.horizon_h / 24 + settings.horizon_days;
    if settings
        .lead_days
        .iter()
        .any(|&l| l == 0 || l > reach.max(1))
    {
        return bad(format!(
            "--lead-days must be 1 to the horizon's {reach} days (got {:?})",
            settings.lead_days
        ));
    }
    if settings.origin_step_h == 0 {
        return bad("--origin-step must be >= 1 hour".into());
    }
    if settings
        .window_days
        .is_some_and(|d| !(1..=366).contains(&d))
    {
        return bad(format!(
            "--window-days must be 1 to 366 (got {:?})",
            settings.window_days
        ));
    }
    if settings.climatology_years.len() < 2 {
        return bad("the climatology needs at least 2 years".into());
    }
    if settings.horizon_days > 0
        && settings.models.contains(&ScenarioModel::ProphetDailyAr)
        && settings.seasonal_years.len() < 2
    {
        return bad("the seasonal model needs at least 2 years".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests;
