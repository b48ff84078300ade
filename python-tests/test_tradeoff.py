"""The trade-off study (lario_cosim.tradeoff): a few hours of closed loop per (ε, mode) on the
paper's case, and the table's columns checked against the time series they come from."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from lario_cosim import cli, defaults, tradeoff

HOURS = 4
EPSILONS = (0.1, 0.2)
MODES = ("none", "scenario")


@pytest.fixture(scope="module")
def study(tmp_path_factory, controller_fmu, reservoir_fmu):
    out = tmp_path_factory.mktemp("tradeoff")
    horizon = int(defaults.start_value(controller_fmu, "horizon"))
    cases = tradeoff.study_cases(["paper"], HOURS, horizon, reservoir_fmu)
    # 200 fresh scenarios keep the per-step check quick; it is still computed and averaged.
    rows = tradeoff.run_study(cases, EPSILONS, MODES, HOURS, out, controller_fmu, reservoir_fmu,
                              {"test_scenarios": 200}, progress=False)
    return out, rows


def _series(path):
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        data = list(reader)
    return {name: np.array([float(r[name]) for r in data]) for name in data[0]}


def test_the_table_has_one_row_per_epsilon_and_mode(study):
    out, rows = study
    assert sorted((r["epsilon"], r["mode"]) for r in rows) == sorted((e, m) for e in EPSILONS for m in MODES)
    written = tradeoff.read_csv(out / "tradeoff.csv")
    assert [(r["epsilon"], r["mode"]) for r in written] == [(r["epsilon"], r["mode"]) for r in rows]
    assert (out / "tradeoff.png").stat().st_size > 0
    table = (out / "tradeoff.md").read_text()
    assert sum(line.startswith("| paper-2000 |") for line in table.splitlines()) == len(rows)


def test_frequencies_come_from_the_time_series(study, controller_fmu):
    out, rows = study
    dry_level = defaults.dry_level_m(controller_fmu)
    for row in rows:
        series = _series(out / "runs" / f"paper-2000__eps{row['epsilon']:g}__{row['mode']}.csv")
        assert len(series["level_m"]) == HOURS == row["hours"]
        assert row["dry_frequency"] == pytest.approx(np.mean(series["level_m"] < dry_level))
        assert row["dry_frequency_over_1mm"] == pytest.approx(np.mean(dry_level - series["level_m"] > 1e-3))
        # The true future was fed at every step, so the plan's realized minimum is known at each.
        assert np.isfinite(series["external_min_level_m"]).all()
        assert row["horizon_violations"] == int((series["external_min_level_m"] < dry_level).sum())
        assert row["horizon_violation_low"] <= row["horizon_violation_frequency"] <= row["horizon_violation_high"]
        assert row["cumulative_cost"] == pytest.approx(row["dry_cost"] + row["demand_cost"])


def test_k_follows_from_epsilon_and_the_scenario_mode_reports_its_guarantee(study):
    _, rows = study
    k = {(r["epsilon"], r["mode"]): r["scenarios_used"] for r in rows}
    # scenario_count = 0: a smaller epsilon needs more scenarios, whatever the mode.
    assert k[(0.1, "none")] > k[(0.2, "none")]
    assert k[(0.1, "scenario")] == k[(0.1, "none")]
    for row in rows:
        if row["mode"] == "scenario":
            assert 0 < row["epsilon_posterior_mean"] < 1
        else:
            assert np.isnan(row["epsilon_posterior_mean"])
        assert 0 <= row["test_violation_upper_mean"] <= 1


def test_clopper_pearson_matches_the_closed_forms():
    # No successes: the upper end solves (1 - p)^n = alpha/2; all successes: the lower p^n = alpha/2.
    low, high = tradeoff.clopper_pearson(0, 50)
    assert low == 0 and high == pytest.approx(1 - 0.025 ** (1 / 50))
    low, high = tradeoff.clopper_pearson(50, 50)
    assert high == 1 and low == pytest.approx(0.025 ** (1 / 50))
    with pytest.raises(tradeoff.TradeoffError):
        tradeoff.clopper_pearson(3, 2)


def test_the_command_refuses_an_unknown_mode(tmp_path, capsys, controller_fmu, reservoir_fmu):
    code = cli.main(["tradeoff", "--modes", "sometimes", "--hours", "1", "--out", str(tmp_path / "t"),
                     "--controller", str(controller_fmu), "--reservoir", str(reservoir_fmu)])
    assert code == 2
    assert "unknown mode 'sometimes'" in capsys.readouterr().err


def test_clustered_violations_count_once_per_event_and_per_block():
    flags = np.zeros(96, dtype=bool)
    flags[10:28] = True  # one run of 18 steps
    flags[40] = True  # 12 steps later: the same event (horizons overlap)
    flags[80] = True  # 40 steps later: a second event
    assert tradeoff.violation_events(flags, 24) == 2
    assert tradeoff.violation_events(np.zeros(5, dtype=bool), 24) == 0
    # Blocks of 24: [0, 24) and [24, 48) and [72, 96) violate.
    assert tradeoff.block_counts(flags, 24) == (3, 4)
    assert tradeoff.block_counts(flags[:50], 24) == (2, 3)  # a last, shorter block counts as one
    stats = tradeoff.horizon_statistics([flags], 24)
    assert stats["horizon_violations"] == 20 and stats["horizon_violation_events"] == 2
    # Every violating step lies in a violating block: the block bound is above the step frequency,
    # and wider than the steps' interval, which takes the 20 clustered steps as 20 independent trials.
    assert stats["horizon_block_high"] >= stats["horizon_violation_frequency"]
    assert stats["horizon_block_high"] - stats["horizon_block_low"] > (
        stats["horizon_violation_high"] - stats["horizon_violation_low"])


def test_the_block_bootstrap_widens_with_clustering_and_keeps_the_mean():
    rng = np.random.default_rng(3)
    n, p = 4320, 0.05
    scattered = rng.random(n) < p
    # The same number of violating steps in runs of 24.
    clustered = np.zeros(n, dtype=bool)
    for start in rng.choice(n // 24, size=int(scattered.sum()) // 24, replace=False) * 24:
        clustered[start : start + 24] = True
    low_s, high_s = tradeoff.block_bootstrap([scattered], 48)
    low_c, high_c = tradeoff.block_bootstrap([clustered], 48)
    assert low_s < scattered.mean() < high_s and low_c < clustered.mean() < high_c
    assert high_c - low_c > 2 * (high_s - low_s)
    assert tradeoff.block_bootstrap([np.zeros(100, dtype=bool)], 48) == (0.0, 0.0)
