"""One vocabulary across the commands: `lario` (clap) and `lario-cosim` accept the same names
(K is --scenarios, strategies are --strategies), follow one exit-code and JSON convention, take
their defaults from the FMUs' modelDescription.xml, and find the data folder and the `lario`
binary by one rule (lario_cosim.paths)."""

from __future__ import annotations

import argparse
import csv
import io
import json
import re
import subprocess
import tokenize
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from lario_cosim import cli, defaults, paths
from lario_cosim.defaults import PLAN_STATUS, STRATEGIES, STRATEGY_CODES
from lario_cosim.montecarlo import CampaignConfig, resolve_defaults
from test_mpc_common import instance

from conftest import ROOT

TIMING = {"solve_time_s", "refit_time_s", "sample_time_s"}


def _xml(fmu: Path) -> ET.Element:
    """The FMU's modelDescription.xml, parsed here without fmpy."""
    with zipfile.ZipFile(fmu) as archive:
        return ET.fromstring(archive.read("modelDescription.xml"))


def _xml_start(fmu: Path, name: str) -> str:
    for variable in _xml(fmu).iter("ScalarVariable"):
        if variable.get("name") == name:
            return next(iter(variable)).get("start")
    raise AssertionError(f"{fmu} has no variable {name}")


def _xml_items(fmu: Path, type_name: str) -> dict[str, int]:
    """{item: value} of an Enumeration type the FMU's XML declares, parsed here without fmpy."""
    for simple in _xml(fmu).iter("SimpleType"):
        if simple.get("name") == type_name:
            return {item.get("name"): int(item.get("value")) for item in simple.iter("Item")}
    raise AssertionError(f"{fmu} declares no type {type_name}")


def _xml_start_item(fmu: Path, name: str, type_name: str) -> str:
    """The item name of an Enumeration variable's start value."""
    code = int(_xml_start(fmu, name))
    return next(item for item, value in _xml_items(fmu, type_name).items() if value == code)


def _lario(binary, *args, **kwargs):
    return subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True, **kwargs)


def _history_csv(path: Path, hours: int = 24 * 20) -> Path:
    """A small hourly history with a daily cycle (enough rows for the forecaster)."""
    rows = ["ds,y"] + [f"2001-01-{1 + h // 24:02d} {h % 24:02d}:00:00,{100 + 30 * ((h % 24) / 23) + (h % 7):.3f}"
                       for h in range(hours)]
    path.write_text("\n".join(rows) + "\n")
    return path


# ---------------------------------------------------------------------------------------------
# `lario`: subcommands, help, exit codes, JSON


@pytest.mark.parametrize("argv", [["--help"], ["help"], ["solve", "--help"], ["forecast", "--help"]])
def test_help_exits_0(lario_bin, argv):
    done = _lario(lario_bin, *argv)
    assert done.returncode == 0, done.stderr
    assert "Usage: lario" in done.stdout


def test_an_unknown_subcommand_or_none_exits_2_with_clap_message(lario_bin):
    done = _lario(lario_bin, "simulate")
    assert done.returncode == 2
    assert "unrecognized subcommand 'simulate'" in done.stderr
    done = _lario(lario_bin)
    assert done.returncode == 2 and "Usage: lario <COMMAND>" in done.stderr


def _possible_solvers(help_text: str) -> tuple[str, list[str]]:
    line = next(line for line in help_text.splitlines() if "--solver" in line)
    default = re.search(r"\[default: ([^\]]+)\]", line).group(1)
    names = [n.strip() for n in re.search(r"\[possible values: ([^\]]+)\]", line).group(1).split(",")]
    return default, names


def test_solve_defaults_to_the_fmus_solver_and_lists_names_the_fmu_accepts(lario_bin, controller_fmu):
    default, names = _possible_solvers(_lario(lario_bin, "solve", "--help").stdout)
    # The CLI and the FMU default to the same backend.
    assert default == _xml_start_item(controller_fmu, "solver", "Solver")
    # The FMU's Solver items are the backends the CLI lists.
    assert sorted(_xml_items(controller_fmu, "Solver")) == sorted(names)
    assert default in names and len(names) == len(set(names)) >= 2
    # Every name the CLI lists is a backend the FMU accepts.
    from lario_cosim.fmu import Slave

    for name in names:
        with Slave(controller_fmu, f"solver-{name}") as ctrl:
            ctrl.slave.setupExperiment(startTime=0.0)
            ctrl.set(solver=name)
            ctrl.slave.enterInitializationMode()
            ctrl.slave.exitInitializationMode()
            ctrl.slave.terminate()


