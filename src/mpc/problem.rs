//! The paper's scenario problem "MPC" (Section 3.2) in SI units, its validation and its
//! objective: the one problem type every backend, the controller and `lario solve` share.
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
//!
//! Weighted scenarios ([`ScenarioProblem::scenario_weights`], e.g. the members of an external
//! ensemble forecast): the mean (1/K) Σ_k becomes Σ_k p_k with p_k = w_k / Σ_j w_j, and the
//! level rows hold in every scenario of positive weight. Without weights the arithmetic is
//! the unweighted one, bit for bit.
//!
//! With [`ProblemConfig::dry_constraint`] on, the plan must also keep every scenario's storage
//! above s_min (and, with [`ProblemConfig::flood_constraint`], below s_max) at every hour, hard
//! or through an exact ℓ1 penalty: H linear rows per side on the cumulative release, see
//! [`crate::mpc::constraint`]. The cost J stays the paper's.
//!
//! A [`ScenarioProblem`] is the step-invariant [`ProblemConfig`], the measured storage, the
//! demand over the horizon and the [`InflowScenarios`], which hold all K·H inflows in one
//! contiguous buffer (scenario k at `[k·H, (k+1)·H)`): the layout the sampler produces and the
//! solvers read, so a step lays its scenarios out once. The JSON form (PROBLEM.json of
//! `lario solve`, `docs/solve-cli.md`) is flat, with the scenarios as nested arrays.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::{DryConstraint, MpcError};
use crate::constants;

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

/// A lake of constant surface: storage s = A·(h − h0) (lake-como-model.md §3.2; the Polimi
/// simulator's `src/lakecomo.cpp` l.26-36).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LakeGeometry {
    /// Surface A \[m²\].
    pub area_m2: f64,
    /// Level of zero storage h0 \[m\].
    pub h0_m: f64,
}

impl LakeGeometry {
    /// Lake Como: A = 145.9e6 m², h0 = −0.5 m (sources in [`crate::constants`]).
    pub const LAKE_COMO: LakeGeometry = LakeGeometry {
        area_m2: constants::LAKE_AREA_M2,
        h0_m: constants::LAKE_H0_M,
    };

    /// Storage \[m³\] at a level \[m\].
    pub fn storage_m3(&self, level_m: f64) -> f64 {
        self.area_m2 * (level_m - self.h0_m)
    }

    /// Level \[m\] at a storage \[m³\].
    pub fn level_m(&self, storage_m3: f64) -> f64 {
        storage_m3 / self.area_m2 + self.h0_m
    }
}

impl Default for LakeGeometry {
    fn default() -> Self {
        LakeGeometry::LAKE_COMO
    }
}

/// Everything in a step's problem that does not change from step to step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProblemConfig {
    /// Step length Δt \[s\] (3600 in the paper).
    pub dt_s: f64,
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
    /// Whether the storage must stay above s_min in every scenario at every hour, and how
    /// (`"none"`, the paper's formulation and the default; `"scenario"`; `"soft-scenario"`).
    #[serde(default)]
    pub dry_constraint: DryConstraint,
    /// Whether the storage must also stay below s_max, in the mode of `dry_constraint`
    /// (which must then be on). Default false.
    #[serde(default)]
    pub flood_constraint: bool,
}

impl Default for ProblemConfig {
    /// The paper's Lake Como case: Δt = 3600 s, u ∈ [0, 491.61] m³/s, s_min and s_max at
    /// the dry (−0.2 m) and flood (1.24 m) levels, c = 1e-4, λ = 1, norm cost (sources in
    /// [`crate::constants`]).
    fn default() -> Self {
        let lake = LakeGeometry::LAKE_COMO;
        ProblemConfig {
            dt_s: constants::CONTROL_STEP_S,
            release_min_m3s: constants::RELEASE_MIN_M3S,
            release_max_m3s: constants::RELEASE_MAX_M3S,
            storage_min_m3: lake.storage_m3(constants::DRY_LEVEL_M),
            storage_max_m3: lake.storage_m3(constants::FLOOD_LEVEL_M),
            c: constants::STORAGE_WEIGHT_C,
            lambda: constants::DEMAND_WEIGHT_LAMBDA,
            cost: CostForm::Norm,
            dry_constraint: DryConstraint::None,
            flood_constraint: false,
        }
    }
}

