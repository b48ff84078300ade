//! Scores of a probabilistic forecast given as an ensemble (K members) against the value
//! that happened, and their running means.
//!
//! * CRPS of the empirical distribution of the members (the "non-fair" ensemble CRPS):
//!   `CRPS = (1/K) Σ_i |x_i − y| − (1/(2K²)) Σ_i Σ_j |x_i − x_j|`; with the members sorted,
//!   `Σ_i Σ_j |x_i − x_j| = 2 Σ_i (2i − K + 1) x_(i)` (i from 0). A single member gives the
//!   absolute error.
//! * PIT: the members' empirical CDF at y, `(#{x < y} + u·#{x = y}) / K` with u uniform on
//!   [0, 1) (ties are spread, so a calibrated forecast gives a flat histogram even when many
//!   members are equal, e.g. clipped at 0 or a day already observed).
//! * The 10–90 % band: below when `y < p10`, above when `y > p90`, p10 and p90 the members'
//!   percentiles with numpy's linear interpolation (as every percentile in lario). This count is
//!   inclusive: when every member equals `y` (a value the model already knows, such as the rest
//!   of a day whose daily value has been observed) the band is one point and always covers, so
//!   a forecast that is right with certainty raises the coverage above the nominal 80 %.
//! * The same band read on the randomized PIT (`pit_band`): below when PIT < 0.1, above when
//!   PIT > 0.9. Ties between `y` and members are broken at random, the standard treatment of
//!   rank histograms and PITs of forecasts with point masses (Hamill 2001, Mon. Wea. Rev. 129,
//!   550–560; Czado, Gneiting & Held 2009, Biometrics 65, 1254–1261), so a calibrated forecast
//!   counts inside 80 % of the time whether or not some of its cases are certain. Where `y` ties
//!   with no member the two counts differ only by the percentile interpolation (at most one
//!   member's rank). Both are reported; docs/scenarios.md says which target uses which.

use serde::Serialize;

use crate::forecast::sample::{
    percentile_of_sorted, INTERVAL_LOWER_PERCENTILE, INTERVAL_UPPER_PERCENTILE,
};

/// Bins of the PIT histogram.
pub const PIT_BINS: usize = 10;

/// The CRPS of sorted members against `y`.
pub fn crps_sorted(sorted: &[f64], y: f64) -> f64 {
    let k = sorted.len() as f64;
    let mean_abs = sorted.iter().map(|x| (x - y).abs()).sum::<f64>() / k;
    let spread: f64 = sorted
        .iter()
        .enumerate()
        .map(|(i, x)| (2.0 * i as f64 - k + 1.0) * x)
        .sum();
    mean_abs - spread / (k * k)
}

/// The randomized PIT of `y` among sorted members, `u` uniform on [0, 1).
pub fn pit_sorted(sorted: &[f64], y: f64, u: f64) -> f64 {
    let below = sorted.partition_point(|&x| x < y);
    let equal = sorted[below..].partition_point(|&x| x <= y);
    (below as f64 + u * equal as f64) / sorted.len() as f64
}

/// Where y fell against the members' 10–90 % band.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Band {
    /// Below p10.
    Below,
    /// Within [p10, p90].
    Inside,
    /// Above p90.
    Above,
}

/// The band outcome of `y` among sorted members.
pub fn band_sorted(sorted: &[f64], y: f64) -> Band {
    if y < percentile_of_sorted(sorted, INTERVAL_LOWER_PERCENTILE) {
        Band::Below
    } else if y > percentile_of_sorted(sorted, INTERVAL_UPPER_PERCENTILE) {
        Band::Above
    } else {
        Band::Inside
    }
}

/// Where the randomized PIT fell against the central 80 % of [0, 1]: the band of
/// [`band_sorted`] with ties broken at random.
pub fn pit_band(pit: f64) -> Band {
    if pit < INTERVAL_LOWER_PERCENTILE / 100.0 {
        Band::Below
    } else if pit > INTERVAL_UPPER_PERCENTILE / 100.0 {
        Band::Above
    } else {
        Band::Inside
    }
}

/// Every score of one forecast case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaseScore {
    /// What happened.
    pub truth: f64,
    /// Ensemble mean (the point forecast).
    pub mean: f64,
    /// 10th and 90th percentiles.
    pub p10: f64,
    /// 90th percentile.
    pub p90: f64,
    /// CRPS.
    pub crps: f64,
    /// PIT (NaN for a point forecast).
    pub pit: f64,
    /// Band outcome (None for a point forecast).
    pub band: Option<Band>,
    /// Band outcome on the randomized PIT, ties broken at random (None for a point forecast).
    pub pit_band: Option<Band>,
}

/// Scores members (any order; sorted in place) against `truth`; one member is a point
/// forecast (no band, no PIT).
pub fn score(members: &mut [f64], truth: f64, u: f64) -> CaseScore {
    members.sort_unstable_by(f64::total_cmp);
    let mean = members.iter().sum::<f64>() / members.len() as f64;
    let point = members.len() == 1;
    let pit = if point {
        f64::NAN
    } else {
        pit_sorted(members, truth, u)
    };
    CaseScore {
        truth,
        mean,
        p10: percentile_of_sorted(members, INTERVAL_LOWER_PERCENTILE),
        p90: percentile_of_sorted(members, INTERVAL_UPPER_PERCENTILE),
        crps: crps_sorted(members, truth),
        pit,
        band: (!point).then(|| band_sorted(members, truth)),
        pit_band: (!point).then(|| pit_band(pit)),
    }
}

