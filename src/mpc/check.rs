//! An optimality check independent of any solver, and the common post-processing of a
//! backend's raw answer ([`certify_plan`]).
//!
//! The problem is convex, so u is optimal iff 0 ∈ ∂J(u) + N(u), where N(u) is the normal cone
//! of the box [u_min, u_max]^H. [`check_optimality`] computes the gradient of J in SI units
//! from the problem data alone and measures how far it is from satisfying this condition:
//! at a free component the gradient must vanish, at a lower bound it must be ≥ 0, at an upper
//! bound ≤ 0. For the norm cost, J is not differentiable where u = w (the optimum when the
//! storage is comfortable); there the demand term contributes any λ·d with ‖d‖ ≤ 1, and the
//! check looks for such a d (conservatively: the residual it reports is an upper bound).

use super::{
    objective_unchecked, CostForm, MpcError, PlanStatus, ReleasePlan, ScenarioProblem,
    SolverSettings,
};

/// Relative distance of a plan below which it counts as lying on a release bound or on the
/// demand kink, relative to the flow scale max(|u_min|, |u_max|, ‖w‖∞, 1 m³/s). Interior-point
/// answers at tolerance 1e-8 sit about that close to the active set.
const ACTIVE_SET_REL: f64 = 1e-6;

/// The relative stationarity residual of `release_plan_m3s` for `problem`:
/// ‖r‖∞ / (‖∇storage‖∞ + λ·scale + 1e-12), where r is the part of the (sub)gradient of J that
/// the box cannot absorb (see the module documentation). 0 at an exact optimum; a plan is
/// certified when it is at most [`SolverSettings::check_tolerance`]. Errors if the problem is
/// invalid or the plan is not H finite values within the release bounds (to a relative
/// 1e-6).
pub fn check_optimality(
    problem: &ScenarioProblem,
    release_plan_m3s: &[f64],
) -> Result<f64, MpcError> {
    problem.validate()?;
    problem.check_plan(release_plan_m3s)?;
    let slack = flow_scale(problem) * ACTIVE_SET_REL;
    for (t, &u) in release_plan_m3s.iter().enumerate() {
        if u < problem.release_min_m3s - slack || u > problem.release_max_m3s + slack {
            return Err(MpcError::invalid(
                format!("release_plan_m3s[{t}]"),
                u,
                format!(
                    "outside the release bounds [{}, {}]",
                    problem.release_min_m3s, problem.release_max_m3s
                ),
            ));
        }
    }
    Ok(stationarity_residual(problem, release_plan_m3s))
}

/// max(|u_min|, |u_max|, ‖w‖∞, 1) [m³/s].
fn flow_scale(problem: &ScenarioProblem) -> f64 {
    problem.demand_m3s.iter().fold(
        problem
            .release_min_m3s
            .abs()
            .max(problem.release_max_m3s.abs())
            .max(1.0),
        |m, w| m.max(w.abs()),
    )
}

/// The gradient of the storage terms (1/K) Σ_k c·(…) with respect to u [objective per m³/s].
fn storage_gradient(problem: &ScenarioProblem, u: &[f64]) -> Vec<f64> {
    let h = u.len();
    // sigma_t = Σ_k ∂(storage cost of k)/∂s^k_t; then ∂/∂u_j = −Δt Σ_{t ≥ j} sigma_t.
    let mut sigma = vec![0.0; h];
    let mut storage = vec![0.0; h];
    for k in 0..problem.scenario_count() {
        let mut s = problem.storage0_m3;
        for t in 0..h {
            s += problem.dt_s * (problem.scenarios_m3s[k][t] - u[t]);
            storage[t] = s;
        }
        let to_max = storage
            .iter()
            .map(|s| (problem.storage_max_m3 - s).powi(2))
            .sum::<f64>();
        let to_min = storage
            .iter()
            .map(|s| (s - problem.storage_min_m3).powi(2))
            .sum::<f64>();
        let (w_max, w_min) = match problem.cost {
            // d‖a − s‖/ds = −(a − s)/‖a − s‖ (zero subgradient at the kink).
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
            sigma[t] += -w_max * (problem.storage_max_m3 - storage[t])
                + w_min * (storage[t] - problem.storage_min_m3);
        }
    }
    let factor = -problem.dt_s * problem.c / problem.scenario_count() as f64;
    let mut gradient = vec![0.0; h];
    let mut acc = 0.0;
    for t in (0..h).rev() {
        acc += sigma[t];
        gradient[t] = factor * acc;
    }
    gradient
}

/// Which side of the box component t sits on.
#[derive(Clone, Copy, PartialEq)]
enum Side {
    Free,
    Lower,
    Upper,
    Fixed,
}

/// The part of gradient component `g` that the normal cone cannot absorb.
fn box_residual(g: f64, side: Side) -> f64 {
    match side {
        Side::Free => g,
        Side::Lower => g.min(0.0),
        Side::Upper => g.max(0.0),
        Side::Fixed => 0.0,
    }
}

