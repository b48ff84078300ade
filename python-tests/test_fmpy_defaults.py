"""Each FMU as a new user first tries it: fmpy's simulate_fmu with no options at all. fmpy then
takes the DefaultExperiment (2160 h) and doubles the step until the output has at most 1000
points: 14400 s, four control steps of the controller per doStep."""

from __future__ import annotations

import numpy as np
from fmpy import simulate_fmu


def test_the_reservoir_simulates_with_fmpys_defaults(reservoir_fmu):
    result = simulate_fmu(str(reservoir_fmu))
    assert len(result) == 541
    assert np.all(np.diff(result["time"]) == 14400.0)
    # No inflow and no release decision: the curves release the environmental flow.
    assert np.all(result["release"][1:] == 5.0)
    assert np.all(np.diff(result["level"]) < 0)


def test_the_controller_simulates_with_fmpys_defaults(controller_fmu):
    result = simulate_fmu(str(controller_fmu))
    assert len(result) == 541
    assert np.all(np.diff(result["time"]) == 14400.0)
    # Row 0 is read after initialization: the first plan, not the start value 0.
    assert np.all(result["release_decision"] > 0.0)
    assert np.all(result["scenarios_used"] == 380)
    assert np.all(result["plan_status"] <= 1)
