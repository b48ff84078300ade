//! The seasonal model of the daily model's horizon of weeks: the record's own distribution of
//! the daily inflow on each day of the year, and a periodic autoregression of its normal
//! scores (a meta-Gaussian model: Kelly & Krzysztofowicz 1997, Stochastic Hydrology and
//! Hydraulics 11, 17–31; the periodic AR: Salas et al. 1980, Applied Modeling of Hydrologic
//! Time Series).
//!
//! For a day d of slot k (its day of the 365-day year less one; 29 February is 28 February):
//!
//! * the normal score `z_d = G_k(ln q_d)`, where `G_k = Φ⁻¹ ∘ F_k` and `F_k` is the empirical
//!   distribution of `ln q` over the days within ±`score_window_days` of k in the fitted years
//!   (Hazen plotting positions `(i + ½)/n`). Beyond the sample `ln q` continues linearly in
//!   the score with the slope of the sample's outermost unit of score: a log-normal tail fitted
//!   on the record's own extremes, so a path may be drier (or wetter) than any day of the
//!   record, but only as far as its tail supports ([`ScoreTable`]);
//! * `z_d = Σ_{i=1..p} φ_{k,i} z_{d−i} + s·σ_k ε_d`, ε standard normal, where `φ_k` is the
//!   Yule–Walker solution for the autocovariances of the scores at target days within
//!   ±`ar_window_days` of k (one φ for the whole year when 0), `σ_k` the standard deviation of
//!   the innovations within ±`innovation_window_days` of k and `s` the `innovation_scale`;
//! * `q_d = exp(G_k⁻¹(z_d))`.
//!
//! Every parameter is estimated from the years it is fitted on (the record's training years in
//! every study: never the years verified), the options were chosen on the training years
//! (docs/scenarios.md). The long AR order carries the weeks-long memory of the catchment
//! (the scores' autocorrelation is 0.53 at 7 days and 0.27 at 30 in the training years), which is
//! what makes the spread of 7- and 30-day totals right.

use chrono::{Datelike, Duration, NaiveDate};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::ar::levinson_durbin;
use super::model::log_inflow;
use super::normal::{normal_expectation, normal_quantile};
use crate::data::DailySeries;
use crate::forecast::ForecastError;
use crate::time::{day_of_year_365, SECONDS_PER_DAY};

/// Slots of the 365-day year.
pub const SLOTS: usize = 365;
/// Lowest normal score of a [`ScoreTable`].
const SCORE_MIN: f64 = -5.0;
/// Spacing of the table's scores.
const SCORE_STEP: f64 = 0.1;
/// Scores in a table (−5 to 5).
const KNOTS: usize = 101;
/// The tails continue with the slope over this much score inside the sample.
const TAIL_FIT_SCORE: f64 = 1.0;
/// A tail slope is at least this [ln(m³/s) per unit score] (a sample whose outermost values
/// are all equal would otherwise give a flat tail).
const MIN_TAIL_SLOPE: f64 = 1e-3;
/// A slot needs at least this many days in its window.
const MIN_SLOT_SAMPLE: usize = 20;
/// The most AR order the options may ask for.
pub const MAX_AR_ORDER: usize = 120;

/// Settings of the seasonal model (defaults chosen on the training years, docs/scenarios.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeasonalOptions {
    /// Order p of the autoregression of the scores.
    pub ar_order: usize,
    /// Days on either side of a day of the year pooled into its distribution.
    pub score_window_days: usize,
    /// Days on either side whose autocovariances give a slot's AR coefficients (0: one set
    /// for the whole year).
    pub ar_window_days: usize,
    /// Days on either side whose innovations give a slot's innovation standard deviation.
    pub innovation_window_days: usize,
    /// Factor on the innovation standard deviation.
    pub innovation_scale: f64,
}

