//! The number of scenarios K (paper §3.1).
//!
//! - [`ScenarioBound::Explicit`]: K = ceil((2/ε)(ln(1/β) + H)), the paper's formula
//!   (§3.1, citing Campi). ε = 0.2, β = 1e-6, H = 24 gives 378.16 → 379; the paper rounds to
//!   K* = 380 ([`crate::constants::SCENARIO_COUNT`], the default).
//! - [`ScenarioBound::CampiGaratti`]: the exact bound of Campi & Garatti (SIAM J. Optim.
//!   19(3), 2008), the smallest K with Σ_{i<H} C(K, i) ε^i (1 − ε)^(K − i) ≤ β; 258 for the
//!   same settings.
//!
//! **Table 1 of the paper does not follow from the formula.** It pairs K = 9500 with
//! ε = 1e-3, β = 1e-10. The formula gives 94 052 for ε = 1e-3 (ten times more) and 9406
//! (9405.17 rounded up) for ε = 1e-2, so the table's ε is presumably 1e-2, or its K is
//! ten times too small. At ε = 1e-3 and K = 9500 the binomial tail is about 0.9999: no
//! guarantee at all. lario keeps K = 9500 as the paper's "ideal case" size for benchmarks
//! and does not claim the table's (ε, β) for it. (Computed in clarabel-notes §4 and checked by
//! this module's tests.)
//!
//! Caveat (clarabel-notes §4): as the paper states the problem, the scenarios enter only an
//! averaged objective, not sampled constraints, so the theorem gives no violation guarantee
//! (`dry_constraint = none`); K works as a sample size. With the level rows on
//! ([`crate::mpc::DryConstraint`]) it does, with d = H decision variables (2H with the flood
//! rows): see [`crate::mpc::guarantee`]. The `horizon` argument is that d.

use serde::{Deserialize, Serialize};

use super::MpcError;

/// Which bound [`scenario_count`] uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ScenarioBound {
    /// The paper's explicit formula ceil((2/ε)(ln(1/β) + H)).
    #[default]
    Explicit,
    /// The exact Campi–Garatti binomial bound.
    CampiGaratti,
}

/// Largest K searched for the binomial bound; beyond it the search gives up with an error.
const MAX_SCENARIOS: u64 = 1 << 40;

fn check_arguments(epsilon: f64, beta: f64, horizon: usize) -> Result<(), MpcError> {
    let bad = |name, value: String, reason: &str| MpcError::InvalidArgument {
        name,
        value,
        reason: reason.to_string(),
    };
    if !(epsilon > 0.0 && epsilon < 1.0) {
        return Err(bad("epsilon", epsilon.to_string(), "must be in (0, 1)"));
    }
    if !(beta > 0.0 && beta < 1.0) {
        return Err(bad("beta", beta.to_string(), "must be in (0, 1)"));
    }
    if horizon == 0 {
        return Err(bad("horizon", "0".into(), "must be at least 1"));
    }
    Ok(())
}

/// The number of scenarios for violation level ε, confidence β and H = `horizon` decision
/// variables, by the chosen bound (see the module documentation).
pub fn scenario_count(
    epsilon: f64,
    beta: f64,
    horizon: usize,
    bound: ScenarioBound,
) -> Result<usize, MpcError> {
    check_arguments(epsilon, beta, horizon)?;
    let k = match bound {
        ScenarioBound::Explicit => {
            let k = (2.0 / epsilon * ((1.0 / beta).ln() + horizon as f64)).ceil();
            if k.is_nan() || k > MAX_SCENARIOS as f64 {
                return Err(MpcError::InvalidArgument {
                    name: "epsilon",
                    value: epsilon.to_string(),
                    reason: format!("gives K = {k:e}, beyond the supported {MAX_SCENARIOS}"),
                });
            }
            k as u64
        }
        ScenarioBound::CampiGaratti => {
            let d = horizon as u64;
            let mut lo = d;
            let mut hi = d;
            while binomial_tail(hi, epsilon, horizon) > beta {
                lo = hi + 1;
                hi = hi.saturating_mul(2);
                if hi > MAX_SCENARIOS {
                    return Err(MpcError::InvalidArgument {
                        name: "epsilon",
                        value: epsilon.to_string(),
                        reason: format!(
                            "the binomial bound exceeds the supported {MAX_SCENARIOS} scenarios"
                        ),
                    });
                }
            }
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if binomial_tail(mid, epsilon, horizon) <= beta {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            lo
        }
    };
    usize::try_from(k).map_err(|_| MpcError::InvalidArgument {
        name: "epsilon",
        value: epsilon.to_string(),
        reason: format!("K = {k} does not fit in usize"),
    })
}

/// Σ_{i=0}^{d−1} C(n, i) ε^i (1 − ε)^(n − i), the probability that a Binomial(n, ε) is below d,
/// summed in log space (log-binomials built incrementally, then log-sum-exp) so that it
/// neither overflows nor underflows for large n. Returns 1 for n < d. `epsilon` must be in
/// (0, 1).
pub fn binomial_tail(n: u64, epsilon: f64, d: usize) -> f64 {
    if n < d as u64 {
        return 1.0;
    }
    let (ln_eps, ln_1m_eps) = (epsilon.ln(), (-epsilon).ln_1p());
    let nf = n as f64;
    let mut log_binom = 0.0; // ln C(n, 0)
    let mut logs = Vec::with_capacity(d);
    for i in 0..d {
        if i > 0 {
            log_binom += (nf - i as f64 + 1.0).ln() - (i as f64).ln();
        }
        logs.push(log_binom + i as f64 * ln_eps + (nf - i as f64) * ln_1m_eps);
    }
    let top = logs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let sum: f64 = logs.iter().map(|l| (l - top).exp()).sum();
    (top + sum.ln()).exp().min(1.0)
}
