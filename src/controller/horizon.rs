//! The horizon's calendar: which day each step of the horizon falls on, and the daily tables
//! (climatology, demand) read along it.
//!
//! The Politecnico di Milano tables have 365 values and no leap day
//! ([`crate::time::day_of_year_365`]); a step is assigned the day its start falls on.

use chrono::{Duration, NaiveDate};
use serde::{Deserialize, Serialize};

use super::ControllerError;
use crate::time::{day_of_year_365, SECONDS_PER_DAY};

/// Maps FMI time to calendar dates from the epoch time of FMI time 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Calendar {
    /// FMI time 0 [s since 1970-01-01 UTC].
    pub start_epoch_s: f64,
}

/// The first instant the calendar maps, 0001-01-01T00:00:00 UTC [s since 1970-01-01].
pub const EARLIEST_EPOCH_S: f64 = -62_135_596_800.0;
/// The end of the last day the calendar maps, 9999-12-31 [s since 1970-01-01]: chrono's dates
/// and the forecaster's timestamps are defined well beyond both ends, so a time inside them
/// never overflows a date computation.
pub const LATEST_EPOCH_S: f64 = 253_402_300_800.0;

impl Calendar {
    /// The date of FMI time `time_s`; a time outside [`Calendar::check_time`]'s range gives the
    /// nearest representable date instead of overflowing.
    pub fn date_at(&self, time_s: f64) -> NaiveDate {
        let epoch = NaiveDate::from_ymd_opt(1970, 1, 1).unwrap_or_default();
        let days = ((self.start_epoch_s + time_s) / SECONDS_PER_DAY).floor();
        let fallback = if days < 0.0 {
            NaiveDate::MIN
        } else {
            NaiveDate::MAX
        };
        if !days.is_finite() {
            return fallback;
        }
        Duration::try_days(days as i64)
            .and_then(|d| epoch.checked_add_signed(d))
            .unwrap_or(fallback)
    }

    /// Checks that FMI time `time_s` falls within the years 1 to 9999 (a huge start time or a
    /// corrupted state would otherwise overflow the date arithmetic of the calendar and the
    /// forecaster); the error says which time and why.
    pub fn check_time(&self, time_s: f64) -> Result<(), String> {
        let epoch_s = self.start_epoch_s + time_s;
        if (EARLIEST_EPOCH_S..LATEST_EPOCH_S).contains(&epoch_s) {
            Ok(())
        } else {
            Err(format!(
                "FMI time {time_s} s from start_date is outside the years 1 to 9999 that the \
                 calendar covers"
            ))
        }
    }

    /// The 365-day-year day (1..=365) of each of the `horizon` steps of `step_s` from `time_s`.
    fn days_over_horizon(
        &self,
        time_s: f64,
        step_s: f64,
        horizon: usize,
    ) -> impl Iterator<Item = usize> + '_ {
        (0..horizon).map(move |i| day_of_year_365(self.date_at(time_s + i as f64 * step_s)))
    }
}

/// A daily table by day of the 365-day year (climatology, demand): 365 values, day 1 first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DayOfYearTable {
    values: Vec<f64>,
}

impl DayOfYearTable {
    /// A table of exactly 365 finite values; `what` names it in the error.
    pub fn new(what: &str, values: Vec<f64>) -> Result<Self, ControllerError> {
        if values.len() != 365 {
            return Err(ControllerError::Setup(format!(
                "{what}: {} values, expected 365 (day 1 to 365)",
                values.len()
            )));
        }
        if let Some(day) = values.iter().position(|v| !v.is_finite()) {
            return Err(ControllerError::Setup(format!(
                "{what}: the value of day {} is {}",
                day + 1,
                values[day]
            )));
        }
        Ok(DayOfYearTable { values })
    }

    /// The values, day 1 first.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The table's value on each of the `horizon` steps of `step_s` from FMI time `time_s`.
    pub fn over_horizon(
        &self,
        calendar: &Calendar,
        time_s: f64,
        step_s: f64,
        horizon: usize,
    ) -> Vec<f64> {
        calendar
            .days_over_horizon(time_s, step_s, horizon)
            .map(|day| self.values[day - 1])
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_calendar_range_is_years_1_to_9999_and_never_overflows() {
        let to_epoch = |y, m, d| {
            NaiveDate::from_ymd_opt(y, m, d)
                .unwrap()
                .and_hms_opt(0, 0, 0)
                .unwrap()
                .and_utc()
                .timestamp() as f64
        };
        assert_eq!(EARLIEST_EPOCH_S, to_epoch(1, 1, 1));
        assert_eq!(LATEST_EPOCH_S, to_epoch(9999, 12, 31) + SECONDS_PER_DAY);
        let calendar = Calendar { start_epoch_s: 0.0 };
        assert!(calendar.check_time(0.0).is_ok());
        for t in [1e300, -1e300, f64::NAN, LATEST_EPOCH_S] {
            assert!(calendar.check_time(t).is_err(), "{t}");
            let _ = calendar.date_at(t);
        }
        assert_eq!(calendar.date_at(1e300), NaiveDate::MAX);
    }
    use crate::time::{epoch_seconds, parse_timestamp};

    fn calendar(start: &str) -> Calendar {
        Calendar {
            start_epoch_s: epoch_seconds(parse_timestamp(start).unwrap()),
        }
    }

    #[test]
    fn hourly_steps_change_day_at_midnight() {
        let table = DayOfYearTable::new("t", (1..=365).map(f64::from).collect()).unwrap();
        // 2000-12-31 22:00: two hours on day 365 (the leap day is folded), then 1 January.
        let c = calendar("2000-12-31T22:00:00");
        assert_eq!(
            table.over_horizon(&c, 0.0, 3600.0, 4),
            vec![365.0, 365.0, 1.0, 1.0]
        );
        // A later FMI time moves along the calendar.
        let c = calendar("2000-01-01T00:00:00");
        assert_eq!(
            table.over_horizon(&c, 86_400.0 * 31.0, 3600.0, 1),
            vec![32.0]
        );
        assert_eq!(
            c.date_at(86_399.0),
            NaiveDate::from_ymd_opt(2000, 1, 1).unwrap()
        );
    }

    #[test]
    fn tables_need_365_finite_values() {
        assert!(DayOfYearTable::new("demand", vec![1.0; 364])
            .unwrap_err()
            .to_string()
            .contains("demand: 364 values"));
        let mut values = vec![1.0; 365];
        values[9] = f64::NAN;
        assert!(DayOfYearTable::new("climatology", values)
            .unwrap_err()
            .to_string()
            .contains("day 10"));
    }
}
