"""The FMI 3.0 variants (dist/ScenarioMPC3.fmu, dist/Reservoir3.fmu): the FMI 3.0 schema
(vendored from the standard, v3.0.2, python-tests/schema/fmi3, BSD-2 licence beside it), fmpy's
validation, fmpy's simulate_fmu with no options, and the closed loop, which must give the FMI 2.0
loop's CSVs. The state machine's refusals and the FMU state round trip are the Rust tests of
src/fmi3/export/tests.rs; here they are checked once more through fmpy."""

from __future__ import annotations

import csv
import re
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from lxml import etree

from lario_cosim import cli, defaults, paths
from lario_cosim.fmu3 import Slave3

SCHEMA = Path(__file__).parent / "schema" / "fmi3" / "fmi3ModelDescription.xsd"
MODELS = ["ScenarioMPC", "Reservoir"]
#: Columns that measure time, not results (/work/baseline/compare.py's rule).
TIMING = {"solve_time_s", "refit_time_s", "sample_time_s"}


#: Every function of the FMI 3.0 C API (fmi3Functions.h, v3.0.2): the library exports them all,
#: those the FMUs do not support returning fmi3Error.
FMI3_FUNCTIONS = {
    "fmi3ActivateModelPartition", "fmi3CompletedIntegratorStep", "fmi3DeserializeFMUState", "fmi3DoStep",
    "fmi3EnterConfigurationMode", "fmi3EnterContinuousTimeMode", "fmi3EnterEventMode",
    "fmi3EnterInitializationMode", "fmi3EnterStepMode", "fmi3EvaluateDiscreteStates",
    "fmi3ExitConfigurationMode", "fmi3ExitInitializationMode", "fmi3FreeFMUState", "fmi3FreeInstance",
    "fmi3GetAdjointDerivative", "fmi3GetBinary", "fmi3GetBoolean", "fmi3GetClock",
    "fmi3GetContinuousStateDerivatives", "fmi3GetContinuousStates", "fmi3GetDirectionalDerivative",
    "fmi3GetEventIndicators", "fmi3GetFMUState", "fmi3GetFloat32", "fmi3GetFloat64", "fmi3GetInt16",
    "fmi3GetInt32", "fmi3GetInt64", "fmi3GetInt8", "fmi3GetIntervalDecimal", "fmi3GetIntervalFraction",
    "fmi3GetNominalsOfContinuousStates", "fmi3GetNumberOfContinuousStates", "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfVariableDependencies", "fmi3GetOutputDerivatives", "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction", "fmi3GetString", "fmi3GetUInt16", "fmi3GetUInt32", "fmi3GetUInt64",
    "fmi3GetUInt8", "fmi3GetVariableDependencies", "fmi3GetVersion", "fmi3InstantiateCoSimulation",
    "fmi3InstantiateModelExchange", "fmi3InstantiateScheduledExecution", "fmi3Reset", "fmi3SerializeFMUState",
    "fmi3SerializedFMUStateSize", "fmi3SetBinary", "fmi3SetBoolean", "fmi3SetClock",
    "fmi3SetContinuousStates", "fmi3SetDebugLogging", "fmi3SetFMUState", "fmi3SetFloat32", "fmi3SetFloat64",
    "fmi3SetInt16", "fmi3SetInt32", "fmi3SetInt64", "fmi3SetInt8", "fmi3SetIntervalDecimal",
    "fmi3SetIntervalFraction", "fmi3SetShiftDecimal", "fmi3SetShiftFraction", "fmi3SetString", "fmi3SetTime",
    "fmi3SetUInt16", "fmi3SetUInt32", "fmi3SetUInt64", "fmi3SetUInt8", "fmi3Terminate",
    "fmi3UpdateDiscreteStates",
}


@pytest.fixture(scope="module")
def schema() -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(str(SCHEMA)))


@pytest.mark.parametrize("model", MODELS)
def test_the_committed_fmi3_xml_is_valid_against_the_fmi3_schema(schema, model):
    document = etree.parse(str(paths.REPO_ROOT / "modelDescription" / f"{model}3.xml"))
    assert schema.validate(document), schema.error_log


def test_the_schema_check_can_fail(schema):
    """A modelDescription with a variable of an unknown causality is refused."""
    text = (paths.REPO_ROOT / "modelDescription" / "Reservoir3.xml").read_bytes()
    broken = text.replace(b'causality="output"', b'causality="outcome"', 1)
    assert not schema.validate(etree.fromstring(broken))


def test_the_fmus_carry_the_committed_xml_and_fmi3_binary_folders(controller_fmu3, reservoir_fmu3):
    for fmu, model in [(controller_fmu3, "ScenarioMPC"), (reservoir_fmu3, "Reservoir")]:
        with zipfile.ZipFile(fmu) as z:
            assert z.read("modelDescription.xml") == (paths.REPO_ROOT / "modelDescription" / f"{model}3.xml").read_bytes()
            assert f"binaries/x86_64-linux/{model}.so" in z.namelist()
            assert not any(n.startswith("binaries/linux64/") for n in z.namelist())


def test_the_library_exports_every_fmi3_function_beside_the_fmi2_ones(controller_fmu3, tmp_path):
    with zipfile.ZipFile(controller_fmu3) as z:
        so = Path(z.extract("binaries/x86_64-linux/ScenarioMPC.so", tmp_path))
    symbols = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout
    assert set(re.findall(r"\b(fmi3\w+)\b", symbols)) == FMI3_FUNCTIONS
    assert len(set(re.findall(r"\b(fmi2\w+)\b", symbols))) == 34


