//! The embedded default for a machine without the Lake Como data folder: a Lake-Como-like
//! synthetic inflow and demand, made by the project from a few monthly statistics of the record.
//!
//! Inflow: daily, log-normal around a smooth seasonal cycle, `q_d = m(d)·exp(x_d − σ²/2)` with
//! `x_d = φ·x_{d−1} + √(1−φ²)·σ·ε_d`, `ε_d ~ N(0, 1)`, seeded. The mean cycle `m(d)` interpolates
//! linearly between the monthly means below, placed at mid-month.
//! Demand: the monthly means of the downstream demand, held for each day of the month.

use chrono::{Datelike, Duration, NaiveDate};
use rand::{rngs::StdRng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

use super::DailySeries;

/// Monthly mean inflow [m³/s], January to December, of the observed record 1946–1999
/// (gym4real `water_inflow_*.csv`, computed by the project on 2026-12-14, NaN days skipped).
pub const MONTHLY_MEAN_INFLOW_M3S: [f64; 12] = [
    83.5, 85.1, 96.8, 138.4, 225.4, 274.2, 220.8, 171.2, 182.2, 176.5, 140.4, 93.7,
];

/// Standard deviation σ of the daily log-inflow around the monthly mean, 1946–1999 (same source).
pub const LOG_INFLOW_SD: f64 = 0.51;

/// Lag-one autocorrelation φ of that daily log anomaly, 1946–1999 (same source).
pub const LOG_INFLOW_LAG1: f64 = 0.73;

/// Monthly means [m³/s] of the downstream demand, MG `data/comoDemand.txt` (computed by the
/// project from the 365 daily values).
pub const MONTHLY_MEAN_DEMAND_M3S: [f64; 12] = [
    88.2, 88.2, 75.7, 118.1, 178.0, 220.2, 226.2, 213.0, 174.6, 123.6, 84.5, 87.1,
];

/// The seasonal mean inflow on `date`: linear between mid-month means, cyclic over the year.
pub fn seasonal_mean_inflow_m3s(date: NaiveDate) -> f64 {
    let month = date.month0() as usize;
    let days_in_month = days_in_month(date) as f64;
    // Position relative to this month's middle, in months.
    let offset = (date.day() as f64 - 0.5 - days_in_month / 2.0) / days_in_month;
    let (a, b, w) = if offset >= 0.0 {
        (month, (month + 1) % 12, offset)
    } else {
        ((month + 11) % 12, month, 1.0 + offset)
    };
    MONTHLY_MEAN_INFLOW_M3S[a] * (1.0 - w) + MONTHLY_MEAN_INFLOW_M3S[b] * w
}

fn days_in_month(date: NaiveDate) -> u32 {
    let first = date.with_day(1).unwrap_or(date);
    let next = if first.month() == 12 {
        NaiveDate::from_ymd_opt(first.year() + 1, 1, 1)
    } else {
        NaiveDate::from_ymd_opt(first.year(), first.month() + 1, 1)
    };
    next.map_or(30, |n| (n - first).num_days() as u32)
}

/// A synthetic daily inflow series of `days` days from `start`, reproducible for a seed.
pub fn synthetic_daily_inflow(start: NaiveDate, days: usize, seed: u64) -> DailySeries {
    let mut rng = StdRng::seed_from_u64(seed);
    let innovation_sd = (1.0 - LOG_INFLOW_LAG1 * LOG_INFLOW_LAG1).sqrt() * LOG_INFLOW_SD;
    let mut anomaly: f64 = {
        let e: f64 = StandardNormal.sample(&mut rng);
        e * LOG_INFLOW_SD
    };
    let values = (0..days)
        .map(|d| {
            let date = start + Duration::days(d as i64);
            let value = seasonal_mean_inflow_m3s(date)
                * (anomaly - 0.5 * LOG_INFLOW_SD * LOG_INFLOW_SD).exp();
            let e: f64 = StandardNormal.sample(&mut rng);
            anomaly = LOG_INFLOW_LAG1 * anomaly + innovation_sd * e;
            value
        })
        .collect();
    DailySeries { start, values }
}

/// The synthetic demand, 365 daily values (day-of-year table, no leap day).
pub fn synthetic_demand() -> Vec<f64> {
    let common_year = NaiveDate::from_ymd_opt(2001, 1, 1).unwrap_or_default();
    (0..365)
        .map(|d| MONTHLY_MEAN_DEMAND_M3S[(common_year + Duration::days(d)).month0() as usize])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synthetic_inflow_has_the_record_seasonality_and_is_reproducible() {
        let start = NaiveDate::from_ymd_opt(1946, 1, 1).unwrap();
        let a = synthetic_daily_inflow(start, 365 * 100, 7);
        assert_eq!(a, synthetic_daily_inflow(start, 365 * 100, 7));
        assert_ne!(a, synthetic_daily_inflow(start, 365 * 100, 8));
        assert!(a.values.iter().all(|q| q.is_finite() && *q > 0.0));
        // Over 100 years each month's mean is within 10 % of the seasonal cycle's (the standard
        // error of a monthly mean is about 2 % here: σ ≈ 0.5, ~3100 days, φ = 0.73).
        let mut sums = [(0.0, 0.0, 0usize); 12];
        for (d, q) in a.values.iter().enumerate() {
            let date = start + Duration::days(d as i64);
            let m = date.month0() as usize;
            sums[m].0 += q;
            sums[m].1 += seasonal_mean_inflow_m3s(date);
            sums[m].2 += 1;
        }
        for (m, (sum, reference, _)) in sums.iter().enumerate() {
            assert!(
                (sum / reference - 1.0).abs() < 0.1,
                "month {m}: {sum} vs {reference}"
            );
        }
        // And the cycle itself passes through the record's monthly means at mid-month.
        let mid_june = NaiveDate::from_ymd_opt(2001, 6, 15).unwrap();
        assert!((seasonal_mean_inflow_m3s(mid_june) - 274.2).abs() < 3.0);
    }

    #[test]
    fn synthetic_demand_follows_the_monthly_means() {
        let demand = synthetic_demand();
        assert_eq!(demand.len(), 365);
        assert_eq!(demand[0], 88.2);
        assert_eq!(demand[364], 87.1);
        assert_eq!(demand[190], 226.2); // 10 July
    }
}
