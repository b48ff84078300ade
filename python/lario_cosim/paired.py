"""Paired comparisons of two strategies over the same cases (years, realizations, windows): the
statistics every study reports when it says that one strategy does better than another.

For the cases where both ran, d_i = a_i - b_i (an objective to minimise: d < 0 favours a):

- `differences`: the per-case d_i, in case order; a difference within `TIE_RELATIVE` of the
  larger of |a_i|, |b_i| (and 1) is a tie, d_i = 0: two runs that meet the same demand differ
  there by solver rounding (1e-6 m3/s deficits), not by what they did;
- the Wilcoxon signed-rank test of "the d_i are symmetric about 0" (two-sided; scipy.stats.
  wilcoxon with its default method: the exact null distribution for n <= 50 distinct non-zero
  differences, exhaustive permutations for n <= 13 with ties or zeros, the normal
  approximation otherwise; zero differences dropped, Wilcoxon's convention). With every d_i
  zero the p-value is 1; below 6 non-zero pairs no two-sided p-value can reach 0.05 (the
  smallest exact one is 2 / 2^n), which `min_p_value` states;
- a bootstrap 95 % interval of the mean difference: the percentile interval of the means of
  `BOOTSTRAP_DRAWS` resamples of the d_i with replacement, from a fixed seed (the same
  interval for the same differences);
- the win rate: wins (d_i < 0), ties (d_i = 0), losses; the rate wins / (wins + losses) with
  the two-sided 95 % Clopper-Pearson interval (ties carry no direction and are left out);
- Holm's step-down correction of the p-values of the pairs of one table (`holm`), so that a
  table of m comparisons keeps the family-wise error at 5 %;
- `required_pairs`: how many pairs a paired test needs to find a mean difference of the size
  seen, from the normal approximation of the paired t-test inflated by Wilcoxon's asymptotic
  relative efficiency 3/pi under normal differences (a power statement, not a test).

`compare` gathers them for one pair; `wins_test` says whether a comparison is a win of a at the
table's level after Holm (what a report may print in bold).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Two-sided level of the tests and the confidence of the intervals.
ALPHA = 0.05
#: Resamples of the bootstrap interval of the mean difference.
BOOTSTRAP_DRAWS = 10_000
#: The bootstrap's seed: a report is the same for the same differences.
BOOTSTRAP_SEED = 20_240_917
#: Differences below this share of the values compared are ties (module doc).
TIE_RELATIVE = 1e-6
#: Wilcoxon's asymptotic relative efficiency against the t-test under normal differences.
WILCOXON_EFFICIENCY = 3.0 / math.pi


def clopper_pearson(successes: int, trials: int, confidence: float = 1.0 - ALPHA) -> tuple[float, float]:
    """The two-sided Clopper-Pearson interval of a binomial proportion (exact, from the beta
    quantiles); (0, 1) for no trials. ValueError for counts that are not a proportion."""
    from scipy.stats import beta

    if trials < 0 or not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials (got {successes}, {trials})")
    if trials == 0:
        return 0.0, 1.0
    alpha = 1.0 - confidence
    low = 0.0 if successes == 0 else float(beta.ppf(alpha / 2, successes, trials - successes + 1))
    high = 1.0 if successes == trials else float(beta.ppf(1 - alpha / 2, successes + 1, trials - successes))
    return low, high


def differences(a: dict, b: dict) -> tuple[list, np.ndarray]:
    """The cases both `a` and `b` (case -> value) hold, in `a`'s order, and a - b on them. A
    non-finite value is an error naming the case, not a silent NaN."""
    cases = [case for case in a if case in b]
    for case in cases:
        if not (math.isfinite(a[case]) and math.isfinite(b[case])):
            raise ValueError(f"case {case!r}: a non-finite value ({a[case]}, {b[case]}) cannot be compared")
    d = np.array([float(a[c]) - float(b[c]) for c in cases])
    scale = np.array([max(abs(float(a[c])), abs(float(b[c])), 1.0) for c in cases])
    return cases, np.where(np.abs(d) <= TIE_RELATIVE * scale, 0.0, d)


def wilcoxon_p(d: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of the differences (module doc); 1 when every
    difference is zero, NaN for no pairs."""
    from scipy.stats import wilcoxon

    d = np.asarray(d, dtype=float)
    if d.size == 0:
        return float("nan")
    if not np.any(d != 0):
        return 1.0
    return float(wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)


def min_p_value(nonzero_pairs: int) -> float:
    """The smallest two-sided exact Wilcoxon p-value n non-zero pairs can give: 2 / 2^n."""
    return min(1.0, 2.0 / 2.0**nonzero_pairs) if nonzero_pairs > 0 else 1.0


def bootstrap_mean_interval(d: np.ndarray, confidence: float = 1.0 - ALPHA, draws: int = BOOTSTRAP_DRAWS,
                            seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """The percentile bootstrap interval of the mean of `d` (module doc); NaN for no pairs."""
    d = np.asarray(d, dtype=float)
    if d.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, d.size, size=(draws, d.size))].mean(axis=1)
    alpha = 1.0 - confidence
    low, high = np.quantile(means, [alpha / 2, 1 - alpha / 2])
    return float(low), float(high)


