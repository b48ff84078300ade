"""Command-line values checked against what the FMUs declare, before anything is instantiated.

The FMUs refuse an out-of-range parameter themselves at fmi2ExitInitializationMode; checking
here first gives the message before a campaign starts N tasks that would all fail, and catches
what never reaches the FMU intact (an integer that does not fit fmi2Integer would be wrapped
by ctypes: 4294967676 became 380).
"""

from __future__ import annotations

import datetime as dt
import math
from pathlib import Path

from . import defaults, paths

#: fmi2Integer is a C int.
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


def declared_range(fmu: str | Path, name: str) -> tuple[float | None, float | None]:
    """The (min, max) that `fmu` declares for variable `name`, None where it declares none."""
    for variable in defaults.model_description(fmu).modelVariables:
        if variable.name == name:
            low = None if variable.min is None else float(variable.min)
            high = None if variable.max is None else float(variable.max)
            return low, high
    raise KeyError(f"{fmu} has no variable {name!r}")


def check_parameter(fmu: str | Path, name: str, value, option: str | None = None) -> None:
    """ValueError naming the option (or the parameter), the value and the declared range when
    `value` is not a finite number within what `fmu` declares for `name`."""
    label = option or f"parameter {name}"
    variable = next((v for v in defaults.model_description(fmu).modelVariables if v.name == name), None)
    if variable is None:
        raise KeyError(f"{fmu} has no variable {name!r}")
    if variable.type in ("String", "Boolean"):
        return
    if variable.type == "Enumeration":
        items = {item.name: int(item.value) for item in variable.declaredType.items}
        if value in items or (not isinstance(value, (str, bool)) and value in items.values()):
            return
        raise ValueError(f"{label} = {value!r} is not one of {', '.join(items)} (the items of {name}'s type "
                         f"{variable.declaredType.name} in {Path(fmu).name})")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{label} = {value!r} is not a number")
    if variable.type == "Integer":
        if not float(value).is_integer():
            raise ValueError(f"{label} = {value!r} is not an integer")
        if not INT32_MIN <= int(value) <= INT32_MAX:
            raise ValueError(f"{label} = {value} does not fit a 32-bit fmi2Integer")
    elif not math.isfinite(value):
        raise ValueError(f"{label} = {value} is not a finite number")
    low, high = declared_range(fmu, name)
    if (low is not None and value < low) or (high is not None and value > high):
        bounds = f"[{'-inf' if low is None else f'{low:g}'}, {'inf' if high is None else f'{high:g}'}]"
        raise ValueError(f"{label} = {value} is outside the range {bounds} that {Path(fmu).name} declares for {name}")


def check_parameters(fmu: str | Path, values: dict, options: dict | None = None) -> None:
    """`check_parameter` for each of `values`; `options` maps a parameter to its option name."""
    for name, value in values.items():
        check_parameter(fmu, name, value, (options or {}).get(name))


def check_hours(hours: int | None) -> None:
    """ValueError unless `hours` is None (the FMU's DefaultExperiment) or at least 1."""
    if hours is not None and hours < 1:
        raise ValueError(f"--hours = {hours}: at least 1 step is needed")


def add_fmu_options(parser) -> None:
    """--controller, --reservoir and --fmi, the same on every command that runs the FMUs."""
    parser.add_argument("--controller", default=str(paths.CONTROLLER_FMU))
    parser.add_argument("--reservoir", default=str(paths.RESERVOIR_FMU))
    parser.add_argument("--fmi", choices=["2", "3"], default="2",
                        help="the FMI version of the FMUs: 2 (dist/ScenarioMPC.fmu, Reservoir.fmu) or 3 "
                             "(dist/ScenarioMPC3.fmu, Reservoir3.fmu: the same models through the FMI 3.0 layer); "
                             "default 2")


def fmi_paths(args) -> None:
    """With `--fmi 3`, the default FMU paths become the FMI 3.0 FMUs' (dist/*3.fmu);
    --controller/--reservoir naming others are kept."""
    if args.fmi == "3":
        if args.controller == str(paths.CONTROLLER_FMU):
            args.controller = str(paths.CONTROLLER_FMU3)
        if args.reservoir == str(paths.RESERVOIR_FMU):
            args.reservoir = str(paths.RESERVOIR_FMU3)


def fmi_variant(args) -> str | None:
    """`--fmi 3` runs the FMI 3.0 FMUs (`fmi_paths`); the FMUs must be of the version asked
    for. Returns a message when they are not."""
    fmi_paths(args)
    for fmu in (args.controller, args.reservoir):
        if Path(fmu).is_file() and not defaults.model_description(fmu).fmiVersion.startswith(args.fmi):
            return f"--fmi {args.fmi}: {fmu} is an FMI {defaults.model_description(fmu).fmiVersion} FMU"
    return None


def missing_fmu(*fmus: str) -> str | None:
    """A message naming the first of `fmus` that is not a file, or None."""
    for fmu in map(Path, fmus):
        if not fmu.is_file():
            return f"{fmu} does not exist; run `make fmus` first"
    return None


def window(start: str | None, days: int | None, hours: int | None) -> tuple[dt.date | None, int | None]:
    """(`--start` as a date, the hours of `--days` or `--hours`); ValueError naming the option
    for a date that is not YYYY-MM-DD, both lengths given, or fewer than one day."""
    if days is not None and hours is not None:
        raise ValueError("give --days or --hours, not both")
    if days is not None:
        if days < 1:
            raise ValueError(f"--days = {days}: at least 1 day is needed")
        hours = days * 24
    if start is None:
        return None, hours
    try:
        return dt.date.fromisoformat(start), hours
    except ValueError:
        raise ValueError(f"--start = {start!r} is not a date YYYY-MM-DD") from None
