//! What the K scenarios guarantee about a plan, and an empirical check of it.
//!
//! # The guarantee, and why it holds with the averaged cost
//!
//! The scenario theorem (Campi & Garatti, SIAM J. Optim. 19(3), 2008) bounds the violation
//! probability of the solution of a convex program whose *constraints* are sampled and whose
//! cost does not depend on the samples. The paper's cost averages over the scenarios, so the
//! plan u* itself is not such a solution: every scenario moves the average and so u*.
//!
//! With the dry rows on ([`crate::mpc::DryConstraint`]) every feasible plan has
//! V_t(u*) ≤ x*_t := s_0 − s_min + Δt·min_k Q^k_t for every hour (module
//! [`crate::mpc::constraint`]), and x* is the solution of another scenario program whose cost
//! does not depend on the samples: maximise Σ_t x_t over x ∈ R^H subject to
//! x_t ≤ s_0 − s_min + Δt·Q^k_t for every scenario k and hour t. A fresh inflow path q makes
//! u* violate the dry level (s_t < s_min at some hour) only if V_t(u*) > s_0 − s_min + Δt·Q_t(q)
//! there, hence only if q violates x*. So the violation probability of u*, whatever the cost,
//! is at most that of x*, and the theorem applies to x* with d = H decision variables (2H with
//! the flood rows, whose x solves the mirror program):
//!
//! - a priori: P^K{V(x*) > ε} ≤ Σ_{i<d} C(K, i) ε^i (1 − ε)^(K−i), the exact binomial bound
//!   ([`crate::mpc::scenario_count`] sizes K from it, or from the paper's closed form);
//! - a posteriori (wait-and-judge, Campi & Garatti, Math. Program. 167, 2018): with s* the
//!   number of support scenarios of x* (those that attain the minimum at some hour;
//!   [`crate::mpc::LevelBounds::support`]), P^K{V(x*) > ε(s*)} ≤ β, with ε(k) of
//!   [`wait_and_judge_epsilon`]. The theorem needs non-degeneracy (the support scenarios alone
//!   give the same x*), which holds when no two scenarios attain the same minimum. Clipped
//!   scenarios (inflow 0) can tie; then [`risk_and_complexity_epsilon`] is used, the bound of
//!   Garatti & Campi (Math. Program. 191, 2022) for a support sub-sample, which holds without
//!   non-degeneracy.
//!
//! The guarantee is about the scenario model's distribution of inflow paths: it is only as
//! good as the scenarios. The empirical check ([`empirical_check`]) measures the plan's
//! violation frequency on fresh paths of the same model, with a Clopper–Pearson upper bound.
//!
//! # Weighted scenarios
//!
//! Both theorems need K equally likely i.i.d. scenarios from one distribution. Weighted
//! scenarios ([`ScenarioProblem::scenario_weights`], an external ensemble's members) are not
//! that, so with weights [`chance_report`] sets `epsilon_posterior` to NaN (not computed: a
//! number would read as a guarantee that does not hold) and reports the a-posteriori checks
//! only: the support scenarios (among the members of positive weight, the only ones with
//! rows) and [`ChanceReport::violation_weight`], the weighted violation frequency Σ p_k over
//! the members the plan takes out of the band. The a-priori sizing of K from ε and β does not
//! apply either: the number of members is what the ensemble has.

use serde::{Deserialize, Serialize};

use super::check::BOUND_SLACK_REL;
use super::{InflowScenarios, LevelBounds, ScenarioProblem};

/// ln C(n, k), by sums of logarithms from the smaller side (exact to rounding for the sizes
/// here, K up to 1e6).
fn ln_choose(n: usize, k: usize) -> f64 {
    let k = k.min(n - k);
    (0..k)
        .map(|i| ((n - i) as f64).ln() - ((i + 1) as f64).ln())
        .sum()
}

