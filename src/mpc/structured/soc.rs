//! Second-order-cone kernels on one cone block `x = (x₀, x₁) ∈ R × R^n`.
//!
//! Notation (standard for symmetric-cone interior-point methods; see e.g. L. Vandenberghe,
//! "The CVXOPT linear and quadratic cone program solvers", 2010, §4 for the SOC formulas):
//!
//! - `Q = {x : x₀ ≥ ‖x₁‖}`, `J = diag(1, −I)`, `‖x‖_J² = xᵀJx = x₀² − ‖x₁‖²`.
//! - Jordan product `x ∘ y = (xᵀy, x₀y₁ + y₀x₁)`, identity `e = (1, 0)`.
//! - Nesterov–Todd scaling `W = β(2vvᵀ − J)` with `vᵀJv = 1`, `v₀ > 0`, `β > 0`, chosen so that
//!   `W z = W⁻¹ s =: λ`. Then `W⁻¹ = (1/β)(2ṽṽᵀ − J)` with `ṽ = Jv`.
//!
//! Every operation is `O(n)`: `W`, `W⁻¹` and `W⁻² = (WᵀW)⁻¹` act on a vector through the
//! two scalars `y₀` and `v₁ᵀy₁`. The functions never panic on numerical trouble; the ones
//! that can fail return `None` (a point not strictly inside the cone).
//!
//! The IPM evaluates these formulas for all cones at once in fused passes over its
//! struct-of-arrays layout (`ipm::Workspace`); the one-cone kernels here remain the tested
//! reference those passes are checked against (`ipm` tests), hence unused outside tests.
#![cfg_attr(not(test), allow(dead_code))]

/// `x₀² − ‖x₁‖²`, computed as `(x₀ − ‖x₁‖)(x₀ + ‖x₁‖)` to keep relative accuracy near the
/// boundary. Positive exactly when `x` is strictly inside `Q`.
#[inline]
pub(crate) fn jnorm2(x: &[f64]) -> f64 {
    let n1 = dot(&x[1..], &x[1..]).sqrt();
    (x[0] - n1) * (x[0] + n1)
}

/// Dot product (four partial sums, so the compiler can vectorise it).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for j in 0..4 {
            acc[j] += x[j] * y[j];
        }
    }
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Nesterov–Todd scaling point of a strictly interior pair `(s, z)`.
///
/// Computes (normalised vectors `s̄ = s/‖s‖_J`, `z̄ = z/‖z‖_J`)
/// `γ = √((1 + s̄ᵀz̄)/2)`, `w̄ = (s̄ + Jz̄)/(2γ)`, `β = (‖s‖_J/‖z‖_J)^{1/2}`,
/// and `v = (w̄ + e)/√(2(w̄₀ + 1))`, so that `W = β(2vvᵀ − J)` satisfies `W z = W⁻¹ s`.
/// Writes `v` into `v` and returns `β`, or `None` if `s` or `z` is not strictly interior.
pub(crate) fn nt_scaling(s: &[f64], z: &[f64], v: &mut [f64]) -> Option<f64> {
    let sres = jnorm2(s);
    let zres = jnorm2(z);
    if !(sres > 0.0 && zres > 0.0 && s[0] > 0.0 && z[0] > 0.0) {
        return None;
    }
    let sn = sres.sqrt();
    let zn = zres.sqrt();
    // s̄ᵀz̄
    let sz = dot(s, z) / (sn * zn);
    let gamma = ((1.0 + sz) * 0.5).max(0.0).sqrt();
    if !(gamma > 0.0) || !gamma.is_finite() {
        return None;
    }
    // w̄₀ = (s̄₀ + z̄₀)/(2γ); w̄₁ = (s̄₁ − z̄₁)/(2γ)
    let w0 = (s[0] / sn + z[0] / zn) / (2.0 * gamma);
    let scale = 1.0 / (2.0 * (w0 + 1.0)).sqrt() / (2.0 * gamma);
    v[0] = (w0 + 1.0) / (2.0 * (w0 + 1.0)).sqrt();
    for i in 1..v.len() {
        v[i] = (s[i] / sn - z[i] / zn) * scale;
    }
    let beta = (sn / zn).sqrt();
    if beta.is_finite() && v[0].is_finite() {
        Some(beta)
    } else {
        None
    }
}

/// `out = W y = β(2v(vᵀy) − Jy)`.
#[inline]
pub(crate) fn w_apply(beta: f64, v: &[f64], y: &[f64], out: &mut [f64]) {
    let vy = v[0] * y[0] + dot(&v[1..], &y[1..]);
    out[0] = beta * (2.0 * v[0] * vy - y[0]);
    let c = 2.0 * vy;
    for i in 1..y.len() {
        out[i] = beta * (c * v[i] + y[i]);
    }
}