/// AR order of the default seasonal model.
pub const DEFAULT_SEASONAL_AR_ORDER: usize = 30;
/// Score window of the default seasonal model, days on either side.
pub const DEFAULT_SCORE_WINDOW_DAYS: usize = 15;
/// AR window of the default seasonal model, days on either side (0: one AR).
pub const DEFAULT_AR_WINDOW_DAYS: usize = 30;
/// Innovation window of the default seasonal model, days on either side.
pub const DEFAULT_INNOVATION_WINDOW_DAYS: usize = 30;
/// Innovation scale of the default seasonal model.
pub const DEFAULT_SEASONAL_INNOVATION_SCALE: f64 = 1.0;

impl Default for SeasonalOptions {
    fn default() -> Self {
        SeasonalOptions {
            ar_order: DEFAULT_SEASONAL_AR_ORDER,
            score_window_days: DEFAULT_SCORE_WINDOW_DAYS,
            ar_window_days: DEFAULT_AR_WINDOW_DAYS,
            innovation_window_days: DEFAULT_INNOVATION_WINDOW_DAYS,
            innovation_scale: DEFAULT_SEASONAL_INNOVATION_SCALE,
        }
    }
}

impl SeasonalOptions {
    /// Refuses options out of their domain.
    pub fn validate(&self) -> Result<(), ForecastError> {
        let bad = |m: String| Err(ForecastError::InvalidOption(m));
        if !(1..=MAX_AR_ORDER).contains(&self.ar_order) {
            return bad(format!(
                "the seasonal AR order must be 1 to {MAX_AR_ORDER}, got {}",
                self.ar_order
            ));
        }
        for (name, days) in [
            ("score", self.score_window_days),
            ("AR", self.ar_window_days),
            ("innovation", self.innovation_window_days),
        ] {
            if days > SLOTS / 2 {
                return bad(format!(
                    "the seasonal {name} window must be 0 to {} days, got {days}",
                    SLOTS / 2
                ));
            }
        }
        if !(self.innovation_scale > 0.0 && self.innovation_scale.is_finite()) {
            return bad(format!(
                "the seasonal innovation scale must be > 0, got {}",
                self.innovation_scale
            ));
        }
        Ok(())
    }
}

/// The slot (0..365) of the day starting at `day_start_s` [epoch s].
pub fn slot_of_day_s(day_start_s: f64) -> usize {
    let date = chrono::DateTime::from_timestamp(day_start_s.floor() as i64, 0)
        .map(|t| t.naive_utc().date())
        .unwrap_or(NaiveDate::MIN);
    day_of_year_365(date) - 1
}

/// The slots within ±`window` of `k`.
fn window_slots(k: usize, window: usize) -> impl Iterator<Item = usize> {
    let window = window.min(SLOTS / 2);
    (0..=2 * window).map(move |j| (k + SLOTS + j - window) % SLOTS)
}

/// `ln q` at the normal scores −5, −4.9, …, 5 of one slot: its quantile function in scores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScoreTable {
    /// `ln q` at each score, non-decreasing.
    pub log_values: Vec<f64>,
}

impl ScoreTable {
    /// The table of a sample of `ln q` (sorted ascending, at least [`MIN_SLOT_SAMPLE`]).
    pub fn from_sorted(sample: &[f64]) -> ScoreTable {
        let n = sample.len();
        let scores: Vec<f64> = (0..n)
            .map(|i| normal_quantile((i as f64 + 0.5) / n as f64))
            .collect();
        let inside = |z: f64| {
            let upper = scores.partition_point(|&s| s < z).clamp(1, n - 1);
            let (z0, z1) = (scores[upper - 1], scores[upper]);
            let w = ((z - z0) / (z1 - z0)).clamp(0.0, 1.0);
            sample[upper - 1] + w * (sample[upper] - sample[upper - 1])
        };
        let (low_z, high_z) = (scores[0], scores[n - 1]);
        let low_slope =
            ((inside(low_z + TAIL_FIT_SCORE) - sample[0]) / TAIL_FIT_SCORE).max(MIN_TAIL_SLOPE);
        let high_slope = ((sample[n - 1] - inside(high_z - TAIL_FIT_SCORE)) / TAIL_FIT_SCORE)
            .max(MIN_TAIL_SLOPE);
        let log_values = (0..KNOTS)
            .map(|j| {
                let z = SCORE_MIN + j as f64 * SCORE_STEP;
                if z < low_z {
                    sample[0] + low_slope * (z - low_z)
                } else if z > high_z {
                    sample[n - 1] + high_slope * (z - high_z)
                } else {
                    inside(z)
                }
            })
            .collect();
        ScoreTable { log_values }
    }

