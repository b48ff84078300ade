"""The FMI 3.0 slave: fmpy's FMU3Slave behind `fmi_base.SlaveBase`, so that the closed loop
drives either standard the same way. What FMI 3.0 does differently is handled here: an array is
one variable (`forecast` one Float64 array instead of `forecast[1]`…`forecast[48]`), structural
parameters (`horizon`) are set in Configuration Mode, the experiment's times go to
fmi3EnterInitializationMode, and the log callback has FMI 3.0's signature."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from fmpy.fmi3 import FMU3Slave

from .fmi_base import SlaveBase, enumeration_code, record_message

FLOAT_TYPES = ("Float64", "Float32")
INTEGER_TYPES = ("Int32", "Int64", "Int16", "Int8", "UInt64", "UInt32", "UInt16", "UInt8")


class Slave3(SlaveBase):
    """One instance of an FMI 3.0 FMU, with its variables addressed by name (an array by its
    stem). Its methods are `fmi_base.SlaveBase`'s."""

    def __init__(self, fmu_path: str | Path, instance_name: str, logging_on: bool = False):
        super().__init__(fmu_path, instance_name)
        self._start, self._stop = 0.0, None
        self.slave = FMU3Slave(
            guid=self.model_description.guid,
            unzipDirectory=self.unzip_dir,
            modelIdentifier=self.model_description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.slave.instantiate(loggingOn=logging_on, logMessage=self._log_message)

    def _log_message(self, environment, status, category, message) -> None:
        record_message(self.instance_name, status, (category or b"").decode(errors="replace"),
                       (message or b"").decode(errors="replace"), self.log)

    def _size(self, variable) -> int:
        return math.prod(int(d.start) for d in variable.dimensions) if variable.dimensions else 1

    def _set_one(self, variable, value) -> None:
        values = list(value) if variable.dimensions else [value]
        vr = [variable.valueReference]
        if variable.type in FLOAT_TYPES:
            self.slave.setFloat64(vr, [float(v) for v in values])
        elif variable.type == "Boolean":
            self.slave.setBoolean(vr, [bool(v) for v in values])
        elif variable.type in INTEGER_TYPES:
            self.slave.setInt32(vr, [int(v) for v in values])
        elif variable.type == "Enumeration":  # FMI 3.0 moves an Enumeration as an Int64
            self.slave.setInt64(vr, [enumeration_code(variable, v) for v in values])
        else:
            self.slave.setString(vr, [str(v) for v in values])

    def set(self, **values) -> None:
        """Sets variables by name; structural parameters go through Configuration Mode (only
        possible before initialization, as FMI 3.0 allows for fixed ones)."""
        structural = {n: v for n, v in values.items() if self.variables[n].causality == "structuralParameter"}
        if structural:
            self.slave.enterConfigurationMode()
            for name, value in structural.items():
                self._set_one(self.variables[name], value)
            self.slave.exitConfigurationMode()
        for name, value in values.items():
            if name not in structural:
                self._set_one(self.variables[name], value)

    def set_array(self, name: str, values) -> None:
        """Sets the first len(values) elements of array `name`, keeping the others."""
        variable = self.variables[name]
        current = self.slave.getFloat64([variable.valueReference], self._size(variable))
        current[: len(values)] = [float(v) for v in values]
        self.slave.setFloat64([variable.valueReference], current)

    def set_matrix(self, name: str, values) -> None:
        """Sets the leading rows x columns block of the 2-D array `name` (row-major, as FMI 3.0
        serializes arrays) to `values`, keeping the other elements."""
        variable = self.variables[name]
        shape = tuple(int(d.start) for d in variable.dimensions)
        values = np.asarray(values, dtype=float)
        if len(shape) != 2 or values.ndim != 2 or values.shape[0] > shape[0] or values.shape[1] > shape[1]:
            raise ValueError(f"{name} is an array of shape {shape}; cannot set a block of shape {values.shape}")
        current = np.asarray(self.slave.getFloat64([variable.valueReference], self._size(variable))).reshape(shape)
        current[: values.shape[0], : values.shape[1]] = values
        self.slave.setFloat64([variable.valueReference], [float(v) for v in current.ravel()])

    def get(self, name: str):
        variable = self.variables[name]
        n = self._size(variable)
        vr = [variable.valueReference]
        if variable.type in FLOAT_TYPES:
            values = self.slave.getFloat64(vr, n)
        elif variable.type == "Boolean":
            values = self.slave.getBoolean(vr, n)
        elif variable.type in INTEGER_TYPES:
            values = self.slave.getInt32(vr, n)
        elif variable.type == "Enumeration":
            values = self.slave.getInt64(vr, n)
        else:
            values = self.slave.getString(vr, n)
        return values if variable.dimensions else values[0]

    def get_reals(self, names: list[str]) -> list[float]:
        return self.slave.getFloat64([self.vr(n) for n in names])

    def setup_experiment(self, start_s: float, stop_s: float | None) -> None:
        """FMI 3.0 has no fmi2SetupExperiment: the times go to fmi3EnterInitializationMode."""
        self._start, self._stop = start_s, stop_s

    def enter_initialization_mode(self) -> None:
        self.slave.enterInitializationMode(startTime=self._start, stopTime=self._stop)
