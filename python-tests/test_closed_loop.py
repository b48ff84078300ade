"""The ScenarioMPC FMU in closed loop with the Reservoir FMU, as fmpy drives it: the paper's
case (the FMUs' default experiment, 2160 steps) for every strategy, physics invariants,
determinism, the oracle's future, the fallback, FMU state, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from lario_cosim import defaults
from lario_cosim.closed_loop import compute_metrics, run_closed_loop
from lario_cosim.defaults import PLAN_STATUS, SCENARIO_MODELS, STRATEGIES
from lario_cosim.fmu import Slave
from lario_cosim.scenario_case import hourly_inflow, simulate

FALLBACK = PLAN_STATUS["fallback"]
#: Every closed-loop run of the paper's case: the forecasting strategies once per scenario model.
RUNS = defaults.runs(STRATEGIES, SCENARIO_MODELS)
# CI runs the scenario strategy with K = 20 (the benchmark runs the paper's K = 380).
CI_SCENARIOS = 20


def test_controller_validates_with_no_problems(controller_fmu):
    assert validate_fmu(str(controller_fmu)) == []


@pytest.fixture(scope="module")
def case(controller_fmu, reservoir_fmu):
    """The paper's case as the FMUs declare it."""
    c, r = defaults.start_values(controller_fmu), defaults.start_values(reservoir_fmu)
    return {"steps": defaults.default_experiment(controller_fmu).steps,
            "step_s": defaults.default_experiment(controller_fmu).step_s,
            "start": defaults.start_date(reservoir_fmu), "horizon": c["horizon"],
            "area_m2": r["area"], "h0_m": r["h0"], "level_start_m": r["level_start"],
            "release_min_m3s": c["release_min"], "release_max_m3s": c["release_max"]}


@pytest.fixture(scope="module")
def paper_case(tmp_path_factory, controller_fmu, reservoir_fmu):
    out = tmp_path_factory.mktemp("paper_case")
    # hours=None: the controller's DefaultExperiment (the paper's 2160 h).
    metrics = simulate(STRATEGIES, None, out, controller_fmu, reservoir_fmu,
                       controller_parameters={"scenario_count": CI_SCENARIOS}, progress=False)
    return out, metrics


def _series(out, strategy):
    data = np.genfromtxt(out / strategy / "timeseries.csv", delimiter=",", names=True)
    return {name: data[name] for name in data.dtype.names}


def test_the_paper_case_runs_for_every_strategy_with_the_fixed_layout(paper_case, case):
    out, metrics = paper_case
    assert (out / "report.md").is_file()
    assert (out / "level_release.png").stat().st_size > 10_000
    assert (out / "cumulative_cost.png").stat().st_size > 10_000
    assert set(metrics) == set(RUNS) and len(RUNS) == 7  # the paper's four (two models each) and sop
    for strategy in RUNS:
        series = _series(out, strategy)
        for column in ("time_s", "level_m", "storage_m3", "inflow_m3s", "release_m3s", "release_decision_m3s", "demand_m3s"):
            assert len(series[column]) == case["steps"], column
        saved = json.loads((out / strategy / "metrics.json").read_text())
        for key in ("min_level_m", "dry_hours", "deficit_peak_m3s", "deficit_hours", "cumulative_cost", "solve_time_total_s"):
            assert key in saved
        # The metrics on disk are those of the time series.
        recomputed = compute_metrics(series)
        assert saved["dry_hours"] == recomputed["dry_hours"]
        assert saved["cumulative_cost"] == pytest.approx(recomputed["cumulative_cost"], rel=1e-12)
        # A fallback replaces a solver answer that failed or was worse than the previous plan
        # shifted; each one is flagged (plan_status fallback) and logged. With the oracle holding the lake
        # exactly at the dry level, the optimum sits at the apex of the storage cones, where both
        # interior-point solvers occasionally return such an answer (about 0.5 % of the steps on
        # the 2000 record): it must stay rare.
        assert saved["fallback_steps"] == int((series["plan_status"] == FALLBACK).sum())
        assert saved["fallback_steps"] <= 0.01 * case["steps"], strategy


def test_physics_and_bounds_hold_in_closed_loop(paper_case, case):
    out, _ = paper_case
    area, h0 = case["area_m2"], case["h0_m"]
    for strategy in RUNS:
        s = _series(out, strategy)
        storage = np.concatenate([[area * (case["level_start_m"] - h0)], s["storage_m3"]])
        assert np.allclose(np.diff(storage), case["step_s"] * (s["inflow_m3s"] - s["release_m3s"]), rtol=0, atol=1e-2)
        assert np.allclose(s["storage_m3"], area * (s["level_m"] - h0), rtol=1e-12)
        assert (s["release_decision_m3s"] >= case["release_min_m3s"] - 1e-9).all()
        assert (s["release_decision_m3s"] <= case["release_max_m3s"] + 1e-9).all()
        assert (s["release_m3s"] >= 0).all()
        assert np.isfinite(s["level_m"]).all()


