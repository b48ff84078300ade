//! The lake's objectives, one definition for every study: the counts and sums a report quotes
//! ([`LakeObjectives`]) and the weighted convex objective a plan minimises
//! ([`OperatingObjective`], [`OperatingCost`]).
//!
//! Definitions (docs/bound.md §"Objectives" states them for a cross-check with the Python
//! metrics). A window of N days starts at 00:00 of `start`; day d covers hours 24d … 24d + 23,
//! and hour i ends at `level_end_of_hour_m[i]`; the end-of-day level of day d is that of its
//! last hour (24:00). r̄_d is the day's mean actual release, w_d the demand of its day of the
//! 365-day year ([`crate::time::day_of_year_365`]), doy that day number, MEF the environmental
//! flow (5 m³/s), h_flo = 1.24 m, h_D = −0.2 m.
//!
//! - flood days: days with end-of-day level > h_flo (MG `floodDays`, lake-como-model.md §3.4);
//!   per year: divided by the window's calendar years, Σ_d 1/(days in d's year), so a full
//!   calendar year (leap or not) is one year;
//! - flood hours, flood depth-sum: hours with end-of-hour level > h_flo, Σ (h − h_flo)₊ [m·h];
//! - maximum level: over the start level and the end-of-hour levels;
//! - squared deficit (MG `avgDeficitBeta`): (1/N) Σ_d (β_d · max(w_d − max(r̄_d − MEF, 0), 0))²
//!   with β_d = 2 for 121 ≤ doy ≤ 243 ("from May to August"), else 1;
//! - dry hours, dry depth-sum: hours with end-of-hour level < h_D, Σ (h_D − h)₊ [m·h]; dry
//!   days: days with end-of-day level < h_D (EI-23 `staticLow`);
//! - the operating objective, J = w_f·(1/N) Σ_d (h_d − h_f′)₊ + w_i·(squared deficit) +
//!   w_dry·(1/N) Σ_d (h_D′ − h_d)₊ + w_T·(h_T − h_N)₊, over end-of-day levels h_d, with the
//!   surrogate thresholds h_f′ = h_flo − m and h_D′ = h_D + m (margin m, default 1 mm: see
//!   [`OperatingObjective::margin_m`]) and the terminal target h_T.

use chrono::{Datelike, Duration, NaiveDate};
use serde::{Deserialize, Serialize};

use crate::constants as k;
use crate::controller::DayOfYearTable;
use crate::time::day_of_year_365;

/// Hours in a day of the record (its values are daily means held for 24 hours).
pub const HOURS_PER_DAY: usize = 24;

/// First and last day of the year (of [`day_of_year_365`]) on which the deficit is doubled:
/// MG `src/model_lakecomo.cpp` `avgDeficitBeta`, `doy > 120 && doy <= 243`.
pub const SUMMER_DAYS: (usize, usize) = (121, 243);

/// The thresholds of the objectives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    /// Flood level h_flo \[m\] ([`k::FLOOD_LEVEL_M`]).
    pub flood_level_m: f64,
    /// Dry level h_D \[m\] ([`k::DRY_LEVEL_M`]).
    pub dry_level_m: f64,
    /// Environmental flow MEF [m³/s] ([`k::ENVIRONMENTAL_FLOW_M3S`]).
    pub environmental_flow_m3s: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            flood_level_m: k::FLOOD_LEVEL_M,
            dry_level_m: k::DRY_LEVEL_M,
            environmental_flow_m3s: k::ENVIRONMENTAL_FLOW_M3S,
        }
    }
}

/// A window as simulated or planned: the hourly levels and the daily mean releases.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The first day (the window starts at its 00:00).
    pub start: NaiveDate,
    /// The level at the start \[m\].
    pub level_start_m: f64,
    /// The level at the end of every hour, 24 per day \[m\].
    pub level_end_of_hour_m: Vec<f64>,
    /// Every day's mean actual release [m³/s].
    pub release_mean_m3s: Vec<f64>,
}

/// A trajectory that cannot be scored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("trajectory: {0}")]
pub struct TrajectoryError(pub String);

impl Trajectory {
    /// The number of days.
    pub fn days(&self) -> usize {
        self.release_mean_m3s.len()
    }

    /// The level at the end of day `d` (its last hour) \[m\].
    pub fn level_end_of_day_m(&self, d: usize) -> f64 {
        self.level_end_of_hour_m[HOURS_PER_DAY * d + HOURS_PER_DAY - 1]
    }

