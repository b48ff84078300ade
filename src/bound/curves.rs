//! The release curves of the Politecnico di Milano simulator and their inner approximation.
//!
//! The Reservoir releases r = min(max_release(h), max(min_release(h), u)) (lake-como-model.md
//! §3.3; [`crate::models::Reservoir`]). Below the free-spill level (1.25 m) and above h0 the
//! minimum release is the environmental flow; above it both curves are the rating curve
//! C_r (h − α)^β, so the release is forced. The maximum release is the linear branch
//! 1488.1 h + 744.05 between h0 and −0.40 m and the rating curve above; the rating curve is
//! convex, so `r ≤ max_release(h)` is not a convex constraint. It is replaced by
//! `r ≤ a_k h + c_k` for a few lines under the curve: tangents of the rating curve (each lies
//! below the convex curve everywhere) and the linear branch itself. Their minimum lies under
//! max_release at every level above h0 (tangents under the rating curve, the linear branch
//! equal to it below −0.40 m), so a release under every line is one the Reservoir makes.

use crate::constants as k;

/// A line `release = slope·level + intercept` [m³/s, with the level in m].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// Slope [m³/s per m].
    pub slope: f64,
    /// Intercept [m³/s].
    pub intercept: f64,
}

impl Line {
    /// The release on the line at `level_m`.
    pub fn at(&self, level_m: f64) -> f64 {
        self.slope * level_m + self.intercept
    }
}

/// The release curves, with the Reservoir's default parameters ([`crate::constants`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReleaseCurves {
    /// Level of zero storage h0 \[m\]: no release at or below it.
    pub h0_m: f64,
    /// Minimum environmental flow between h0 and the free-spill level [m³/s].
    pub environmental_flow_m3s: f64,
    /// Above this level the minimum release is the rating curve \[m\].
    pub free_spill_level_m: f64,
    /// Rating curve coefficient C_r.
    pub rating_coefficient: f64,
    /// Rating curve offset α \[m\].
    pub rating_offset_m: f64,
    /// Rating curve exponent β.
    pub rating_exponent: f64,
    /// Top of the linear maximum-release branch \[m\].
    pub linear_branch_top_m: f64,
    /// Slope of the linear branch [m³/s per m].
    pub linear_branch_slope: f64,
    /// Intercept of the linear branch [m³/s].
    pub linear_branch_intercept_m3s: f64,
}

impl Default for ReleaseCurves {
    fn default() -> Self {
        ReleaseCurves {
            h0_m: k::LAKE_H0_M,
            environmental_flow_m3s: k::ENVIRONMENTAL_FLOW_M3S,
            free_spill_level_m: k::FREE_SPILL_LEVEL_M,
            rating_coefficient: k::RATING_COEFF_M3S,
            rating_offset_m: k::RATING_OFFSET_M,
            rating_exponent: k::RATING_EXPONENT,
            linear_branch_top_m: k::LINEAR_BRANCH_TOP_M,
            linear_branch_slope: k::LINEAR_BRANCH_SLOPE,
            linear_branch_intercept_m3s: k::LINEAR_BRANCH_INTERCEPT_M3S,
        }
    }
}

impl ReleaseCurves {
    /// The rating curve C_r (h − α)^β [m³/s].
    pub fn rating_m3s(&self, level_m: f64) -> f64 {
        self.rating_coefficient
            * (level_m - self.rating_offset_m)
                .max(0.0)
                .powf(self.rating_exponent)
    }

    /// The rating curve's slope β C_r (h − α)^(β−1) [m³/s per m].
    pub fn rating_slope(&self, level_m: f64) -> f64 {
        self.rating_exponent
            * self.rating_coefficient
            * (level_m - self.rating_offset_m)
                .max(0.0)
                .powf(self.rating_exponent - 1.0)
    }

    /// The maximum release at `level_m` (MG `src/lakecomo.cpp` l.60-73).
    pub fn max_release_m3s(&self, level_m: f64) -> f64 {
        if level_m <= self.h0_m {
            0.0
        } else if level_m <= self.linear_branch_top_m {
            self.linear_branch().at(level_m)
        } else {
            self.rating_m3s(level_m)
        }
    }

    /// The minimum release at `level_m` (MG `src/lakecomo.cpp` l.44-58).
    pub fn min_release_m3s(&self, level_m: f64) -> f64 {
        if level_m <= self.h0_m {
            0.0
        } else if level_m <= self.free_spill_level_m {
            self.environmental_flow_m3s
        } else {
            self.rating_m3s(level_m)
        }
    }