def test_the_scenario_strategy_is_more_cautious_than_the_climatology(paper_case):
    # The paper's Table 2 and section 4.1: planning against many scenarios keeps the lake higher
    # at its lowest point than planning against the climatology (which over-predicts the dry
    # 2000 inflow). 1 mm of slack for the rounding of two different solves.
    _, metrics = paper_case
    for model in SCENARIO_MODELS:
        assert metrics[f"scenario@{model}"]["min_level_m"] >= metrics["deterministic-climatology"]["min_level_m"] - 1e-3


def test_both_scenario_models_ran_with_their_own_scenarios(paper_case):
    # The daily model knows the day it is filling: from the second hour of each day its next-hour
    # band is one value; the hourly Prophet's next-hour band is always wide (clipped at 0 below).
    out, _ = paper_case
    daily, hourly = _series(out, "scenario@prophet-daily-ar"), _series(out, "scenario@prophet-hourly")
    within_day = (np.arange(len(daily["time_s"])) % 24) != 0
    assert np.array_equal(daily["inflow_next_p10_m3s"][within_day], daily["inflow_next_p90_m3s"][within_day])
    assert (hourly["inflow_next_p90_m3s"] - hourly["inflow_next_p10_m3s"] > 1.0).all()
    assert (daily["inflow_next_p10_m3s"] > 0).all()


def test_the_oracle_receives_the_true_future(controller_fmu, reservoir_fmu, case):
    inflow, previous, _ = hourly_inflow(reservoir_fmu, case["start"], 48 + case["horizon"])
    result = run_closed_loop(controller_fmu, reservoir_fmu, "oracle", inflow, 48, progress=False,
                             previous_inflow_m3s=previous)
    # The planned next-hour inflow is the inflow that then happened, hour by hour.
    assert np.array_equal(result.columns["inflow_next_mean_m3s"], result.columns["inflow_m3s"])


def test_the_same_seed_gives_an_identical_csv(tmp_path, controller_fmu, reservoir_fmu):
    texts = []
    for run in ("a", "b"):
        simulate(["scenario"], 24, tmp_path / run, controller_fmu, reservoir_fmu,
                 controller_parameters={"scenario_count": CI_SCENARIOS, "seed": 7}, progress=False,
                 scenario_models=["prophet-daily-ar"])
        text = (tmp_path / run / "scenario@prophet-daily-ar" / "timeseries.csv").read_text()
        # Solve and fit times are wall-clock measurements; everything else must be identical.
        columns = text.splitlines()[0].split(",")
        timed = {columns.index(c) for c in ("solve_time_s", "refit_time_s", "sample_time_s")}
        texts.append([[cell for i, cell in enumerate(line.split(",")) if i not in timed] for line in text.splitlines()])
    assert texts[0] == texts[1]
    simulate(["scenario"], 24, tmp_path / "c", controller_fmu, reservoir_fmu,
             controller_parameters={"scenario_count": CI_SCENARIOS, "seed": 8}, progress=False,
             scenario_models=["prophet-daily-ar"])
    other = (tmp_path / "c" / "scenario@prophet-daily-ar" / "timeseries.csv").read_text().splitlines()
    column = texts[0][0].index("inflow_next_p90_m3s")
    assert [row[column] for row in texts[0][1:]] != [line.split(",")[other[0].split(",").index("inflow_next_p90_m3s")] for line in other[1:]]


def test_a_deliberately_failing_solver_shows_the_fallback_and_the_loop_goes_on(controller_fmu, reservoir_fmu, case):
    inflow, previous, _ = hourly_inflow(reservoir_fmu, case["start"], 30)
    result = run_closed_loop(controller_fmu, reservoir_fmu, "deterministic-climatology", inflow, 6,
                             controller_parameters={"solver_max_iterations": 1}, progress=False,
                             previous_inflow_m3s=previous)
    assert (result.columns["plan_status"] == FALLBACK).all()
    assert any("fallback" in line for line in result.log)
    # The first fallback is the demand clamped to the bounds, later ones the shifted plan.
    assert result.columns["release_decision_m3s"][0] == pytest.approx(result.columns["demand_m3s"][0])


def _controller(fmu, **parameters):
    ctrl = Slave(fmu, "mpc")
    ctrl.slave.setupExperiment(startTime=0.0)
    ctrl.set(**parameters)
    ctrl.slave.enterInitializationMode()
    ctrl.slave.exitInitializationMode()
    return ctrl


