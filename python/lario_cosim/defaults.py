"""The numbers of the paper's case, each in one place.

Whatever the FMUs declare is read from their modelDescription.xml, never re-typed: start values
of parameters (`start_value`, e.g. the Reservoir's `level_start`, the controller's `dry_level`,
`horizon`, `scenario_count`, `solver`), the DefaultExperiment (`default_experiment`: the
paper's 2160 steps of 3600 s), and the names and values of the controller's Enumerations
(strategies, scenario models, plan statuses: `enumeration_items`). The few numbers the XML does
not hold are below, with their source.
"""

from __future__ import annotations

import datetime as dt
import functools
from dataclasses import dataclass
from pathlib import Path

from . import paths

# ---------------------------------------------------------------------------------------------
# Not in the modelDescription.xml

#: Weight c_d of the dry cost in the a-posteriori cost J(t) = c_d C_dry(t) + C_dmd(t).
#: Paper, eq. (non-linear cost). Only the Python side computes J, so the number lives here.
DRY_COST_WEIGHT = 1e3

#: The paper's campaign size: 50 inflow realizations (paper, Section 4.2).
PAPER_REALIZATIONS = 50

#: Paper, Table 2 (scenario, deterministic = climatology, oracle). The paper writes the deficit
#: peak as a negative number (u - w); lario reports w - u, so the signs differ.
PAPER_TABLE2 = {
    "scenario": {"min_level_m": -0.185, "dry_hours": 0, "deficit_peak_m3s": -86.4, "deficit_hours": 1974},
    "deterministic-climatology": {"min_level_m": -0.205, "dry_hours": 1316, "deficit_peak_m3s": -92.4, "deficit_hours": 1941},
    "oracle": {"min_level_m": -0.202, "dry_hours": 41, "deficit_peak_m3s": -82.9, "deficit_hours": 1960},
}

def enumeration_items(type_name: str, xml: Path | None = None) -> dict[str, int]:
    """{item name: value} of the Enumeration type `type_name` the controller declares, read from
    its committed modelDescription.xml (`xml`, default the repository's
    modelDescription/ScenarioMPC.xml, which a Rust test keeps equal to the built FMU's), in the
    order of the values. KeyError naming the type if it declares none."""
    import xml.etree.ElementTree as ET

    path = xml or paths.REPO_ROOT / "modelDescription" / "ScenarioMPC.xml"
    for simple in ET.parse(path).getroot().iter("SimpleType"):
        if simple.get("name") == type_name:
            items = {item.get("name"): int(item.get("value")) for item in simple.iter("Item")}
            return dict(sorted(items.items(), key=lambda kv: kv[1]))
    raise KeyError(f"{path} declares no Enumeration type {type_name!r}")


#: Values of the controller's `plan_status` output (its Enumeration type PlanStatus).
PLAN_STATUS = enumeration_items("PlanStatus")

#: The run names of the controller's strategies (its Enumeration type Strategy) and their values.
#: The oracle is the external strategy fed the true future by the master, so its run is named
#: `oracle`.
STRATEGY_CODES = {("oracle" if name == "external" else name): value
                  for name, value in enumeration_items("Strategy").items()}
#: The paper's four strategies: what `all` runs. The ensemble strategy (docs/ensemble.md) needs
#: an ensemble forecast and is named on its own.
STRATEGIES = [s for s in STRATEGY_CODES if s != "ensemble"]

#: The controller's scenario models (its Enumeration type ScenarioModel): the daily model
#: (Prophet on daily log means with AR errors) and the paper's hourly Prophet.
SCENARIO_MODELS = list(enumeration_items("ScenarioModel"))
#: The strategies that use the scenario model (the others ignore it).
MODEL_STRATEGIES = ("scenario", "deterministic-forecast")
#: Separates a strategy from its scenario model in a run name: `scenario@prophet-hourly`.
RUN_SEPARATOR = "@"


def runs(strategies: list[str], models: list[str]) -> list[str]:
    """The closed-loop runs of `strategies`: one per scenario model for the strategies that use
    one (`scenario@prophet-daily-ar`, ...), the strategy's own name for the others."""
    return [name for s in strategies
            for name in ([f"{s}{RUN_SEPARATOR}{m}" for m in models] if s in MODEL_STRATEGIES else [s])]


