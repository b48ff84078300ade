//! The forecaster against the prophet 1.5.0 reference run (`../shared/fixtures/prophet/`,
//! prophet-model.md §11): set-up, features, objective, fit and predictive distribution.

use std::path::PathBuf;

use lario::forecast::features::{feature_names, fourier_row};
use lario::forecast::{read_history_csv, Forecaster, ForecasterOptions, Params};
use serde_json::Value;

fn fixture_dir() -> PathBuf {
    match std::env::var_os("LARIO_PROPHET_FIXTURE") {
        Some(dir) => PathBuf::from(dir),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/fixtures/prophet"),
    }
}

fn expected() -> Value {
    let path = fixture_dir().join("expected.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("fixture {} missing: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn vector(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn fitted() -> Forecaster {
    let history = read_history_csv(&fixture_dir().join("input.csv")).unwrap();
    Forecaster::new(history, ForecasterOptions::prophet()).unwrap()
}

fn prophet_params(e: &Value) -> Params {
    let p = &e["params"];
    Params {
        k: p["k"].as_f64().unwrap(),
        m: p["m"].as_f64().unwrap(),
        delta: vector(&p["delta"]),
        beta: vector(&p["beta"]),
        sigma_obs: p["sigma_obs"].as_f64().unwrap(),
    }
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn setup_matches_prophet() {
    let e = expected();
    let f = fitted();
    let fit = f.fit();
    let setup = &e["model_setup"];
    assert_eq!(f.history().len(), 8760);
    // y_scale is max|y| of the CSV values: the same numbers, so equal to rounding.
    assert!((fit.scales.y_scale - setup["y_scale"].as_f64().unwrap()).abs() < 1e-12);
    assert!(
        (fit.scales.t_scale_s / 86400.0 - setup["t_scale_days"].as_f64().unwrap()).abs() < 1e-12
    );
    let rows: Vec<usize> = setup["changepoint_row_index"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(fit.changepoint_rows, rows);
    // Both are row index / 8759 in f64.
    assert!(max_abs_diff(&fit.changepoints_t, &vector(&setup["changepoints_t"])) < 1e-15);
    let names: Vec<String> = setup["feature_columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert_eq!(feature_names(&fit.seasonalities), names);
    for s in &fit.seasonalities {
        let want = &setup["seasonalities"][&s.name];
        assert_eq!(s.period_days, want["period"].as_f64().unwrap());
        assert_eq!(s.order as u64, want["fourier_order"].as_u64().unwrap());
        assert_eq!(s.prior_scale, want["prior_scale"].as_f64().unwrap());
    }
}

/// With Prophet's own parameters, our features and trend reproduce Prophet's components.
#[test]
fn features_and_trend_reproduce_prophets_components() {
    let e = expected();
    let f = fitted();
    let mut fit = f.fit().clone();
    fit.params = prophet_params(&e);
    let fc = &e["forecast_24h"];
    let y_scale = fit.scales.y_scale;
    let times: Vec<f64> = (1..=24)
        .map(|h| f.history().last_time_s() + 3600.0 * h as f64)
        .collect();
    let t: Vec<f64> = times.iter().map(|&s| fit.scales.scaled_time(s)).collect();
    // Scaled future time is the same ratio of durations: equal to rounding.
    assert!(max_abs_diff(&t, &vector(&fc["t"])) < 1e-14);
    let mut weekly = Vec::new();
    let mut daily = Vec::new();
    let mut row = vec![0.0; 14];
    for &s in &times {
        fourier_row(s, &fit.seasonalities, &mut row);
        let b = &fit.params.beta;
        weekly.push((0..6).map(|c| row[c] * b[c]).sum::<f64>() * y_scale);
        daily.push((6..14).map(|c| row[c] * b[c]).sum::<f64>() * y_scale);
    }
    // The spec found X to agree to 5.8e-11 and yhat to 4.6e-11 (different rounding of the
    // phase 2πnτ/P at τ ≈ 19723 d); 1e-8 leaves room for that and the sums.
    assert!(max_abs_diff(&weekly, &vector(&fc["weekly"])) < 1e-8);
    assert!(max_abs_diff(&daily, &vector(&fc["daily"])) < 1e-8);
    let trend: Vec<f64> = times.iter().map(|&s| fit.trend(s)).collect();
    assert!(max_abs_diff(&trend, &vector(&fc["trend"])) < 1e-8);
    let yhat: Vec<f64> = times.iter().map(|&s| fit.yhat(s)).collect();
    assert!(max_abs_diff(&yhat, &vector(&fc["yhat"])) < 1e-8);
}

/// Our objective at Prophet's optimum equals the spec's value (which equals Stan's lp__).
#[test]
fn objective_at_prophets_params_equals_lp() {
    let e = expected();
    let f = fitted();
    let lp = f.log_posterior_at(&prophet_params(&e)).unwrap();
    let want = -e["fit"]["neg_log_post_spec_at_stan_optimum"]
        .as_f64()
        .unwrap();
    // Same formula on the same numbers; only summation order differs (N = 8760 terms).
    assert!((lp - want).abs() < 1e-6, "{lp} vs {want}");
    assert!(
        (lp - e["fit"]["lp__stan"].as_f64().unwrap()).abs() < 1e-3,
        "CmdStan prints lp__ to 8 digits"
    );
}

#[test]
fn fit_is_the_exact_map_and_close_to_prophet() {
    let e = expected();
    let f = fitted();
    let fit = f.fit();
    let lp_prophet = e["fit"]["lp__stan"].as_f64().unwrap();
    let lp_exact = -e["exact_map_reference"]["neg_log_post"].as_f64().unwrap();
    assert!(
        fit.log_posterior >= lp_prophet,
        "{} < Prophet's {lp_prophet}",
        fit.log_posterior
    );
    // scipy's L-BFGS-B reference stopped on a relative-reduction test (factr·eps ≈ 2e-9 of
    // |f| ≈ 5e-5): ours must not be below it by more than that.
    assert!(
        fit.log_posterior >= lp_exact - 1e-4,
        "{} < exact {lp_exact}",
        fit.log_posterior
    );
    // The reported lp is recomputed from the rows, not taken from the solver.
    assert!((f.log_posterior_at(&fit.params).unwrap() - fit.log_posterior).abs() < 1e-9);

    // Tolerances of spec §6.3: Prophet's L-BFGS is itself this far from the MAP.
    let y_scale = fit.scales.y_scale;
    let ours = f.forecast(24).unwrap().yhat;
    let diff = max_abs_diff(&ours, &vector(&e["forecast_24h"]["yhat"]));
    assert!(
        diff < 1e-3 * y_scale,
        "yhat differs by {diff} (0.1 % of y_scale = {})",
        1e-3 * y_scale
    );
    let sigma_p = e["params"]["sigma_obs"].as_f64().unwrap();
    assert!(
        (fit.params.sigma_obs / sigma_p - 1.0).abs() < 5e-3,
        "σ {} vs {sigma_p}",
        fit.params.sigma_obs
    );
    let mad_p = e["params"]["mean_abs_delta"].as_f64().unwrap();
    assert!((fit.params.mean_abs_delta() / mad_p - 1.0).abs() < 2e-2);
    // And against the independent exact-MAP reference, much tighter (both are the optimum).
    let reference = &e["exact_map_reference"];
    assert!((fit.params.k - reference["k"].as_f64().unwrap()).abs() < 1e-4);
    assert!((fit.params.sigma_obs / reference["sigma_obs"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    assert!(max_abs_diff(&fit.params.beta, &vector(&reference["beta"])) < 1e-5);
}

/// Optimality checked directly on L (recomputed from the rows): moving any parameter a
/// little either way does not increase it.
#[test]
fn no_coordinate_move_improves_the_objective() {
    let f = fitted();
    let best = f.fit().log_posterior;
    let base = f.fit().params.clone();
    let mut count = 0;
    let mut probe = |change: &dyn Fn(&mut Params)| {
        let mut p = base.clone();
        change(&mut p);
        let lp = f.log_posterior_at(&p).unwrap();
        // lp ≈ 2.7e4: evaluation noise is ~1e-10; a real improvement from a 1e-5 step at a
        // non-optimum (gradient ≥ 1e-3) would be ≥ 1e-8.
        assert!(lp <= best + 1e-8, "a move improved lp: {lp} > {best}");
        count += 1;
    };
    for h in [1e-5, -1e-5] {
        probe(&|p| p.k += h);
        probe(&|p| p.m += h);
        probe(&|p| p.sigma_obs *= 1.0 + h);
        for j in 0..25 {
            probe(&|p| p.delta[j] += h);
        }
        for c in 0..14 {
            probe(&|p| p.beta[c] += h);
        }
    }
    assert_eq!(count, 2 * 42);
}

/// Quantile of sorted values with numpy's linear interpolation.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (i, w) = (pos.floor() as usize, pos.fract());
    sorted[i] + w * (sorted[(i + 1).min(sorted.len() - 1)] - sorted[i])
}

/// Monte Carlo sd of a q-quantile estimated from n draws, `sqrt(q(1−q)/n) / f(x_q)`, with the
/// density f estimated from a large sorted sample by a ±0.05 quantile difference.
fn quantile_sd(sorted: &[f64], q: f64, n: usize) -> f64 {
    let (lo, hi) = ((q - 0.05).max(0.0), (q + 0.05).min(1.0));
    let density = (hi - lo) / (quantile(sorted, hi) - quantile(sorted, lo)).max(1e-12);
    (q * (1.0 - q) / n as f64).sqrt() / density
}

#[test]
fn predictive_percentiles_agree_within_monte_carlo_error() {
    let e = expected();
    let f = fitted();
    let ps = &e["predictive_samples_24h"];
    let n_prophet = ps["n_samples"].as_u64().unwrap() as usize;
    let n_ours = 20_000;
    let scenarios = f.sample(24, n_ours, 11).unwrap();
    let yhat_gap = max_abs_diff(
        &f.forecast(24).unwrap().yhat,
        &vector(&e["forecast_24h"]["yhat"]),
    );
    for (q, key) in [(0.1, "p10"), (0.5, "p50"), (0.9, "p90")] {
        let ours = scenarios.percentile(100.0 * q);
        let theirs = vector(&ps[key]);
        for h in 0..24 {
            let mut row: Vec<f64> = scenarios.yhat.row(h).iter().copied().collect();
            row.sort_by(f64::total_cmp);
            // Difference of two independent estimates (1000 and 20000 draws): 4.5 sd, plus the
            // MAP difference of the point forecasts (Prophet's L-BFGS vs the exact MAP).
            let sd = (quantile_sd(&row, q, n_prophet).powi(2)
                + quantile_sd(&row, q, n_ours).powi(2))
            .sqrt();
            let diff = (ours[h] - theirs[h]).abs();
            assert!(
                diff < 4.5 * sd + yhat_gap,
                "{key} hour {}: {} vs {} (sd {sd})",
                h + 1,
                ours[h],
                theirs[h]
            );
        }
    }
    // Averaged over the 24 hours, the p10–p90 width: sd of the mean width ≈ 0.8/√24 ≈ 0.16.
    let width =
        |p90: &[f64], p10: &[f64]| p90.iter().zip(p10).map(|(a, b)| a - b).sum::<f64>() / 24.0;
    let ours = width(&scenarios.p90(), &scenarios.p10());
    let theirs = width(&vector(&ps["p90"]), &vector(&ps["p10"]));
    assert!((ours - theirs).abs() < 0.8, "mean width {ours} vs {theirs}");
    // Over 24 h, the fraction of paths with any new changepoint (Prophet: 0.076 of 1000):
    // 1 − (1 − p)^24 with p = 25/8759 ≈ 0.0663; binomial sd of Prophet's estimate ≈ 0.008.
    let expected_trend = f.forecast(24).unwrap().trend;
    let with_change = (0..n_ours)
        .filter(|&k| (0..24).any(|h| (scenarios.trend[(h, k)] - expected_trend[h]).abs() > 1e-9))
        .count() as f64
        / n_ours as f64;
    let p_any = 1.0 - (1.0 - 25.0 / 8759.0_f64).powi(24);
    assert!(
        (with_change - p_any).abs() < 4.0 * (p_any * (1.0 - p_any) / n_ours as f64).sqrt(),
        "{with_change}"
    );
    assert!(
        (with_change
            - ps["frac_samples_with_any_new_changepoint"]
                .as_f64()
                .unwrap())
        .abs()
            < 0.035
    );
}

/// Over 720 h the simulated trend changes matter: trend and yhat percentiles against
/// Prophet's 720-h block (1000 draws, seed 3).
#[test]
fn trend_uncertainty_over_720_hours_matches() {
    let e = expected();
    let f = fitted();
    let block = &e["horizon_720h_seed3"];
    let index: Vec<usize> = block["index"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    let n_ours = 20_000;
    let scenarios = f.sample(720, n_ours, 5).unwrap();
    // The point curves of the two MAPs drift apart (the slopes differ): that gap, computed
    // from Prophet's params (which we reproduce to 1e-8 above), is allowed on top of MC error.
    let mut theirs_fit = f.fit().clone();
    theirs_fit.params = prophet_params(&e);
    let times = f.future_times_s(720);
    for (key, trend) in [("trend", true), ("yhat", false)] {
        for (q, name) in [(0.1, "p10"), (0.5, "p50"), (0.9, "p90")] {
            let theirs = vector(&block[format!("{key}_{name}").as_str()]);
            for (slot, &h) in index.iter().enumerate() {
                let matrix = if trend {
                    &scenarios.trend
                } else {
                    &scenarios.yhat
                };
                let mut row: Vec<f64> = matrix.row(h).iter().copied().collect();
                row.sort_by(f64::total_cmp);
                let ours = quantile(&row, q);
                let sd = (quantile_sd(&row, q, 1000).powi(2)
                    + quantile_sd(&row, q, n_ours).powi(2))
                .sqrt();
                let gap = if trend {
                    (f.fit().trend(times[h]) - theirs_fit.trend(times[h])).abs()
                } else {
                    (f.fit().yhat(times[h]) - theirs_fit.yhat(times[h])).abs()
                };
                // 4.5 sd of the two estimates, plus the MAP gap, plus 1e-6 for quantiles that
                // sit on the point mass of "no new change" (sd 0 there).
                let diff = (ours - theirs[slot]).abs();
                assert!(
                    diff < 4.5 * sd + gap + 1e-6,
                    "{key} {name} step {h}: {ours} vs {} (sd {sd}, gap {gap})",
                    theirs[slot]
                );
            }
        }
    }
}
