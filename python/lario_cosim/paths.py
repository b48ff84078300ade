"""Where lario's files are: the repository, the Lake Como data folder, the FMUs and the `lario`
binary. Every module, test and script asks here; nothing else reads LARIO_DATA or LARIO_BIN.

- data folder: `LARIO_DATA` if set, else `../shared/data/lake_como` beside the repository;
- FMUs: `dist/` of the repository (`make fmus` writes them there);
- `lario` binary: `LARIO_BIN` if set, else `target/release/lario` of the repository (`make fmus`
  builds it too).
"""

from __future__ import annotations

import os
from pathlib import Path

#: The repository root (python/lario_cosim is two levels below it).
REPO_ROOT = Path(__file__).resolve().parents[2]
#: Where `make fmus` writes the FMUs.
DIST = REPO_ROOT / "dist"
CONTROLLER_FMU = DIST / "ScenarioMPC.fmu"
RESERVOIR_FMU = DIST / "Reservoir.fmu"
#: The FMI 2.0 variant of the controller with the ensemble inputs `ensemble[m,h]` and
#: `ensemble_weights[m]`, which ScenarioMPC.fmu leaves out (2,450 scalars): strategy ensemble
#: runs through it in FMI 2.0 (`closed_loop.ensemble_controller`).
CONTROLLER_ENSEMBLE_FMU = DIST / "ScenarioMPCEnsemble.fmu"
#: The FMI 3.0 variants of the same models (`make fmus` writes them beside).
CONTROLLER_FMU3 = DIST / "ScenarioMPC3.fmu"
RESERVOIR_FMU3 = DIST / "Reservoir3.fmu"
#: Where `make fmus` (cargo build --release) writes the `lario` binary.
RELEASE_BINARY = REPO_ROOT / "target" / "release" / "lario"
#: Where `make fmus` (cargo zigbuild, glibc 2.17) writes the library of binaries/linux64.
LINUX_LIBRARY = REPO_ROOT / "target" / "x86_64-unknown-linux-gnu" / "release" / "liblario.so"

DATA_ENV = "LARIO_DATA"
BINARY_ENV = "LARIO_BIN"


class MissingBuild(FileNotFoundError):
    """An FMU or the `lario` binary is not where it should be; the message says how to build it."""


def data_dir() -> Path:
    """The Lake Como data folder: LARIO_DATA if set, else ../shared/data/lake_como beside the
    repository. It may not exist (a fresh clone elsewhere): see `lake_data.data_available`."""
    override = os.environ.get(DATA_ENV)
    return Path(override) if override else REPO_ROOT.parent / "shared" / "data" / "lake_como"


def lario_binary() -> Path:
    """The `lario` command: LARIO_BIN if set, else target/release/lario of this repository.
    Raises MissingBuild, saying what to do, when it is not a file."""
    override = os.environ.get(BINARY_ENV)
    if override:
        path = Path(override)
        if not path.is_file():
            raise MissingBuild(f"{BINARY_ENV}={override} is not a file: point it at a built `lario` binary, "
                               f"or unset it to use {RELEASE_BINARY}")
        return path
    if not RELEASE_BINARY.is_file():
        raise MissingBuild(f"the lario binary {RELEASE_BINARY} does not exist; run `make fmus` "
                           f"(it builds the FMUs and the binary), or set {BINARY_ENV}")
    return RELEASE_BINARY


def require_fmu(path: str | Path) -> Path:
    """`path` as a Path if it is a file; else MissingBuild saying to run `make fmus`."""
    path = Path(path)
    if not path.is_file():
        raise MissingBuild(f"{path} does not exist; run `make fmus` first")
    return path