    /// The end-of-day levels \[m\].
    pub fn levels_end_of_day_m(&self) -> Vec<f64> {
        (0..self.days())
            .map(|d| self.level_end_of_day_m(d))
            .collect()
    }

    /// The date of day `d`.
    pub fn date(&self, d: usize) -> NaiveDate {
        self.start + Duration::days(d as i64)
    }

    /// At least one day, 24 hourly levels a day, every value finite.
    pub fn check(&self) -> Result<(), TrajectoryError> {
        let days = self.days();
        if days == 0 {
            return Err(TrajectoryError("no days".into()));
        }
        if self.level_end_of_hour_m.len() != HOURS_PER_DAY * days {
            return Err(TrajectoryError(format!(
                "{} hourly levels for {days} days, expected {}",
                self.level_end_of_hour_m.len(),
                HOURS_PER_DAY * days
            )));
        }
        let finite = std::iter::once(&self.level_start_m)
            .chain(&self.level_end_of_hour_m)
            .chain(&self.release_mean_m3s)
            .all(|v| v.is_finite());
        if !finite {
            return Err(TrajectoryError("a level or release is not finite".into()));
        }
        Ok(())
    }
}

/// The deficit weight β of a day of the 365-day year: 2 from May to August, else 1.
pub fn summer_factor(day_of_year: usize) -> f64 {
    if (SUMMER_DAYS.0..=SUMMER_DAYS.1).contains(&day_of_year) {
        2.0
    } else {
        1.0
    }
}

/// A day's weighted deficit β·max(w − max(r̄ − MEF, 0), 0) [m³/s] (MG `avgDeficitBeta`).
pub fn daily_deficit_m3s(
    demand_m3s: f64,
    release_mean_m3s: f64,
    environmental_flow_m3s: f64,
    day_of_year: usize,
) -> f64 {
    let diverted = (release_mean_m3s - environmental_flow_m3s).max(0.0);
    summer_factor(day_of_year) * (demand_m3s - diverted).max(0.0)
}

/// The window's length in calendar years: Σ over its days of 1/(days in that day's year).
pub fn calendar_years(start: NaiveDate, days: usize) -> f64 {
    (0..days)
        .map(|d| {
            let year = (start + Duration::days(d as i64)).year();
            let leap = NaiveDate::from_ymd_opt(year, 2, 29).is_some();
            1.0 / if leap { 366.0 } else { 365.0 }
        })
        .sum()
}

/// The daily average squared deficit of a trajectory (MG `avgDeficitBeta`).
pub fn squared_deficit(
    trajectory: &Trajectory,
    demand: &DayOfYearTable,
    environmental_flow_m3s: f64,
) -> f64 {
    let days = trajectory.days();
    let sum: f64 = (0..days)
        .map(|d| {
            let day = day_of_year_365(trajectory.date(d));
            let deficit = daily_deficit_m3s(
                demand.values()[day - 1],
                trajectory.release_mean_m3s[d],
                environmental_flow_m3s,
                day,
            );
            deficit * deficit
        })
        .sum();
    sum / days as f64
}

/// The objectives a report quotes for a window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LakeObjectives {
    /// Days in the window.
    pub days: usize,
    /// The window in calendar years.
    pub years: f64,
    /// Days with end-of-day level > h_flo.
    pub flood_days: usize,
    /// Flood days per calendar year.
    pub flood_days_per_year: f64,
    /// Hours with end-of-hour level > h_flo.
    pub flood_hours: usize,
    /// Σ over hours of (h − h_flo)₊ [m·h].
    pub flood_depth_sum_m_h: f64,
    /// The highest level, start and end-of-hour levels \[m\].
    pub max_level_m: f64,
    /// The daily average squared deficit [(m³/s)²].
    pub squared_deficit: f64,
    /// Hours with end-of-hour level < h_D.
    pub dry_hours: usize,
    /// Σ over hours of (h_D − h)₊ [m·h].
    pub dry_depth_sum_m_h: f64,
    /// Days with end-of-day level < h_D.
    pub dry_days: usize,
    /// The lowest level, start and end-of-hour levels \[m\].
    pub min_level_m: f64,
    /// The level at the end of the window \[m\].
    pub final_level_m: f64,
    /// The regulated storage at the end, A·(h − h0) \[m³\].
    pub final_storage_m3: f64,
    /// The mean release over the window [m³/s].
    pub mean_release_m3s: f64,
}