def test_solve_runs_every_listed_solver_and_refuses_others(lario_bin, tmp_path):
    _, names = _possible_solvers(_lario(lario_bin, "solve", "--help").stdout)
    problem = tmp_path / "problem.json"
    problem.write_text(json.dumps(instance(k=5, storage0_m3=1.0e8, seed=3)))
    for name in names:
        done = _lario(lario_bin, "solve", "--input", problem, "--solver", name)
        assert done.returncode == 0, (name, done.stderr)
        assert json.loads(done.stdout)["status"] == "optimal", name
    done = _lario(lario_bin, "solve", "--input", problem, "--solver", "simplex")
    assert done.returncode == 2 and "invalid value 'simplex' for '--solver" in done.stderr


def _json_file_style(text: str) -> None:
    assert text.startswith("{\n  \"") and text.endswith("}\n"), text[:40] + " ... " + text[-40:]


def test_solve_and_forecast_share_the_json_style(lario_bin, tmp_path):
    problem = tmp_path / "problem.json"
    problem.write_text(json.dumps(instance(k=3, storage0_m3=1.0e8, seed=4)))
    history = _history_csv(tmp_path / "history.csv")
    for command in (["solve", "--input", problem], ["forecast", "--history", history, "--scenarios", 3]):
        out = tmp_path / f"{command[0]}.json"
        done = _lario(lario_bin, *command, "--out", out)
        assert done.returncode == 0 and done.stdout == "", done.stderr
        _json_file_style(out.read_text())
        done = _lario(lario_bin, *command)
        assert done.returncode == 0, done.stderr
        _json_file_style(done.stdout)
        # The same document either way, apart from the timings.
        a, b = json.loads(out.read_text()), json.loads(done.stdout)
        timed = {"solve_time_s", "solve_times_s", "fit_time_s", "fit_times_s"}
        assert {k: v for k, v in a.items() if k not in timed} == {k: v for k, v in b.items() if k not in timed}


def test_exit_codes_and_error_lines_are_the_same_in_both_subcommands(lario_bin, tmp_path):
    missing = tmp_path / "no-such-file"
    # 1: I/O.
    for command, option in (("solve", "--input"), ("forecast", "--history")):
        done = _lario(lario_bin, command, option, missing)
        assert done.returncode == 1, done.stderr
        assert done.stderr.startswith(f"lario {command}: cannot read {missing}"), done.stderr
    problem = tmp_path / "problem.json"
    problem.write_text(json.dumps(instance(k=3, storage0_m3=1.0e8, seed=4)))
    done = _lario(lario_bin, "solve", "--input", problem, "--out", tmp_path / "no-such-dir" / "r.json")
    assert done.returncode == 1 and done.stderr.startswith("lario solve: cannot write"), done.stderr
    # 2: bad input, one line naming the file and what is wrong.
    bad = instance(k=3, storage0_m3=1.0e8, seed=4)
    bad["release_min_m3s"] = 600.0
    problem.write_text(json.dumps(bad))
    done = _lario(lario_bin, "solve", "--input", problem)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith(f"lario solve: {problem}: invalid problem: release_min_m3s"), done.stderr
    assert done.stderr.count("\n") == 1, done.stderr  # validated once, reported once
    history = tmp_path / "bad.csv"
    history.write_text("ds,y\n2001-01-01,1\nnot-a-date,2\n")
    done = _lario(lario_bin, "forecast", "--history", history)
    assert done.returncode == 2 and done.stderr.startswith(f"lario forecast: {history}, line 3"), done.stderr
    # 2: bad arguments, clap's message, in both.
    for command in (["solve", "--input", problem, "--repeat", "0"], ["forecast", "--history", history, "--repeat", "0"]):
        done = _lario(lario_bin, *command)
        assert done.returncode == 2 and done.stderr.startswith("error: invalid value '0' for '--repeat"), done.stderr
    # A range clap checks: its message names the option and the range.
    done = _lario(lario_bin, "solve", "--input", problem, "--max-iter", "0")
    assert done.returncode == 2 and done.stderr.startswith("error: invalid value '0' for '--max-iter"), done.stderr
    assert "0 is not in 1..=" in done.stderr, done.stderr


