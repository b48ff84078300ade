//! The observed series a forecaster is fitted to, and its constructors.

use chrono::{NaiveDate, NaiveDateTime, NaiveTime};
use serde::{Deserialize, Serialize};

use super::error::ForecastError;
use crate::data::DailySeries;
use crate::time::epoch_seconds;

/// Seconds per hour.
const HOUR_S: f64 = 3600.0;

/// An observed series: strictly increasing timestamps (epoch seconds, naive wall clock read
/// as UTC) with finite values, at least 2 rows.
///
/// Rows whose value is NaN are dropped on construction, as Prophet drops NaN `y` (spec §2.1).
/// Unlike Prophet, duplicate timestamps are refused (a control loop never observes the same
/// instant twice, and a duplicate is almost always a data error).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct History {
    times_s: Vec<f64>,
    values: Vec<f64>,
}

impl History {
    /// Builds a history from epoch seconds and values (same length). NaN values are skipped;
    /// errors on ±inf values, non-finite timestamps, timestamps that do not strictly increase
    /// (counting NaN rows too), or fewer than 2 rows left.
    pub fn new(times_s: Vec<f64>, values: Vec<f64>) -> Result<History, ForecastError> {
        if times_s.len() != values.len() {
            return Err(ForecastError::InvalidHistory(format!(
                "{} timestamps but {} values",
                times_s.len(),
                values.len()
            )));
        }
        let mut kept_t = Vec::with_capacity(times_s.len());
        let mut kept_y = Vec::with_capacity(values.len());
        for (row, (&t, &y)) in times_s.iter().zip(&values).enumerate() {
            check_row(row, t, y, times_s.get(row.wrapping_sub(1)).copied())?;
            if !y.is_nan() {
                kept_t.push(t);
                kept_y.push(y);
            }
        }
        if kept_t.len() < 2 {
            return Err(ForecastError::InvalidHistory(format!(
                "{} non-NaN rows; at least 2 are needed",
                kept_t.len()
            )));
        }
        Ok(History {
            times_s: kept_t,
            values: kept_y,
        })
    }

    /// Builds a history from timestamps and values; see [`History::new`].
    pub fn from_datetimes(
        times: &[NaiveDateTime],
        values: &[f64],
    ) -> Result<History, ForecastError> {
        History::new(
            times.iter().map(|&t| epoch_seconds(t)).collect(),
            values.to_vec(),
        )
    }

    /// The hourly history of a daily series between `from` and `to` (both included): each
    /// day's value is held for its 24 hours 00:00–23:00 (the daily record has no sub-daily
    /// information). Days with a NaN value give 24 NaN rows, which are skipped.
    /// E.g. the paper's training window W₀ is `from = 1999-01-01, to = 1999-12-31` (8760 rows).
    pub fn hourly_from_daily(
        series: &DailySeries,
        from: NaiveDate,
        to: NaiveDate,
    ) -> Result<History, ForecastError> {
        let days = series.between(from, to).ok_or_else(|| {
            ForecastError::InvalidHistory(format!(
                "the daily series covers {} to {}, not {from} to {to}",
                series.start,
                series.end()
            ))
        })?;
        let t0 = epoch_seconds(from.and_time(NaiveTime::MIN));
        let mut times = Vec::with_capacity(days.values.len() * 24);
        let mut values = Vec::with_capacity(days.values.len() * 24);
        for (day, &value) in days.values.iter().enumerate() {
            for hour in 0..24 {
                times.push(t0 + (day * 24 + hour) as f64 * HOUR_S);
                values.push(value);
            }
        }
        History::new(times, values)
    }

    /// Holds each row's value for every hour from its timestamp up to (excluding) the next
    /// row's, and for 24 hours after the last row: turns a daily history into an hourly one.
    /// Errors if a gap between rows is shorter than one hour or not a whole number of hours.
    pub fn held_hourly(&self) -> Result<History, ForecastError> {
        let mut times = Vec::new();
        let mut values = Vec::new();
        for row in 0..self.len() {
            let t = self.times_s[row];
            let end = self
                .times_s
                .get(row + 1)
                .copied()
                .unwrap_or(t + 24.0 * HOUR_S);
            let hours = (end - t) / HOUR_S;
            if hours < 1.0 || hours.fract() != 0.0 {
                return Err(ForecastError::InvalidHistory(format!(
                    "row {}: a gap of {hours} h cannot be held hourly (whole hours ≥ 1 needed)",
                    row + 1
                )));
            }
            for hour in 0..hours as usize {
                times.push(t + hour as f64 * HOUR_S);
                values.push(self.values[row]);
            }
        }
        History::new(times, values)
    }

    /// Appends one observation after the last. Returns `Ok(false)` (and keeps nothing) if the
    /// value is NaN, as Prophet skips NaN rows; errors on ±inf or a timestamp not strictly
    /// after the last one.
    pub fn push(&mut self, time_s: f64, value: f64) -> Result<bool, ForecastError> {
        check_row(self.len(), time_s, value, Some(self.last_time_s()))?;
        if value.is_nan() {
            return Ok(false);
        }
        self.times_s.push(time_s);
        self.values.push(value);
        Ok(true)
    }

    /// Number of rows (≥ 2).
    pub fn len(&self) -> usize {
        self.times_s.len()
    }

    /// Always false: a history has at least 2 rows.
    pub fn is_empty(&self) -> bool {
        self.times_s.is_empty()
    }

