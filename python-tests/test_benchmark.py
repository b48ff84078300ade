"""The benchmark (lario_cosim.benchmark, `lario-cosim benchmark`) at a small size: two test
years (one the controller's forecaster cannot start in, one it can) and the paper's case, two
days each, on a 2-worker LocalCluster; what it reports as not run and why; its files; its
numbers against the runs and the metrics they come from; resume after an interruption; the
command line; and simulate's windows (`--start`, `--days`, `historical`)."""

from __future__ import annotations

import csv
import datetime as dt
import json

import numpy as np
import pytest

from lario_cosim import cases, cli, defaults, lake_data
from lario_cosim.benchmark import BenchmarkConfig, run_benchmark
from lario_cosim.campaigns.store import read_task
from lario_cosim.closed_loop import HISTORICAL

YEARS = [1950, 2007]
SMALL = dict(years=YEARS, days=2, controller_parameters={"scenario_count": 10},
             strategies=["scenario", "deterministic-forecast", "deterministic-climatology", "oracle", "sop",
                         "historical", "perfect-foresight"],
             scenario_models=["prophet-daily-ar"])
RUNS = ["scenario@prophet-daily-ar", "deterministic-forecast@prophet-daily-ar", "deterministic-climatology", "oracle",
        HISTORICAL]


@pytest.fixture(scope="module")
def fmus(controller_fmu, reservoir_fmu, lario_bin, lake_data_dir):
    return controller_fmu, reservoir_fmu


@pytest.fixture(scope="module")
def small(tmp_path_factory, fmus):
    out = tmp_path_factory.mktemp("benchmark")
    run = run_benchmark(BenchmarkConfig(**SMALL), out, *fmus, workers=2, progress=False)
    return out, run