def test_both_fmi3_fmus_validate_with_fmpy(controller_fmu3, reservoir_fmu3):
    assert validate_fmu(str(controller_fmu3)) == []
    assert validate_fmu(str(reservoir_fmu3)) == []


def test_the_arrays_and_structural_parameter_are_declared(controller_fmu3):
    md = defaults.model_description(controller_fmu3)
    variables = {v.name: v for v in md.modelVariables}
    assert variables["time"].causality == "independent"
    forecast = variables["forecast"]
    assert forecast.type == "Float64" and [int(d.start) for d in forecast.dimensions] == [48]
    assert "forecast[1]" not in variables
    assert variables["horizon"].causality == "structuralParameter"
    assert len({v.valueReference for v in md.modelVariables}) == len(md.modelVariables)


def test_the_reservoir3_simulates_with_fmpys_defaults_as_the_fmi2_one(reservoir_fmu, reservoir_fmu3):
    three, two = simulate_fmu(str(reservoir_fmu3)), simulate_fmu(str(reservoir_fmu))
    assert len(three) == 541
    for name in ("level", "storage", "release", "inflow_mean"):
        assert np.array_equal(three[name], two[name]), name


def test_the_controller3_simulates_with_fmpys_defaults(controller_fmu3):
    result = simulate_fmu(str(controller_fmu3))
    assert len(result) == 541
    assert np.all(np.diff(result["time"]) == 14400.0)
    assert np.all(result["release_decision"] > 0.0)
    assert np.all(result["scenarios_used"] == 380)
    assert np.all(result["plan_status"] <= 1)


def test_horizon_is_set_only_in_configuration_mode(controller_fmu3):
    with Slave3(controller_fmu3, "probe") as ctrl:
        vr = ctrl.vr("horizon")
        with pytest.raises(FMICallException):
            ctrl.slave.setInt32([vr], [24])
        assert "set only in Configuration Mode" in ctrl.messages()
        ctrl.slave.reset()
        ctrl.set(horizon=24)  # through Configuration Mode
        assert ctrl.get("horizon") == 24
        ctrl.slave.reset()
        ctrl.slave.enterConfigurationMode()
        ctrl.slave.setInt32([vr], [49])
        with pytest.raises(FMICallException):
            ctrl.slave.exitConfigurationMode()
        assert "horizon = 49 is outside its declared range [1, 48]" in ctrl.messages()


def test_the_fmu_state_round_trips_through_fmpy(reservoir_fmu3):
    with Slave3(reservoir_fmu3, "lake") as lake:
        lake.setup_experiment(0.0, None)
        lake.set(inflow_from_table=False)
        lake.enter_initialization_mode()
        lake.exit_initialization_mode()
        lake.set(inflow=300.0)
        lake.do_step(0.0, 3600.0)
        state = lake.slave.getFMUState()
        saved = lake.slave.serializeFMUState(state)
        level = lake.get("level")
        for k in range(1, 4):
            lake.do_step(3600.0 * k, 3600.0)
        assert lake.get("level") != level
        lake.slave.setFMUState(lake.slave.deserializeFMUState(saved))
        assert lake.get("level") == level
        lake.do_step(3600.0, 3600.0)  # the communication point came back too


def _rows(path: Path) -> list[dict]:
    with open(path) as handle:
        return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(handle)]


def test_the_closed_loop_through_fmi3_equals_the_fmi2_loop(tmp_path, controller_fmu, reservoir_fmu,
                                                            controller_fmu3, reservoir_fmu3, controller_ensemble_fmu):
    """`lario-cosim simulate --fmi 3` and `--fmi 2` on a few hours of the paper's case: the same
    CSVs apart from the timing columns, for every strategy, the ensemble one included (K = 20 to
    keep it short; in FMI 2.0 it runs through ScenarioMPCEnsemble.fmu, the variant with the
    ensemble inputs, in FMI 3.0 through ScenarioMPC3.fmu's arrays)."""
    common = ["simulate", "--strategies", "all,ensemble", "--hours", "6", "--seed", "11", "--scenarios", "20", "--quiet"]
    assert cli.main(common + ["--out", str(tmp_path / "two")]) == 0
    assert cli.main(common + ["--fmi", "3", "--out", str(tmp_path / "three")]) == 0
    runs = sorted(p.parent.name for p in (tmp_path / "two").glob("*/timeseries.csv"))
    assert len(runs) == 8 and any(run.startswith("ensemble") for run in runs)
    for run in runs:
        two, three = _rows(tmp_path / "two" / run / "timeseries.csv"), _rows(tmp_path / "three" / run / "timeseries.csv")
        assert len(two) == 6 and two == three, run


def test_fmi_3_refuses_fmi2_fmus(tmp_path, controller_fmu, capsys):
    elsewhere = tmp_path / "ScenarioMPC.fmu"
    elsewhere.write_bytes(controller_fmu.read_bytes())
    out = tmp_path / "never"
    assert cli.main(["simulate", "--fmi", "3", "--controller", str(elsewhere), "--hours", "1", "--out", str(out)]) == 2
    assert "is an FMI 2.0 FMU" in capsys.readouterr().err
    assert not out.exists()
