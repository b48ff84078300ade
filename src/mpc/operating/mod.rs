//! The operating problem: the lake's own objectives (flood, squared irrigation deficit, dry
//! depth, the water left at the end) as one step's plan over a multi-resolution horizon,
//! averaged over K inflow scenarios. Plain Rust, no FMI; the controller's `objective =
//! "operating"` builds it (`crate::controller`), the paper's eq. (MPC) is untouched.
//!
//! **The plan.** Steps n = 1..N of lengths τ_n (the paper's 24 hourly steps, then daily steps
//! to `horizon_days`), a release u_n held over each, within [u_min, u_max]. Scenario k's level
//! after step n follows the mass balance of a lake of constant surface A:
//!
//! h_kn = h_0 + Σ_{j ≤ n} τ_j (q_kj − u_j) / A.
//!
//! **The cost** is [`crate::objectives::OperatingObjective`]'s J (the perfect-foresight bound's,
//! the one the benchmark scores: per day of the window, with the same weights and surrogate
//! thresholds h_f′ = h_flo − m, h_D′ = h_D + m), read over the horizon and averaged over the
//! scenarios with probabilities p_k:
//!
//! C(u) = (1/T) Σ_n (τ_n/day) w_i (β_n (w_n + MEF − u_n)₊)²
//!      + Σ_k p_k [ (1/T) Σ_n (τ_n/day) (w_f (h_kn − h_f′)₊ + w_dry (h_D′ − h_kn)₊)
//!                  + w_T (h_T − h_kN)₊ − v_s (h_kN − h_T) ],
//!
//! T = Σ τ_n / day the horizon in days, β_n = 2 from May to August (the Polimi simulator's
//! `avgDeficitBeta`), the deficit (w − (u − MEF)₊)₊ = (w + MEF − u)₊ since u ≥ MEF is not
//! assumed but u < MEF only deepens it (the plan never gains by going below MEF: the box's
//! lower bound is the controller's). The last term is the value of the water left at the end:
//! a concave piecewise-linear value of the final level, worth w_T + v_s per m below h_T and v_s
//! per m above it (see the controller's `terminal_level`): the hinge of weight w_T and a
//! linear term. Convex: a convex quadratic of hinges of affine functions of u.
//!
//! **As solved**, in scaled units (flow F = 100 m³/s, levels in m, cost J / 10⁴, the bound's
//! units, `crate::bound::problem`): x = (u′, e, t) with u′ = u/F, e_n ≥ the step's scaled
//! deficit, t_r ≥ each hinge r (one per scenario, step and side, and one terminal per
//! scenario); every inequality is one row of G x ≤ h ([`OperatingRows`]). Two backends read
//! the same rows: [`ipm`], a primal–dual interior point whose Newton system reduces to an N×N
//! dense matrix (every hinge of step n moves with the same cumulative release, so the K
//! scenarios add up to one diagonal), and [`clarabel_reference`], the same rows on Clarabel,
//! the reference the tests hold it to.

pub mod clarabel_reference;
pub mod ipm;

use serde::{Deserialize, Serialize};

use crate::objectives::OperatingObjective;
use crate::time::SECONDS_PER_DAY;

/// The flow unit F [m³/s] of the scaled problem.
pub const FLOW_UNIT_M3S: f64 = 100.0;
/// The cost unit O = F² of the scaled problem.
pub const COST_UNIT: f64 = FLOW_UNIT_M3S * FLOW_UNIT_M3S;
/// The most steps a horizon may have: 48 hourly + 60 daily (the settings' caps).
pub const MAX_STEPS: usize = 108;

/// One step's operating problem (SI units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatingProblem {
    /// The measured level at the start \[m\].
    pub level0_m: f64,
    /// The step lengths τ_n \[s\].
    pub step_s: Vec<f64>,
    /// The demand w_n of each step [m³/s].
    pub demand_m3s: Vec<f64>,
    /// β_n of each step (2 from May to August, else 1).
    pub summer_factor: Vec<f64>,
    /// The release bounds [m³/s].
    pub release_min_m3s: f64,
    /// See `release_min_m3s`.
    pub release_max_m3s: f64,
    /// MEF [m³/s].
    pub environmental_flow_m3s: f64,
    /// The lake's surface A \[m²\].
    pub area_m2: f64,
    /// h_f′ \[m\].
    pub flood_threshold_m: f64,
    /// h_D′ \[m\].
    pub dry_threshold_m: f64,
    /// The weights and the terminal target h_T.
    pub objective: OperatingObjective,
    /// v_s ≥ 0, the value of the final level above h_T, per m (below it each m is worth
    /// w_T + v_s): the concave value of the water left, so that a plan keeps what it need not
    /// release rather than spilling it for nothing.
    #[serde(default)]
    pub surplus_value: f64,
    /// The K·N scenario inflows [m³/s], scenario k at `[k·N, (k+1)·N)`, each the step's mean.
    pub scenarios_m3s: Vec<f64>,
    /// p_k (normalised here); `None` for 1/K each.
    pub scenario_weights: Option<Vec<f64>>,
}