/// The most scenarios K a problem may have. The backends' work space grows with K (the
/// structured solver's cones, Clarabel's matrix); past this cap a problem is refused before
/// any of it is allocated. It is the ScenarioMPC FMU's declared maximum of `scenario_count`,
/// ten times the paper's largest K (9500).
pub const MAX_SCENARIO_COUNT: usize = 100_000;

/// The most horizon steps H a problem may have.
pub const MAX_HORIZON: usize = 8_760;

/// The most scenario values K·H a problem may have: K = [`MAX_SCENARIO_COUNT`] at H = 48
/// (38 MB of f64 for the scenarios, a few times that for a backend).
pub const MAX_SCENARIO_VALUES: usize = MAX_SCENARIO_COUNT * 48;

/// Checks K and H against [`MAX_SCENARIO_COUNT`], [`MAX_HORIZON`] and [`MAX_SCENARIO_VALUES`]
/// before anything of that size is allocated; `field` names the input in the error.
pub fn check_scenario_size(field: &str, count: usize, horizon: usize) -> Result<(), MpcError> {
    if count > MAX_SCENARIO_COUNT {
        return Err(MpcError::invalid(
            field,
            format!("K = {count} scenarios"),
            format!("at most {MAX_SCENARIO_COUNT} scenarios are supported"),
        ));
    }
    if horizon > MAX_HORIZON {
        return Err(MpcError::invalid(
            field,
            format!("H = {horizon} steps"),
            format!("at most {MAX_HORIZON} horizon steps are supported"),
        ));
    }
    if count.saturating_mul(horizon) > MAX_SCENARIO_VALUES {
        return Err(MpcError::invalid(
            field,
            format!("K = {count} scenarios of H = {horizon} steps"),
            format!("at most {MAX_SCENARIO_VALUES} scenario values K·H are supported"),
        ));
    }
    Ok(())
}

/// K inflow scenarios of H values each \[m³/s\], in one contiguous buffer: scenario k is
/// `as_slice()[k·H..(k+1)·H]`. K = 1 is the deterministic problem.
///
/// In JSON it is an array of K arrays of H numbers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct InflowScenarios {
    horizon: usize,
    values_m3s: Vec<f64>,
}

impl InflowScenarios {
    /// Scenarios of `horizon` values each from a buffer of K·H values, scenario after scenario.
    /// Errors if `horizon` is 0 or the buffer is not a whole number of scenarios.
    pub fn new(horizon: usize, values_m3s: Vec<f64>) -> Result<Self, MpcError> {
        if horizon == 0 {
            return Err(MpcError::invalid(
                "scenarios_m3s",
                "horizon 0",
                "a scenario needs at least one value",
            ));
        }
        if !values_m3s.len().is_multiple_of(horizon) {
            return Err(MpcError::invalid(
                "scenarios_m3s",
                format!("{} values", values_m3s.len()),
                format!("not a whole number of scenarios of H = {horizon} values"),
            ));
        }
        check_scenario_size("scenarios_m3s", values_m3s.len() / horizon, horizon)?;
        Ok(InflowScenarios {
            horizon,
            values_m3s,
        })
    }

    /// One scenario (the deterministic and oracle strategies).
    pub fn single(path_m3s: Vec<f64>) -> Result<Self, MpcError> {
        InflowScenarios::new(path_m3s.len(), path_m3s)
    }

