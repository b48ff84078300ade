//! Calendar helpers: ISO-8601 timestamps, epoch seconds and days, the 365-day year of the
//! Lake Como tables.

use chrono::{Datelike, NaiveDate, NaiveDateTime, NaiveTime};

/// Seconds in a calendar day (UTC has no leap seconds in chrono's arithmetic).
pub const SECONDS_PER_DAY: f64 = 86_400.0;

/// A timestamp that could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("not an ISO-8601 timestamp: {0:?} (expected e.g. 2000-01-01 or 2000-01-01T00:00:00)")]
pub struct TimestampError(pub String);

/// Parses `YYYY-MM-DD`, `YYYY-MM-DD HH:MM[:SS[.f]]` or the same with `T`, with an optional
/// trailing `Z` (UTC is the only zone used; an offset other than Z is refused).
pub fn parse_timestamp(text: &str) -> Result<NaiveDateTime, TimestampError> {
    let trimmed = text.trim();
    let body = trimmed.strip_suffix('Z').unwrap_or(trimmed);
    if let Ok(date) = NaiveDate::parse_from_str(body, "%Y-%m-%d") {
        return Ok(date.and_time(NaiveTime::MIN));
    }
    for format in [
        "%Y-%m-%dT%H:%M:%S%.f",
        "%Y-%m-%d %H:%M:%S%.f",
        "%Y-%m-%dT%H:%M",
        "%Y-%m-%d %H:%M",
    ] {
        if let Ok(stamp) = NaiveDateTime::parse_from_str(body, format) {
            return Ok(stamp);
        }
    }
    Err(TimestampError(text.to_string()))
}

/// Seconds since 1970-01-01T00:00:00 (UTC), as f64.
pub fn epoch_seconds(stamp: NaiveDateTime) -> f64 {
    let utc = stamp.and_utc();
    utc.timestamp() as f64 + f64::from(utc.timestamp_subsec_nanos()) * 1e-9
}

/// Days since the Unix epoch, as f64 (Prophet's Fourier time, prophet-model.md).
pub fn epoch_days(stamp: NaiveDateTime) -> f64 {
    epoch_seconds(stamp) / SECONDS_PER_DAY
}

/// The timestamp `seconds` after `start` (rounded to the nanosecond).
pub fn add_seconds(start: NaiveDateTime, seconds: f64) -> NaiveDateTime {
    start + chrono::Duration::nanoseconds((seconds * 1e9).round() as i64)
}

/// Day of the 365-day year used by the Politecnico di Milano tables (1..=365).
///
/// The tables (comoDemand.txt, MEF_como.txt) have no leap day. A date is mapped by its month
/// and day in a common year: 29 February takes 28 February's value (day 59), and 1 March is
/// day 60 in every year, so a leap year repeats one day rather than shifting the season.
pub fn day_of_year_365(date: NaiveDate) -> usize {
    const CUMULATIVE_DAYS: [usize; 12] = [0, 31, 59, 90, 120, 151, 181, 212, 243, 273, 304, 334];
    let month_index = date.month0() as usize;
    let day = (date.day() as usize).min(if month_index == 1 { 28 } else { 31 });
    CUMULATIVE_DAYS[month_index] + day
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_usual_forms() {
        let want = NaiveDate::from_ymd_opt(2000, 1, 1)
            .unwrap()
            .and_hms_opt(0, 0, 0)
            .unwrap();
        for text in [
            "2000-01-01",
            "2000-01-01T00:00:00",
            "2000-01-01 00:00",
            "2000-01-01T00:00:00Z",
        ] {
            assert_eq!(parse_timestamp(text).unwrap(), want, "{text}");
        }
        assert!(parse_timestamp("01/01/2000").is_err());
        assert!(parse_timestamp("").is_err());
    }

    #[test]
    fn epoch_days_of_2000() {
        let stamp = parse_timestamp("2000-01-01").unwrap();
        assert_eq!(epoch_days(stamp), 10_957.0);
    }

    #[test]
    fn leap_day_repeats_28_february() {
        let d = |y, m, day| NaiveDate::from_ymd_opt(y, m, day).unwrap();
        assert_eq!(day_of_year_365(d(2000, 1, 1)), 1);
        assert_eq!(day_of_year_365(d(2000, 2, 28)), 59);
        assert_eq!(day_of_year_365(d(2000, 2, 29)), 59);
        assert_eq!(day_of_year_365(d(2000, 3, 1)), 60);
        assert_eq!(day_of_year_365(d(1999, 3, 1)), 60);
        assert_eq!(day_of_year_365(d(2000, 12, 31)), 365);
    }
}
