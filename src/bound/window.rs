//! The window a bound is computed on: days of the Lake Como record with their inflow, the
//! historical release and the observed levels.

use chrono::{Duration, NaiveDate};

use super::problem::DayData;
use super::BoundError;
use crate::controller::DayOfYearTable;
use crate::data::LakeRecord;
use crate::objectives::summer_factor;
use crate::time::day_of_year_365;

/// The longest window [days]: the record's 65 years (1946–2010).
pub const MAX_WINDOW_DAYS: usize = 23_741;

/// Days of the record from a start date.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    /// The first day (the window starts at its 00:00).
    pub start: NaiveDate,
    /// The level at the start \[m\].
    pub level_start_m: f64,
    /// Every day's mean inflow [m³/s].
    pub inflow_m3s: Vec<f64>,
    /// The inflow of the day before the start (the first day's where the record starts):
    /// what a rule measuring the last hour's inflow sees at the start [m³/s].
    pub inflow_before_m3s: f64,
    /// The record's release of every day, the historical regulation's decision [m³/s].
    pub historical_release_m3s: Vec<f64>,
    /// The record's level on every day \[m\].
    pub observed_level_m: Vec<f64>,
}

impl Window {
    /// `days` days of `record` from `start`, starting at `level_start_m` or at the record's
    /// level on `start`.
    pub fn from_record(
        record: &LakeRecord,
        start: NaiveDate,
        days: usize,
        level_start_m: Option<f64>,
    ) -> Result<Window, BoundError> {
        if days == 0 || days > MAX_WINDOW_DAYS {
            return Err(BoundError::Input(format!(
                "a window of {days} days: it must have 1 to {MAX_WINDOW_DAYS}"
            )));
        }
        let last = start + Duration::days(days as i64 - 1);
        let series = [
            ("inflow", &record.inflow_m3s),
            ("release", &record.release_m3s),
            ("level", &record.level_m),
        ];
        let mut values = Vec::with_capacity(3);
        for (name, series) in series {
            let window = series.between(start, last).ok_or_else(|| {
                BoundError::Input(format!(
                    "the record's {name} covers {} to {}, not the window {start} to {last}",
                    series.start,
                    series.end()
                ))
            })?;
            if let Some(d) = window.values.iter().position(|v| !v.is_finite()) {
                return Err(BoundError::Input(format!(
                    "the record's {name} has no value on {}",
                    start + Duration::days(d as i64)
                )));
            }
            values.push(window.values);
        }
        let level_m = values.pop().unwrap_or_default();
        let release = values.pop().unwrap_or_default();
        let inflow = values.pop().unwrap_or_default();
        let level_start_m = level_start_m.unwrap_or(level_m[0]);
        if !level_start_m.is_finite() {
            return Err(BoundError::Input(format!(
                "the start level {level_start_m} is not finite"
            )));
        }
        let inflow_before_m3s = start
            .pred_opt()
            .and_then(|day| record.inflow_m3s.on(day))
            .filter(|v| v.is_finite())
            .unwrap_or(inflow[0]);
        Ok(Window {
            start,
            level_start_m,
            inflow_m3s: inflow,
            inflow_before_m3s,
            historical_release_m3s: release,
            observed_level_m: level_m,
        })
    }

    /// The number of days.
    pub fn days(&self) -> usize {
        self.inflow_m3s.len()
    }

    /// The date of day `d`.
    pub fn date(&self, d: usize) -> NaiveDate {
        self.start + Duration::days(d as i64)
    }

    /// The demand of day `d` [m³/s].
    pub fn demand_m3s(&self, demand: &DayOfYearTable, d: usize) -> f64 {
        demand.values()[day_of_year_365(self.date(d)) - 1]
    }

    /// Every day's data for the program.
    pub fn day_data(&self, demand: &DayOfYearTable) -> Vec<DayData> {
        (0..self.days())
            .map(|d| DayData {
                inflow_m3s: self.inflow_m3s[d],
                demand_m3s: self.demand_m3s(demand, d),
                summer_factor: summer_factor(day_of_year_365(self.date(d))),
            })
            .collect()
    }
}
