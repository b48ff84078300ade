//! What the controller takes from the inflow record it is given (the FMU's `history_file`,
//! by default the whole daily record 1946–2010): the training history of a window before the
//! start, and the climatology of the years it does not simulate. Plain Rust, no FMI.
//!
//! **The history window.** The forecaster is fitted on the rows dated before the start day
//! (00:00 of `start_date`'s date) and on or after the window's first day: one calendar year
//! before the start day with `history_days = 0` (the default, the paper's window: 1999-01-01 to
//! 1999-12-31 for a start on 2000-01-01), else `history_days` days before it. Where the record
//! begins inside the window, the window is what the record has. The expanding window then grows
//! by every measurement, as before.
//!
//! **The climatology** of the `deterministic-climatology` strategy, when no table is given
//! (`climatology_file` empty, the default), is the day-of-year mean of the record over the
//! years of [`CLIMATOLOGY_YEARS`] (the paper's 1946–1999) that the record spans in full, less
//! the simulated years: the calendar years from that of the experiment's start to that of its
//! last instant (the stop time the importer gave), or, without a stop time, every year from the
//! start's on. For the paper's case (2000-01-01 for 90 days) that is 1946–1999, the paper's own
//! window; for the year 1950 it is 1946–1949 and 1951–1999. Leap days and missing days are
//! left out as in [`crate::forecast::Climatology`], whose numbers it reproduces bit for bit
//! on the same years.

use chrono::{Datelike, Months, NaiveDate};

use super::horizon::Calendar;
use super::{ControllerError, DayOfYearTable};
use crate::constants::CLIMATOLOGY_YEARS;
use crate::forecast::climatology::day_of_year_means;
use crate::forecast::History;
use crate::time::{epoch_seconds, SECONDS_PER_DAY};

/// The most days `history_days` may ask for: 100 years, more than the record's 65.
pub const HISTORY_DAYS_MAX: usize = 36_525;

/// The date of an epoch-seconds instant (UTC), if chrono can represent it.
pub fn date_of_epoch_s(time_s: f64) -> Option<NaiveDate> {
    let days = (time_s / SECONDS_PER_DAY).floor();
    if !days.is_finite() {
        return None;
    }
    NaiveDate::from_ymd_opt(1970, 1, 1)?
        .checked_add_signed(chrono::Duration::try_days(days as i64)?)
}

fn midnight_epoch_s(date: NaiveDate) -> f64 {
    epoch_seconds(date.and_time(chrono::NaiveTime::MIN))
}

/// The first day of the history window of a start on `start_day`: one calendar year before
/// it with `history_days = 0` (29 February goes to 28 February), else `history_days` days.
pub fn window_first_day(start_day: NaiveDate, history_days: usize) -> Option<NaiveDate> {
    if history_days == 0 {
        start_day.checked_sub_months(Months::new(12))
    } else {
        start_day.checked_sub_signed(chrono::Duration::try_days(history_days as i64)?)
    }
}

/// The training history of a start at `start_epoch_s`: the rows of `record` in the window
/// (see the module documentation). The error says what the record holds and what the
/// window asked for.
pub fn history_window(
    record: &History,
    start_epoch_s: f64,
    history_days: usize,
) -> Result<History, ControllerError> {
    let bad = |why: String| ControllerError::History(why);
    if history_days > HISTORY_DAYS_MAX {
        return Err(bad(format!(
            "history_days = {history_days} is more than the {HISTORY_DAYS_MAX} supported"
        )));
    }
    let start_day = date_of_epoch_s(start_epoch_s)
        .ok_or_else(|| bad(format!("start time {start_epoch_s} s is not a date")))?;
    let first_day = window_first_day(start_day, history_days)
        .ok_or_else(|| bad(format!("the window before {start_day} is not a date")))?;
    let (from_s, to_s) = (midnight_epoch_s(first_day), midnight_epoch_s(start_day));
    let times = record.times_s();
    let lo = times.partition_point(|&t| t < from_s);
    let hi = times.partition_point(|&t| t < to_s);
    let span = format!(
        "the history ({} to {})",
        crate::forecast::history::format_epoch_s(times[0]),
        crate::forecast::history::format_epoch_s(record.last_time_s())
    );
    if hi <= lo + 1 {
        return Err(bad(format!(
            "{span} has {} row(s) from {first_day} to the day before the start, {}: a training \
             history needs at least 2 (a later start_date, or a longer history_days)",
            hi.saturating_sub(lo),
            start_day
        )));
    }
    History::new(times[lo..hi].to_vec(), record.values()[lo..hi].to_vec())
        .map_err(|e| bad(format!("{span}: {e}")))
}

