//! From the SI problem to the scaled, structured problem of [`super::ipm`], and back.
//!
//! Units: the step's [`Units`], chosen once by the planner for both backends ([`Presolved`]):
//! storage in `S`, flow in `F` (1e6 m³ and 100 m³/s at Lake Como, clarabel-notes.md §3
//! item 2). With `u′ = u/F`, `q′ = q/F`, the storages after each step are
//! `s′^k = s₀/S·1 + g·L(q′^k − u′)`, `g = Δt·F/S` (0.36 for Lake Como's Δt = 3600 s), so
//!
//! - `(s_max − s^k)/S = d_{k,1} + G u′`, `d_{k,1} = (s_max − s₀)/S·1 − g·L q′^k`, σ = +1;
//! - `(s^k − s_min)/S = d_{k,2} − G u′`, `d_{k,2} = (s₀ − s_min)/S·1 + g·L q′^k`, σ = −1;
//! - `(u − w)/F = u′ − w′`: the demand cone, `d = −w′`, map `I`, σ = +1.
//!
//! Norm cost. The SI objective `(1/K)Σ_k c(‖s_max − s^k‖ + ‖s^k − s_min‖) + λ‖u − w‖` equals
//! `ω·(Σ_c t_c + (λF/ω) t_d)` at the optimum with `ω = cS/K`: every scenario epigraph variable
//! has cost 1 (a sum, not a mean; clarabel-notes.md §2b) and the demand one `λFK/(cS)`.
//!
//! Quadratic cost. `(1/K)Σ_k c(‖s_max − s^k‖² + ‖s^k − s_min‖²) + λ‖u − w‖²` is, since all
//! scenarios share `G`, the box QP in u alone
//! `½u′ᵀPu′ + qᵀu′` with `P = 2(2cS²GᵀG + λF²I)/ω_q`,
//! `q = (2cS²/K·GᵀΣ_k(d_{k,1} − d_{k,2}) − 2λF²w′)/ω_q`, `ω_q = max_i P_ii` before division;
//! no cone at all.
//!
//! Weighted scenarios (weights p_k, normalised): the scenario cones of k cost `K·p_k` instead
//! of 1 (norm), the sum Σ_k becomes Σ_k p_k without the 1/K (quadratic); the zero-weight
//! scenarios were dropped by the presolve.
//!
//! Level rows ([`crate::mpc::DryConstraint`]). The dry bound V_t ≤ V̄_t of
//! [`crate::mpc::LevelBounds`] is `(G u′)_t ≤ V̄_t/S` (`G u′` is the cumulative release in
//! storage units), the flood bound `−(G u′)_t ≤ −V̲_t/S`; soft rows get an excess e_r ≥ 0 with
//! cost ρS/ω (ρS/ω_q for the quadratic cost), ρ of [`crate::mpc::constraint::soft_penalty_per_m3`],
//! the same penalty in the objective's scaling. Rows no plan of the box can reach are left out
//! (exact: they are redundant).

use nalgebra::DMatrix;

use super::ipm::{LevelRows, ScaledProblem};
use crate::mpc::constraint::{soft_penalty_per_m3, LevelBounds};
#[cfg(doc)]
use crate::mpc::Presolved;
use crate::mpc::{CostForm, ScenarioProblem, Units};

/// The level rows of `problem` in scaled units, for an objective scaled by 1/`omega`: the rows
/// some plan of the box can reach ([`LevelBounds::reachable_rows`]; `None` if there is none,
/// and the problem is then the one without rows).
fn level_rows(problem: &ScenarioProblem, units: Units, omega: f64) -> Option<LevelRows> {
    let bounds = LevelBounds::of(problem)?;
    let reachable = bounds.reachable_rows(problem);
    if reachable.is_empty() {
        return None;
    }
    let mut rows = LevelRows {
        hour: Vec::with_capacity(reachable.len()),
        sign: Vec::with_capacity(reachable.len()),
        bound: Vec::with_capacity(reachable.len()),
        penalty: bounds
            .soft
            .then(|| soft_penalty_per_m3(problem) * units.storage_m3 / omega),
    };
    for (t, flood) in reachable {
        rows.hour.push(t);
        if flood {
            rows.sign.push(-1.0);
            rows.bound.push(-bounds.lower(t) / units.storage_m3);
        } else {
            rows.sign.push(1.0);
            rows.bound.push(bounds.upper(t) / units.storage_m3);
        }
    }
    Some(rows)
}

/// The longest horizon the structured solver takes. Its work arrays grow as `H²`: the lane
/// sums of the Schur complement take `64·H²` bytes per shard (8 lanes of 8 bytes), the reduced
/// matrix and its factor `16·H²`, so about 0.34 GB at H = 2048 and 6 GB at the documented
/// maximum H = 8760; and one iteration's Cholesky factorisation `H³/3` multiply-adds. Longer
/// horizons are refused before anything is allocated (an outcome without a plan: the planner
/// goes on with Clarabel, whose matrices are sparse).
pub const MAX_HORIZON: usize = 2048;