def _csv(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_the_small_benchmark_runs_what_the_fmus_take_and_says_why_not_the_rest(small):
    out, run = small
    settings = json.loads((out / "campaign.json").read_text())
    assert settings["runs"] == RUNS
    # The forecasting runs cannot start in 1950 on the controller's 1999 history; the others can.
    assert set(settings["not_run"]) == {"year-1950__scenario@prophet-daily-ar",
                                        "year-1950__deterministic-forecast@prophet-daily-ar"}
    assert all("runs past start_date" in reason for reason in settings["not_run"].values())
    assert (run.tasks_total, run.tasks_run, run.tasks_failed) == (3 * 5 - 2, 13, 0)
    assert run.executor.startswith("dask LocalCluster, 2 worker")
    report = (out / "report.md").read_text()
    assert "## Not run, and why" in report and "runs past start_date" in report
    assert "`sop`: not run on any case: not in this controller FMU" in report
    # The lario binary has the bound command since lario bound landed; the benchmark does not
    # read its results yet (lario_cosim.benchmark.bound), and the report says so.
    assert ("`perfect-foresight`: not run on any case: `lario bound` exists, but this benchmark does not "
            "read its results yet") in report
    assert "## Paired statistics over the calendar years" in report
    for name in ("pareto.png", "per_year.png"):
        assert (out / name).stat().st_size > 10_000
    rows = _csv(out / "benchmark.csv")
    assert {(r["case"], r["run"]) for r in rows} == {(c, r) for c in ("paper-2000", "year-1950", "year-2007")
                                                     for r in RUNS}
    assert {r["status"] for r in rows if r["case"] == "year-1950" and r["run"].startswith(("scenario",
                                                                                           "deterministic-f"))} == {"not run"}


def test_its_numbers_are_the_metrics_of_its_task_files(small, fmus):
    out, _ = small
    from lario_cosim.closed_loop import metric_settings
    from lario_cosim.metrics import run_metrics

    for row in (r for r in _csv(out / "benchmark.csv") if r["status"] == "ok"):
        info, columns = read_task(out / "tasks" / f"{row['case']}__{row['run']}.csv")
        start = dt.datetime.fromisoformat(info["start"])
        m = run_metrics(columns, 0.0, metric_settings(*fmus), start=start, storage_start_m3=info["storage_start_m3"])
        for key in ("flood_days", "squared_deficit", "cumulative_cost", "dry_hours", "squared_deficit_terminal"):
            assert float(row[key]) == m[key], (row["case"], row["run"], key)
        assert len(columns["level_m"]) == 48
    # Each year starts on its own calendar from the level observed on 1 January.
    info, columns = read_task(out / "tasks" / "year-2007__oracle.csv")
    assert info["start"] == "2007-01-01T00:00:00"
    area, h0 = defaults.start_value(fmus[1], "area"), defaults.start_value(fmus[1], "h0")
    assert info["storage_start_m3"] == pytest.approx(area * (cases.observed_level(dt.date(2007, 1, 1)) - h0))
    # The historical run's decision is the record's release.
    _, historical = read_task(out / "tasks" / "year-1950__historical.csv")
    release = lake_data.daily("demand", dt.date(1950, 1, 1), dt.date(1950, 1, 2))
    assert np.array_equal(historical["release_decision_m3s"], np.repeat(release, 24))


def test_the_paired_tables_pair_each_scenario_run_with_its_twin_and_the_baselines(small):
    out, _ = small
    rows = _csv(out / "paired.csv")
    pairs = {(r["a"], r["b"]) for r in rows}
    assert pairs == {("scenario@prophet-daily-ar", b) for b in ("deterministic-forecast@prophet-daily-ar",
                                                                "deterministic-climatology", HISTORICAL)}
    # One year pairs all of them (1950 did not run the scenario strategy): n = 1, no test can win.
    assert {r["n"] for r in rows} == {"1"}
    # Nothing is bold: nothing won a paired test.
    assert "**" not in (out / "report.md").read_text()


def test_an_interrupted_benchmark_resumes_without_recomputing(small, fmus, tmp_path):
    reference, _ = small
    done = []

    def interrupt_after_three(task, result):
        done.append(task.name)
        if len(done) == 3:
            raise KeyboardInterrupt

    first = run_benchmark(BenchmarkConfig(**SMALL), tmp_path, *fmus, workers=0, progress=False,
                          on_result=interrupt_after_three)
    assert first.interrupted and first.tasks_run == 3 and not (tmp_path / "report.md").exists()
    kept = {p.name: p.read_bytes() for p in (tmp_path / "tasks").glob("*.csv")}
    second = run_benchmark(BenchmarkConfig(**SMALL), tmp_path, *fmus, workers=0, progress=False)
    assert (second.tasks_skipped, second.tasks_run, second.tasks_failed) == (3, 10, 0)
    assert all((tmp_path / "tasks" / name).read_bytes() == data for name, data in kept.items())
    # The serial campaign gives the Dask campaign's time series.
    for path in sorted((reference / "tasks").glob("*.csv")):
        a, b = read_task(path)[1], read_task(tmp_path / "tasks" / path.name)[1]
        assert np.array_equal(a["level_m"], b["level_m"]) and np.array_equal(a["release_m3s"], b["release_m3s"])


def test_the_command_line_runs_a_small_benchmark_and_refuses_bad_input(fmus, tmp_path, capsys):
    common = ["--controller", str(fmus[0]), "--reservoir", str(fmus[1]), "--quiet", "--workers", "0"]
    assert cli.main(["benchmark", "--small", "--days", "1", "--years", "2009", "--no-paper",
                     "--strategies", "deterministic-climatology,historical", "--out", str(tmp_path / "b"), *common]) == 0
    settings = json.loads((tmp_path / "b" / "campaign.json").read_text())
    assert settings["years"] == [2009] and settings["days"] == 1 and settings["controller_parameters"] == {
        "scenario_count": 20}
    assert cli.main(["benchmark", "--years", "1900", "--out", str(tmp_path / "c"), *common]) == 2
    assert "not in the record" in capsys.readouterr().err
    assert cli.main(["benchmark", "--strategies", "nonsense", "--out", str(tmp_path / "d"), *common]) == 2
    assert "unknown strategies ['nonsense']" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# simulate on a window of the record


def _series(path):
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {name: data[name] for name in data.dtype.names}


def test_simulate_runs_a_window_from_its_observed_level_and_the_historical_release(fmus, tmp_path):
    out = tmp_path / "window"
    assert cli.main(["simulate", "--start", "2008-06-01", "--days", "2", "--strategies",
                     "deterministic-climatology,historical", "--quiet", "--controller", str(fmus[0]),
                     "--reservoir", str(fmus[1]), "--out", str(out)]) == 0
    first = dt.date(2008, 6, 1)
    inflow = lake_data.daily("inflow", first, first + dt.timedelta(days=1))
    release = lake_data.daily("demand", first, first + dt.timedelta(days=1))
    area, h0 = defaults.start_value(fmus[1], "area"), defaults.start_value(fmus[1], "h0")
    for run in ("deterministic-climatology", HISTORICAL):
        s = _series(out / run / "timeseries.csv")
        assert np.array_equal(s["inflow_m3s"], np.repeat(inflow, 24))
        # The first step starts from the level observed on 1 June.
        start_storage = s["storage_m3"][0] - 3600 * (s["inflow_m3s"][0] - s["release_m3s"][0])
        assert start_storage == pytest.approx(area * (cases.observed_level(first) - h0), abs=1e-3)
    assert np.array_equal(_series(out / HISTORICAL / "timeseries.csv")["release_decision_m3s"], np.repeat(release, 24))
    # The controller planned for the demand of June (its demand table by day of the year); the
    # historical run's demand column is the same table.
    assert np.array_equal(_series(out / HISTORICAL / "timeseries.csv")["demand_m3s"],
                          _series(out / "deterministic-climatology" / "timeseries.csv")["demand_m3s"])
    metrics = json.loads((out / "metrics.json").read_text())
    assert {m["window"] for m in metrics.values()} == {"2008-06-01 + 2 d"}
    assert "# lario closed loop: 2008-06-01 + 2 d" in (out / "report.md").read_text()


def test_a_window_runs_the_same_on_fmi_3(fmus, controller_fmu3, reservoir_fmu3, tmp_path):
    argv = ["simulate", "--start", "2009-03-10", "--hours", "5", "--strategies", "oracle,deterministic-climatology",
            "--quiet"]
    assert cli.main([*argv, "--out", str(tmp_path / "two")]) == 0
    assert cli.main([*argv, "--fmi", "3", "--out", str(tmp_path / "three")]) == 0
    for run in ("oracle", "deterministic-climatology"):
        a, b = _series(tmp_path / "two" / run / "timeseries.csv"), _series(tmp_path / "three" / run / "timeseries.csv")
        for column in ("level_m", "release_m3s", "release_decision_m3s", "demand_m3s"):
            assert np.array_equal(a[column], b[column]), (run, column)


def test_bad_windows_are_refused_with_the_option_named(fmus, tmp_path, capsys):
    common = ["simulate", "--strategies", "oracle", "--quiet", "--out", str(tmp_path / "x")]
    assert cli.main([*common, "--start", "2007-13-01", "--days", "1"]) == 2
    assert "--start = '2007-13-01' is not a date" in capsys.readouterr().err
    assert cli.main([*common, "--start", "2007-01-01", "--days", "1", "--hours", "3"]) == 2
    assert "--days or --hours, not both" in capsys.readouterr().err
    assert cli.main([*common, "--start", "2012-01-01", "--days", "1"]) == 2
    assert "has no inflow for 2012" in capsys.readouterr().err


def test_a_window_at_the_fmus_start_date_is_the_paper_case(fmus, tmp_path):
    # The record's window of 2000-01-01 from its observed level, both FMUs' start_date set to
    # it, is the paper's case (the bundled table is that record, level_start that level): the
    # window's code path changes nothing the paper's case computes.
    common = ["simulate", "--strategies", "scenario,deterministic-climatology", "--scenario-models", "prophet-daily-ar",
              "--scenario-count", "10", "--quiet", "--controller", str(fmus[0]), "--reservoir", str(fmus[1])]
    assert defaults.start_date(fmus[1]).date() == dt.date(2000, 1, 1)
    assert cli.main([*common, "--hours", "24", "--out", str(tmp_path / "paper")]) == 0
    assert cli.main([*common, "--start", "2000-01-01", "--days", "1", "--out", str(tmp_path / "window")]) == 0
    timing = {"solve_time_s", "refit_time_s", "sample_time_s"}
    for run in ("scenario@prophet-daily-ar", "deterministic-climatology"):
        a, b = _series(tmp_path / "paper" / run / "timeseries.csv"), _series(tmp_path / "window" / run / "timeseries.csv")
        assert a.keys() == b.keys()
        for column in set(a) - timing:
            assert np.array_equal(a[column], b[column]), (run, column)
