//! The daily model's forecasts and paths over a [`Horizon`]: the days its hourly part touches
//! from the log fit and the AR errors ([`super::model`]), the days after them from the
//! [`SeasonalModel`], and each step from the days it covers.
//!
//! * A step of the hourly part holds the value of the day it starts in (the record's hold).
//! * A daily step is the time-weighted mean of the days it covers (one day when the hourly
//!   part ends at midnight, two otherwise).
//! * The seasonal days of a path continue that path: the seasonal model's autoregression
//!   starts from the scores of the observed days and of the path's own days before them.
//!   They draw from a generator of their own (seeded from the caller's after the hourly part
//!   has drawn), so the hourly part of a path is the same whatever the daily steps.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

use super::aggregate::day_start_s;
use super::ar::{psi_weights, smoothed_mean_exp_factor, smoothing_shrink};
use super::model::{log_inflow, DailyArForecaster, PartialDayUse};
use super::seasonal::{slot_of_day_s, SeasonalModel};
use crate::forecast::history::format_epoch_s;
use crate::forecast::horizon::{day_weights, Horizon};
use crate::forecast::ForecastError;
use crate::time::SECONDS_PER_DAY;

/// What a day of the horizon is: known from its observations, or to be simulated.
#[derive(Debug, Clone, Copy, PartialEq)]
enum DayKind {
    /// Observed so far (hold model: its mean), with its residual.
    Known { mean: f64, residual: f64 },
    /// No observation, before the newest observed day: the AR's conditional mean.
    Filled,
    /// In the future, touched by the hourly part: simulated by the log fit and the AR errors.
    Simulated,
    /// In the future, after the hourly part: simulated by the seasonal model.
    Seasonal,
}

/// How a step reads the plan's days.
#[derive(Debug, Clone, PartialEq)]
enum StepDays {
    /// One day's value.
    One(usize),
    /// The weighted mean of several days.
    Mixed(Vec<(usize, f64)>),
}

/// The days from the one after the last complete day to the horizon's last, in order.
#[derive(Debug, Clone)]
struct DayPlan {
    /// Start of the plan's first day [epoch s].
    first_day_s: f64,
    /// μ_d of each day not seasonal (log units; NaN for seasonal days).
    mu: Vec<f64>,
    kinds: Vec<DayKind>,
    /// What each step of the horizon reads.
    steps: Vec<StepDays>,
}

impl DayPlan {
    /// Days before the seasonal ones.
    fn short_days(&self) -> usize {
        self.kinds
            .iter()
            .position(|k| *k == DayKind::Seasonal)
            .unwrap_or(self.kinds.len())
    }

    fn slot(&self, day: usize) -> usize {
        slot_of_day_s(self.first_day_s + day as f64 * SECONDS_PER_DAY)
    }

    fn step_values<'a>(&'a self, days: &'a [f64]) -> impl Iterator<Item = f64> + 'a {
        self.steps.iter().map(move |step| match step {
            StepDays::One(d) => days[*d],
            StepDays::Mixed(weights) => weights.iter().map(|&(d, w)| w * days[d]).sum(),
        })
    }
}

impl DailyArForecaster {
    /// μ_d, the log fit's nominal value of the day starting at `day_s`, plus the level c
    /// (log units).
    fn mu(&self, day_s: f64) -> f64 {
        self.log_fit.fit().yhat(day_s) + self.level
    }

    /// The seasonal model, required when a plan has seasonal days.
    fn seasonal_model(&self) -> Result<&SeasonalModel, ForecastError> {
        self.seasonal.as_deref().ok_or_else(|| {
            ForecastError::InvalidOption(
                "daily steps need the seasonal model: fit prophet-daily-ar with a seasonal \
                 record (InflowModelSettings::seasonal, `--seasonal-years`)"
                    .into(),
            )
        })
    }

