//! The level constraints of the scenario problem: the storage stays above the dry threshold
//! (and, when switched on, below the flood threshold) at every hour of the horizon in every
//! one of the K scenarios.
//!
//! # In the cumulative-release form
//!
//! With V_t = Δt·Σ_{j≤t} u_j the cumulative release and Q^k_t = Σ_{j≤t} q^k_j the cumulative
//! inflow of scenario k, the storage is s^k_t = s_0 + Δt·Q^k_t − V_t, so
//!
//! - s^k_t ≥ s_min for every k ⟺ V_t ≤ s_0 − s_min + Δt·min_k Q^k_t (the dry bound),
//! - s^k_t ≤ s_max for every k ⟺ V_t ≥ s_0 − s_max + Δt·max_k Q^k_t (the flood bound):
//!
//! K·H scenario constraints are H linear inequalities per side on V, and the scenario with
//! the least (most) cumulative inflow up to hour t binds there ([`LevelBounds`]). The solvers
//! add these rows to the box rows; nothing per cone changes.
//!
//! # Modes ([`DryConstraint`])
//!
//! - `none`: the paper's problem, no level rows.
//! - `scenario`: the rows are hard. When no plan satisfies them (the lake at the dry level
//!   with the inflow of the worst scenario below the minimum release), the planner solves the
//!   soft version instead and reports the plan as degraded with the reason
//!   ([`crate::mpc::ReleasePlanner`]).
//! - `soft-scenario`: the rows are softened by an exact ℓ1 penalty, J(u) + ρ·Σ_t (the dry and
//!   flood excess of V_t) \[ρ per m³\], with ρ = [`soft_penalty_per_m3`]. ρ exceeds every
//!   multiplier of the hard rows, so the penalty is zero and the plan is the hard one whenever
//!   the hard version is feasible; otherwise the plan minimises the excess at each hour (for
//!   one side: see [`soft_penalty_per_m3`]).
//!
//! # Why ρ is exact
//!
//! In the variables V the box rows are V_t − V_{t−1} ∈ [Δt·u_min, Δt·u_max] and the level rows
//! bound V_t; their gradients are the incidence vectors of a path graph with a ground node
//! V_0 = 0, so the stationarity condition of the hard problem is a flow conservation whose
//! supplies are the components of −∇_V J. A flow without cycles carries at most the total
//! supply on any edge, so there is a multiplier vector with every level multiplier at most
//! Σ_t |∂J/∂V_t| ≤ Σ_t G_t, G_t a bound on |∂J/∂V_t| over the box (below); ρ = 2·Σ_t G_t is
//! above it, and an ℓ1 penalty above a multiplier of the hard problem is exact (its minimisers
//! are the hard problem's whenever that is feasible).
//!
//! # The certificate's linear minimisation ([`min_linear`])
//!
//! The independent certificate (`check.rs`) needs min gᵀy over the plans y of the box that
//! satisfy the hard rows (or min gᵀy + penalty for the soft rows). In V that is
//! Σ_t c_t V_t with c_t = (g_t − g_{t+1})/Δt over the same path structure, solved exactly by a
//! forward dynamic programme on convex piecewise-linear functions of V_t (at most 3H knots).

use serde::{Deserialize, Serialize};

use super::{CostForm, MpcError, ScenarioProblem};

/// How the dry (and flood) threshold enters the problem (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DryConstraint {
    /// The paper's formulation: the thresholds enter only the cost. The default.
    #[default]
    None,
    /// Storage above the dry level at every hour in every scenario, as hard rows.
    Scenario,
    /// The same rows with an exact ℓ1 penalty ([`soft_penalty_per_m3`]).
    SoftScenario,
}

impl DryConstraint {
    /// Every mode, as PROBLEM.json and the FMU's `dry_constraint` name them.
    pub const ALL: [DryConstraint; 3] = [
        DryConstraint::None,
        DryConstraint::Scenario,
        DryConstraint::SoftScenario,
    ];

