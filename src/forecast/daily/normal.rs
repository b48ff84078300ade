//! The standard normal distribution's quantile function and the expectation of a function of
//! a normal variable, for the seasonal model's normal scores ([`super::seasonal`]).

/// Φ⁻¹(p), the standard normal quantile, for p in (0, 1): P. J. Acklam's rational
/// approximations (central region |p − ½| ≤ 0.47575, and the two tails in √(−2 ln p)), relative
/// error below 1.15e-9 (Acklam, "An algorithm for computing the inverse normal cumulative
/// distribution function", 2003; the coefficients are his). ±∞ at 0 and 1, NaN outside.
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.02425;
    if p.is_nan() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    let tail = |q: f64| {
        let r = (-2.0 * q.ln()).sqrt();
        (((((C[0] * r + C[1]) * r + C[2]) * r + C[3]) * r + C[4]) * r + C[5])
            / ((((D[0] * r + D[1]) * r + D[2]) * r + D[3]) * r + 1.0)
    };
    if p < P_LOW {
        tail(p)
    } else if p > 1.0 - P_LOW {
        -tail(1.0 - p)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// Half-width of the grid of [`normal_expectation`], in standard deviations.
const EXPECTATION_HALF_WIDTH: f64 = 7.0;
/// Points of that grid.
const EXPECTATION_POINTS: usize = 141;

/// E[f(m + s·U)] for U standard normal: the trapezoidal rule on a uniform grid over ±7 sd
/// (geometrically convergent for the smooth, at most exponentially growing integrands used
/// here), weights normalised to sum to 1.
pub fn normal_expectation(m: f64, s: f64, f: impl Fn(f64) -> f64) -> f64 {
    if s <= 0.0 {
        return f(m);
    }
    let step = 2.0 * EXPECTATION_HALF_WIDTH / (EXPECTATION_POINTS - 1) as f64;
    let (mut sum, mut weights) = (0.0, 0.0);
    for i in 0..EXPECTATION_POINTS {
        let u = -EXPECTATION_HALF_WIDTH + i as f64 * step;
        let w = (-0.5 * u * u).exp();
        sum += w * f(m + s * u);
        weights += w;
    }
    sum / weights
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quantile_matches_known_values() {
        // Reference values of Φ⁻¹ (e.g. scipy.stats.norm.ppf).
        for (p, z) in [
            (0.5, 0.0),
            (0.975, 1.959_963_984_540_054),
            (0.1, -1.281_551_565_544_600_4),
            (0.001, -3.090_232_306_167_813_5),
            (1e-10, -6.361_340_902_404_056),
            (0.999_9, 3.719_016_485_455_709),
        ] {
            let got = normal_quantile(p);
            assert!(
                (got - z).abs() <= 2e-9 * z.abs().max(1.0),
                "{p}: {got} vs {z}"
            );
        }
        assert_eq!(normal_quantile(0.0), f64::NEG_INFINITY);
        assert!(normal_quantile(1.5).is_nan());
        // Symmetric.
        assert!((normal_quantile(0.3) + normal_quantile(0.7)).abs() < 1e-12);
    }

    #[test]
    fn the_expectation_of_exp_is_the_lognormal_mean() {
        // E[exp(m + sU)] = exp(m + s²/2).
        for (m, s) in [(0.0, 1.0), (4.0, 0.5), (-1.0, 2.0)] {
            let got = normal_expectation(m, s, f64::exp);
            let want = (m + s * s / 2.0).exp();
            // The grid's truncation at ±7 sd loses the normal tail beyond 7 − s.
            assert!((got / want - 1.0).abs() < 1e-6, "{m} {s}: {got} vs {want}");
        }
        assert_eq!(normal_expectation(2.0, 0.0, |x| x * x), 4.0);
    }
}
