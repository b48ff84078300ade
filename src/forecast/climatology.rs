//! The daily cyclostationary mean ("climatology"), the paper's deterministic benchmark:
//! the mean inflow of each day of the year over 1946–1999 (paper §4).
//!
//! Leap days. The year has 365 day-of-year slots, as the Politecnico di Milano tables
//! ([`crate::time::day_of_year_365`]). Slot d averages the value of that calendar day (month
//! and day) in every year of the window, so every slot averages one value per year; the
//! observations of 29 February are **not** used. Asked for 29 February, the climatology
//! returns the 28 February slot (as `day_of_year_365` maps it). Missing (NaN) days are left
//! out of their slot's mean. Within a day the value is constant: any hour of a date gets the
//! date's value, like the hourly history held from the daily record.

use chrono::{Datelike, NaiveDate, NaiveDateTime};

use super::error::ForecastError;
use crate::constants::CLIMATOLOGY_YEARS;
use crate::data::{DailySeries, LakeRecord};
use crate::time::day_of_year_365;

/// Mean value per day of the 365-day year over a range of years.
#[derive(Debug, Clone, PartialEq)]
pub struct Climatology {
    /// First year averaged.
    pub first_year: i32,
    /// Last year averaged.
    pub last_year: i32,
    day_means: Vec<f64>,
}

impl Climatology {
    /// The climatology of `series` over the calendar years `first_year..=last_year`, which it
    /// must cover. Errors if a day-of-year has no finite value in the window.
    pub fn from_daily(
        series: &DailySeries,
        first_year: i32,
        last_year: i32,
    ) -> Result<Climatology, ForecastError> {
        let (from, to) = match (
            NaiveDate::from_ymd_opt(first_year, 1, 1),
            NaiveDate::from_ymd_opt(last_year, 12, 31),
        ) {
            (Some(from), Some(to)) if from <= to => (from, to),
            _ => {
                return Err(ForecastError::InvalidOption(format!(
                    "bad year range {first_year}–{last_year}"
                )))
            }
        };
        let window = series.between(from, to).ok_or_else(|| {
            ForecastError::InvalidHistory(format!(
                "the daily series ({} to {}) does not cover {first_year}–{last_year}",
                series.start,
                series.end()
            ))
        })?;
        let days = window
            .values
            .iter()
            .enumerate()
            .map(|(offset, &value)| (from + chrono::Duration::days(offset as i64), value));
        let day_means = day_of_year_means(days).map_err(|day| {
            ForecastError::InvalidHistory(format!(
                "day {day} of the year has no value in {first_year}–{last_year}"
            ))
        })?;
        Ok(Climatology {
            first_year,
            last_year,
            day_means,
        })
    }

    /// The paper's benchmark: the Lake Como inflow climatology over 1946–1999 [m³/s].
    pub fn lake_como_inflow(record: &LakeRecord) -> Result<Climatology, ForecastError> {
        Climatology::from_daily(&record.inflow_m3s, CLIMATOLOGY_YEARS.0, CLIMATOLOGY_YEARS.1)
    }

    /// The value for a date (29 February → 28 February).
    pub fn on_date(&self, date: NaiveDate) -> f64 {
        self.day_means[day_of_year_365(date) - 1]
    }

    /// The value at any instant: the value of its date.
    pub fn at(&self, stamp: NaiveDateTime) -> f64 {
        self.on_date(stamp.date())
    }

    /// The value at an epoch-seconds instant (UTC); `None` if out of chrono's range.
    pub fn at_epoch_s(&self, time_s: f64) -> Option<f64> {
        let days = (time_s / crate::time::SECONDS_PER_DAY).floor();
        let date = NaiveDate::from_ymd_opt(1970, 1, 1)?
            .checked_add_signed(chrono::Duration::try_days(days as i64)?)?;
        Some(self.on_date(date))
    }

    /// The 365 slot means, 1 January first.
    pub fn day_means(&self) -> &[f64] {
        &self.day_means
    }
}

/// The mean of each day of the 365-day year over dated daily values, in the order given: 29
/// February and non-finite values left out. `Err(day)` names the first day (1-based) with no
/// value. The one accumulation of [`Climatology`] and of the controller's record climatology
/// (`crate::controller::record`), so that the two agree bit for bit on the same days.
pub fn day_of_year_means(days: impl Iterator<Item = (NaiveDate, f64)>) -> Result<Vec<f64>, usize> {
    let mut sums = vec![0.0; 365];
    let mut counts = vec![0usize; 365];
    for (date, value) in days {
        if is_leap_day(date) || !value.is_finite() {
            continue;
        }
        let slot = day_of_year_365(date) - 1;
        sums[slot] += value;
        counts[slot] += 1;
    }
    sums.into_iter()
        .zip(counts)
        .enumerate()
        .map(|(slot, (sum, count))| {
            if count == 0 {
                Err(slot + 1)
            } else {
                Ok(sum / count as f64)
            }
        })
        .collect()
}

fn is_leap_day(date: NaiveDate) -> bool {
    date.month() == 2 && date.day() == 29
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leap_days_are_excluded_and_mapped_to_28_february() {
        // 1999 (common) and 2000 (leap): value = day index within its year, except 29 Feb.
        let start = NaiveDate::from_ymd_opt(1999, 1, 1).unwrap();
        let mut values: Vec<f64> = (0..365).map(|d| d as f64).collect();
        values.extend((0..366).map(|d| if d == 59 { 1e6 } else { d as f64 + 1000.0 }));
        let series = DailySeries { start, values };
        let c = Climatology::from_daily(&series, 1999, 2000).unwrap();
        let d = |y, m, day| NaiveDate::from_ymd_opt(y, m, day).unwrap();
        // 28 Feb: 58 (1999) and 1058 (2000); 1 Mar: 59 and 1060.
        assert_eq!(c.on_date(d(2024, 2, 28)), 558.0);
        assert_eq!(c.on_date(d(2024, 2, 29)), 558.0);
        assert_eq!(c.on_date(d(2023, 3, 1)), 559.5);
        assert_eq!(c.on_date(d(2023, 12, 31)), (364.0 + 1365.0) / 2.0);
        let noon = d(2023, 3, 1).and_hms_opt(12, 0, 0).unwrap();
        assert_eq!(c.at(noon), 559.5);
        assert!(Climatology::from_daily(&series, 1998, 2000).is_err());
    }
}