/// What is wrong with a problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("operating problem: {0}")]
pub struct OperatingError(pub String);

impl OperatingProblem {
    /// N.
    pub fn steps(&self) -> usize {
        self.step_s.len()
    }

    /// K.
    pub fn scenario_count(&self) -> usize {
        self.scenarios_m3s.len() / self.steps().max(1)
    }

    /// Every size consistent and capped, every number finite and in its range.
    pub fn validate(&self) -> Result<(), OperatingError> {
        let bad = |s: String| Err(OperatingError(s));
        let n = self.steps();
        if n == 0 || n > MAX_STEPS {
            return bad(format!("{n} steps: 1 to {MAX_STEPS} are supported"));
        }
        if self.demand_m3s.len() != n || self.summer_factor.len() != n {
            return bad(format!(
                "{} demands and {} summer factors for {n} steps",
                self.demand_m3s.len(),
                self.summer_factor.len()
            ));
        }
        if self.scenarios_m3s.is_empty() || self.scenarios_m3s.len() % n != 0 {
            return bad(format!(
                "{} scenario inflows are not K whole paths of {n} steps",
                self.scenarios_m3s.len()
            ));
        }
        let finite_in = |name: &str, v: f64, lo: f64, hi: f64| -> Result<(), OperatingError> {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(OperatingError(format!(
                    "{name} = {v} is not in [{lo}, {hi}]"
                )))
            }
        };
        let flow = crate::constants::FLOW_MAX_M3S;
        for &t in &self.step_s {
            finite_in("a step length", t, 1.0, 1e7)?;
        }
        for &w in &self.demand_m3s {
            finite_in("a demand", w, 0.0, flow)?;
        }
        for &b in &self.summer_factor {
            finite_in("a summer factor", b, 0.0, 10.0)?;
        }
        for &q in &self.scenarios_m3s {
            finite_in("a scenario inflow", q, -flow, flow)?;
        }
        finite_in("release_min", self.release_min_m3s, 0.0, flow)?;
        finite_in(
            "release_max",
            self.release_max_m3s,
            self.release_min_m3s,
            flow,
        )?;
        finite_in(
            "the environmental flow",
            self.environmental_flow_m3s,
            0.0,
            flow,
        )?;
        finite_in("the lake area", self.area_m2, 1.0, 1e12)?;
        let (lo, hi) = crate::constants::LEVEL_RANGE_M;
        finite_in("the start level", self.level0_m, lo, hi)?;
        finite_in("the flood threshold", self.flood_threshold_m, lo, hi)?;
        finite_in("the dry threshold", self.dry_threshold_m, lo, hi)?;
        finite_in(
            "the terminal level",
            self.objective.terminal_level_m,
            lo,
            hi,
        )?;
        self.objective.check().map_err(OperatingError)?;
        if let Some(w) = &self.scenario_weights {
            if w.len() != self.scenario_count() {
                return bad(format!(
                    "{} scenario weights for {} scenarios",
                    w.len(),
                    self.scenario_count()
                ));
            }
            if w.iter().any(|p| !(p.is_finite() && *p >= 0.0)) || w.iter().sum::<f64>() <= 0.0 {
                return bad("scenario weights must be finite, >= 0 and not all 0".into());
            }
        }
        Ok(())
    }

    /// p_k, summing to 1.
    pub fn probabilities(&self) -> Vec<f64> {
        let k = self.scenario_count();
        match &self.scenario_weights {
            Some(w) => {
                let total: f64 = w.iter().sum();
                w.iter().map(|p| p / total).collect()
            }
            None => vec![1.0 / k as f64; k],
        }
    }

    /// The horizon T in days.
    pub fn horizon_days(&self) -> f64 {
        self.step_s.iter().sum::<f64>() / SECONDS_PER_DAY
    }

    /// Scenario k's levels after each step under `release_m3s` \[m\].
    pub fn levels_m(&self, k: usize, release_m3s: &[f64]) -> Vec<f64> {
        let n = self.steps();
        let q = &self.scenarios_m3s[k * n..(k + 1) * n];
        let mut h = self.level0_m;
        (0..n)
            .map(|j| {
                h += self.step_s[j] * (q[j] - release_m3s[j]) / self.area_m2;
                h
            })
            .collect()
    }

    /// C(u) of the module documentation, evaluated directly from its definition in J's units.
    pub fn cost(&self, release_m3s: &[f64]) -> OperatingCostTerms {
        let o = &self.objective;
        let days = self.horizon_days();
        let frac = |j: usize| self.step_s[j] / SECONDS_PER_DAY / days;
        let mut terms = OperatingCostTerms::default();
        for (j, &u) in release_m3s.iter().enumerate() {
            let d = self.summer_factor[j]
                * (self.demand_m3s[j] + self.environmental_flow_m3s - u).max(0.0);
            terms.deficit += o.deficit_weight * frac(j) * d * d;
        }
        for (k, p) in self.probabilities().into_iter().enumerate() {
            if p == 0.0 {
                continue;
            }
            let levels = self.levels_m(k, release_m3s);
            for (j, &h) in levels.iter().enumerate() {
                terms.flood += p * o.flood_weight * frac(j) * (h - self.flood_threshold_m).max(0.0);
                terms.dry += p * o.dry_weight * frac(j) * (self.dry_threshold_m - h).max(0.0);
            }
            let last = levels[levels.len() - 1];
            terms.terminal += p * o.terminal_weight * (o.terminal_level_m - last).max(0.0)
                - p * self.surplus_value * (last - o.terminal_level_m);
        }
        terms.total = terms.deficit + terms.flood + terms.dry + terms.terminal;
        terms
    }
}

