"""Shared fixtures: the FMUs in dist/ (built by `make fmus`, or here if missing) and the data."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from lario_cosim import lake_data  # noqa: E402

DIST = ROOT / "dist"


def _fmu(name: str) -> Path:
    path = DIST / f"{name}.fmu"
    if not path.is_file():
        subprocess.run(["cargo", "run", "--release", "-q", "-p", "fmu-build"], cwd=ROOT, check=True)
    return path


@pytest.fixture(scope="session")
def reservoir_fmu() -> Path:
    return _fmu("Reservoir")


@pytest.fixture(scope="session")
def lake_data_dir() -> Path:
    directory = lake_data.data_dir()
    if not lake_data.data_available(directory):
        pytest.skip(f"no Lake Como data folder at {directory} (set LARIO_DATA to run this check)")
    return directory


@pytest.fixture(scope="session")
def controller_fmu() -> Path:
    return _fmu("ScenarioMPC")
