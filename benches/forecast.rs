//! Forecaster timings (criterion): cold fit on 8760 and 10 920 hourly points (the paper's
//! expanding window, 1999-01-01 to 2000-03-30), warm refit after one new point, and sampling
//! 380 × 24 (K* scenarios over H). Targets: ≤ 20 ms, ≤ 5 ms, ≤ 1 ms.
//!
//! Data: the real Lake Como inflow held hourly (../shared/data/lake_como); without it, a
//! synthetic hourly series of the same length (reported on stderr).

use chrono::NaiveDate;
use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion};
use lario::data::{data_available, data_dir, LakeRecord};
use lario::forecast::{Forecaster, ForecasterOptions, History};

/// 1999-01-01 00:00 → the end of day 455 (2000-03-30 23:00): 10 920 hourly rows.
fn hourly_history() -> History {
    let dir = data_dir();
    let d = |y, m, day| NaiveDate::from_ymd_opt(y, m, day).unwrap();
    if data_available(&dir) {
        let record = LakeRecord::load(&dir).expect("Lake Como record");
        return History::hourly_from_daily(&record.inflow_m3s, d(1999, 1, 1), d(2000, 3, 30))
            .unwrap();
    }
    eprintln!(
        "no Lake Como data at {}: benchmarking a synthetic series",
        dir.display()
    );
    let t0 = lario::time::epoch_seconds(d(1999, 1, 1).and_hms_opt(0, 0, 0).unwrap());
    let mut state = 12345u64;
    let (times, values): (Vec<f64>, Vec<f64>) = (0..10_920)
        .map(|h| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            let hf = h as f64;
            let y = 150.0
                + 80.0 * (hf * std::f64::consts::TAU / 8760.0).sin()
                + 10.0 * (hf * std::f64::consts::TAU / 24.0).sin()
                + 20.0 * noise;
            (t0 + 3600.0 * hf, y)
        })
        .unzip();
    History::new(times, values).unwrap()
}

fn first_rows(h: &History, n: usize) -> History {
    History::new(h.times_s()[..n].to_vec(), h.values()[..n].to_vec()).unwrap()
}

fn benches(c: &mut Criterion) {
    let full = hourly_history();
    let options = ForecasterOptions::default();
    let mut group = c.benchmark_group("forecast");
    for n in [8760, 10_920] {
        let history = first_rows(&full, n);
        group.bench_function(format!("cold_fit_{n}"), |b| {
            b.iter_batched(
                || history.clone(),
                |h| Forecaster::new(h, options.clone()).unwrap(),
                BatchSize::LargeInput,
            )
        });
        let before = Forecaster::new(first_rows(&full, n - 1), options.clone()).unwrap();
        let (t, y) = (full.times_s()[n - 1], full.values()[n - 1]);
        group.bench_function(format!("warm_refit_append_one_{n}"), |b| {
            b.iter_batched(
                || before.clone(),
                |mut f| {
                    assert!(f.append_epoch_s(t, y).unwrap());
                    f
                },
                BatchSize::LargeInput,
            )
        });
    }
    let fitted = Forecaster::new(first_rows(&full, 8760), options.clone()).unwrap();
    group.bench_function("sample_380x24", |b| {
        b.iter(|| fitted.sample(24, 380, black_box(1)).unwrap())
    });
    group.finish();
}

criterion_group!(forecast, benches);
criterion_main!(forecast);