/// The terms of C(u) in J's units.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct OperatingCostTerms {
    /// The deficit term.
    pub deficit: f64,
    /// The expected flood term.
    pub flood: f64,
    /// The expected dry term.
    pub dry: f64,
    /// The expected terminal term (shortfall less the surplus's value).
    pub terminal: f64,
    /// Their sum.
    pub total: f64,
}

/// One hinge t_r ≥ a_r − σ_r (L u′)_{n_r}, t_r ≥ 0, of cost c_r t_r, where (L u′)_n =
/// Σ_{j ≤ n} g_j u′_j is the level the cumulative release has taken off by the end of step n.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hinge {
    /// The step n_r (0-based).
    pub step: usize,
    /// σ_r: +1 for a flood or the level above something, −1 for a dry depth or a shortfall.
    pub sign: f64,
    /// a_r \[m\].
    pub offset_m: f64,
    /// c_r (scaled cost per m).
    pub cost: f64,
}

/// The scaled problem as rows: min ½ Σ P_n e_n² + Σ c_r t_r over x = (u′, e, t) subject to,
/// in this order, u′ ≤ u′_max, −u′ ≤ −u′_min (N each), −u′ − e ≤ −b, −e ≤ 0 (N each),
/// −σ (L u′) − t ≤ −a, −t ≤ 0 (R each).
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingRows {
    /// g_n = τ_n F / A \[m per scaled flow\].
    pub g: Vec<f64>,
    /// u′ bounds.
    pub upper: Vec<f64>,
    /// See `upper`.
    pub lower: Vec<f64>,
    /// b_n = β_n (w_n + MEF)/F: the scaled deficit row e_n ≥ β_n (w_n + MEF − u_n)/F is
    /// e_n ≥ b_n − β_n u′_n.
    pub b: Vec<f64>,
    /// β_n.
    pub beta: Vec<f64>,
    /// P_n.
    pub p: Vec<f64>,
    /// The linear cost of u′ (the surplus's value).
    pub linear: Vec<f64>,
    /// The constant of the scaled cost (the surplus's value at u′ = 0).
    pub constant: f64,
    /// The hinges.
    pub hinges: Vec<Hinge>,
}