    /// `"none"`, `"scenario"` or `"soft-scenario"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            DryConstraint::None => "none",
            DryConstraint::Scenario => "scenario",
            DryConstraint::SoftScenario => "soft-scenario",
        }
    }

    /// The mode of a name, if it is one.
    pub fn from_name(name: &str) -> Option<DryConstraint> {
        DryConstraint::ALL.into_iter().find(|m| m.as_str() == name)
    }

    /// Whether the problem has level rows at all.
    pub const fn is_on(self) -> bool {
        !matches!(self, DryConstraint::None)
    }
}

/// One side's bounds on the cumulative release V_t \[m³\], t = 1..H, and the scenario that
/// attains each (the smallest index among ties).
#[derive(Debug, Clone, PartialEq)]
pub struct SideBounds {
    /// The bound of each hour \[m³\]: an upper bound (dry) or a lower bound (flood) on V_t.
    pub bound_m3: Vec<f64>,
    /// The scenario whose cumulative inflow gives it.
    pub scenario: Vec<usize>,
}

/// The level rows of a problem: the dry side (upper bounds on V) and, when switched on, the
/// flood side (lower bounds on V). Both are `None` in mode `none`.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelBounds {
    /// V_t ≤ s_0 − s_min + Δt·min_k Q^k_t.
    pub dry: Option<SideBounds>,
    /// V_t ≥ s_0 − s_max + Δt·max_k Q^k_t.
    pub flood: Option<SideBounds>,
    /// Whether the rows are softened (mode `soft-scenario`).
    pub soft: bool,
    /// Whether some bound is attained by two scenarios at once (then the rows are degenerate
    /// in the sense of the wait-and-judge theorem: fewer scenarios than
    /// [`LevelBounds::support`] already give them; see `crate::mpc::guarantee`).
    pub ties: bool,
}

impl LevelBounds {
    /// The rows of a problem (whose shape is valid), `None` in mode `none`. O(K·H).
    pub fn of(problem: &ScenarioProblem) -> Option<LevelBounds> {
        let config = &problem.config;
        if !config.dry_constraint.is_on() {
            return None;
        }
        let h = problem.horizon();
        let k = problem.scenario_count();
        let mut low = vec![f64::INFINITY; h];
        let mut low_at = vec![0usize; h];
        let mut high = vec![f64::NEG_INFINITY; h];
        let mut high_at = vec![0usize; h];
        let (mut low_tie, mut high_tie) = (vec![false; h], vec![false; h]);
        for j in 0..k {
            // A zero-weight scenario constrains nothing.
            if !problem.scenario_counts(j) {
                continue;
            }
            let mut q = 0.0;
            for (t, inflow) in problem.scenarios_m3s.row(j).iter().enumerate() {
                q += inflow;
                if q < low[t] {
                    low[t] = q;
                    low_at[t] = j;
                    low_tie[t] = false;
                } else if q == low[t] {
                    low_tie[t] = true;
                }
                if q > high[t] {
                    high[t] = q;
                    high_at[t] = j;
                    high_tie[t] = false;
                } else if q == high[t] {
                    high_tie[t] = true;
                }
            }
        }
        let ties =
            low_tie.iter().any(|&x| x) || (config.flood_constraint && high_tie.iter().any(|&x| x));
        let (s0, dt) = (problem.storage0_m3, config.dt_s);
        let dry = SideBounds {
            bound_m3: low
                .iter()
                .map(|q| s0 - config.storage_min_m3 + dt * q)
                .collect(),
            scenario: low_at,
        };
        let flood = config.flood_constraint.then(|| SideBounds {
            bound_m3: high
                .iter()
                .map(|q| s0 - config.storage_max_m3 + dt * q)
                .collect(),
            scenario: high_at,
        });
        Some(LevelBounds {
            dry: Some(dry),
            flood,
            soft: config.dry_constraint == DryConstraint::SoftScenario,
            ties,
        })
    }