/// Builds the scaled problem in `units`, or a reason it cannot be built (an outcome without a
/// plan: the planner's ladder goes on without this backend).
///
/// The problem must be presolved ([`Presolved`]: valid, no zero-weight scenario); only its
/// shape is checked here.
pub(crate) fn build(
    problem: &ScenarioProblem,
    units: Units,
) -> Result<ScaledProblem, &'static str> {
    if problem.check_shape().is_err() {
        return Err("empty horizon, no scenario, or mismatched scenario length");
    }
    if problem.horizon() > MAX_HORIZON {
        return Err(
            "the horizon is longer than the structured solver's dense work arrays allow \
             (H ≤ 2048)",
        );
    }
    if problem
        .scenario_weights
        .as_ref()
        .is_some_and(|w| w.iter().any(|&w| w <= 0.0))
    {
        return Err("a scenario weight is not positive (the problem is not presolved)");
    }
    // Weighted scenarios (all positive here): cone weights K·p_k instead of 1, the mean
    // Σ_k p_k(…) instead of (1/K)Σ_k(…).
    let probabilities = problem.scenario_probabilities();
    let h = problem.horizon();
    let k = problem.scenario_count();
    let data = &problem.config;
    let scenarios_m3s = problem.scenarios_m3s.as_slice();
    let (s_u, f_u) = (units.storage_m3, units.flow_m3s);
    let g = units.step_storage(data.dt_s);
    let lo = vec![data.release_min_m3s / f_u; h];
    let hi = vec![data.release_max_m3s / f_u; h];
    let w: Vec<f64> = problem.demand_m3s.iter().map(|x| x / f_u).collect();
    let c1 = (data.storage_max_m3 - problem.storage0_m3) / s_u;
    let c2 = (problem.storage0_m3 - data.storage_min_m3) / s_u;
    // g·L q′^k for every scenario, as d_{k,1} and d_{k,2}.
    let scenario_d = |kk: usize, out1: &mut [f64], out2: &mut [f64]| {
        let q = &scenarios_m3s[kk * h..(kk + 1) * h];
        let mut acc = 0.0;
        for i in 0..h {
            acc += q[i] / f_u;
            out1[i] = c1 - g * acc;
            out2[i] = c2 + g * acc;
        }
    };
    match data.cost {
        CostForm::Norm => {
            let has_s = data.c > 0.0;
            let has_d = data.lambda > 0.0;
            if !has_s && !has_d {
                return Err("both weights are zero");
            }
            let omega = if has_s {
                data.c * s_u / k as f64
            } else {
                data.lambda * f_u
            };
            let n_g = if has_s { 2 * k } else { 0 };
            let n_i = usize::from(has_d);
            let nc = n_g + n_i;
            let mut d = vec![0.0; nc * h];
            let mut sigma = vec![1.0; nc];
            let mut weight = vec![1.0; nc];
            if has_s {
                for kk in 0..k {
                    let (a, b) = d[2 * kk * h..(2 * kk + 2) * h].split_at_mut(h);
                    scenario_d(kk, a, b);
                    sigma[2 * kk + 1] = -1.0;
                    weight[2 * kk] = match &probabilities {
                        Some(p) => data.c * s_u * p[kk] / omega,
                        None => data.c * s_u / k as f64 / omega,
                    };
                    weight[2 * kk + 1] = weight[2 * kk];
                }
            }
            if has_d {
                for i in 0..h {
                    d[n_g * h + i] = -w[i];
                }
                weight[n_g] = data.lambda * f_u / omega;
            }
            Ok(ScaledProblem {
                h,
                g,
                lo,
                hi,
                p: None,
                q: vec![0.0; h],
                n_g,
                n_i,
                d,
                sigma,
                weight,
                level: level_rows(problem, units, omega),
            })
        }
        CostForm::Quadratic => {
            // Σ_k (d_{k,1} − d_{k,2})
            let mut sum = vec![0.0; h];
            let mut d1 = vec![0.0; h];
            let mut d2 = vec![0.0; h];
            for kk in 0..k {
                scenario_d(kk, &mut d1, &mut d2);
                let p_k = probabilities.as_ref().map(|p| p[kk]);
                for i in 0..h {
                    match p_k {
                        Some(p_k) => sum[i] += p_k * (d1[i] - d2[i]),
                        None => sum[i] += d1[i] - d2[i],
                    }
                }
            }
            // Σ_k p_k(…) is already a mean; (1/K)Σ_k(…) is divided below.
            let k_div = if probabilities.is_some() {
                1.0
            } else {
                k as f64
            };
            // GᵀG = g² LᵀL, (LᵀL)_ij = H − max(i, j).
            let cs2 = data.c * s_u * s_u;
            let lf2 = data.lambda * f_u * f_u;
            let mut p = DMatrix::<f64>::zeros(h, h);
            for j in 0..h {
                for i in 0..h {
                    p[(i, j)] = 4.0 * cs2 * g * g * (h - i.max(j)) as f64;
                }
                p[(j, j)] += 2.0 * lf2;
            }
            // q = 2cS²/K·GᵀΣ − 2λF²w′, Gᵀx = g·(reverse cumulative sum of x).
            let mut q = vec![0.0; h];
            let mut acc = 0.0;
            for i in (0..h).rev() {
                acc += sum[i];
                q[i] = 2.0 * cs2 / k_div * g * acc - 2.0 * lf2 * w[i];
            }
            let omega_q = (0..h).map(|i| p[(i, i)]).fold(0.0f64, f64::max);
            if !(omega_q > 0.0) {
                return Err("both weights are zero");
            }
            let level = level_rows(problem, units, omega_q);
            p /= omega_q;
            for x in &mut q {
                *x /= omega_q;
            }
            Ok(ScaledProblem {
                h,
                g,
                lo,
                hi,
                p: Some(p),
                q,
                n_g: 0,
                n_i: 0,
                d: Vec::new(),
                sigma: Vec::new(),
                weight: Vec::new(),
                level,
            })
        }
    }
}