/// The root in (0, 1) of a decreasing function `phi` with phi(0+) > 0 > phi(1), by bisection on
/// t (60 halvings: below 1e-17).
fn bisect_root(phi: impl Fn(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if phi(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // The side whose phi is ≤ 0: t no larger than the root, so ε = 1 − t no smaller.
    lo
}

/// ln Σ exp(x_i) of a non-empty list, stably.
fn log_sum_exp(xs: impl Iterator<Item = f64> + Clone) -> f64 {
    let top = xs.clone().fold(f64::NEG_INFINITY, f64::max);
    if !top.is_finite() {
        return top;
    }
    top + xs.map(|x| (x - top).exp()).sum::<f64>().ln()
}

/// The a-posteriori violation level ε(k) of the wait-and-judge theorem (Campi & Garatti 2018,
/// Theorem 2) for k support constraints among N samples, d decision variables and confidence
/// β: for k < d, ε(k) = 1 − t(k) with t(k) the root in (0, 1) of
///
/// (β/(N+1)) Σ_{i=k}^{N} C(i, k) t^{i−k} − C(N, k) t^{N−k} = 0,
///
/// and ε(k) = 1 for k ≥ d (and for k ≥ N). Computed in log space (the equation divided by
/// C(N, k) t^{N−k}) and solved by bisection; `beta` must be in (0, 1).
pub fn wait_and_judge_epsilon(k: usize, d: usize, n: usize, beta: f64) -> f64 {
    if k >= d || k >= n {
        return 1.0;
    }
    // φ(t) = (β/(N+1)) Σ_{i=k}^{N} C(i,k)/C(N,k) t^{i−N} − 1.
    one_minus_root(k, n, n, beta / (n as f64 + 1.0))
}

/// 1 − t for the root t in (0, 1) of the decreasing
/// φ(t) = b Σ_{i=k}^{last} C(i,k)/C(N,k) t^{i−N} − 1, summed in logarithms: the equation of
/// both violation levels below, which differ in `last` and `b`.
fn one_minus_root(k: usize, n: usize, last: usize, b: f64) -> f64 {
    let ln_cnk = ln_choose(n, k);
    let coef: Vec<f64> = (k..=last).map(|i| ln_choose(i, k) - ln_cnk).collect();
    let ln_b = b.ln();
    let t = bisect_root(|t: f64| {
        let lt = t.ln();
        let s = log_sum_exp(
            coef.iter()
                .enumerate()
                .map(|(j, c)| c + (k + j) as f64 * lt - n as f64 * lt),
        );
        (ln_b + s).exp() - 1.0
    });
    1.0 - t
}

/// The upper violation level ε(k) of Garatti & Campi (Math. Program. 191, 2022, "Risk and
/// complexity in scenario optimization") for a support sub-sample of k of the N samples,
/// without the non-degeneracy assumption: for k < N, ε(k) = 1 − t(k) with t(k) the root in
/// (0, 1) of
///
/// C(N, k) t^{N−k} − (β/N) Σ_{i=k}^{N−1} C(i, k) t^{i−k} = 0,
///
/// and ε(N) = 1. Solved like [`wait_and_judge_epsilon`].
pub fn risk_and_complexity_epsilon(k: usize, n: usize, beta: f64) -> f64 {
    if k >= n {
        return 1.0;
    }
    one_minus_root(k, n, n - 1, beta / n as f64)
}

/// ln Γ(x) for x > 0 (Lanczos approximation, g = 7, nine coefficients; relative error about
/// 1e-15, enough for the bounds here).
fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x)Γ(1 − x) = π / sin(πx).
        return std::f64::consts::PI.ln()
            - (std::f64::consts::PI * x).sin().abs().ln()
            - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The continued fraction of the regularised incomplete beta function (modified Lentz), valid
/// for x < (a + 1)/(a + b + 2).
fn beta_continued_fraction(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..10_000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        // Even step.
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        h *= d * c;
        // Odd step.
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// The regularised incomplete beta function I_x(a, b), a, b > 0, x in [0, 1].
fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (-x).ln_1p();
    if x < (a + 1.0) / (a + b + 2.0) {
        ln_front.exp() * beta_continued_fraction(a, b, x) / a
    } else {
        1.0 - ln_front.exp() * beta_continued_fraction(b, a, 1.0 - x) / b
    }
}

/// P(Binomial(n, p) ≤ x) = I_{1−p}(n − x, x + 1).
fn binomial_cdf(x: usize, n: usize, p: f64) -> f64 {
    if x >= n {
        return 1.0;
    }
    incomplete_beta((n - x) as f64, x as f64 + 1.0, 1.0 - p)
}

/// The one-sided Clopper–Pearson upper confidence bound on a probability from `x` events in
/// `n` trials at confidence 1 − `alpha`: the p with P(Binomial(n, p) ≤ x) = α (1 for x = n,
/// 1 − α^(1/n) for x = 0). NaN for n = 0.
pub fn clopper_pearson_upper(x: usize, n: usize, alpha: f64) -> f64 {
    if n == 0 {
        return f64::NAN;
    }
    if x >= n {
        return 1.0;
    }
    if x == 0 {
        // Closed form, exact.
        return -(alpha.ln() / n as f64).exp_m1();
    }
    // P(Bin(n, p) ≤ x) decreases in p; the bound lies above x/n.
    let (mut lo, mut hi) = (x as f64 / n as f64, 1.0f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if binomial_cdf(x, n, mid) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// The one-sided Clopper–Pearson lower confidence bound (0 for x = 0), the mirror of
/// [`clopper_pearson_upper`].
pub fn clopper_pearson_lower(x: usize, n: usize, alpha: f64) -> f64 {
    if n == 0 {
        return f64::NAN;
    }
    if x == 0 {
        return 0.0;
    }
    1.0 - clopper_pearson_upper(n - x, n, alpha)
}

/// The support scenarios of a plan's rows and the a-posteriori violation level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChanceReport {
    /// The number of support scenarios s* (distinct scenarios that attain a row's bound at some
    /// hour); 0 without level rows.
    pub support_scenarios: usize,
    /// ε(s*) at confidence 1 − β (see the module documentation); NaN without level rows.
    pub epsilon_posterior: f64,
    /// Whether ties among the scenarios made the wait-and-judge theorem's non-degeneracy fail,
    /// so that the risk-and-complexity bound was used.
    pub degenerate: bool,
    /// The plan's largest excess over the rows in the planned scenarios \[m³\] (0 when it keeps
    /// every scenario inside; positive for a soft plan of an infeasible step).
    pub excess_m3: f64,
    /// The weighted violation frequency in the planned scenarios: Σ p_k over the scenarios
    /// whose storage leaves the band under the plan by more than the check's slack (p_k = 1/K
    /// without weights); 0 for a plan that keeps every counted scenario inside, NaN without
    /// level rows.
    pub violation_weight: f64,
}

impl ChanceReport {
    /// The report of a problem without level rows.
    pub const NONE: ChanceReport = ChanceReport {
        support_scenarios: 0,
        epsilon_posterior: f64::NAN,
        degenerate: false,
        excess_m3: 0.0,
        violation_weight: f64::NAN,
    };
}

/// The support scenarios and ε_posterior of a plan of `problem` (valid), with confidence
/// parameter `beta` in (0, 1).
pub fn chance_report(
    problem: &ScenarioProblem,
    release_plan_m3s: &[f64],
    beta: f64,
) -> ChanceReport {
    let Some(bounds) = LevelBounds::of(problem) else {
        return ChanceReport::NONE;
    };
    let support = bounds.support().len();
    let (d, n) = (bounds.rows(), problem.scenario_count());
    // The theorems need N equally likely i.i.d. scenarios: with weights (an external
    // ensemble) no ε(s*) is computed, only the a-posteriori frequencies are reported.
    let epsilon_posterior = if problem.scenario_weights.is_some() {
        f64::NAN
    } else if bounds.ties {
        risk_and_complexity_epsilon(support, n, beta)
    } else {
        wait_and_judge_epsilon(support, d, n, beta)
    };
    ChanceReport {
        support_scenarios: support,
        epsilon_posterior,
        degenerate: bounds.ties,
        excess_m3: bounds.excess(problem.config.dt_s, release_plan_m3s).max_m3,
        violation_weight: violation_weight(problem, release_plan_m3s),
    }
}

/// Σ p_k over the planned scenarios the plan takes out of the band (see
/// [`ChanceReport::violation_weight`]); the band is that of [`empirical_check`].
fn violation_weight(problem: &ScenarioProblem, release_plan_m3s: &[f64]) -> f64 {
    let (low, high) = violation_band(problem);
    let probabilities = problem.scenario_probabilities();
    let k = problem.scenario_count();
    let mut total = 0.0;
    for j in 0..k {
        let p_j = probabilities.as_ref().map_or(1.0 / k as f64, |p| p[j]);
        if p_j > 0.0
            && problem
                .storage_trajectory_m3(j, release_plan_m3s)
                .any(|s| s < low || s > high)
        {
            total += p_j;
        }
    }
    total
}

/// The storages \[m³\] below (and, with the flood rows, above) which a path violates.
fn violation_band(problem: &ScenarioProblem) -> (f64, f64) {
    let c = &problem.config;
    let slack = BOUND_SLACK_REL * c.dt_s * problem.flow_scale_m3s();
    (
        c.storage_min_m3 - slack,
        if c.flood_constraint && c.dry_constraint.is_on() {
            c.storage_max_m3 + slack
        } else {
            f64::INFINITY
        },
    )
}

/// A plan's violation frequency on fresh inflow paths.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EmpiricalCheck {
    /// Fresh paths N.
    pub scenarios: usize,
    /// Paths on which the plan takes the storage below s_min (or above s_max, with the flood
    /// rows on) at some hour of the horizon.
    pub violations: usize,
    /// violations / N.
    pub frequency: f64,
    /// The one-sided Clopper–Pearson upper bound on the violation probability, at confidence
    /// 1 − β.
    pub upper_bound: f64,
}

/// The violation frequency of `release_plan_m3s` on the fresh paths `test` (H values each)
/// from the problem's storage, and its Clopper–Pearson upper bound at confidence 1 − `beta`.
/// A path violates when some storage is below s_min by more than the plans' own slack (the
/// check's relative slack of one step of the flow scale; 18 m³ at the paper's case), or above
/// s_max by as much with the flood rows on. The dry side is checked in every mode.
pub fn empirical_check(
    problem: &ScenarioProblem,
    release_plan_m3s: &[f64],
    test: &InflowScenarios,
    beta: f64,
) -> EmpiricalCheck {
    let c = &problem.config;
    let (low, high) = violation_band(problem);
    let released = super::constraint::cumulative_release_m3(c.dt_s, release_plan_m3s);
    let mut violations = 0;
    for path in test.rows() {
        let mut inflow = 0.0;
        let bad = path.iter().zip(&released).any(|(q, v)| {
            inflow += c.dt_s * q;
            let s = problem.storage0_m3 + inflow - v;
            s < low || s > high
        });
        violations += usize::from(bad);
    }
    let n = test.count();
    EmpiricalCheck {
        scenarios: n,
        violations,
        frequency: if n > 0 {
            violations as f64 / n as f64
        } else {
            f64::NAN
        },
        upper_bound: clopper_pearson_upper(violations, n, beta),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::binomial_tail;

    #[test]
    fn ln_gamma_matches_factorials() {
        let mut f = 0.0f64;
        for n in 1..30 {
            assert!(
                (ln_gamma(n as f64) - f).abs() < 1e-12 * f.max(1.0),
                "n = {n}"
            );
            f += (n as f64).ln();
        }
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
    }

    #[test]
    fn clopper_pearson_solves_its_defining_equation() {
        for (x, n) in [
            (0, 10),
            (3, 10),
            (1, 380),
            (97, 10_000),
            (3000, 10_000),
            (9, 10),
        ] {
            for alpha in [0.05, 1e-6] {
                let p = clopper_pearson_upper(x, n, alpha);
                assert!(p > x as f64 / n as f64 && p < 1.0, "{x}/{n}: {p}");
                // The binomial CDF at p, summed directly in log space.
                let cdf: f64 = (0..=x)
                    .map(|i| {
                        (ln_choose(n, i) + i as f64 * p.ln() + (n - i) as f64 * (-p).ln_1p()).exp()
                    })
                    .sum();
                assert!(
                    (cdf - alpha).abs() < 1e-9 * alpha.max(1e-3),
                    "{x}/{n} at {alpha}: {cdf}"
                );
            }
        }
        assert_eq!(clopper_pearson_upper(10, 10, 0.05), 1.0);
        let lower = clopper_pearson_lower(3, 10, 0.025);
        assert!(lower > 0.0 && lower < 0.3);
    }

    #[test]
    fn the_a_posteriori_levels_are_ordered_and_consistent_with_the_a_priori_bound() {
        let (n, d, beta) = (380, 24, 1e-6);
        let mut previous = 0.0;
        for k in 0..d {
            let e = wait_and_judge_epsilon(k, d, n, beta);
            assert!(e > previous && e < 1.0, "k = {k}: {e}");
            previous = e;
        }
        assert_eq!(wait_and_judge_epsilon(d, d, n, beta), 1.0);
        // Few support scenarios give a much smaller level than the a-priori ε of K = 380
        // (about 0.14 from the binomial tail with d = 24).
        let a_priori = (1..1000)
            .map(|i| i as f64 / 1000.0)
            .find(|&e| binomial_tail(n as u64, e, d) <= beta)
            .unwrap();
        assert!(wait_and_judge_epsilon(3, d, n, beta) < 0.5 * a_priori);
        // For k = 0 the equation is β/(N+1)·Σ_{i≤N} t^i = t^N, checked directly.
        let t = 1.0 - wait_and_judge_epsilon(0, d, n, beta);
        let lhs: f64 = (0..=n).map(|i| t.powi(i as i32)).sum::<f64>() * beta / (n as f64 + 1.0);
        assert!((lhs / t.powi(n as i32) - 1.0).abs() < 1e-9, "{lhs}");
        // The risk-and-complexity bound is of the same order and also grows with k.
        let rc3 = risk_and_complexity_epsilon(3, n, beta);
        let rc4 = risk_and_complexity_epsilon(4, n, beta);
        assert!(rc3 < rc4 && rc4 < 1.0);
        assert!((rc3 / wait_and_judge_epsilon(3, d, n, beta) - 1.0).abs() < 0.2);
        assert_eq!(risk_and_complexity_epsilon(n, n, beta), 1.0);
    }
}
