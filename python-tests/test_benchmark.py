"""The benchmark (lario_cosim.benchmark, `lario-cosim benchmark`) at a small size: two test
years (one the controller's forecaster cannot start in, one it can) and the paper's case, two
days each, on a 2-worker LocalCluster; what it reports as not run and why; its files; its
numbers against the runs and the metrics they come from; the perfect-foresight bound (its
plans replayed, the check against every run, the scoring against lario bound's own numbers);
resume after an interruption; the command line; and simulate's windows (`--start`, `--days`,
`historical`)."""

from __future__ import annotations

import csv
import datetime as dt
import json
import subprocess

import numpy as np
import pytest

from lario_cosim import cases, cli, defaults, lake_data
from lario_cosim.benchmark import BenchmarkConfig, bound, run_benchmark
from lario_cosim.campaigns import store
from lario_cosim.campaigns.store import read_task
from lario_cosim.closed_loop import HISTORICAL
from lario_cosim.inflow_generator import day_of_year_365
from lario_cosim.metrics import MetricSettings, OperatingObjective, RunDays, days_of_run, operating_cost

YEARS = [1950, 2007]
SMALL = dict(years=YEARS, days=2, controller_parameters={"scenario_count": 10},
             strategies=["scenario", "deterministic-forecast", "deterministic-climatology", "oracle", "sop",
                         "historical", "perfect-foresight"],
             scenario_models=["prophet-daily-ar"], bound_flood_weights=[1e3])
RUNS = ["scenario@prophet-daily-ar", "deterministic-forecast@prophet-daily-ar", "deterministic-climatology", "oracle",
        "sop", HISTORICAL, "perfect-foresight"]
#: The bound's other plan of the small sweep (the front), a task outside the tables.
FRONT = "perfect-foresight@flood-weight-1000"
CASES = ("paper-2000", "year-1950", "year-2007")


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


def test_the_small_benchmark_runs_every_pair_from_any_start(small):
    out, run = small
    settings = json.loads((out / "campaign.json").read_text())
    assert settings["runs"] == RUNS
    # The FMUs start anywhere in the record with its history: every pair runs, 1950 included.
    assert settings["not_run"] == {}
    # 3 cases x 7 runs and the front's plan on each case.
    assert (run.tasks_total, run.tasks_run, run.tasks_failed) == (3 * 7 + 3, 24, 0)
    assert run.executor.startswith("dask LocalCluster, 2 worker")
    report = (out / "report.md").read_text()
    assert "runs past start_date" not in report and "not in this controller FMU" not in report
    assert "fit the controller's scenario model on the record's calendar year before each start" in report
    # The bound is run on every case (lario bound on its window) and checked.
    assert "## The perfect-foresight bound" in report
    assert "6 of 6 give the J the bound claims to 1e-06" in report
    assert "below it (a bug to look at: the bound is the best plan of its program): 0." in report
    assert sorted(p.name for p in (out / "bound").iterdir()) == [f"{c}.json" for c in CASES]
    assert "## Paired statistics over the calendar years" in report
    for name in ("pareto.png", "per_year.png"):
        assert (out / name).stat().st_size > 10_000
    rows = _csv(out / "benchmark.csv")
    assert {(r["case"], r["run"]) for r in rows} == {(c, r) for c in CASES for r in RUNS}
    assert {r["status"] for r in rows} == {"ok"}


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
        # J of the bound's objective at its flood weight, every run, from the case's bound.
        objective = bound.load(out, row["case"]).objective(bound.FLOOD_WEIGHT)
        assert float(row["operating_cost"]) == operating_cost(days_of_run(columns, start), objective,
                                                              metric_settings(*fmus))["total"]
    # The bound's runs play its plan's daily decisions into the Reservoir, hour by hour.
    for case in CASES:
        found = bound.load(out, case)
        assert (found.days, found.level_start_m) == (2, cases.observed_level(found.start) if case != "paper-2000"
                                                     else defaults.start_value(fmus[1], "level_start"))
        for weight, run in ((1e5, "perfect-foresight"), (1e3, FRONT)):
            _, replay = read_task(out / "tasks" / f"{case}__{run}.csv")
            assert np.array_equal(replay["release_decision_m3s"], found.release_schedule_m3s(weight, 48))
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
                                                                "deterministic-climatology", "sop", HISTORICAL)}
    # Two years pair all of them: n = 2, no test can win.
    assert {r["n"] for r in rows} == {"2"}
    # Nothing is bold: nothing won a paired test.
    assert "**" not in (out / "report.md").read_text()