/// Running sums of the scores of many cases.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tally {
    /// Cases.
    pub n: usize,
    /// Cases with a band (ensembles).
    pub n_band: usize,
    below: usize,
    inside: usize,
    above: usize,
    pit_below: usize,
    pit_inside: usize,
    pit_above: usize,
    crps: f64,
    abs_error: f64,
    squared_error: f64,
    error: f64,
    pit: [usize; PIT_BINS],
}

/// The means of a [`Tally`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Cases.
    pub n: usize,
    /// Share of the cases inside the 10–90 % band (NaN for a point forecast).
    pub coverage: f64,
    /// Share below p10.
    pub below_p10: f64,
    /// Share above p90.
    pub above_p90: f64,
    /// Share inside the band read on the randomized PIT (ties broken at random).
    pub pit_coverage: f64,
    /// Share with PIT below 0.1.
    pub pit_below: f64,
    /// Share with PIT above 0.9.
    pub pit_above: f64,
    /// Mean CRPS.
    pub crps: f64,
    /// Mean absolute error of the ensemble mean.
    pub mae: f64,
    /// Root mean squared error of the ensemble mean.
    pub rmse: f64,
    /// Mean error of the ensemble mean (forecast − truth).
    pub bias: f64,
    /// PIT histogram: share of the cases in each tenth of [0, 1].
    pub pit: [f64; PIT_BINS],
}

impl Tally {
    /// Adds a case.
    pub fn add(&mut self, case: &CaseScore) {
        self.n += 1;
        let error = case.mean - case.truth;
        self.crps += case.crps;
        self.abs_error += error.abs();
        self.squared_error += error * error;
        self.error += error;
        if let Some(band) = case.band {
            self.n_band += 1;
            match band {
                Band::Below => self.below += 1,
                Band::Inside => self.inside += 1,
                Band::Above => self.above += 1,
            }
            match case.pit_band.unwrap_or(band) {
                Band::Below => self.pit_below += 1,
                Band::Inside => self.pit_inside += 1,
                Band::Above => self.pit_above += 1,
            }
            let bin = ((case.pit * PIT_BINS as f64).floor() as usize).min(PIT_BINS - 1);
            self.pit[bin] += 1;
        }
    }

    /// Adds every case of another tally.
    pub fn merge(&mut self, other: &Tally) {
        self.n += other.n;
        self.n_band += other.n_band;
        self.below += other.below;
        self.inside += other.inside;
        self.above += other.above;
        self.pit_below += other.pit_below;
        self.pit_inside += other.pit_inside;
        self.pit_above += other.pit_above;
        self.crps += other.crps;
        self.abs_error += other.abs_error;
        self.squared_error += other.squared_error;
        self.error += other.error;
        for (a, b) in self.pit.iter_mut().zip(other.pit) {
            *a += b;
        }
    }