def test_forecast_takes_scenarios_and_the_older_samples(lario_bin, tmp_path):
    history = _history_csv(tmp_path / "history.csv")
    outputs = []
    for option in ("--scenario-count", "--scenarios", "--samples"):
        out = tmp_path / f"{option[2:]}.json"
        done = _lario(lario_bin, "forecast", "--history", history, option, 7, "--horizon", 5, "--seed", 3, "--out", out)
        assert done.returncode == 0, done.stderr
        outputs.append(json.loads(out.read_text()))
    assert len(outputs[0]["samples"]) == 7 and all(len(path) == 5 for path in outputs[0]["samples"])
    assert outputs[0]["samples"] == outputs[1]["samples"] == outputs[2]["samples"]
    # The older names still work but are not advertised.
    help_text = _lario(lario_bin, "forecast", "--help").stdout
    assert "--scenario-count" in help_text
    assert "--scenarios" not in help_text and "--samples" not in help_text


# ---------------------------------------------------------------------------------------------
# `lario-cosim`: the same option names on simulate and montecarlo


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(handle)]


def test_simulate_takes_scenarios_and_strategies_and_the_older_strategy(controller_fmu, reservoir_fmu, tmp_path):
    common = ["--hours", "3", "--scenario-count", "5", "--seed", "2", "--quiet",
              "--controller", str(controller_fmu), "--reservoir", str(reservoir_fmu)]
    assert cli.main(["simulate", "--strategies", "scenario,oracle", "--out", str(tmp_path / "new"), *common]) == 0
    assert cli.main(["simulate", "--strategy", "scenario,oracle", "--out", str(tmp_path / "old"), *common]) == 0
    # The scenario strategy runs once per scenario model.
    for strategy in ("scenario@prophet-daily-ar", "scenario@prophet-hourly", "oracle"):
        new = _rows(tmp_path / "new" / strategy / "timeseries.csv")
        assert new == _rows(tmp_path / "old" / strategy / "timeseries.csv")
        assert len(new) == 3
        if strategy != "oracle":
            # K reached the controller: the scenario strategy planned against 5 scenarios.
            assert {row["scenarios_used"] for row in new} == {"5.0"}
    assert cli.main(["simulate", "--strategies", "scenario", "--scenario-models", "prophet-hourly",
                     "--out", str(tmp_path / "one"), *common]) == 0
    assert sorted(p.name for p in (tmp_path / "one").iterdir() if p.is_dir()) == ["scenario@prophet-hourly"]
    assert not (tmp_path / "new" / "deterministic-climatology").exists()


def test_montecarlo_takes_scenarios_and_strategies(controller_fmu, reservoir_fmu, lario_bin, tmp_path):
    out = tmp_path / "mc"
    argv = ["montecarlo", "--realizations", "1", "--hours", "3", "--strategies", "scenario", "--scenario-count", "5",
            "--seed", "4", "--generator-seed", "6", "--workers", "0", "--no-record", "--quiet",
            "--controller", str(controller_fmu), "--reservoir", str(reservoir_fmu), "--out", str(out)]
    assert cli.main(argv) == 0
    settings = json.loads((out / "campaign.json").read_text())
    # --seed seeds the controller's sampler, --generator-seed the realizations.
    assert settings["controller_parameters"] == {"scenario_count": 5, "seed": 4}
    assert settings["generator_seed"] == 6
    assert settings["strategies"] == ["scenario@prophet-daily-ar", "scenario@prophet-hourly", "oracle"]
    for run in ("scenario@prophet-daily-ar", "scenario@prophet-hourly"):
        header, *rows = (out / "tasks" / f"generator-000__{run}.csv").read_text().splitlines()[1:]
        used = header.split(",").index("scenarios_used")
        assert {row.split(",")[used] for row in rows} == {"5.0"}


