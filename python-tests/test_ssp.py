"""dist/LakeComo.ssp, the closed loop as an SSP 1.0 system, run by a co-simulation engine that
lario does not drive itself: the Open Simulation Platform's libcosim (libcosimpy from PyPI).

libcosim steps every unit at once and exchanges values afterwards, so the plant applies each
decision one step after the controller made it, except over the first step, where it applies
the controller's first plan made in initialization. lario-cosim's `order="parallel"` is that
schedule, so the two runs must agree exactly; the first hour's release must be lario-cosim's
first decision (the controller-first order of `lario-cosim simulate`).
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


@pytest.fixture(scope="module")
def runs(ssp, controller_fmu, reservoir_fmu):
    engine = _libcosim_run(ssp, HOURS)
    start = defaults.start_date(reservoir_fmu)
    inflow, previous, _ = hourly_inflow(reservoir_fmu, start, HOURS + 48)
    loops = {order: run_closed_loop(controller_fmu, reservoir_fmu, "scenario", inflow, HOURS,
                                    progress=False, previous_inflow_m3s=previous, order=order)
             for order in ("parallel", "controller-first")}
    return engine, loops


def test_libcosim_runs_the_closed_loop_with_the_papers_parameters(runs):
    engine, _ = runs
    assert np.all(engine["scenarios_used"] == 380)
    assert np.all(np.isfinite(engine["level"]))


def test_the_first_hour_releases_the_controllers_first_plan(runs):
    engine, loops = runs
    first = loops["controller-first"].columns["release_decision_m3s"][0]
    # Not the start value 0 (which the curves turn into the 5 m3/s environmental flow).
    assert first > 5.0
    # Within the release curves the plant releases exactly the decision.
    assert loops["controller-first"].columns["release_m3s"][0] == first
    assert engine["release"][0] == first


def test_libcosim_gives_lario_cosims_parallel_schedule_exactly(runs):
    engine, loops = runs
    parallel = loops["parallel"].columns
    # The decision made over step k is the one the plant applies over step k + 1.
    np.testing.assert_array_equal(engine["release_decision"][:-1], parallel["release_decision_m3s"][1:])
    np.testing.assert_array_equal(engine["release"], parallel["release_m3s"])
    np.testing.assert_array_equal(engine["level"], parallel["level_m"])


def test_the_parallel_schedule_is_the_controller_first_one_a_step_late(runs):
    _, loops = runs
    parallel = loops["parallel"].columns["release_decision_m3s"]
    sequential = loops["controller-first"].columns["release_decision_m3s"]
    # Both start from the first plan; then the parallel plant applies at step k the decision
    # made at k - 1, from the level of its own (slightly different) trajectory.
    assert parallel[0] == sequential[0]
    assert parallel[1] == sequential[0]
