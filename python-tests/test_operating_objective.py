"""The operating objective (issue 26): the controller FMU plans for the lake's own objectives
over the hourly horizon and `horizon_days` daily steps, through fmpy with its defaults, in FMI
2.0 and 3.0; a bad combination is refused at initialization naming the parameter; and the
paper's objective stays the default."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from lario_cosim import defaults


def _simulate(fmu, hours: int, **start_values):
    return simulate_fmu(str(fmu), stop_time=hours * 3600.0, output_interval=3600.0, start_values=start_values)


@pytest.mark.parametrize("fmu_fixture", ["controller_fmu", "controller_fmu3"])
def test_the_operating_objective_plans_over_weeks_through_fmpy(fmu_fixture, request):
    fmu = request.getfixturevalue(fmu_fixture)
    common = dict(start_date="2002-10-01", scenario_count=50, level=0.3)
    operating = _simulate(fmu, 6, objective=1, horizon_days=30, **common)  # Enumeration item 1: operating
    paper = _simulate(fmu, 6, **common)
    release = operating["release_decision"]
    assert np.all(np.isfinite(release)) and np.all((release >= 0.0) & (release <= 491.61)), release
    assert np.all(operating["plan_status"] == 0), operating["plan_status"]  # optimal
    assert np.all(operating["scenarios_used"] == 50)
    # A different objective gives different decisions from the same inputs.
    assert not np.allclose(release, paper["release_decision"]), (release, paper["release_decision"])


def test_the_operating_settings_are_declared_with_their_bounds(controller_fmu):
    variables = {v.name: v for v in read_model_description(str(controller_fmu)).modelVariables}
    assert defaults.start_value(controller_fmu, "objective") == "paper"
    assert int(variables["horizon_days"].start) == 0
    assert (float(variables["horizon_days"].min), float(variables["horizon_days"].max)) == (0.0, 60.0)
    for name in ("flood_weight", "deficit_weight", "dry_weight", "terminal_weight", "terminal_level", "surplus_value"):
        assert variables[name].causality == "parameter", name


def test_horizon_days_without_the_operating_objective_is_refused_naming_it(controller_fmu):
    messages: list[str] = []

    def logger(*args):
        message = args[-1]
        messages.append(message.decode() if isinstance(message, bytes) else str(message))

    with pytest.raises(Exception):
        simulate_fmu(str(controller_fmu), stop_time=3600.0, start_values={"horizon_days": 10}, logger=logger)
    assert any("horizon_days" in m and "objective" in m for m in messages), messages