    /// The days of `horizon` from `start_s`.
    fn plan(&self, start_s: f64, horizon: &Horizon) -> Result<DayPlan, ForecastError> {
        horizon.validate()?;
        let first_day_s = self.log_fit.history().last_time_s() + SECONDS_PER_DAY;
        if start_s < first_day_s {
            return Err(ForecastError::InvalidOption(format!(
                "the forecast starts at {}, inside the last complete day",
                format_epoch_s(start_s)
            )));
        }
        let index = |t: f64| ((day_start_s(t) - first_day_s) / SECONDS_PER_DAY).round() as usize;
        let mut steps: Vec<StepDays> = (0..horizon.steps)
            .map(|i| StepDays::One(index(horizon.step(start_s, i).0)))
            .collect();
        // The last day the hourly part touches (none without an hourly part).
        let last_short = steps.last().map(|s| match s {
            StepDays::One(d) => *d,
            StepDays::Mixed(_) => unreachable!("hourly steps read one day"),
        });
        for i in horizon.steps..horizon.len() {
            let (step_start, length) = horizon.step(start_s, i);
            steps.push(
                match day_weights(step_start, length, first_day_s).as_slice() {
                    [(d, _)] => StepDays::One(*d),
                    weights => StepDays::Mixed(weights.to_vec()),
                },
            );
        }
        let count = steps
            .iter()
            .map(|s| match s {
                StepDays::One(d) => *d,
                StepDays::Mixed(w) => w.last().map_or(0, |&(d, _)| d),
            })
            .max()
            .unwrap_or(0)
            + 1;
        let mut mu = Vec::with_capacity(count);
        let mut kinds = Vec::with_capacity(count);
        for i in 0..count {
            let day = first_day_s + i as f64 * SECONDS_PER_DAY;
            let future = if last_short.is_some_and(|last| i <= last) {
                DayKind::Simulated
            } else {
                DayKind::Seasonal
            };
            let kind = match &self.partial {
                Some(p) if p.day_start_s == day => match self.options.partial_day {
                    PartialDayUse::Use => DayKind::Known {
                        mean: p.mean(),
                        residual: log_inflow(p.mean()) - self.mu(day),
                    },
                    PartialDayUse::Ignore => future,
                },
                Some(p) if day < p.day_start_s => DayKind::Filled,
                _ => future,
            };
            mu.push(if kind == DayKind::Seasonal {
                f64::NAN
            } else {
                self.mu(day)
            });
            kinds.push(kind);
        }
        let plan = DayPlan {
            first_day_s,
            mu,
            kinds,
            steps,
        };
        if plan.short_days() < plan.kinds.len() {
            self.seasonal_model()?;
        }
        Ok(plan)
    }

    /// The scores of the observed days before the plan (for the seasonal days).
    fn observed_scores(&self, model: &SeasonalModel, plan: &DayPlan) -> Vec<f64> {
        let history = self.log_fit.history();
        model.recent_scores(history.times_s(), history.values(), plan.first_day_s)
    }

    /// The predictive mean of each day of the plan [m³/s].
    fn mean_days(&self, plan: &DayPlan) -> Result<Vec<f64>, ForecastError> {
        let short = plan.short_days();
        let psi = psi_weights(&self.errors.phi, short);
        let smoothing = self.options.innovation_smoothing;
        let sd = self.errors.innovation_sd;
        let mut residuals = self.recent.clone();
        let mut simulated = 0;
        let mut factor = 1.0;
        // Each short day's mean, and its median (for the seasonal days that follow).
        let mut medians = Vec::with_capacity(short);
        let mut means: Vec<f64> = plan.kinds[..short]
            .iter()
            .zip(&plan.mu)
            .map(|(kind, &mu)| {
                let conditional = self.errors.conditional_mean(&residuals);
                residuals.push(match *kind {
                    DayKind::Known { residual, .. } => residual,
                    _ => conditional,
                });
                match *kind {
                    DayKind::Known { mean, .. } => {
                        medians.push(mean);
                        mean
                    }
                    DayKind::Filled => {
                        medians.push((mu + conditional).exp());
                        (mu + conditional).exp()
                    }
                    _ => {
                        // E[exp(Σ_j ψ_j e_j)] = Π_j E[exp(ψ_j e)] for independent draws.
                        factor *= smoothed_mean_exp_factor(
                            &self.errors.innovations,
                            sd,
                            smoothing,
                            psi[simulated],
                        );
                        simulated += 1;
                        medians.push((mu + conditional).exp());
                        (mu + conditional).exp() * factor
                    }
                }
            })
            .collect();
        if short < plan.kinds.len() {
            let model = self.seasonal_model()?;
            let mut scores = self.observed_scores(model, plan);
            scores.extend(
                medians
                    .iter()
                    .enumerate()
                    .map(|(d, &q)| model.score(plan.slot(d), q)),
            );
            let slots: Vec<usize> = (short..plan.kinds.len()).map(|d| plan.slot(d)).collect();
            means.extend(model.mean_days(&scores, simulated, &slots));
        }
        Ok(means)
    }

