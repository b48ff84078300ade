//! The paper's scenario problem "MPC" (Section 3.2) in SI units, its validation and its
//! objective.
//!
//! For a release plan u ∈ R^H and K inflow scenarios q^k ∈ R^H, the storage of scenario k
//! after step t (t = 1..H) is
//!
//! s^k_t = s_0 + Δt · Σ_{j ≤ t} (q^k_j − u_j),
//!
//! so s^k = (s^k_1, …, s^k_H) holds the storages *after* each of the H steps, as in the paper.
//! The objective is, for [`CostForm::Norm`] (the paper's eq. (MPC)),
//!
//! J(u) = (1/K) Σ_k c (‖s_max − s^k‖₂ + ‖s^k − s_min‖₂) + λ ‖u − w‖₂,
//!
//! and for [`CostForm::Quadratic`] (the squared form of the paper's eqs. (1)/(3), with the same
//! weights applied to the squared norms)
//!
//! J(u) = (1/K) Σ_k c (‖s_max − s^k‖₂² + ‖s^k − s_min‖₂²) + λ ‖u − w‖₂²,
//!
//! minimised over u_min ≤ u_t ≤ u_max.

use serde::{Deserialize, Serialize};

use super::MpcError;

/// The form of the cost terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum CostForm {
    /// Euclidean norms, the paper's eq. (MPC) (an SOCP). The default.
    #[default]
    Norm,
    /// Squared norms, the paper's eqs. (1)/(3) (a QP).
    Quadratic,
}

impl CostForm {
    /// `"norm"` or `"quadratic"`, as in PROBLEM.json.
    pub fn as_str(self) -> &'static str {
        match self {
            CostForm::Norm => "norm",
            CostForm::Quadratic => "quadratic",
        }
    }
}

/// One step of the scenario MPC, in SI units. This is also the PROBLEM.json format of
/// `lario solve` (see `docs/solve-cli.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioProblem {
    /// Measured storage s_0 at the start of the horizon \[m³\].
    pub storage0_m3: f64,
    /// Step length Δt \[s\] (3600 in the paper).
    pub dt_s: f64,
    /// K inflow scenarios, each H values q^k_t \[m³/s\]. K = 1 is the deterministic problem.
    pub scenarios_m3s: Vec<Vec<f64>>,
    /// Demand w over the horizon, H values \[m³/s\].
    pub demand_m3s: Vec<f64>,
    /// Lower release bound u_min \[m³/s\].
    pub release_min_m3s: f64,
    /// Upper release bound u_max \[m³/s\].
    pub release_max_m3s: f64,
    /// Storage at the dry threshold, s_min \[m³\].
    pub storage_min_m3: f64,
    /// Storage at the flood threshold, s_max \[m³\].
    pub storage_max_m3: f64,
    /// Weight c of the storage terms (1e-4 in the paper).
    pub c: f64,
    /// Weight λ of the demand term (1 in the paper).
    pub lambda: f64,
    /// Norm (paper) or quadratic cost.
    #[serde(default)]
    pub cost: CostForm,
}

impl ScenarioProblem {
    /// The horizon H (the length of `demand_m3s`).
    pub fn horizon(&self) -> usize {
        self.demand_m3s.len()
    }

    /// The number of scenarios K.
    pub fn scenario_count(&self) -> usize {
        self.scenarios_m3s.len()
    }

    /// Checks every field; the error names the first bad one. Checked: H ≥ 1, K ≥ 1, every
    /// scenario has H values, every number is finite, Δt > 0, u_min ≤ u_max,
    /// s_min ≤ s_max, c ≥ 0, λ ≥ 0.
    pub fn validate(&self) -> Result<(), MpcError> {
        fn finite(field: &str, value: f64) -> Result<(), MpcError> {
            if value.is_finite() {
                Ok(())
            } else {
                Err(MpcError::invalid(field, value, "must be a finite number"))
            }
        }
        let h = self.horizon();
        if h == 0 {
            return Err(MpcError::invalid(
                "demand_m3s",
                "[]",
                "the horizon H (its length) must be at least 1",
            ));
        }
        if self.scenarios_m3s.is_empty() {
            return Err(MpcError::invalid(
                "scenarios_m3s",
                "[]",
                "at least one scenario (K ≥ 1) is needed",
            ));
        }
        finite("storage0_m3", self.storage0_m3)?;
        finite("dt_s", self.dt_s)?;
        if self.dt_s <= 0.0 {
            return Err(MpcError::invalid("dt_s", self.dt_s, "must be positive"));
        }
        // The element's name is formatted only for the error (validation runs every solve).
        if let Some(t) = self.demand_m3s.iter().position(|w| !w.is_finite()) {
            finite(&format!("demand_m3s[{t}]"), self.demand_m3s[t])?;
        }
        for (k, row) in self.scenarios_m3s.iter().enumerate() {
            if row.len() != h {
                return Err(MpcError::invalid(
                    format!("scenarios_m3s[{k}]"),
                    format!("{} values", row.len()),
                    format!("every scenario needs H = {h} values (the length of demand_m3s)"),
                ));
            }
            if let Some(t) = row.iter().position(|q| !q.is_finite()) {
                finite(&format!("scenarios_m3s[{k}][{t}]"), row[t])?;
            }
        }
        finite("release_min_m3s", self.release_min_m3s)?;
        finite("release_max_m3s", self.release_max_m3s)?;
        if self.release_min_m3s > self.release_max_m3s {
            return Err(MpcError::invalid(
                "release_min_m3s",
                self.release_min_m3s,
                format!("exceeds release_max_m3s = {}", self.release_max_m3s),
            ));
        }
        finite("storage_min_m3", self.storage_min_m3)?;
        finite("storage_max_m3", self.storage_max_m3)?;
        if self.storage_min_m3 > self.storage_max_m3 {
            return Err(MpcError::invalid(
                "storage_min_m3",
                self.storage_min_m3,
                format!("exceeds storage_max_m3 = {}", self.storage_max_m3),
            ));
        }
        finite("c", self.c)?;
        if self.c < 0.0 {
            return Err(MpcError::invalid("c", self.c, "must be non-negative"));
        }
        finite("lambda", self.lambda)?;
        if self.lambda < 0.0 {
            return Err(MpcError::invalid(
                "lambda",
                self.lambda,
                "must be non-negative",
            ));
        }
        Ok(())
    }

