//! The dense Cholesky factorisation of the reduced `H×H` systems, with a deadline.
//!
//! It is the one stage of an iteration whose work grows as `H³` (`H³/3` multiply-adds: about
//! 2·10¹¹ at the documented maximum H = 8760, minutes of one core), so a time limit checked
//! only between iterations or stages would not be honoured at long horizons. This is the
//! left-looking ("gaxpy") column Cholesky (Golub & Van Loan, *Matrix Computations*, §4.2):
//! column j is updated by the `j` columns to its left, its diagonal square-rooted and the rest
//! divided by it, with nalgebra's column operations; it performs the same
//! floating-point operations in the same order as `nalgebra::Cholesky::new`, so the factor is
//! the same to the bit (`the_factor_is_nalgebras_to_the_bit` below), and checks the deadline
//! before each column from [`CHECKED_FROM`] rows on.

use std::time::Instant;

use nalgebra::{Cholesky, ComplexField, DMatrix, Dyn};

/// From this size on the deadline is checked before every column. Below it a whole
/// factorisation takes at most `CHECKED_FROM³/3` ≈ 5.6·10⁶ multiply-adds (a few ms), less
/// than one pass over the cones of a large problem, which is not interrupted either.
pub(super) const CHECKED_FROM: usize = 256;

/// How [`factor_until`] ended.
pub(super) enum Outcome {
    /// The factor (lower triangle; the strict upper triangle holds the input).
    Factor(Cholesky<f64, Dyn>),
    /// A pivot was zero, negative or not a number.
    NotPositiveDefinite,
    /// The deadline passed before the factorisation finished.
    OutOfTime,
}

/// Factorises the symmetric `matrix` (its lower triangle is read), stopping at `deadline`.
pub(super) fn factor_until(mut matrix: DMatrix<f64>, deadline: Option<Instant>) -> Outcome {
    let n = matrix.nrows();
    debug_assert_eq!(n, matrix.ncols());
    let checked = deadline.filter(|_| n >= CHECKED_FROM);
    for j in 0..n {
        if checked.is_some_and(|d| Instant::now() > d) {
            return Outcome::OutOfTime;
        }
        for k in 0..j {
            let factor = -matrix[(j, k)];
            let (mut col_j, col_k) = matrix.columns_range_pair_mut(j, k);
            let mut col_j = col_j.rows_range_mut(j..);
            let col_k = col_k.rows_range(j..);
            col_j.axpy(factor, &col_k, 1.0);
        }
        let diag = matrix[(j, j)];
        let Some(root) = (diag != 0.0).then(|| diag.try_sqrt()).flatten() else {
            return Outcome::NotPositiveDefinite;
        };
        matrix[(j, j)] = root;
        let mut below = matrix.view_range_mut(j + 1.., j);
        below /= root;
    }
    Outcome::Factor(Cholesky::pack_dirty(matrix))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    /// A random symmetric positive definite matrix (A Aᵀ + n I), reproducible.
    fn spd(n: usize, seed: u64) -> DMatrix<f64> {
        let mut state = seed;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let a = DMatrix::from_fn(n, n, |_, _| next());
        &a * a.transpose() + DMatrix::identity(n, n) * n as f64
    }

    #[test]
    fn the_factor_is_nalgebras_to_the_bit() {
        for (n, seed) in [(1, 1), (2, 2), (7, 3), (24, 4), (61, 5), (300, 6)] {
            let m = spd(n, seed);
            let reference = Cholesky::new(m.clone()).expect("positive definite");
            let Outcome::Factor(ours) = factor_until(m, None) else {
                panic!("n = {n}: not factorised");
            };
            let (a, b) = (reference.l(), ours.l());
            let bits = |m: &DMatrix<f64>| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "n = {n}");
        }
    }

    #[test]
    fn not_positive_definite_is_refused_like_nalgebra() {
        for m in [
            DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]),
            DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]),
            DMatrix::from_row_slice(2, 2, &[f64::NAN, 0.0, 0.0, 1.0]),
        ] {
            assert!(Cholesky::new(m.clone()).is_none());
            assert!(matches!(
                factor_until(m, None),
                Outcome::NotPositiveDefinite
            ));
        }
    }

    /// A deadline already passed stops a large factorisation at its first column; a small one
    /// is not interrupted.
    #[test]
    fn a_passed_deadline_stops_a_large_factorisation() {
        let past = Instant::now()
            .checked_sub(Duration::from_millis(1))
            .unwrap_or_else(Instant::now);
        assert!(matches!(
            factor_until(spd(CHECKED_FROM, 7), Some(past)),
            Outcome::OutOfTime
        ));
        assert!(matches!(
            factor_until(spd(CHECKED_FROM - 1, 8), Some(past)),
            Outcome::Factor(_)
        ));
    }
}
