"""A hand-driven FMI 2.0 co-simulation slave: fmpy's FMU2Slave, variables by name, log kept."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy import calloc, free
import collections
import itertools
from ctypes import byref

from fmpy.logging import addLoggerProxy


def enumeration_code(variable, value) -> int:
    """The value of an Enumeration variable's item named `value` (its declared type's items, from
    the modelDescription.xml), or `value` itself when it is already one of the values; a
    ValueError naming the items otherwise."""
    items = {item.name: int(item.value) for item in variable.declaredType.items}
    if isinstance(value, str) and value in items:
        return items[value]
    if not isinstance(value, (str, bool)) and int(value) in items.values():
        return int(value)
    raise ValueError(f"{variable.name} = {value!r} is not an item of its type "
                     f"{variable.declaredType.name}: {', '.join(f'{v} {n}' for n, v in items.items())}")


def _route(environment, instance_name, status, category, message):
    """The one Python logger behind fmpy's native proxy: appends to the instance's log, or
    prints what belongs to no Slave (fmpy's default callbacks share the same proxy)."""
    entry = (status, category.decode(errors="replace"), message.decode(errors="replace"))
    if status >= FMI2_ERROR:
        name = instance_name.decode(errors="replace") if instance_name else "?"
        ERRORS.append(f"[{name}] {entry[2]}")
    log = _LOGS.get(environment)
    if log is not None:
        log.append(entry)
    else:
        name = instance_name.decode(errors="replace") if instance_name else "?"
        print(f"[{name}] {entry[1]}: {entry[2]}")


#: fmi2Error, the lowest status whose message `ERRORS` keeps.
FMI2_ERROR = 3

#: The last error and fatal messages of every instance, newest last: what a command line prints
#: when an FMI call raises, since fmpy's exception only names the function and the status.
ERRORS: collections.deque[str] = collections.deque(maxlen=20)


def last_error() -> str | None:
    """The newest error message an FMU logged, or None."""
    return ERRORS[-1] if ERRORS else None


_LOGS: dict[int, list] = {}
_ENVIRONMENT_IDS = itertools.count(1)
_ROUTER = fmi2CallbackLoggerTYPE(_route)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


class SlaveLifecycle:
    """The lifecycle calls that fmpy's FMU2Slave and FMU3Slave take alike, under the names both
    of lario's slaves share (`Slave`, `fmu3.Slave3`); each adds its own setup, initialization
    entry and `free`."""

    def exit_initialization_mode(self) -> None:
        self.slave.exitInitializationMode()

    def do_step(self, t_s: float, step_s: float) -> None:
        self.slave.doStep(currentCommunicationPoint=t_s, communicationStepSize=step_s)

    def terminate(self) -> None:
        self.slave.terminate()

    def messages(self) -> str:
        return "\n".join(text for _, _, text in self.log)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()


class Slave(SlaveLifecycle):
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
        self._freed = False

    def vr(self, name: str) -> int:
        return self.variables[name].valueReference

    def set(self, **values) -> None:
        """Sets variables by name; the Python type picks the FMI type (bool before int). An
        Enumeration takes an item's name or its value (`enumeration_code`)."""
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

    # The lifecycle, under names both standards' slaves share (fmu3.Slave3).

    def setup_experiment(self, start_s: float, stop_s: float | None) -> None:
        self.slave.setupExperiment(startTime=start_s, stopTime=stop_s)

    def enter_initialization_mode(self) -> None:
        self.slave.enterInitializationMode()


    def free(self) -> None:
        if not self._freed:
            self._freed = True
            try:
                self.slave.freeInstance()
            finally:
                _LOGS.pop(self._env_id, None)
                shutil.rmtree(self.unzip_dir, ignore_errors=True)



def open_slave(fmu_path: str | Path, instance_name: str, logging_on: bool = False):
    """A Slave for an FMI 2.0 FMU, a `fmu3.Slave3` for an FMI 3.0 one (by its fmiVersion)."""
    if read_model_description(str(fmu_path)).fmiVersion.startswith("3."):
        from .fmu3 import Slave3

        return Slave3(fmu_path, instance_name, logging_on)
    return Slave(fmu_path, instance_name, logging_on)
