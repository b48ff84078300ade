"""Both FMUs start on any day of the record 1946-2010 with the record's own history (issue: the
whole record, all year): fmpy's simulate_fmu with only start_date set, and `lario-cosim simulate
--start`, from 1950-01-01 (a year before the controller's old bundled history) and from
2002-10-01 (the autumn of the November 2002 flood). The controller fits its scenario model on the
record's rows of the window before the start day (one calendar year by default, `history_days`
otherwise) and says so in its log; its climatology leaves out the simulated years."""

from __future__ import annotations

import datetime as dt
import json

import numpy as np
import pytest
from fmpy import simulate_fmu

from lario_cosim import cases, lake_data
from lario_cosim.cli import main as cosim


def _messages(fmu, **start_values) -> tuple[list[str], np.ndarray]:
    """The FMU's log messages and the result of a two-hour simulate_fmu from `start_values`."""
    messages: list[str] = []

    def logger(*args):  # FMI 2.0 and 3.0 callbacks differ in their first arguments
        message = args[-1]
        messages.append(message.decode() if isinstance(message, bytes) else str(message))

    result = simulate_fmu(str(fmu), stop_time=7200.0, output_interval=3600.0, start_values=start_values,
                          logger=logger, debug_logging=True)
    return messages, result


def _fitted(messages: list[str]) -> str:
    fitted = [m for m in messages if m.startswith("fitted the ")]
    assert len(fitted) == 1, messages
    return fitted[0]


@pytest.mark.parametrize("fmu_fixture", ["controller_fmu", "controller_fmu3"])
@pytest.mark.parametrize("start, first, last", [("1950-01-01", "1949-01-01", "1949-12-31"),
                                                ("2002-10-01", "2001-10-01", "2002-09-30")])
def test_the_controller_fits_the_calendar_year_before_its_start(fmu_fixture, start, first, last, request):
    messages, result = _messages(request.getfixturevalue(fmu_fixture), start_date=start)
    fitted = _fitted(messages)
    # prophet-daily-ar, the default: one daily mean per day of the window, ending the day before.
    days = (dt.date.fromisoformat(last) - dt.date.fromisoformat(first)).days + 1
    assert f"on {days} daily means of inflow.csv from {first}T00:00:00 to {last}T00:00:00" in fitted, fitted
    assert np.all(result["release_decision"] > 0.0) and np.all(result["scenarios_used"] == 380)


def test_history_days_sets_the_window_and_a_window_before_the_record_is_refused(controller_fmu):
    fitted = _fitted(_messages(controller_fmu, start_date="1950-01-01", history_days=30)[0])
    assert "on 30 daily means of inflow.csv from 1949-12-02T00:00:00 to 1949-12-31T00:00:00" in fitted, fitted
    # The record begins on 1946-01-01: a window there holds what the record has...
    fitted = _fitted(_messages(controller_fmu, start_date="1946-03-02", history_days=365)[0])
    assert "on 60 daily means of inflow.csv from 1946-01-01T00:00:00 to 1946-03-01T00:00:00" in fitted, fitted
    # ... and a start on its first day has no history: refused, naming what is missing.
    messages: list[str] = []
    with pytest.raises(Exception):
        simulate_fmu(str(controller_fmu), stop_time=3600.0, start_values={"start_date": "1946-01-01"},
                     logger=lambda *args: messages.append(args[-1].decode()), debug_logging=True)
    assert any("has 0 row(s) from 1945-01-01 to the day before the start, 1946-01-01" in m for m in messages), messages


def test_the_climatology_leaves_out_the_simulated_years(controller_fmu):
    messages, result = _messages(controller_fmu, start_date="1950-01-01", strategy=1)  # deterministic-climatology
    line = [m for m in messages if m.startswith("climatology:")]
    assert len(line) == 1 and "over 1946–1949, 1951–1999 (53 years; simulated: 1950)" in line[0], messages
    assert np.all(result["scenarios_used"] == 1)


@pytest.mark.parametrize("fmu_fixture", ["reservoir_fmu", "reservoir_fmu3"])
@pytest.mark.parametrize("start", ["1950-01-01", "2002-10-01"])
def test_the_reservoir_takes_the_records_inflow_from_any_start(fmu_fixture, start, lake_data_dir, request):
    day = dt.date.fromisoformat(start)
    result = simulate_fmu(str(request.getfixturevalue(fmu_fixture)), stop_time=2 * 86400.0, output_interval=3600.0,
                          start_values={"start_date": start, "inflow_from_table": True})
    record = lake_data.daily("inflow", day, day + dt.timedelta(days=1), lake_data_dir)
    # The step [t, t + 1 h) of day d carries day d's inflow: the rows after 00:00 of each day.
    assert np.allclose(result["inflow_mean"][1:25], record[0]) and np.allclose(result["inflow_mean"][25:49], record[1])


@pytest.mark.parametrize("fmi", ["2", "3"])
@pytest.mark.parametrize("start", ["1950-01-01", "2002-10-01"])
def test_simulate_runs_the_forecasting_strategies_from_any_start(fmi, start, controller_fmu, reservoir_fmu, controller_fmu3,
                                                                 reservoir_fmu3, tmp_path, lake_data_dir):
    out = tmp_path / "run"
    assert cosim(["simulate", "--start", start, "--days", "2", "--strategies", "scenario,deterministic-forecast,sop",
                  "--scenario-models", "prophet-daily-ar", "--scenario-count", "10", "--fmi", fmi,
                  "--out", str(out), "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    runs = metrics["runs"] if "runs" in metrics else metrics
    assert {"scenario@prophet-daily-ar", "deterministic-forecast@prophet-daily-ar", "sop"} <= set(runs)
    report = (out / "report.md").read_text()
    assert f"{start} + 2 d" in report
    # From the level observed on the start day (storage = A (h - h0) with the Reservoir's defaults).
    level = cases.observed_level(dt.date.fromisoformat(start), lake_data_dir)
    for run in runs.values():
        assert run["storage_start_m3"] == pytest.approx(145.9e6 * (level + 0.5), rel=1e-12)
