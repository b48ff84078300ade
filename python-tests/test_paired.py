"""The paired statistics (lario_cosim.paired) against values worked out independently: the
Wilcoxon p-value against an exhaustive enumeration of the sign flips and a published example,
Holm's correction against its textbook steps, Clopper-Pearson against its closed forms, the
bootstrap interval against the normal interval of a large sample, and the bold rule."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from lario_cosim import paired


def _exact_two_sided_p(d: np.ndarray) -> float:
    """P(T <= t_obs) doubled over every assignment of signs to the ranks of |d| (distinct,
    non-zero differences): the signed-rank test's exact null distribution, by enumeration."""
    ranks = np.argsort(np.argsort(np.abs(d))) + 1
    t_plus = ranks[d > 0].sum()
    t = min(t_plus, ranks.sum() - t_plus)
    count = 0
    total = 0
    for signs in itertools.product((0, 1), repeat=len(d)):
        s = int(np.dot(signs, ranks))
        count += min(s, ranks.sum() - s) <= t
        total += 1
    return min(1.0, count / total)


def test_wilcoxon_matches_the_exhaustive_enumeration():
    rng = np.random.default_rng(4)
    for n in (3, 6, 9, 12):
        d = rng.normal(0.4, 1.0, n)
        assert paired.wilcoxon_p(d) == pytest.approx(_exact_two_sided_p(d), rel=1e-12), n


def test_wilcoxon_on_a_published_example():
    # Darwin's Zea mays differences (cross- minus self-fertilised heights, eighths of an inch),
    # the example of scipy.stats.wilcoxon's documentation, where the exact two-sided p-value is
    # 0.041259765625 (= 1352 / 32768 by enumeration of the 2^15 sign assignments).
    d = np.array([6, 8, 14, 16, 23, 24, 28, 29, 41, -48, 49, 56, 60, -67, 75], dtype=float)
    assert paired.wilcoxon_p(d) == pytest.approx(0.041259765625, rel=1e-12)
    assert paired.wilcoxon_p(d) == pytest.approx(_exact_two_sided_p(d), rel=1e-12)


def test_no_difference_is_p_one_and_few_pairs_cannot_reach_five_percent():
    assert paired.wilcoxon_p(np.zeros(7)) == 1.0
    assert math.isnan(paired.wilcoxon_p(np.array([])))
    # Three pairs all one way: the smallest two-sided p-value, 2 / 2^3.
    assert paired.wilcoxon_p(np.array([-1.0, -2.0, -3.0])) == pytest.approx(0.25)
    assert paired.min_p_value(3) == 0.25 and paired.min_p_value(6) == pytest.approx(0.03125)


def test_holm_follows_its_step_down_rule():
    # m = 4: sorted p 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04, made
    # monotone: 0.02, 0.03, 0.06, 0.06; returned in the order given.
    assert paired.holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert paired.holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    adjusted = paired.holm([0.01, float("nan"), 0.02])
    assert adjusted[0] == pytest.approx(0.02) and math.isnan(adjusted[1]) and adjusted[2] == pytest.approx(0.02)


def test_clopper_pearson_matches_the_closed_forms():
    low, high = paired.clopper_pearson(0, 20)
    assert low == 0 and high == pytest.approx(1 - 0.025 ** (1 / 20))
    low, high = paired.clopper_pearson(20, 20)
    assert high == 1 and low == pytest.approx(0.025 ** (1 / 20))
    # One success in one trial: [alpha/2, 1].
    assert paired.clopper_pearson(1, 1) == pytest.approx((0.025, 1.0))
    assert paired.clopper_pearson(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        paired.clopper_pearson(3, 2)


def test_the_bootstrap_interval_is_the_normal_one_for_a_large_sample_and_exact_for_a_constant():
    rng = np.random.default_rng(9)
    d = rng.normal(2.0, 3.0, 2000)
    low, high = paired.bootstrap_mean_interval(d)
    half = 1.959964 * d.std(ddof=1) / math.sqrt(d.size)
    assert low == pytest.approx(d.mean() - half, abs=0.1 * half)
    assert high == pytest.approx(d.mean() + half, abs=0.1 * half)
    assert paired.bootstrap_mean_interval(np.full(5, -1.5)) == (-1.5, -1.5)
    # The same differences give the same interval (a fixed seed).
    assert paired.bootstrap_mean_interval(d[:30]) == paired.bootstrap_mean_interval(d[:30])


def test_compare_pairs_cases_counts_wins_and_treats_rounding_as_ties():
    a = {"2007": 10.0, "2009": 5.0, "2010": 7.0, "1950": 3.0}
    b = {"2007": 12.0, "2009": 5.0 + 1e-9, "2010": 6.0}
    c = paired.compare("scenario", a, "twin", b, "squared_deficit")
    assert c.cases == ["2007", "2009", "2010"]
    assert list(c.differences) == [-2.0, 0.0, 1.0]
    assert (c.wins, c.ties, c.losses) == (1, 1, 1)
    assert c.win_rate == 0.5 and c.win_interval == paired.clopper_pearson(1, 2)
    assert c.mean_difference == pytest.approx(-1 / 3)
    with pytest.raises(ValueError, match="2009"):
        paired.compare("a", {"2009": float("nan")}, "b", {"2009": 1.0}, "x")


def test_only_a_holm_significant_difference_with_its_interval_aside_zero_is_a_win():
    rng = np.random.default_rng(2)
    better = {str(i): v for i, v in enumerate(rng.normal(10, 1, 30))}
    worse = {k: v + 1.0 + rng.normal(0, 0.2) for k, v in better.items()}
    same = {k: v + rng.normal(0, 1) for k, v in better.items()}
    table = paired.adjust([paired.compare("a", better, "b", worse, "x"), paired.compare("a", better, "c", same, "x")])
    assert table[0].p_holm < 0.05 and paired.wins_test(table[0]) == "a"
    assert paired.wins_test(paired.adjust([paired.compare("b", worse, "a", better, "x")])[0]) == "b"
    assert paired.wins_test(table[1]) is None
    assert table[0].required_pairs is not None and table[0].required_pairs < 30


def test_required_pairs_follows_the_normal_approximation():
    # mean 1, sd 2: ((1.96 + 0.8416) * 2 / 1)^2 = 31.4, over 3/pi: 32.9 pairs.
    d = np.array([-1.0, 3.0] * 10)
    sd = d.std(ddof=1)
    expected = ((1.959964 + 0.841621) * sd / 1.0) ** 2 / (3 / math.pi)
    assert paired.required_pairs(d) == pytest.approx(expected, rel=1e-5)
    assert paired.required_pairs(np.array([1.0])) is None
    assert paired.required_pairs(np.array([1.0, -1.0])) is None