    /// Timestamps [s since 1970-01-01T00:00 UTC].
    pub fn times_s(&self) -> &[f64] {
        &self.times_s
    }

    /// Observed values (in the caller's units, e.g. m³/s).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The last timestamp [epoch s].
    pub fn last_time_s(&self) -> f64 {
        self.times_s[self.times_s.len() - 1]
    }

    /// The history's own step \[s\]: the smallest gap between consecutive timestamps (the
    /// forecast continues at this step). For an hourly history with gaps it is one hour.
    pub fn step_s(&self) -> f64 {
        self.times_s
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min)
    }

    /// A history whose invariants were already checked (used when decoding a state).
    pub(crate) fn validated(self) -> Result<History, ForecastError> {
        History::new(self.times_s, self.values)
    }
}

/// Checks one row: finite timestamp strictly after the previous one, value not ±inf.
fn check_row(row: usize, t: f64, y: f64, previous: Option<f64>) -> Result<(), ForecastError> {
    if !t.is_finite() {
        return Err(ForecastError::InvalidHistory(format!(
            "row {}: timestamp is not finite",
            row + 1
        )));
    }
    if y.is_infinite() {
        return Err(ForecastError::InvalidHistory(format!(
            "row {}: value is {y}",
            row + 1
        )));
    }
    match previous {
        Some(p) if t == p => Err(ForecastError::InvalidHistory(format!(
            "row {}: duplicate timestamp {}",
            row + 1,
            format_epoch_s(t)
        ))),
        Some(p) if t < p => Err(ForecastError::InvalidHistory(format!(
            "row {}: timestamp {} is before the previous row's {} (rows must be sorted)",
            row + 1,
            format_epoch_s(t),
            format_epoch_s(p)
        ))),
        _ => Ok(()),
    }
}

/// ISO-8601 text of an epoch-seconds timestamp (whole seconds when it has no fraction).
pub fn format_epoch_s(t: f64) -> String {
    let whole = t.floor();
    let nanos = ((t - whole) * 1e9).round() as u32;
    match chrono::DateTime::from_timestamp(whole as i64, nanos.min(999_999_999)) {
        Some(stamp) if nanos == 0 => stamp.naive_utc().format("%Y-%m-%dT%H:%M:%S").to_string(),
        Some(stamp) => stamp.naive_utc().format("%Y-%m-%dT%H:%M:%S%.f").to_string(),
        None => format!("{t} s"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_rows_are_skipped_and_rules_enforced() {
        let h = History::new(vec![0.0, 1.0, 2.0, 3.0], vec![1.0, f64::NAN, 2.0, 3.0]).unwrap();
        assert_eq!(h.times_s(), &[0.0, 2.0, 3.0]);
        assert_eq!(h.step_s(), 1.0);
        let err = History::new(vec![0.0, 1.0], vec![1.0, f64::NAN])
            .unwrap_err()
            .to_string();
        assert!(err.contains("1 non-NaN rows"), "{err}");
        let err = History::new(vec![0.0, 1.0], vec![1.0, f64::INFINITY])
            .unwrap_err()
            .to_string();
        assert!(err.contains("row 2") && err.contains("inf"), "{err}");
        let err = History::new(vec![0.0, 0.0, 1.0], vec![1.0, 2.0, 3.0])
            .unwrap_err()
            .to_string();
        assert!(err.contains("duplicate"), "{err}");
        let err = History::new(vec![0.0, 2.0, 1.0], vec![1.0, 2.0, 3.0])
            .unwrap_err()
            .to_string();
        assert!(err.contains("sorted"), "{err}");
    }

    #[test]
    fn push_skips_nan_and_refuses_the_past() {
        let mut h = History::new(vec![0.0, 3600.0], vec![1.0, 2.0]).unwrap();
        assert!(!h.push(7200.0, f64::NAN).unwrap());
        assert!(h.push(7200.0, 3.0).unwrap());
        assert!(h.push(7200.0, 3.0).is_err());
        assert!(h.push(10800.0, f64::NEG_INFINITY).is_err());
        assert_eq!(h.len(), 3);
    }

    #[test]
    fn daily_rows_are_held_for_each_hour() {
        let day = crate::time::SECONDS_PER_DAY;
        let h = History::new(vec![0.0, day, 3.0 * day], vec![1.0, 2.0, 3.0]).unwrap();
        let hourly = h.held_hourly().unwrap();
        assert_eq!(hourly.len(), 24 + 48 + 24);
        assert_eq!(hourly.values()[23], 1.0);
        assert_eq!(hourly.values()[24], 2.0);
        assert_eq!(hourly.values()[71], 2.0);
        assert_eq!(hourly.values()[72], 3.0);
        assert_eq!(hourly.last_time_s(), 3.0 * day + 23.0 * 3600.0);
        let series = DailySeries {
            start: NaiveDate::from_ymd_opt(1999, 12, 30).unwrap(),
            values: vec![5.0, f64::NAN, 7.0],
        };
        let d =
            |m, day| NaiveDate::from_ymd_opt(if m == 12 { 1999 } else { 2000 }, m, day).unwrap();
        let h = History::hourly_from_daily(&series, d(12, 30), d(1, 1)).unwrap();
        assert_eq!(h.len(), 48);
        assert_eq!(format_epoch_s(h.times_s()[24]), "2000-01-01T00:00:00");
        assert!(History::hourly_from_daily(&series, d(12, 30), d(1, 2)).is_err());
    }
}
