//! The lower tail against the record's own low flows. For each season and for the mean inflow
//! over the next 7 and 30 days (the cumulative quantities of those leads), at origins at 00:00:
//!
//! * the record's low flows: the lowest mean over 7 (30) consecutive days starting in the
//!   season in the climatology years, and the 5th percentile of all such means;
//! * the paths' lower tail: the 5th and 1st percentiles and the lowest of the paths' means
//!   pooled over the season's origins (the first [`KEPT_MEMBERS`] paths of each), and the share
//!   of them at or below the record's lowest;
//! * its calibration: the share of origins whose realized mean fell below the paths' own 5th
//!   percentile (5 % for a calibrated lower tail).
//!
//! The test (docs/scenarios.md): in every season, some paths reach the record's lowest 30-day
//! mean, and the realized share below the paths' 5th percentile is at most 10 % (twice nominal).

use chrono::{Datelike, Duration};
use serde::Serialize;

use super::Source;
use crate::data::LakeRecord;
use crate::forecast::sample::percentile_of_sorted;

/// The leads of days whose cumulative means are checked.
pub const LOW_FLOW_LEADS: [usize; 2] = [7, 30];
/// Paths of each origin kept for the pooled quantiles.
pub const KEPT_MEMBERS: usize = 50;
/// Seasons: name and months.
pub const SEASONS: [(&str, [u32; 3]); 4] = [
    ("DJF", [12, 1, 2]),
    ("MAM", [3, 4, 5]),
    ("JJA", [6, 7, 8]),
    ("SON", [9, 10, 11]),
];
/// The most the realized share below the paths' 5th percentile may be (twice nominal).
pub const MAX_SHARE_BELOW_P5: f64 = 0.10;

/// The season (index into [`SEASONS`]) of a month.
pub fn season_of(month: u32) -> usize {
    SEASONS
        .iter()
        .position(|(_, months)| months.contains(&month))
        .unwrap_or(0)
}

/// The lower tail of one source in one season at one lead.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TailTally {
    /// Origins.
    pub origins: usize,
    /// Origins whose realized mean fell below the members' 5th percentile.
    pub below_p5: usize,
    /// The kept members' means, every origin.
    pub pooled: Vec<f64>,
}

impl TailTally {
    /// Adds an origin: the members (any order), their sorted copy, and what happened.
    pub fn add(&mut self, members: &[f64], sorted: &[f64], truth: f64) {
        self.origins += 1;
        if truth < percentile_of_sorted(sorted, 5.0) {
            self.below_p5 += 1;
        }
        self.pooled
            .extend(members.iter().take(KEPT_MEMBERS).copied());
    }
}

/// The record's low flows of a season at a lead.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RecordLowFlow {
    /// The lowest mean over `lead` days starting in the season [m³/s].
    pub lowest: f64,
    /// The 5th percentile of those means [m³/s].
    pub p5: f64,
}

/// The record's low flows of each season and lead over `years` (windows that run past the
/// record or into a gap are left out).
pub fn record_low_flows(record: &LakeRecord, years: &[i32]) -> Vec<(usize, usize, RecordLowFlow)> {
    let series = &record.inflow_m3s;
    let mut out = Vec::new();
    for (season, (_, months)) in SEASONS.iter().enumerate() {
        for lead in LOW_FLOW_LEADS {
            let mut means: Vec<f64> = (0..series.values.len().saturating_sub(lead))
                .filter(|&i| {
                    let date = series.start + Duration::days(i as i64);
                    years.contains(&date.year()) && months.contains(&date.month())
                })
                .map(|i| series.values[i..i + lead].iter().sum::<f64>() / lead as f64)
                .filter(|m| m.is_finite())
                .collect();
            if means.is_empty() {
                continue;
            }
            means.sort_by(f64::total_cmp);
            out.push((
                season,
                lead,
                RecordLowFlow {
                    lowest: means[0],
                    p5: percentile_of_sorted(&means, 5.0),
                },
            ));
        }
    }
    out
}

/// One row of the report's table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LowFlowRow {
    /// The source.
    pub source: String,
    /// Season name.
    pub season: String,
    /// Lead, days.
    pub lead_days: usize,
    /// The record's low flows.
    pub record: RecordLowFlow,
    /// Origins.
    pub origins: usize,
    /// The pooled paths' 5th percentile [m³/s].
    pub pooled_p5: f64,
    /// Their 1st percentile [m³/s].
    pub pooled_p1: f64,
    /// Their lowest [m³/s].
    pub pooled_lowest: f64,
    /// Share of the pooled paths at or below the record's lowest.
    pub share_at_or_below_record_lowest: f64,
    /// Share of origins whose realized mean fell below the paths' 5th percentile.
    pub realized_below_p5: f64,
    /// Some paths reach the record's lowest and the realized share below p5 is at most
    /// [`MAX_SHARE_BELOW_P5`].
    pub pass: bool,
}

/// The table rows of a source.
pub fn rows(
    source: Source,
    tallies: &std::collections::BTreeMap<(Source, usize, usize), TailTally>,
    record: &[(usize, usize, RecordLowFlow)],
) -> Vec<LowFlowRow> {
    let mut out = Vec::new();
    for &(season, lead, low) in record {
        let Some(tally) = tallies.get(&(source, season, lead)) else {
            continue;
        };
        if tally.origins == 0 {
            continue;
        }
        let mut pooled = tally.pooled.clone();
        pooled.sort_by(f64::total_cmp);
        let at_or_below = pooled.partition_point(|&v| v <= low.lowest);
        let share = at_or_below as f64 / pooled.len() as f64;
        let realized = tally.below_p5 as f64 / tally.origins as f64;
        out.push(LowFlowRow {
            source: source.name().into(),
            season: SEASONS[season].0.into(),
            lead_days: lead,
            record: low,
            origins: tally.origins,
            pooled_p5: percentile_of_sorted(&pooled, 5.0),
            pooled_p1: percentile_of_sorted(&pooled, 1.0),
            pooled_lowest: pooled[0],
            share_at_or_below_record_lowest: share,
            realized_below_p5: realized,
            pass: at_or_below > 0 && realized <= MAX_SHARE_BELOW_P5,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seasons_cover_the_year() {
        let mut seen: Vec<u32> = SEASONS.iter().flat_map(|(_, m)| *m).collect();
        seen.sort_unstable();
        assert_eq!(seen, (1..=12).collect::<Vec<_>>());
        assert_eq!(season_of(12), 0);
        assert_eq!(season_of(7), 2);
    }

    #[test]
    fn a_tally_counts_the_lower_tail_and_keeps_a_sample() {
        let mut tally = TailTally::default();
        let members: Vec<f64> = (0..100).map(f64::from).rev().collect();
        let mut sorted = members.clone();
        sorted.sort_by(f64::total_cmp);
        tally.add(&members, &sorted, 1.0); // below p5 = 4.95
        tally.add(&members, &sorted, 10.0);
        assert_eq!((tally.origins, tally.below_p5), (2, 1));
        assert_eq!(tally.pooled.len(), 2 * KEPT_MEMBERS);
        // The first members as drawn, not the lowest.
        assert_eq!(tally.pooled[0], 99.0);
    }
}
