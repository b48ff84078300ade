"""dist/LakeComo.ssp, the closed loop as an SSP 1.0 system, run by three co-simulation engines
that lario does not drive itself, each as a user runs it, with no parameter set named: the Open
Simulation Platform's libcosim (libcosimpy), Ecos (ecospy) and fmpy's `simulate_ssp`.

The paper's case is the FMUs' start values (the Reservoir reads the inflow from its table by
default), so an engine that applies no parameter set runs it: Ecos applies a set only when it is
named and fmpy's runner never applies the SSD's bindings, libcosim applies the inline set, which
only restates those start values.

libcosim and Ecos step every unit at once and exchange values afterwards, so the plant applies
each decision one step after the controller made it, except over the first step, where it
applies the controller's first plan made in initialization. lario-cosim's `order="parallel"` is
that schedule, so the runs must agree exactly; the first hour's release must be lario-cosim's
first decision (the controller-first order of `lario-cosim simulate`). fmpy's runner has the
same schedule but starts every connector at 0 and passes nothing on from initialization: over
its first step the plant gets the decision 0 (and releases the environmental flow) and the
controller the level and inflow 0.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd

from lario_cosim import paths
from lario_cosim.closed_loop import run_closed_loop
from lario_cosim.scenario_case import hourly_inflow
from lario_cosim import defaults

SSP = paths.DIST / "LakeComo.ssp"
HOURS = 24
HOUR_NS = 3600 * 10**9


@pytest.fixture(scope="module")
def ssp(controller_fmu, reservoir_fmu) -> Path:
    assert SSP.is_file(), f"{SSP} is missing: run make fmus"
    return SSP


def test_the_ssd_is_valid_ssp_1_0_and_holds_both_fmus(ssp, tmp_path):
    with zipfile.ZipFile(ssp) as archive:
        names = set(archive.namelist())
        archive.extractall(tmp_path)
    assert {"SystemStructure.ssd", "resources/Reservoir.fmu", "resources/ScenarioMPC.fmu"} <= names
    # fmpy validates the SSD against the SSP 1.0 schema while reading it.
    ssd = read_ssd(str(ssp), validate=True)
    elements = {e.name: e for e in ssd.system.elements}
    assert set(elements) == {"reservoir", "controller"}
    connections = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
                   for c in ssd.system.connections}
    assert connections == {
        ("reservoir", "level", "controller", "level"),
        ("reservoir", "inflow_mean", "controller", "inflow"),
        ("controller", "release_decision", "reservoir", "release_decision"),
    }
    text = (tmp_path / "SystemStructure.ssd").read_text()
    step = defaults.default_experiment(paths.CONTROLLER_FMU).step_s
    assert f'baseStepSize="{step}"' in text
    assert '<ssv:Parameter name="scenario_count"><ssv:Integer value="380"/>' in text


def _libcosim_run(ssp: Path, hours: int) -> dict[str, np.ndarray]:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    execution = CosimExecution.from_ssp_file(str(ssp))
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    index = {name: execution.slave_index_from_instance_name(name) for name in ("reservoir", "controller")}
    assert None not in index.values(), execution.slave_infos()
    refs = {
        (slave, v.name.decode()): v.reference
        for slave, i in index.items()
        for v in execution.slave_variables(i)
    }

    def read(slave: str, names: list[str]) -> list[float]:
        return observer.last_real_values(index[slave], [refs[(slave, n)] for n in names])

    # Row k: the plant's mean release over [t_k, t_k+1) and its level at t_k+1, the decision
    # the controller made in its step over [t_k, t_k+1) (output at t_k+1).
    rows = {"release_decision": [], "release": [], "level": [], "scenarios_used": []}
    for _ in range(hours):
        assert execution.step(1)
        release, level = read("reservoir", ["release", "level"])
        rows["release"].append(release)
        rows["level"].append(level)
        rows["release_decision"].append(read("controller", ["release_decision"])[0])
        rows["scenarios_used"].append(
            observer.last_integer_values(index["controller"], [refs[("controller", "scenarios_used")]])[0])
    return {k: np.asarray(v, dtype=float) for k, v in rows.items()}


def _ecos_run(ssp: Path, hours: int) -> dict[str, np.ndarray]:
    """Ecos as its README runs an SSP: the step size, init() with no parameter set, steps."""
    from ecospy.EcosSimulation import EcosSimulation

    rows = {"release_decision": [], "release": [], "level": [], "scenarios_used": []}
    with EcosSimulation(ssp_path=str(ssp), step_size=3600.0) as sim:
        sim.init()
        for _ in range(hours):
            sim.step(1)
            rows["release"].append(sim.get_real("reservoir::release"))
            rows["level"].append(sim.get_real("reservoir::level"))
            rows["release_decision"].append(sim.get_real("controller::release_decision"))
            rows["scenarios_used"].append(sim.get_integer("controller::scenarios_used"))
        sim.terminate()
    return {k: np.asarray(v, dtype=float) for k, v in rows.items()}


def _fmpy_run(ssp: Path, hours: int) -> np.ndarray:
    """fmpy's SSP runner with no parameter set: only the time grid (it reads no
    DefaultExperiment; its default is 1 s in steps of 0.01 s)."""
    from fmpy.ssp.simulation import simulate_ssp

    return simulate_ssp(str(ssp), stop_time=hours * 3600.0, step_size=3600.0)


@pytest.fixture(scope="module")
def runs(ssp, controller_fmu, reservoir_fmu):
    engines = {"libcosim": _libcosim_run(ssp, HOURS), "ecos": _ecos_run(ssp, HOURS)}
    start = defaults.start_date(reservoir_fmu)
    inflow, previous, _ = hourly_inflow(reservoir_fmu, start, HOURS + 48)
    loops = {order: run_closed_loop(controller_fmu, reservoir_fmu, "scenario", inflow, HOURS,
                                    progress=False, previous_inflow_m3s=previous, order=order)
             for order in ("parallel", "controller-first")}
    return engines, loops


def test_the_parameter_set_only_restates_the_fmus_start_values(ssp, controller_fmu, reservoir_fmu):
    """So an engine that applies no parameter set (Ecos unless one is named, fmpy's runner)
    runs the same case as one that applies it (libcosim)."""
    ssd = read_ssd(str(ssp), validate=True)
    fmus = {"reservoir": reservoir_fmu, "controller": controller_fmu}
    checked = 0
    for element in ssd.system.elements:
        variables = {v.name: v for v in defaults.model_description(fmus[element.name]).modelVariables}
        for binding in element.parameterBindings:
            for parameter_set in binding.parameterValues:
                for parameter in parameter_set.parameters:
                    start = variables[parameter.name].start
                    if parameter.type == "Real":
                        assert float(parameter.value) == float(start), parameter.name
                    else:
                        assert parameter.value == start, parameter.name
                    checked += 1
    assert checked == 19
    assert defaults.start_value(reservoir_fmu, "inflow_from_table") is True


@pytest.mark.parametrize("engine", ["libcosim", "ecos"])
def test_the_engine_runs_the_closed_loop_with_the_papers_parameters(runs, engine):
    run = runs[0][engine]
    assert np.all(run["scenarios_used"] == 380)
    assert np.all(np.isfinite(run["level"]))


@pytest.mark.parametrize("engine", ["libcosim", "ecos"])
def test_the_first_hour_releases_the_controllers_first_plan(runs, engine):
    engines, loops = runs
    first = loops["controller-first"].columns["release_decision_m3s"][0]
    # Not the start value 0 (which the curves turn into the 5 m3/s environmental flow).
    assert first > 5.0
    # Within the release curves the plant releases exactly the decision.
    assert loops["controller-first"].columns["release_m3s"][0] == first
    assert engines[engine]["release"][0] == first


@pytest.mark.parametrize("engine", ["libcosim", "ecos"])
def test_the_engine_gives_lario_cosims_parallel_schedule_exactly(runs, engine):
    engines, loops = runs
    run, parallel = engines[engine], loops["parallel"].columns
    # The decision made over step k is the one the plant applies over step k + 1.
    np.testing.assert_array_equal(run["release_decision"][:-1], parallel["release_decision_m3s"][1:])
    np.testing.assert_array_equal(run["release"], parallel["release_m3s"])
    np.testing.assert_array_equal(run["level"], parallel["level_m"])


def test_the_parallel_schedule_is_the_controller_first_one_a_step_late(runs):
    _, loops = runs
    parallel = loops["parallel"].columns["release_decision_m3s"]
    sequential = loops["controller-first"].columns["release_decision_m3s"]
    # Both start from the first plan; then the parallel plant applies at step k the decision
    # made at k - 1, from the level of its own (slightly different) trajectory.
    assert parallel[0] == sequential[0]
    assert parallel[1] == sequential[0]


def test_fmpys_runner_runs_the_papers_case_with_no_parameter_set(ssp, runs, reservoir_fmu):
    """fmpy's `simulate_ssp` applies none of the SSD's bindings: the FMUs' start values are the
    case it runs. Over the first step it gives the plant the decision 0 (every connector starts
    at 0, nothing comes from initialization), so the plant releases the environmental flow
    instead of the first plan; after that the plant applies the decisions as libcosim's does,
    and the level is libcosim's shifted by that first hour's missing release."""
    result = _fmpy_run(ssp, HOURS)
    lake = defaults.start_values(reservoir_fmu)
    # The inflow is the paper's record, read from the Reservoir's table (not the 0 input).
    inflow, _, _ = hourly_inflow(reservoir_fmu, defaults.start_date(reservoir_fmu), HOURS)
    np.testing.assert_array_equal(result["reservoir.inflow_mean"], inflow)
    # Row k holds the connectors after step k: the level at t_k+1.
    level = result["reservoir.level"]
    first_release = inflow[0] - (level[0] - lake["level_start"]) * lake["area"] / 3600.0
    assert first_release == pytest.approx(lake["environmental_flow"], abs=1e-6)
    libcosim = runs[0]["libcosim"]
    missing_m = (libcosim["release"][0] - lake["environmental_flow"]) * 3600.0 / lake["area"]
    assert missing_m > 1e-3
    np.testing.assert_allclose(level - libcosim["level"], missing_m, rtol=0, atol=1e-9)
    # The controller plans with the paper's parameters: libcosim's decisions, to within the
    # solver's tolerance (its inputs differ by the 2 mm above, and by 0 over the first step).
    np.testing.assert_allclose(result["controller.release_decision"], libcosim["release_decision"],
                               rtol=0, atol=1e-6)