def test_fmu_state_covers_the_forecaster_and_the_last_plan(controller_fmu, case):
    step = case["step_s"]
    ctrl = _controller(controller_fmu, scenario_count=CI_SCENARIOS)
    try:
        def steps(first, n):
            decisions = []
            for k in range(first, first + n):
                ctrl.set(level=0.02 - 0.001 * k, inflow=40.0 + k)
                ctrl.slave.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
                decisions.append((ctrl.get("release_decision"), ctrl.get("inflow_next_p90")))
            return decisions

        steps(0, 5)
        state = ctrl.slave.getFMUstate()
        serialized = ctrl.slave.serializeFMUstate(state)
        first = steps(5, 4)
        ctrl.slave.setFMUstate(state)
        again = steps(5, 4)
        ctrl.slave.freeFMUstate(state)
    finally:
        ctrl.free()
    fresh = Slave(controller_fmu, "fresh")
    try:
        restored = fresh.slave.deSerializeFMUstate(serialized)
        fresh.slave.setFMUstate(restored)
        decisions = []
        for k in range(5, 9):
            fresh.set(level=0.02 - 0.001 * k, inflow=40.0 + k)
            fresh.slave.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
            decisions.append((fresh.get("release_decision"), fresh.get("inflow_next_p90")))
    finally:
        fresh.free()
    # The forecaster's history and fit are restored exactly: the sampled scenarios are bit-identical.
    assert [p90 for _, p90 in again] == [p90 for _, p90 in first]
    assert [p90 for _, p90 in decisions] == [p90 for _, p90 in first]
    # Clarabel's cached solver is not part of the state (it is rebuilt after a restore, and its
    # equilibration depends on the first problem it saw), so the plans agree to the solver's
    # accuracy rather than bit for bit.
    for (u, _), (v, _), (w, _) in zip(first, again, decisions):
        assert v == pytest.approx(u, rel=1e-9) and w == pytest.approx(u, rel=1e-9)


def test_a_nan_input_is_an_error_naming_it(controller_fmu):
    ctrl = _controller(controller_fmu, strategy=1)
    try:
        with pytest.raises(FMICallException):
            ctrl.set(level=float("nan"))
        assert "level = NaN is not a finite number" in ctrl.messages()
    finally:
        ctrl.free()


@pytest.mark.parametrize(
    "parameters, needle",
    [
        ({"horizon": 0}, "parameter horizon = 0 is outside its declared range [1, 48]"),
        ({"horizon": 49}, "parameter horizon = 49 is outside its declared range [1, 48]"),
        ({"release_min": 100.0, "release_max": 50.0}, "parameter release_max = 50"),
        ({"scenario_count": 0, "epsilon": 1.5}, "parameter epsilon = 1.5"),
        ({"history_file": "missing.csv"}, "missing.csv"),
        ({"demand_file": "nope.txt"}, "nope.txt"),
    ],
)
def test_bad_parameters_and_resources_fail_initialization_with_a_message(controller_fmu, parameters, needle):
    ctrl = Slave(controller_fmu, "mpc")
    try:
        ctrl.set(**parameters)
        ctrl.slave.enterInitializationMode()
        with pytest.raises(FMICallException):
            ctrl.slave.exitInitializationMode()
        assert needle in ctrl.messages(), ctrl.messages()
    finally:
        ctrl.free()


@pytest.mark.parametrize("name, code, type_name", [("strategy", 7, "Strategy"), ("solver", 9, "Solver")])
def test_an_enumeration_code_outside_its_items_is_refused_when_set(controller_fmu, name, code, type_name):
    # The integer a master sets directly (past Slave.set's check, the next test): the FMU refuses
    # it at once with fmi2Error, naming the items.
    ctrl = Slave(controller_fmu, "mpc")
    try:
        with pytest.raises(FMICallException):
            ctrl.slave.setInteger([ctrl.vr(name)], [code])
        assert f"{name} = {code} is not an item of its Enumeration {type_name}: 0 " in ctrl.messages()
    finally:
        ctrl.free()


def test_slave_refuses_an_enumeration_item_the_type_does_not_have_naming_the_items(controller_fmu):
    ctrl = Slave(controller_fmu, "mpc")
    try:
        for name, value in (("solver", "simplex"), ("strategy", 7)):
            with pytest.raises(ValueError, match=rf"{name} = {value!r} is not an item of its type \w+: 0 "):
                ctrl.set(**{name: value})
        ctrl.set(solver="clarabel", strategy=1)
        ctrl.slave.enterInitializationMode()
        assert (ctrl.get("solver"), ctrl.get("strategy")) == (2, 1)
    finally:
        ctrl.free()


def test_scenario_count_zero_derives_k_from_epsilon_and_beta(controller_fmu):
    # Paper section 3.1: epsilon = 0.2, beta = 1e-6, H = 24 give ceil(378.3) = 379 by the
    # formula (the paper rounds to 380); the exact binomial bound gives 258.
    for bound, expected in ((0, 379), (1, 258)):
        ctrl = _controller(controller_fmu, scenario_count=0, scenario_bound=bound)
        try:
            assert ctrl.get("scenarios_used") == expected
        finally:
            ctrl.free()
