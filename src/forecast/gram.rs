//! The normal equations of the model, ZᵀZ and Zᵀỹ, from sufficient statistics.
//!
//! The design matrix is `Z = [t, 1, (t−s_1)_+, …, (t−s_S)_+, X]` (p = 2+S+K columns; the
//! parameter vector is θ = (k, m, δ, β) in Prophet's order, spec §5.2). Z is never formed:
//! the t column is the ramp `(t − 0)_+`, so the S+1 ramps split the rows into S+1 segments
//! `[r_q, r_{q+1})` and every entry of ZᵀZ that touches a ramp is a sum over segments of
//! local moments about the segment origin `s_q`:
//!
//! `Σ_{i ≥ r_j} (t_i − s_j)(t_i − s_l) = Σ_{q ≥ max(j,l)} M2_q + (d_qj + d_ql) M1_q + d_qj d_ql M0_q`,
//! `d_qj = s_q − s_j ≥ 0`, `M_a = Σ_{i∈q} (t_i − s_q)^a`,
//!
//! a sum of non-negative terms (no cancellation). The moments cost O(N·K) per refit (the
//! scaled time and the changepoints move with every new row); the scale-free blocks XᵀX, Xᵀy,
//! Σx, Σy, Σy² are running totals updated in O(K²) per appended row. Assembly is O(p²·S).

use nalgebra::{DMatrix, DVector};

use super::scaling::Scales;

/// Running totals over the history rows that depend neither on the time scale nor on the
/// changepoints: XᵀX (upper triangle, row-major K×K), Xᵀy, Σx, Σy, Σy² (raw y).
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureTotals {
    width: usize,
    rows: usize,
    xtx_upper: Vec<f64>,
    xty: Vec<f64>,
    x_sum: Vec<f64>,
    y_sum: f64,
    yy: f64,
}

impl FeatureTotals {
    /// Totals of no rows, for `width` feature columns.
    pub fn new(width: usize) -> FeatureTotals {
        FeatureTotals {
            width,
            rows: 0,
            xtx_upper: vec![0.0; width * width],
            xty: vec![0.0; width],
            x_sum: vec![0.0; width],
            y_sum: 0.0,
            yy: 0.0,
        }
    }

    /// Totals of the rows of a row-major feature matrix and their values.
    pub fn of_rows(features: &[f64], values: &[f64], width: usize) -> FeatureTotals {
        let mut totals = FeatureTotals::new(width);
        for (row, &y) in values.iter().enumerate() {
            totals.add_row(&features[row * width..(row + 1) * width], y);
        }
        totals
    }

    /// Adds one row (its features `x` and raw value `y`).
    pub fn add_row(&mut self, x: &[f64], y: f64) {
        let w = self.width;
        for a in 0..w {
            let xa = x[a];
            let row = &mut self.xtx_upper[a * w..(a + 1) * w];
            for b in a..w {
                row[b] += xa * x[b];
            }
            self.xty[a] += xa * y;
            self.x_sum[a] += xa;
        }
        self.y_sum += y;
        self.yy += y * y;
        self.rows += 1;
    }

    /// Number of rows added.
    pub fn rows(&self) -> usize {
        self.rows
    }
}

/// The normal equations in scaled units: `gram = ZᵀZ`, `zty = Zᵀỹ`, `yty = ỹᵀỹ`, N rows.
#[derive(Debug, Clone)]
pub struct GramSystem {
    /// ZᵀZ, p×p.
    pub gram: DMatrix<f64>,
    /// Zᵀỹ, length p.
    pub zty: DVector<f64>,
    /// ỹᵀỹ.
    pub yty: f64,
    /// N.
    pub rows: usize,
}

/// Local moments of one segment of rows about its origin `s_q`.
#[derive(Debug, Clone)]
struct SegmentMoments {
    origin: f64,
    count: f64,
    m1: f64,
    m2: f64,
    y0: f64,
    y1: f64,
    x0: Vec<f64>,
    x1: Vec<f64>,
}

/// Assembles ZᵀZ and Zᵀỹ for the history (`times_s`, raw `values`, row-major `features` of
/// width `totals`'s), the scales and the changepoint rows (strictly increasing, ≥ 1).
pub fn assemble_gram(
    times_s: &[f64],
    values: &[f64],
    features: &[f64],
    totals: &FeatureTotals,
    changepoint_rows: &[usize],
    scales: &Scales,
) -> GramSystem {
    let width = totals.width;
    let n_ramps = changepoint_rows.len() + 1;
    let p = 2 + changepoint_rows.len() + width;
    let segments = segment_moments(times_s, values, features, width, changepoint_rows, scales);
    let inv_y = 1.0 / scales.y_scale;
    let ramp_col = |j: usize| if j == 0 { 0 } else { j + 1 };
    let mut gram = DMatrix::<f64>::zeros(p, p);
    let mut zty = DVector::<f64>::zeros(p);
    for j in 0..n_ramps {
        let s_j = segments[j].origin;
        // ramp j × ramp l (l ≥ j): segments from l on.
        for l in j..n_ramps {
            let s_l = segments[l].origin;
            let value: f64 = segments[l..]
                .iter()
                .map(|q| {
                    let (dj, dl) = (q.origin - s_j, q.origin - s_l);
                    q.m2 + (dj + dl) * q.m1 + dj * dl * q.count
                })
                .sum();
            gram[(ramp_col(j), ramp_col(l))] = value;
            gram[(ramp_col(l), ramp_col(j))] = value;
        }
        // ramp j × intercept, × features, × ỹ: segments from j on.
        let mut ones = 0.0;
        let mut with_y = 0.0;
        let mut with_x = vec![0.0; width];
        for q in &segments[j..] {
            let d = q.origin - s_j;
            ones += q.m1 + d * q.count;
            with_y += q.y1 + d * q.y0;
            for ((sum, x1), x0) in with_x.iter_mut().zip(&q.x1).zip(&q.x0) {
                *sum += x1 + d * x0;
            }
        }
        gram[(ramp_col(j), 1)] = ones;
        gram[(1, ramp_col(j))] = ones;
        for c in 0..width {
            gram[(ramp_col(j), 2 + n_ramps - 1 + c)] = with_x[c];
            gram[(2 + n_ramps - 1 + c, ramp_col(j))] = with_x[c];
        }
        zty[ramp_col(j)] = with_y * inv_y;
    }
    let x0 = 1 + n_ramps; // first feature column
    gram[(1, 1)] = totals.rows as f64;
    zty[1] = totals.y_sum * inv_y;
    for a in 0..width {
        gram[(1, x0 + a)] = totals.x_sum[a];
        gram[(x0 + a, 1)] = totals.x_sum[a];
        zty[x0 + a] = totals.xty[a] * inv_y;
        for b in a..width {
            let v = totals.xtx_upper[a * width + b];
            gram[(x0 + a, x0 + b)] = v;
            gram[(x0 + b, x0 + a)] = v;
        }
    }
    GramSystem {
        gram,
        zty,
        yty: totals.yy * inv_y * inv_y,
        rows: totals.rows,
    }
}

