"""The Python master and the Reservoir as a careless user drives them: arguments checked against
the FMUs' declared bounds before anything is instantiated, the FMU's own message instead of a
traceback, runs written into a fresh folder and an interrupted run marked, and the record's years
below h0 replayed."""

from __future__ import annotations

import datetime as dt
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lario_cosim import cli, lake_data
from lario_cosim.fmu import Slave

PYTHON_DIR = Path(__file__).resolve().parents[1] / "python"


def run_cli(capsys, *argv) -> tuple[int, str]:
    code = cli.main(list(argv))
    captured = capsys.readouterr()
    return code, captured.err


@pytest.mark.parametrize("argv, needle", [
    (["--scenario-count", "4294967676"], "--scenario-count = 4294967676 does not fit a 32-bit fmi2Integer"),
    (["--scenario-count", "100001"], "--scenario-count = 100001 is outside the range [0, 100000]"),
    (["--scenario-count", "-1"], "--scenario-count = -1 is outside the range"),
    (["--seed", "-3"], "--seed = -3 is outside the range"),
    (["--retrain-interval", "0"], "--retrain-interval = 0 is outside the range"),
    (["--hours", "0"], "--hours = 0"),
])
def test_simulate_refuses_out_of_range_options_before_instantiating(controller_fmu, reservoir_fmu, tmp_path, capsys,
                                                                    argv, needle):
    code, err = run_cli(capsys, "simulate", "--strategies", "scenario", "--out", str(tmp_path / "run"),
                        "--controller", str(controller_fmu), "--reservoir", str(reservoir_fmu), "--quiet", *argv)
    assert code == 2
    assert needle in err
    assert "Traceback" not in err
    assert not (tmp_path / "run").exists()


def test_an_fmu_parameter_error_prints_the_fmus_message_without_a_traceback(controller_fmu, reservoir_fmu, tmp_path,
                                                                             capsys):
    code, err = run_cli(capsys, "simulate", "--strategies", "scenario", "--hours", "2", "--solver", "no-such-solver",
                        "--out", str(tmp_path / "run"), "--controller", str(controller_fmu),
                        "--reservoir", str(reservoir_fmu), "--quiet")
    assert code == 1
    assert "fmi2ExitInitializationMode" in err and "parameter solver" in err
    assert "Traceback" not in err
    assert not (tmp_path / "run").exists()
    assert not list(tmp_path.glob(".run.partial-*")), "the failed run's folder was left behind"


def test_out_naming_a_file_is_refused(controller_fmu, reservoir_fmu, tmp_path, capsys):
    target = tmp_path / "file.txt"
    target.write_text("keep me\n")
    code, err = run_cli(capsys, "simulate", "--strategies", "scenario", "--hours", "2", "--out", str(target),
                        "--controller", str(controller_fmu), "--reservoir", str(reservoir_fmu), "--quiet")
    assert code == 2
    assert "is not a folder" in err
    assert target.read_text() == "keep me\n"