    /// The upper bound on V_t (+∞ without the dry side).
    pub fn upper(&self, t: usize) -> f64 {
        self.dry.as_ref().map_or(f64::INFINITY, |s| s.bound_m3[t])
    }

    /// The lower bound on V_t (−∞ without the flood side).
    pub fn lower(&self, t: usize) -> f64 {
        self.flood
            .as_ref()
            .map_or(f64::NEG_INFINITY, |s| s.bound_m3[t])
    }

    /// The rows some plan of the box can reach, as (hour, flood side): with u in
    /// [u_min, u_max], V_t lies in [Δt·(t+1)·u_min, Δt·(t+1)·u_max], so a dry bound at or above
    /// the upper end (a flood bound at or below the lower end) never binds and its row is
    /// redundant, hard or soft. Dropping them changes no plan; the structured solver does, since
    /// an inactive row costs interior-point iterations (12 → 15 at K = 380 far from the dry
    /// level, measured with `benches/structured.rs`).
    pub fn reachable_rows(&self, problem: &ScenarioProblem) -> Vec<(usize, bool)> {
        let c = &problem.config;
        let mut out = Vec::new();
        for t in 0..problem.horizon() {
            let steps = (t + 1) as f64 * c.dt_s;
            if self.dry.is_some() && self.upper(t) < steps * c.release_max_m3s {
                out.push((t, false));
            }
        }
        for t in 0..problem.horizon() {
            let steps = (t + 1) as f64 * c.dt_s;
            if self.flood.is_some() && self.lower(t) > steps * c.release_min_m3s {
                out.push((t, true));
            }
        }
        out
    }

    /// The number of rows (H per side that is on).
    pub fn rows(&self) -> usize {
        self.dry.as_ref().map_or(0, |s| s.bound_m3.len())
            + self.flood.as_ref().map_or(0, |s| s.bound_m3.len())
    }

    /// The distinct scenarios that attain a bound at some hour, in increasing order: a
    /// compression set of the rows (the rows of these scenarios alone are the same rows).
    pub fn support(&self) -> Vec<usize> {
        let mut all: Vec<usize> = self
            .dry
            .iter()
            .chain(self.flood.iter())
            .flat_map(|s| s.scenario.iter().copied())
            .collect();
        all.sort_unstable();
        all.dedup();
        all
    }
}

/// The cumulative release V_t = Δt·Σ_{j≤t} u_j of a plan \[m³\].
pub fn cumulative_release_m3(dt_s: f64, release_plan_m3s: &[f64]) -> Vec<f64> {
    let mut acc = 0.0;
    release_plan_m3s
        .iter()
        .map(|u| {
            acc += dt_s * u;
            acc
        })
        .collect()
}

/// How far a plan is outside the level rows.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Excess {
    /// Σ_t of the dry and flood excess of V_t \[m³\] (what the soft penalty charges).
    pub total_m3: f64,
    /// The largest excess at one hour \[m³\].
    pub max_m3: f64,
    /// The hour (0-based) of the largest excess.
    pub hour: usize,
    /// Whether the largest excess is on the flood side.
    pub flood: bool,
}

impl LevelBounds {
    /// The excess of a plan over the rows (0 where it satisfies them).
    pub fn excess(&self, dt_s: f64, release_plan_m3s: &[f64]) -> Excess {
        let v = cumulative_release_m3(dt_s, release_plan_m3s);
        let mut out = Excess::default();
        for (t, &vt) in v.iter().enumerate() {
            let dry = (vt - self.upper(t)).max(0.0);
            let flood = (self.lower(t) - vt).max(0.0);
            out.total_m3 += dry + flood;
            for (x, is_flood) in [(dry, false), (flood, true)] {
                if x > out.max_m3 {
                    out = Excess {
                        max_m3: x,
                        hour: t,
                        flood: is_flood,
                        ..out
                    };
                }
            }
        }
        out
    }
}

