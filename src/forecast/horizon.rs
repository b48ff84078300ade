//! The forecast horizon: `steps` control steps (the paper's hourly part), then `days` daily
//! steps (the horizon of weeks).
//!
//! Every step's value is the mean inflow over the step. A scenario model works with calendar
//! days held for each of their hours (the daily record and the Reservoir's inflow table are
//! held so), so a step inside one day takes that day's value, and a daily step that starts
//! within a day (a horizon started at 06:00) is the time-weighted mean of the two days it
//! covers ([`step_mean`]).

use serde::{Deserialize, Serialize};

use super::ForecastError;
use crate::time::SECONDS_PER_DAY;

/// The most daily steps a horizon may have (a year; the controller uses up to 60).
pub const MAX_HORIZON_DAYS: usize = 366;

/// A multi-resolution horizon: `steps` steps of `step_s` seconds from its start, then `days`
/// steps of one day each. `days = 0` is the paper's horizon.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Horizon {
    /// Steps of `step_s` (H: the paper's 24 hourly steps).
    pub steps: usize,
    /// Length of those steps [s] (the control step, 3600).
    pub step_s: f64,
    /// Daily steps after them (D).
    pub days: usize,
}

impl Horizon {
    /// `steps` steps of `step_s` and no daily step (the paper's horizon).
    pub const fn single(steps: usize, step_s: f64) -> Horizon {
        Horizon {
            steps,
            step_s,
            days: 0,
        }
    }

    /// `steps` steps of `step_s`, then `days` daily steps.
    pub const fn new(steps: usize, step_s: f64, days: usize) -> Horizon {
        Horizon {
            steps,
            step_s,
            days,
        }
    }

    /// Steps in all, H + D.
    pub fn len(&self) -> usize {
        self.steps + self.days
    }

    /// No step at all.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Seconds from the start to the end of the last step.
    pub fn span_s(&self) -> f64 {
        self.steps as f64 * self.step_s + self.days as f64 * SECONDS_PER_DAY
    }

    /// Start and length [s] of step `i` (0-based) of a horizon starting at `start_s`.
    pub fn step(&self, start_s: f64, i: usize) -> (f64, f64) {
        if i < self.steps {
            (start_s + i as f64 * self.step_s, self.step_s)
        } else {
            let fine = self.steps as f64 * self.step_s;
            (
                start_s + fine + (i - self.steps) as f64 * SECONDS_PER_DAY,
                SECONDS_PER_DAY,
            )
        }
    }

    /// Refuses an empty horizon, a step that is not positive and finite, and more than
    /// [`MAX_HORIZON_DAYS`] daily steps.
    pub fn validate(&self) -> Result<(), ForecastError> {
        if self.is_empty() || !(self.step_s > 0.0 && self.step_s.is_finite()) {
            return Err(ForecastError::InvalidOption(format!(
                "a forecast needs >= 1 step of > 0 s (got {} of {} s and {} days)",
                self.steps, self.step_s, self.days
            )));
        }
        if self.days > MAX_HORIZON_DAYS {
            return Err(ForecastError::InvalidOption(format!(
                "a horizon has at most {MAX_HORIZON_DAYS} daily steps (got {})",
                self.days
            )));
        }
        Ok(())
    }
}

/// The days a step covers and the share of the step each takes: `(index, weight)` with
/// `index` counted in days from `first_day_s` (a midnight) and the weights summing to 1.
pub fn day_weights(start_s: f64, length_s: f64, first_day_s: f64) -> Vec<(usize, f64)> {
    let index = |t: f64| ((t - first_day_s) / SECONDS_PER_DAY).floor().max(0.0) as usize;
    let end_s = start_s + length_s;
    let first = index(start_s);
    // The last instant of the step belongs to the day before `end_s` when `end_s` is midnight.
    let last = index(end_s - 1e-6 * length_s);
    if first == last {
        return vec![(first, 1.0)];
    }
    (first..=last)
        .map(|day| {
            let day_start = first_day_s + day as f64 * SECONDS_PER_DAY;
            let overlap = end_s.min(day_start + SECONDS_PER_DAY) - start_s.max(day_start);
            (day, overlap.max(0.0) / length_s)
        })
        .collect()
}

/// The mean over `[start_s, start_s + length_s)` of calendar-day values held for each hour
/// of their day: `day_value(i)` is the value of day `first_day_s + i` days. A step inside one
/// day is that day's value, exactly.
pub fn step_mean(
    start_s: f64,
    length_s: f64,
    first_day_s: f64,
    day_value: impl Fn(usize) -> f64,
) -> f64 {
    match day_weights(start_s, length_s, first_day_s).as_slice() {
        [(day, _)] => day_value(*day),
        weights => weights.iter().map(|&(day, w)| w * day_value(day)).sum(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: f64 = 3600.0;
    const D: f64 = SECONDS_PER_DAY;

    #[test]
    fn steps_are_hourly_then_daily() {
        let horizon = Horizon::new(24, H, 3);
        assert_eq!(horizon.len(), 27);
        assert_eq!(horizon.span_s(), 4.0 * D);
        assert_eq!(horizon.step(100.0, 0), (100.0, H));
        assert_eq!(horizon.step(100.0, 23), (100.0 + 23.0 * H, H));
        assert_eq!(horizon.step(100.0, 24), (100.0 + D, D));
        assert_eq!(horizon.step(100.0, 26), (100.0 + 3.0 * D, D));
        assert!(Horizon::single(24, H).validate().is_ok());
        assert!(Horizon::new(0, H, 0).validate().is_err());
        assert!(Horizon::new(24, 0.0, 1).validate().is_err());
        assert!(Horizon::new(24, H, MAX_HORIZON_DAYS + 1)
            .validate()
            .is_err());
        // Daily steps only is a horizon too.
        assert!(Horizon::new(0, H, 5).validate().is_ok());
    }

    #[test]
    fn a_step_averages_the_days_it_covers() {
        let values = [10.0, 20.0, 40.0];
        let day = |i: usize| values[i];
        // Inside a day: the day's value itself.
        assert_eq!(step_mean(5.0 * H, H, 0.0, day), 10.0);
        assert_eq!(step_mean(23.0 * H, H, 0.0, day), 10.0);
        assert_eq!(step_mean(D, D, 0.0, day), 20.0);
        // A day from 06:00: 18 h of day 0 and 6 h of day 1.
        assert!(
            (step_mean(6.0 * H, D, 0.0, day) - (18.0 * 10.0 + 6.0 * 20.0) / 24.0).abs() < 1e-12
        );
        assert_eq!(day_weights(6.0 * H, D, 0.0), vec![(0, 0.75), (1, 0.25)]);
        assert_eq!(day_weights(D, D, 0.0), vec![(1, 1.0)]);
        // Two days from 12:00 of day 0: 12 h, 24 h, 12 h.
        let mean = step_mean(12.0 * H, 2.0 * D, 0.0, day);
        assert!((mean - (12.0 * 10.0 + 24.0 * 20.0 + 12.0 * 40.0) / 48.0).abs() < 1e-12);
    }
}
