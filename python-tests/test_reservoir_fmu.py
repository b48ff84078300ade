"""The Reservoir FMU as fmpy sees it: validation, a simulate_fmu smoke run, a hand-driven loop
over the default experiment (2160 steps) with mass-balance and bounds checks, the replay of the
observed 2000, and the bad-input and illegal-call cases. The lake's constants are the FMU's own
start values (lario_cosim.defaults), so the checks follow the modelDescription.xml."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from lario_cosim import defaults, replay
from lario_cosim.cases import hourly_inflow
from lario_cosim.fmu import Slave

#: The communication step of the hand-driven checks (the FMU accepts any; hourly like the loop).
HOUR_S = 3600.0


@pytest.fixture(scope="module")
def lake_values(reservoir_fmu):
    """The Reservoir's start values, by name (area, h0, level_start, the release curves)."""
    return defaults.start_values(reservoir_fmu)


def test_validates_with_no_problems(reservoir_fmu):
    assert validate_fmu(str(reservoir_fmu)) == []


def test_simulate_fmu_smoke_run_with_an_input_signal(reservoir_fmu, lake_values):
    signal = np.array(
        [(0.0, 100.0, 50.0), (86400.0, 100.0, 50.0), (86400.0, 100.0, 150.0), (172800.0, 100.0, 150.0)],
        dtype=[("time", np.double), ("inflow", np.double), ("release_decision", np.double)],
    )
    result = simulate_fmu(
        str(reservoir_fmu),
        start_time=0.0,
        stop_time=172800.0,
        output_interval=HOUR_S,  # explicit: fmpy otherwise coarsens long runs
        input=signal,
        start_values={"ideal_actuator": True, "inflow_from_table": False},
        output=["level", "release", "storage"],
    )
    assert len(result) == 49
    assert np.allclose(np.diff(result["time"]), HOUR_S)
    # Day 1 gains 50 m3/s net, day 2 loses 50: the level returns to its start.
    gain_m = 86400 * 50.0 / lake_values["area"]
    assert result["level"][24] == pytest.approx(lake_values["level_start"] + gain_m, abs=1e-9)
    assert result["level"][-1] == pytest.approx(lake_values["level_start"], abs=1e-9)


def _lake(fmu, **parameters) -> Slave:
    """The Reservoir initialized with `parameters`, by default on its inflow input (the checks
    drive it)."""
    lake = Slave(fmu, "lake")
    lake.slave.setupExperiment(startTime=0.0, stopTime=defaults.default_experiment(fmu).steps * HOUR_S)
    lake.set(**{"inflow_from_table": False, **parameters})
    lake.slave.enterInitializationMode()
    lake.slave.exitInitializationMode()
    return lake


def test_a_hand_driven_loop_over_the_default_experiment_keeps_mass_balance_and_bounds(reservoir_fmu, lake_values):
    c = lake_values
    steps = defaults.default_experiment(reservoir_fmu).steps
    rng = np.random.default_rng(1)
    lake = _lake(reservoir_fmu)
    try:
        storage = [lake.get("storage")]
        inflow = 80 + 60 * np.abs(np.sin(np.arange(steps) / 200.0)) + rng.uniform(0, 40, steps)
        decision = rng.uniform(-50.0, 600.0, steps)  # includes infeasible decisions
        released, inflowed, levels = [], [], []
        for k in range(steps):
            lake.set(inflow=inflow[k], release_decision=decision[k])
            lake.slave.doStep(currentCommunicationPoint=k * HOUR_S, communicationStepSize=HOUR_S)
            level, s, r, q = lake.get_reals(["level", "storage", "release", "inflow_mean"])
            storage.append(s)
            released.append(r)
            inflowed.append(q)
            levels.append(level)
            assert s == pytest.approx(c["area"] * (level - c["h0"]), rel=1e-12)
        released = np.array(released)
        storage = np.array(storage)
        # Mass balance, step by step and in total.
        assert np.allclose(np.diff(storage), HOUR_S * (np.array(inflowed) - released), rtol=0, atol=1e-3)
        assert np.allclose(np.array(inflowed), inflow, rtol=1e-14, atol=0)
        # Release bounds: never negative, at least the environmental flow above h0, and never
        # above the rating curve C_r (h - alpha)^beta (lake-como-model.md section 3.3).
        before = np.concatenate([[c["level_start"]], np.array(levels)[:-1]])
        assert (released >= c["environmental_flow"] - 1e-9).all()
        rating = c["rating_coefficient"] * (before - c["rating_offset"]) ** c["rating_exponent"]
        assert (released <= rating + 1e-9).all()
        assert (storage >= 0).all()
        lake.slave.terminate()
    finally:
        lake.free()


def test_the_table_inflow_equals_the_same_values_given_as_input(reservoir_fmu, lake_values):
    days = 10
    # The bundled table starts 1999-01-01; FMI time 0 is start_date.
    from_table = replay.run_reservoir(reservoir_fmu, np.zeros(days), np.full(days, 60.0), lake_values["level_start"],
                                      from_table=True, progress=False)
    import zipfile

    with zipfile.ZipFile(reservoir_fmu) as archive:
        rows = [line.split(",") for line in archive.read("resources/inflow.csv").decode().splitlines()[1:]]
    by_day = {r[0][:10]: float(r[1]) for r in rows}
    start = defaults.start_date(reservoir_fmu).date()
    inflow = np.array([by_day[(start + dt.timedelta(days=d)).isoformat()] for d in range(days)])
    from_input = replay.run_reservoir(reservoir_fmu, inflow, np.full(days, 60.0), lake_values["level_start"], progress=False)
    assert np.array_equal(from_table, from_input)