def test_a_run_replaces_an_earlier_run_whole(controller_fmu, reservoir_fmu, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "stale.txt").write_text("from an earlier run\n")
    code, err = run_cli(capsys, "simulate", "--strategies", "deterministic-climatology", "--hours", "3",
                        "--out", str(out), "--controller", str(controller_fmu), "--reservoir", str(reservoir_fmu),
                        "--quiet")
    assert code == 0, err
    assert (out / "deterministic-climatology" / "timeseries.csv").is_file()
    assert not (out / "stale.txt").exists()
    assert not (out / cli.INCOMPLETE_MARKER).exists()
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def _interruptible() -> None:
    """In the child: SIGINT back to its default, as in a terminal. A test run started in the
    background of a shell without job control (`cmd &`, nohup) inherits SIGINT ignored, and a
    Python started with SIGINT ignored never turns Ctrl-C into KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_leaves_the_earlier_run_and_a_marked_incomplete_one(controller_fmu, reservoir_fmu, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "earlier.txt").write_text("an earlier, complete run\n")
    env = {**os.environ, "PYTHONPATH": str(PYTHON_DIR)}
    process = subprocess.Popen(
        [sys.executable, "-m", "lario_cosim.cli", "simulate", "--strategies", "scenario", "--hours", "2160",
         "--out", str(out), "--controller", str(controller_fmu), "--reservoir", str(reservoir_fmu), "--quiet"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_interruptible)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".run.partial-*")) and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(2.0)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert (out / "earlier.txt").read_text() == "an earlier, complete run\n"
    assert sorted(p.name for p in out.iterdir()) == ["earlier.txt"]
    partial = list(tmp_path.glob(".run.partial-*"))
    assert len(partial) == 1 and (partial[0] / cli.INCOMPLETE_MARKER).is_file()


def test_montecarlo_level_start_nan_is_refused_before_any_task(controller_fmu, reservoir_fmu, tmp_path, capsys):
    code, err = run_cli(capsys, "montecarlo", "--realizations", "2", "--hours", "2", "--workers", "0",
                        "--level-start", "nan", "--out", str(tmp_path / "mc"), "--controller", str(controller_fmu),
                        "--reservoir", str(reservoir_fmu), "--quiet")
    assert code == 2
    assert "--level-start = nan is not a finite number" in err
    assert not (tmp_path / "mc").exists()


def test_montecarlo_level_start_outside_the_declared_range_is_refused(controller_fmu, reservoir_fmu, tmp_path, capsys):
    code, err = run_cli(capsys, "montecarlo", "--realizations", "2", "--hours", "2", "--workers", "0",
                        "--level-start", "100", "--out", str(tmp_path / "mc"), "--controller", str(controller_fmu),
                        "--reservoir", str(reservoir_fmu), "--quiet")
    assert code == 2
    assert "outside the range [-10, 10]" in err


def test_replay_of_1983_to_1987_below_h0_works(reservoir_fmu, lake_data_dir):
    """The record's driest years, with 106 days below h0 = -0.5 m (down to -0.705 m on
    1984-02-13), replayed day by day with the observed inflow and release (ideal actuator) from
    the observed level of 1983-01-01: initialization and every step succeed and the simulated
    level follows the record below h0."""
    first, last = dt.date(1983, 1, 1), dt.date(1987, 12, 31)
    inflow = lake_data.daily("inflow", first, last, lake_data_dir)
    release = lake_data.daily("demand", first, last, lake_data_dir)
    observed = lake_data.daily("level", first, last, lake_data_dir)
    assert np.nanmin(observed) < -0.7
    day_s = 86_400.0
    with Slave(reservoir_fmu, "replay-1983") as lake:
        lake.slave.setupExperiment(startTime=0.0, stopTime=len(inflow) * day_s)
        lake.set(level_start=float(observed[0]), ideal_actuator=True)
        lake.slave.enterInitializationMode()
        lake.slave.exitInitializationMode()
        simulated = [lake.get("level")]
        restart_errors = []
        for day in range(len(inflow) - 1):
            lake.set(inflow=float(np.nan_to_num(inflow[day])), release_decision=float(np.nan_to_num(release[day])))
            lake.slave.doStep(currentCommunicationPoint=day * day_s, communicationStepSize=day_s)
            simulated.append(lake.get("level"))
            restart_errors.append(simulated[-1] - simulated[-2] - (observed[day + 1] - observed[day]))
        lake.slave.terminate()
    simulated = np.array(simulated)
    assert simulated.min() < -0.5, "the replay never went below h0"
    below = observed < -0.5
    # Each day's change matches the record's (the files close the mass balance), below h0 too.
    daily = np.abs(np.array(restart_errors))
    assert np.nanmedian(daily[below[1:]]) < 0.01


@pytest.mark.parametrize("year", [1984, 1987])
def test_a_replay_of_a_year_starting_below_h0_initializes_and_runs(reservoir_fmu, lake_data_dir, year):
    """Both years start below h0 = -0.5 m in the record (1984-01-01 at -0.57 m, 1987-01-01 at
    -0.505 m: the replay that failed at initialization). From the observed first level, with
    the observed inflow and release and the real release curves, initialization and every daily
    step of the year succeed, the level stays at or above the floor, and nothing is released
    below h0."""
    first, last = dt.date(year, 1, 1), dt.date(year, 12, 31)
    inflow = np.nan_to_num(lake_data.daily("inflow", first, last, lake_data_dir))
    release = np.nan_to_num(lake_data.daily("demand", first, last, lake_data_dir))
    observed = lake_data.daily("level", first, last, lake_data_dir)
    assert observed[0] < -0.5
    day_s = 86_400.0
    with Slave(reservoir_fmu, f"replay-{year}") as lake:
        lake.slave.setupExperiment(startTime=0.0, stopTime=len(inflow) * day_s)
        lake.set(level_start=float(observed[0]))
        lake.slave.enterInitializationMode()
        lake.slave.exitInitializationMode()
        floor = lake.get("level_floor")
        levels, released = [lake.get("level")], []
        for day in range(len(inflow) - 1):
            lake.set(inflow=float(inflow[day]), release_decision=float(release[day]))
            lake.slave.doStep(currentCommunicationPoint=day * day_s, communicationStepSize=day_s)
            levels.append(lake.get("level"))
            released.append(lake.get("release"))
        lake.slave.terminate()
    levels, released = np.array(levels), np.array(released)
    assert levels[0] == pytest.approx(observed[0])
    assert np.all(np.isfinite(levels)) and levels.min() >= floor - 1e-9
    # A day that starts and ends at or below h0 releases nothing on the real curves.
    dry_days = (levels[:-1] <= -0.5) & (levels[1:] <= -0.5)
    assert np.all(released[dry_days] == 0.0)