    /// Scenarios from rows, which must all have the length of the first; the error names the
    /// first row that does not. No rows give K = 0 (refused by [`ScenarioProblem::validate`]).
    pub fn from_rows<R: AsRef<[f64]>>(rows: &[R]) -> Result<Self, MpcError> {
        let Some(first) = rows.first() else {
            return Ok(InflowScenarios::default());
        };
        let horizon = first.as_ref().len();
        check_scenario_size("scenarios_m3s", rows.len(), horizon)?;
        let mut values_m3s = Vec::with_capacity(horizon * rows.len());
        for (k, row) in rows.iter().enumerate() {
            let row = row.as_ref();
            if row.len() != horizon || horizon == 0 {
                return Err(MpcError::invalid(
                    format!("scenarios_m3s[{k}]"),
                    format!("{} values", row.len()),
                    format!(
                        "every scenario needs the same number of values H ≥ 1 (the first has {horizon})"
                    ),
                ));
            }
            values_m3s.extend_from_slice(row);
        }
        Ok(InflowScenarios {
            horizon,
            values_m3s,
        })
    }

    /// The horizon H of every scenario (0 when there is none).
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The number of scenarios K.
    pub fn count(&self) -> usize {
        self.values_m3s.len().checked_div(self.horizon).unwrap_or(0)
    }

    /// Scenario k (panics if k ≥ K, like slice indexing).
    pub fn row(&self, k: usize) -> &[f64] {
        &self.values_m3s[k * self.horizon..(k + 1) * self.horizon]
    }

    /// Scenario k, writable.
    pub fn row_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.values_m3s[k * self.horizon..(k + 1) * self.horizon]
    }

    /// The scenarios in order.
    pub fn rows(&self) -> std::slice::ChunksExact<'_, f64> {
        self.values_m3s.chunks_exact(self.horizon.max(1))
    }

    /// All K·H values, scenario after scenario.
    pub fn as_slice(&self) -> &[f64] {
        &self.values_m3s
    }

    /// All K·H values, writable (the shape cannot change through it).
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.values_m3s
    }

    /// Gives the buffer back (e.g. to reuse its allocation).
    pub fn into_values(self) -> Vec<f64> {
        self.values_m3s
    }
}

impl Serialize for InflowScenarios {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.rows())
    }
}

impl<'de> Deserialize<'de> for InflowScenarios {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let rows = Vec::<Vec<f64>>::deserialize(deserializer)?;
        InflowScenarios::from_rows(&rows).map_err(serde::de::Error::custom)
    }
}

/// One step of the scenario MPC, in SI units. This is also the PROBLEM.json format of
/// `lario solve` (see `docs/solve-cli.md`): the fields of [`ProblemConfig`] sit beside the
/// others, at the top level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioProblem {
    /// Measured storage s_0 at the start of the horizon \[m³\].
    pub storage0_m3: f64,
    /// The step-invariant part: Δt, bounds, thresholds, weights, cost form.
    #[serde(flatten)]
    pub config: ProblemConfig,
    /// K inflow scenarios q^k_t of H values \[m³/s\].
    pub scenarios_m3s: InflowScenarios,
    /// Demand w over the horizon, H values \[m³/s\].
    pub demand_m3s: Vec<f64>,
    /// The weight w_k ≥ 0 of each scenario (K values, not all zero; normalised to
    /// p_k = w_k / Σ w), or `None` for K equally likely scenarios (p_k = 1/K, the paper's
    /// average; that case runs the unweighted arithmetic bit for bit). A zero-weight scenario
    /// neither costs nor constrains anything. With unequal weights the ε–β guarantee does not
    /// apply (it needs equally likely i.i.d. scenarios); see `docs/ensemble.md`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario_weights: Option<Vec<f64>>,
}

impl ScenarioProblem {
    /// The horizon H (the length of `demand_m3s`).
    pub fn horizon(&self) -> usize {
        self.demand_m3s.len()
    }

    /// The number of scenarios K.
    pub fn scenario_count(&self) -> usize {
        self.scenarios_m3s.count()
    }

    /// The normalised weights p_k = w_k / Σ w (K values summing to 1), or `None` when the
    /// scenarios are equally likely. The weights must be valid
    /// ([`ScenarioProblem::validate`]).
    pub fn scenario_probabilities(&self) -> Option<Vec<f64>> {
        let weights = self.scenario_weights.as_ref()?;
        let total: f64 = weights.iter().sum();
        Some(weights.iter().map(|w| w / total).collect())
    }

