//! Placement of the potential changepoints (spec §3, `set_changepoints`).

/// Row indices of the changepoints of an `n_rows` history: `n` evenly spaced rows in the first
/// `changepoint_range` of the rows, `round_half_even(j·(h−1)/n)` for j = 1..n with
/// `h = floor(n_rows · changepoint_range)`; `n` is cut to `h − 1` for short histories
/// (numpy `linspace(0, h−1, n+1).round()` without its first element). Empty if none fit.
pub fn changepoint_rows(
    n_rows: usize,
    n_changepoints: usize,
    changepoint_range: f64,
) -> Vec<usize> {
    let hist_size = (n_rows as f64 * changepoint_range).floor() as usize;
    let n = n_changepoints.min(hist_size.saturating_sub(1));
    if n == 0 {
        return Vec::new();
    }
    let last = (hist_size - 1) as f64;
    (1..=n)
        .map(|j| linspace_point(last, n, j).round_ties_even() as usize)
        .collect()
}

/// The j-th of n+1 evenly spaced points from 0 to `last`, computed as numpy's `linspace`
/// (`j·step`, the last point exactly `last`).
fn linspace_point(last: f64, n: usize, j: usize) -> f64 {
    if j == n {
        last
    } else {
        j as f64 * (last / n as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_year_hourly_matches_the_spec() {
        // prophet-model.md §3, verified against prophet 1.5.0.
        let want = [
            280, 561, 841, 1121, 1401, 1682, 1962, 2242, 2523, 2803, 3083, 3363, 3644, 3924, 4204,
            4484, 4765, 5045, 5325, 5606, 5886, 6166, 6446, 6727, 7007,
        ];
        assert_eq!(changepoint_rows(8760, 25, 0.8), want);
    }

    #[test]
    fn short_histories_get_fewer() {
        assert_eq!(changepoint_rows(2, 25, 0.8), Vec::<usize>::new());
        assert_eq!(changepoint_rows(10, 25, 0.8), vec![1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(changepoint_rows(32, 25, 0.8).len(), 24);
        assert_eq!(changepoint_rows(33, 25, 0.8).len(), 25);
    }
}
