"""The ensemble strategy (strategy 4) through the FMU: the synthetic ensemble from the record
follows its documented rule, the closed loop plans on its 50 members, a member carrying all the
weight gives exactly the oracle's loop when it is the true future, and bad weights stop the
step with the variable named. In FMI 2.0 the ensemble inputs are ScenarioMPCEnsemble.fmu's:
ScenarioMPC.fmu leaves them out (issue 28.12), refuses the strategy naming the variant, and the
master runs the strategy through the variant."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from lario_cosim import ensemble, lake_data, paths
from lario_cosim.closed_loop import ensemble_controller, run_closed_loop
from lario_cosim.scenario_case import hourly_inflow

HOURS = 12

needs_record = pytest.mark.skipif(not lake_data.data_available(), reason="needs the Lake Como record (LARIO_DATA)")


@pytest.fixture(scope="module")
def start(reservoir_fmu):
    from lario_cosim import defaults

    return defaults.start_date(reservoir_fmu)


@needs_record
def test_the_synthetic_ensemble_follows_its_rule(start):
    e = ensemble.synthetic_ensemble(start, 72, 24)
    assert e.years == list(range(start.year - 50, start.year))
    paths, weights = e.forecast(30)
    assert paths.shape == (50, 24) and np.array_equal(weights, np.ones(50))
    # Hour 30 is on day 2 of the run; the ratio's window is the 7 days ending with the day of
    # hour 29, from the record itself.
    last_day = (start + dt.timedelta(hours=29)).date()
    window = [last_day - dt.timedelta(days=d) for d in range(7)]
    now = np.mean([lake_data.daily("inflow", d, d)[0] for d in window])
    m, year = 3, e.years[3]
    # The same dates shifted by whole years: the window's December days are the member year's
    # previous December.
    shift = year - start.year

    def same(d):
        return d.replace(year=d.year + shift)

    then = np.mean([lake_data.daily("inflow", same(d), same(d))[0] for d in window])
    ratio = np.clip(now / then, 0.25, 4.0)
    day = (start + dt.timedelta(hours=30)).date()
    assert paths[m, 0] == pytest.approx(ratio * lake_data.daily("inflow", same(day), same(day))[0],
                                        rel=1e-12)
    assert np.all(paths >= 0) and np.all(np.isfinite(paths))
    analog = ensemble.synthetic_ensemble(start, 72, 24, weighting="analog")
    _, w = analog.forecast(30)
    # The member whose week matched best weighs most.
    assert np.argmax(w) == np.argmin(np.abs(np.log(analog.ratios(30))))
    with pytest.raises(ValueError, match="members must be"):
        ensemble.synthetic_ensemble(start, 72, 24, members=51)


@needs_record
def test_the_closed_loop_plans_on_the_fifty_members(controller_fmu, reservoir_fmu, start):
    inflow, previous, _ = hourly_inflow(reservoir_fmu, start, HOURS + 24)
    e = ensemble.synthetic_ensemble(start, HOURS, 24)
    result = run_closed_loop(controller_fmu, reservoir_fmu, "ensemble", inflow, HOURS, progress=False,
                             previous_inflow_m3s=previous, ensemble=e)
    c = result.columns
    assert np.all(c["scenarios_used"] == 50)
    assert np.all(c["plan_status"] == 0)
    # Equally likely members: the planned next-hour mean is the members' mean.
    expected = [np.mean(e.forecast(k)[0][:, 0]) for k in range(HOURS)]
    assert np.allclose(c["inflow_next_mean_m3s"], expected, rtol=1e-12)


class _OneTrueMember:
    """Member 1 is the true future with weight 1, member 2 a dry path with weight 0."""

    def __init__(self, inflow, horizon, weights=(1.0, 0.0)):
        self.inflow, self.horizon, self.years, self.weights = inflow, horizon, [0, 1], np.array(weights)

    def forecast(self, k):
        future = self.inflow[k : k + self.horizon]
        return np.vstack([future, np.full(self.horizon, 1.0)]), self.weights


def _fmus(request, fmi: str):
    """The FMI 2.0 or the FMI 3.0 pair of FMUs: the strategy runs the same through both."""
    suffix = "" if fmi == "2" else "3"
    return request.getfixturevalue(f"controller_fmu{suffix}"), request.getfixturevalue(f"reservoir_fmu{suffix}")


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_a_member_with_all_the_weight_is_the_oracle(request, fmi, start):
    """Two members with weights 1 and 0 give the plan of the first alone: with the true future as
    the first, the oracle's loop, bit for bit, through either FMI version."""
    controller_fmu, reservoir_fmu = _fmus(request, fmi)
    inflow, previous, _ = hourly_inflow(reservoir_fmu, start, HOURS + 24)
    oracle = run_closed_loop(controller_fmu, reservoir_fmu, "oracle", inflow, HOURS, progress=False,
                             previous_inflow_m3s=previous)
    member = run_closed_loop(controller_fmu, reservoir_fmu, "ensemble", inflow, HOURS, progress=False,
                             previous_inflow_m3s=previous, ensemble=_OneTrueMember(inflow, 24))
    for column in ("level_m", "release_m3s", "release_decision_m3s", "inflow_next_mean_m3s", "predicted_min_level_m"):
        assert np.array_equal(oracle.columns[column], member.columns[column]), column
    assert np.all(member.columns["scenarios_used"] == 2)


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_bad_weights_stop_the_step_naming_the_variable(request, fmi, start):
    controller_fmu, reservoir_fmu = _fmus(request, fmi)
    inflow, previous, _ = hourly_inflow(reservoir_fmu, start, HOURS + 24)
    with pytest.raises(FMICallException):
        run_closed_loop(controller_fmu, reservoir_fmu, "ensemble", inflow, 2, progress=False,
                        previous_inflow_m3s=previous, ensemble=_OneTrueMember(inflow, 24, weights=(0.0, 0.0)))
    from lario_cosim import fmu

    assert "ensemble_weights[1..2] are all 0" in (fmu.last_error() or "")


