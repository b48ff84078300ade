"""Each FMU as a new user first tries it: fmpy's simulate_fmu with no options at all. fmpy then
takes the DefaultExperiment (2160 h) and doubles the step until the output has at most 1000
points: 14400 s, four control steps of the controller per doStep. The Reservoir runs the
paper's inflow, read from its own table."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from lario_cosim import defaults
from lario_cosim.cases import hourly_inflow


def test_the_reservoir_simulates_the_papers_inflow_with_fmpys_defaults(reservoir_fmu):
    result = simulate_fmu(str(reservoir_fmu))
    assert len(result) == 541
    step = 14400.0
    assert np.all(np.diff(result["time"]) == step)
    # The inflow is the bundled record's from start_date (inflow_from_table is on by default):
    # row 0 the hour before the start, row k the mean over the four hours before it, all in
    # one day of the daily table.
    inflow, previous, _ = hourly_inflow(reservoir_fmu, defaults.start_date(reservoir_fmu), 2160)
    assert result["inflow_mean"][0] == previous
    np.testing.assert_allclose(result["inflow_mean"][1:], inflow[::4], rtol=1e-12, atol=0)
    assert np.all(result["inflow_mean"] > 0.0)
    # No release decision: the curves release at least the environmental flow, and the
    # storage closes the mass balance.
    assert np.all(result["release"][1:] >= 5.0)
    np.testing.assert_allclose(np.diff(result["storage"]),
                               step * (result["inflow_mean"][1:] - result["release"][1:]), rtol=0, atol=1e-3)


def test_the_controller_simulates_with_fmpys_defaults(controller_fmu):
    result = simulate_fmu(str(controller_fmu))
    assert len(result) == 541
    assert np.all(np.diff(result["time"]) == 14400.0)
    # Row 0 is read after initialization: the first plan, not the start value 0.
    assert np.all(result["release_decision"] > 0.0)
    assert np.all(result["scenarios_used"] == 380)
    assert np.all(result["plan_status"] <= 1)


def _enumeration_codes(fmu) -> dict[str, dict[str, int]]:
    """{type name: {item name: value}} from the FMU's own modelDescription.xml, with fmpy alone:
    what a user of plain fmpy writes to turn the names of the docs into the values fmpy sets."""
    return {t.name: {item.name: int(item.value) for item in t.items}
            for t in read_model_description(str(fmu)).typeDefinitions if t.items}


@pytest.mark.parametrize("fmu_fixture", ["controller_fmu", "controller_fmu3"])
def test_fmpy_takes_an_enumeration_start_value_as_its_items_value(fmu_fixture, request):
    """fmpy's simulate_fmu sets an Enumeration's start value with int() (setInteger in FMI 2.0,
    setInt64 in FMI 3.0), so a name such as "deterministic-climatology" is refused there and the
    item's value is what it takes; the names and values are the FMU's TypeDefinitions."""
    fmu = request.getfixturevalue(fmu_fixture)
    codes = _enumeration_codes(fmu)
    assert codes["Strategy"]["deterministic-climatology"] == 1
    assert list(codes["ScenarioModel"]) == ["prophet-daily-ar", "prophet-hourly"]
    with pytest.raises(ValueError, match="deterministic-climatology"):
        simulate_fmu(str(fmu), stop_time=3600.0, output_interval=3600.0,
                     start_values={"strategy": "deterministic-climatology"})
    result = simulate_fmu(str(fmu), stop_time=3 * 3600.0, output_interval=3600.0,
                          start_values={"strategy": codes["Strategy"]["deterministic-climatology"],
                                        "solver": codes["Solver"]["clarabel"]})
    # One path instead of the 380 scenarios of the default strategy.
    assert np.all(result["scenarios_used"] == 1)
    assert np.all(result["plan_status"] == codes["PlanStatus"]["optimal"])
