"""`open_slave`: the slave of an FMU by its fmiVersion, `fmu.Slave` (FMI 2.0) or `fmu3.Slave3`
(FMI 3.0). Every study opens its FMUs here, so each runs on either standard."""

from __future__ import annotations

from pathlib import Path

from . import defaults
from .fmi_base import SlaveBase
from .fmu import Slave
from .fmu3 import Slave3


def open_slave(fmu_path: str | Path, instance_name: str, logging_on: bool = False) -> SlaveBase:
    """A Slave for an FMI 2.0 FMU, a Slave3 for an FMI 3.0 one."""
    version = defaults.model_description(fmu_path).fmiVersion
    if version.startswith("3."):
        return Slave3(fmu_path, instance_name, logging_on)
    if version.startswith("2."):
        return Slave(fmu_path, instance_name, logging_on)
    raise ValueError(f"{fmu_path} is an FMI {version} FMU; lario_cosim drives FMI 2.0 and FMI 3.0")
