//! The markdown report of `lario verify` (docs/scenarios.md explains the columns). The scores
//! at origins with no hour of the day observed come first, then the tables by month and lead,
//! the targets, and the scores of every origin.

use std::fmt::Write as _;

use super::low_flow::{self, LowFlowRow};
use super::scores::Summary;
use super::targets::Outcome;
use super::{DailyQuantity, Origins, Source, Target, VerifyResults, VerifySettings};
use crate::forecast::ScenarioModel;

/// `value` with `digits` decimals, `-` for NaN.
pub fn fmt(value: f64, digits: usize) -> String {
    if value.is_nan() {
        "-".into()
    } else {
        format!("{value:.digits$}")
    }
}

/// A share as a percentage, `-` for NaN.
pub fn pct(value: f64) -> String {
    if value.is_nan() {
        "-".into()
    } else {
        format!("{:.1} %", 100.0 * value)
    }
}

/// The sources of a run: the models, then the references.
pub fn sources(settings: &VerifySettings) -> Vec<Source> {
    let mut all: Vec<Source> = settings.models.iter().map(|&m| Source::Model(m)).collect();
    all.extend([Source::Climatology, Source::Persistence, Source::LastHour]);
    all
}

/// The summary of a source's hourly-part target.
pub fn summary(
    results: &VerifyResults,
    source: Source,
    origins: Origins,
    target: Target,
) -> Summary {
    results
        .tallies
        .get(&(source, origins, target))
        .cloned()
        .unwrap_or_default()
        .summary()
}

const MONTHS: [&str; 12] = [
    "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
];