/// Whether any plan in the box satisfies the hard rows, and by how much.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feasibility {
    /// The narrowest interval of reachable V_t over the hours \[m³\]; negative when the rows
    /// cannot all hold (then by how much the bounds cross at `hour`).
    pub margin_m3: f64,
    /// The hour (0-based) of the narrowest interval.
    pub hour: usize,
}

impl Feasibility {
    /// Whether the hard rows have room, beyond `slack_m3`, for an interior-point solver.
    pub fn has_room(&self, slack_m3: f64) -> bool {
        self.margin_m3 > slack_m3
    }
}

impl LevelBounds {
    /// Interval propagation: the values V_t reachable with the box and the rows of the hours
    /// up to t form an interval (the previous one plus [Δt·u_min, Δt·u_max], cut by the rows of
    /// hour t); the rows can all hold iff none is empty. O(H).
    pub fn feasibility(&self, problem: &ScenarioProblem) -> Feasibility {
        let c = &problem.config;
        let (mut lo, mut hi) = (0.0, 0.0);
        let mut out = Feasibility {
            margin_m3: f64::INFINITY,
            hour: 0,
        };
        for t in 0..problem.horizon() {
            lo = (lo + c.dt_s * c.release_min_m3s).max(self.lower(t));
            hi = (hi + c.dt_s * c.release_max_m3s).min(self.upper(t));
            if hi - lo < out.margin_m3 {
                out = Feasibility {
                    margin_m3: hi - lo,
                    hour: t,
                };
            }
            if hi < lo {
                return out;
            }
        }
        out
    }
}

/// The slack below which the hard rows are treated as having no room (and the soft version
/// is solved instead, which is exact there): 1e-4 of one step of the flow scale, Δt·F₀ \[m³\]
/// (177 m³, 1.2 µm of Lake Como's level, at the paper's case).
pub fn room_slack_m3(problem: &ScenarioProblem) -> f64 {
    1e-4 * problem.config.dt_s * problem.flow_scale_m3s()
}

/// The penalty ρ of the soft rows, per m³ of excess at one hour: twice Σ_t G_t, G_t a bound on
/// |∂J/∂V_t| over the box (see the module documentation for why this is exact):
///
/// - norm cost: each scenario's two norms change by at most 1 per m³ of V_t and the demand
///   norm by at most 2/Δt per m³ (u_t and u_{t+1} move), so G_t = 2c + 2λ/Δt;
/// - quadratic cost: G_t = 2c·max_k |s_max + s_min − 2 s^k_t| over the storages the box can
///   reach, plus 4λ/Δt·max_t max(|u_max − w_t|, |u_min − w_t|).
///
/// For one side, an excess that no plan avoids is then also minimised hour by hour: on the box
/// V_t ≥ Σ_{j≤t} Δt·u_min, so the dry penalty equals that of the rows relaxed to the least
/// reachable excess plus a constant, and ρ is exact for the relaxed rows.
pub fn soft_penalty_per_m3(problem: &ScenarioProblem) -> f64 {
    let c = &problem.config;
    let h = problem.horizon();
    let g_sum = match c.cost {
        CostForm::Norm => h as f64 * (2.0 * c.c + 2.0 * c.lambda / c.dt_s),
        CostForm::Quadratic => {
            let worst_dev = problem.demand_m3s.iter().fold(0.0f64, |m, w| {
                m.max((c.release_max_m3s - w).abs())
                    .max((c.release_min_m3s - w).abs())
            });
            let mut sum = 0.0;
            let mid = c.storage_max_m3 + c.storage_min_m3;
            // The storages of hour t lie in s_0 + Δt·Q^k_t − [V_min,t, V_max,t].
            let (mut qmin, mut qmax) = (vec![f64::INFINITY; h], vec![f64::NEG_INFINITY; h]);
            // Zero-weight scenarios are left out: the problem without them has the same ρ.
            for (k, row) in problem.scenarios_m3s.rows().enumerate() {
                if !problem.scenario_counts(k) {
                    continue;
                }
                let mut q = 0.0;
                for t in 0..h {
                    q += row[t];
                    qmin[t] = qmin[t].min(q);
                    qmax[t] = qmax[t].max(q);
                }
            }
            for t in 0..h {
                let steps = (t + 1) as f64;
                let s_low =
                    problem.storage0_m3 + c.dt_s * qmin[t] - c.dt_s * steps * c.release_max_m3s;
                let s_high =
                    problem.storage0_m3 + c.dt_s * qmax[t] - c.dt_s * steps * c.release_min_m3s;
                let dev = (mid - 2.0 * s_low).abs().max((mid - 2.0 * s_high).abs());
                sum += 2.0 * c.c * dev + 4.0 * c.lambda / c.dt_s * worst_dev;
            }
            sum
        }
    };
    // A floor keeps ρ positive (and the rows meaningful) when both weights are zero.
    (2.0 * g_sum).max(1.0 / (c.dt_s * problem.flow_scale_m3s()))
}