    /// `G⁻¹(z)`: `ln q` at score z (linear between the table's scores, and beyond them with
    /// the end slopes).
    pub fn log_value(&self, z: f64) -> f64 {
        let x = &self.log_values;
        let position = (z - SCORE_MIN) / SCORE_STEP;
        let j = (position.floor().max(0.0) as usize).min(KNOTS - 2);
        let w = position - j as f64;
        x[j] + w * (x[j + 1] - x[j])
    }

    /// `G(ln q)`: the score of `ln q` (the middle of a run of equal table values).
    pub fn score(&self, log_value: f64) -> f64 {
        let x = &self.log_values;
        let knot = |j: usize| SCORE_MIN + j as f64 * SCORE_STEP;
        let below = x.partition_point(|&v| v < log_value);
        let through = x.partition_point(|&v| v <= log_value);
        if below < through {
            // Equal to table values below..through: the middle of the run.
            return 0.5 * (knot(below) + knot(through - 1));
        }
        let j = below.clamp(1, KNOTS - 1) - 1;
        let slope = (x[j + 1] - x[j]) / SCORE_STEP;
        knot(j) + (log_value - x[j]) / slope
    }
}

/// The fitted seasonal model (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeasonalModel {
    options: SeasonalOptions,
    /// The years fitted.
    years: Vec<i32>,
    /// One table per slot.
    tables: Vec<ScoreTable>,
    /// AR coefficients φ_{k,1..p}, slot after slot (one set when `ar_window_days` is 0).
    phi: Vec<f64>,
    /// σ_k times the innovation scale, per slot.
    innovation_sd: Vec<f64>,
}

/// The fitted years' days: `ln q`, slot and whether the day before is in the set too.
struct FittedDays {
    log_values: Vec<f64>,
    slots: Vec<usize>,
    /// Start of each run of consecutive days, and its end (exclusive).
    runs: Vec<(usize, usize)>,
}

fn fitted_days(series: &DailySeries, years: &[i32]) -> FittedDays {
    let mut days = FittedDays {
        log_values: Vec::new(),
        slots: Vec::new(),
        runs: Vec::new(),
    };
    let mut run_start: Option<usize> = None;
    for (offset, &q) in series.values.iter().enumerate() {
        let date = series.start + Duration::days(offset as i64);
        if years.contains(&date.year()) && q.is_finite() {
            run_start.get_or_insert(days.log_values.len());
            days.log_values.push(log_inflow(q));
            days.slots.push(day_of_year_365(date) - 1);
        } else if let Some(start) = run_start.take() {
            days.runs.push((start, days.log_values.len()));
        }
    }
    if let Some(start) = run_start {
        days.runs.push((start, days.log_values.len()));
    }
    days
}

impl SeasonalModel {
    /// Fits the model on the days of `years` in `series` (a daily record; missing values are
    /// left out and break the runs the autoregression is fitted on).
    pub fn fit(
        series: &DailySeries,
        years: &[i32],
        options: SeasonalOptions,
    ) -> Result<SeasonalModel, ForecastError> {
        options.validate()?;
        let days = fitted_days(series, years);
        let p = options.ar_order;
        let tables = Self::fit_tables(&days, options.score_window_days)?;
        let scores: Vec<f64> = days
            .log_values
            .iter()
            .zip(&days.slots)
            .map(|(&x, &k)| tables[k].score(x))
            .collect();
        let usable: usize = days
            .runs
            .iter()
            .map(|(a, b)| (b - a).saturating_sub(p))
            .sum();
        if usable < 10 * (p + 1) {
            return Err(ForecastError::InvalidHistory(format!(
                "{} days in runs longer than the AR order {p} cannot fit the seasonal model",
                usable
            )));
        }
        let phi = Self::fit_phi(&days, &scores, &options)?;
        let mut model = SeasonalModel {
            options,
            years: years.to_vec(),
            tables,
            phi,
            innovation_sd: vec![],
        };
        model.innovation_sd = model.fit_innovation_sd(&days, &scores);
        Ok(model)
    }