/// The objectives of `trajectory`.
pub fn lake_objectives(
    trajectory: &Trajectory,
    demand: &DayOfYearTable,
    thresholds: &Thresholds,
) -> Result<LakeObjectives, TrajectoryError> {
    trajectory.check()?;
    let days = trajectory.days();
    let hourly = &trajectory.level_end_of_hour_m;
    let (flood, dry) = (thresholds.flood_level_m, thresholds.dry_level_m);
    let flood_days = (0..days)
        .filter(|&d| trajectory.level_end_of_day_m(d) > flood)
        .count();
    let dry_days = (0..days)
        .filter(|&d| trajectory.level_end_of_day_m(d) < dry)
        .count();
    let years = calendar_years(trajectory.start, days);
    let all_levels = || std::iter::once(trajectory.level_start_m).chain(hourly.iter().copied());
    let final_level_m = hourly[hourly.len() - 1];
    Ok(LakeObjectives {
        days,
        years,
        flood_days,
        flood_days_per_year: flood_days as f64 / years,
        flood_hours: hourly.iter().filter(|&&h| h > flood).count(),
        flood_depth_sum_m_h: hourly.iter().map(|&h| (h - flood).max(0.0)).sum(),
        max_level_m: all_levels().fold(f64::NEG_INFINITY, f64::max),
        squared_deficit: squared_deficit(trajectory, demand, thresholds.environmental_flow_m3s),
        dry_hours: hourly.iter().filter(|&&h| h < dry).count(),
        dry_depth_sum_m_h: hourly.iter().map(|&h| (dry - h).max(0.0)).sum(),
        dry_days,
        min_level_m: all_levels().fold(f64::INFINITY, f64::min),
        final_level_m,
        final_storage_m3: k::LAKE_AREA_M2 * (final_level_m - k::LAKE_H0_M),
        mean_release_m3s: trajectory.release_mean_m3s.iter().sum::<f64>() / days as f64,
    })
}

/// The weighted convex objective of a plan (the module docs give the formula).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OperatingObjective {
    /// w_f, per m of mean daily exceedance (default [`defaults::FLOOD_WEIGHT`]).
    pub flood_weight: f64,
    /// w_i, per (m³/s)² of squared deficit (default 1).
    pub deficit_weight: f64,
    /// w_dry, per m of mean daily dry depth (default [`defaults::DRY_WEIGHT`]).
    pub dry_weight: f64,
    /// w_T, per m of end level below the target (default 0: no terminal term).
    pub terminal_weight: f64,
    /// The terminal target h_T \[m\] (default: the start level, set by the caller).
    pub terminal_level_m: f64,
    /// The surrogate thresholds lie this far inside the band [h_D, h_flo] \[m\] (default
    /// 1 mm). A plan that minimises J rests on a threshold in wet and dry spells (holding the
    /// water costs nothing there); with the kink at the flood level itself, the solver's
    /// rounding would put such days a hair above it and count them as flood days.
    pub margin_m: f64,
}

/// The defaults of [`OperatingObjective`].
pub mod defaults {
    /// Flood weight w_f: 1e5 per m of mean daily exceedance, so that 1 cm above the flood
    /// level every day weighs as a squared deficit of 1000 (m³/s)², about half the historical
    /// regulation's (operations.md, the test years' mean 2081).
    pub const FLOOD_WEIGHT: f64 = 1e5;
    /// Deficit weight w_i.
    pub const DEFICIT_WEIGHT: f64 = 1.0;
    /// Dry weight w_dry, as the flood weight.
    pub const DRY_WEIGHT: f64 = 1e5;
    /// Terminal weight w_T: none.
    pub const TERMINAL_WEIGHT: f64 = 0.0;
    /// Margin of the surrogate thresholds \[m\].
    pub const MARGIN_M: f64 = 0.001;
}

impl OperatingObjective {
    /// The defaults, with the terminal target at `terminal_level_m`.
    pub fn with_terminal_level(terminal_level_m: f64) -> Self {
        OperatingObjective {
            flood_weight: defaults::FLOOD_WEIGHT,
            deficit_weight: defaults::DEFICIT_WEIGHT,
            dry_weight: defaults::DRY_WEIGHT,
            terminal_weight: defaults::TERMINAL_WEIGHT,
            terminal_level_m,
            margin_m: defaults::MARGIN_M,
        }
    }

