//! An optimality certificate independent of any solver, and the judgement of a backend's raw
//! iterate ([`certify`]).
//!
//! J is convex, so for any subgradient g ∈ ∂J(u) and any u* in the box,
//! J(u*) ≥ J(u) + gᵀ(u* − u), hence
//!
//! J(u) − min J ≤ max_{y ∈ box} gᵀ(u − y) = Σ_t max(g_t (u_t − u_min), g_t (u_t − u_max)),
//!
//! the Frank–Wolfe gap. [`check_optimality`] computes g in SI units from the problem data
//! alone and returns this *rigorous upper bound on the suboptimality* of the plan, relative to
//! max(|J(u)|, J₀) (see [`check_optimality`]). Unlike a KKT residual it needs no guess of
//! which bounds are active, so an interior-point answer a little inside a bound is judged
//! fairly.
//!
//! For the norm cost, J is not differentiable where u = w (the optimum when the storage is
//! comfortable): any λ·d with ‖d‖ ≤ 1 is a subgradient of λ‖u − w‖ at w, and an
//! ε-subgradient at u with ε = 2λ‖u − w‖. The check therefore also tries g = ∇storage + λd
//! for a d chosen to cancel the storage gradient, adds ε, and keeps the smaller bound. Both
//! bounds are valid; the choice of d only affects how tight the result is.
//!
//! # With the level rows ([`crate::mpc::DryConstraint`])
//!
//! The feasible set P is then the box cut by the rows on the cumulative release, and the bound
//! becomes max_{y ∈ P} gᵀ(u − y), the linear minimisation solved exactly by
//! [`crate::mpc::constraint::min_linear`]; a hard plan must itself satisfy the rows (to
//! [`BOUND_SLACK_REL`] of one step of the flow scale). For the soft rows the objective is
//! J_ρ(u) = J(u) + ρ·E(u), E the total excess over the rows, and with g ∈ ∂J(u)
//!
//! J_ρ(u) − min J_ρ ≤ gᵀu + ρE(u) − min_{y ∈ box} (gᵀy + ρE(y)),
//!
//! since J(y) ≥ J(u) + gᵀ(y − u): only J is linearised, the penalty is kept exact, so the bound
//! is 0 at the soft optimum. A certificate that ignored the rows would certify plans that are
//! not optimal for the constrained problem (or not feasible for it).

use super::constraint::{min_linear, soft_penalty_per_m3, LevelBounds};
use super::{objective_unchecked, CostForm, MpcError, ScenarioProblem, SolverSettings};

/// Relative distance of a plan beyond the release bounds that still counts as on them,
/// relative to the flow scale max(|u_min|, |u_max|, ‖w‖∞, 1 m³/s); larger violations make a
/// plan Degraded. Interior-point answers at tolerance 1e-8 sit within about 1e-5 of it.
pub const BOUND_SLACK_REL: f64 = 1e-5;

/// The certified relative suboptimality (J(u) − min J)/max(|J(u)|, J₀) ≤ returned value of
/// `release_plan_m3s` for `problem` (see the module documentation); 0 only at an exact
/// optimum. A backend's plan is reported Optimal when this is at most
/// [`SolverSettings::check_tolerance`]. Errors if the problem is invalid or the plan is not H
/// finite values within the release bounds (to the relative slack [`BOUND_SLACK_REL`]), or,
/// with hard level rows, if the plan takes a scenario beyond a threshold (by more than
/// [`level_slack_m3`]). With soft rows, J is J_ρ = J + ρ·(total excess).
pub fn check_optimality(
    problem: &ScenarioProblem,
    release_plan_m3s: &[f64],
) -> Result<f64, MpcError> {
    problem.validate()?;
    problem.check_plan(release_plan_m3s)?;
    let slack = flow_scale(problem) * BOUND_SLACK_REL;
    for (t, &u) in release_plan_m3s.iter().enumerate() {
        if u < problem.config.release_min_m3s - slack || u > problem.config.release_max_m3s + slack
        {
            return Err(MpcError::invalid(
                format!("release_plan_m3s[{t}]"),
                u,
                format!(
                    "outside the release bounds [{}, {}]",
                    problem.config.release_min_m3s, problem.config.release_max_m3s
                ),
            ));
        }
    }
    let plan = problem.clamp_plan(release_plan_m3s);
    if let Some(reason) = hard_row_violation(problem, &plan) {
        return Err(MpcError::invalid("release_plan_m3s", "the plan", reason));
    }
    Ok(relative_gap(problem, &plan))
}