def parse_run(name: str) -> tuple[str, str | None]:
    """(strategy, scenario model or None) of a run name; ValueError naming what is unknown."""
    strategy, _, model = name.partition(RUN_SEPARATOR)
    if strategy not in STRATEGY_CODES:
        raise ValueError(f"unknown strategy {strategy!r}; choose from {', '.join(STRATEGY_CODES)}")
    if model and model not in SCENARIO_MODELS:
        raise ValueError(f"unknown scenario model {model!r}; choose from {', '.join(SCENARIO_MODELS)}")
    if model and strategy not in MODEL_STRATEGIES:
        raise ValueError(f"the {strategy} strategy uses no scenario model (run {name!r})")
    return strategy, model or None


def run_parameters(name: str, controller_parameters: dict | None = None) -> tuple[str, dict]:
    """The strategy of a run and the controller parameters it runs with (its scenario model
    added to `controller_parameters`)."""
    strategy, model = parse_run(name)
    parameters = dict(controller_parameters or {})
    if model:
        parameters["scenario_model"] = model
    return strategy, parameters

# ---------------------------------------------------------------------------------------------
# From the modelDescription.xml


@dataclass(frozen=True)
class Experiment:
    """An FMU's DefaultExperiment [s]."""

    start_s: float
    stop_s: float
    step_s: float

    @property
    def steps(self) -> int:
        """Communication steps from start to stop (2160 for the paper's case)."""
        return round((self.stop_s - self.start_s) / self.step_s)


@functools.lru_cache(maxsize=None)
def _read(path: str, mtime_ns: int):
    from fmpy import read_model_description

    return read_model_description(path)


def model_description(fmu: str | Path):
    """fmpy's ModelDescription of `fmu` (an .fmu, or a modelDescription.xml), read once per file
    version."""
    path = paths.require_fmu(fmu)
    return _read(str(path.resolve()), path.stat().st_mtime_ns)


def _typed(variable):
    text = variable.start
    if text is None:
        return None
    if variable.type == "Enumeration":  # the item's name, as the CLIs and the docs say it
        names = {int(item.value): item.name for item in variable.declaredType.items}
        return names.get(int(text), int(text))
    if getattr(variable, "dimensions", None):  # an FMI 3.0 array: its start values, row-major
        return [_typed_scalar(variable.type, word) for word in str(text).split()]
    return _typed_scalar(variable.type, text)


def _typed_scalar(type_name: str, text):
    if type_name in ("Real", "Float64", "Float32"):
        return float(text)
    if type_name in ("Integer", "Enumeration", "Int32", "Int64", "UInt64", "UInt32"):
        return int(text)
    if type_name == "Boolean":
        return text in ("true", "1", True)
    return text


def start_values(fmu: str | Path) -> dict:
    """Every variable's start value, typed (float, int, bool, str; an Enumeration's as its item's
    name), by name; None where none."""
    return {v.name: _typed(v) for v in model_description(fmu).modelVariables}


def start_value(fmu: str | Path, name: str):
    """The start value of variable `name` of `fmu`, typed. KeyError naming it if there is none."""
    values = start_values(fmu)
    if name not in values:
        raise KeyError(f"{fmu} has no variable {name!r}")
    return values[name]


def description(fmu: str | Path, name: str) -> str:
    """The description text of variable `name` of `fmu`."""
    for variable in model_description(fmu).modelVariables:
        if variable.name == name:
            return variable.description or ""
    raise KeyError(f"{fmu} has no variable {name!r}")


def default_experiment(fmu: str | Path) -> Experiment:
    """The DefaultExperiment of `fmu`; a clear error if it declares none or no step size."""
    experiment = model_description(fmu).defaultExperiment
    if experiment is None or experiment.stopTime is None or experiment.stepSize is None:
        raise ValueError(f"{fmu} declares no DefaultExperiment with stopTime and stepSize")
    return Experiment(float(experiment.startTime or 0.0), float(experiment.stopTime), float(experiment.stepSize))


def start_date(fmu: str | Path) -> dt.datetime:
    """The calendar time of FMI time 0 (the `start_date` parameter's start value)."""
    return dt.datetime.fromisoformat(start_value(fmu, "start_date"))


def dry_level_m(controller_fmu: str | Path = paths.CONTROLLER_FMU) -> float:
    """h_D of the cost J(t) and of the dry-hour count: the controller's `dry_level` (the Polimi
    simulator's static dry threshold; the paper does not state h_D)."""
    return start_value(controller_fmu, "dry_level")