    fn fit_tables(days: &FittedDays, window: usize) -> Result<Vec<ScoreTable>, ForecastError> {
        let mut by_slot: Vec<Vec<f64>> = vec![Vec::new(); SLOTS];
        for (&x, &k) in days.log_values.iter().zip(&days.slots) {
            by_slot[k].push(x);
        }
        (0..SLOTS)
            .map(|k| {
                let mut sample: Vec<f64> = window_slots(k, window)
                    .flat_map(|j| by_slot[j].iter().copied())
                    .collect();
                if sample.len() < MIN_SLOT_SAMPLE {
                    return Err(ForecastError::InvalidHistory(format!(
                        "day {} of the year has {} days in its window; the seasonal model \
                         needs at least {MIN_SLOT_SAMPLE}",
                        k + 1,
                        sample.len()
                    )));
                }
                sample.sort_by(f64::total_cmp);
                Ok(ScoreTable::from_sorted(&sample))
            })
            .collect()
    }

    /// Autocovariance sums by target slot: `sums[k][h] = Σ z_t z_{t−h}` over days t of slot k
    /// with p days before them in their run, and their count.
    fn lagged_products(days: &FittedDays, scores: &[f64], p: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
        let mut sums = vec![vec![0.0; p + 1]; SLOTS];
        let mut counts = vec![0.0; SLOTS];
        for &(start, end) in &days.runs {
            for t in start + p..end {
                let k = days.slots[t];
                for (h, sum) in sums[k].iter_mut().enumerate() {
                    *sum += scores[t] * scores[t - h];
                }
                counts[k] += 1.0;
            }
        }
        (sums, counts)
    }

    fn fit_phi(
        days: &FittedDays,
        scores: &[f64],
        options: &SeasonalOptions,
    ) -> Result<Vec<f64>, ForecastError> {
        let p = options.ar_order;
        let (sums, counts) = Self::lagged_products(days, scores, p);
        let solve = |slots: &mut dyn Iterator<Item = usize>| {
            let mut gamma = vec![0.0; p + 1];
            let mut count = 0.0;
            for k in slots {
                gamma.iter_mut().zip(&sums[k]).for_each(|(g, s)| *g += s);
                count += counts[k];
            }
            if !(count > 0.0 && gamma[0] > 0.0) {
                return Err(ForecastError::InvalidHistory(
                    "the seasonal model's scores have no variance".into(),
                ));
            }
            gamma.iter_mut().for_each(|g| *g /= count);
            Ok(levinson_durbin(&gamma))
        };
        if options.ar_window_days == 0 {
            return solve(&mut (0..SLOTS));
        }
        let mut phi = Vec::with_capacity(SLOTS * p);
        for k in 0..SLOTS {
            phi.extend(solve(&mut window_slots(k, options.ar_window_days))?);
        }
        Ok(phi)
    }

    fn fit_innovation_sd(&self, days: &FittedDays, scores: &[f64]) -> Vec<f64> {
        let p = self.options.ar_order;
        let mut squares = vec![0.0; SLOTS];
        let mut counts = vec![0.0; SLOTS];
        for &(start, end) in &days.runs {
            for t in start + p..end {
                let k = days.slots[t];
                let e = scores[t] - self.conditional_mean(k, &scores[t - p..t]);
                squares[k] += e * e;
                counts[k] += 1.0;
            }
        }
        (0..SLOTS)
            .map(|k| {
                let (s, n) = window_slots(k, self.options.innovation_window_days)
                    .fold((0.0f64, 0.0f64), |(s, n), j| {
                        (s + squares[j], n + counts[j])
                    });
                self.options.innovation_scale * (s / n.max(1.0)).sqrt()
            })
            .collect()
    }

    /// The options.
    pub fn options(&self) -> &SeasonalOptions {
        &self.options
    }

    /// The years the model was fitted on.
    pub fn years(&self) -> &[i32] {
        &self.years
    }

