"""`lario-cosim verify` (lario_cosim.verify over `lario verify`): a short run on two windows of the
record, its files and plots, the targets it reports, and bad input. The full verification of the
test years is a report (docs/scenarios.md), not a test."""

from __future__ import annotations

import csv
import subprocess
import sys

import pytest

from lario_cosim.verify import VerifyError, targets_lines, verify

from conftest import ROOT


@pytest.fixture(scope="module")
def short_run(tmp_path_factory, lario_bin, lake_data_dir):
    out = tmp_path_factory.mktemp("verify")
    summary = verify(out, years="1999,2000", scenarios=50, window_days=4, quiet=True)
    return out, summary


def test_a_short_run_writes_the_tables_the_plots_and_the_targets(short_run):
    out, summary = short_run
    for name in ("verification.csv", "mean24.csv", "report.md", "summary.json", "coverage_vs_horizon.png",
                 "pit_histograms.png", "crps_vs_horizon.png"):
        assert (out / name).stat().st_size > 0, name
    assert summary["years"] == [1999, 2000] and summary["scenarios"] == 50
    sources = summary["sources"]
    assert set(sources) == {"prophet-daily-ar", "prophet-hourly", "climatology", "persistence"}
    # 2 windows x 4 days x 4 origins a day.
    assert {s["mean24"]["n"] for s in sources.values()} == {32}
    with open(out / "verification.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    leads = {r["quantity"] for r in rows if r["source"] == "prophet-daily-ar" and r["origins"] == "all"}
    assert {f"lead-{h:02d}" for h in range(1, 49)} <= leads and {"mean24", "hourly", "hourly-ahead"} <= leads
    daily = sources["prophet-daily-ar"]["mean24"]
    assert daily["coverage"] + daily["below_p10"] + daily["above_p90"] == pytest.approx(1.0)
    assert daily["pit_coverage"] + daily["pit_below"] + daily["pit_above"] == pytest.approx(1.0)
    assert {"pit_coverage", "pit_below", "pit_above"} <= set(rows[0])
    # Persistence is a point forecast: its CRPS is its absolute error, it has no band.
    assert sources["persistence"]["mean24"]["crps"] == pytest.approx(sources["persistence"]["mean24"]["mae"])
    report = (out / "report.md").read_text()
    assert "## Targets" in report and "![pit_histograms](pit_histograms.png)" in report
    assert f"coverage {100 * daily['coverage']:.1f} %" in report


def test_the_targets_are_judged_from_the_measured_values():
    def summary(coverage, below, above, skill, mae, persistence_mae):
        band = {"coverage": coverage, "below_p10": below, "above_p90": above, "mae": mae,
                "pit_coverage": coverage, "pit_below": below, "pit_above": above}
        return {"sources": {
            "prophet-daily-ar": {"mean24": band, "mean24_midnight": band, "hourly": band, "hourly_ahead": band,
                                 "skill_vs_climatology": skill, "skill_vs_prophet_hourly": skill},
            "persistence": {"mean24": {"mae": persistence_mae}, "mean24_midnight": {"mae": persistence_mae}}}}

    good = "\n".join(targets_lines(summary(0.8, 0.1, 0.1, 0.3, 10.0, 20.0)))
    assert "**not met**" not in good and good.count("| met |") == 8
    bad = "\n".join(targets_lines(summary(0.86, 0.04, 0.10, -0.05, 30.0, 20.0)))
    assert bad.count("**not met**") == 8


def test_bad_input_is_one_clear_error(lario_bin, lake_data_dir, tmp_path):
    with pytest.raises(VerifyError, match="does not cover the 1800 window") as error:
        verify(tmp_path, years="1800", quiet=True)
    assert error.value.exit_code == 2
    done = subprocess.run([sys.executable, "-m", "lario_cosim.cli", "verify", "--models", "arima", "--out",
                           str(tmp_path / "v"), "--quiet"], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2 and "unknown scenario model \"arima\"" in done.stderr