/// A convex piecewise-linear function on the interval `[x[0], x[n]]`: value `f0` at `x[0]`,
/// slope `slope[i]` on `[x[i], x[i+1]]`. Slopes are non-decreasing (convexity).
#[derive(Debug, Clone)]
struct Pwl {
    x: Vec<f64>,
    slope: Vec<f64>,
    f0: f64,
}

impl Pwl {
    fn point(x: f64) -> Pwl {
        Pwl {
            x: vec![x],
            slope: Vec::new(),
            f0: 0.0,
        }
    }

    fn left(&self) -> f64 {
        self.x[0]
    }

    fn right(&self) -> f64 {
        self.x[self.x.len() - 1]
    }

    fn value_at(&self, v: f64) -> f64 {
        let mut f = self.f0;
        for (i, s) in self.slope.iter().enumerate() {
            let (a, b) = (self.x[i], self.x[i + 1]);
            if v <= a {
                break;
            }
            f += s * (v.min(b) - a);
        }
        f
    }

    fn min(&self) -> f64 {
        let mut f = self.f0;
        let mut best = f;
        for (i, s) in self.slope.iter().enumerate() {
            f += s * (self.x[i + 1] - self.x[i]);
            best = best.min(f);
        }
        best
    }

    fn add_linear(&mut self, c: f64) {
        self.f0 += c * self.x[0];
        self.slope.iter_mut().for_each(|s| *s += c);
    }

    /// g(v) = min { f(y) : v − y ∈ [a, b] }: the decreasing part shifts by a, the increasing
    /// part by b, and the minimum stretches over [x* + a, x* + b].
    fn window(&mut self, a: f64, b: f64) {
        let k = self
            .slope
            .iter()
            .position(|&s| s >= 0.0)
            .unwrap_or(self.slope.len());
        let mut x = Vec::with_capacity(self.x.len() + 1);
        let mut slope = Vec::with_capacity(self.slope.len() + 1);
        for i in 0..k {
            x.push(self.x[i] + a);
            slope.push(self.slope[i]);
        }
        x.push(self.x[k] + a);
        if b > a {
            slope.push(0.0);
            x.push(self.x[k] + b);
        }
        for i in k..self.slope.len() {
            slope.push(self.slope[i]);
            x.push(self.x[i + 1] + b);
        }
        self.x = x;
        self.slope = slope;
    }

    /// Restricts the domain to [lo, hi]; `false` if that leaves nothing. Bounds that miss the
    /// domain by less than `tol` touch it (a point).
    fn restrict(&mut self, lo: f64, hi: f64, tol: f64) -> bool {
        let (l, r) = (self.left(), self.right());
        let new_l = lo.max(l);
        let new_r = hi.min(r);
        if new_l > new_r + tol {
            return false;
        }
        let (new_l, new_r) = if new_l > new_r {
            let p = new_r.clamp(l, r);
            (p, p)
        } else {
            (new_l, new_r)
        };
        let f0 = self.value_at(new_l);
        let mut x = vec![new_l];
        let mut slope = Vec::new();
        for (i, s) in self.slope.iter().enumerate() {
            let (a, b) = (self.x[i].max(new_l), self.x[i + 1].min(new_r));
            if b > a {
                slope.push(*s);
                x.push(b);
            }
        }
        self.x = x;
        self.slope = slope;
        self.f0 = f0;
        true
    }

