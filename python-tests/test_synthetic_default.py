"""Without the data folder (a fresh clone elsewhere) fmu-build bundles lario's synthetic default,
the FMUs say so in resources/DATA_SOURCE.txt, and the closed loop and its report run on it."""

from __future__ import annotations

import datetime as dt
import os
import subprocess
import zipfile
from pathlib import Path

import pytest

from lario_cosim import defaults, paths
from lario_cosim.defaults import STRATEGIES
from lario_cosim.scenario_case import simulate

ROOT = paths.REPO_ROOT
LINUX_LIB = paths.LINUX_LIBRARY


@pytest.fixture(scope="module")
def synthetic_dist(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("synthetic-dist")
    env = {**os.environ, paths.DATA_ENV: str(out / "no-such-data-folder")}
    if not LINUX_LIB.is_file():
        subprocess.run(["make", "--no-print-directory", "linux-lib"], cwd=ROOT, check=True)
    subprocess.run(["cargo", "run", "--release", "-q", "-p", "fmu-build", "--", "--out", str(out),
                    "--linux64", str(LINUX_LIB)], cwd=ROOT, env=env, check=True)
    return out


def test_fmu_build_bundles_the_synthetic_default_and_records_it(synthetic_dist):
    for name, files in (("Reservoir", ["inflow.csv"]), ("ScenarioMPC", ["inflow.csv", "demand.txt"])):
        with zipfile.ZipFile(synthetic_dist / f"{name}.fmu") as archive:
            note = archive.read("resources/DATA_SOURCE.txt").decode()
            assert "origin: synthetic" in note
            # The data set by name: nothing of the build machine's folders.
            assert "no-such-data-folder" not in note and str(ROOT) not in note, note
            for file in files:
                assert len(archive.read(f"resources/{file}")) > 1000
            # Both bundle the synthetic record over the record's span, so they start on any of its days.
            rows = archive.read("resources/inflow.csv").decode().split()
            assert rows[1].startswith("1946-01-01,") and rows[-1].startswith("2010-12-31,")
            assert len(rows) == 1 + (dt.date(2010, 12, 31) - dt.date(1946, 1, 1)).days + 1


def test_the_closed_loop_and_report_run_on_the_synthetic_default(synthetic_dist, tmp_path):
    metrics = simulate(STRATEGIES, 24, tmp_path, synthetic_dist / "ScenarioMPC.fmu", synthetic_dist / "Reservoir.fmu",
                       controller_parameters={"scenario_count": 10}, progress=False)
    assert set(metrics) == set(defaults.runs(STRATEGIES, defaults.SCENARIO_MODELS))
    assert "**synthetic**" in (tmp_path / "report.md").read_text()


def test_the_shipped_fmus_name_their_data_set_not_a_path(reservoir_fmu, controller_fmu):
    for fmu in (reservoir_fmu, controller_fmu):
        with zipfile.ZipFile(fmu) as archive:
            note = archive.read("resources/DATA_SOURCE.txt").decode()
        assert "data set: " in note, note
        for path in (paths.data_dir(), paths.data_dir().resolve(), ROOT):
            assert str(path) not in note, note
