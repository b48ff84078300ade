//! The expanding-window forecaster: warm refits, refit cadence, state snapshots, seeds,
//! clipping, short and degenerate histories, the Lake Como window and the climatology.

use chrono::NaiveDate;
use lario::data::{data_available, data_dir, LakeRecord};
use lario::forecast::{
    read_history_csv, Climatology, ForecastError, Forecaster, ForecasterOptions, History, Params,
};

fn fixture_history() -> History {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/fixtures/prophet/input.csv");
    read_history_csv(&path).unwrap_or_else(|e| panic!("fixture missing: {e}"))
}

fn first_rows(h: &History, n: usize) -> History {
    History::new(h.times_s()[..n].to_vec(), h.values()[..n].to_vec()).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

fn assert_params_close(a: &Params, b: &Params, tol: f64) {
    let scale = 1.0 + a.k.abs().max(b.k.abs());
    assert!((a.k - b.k).abs() < tol * scale, "k {} vs {}", a.k, b.k);
    assert!((a.m - b.m).abs() < tol * scale, "m");
    assert!(rel(a.sigma_obs, b.sigma_obs) < tol, "σ");
    for (x, y) in a
        .delta
        .iter()
        .zip(&b.delta)
        .chain(a.beta.iter().zip(&b.beta))
    {
        assert!((x - y).abs() < tol * scale, "{x} vs {y}");
    }
}

/// Appending point by point with warm refits ends at the cold fit of the full history.
#[test]
fn warm_refits_reach_the_cold_fit() {
    let full = fixture_history();
    let start = 8700;
    let mut f = Forecaster::new(first_rows(&full, start), ForecasterOptions::prophet()).unwrap();
    let cold_iterations = f.fit().stats.active_set_iterations;
    let mut warm_iterations = 0;
    for i in start..full.len() {
        assert!(
            f.append_epoch_s(full.times_s()[i], full.values()[i])
                .unwrap(),
            "refit every point"
        );
        assert!(f.fit().warm_started);
        warm_iterations += f.fit().stats.active_set_iterations;
    }
    let cold = Forecaster::new(full, ForecasterOptions::prophet()).unwrap();
    assert_eq!(f.fit().rows, 8760);
    assert_eq!(f.fit().changepoint_rows, cold.fit().changepoint_rows);
    // Both stop when σ² moves by < 1e-12 relatively (or at the rounding floor): the
    // parameters then agree to ~1e-9; 1e-7 leaves room for the ill-conditioned hinge block.
    assert_params_close(&f.fit().params, &cold.fit().params, 1e-7);
    assert!((f.fit().log_posterior - cold.fit().log_posterior).abs() < 1e-7);
    // The warm start is what makes refits cheap: far fewer linear solves per refit.
    let per_refit = warm_iterations as f64 / 60.0;
    assert!(
        per_refit < cold_iterations as f64 / 3.0,
        "{per_refit} vs cold {cold_iterations}"
    );
}

#[test]
fn retrain_interval_n_points() {
    let full = fixture_history();
    let options = ForecasterOptions {
        retrain_interval: 5,
        ..ForecasterOptions::prophet()
    };
    let mut f = Forecaster::new(first_rows(&full, 8000), options).unwrap();
    let fitted = f.fit().clone();
    for i in 8000..8004 {
        assert!(!f
            .append_epoch_s(full.times_s()[i], full.values()[i])
            .unwrap());
        assert_eq!(f.pending(), i - 7999);
        assert_eq!(f.fit(), &fitted);
    }
    // Between refits the forecast continues from the newest point with the old fit.
    let fc = f.forecast(3).unwrap();
    assert_eq!(fc.times_s[0], full.times_s()[8004]);
    assert_eq!(fc.yhat[0], fitted.yhat(full.times_s()[8004]));
    // A NaN observation is skipped and does not count.
    assert!(!f.append_epoch_s(full.times_s()[8004], f64::NAN).unwrap());
    assert_eq!(f.pending(), 4);
    assert!(f
        .append_epoch_s(full.times_s()[8004], full.values()[8004])
        .unwrap());
    assert_eq!((f.pending(), f.fit().rows), (0, 8005));
}

#[test]
fn bad_appends_are_refused_and_change_nothing() {
    let mut f = Forecaster::new(
        first_rows(&fixture_history(), 500),
        ForecasterOptions::default(),
    )
    .unwrap();
    let before = f.fit().clone();
    let last = f.history().last_time_s();
    for (t, y) in [
        (last, 1.0),
        (last - 3600.0, 1.0),
        (last + 3600.0, f64::INFINITY),
        (f64::NAN, 1.0),
    ] {
        assert!(
            matches!(
                f.append_epoch_s(t, y),
                Err(ForecastError::InvalidHistory(_))
            ),
            "{t} {y}"
        );
    }
    assert_eq!(f.history().len(), 500);
    assert_eq!(f.fit(), &before);
    assert!(f.forecast(0).is_err());
    assert!(f.sample(24, 0, 1).is_err());
}

#[test]
fn clones_and_serialized_states_behave_identically() {
    let full = fixture_history();
    let options = ForecasterOptions {
        retrain_interval: 3,
        ..ForecasterOptions::default()
    };
    let mut f = Forecaster::new(first_rows(&full, 2000), options).unwrap();
    f.append_epoch_s(full.times_s()[2000], full.values()[2000])
        .unwrap();
    let bytes = f.to_bytes().unwrap();
    let mut restored = Forecaster::from_bytes(&bytes).unwrap();
    let mut cloned = f.clone();
    assert_eq!(restored.to_bytes().unwrap(), bytes);
    for i in 2001..2006 {
        for g in [&mut f, &mut restored, &mut cloned] {
            g.append_epoch_s(full.times_s()[i], full.values()[i])
                .unwrap();
        }
    }
    let a = f.sample(24, 50, 9).unwrap();
    assert_eq!(restored.sample(24, 50, 9).unwrap(), a);
    assert_eq!(cloned.sample(24, 50, 9).unwrap(), a);
    assert_eq!(restored.fit(), f.fit());
    assert!(Forecaster::from_bytes(b"{}").is_err());
    assert!(Forecaster::from_bytes(&bytes[..bytes.len() / 2]).is_err());
}

#[test]
fn sampling_is_seeded_and_shaped() {
    let f = Forecaster::new(
        first_rows(&fixture_history(), 3000),
        ForecasterOptions::default(),
    )
    .unwrap();
    let a = f.sample(24, 380, 1).unwrap();
    assert_eq!((a.yhat.nrows(), a.yhat.ncols()), (24, 380));
    assert_eq!(a.times_s, f.future_times_s(24));
    assert_eq!(f.sample(24, 380, 1).unwrap(), a);
    assert_ne!(f.sample(24, 380, 2).unwrap().yhat, a.yhat);
    let (p10, p50, p90) = (a.p10(), a.p50(), a.p90());
    for h in 0..24 {
        assert!(p10[h] < p50[h] && p50[h] < p90[h]);
    }
}

/// A series near 0: unclipped (Prophet) paths go negative, the default clips them at 0.
#[test]
fn clipping_at_zero_is_the_default() {
    let times: Vec<f64> = (0..2000).map(|i| 3600.0 * i as f64).collect();
    let values: Vec<f64> = (0..2000)
        .map(|i| {
            2.0 + 3.0 * (i as f64 * std::f64::consts::TAU / 24.0).sin()
                + ((i * 7919) % 13) as f64 / 6.0
        })
        .collect();
    let history = History::new(times, values).unwrap();
    let raw = Forecaster::new(history.clone(), ForecasterOptions::prophet())
        .unwrap()
        .sample(24, 500, 3)
        .unwrap();
    assert!(
        raw.yhat.iter().any(|&v| v < 0.0),
        "the test series must produce negative draws"
    );
    let f = Forecaster::new(history, ForecasterOptions::default()).unwrap();
    let clipped = f.sample(24, 500, 3).unwrap();
    assert!(clipped.yhat.iter().all(|&v| v >= 0.0));
    assert!(clipped.yhat.iter().any(|&v| v == 0.0));
    // Same draws, clipped: where the raw path is positive the values are identical.
    for (c, r) in clipped.yhat.iter().zip(raw.yhat.iter()) {
        assert_eq!(*c, r.max(0.0));
    }
    assert!(f.forecast(24).unwrap().yhat.iter().all(|&v| v >= 0.0));
}

#[test]
fn short_and_constant_histories_do_not_fail() {
    // Two rows: no changepoint (Prophet's dummy s = [0], δ = 0), no seasonality.
    let f = Forecaster::new(
        History::new(vec![0.0, 3600.0], vec![1.0, 3.0]).unwrap(),
        ForecasterOptions::prophet(),
    )
    .unwrap();
    assert_eq!(f.fit().changepoints_t, vec![0.0]);
    assert_eq!(f.fit().params.delta, vec![0.0]);
    assert!(f.forecast(5).unwrap().yhat.iter().all(|v| v.is_finite()));
    assert!(f
        .sample(5, 10, 1)
        .unwrap()
        .yhat
        .iter()
        .all(|v| v.is_finite()));
    // Ten hourly rows: 7 changepoints (hist_size 8 − 1).
    let times: Vec<f64> = (0..10).map(|i| 3600.0 * i as f64).collect();
    let values: Vec<f64> = (0..10).map(|i| (i * i) as f64).collect();
    let f = Forecaster::new(
        History::new(times.clone(), values).unwrap(),
        ForecasterOptions::prophet(),
    )
    .unwrap();
    assert_eq!(f.fit().changepoint_rows, vec![1, 2, 3, 4, 5, 6, 7]);
    assert!(f.fit().log_posterior.is_finite());
    // Constant: no optimisation, σ = 1e-9, the forecast is the constant.
    let f = Forecaster::new(
        History::new(times, vec![4.0; 10]).unwrap(),
        ForecasterOptions::prophet(),
    )
    .unwrap();
    assert_eq!(f.fit().params.sigma_obs, 1e-9);
    assert!(f
        .forecast(3)
        .unwrap()
        .yhat
        .iter()
        .all(|&v| (v - 4.0).abs() < 1e-12));
    // An exactly linear series: the fit is (numerically) perfect, σ hits its 1e-9 floor.
    let times: Vec<f64> = (0..300).map(|i| 3600.0 * i as f64).collect();
    let line: Vec<f64> = (0..300).map(|i| 10.0 + 0.5 * i as f64).collect();
    let f = Forecaster::new(
        History::new(times, line).unwrap(),
        ForecasterOptions::prophet(),
    )
    .unwrap();
    let next = f.forecast(1).unwrap().yhat[0];
    assert!((next - 160.0).abs() < 1e-3, "{next}");
}

#[test]
fn bad_options_are_refused() {
    let h = first_rows(&fixture_history(), 100);
    for options in [
        ForecasterOptions {
            changepoint_range: 1.5,
            ..Default::default()
        },
        ForecasterOptions {
            changepoint_prior_scale: 0.0,
            ..Default::default()
        },
        ForecasterOptions {
            seasonality_prior_scale: f64::NAN,
            ..Default::default()
        },
        ForecasterOptions {
            retrain_interval: 0,
            ..Default::default()
        },
        ForecasterOptions {
            lower_bound: Some(f64::INFINITY),
            ..Default::default()
        },
    ] {
        assert!(matches!(
            Forecaster::new(h.clone(), options),
            Err(ForecastError::InvalidOption(_))
        ));
    }
}

fn record() -> Option<LakeRecord> {
    let dir = data_dir();
    if !data_available(&dir) {
        eprintln!(
            "skipped: no Lake Como data at {} (set LARIO_DATA)",
            dir.display()
        );
        return None;
    }
    Some(LakeRecord::load(&dir).unwrap())
}

#[test]
fn lake_como_1999_window_and_expanding_refits() {
    let Some(record) = record() else { return };
    let d = |y, m, day| NaiveDate::from_ymd_opt(y, m, day).unwrap();
    let history =
        History::hourly_from_daily(&record.inflow_m3s, d(1999, 1, 1), d(1999, 12, 31)).unwrap();
    assert_eq!(history.len(), 8760);
    assert_eq!(history.values()[0], 52.6); // SOURCE.md §A.4: 1999-01-01 inflow 52.6 m³/s
    let mut f = Forecaster::new(history, ForecasterOptions::default()).unwrap();
    assert_eq!(f.fit().seasonalities.len(), 2);
    let s = f.sample(24, 380, 1).unwrap();
    assert!(s.yhat.iter().all(|&v| v >= 0.0 && v.is_finite()));
    // First hours of 2000 held from the daily record, refitting each hour.
    let jan1 = record.inflow_m3s.on(d(2000, 1, 1)).unwrap();
    for hour in 0..24 {
        let t = f.history().last_time_s() + 3600.0;
        assert!(f.append_epoch_s(t, jan1).unwrap());
        assert_eq!(f.fit().rows, 8761 + hour);
    }
    assert!(f.fit().log_posterior.is_finite());
}

#[test]
fn lake_como_climatology_1946_1999() {
    let Some(record) = record() else { return };
    let c = Climatology::lake_como_inflow(&record).unwrap();
    let d = |y, m, day| NaiveDate::from_ymd_opt(y, m, day).unwrap();
    for (m, day) in [(1, 1), (2, 28), (6, 15), (12, 31)] {
        let values: Vec<f64> = (1946..=1999)
            .filter_map(|y| record.inflow_m3s.on(d(y, m, day)))
            .filter(|v| v.is_finite())
            .collect();
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        assert!(
            (c.on_date(d(2000, m, day)) - mean).abs() < 1e-9,
            "{m}-{day}"
        );
    }
    assert_eq!(c.on_date(d(2000, 2, 29)), c.on_date(d(2000, 2, 28)));
    let noon = d(2000, 1, 1).and_hms_opt(13, 0, 0).unwrap();
    assert_eq!(c.at(noon), c.on_date(d(2000, 1, 1)));
    assert_eq!(
        c.at_epoch_s(lario::time::epoch_seconds(noon)),
        Some(c.on_date(d(2000, 1, 1)))
    );
    // The 365 means average to about the 1946–1999 mean (157.61 m³/s, SOURCE.md §A.4);
    // leaving out 13 leap days and equal weights per slot move it by well under 1 m³/s.
    let mean = c.day_means().iter().sum::<f64>() / 365.0;
    assert!((mean - 157.61).abs() < 1.0, "{mean}");
}
