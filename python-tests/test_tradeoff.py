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