    /// Whether scenario k counts: its weight is positive, or there are no weights.
    pub fn scenario_counts(&self, k: usize) -> bool {
        self.scenario_weights.as_ref().is_none_or(|w| w[k] > 0.0)
    }

    /// The problem without its zero-weight scenarios (which cost and constrain nothing), or
    /// `None` when it has none to drop: what the backends solve. The weights of the rest are
    /// kept as they are (they are normalised where they are used).
    pub fn without_zero_weights(&self) -> Option<ScenarioProblem> {
        let weights = self.scenario_weights.as_ref()?;
        if weights.iter().all(|&w| w > 0.0) {
            return None;
        }
        let rows: Vec<&[f64]> = self
            .scenarios_m3s
            .rows()
            .zip(weights)
            .filter(|(_, &w)| w > 0.0)
            .map(|(row, _)| row)
            .collect();
        Some(ScenarioProblem {
            storage0_m3: self.storage0_m3,
            config: self.config,
            scenarios_m3s: InflowScenarios::from_rows(&rows).ok()?,
            demand_m3s: self.demand_m3s.clone(),
            scenario_weights: Some(weights.iter().copied().filter(|&w| w > 0.0).collect()),
        })
    }

    /// Checks the scenario weights, if any: K values, each finite and ≥ 0, not all zero.
    pub fn check_weights(&self) -> Result<(), MpcError> {
        let Some(weights) = &self.scenario_weights else {
            return Ok(());
        };
        if weights.len() != self.scenario_count() {
            return Err(MpcError::invalid(
                "scenario_weights",
                format!("{} values", weights.len()),
                format!(
                    "one weight per scenario is needed (K = {})",
                    self.scenario_count()
                ),
            ));
        }
        for (k, &w) in weights.iter().enumerate() {
            if !(w.is_finite() && w >= 0.0) {
                return Err(MpcError::invalid(
                    format!("scenario_weights[{k}]"),
                    w,
                    "must be a finite number ≥ 0",
                ));
            }
        }
        let total: f64 = weights.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return Err(MpcError::invalid(
                "scenario_weights",
                format!("sum {total}"),
                "the weights must not all be zero (and their sum must be finite)",
            ));
        }
        Ok(())
    }

    /// The shape checks a backend needs before it indexes anything (O(1)): H ≥ 1, K ≥ 1, and
    /// the scenarios have H values each. [`ScenarioProblem::validate`] includes them.
    pub fn check_shape(&self) -> Result<(), MpcError> {
        let h = self.horizon();
        if h == 0 {
            return Err(MpcError::invalid(
                "demand_m3s",
                "[]",
                "the horizon H (its length) must be at least 1",
            ));
        }
        if self.scenario_count() == 0 {
            return Err(MpcError::invalid(
                "scenarios_m3s",
                "[]",
                "at least one scenario (K ≥ 1) is needed",
            ));
        }
        if self.scenarios_m3s.horizon() != h {
            return Err(MpcError::invalid(
                "scenarios_m3s[0]",
                format!("{} values", self.scenarios_m3s.horizon()),
                format!("every scenario needs H = {h} values (the length of demand_m3s)"),
            ));
        }
        check_scenario_size("scenarios_m3s", self.scenario_count(), h)?;
        self.check_weights()
    }

    /// Checks every field; the error names the first bad one. Checked: H ≥ 1, K ≥ 1, every
    /// scenario has H values, every number is finite, Δt > 0, u_min ≤ u_max,
    /// s_min ≤ s_max, c ≥ 0, λ ≥ 0, and `flood_constraint` only with `dry_constraint` on.
    /// [`crate::mpc::ReleasePlanner::plan`] calls it once per step; the backends rely on it.
    pub fn validate(&self) -> Result<(), MpcError> {
        fn finite(field: &str, value: f64) -> Result<(), MpcError> {
            if value.is_finite() {
                Ok(())
            } else {
                Err(MpcError::invalid(field, value, "must be a finite number"))
            }
        }
        self.check_shape()?;
        let config = &self.config;
        finite("storage0_m3", self.storage0_m3)?;
        finite("dt_s", config.dt_s)?;
        if config.dt_s <= 0.0 {
            return Err(MpcError::invalid("dt_s", config.dt_s, "must be positive"));
        }
        // The element's name is formatted only for the error (validation runs every solve).
        if let Some(t) = self.demand_m3s.iter().position(|w| !w.is_finite()) {
            finite(&format!("demand_m3s[{t}]"), self.demand_m3s[t])?;
        }
        if let Some(i) = self
            .scenarios_m3s
            .as_slice()
            .iter()
            .position(|q| !q.is_finite())
        {
            let h = self.horizon();
            finite(
                &format!("scenarios_m3s[{}][{}]", i / h, i % h),
                self.scenarios_m3s.as_slice()[i],
            )?;
        }
        finite("release_min_m3s", config.release_min_m3s)?;
        finite("release_max_m3s", config.release_max_m3s)?;
        if config.release_min_m3s > config.release_max_m3s {
            return Err(MpcError::invalid(
                "release_min_m3s",
                config.release_min_m3s,
                format!("exceeds release_max_m3s = {}", config.release_max_m3s),
            ));
        }
        finite("storage_min_m3", config.storage_min_m3)?;
        finite("storage_max_m3", config.storage_max_m3)?;
        if config.storage_min_m3 > config.storage_max_m3 {
            return Err(MpcError::invalid(
                "storage_min_m3",
                config.storage_min_m3,
                format!("exceeds storage_max_m3 = {}", config.storage_max_m3),
            ));
        }
        finite("c", config.c)?;
        if config.c < 0.0 {
            return Err(MpcError::invalid("c", config.c, "must be non-negative"));
        }
        finite("lambda", config.lambda)?;
        if config.lambda < 0.0 {
            return Err(MpcError::invalid(
                "lambda",
                config.lambda,
                "must be non-negative",
            ));
        }
        super::constraint::validate(self)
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
    pub fn storage_trajectory_m3<'a>(
        &'a self,
        k: usize,
        release_plan_m3s: &'a [f64],
    ) -> impl Iterator<Item = f64> + 'a {
        let dt_s = self.config.dt_s;
        let mut storage_m3 = self.storage0_m3;
        self.scenarios_m3s
            .row(k)
            .iter()
            .zip(release_plan_m3s)
            .map(move |(q, u)| {
                storage_m3 += dt_s * (q - u);
                storage_m3
            })
    }

    /// The lowest storage over the horizon and the scenarios (of positive weight) under the
    /// plan \[m³\].
    pub fn lowest_storage_m3(&self, release_plan_m3s: &[f64]) -> f64 {
        (0..self.scenario_count())
            .filter(|&k| self.scenario_counts(k))
            .flat_map(|k| self.storage_trajectory_m3(k, release_plan_m3s))
            .fold(f64::INFINITY, f64::min)
    }

    /// `release_plan_m3s` with every value clamped to [u_min, u_max].
    pub fn clamp_plan(&self, release_plan_m3s: &[f64]) -> Vec<f64> {
        release_plan_m3s
            .iter()
            .map(|u| u.clamp(self.config.release_min_m3s, self.config.release_max_m3s))
            .collect()
    }

    /// max(|u_min|, |u_max|, ‖w‖∞, 1 m³/s): the flow scale of the problem \[m³/s\].
    pub fn flow_scale_m3s(&self) -> f64 {
        self.demand_m3s.iter().fold(
            self.config
                .release_min_m3s
                .abs()
                .max(self.config.release_max_m3s.abs())
                .max(1.0),
            |m, w| m.max(w.abs()),
        )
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

/// [`objective`] without the checks (the caller has validated both). The one implementation
/// of J: the backends, the planner and the certificate all use it.
pub(crate) fn objective_unchecked(problem: &ScenarioProblem, u: &[f64]) -> f64 {
    let config = &problem.config;
    let demand_sq: f64 = u
        .iter()
        .zip(&problem.demand_m3s)
        .map(|(u, w)| (u - w) * (u - w))
        .sum();
    // Cumulative release is shared by all scenarios; scenario k only adds its own inflow.
    let mut cumulative_release_m3 = Vec::with_capacity(u.len());
    let mut acc = 0.0;
    for &u_t in u {
        acc += config.dt_s * u_t;
        cumulative_release_m3.push(acc);
    }
    let probabilities = problem.scenario_probabilities();
    let mut storage_sum = 0.0;
    for (k, row) in problem.scenarios_m3s.rows().enumerate() {
        let (mut to_max_sq, mut to_min_sq) = (0.0, 0.0);
        let mut inflow_m3 = 0.0;
        for (q, released) in row.iter().zip(&cumulative_release_m3) {
            inflow_m3 += config.dt_s * q;
            let s = problem.storage0_m3 + inflow_m3 - released;
            to_max_sq += (config.storage_max_m3 - s) * (config.storage_max_m3 - s);
            to_min_sq += (s - config.storage_min_m3) * (s - config.storage_min_m3);
        }
        let term = match config.cost {
            CostForm::Norm => to_max_sq.sqrt() + to_min_sq.sqrt(),
            CostForm::Quadratic => to_max_sq + to_min_sq,
        };
        match &probabilities {
            // A zero weight adds nothing (not 0·term, which a huge term could spoil).
            Some(p) if p[k] > 0.0 => storage_sum += p[k] * term,
            Some(_) => {}
            None => storage_sum += term,
        }
    }
    // Without weights the sum is divided by K; with them it is already the weighted mean.
    let k = if probabilities.is_some() {
        1.0
    } else {
        problem.scenario_count() as f64
    };
    let demand_term = match config.cost {
        CostForm::Norm => demand_sq.sqrt(),
        CostForm::Quadratic => demand_sq,
    };
    config.c * storage_sum / k + config.lambda * demand_term
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problem() -> ScenarioProblem {
        ScenarioProblem {
            storage0_m3: 1e8,
            config: ProblemConfig::default(),
            scenarios_m3s: InflowScenarios::from_rows(&[vec![100.0, 120.0], vec![80.0, 90.0]])
                .unwrap(),
            demand_m3s: vec![150.0, 150.0],
            scenario_weights: None,
        }
    }

    #[test]
    fn json_keeps_the_flat_format_with_nested_scenarios() {
        let p = problem();
        let json = serde_json::to_value(&p).unwrap();
        assert_eq!(json["scenarios_m3s"][1][0], 80.0);
        assert_eq!(json["dt_s"], 3600.0);
        assert_eq!(json["cost"], "norm");
        assert!(json.get("config").is_none());
        let back: ScenarioProblem = serde_json::from_value(json).unwrap();
        assert_eq!(back, p);
    }

    #[test]
    fn ragged_scenarios_are_refused_with_the_row_named() {
        let mut json = serde_json::to_value(problem()).unwrap();
        json["scenarios_m3s"][1] = serde_json::json!([1.0]);
        let err = serde_json::from_value::<ScenarioProblem>(json)
            .unwrap_err()
            .to_string();
        assert!(err.contains("scenarios_m3s[1]"), "{err}");
    }

    #[test]
    fn the_flat_buffer_is_scenario_after_scenario() {
        let p = problem();
        assert_eq!(p.scenarios_m3s.as_slice(), &[100.0, 120.0, 80.0, 90.0]);
        assert_eq!(p.scenarios_m3s.row(1), &[80.0, 90.0]);
        assert_eq!(p.scenario_count(), 2);
        let storages: Vec<f64> = p.storage_trajectory_m3(1, &[80.0, 100.0]).collect();
        assert_eq!(storages, vec![1e8, 1e8 - 3600.0 * 10.0]);
        assert_eq!(p.lowest_storage_m3(&[80.0, 100.0]), 1e8 - 3600.0 * 10.0);
        let mut bad = p.clone();
        bad.demand_m3s.push(1.0);
        assert!(bad.check_shape().is_err());
        assert!(InflowScenarios::new(3, vec![0.0; 4]).is_err());
    }
}