/// The calendar years a run simulates: from that of FMI time `start_time_s` to that of the
/// last instant before `stop_time_s` (FMI times from `start_epoch_s`), or every year from the
/// first on (`last` None) without a stop time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimulatedYears {
    /// The first simulated year.
    pub first: i32,
    /// The last, if the run has a stop time.
    pub last: Option<i32>,
}

impl SimulatedYears {
    /// The years of an experiment from `start_time_s` to `stop_time_s` (if defined).
    pub fn of_experiment(
        start_epoch_s: f64,
        start_time_s: f64,
        stop_time_s: Option<f64>,
    ) -> Result<SimulatedYears, ControllerError> {
        let calendar = Calendar { start_epoch_s };
        // The start time must be on the calendar (the same rule and message as every step's).
        calendar
            .check_time(start_time_s)
            .map_err(ControllerError::Setup)?;
        let first = calendar.date_at(start_time_s).year();
        let last = match stop_time_s {
            // A stop time past the calendar's end: every year from the first on.
            Some(stop) if calendar.check_time(stop).is_err() => None,
            // The last instant simulated is just before the stop time.
            Some(stop) if stop > start_time_s => {
                Some(calendar.date_at(stop - 1e-3).year().max(first))
            }
            Some(_) => Some(first),
            None => None,
        };
        Ok(SimulatedYears { first, last })
    }

    /// Whether `year` is simulated.
    pub fn contains(&self, year: i32) -> bool {
        year >= self.first && self.last.is_none_or(|last| year <= last)
    }

    /// `1950` or `1950–1952`, or `1950 on` without a stop time.
    pub fn label(&self) -> String {
        match self.last {
            Some(last) if last == self.first => format!("{}", self.first),
            Some(last) => format!("{}–{last}", self.first),
            None => format!("{} on", self.first),
        }
    }
}

/// The climatology of the record, the years that enter it, by the rule of the module
/// documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordClimatology {
    /// The 365 day-of-year means.
    pub table: DayOfYearTable,
    /// The years averaged, in order.
    pub years: Vec<i32>,
}

