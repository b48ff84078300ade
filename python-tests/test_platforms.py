"""The shipped binaries where they can run on this machine (the environment comes from
`make platform-env`, which `make test` runs: LARIO_PLATFORM_DIR names it):

- binaries/linux64 needs nothing above GLIBC_2.17 and loads in a Debian 11 userland
  (glibc 2.31, Python 3.9): fmpy there simulates both FMUs, and a small C driver
  (tests/platform/fmu_driver.c, built by zig for glibc 2.17) gives the host's numbers;
- binaries/win64 is a DLL exporting the 34 FMI functions and importing only system DLLs; under
  Wine the same C driver, built by mingw-w64, gives the Reservoir's levels bit for bit and the
  controller's decisions within 1e-7 m3/s of Linux (a different math library), reading the
  resources through a Windows drive-letter URI.

The FMI 3.0 FMUs hold the same library (binaries/x86_64-linux, binaries/x86_64-windows); the
FMI 3.0 twin of the driver (tests/platform/fmu3_driver.c) drives their fmi3* entry points on the
host, in Debian 11 and under Wine, and must print what the FMI 2.0 driver prints on the host.

Wine 8.0 lacks bcryptprimitives.dll (ProcessPrng), which Rust's standard library on Windows 10
and later imports; the test puts a stand-in built from tests/platform/process_prng.c beside
the driver (test-only, never shipped).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import uuid
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from lario_cosim import paths

DRIVER = paths.REPO_ROOT / "tests" / "platform" / "fmu_driver.c"
DRIVER3 = paths.REPO_ROOT / "tests" / "platform" / "fmu3_driver.c"
PRNG_SHIM = paths.REPO_ROOT / "tests" / "platform" / "process_prng.c"
FMI_FUNCTIONS = 34
HOURS = 6
MAX_GLIBC = (2, 17)
SYSTEM_DLLS = {"kernel32.dll", "msvcrt.dll", "ntdll.dll", "userenv.dll", "ws2_32.dll",
               "bcryptprimitives.dll", "advapi32.dll", "bcrypt.dll"}


@pytest.fixture(scope="module")
def platform_dir() -> Path:
    value = os.environ.get("LARIO_PLATFORM_DIR")
    if not value:
        if os.environ.get("CI"):
            pytest.fail("LARIO_PLATFORM_DIR is not set: CI runs these checks through make test")
        pytest.skip("the platform checks run under make test (make platform-env, LARIO_PLATFORM_DIR)")
    directory = Path(value)
    for part in ("bullseye", "wine"):
        assert (directory / part / ".lario-ready").is_file(), f"{directory / part} is not ready: run make platform-env"
    return directory


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory, controller_fmu, reservoir_fmu) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("fmus")
    out = {}
    for fmu in (reservoir_fmu, controller_fmu):
        target = root / fmu.stem
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(target)
        out[fmu.stem] = target
    return out


@pytest.fixture(scope="module")
def unpacked3(tmp_path_factory, controller_fmu3, reservoir_fmu3) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("fmus3")
    out = {}
    for fmu in (reservoir_fmu3, controller_fmu3):
        target = root / fmu.stem.removesuffix("3")
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(target)
        out[target.name] = target
    return out


#: The FMI 3.0 value references fmu3_driver.c takes, in its argument order.
DRIVER3_VARIABLES = (("Reservoir", ("release_decision", "inflow", "level", "storage", "release", "inflow_mean",
                                   "inflow_from_table")),
                     ("ScenarioMPC", ("level", "inflow", "release_decision", "scenario_count")))


def driver3_args(unpacked3, path) -> list:
    """fmu3_driver's arguments after LIBRARY: native resource paths (`path` maps a host path to
    the one the driver sees), the instantiation tokens, HOURS and the value references read from
    the FMUs' FMI 3.0 modelDescription.xml."""
    descriptions = {name: read_model_description(str(folder / "modelDescription.xml"))
                    for name, folder in unpacked3.items()}
    refs = []
    for model, names in DRIVER3_VARIABLES:
        by_name = {v.name: v.valueReference for v in descriptions[model].modelVariables}
        refs += [by_name[n] for n in names]
    return [path(unpacked3["Reservoir"] / "resources"), path(unpacked3["ScenarioMPC"] / "resources"),
            descriptions["Reservoir"].guid, descriptions["ScenarioMPC"].guid, HOURS, *refs]


