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
