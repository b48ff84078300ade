"""What the benchmark runs: the cases (the record's test years as calendar years, and the
paper's case), the runs (every strategy, the historical release, the sop strategy where the
controller declares it, and the perfect-foresight bound where the `lario` binary has it), and
which (case, run) pairs the FMUs can run.

A run that the build cannot run is not an error: the controller FMU is asked once per (year,
run) whether it initializes on that year's start date with that run's parameters
(`closed_loop.probe_controller`), and what it answers is kept in campaign.json and printed in
the report as the reason. Builds whose controller fitted only a bundled 1999 history refused a
start before it (the scenario and deterministic-forecast runs of the years before 2000 were then
reported as not run); today's FMUs start anywhere in the record 1946-2010 with the record's history
before the start, and run every pair.
"""

from __future__ import annotations

import datetime as dt
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from .. import defaults, lake_data
from ..cases import Case, calendar_year, paper_case, record_window
from ..closed_loop import HISTORICAL, probe_controller
from ..defaults import SCENARIO_MODELS, STRATEGY_CODES
from . import bound

#: The standard operating policy: a controller strategy (in Rust, so that any importer runs it,
#: src/controller/sop.rs); the benchmark runs it where the FMU declares it (builds before it did
#: not).
SOP = "sop"
#: Every strategy of the benchmark, in report order.
BENCHMARK_STRATEGIES = ("scenario", "deterministic-forecast", "deterministic-climatology", "oracle", SOP, HISTORICAL,
                        bound.BOUND)
#: The case of the paper (January-March 2000, the FMUs' own experiment).
PAPER_CASE = "paper-2000"
#: --small: days of each window, and K, unless given.
SMALL_DAYS = 7
SMALL_SCENARIO_COUNT = 20


class BenchmarkError(ValueError):
    """Bad benchmark input (an unknown strategy or year, a missing record)."""


@dataclass
class BenchmarkConfig:
    """What a benchmark computes. `years` None: the record's test years; `days` None: each
    year whole (1 January to 31 December), else its first `days` days (and the paper's case
    as long); `controller_parameters` go to the ScenarioMPC FMU as they are."""

    years: list[int] | None = None
    paper_case: bool = True
    strategies: list[str] = field(default_factory=lambda: list(BENCHMARK_STRATEGIES))
    scenario_models: list[str] = field(default_factory=lambda: list(SCENARIO_MODELS))
    days: int | None = None
    controller_parameters: dict = field(default_factory=dict)
    #: The perfect-foresight front: `lario bound`'s flood weights (the run's own, bound.FLOOD_WEIGHT,
    #: is always one of them).
    bound_flood_weights: list[float] = field(default_factory=lambda: list(bound.FLOOD_WEIGHTS))

    def validate(self) -> None:
        unknown = [s for s in self.strategies if s not in BENCHMARK_STRATEGIES and s not in STRATEGY_CODES]
        if unknown or not self.strategies:
            raise BenchmarkError(f"unknown strategies {unknown}; choose from {', '.join(BENCHMARK_STRATEGIES)}")
        if "ensemble" in self.strategies:
            raise BenchmarkError("the ensemble strategy needs an ensemble forecast; the benchmark does not run it")
        unknown = [m for m in self.scenario_models if m not in SCENARIO_MODELS]
        if unknown or not self.scenario_models:
            raise BenchmarkError(f"unknown scenario models {unknown}; choose from {', '.join(SCENARIO_MODELS)}")
        if "scenario_model" in self.controller_parameters:
            raise BenchmarkError("set the scenario models with --scenario-models, not as a controller parameter")
        if self.days is not None and self.days < 1:
            raise BenchmarkError(f"--days must be >= 1 (got {self.days})")
        try:
            bound.weights_of(self.bound_flood_weights)
        except ValueError as error:
            raise BenchmarkError(f"--bound-flood-weights: {error}") from None
        if not lake_data.data_available():
            raise BenchmarkError("the benchmark runs the record's years and its historical release: no Lake Como "
                                 "record (set LARIO_DATA)")
        years = set(lake_data.record_years())
        outside = [y for y in self.resolved_years() if y not in years]
        if outside:
            raise BenchmarkError(f"years {outside} are not in the record ({min(years)}-{max(years)})")

    def resolved_years(self) -> list[int]:
        return list(lake_data.record_test_years()) if self.years is None else list(self.years)


def controller_strategies(config: BenchmarkConfig) -> list[str]:
    """The requested strategies the controller FMU declares (sop only once it does)."""
    return [s for s in config.strategies if s in STRATEGY_CODES]