    /// Adds ρ·max(0, lo − v) + ρ·max(0, v − hi).
    fn add_penalty(&mut self, lo: f64, hi: f64, rho: f64) {
        let mut knots = self.x.clone();
        for b in [lo, hi] {
            if b > self.left() && b < self.right() {
                knots.push(b);
            }
        }
        knots.sort_by(f64::total_cmp);
        knots.dedup();
        let x0 = self.left();
        let f0 = self.f0 + rho * ((lo - x0).max(0.0) + (x0 - hi).max(0.0));
        let mut slope = Vec::with_capacity(knots.len().saturating_sub(1));
        for w in knots.windows(2) {
            let mid = 0.5 * (w[0] + w[1]);
            let j = (0..self.slope.len())
                .find(|&i| mid <= self.x[i + 1])
                .unwrap_or(self.slope.len().saturating_sub(1));
            let extra = if mid < lo {
                -rho
            } else if mid > hi {
                rho
            } else {
                0.0
            };
            slope.push(self.slope[j] + extra);
        }
        self.x = knots;
        self.slope = slope;
        self.f0 = f0;
    }
}

/// min over the plans y of the box of gᵀy (SI units), with the level rows hard (y must satisfy
/// them) or, when `bounds.soft`, plus ρ·(their total excess) with `rho_per_m3`; `None` if the
/// hard rows admit no plan. Exact (a dynamic programme on convex piecewise-linear functions of
/// V_t, see the module documentation).
pub fn min_linear(
    problem: &ScenarioProblem,
    bounds: &LevelBounds,
    g: &[f64],
    rho_per_m3: f64,
) -> Option<f64> {
    let c = &problem.config;
    let h = g.len();
    let (a, b) = (c.dt_s * c.release_min_m3s, c.dt_s * c.release_max_m3s);
    // Bounds that cross by less than rounding of the reachable V (a plan on a row) touch.
    let tol = 1e-12 * (b.abs().max(a.abs()) * h as f64).max(1.0);
    let mut f = Pwl::point(0.0);
    for t in 0..h {
        f.window(a, b);
        let next = if t + 1 < h { g[t + 1] } else { 0.0 };
        f.add_linear((g[t] - next) / c.dt_s);
        if bounds.soft {
            f.add_penalty(bounds.lower(t), bounds.upper(t), rho_per_m3);
        } else if !f.restrict(bounds.lower(t), bounds.upper(t), tol) {
            return None;
        }
    }
    Some(f.min())
}

