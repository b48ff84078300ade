//! The `prophet-daily-ar` scenario model: the record's daily resolution, Prophet's exact-MAP
//! fit on the log daily means, AR(p) errors with bootstrapped innovations, the back-transformed
//! mean, and each hour holding its day's value ([`model`] documents the equations).
//!
//! - [`aggregate`]: daily means from observations at the control step;
//! - [`ar`]: the AR(p) error model (Yule–Walker, innovations, MA(∞) weights);
//! - [`model`]: [`DailyArForecaster`], fit, observe, forecast and sample.

pub mod aggregate;
pub mod ar;
pub mod model;

pub use aggregate::PartialDay;
pub use ar::ArErrors;
pub use model::{DailyArForecaster, DailyArOptions};
