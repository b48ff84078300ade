//! Seasonalities and their Fourier features (spec §4, `set_auto_seasonalities`,
//! `fourier_series`).

use serde::{Deserialize, Serialize};

use crate::constants::{PROPHET_DAILY, PROPHET_WEEKLY, PROPHET_YEARLY};

use crate::time::SECONDS_PER_DAY as DAY_S;

/// How one of Prophet's three built-in seasonalities is chosen (constructor argument).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SeasonalityChoice {
    /// Prophet's `'auto'` rule from the history's span and smallest gap.
    Auto,
    /// Off.
    Off,
    /// On with the default Fourier order.
    On,
    /// On with this Fourier order (0 = off).
    Order(usize),
}

/// One additive seasonality: `2·order` Fourier columns of period `period_days`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Seasonality {
    /// `yearly`, `weekly` or `daily`.
    pub name: String,
    /// Period \[days\].
    pub period_days: f64,
    /// Fourier order F (2F columns).
    pub order: usize,
    /// Normal prior sd of its coefficients.
    pub prior_scale: f64,
}

/// The enabled seasonalities, in Prophet's order yearly, weekly, daily.
///
/// `'auto'` enables yearly iff span ≥ 730 d, weekly iff span ≥ 14 d and the smallest
/// non-zero gap < 7 d, daily iff span ≥ 2 d and the smallest gap < 1 d (spec §4.1).
pub fn choose_seasonalities(
    span_s: f64,
    min_gap_s: f64,
    choices: [SeasonalityChoice; 3],
    prior_scale: f64,
) -> Vec<Seasonality> {
    let span_days = span_s / DAY_S;
    let gap_days = min_gap_s / DAY_S;
    let specs = [
        ("yearly", PROPHET_YEARLY, true),
        ("weekly", PROPHET_WEEKLY, gap_days < 7.0),
        ("daily", PROPHET_DAILY, gap_days < 1.0),
    ];
    let mut chosen = Vec::new();
    for ((name, (period_days, default_order, min_span_days), fine_enough), choice) in
        specs.into_iter().zip(choices)
    {
        let order = match choice {
            SeasonalityChoice::Auto if span_days >= min_span_days && fine_enough => default_order,
            SeasonalityChoice::Auto | SeasonalityChoice::Off => 0,
            SeasonalityChoice::On => default_order,
            SeasonalityChoice::Order(order) => order,
        };
        if order > 0 {
            chosen.push(Seasonality {
                name: name.into(),
                period_days,
                order,
                prior_scale,
            });
        }
    }
    chosen
}

/// Number of feature columns of a set of seasonalities (Σ 2F).
pub fn feature_count(seasonalities: &[Seasonality]) -> usize {
    seasonalities.iter().map(|s| 2 * s.order).sum()
}

/// Column names as Prophet's (`weekly_delim_1`, ...).
pub fn feature_names(seasonalities: &[Seasonality]) -> Vec<String> {
    seasonalities
        .iter()
        .flat_map(|s| (1..=2 * s.order).map(move |c| format!("{}_delim_{c}", s.name)))
        .collect()
}

/// Prior sd of each column, σ_β.
pub fn feature_prior_scales(seasonalities: &[Seasonality]) -> Vec<f64> {
    seasonalities
        .iter()
        .flat_map(|s| std::iter::repeat_n(s.prior_scale, 2 * s.order))
        .collect()
}