    /// The AR order p.
    pub fn order(&self) -> usize {
        self.options.ar_order
    }

    /// φ_{k,1..p}.
    pub fn phi(&self, slot: usize) -> &[f64] {
        let p = self.options.ar_order;
        if self.phi.len() == p {
            &self.phi
        } else {
            &self.phi[slot * p..(slot + 1) * p]
        }
    }

    /// The innovation standard deviation of slot k (scaled).
    pub fn innovation_sd(&self, slot: usize) -> f64 {
        self.innovation_sd[slot]
    }

    /// The score of an inflow on a day of slot k.
    pub fn score(&self, slot: usize, q: f64) -> f64 {
        self.tables[slot].score(log_inflow(q))
    }

    /// The inflow of score z on a day of slot k [m³/s].
    pub fn inflow(&self, slot: usize, z: f64) -> f64 {
        self.tables[slot].log_value(z).exp()
    }

    /// `Σ_i φ_{k,i} z_{d−i}` from the newest scores (`recent`, oldest first; at least p).
    pub fn conditional_mean(&self, slot: usize, recent: &[f64]) -> f64 {
        self.phi(slot)
            .iter()
            .zip(recent.iter().rev())
            .map(|(phi, z)| phi * z)
            .sum()
    }

    /// Appends one simulated day of slot k to `scores` and returns its inflow.
    pub fn simulate_day<R: Rng + ?Sized>(
        &self,
        slot: usize,
        scores: &mut Vec<f64>,
        rng: &mut R,
    ) -> f64 {
        let p = self.order();
        let mean = self.conditional_mean(slot, &scores[scores.len() - p..]);
        let e: f64 = rng.sample(StandardNormal);
        let z = mean + self.innovation_sd[slot] * e;
        scores.push(z);
        self.inflow(slot, z)
    }

    /// The predictive means [m³/s] of the days of `slots`, which follow the days of `scores`
    /// (at least p, oldest first) of which the last `uncertain` are themselves uncertain
    /// (simulated by another model, their scores here at their medians): the scores are
    /// Gaussian given the past, with the AR's mean and the variance its innovations add up to,
    /// and `E[q] = E[exp(G⁻¹(z))]` over that Gaussian.
    pub fn mean_days(&self, scores: &[f64], uncertain: usize, slots: &[usize]) -> Vec<f64> {
        let p = self.order();
        let mut means = scores.to_vec();
        // responses[d][j]: the response of day d's score to a unit innovation on uncertain or
        // simulated day j (counted from the first uncertain one).
        let first = scores.len() - uncertain.min(scores.len());
        let days = uncertain + slots.len();
        let mut responses: Vec<Vec<f64>> = Vec::with_capacity(days);
        let mut sds: Vec<f64> = Vec::with_capacity(days);
        for d in 0..uncertain {
            let mut row = vec![0.0; days];
            row[d] = 1.0;
            responses.push(row);
            // The other model's day: its uncertainty taken as the seasonal model's own.
            let slot = slots.first().copied().unwrap_or(0);
            sds.push(self.innovation_sd[slot]);
        }
        let mut out = Vec::with_capacity(slots.len());
        for (i, &slot) in slots.iter().enumerate() {
            let d = uncertain + i;
            let phi = self.phi(slot);
            let mean = self.conditional_mean(slot, &means[means.len() - p..]);
            means.push(mean);
            let mut row = vec![0.0; days];
            for (lag, f) in phi.iter().enumerate() {
                let past = first + d;
                if past < lag + 1 {
                    break;
                }
                let source = past - lag - 1;
                if source >= first {
                    let past_row = &responses[source - first];
                    row.iter_mut().zip(past_row).for_each(|(r, v)| *r += f * v);
                }
            }
            row[d] = 1.0;
            sds.push(self.innovation_sd[slot]);
            let variance: f64 = row.iter().zip(&sds).map(|(r, s)| (r * s).powi(2)).sum();
            responses.push(row);
            out.push(normal_expectation(mean, variance.sqrt(), |z| {
                self.inflow(slot, z)
            }));
        }
        out
    }