/// `out = W⁻¹ y = (1/β)(2ṽ(ṽᵀy) − Jy)`, `ṽ = Jv = (v₀, −v₁)`.
#[inline]
pub(crate) fn winv_apply(beta: f64, v: &[f64], y: &[f64], out: &mut [f64]) {
    let vty = v[0] * y[0] - dot(&v[1..], &y[1..]);
    let ib = 1.0 / beta;
    out[0] = ib * (2.0 * v[0] * vty - y[0]);
    let c = -2.0 * vty;
    for i in 1..y.len() {
        out[i] = ib * (c * v[i] + y[i]);
    }
}

/// The scalars of `W⁻² y = (1/β²)(2ṽṽᵀ − J)² y` in the form
/// `W⁻² y = (1/β²)·(r₀, y₁ + c₁ v₁)`: returns `(r₀, c₁)` given `y₀` and `p = v₁ᵀy₁`.
///
/// Derivation: `(2ṽṽᵀ − J)² = I + 4‖ṽ‖²ṽṽᵀ − 2(ṽvᵀ + vṽᵀ)`, with `ṽᵀy = v₀y₀ − p`,
/// `vᵀy = v₀y₀ + p` and `‖ṽ‖² = v₀² + ‖v₁‖²`.
#[inline]
pub(crate) fn hinv_coeffs(v0: f64, a: f64, y0: f64, p: f64) -> (f64, f64) {
    let n2 = v0 * v0 + a;
    let vty = v0 * y0 - p;
    let r0 = y0 + 4.0 * n2 * v0 * vty - 4.0 * v0 * v0 * y0;
    let c1 = -4.0 * n2 * vty + 4.0 * p;
    (r0, c1)
}

/// `out = W⁻² y`, with `a = ‖v₁‖²`.
#[inline]
pub(crate) fn hinv_apply(beta: f64, v: &[f64], a: f64, y: &[f64], out: &mut [f64]) {
    let p = dot(&v[1..], &y[1..]);
    let (r0, c1) = hinv_coeffs(v[0], a, y[0], p);
    let ib2 = 1.0 / (beta * beta);
    out[0] = ib2 * r0;
    for i in 1..y.len() {
        out[i] = ib2 * (y[i] + c1 * v[i]);
    }
}

/// `out = x ∘ y = (xᵀy, x₀y₁ + y₀x₁)`.
#[inline]
pub(crate) fn jordan_prod(x: &[f64], y: &[f64], out: &mut [f64]) {
    out[0] = dot(x, y);
    for i in 1..x.len() {
        out[i] = x[0] * y[i] + y[0] * x[i];
    }
}

/// `out = λ ⧵ y`, the solution of `λ ∘ out = y` (λ strictly interior):
/// `out₀ = (λ₀y₀ − λ₁ᵀy₁)/‖λ‖_J²`, `out₁ = (y₁ − out₀λ₁)/λ₀`.
#[inline]
pub(crate) fn jordan_div(lam: &[f64], y: &[f64], out: &mut [f64]) {
    let den = jnorm2(lam);
    let o0 = (lam[0] * y[0] - dot(&lam[1..], &y[1..])) / den;
    out[0] = o0;
    let il = 1.0 / lam[0];
    for i in 1..y.len() {
        out[i] = (y[i] - o0 * lam[i]) * il;
    }
}

/// The largest `α ≥ 0` with `x + αd ∈ Q` for `x` strictly interior (`f64::INFINITY` when
/// unbounded). Uses the hyperbolic rotation that maps `x̄ = x/‖x‖_J` to `e`:
/// `d′₀ = x̄ᵀJd`, `d′₁ = d₁ − x̄₁(d₀ + d′₀)/(1 + x̄₀)`, then `e + (α/‖x‖_J) d′ ∈ Q` iff
/// `α ≤ ‖x‖_J / (‖d′₁‖ − d′₀)`. Returns 0 if `x` is not strictly interior.
pub(crate) fn max_step(x: &[f64], d: &[f64]) -> f64 {
    max_step_scalars(
        x[0],
        dot(&x[1..], &x[1..]),
        dot(&x[1..], &d[1..]),
        d[0],
        dot(&d[1..], &d[1..]),
    )
}

/// [`max_step`] from the scalars it needs: `x₀`, `‖x₁‖²`, `x₁ᵀd₁`, `d₀`, `‖d₁‖²` (so that a
/// caller holding many cones can compute the dot products in one fused pass).
#[inline]
pub(crate) fn max_step_scalars(x0_raw: f64, xx_raw: f64, xd_raw: f64, d0: f64, dd: f64) -> f64 {
    let n1 = xx_raw.sqrt();
    let xr = (x0_raw - n1) * (x0_raw + n1);
    if !(xr > 0.0) || !(x0_raw > 0.0) {
        return 0.0;
    }
    let xn = xr.sqrt();
    let x0 = x0_raw / xn;
    let xd = xd_raw / xn;
    let xx = xx_raw / (xn * xn);
    let dp0 = x0 * d0 - xd;
    let theta = (d0 + dp0) / (1.0 + x0);
    let dp1 = (dd - 2.0 * theta * xd + theta * theta * xx).max(0.0).sqrt();
    let den = dp1 - dp0;
    if den > 0.0 {
        xn / den
    } else {
        f64::INFINITY
    }
}