def test_no_run_beats_the_bound_and_its_replays_give_the_j_it_claims(small):
    out, _ = small
    rows = _csv(out / "bound_check.csv")
    # Every case at both weights: the bound's own replay and every finished run of the tables.
    assert {(r["case"], float(r["flood_weight"])) for r in rows} == {(c, w) for c in CASES for w in (1e3, 1e5)}
    replays = [r for r in rows if r["run"].startswith("perfect-foresight")]
    assert len(replays) == 6 and {r["verdict"] for r in replays} == {"replay gives the claim"}
    assert all(abs(float(r["relative_difference"])) <= 1e-6 for r in replays)
    others = [r for r in rows if not r["run"].startswith("perfect-foresight")]
    assert {r["run"] for r in others} == set(RUNS) - {"perfect-foresight"}
    assert "BEATS THE BOUND" not in {r["verdict"] for r in others}
    assert all(float(r["objective"]) >= float(r["bound_objective"]) for r in others)
    # lario bound scored the historical release and the sop rule itself: the FMU runs score the same (the
    # controller's sop strategy is lario bound's rule).
    for name in (HISTORICAL, "sop"):
        scored = [r for r in others if r["run"] == name]
        assert len(scored) == 6 and all(float(r["lario_bound_relative_difference"]) <= 1e-9 for r in scored), name


def _bound_days(plan: list[dict], release: str, level: str) -> RunDays:
    return RunDays(np.array([d[level] for d in plan]), np.array([d[release] for d in plan]),
                   np.array([d["demand_m3s"] for d in plan]),
                   np.array([day_of_year_365(dt.date.fromisoformat(d["date"])) for d in plan]))


def test_the_operating_objective_scores_as_lario_bound_does(lario_bin, lake_data_dir, tmp_path):
    # 2007 (the historical regulation ends below its start: a terminal shortfall) and 2010
    # (flood days for both baselines), one flood weight and a terminal weight: the Python
    # scoring of lario bound's daily series (its plan's replay, the historical regulation and
    # sop, beside the plan in its CSV) gives its J term by term.
    summary, daily = tmp_path / "bound.json", tmp_path / "days.csv"
    subprocess.run([str(lario_bin), "bound", "--years", "2007,2010", "--terminal-weight", "1e4", "--out", str(summary),
                    "--csv", str(daily), "--quiet"], check=True)
    windows = json.loads(summary.read_text())["windows"]
    plans = _csv(daily)
    for key in plans[0]:
        if key not in ("window_start", "date", "regime"):
            for row in plans:
                row[key] = float(row[key])
    settings = MetricSettings(dry_level_m=-0.2, flood_level_m=1.24, environmental_flow_m3s=5.0)
    terminal = 0
    for window in windows:
        run = window["runs"][0]
        objective = OperatingObjective.from_json(run["objective"])
        plan = [r for r in plans if r["window_start"] == window["start"]]
        for release, level, expected in (("release_m3s", "level_end_m", run["replayed"]),
                                         ("historical_release_m3s", "historical_level_end_m",
                                          run["baselines"]["historical"]),
                                         ("sop_release_m3s", "sop_level_end_m", run["baselines"]["sop"])):
            mine = operating_cost(_bound_days(plan, release, level), objective, settings)
            for term, value in expected.items():
                assert mine[term] == pytest.approx(value, rel=1e-12, abs=1e-12), (window["start"], release, term)
            terminal += expected["terminal_cost"] > 0
    assert terminal >= 1 and any(w["runs"][0]["baselines"]["sop"]["flood_cost"] > 0 for w in windows)


def _hourly(days: RunDays, level_start_m: float) -> dict:
    """Hourly columns with the daily levels on each day's line and the daily releases held."""
    levels = np.concatenate([[level_start_m], days.level_end_of_day_m])
    hours = np.arange(1, 25) / 24
    return {"time_s": 3600.0 * np.arange(1, 24 * len(days.release_m3s) + 1),
            "level_m": np.concatenate([a + (b - a) * hours for a, b in zip(levels[:-1], levels[1:])]),
            "release_m3s": np.repeat(days.release_m3s, 24), "demand_m3s": np.repeat(days.demand_m3s, 24)}


