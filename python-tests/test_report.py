"""The paper-case report (lario_cosim.report) on a short real closed loop of both FMUs: the
metrics table with the depths, thresholds, cost parts and status counts of metrics.json, the
seed spread of `--seeds`, the list of choices read from the FMUs, and the zoomed level figure.
The full-length comparison with Table 2 is tested on synthetic columns (test_metrics.py)."""

from __future__ import annotations

import datetime as dt
import json

import numpy as np
import pytest

from lario_cosim import cli, defaults, report
from lario_cosim.scenario_case import simulate

HOURS = 48
# Small K: the report's content, not the controller, is under test.
SCENARIOS = 10
# One scenario model keeps the run short; the scenario strategy's run is named by it.
MODEL = "prophet-daily-ar"
SCENARIO_RUN = f"scenario@{MODEL}"


@pytest.fixture(scope="module")
def short_case(tmp_path_factory, controller_fmu, reservoir_fmu):
    out = tmp_path_factory.mktemp("report")
    metrics = simulate(["scenario", "deterministic-climatology"], HOURS, out, controller_fmu, reservoir_fmu,
                       controller_parameters={"scenario_count": SCENARIOS, "seed": 5}, progress=False, seed_count=3,
                       scenario_models=[MODEL])
    return out, metrics


def _series(path):
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {name: data[name] for name in data.dtype.names}


def test_metrics_json_has_the_new_fields_and_the_seed_spread(short_case):
    out, metrics = short_case
    saved = json.loads((out / "metrics.json").read_text())
    for strategy in (SCENARIO_RUN, "deterministic-climatology"):
        for key in ("dry_hours_over_1mm", "dry_hours_over_1cm", "deepest_dry_excursion_m", "deficit_hours_over_1m3s",
                    "deficit_hours_over_5m3s", "dry_cost", "demand_cost", "plan_status_steps", "degraded_steps",
                    "deficit_convention"):
            assert key in saved[strategy], (strategy, key)
        assert saved[strategy]["dry_cost"] + saved[strategy]["demand_cost"] == pytest.approx(
            saved[strategy]["cumulative_cost"], rel=1e-12)
    # Only the strategy that samples runs per seed: seeds 5 (the main run), 6 and 7.
    assert "seed_spread" not in saved["deterministic-climatology"]
    spread = saved[SCENARIO_RUN]["seed_spread"]
    assert spread["seeds"] == [5, 6, 7]
    costs = [saved[SCENARIO_RUN]["cumulative_cost"]] + [
        json.loads((out / "seeds" / f"seed-{seed}" / SCENARIO_RUN / "metrics.json").read_text())["cumulative_cost"]
        for seed in (6, 7)]
    assert spread["cumulative_cost"] == {"min": min(costs), "median": float(np.median(costs)), "max": max(costs)}
    assert not (out / "seeds" / "seed-5").exists()


def test_the_report_has_the_metrics_table_of_metrics_json(short_case):
    out, metrics = short_case
    text = (out / "report.md").read_text()
    m = metrics[SCENARIO_RUN], metrics["deterministic-climatology"]
    for label, key in [("dry hours, h < h_D - 1 mm", "dry_hours_over_1mm"),
                       ("deficit hours, w - r > 5 m3/s", "deficit_hours_over_5m3s"),
                       ("degraded steps", "degraded_steps"), ("fallback steps", "fallback_steps")]:
        assert f"| {label} | {m[0][key]} | {m[1][key]} |" in text, label
    assert f"|   dry part c_d sum C_dry | {m[0]['dry_cost']:.1f} | {m[1]['dry_cost']:.1f} |" in text
    assert f"|   demand part sum C_dmd | {m[0]['demand_cost']:.1f} | {m[1]['demand_cost']:.1f} |" in text
    assert "positive when the release falls short" in text
    assert f"**{SCENARIO_RUN}**, seeds 5, 6, 7:" in text
    # A 48-hour run is not compared with the paper's 2160-hour Table 2.
    assert "it is not compared with Table 2" in text


