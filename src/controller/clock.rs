//! The controller's own clock ([`Clock`]): its plan times and the inflow measured between them.

use serde::{Deserialize, Serialize};

/// The controller's own clock. A sampled controller in co-simulation plans at its own times,
/// whatever the communication steps: at origin + k·Δt, k = 0, 1, …, where the origin is the
/// first communication point (the experiment's start) and Δt the control step, and its
/// decision holds in between. Between two plans it averages the inflow measurements, each
/// weighted by the time it covers after the last plan, as the mean of the first one plus the
/// weighted mean of the others' differences from it (so equal measurements give that value
/// exactly, whatever the weights).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    /// The first plan time \[s\]; `None` before the first step.
    pub origin_s: Option<f64>,
    /// The plans made: the next is at origin + plans·Δt.
    pub plans: u64,
    /// The end of the time the measurements (or the last plan) cover \[s\].
    measured_to_s: Option<f64>,
    /// The first measurement since the last plan \[m³/s\].
    first_m3s: Option<f64>,
    /// The others' differences from it, times the time each covers \[m³\].
    deviation_m3: f64,
    /// The time the measurements since the last plan cover \[s\].
    covered_s: f64,
}

impl Clock {
    /// The tolerance of a plan time against a communication point: an importer's t + h may be
    /// off by rounding.
    pub(super) fn tolerance_s(&self, time_s: f64, step_s: f64) -> f64 {
        1e-6 + 1e-12 * (time_s.abs() + step_s.abs())
    }

    /// The next plan time \[s\] (`time_s` itself before the first step).
    pub fn next_plan_s(&self, time_s: f64, dt_s: f64) -> f64 {
        self.origin_s.unwrap_or(time_s) + self.plans as f64 * dt_s
    }

    /// Starts the clock at the first communication point.
    pub(super) fn start(&mut self, time_s: f64, dt_s: f64) {
        if self.origin_s.is_none() {
            self.origin_s = Some(time_s);
            self.plans = 0;
            // The first measurement is the mean over the period before the start.
            self.measured_to_s = Some(time_s - dt_s);
        }
    }

    /// Records the inflow `inflow_m3s` as the mean up to `until_s`, over the time since the
    /// last measurement or plan (nothing when no time has passed).
    pub(super) fn measure(&mut self, inflow_m3s: f64, until_s: f64, dt_s: f64) {
        let from_s = self.measured_to_s.unwrap_or(until_s - dt_s);
        let covered_s = until_s - from_s;
        if covered_s > 0.0 {
            match self.first_m3s {
                None => self.first_m3s = Some(inflow_m3s),
                Some(first) => self.deviation_m3 += (inflow_m3s - first) * covered_s,
            }
            self.covered_s += covered_s;
            self.measured_to_s = Some(until_s);
        }
    }

    /// The mean inflow since the last plan, for the plan at `plan_s`, and the clock past it.
    pub(super) fn take_mean(&mut self, plan_s: f64) -> Option<f64> {
        let mean = self.first_m3s.map(|first| {
            if self.deviation_m3 == 0.0 {
                first
            } else {
                first + self.deviation_m3 / self.covered_s
            }
        });
        self.first_m3s = None;
        self.deviation_m3 = 0.0;
        self.covered_s = 0.0;
        self.measured_to_s = Some(plan_s);
        self.plans += 1;
        mean
    }

    /// Checks a clock read back from an FMU state: finite times and sums.
    pub(super) fn check(&self, dt_s: f64) -> Result<(), String> {
        let finite = [
            self.origin_s.unwrap_or(0.0),
            self.measured_to_s.unwrap_or(0.0),
            self.first_m3s.unwrap_or(0.0),
            self.deviation_m3,
            self.covered_s,
            self.plans as f64 * dt_s,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite || self.covered_s < 0.0 {
            return Err("holds a non-finite time or measurement".into());
        }
        Ok(())
    }
}