impl RecordClimatology {
    /// `1946–1949, 1951–1999` (runs of consecutive years).
    pub fn years_label(&self) -> String {
        let mut runs: Vec<(i32, i32)> = Vec::new();
        for &y in &self.years {
            match runs.last_mut() {
                Some((_, last)) if *last + 1 == y => *last = y,
                _ => runs.push((y, y)),
            }
        }
        runs.iter()
            .map(|&(a, b)| {
                if a == b {
                    format!("{a}")
                } else {
                    format!("{a}–{b}")
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The years of [`CLIMATOLOGY_YEARS`] that `record` spans from 1 January to 31 December,
/// less the simulated ones.
pub fn climatology_years(record: &History, simulated: &SimulatedYears) -> Vec<i32> {
    let (Some(first_day), Some(last_day)) = (
        date_of_epoch_s(record.times_s()[0]),
        date_of_epoch_s(record.last_time_s()),
    ) else {
        return Vec::new();
    };
    (CLIMATOLOGY_YEARS.0..=CLIMATOLOGY_YEARS.1)
        .filter(|&y| {
            first_day <= NaiveDate::from_ymd_opt(y, 1, 1).unwrap_or(NaiveDate::MAX)
                && last_day >= NaiveDate::from_ymd_opt(y, 12, 31).unwrap_or(NaiveDate::MIN)
        })
        .filter(|&y| !simulated.contains(y))
        .collect()
}

/// The day-of-year mean of `record` over `climatology_years(record, simulated)`: each row
/// counts for its date's slot (29 February left out), so a daily record gives one value per
/// year and slot, summed in time order as [`crate::forecast::Climatology::from_daily`] does.
pub fn record_climatology(
    record: &History,
    simulated: &SimulatedYears,
) -> Result<RecordClimatology, ControllerError> {
    let years = climatology_years(record, simulated);
    let bad = |why: String| ControllerError::Setup(format!("climatology: {why}"));
    if years.is_empty() {
        return Err(bad(format!(
            "the record spans no full year of {}–{} outside the simulated years ({}); give a \
             climatology_file or a stop time",
            CLIMATOLOGY_YEARS.0,
            CLIMATOLOGY_YEARS.1,
            simulated.label()
        )));
    }
    let days = record
        .times_s()
        .iter()
        .zip(record.values())
        .filter_map(|(&t, &value)| date_of_epoch_s(t).map(|date| (date, value)))
        .filter(|(date, _)| years.binary_search(&date.year()).is_ok());
    let means = day_of_year_means(days)
        .map_err(|day| bad(format!("day {day} of the year has no value")))?;
    Ok(RecordClimatology {
        table: DayOfYearTable::new("climatology", means)?,
        years,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{data_available, data_dir, synthetic, LakeRecord};
    use crate::forecast::Climatology;

    fn d(y: i32, m: u32, day: u32) -> NaiveDate {
        NaiveDate::from_ymd_opt(y, m, day).unwrap()
    }

    /// A daily history from `from` for `days` days, value = the day's index.
    fn daily(from: NaiveDate, days: usize) -> History {
        let t0 = midnight_epoch_s(from);
        History::new(
            (0..days).map(|i| t0 + i as f64 * SECONDS_PER_DAY).collect(),
            (0..days).map(|i| i as f64).collect(),
        )
        .unwrap()
    }

    #[test]
    fn the_default_window_is_the_calendar_year_before_the_start_day() {
        let record = daily(d(1946, 1, 1), 30_000);
        for (start, first) in [
            (d(2000, 1, 1), d(1999, 1, 1)),
            (d(2002, 10, 1), d(2001, 10, 1)),
            (d(1950, 1, 1), d(1949, 1, 1)),
            // 29 February: a year back is 28 February.
            (d(1996, 2, 29), d(1995, 2, 28)),
        ] {
            let h = history_window(&record, midnight_epoch_s(start), 0).unwrap();
            assert_eq!(date_of_epoch_s(h.times_s()[0]), Some(first), "{start}");
            assert_eq!(
                date_of_epoch_s(h.last_time_s()),
                start.pred_opt(),
                "{start}: the history ends the day before the start"
            );
            assert_eq!(h.len() as i64, (start - first).num_days());
        }
        // A start at noon: the start day is not in the history.
        let noon = midnight_epoch_s(d(2000, 1, 1)) + 12.0 * 3600.0;
        let h = history_window(&record, noon, 0).unwrap();
        assert_eq!(date_of_epoch_s(h.last_time_s()), Some(d(1999, 12, 31)));
        // history_days: exactly that many days.
        let h = history_window(&record, midnight_epoch_s(d(2002, 10, 1)), 30).unwrap();
        assert_eq!(h.len(), 30);
        assert_eq!(date_of_epoch_s(h.times_s()[0]), Some(d(2002, 9, 1)));
    }

    #[test]
    fn a_window_the_record_does_not_hold_is_named() {
        let record = daily(d(1946, 1, 1), 400);
        // The record begins inside the window: what it has.
        let h = history_window(&record, midnight_epoch_s(d(1946, 6, 1)), 0).unwrap();
        assert_eq!(h.len(), 151);
        // Nothing before the record's first day.
        let err = history_window(&record, midnight_epoch_s(d(1946, 1, 1)), 0)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("0 row(s)") && err.contains("1946-01-01") && err.contains("history_days"),
            "{err}"
        );
        let err = history_window(&record, 0.0, HISTORY_DAYS_MAX + 1).unwrap_err();
        assert!(err.to_string().contains("history_days"), "{err}");
    }

    #[test]
    fn the_simulated_years_run_from_the_start_to_the_stop_time() {
        let start = midnight_epoch_s(d(1950, 1, 1));
        let year_s = 365.0 * SECONDS_PER_DAY;
        let one = SimulatedYears::of_experiment(start, 0.0, Some(year_s)).unwrap();
        assert_eq!(
            one,
            SimulatedYears {
                first: 1950,
                last: Some(1950)
            }
        );
        let two = SimulatedYears::of_experiment(start, 0.0, Some(year_s + 3600.0)).unwrap();
        assert_eq!(two.last, Some(1951));
        let open = SimulatedYears::of_experiment(start, 0.0, None).unwrap();
        assert!(open.contains(1950) && open.contains(2010) && !open.contains(1949));
        assert_eq!(open.label(), "1950 on");
        // An experiment starting later than FMI time 0 (1.5 years: mid-1951).
        let later = SimulatedYears::of_experiment(start, 1.5 * year_s, Some(2.5 * year_s)).unwrap();
        assert_eq!(
            later,
            SimulatedYears {
                first: 1951,
                last: Some(1952)
            }
        );
    }

    #[test]
    fn the_climatology_leaves_out_the_simulated_years() {
        let record = daily(d(1946, 1, 1), 65 * 366);
        let start = midnight_epoch_s(d(1950, 1, 1));
        let simulated =
            SimulatedYears::of_experiment(start, 0.0, Some(365.0 * SECONDS_PER_DAY)).unwrap();
        let c = record_climatology(&record, &simulated).unwrap();
        let expected: Vec<i32> = (1946..=1999).filter(|&y| y != 1950).collect();
        assert_eq!(c.years, expected);
        assert_eq!(c.years_label(), "1946–1949, 1951–1999");
        // Day 1's slot: the index of 1 January of each year entering.
        let mean: f64 = expected
            .iter()
            .map(|&y| (d(y, 1, 1) - d(1946, 1, 1)).num_days() as f64)
            .sum::<f64>()
            / expected.len() as f64;
        assert!((c.table.values()[0] - mean).abs() < 1e-9);
        // A start in 1946 without a stop time leaves nothing: the error says what to do.
        let open =
            SimulatedYears::of_experiment(midnight_epoch_s(d(1946, 1, 1)), 0.0, None).unwrap();
        let err = record_climatology(&record, &open).unwrap_err().to_string();
        assert!(
            err.contains("climatology_file") && err.contains("1946 on"),
            "{err}"
        );
        // A year the record does not span in full does not enter.
        let partial = daily(d(1946, 3, 1), 4 * 365);
        let all = SimulatedYears {
            first: 2000,
            last: Some(2000),
        };
        assert_eq!(climatology_years(&partial, &all), vec![1947, 1948, 1949]);
    }

    #[test]
    fn on_the_record_the_paper_case_gets_the_papers_climatology_bit_for_bit() {
        let dir = data_dir();
        let (series, label) = if data_available(&dir) {
            (LakeRecord::load(&dir).unwrap().inflow_m3s, "record")
        } else {
            (
                synthetic::synthetic_daily_inflow(d(1946, 1, 1), 65 * 365 + 16, 7),
                "synthetic",
            )
        };
        let t0 = midnight_epoch_s(series.start);
        let record = History::new(
            (0..series.values.len())
                .map(|i| t0 + i as f64 * SECONDS_PER_DAY)
                .collect(),
            series.values.clone(),
        )
        .unwrap();
        let start = midnight_epoch_s(d(2000, 1, 1));
        let simulated = SimulatedYears::of_experiment(start, 0.0, Some(2160.0 * 3600.0)).unwrap();
        let ours = record_climatology(&record, &simulated).unwrap();
        assert_eq!(ours.years_label(), "1946–1999");
        let papers = Climatology::lake_como_inflow(&LakeRecord {
            inflow_m3s: series.clone(),
            level_m: series.clone(),
            release_m3s: series,
        })
        .unwrap();
        assert_eq!(ours.table.values(), papers.day_means(), "{label}");
    }
}