def guid(fmu: Path) -> str:
    return read_model_description(str(fmu)).guid


def run(command: list, **kwargs) -> subprocess.CompletedProcess:
    result = subprocess.run([str(c) for c in command], capture_output=True, text=True, **kwargs)
    assert result.returncode == 0, f"{command} failed ({result.returncode}):\n{result.stdout}\n{result.stderr}"
    return result


def test_the_linux_binary_needs_nothing_above_glibc_2_17(unpacked):
    for model, directory in unpacked.items():
        so = directory / "binaries" / "linux64" / f"{model}.so"
        dynamic = run(["objdump", "-T", so]).stdout
        versions = {tuple(map(int, v.split("."))) for v in re.findall(r"GLIBC_(\d+\.\d+(?:\.\d+)?)", dynamic)}
        assert versions and max(versions) <= MAX_GLIBC, sorted(versions)
        exported = set(re.findall(r"\b(fmi2\w+)\b", run(["nm", "-D", "--defined-only", so]).stdout))
        assert len(exported) == FMI_FUNCTIONS, sorted(exported)


def windows_dll(directory: Path, model: str) -> Path:
    dll = directory / "binaries" / "win64" / f"{model}.dll"
    assert dll.is_file(), f"{model}.fmu has no {dll.name}: make fmus builds it (make fmus-linux does not)"
    return dll


def test_the_windows_dll_exports_the_fmi_functions_and_imports_only_system_dlls(unpacked):
    for model, directory in unpacked.items():
        dll = windows_dll(directory, model)
        headers = run(["x86_64-w64-mingw32-objdump", "-p", dll]).stdout
        imports = {name.lower() for name in re.findall(r"DLL Name: (\S+)", headers)}
        imports = {name for name in imports if not name.startswith("api-ms-win-")}
        assert imports <= SYSTEM_DLLS, imports - SYSTEM_DLLS
        table = headers[headers.find("[Ordinal/Name Pointer] Table"):]
        exported = set(re.findall(r"\]\s+(fmi2\w+)", table))
        assert len(exported) == FMI_FUNCTIONS, sorted(exported)


def zig_cc() -> list:
    return [sys.executable, "-m", "ziglang", "cc"]


@pytest.fixture(scope="module")
def linux_driver(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("driver") / "fmu_driver"
    run([*zig_cc(), "-target", "x86_64-linux-gnu.2.17", "-O2", "-o", out, DRIVER, "-ldl"])
    return out


def driver_args(unpacked, uri) -> list:
    return [uri(unpacked["Reservoir"] / "resources"), uri(unpacked["ScenarioMPC"] / "resources"),
            guid(paths.RESERVOIR_FMU), guid(paths.CONTROLLER_FMU), HOURS]


def parse(output: str) -> dict[str, list[list[str]]]:
    lines: dict[str, list[list[str]]] = {}
    for line in output.splitlines():
        kind, *values = line.split()
        lines.setdefault(kind, []).append(values)
    assert set(lines) == {"reservoir", "first_plan", "loop", "double_step"}, output
    assert len(lines["reservoir"]) == HOURS + 1 and len(lines["loop"]) == HOURS
    return lines


def assert_same_numbers(this: dict, linux: dict, what: str):
    # The Reservoir: bit for bit (17 significant digits print a double exactly).
    assert this["reservoir"] == linux["reservoir"], what
    # The controller: within 1e-7 m3/s (another math library may round last bits otherwise).
    for kind in ("first_plan", "loop", "double_step"):
        a = np.array(this[kind], dtype=float)
        b = np.array(linux[kind], dtype=float)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-7, err_msg=f"{what}: {kind}")