/// Moments of the S+1 segments `[r_q, r_{q+1})` (r_0 = 0) about their first row's scaled time.
fn segment_moments(
    times_s: &[f64],
    values: &[f64],
    features: &[f64],
    width: usize,
    changepoint_rows: &[usize],
    scales: &Scales,
) -> Vec<SegmentMoments> {
    let n = times_s.len();
    let mut bounds = Vec::with_capacity(changepoint_rows.len() + 2);
    bounds.push(0);
    bounds.extend_from_slice(changepoint_rows);
    bounds.push(n);
    bounds
        .windows(2)
        .map(|w| {
            let origin = scales.scaled_time(times_s[w[0]]);
            let mut seg = SegmentMoments {
                origin,
                count: (w[1] - w[0]) as f64,
                m1: 0.0,
                m2: 0.0,
                y0: 0.0,
                y1: 0.0,
                x0: vec![0.0; width],
                x1: vec![0.0; width],
            };
            for i in w[0]..w[1] {
                let u = scales.scaled_time(times_s[i]) - origin;
                let y = values[i];
                seg.m1 += u;
                seg.m2 += u * u;
                seg.y0 += y;
                seg.y1 += u * y;
                let x = &features[i * width..(i + 1) * width];
                for ((x0, x1), &xc) in seg.x0.iter_mut().zip(seg.x1.iter_mut()).zip(x) {
                    *x0 += xc;
                    *x1 += u * xc;
                }
            }
            seg
        })
        .collect()
}

/// The design matrix Z itself (N×p), for checks: `[t, 1, (t−s_j)_+, X]`.
pub fn design_matrix(
    times_s: &[f64],
    features: &[f64],
    width: usize,
    changepoints_t: &[f64],
    scales: &Scales,
) -> DMatrix<f64> {
    let s = changepoints_t.len();
    DMatrix::from_fn(times_s.len(), 2 + s + width, |i, c| {
        let t = scales.scaled_time(times_s[i]);
        match c {
            0 => t,
            1 => 1.0,
            c if c < 2 + s => (t - changepoints_t[c - 2]).max(0.0),
            c => features[i * width + c - 2 - s],
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::forecast::changepoints::changepoint_rows;
    use crate::forecast::features::{choose_seasonalities, feature_rows, SeasonalityChoice};

    #[test]
    fn sufficient_statistics_equal_the_explicit_gram() {
        // Irregular hourly times over ~40 days, values with a trend and noise-like wiggle.
        let times: Vec<f64> = (0..1000)
            .map(|i| 1.0e9 + 3600.0 * i as f64 + if i % 7 == 3 { 1800.0 } else { 0.0 })
            .collect();
        let values: Vec<f64> = (0..1000)
            .map(|i| 50.0 + 0.1 * i as f64 + ((i * 37) % 11) as f64)
            .collect();
        let seas = choose_seasonalities(
            times[999] - times[0],
            1800.0,
            [SeasonalityChoice::Auto; 3],
            10.0,
        );
        let width = 14;
        let features = feature_rows(&times, &seas);
        let scales = Scales::of_history(&times, &values);
        let rows = changepoint_rows(times.len(), 25, 0.8);
        let cps: Vec<f64> = rows.iter().map(|&r| scales.scaled_time(times[r])).collect();
        let totals = FeatureTotals::of_rows(&features, &values, width);
        let system = assemble_gram(&times, &values, &features, &totals, &rows, &scales);
        let z = design_matrix(&times, &features, width, &cps, &scales);
        let y = DVector::from_iterator(values.len(), values.iter().map(|v| v / scales.y_scale));
        let want = z.transpose() * &z;
        for i in 0..want.nrows() {
            for j in 0..want.ncols() {
                // f64 summation of 1000 terms: relative error ~1e-13 of the row norms.
                let tol = 1e-11 * (want[(i, i)] * want[(j, j)]).sqrt();
                assert!(
                    (system.gram[(i, j)] - want[(i, j)]).abs() <= tol,
                    "G[{i},{j}]"
                );
            }
        }
        let zty = z.transpose() * &y;
        assert!((system.zty - zty).amax() < 1e-11 * y.norm() * z.norm());
        assert!((system.yty - y.norm_squared()).abs() < 1e-12 * system.yty);
    }
}