def test_by_default_the_inflow_is_the_bundled_record_and_an_ignored_inflow_input_is_warned_about(reservoir_fmu):
    """inflow_from_table defaults to true (the paper's case, which an SSP engine that applies
    no parameter set runs): the inflow input is then not used, and an importer that sets it is
    told so once."""
    inflow, previous, _ = hourly_inflow(reservoir_fmu, defaults.start_date(reservoir_fmu), 4)
    lake = Slave(reservoir_fmu, "lake")
    try:
        lake.slave.setupExperiment(startTime=0.0)
        lake.slave.enterInitializationMode()
        lake.slave.exitInitializationMode()
        assert lake.get("inflow_from_table")
        assert lake.get("inflow_mean") == previous
        means = []
        for k in range(4):
            lake.set(inflow=500.0, release_decision=100.0)
            lake.slave.doStep(currentCommunicationPoint=k * HOUR_S, communicationStepSize=HOUR_S)
            means.append(lake.get("inflow_mean"))
        np.testing.assert_array_equal(means, inflow)
        needle = "the inflow input (500 m3/s) is not used: inflow_from_table = true"
        assert lake.messages().count(needle) == 1, lake.messages()
        assert "set inflow_from_table = false" in lake.messages()
        lake.slave.terminate()
    finally:
        lake.free()


def test_replay_of_the_observed_2000_follows_the_observed_level(reservoir_fmu, lake_data_dir):
    result = replay.replay_2000(reservoir_fmu, progress=False)
    assert len(result.days) == 92
    # The record's mass balance closes to 1.0 mm RMSE per day over 1946-2010 (SOURCE.md,
    # section A, check 1), so each day's simulated level change must match the observed one to
    # that order: RMSE <= 1 mm.
    daily = result.daily_increment_error_m()
    assert np.sqrt(np.mean(daily**2)) <= 1.0e-3
    # Run free for 91 days, independent daily errors of <= 1 mm RMSE add up like a random walk:
    # sqrt(91) * 1 mm = 9.5 mm, so the whole trajectory must stay within 1 cm of the record.
    assert np.abs(result.error_m).max() <= 1.0e-2
    # The replay really went through the dry period the paper discusses (min -0.365 m observed).
    assert result.simulated_level_m.min() < -0.3


def test_a_nan_input_is_an_fmi_call_exception_naming_the_variable(reservoir_fmu):
    lake = _lake(reservoir_fmu)
    try:
        with pytest.raises(FMICallException):
            lake.set(release_decision=float("nan"))
        assert "release_decision = NaN is not a finite number" in lake.messages()
    finally:
        lake.free()


def test_illegal_call_sequence_as_fmpy_sees_it(reservoir_fmu):
    lake = Slave(reservoir_fmu, "lake")
    try:
        with pytest.raises(FMICallException):
            lake.slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=HOUR_S)
        assert "illegal call sequence: fmi2DoStep in state instantiated" in lake.messages()
    finally:
        lake.free()


def test_setting_a_fixed_parameter_after_initialization_fails(reservoir_fmu):
    lake = _lake(reservoir_fmu)
    try:
        with pytest.raises(FMICallException):
            lake.set(area=1.0e8)
        assert "fixed parameter" in lake.messages()
    finally:
        lake.free()


@pytest.mark.parametrize(
    "parameters, needle",
    [
        ({"area": 0.0}, "parameter area = 0 is outside its declared range [1, 1000000000000]"),
        ({"level_start": -1.5}, "level_start = -1.5 m is below level_floor = -1 m"),
        ({"inflow_from_table": True, "inflow_table": "../inflow.csv"}, "parameter inflow_table"),
        ({"start_date": "2000-02-30"}, "parameter start_date"),
        ({"inflow_from_table": True, "inflow_table": "missing.csv"}, "missing.csv"),
    ],
)
def test_invalid_parameters_fail_initialization_with_a_message(reservoir_fmu, parameters, needle):
    lake = Slave(reservoir_fmu, "lake")
    try:
        lake.set(**parameters)
        lake.slave.enterInitializationMode()
        with pytest.raises(FMICallException):
            lake.slave.exitInitializationMode()
        assert needle in lake.messages()
    finally:
        lake.free()


def test_a_wrong_guid_fails_to_instantiate(reservoir_fmu):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(reservoir_fmu))
    slave = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=extract(str(reservoir_fmu)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave.instantiate()


def test_fmu_state_round_trip_through_fmpy(reservoir_fmu):
    lake = _lake(reservoir_fmu)
    try:
        for k in range(5):
            lake.set(inflow=100.0, release_decision=20.0 * k)
            lake.slave.doStep(currentCommunicationPoint=k * HOUR_S, communicationStepSize=HOUR_S)
        state = lake.slave.getFMUstate()
        serialized = lake.slave.serializeFMUstate(state)
        lake.slave.freeFMUstate(state)
        lake.set(release_decision=300.0)
        lake.slave.doStep(currentCommunicationPoint=5 * HOUR_S, communicationStepSize=HOUR_S)
        after = lake.get("level")
        restored = lake.slave.deSerializeFMUstate(serialized)
        lake.slave.setFMUstate(restored)
        lake.slave.freeFMUstate(restored)
        # The state holds the inputs too: the restored decision is the one of step 4.
        assert lake.get("release_decision") == 80.0
        lake.set(release_decision=300.0)
        lake.slave.doStep(currentCommunicationPoint=5 * HOUR_S, communicationStepSize=HOUR_S)
        assert lake.get("level") == after
    finally:
        lake.free()