/// Writes the Fourier features of one timestamp into `row` (length [`feature_count`]):
/// per seasonality, for n = 1..F, `sin(2π n τ/P)`, `cos(2π n τ/P)`, with τ the **days since
/// 1970-01-01** (not the scaled time).
///
/// Harmonics n ≥ 2 come from the first by the angle-addition formulas
/// (`sin nx = sin(n−1)x cos x + cos(n−1)x sin x`, ...), one `sin_cos` per seasonality: the
/// rounding this adds (~n·1e-16) is far below that of the phase itself (~n·5e-11 at
/// τ ≈ 2·10⁴ d, the same for Prophet's direct evaluation).
pub fn fourier_row(time_s: f64, seasonalities: &[Seasonality], row: &mut [f64]) {
    let epoch_days = time_s / DAY_S;
    let mut column = 0;
    for seasonality in seasonalities {
        let (sin1, cos1) = fourier_angle(epoch_days, 1, seasonality.period_days).sin_cos();
        let (mut sin, mut cos) = (sin1, cos1);
        for _ in 1..=seasonality.order {
            row[column] = sin;
            row[column + 1] = cos;
            column += 2;
            (sin, cos) = (sin * cos1 + cos * sin1, cos * cos1 - sin * sin1);
        }
    }
}

/// The angle `2π n τ / P` [rad] of harmonic n at τ days since the epoch.
fn fourier_angle(epoch_days: f64, n: usize, period_days: f64) -> f64 {
    epoch_days * (2.0 * std::f64::consts::PI) * n as f64 / period_days
}

/// The feature matrix of many timestamps, row-major (rows × [`feature_count`]).
pub fn feature_rows(times_s: &[f64], seasonalities: &[Seasonality]) -> Vec<f64> {
    let width = feature_count(seasonalities);
    let mut rows = vec![0.0; times_s.len() * width];
    if width > 0 {
        for (row, &t) in rows.chunks_exact_mut(width).zip(times_s) {
            fourier_row(t, seasonalities, row);
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use SeasonalityChoice::Auto;

    #[test]
    fn one_year_hourly_gets_weekly_and_daily() {
        let s = choose_seasonalities(8759.0 * 3600.0, 3600.0, [Auto; 3], 10.0);
        let names: Vec<_> = s.iter().map(|s| (s.name.as_str(), s.order)).collect();
        assert_eq!(names, [("weekly", 3), ("daily", 4)]);
        assert_eq!(feature_count(&s), 14);
        // Daily data: no daily seasonality; two years: yearly.
        let s = choose_seasonalities(730.0 * DAY_S, DAY_S, [Auto; 3], 10.0);
        let names: Vec<_> = s.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["yearly", "weekly"]);
        let s = choose_seasonalities(
            DAY_S,
            3600.0,
            [Auto, SeasonalityChoice::On, SeasonalityChoice::Order(2)],
            10.0,
        );
        let names: Vec<_> = s.iter().map(|s| (s.name.as_str(), s.order)).collect();
        assert_eq!(names, [("weekly", 3), ("daily", 2)]);
    }

    #[test]
    fn features_use_epoch_days() {
        let s = choose_seasonalities(8759.0 * 3600.0, 3600.0, [Auto; 3], 10.0);
        let mut row = vec![0.0; 14];
        // 1970-01-01 06:00: τ = 0.25 d; daily sin1 = sin(π/2) = 1, weekly sin1 = sin(2π·0.25/7).
        fourier_row(6.0 * 3600.0, &s, &mut row);
        assert!((row[6] - 1.0).abs() < 1e-15 && row[7].abs() < 1e-15);
        assert!((row[0] - (2.0 * std::f64::consts::PI * 0.25 / 7.0).sin()).abs() < 1e-15);
        assert_eq!(feature_names(&s)[13], "daily_delim_8");
        // The recurrence agrees with direct evaluation of every harmonic.
        let t = 1.7e9 + 1234.5;
        fourier_row(t, &s, &mut row);
        let mut column = 0;
        for season in &s {
            for n in 1..=season.order {
                let (sin, cos) = fourier_angle(t / DAY_S, n, season.period_days).sin_cos();
                // Phase rounding at τ ≈ 2·10⁴ d is ~1e-11 per harmonic; 1e-9 bounds both.
                assert!((row[column] - sin).abs() < 1e-9 && (row[column + 1] - cos).abs() < 1e-9);
                column += 2;
            }
        }
    }
}
