"""Shared fixtures: the FMUs in dist/ and the `lario` binary (built by `make fmus`, or here by
`make fmus-linux` and cargo if missing), and the data folder. Where they are is
lario_cosim.paths'."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

from lario_cosim import lake_data, paths  # noqa: E402

ROOT = paths.REPO_ROOT

#: The quicker of the Makefile's FMU targets (Linux binaries only), then the `lario` binary.
BUILD_FMUS = ["make", "--no-print-directory", "fmus-linux"]
BUILD_BINARY = ["cargo", "build", "--release", "-q", "--bin", "lario"]


def _fmu(path: Path) -> Path:
    if not path.is_file():
        subprocess.run(BUILD_FMUS, cwd=ROOT, check=True)
    return paths.require_fmu(path)


@pytest.fixture(scope="session")
def reservoir_fmu() -> Path:
    return _fmu(paths.RESERVOIR_FMU)


@pytest.fixture(scope="session")
def controller_fmu() -> Path:
    return _fmu(paths.CONTROLLER_FMU)


@pytest.fixture(scope="session")
def controller_ensemble_fmu() -> Path:
    """The FMI 2.0 ScenarioMPCEnsemble.fmu: the controller with the ensemble inputs."""
    return _fmu(paths.CONTROLLER_ENSEMBLE_FMU)


@pytest.fixture(scope="session")
def reservoir_fmu3() -> Path:
    return _fmu(paths.RESERVOIR_FMU3)


@pytest.fixture(scope="session")
def controller_fmu3() -> Path:
    return _fmu(paths.CONTROLLER_FMU3)


@pytest.fixture(scope="session")
def lario_bin() -> Path:
    """The `lario` binary by paths.lario_binary's rule; built first if it is missing and
    LARIO_BIN does not name another one."""
    try:
        return paths.lario_binary()
    except paths.MissingBuild:
        if paths.RELEASE_BINARY.is_file():
            raise  # LARIO_BIN names something else, which is missing: say so
        subprocess.run(BUILD_BINARY, cwd=ROOT, check=True)
        return paths.lario_binary()


@pytest.fixture(scope="session")
def lake_data_dir() -> Path:
    directory = paths.data_dir()
    if not lake_data.data_available(directory):
        pytest.skip(f"no Lake Como data folder at {directory} (set LARIO_DATA to run this check)")
    return directory
