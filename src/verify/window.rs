//! A verification window of the record: its history, its hourly truth and the references'
//! forecasts (the climatology ensemble and the two persistences).

use chrono::{Datelike, Duration, NaiveDate, NaiveTime};

use super::{VerifyError, VerifySettings, HOUR_S};
use crate::data::LakeRecord;
use crate::forecast::History;
use crate::time::{epoch_seconds, SECONDS_PER_DAY};

/// One window: the year of history before it and the hourly truth from its first day.
pub(super) struct Window {
    pub year: i32,
    /// Month of the window's first day (1–12).
    pub month: u32,
    /// The window's first day.
    pub first_day: NaiveDate,
    /// FMI-time origin: the first day's 00:00 [epoch s].
    pub start_s: f64,
    /// Origins (hours from `start_s`).
    pub hours: usize,
    /// The daily record of the year before the first day.
    pub history: History,
    /// The record's daily values from the day before the first day (index 0) to the end of
    /// the last origin's horizon or the record's end.
    daily: Vec<f64>,
}

impl Window {
    /// The record's value of hour `hour` from the window's start (its day's value held).
    pub fn value(&self, hour: usize) -> f64 {
        self.daily[hour / 24 + 1]
    }

    /// Whether the record covers hours `..hour` from the window's start.
    pub fn covers(&self, hour: usize) -> bool {
        hour.div_ceil(24) < self.daily.len()
    }

    /// The mean of the 24 hours before hour `origin_h` (persistence of the last day).
    pub fn last_day_mean(&self, origin_h: usize) -> f64 {
        (0..24)
            .map(|h| self.daily[(origin_h + h) / 24])
            .sum::<f64>()
            / 24.0
    }

    /// The value of the hour before hour `origin_h` (persistence of the last hour).
    pub fn last_hour(&self, origin_h: usize) -> f64 {
        self.daily[(origin_h + 23) / 24]
    }

    /// The mean of hours `[from, from + 24)`.
    pub fn block_mean(&self, from: usize) -> f64 {
        (from..from + 24).map(|h| self.value(h)).sum::<f64>() / 24.0
    }
}

fn date(year: i32, month: u32, day: u32) -> Result<NaiveDate, VerifyError> {
    NaiveDate::from_ymd_opt(year, month, day)
        .ok_or_else(|| VerifyError::Input(format!("no date {year}-{month}-{day}")))
}

/// The same date a year earlier (28 February for 29 February).
fn year_before(day: NaiveDate) -> NaiveDate {
    NaiveDate::from_ymd_opt(day.year() - 1, day.month(), day.day())
        .or_else(|| NaiveDate::from_ymd_opt(day.year() - 1, day.month(), 28))
        .unwrap_or(day - Duration::days(365))
}

/// The window of `year` and `month`: its days (the month, or `window_days`), the year of
/// history before it, and the truth as far as the horizon or the record reaches.
pub(super) fn window(
    record: &LakeRecord,
    year: i32,
    month: u32,
    settings: &VerifySettings,
) -> Result<Window, VerifyError> {
    let first_day = date(year, month, 1)?;
    let days = match settings.window_days {
        Some(days) => days,
        None => {
            let next = if month == 12 {
                date(year + 1, 1, 1)?
            } else {
                date(year, month + 1, 1)?
            };
            (next - first_day).num_days() as usize
        }
    };
    let series = &record.inflow_m3s;
    let missing = || {
        VerifyError::Input(format!(
            "the record ({} to {}) does not cover the {year}-{month:02} window and the year \
             before",
            series.start,
            series.end()
        ))
    };
    let history_start = year_before(first_day);
    let w0 = series
        .between(history_start, first_day - Duration::days(1))
        .ok_or_else(missing)?;
    let span_days = days + (settings.span_h()).div_ceil(24) + 1;
    let last = (first_day + Duration::days(span_days as i64)).min(series.end());
    let truth = series
        .between(first_day - Duration::days(1), last)
        .filter(|t| t.values.len() > days)
        .ok_or_else(missing)?;
    if truth.values[..days + 1].iter().any(|v| !v.is_finite()) {
        return Err(VerifyError::Input(format!(
            "the record has a gap in the {year}-{month:02} window"
        )));
    }
    // The truth is used up to its first gap.
    let usable = truth
        .values
        .iter()
        .position(|v| !v.is_finite())
        .unwrap_or(truth.values.len());
    let history_start_s = epoch_seconds(history_start.and_time(NaiveTime::MIN));
    let history = History::new(
        (0..w0.values.len())
            .map(|d| history_start_s + d as f64 * SECONDS_PER_DAY)
            .collect(),
        w0.values.clone(),
    )
    .map_err(|e| VerifyError::Input(format!("the record before {first_day}: {e}")))?;
    Ok(Window {
        year,
        month,
        first_day,
        start_s: epoch_seconds(first_day.and_time(NaiveTime::MIN)),
        hours: days * 24,
        history,
        daily: truth.values[..usable].to_vec(),
    })
}

/// The climatology ensemble at an origin: in each climatology year, the record from the same
/// calendar date as the origin's day (29 February reads 28 February) over `days` days; each
/// member's hour h from the origin is its day's value.
pub(super) struct ClimatologyPaths {
    /// Members, each `days` daily values from the origin's day.
    pub members: Vec<Vec<f64>>,
    /// The origin's hour within its day.
    pub hour_of_day: usize,
}

impl ClimatologyPaths {
    /// Hour `lead` (0-based) from the origin of member `m`.
    pub fn value(&self, m: usize, lead: usize) -> f64 {
        self.members[m][(self.hour_of_day + lead) / 24]
    }

    /// The mean of hours `[from, from + 24)` from the origin of member `m`.
    pub fn block_mean(&self, m: usize, from: usize) -> f64 {
        let start = self.hour_of_day + from;
        let (day, offset) = (start / 24, start % 24);
        let member = &self.members[m];
        if offset == 0 {
            member[day]
        } else {
            ((24 - offset) as f64 * member[day] + offset as f64 * member[day + 1]) / 24.0
        }
    }
}

pub(super) fn climatology_paths(
    record: &LakeRecord,
    years: &[i32],
    window: &Window,
    origin_h: usize,
    span_h: usize,
) -> Result<ClimatologyPaths, VerifyError> {
    let day = window.first_day + Duration::days((origin_h / 24) as i64);
    let hour_of_day = origin_h % 24;
    let days = (hour_of_day + span_h).div_ceil(24) + 1;
    let mut members = Vec::with_capacity(years.len());
    for &year in years {
        let same_day = NaiveDate::from_ymd_opt(year, day.month(), day.day())
            .or_else(|| NaiveDate::from_ymd_opt(year, day.month(), 28))
            .ok_or_else(|| VerifyError::Input(format!("no {day} in {year}")))?;
        let Some(values) = record
            .inflow_m3s
            .between(same_day, same_day + Duration::days(days as i64 - 1))
            .filter(|s| s.values.iter().all(|v| v.is_finite()))
        else {
            // A year whose record ends (or has a gap) inside the horizon is left out.
            continue;
        };
        members.push(values.values);
    }
    if members.len() < 2 {
        return Err(VerifyError::Input(format!(
            "the climatology has {} years covering {day} and the {days} days after it",
            members.len()
        )));
    }
    Ok(ClimatologyPaths {
        members,
        hour_of_day,
    })
}

/// The hour-by-hour clock of a window, for the models' observations.
pub(super) fn hour_start_s(window: &Window, hour: usize) -> f64 {
    window.start_s + hour as f64 * HOUR_S
}