    /// The linear maximum-release branch, extended to every level.
    pub fn linear_branch(&self) -> Line {
        Line {
            slope: self.linear_branch_slope,
            intercept: self.linear_branch_intercept_m3s,
        }
    }

    /// The tangent of the rating curve at `level_m`, raised to the top of the linear branch
    /// when below it (where the linear branch is the maximum release). It lies below the
    /// rating curve at every level, since the curve is convex.
    pub fn tangent(&self, level_m: f64) -> Line {
        let at = level_m.max(self.linear_branch_top_m);
        let slope = self.rating_slope(at);
        Line {
            slope,
            intercept: self.rating_m3s(at) - slope * at,
        }
    }

    /// The lowest level at which the maximum release reaches the environmental flow: below it
    /// the Reservoir cannot release the flow its minimum-release curve asks for, so the
    /// release there is not a decision (it is the linear branch's value).
    pub fn lowest_controlled_level_m(&self) -> f64 {
        (self.environmental_flow_m3s - self.linear_branch_intercept_m3s) / self.linear_branch_slope
    }
}

/// The lines whose minimum bounds the release at one level: the linear branch and the
/// tangent of the rating curve at `tangent_at_m` (the previous program's level at that
/// instant). One tangent, not several: a convex curve lies above each of its tangents, so the
/// minimum of several tangents is the lowest of them, far under the curve away from its
/// point; the maximum of several would follow the curve but is not a convex constraint.
pub fn inner_lines(curves: &ReleaseCurves, tangent_at_m: f64) -> [Line; 2] {
    [curves.linear_branch(), curves.tangent(tangent_at_m)]
}

/// The inner approximation of the maximum release at `level_m`: the minimum over `lines`.
pub fn inner_max_release_m3s(lines: &[Line], level_m: f64) -> f64 {
    lines
        .iter()
        .map(|line| line.at(level_m))
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::Reservoir;

    fn levels() -> impl Iterator<Item = f64> {
        (0..=4000).map(|i| -1.0 + i as f64 * 0.001)
    }

    #[test]
    fn the_curves_are_the_reservoirs() {
        let curves = ReleaseCurves::default();
        let lake = Reservoir::lake_como(0.0).unwrap();
        for h in levels() {
            assert_eq!(curves.max_release_m3s(h), lake.max_release_m3s(h), "{h}");
            assert_eq!(curves.min_release_m3s(h), lake.min_release_m3s(h), "{h}");
        }
    }

    #[test]
    fn the_slope_is_the_rating_curves_derivative() {
        let curves = ReleaseCurves::default();
        for h in [-0.4, 0.0, 0.7, 1.25, 2.6] {
            let step = 1e-6;
            let numeric =
                (curves.rating_m3s(h + step) - curves.rating_m3s(h - step)) / (2.0 * step);
            assert!((numeric - curves.rating_slope(h)).abs() < 1e-5, "{h}");
        }
    }

    #[test]
    fn the_inner_lines_lie_under_the_maximum_release_and_touch_it_at_the_tangent_point() {
        let curves = ReleaseCurves::default();
        for at in [-0.45, -0.3, 0.1, 0.9, 1.2] {
            let lines = inner_lines(&curves, at);
            for h in levels().filter(|&h| h > curves.h0_m) {
                let inner = inner_max_release_m3s(&lines, h);
                assert!(inner <= curves.max_release_m3s(h) + 1e-9, "{at} {h}");
            }
            let gap = curves.max_release_m3s(at) - inner_max_release_m3s(&lines, at);
            assert!(gap.abs() < 1e-9, "{at}: {gap}");
            // Away from it the gap grows as the curvature says, about 35 m³/s per m².
            if at > -0.4 {
                let gap =
                    curves.max_release_m3s(at + 0.1) - inner_max_release_m3s(&lines, at + 0.1);
                assert!((0.3..0.4).contains(&gap), "{at}: {gap}");
            }
        }
    }

    #[test]
    fn the_lowest_controlled_level_releases_the_environmental_flow() {
        let curves = ReleaseCurves::default();
        let h = curves.lowest_controlled_level_m();
        assert!((curves.max_release_m3s(h) - 5.0).abs() < 1e-9);
        assert!(h > curves.h0_m && h < curves.linear_branch_top_m);
    }
}