def test_a_run_below_the_bound_or_a_replay_off_its_claim_is_flagged(lario_bin, lake_data_dir, tmp_path):
    # A summer window of 2007 from near the dry level (the demand cannot be met: the bound's J
    # is not 0). Three made-up task files:
    # the plan as the bound claims it (replay gives the claim), the plan with 1 m3/s less on
    # one day (off the claim), and a run that supplies a demand of zero (J below the bound's).
    first, level = dt.date(2007, 8, 1), -0.19
    bound.compute(tmp_path, "w", first, 3, level, [bound.FLOOD_WEIGHT])
    found = bound.load(tmp_path, "w")
    assert found.claimed(bound.FLOOD_WEIGHT) > 0
    # The bound is the case's only on the case's inflow.
    inflow = np.repeat(found.inflow_m3s(), 24)
    assert bound.same_inflow(found, inflow) is None
    inflow[30] += 1.0
    assert "on 2007-08-02 the case's inflow" in bound.same_inflow(found, inflow)
    plan = found.runs[bound.FLOOD_WEIGHT]["plan"]
    claimed = _bound_days(plan, "release_m3s", "level_end_m")
    off = RunDays(claimed.level_end_of_day_m, claimed.release_m3s - np.array([0.0, 1.0, 0.0]), claimed.demand_m3s,
                  claimed.days_of_year)
    greedy = RunDays(claimed.level_end_of_day_m, claimed.release_m3s, 0 * claimed.demand_m3s, claimed.days_of_year)
    start = {"start": dt.datetime.combine(first, dt.time()).isoformat()}
    (tmp_path / "tasks").mkdir()
    for run, days in (("perfect-foresight", claimed), ("oracle", greedy), ("historical", claimed)):
        store.record_result(tmp_path, store.Task("w", run), {"ok": True, "columns": _hourly(days, level),
                                                            "wall_time_s": 0.0, "worker": "test", "info": start})
    settings = MetricSettings(dry_level_m=-0.2, flood_level_m=1.24, environmental_flow_m3s=5.0)
    rows = {r["run"]: r for r in bound.check(tmp_path, ["w"], ["oracle", "historical"], [bound.FLOOD_WEIGHT],
                                             settings)}
    assert rows["perfect-foresight"]["verdict"] == "replay gives the claim"
    assert rows["oracle"]["verdict"] == "BEATS THE BOUND"
    assert 0 < rows["oracle"]["objective"] < found.claimed(bound.FLOOD_WEIGHT)
    assert rows["historical"]["verdict"] == "at the bound"
    store.record_result(tmp_path, store.Task("w", "perfect-foresight"), {"ok": True, "columns": _hourly(off, level),
                                                                          "wall_time_s": 0.0, "worker": "test",
                                                                          "info": start})
    rows = {r["run"]: r for r in bound.check(tmp_path, ["w"], [], [bound.FLOOD_WEIGHT], settings)}
    assert rows["perfect-foresight"]["verdict"] == "REPLAY DIFFERS"
    # The kept bound answers the same request without running lario bound again; another
    # request runs it.
    stamp = bound.result_file(tmp_path, "w").stat().st_mtime_ns
    bound.compute(tmp_path, "w", first, 3, level, [bound.FLOOD_WEIGHT])
    assert bound.result_file(tmp_path, "w").stat().st_mtime_ns == stamp
    bound.compute(tmp_path, "w", first, 2, level, [bound.FLOOD_WEIGHT])
    assert bound.load(tmp_path, "w").days == 2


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
    bounds = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "bound").iterdir()}
    second = run_benchmark(BenchmarkConfig(**SMALL), tmp_path, *fmus, workers=0, progress=False)
    assert (second.tasks_skipped, second.tasks_run, second.tasks_failed) == (3, 21, 0)
    # The bounds computed by the first invocation are kept, not recomputed.
    assert sorted(bounds) == [f"{c}.json" for c in CASES]
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "bound").iterdir()} == bounds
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
    assert cli.main(["benchmark", "--bound-flood-weights", "1e5,x", "--out", str(tmp_path / "e"), *common]) == 2
    assert "--bound-flood-weights = '1e5,x': a comma list of numbers" in capsys.readouterr().err
    assert cli.main(["benchmark", "--bound-flood-weights", "-1", "--out", str(tmp_path / "f"), *common]) == 2
    assert "flood weights [-1.0]: each must be finite and >= 0" in capsys.readouterr().err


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