    /// The flood surrogate threshold h_flo − m \[m\].
    pub fn flood_threshold_m(&self, thresholds: &Thresholds) -> f64 {
        thresholds.flood_level_m - self.margin_m
    }

    /// The dry surrogate threshold h_D + m \[m\].
    pub fn dry_threshold_m(&self, thresholds: &Thresholds) -> f64 {
        thresholds.dry_level_m + self.margin_m
    }

    /// Every weight finite and ≥ 0, the levels finite, the margin in [0, 0.1] m.
    pub fn check(&self) -> Result<(), String> {
        for (name, value) in [
            ("flood_weight", self.flood_weight),
            ("deficit_weight", self.deficit_weight),
            ("dry_weight", self.dry_weight),
            ("terminal_weight", self.terminal_weight),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(format!("{name} = {value} must be finite and >= 0"));
            }
        }
        if !self.terminal_level_m.is_finite() {
            return Err(format!(
                "terminal_level = {} m is not finite",
                self.terminal_level_m
            ));
        }
        if !(0.0..=0.1).contains(&self.margin_m) {
            return Err(format!("margin = {} m must be in [0, 0.1]", self.margin_m));
        }
        Ok(())
    }
}

/// The terms of J for one trajectory: the raw terms and the weighted total.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OperatingCost {
    /// (1/N) Σ_d (h_d − h_f′)₊ \[m\].
    pub mean_flood_exceedance_m: f64,
    /// The squared deficit [(m³/s)²].
    pub squared_deficit: f64,
    /// (1/N) Σ_d (h_D′ − h_d)₊ \[m\].
    pub mean_dry_depth_m: f64,
    /// (h_T − h_N)₊ \[m\].
    pub terminal_shortfall_m: f64,
    /// w_f times the flood term.
    pub flood_cost: f64,
    /// w_i times the squared deficit.
    pub deficit_cost: f64,
    /// w_dry times the dry term.
    pub dry_cost: f64,
    /// w_T times the terminal shortfall.
    pub terminal_cost: f64,
    /// J, the sum of the four costs.
    pub total: f64,
}