fn stationarity_residual(problem: &ScenarioProblem, u: &[f64]) -> f64 {
    let scale = flow_scale(problem);
    let near = scale * ACTIVE_SET_REL;
    let sides: Vec<Side> = u
        .iter()
        .map(|&u_t| {
            let lower = u_t <= problem.release_min_m3s + near;
            let upper = u_t >= problem.release_max_m3s - near;
            match (lower, upper) {
                (true, true) => Side::Fixed,
                (true, false) => Side::Lower,
                (false, true) => Side::Upper,
                (false, false) => Side::Free,
            }
        })
        .collect();
    let storage_grad = storage_gradient(problem, u);
    let diff: Vec<f64> = u
        .iter()
        .zip(&problem.demand_m3s)
        .map(|(u, w)| u - w)
        .collect();
    let diff_norm = diff.iter().map(|d| d * d).sum::<f64>().sqrt();
    let lambda = problem.lambda;
    let gradient_scale = storage_grad.iter().fold(0.0_f64, |m, g| m.max(g.abs()))
        + lambda
            * match problem.cost {
                CostForm::Norm => 1.0,
                CostForm::Quadratic => {
                    2.0 * diff.iter().fold(0.0_f64, |m, d| m.max(d.abs())).max(1.0)
                }
            }
        + 1e-12;
    let kink = problem.cost == CostForm::Norm
        && lambda > 0.0
        && diff_norm <= near * (u.len() as f64).sqrt();
    let residual = if kink {
        // At u = w: choose d in the unit ball to cancel what the box cannot absorb.
        let mut d: Vec<f64> = storage_grad
            .iter()
            .zip(&sides)
            .map(|(&g, &side)| -box_residual(g, side) / lambda)
            .collect();
        let d_norm = d.iter().map(|x| x * x).sum::<f64>().sqrt();
        if d_norm > 1.0 {
            d.iter_mut().for_each(|x| *x /= d_norm);
        }
        storage_grad
            .iter()
            .zip(&d)
            .zip(&sides)
            .fold(0.0_f64, |m, ((&g, &d), &side)| {
                m.max(box_residual(g + lambda * d, side).abs())
            })
    } else {
        storage_grad
            .iter()
            .zip(&diff)
            .zip(&sides)
            .fold(0.0_f64, |m, ((&g, &d), &side)| {
                let demand = match problem.cost {
                    CostForm::Norm => lambda * d / diff_norm,
                    CostForm::Quadratic => 2.0 * lambda * d,
                };
                m.max(box_residual(g + demand, side).abs())
            })
    };
    residual / gradient_scale
}

/// How a backend's run ended, for [`certify_plan`].
#[derive(Debug, Clone, PartialEq)]
pub struct BackendRun {
    /// Backend name.
    pub backend: &'static str,
    /// The backend's own status text.
    pub solver_status: String,
    /// Whether the backend claims full accuracy (`true`) or reduced accuracy (`false`).
    pub converged: bool,
    /// Iterations.
    pub iterations: u32,
    /// Wall time [s].
    pub solve_time_s: f64,
}

/// Turns a backend's raw plan into a [`ReleasePlan`]: rejects non-finite or wrong-length
/// plans ([`MpcError::SolveFailed`]), clamps to the release bounds (a violation beyond the
/// relative 1e-6 of the check makes the plan Degraded), recomputes the objective in SI, and
/// runs [`check_optimality`]. Optimal iff the backend converged and the residual is at most
/// `settings.check_tolerance`; otherwise Degraded with the reason. The problem must be valid.
pub fn certify_plan(
    problem: &ScenarioProblem,
    raw_plan_m3s: &[f64],
    run: BackendRun,
    settings: &SolverSettings,
) -> Result<ReleasePlan, MpcError> {
    let failed = |reason: String| MpcError::SolveFailed {
        backend: run.backend.to_string(),
        solver_status: run.solver_status.clone(),
        iterations: run.iterations,
        solve_time_s: run.solve_time_s,
        reason,
    };
    if raw_plan_m3s.len() != problem.horizon() {
        return Err(failed(format!(
            "plan has {} values, expected H = {}",
            raw_plan_m3s.len(),
            problem.horizon()
        )));
    }
    if let Some(t) = raw_plan_m3s.iter().position(|u| !u.is_finite()) {
        return Err(failed(format!("plan value {t} is {}", raw_plan_m3s[t])));
    }
    let plan = problem.clamp_plan(raw_plan_m3s);
    let violation = raw_plan_m3s
        .iter()
        .zip(&plan)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    let mut reasons = Vec::new();
    if !run.converged {
        reasons.push(format!(
            "solver reported {} (reduced accuracy)",
            run.solver_status
        ));
    }
    if violation > flow_scale(problem) * ACTIVE_SET_REL {
        reasons.push(format!(
            "plan violated the release bounds by {violation:.3e} m³/s and was clamped"
        ));
    }
    let residual = stationarity_residual(problem, &plan);
    if !(residual <= settings.check_tolerance) {
        reasons.push(format!(
            "independent optimality check failed: relative stationarity residual {residual:.3e} > {:.1e}",
            settings.check_tolerance
        ));
    }
    let objective = objective_unchecked(problem, &plan);
    if !objective.is_finite() {
        return Err(failed(format!("objective at the plan is {objective}")));
    }
    let status = if reasons.is_empty() {
        PlanStatus::Optimal
    } else {
        PlanStatus::Degraded
    };
    Ok(ReleasePlan {
        release_plan_m3s: plan,
        objective,
        status,
        fallback_reason: (!reasons.is_empty()).then(|| reasons.join("; ")),
        fallback_source: None,
        backend: run.backend.to_string(),
        solver_status: run.solver_status,
        iterations: run.iterations,
        solve_time_s: run.solve_time_s,
        kkt_residual: Some(residual),
    })
}
