use chrono::NaiveDate;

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
        months: vec![1, 7],
        climatology_years: vec![1990, 1991, 1992, 1993, 1995],
        seasonal_years: vec![1990, 1991, 1992, 1993, 1994, 1995],
        models: ScenarioModel::ALL.to_vec(),
        scenario_count: 50,
        horizon_h: 24,
        horizon_days: 3,
        lead_days: vec![1, 2, 4],
        origin_step_h: 12,
        window_days: Some(5),
        path_seed: 1,
        daily: DailyArOptions::default(),
        seasonal: SeasonalOptions {
            ar_order: 5,
            ..SeasonalOptions::default()
        },
        hourly: ForecasterOptions::default(),
    }
}

const SOURCES: [Source; 5] = [
    Source::Model(ScenarioModel::ProphetDailyAr),
    Source::Model(ScenarioModel::ProphetHourly),
    Source::Climatology,
    Source::Persistence,
    Source::LastHour,
];

#[test]
fn every_source_is_scored_on_every_origin_and_lead() {
    let mut lines = Vec::new();
    let results = run(&record(), &settings(), &mut |l| lines.push(l.to_string())).unwrap();
    assert_eq!(lines.len(), 4);
    assert!(lines[0].contains("1993-01") && lines[0].contains("prophet-hourly"));
    assert_eq!(results.windows, 4);
    // 4 windows × 10 origins, 5 of them at 00:00 per window.
    for source in SOURCES {
        let all = &results.tallies[&(source, Origins::All, Target::Mean24)];
        assert_eq!(all.n, 40, "{source:?}");
        assert_eq!(
            results.tallies[&(source, Origins::Midnight, Target::Mean24)].n,
            20
        );
        assert_eq!(
            results.tallies[&(source, Origins::All, Target::Hourly)].n,
            40 * 24
        );
        // Hours of days not begun: at 12:00 origins the first 12 lead hours are of the day
        // begun.
        assert_eq!(
            results.tallies[&(source, Origins::All, Target::HourlyAhead)].n,
            40 * 24 - 20 * 12
        );
        let summary = all.summary();
        assert!(summary.crps.is_finite() && summary.crps >= 0.0);
        if source.is_point() {
            assert!(summary.coverage.is_nan());
            // A point forecast's CRPS is its absolute error.
            assert!((summary.crps - summary.mae).abs() < 1e-9);
        } else {
            assert!((summary.coverage + summary.below_p10 + summary.above_p90 - 1.0).abs() < 1e-12);
        }
        // Leads of days: every month, year, lead and quantity; prophet-hourly only to its 24 h.
        for lead in [1, 2, 4] {
            for quantity in DailyQuantity::ALL {
                let tally = results.daily_tally(source, Origins::All, &[1, 7], lead, quantity);
                let expected = if source == Source::Model(ScenarioModel::ProphetHourly) && lead > 1
                {
                    0
                } else {
                    40
                };
                assert_eq!(tally.n, expected, "{source:?} {lead} {quantity:?}");
                let midnight = results.daily_tally(source, Origins::Midnight, &[7], lead, quantity);
                assert_eq!(midnight.n, expected / 4, "{source:?} {lead} {quantity:?}");
            }
        }
    }
    // Lead 1 day: its day and its cumulative mean are the same forecast, the 24-hour mean.
    let daily = Source::Model(ScenarioModel::ProphetDailyAr);
    let day = results.daily_tally(daily, Origins::All, &[1, 7], 1, DailyQuantity::Day);
    let cumulative =
        results.daily_tally(daily, Origins::All, &[1, 7], 1, DailyQuantity::Cumulative);
    let mean24 = &results.tallies[&(daily, Origins::All, Target::Mean24)];
    assert!((day.summary().crps - mean24.summary().crps).abs() < 1e-9);
    assert!((cumulative.summary().mae - mean24.summary().mae).abs() < 1e-9);
    assert_eq!(results.mean24.len(), 5 * 40);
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
fn persistence_is_the_last_day_and_the_last_hour() {
    let rec = record();
    let w = window(&rec, 1994, 1, &settings()).unwrap();
    let on = |y, m, d| {
        rec.inflow_m3s
            .on(NaiveDate::from_ymd_opt(y, m, d).unwrap())
            .unwrap()
    };
    let (dec31, jan1) = (on(1993, 12, 31), on(1994, 1, 1));
    assert!((w.last_day_mean(0) - dec31).abs() < 1e-9);
    assert!((w.last_day_mean(6) - (18.0 * dec31 + 6.0 * jan1) / 24.0).abs() < 1e-9);
    assert_eq!(w.last_hour(0), dec31);
    assert_eq!(w.last_hour(6), jan1);
    assert_eq!(w.value(0), jan1);
    assert_eq!(w.history.len(), 365);
    // A July window: the history is the year before 1 July.
    let july = window(&rec, 1994, 7, &settings()).unwrap();
    assert_eq!(july.history.len(), 365);
    assert_eq!(july.value(0), on(1994, 7, 1));
    assert!((july.block_mean(12) - (on(1994, 7, 1) + on(1994, 7, 2)) / 2.0).abs() < 1e-9);
}

#[test]
fn the_climatology_leaves_the_window_year_out_and_reads_consecutive_days() {
    let rec = record();
    let s = settings();
    let w = window(&rec, 1993, 7, &s).unwrap();
    let years: Vec<i32> = s
        .climatology_years
        .iter()
        .copied()
        .filter(|&y| y != 1993)
        .collect();
    let paths = climatology_paths(&rec, &years, &w, 30, s.span_h()).unwrap();
    assert_eq!(paths.members.len(), 4);
    // Origin 06:00 of 2 July: member 0 (1990) reads 2 July 1990 on.
    let on = |y, m, d| {
        rec.inflow_m3s
            .on(NaiveDate::from_ymd_opt(y, m, d).unwrap())
            .unwrap()
    };
    assert_eq!(paths.value(0, 0), on(1990, 7, 2));
    assert_eq!(paths.value(0, 18), on(1990, 7, 3));
    let block = paths.block_mean(0, 0);
    assert!((block - (18.0 * on(1990, 7, 2) + 6.0 * on(1990, 7, 3)) / 24.0).abs() < 1e-9);
}

#[test]
fn leads_past_the_end_of_the_record_are_counted_and_left_out() {
    let s = VerifySettings {
        years: vec![1995],
        months: vec![12],
        models: vec![ScenarioModel::ProphetDailyAr],
        window_days: None,
        ..settings()
    };
    let results = run(&record(), &s, &mut |_| {}).unwrap();
    assert!(results.beyond_record > 0);
    let daily = Source::Model(ScenarioModel::ProphetDailyAr);
    let four = results.daily_tally(daily, Origins::All, &[12], 4, DailyQuantity::Day);
    let one = results.daily_tally(daily, Origins::All, &[12], 1, DailyQuantity::Day);
    // 62 origins; the last 7 (lead 4) and 1 (lead 1) reach past 31 December 1995.
    assert_eq!(one.n, 62 - 1);
    assert_eq!(four.n, 62 - 7);
}

#[test]
fn the_partial_day_switch_reaches_the_model() {
    let hold = run(&record(), &settings(), &mut |_| {}).unwrap();
    let ignore = run(
        &record(),
        &VerifySettings {
            daily: DailyArOptions {
                partial_day: crate::forecast::PartialDayUse::Ignore,
                ..DailyArOptions::default()
            },
            ..settings()
        },
        &mut |_| {},
    )
    .unwrap();
    let daily = Source::Model(ScenarioModel::ProphetDailyAr);
    let crps = |r: &VerifyResults, origins| r.tallies[&(daily, origins, Target::Mean24)].summary();
    // At 00:00 no hour is begun: the same forecasts; at 12:00 they differ.
    assert_eq!(
        crps(&hold, Origins::Midnight).crps,
        crps(&ignore, Origins::Midnight).crps
    );
    assert_ne!(
        crps(&hold, Origins::All).crps,
        crps(&ignore, Origins::All).crps
    );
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
        horizon_h: 30,
        ..settings()
    })
    .contains("whole days"));
    assert!(run_with(VerifySettings {
        lead_days: vec![9],
        ..settings()
    })
    .contains("--lead-days"));
    assert!(run_with(VerifySettings {
        scenario_count: 1,
        ..settings()
    })
    .contains("--scenario-count"));
    assert!(run_with(VerifySettings {
        scenario_count: MAX_SCENARIO_COUNT + 1,
        ..settings()
    })
    .contains("--scenario-count"));
    assert!(run_with(VerifySettings {
        months: vec![13],
        ..settings()
    })
    .contains("--months"));
    assert!(run_with(VerifySettings {
        models: vec![],
        ..settings()
    })
    .contains("no scenario models"));
}
