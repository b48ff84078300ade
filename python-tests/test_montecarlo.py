"""The Monte Carlo campaign (lario_cosim.montecarlo, `lario-cosim montecarlo`): a small campaign
on a LocalCluster of 2 workers, its fixed layout, both scenario models side by side, the same
results as a serial run, resume after an interruption, failing tasks, the realizations (the
record's windows and the daily generator) and bad input."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lario_cosim import defaults, lake_data
from lario_cosim.closed_loop import compute_metrics
from lario_cosim.defaults import SCENARIO_MODELS, STRATEGIES
from lario_cosim.inflow_generator import STATISTICS
from lario_cosim.montecarlo import (STATISTICS_TOLERANCE, CampaignConfig, CampaignError, Realization, Task,
                                    fit_generator, generator_realizations, prepare, read_task, realization_statistics,
                                    record_realizations, record_start, record_statistics, run_campaign, task_file)

from conftest import ROOT

# CI campaign: 3 generator realizations x 6 runs of 48 h (the 4 strategies, scenario and
# deterministic-forecast once per scenario model), K = 10 (the paper: 50 x 4 of 2160 h, K = 380).
# It starts near the dry level (-0.2 m) so that 48 h have demand deficits and J_oracle > 0.
SMALL = dict(realizations=3, hours=48, generator_seed=7, level_start_m=-0.15, record_windows=False,
             controller_parameters={"scenario_count": 10})
RUNS = defaults.runs(STRATEGIES, SCENARIO_MODELS)
TASKS = 3 * len(RUNS)


@pytest.fixture(scope="module")
def fmus(controller_fmu, reservoir_fmu, lario_bin):
    return controller_fmu, reservoir_fmu


def _campaign(out, fmus, workers, **kwargs):
    config = CampaignConfig(**{**SMALL, **kwargs.pop("config", {})})
    return run_campaign(config, out, *fmus, workers=workers, progress=False, **kwargs)


def _summary(out):
    with open(out / "summary.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def _task_files(out):
    return sorted(p for p in (out / "tasks").glob("*.csv"))


@pytest.fixture(scope="module")
def dask_campaign(tmp_path_factory, fmus):
    out = tmp_path_factory.mktemp("mc_dask")
    run = _campaign(out, fmus, workers=2)
    return out, run


def test_small_campaign_on_two_workers_writes_the_fixed_layout(dask_campaign):
    out, run = dask_campaign
    assert run.executor.startswith("dask LocalCluster, 2 worker")
    assert (run.tasks_total, run.tasks_run, run.tasks_failed, run.tasks_skipped) == (TASKS, TASKS, 0, 0)
    names = {f"generator-{i:03d}__{s}.csv" for i in range(3) for s in RUNS}
    assert {p.name for p in _task_files(out)} == names
    rows = _summary(out)
    assert len(rows) == TASKS
    assert {"realization", "strategy", "cost", "normalized_cost", "dry_hours"} <= set(rows[0])
    assert {(r["realization"], r["strategy"]) for r in rows} == {(f"generator-{i:03d}", s) for i in range(3) for s in RUNS}
    for row in rows:
        info, columns = read_task(out / "tasks" / f"{row['realization']}__{row['strategy']}.csv")
        assert (info["realization"], info["strategy"]) == (row["realization"], row["strategy"])
        assert len(columns["level_m"]) == 48 and np.isfinite(columns["level_m"]).all()
        # The summary is the metrics of the task's time series, normalised by the oracle's cost.
        metrics = compute_metrics(columns)
        assert float(row["cost"]) == metrics["cumulative_cost"]
        assert int(row["dry_hours"]) == metrics["dry_hours"]
        oracle = next(float(r["cost"]) for r in rows if r["realization"] == row["realization"] and r["strategy"] == "oracle")
        assert oracle > 0
        assert float(row["normalized_cost"]) == pytest.approx(float(row["cost"]) / oracle, rel=1e-12)
        if row["strategy"] == "oracle":
            assert float(row["normalized_cost"]) == 1.0
        assert columns["level_m"][0] == pytest.approx(-0.15, abs=0.01)
    report = (out / "report.md").read_text()
    assert "| strategy | n | median | Q1 | Q3 | IQR |" in report
    assert "Win rate of the scenario strategy" in report and "Dry hours" in report
    # Paired tests of each scenario run; 3 realizations cannot win one, so nothing is bold.
    assert "### Paired statistics over the generator realizations: J" in report
    assert "no test here can be won" in report and "**" not in report
    # Both scenario models side by side, each against the other too.
    assert "| scenario@prophet-daily-ar | scenario@prophet-hourly |" in report
    assert "| scenario@prophet-hourly | deterministic-climatology |" in report
    # 72-hour realizations: too short for the statistics, which need 90 days.
    assert "## Realization statistics\n\nNone: the statistics need realizations of at least 90 days." in report
    assert (out / "realization_statistics.csv").is_file()
    # Each realization's source and start level.
    assert "## Source of each realization" in report
    for i in range(3):
        assert f"| generator-{i:03d} | the daily generator (seasonal log-AR) | -0.150 |" in report
    assert (out / "boxplot.png").stat().st_size > 10_000
    # The two models' runs differ: each controller sampled its own scenarios.
    a = read_task(out / "tasks" / "generator-000__scenario@prophet-daily-ar.csv")[1]
    b = read_task(out / "tasks" / "generator-000__scenario@prophet-hourly.csv")[1]
    assert not np.array_equal(a["inflow_next_p90_m3s"], b["inflow_next_p90_m3s"])


def test_the_tasks_ran_on_the_true_realizations(dask_campaign):
    # The plant's inflow in each task is the realization's, hour by hour, for every strategy.
    out, _ = dask_campaign
    for i in range(3):
        lines = (out / "realizations" / f"generator-{i:03d}.csv").read_text().splitlines()[4:]
        truth = np.array([float(line.split(",")[1]) for line in lines])
        for strategy in RUNS:
            _, columns = read_task(out / "tasks" / f"generator-{i:03d}__{strategy}.csv")
            assert np.allclose(columns["inflow_m3s"], truth[:48], rtol=1e-12, atol=1e-9)


def test_a_serial_run_with_the_same_seed_gives_the_same_results(dask_campaign, fmus, tmp_path):
    out, _ = dask_campaign
    run = _campaign(tmp_path, fmus, workers=0)
    assert run.executor == "serial" and run.tasks_run == TASKS
    for dask_file, serial_file in zip(_task_files(out), _task_files(tmp_path), strict=True):
        assert dask_file.name == serial_file.name
        _, a = read_task(dask_file)
        _, b = read_task(serial_file)
        assert a.keys() == b.keys()
        for name in ("level_m", "release_m3s", "release_decision_m3s", "inflow_m3s", "demand_m3s"):
            assert np.array_equal(a[name], b[name]), (dask_file.name, name)
    costs = lambda rows: [(r["realization"], r["strategy"], r["cost"], r["normalized_cost"]) for r in rows]  # noqa: E731
    assert costs(_summary(out)) == costs(_summary(tmp_path))


def test_an_interrupted_campaign_resumes_without_recomputing_or_losing_a_task(dask_campaign, fmus, tmp_path):
    reference, _ = dask_campaign
    done = []

    def interrupt_after_four(task, result):
        done.append(task.name)
        if len(done) == 4:
            raise KeyboardInterrupt  # what Ctrl-C raises in the client's loop

    first = _campaign(tmp_path, fmus, workers=2, on_result=interrupt_after_four)
    assert first.interrupted and first.tasks_run == 4
    finished = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in _task_files(tmp_path)}
    assert sorted(finished) == sorted(f"{name}.csv" for name in done)
    assert not (tmp_path / "summary.csv").exists()
    assert not list((tmp_path / "tasks").glob("*.part"))

    rerun = []
    second = _campaign(tmp_path, fmus, workers=2, on_result=lambda task, _: rerun.append(task.name))
    assert not second.interrupted
    assert (second.tasks_skipped, second.tasks_run, second.tasks_failed) == (4, TASKS - 4, 0)
    assert not set(rerun) & set(done)
    for name, (mtime, content) in finished.items():
        path = tmp_path / "tasks" / name
        assert path.stat().st_mtime_ns == mtime and path.read_bytes() == content, name
    assert [p.name for p in _task_files(tmp_path)] == [p.name for p in _task_files(reference)]
    for mine, theirs in zip(_task_files(tmp_path), _task_files(reference)):
        assert np.array_equal(read_task(mine)[1]["level_m"], read_task(theirs)[1]["level_m"]), mine.name
    assert len(_summary(tmp_path)) == TASKS
    runs = [json.loads(line) for line in (tmp_path / "runs.jsonl").read_text().splitlines()]
    assert [r["tasks_run"] for r in runs] == [4, TASKS - 4]
    assert [r["interrupted"] for r in runs] == [True, False]
    assert all(r["executor"] == "dask LocalCluster, 2 worker processes x 1 thread" for r in runs)
    assert "different FMU versions" not in (tmp_path / "report.md").read_text()


def test_a_failing_task_is_recorded_and_the_others_finish(fmus, tmp_path):
    import datetime as dt

    good = generator_realizations(fit_generator(fmus[1]), 1, 48 + 24, 3, dt.date(2000, 1, 1))[0]
    bad_inflow = good.inflow_m3s.copy()
    bad_inflow[5] = np.nan
    bad = Realization("broken", "generator", bad_inflow, good.previous_inflow_m3s)
    config = {"realizations": 1, "strategies": ["deterministic-climatology"]}
    run = _campaign(tmp_path, fmus, workers=2, config=config, extra_realizations=[bad])
    assert (run.tasks_total, run.tasks_run, run.tasks_failed) == (4, 4, 2)
    for strategy in ("deterministic-climatology", "oracle"):
        error = json.loads((tmp_path / "tasks" / f"broken__{strategy}.error.json").read_text())
        assert "non-finite inflow" in error["error"] and "hour 5" in error["error"]
        assert "Traceback" in error["traceback"]
        assert not task_file(tmp_path, Task("broken", strategy)).exists()
        assert task_file(tmp_path, Task("generator-000", strategy)).is_file()
    status = {(r["realization"], r["strategy"]): r["status"] for r in _summary(tmp_path)}
    assert status == {("generator-000", "deterministic-climatology"): "ok", ("generator-000", "oracle"): "ok",
                      ("broken", "deterministic-climatology"): "failed", ("broken", "oracle"): "failed"}
    assert "## Failed tasks" in (tmp_path / "report.md").read_text()
    # A rerun retries the failed tasks only.
    again = _campaign(tmp_path, fmus, workers=0, config=config, extra_realizations=[bad])
    assert (again.tasks_skipped, again.tasks_run, again.tasks_failed) == (2, 2, 2)


def test_generator_realizations_are_seeded_held_daily_paths(fmus):
    import datetime as dt

    generator = fit_generator(fmus[1])
    start = dt.date(2000, 1, 1)
    a = generator_realizations(generator, 4, 72, 11, start)
    b = generator_realizations(generator, 4, 72, 11, start)
    c = generator_realizations(generator, 4, 72, 12, start)
    assert [r.name for r in a] == [f"generator-{i:03d}" for i in range(4)]
    for x, y, z in zip(a, b, c):
        assert x.origin == "generator" and len(x.inflow_m3s) == 72 and x.level_start_m is None
        assert np.array_equal(x.inflow_m3s, y.inflow_m3s)
        assert not np.array_equal(x.inflow_m3s, z.inflow_m3s)
        assert np.isfinite(x.inflow_m3s).all() and (x.inflow_m3s > 0).all()
        # Each day's value is held for its 24 hours.
        assert (np.diff(x.inflow_m3s.reshape(3, 24), axis=1) == 0).all()
    assert len({tuple(r.inflow_m3s) for r in a}) == 4


def test_the_generator_reproduces_the_records_statistics(lake_data_dir, fmus):
    # Fitted on the record's training years; 40 realizations of 90 days against the training
    # years' first 90 days of each year (the report's table is the full campaign's).
    import datetime as dt

    generator = fit_generator(fmus[1], lake_data_dir)
    assert "training years" in generator.source and 1950 not in generator.years and 1999 in generator.years
    realizations = generator_realizations(generator, 40, 90 * 24, 5, dt.date(2000, 1, 1))
    simulated = realization_statistics(realizations)["generator"]
    record = record_statistics(list(generator.years), lake_data_dir)
    for key in STATISTICS:
        assert abs(simulated[key] / record[key] - 1) <= STATISTICS_TOLERANCE, (key, simulated[key], record[key])


def test_the_statistics_table_compares_each_origin_with_the_record(lake_data_dir, fmus, tmp_path):
    import datetime as dt

    from lario_cosim.montecarlo import _statistics_table, plot_statistics, statistics_rows

    realizations = record_realizations(90 * 24, years=[1950, 1996]) + generator_realizations(
        fit_generator(fmus[1], lake_data_dir), 3, 90 * 24, 2, dt.date(2000, 1, 1))
    # A nearly flat realization (1 m3/s swings around 90 with a 5-day period): far from the record.
    flat = Realization("flat", "flat", np.repeat(90.0 + np.sin(2 * np.pi * np.arange(90) / 5), 24), 90.0)
    rows = statistics_rows(realizations + [flat], lake_data_dir)
    assert [r["statistic"] for r in rows] == list(STATISTICS)
    by_key = {r["statistic"]: r for r in rows}
    record = record_statistics([1950, 1996], lake_data_dir)
    windows = [r.inflow_m3s[: 90 * 24 : 24] for r in realizations[:2]]
    assert by_key["mean"]["record"] == pytest.approx(float(np.mean(np.concatenate(windows))))
    for key, row in by_key.items():
        assert row["generator vs training years"] == pytest.approx(row["generator"] / row["record training years"] - 1)
    # The record windows start on the controller's weekday, within a week of 1 January: their
    # mean is close to, not equal to, that of the same years from 1 January.
    assert by_key["mean"]["record"] == pytest.approx(record["mean"], rel=0.05)
    assert by_key["sd"]["flat vs training years"] < -0.95
    table = _statistics_table(rows)
    sd_line = next(line for line in table if line.startswith("| standard deviation [m3/s] |"))
    assert f"{100 * by_key['sd']['flat vs training years']:+.1f} %" in sd_line
    # Only the generator's distance from the years it was fitted on is flagged, exactly when it
    # is beyond the tolerance.
    flagged = abs(by_key["sd"]["generator vs training years"]) > STATISTICS_TOLERANCE
    assert sd_line.count("(outside 15 %)") == int(flagged)
    assert plot_statistics(realizations, tmp_path / "stats.png", lake_data_dir)
    assert (tmp_path / "stats.png").stat().st_size > 10_000
    assert not plot_statistics(realizations[:0], tmp_path / "none.png", lake_data_dir)


def test_record_realizations_are_the_observed_test_years_on_the_controllers_weekdays(lake_data_dir):
    import datetime as dt

    saturday = dt.date(2000, 1, 1).weekday()
    realizations = record_realizations(72, years=[1950, 1996], weekday=saturday)
    assert [r.name for r in realizations] == ["record-1950", "record-1996"]
    for realization, year in zip(realizations, (1950, 1996)):
        first = record_start(year, saturday)
        assert first.weekday() == saturday and first.year == year and first.day <= 7
        daily = lake_data.daily("inflow", first - dt.timedelta(days=1), first + dt.timedelta(days=2), lake_data_dir)
        assert realization.previous_inflow_m3s == daily[0]
        assert np.array_equal(realization.inflow_m3s, np.repeat(daily[1:], 24))
        assert realization.level_start_m == lake_data.daily("level", first, first, lake_data_dir)[0]


def test_the_default_campaign_puts_the_record_windows_first(lake_data_dir, fmus, tmp_path):
    config = CampaignConfig(realizations=15, hours=24, strategies=["deterministic-climatology"])
    realizations = prepare(config, tmp_path, fmus[0], reservoir_fmu=fmus[1])
    names = [r.name for r in realizations]
    assert names[:13] == [f"record-{y}" for y in (1950, 1952, 1961, 1966, 1970, 1971, 1974, 1994, 1996, 1998,
                                                     2007, 2009, 2010)]
    assert names[13:] == ["generator-000", "generator-001"]
    settings = json.loads((tmp_path / "campaign.json").read_text())
    assert "training years" in settings["generator"]
    # A realization's start level is saved with it.
    reread = prepare(config, tmp_path, fmus[0], reservoir_fmu=fmus[1])
    assert [r.level_start_m for r in reread] == [r.level_start_m for r in realizations]
    assert reread[0].level_start_m is not None and reread[-1].level_start_m is None


def test_no_realization_comes_from_the_controllers_scenario_model(fmus, tmp_path):
    # The realizations are the same whichever scenario model (or seed) the controller samples,
    # and their origins are the record or the generator only.
    drawn = []
    for i, (model, seed) in enumerate((("prophet-daily-ar", 1), ("prophet-hourly", 9))):
        config = CampaignConfig(realizations=2, hours=48, record_windows=False, strategies=["scenario"],
                                scenario_models=[model], controller_parameters={"seed": seed})
        drawn.append(prepare(config, tmp_path / str(i), fmus[0], reservoir_fmu=fmus[1]))
    assert {r.origin for r in drawn[0] + drawn[1]} == {"generator"}
    for a, b in zip(*drawn):
        assert a.name == b.name and np.array_equal(a.inflow_m3s, b.inflow_m3s)


def test_a_rerun_with_other_settings_is_refused(dask_campaign, fmus):
    out, _ = dask_campaign
    for change in ({"generator_seed": 8}, {"hours": 24}, {"controller_parameters": {"scenario_count": 20}}):
        with pytest.raises(CampaignError, match=next(iter(change))):
            prepare(CampaignConfig(**{**SMALL, **change}), out, fmus[0])


def test_bad_input_is_refused_with_a_clear_error(fmus, tmp_path):
    with pytest.raises(CampaignError, match="unknown strategies"):
        prepare(CampaignConfig(**{**SMALL, "strategies": ["scenario", "nonsense"]}), tmp_path, fmus[0])
    with pytest.raises(CampaignError, match="--hours"):
        prepare(CampaignConfig(**{**SMALL, "hours": 0}), tmp_path, fmus[0])
    with pytest.raises(CampaignError, match="unknown scenario models"):
        prepare(CampaignConfig(**{**SMALL, "scenario_models": ["arima"]}), tmp_path, fmus[0])
    # A parameter the controller rejects stops the campaign before any task, with the reason (for
    # an Enumeration, the items its type declares in the FMU's modelDescription).
    with pytest.raises(CampaignError, match="solver = 'no-such-solver' is not an item of its type Solver"):
        prepare(CampaignConfig(**{**SMALL, "controller_parameters": {"solver": "no-such-solver"}}), tmp_path, fmus[0])
    assert not list(tmp_path.iterdir())


def test_the_cli_runs_a_campaign_and_reports_bad_input(fmus, tmp_path):
    command = [sys.executable, "-m", "lario_cosim.cli", "montecarlo", "--realizations", "2", "--hours", "24",
               "--strategies", "deterministic-climatology", "--workers", "2", "--generator-seed", "5", "--quiet",
               "--controller", str(fmus[0]), "--reservoir", str(fmus[1]), "--out", str(tmp_path / "mc")]
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert len(_summary(tmp_path / "mc")) == 4  # the oracle is added for the normalisation
    assert "4 tasks run (0 failed), 0 skipped" in done.stdout
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0 and "0 tasks run (0 failed), 4 skipped" in done.stdout
    bad = subprocess.run(command[:-1] + [str(tmp_path / "other")] + ["--strategies", "nonsense"],
                         capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "unknown strategies ['nonsense']" in bad.stderr


def test_ctrl_c_on_the_cli_loses_nothing_and_a_rerun_completes(fmus, tmp_path):
    # Ctrl-C reaches the whole process group: the client and its worker processes.
    import os
    import signal
    import time

    out = tmp_path / "mc"
    command = [sys.executable, "-m", "lario_cosim.cli", "montecarlo", "--realizations", "3", "--hours", "48",
               "--scenario-count", "10", "--level-start", "-0.15", "--generator-seed", "7", "--workers", "2", "--no-record", "--quiet",
               "--controller", str(fmus[0]), "--reservoir", str(fmus[1]), "--out", str(out)]
    # SIGINT back to its default in the child, as in a terminal (see test_hardening._interruptible:
    # a background test run inherits it ignored).
    process = subprocess.Popen(command, cwd=ROOT, start_new_session=True, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 300
    while not (out / "tasks").is_dir() or not list((out / "tasks").glob("*.csv")):
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "interrupted" in stdout and "rerun the same command to resume" in stdout
    finished = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in _task_files(out)}
    assert 1 <= len(finished) < TASKS
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert f"{TASKS - len(finished)} tasks run (0 failed), {len(finished)} skipped" in done.stdout
    for name, (mtime, content) in finished.items():
        assert (out / "tasks" / name).stat().st_mtime_ns == mtime and (out / "tasks" / name).read_bytes() == content
    assert len(_task_files(out)) == TASKS and len(_summary(out)) == TASKS


def test_an_existing_scheduler_gets_the_tasks_and_the_uploaded_fmus(fmus, tmp_path):
    import hashlib
    import logging
    import tempfile

    from distributed import LocalCluster

    config = {"realizations": 1, "hours": 24, "strategies": ["deterministic-climatology"]}
    cached = [Path(tempfile.gettempdir()) / "lario-fmus" / hashlib.sha256(f.read_bytes()).hexdigest() / f.name
              for f in fmus]
    for path in cached:
        path.unlink(missing_ok=True)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster:
        run = _campaign(tmp_path / "remote", fmus, workers=None, scheduler=cluster.scheduler_address,
                        upload_fmus=True, config=config)
    assert run.executor == f"dask scheduler {cluster.scheduler_address}"
    assert (run.tasks_run, run.tasks_failed) == (2, 0)
    # The worker ran the uploaded bytes, cached by hash, not the repository's path.
    for path, fmu in zip(cached, fmus):
        assert path.read_bytes() == fmu.read_bytes()
    serial = _campaign(tmp_path / "serial", fmus, workers=0, config=config)
    assert serial.tasks_run == 2
    for remote_file, serial_file in zip(_task_files(tmp_path / "remote"), _task_files(tmp_path / "serial"), strict=True):
        assert np.array_equal(read_task(remote_file)[1]["release_m3s"], read_task(serial_file)[1]["release_m3s"])