def test_unset_options_keep_the_fmus_values():
    args = cli.build_parser().parse_args(["simulate"])
    assert (args.hours, args.scenario_count, args.seed, args.solver, args.strategies) == (None, None, None, None, "all")
    assert cli.controller_parameters(args, ("scenario_count", "seed", "solver", "retrain_interval")) == {}
    args = cli.build_parser().parse_args(["montecarlo", "--generator-seed", "9"])
    # The generator's seed is not the controller's.
    assert cli.controller_parameters(args, cli.MONTECARLO_OPTIONS) == {}
    assert args.generator_seed == 9
    assert cli.parse_strategies("all") == STRATEGIES
    assert cli.parse_strategies(" oracle, ,scenario ") == ["oracle", "scenario"]


# ---------------------------------------------------------------------------------------------
# Defaults from the modelDescription.xml


# ---------------------------------------------------------------------------------------------
# `lario-cosim`: one name per concept (notes/vocabulary: K, the scenario model, the refit cadence,
# the ensemble size, one option per seed)


def _options(command: str) -> set[str]:
    """The option strings a lario-cosim subcommand advertises in its help."""
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[command]
    return {o for a in sub._actions if a.help != argparse.SUPPRESS for o in a.option_strings}


@pytest.mark.parametrize("command", ["simulate", "montecarlo", "tradeoff", "verify", "benchmark"])
def test_every_command_names_k_and_the_scenario_model_the_same_way(command):
    options = _options(command)
    assert "--scenario-count" in options and "--scenarios" not in options, options
    model = "--scenario-model" if command == "tradeoff" else "--scenario-models"
    assert model in options and "--models" not in options, options


def test_each_seed_has_its_own_option():
    parser = cli.build_parser()
    # The controller's sampler: --seed, wherever the controller runs.
    for command in (["simulate"], ["montecarlo"], ["tradeoff"], ["benchmark"]):
        args = parser.parse_args([*command, "--seed", "3"])
        assert args.seed == 3
    from lario_cosim.benchmark import command as benchmark

    assert benchmark.config_of(parser.parse_args(["benchmark", "--seed", "3", "--retrain-interval", "4"])) \
        .controller_parameters == {"seed": 3, "retrain_interval": 4}
    assert cli.controller_parameters(parser.parse_args(["simulate", "--seed", "3"]), ("seed",)) == {"seed": 3}
    assert cli.controller_parameters(parser.parse_args(["montecarlo", "--seed", "3"]), cli.MONTECARLO_OPTIONS) == \
        {"seed": 3}
    # The Monte Carlo generator and the verification paths have their own.
    assert "--generator-seed" in _options("montecarlo") and "--generator-seed" not in _options("simulate")
    assert "--path-seed" in _options("verify") and "--seed" not in _options("verify")
    assert parser.parse_args(["verify", "--path-seed", "5"]).path_seed == 5


def test_refit_cadence_and_ensemble_size_options_reach_their_parameters(controller_fmu):
    parser = cli.build_parser()
    for command in ("simulate", "montecarlo", "benchmark"):
        assert "--retrain-interval" in _options(command)
    args = parser.parse_args(["simulate", "--retrain-interval", "6", "--ensemble-members", "7"])
    assert cli.controller_parameters(args, ("retrain_interval",)) == {"retrain_interval": 6}
    assert args.ensemble_members == 7
    # The ensemble size is the FMU's own variable, whichever of the names it declares.
    from lario_cosim.closed_loop import ENSEMBLE_SIZE_NAMES

    declared = {v.name for v in defaults.model_description(controller_fmu).modelVariables}
    assert len(declared & set(ENSEMBLE_SIZE_NAMES)) == 1


