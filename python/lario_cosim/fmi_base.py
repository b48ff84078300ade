"""What lario's two slaves share: the FMI 2.0 one (`fmu.Slave`) and the FMI 3.0 one
(`fmu3.Slave3`) both derive from `SlaveBase` here, and neither imports the other
(`slave.open_slave` picks one by the FMU's fmiVersion).

The interface every study drives (the closed loop, the replay, the campaigns' parameter check):

- variables by name: `set(**values)` (an Enumeration by an item's name or value,
  `enumeration_code`), `get(name)`, `get_reals(names)`, `set_array(name, values)`,
  `set_matrix(name, values)`, `vr(name)`, `has(name)`;
- the lifecycle in the order a master calls it: `setup_experiment(start, stop)`,
  `enter_initialization_mode()`, `exit_initialization_mode()`, `do_step(t, dt)`, `terminate()`,
  `free()` (also as a context manager);
- `initialize(start, stop, **parameters)`: the first three with parameters set in between;
- the instance's log: `log` (status, category, text) and `messages()`.

Error and fatal messages of every instance also go to `ERRORS`, newest last: fmpy's exception
only names the function and the status, so a command line prints `last_error()` beside it.
"""

from __future__ import annotations

import collections
import shutil
from pathlib import Path

from fmpy import extract, read_model_description

#: The lowest status whose message `ERRORS` keeps: fmi2Error and fmi3Error are both 3.
ERROR_STATUS = 3

#: The last error and fatal messages of every instance, newest last.
ERRORS: collections.deque[str] = collections.deque(maxlen=20)


def last_error() -> str | None:
    """The newest error message an FMU logged, or None."""
    return ERRORS[-1] if ERRORS else None


def record_message(instance_name: str, status: int, category: str, text: str, log: list | None) -> None:
    """Appends one message to an instance's log and, from `ERROR_STATUS` up, to `ERRORS`."""
    if status >= ERROR_STATUS:
        ERRORS.append(f"[{instance_name}] {text}")
    if log is not None:
        log.append((status, category, text))


def enumeration_code(variable, value) -> int:
    """The value of an Enumeration variable's item named `value` (its declared type's items, from
    the modelDescription.xml), or `value` itself when it is already one of the values; a
    ValueError naming the items otherwise. Both slaves set an Enumeration through it."""
    items = {item.name: int(item.value) for item in variable.declaredType.items}
    if isinstance(value, str) and value in items:
        return items[value]
    if not isinstance(value, (str, bool)) and int(value) in items.values():
        return int(value)
    raise ValueError(f"{variable.name} = {value!r} is not an item of its type "
                     f"{variable.declaredType.name}: {', '.join(f'{v} {n}' for n, v in items.items())}")


class SlaveBase:
    """One instance of an FMU, with its variables addressed by name; the subclasses add the
    FMI version's calls. `self.slave` is fmpy's FMU2Slave or FMU3Slave: the studies never
    touch it (the tests of the FMI layers do)."""

    def __init__(self, fmu_path: str | Path, instance_name: str):
        self.path = Path(fmu_path)
        self.instance_name = instance_name
        self.model_description = read_model_description(str(self.path))
        self.unzip_dir = extract(str(self.path))
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.log: list[tuple[int, str, str]] = []
        self._freed = False

    def has(self, name: str) -> bool:
        return name in self.variables

    def vr(self, name: str) -> int:
        return self.variables[name].valueReference

    def initialize(self, start_s: float, stop_s: float | None, **parameters) -> None:
        """setup_experiment, the parameters, enter and exit initialization mode."""
        self.setup_experiment(start_s, stop_s)
        self.set(**parameters)
        self.enter_initialization_mode()
        self.exit_initialization_mode()

    def exit_initialization_mode(self) -> None:
        self.slave.exitInitializationMode()

    def do_step(self, t_s: float, step_s: float) -> None:
        self.slave.doStep(currentCommunicationPoint=t_s, communicationStepSize=step_s)

    def terminate(self) -> None:
        self.slave.terminate()

    def messages(self) -> str:
        return "\n".join(text for _, _, text in self.log)

    def _release(self) -> None:
        """What a subclass frees beside the instance (e.g. its log route)."""

    def free(self) -> None:
        if not self._freed:
            self._freed = True
            try:
                self.slave.freeInstance()
            finally:
                self._release()
                shutil.rmtree(self.unzip_dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()