fn settings_lines(text: &mut String, settings: &VerifySettings, results: &VerifyResults) {
    let years = settings
        .years
        .iter()
        .map(|y| y.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let months = settings
        .months
        .iter()
        .map(|&m| MONTHS[m as usize - 1])
        .collect::<Vec<_>>()
        .join(", ");
    let _ = writeln!(
        text,
        "- Windows: {} from the first of each month ({months}) of {years}: {} windows; origins \
         every {} h; K = {} paths over {} hourly steps then {} daily steps (prophet-hourly: the \
         hourly steps only). Each model starts from the year of the record before the window's \
         first day and takes the record's daily values held hourly, one hour at a time.",
        match settings.window_days {
            Some(d) => format!("{d} days"),
            None => "the month".into(),
        },
        results.windows,
        settings.origin_step_h,
        settings.scenario_count,
        settings.horizon_h,
        settings.horizon_days
    );
    let _ = writeln!(
        text,
        "- References: climatology, the same calendar days in each of the {} climatology years \
         (the window's own year left out); persistence, the mean of the last 24 observed hours; \
         last-hour, the last observed hour (point forecasts: CRPS = absolute error).",
        settings.climatology_years.len()
    );
    let d = &settings.daily;
    let _ = writeln!(
        text,
        "- prophet-daily-ar: AR({}), error-model window {}, local level over the last {} days, \
         innovations scaled by {} (smoothing {}), weekly seasonality {:?}, partial_day = {}; \
         its daily steps from the seasonal model fitted on {} years (the window's year left \
         out): AR({}) of the normal scores, windows ±{} d (scores), ±{} d (AR, 0 = one AR), \
         ±{} d (innovations), innovation scale {}.",
        d.ar_order,
        if d.fit_window_days == 0 {
            "the whole history".to_string()
        } else {
            format!("{} days", d.fit_window_days)
        },
        d.level_window_days,
        d.innovation_scale,
        d.innovation_smoothing,
        d.log_fit.seasonalities[1],
        d.partial_day.name(),
        settings.seasonal_years.len(),
        settings.seasonal.ar_order,
        settings.seasonal.score_window_days,
        settings.seasonal.ar_window_days,
        settings.seasonal.innovation_window_days,
        settings.seasonal.innovation_scale
    );
    if results.beyond_record > 0 {
        let _ = writeln!(
            text,
            "- {} forecasts of a lead of days were not scored: the record ends before the lead.",
            results.beyond_record
        );
    }
    let _ = writeln!(text);
}

fn hourly_table(
    text: &mut String,
    settings: &VerifySettings,
    results: &VerifyResults,
    title: &str,
    origins: Origins,
    target: Target,
) {
    let clim = summary(results, Source::Climatology, origins, target).crps;
    let hourly = summary(
        results,
        Source::Model(ScenarioModel::ProphetHourly),
        origins,
        target,
    )
    .crps;
    let _ = writeln!(text, "## {title}\n");
    let _ = writeln!(
        text,
        "| source | n | coverage 10-90 % | below p10 | above p90 | on the PIT, ties at random: inside / below / above | CRPS [m3/s] | skill vs climatology | skill vs prophet-hourly | MAE of mean [m3/s] | RMSE | bias |"
    );
    let _ = writeln!(text, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for source in sources(settings) {
        let s = summary(results, source, origins, target);
        if s.n == 0 {
            continue;
        }
        let skill_hourly = if settings.models.contains(&ScenarioModel::ProphetHourly) {
            fmt(1.0 - s.crps / hourly, 3)
        } else {
            "-".into()
        };
        let pit = if s.pit_coverage.is_nan() {
            "-".to_string()
        } else {
            format!(
                "{} / {} / {}",
                pct(s.pit_coverage),
                pct(s.pit_below),
                pct(s.pit_above)
            )
        };
        let _ = writeln!(
            text,
            "| {} | {} | {} | {} | {} | {pit} | {} | {} | {skill_hourly} | {} | {} | {} |",
            source.name(),
            s.n,
            pct(s.coverage),
            pct(s.below_p10),
            pct(s.above_p90),
            fmt(s.crps, 2),
            fmt(1.0 - s.crps / clim, 3),
            fmt(s.mae, 2),
            fmt(s.rmse, 2),
            fmt(s.bias, 2)
        );
    }
    let _ = writeln!(text);
}

/// The table of one model by month (rows) and lead (columns): coverage, the tails and the
/// CRPS skill against climatology.
fn month_lead_table(
    text: &mut String,
    settings: &VerifySettings,
    results: &VerifyResults,
    model: ScenarioModel,
    quantity: DailyQuantity,
) {
    let origins = Origins::Midnight;
    let _ = writeln!(
        text,
        "### {model}: {} by month and lead, origins at 00:00\n",
        match quantity {
            DailyQuantity::Day => "the mean inflow of the lead's day",
            DailyQuantity::Cumulative => "the mean inflow over the lead's days (cumulative volume)",
        }
    );
    let _ = writeln!(
        text,
        "Each cell: coverage of the 10-90 % band (below p10 / above p90), CRPS skill against \
         climatology; n cases.\n"
    );
    let header: Vec<String> = settings
        .lead_days
        .iter()
        .map(|l| format!("{l} d"))
        .collect();
    let _ = writeln!(text, "| month | {} |", header.join(" | "));
    let _ = writeln!(text, "|---|{}", "---|".repeat(header.len()));
    let mut rows: Vec<(String, Vec<u32>)> = settings
        .months
        .iter()
        .map(|&m| (MONTHS[m as usize - 1].to_string(), vec![m]))
        .collect();
    rows.push(("all".into(), settings.months.clone()));
    for (label, months) in rows {
        let cells: Vec<String> = settings
            .lead_days
            .iter()
            .map(|&lead| {
                let s = results
                    .daily_tally(Source::Model(model), origins, &months, lead, quantity)
                    .summary();
                if s.n == 0 {
                    return "-".into();
                }
                let clim = results
                    .daily_tally(Source::Climatology, origins, &months, lead, quantity)
                    .summary();
                format!(
                    "{} ({:.0}/{:.0}), {}; {}",
                    pct(s.coverage),
                    100.0 * s.below_p10,
                    100.0 * s.above_p90,
                    fmt(1.0 - s.crps / clim.crps, 2),
                    s.n
                )
            })
            .collect();
        let _ = writeln!(text, "| {label} | {} |", cells.join(" | "));
    }
    let _ = writeln!(text);
}

/// The references at leads of days, every month pooled, origins at 00:00.
fn references_by_lead(text: &mut String, settings: &VerifySettings, results: &VerifyResults) {
    let _ = writeln!(
        text,
        "### Every source at leads of days, every month pooled, origins at 00:00\n"
    );
    let _ = writeln!(
        text,
        "| source | quantity | {} |",
        settings
            .lead_days
            .iter()
            .map(|l| format!("{l} d: CRPS, skill"))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(text, "|---|---|{}", "---|".repeat(settings.lead_days.len()));
    for quantity in DailyQuantity::ALL {
        for source in sources(settings) {
            let cells: Vec<String> = settings
                .lead_days
                .iter()
                .map(|&lead| {
                    let tally = |s| {
                        results
                            .daily_tally(s, Origins::Midnight, &settings.months, lead, quantity)
                            .summary()
                    };
                    let (s, clim) = (tally(source), tally(Source::Climatology));
                    if s.n == 0 {
                        "-".into()
                    } else {
                        format!("{}, {}", fmt(s.crps, 2), fmt(1.0 - s.crps / clim.crps, 3))
                    }
                })
                .collect();
            let _ = writeln!(
                text,
                "| {} | {} | {} |",
                source.name(),
                quantity.name(),
                cells.join(" | ")
            );
        }
    }
    let _ = writeln!(text);
}

/// The lower-tail rows of every ensemble source.
pub fn low_flow_rows(settings: &VerifySettings, results: &VerifyResults) -> Vec<LowFlowRow> {
    sources(settings)
        .into_iter()
        .filter(|s| !s.is_point())
        .flat_map(|s| low_flow::rows(s, &results.low_tail, &results.record_low_flows))
        .collect()
}

fn low_flow_section(text: &mut String, rows: &[LowFlowRow]) {
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        text,
        "## The lower tail against the record's low flows (origins at 00:00)\n\n\
         The mean inflow over the next 7 and 30 days. Record: the lowest such mean starting in \
         the season in the climatology years, and their 5th percentile. Paths: the first {} \
         paths of every origin of the season pooled. Test: some paths at or below the record's \
         lowest, and at most {:.0} % of the origins' realized means below the paths' own 5th \
         percentile.\n",
        low_flow::KEPT_MEMBERS,
        100.0 * low_flow::MAX_SHARE_BELOW_P5
    );
    let _ = writeln!(
        text,
        "| source | season | lead | record lowest [m3/s] | record p5 | paths p5 | paths p1 | paths lowest | paths at or below the record's lowest | realized below the paths' p5 | origins | |"
    );
    let _ = writeln!(text, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let _ = writeln!(
            text,
            "| {} | {} | {} d | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.source,
            r.season,
            r.lead_days,
            fmt(r.record.lowest, 1),
            fmt(r.record.p5, 1),
            fmt(r.pooled_p5, 1),
            fmt(r.pooled_p1, 1),
            fmt(r.pooled_lowest, 1),
            pct(r.share_at_or_below_record_lowest),
            pct(r.realized_below_p5),
            r.origins,
            if r.pass { "met" } else { "**not met**" }
        );
    }
    let _ = writeln!(text);
}

fn targets_section(text: &mut String, targets_source: &str, outcomes: &[Outcome]) {
    let _ = writeln!(text, "## Targets ({targets_source})\n");
    let _ = writeln!(text, "| target | model | cells passing | |");
    let _ = writeln!(text, "|---|---|---|---|");
    for o in outcomes {
        let _ = writeln!(
            text,
            "| {} | {} | {} of {} | {} |",
            o.target,
            o.model,
            o.passed,
            o.cells.len(),
            if o.pass { "met" } else { "**not met**" }
        );
    }
    let _ = writeln!(text);
    for o in outcomes.iter().filter(|o| !o.pass) {
        let _ = writeln!(text, "- {} ({}): {}", o.target, o.model, o.description);
        if o.cells.is_empty() {
            let _ = writeln!(text, "  - nothing verified");
        }
        for c in o.cells.iter().filter(|c| !c.pass) {
            let _ = writeln!(text, "  - {}: {}", c.label, c.failures.join("; "));
        }
    }
    let _ = writeln!(text);
}

/// The markdown report.
pub fn report_text(
    settings: &VerifySettings,
    results: &VerifyResults,
    targets_source: &str,
    outcomes: &[Outcome],
) -> String {
    let mut text = String::from("# Forecast verification of the scenario models\n\n");
    settings_lines(&mut text, settings, results);
    hourly_table(
        &mut text,
        settings,
        results,
        "24-hour mean inflow, origins at 00:00 (no hour of the day observed)",
        Origins::Midnight,
        Target::Mean24,
    );
    hourly_table(
        &mut text,
        settings,
        results,
        &format!(
            "Hourly inflow in days not yet begun at the origin, leads 1-{} h, every origin",
            settings.horizon_h
        ),
        Origins::All,
        Target::HourlyAhead,
    );
    if !settings.lead_days.is_empty() {
        let _ = writeln!(text, "## Leads of days\n");
        for &model in &settings.models {
            for quantity in DailyQuantity::ALL {
                month_lead_table(&mut text, settings, results, model, quantity);
            }
        }
        references_by_lead(&mut text, settings, results);
    }
    targets_section(&mut text, targets_source, outcomes);
    low_flow_section(&mut text, &low_flow_rows(settings, results));
    hourly_table(
        &mut text,
        settings,
        results,
        "24-hour mean inflow, every origin (a begun day is known under the hold)",
        Origins::All,
        Target::Mean24,
    );
    hourly_table(
        &mut text,
        settings,
        results,
        &format!(
            "Hourly inflow, leads 1-{} h pooled, every origin",
            settings.horizon_h
        ),
        Origins::All,
        Target::Hourly,
    );
    if settings.horizon_h >= 24 {
        hourly_table(
            &mut text,
            settings,
            results,
            "Hourly inflow at lead 24 h, every origin",
            Origins::All,
            Target::Lead(24),
        );
    }
    let _ = writeln!(
        text,
        "## PIT histograms of the 24-hour mean (share per tenth, origins at 00:00)\n"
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
    for source in sources(settings).into_iter().filter(|s| !s.is_point()) {
        let s = summary(results, source, Origins::Midnight, Target::Mean24);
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
