"""The FMI 2.0 slave: fmpy's FMU2Slave behind `fmi_base.SlaveBase` (variables by name, log
kept). FMI 2.0 arrays are their scalar elements `name[i]`, `name[i,j]`."""

from __future__ import annotations

import itertools
from ctypes import byref
from pathlib import Path

import numpy as np
from fmpy import calloc, free
from fmpy.fmi2 import FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy

from .fmi_base import ERROR_STATUS, ERRORS, SlaveBase, enumeration_code, last_error, record_message

__all__ = ["Slave", "ERRORS", "ERROR_STATUS", "last_error"]

#: The older name of `fmi_base.ERROR_STATUS`.
FMI2_ERROR = ERROR_STATUS


def _route(environment, instance_name, status, category, message):
    """The one Python logger behind fmpy's native proxy: appends to the instance's log, or
    prints what belongs to no Slave (fmpy's default callbacks share the same proxy)."""
    name = instance_name.decode(errors="replace") if instance_name else "?"
    category, text = category.decode(errors="replace"), message.decode(errors="replace")
    log = _LOGS.get(environment)
    record_message(name, status, category, text, log)
    if log is None:
        print(f"[{name}] {category}: {text}")


_LOGS: dict[int, list] = {}
_ENVIRONMENT_IDS = itertools.count(1)
_ROUTER = fmi2CallbackLoggerTYPE(_route)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


class Slave(SlaveBase):
    """One instance of an FMI 2.0 FMU. fmpy raises FMICallException for Error and Fatal; the
    log says why."""

    def __init__(self, fmu_path: str | Path, instance_name: str, logging_on: bool = False):
        super().__init__(fmu_path, instance_name)
        self._env_id = next(_ENVIRONMENT_IDS)
        _LOGS[self._env_id] = self.log
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _ROUTER
        self._callbacks.allocateMemory = _ALLOCATE
        self._callbacks.freeMemory = _FREE
        self._callbacks.componentEnvironment = self._env_id
        # fmpy's native proxy formats the variadic message before it reaches Python. It keeps
        # one global Python target, so that target is the module-level router, which lives as
        # long as the process and finds each instance's log by its componentEnvironment.
        addLoggerProxy(byref(self._callbacks))
        self.slave = FMU2Slave(
            guid=self.model_description.guid,
            unzipDirectory=self.unzip_dir,
            modelIdentifier=self.model_description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.slave.instantiate(loggingOn=logging_on, callbacks=self._callbacks)

    def set(self, **values) -> None:
        """Sets variables by name; the variable's declared type picks the FMI call. An Enumeration
        takes an item's name or its value (`fmi_base.enumeration_code`)."""
        for name, value in values.items():
            variable = self.variables[name]
            if variable.type == "Real":
                self.slave.setReal([variable.valueReference], [float(value)])
            elif variable.type == "Boolean":
                self.slave.setBoolean([variable.valueReference], [bool(value)])
            elif variable.type == "Integer":
                self.slave.setInteger([variable.valueReference], [int(value)])
            elif variable.type == "Enumeration":
                self.slave.setInteger([variable.valueReference], [enumeration_code(variable, value)])
            else:
                self.slave.setString([variable.valueReference], [str(value)])

    def get(self, name: str):
        variable = self.variables[name]
        getter = {
            "Real": self.slave.getReal,
            "Boolean": self.slave.getBoolean,
            "Integer": self.slave.getInteger,
            "Enumeration": self.slave.getInteger,
            "String": self.slave.getString,
        }[variable.type]
        value = getter([variable.valueReference])[0]
        return value.decode() if isinstance(value, bytes) else value

    def get_reals(self, names: list[str]) -> list[float]:
        return self.slave.getReal([self.vr(n) for n in names])

    def set_array(self, name: str, values) -> None:
        """Sets `name[1]` … `name[len(values)]` (an FMI 2.0 array is its scalar elements)."""
        self.slave.setReal([self.vr(f"{name}[{i + 1}]") for i in range(len(values))], [float(v) for v in values])

    def set_matrix(self, name: str, values) -> None:
        """Sets `name[m,h]` for the rows m and columns h of the 2-D `values` (FMI 2.0's structured
        name of a two-dimensional element; the others keep their values)."""
        values = np.asarray(values, dtype=float)
        rows, columns = values.shape
        self.slave.setReal([self.vr(f"{name}[{m + 1},{h + 1}]") for m in range(rows) for h in range(columns)],
                           [float(v) for v in values.ravel()])

    def setup_experiment(self, start_s: float, stop_s: float | None) -> None:
        self.slave.setupExperiment(startTime=start_s, stopTime=stop_s)

    def enter_initialization_mode(self) -> None:
        self.slave.enterInitializationMode()

    def _release(self) -> None:
        _LOGS.pop(self._env_id, None)
