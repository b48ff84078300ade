//! Prophet's scales (spec §2.2, `initialize_scales`, default `scaling='absmax'`).

use serde::{Deserialize, Serialize};

/// The scales fixed at fit time: trend time `t = (ds − start)/t_scale`, value `ỹ = y/y_scale`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scales {
    /// First history timestamp [epoch s].
    pub start_s: f64,
    /// History span `max ds − min ds` \[s\].
    pub t_scale_s: f64,
    /// `max |y|` over the history (1 if that is 0) [value units]; floor is 0 (absmax).
    pub y_scale: f64,
}

impl Scales {
    /// The scales of a history (`times_s` sorted, ≥ 2 distinct rows).
    pub fn of_history(times_s: &[f64], values: &[f64]) -> Scales {
        let start_s = times_s[0];
        Scales {
            start_s,
            t_scale_s: times_s[times_s.len() - 1] - start_s,
            y_scale: absmax_y_scale(values),
        }
    }

    /// Scaled trend time of a timestamp: 0 at the first history row, 1 at the last.
    pub fn scaled_time(&self, time_s: f64) -> f64 {
        (time_s - self.start_s) / self.t_scale_s
    }
}

/// `y_scale = max_i |y_i|`, or 1 if every value is 0 (absmax scaling, no offset).
pub fn absmax_y_scale(values: &[f64]) -> f64 {
    let scale = values.iter().fold(0.0_f64, |acc, y| acc.max(y.abs()));
    if scale == 0.0 {
        1.0
    } else {
        scale
    }
}