def holm(p_values: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given (NaN stays NaN and is not
    counted among the m tests)."""
    indexed = [(p, i) for i, p in enumerate(p_values) if not math.isnan(p)]
    adjusted = [float("nan")] * len(p_values)
    m = len(indexed)
    running = 0.0
    for rank, (p, i) in enumerate(sorted(indexed)):
        running = max(running, min(1.0, (m - rank) * p))
        adjusted[i] = running
    return adjusted


def required_pairs(d: np.ndarray, alpha: float = ALPHA, power: float = 0.8) -> float | None:
    """Pairs a two-sided paired test at `alpha` needs to detect the mean difference of `d`
    with `power` (module doc): ((z_{1-alpha/2} + z_power) sd / mean)^2 / (3/pi). None when the
    mean is zero or fewer than two pairs give no standard deviation."""
    from scipy.stats import norm

    d = np.asarray(d, dtype=float)
    if d.size < 2 or d.mean() == 0:
        return None
    sd = float(d.std(ddof=1))
    if sd == 0:
        return 1.0
    z = norm.ppf(1 - alpha / 2) + norm.ppf(power)
    return float((z * sd / abs(d.mean())) ** 2 / WILCOXON_EFFICIENCY)


@dataclass
class Comparison:
    """One paired comparison of run `a` against run `b` on one objective (lower is better)."""

    a: str
    b: str
    objective: str
    cases: list
    differences: np.ndarray
    p_value: float
    mean_interval: tuple[float, float]
    wins: int
    ties: int
    losses: int
    win_interval: tuple[float, float]
    required_pairs: float | None
    #: Holm-adjusted p-value within its table (`adjust`); None until adjusted.
    p_holm: float | None = None

    @property
    def n(self) -> int:
        return len(self.cases)

    @property
    def mean_difference(self) -> float:
        return float(self.differences.mean()) if self.n else float("nan")

    @property
    def win_rate(self) -> float:
        decided = self.wins + self.losses
        return self.wins / decided if decided else float("nan")

    def row(self) -> dict:
        return {"a": self.a, "b": self.b, "objective": self.objective, "n": self.n,
                "mean_difference": self.mean_difference, "ci_low": self.mean_interval[0],
                "ci_high": self.mean_interval[1], "wilcoxon_p": self.p_value, "holm_p": self.p_holm,
                "wins": self.wins, "ties": self.ties, "losses": self.losses, "win_rate": self.win_rate,
                "win_low": self.win_interval[0], "win_high": self.win_interval[1],
                "required_pairs": self.required_pairs,
                "differences": " ".join(f"{c}:{v:+.6g}" for c, v in zip(self.cases, self.differences))}


def compare(a_name: str, a: dict, b_name: str, b: dict, objective: str) -> Comparison:
    """The paired statistics of `a` against `b` (case -> value of `objective`, lower better)."""
    cases, d = differences(a, b)
    wins, ties = int((d < 0).sum()), int((d == 0).sum())
    losses = len(d) - wins - ties
    return Comparison(a_name, b_name, objective, cases, d, wilcoxon_p(d), bootstrap_mean_interval(d), wins, ties,
                      losses, clopper_pearson(wins, wins + losses), required_pairs(d))


def adjust(comparisons: list[Comparison]) -> list[Comparison]:
    """Sets Holm's adjusted p-value on each comparison of one table; returns them."""
    for comparison, p in zip(comparisons, holm([c.p_value for c in comparisons])):
        comparison.p_holm = p
    return comparisons


def wins_test(comparison: Comparison, alpha: float = ALPHA) -> str | None:
    """"a" or "b" when that run is better on every reading of the table: Holm-adjusted p below
    `alpha` and the bootstrap interval of the mean difference on its side of 0; else None."""
    p = comparison.p_holm if comparison.p_holm is not None else comparison.p_value
    if comparison.n == 0 or math.isnan(p) or p >= alpha:
        return None
    low, high = comparison.mean_interval
    if high < 0:
        return "a"
    if low > 0:
        return "b"
    return None


def markdown_table(comparisons: list[Comparison], label: str, case_name=str) -> list[str]:
    """One table of comparisons (one objective, Holm-adjusted together): mean difference a - b
    with its bootstrap interval, Wilcoxon p, Holm's p, wins / ties / losses of a with the win
    rate's Clopper-Pearson interval, the pairs a test would need for the difference seen, and
    the per-case differences (`case_name` shortens a case). A run is bold only where it wins
    (`wins_test`)."""
    lines = [f"### {label}", "", "a - b; negative: a lower, i.e. better.", "",
             "| a | b | n | mean a - b | 95 % bootstrap CI | Wilcoxon p | Holm p | a wins / ties / losses | "
             "win rate (95 % CP) | pairs needed | per case a - b |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in comparisons:
        winner = wins_test(c)
        a = f"**{c.a}**" if winner == "a" else c.a
        b = f"**{c.b}**" if winner == "b" else c.b
        needed = "–" if c.required_pairs is None else f"{math.ceil(c.required_pairs)}"
        rate = "–" if math.isnan(c.win_rate) else f"{c.win_rate:.2f}"
        holm_p = "–" if c.p_holm is None else f"{c.p_holm:.3g}"
        per_case = ", ".join(f"{case_name(case)}: {d:+.4g}" for case, d in zip(c.cases, c.differences))
        lines.append(f"| {a} | {b} | {c.n} | {c.mean_difference:+.4g} | [{c.mean_interval[0]:+.4g}, "
                     f"{c.mean_interval[1]:+.4g}] | {c.p_value:.3g} | {holm_p} | {c.wins} / {c.ties} / {c.losses} | "
                     f"{rate} [{c.win_interval[0]:.2f}, {c.win_interval[1]:.2f}] | {needed} | {per_case} |")
    if comparisons:
        smallest = min(min_p_value(int(np.count_nonzero(c.differences))) for c in comparisons)
        if smallest >= ALPHA:
            lines += ["", f"With these pairs no two-sided Wilcoxon p-value can be below {smallest:.3g} "
                          "(2 / 2^n for n non-zero differences): no test here can be won."]
    return lines
