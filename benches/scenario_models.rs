//! One controller step of each scenario model (criterion): the new measurement, the refit it
//! triggers, and K = 380 paths, through `InflowModel` as the controller calls it. Target:
//! ≤ 5 ms per step for both models, and for `prophet-daily-ar` over 24 hourly + 60 daily
//! steps (the horizon of weeks), with its ratio to the present 48-hour step in the same run.
//!
//! The models start from the daily 1999 inflow (the paper's W₀) and have taken the hours of
//! 1 January to 30 March 2000 up to the measured step (the end of the paper's 2160-hour
//! case, the largest history of the loop):
//! * `prophet-daily-ar/refit_and_sample_380x24`: the hour that completes 30 March, so the day
//!   joins the daily history and the model refits (once a day, the worst step);
//! * `prophet-daily-ar/observe_and_sample_380x24`: an hour within the day (no refit);
//! * `prophet-daily-ar/refit_and_sample_380x48`: the refit step over the 48 hours the
//!   verification uses (the present cost the horizon of weeks is compared with);
//! * `prophet-daily-ar/refit_and_sample_380x24h+60d` and `observe_and_sample_380x24h+60d`:
//!   the same steps over 24 hourly then 60 daily steps, the daily ones from the seasonal
//!   model fitted on the record's training years (fitted once, before: it does not change
//!   with the history);
//! * `prophet-hourly/refit_and_sample_380x24`: a new hour and the warm refit on 10 920 rows.
//!
//! After the run it prints the medians of the 60-day steps against the 48-hour one (from
//! criterion's estimates of this run).
//!
//! Data: the Lake Como record (../shared/data/lake_como); without it, lario's synthetic
//! default (reported on stderr).

use std::path::PathBuf;
use std::sync::Arc;

use chrono::NaiveDate;
use criterion::{black_box, BatchSize, Criterion};
use lario::constants::RECORD_TEST_YEARS;
use lario::data::{data_available, data_dir, synthetic, DailySeries, LakeRecord};
use lario::forecast::{
    History, Horizon, InflowModel, InflowModelSettings, ScenarioModel, SeasonalModel,
    SeasonalOptions,
};
use lario::time::epoch_seconds;

const HOUR_S: f64 = 3600.0;
const K: usize = 380;

/// The daily inflow from 1999 to March 2000, and the record the seasonal model is fitted on
/// (its training years).
fn inflow() -> (DailySeries, SeasonalModel) {
    let first = NaiveDate::from_ymd_opt(1999, 1, 1).unwrap();
    let last = NaiveDate::from_ymd_opt(2000, 3, 31).unwrap();
    let dir = data_dir();
    let training: Vec<i32> = (1946..=2010)
        .filter(|y| !RECORD_TEST_YEARS.contains(y))
        .collect();
    let (record, daily) = if data_available(&dir) {
        let record = LakeRecord::load(&dir).expect("Lake Como record");
        let daily = record.inflow_m3s.between(first, last).unwrap();
        (record.inflow_m3s, daily)
    } else {
        eprintln!(
            "no Lake Como data at {}: benchmarking the synthetic default",
            dir.display()
        );
        let start = NaiveDate::from_ymd_opt(1946, 1, 1).unwrap();
        let record = synthetic::synthetic_daily_inflow(start, 23_741, 2000);
        let daily = record.between(first, last).unwrap();
        (record, daily)
    };
    let seasonal =
        SeasonalModel::fit(&record, &training, SeasonalOptions::default()).expect("seasonal");
    (daily, seasonal)
}

/// The model fitted on 1999 with the hours of 2000 before hour `hours` observed.
fn model_after(
    settings: &InflowModelSettings,
    daily: &DailySeries,
    hours: usize,
) -> (InflowModel, f64) {
    let t1999 = epoch_seconds(daily.start.and_hms_opt(0, 0, 0).unwrap());
    let history = History::new(
        (0..365).map(|d| t1999 + d as f64 * 86_400.0).collect(),
        daily.values[..365].to_vec(),
    )
    .unwrap();
    let mut fitted = InflowModel::fit(settings, history, HOUR_S).unwrap();
    let t2000 = t1999 + 365.0 * 86_400.0;
    for h in 0..hours {
        fitted
            .observe(
                t2000 + h as f64 * HOUR_S,
                HOUR_S,
                daily.values[365 + h / 24],
            )
            .unwrap();
    }
    (fitted, t2000)
}

fn step(
    c: &mut Criterion,
    name: &str,
    settings: &InflowModelSettings,
    daily: &DailySeries,
    hours_before: usize,
    horizon: Horizon,
) {
    let (before, t2000) = model_after(settings, daily, hours_before);
    let start_s = t2000 + hours_before as f64 * HOUR_S;
    let value = daily.values[365 + hours_before / 24];
    c.bench_function(&format!("{}/{name}", settings.model.name()), |b| {
        b.iter_batched(
            || before.clone(),
            |mut m| {
                m.observe(start_s, HOUR_S, value).unwrap();
                m.scenarios_over(start_s + HOUR_S, &horizon, K, black_box(1))
                    .unwrap()
            },
            BatchSize::LargeInput,
        )
    });
}

/// The median of a benchmark of this run [ns], from criterion's estimates.
fn median_ns(id: &str) -> Option<f64> {
    let dir = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target"));
    let path = dir
        .join("criterion")
        .join(id.replace('/', "_"))
        .join("new/estimates.json");
    let text = std::fs::read_to_string(path).ok()?;
    let json: serde_json::Value = serde_json::from_str(&text).ok()?;
    json["median"]["point_estimate"].as_f64()
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    let (daily, seasonal) = inflow();
    // 89 days observed plus 23 hours of the 90th: the next hour completes 30 March.
    let completing = 89 * 24 + 23;
    let plain = InflowModelSettings::of(ScenarioModel::ProphetDailyAr);
    let long = InflowModelSettings {
        seasonal: Some(Arc::new(seasonal)),
        ..InflowModelSettings::of(ScenarioModel::ProphetDailyAr)
    };
    let h24 = Horizon::single(24, HOUR_S);
    let h48 = Horizon::single(48, HOUR_S);
    let weeks = Horizon::new(24, HOUR_S, 60);
    step(
        &mut c,
        "refit_and_sample_380x24",
        &plain,
        &daily,
        completing,
        h24,
    );
    step(
        &mut c,
        "observe_and_sample_380x24",
        &plain,
        &daily,
        completing - 12,
        h24,
    );
    step(
        &mut c,
        "refit_and_sample_380x48",
        &plain,
        &daily,
        completing,
        h48,
    );
    step(
        &mut c,
        "refit_and_sample_380x24h+60d",
        &long,
        &daily,
        completing,
        weeks,
    );
    step(
        &mut c,
        "observe_and_sample_380x24h+60d",
        &long,
        &daily,
        completing - 12,
        weeks,
    );
    step(
        &mut c,
        "refit_and_sample_380x24",
        &InflowModelSettings::of(ScenarioModel::ProphetHourly),
        &daily,
        completing,
        h24,
    );
    c.final_summary();
    let base = median_ns("prophet-daily-ar/refit_and_sample_380x48");
    for id in [
        "prophet-daily-ar/refit_and_sample_380x24h+60d",
        "prophet-daily-ar/observe_and_sample_380x24h+60d",
    ] {
        if let (Some(b), Some(m)) = (base, median_ns(id)) {
            println!(
                "{id}: median {:.1} µs, {:.2} × refit_and_sample_380x48 ({:.1} µs) in this run",
                m / 1e3,
                m / b,
                b / 1e3
            );
        }
    }
}
