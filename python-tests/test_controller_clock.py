"""The controller keeps its own clock (issue 28, item 9): whatever the communication steps, the
ScenarioMPC plans at every multiple of its control step (3600 s) from the start and holds its
decision in between. Driven through fmpy alone, for the FMI 2.0 and the FMI 3.0 FMU:

- 15 552 s (the FMU Compliance Checker's default, stopTime/500 of the 2160-hour default
  experiment): each step plans 4 whole periods and the start of a fifth, 1 152 s of which
  fall in the step; the first step plans at 0, 1, 2, 3 and 4 h, the second at 5 to 8 h;
- 1 800 s: a plan every other step, the decision held over the step between;
- with the same inputs at every point, each plan equals the 3600 s run's plan at that time
  (its decision and its diagnostics), so the results agree at the common times;
- the Reservoir takes any step too, and fmpy's simulate_fmu runs both FMUs with the
  checker's step and no other option.

The FMU Compliance Checker itself is not run here (it is not packaged for pip or apt); this
drives the FMUs with its default step through fmpy instead."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from lario_cosim import paths

HOUR = 3600.0
CHECKER_STEP = 15_552.0
#: Outputs a plan sets (its decision and diagnostics), compared between runs; the timings
#: measure the machine, not the plan.
PLAN_OUTPUTS = ["release_decision", "inflow_next_mean", "inflow_next_p10", "inflow_next_p90",
                "predicted_min_level", "demand_now", "plan_objective"]
#: A small K keeps the runs quick; the scenario strategy still refits and samples each plan.
PARAMETERS = {"scenario_count": 20}


class Controller:
    """The ScenarioMPC through fmpy's FMU2Slave or FMU3Slave, variables by name."""

    def __init__(self, fmu: Path, unzipdir: str, name: str):
        md = read_model_description(str(fmu))
        self.version = md.fmiVersion
        self.vars = {v.name: v for v in md.modelVariables}
        kwargs = dict(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        if self.version.startswith("3"):
            self.slave = FMU3Slave(**kwargs)
            self.slave.instantiate()
        else:
            self.slave = FMU2Slave(**kwargs)
            self.slave.instantiate()
            self.slave.setupExperiment(startTime=0.0)

    def _vr(self, name):
        return [self.vars[name].valueReference]

    def set_real(self, name: str, value: float):
        if self.version.startswith("3"):
            self.slave.setFloat64(self._vr(name), [value])
        else:
            self.slave.setReal(self._vr(name), [value])

    def set_int(self, name: str, value: int):
        if self.version.startswith("3"):
            self.slave.setInt32(self._vr(name), [value])
        else:
            self.slave.setInteger(self._vr(name), [value])

    def real(self, name: str) -> float:
        if self.version.startswith("3"):
            return self.slave.getFloat64(self._vr(name))[0]
        return self.slave.getReal(self._vr(name))[0]

    def initialize(self):
        if self.version.startswith("3"):
            self.slave.enterInitializationMode(startTime=0.0)
        else:
            self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def step(self, t: float, h: float):
        self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()


def run(fmu: Path, step_s: float, steps: int, level_between: float | None = None) -> list[dict]:
    """`steps` doSteps of `step_s` from 0 with level 0.025 m and inflow 100 m3/s at every plan
    time; at other communication points the level is `level_between` when given (a plan that
    read it would differ). Returns the outputs after each step."""
    unzipdir = extract(str(fmu))
    controller = Controller(fmu, unzipdir, f"clock-{step_s:g}")
    for name, value in PARAMETERS.items():
        controller.set_int(name, value)
    controller.set_real("inflow", 100.0)
    controller.initialize()
    rows = []
    for n in range(steps):
        t = n * step_s
        on_grid = abs(t / HOUR - round(t / HOUR)) < 1e-9
        controller.set_real("level", 0.025 if on_grid or level_between is None else level_between)
        controller.set_real("inflow", 100.0)
        controller.step(t, step_s)
        rows.append({name: controller.real(name) for name in PLAN_OUTPUTS + ["plan_time", "solve_time"]})
    controller.close()
    return rows


@pytest.fixture(scope="module", params=["fmi2", "fmi3"])
def fmu(request, controller_fmu, controller_fmu3) -> Path:
    return controller_fmu if request.param == "fmi2" else controller_fmu3


@pytest.fixture(scope="module")
def hourly(fmu) -> list[dict]:
    return run(fmu, HOUR, 9)


def plan_of(row: dict) -> list[float]:
    return [row[name] for name in PLAN_OUTPUTS]


def test_the_checkers_step_plans_four_periods_and_the_start_of_a_fifth(fmu, hourly):
    rows = run(fmu, CHECKER_STEP, 2)
    # The first step [0, 15552) plans at 0..4 h, the second [15552, 31104) at 5..8 h.
    assert [row["plan_time"] for row in rows] == [4 * HOUR, 8 * HOUR]
    assert plan_of(rows[0]) == plan_of(hourly[4])
    assert plan_of(rows[1]) == plan_of(hourly[8])
    assert all(row["solve_time"] > 0 for row in rows)


def test_half_hour_steps_plan_every_other_step_and_hold_the_decision(fmu, hourly):
    rows = run(fmu, 1800.0, 12, level_between=1.5)
    for n, row in enumerate(rows):
        # Step n covers [n·1800, (n+1)·1800): it plans when it starts on the hour.
        assert row["plan_time"] == (n // 2) * HOUR, n
        assert plan_of(row) == plan_of(hourly[n // 2]), n
        if n % 2:
            assert row["solve_time"] == 0.0, "a step without a plan solves nothing"
        else:
            assert row["solve_time"] > 0.0


def test_fmpy_simulates_both_fmus_with_the_checkers_default_step(fmu, reservoir_fmu, reservoir_fmu3):
    reservoir = reservoir_fmu if fmu.name == "ScenarioMPC.fmu" else reservoir_fmu3
    stop = 3 * CHECKER_STEP
    result = simulate_fmu(str(fmu), stop_time=stop, step_size=CHECKER_STEP, output_interval=CHECKER_STEP,
                          output=["release_decision", "plan_time"])
    np.testing.assert_array_equal(result["plan_time"], [0.0, 4 * HOUR, 8 * HOUR, 12 * HOUR])
    assert np.all(np.isfinite(result["release_decision"]))
    lake = simulate_fmu(str(reservoir), stop_time=stop, step_size=CHECKER_STEP, output_interval=CHECKER_STEP,
                        output=["level"])
    assert len(lake["level"]) == 4 and np.all(np.isfinite(lake["level"]))