    /// The means.
    pub fn summary(&self) -> Summary {
        let n = self.n.max(1) as f64;
        let share = |count: usize| {
            if self.n_band == 0 {
                f64::NAN
            } else {
                count as f64 / self.n_band as f64
            }
        };
        Summary {
            n: self.n,
            coverage: share(self.inside),
            below_p10: share(self.below),
            above_p90: share(self.above),
            pit_coverage: share(self.pit_inside),
            pit_below: share(self.pit_below),
            pit_above: share(self.pit_above),
            crps: self.crps / n,
            mae: self.abs_error / n,
            rmse: (self.squared_error / n).sqrt(),
            bias: self.error / n,
            pit: self.pit.map(share),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// CRPS straight from its definition, E|X − y| − ½ E|X − X'|.
    fn crps_by_definition(members: &[f64], y: f64) -> f64 {
        let k = members.len() as f64;
        let first = members.iter().map(|x| (x - y).abs()).sum::<f64>() / k;
        let second = members
            .iter()
            .flat_map(|a| members.iter().map(move |b| (a - b).abs()))
            .sum::<f64>()
            / (k * k);
        first - 0.5 * second
    }

    #[test]
    fn the_sorted_crps_equals_the_definition() {
        let mut members = vec![3.0, -1.0, 4.0, 1.5, 9.0, 2.6];
        let expected = crps_by_definition(&members, 2.0);
        members.sort_by(f64::total_cmp);
        assert!((crps_sorted(&members, 2.0) - expected).abs() < 1e-12);
        // One member: the absolute error.
        assert_eq!(crps_sorted(&[5.0], 2.0), 3.0);
        // A Gaussian ensemble at its centre: CRPS = σ (√2 − 1)/√π ≈ 0.2337 σ.
        let k = 20_000;
        let normal: Vec<f64> = (1..=k)
            .map(|i| inverse_normal_cdf(i as f64 / (k + 1) as f64))
            .collect();
        let crps = crps_sorted(&normal, 0.0);
        assert!(
            (crps - (2f64.sqrt() - 1.0) / std::f64::consts::PI.sqrt()).abs() < 2e-3,
            "{crps}"
        );
    }

    /// The standard normal quantile, by bisection on the CDF (accurate enough for a test).
    fn inverse_normal_cdf(p: f64) -> f64 {
        let (mut lo, mut hi) = (-10.0f64, 10.0f64);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if normal_cdf(mid) < p {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    fn normal_cdf(x: f64) -> f64 {
        // Abramowitz–Stegun 7.1.26 for erf, |error| < 1.5e-7.
        let t = 1.0 / (1.0 + 0.327_591_1 * x.abs() / 2f64.sqrt());
        let poly = t
            * (0.254_829_592
                + t * (-0.284_496_736
                    + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
        let erf = 1.0 - poly * (-(x * x) / 2.0).exp();
        0.5 * (1.0 + erf.copysign(x))
    }

    #[test]
    fn pit_counts_members_below_and_spreads_ties() {
        let sorted = [1.0, 2.0, 2.0, 2.0, 5.0];
        assert_eq!(pit_sorted(&sorted, 3.0, 0.7), 0.8);
        assert_eq!(pit_sorted(&sorted, 0.0, 0.7), 0.0);
        assert_eq!(pit_sorted(&sorted, 9.0, 0.7), 1.0);
        assert!((pit_sorted(&sorted, 2.0, 0.5) - (1.0 + 1.5) / 5.0).abs() < 1e-15);
        // All members equal to the truth: the PIT is u itself.
        assert_eq!(pit_sorted(&[4.0; 8], 4.0, 0.3), 0.3);
    }

    #[test]
    fn the_band_uses_the_interpolated_percentiles() {
        let sorted: Vec<f64> = (0..11).map(f64::from).collect(); // p10 = 1, p90 = 9
        assert_eq!(band_sorted(&sorted, 0.5), Band::Below);
        assert_eq!(band_sorted(&sorted, 1.0), Band::Inside);
        assert_eq!(band_sorted(&sorted, 9.0), Band::Inside);
        assert_eq!(band_sorted(&sorted, 9.5), Band::Above);
    }

    #[test]
    fn a_certain_forecast_always_covers_but_counts_inside_at_the_nominal_rate_on_the_pit() {
        // 400 members all equal to the truth (a day already observed): the interval count says
        // inside every time, the PIT count only for u in [0.1, 0.9].
        let mut tally = Tally::default();
        for i in 0..1000 {
            let u = (i as f64 + 0.5) / 1000.0;
            tally.add(&score(&mut [7.0; 400], 7.0, u));
        }
        let s = tally.summary();
        assert_eq!(s.coverage, 1.0);
        assert!((s.pit_coverage - 0.8).abs() < 1e-12, "{}", s.pit_coverage);
        assert!((s.pit_below - 0.1).abs() < 1e-12 && (s.pit_above - 0.1).abs() < 1e-12);
    }

    #[test]
    fn without_ties_the_pit_band_follows_the_percentile_band_up_to_one_rank() {
        let mut members: Vec<f64> = (0..100).map(|i| f64::from(i) * 1.37).collect();
        for y in [0.5, 13.0, 14.0, 60.0, 121.5, 123.0, 200.0] {
            let case = score(&mut members, y, 0.3);
            let rank = members.partition_point(|&x| x < y);
            if !(9..=11).contains(&rank) && !(89..=91).contains(&rank) {
                assert_eq!(case.band, case.pit_band, "y = {y}");
            }
        }
        assert_eq!(score(&mut members, -1.0, 0.3).pit_band, Some(Band::Below));
        assert_eq!(score(&mut members, 500.0, 0.3).pit_band, Some(Band::Above));
    }

    #[test]
    fn a_tally_gives_shares_and_means() {
        let mut tally = Tally::default();
        let mut members: Vec<f64> = (0..11).map(f64::from).collect();
        for (y, u) in [(0.5, 0.0), (5.0, 0.0), (9.5, 0.0), (5.0, 0.0)] {
            tally.add(&score(&mut members, y, u));
        }
        let mut point = Tally::default();
        point.add(&score(&mut [4.0], 5.0, 0.0));
        let s = tally.summary();
        assert_eq!(
            (s.n, s.coverage, s.below_p10, s.above_p90),
            (4, 0.5, 0.25, 0.25)
        );
        // Ensemble mean 5 against 0.5, 5, 9.5, 5.
        assert!(s.bias.abs() < 1e-12);
        assert!((s.mae - 2.25).abs() < 1e-12);
        assert_eq!(s.pit.iter().sum::<f64>(), 1.0);
        let p = point.summary();
        assert!(p.coverage.is_nan());
        assert_eq!((p.crps, p.mae, p.bias), (1.0, 1.0, -1.0));
        tally.merge(&point);
        assert_eq!(tally.summary().n, 5);
        assert_eq!(tally.summary().coverage, 0.5);
    }
}