/// How far beyond a hard level row a plan may be and still count as on it \[m³\]:
/// [`BOUND_SLACK_REL`] of one step of the flow scale, Δt·F₀ (18 m³, 0.12 µm of Lake Como's
/// level, at the paper's case; the interior-point answers at tolerance 1e-8 are within about
/// 1 m³).
pub fn level_slack_m3(problem: &ScenarioProblem) -> f64 {
    BOUND_SLACK_REL * problem.config.dt_s * flow_scale(problem)
}

/// Why a plan breaks the hard level rows of `problem` (beyond [`level_slack_m3`]), if it does.
fn hard_row_violation(problem: &ScenarioProblem, plan: &[f64]) -> Option<String> {
    let bounds = LevelBounds::of(problem).filter(|b| !b.soft)?;
    let excess = bounds.excess(problem.config.dt_s, plan);
    (excess.max_m3 > level_slack_m3(problem)).then(|| {
        let side = if excess.flood { "flood" } else { "dry" };
        let scenario = if excess.flood {
            bounds.flood.as_ref().map(|s| s.scenario[excess.hour])
        } else {
            bounds.dry.as_ref().map(|s| s.scenario[excess.hour])
        };
        format!(
            "the plan breaks the {side} constraint at hour {} in scenario {} by {:.3e} m³",
            excess.hour + 1,
            scenario.unwrap_or(0),
            excess.max_m3
        )
    })
}

/// The level rows of a problem and the penalty ρ of the soft ones.
fn level_rows(problem: &ScenarioProblem) -> Option<(LevelBounds, f64)> {
    LevelBounds::of(problem).map(|b| (b, soft_penalty_per_m3(problem)))
}

/// J(u), plus ρ·(total excess) for soft rows: the objective the certificate bounds.
fn certified_objective(problem: &ScenarioProblem, u: &[f64]) -> f64 {
    let j = objective_unchecked(problem, u);
    match level_rows(problem) {
        Some((b, rho)) if b.soft => j + rho * b.excess(problem.config.dt_s, u).total_m3,
        _ => j,
    }
}

/// max(|u_min|, |u_max|, ‖w‖∞, 1) \[m³/s\].
fn flow_scale(problem: &ScenarioProblem) -> f64 {
    problem.flow_scale_m3s()
}

/// The gradient of the storage terms (1/K) Σ_k c·(…) (Σ_k p_k c·(…) with weights) with respect to u \[objective per m³/s\].
fn storage_gradient(problem: &ScenarioProblem, u: &[f64]) -> Vec<f64> {
    let h = u.len();
    // sigma_t = Σ_k ∂(storage cost of k)/∂s^k_t; then ∂/∂u_j = −Δt Σ_{t ≥ j} sigma_t.
    let mut sigma = vec![0.0; h];
    let mut storage = vec![0.0; h];
    // With weights, scenario k's share is p_k (zero-weight scenarios skipped) and the sum is
    // not divided by K; without, every share is 1 and the sum is divided by K as before.
    let probabilities = problem.scenario_probabilities();
    for k in 0..problem.scenario_count() {
        let share = match &probabilities {
            Some(p) if p[k] > 0.0 => p[k],
            Some(_) => continue,
            None => 1.0,
        };
        let mut s = problem.storage0_m3;
        for t in 0..h {
            s += problem.config.dt_s * (problem.scenarios_m3s.row(k)[t] - u[t]);
            storage[t] = s;
        }
        let to_max = storage
            .iter()
            .map(|s| (problem.config.storage_max_m3 - s).powi(2))
            .sum::<f64>();
        let to_min = storage
            .iter()
            .map(|s| (s - problem.config.storage_min_m3).powi(2))
            .sum::<f64>();
        let (w_max, w_min) = match problem.config.cost {
            // d‖a − s‖/ds = −(a − s)/‖a − s‖ (the zero subgradient at the kink).
            CostForm::Norm => (
                if to_max > 0.0 {
                    1.0 / to_max.sqrt()
                } else {
                    0.0
                },
                if to_min > 0.0 {
                    1.0 / to_min.sqrt()
                } else {
                    0.0
                },
            ),
            CostForm::Quadratic => (2.0, 2.0),
        };
        for t in 0..h {
            let term = -w_max * (problem.config.storage_max_m3 - storage[t])
                + w_min * (storage[t] - problem.config.storage_min_m3);
            if probabilities.is_some() {
                sigma[t] += share * term;
            } else {
                sigma[t] += term;
            }
        }
    }
    let k = if probabilities.is_some() {
        1.0
    } else {
        problem.scenario_count() as f64
    };
    let factor = -problem.config.dt_s * problem.config.c / k;
    let mut gradient = vec![0.0; h];
    let mut acc = 0.0;
    for t in (0..h).rev() {
        acc += sigma[t];
        gradient[t] = factor * acc;
    }
    gradient
}