def test_the_report_names_the_choices_from_the_fmus(short_case, controller_fmu):
    out, _ = short_case
    text = (out / "report.md").read_text()
    choices = {line.split(" | ")[0].lstrip("| "): line for line in text.splitlines() if line.startswith("| ")}
    for choice in ("demand series w", "dry level h_D (of J, the dry hours and s_min)", "release bounds u_min .. u_max",
                   "scenario model", "constraint mode", "scenario count K"):
        assert choice in choices, choice
    series = _series(out / SCENARIO_RUN / "timeseries.csv")
    assert f"{series['demand_m3s'].min():.3f} .. {series['demand_m3s'].max():.3f} m3/s" in choices["demand series w"]
    assert f"{defaults.dry_level_m(controller_fmu):g} m" in choices["dry level h_D (of J, the dry hours and s_min)"]
    # K = 10 is not the FMU's declared (the paper's) K.
    declared_k = defaults.start_value(controller_fmu, "scenario_count")
    assert choices["scenario count K"].endswith("| differs |")
    assert f"FMU default {declared_k}" in choices["scenario count K"]


def test_the_level_figure_is_zoomed_where_the_strategies_differ(tmp_path):
    # Two paths equal for 3 hours, then 4 and 12 mm apart around h_D = -0.2 m.
    a = np.array([0.0, -0.1, -0.15, -0.198, -0.2, -0.19])
    b = np.array([0.0, -0.1, -0.15, -0.202, -0.212, -0.19])
    (x0, x1), (y0, y1) = report.level_zoom_window({"a": a, "b": b}, -0.2, pad_fraction=0.0)
    # Rows 3 and 4 differ (the steps from hour 3 to 5); the band runs from the deepest level
    # (-0.212) to the 95th percentile of the four levels of those rows, -0.212, -0.202, -0.2,
    # -0.198 (linear interpolation: -0.2 + 0.85 * 0.002).
    assert (x0, x1) == (3.0, 5.0)
    assert y0 == -0.212 and y1 == pytest.approx(-0.1983, abs=1e-12)
    # The band reaches h_D - 1 cm and h_D even where the paths stay above or below them.
    (_, _), (y0, y1) = report.level_zoom_window({"a": a + 0.3, "b": b + 0.3}, -0.2, pad_fraction=0.0)
    assert y0 == pytest.approx(-0.21) and y1 == pytest.approx(0.1017)
    (_, _), (y0, y1) = report.level_zoom_window({"a": a - 0.3, "b": b - 0.3}, -0.2, pad_fraction=0.0)
    assert y0 == pytest.approx(-0.512) and y1 == -0.2
    assert report.level_zoom_window({"a": a, "b": a.copy()}, -0.2) is None
    # In the report: the figure is drawn where they differ, and left out where they do not.
    case = {"step_s": 3600.0, "start": dt.datetime(2000, 1, 1), "dry_level_m": -0.2}
    columns = {name: {"time_s": 3600.0 * np.arange(1, 7), "level_m": level, "release_m3s": np.full(6, 50.0),
                      "demand_m3s": np.full(6, 60.0)} for name, level in (("a", a), ("b", b))}
    m = {name: {"cumulative_cost_series": np.cumsum(np.full(6, 10.0))} for name in columns}
    pngs = report.plot_runs(columns, m, tmp_path, "observed", case)
    assert tmp_path / "level_zoom.png" in pngs and (tmp_path / "level_zoom.png").stat().st_size > 10_000
    same = {"a": columns["a"], "b": {**columns["b"], "level_m": a}}
    assert [p.name for p in report.plot_runs(same, m, tmp_path / ".", "observed", case)] == [
        "level_release.png", "cumulative_cost.png"]


def test_seeds_below_one_are_refused(tmp_path, capsys):
    assert cli.main(["simulate", "--seeds", "0", "--hours", "2", "--out", str(tmp_path)]) == 2
    assert "--seeds must be >= 1" in capsys.readouterr().err