/// J of `trajectory` under `objective`.
pub fn operating_cost(
    trajectory: &Trajectory,
    demand: &DayOfYearTable,
    thresholds: &Thresholds,
    objective: &OperatingObjective,
) -> Result<OperatingCost, TrajectoryError> {
    trajectory.check()?;
    objective.check().map_err(TrajectoryError)?;
    let days = trajectory.days();
    let levels = trajectory.levels_end_of_day_m();
    let (flood, dry) = (
        objective.flood_threshold_m(thresholds),
        objective.dry_threshold_m(thresholds),
    );
    let mean = |f: &dyn Fn(f64) -> f64| levels.iter().map(|&h| f(h)).sum::<f64>() / days as f64;
    let mean_flood_exceedance_m = mean(&|h| (h - flood).max(0.0));
    let mean_dry_depth_m = mean(&|h| (dry - h).max(0.0));
    let squared_deficit = squared_deficit(trajectory, demand, thresholds.environmental_flow_m3s);
    let terminal_shortfall_m = (objective.terminal_level_m - levels[days - 1]).max(0.0);
    let flood_cost = objective.flood_weight * mean_flood_exceedance_m;
    let deficit_cost = objective.deficit_weight * squared_deficit;
    let dry_cost = objective.dry_weight * mean_dry_depth_m;
    let terminal_cost = objective.terminal_weight * terminal_shortfall_m;
    Ok(OperatingCost {
        mean_flood_exceedance_m,
        squared_deficit,
        mean_dry_depth_m,
        terminal_shortfall_m,
        flood_cost,
        deficit_cost,
        dry_cost,
        terminal_cost,
        total: flood_cost + deficit_cost + dry_cost + terminal_cost,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demand() -> DayOfYearTable {
        DayOfYearTable::new("demand", (1..=365).map(|d| 100.0 + d as f64).collect()).unwrap()
    }

    fn d(y: i32, m: u32, day: u32) -> NaiveDate {
        NaiveDate::from_ymd_opt(y, m, day).unwrap()
    }

    /// Two days: day 1 ends above the flood level after two hours above it, day 2 ends dry.
    fn two_days(start: NaiveDate) -> Trajectory {
        let mut hourly = vec![1.0; 48];
        hourly[22] = 1.30;
        hourly[23] = 1.25;
        hourly[46] = -0.21;
        hourly[47] = -0.25;
        Trajectory {
            start,
            level_start_m: 1.0,
            level_end_of_hour_m: hourly,
            release_mean_m3s: vec![50.0, 300.0],
        }
    }

    #[test]
    fn the_counts_and_sums_follow_their_definitions() {
        // 1 May 2001 is day 121: doubled.
        let trajectory = two_days(d(2001, 5, 1));
        let o = lake_objectives(&trajectory, &demand(), &Thresholds::default()).unwrap();
        assert_eq!(
            (o.flood_days, o.flood_hours, o.dry_days, o.dry_hours),
            (1, 2, 1, 2)
        );
        assert!((o.flood_depth_sum_m_h - (0.06 + 0.01)).abs() < 1e-12);
        assert!((o.dry_depth_sum_m_h - (0.01 + 0.05)).abs() < 1e-12);
        assert_eq!(
            (o.max_level_m, o.min_level_m, o.final_level_m),
            (1.30, -0.25, -0.25)
        );
        // Day 121: w = 221, r - MEF = 45, d = 2·176; day 122: w = 222 < 295, d = 0.
        assert!((o.squared_deficit - (352.0f64).powi(2) / 2.0).abs() < 1e-9);
        assert!((o.years - 2.0 / 365.0).abs() < 1e-15);
    }

    #[test]
    fn the_deficit_is_doubled_from_may_to_august_only() {
        assert_eq!(summer_factor(120), 1.0);
        assert_eq!(summer_factor(121), 2.0);
        assert_eq!(summer_factor(243), 2.0);
        assert_eq!(summer_factor(244), 1.0);
        // Below the MEF nothing is diverted: the deficit is the whole demand.
        assert_eq!(daily_deficit_m3s(80.0, 3.0, 5.0, 10), 80.0);
        assert_eq!(daily_deficit_m3s(80.0, 100.0, 5.0, 10), 0.0);
        assert_eq!(daily_deficit_m3s(80.0, 45.0, 5.0, 200), 80.0);
    }

    #[test]
    fn a_full_calendar_year_is_one_year() {
        assert!((calendar_years(d(2000, 1, 1), 366) - 1.0).abs() < 1e-12);
        assert!((calendar_years(d(2001, 1, 1), 365) - 1.0).abs() < 1e-12);
        assert!(
            (calendar_years(d(2000, 7, 1), 366) - (184.0 / 366.0 + 182.0 / 365.0)).abs() < 1e-12
        );
    }

    #[test]
    fn the_operating_cost_uses_the_surrogate_thresholds_and_the_weights() {
        let trajectory = two_days(d(2001, 1, 1));
        let mut objective = OperatingObjective::with_terminal_level(0.0);
        objective.terminal_weight = 10.0;
        let cost =
            operating_cost(&trajectory, &demand(), &Thresholds::default(), &objective).unwrap();
        // End-of-day levels 1.25 and -0.25; thresholds 1.239 and -0.199.
        assert!((cost.mean_flood_exceedance_m - 0.011 / 2.0).abs() < 1e-12);
        assert!((cost.mean_dry_depth_m - 0.051 / 2.0).abs() < 1e-12);
        assert!((cost.terminal_shortfall_m - 0.25).abs() < 1e-12);
        let expected = 1e5 * 0.0055 + 1e5 * 0.0255 + 2.5 + cost.squared_deficit;
        assert!((cost.total - expected).abs() < 1e-9, "{cost:?}");
        objective.flood_weight = -1.0;
        let err = operating_cost(&trajectory, &demand(), &Thresholds::default(), &objective);
        assert!(err.unwrap_err().to_string().contains("flood_weight"));
    }

    #[test]
    fn a_malformed_trajectory_is_named() {
        let mut trajectory = two_days(d(2001, 1, 1));
        trajectory.level_end_of_hour_m.pop();
        let err = lake_objectives(&trajectory, &demand(), &Thresholds::default()).unwrap_err();
        assert!(err.to_string().contains("47 hourly levels"), "{err}");
        let mut trajectory = two_days(d(2001, 1, 1));
        trajectory.release_mean_m3s[0] = f64::NAN;
        assert!(lake_objectives(&trajectory, &demand(), &Thresholds::default()).is_err());
    }
}