/// The denominator of the relative gap: max(|J(u)|, J₀) with J₀ = λ·F₀ + c·ΔS (norm) or
/// λ·F₀² + c·ΔS² (quadratic), F₀ the flow scale and ΔS = s_max − s_min: the size of J for a
/// plan one flow scale away from the demand or a storage one band away from the thresholds.
/// J₀ keeps the measure meaningful when the optimum is J = 0 (e.g. c = 0 and u = w). With soft
/// level rows J is J_ρ.
fn objective_reference(problem: &ScenarioProblem, u: &[f64]) -> f64 {
    let (f0, ds) = (
        flow_scale(problem),
        problem.config.storage_max_m3 - problem.config.storage_min_m3,
    );
    let j0 = match problem.config.cost {
        CostForm::Norm => problem.config.lambda * f0 + problem.config.c * ds,
        CostForm::Quadratic => problem.config.lambda * f0 * f0 + problem.config.c * ds * ds,
    };
    certified_objective(problem, u)
        .abs()
        .max(j0)
        .max(f64::MIN_POSITIVE)
}

/// max_{y ∈ P} gᵀ(u − y) over the box cut by the level rows, or, for soft rows,
/// gᵀu + ρE(u) − min_{y ∈ box}(gᵀy + ρE(y)) (see the module documentation); +∞ if the hard
/// rows admit no plan.
fn level_gap(
    problem: &ScenarioProblem,
    rows: &(LevelBounds, f64),
    u: &[f64],
    g: impl Iterator<Item = f64>,
) -> f64 {
    let (bounds, rho) = rows;
    let g: Vec<f64> = g.collect();
    let at_u: f64 = g.iter().zip(u).map(|(g, u)| g * u).sum::<f64>()
        + if bounds.soft {
            rho * bounds.excess(problem.config.dt_s, u).total_m3
        } else {
            0.0
        };
    match min_linear(problem, bounds, &g, *rho) {
        Some(min) => at_u - min,
        None => f64::INFINITY,
    }
}

/// max_{y ∈ box} gᵀ(u − y) for a plan inside the box.
fn frank_wolfe_gap(problem: &ScenarioProblem, u: &[f64], g: impl Iterator<Item = f64>) -> f64 {
    u.iter()
        .zip(g)
        .map(|(&u, g)| {
            (g * (u - problem.config.release_min_m3s)).max(g * (u - problem.config.release_max_m3s))
        })
        .sum()
}

/// The certified relative suboptimality of a plan inside the box.
fn relative_gap(problem: &ScenarioProblem, u: &[f64]) -> f64 {
    let rows = level_rows(problem);
    // The linear-minimisation gap over the feasible set: the box, or the box cut by the rows.
    let gap_over_feasible =
        |problem: &ScenarioProblem, u: &[f64], g: &mut dyn Iterator<Item = f64>| match &rows {
            None => frank_wolfe_gap(problem, u, g),
            Some(rows) => level_gap(problem, rows, u, g),
        };
    let storage_grad = storage_gradient(problem, u);
    let diff: Vec<f64> = u
        .iter()
        .zip(&problem.demand_m3s)
        .map(|(u, w)| u - w)
        .collect();
    let diff_norm = diff.iter().map(|d| d * d).sum::<f64>().sqrt();
    let lambda = problem.config.lambda;
    let exact_gap = match problem.config.cost {
        CostForm::Quadratic => gap_over_feasible(
            problem,
            u,
            &mut storage_grad
                .iter()
                .zip(&diff)
                .map(|(g, d)| g + 2.0 * lambda * d),
        ),
        CostForm::Norm if diff_norm > 0.0 => gap_over_feasible(
            problem,
            u,
            &mut storage_grad
                .iter()
                .zip(&diff)
                .map(|(g, d)| g + lambda * d / diff_norm),
        ),
        CostForm::Norm => f64::INFINITY,
    };
    let gap = if problem.config.cost == CostForm::Norm && lambda > 0.0 {
        // ε-subgradient λd of λ‖u − w‖, ‖d‖ ≤ 1, cancelling the storage gradient except
        // where it pushes u into a bound it (nearly) sits on.
        let near = flow_scale(problem) * BOUND_SLACK_REL;
        let mut d: Vec<f64> = storage_grad
            .iter()
            .zip(u)
            .map(|(&g, &u)| {
                let held = (g > 0.0 && u <= problem.config.release_min_m3s + near)
                    || (g < 0.0 && u >= problem.config.release_max_m3s - near);
                if held {
                    0.0
                } else {
                    -g / lambda
                }
            })
            .collect();
        let d_norm = d.iter().map(|x| x * x).sum::<f64>().sqrt();
        if d_norm > 1.0 {
            d.iter_mut().for_each(|x| *x /= d_norm);
        }
        let ball_gap = gap_over_feasible(
            problem,
            u,
            &mut storage_grad.iter().zip(&d).map(|(g, d)| g + lambda * d),
        ) + 2.0 * lambda * diff_norm;
        exact_gap.min(ball_gap)
    } else {
        exact_gap
    };
    if gap <= 0.0 {
        0.0
    } else {
        gap / objective_reference(problem, u)
    }
}