def runs(config: BenchmarkConfig) -> list[str]:
    """The runs of the tables: the controller's strategies (once per scenario model for those
    that use one), the historical release, then the perfect-foresight bound's plan at its flood
    weight (where the `lario` binary computes it)."""
    names = defaults.runs(controller_strategies(config), config.scenario_models)
    names += [HISTORICAL] if HISTORICAL in config.strategies else []
    return names + ([bound.BOUND] if bound.BOUND in config.strategies and bound.unavailable() is None else [])


def front_runs(config: BenchmarkConfig) -> list[str]:
    """The bound's runs at the other flood weights of the sweep (the front; not in the tables)."""
    if bound.BOUND not in runs(config):
        return []
    return [bound.run_name(w) for w in bound.weights_of(config.bound_flood_weights) if bound.run_name(w) != bound.BOUND]


def absent(config: BenchmarkConfig) -> dict[str, str]:
    """The requested strategies this build has no run for, and why."""
    missing = {}
    if SOP in config.strategies and SOP not in STRATEGY_CODES:
        missing[SOP] = ("not in this controller FMU: its strategy parameter declares "
                        + ", ".join(STRATEGY_CODES) + " (the standard operating policy is a controller strategy)")
    if bound.BOUND in config.strategies:
        reason = bound.unavailable()
        if reason:
            missing[bound.BOUND] = reason
    return missing


def case_names(config: BenchmarkConfig) -> list[str]:
    return ([PAPER_CASE] if config.paper_case else []) + [f"year-{y}" for y in config.resolved_years()]


def hours_of(config: BenchmarkConfig, name: str, controller_fmu: Path) -> int:
    """The hours a case runs: the paper's DefaultExperiment, a whole calendar year, or --days."""
    if config.days is not None:
        return config.days * 24
    if name == PAPER_CASE:
        return defaults.default_experiment(controller_fmu).steps
    year = int(name.removeprefix("year-"))
    return (dt.date(year + 1, 1, 1) - dt.date(year, 1, 1)).days * 24


def build_case(config: BenchmarkConfig, name: str, controller_fmu: Path, reservoir_fmu: Path, lookahead: int) -> Case:
    """The case of a name: the paper's (bundled table, the FMUs' calendar and level_start) or a
    calendar year of the record (from the level observed on 1 January, its own calendar)."""
    hours = hours_of(config, name, controller_fmu)
    if name == PAPER_CASE:
        return paper_case(reservoir_fmu, hours, lookahead)
    year = int(name.removeprefix("year-"))
    if config.days is None:
        return calendar_year(year, lookahead)
    return record_window(dt.date(year, 1, 1), hours, lookahead, name)


def probe(config: BenchmarkConfig, case: Case, run: str, controller_fmu: Path) -> str | None:
    """None when the FMUs can run `run` on `case`, else why not (the controller's answer; the
    historical release and the bound's plans need only the Reservoir: a window of whole days)."""
    if run == HISTORICAL:
        return None
    if bound.is_bound_run(run):
        hours = case.hours if case.hours is not None else hours_of(config, case.name, controller_fmu)
        return None if hours % 24 == 0 else f"the bound plans whole days; the case has {hours} hours"
    strategy, parameters = defaults.run_parameters(run, config.controller_parameters)
    answer = probe_controller(controller_fmu, {"strategy": STRATEGY_CODES[strategy], **parameters}, case.start)
    return None if answer is None else answer.replace("the controller FMU rejects the parameters", "refused")


def bundled_history_end(controller_fmu: Path) -> dt.date | None:
    """The last day of the history bundled in the controller FMU (resources/<history_file>),
    or None when it holds none."""
    name = defaults.start_value(controller_fmu, "history_file") if "history_file" in defaults.start_values(
        controller_fmu) else None
    if not name:
        return None
    with zipfile.ZipFile(controller_fmu) as archive:
        try:
            lines = archive.read(f"resources/{name}").decode().strip().splitlines()
        except KeyError:
            return None
    return dt.datetime.fromisoformat(lines[-1].split(",")[0]).date()


def history_gaps(cases: list[Case], controller_fmu: Path) -> dict[str, int]:
    """Days between the bundled history's end and each dated case's start (what the forecaster
    bridges when it fits only that history)."""
    end = bundled_history_end(controller_fmu)
    if end is None:
        return {}
    return {c.name: (c.start.date() - end).days - 1 for c in cases if c.start is not None}


__all__ = ["BENCHMARK_STRATEGIES", "BenchmarkConfig", "BenchmarkError", "PAPER_CASE", "SMALL_DAYS",
           "SMALL_SCENARIO_COUNT", "SOP", "absent", "build_case", "case_names", "controller_strategies",
           "front_runs", "history_gaps", "hours_of", "probe", "runs"]