def test_the_defaults_are_the_xml_start_values(controller_fmu, reservoir_fmu):
    for fmu, names in ((reservoir_fmu, ["level_start", "area", "h0", "dry_level", "flood_level"]),
                       (controller_fmu, ["dry_level", "horizon", "scenario_count", "release_max", "seed"])):
        for name in names:
            assert defaults.start_value(fmu, name) == float(_xml_start(fmu, name)), name
    assert defaults.dry_level_m(controller_fmu) == float(_xml_start(controller_fmu, "dry_level"))
    assert defaults.start_value(controller_fmu, "solver") == _xml_start_item(controller_fmu, "solver", "Solver")
    assert isinstance(defaults.start_value(controller_fmu, "clip_scenarios"), bool)
    for fmu in (controller_fmu, reservoir_fmu):
        experiment = _xml(fmu).find("DefaultExperiment")
        ours = defaults.default_experiment(fmu)
        assert ours.stop_s == float(experiment.get("stopTime")) and ours.step_s == float(experiment.get("stepSize"))
        assert ours.steps == round(float(experiment.get("stopTime")) / float(experiment.get("stepSize")))
    # The closed loop needs both FMUs on one calendar and one step.
    assert defaults.start_date(controller_fmu) == defaults.start_date(reservoir_fmu)
    assert defaults.default_experiment(controller_fmu) == defaults.default_experiment(reservoir_fmu)


def _edited_xml(fmu: Path, out: Path, **starts) -> Path:
    """A copy of the FMU's modelDescription.xml with other start values (and stopTime)."""
    root = _xml(fmu)
    if "stopTime" in starts:
        root.find("DefaultExperiment").set("stopTime", str(starts.pop("stopTime")))
    for variable in root.iter("ScalarVariable"):
        if variable.get("name") in starts:
            next(iter(variable)).set("start", str(starts.pop(variable.get("name"))))
    assert not starts, starts
    path = out / f"{fmu.stem}.xml"
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path


def test_the_defaults_follow_the_xml_not_a_copy_of_it(controller_fmu, reservoir_fmu, tmp_path):
    # Read from an edited modelDescription.xml, the values change: nothing re-types them.
    controller = _edited_xml(controller_fmu, tmp_path, stopTime=48 * 3600, dry_level=-0.35)
    reservoir = _edited_xml(reservoir_fmu, tmp_path, level_start=0.3)
    config = resolve_defaults(CampaignConfig(), controller, reservoir)
    assert (config.hours, config.level_start_m) == (48, 0.3)
    assert defaults.dry_level_m(controller) == -0.35
    from lario_cosim.closed_loop import compute_metrics
    import numpy as np

    columns = {"level_m": np.array([-0.3, -0.1]), "demand_m3s": np.zeros(2), "release_m3s": np.zeros(2)}
    assert compute_metrics(columns, dry_level_m=defaults.dry_level_m(controller))["dry_hours"] == 0
    assert compute_metrics(columns, dry_level_m=defaults.dry_level_m(controller_fmu))["dry_hours"] == 1
    # Explicit values win over the XML's.
    config = resolve_defaults(CampaignConfig(hours=5, level_start_m=-0.1), controller, reservoir)
    assert (config.hours, config.level_start_m) == (5, -0.1)


def test_the_status_strategy_and_model_names_are_the_ones_the_fmu_declares(controller_fmu):
    # Every enum of the FMU is an Enumeration type; Python reads its items, never types them.
    assert PLAN_STATUS == _xml_items(controller_fmu, "PlanStatus")
    declared = _xml_items(controller_fmu, "Strategy")
    assert {k: v for k, v in STRATEGY_CODES.items() if k != "oracle"} == {k: v for k, v in declared.items()
                                                                            if k != "external"}
    # The oracle is the external strategy, fed the true future.
    assert STRATEGY_CODES["oracle"] == declared["external"]
    assert defaults.SCENARIO_MODELS == list(_xml_items(controller_fmu, "ScenarioModel"))
    for name in ("strategy", "scenario_bound", "cost_form", "demand_source", "scenario_model", "dry_constraint",
                 "solver", "plan_status"):
        variable = next(v for v in _xml(controller_fmu).iter("ScalarVariable") if v.get("name") == name)
        assert next(iter(variable)).tag == "Enumeration", name


def test_the_fmu_speaks_the_sessions_vocabulary(controller_fmu):
    names = {v.get("name") for v in _xml(controller_fmu).iter("ScalarVariable")}
    assert {"scenario_count", "scenario_model", "retrain_interval", "ensemble_members", "seed"} <= names
    assert "members" not in names