impl OperatingRows {
    /// The rows of `problem` (validated by the caller).
    pub fn of(problem: &OperatingProblem) -> Self {
        let n = problem.steps();
        let o = &problem.objective;
        let days = problem.horizon_days();
        let a = problem.area_m2;
        let g: Vec<f64> = problem
            .step_s
            .iter()
            .map(|t| t * FLOW_UNIT_M3S / a)
            .collect();
        let frac: Vec<f64> = problem
            .step_s
            .iter()
            .map(|t| t / SECONDS_PER_DAY / days)
            .collect();
        let beta = problem.summer_factor.clone();
        let b: Vec<f64> = (0..n)
            .map(|j| {
                beta[j] * (problem.demand_m3s[j] + problem.environmental_flow_m3s) / FLOW_UNIT_M3S
            })
            .collect();
        // ½ P e² = w_i frac (F e)² / O = w_i frac e²
        let p: Vec<f64> = frac.iter().map(|f| 2.0 * o.deficit_weight * f).collect();
        let mut hinges = Vec::new();
        let mut linear = vec![0.0; n];
        let mut constant = 0.0;
        let v_s = problem.surplus_value;
        // The level the least and the most release take off by the end of each step.
        let cumulative = |flow: f64| -> Vec<f64> {
            let mut acc = 0.0;
            g.iter()
                .map(|g| {
                    acc += g * flow / FLOW_UNIT_M3S;
                    acc
                })
                .collect()
        };
        let (least, most) = (
            cumulative(problem.release_min_m3s),
            cumulative(problem.release_max_m3s),
        );
        for (k, pk) in problem.probabilities().into_iter().enumerate() {
            if pk == 0.0 {
                continue;
            }
            let q = &problem.scenarios_m3s[k * n..(k + 1) * n];
            // ĥ_kn: the level with no release. A hinge that no release in the box can make
            // positive is left out (it is 0 at every feasible plan): a flood hinge whose level
            // stays below h_f′ at the least release, a dry or terminal one whose level stays
            // above its threshold at the most.
            let mut h_free = problem.level0_m;
            for j in 0..n {
                h_free += problem.step_s[j] * q[j] / a;
                if o.flood_weight > 0.0 && h_free - least[j] > problem.flood_threshold_m {
                    hinges.push(Hinge {
                        step: j,
                        sign: 1.0,
                        offset_m: h_free - problem.flood_threshold_m,
                        cost: pk * o.flood_weight * frac[j] / COST_UNIT,
                    });
                }
                if o.dry_weight > 0.0 && h_free - most[j] < problem.dry_threshold_m {
                    hinges.push(Hinge {
                        step: j,
                        sign: -1.0,
                        offset_m: problem.dry_threshold_m - h_free,
                        cost: pk * o.dry_weight * frac[j] / COST_UNIT,
                    });
                }
            }
            if o.terminal_weight > 0.0 && h_free - most[n - 1] < o.terminal_level_m {
                hinges.push(Hinge {
                    step: n - 1,
                    sign: -1.0,
                    offset_m: o.terminal_level_m - h_free,
                    cost: pk * o.terminal_weight / COST_UNIT,
                });
            }
            // −v_s (h_N − h_T) with h_N = ĥ_N − Σ g_j u′_j.
            if v_s > 0.0 {
                constant -= pk * v_s * (h_free - o.terminal_level_m) / COST_UNIT;
                for j in 0..n {
                    linear[j] += pk * v_s * g[j] / COST_UNIT;
                }
            }
        }
        OperatingRows {
            g,
            upper: vec![problem.release_max_m3s / FLOW_UNIT_M3S; n],
            lower: vec![problem.release_min_m3s / FLOW_UNIT_M3S; n],
            b,
            beta,
            p,
            linear,
            constant,
            hinges,
        }
    }

    /// N.
    pub fn steps(&self) -> usize {
        self.g.len()
    }
}

/// A solved operating problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatingSolution {
    /// The release plan [m³/s].
    pub release_m3s: Vec<f64>,
    /// The optimal cost in J's units, as the solver's objective.
    pub cost: f64,
    /// Whether the solver met its tolerances.
    pub converged: bool,
    /// Iterations.
    pub iterations: u32,
    /// The backend's name.
    pub backend: &'static str,
    /// The duality gap at the end, in J's units (an upper bound on the suboptimality of a
    /// feasible iterate).
    pub gap: f64,
}

#[cfg(test)]
mod tests;
