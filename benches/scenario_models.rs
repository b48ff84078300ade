//! One controller step of each scenario model (criterion): the new measurement, the refit it
//! triggers, and K = 380 paths over H = 24 hours, through `InflowModel` as the controller
//! calls it. Target: ≤ 5 ms per step for both models.
//!
//! The models start from the daily 1999 inflow (the paper's W₀) and have taken the hours of
//! 1 January to 30 March 2000 up to the measured step (the end of the paper's 2160-hour
//! case, the largest history of the loop):
//! * `prophet-daily-ar/refit_and_sample_380x24`: the hour that completes 30 March, so the day
//!   joins the daily history and the model refits (once a day, the worst step);
//! * `prophet-daily-ar/observe_and_sample_380x24`: an hour within the day (no refit);
//! * `prophet-hourly/refit_and_sample_380x24`: a new hour and the warm refit on 10 920 rows.
//!
//! Data: the Lake Como record (../shared/data/lake_como); without it, lario's synthetic
//! default (reported on stderr).

use chrono::NaiveDate;
use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion};
use lario::data::{data_available, data_dir, synthetic, DailySeries, LakeRecord};
use lario::forecast::{History, InflowModel, InflowModelSettings, ScenarioModel};
use lario::time::epoch_seconds;

const HOUR_S: f64 = 3600.0;
const K: usize = 380;
const H: usize = 24;

fn daily_inflow() -> DailySeries {
    let first = NaiveDate::from_ymd_opt(1999, 1, 1).unwrap();
    let last = NaiveDate::from_ymd_opt(2000, 3, 31).unwrap();
    let dir = data_dir();
    if data_available(&dir) {
        let record = LakeRecord::load(&dir).expect("Lake Como record");
        return record.inflow_m3s.between(first, last).unwrap();
    }
    eprintln!(
        "no Lake Como data at {}: benchmarking the synthetic default",
        dir.display()
    );
    synthetic::synthetic_daily_inflow(first, 456, 2000)
}

/// The model fitted on 1999 with the hours of 2000 before hour `hours` observed.
fn model_after(model: ScenarioModel, daily: &DailySeries, hours: usize) -> (InflowModel, f64) {
    let t1999 = epoch_seconds(daily.start.and_hms_opt(0, 0, 0).unwrap());
    let history = History::new(
        (0..365).map(|d| t1999 + d as f64 * 86_400.0).collect(),
        daily.values[..365].to_vec(),
    )
    .unwrap();
    let mut fitted = InflowModel::fit(&InflowModelSettings::of(model), history, HOUR_S).unwrap();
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

fn step(c: &mut Criterion, name: &str, model: ScenarioModel, hours_before: usize) {
    let daily = daily_inflow();
    let (before, t2000) = model_after(model, &daily, hours_before);
    let start_s = t2000 + hours_before as f64 * HOUR_S;
    let value = daily.values[365 + hours_before / 24];
    c.bench_function(&format!("{}/{name}", model.name()), |b| {
        b.iter_batched(
            || before.clone(),
            |mut m| {
                m.observe(start_s, HOUR_S, value).unwrap();
                m.scenarios(start_s + HOUR_S, HOUR_S, H, K, black_box(1))
                    .unwrap()
            },
            BatchSize::LargeInput,
        )
    });
}

fn benches(c: &mut Criterion) {
    // 89 days observed plus 23 hours of the 90th: the next hour completes 30 March.
    let completing = 89 * 24 + 23;
    step(
        c,
        "refit_and_sample_380x24",
        ScenarioModel::ProphetDailyAr,
        completing,
    );
    step(
        c,
        "observe_and_sample_380x24",
        ScenarioModel::ProphetDailyAr,
        completing - 12,
    );
    step(
        c,
        "refit_and_sample_380x24",
        ScenarioModel::ProphetHourly,
        completing,
    );
}

criterion_group!(scenario_models, benches);
criterion_main!(scenario_models);