    /// The nominal forecast: the predictive mean of each of `horizon` steps of `step_s` from
    /// `start_s` [m³/s].
    pub fn mean_forecast(
        &self,
        start_s: f64,
        step_s: f64,
        horizon: usize,
    ) -> Result<Vec<f64>, ForecastError> {
        self.mean_over(start_s, &Horizon::single(horizon, step_s))
    }

    /// The nominal forecast over a multi-resolution horizon: the predictive mean of each
    /// step [m³/s]. For the seasonal days the hourly part's simulated days enter at their
    /// medians with the seasonal model's innovation variance, the scores are then Gaussian
    /// (docs/scenarios.md: within a few per cent of the paths' mean).
    pub fn mean_over(&self, start_s: f64, horizon: &Horizon) -> Result<Vec<f64>, ForecastError> {
        let plan = self.plan(start_s, horizon)?;
        let days = self.mean_days(&plan)?;
        Ok(plan.step_values(&days).collect())
    }

    /// `n_paths` scenario paths of `horizon` steps of `step_s` from `start_s`, path after
    /// path (`n_paths × horizon` values) [m³/s], reproducible from `seed`.
    pub fn sample(
        &self,
        start_s: f64,
        step_s: f64,
        horizon: usize,
        n_paths: usize,
        seed: u64,
    ) -> Result<Vec<f64>, ForecastError> {
        self.sample_over(
            start_s,
            &Horizon::single(horizon, step_s),
            n_paths,
            &mut StdRng::seed_from_u64(seed),
        )
    }

    /// [`sample`](Self::sample) drawing from the caller's generator.
    pub fn sample_with_rng<R: Rng + ?Sized>(
        &self,
        start_s: f64,
        step_s: f64,
        horizon: usize,
        n_paths: usize,
        rng: &mut R,
    ) -> Result<Vec<f64>, ForecastError> {
        self.sample_over(start_s, &Horizon::single(horizon, step_s), n_paths, rng)
    }

