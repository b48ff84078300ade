//! The `prophet-daily-ar` scenario model: the record's daily resolution, Prophet's exact-MAP
//! fit on the log daily means, AR(p) errors with bootstrapped innovations, the back-transformed
//! mean, and each hour holding its day's value ([`model`] documents the equations); for the
//! daily steps of a horizon of weeks, a seasonal model of the record's distribution and
//! memory ([`seasonal`]).
//!
//! - [`aggregate`]: daily means from observations at the control step;
//! - [`ar`]: the AR(p) error model (Yule–Walker, innovations, MA(∞) weights, the smoothed
//!   bootstrap);
//! - [`model`]: [`DailyArForecaster`], fit, observe and state;
//! - [`paths`]: its nominal forecast and paths over a [`crate::forecast::Horizon`];
//! - [`seasonal`]: [`SeasonalModel`], the normal scores of the record and their periodic AR;
//! - [`normal`]: the normal quantile and Gaussian expectations.

pub mod aggregate;
pub mod ar;
pub mod model;
pub mod normal;
pub mod paths;
pub mod seasonal;

pub use aggregate::PartialDay;
pub use ar::ArErrors;
pub use model::{DailyArForecaster, DailyArOptions, PartialDayUse};
pub use seasonal::{SeasonalModel, SeasonalOptions};

/// A synthetic seasonal log-AR(1) daily inflow for the unit tests of this module: from `start`,
/// `days` long, `exp(4.5 + amplitude·sin(2π d/365.25) + r_d)` with `r_d = phi·r_{d-1} + sigma·e_d`,
/// `e_d` standard normal from `seed`.
#[cfg(test)]
pub(crate) fn synthetic_log_ar_record(
    start: chrono::NaiveDate,
    days: usize,
    seed: u64,
    (phi, sigma, amplitude): (f64, f64, f64),
) -> crate::data::DailySeries {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut r = 0.0;
    let values = (0..days)
        .map(|d| {
            let e: f64 = rng.sample(rand_distr::StandardNormal);
            r = phi * r + sigma * e;
            let season = (2.0 * std::f64::consts::PI * d as f64 / 365.25).sin();
            (4.5 + amplitude * season + r).exp()
        })
        .collect();
    crate::data::DailySeries { start, values }
}