    /// Checks that `plan` has H finite values.
    pub fn check_plan(&self, release_plan_m3s: &[f64]) -> Result<(), MpcError> {
        if release_plan_m3s.len() != self.horizon() {
            return Err(MpcError::invalid(
                "release_plan_m3s",
                format!("{} values", release_plan_m3s.len()),
                format!("a plan needs H = {} values", self.horizon()),
            ));
        }
        for (t, &u) in release_plan_m3s.iter().enumerate() {
            if !u.is_finite() {
                return Err(MpcError::invalid(
                    format!("release_plan_m3s[{t}]"),
                    u,
                    "must be a finite number",
                ));
            }
        }
        Ok(())
    }

    /// The storage trajectory s^k = (s^k_1, …, s^k_H) \[m³\] of scenario `k` under the plan.
    /// Lengths are not checked here; use [`ScenarioProblem::check_plan`] first.
    pub fn storage_trajectory_m3(&self, k: usize, release_plan_m3s: &[f64]) -> Vec<f64> {
        let mut storage_m3 = self.storage0_m3;
        self.scenarios_m3s[k]
            .iter()
            .zip(release_plan_m3s)
            .map(|(q, u)| {
                storage_m3 += self.dt_s * (q - u);
                storage_m3
            })
            .collect()
    }

    /// `release_plan_m3s` with every value clamped to [u_min, u_max].
    pub fn clamp_plan(&self, release_plan_m3s: &[f64]) -> Vec<f64> {
        release_plan_m3s
            .iter()
            .map(|u| u.clamp(self.release_min_m3s, self.release_max_m3s))
            .collect()
    }
}

/// The objective J(u) of the problem (see the module documentation), recomputed in SI units
/// from the plan, independent of any solver. Errors if the problem is invalid or the plan does
/// not have H finite values. The plan is *not* required to respect the release bounds.
pub fn objective(problem: &ScenarioProblem, release_plan_m3s: &[f64]) -> Result<f64, MpcError> {
    problem.validate()?;
    problem.check_plan(release_plan_m3s)?;
    Ok(objective_unchecked(problem, release_plan_m3s))
}

/// [`objective`] without the checks (the caller has validated both).
pub(crate) fn objective_unchecked(problem: &ScenarioProblem, u: &[f64]) -> f64 {
    let demand_sq: f64 = u
        .iter()
        .zip(&problem.demand_m3s)
        .map(|(u, w)| (u - w) * (u - w))
        .sum();
    // Cumulative release is shared by all scenarios; scenario k only adds its own inflow.
    let mut cumulative_release_m3 = Vec::with_capacity(u.len());
    let mut acc = 0.0;
    for &u_t in u {
        acc += problem.dt_s * u_t;
        cumulative_release_m3.push(acc);
    }
    let mut storage_sum = 0.0;
    for row in &problem.scenarios_m3s {
        let (mut to_max_sq, mut to_min_sq) = (0.0, 0.0);
        let mut inflow_m3 = 0.0;
        for (q, released) in row.iter().zip(&cumulative_release_m3) {
            inflow_m3 += problem.dt_s * q;
            let s = problem.storage0_m3 + inflow_m3 - released;
            to_max_sq += (problem.storage_max_m3 - s) * (problem.storage_max_m3 - s);
            to_min_sq += (s - problem.storage_min_m3) * (s - problem.storage_min_m3);
        }
        storage_sum += match problem.cost {
            CostForm::Norm => to_max_sq.sqrt() + to_min_sq.sqrt(),
            CostForm::Quadratic => to_max_sq + to_min_sq,
        };
    }
    let k = problem.scenarios_m3s.len() as f64;
    let demand_term = match problem.cost {
        CostForm::Norm => demand_sq.sqrt(),
        CostForm::Quadratic => demand_sq,
    };
    problem.c * storage_sum / k + problem.lambda * demand_term
}
