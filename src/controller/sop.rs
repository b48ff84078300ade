//! The standard operating policy (`sop`): release the demand while the level stays above the
//! dry level plus a margin, never below the environmental flow, within the release curves,
//! with no forecast.
//!
//! At the start of a step of Δt the rule knows the measured level h, the mean inflow q of the
//! step that just ended and the demand w of the step. If the inflow stayed at q, releasing u
//! would end the step at h + Δt (q − u)/A, so the most it may release and keep the level at
//! or above h_D + margin is u_cap = q + A (h − h_D − margin)/Δt. The decision is
//!
//! u = clip(max(min(w, u_cap), MEF), min_release(h), max_release(h)),
//!
//! the release curves taken at the measured level (the Reservoir clips its release to them
//! at the start of every sub-step, so the decision is what it releases in the step's first
//! sub-step). Nothing looks past the step: no forecast, no calendar beyond the demand.
//! `../shared/docs/operations.md` ("no-forecast rule") uses a margin of 2 mm above −0.2 m.

use serde::{Deserialize, Serialize};

use crate::constants as k;

/// The margin of operations.md's no-forecast rule \[m\]: "2 mm above −0.2 m".
pub const DEFAULT_MARGIN_M: f64 = 0.002;

/// The rule's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SopRule {
    /// The dry level h_D \[m\] (default [`k::DRY_LEVEL_M`]).
    pub dry_level_m: f64,
    /// The margin above h_D the level is kept at \[m\] (default [`DEFAULT_MARGIN_M`]).
    pub margin_m: f64,
    /// The environmental flow, the least it releases [m³/s] (default
    /// [`k::ENVIRONMENTAL_FLOW_M3S`]).
    pub environmental_flow_m3s: f64,
    /// The lake surface A \[m²\] (default [`k::LAKE_AREA_M2`]).
    pub area_m2: f64,
}

impl Default for SopRule {
    fn default() -> Self {
        SopRule {
            dry_level_m: k::DRY_LEVEL_M,
            margin_m: DEFAULT_MARGIN_M,
            environmental_flow_m3s: k::ENVIRONMENTAL_FLOW_M3S,
            area_m2: k::LAKE_AREA_M2,
        }
    }
}

/// What the rule knows at the start of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SopInput {
    /// The measured level h \[m\].
    pub level_m: f64,
    /// The mean inflow of the step that just ended [m³/s].
    pub inflow_last_m3s: f64,
    /// The demand w of the step [m³/s].
    pub demand_m3s: f64,
    /// The step Δt \[s\].
    pub step_s: f64,
    /// The minimum release at h [m³/s].
    pub min_release_m3s: f64,
    /// The maximum release at h [m³/s].
    pub max_release_m3s: f64,
}

impl SopRule {
    /// Every parameter finite, the margin and the flow ≥ 0, the area > 0.
    pub fn check(&self) -> Result<(), String> {
        if !self.dry_level_m.is_finite() {
            return Err(format!(
                "sop dry_level = {} m is not finite",
                self.dry_level_m
            ));
        }
        for (name, value) in [
            ("margin", self.margin_m),
            ("environmental_flow", self.environmental_flow_m3s),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(format!("sop {name} = {value} must be finite and >= 0"));
            }
        }
        if !(self.area_m2.is_finite() && self.area_m2 > 0.0) {
            return Err(format!("sop area = {} m2 must be > 0", self.area_m2));
        }
        Ok(())
    }

    /// The most it may release in the step and, the inflow staying at the last step's, end
    /// it at or above h_D + margin [m³/s] (negative when the level is already below).
    pub fn release_cap_m3s(&self, input: &SopInput) -> f64 {
        let room_m3 = self.area_m2 * (input.level_m - self.dry_level_m - self.margin_m);
        input.inflow_last_m3s + room_m3 / input.step_s
    }

    /// The decision for the step [m³/s].
    pub fn decision_m3s(&self, input: &SopInput) -> f64 {
        let wanted = input
            .demand_m3s
            .min(self.release_cap_m3s(input))
            .max(self.environmental_flow_m3s);
        // Clip as the Reservoir does: the maximum release wins where the curves cross.
        wanted.max(input.min_release_m3s).min(input.max_release_m3s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(level_m: f64) -> SopInput {
        SopInput {
            level_m,
            inflow_last_m3s: 50.0,
            demand_m3s: 120.0,
            step_s: 3600.0,
            min_release_m3s: 5.0,
            max_release_m3s: 400.0,
        }
    }

    #[test]
    fn it_releases_the_demand_when_the_level_is_well_above_the_margin() {
        assert_eq!(SopRule::default().decision_m3s(&input(0.5)), 120.0);
    }

    #[test]
    fn near_the_dry_level_it_releases_what_keeps_the_level_at_the_margin() {
        let rule = SopRule::default();
        // 1 mm of room above -0.198 m: 145 900 m³ over the hour, 40.53 m³/s, plus the inflow.
        let at = input(-0.197);
        let u = rule.decision_m3s(&at);
        assert!((u - (50.0 + 145_900.0 / 3600.0)).abs() < 1e-9, "{u}");
        // With the inflow held, the level ends the hour on the margin.
        let end = at.level_m + at.step_s * (at.inflow_last_m3s - u) / rule.area_m2;
        assert!(
            (end - (rule.dry_level_m + rule.margin_m)).abs() < 1e-12,
            "{end}"
        );
    }

    #[test]
    fn below_the_margin_it_releases_the_environmental_flow() {
        let rule = SopRule::default();
        assert_eq!(rule.decision_m3s(&input(-0.3)), 5.0);
        // Even with no curve minimum, the rule itself keeps the environmental flow.
        let mut free = input(-0.3);
        free.min_release_m3s = 0.0;
        assert_eq!(rule.decision_m3s(&free), 5.0);
    }

    #[test]
    fn the_release_curves_clip_the_decision() {
        let rule = SopRule::default();
        let mut spill = input(1.3);
        spill.min_release_m3s = 491.6;
        spill.max_release_m3s = 491.6;
        assert_eq!(rule.decision_m3s(&spill), 491.6);
        let mut low = input(0.5);
        low.max_release_m3s = 100.0;
        assert_eq!(rule.decision_m3s(&low), 100.0);
        // Below h0 the curves release nothing, whatever the rule wants.
        let mut empty = input(-0.6);
        empty.min_release_m3s = 0.0;
        empty.max_release_m3s = 0.0;
        assert_eq!(rule.decision_m3s(&empty), 0.0);
    }

    #[test]
    fn bad_parameters_are_named() {
        let rule = SopRule {
            margin_m: -1.0,
            ..SopRule::default()
        };
        assert!(rule.check().unwrap_err().contains("margin"));
        let rule = SopRule {
            area_m2: 0.0,
            ..SopRule::default()
        };
        assert!(rule.check().unwrap_err().contains("area"));
        assert!(SopRule::default().check().is_ok());
    }
}