def test_no_package_module_retypes_what_the_fmus_declare(controller_fmu, reservoir_fmu):
    # Numbers in the code (not in comments or strings) of lario_cosim equal to the case's
    # declared values: the start level, the release bound, the lake area, the number of steps, K.
    declared = {defaults.start_value(reservoir_fmu, "level_start"), defaults.start_value(reservoir_fmu, "area"),
                defaults.start_value(controller_fmu, "release_max"), defaults.start_value(controller_fmu, "flood_level"),
                float(defaults.start_value(controller_fmu, "scenario_count")),
                float(defaults.default_experiment(controller_fmu).steps)}
    hits = []
    for path in sorted((ROOT / "python" / "lario_cosim").rglob("*.py")):
        if path.name == "defaults.py":
            continue
        for token in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
            if token.type == tokenize.NUMBER and float(token.string.replace("_", "")) in declared:
                hits.append(f"{path.name}:{token.start[0]}: {token.line.strip()}")
    assert not hits, hits


# ---------------------------------------------------------------------------------------------
# One rule for the data folder and the `lario` binary


def test_the_data_folder_and_the_binary_follow_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(paths.DATA_ENV, str(tmp_path / "data"))
    assert paths.data_dir() == tmp_path / "data"
    monkeypatch.delenv(paths.DATA_ENV)
    assert paths.data_dir() == paths.REPO_ROOT.parent / "shared" / "data" / "lake_como"

    fake = tmp_path / "lario"
    fake.write_text("")
    monkeypatch.setenv(paths.BINARY_ENV, str(fake))
    assert paths.lario_binary() == fake
    monkeypatch.setenv(paths.BINARY_ENV, str(tmp_path / "missing"))
    with pytest.raises(paths.MissingBuild, match=paths.BINARY_ENV):
        paths.lario_binary()
    monkeypatch.delenv(paths.BINARY_ENV)
    monkeypatch.setattr(paths, "RELEASE_BINARY", tmp_path / "not-built" / "lario")
    with pytest.raises(paths.MissingBuild, match="run `make fmus`"):
        paths.lario_binary()


def test_verify_finds_the_binary_by_the_same_rule(monkeypatch, tmp_path):
    from lario_cosim.verify import VerifyError, verify

    monkeypatch.setenv(paths.BINARY_ENV, str(tmp_path / "missing"))
    with pytest.raises(VerifyError, match=paths.BINARY_ENV):
        verify(tmp_path / "verify")


def test_only_paths_reads_the_environment_or_builds_binary_paths():
    # The environment variables' names and the build folders (target/, dist/) appear as whole
    # string literals in lario_cosim/paths.py only; everything else asks it.
    owned = {paths.DATA_ENV, paths.BINARY_ENV, paths.DIST.relative_to(paths.REPO_ROOT).parts[0],
             paths.RELEASE_BINARY.relative_to(paths.REPO_ROOT).parts[0]}
    # A mapping key or a subscript ('{"target": …}', 't["target"]': lario verify's JSON rows name
    # their target) is a word, not a path, and is not counted.
    hits = []
    for root in ("python", "python-tests", "scripts"):
        for path in sorted((ROOT / root).rglob("*.py")):
            if path.name == "paths.py":
                continue
            tokens = [t for t in tokenize.generate_tokens(io.StringIO(path.read_text()).readline)
                      if t.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.COMMENT)]
            for before, token, after in zip([None, *tokens], tokens, [*tokens[1:], None]):
                if token.type != tokenize.STRING or token.string.strip("'\"") not in owned:
                    continue
                key = after is not None and (after.string == ":" or (
                    after.string == "]" and before is not None and before.string == "["))
                if not key:
                    hits.append(f"{path.relative_to(ROOT)}:{token.start[0]}: {token.line.strip()}")
    assert not hits, hits


def test_make_fmus_also_builds_the_lario_binary():
    done = subprocess.run(["make", "-n", "fmus"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert any("cargo" in line and "--release" in line and "--bin lario" in line for line in lines), lines
    assert any("fmu-build" in line for line in lines), lines
