//! Daily means from observations at any step: the record's own resolution.
//!
//! An observation at `t` is the mean over `[t, t + duration)` and belongs to the calendar day
//! its start falls on (days are UTC days of naive wall-clock time, as every timestamp in
//! lario). A day's mean is the duration-weighted mean of its observations; the day is
//! complete once its observations cover 24 hours, and a later day's observation closes it
//! in any case (a day with a gap keeps the mean of the hours it has).

use serde::{Deserialize, Serialize};

use crate::forecast::History;
use crate::time::SECONDS_PER_DAY;

/// Slack on "covers 24 hours", for durations that do not add up exactly in floating point.
const COVER_TOLERANCE_S: f64 = 1e-3;

/// The start of the calendar day holding `time_s` [epoch s].
pub fn day_start_s(time_s: f64) -> f64 {
    (time_s / SECONDS_PER_DAY).floor() * SECONDS_PER_DAY
}

/// A day filled by observations so far.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PartialDay {
    /// Start of the day [epoch s].
    pub day_start_s: f64,
    /// Σ value × duration [value·s].
    pub weighted_sum: f64,
    /// Σ duration \[s\].
    pub covered_s: f64,
    /// End of the latest observation [epoch s].
    pub end_s: f64,
}

impl PartialDay {
    /// A day holding one observation.
    pub fn first(start_s: f64, duration_s: f64, value: f64) -> PartialDay {
        PartialDay {
            day_start_s: day_start_s(start_s),
            weighted_sum: value * duration_s,
            covered_s: duration_s,
            end_s: start_s + duration_s,
        }
    }

    /// Adds an observation of the same day.
    pub fn add(&mut self, start_s: f64, duration_s: f64, value: f64) {
        self.weighted_sum += value * duration_s;
        self.covered_s += duration_s;
        self.end_s = start_s + duration_s;
    }

    /// The day's mean so far.
    pub fn mean(&self) -> f64 {
        self.weighted_sum / self.covered_s
    }

    /// Whether the observations cover the whole day.
    pub fn is_complete(&self) -> bool {
        self.covered_s >= SECONDS_PER_DAY - COVER_TOLERANCE_S
    }
}

/// The daily means of a history: the complete days (start, mean), oldest first, and the
/// last day if its rows do not cover it. Each row lasts the history's step (its smallest gap),
/// at most a day.
pub fn daily_means(history: &History) -> (Vec<(f64, f64)>, Option<PartialDay>) {
    let duration = history.step_s().min(SECONDS_PER_DAY);
    let mut days: Vec<(f64, f64)> = Vec::new();
    let mut current: Option<PartialDay> = None;
    for (&t, &value) in history.times_s().iter().zip(history.values()) {
        match current.as_mut() {
            Some(day) if day.day_start_s == day_start_s(t) => day.add(t, duration, value),
            _ => {
                if let Some(day) = current.take() {
                    days.push((day.day_start_s, day.mean()));
                }
                current = Some(PartialDay::first(t, duration, value));
            }
        }
    }
    match current {
        Some(day) if day.is_complete() => {
            days.push((day.day_start_s, day.mean()));
            (days, None)
        }
        other => (days, other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: f64 = 3600.0;
    const D: f64 = SECONDS_PER_DAY;

    #[test]
    fn a_daily_history_gives_one_complete_day_per_row() {
        let history = History::new(vec![0.0, D, 2.0 * D], vec![5.0, 6.0, 7.0]).unwrap();
        let (days, partial) = daily_means(&history);
        assert_eq!(days, vec![(0.0, 5.0), (D, 6.0), (2.0 * D, 7.0)]);
        assert!(partial.is_none());
    }

    #[test]
    fn hours_are_averaged_per_day_and_the_last_day_may_be_partial() {
        // Day 0: 24 hours of value = hour; day 1: 6 hours of 10.
        let times: Vec<f64> = (0..30).map(|h| h as f64 * H).collect();
        let values: Vec<f64> = (0..30)
            .map(|h| if h < 24 { h as f64 } else { 10.0 })
            .collect();
        let (days, partial) = daily_means(&History::new(times, values).unwrap());
        assert_eq!(days, vec![(0.0, 11.5)]);
        let partial = partial.unwrap();
        assert_eq!(partial.day_start_s, D);
        assert_eq!(partial.mean(), 10.0);
        assert_eq!(partial.covered_s, 6.0 * H);
        assert_eq!(partial.end_s, D + 6.0 * H);
        assert!(!partial.is_complete());
    }

    #[test]
    fn a_day_with_a_gap_keeps_the_mean_of_its_hours() {
        // Day 0 has hours 0..12 only; day 1 starts: day 0 is closed with their mean.
        let mut times: Vec<f64> = (0..12).map(|h| h as f64 * H).collect();
        let mut values = vec![4.0; 12];
        times.extend((24..48).map(|h| h as f64 * H));
        values.extend(vec![8.0; 24]);
        let (days, partial) = daily_means(&History::new(times, values).unwrap());
        assert_eq!(days, vec![(0.0, 4.0), (D, 8.0)]);
        assert!(partial.is_none());
    }

    #[test]
    fn days_are_calendar_days() {
        assert_eq!(day_start_s(D + 23.0 * H), D);
        assert_eq!(day_start_s(2.0 * D), 2.0 * D);
        assert_eq!(day_start_s(-1.0), -D);
    }
}
