"""`lario-cosim verify` (lario_cosim.verify over `lario verify`): a short run on a few windows of the
record, its files and plots, the targets it reads and judges, the intervals over years, and bad
input. The full verification of the test years is a report (docs/scenarios.md), not a test."""

from __future__ import annotations

import csv
import subprocess
import sys

import pytest

from lario_cosim.verify import TARGETS_FILE, VerifyError, cell_intervals, pooled, targets_lines, verify

from conftest import ROOT


@pytest.fixture(scope="module")
def short_run(tmp_path_factory, lario_bin, lake_data_dir):
    out = tmp_path_factory.mktemp("verify")
    summary = verify(out, years="1999,2000", months="1,7", scenario_count=50, window_days=4, horizon=24,
                     horizon_days=7, lead_days="1,7", quiet=True)
    return out, summary


def test_a_short_run_writes_the_tables_the_plots_and_the_targets(short_run):
    out, summary = short_run
    for name in ("verification.csv", "mean24.csv", "daily_leads.csv", "report.md", "summary.json",
                 "month_lead.png", "coverage_vs_horizon.png", "pit_histograms.png", "crps_vs_horizon.png"):
        assert (out / name).stat().st_size > 0, name
    assert summary["years"] == [1999, 2000] and summary["months"] == [1, 7] and summary["scenario_count"] == 50
    assert summary["windows"] == 4
    sources = summary["sources"]
    assert set(sources) == {"prophet-daily-ar", "prophet-hourly", "climatology", "persistence", "last-hour"}
    # 4 windows x 4 days x 4 origins a day; a quarter of them at 00:00.
    assert {s["mean24"]["n"] for s in sources.values()} == {64}
    assert {s["mean24_midnight"]["n"] for s in sources.values()} == {16}
    with open(out / "verification.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    leads = {r["quantity"] for r in rows if r["source"] == "prophet-daily-ar" and r["origins"] == "all"}
    assert {f"lead-{h:02d}" for h in range(1, 25)} <= leads and {"mean24", "hourly", "hourly-ahead"} <= leads
    daily = sources["prophet-daily-ar"]["mean24_midnight"]
    assert daily["coverage"] + daily["below_p10"] + daily["above_p90"] == pytest.approx(1.0)
    # The point references: CRPS is the absolute error, no band.
    for point in ("persistence", "last-hour"):
        assert sources[point]["mean24"]["crps"] == pytest.approx(sources[point]["mean24"]["mae"])
    # At 00:00 the last hour is the last day's value (the record is daily, held hourly).
    assert sources["last-hour"]["mean24_midnight"]["mae"] == pytest.approx(
        sources["persistence"]["mean24_midnight"]["mae"])
    # The targets of the committed file, judged for the models they apply to.
    assert summary["targets_file"] == str(TARGETS_FILE)
    judged = {(t["target"], t["model"]) for t in summary["targets"]}
    assert ("mean24 at 00:00", "prophet-hourly") in judged
    assert ("cumulative volume, every month and lead", "prophet-daily-ar") in judged
    assert ("cumulative volume, every month and lead", "prophet-hourly") not in judged
    by_month = next(t for t in summary["targets"] if t["target"] == "daily mean, every month and lead")
    # 2 months x the 2 leads verified of the 4 the target names.
    assert len(by_month["cells"]) == 4
    assert by_month["pass"] == all(c["pass"] for c in by_month["cells"])
    report = (out / "report.md").read_text()
    # The headline first: 00:00 origins and the days not begun, before every-origin scores.
    assert report.index("origins at 00:00") < report.index("every origin (a begun day")
    assert "## Targets" in report and "![month_lead](month_lead.png)" in report
    assert "90 % intervals over the years" in report


def test_the_leads_of_days_and_their_intervals(short_run):
    out, summary = short_run
    from lario_cosim.verify import read_daily

    rows = read_daily(out / "daily_leads.csv")
    # prophet-hourly has no daily steps: no lead of 7 days.
    assert not any(r["source"] == "prophet-hourly" and r["lead_days"] == 7 for r in rows)
    cell = pooled(rows, "prophet-daily-ar", "00:00", [1, 7], 7, "cumulative")
    assert cell["n"] == 16
    intervals = cell_intervals(rows, "prophet-daily-ar", [1, 7], 7, "cumulative", resamples=200)
    lo, hi = intervals["coverage_90"]
    assert 0 <= lo <= intervals["coverage"] <= hi <= 1
    assert intervals["years"] == 2
    # The judged cell agrees with the table it was judged from.
    target = next(t for t in summary["targets"] if t["target"] == "cumulative volume, every month and lead")
    july_7 = next(c for c in target["cells"] if c["label"] == "07, 7 d")
    assert july_7["coverage"] == pytest.approx(pooled(rows, "prophet-daily-ar", "00:00", [7], 7, "cumulative")
                                                ["coverage"])


def test_the_targets_lines_say_what_passed():
    summary = {"targets_file": "docs/verify-targets.toml", "targets": [
        {"target": "a", "model": "m", "passed": 3, "cells": [{}] * 3, "pass": True},
        {"target": "b", "model": "m", "passed": 1, "cells": [{}] * 4, "pass": False}]}
    lines = "\n".join(targets_lines(summary))
    assert "a (m): 3 of 3 cells, met" in lines and "b (m): 1 of 4 cells, NOT met" in lines


def test_a_changed_targets_file_is_what_is_judged(lario_bin, lake_data_dir, tmp_path):
    targets = tmp_path / "targets.toml"
    # A CRPS of 0 (skill 1) needs every member on the truth: not an ensemble with spread.
    targets.write_text('[[target]]\nname = "impossible"\ndescription = "a perfect CRPS"\n'
                       'quantity = "mean24"\norigins = "all"\nskill_at_least = 1.0\n')
    summary = verify(tmp_path / "v", years="2000", months="1", models="prophet-daily-ar", scenario_count=20,
                     window_days=2, horizon=24, horizon_days=0, lead_days="1", targets=targets, quiet=True)
    assert summary["targets_file"] == str(targets)
    assert [t["target"] for t in summary["targets"]] == ["impossible"]
    assert not summary["targets"][0]["pass"]
    assert "**not met**" in (tmp_path / "v" / "report.md").read_text()


def test_bad_input_is_one_clear_error(lario_bin, lake_data_dir, tmp_path):
    with pytest.raises(VerifyError, match="does not cover the 1800-01 window") as error:
        verify(tmp_path, years="1800", months="1", quiet=True)
    assert error.value.exit_code == 2
    bad = tmp_path / "bad.toml"
    bad.write_text('[[target]]\nname = "x"\ndescription = "d"\nquantity = "weekly"\norigins = "all"\n')
    with pytest.raises(VerifyError, match="quantity \"weekly\""):
        verify(tmp_path, years="2000", months="1", targets=bad, quiet=True)
    done = subprocess.run([sys.executable, "-m", "lario_cosim.cli", "verify", "--scenario-models", "arima", "--out",
                           str(tmp_path / "v"), "--quiet"], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2 and "unknown scenario model \"arima\"" in done.stderr