@pytest.fixture(scope="module")
def host_run(linux_driver, unpacked) -> dict:
    lib = unpacked["ScenarioMPC"] / "binaries" / "linux64" / "ScenarioMPC.so"
    lines = parse(run([linux_driver, lib, *driver_args(unpacked, lambda p: p.as_uri())]).stdout)
    first = float(lines["first_plan"][0][0])
    assert first > 5.0, "the first plan is a real release, not the start value"
    assert float(lines["loop"][0][1]) == first, "the first doStep re-plans from the same inputs"
    return lines


@pytest.fixture(scope="module")
def linux_driver3(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("driver3") / "fmu3_driver"
    run([*zig_cc(), "-target", "x86_64-linux-gnu.2.17", "-O2", "-o", out, DRIVER3, "-ldl"])
    return out


def test_the_fmi3_entry_points_give_the_fmi2_numbers_on_the_host(linux_driver3, unpacked3, host_run):
    """The same library through fmi3*: every printed double equal to the FMI 2.0 run's."""
    lib = unpacked3["ScenarioMPC"] / "binaries" / "x86_64-linux" / "ScenarioMPC.so"
    output = run([linux_driver3, lib, *driver3_args(unpacked3, lambda p: f"{p}{os.sep}")]).stdout
    assert parse(output) == host_run


@pytest.fixture(scope="module")
def chroot(platform_dir, unpacked, linux_driver):
    """A fresh folder inside the Debian 11 userland with the unpacked FMUs and the driver."""
    root = platform_dir / "bullseye"
    inside = Path("/opt/lario-test") / uuid.uuid4().hex
    target = root / inside.relative_to("/")
    target.mkdir(parents=True)
    for name, directory in unpacked.items():
        shutil.copytree(directory, target / name)
    shutil.copy(linux_driver, target / "fmu_driver")
    shutil.copy(paths.RESERVOIR_FMU, target / "Reservoir.fmu")
    shutil.copy(paths.CONTROLLER_FMU, target / "ScenarioMPC.fmu")
    yield root, inside
    shutil.rmtree(target, ignore_errors=True)


def in_chroot(root: Path, command: list) -> subprocess.CompletedProcess:
    return run(["chroot", root, "/usr/bin/env", "-i", "PATH=/usr/bin:/bin",
                "PYTHONPATH=/opt/lario-python", "HOME=/tmp", *command])


def test_debian_11_has_the_old_glibc(chroot):
    root, _ = chroot
    version = in_chroot(root, ["/usr/bin/ldd", "--version"]).stdout.splitlines()[0]
    assert version.endswith("2.31"), version


def test_the_c_driver_in_debian_11_gives_the_hosts_numbers(chroot, host_run):
    root, inside = chroot
    lib = inside / "ScenarioMPC" / "binaries" / "linux64" / "ScenarioMPC.so"
    args = [inside / "Reservoir" / "resources", inside / "ScenarioMPC" / "resources"]
    output = in_chroot(root, [inside / "fmu_driver", lib, *[p.as_uri() for p in args],
                              guid(paths.RESERVOIR_FMU), guid(paths.CONTROLLER_FMU), HOURS]).stdout
    assert_same_numbers(parse(output), host_run, "Debian 11")


def test_the_fmi3_driver_in_debian_11_gives_the_hosts_numbers(chroot, unpacked3, linux_driver3, host_run):
    root, inside = chroot
    target = root / inside.relative_to("/") / "fmi3"
    for name, directory in unpacked3.items():
        shutil.copytree(directory, target / name)
    shutil.copy(linux_driver3, target / "fmu3_driver")
    inner = {name: inside / "fmi3" / name for name in unpacked3}
    lib = inner["ScenarioMPC"] / "binaries" / "x86_64-linux" / "ScenarioMPC.so"
    # The tokens and value references come from the host copies; the paths are the chroot's.
    args = driver3_args(unpacked3, lambda p: f"{inner[p.parent.name] / p.name}/")
    output = in_chroot(root, [inside / "fmi3" / "fmu3_driver", lib, *args]).stdout
    assert_same_numbers(parse(output), host_run, "Debian 11, FMI 3.0")


FMPY_SCRIPT = """
import sys, numpy as np, fmpy
from fmpy import simulate_fmu
folder = sys.argv[1]
lake = simulate_fmu(folder + '/Reservoir.fmu', stop_time=3 * 86400.0, output_interval=3600.0,
                    start_values={'inflow_from_table': True, 'release_decision': 120.0},
                    output=['level', 'release'])
mpc = simulate_fmu(folder + '/ScenarioMPC.fmu', stop_time=6 * 3600.0, output_interval=7200.0,
                   start_values={'scenario_count': 20}, output=['release_decision'])
print('fmpy', fmpy.__version__)
for row in lake:
    print('lake', repr(float(row['level'])), repr(float(row['release'])))
for row in mpc:
    print('mpc', repr(float(row['release_decision'])))
"""


def test_fmpy_in_debian_11_simulates_both_fmus_like_the_host(chroot, tmp_path):
    root, inside = chroot
    script = root / inside.relative_to("/") / "run_fmpy.py"
    script.write_text(FMPY_SCRIPT)
    chrooted = in_chroot(root, ["/usr/bin/python3", inside / "run_fmpy.py", inside]).stdout
    (tmp_path / "run_fmpy.py").write_text(FMPY_SCRIPT)
    host_dir = tmp_path / "fmus"
    host_dir.mkdir()
    shutil.copy(paths.RESERVOIR_FMU, host_dir)
    shutil.copy(paths.CONTROLLER_FMU, host_dir)
    host = run([sys.executable, tmp_path / "run_fmpy.py", host_dir]).stdout
    assert "fmpy 0.3.21" in chrooted
    pick = lambda text, kind: [line.split()[1:] for line in text.splitlines() if line.startswith(kind + " ")]
    assert pick(chrooted, "lake") == pick(host, "lake") and len(pick(host, "lake")) == 73
    np.testing.assert_allclose(np.array(pick(chrooted, "mpc"), dtype=float),
                               np.array(pick(host, "mpc"), dtype=float), rtol=0, atol=1e-7)
    assert float(pick(host, "mpc")[0][0]) > 5.0, "the first plan, read at the start time"


@pytest.fixture(scope="module")
def windows_driver(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("win")
    run(["x86_64-w64-mingw32-gcc", "-O2", "-o", folder / "fmu_driver.exe", DRIVER])
    run(["x86_64-w64-mingw32-gcc", "-O2", "-shared", "-o", folder / "bcryptprimitives.dll",
         PRNG_SHIM, "-ladvapi32"])
    return folder / "fmu_driver.exe"


def windows_uri(path: Path) -> str:
    # Wine maps drive Z: to the Unix root, so this is the Windows form of the same folder.
    return "file:///Z:" + path.as_uri().removeprefix("file://")


def test_the_windows_dll_under_wine_gives_linuxs_numbers(platform_dir, windows_driver, unpacked, host_run):
    dll = windows_dll(unpacked["ScenarioMPC"], "ScenarioMPC")
    env = {**os.environ, "WINEPREFIX": str(platform_dir / "wine"), "WINEDEBUG": "-all"}
    result = run(["wine", windows_driver, "Z:" + str(dll).replace("/", "\\"),
                  *driver_args(unpacked, windows_uri)], env=env, timeout=600)
    output = result.stdout.replace("\r", "")
    assert_same_numbers(parse(output), host_run, "Wine")


def test_the_fmi3_entry_points_of_the_windows_dll_under_wine_give_linuxs_numbers(
        platform_dir, windows_driver, unpacked3, host_run):
    folder = windows_driver.parent
    run(["x86_64-w64-mingw32-gcc", "-O2", "-o", folder / "fmu3_driver.exe", DRIVER3])
    dll = unpacked3["ScenarioMPC"] / "binaries" / "x86_64-windows" / "ScenarioMPC.dll"
    env = {**os.environ, "WINEPREFIX": str(platform_dir / "wine"), "WINEDEBUG": "-all"}
    windows_path = lambda p: "Z:" + str(p).replace("/", "\\") + "\\"
    result = run(["wine", folder / "fmu3_driver.exe", "Z:" + str(dll).replace("/", "\\"),
                  *driver3_args(unpacked3, windows_path)], env=env, timeout=600)
    assert_same_numbers(parse(result.stdout.replace("\r", "")), host_run, "Wine, FMI 3.0")
