"""A hand-driven FMI 2.0 co-simulation slave: fmpy's FMU2Slave, variables by name, log kept."""

from __future__ import annotations

import shutil
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy import calloc, free
from ctypes import byref


class Slave:
    """One instance of an FMU, with its variables addressed by name.

    The log callback keeps every message in `self.log` (status, category, text), so callers and
    tests can read why a call failed; fmpy raises FMICallException for Error and Fatal.
    """

    def __init__(self, fmu_path: str | Path, instance_name: str, logging_on: bool = False):
        self.path = Path(fmu_path)
        self.model_description = read_model_description(str(self.path))
        self.unzip_dir = extract(str(self.path))
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.log: list[tuple[int, str, str]] = []

        def logger(_env, _name, status, category, message):
            self.log.append((status, category.decode(errors="replace"), message.decode(errors="replace")))

        # Keep references: ctypes callbacks must outlive the instance.
        self._logger = fmi2CallbackLoggerTYPE(logger)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = self._logger
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        # fmpy's native proxy formats the variadic message before it reaches Python.
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(byref(self._callbacks))
        self.slave = FMU2Slave(
            guid=self.model_description.guid,
            unzipDirectory=self.unzip_dir,
            modelIdentifier=self.model_description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.slave.instantiate(loggingOn=logging_on, callbacks=self._callbacks)
        self._freed = False

    def vr(self, name: str) -> int:
        return self.variables[name].valueReference

    def set(self, **values) -> None:
        """Sets variables by name; the Python type picks the FMI type (bool before int)."""
        for name, value in values.items():
            variable = self.variables[name]
            if variable.type == "Real":
                self.slave.setReal([variable.valueReference], [float(value)])
            elif variable.type == "Boolean":
                self.slave.setBoolean([variable.valueReference], [bool(value)])
            elif variable.type == "Integer":
                self.slave.setInteger([variable.valueReference], [int(value)])
            else:
                self.slave.setString([variable.valueReference], [str(value)])

    def get(self, name: str):
        variable = self.variables[name]
        getter = {
            "Real": self.slave.getReal,
            "Boolean": self.slave.getBoolean,
            "Integer": self.slave.getInteger,
            "String": self.slave.getString,
        }[variable.type]
        value = getter([variable.valueReference])[0]
        return value.decode() if isinstance(value, bytes) else value

    def get_reals(self, names: list[str]) -> list[float]:
        return self.slave.getReal([self.vr(n) for n in names])

    def messages(self) -> str:
        return "\n".join(text for _, _, text in self.log)

    def free(self) -> None:
        if not self._freed:
            self._freed = True
            try:
                self.slave.freeInstance()
            finally:
                shutil.rmtree(self.unzip_dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()