/// Checks the level-constraint fields of a problem (called by [`ScenarioProblem::validate`]).
pub(crate) fn validate(problem: &ScenarioProblem) -> Result<(), MpcError> {
    let c = &problem.config;
    if c.flood_constraint && !c.dry_constraint.is_on() {
        return Err(MpcError::invalid(
            "flood_constraint",
            true,
            "needs dry_constraint \"scenario\" or \"soft-scenario\" (the flood rows take its mode)",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::{InflowScenarios, ProblemConfig};

    fn problem(mode: DryConstraint, flood: bool) -> ScenarioProblem {
        ScenarioProblem {
            storage0_m3: 5.0e7,
            config: ProblemConfig {
                dry_constraint: mode,
                flood_constraint: flood,
                ..ProblemConfig::default()
            },
            scenarios_m3s: InflowScenarios::from_rows(&[
                vec![100.0, 50.0, 80.0],
                vec![90.0, 70.0, 60.0],
                vec![120.0, 10.0, 200.0],
            ])
            .unwrap(),
            demand_m3s: vec![150.0, 150.0, 150.0],
            scenario_weights: None,
        }
    }

    #[test]
    fn the_worst_scenario_of_each_hour_binds() {
        let p = problem(DryConstraint::Scenario, true);
        let b = LevelBounds::of(&p).unwrap();
        let dry = b.dry.as_ref().unwrap();
        // Cumulative inflows: k0 100, 150, 230; k1 90, 160, 220; k2 120, 130, 330.
        assert_eq!(dry.scenario, vec![1, 2, 1]);
        assert_eq!(b.flood.as_ref().unwrap().scenario, vec![2, 1, 2]);
        let s_free = p.storage0_m3 - p.config.storage_min_m3;
        assert_eq!(dry.bound_m3[1], s_free + 3600.0 * 130.0);
        assert_eq!(b.support(), vec![1, 2]);
        assert_eq!(b.rows(), 6);
        assert!(LevelBounds::of(&problem(DryConstraint::None, false)).is_none());
        // A plan satisfies the rows iff every scenario's storage stays in the band.
        for plan in [
            [150.0, 150.0, 150.0],
            [400.0, 400.0, 400.0],
            [0.0, 0.0, 0.0],
        ] {
            let inside = (0..3).all(|k| {
                p.storage_trajectory_m3(k, &plan)
                    .all(|s| s >= p.config.storage_min_m3 && s <= p.config.storage_max_m3)
            });
            assert_eq!(b.excess(3600.0, &plan).max_m3 == 0.0, inside, "{plan:?}");
        }
    }

    #[test]
    fn feasibility_follows_the_minimum_release() {
        let mut p = problem(DryConstraint::Scenario, false);
        // At the dry level with the worst inflow 10 m³/s below u_min = 20: infeasible at hour 1.
        p.config.release_min_m3s = 100.0;
        p.storage0_m3 = p.config.storage_min_m3;
        let f = LevelBounds::of(&p).unwrap().feasibility(&p);
        assert!(f.margin_m3 < 0.0 && f.hour == 0, "{f:?}");
        p.config.release_min_m3s = 0.0;
        let f = LevelBounds::of(&p).unwrap().feasibility(&p);
        assert!(f.has_room(room_slack_m3(&p)), "{f:?}");
    }

    /// The same minimum as an LP solved by Clarabel: variables u (in 100 m³/s) and, for soft
    /// rows, the excesses e⁺, e⁻ (in 1e6 m³); V = Δt·L·u.
    fn lp_min(p: &ScenarioProblem, b: &LevelBounds, g: &[f64], rho: f64) -> Option<f64> {
        use clarabel::algebra::CscMatrix;
        use clarabel::solver::*;
        let h = g.len();
        let (fu, su) = (100.0, 1e6);
        let gv = p.config.dt_s * fu / su;
        let n = if b.soft { 3 * h } else { h };
        let (mut ri, mut ci, mut vi, mut rhs) = (vec![], vec![], vec![], vec![]);
        let mut row = 0;
        for t in 0..h {
            for (sign, bound) in [
                (1.0, p.config.release_max_m3s),
                (-1.0, -p.config.release_min_m3s),
            ] {
                ri.push(row);
                ci.push(t);
                vi.push(sign);
                rhs.push(bound / fu);
                row += 1;
            }
        }
        for t in 0..h {
            for (side, sign, bound) in [(0, 1.0, b.upper(t)), (1, -1.0, -b.lower(t))] {
                if !bound.is_finite() {
                    continue;
                }
                for j in 0..=t {
                    ri.push(row);
                    ci.push(j);
                    vi.push(sign * gv);
                }
                if b.soft {
                    ri.push(row);
                    ci.push(h + 2 * t + side);
                    vi.push(-1.0);
                }
                rhs.push(bound / su);
                row += 1;
            }
        }
        if b.soft {
            for j in h..n {
                ri.push(row);
                ci.push(j);
                vi.push(-1.0);
                rhs.push(0.0);
                row += 1;
            }
        }
        let a = CscMatrix::new_from_triplets(row, n, ri, ci, vi);
        let mut q: Vec<f64> = g.iter().map(|x| x * fu).collect();
        q.resize(n, rho * su);
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .build()
            .unwrap();
        let cones = [SupportedConeT::NonnegativeConeT(row)];
        let mut solver =
            DefaultSolver::new(&CscMatrix::zeros((n, n)), &q, &a, &rhs, &cones, settings).unwrap();
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Some(solver.solution.obj_val),
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => None,
            other => panic!("the reference LP ended {other:?}"),
        }
    }

    #[test]
    fn the_linear_minimum_is_the_lp_optimum() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (mut infeasible, mut binding) = (0, 0);
        for case in 0..80 {
            let mode = if case % 2 == 0 {
                DryConstraint::Scenario
            } else {
                DryConstraint::SoftScenario
            };
            let mut p = problem(mode, case % 3 == 0);
            p.config.release_min_m3s = 20.0 * (rnd() + 1.0);
            p.config.release_max_m3s = 400.0;
            // Storages from below the dry level to near the flood level, so that rows bind on
            // both sides and some hard cases have no plan at all.
            // Three hours move V by at most 4.3e6 m³ at u_max = 400: storages within a few
            // 1e6 m³ of a threshold make its rows bind.
            p.storage0_m3 = p.config.storage_min_m3 + 1e6 * (2.5 * (rnd() + 1.0) - 1.5);
            if case % 5 == 4 {
                p.storage0_m3 = p.config.storage_max_m3 - 1e6 * (2.0 * (rnd() + 1.0) - 0.5);
            }
            let g: Vec<f64> = (0..3).map(|_| 10.0 * rnd()).collect();
            let b = LevelBounds::of(&p).unwrap();
            let rho = 1e-5 * (1.0 + rnd().abs());
            let dp = min_linear(&p, &b, &g, rho);
            let lp = lp_min(&p, &b, &g, rho);
            match (dp, lp) {
                (Some(dp), Some(lp)) => {
                    let scale = g.iter().map(|x| x.abs()).sum::<f64>() * 400.0;
                    assert!(
                        (dp - lp).abs() <= 1e-6 * scale,
                        "case {case}: dynamic programme {dp}, LP {lp}"
                    );
                    let corner: f64 = g
                        .iter()
                        .map(|&x| {
                            x * if x > 0.0 {
                                p.config.release_min_m3s
                            } else {
                                400.0
                            }
                        })
                        .sum();
                    binding += usize::from(dp > corner + 1e-6 * scale);
                }
                (None, None) => infeasible += 1,
                other => panic!("case {case}: {other:?}"),
            }
        }
        // The cases exercise both the rows that bind and the hard rows without a plan.
        assert!(
            binding >= 10 && infeasible >= 3,
            "binding {binding}, infeasible {infeasible}"
        );
    }

    #[test]
    fn without_rows_the_linear_minimum_is_the_box_corner() {
        let mut p = problem(DryConstraint::SoftScenario, false);
        p.storage0_m3 = 2.0e8; // far from both thresholds: no row can bind
        let b = LevelBounds::of(&p).unwrap();
        let g = [0.3, -0.2, 0.0];
        let corner: f64 = g
            .iter()
            .map(|&x| {
                x * if x > 0.0 {
                    0.0
                } else {
                    p.config.release_max_m3s
                }
            })
            .sum();
        let dp = min_linear(&p, &b, &g, 1.0).unwrap();
        assert!((dp - corner).abs() < 1e-9, "{dp} vs {corner}");
    }

    #[test]
    fn a_flood_row_without_the_dry_mode_is_refused() {
        let p = problem(DryConstraint::None, true);
        let err = validate(&p).unwrap_err().to_string();
        assert!(err.contains("flood_constraint"), "{err}");
    }
}