    /// `n_paths` paths over a multi-resolution horizon, path after path (`n_paths ×
    /// horizon.len()` values: each path's H hourly steps, then its D daily steps) [m³/s].
    pub fn sample_over<R: Rng + ?Sized>(
        &self,
        start_s: f64,
        horizon: &Horizon,
        n_paths: usize,
        rng: &mut R,
    ) -> Result<Vec<f64>, ForecastError> {
        if n_paths == 0 {
            return Err(ForecastError::InvalidOption(
                "the number of paths must be >= 1".into(),
            ));
        }
        let plan = self.plan(start_s, horizon)?;
        let short = plan.short_days();
        let n_days = plan.kinds.len();
        let pool = &self.errors.innovations;
        let smoothing = self.options.innovation_smoothing;
        let noise_sd = smoothing * self.errors.innovation_sd;
        let shrink = smoothing_shrink(smoothing);
        let p = self.recent.len();
        let mut residuals = Vec::with_capacity(p + short);
        // Every path's days, path after path.
        let mut days = vec![0.0; n_paths * n_days];
        for path in days.chunks_mut(n_days) {
            residuals.clear();
            residuals.extend_from_slice(&self.recent);
            for (d, (kind, &mu)) in plan.kinds[..short].iter().zip(&plan.mu).enumerate() {
                let conditional = self.errors.conditional_mean(&residuals);
                let (residual, value) = match *kind {
                    DayKind::Known { mean, residual } => (residual, mean),
                    DayKind::Filled => (conditional, (mu + conditional).exp()),
                    _ => {
                        let mut e = pool[rng.random_range(0..pool.len())];
                        if smoothing > 0.0 {
                            let noise: f64 = rng.sample(StandardNormal);
                            e = (e + noise_sd * noise) * shrink;
                        }
                        let r = conditional + e;
                        (r, (mu + r).exp())
                    }
                };
                residuals.push(residual);
                path[d] = value;
            }
        }
        if short < n_days {
            let model = self.seasonal_model()?;
            let observed = self.observed_scores(model, &plan);
            let slots: Vec<usize> = (0..n_days).map(|d| plan.slot(d)).collect();
            let mut seasonal_rng = StdRng::seed_from_u64(rng.random());
            let mut scores = Vec::with_capacity(observed.len() + n_days);
            for path in days.chunks_mut(n_days) {
                scores.clear();
                scores.extend_from_slice(&observed);
                for d in 0..short {
                    scores.push(model.score(slots[d], path[d]));
                }
                for d in short..n_days {
                    path[d] = model.simulate_day(slots[d], &mut scores, &mut seasonal_rng);
                }
            }
        }
        let mut values = Vec::with_capacity(n_paths * horizon.len());
        for path in days.chunks(n_days) {
            values.extend(plan.step_values(path));
        }
        Ok(values)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use chrono::NaiveDate;
    use rand::rngs::StdRng;
    use rand::SeedableRng;

    use super::*;
    use crate::data::DailySeries;
    use crate::forecast::daily::{DailyArOptions, SeasonalOptions};
    use crate::forecast::History;

    const H: f64 = 3600.0;
    const D: f64 = SECONDS_PER_DAY;
    /// 2000-01-01T00:00 [epoch s].
    const T2000: f64 = 946_684_800.0;

    /// A seasonal log-AR(1) daily inflow from 1980 to 1999.
    fn record() -> DailySeries {
        let start = NaiveDate::from_ymd_opt(1980, 1, 1).unwrap();
        let days = (NaiveDate::from_ymd_opt(2000, 1, 1).unwrap() - start).num_days() as usize;
        super::super::synthetic_log_ar_record(start, days, 21, (0.95, 0.15, 0.5))
    }

    /// The daily model on 1999, with the seasonal model of 1980–1998.
    fn model(options: DailyArOptions) -> DailyArForecaster {
        let series = record();
        let t1999 = T2000 - 365.0 * D;
        let history = History::new(
            (0..365).map(|d| t1999 + d as f64 * D).collect(),
            series.values[series.values.len() - 365..].to_vec(),
        )
        .unwrap();
        let years: Vec<i32> = (1980..1999).collect();
        let seasonal = SeasonalModel::fit(&series, &years, SeasonalOptions::default()).unwrap();
        DailyArForecaster::new(history, options)
            .unwrap()
            .with_seasonal(Arc::new(seasonal))
    }

    #[test]
    fn the_paper_horizon_is_the_single_resolution_sampler_and_daily_steps_extend_it() {
        let m = model(DailyArOptions::default());
        let hourly = m.sample(T2000, H, 24, 40, 5).unwrap();
        let same = m
            .sample_over(
                T2000,
                &Horizon::single(24, H),
                40,
                &mut StdRng::seed_from_u64(5),
            )
            .unwrap();
        assert_eq!(hourly, same);
        // With 30 daily steps each path keeps its 24 hours and continues.
        let long = m
            .sample_over(
                T2000,
                &Horizon::new(24, H, 30),
                40,
                &mut StdRng::seed_from_u64(5),
            )
            .unwrap();
        assert_eq!(long.len(), 40 * 54);
        for (short, long) in hourly.chunks(24).zip(long.chunks(54)) {
            assert_eq!(short, &long[..24]);
            assert!(long[24..].iter().all(|&v| v > 0.0 && v.is_finite()));
        }
        // The daily steps differ between paths (they are simulated).
        let day_10: Vec<f64> = long.chunks(54).map(|p| p[34]).collect();
        assert!(day_10.iter().any(|&v| v != day_10[0]));
        // Without a seasonal model daily steps are refused, naming what is missing.
        let bare =
            DailyArForecaster::new(m.log_fit.history().clone(), DailyArOptions::default()).unwrap();
        let refused = bare
            .sample_over(
                T2000,
                &Horizon::new(24, H, 2),
                5,
                &mut StdRng::seed_from_u64(1),
            )
            .unwrap_err()
            .to_string();
        assert!(refused.contains("seasonal model"), "{refused}");
    }

    #[test]
    fn a_daily_step_from_midday_averages_its_two_days() {
        let mut m = model(DailyArOptions::default());
        for h in 0..12 {
            m.observe(T2000 + h as f64 * H, H, 70.0).unwrap();
        }
        let start = T2000 + 12.0 * H;
        // Six hours to 18:00, then days from 18:00 to 18:00.
        let horizon = Horizon::new(6, H, 3);
        let paths = m
            .sample_over(start, &horizon, 20, &mut StdRng::seed_from_u64(2))
            .unwrap();
        let plan = m.plan(start, &horizon).unwrap();
        assert_eq!(plan.steps[6], StepDays::Mixed(vec![(0, 0.25), (1, 0.75)]));
        assert_eq!(plan.steps[8], StepDays::Mixed(vec![(2, 0.25), (3, 0.75)]));
        assert_eq!(plan.kinds.len(), 4);
        assert!(matches!(plan.kinds[0], DayKind::Known { .. }));
        assert_eq!(plan.kinds[1], DayKind::Seasonal);
        for path in paths.chunks(9) {
            // The rest of the begun day is its mean so far, and the first daily step has
            // 6 hours of it.
            assert!(path[..6].iter().all(|&v| v == 70.0));
            assert!(path[6] > 0.25 * 70.0);
        }
    }

    #[test]
    fn the_nominal_forecast_is_the_mean_of_the_paths_over_the_daily_steps() {
        let m = model(DailyArOptions::default());
        let horizon = Horizon::new(24, H, 40);
        let n = 6000;
        let paths = m
            .sample_over(T2000, &horizon, n, &mut StdRng::seed_from_u64(9))
            .unwrap();
        let nominal = m.mean_over(T2000, &horizon).unwrap();
        assert_eq!(nominal.len(), 64);
        for step in [0, 24, 30, 50, 63] {
            let column: Vec<f64> = paths.chunks(64).map(|p| p[step]).collect();
            let mean = column.iter().sum::<f64>() / n as f64;
            // The hourly part is exact; the daily steps within a few per cent (the hourly
            // part's days enter at their medians).
            let tolerance = if step < 24 { 0.02 } else { 0.04 };
            assert!(
                (mean / nominal[step] - 1.0).abs() < tolerance,
                "step {step}: paths {mean}, nominal {}",
                nominal[step]
            );
        }
    }

    #[test]
    fn ignoring_a_begun_day_simulates_it() {
        let mut hold = model(DailyArOptions::default());
        let mut ignore = model(DailyArOptions {
            partial_day: PartialDayUse::Ignore,
            ..DailyArOptions::default()
        });
        for h in 0..6 {
            hold.observe(T2000 + h as f64 * H, H, 500.0).unwrap();
            ignore.observe(T2000 + h as f64 * H, H, 500.0).unwrap();
        }
        let start = T2000 + 6.0 * H;
        let held = hold.sample(start, H, 18, 30, 3).unwrap();
        assert!(held.iter().all(|&v| v == 500.0));
        let ignored = ignore.sample(start, H, 18, 30, 3).unwrap();
        // The day is simulated from the model, far from the 500 observed, and varies.
        assert!(ignored.iter().all(|&v| v < 500.0));
        assert!(ignored.chunks(18).any(|p| p[0] != ignored[0]));
        // The next day: under ignore the begun day is as if unobserved, so its forecast is
        // that of a model that never saw those hours (under hold they carry over).
        let fresh = model(DailyArOptions::default());
        let next = T2000 + D;
        assert_eq!(
            ignore.mean_forecast(next, H, 24).unwrap(),
            fresh.mean_forecast(next, H, 24).unwrap()
        );
        assert!(
            hold.mean_forecast(next, H, 1).unwrap()[0]
                > fresh.mean_forecast(next, H, 1).unwrap()[0]
        );
    }

    #[test]
    fn the_smoothed_bootstrap_has_no_floor_and_keeps_the_mean() {
        let plain = model(DailyArOptions::default());
        let smooth = model(DailyArOptions {
            innovation_smoothing: 0.5,
            ..DailyArOptions::default()
        });
        let n = 20_000;
        let lowest = |m: &DailyArForecaster| {
            m.sample(T2000, H, 1, n, 4)
                .unwrap()
                .into_iter()
                .fold(f64::INFINITY, f64::min)
        };
        // The plain bootstrap's first day cannot go below μ + conditional + the pool's lowest
        // innovation; the smoothed one can.
        let floor = {
            let plan = plain.plan(T2000, &Horizon::single(1, H)).unwrap();
            let e_min = plain
                .errors
                .innovations
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
            (plan.mu[0] + plain.errors.conditional_mean(&plain.recent) + e_min).exp()
        };
        assert!(lowest(&plain) >= floor * (1.0 - 1e-12));
        assert!(lowest(&smooth) < floor);
        let paths = smooth.sample(T2000, H, 48, n, 6).unwrap();
        let nominal = smooth.mean_forecast(T2000, H, 48).unwrap();
        for step in [0, 47] {
            let mean = paths.chunks(48).map(|p| p[step]).sum::<f64>() / n as f64;
            assert!(
                (mean / nominal[step] - 1.0).abs() < 0.02,
                "{step}: {mean} {}",
                nominal[step]
            );
        }
    }
}