/// [`max_step_scalars`] without branches (the same value for every input), so that a loop
/// over a tile of cones compiles to vector square roots and divisions.
#[inline(always)]
pub(crate) fn max_step_scalars_branchless(
    x0_raw: f64,
    xx_raw: f64,
    xd_raw: f64,
    d0: f64,
    dd: f64,
) -> f64 {
    let n1 = xx_raw.sqrt();
    let xr = (x0_raw - n1) * (x0_raw + n1);
    let interior = xr > 0.0 && x0_raw > 0.0;
    let xn = xr.sqrt();
    let x0 = x0_raw / xn;
    let xd = xd_raw / xn;
    let xx = xx_raw / (xn * xn);
    let dp0 = x0 * d0 - xd;
    let theta = (d0 + dp0) / (1.0 + x0);
    let dp1 = (dd - 2.0 * theta * xd + theta * theta * xx).max(0.0).sqrt();
    let den = dp1 - dp0;
    let step = if den > 0.0 { xn / den } else { f64::INFINITY };
    if interior {
        step
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn interior(seed: u64, n: usize) -> Vec<f64> {
        // Small deterministic generator, enough for kernel tests.
        let mut x = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut v: Vec<f64> = (0..n).map(|_| next()).collect();
        let norm = dot(&v[1..], &v[1..]).sqrt();
        v[0] = norm + 0.1 + next().abs();
        v
    }

    #[test]
    fn nt_scaling_maps_z_and_s_to_the_same_point() {
        for seed in 0..20 {
            let s = interior(seed, 7);
            let z = interior(seed + 100, 7);
            let mut v = vec![0.0; 7];
            let beta = nt_scaling(&s, &z, &mut v).expect("interior");
            // vᵀJv = 1
            assert!((jnorm2(&v) - 1.0).abs() < 1e-12);
            let mut wz = vec![0.0; 7];
            let mut wis = vec![0.0; 7];
            w_apply(beta, &v, &z, &mut wz);
            winv_apply(beta, &v, &s, &mut wis);
            for i in 0..7 {
                assert!(
                    (wz[i] - wis[i]).abs() < 1e-10 * (1.0 + wz[i].abs()),
                    "{wz:?} {wis:?}"
                );
            }
            // W W⁻¹ y = y and W⁻² y = W⁻¹W⁻¹y
            let y = interior(seed + 200, 7);
            let mut t = vec![0.0; 7];
            let mut back = vec![0.0; 7];
            winv_apply(beta, &v, &y, &mut t);
            w_apply(beta, &v, &t, &mut back);
            let mut t2 = vec![0.0; 7];
            winv_apply(beta, &v, &t, &mut t2);
            let a = dot(&v[1..], &v[1..]);
            let mut h = vec![0.0; 7];
            hinv_apply(beta, &v, a, &y, &mut h);
            for i in 0..7 {
                assert!((back[i] - y[i]).abs() < 1e-10 * (1.0 + y[i].abs()));
                assert!((h[i] - t2[i]).abs() < 1e-10 * (1.0 + t2[i].abs()));
            }
        }
    }

    #[test]
    fn jordan_division_inverts_the_product() {
        let lam = interior(3, 5);
        let y = interior(4, 5);
        let mut p = vec![0.0; 5];
        let mut back = vec![0.0; 5];
        jordan_prod(&lam, &y, &mut p);
        jordan_div(&lam, &p, &mut back);
        for i in 0..5 {
            assert!((back[i] - y[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn branchless_max_step_equals_the_branching_one() {
        let mut seed = 77u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 4.0 - 2.0
        };
        for _ in 0..2000 {
            // Interior and non-interior points, directions into and out of the cone.
            let (x0, xx, xd, d0, dd) = (next(), next().abs(), next(), next(), next().abs());
            let a = max_step_scalars(x0, xx, xd, d0, dd);
            let b = max_step_scalars_branchless(x0, xx, xd, d0, dd);
            assert!(a == b || (a.is_nan() && b.is_nan()), "{a} vs {b}");
        }
    }

    #[test]
    fn max_step_lands_on_the_boundary() {
        for seed in 0..20 {
            let x = interior(seed, 6);
            let d: Vec<f64> = interior(seed + 50, 6).iter().map(|v| -3.0 * v).collect();
            let a = max_step(&x, &d);
            assert!(a.is_finite() && a > 0.0);
            let p: Vec<f64> = x.iter().zip(&d).map(|(x, d)| x + a * d).collect();
            let n1 = dot(&p[1..], &p[1..]).sqrt();
            assert!((p[0] - n1).abs() < 1e-9 * (1.0 + n1), "{} {}", p[0], n1);
            assert!(p[0] >= -1e-12);
            // A direction into the cone is unbounded.
            let inward = interior(seed + 70, 6);
            assert_eq!(max_step(&x, &inward), f64::INFINITY);
        }
    }
}