/// The independent judgement of a backend's iterate ([`certify`]): the plan clamped to the
/// box, J in SI, the certified bound, and what keeps the plan from being certified optimal.
/// Which status the plan gets is decided from it by [`crate::mpc::planner::plan_status`].
#[derive(Debug, Clone, PartialEq)]
pub struct Certificate {
    /// The iterate clamped to the release bounds \[m³/s\].
    pub release_plan_m3s: Vec<f64>,
    /// J of the clamped plan, in SI ([`crate::mpc::objective`]).
    pub objective: f64,
    /// The certified relative suboptimality of [`check_optimality`].
    pub suboptimality_bound: f64,
    /// Why the plan is not certified optimal, in order: the backend's reduced accuracy, a
    /// violation of the release bounds beyond [`BOUND_SLACK_REL`], a broken hard level row, a
    /// bound above `check_tolerance`. Empty when the plan is certified optimal.
    pub shortfalls: Vec<String>,
}

impl Certificate {
    /// Whether nothing keeps the plan from being certified optimal.
    pub fn certified(&self) -> bool {
        self.shortfalls.is_empty()
    }
}

/// Judges a backend's raw iterate against `problem` (valid): refuses one that is not H finite
/// values or whose objective is not finite (`Err` with the reason: the iterate is no plan),
/// clamps it to the release bounds, recomputes J in SI and computes the certified gap of
/// [`check_optimality`]. `reduced_accuracy` is the backend's status text when it stopped at
/// reduced accuracy. The plan is certified when it has no shortfall: full accuracy, inside
/// the bounds and hard rows, and a bound of at most `settings.check_tolerance`.
pub fn certify(
    problem: &ScenarioProblem,
    raw_plan_m3s: &[f64],
    reduced_accuracy: Option<&str>,
    settings: &SolverSettings,
) -> Result<Certificate, String> {
    if raw_plan_m3s.len() != problem.horizon() {
        return Err(format!(
            "plan has {} values, expected H = {}",
            raw_plan_m3s.len(),
            problem.horizon()
        ));
    }
    if let Some(t) = raw_plan_m3s.iter().position(|u| !u.is_finite()) {
        return Err(format!("plan value {t} is {}", raw_plan_m3s[t]));
    }
    let plan = problem.clamp_plan(raw_plan_m3s);
    let violation = raw_plan_m3s
        .iter()
        .zip(&plan)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    let mut shortfalls = Vec::new();
    if let Some(status) = reduced_accuracy {
        shortfalls.push(format!("solver reported {status} (reduced accuracy)"));
    }
    if violation > flow_scale(problem) * BOUND_SLACK_REL {
        shortfalls.push(format!(
            "plan violated the release bounds by {violation:.3e} m³/s and was clamped"
        ));
    }
    if let Some(reason) = hard_row_violation(problem, &plan) {
        shortfalls.push(reason);
    }
    let gap = relative_gap(problem, &plan);
    if gap.is_nan() || gap > settings.check_tolerance {
        shortfalls.push(format!(
            "independent optimality check failed: certified relative suboptimality {gap:.3e} > {:.1e}",
            settings.check_tolerance
        ));
    }
    let objective = objective_unchecked(problem, &plan);
    if !objective.is_finite() {
        return Err(format!("objective at the plan is {objective}"));
    }
    Ok(Certificate {
        release_plan_m3s: plan,
        objective,
        suboptimality_bound: gap,
        shortfalls,
    })
}