def test_the_fmi2_controller_is_small_and_its_variant_has_the_ensemble(controller_fmu, controller_ensemble_fmu,
                                                                        controller_fmu3):
    """Issue 28.12: importers that list or log every variable (fmusim --log-fmi-calls) cannot cope
    with thousands of ScalarVariables. The FMI 2.0 ScenarioMPC.fmu declares at most 200 and no
    ensemble input; ScenarioMPCEnsemble.fmu declares the 2,450 ensemble scalars besides, every
    shared variable at the same value reference; FMI 3.0 keeps one `ensemble` array."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    small = read_model_description(str(controller_fmu))
    full = read_model_description(str(controller_ensemble_fmu))
    assert len(small.modelVariables) <= 200
    assert not [v.name for v in small.modelVariables if v.name.startswith("ensemble[")
                or v.name.startswith("ensemble_weights[")]
    assert full.fmiVersion == "2.0" and full.coSimulation.modelIdentifier == "ScenarioMPCEnsemble"
    assert full.guid != small.guid
    by_name = {v.name: v for v in full.modelVariables}
    assert len(full.modelVariables) == len(small.modelVariables) + 50 * 48 + 50
    assert "ensemble[50,48]" in by_name and "ensemble_weights[50]" in by_name
    for v in small.modelVariables:
        assert by_name[v.name].valueReference == v.valueReference, v.name
    three = read_model_description(str(controller_fmu3))
    arrays = {v.name: [int(d.start) for d in v.dimensions] for v in three.modelVariables if v.dimensions}
    assert arrays["ensemble"] == [50, 48] and arrays["ensemble_weights"] == [50]
    assert validate_fmu(str(controller_ensemble_fmu)) == []
    # The master's choice: the variant for FMI 2.0, the FMU itself where it has the inputs.
    assert ensemble_controller(controller_fmu) == controller_ensemble_fmu
    assert ensemble_controller(controller_ensemble_fmu) == controller_ensemble_fmu
    assert ensemble_controller(controller_fmu3) == controller_fmu3


def test_the_fmi2_controller_refuses_the_ensemble_naming_the_variant(controller_fmu, tmp_path):
    from lario_cosim import fmu
    from lario_cosim.slave import open_slave

    with open_slave(controller_fmu, "mpc-ensemble") as ctrl:
        assert not ctrl.has("ensemble[1,1]")
        with pytest.raises(FMICallException):
            ctrl.initialize(0.0, 3600.0, strategy=4, ensemble_members=2)
    message = fmu.last_error() or ""
    assert "strategy = ensemble" in message and "ScenarioMPCEnsemble.fmu" in message, message
    # A ScenarioMPC.fmu without the variant beside it: the master says what is missing.
    alone = tmp_path / "ScenarioMPC.fmu"
    alone.write_bytes(controller_fmu.read_bytes())
    with pytest.raises(paths.MissingBuild, match="ScenarioMPCEnsemble.fmu"):
        ensemble_controller(alone)


def test_the_ensemble_runs_through_the_fmi2_variant_with_fmpy(controller_fmu, controller_ensemble_fmu, reservoir_fmu,
                                                              start):
    """The loop through ScenarioMPCEnsemble.fmu given directly is the loop the master runs when it
    is given ScenarioMPC.fmu; and fmpy's simulate_fmu runs the variant on strategy ensemble."""
    from fmpy import simulate_fmu

    inflow, previous, _ = hourly_inflow(reservoir_fmu, start, HOURS + 24)
    runs = [run_closed_loop(fmu, reservoir_fmu, "ensemble", inflow, 4, progress=False, previous_inflow_m3s=previous,
                            ensemble=_OneTrueMember(inflow, 24, weights=(0.25, 0.75)))
            for fmu in (controller_ensemble_fmu, controller_fmu)]
    for column in ("level_m", "release_decision_m3s", "inflow_next_mean_m3s", "scenarios_used"):
        assert np.array_equal(runs[0].columns[column], runs[1].columns[column]), column
    assert np.all(runs[0].columns["scenarios_used"] == 2)
    # Member 1 at 100 m3/s, member 2 at 300 m3/s, weights 1 and 3: the planned next hour is 250.
    values = {"strategy": 4, "ensemble_members": 2, "ensemble_weights[2]": 3.0}
    values.update({f"ensemble[1,{h}]": 100.0 for h in range(1, 49)})
    values.update({f"ensemble[2,{h}]": 300.0 for h in range(1, 49)})
    result = simulate_fmu(str(controller_ensemble_fmu), stop_time=2 * 3600.0, output_interval=3600.0,
                          start_values=values, output=["inflow_next_mean", "scenarios_used"])
    assert np.all(result["scenarios_used"] == 2)
    assert result["inflow_next_mean"][-1] == pytest.approx(250.0, rel=1e-12)


def test_simulate_refuses_the_ensemble_without_the_variant(controller_fmu, reservoir_fmu, tmp_path, capsys):
    """`lario-cosim simulate --strategies ensemble` on an FMI 2.0 ScenarioMPC.fmu with no
    ScenarioMPCEnsemble.fmu beside it: one line naming the missing FMU, exit 2, nothing written."""
    from lario_cosim import cli

    alone = tmp_path / "ScenarioMPC.fmu"
    alone.write_bytes(controller_fmu.read_bytes())
    out = tmp_path / "never"
    assert cli.main(["simulate", "--strategies", "ensemble", "--controller", str(alone), "--reservoir",
                     str(reservoir_fmu), "--hours", "1", "--quiet", "--out", str(out)]) == 2
    assert "ScenarioMPCEnsemble.fmu, which does not exist" in capsys.readouterr().err
    assert not out.exists()