    /// The scores of the p days before the day starting at `until_s` [epoch s], from daily
    /// observations (`times_s` day starts, ascending, with their `ln q`); a day without an
    /// observation takes the AR's conditional mean, and days before the first observation 0
    /// (the climatological median).
    pub fn recent_scores(&self, times_s: &[f64], log_inflows: &[f64], until_s: f64) -> Vec<f64> {
        let p = self.order();
        let first_s = until_s - p as f64 * SECONDS_PER_DAY;
        // Enough days before the window for the AR to forget its start, but no more.
        let warm = 2 * p;
        let mut scores = vec![0.0; p];
        let start = times_s.partition_point(|&t| t < first_s - warm as f64 * SECONDS_PER_DAY);
        let mut next = start;
        let mut day_s = if start < times_s.len() {
            times_s[start].min(first_s)
        } else {
            first_s
        };
        while day_s < until_s - 1.0 {
            let slot = slot_of_day_s(day_s);
            let z = if next < times_s.len() && (times_s[next] - day_s).abs() < 1.0 {
                next += 1;
                self.tables[slot].score(log_inflows[next - 1])
            } else {
                self.conditional_mean(slot, &scores[scores.len() - p..])
            };
            scores.push(z);
            day_s += SECONDS_PER_DAY;
        }
        scores.split_off(scores.len() - p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::SeedableRng;

    /// Forty years of a seasonal log-AR(1) inflow.
    fn record(seed: u64) -> DailySeries {
        let start = NaiveDate::from_ymd_opt(1960, 1, 1).unwrap();
        let days = 14_610;
        super::super::synthetic_log_ar_record(start, days, seed, (0.9, 0.3, 0.6))
    }

    fn years() -> Vec<i32> {
        (1960..2000).collect()
    }

    #[test]
    fn a_table_inverts_and_its_tails_continue_past_the_sample() {
        let sample: Vec<f64> = (0..200).map(|i| f64::from(i) * 0.01).collect();
        let table = ScoreTable::from_sorted(&sample);
        for x in [0.0, 0.37, 1.0, 1.99] {
            let z = table.score(x);
            assert!((table.log_value(z) - x).abs() < 1e-9, "{x}");
        }
        // The median of the sample is at score 0.
        assert!(table.log_value(0.0) > 0.97 && table.log_value(0.0) < 1.02);
        // No floor: beyond the sample the values go on falling (rising) with the score.
        // The lowest value of the sample sits at its plotting position (to the table's
        // spacing of 0.1 in score).
        let lowest = table.log_value(normal_quantile(0.5 / 200.0));
        assert!(lowest.abs() < 0.01, "{lowest}");
        // A uniform sample's lowest unit of score spans about 0.07: the tail goes on at that
        // slope (1.2 units below the lowest value at −4).
        let tail = lowest - table.log_value(-4.0);
        assert!((0.06..0.11).contains(&tail), "{tail}");
        assert!(table.log_value(-6.0) < table.log_value(-5.0));
        assert!(table.log_value(6.0) > table.log_value(5.0));
        assert!(table.score(-10.0) < -5.0);
        // Ties: the middle of the run.
        let tied = ScoreTable::from_sorted(&[1.0; 50]);
        assert!(tied.score(1.0).abs() < 3.0);
    }

    #[test]
    fn the_fit_recovers_the_memory_and_the_distribution() {
        let series = record(1);
        let model = SeasonalModel::fit(
            &series,
            &years(),
            SeasonalOptions {
                ar_order: 3,
                ar_window_days: 0,
                ..SeasonalOptions::default()
            },
        )
        .unwrap();
        // A log-AR(1) of 0.9 in scores: φ_1 near 0.9 (the slot distributions, estimated from
        // 40 years of a slow process, add some noise to the scores), the others near 0.
        let phi = model.phi(0);
        assert!((phi[0] - 0.9).abs() < 0.06, "{phi:?}");
        assert!(phi[1].abs() < 0.08 && phi[2].abs() < 0.08, "{phi:?}");
        // Innovation sd: sqrt(1 − 0.81) of a unit-variance score, about 0.44.
        let sd = model.innovation_sd(100);
        assert!((0.35..0.55).contains(&sd), "{sd}");
        // The median of a slot is near the seasonal median exp(4.5 + 0.6 sin).
        let median = model.inflow(91, 0.0);
        assert!((median.ln() - 5.1).abs() < 0.25, "{median}");
        assert!(model.years() == years().as_slice());
    }

    #[test]
    fn paths_have_the_record_distribution_far_ahead_and_the_mean_matches() {
        let series = record(2);
        let model = SeasonalModel::fit(&series, &years(), SeasonalOptions::default()).unwrap();
        let p = model.order();
        let mut rng = StdRng::seed_from_u64(3);
        let start_slot = 200;
        let slots: Vec<usize> = (0..60).map(|i| (start_slot + i) % SLOTS).collect();
        let recent = vec![1.5; p];
        let n = 4000;
        let mut sums = vec![0.0; slots.len()];
        let mut last = Vec::with_capacity(n);
        for _ in 0..n {
            let mut scores = recent.clone();
            for (i, &slot) in slots.iter().enumerate() {
                sums[i] += model.simulate_day(slot, &mut scores, &mut rng);
            }
            last.push(*scores.last().unwrap());
        }
        // A wet start: the first days are above the median, then the memory fades.
        assert!(sums[0] / n as f64 > model.inflow(slots[0], 0.5));
        let means = model.mean_days(&recent, 0, &slots);
        for (i, mean) in means.iter().enumerate() {
            let mc = sums[i] / n as f64;
            assert!((mc / mean - 1.0).abs() < 0.05, "day {i}: {mc} vs {mean}");
        }
        // Day 60's scores are close to standard normal.
        let m = last.iter().sum::<f64>() / n as f64;
        let sd = (last.iter().map(|z| (z - m).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!(m.abs() < 0.3 && (0.8..1.2).contains(&sd), "{m} {sd}");
    }

    #[test]
    fn recent_scores_follow_the_observations_and_fill_gaps() {
        let series = record(4);
        let model = SeasonalModel::fit(&series, &years(), SeasonalOptions::default()).unwrap();
        let p = model.order();
        let t0 = -315_619_200.0; // 1960-01-01
        let times: Vec<f64> = (0..100).map(|d| t0 + d as f64 * SECONDS_PER_DAY).collect();
        let inflows: Vec<f64> = series.values[..100].iter().map(|q| q.ln()).collect();
        let until = t0 + 100.0 * SECONDS_PER_DAY;
        let scores = model.recent_scores(&times, &inflows, until);
        assert_eq!(scores.len(), p);
        let last = model.score(slot_of_day_s(times[99]), series.values[99]);
        assert_eq!(*scores.last().unwrap(), last);
        // Two days past the newest observation: the last two are conditional means.
        let later = model.recent_scores(&times, &inflows, until + 2.0 * SECONDS_PER_DAY);
        assert_eq!(later[p - 3], last);
        let first_gap = model.conditional_mean(slot_of_day_s(until), &scores);
        assert_eq!(later[p - 2], first_gap);
        let mut shifted = scores[1..].to_vec();
        shifted.push(first_gap);
        let second_gap = model.conditional_mean(slot_of_day_s(until + SECONDS_PER_DAY), &shifted);
        assert_eq!(later[p - 1], second_gap);
    }

    #[test]
    fn bad_options_and_too_little_data_are_refused() {
        let series = record(5);
        for bad in [
            SeasonalOptions {
                ar_order: 0,
                ..SeasonalOptions::default()
            },
            SeasonalOptions {
                innovation_scale: -1.0,
                ..SeasonalOptions::default()
            },
            SeasonalOptions {
                score_window_days: 400,
                ..SeasonalOptions::default()
            },
        ] {
            assert!(SeasonalModel::fit(&series, &years(), bad).is_err());
        }
        let err = SeasonalModel::fit(&series, &[1850], SeasonalOptions::default()).unwrap_err();
        assert!(err.to_string().contains("needs at least"), "{err}");
        let wrapped: Vec<usize> = window_slots(0, 1).collect();
        assert_eq!(wrapped, vec![364, 0, 1]);
    }
}
