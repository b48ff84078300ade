"""The Python master and the Reservoir as a careless user drives them: arguments checked against
the FMUs' declared bounds before anything is instantiated, the FMU's own message instead of a
traceback, runs written into a fresh folder, SIGINT and SIGTERM at any moment ending the command
with one line and nothing left behind, bad names, counts and FMU files refused in one line, and
the record's years below h0 replayed."""

from __future__ import annotations

import datetime as dt
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lario_cosim import cli, lake_data
from lario_cosim.fmu import Slave

PYTHON_DIR = Path(__file__).resolve().parents[1] / "python"


def run_cli(capsys, *argv) -> tuple[int, str]:
    code = cli.main(list(argv))
    captured = capsys.readouterr()
    return code, captured.err


@pytest.mark.parametrize("argv, needle", [
    (["--scenario-count", "4294967676"], "--scenario-count = 4294967676 does not fit a 32-bit fmi2Integer"),
    (["--scenario-count", "100001"], "--scenario-count = 100001 is outside the range [0, 100000]"),
    (["--scenario-count", "-1"], "--scenario-count = -1 is outside the range"),
    (["--seed", "-3"], "--seed = -3 is outside the range"),
    (["--retrain-interval", "0"], "--retrain-interval = 0 is outside the range"),
    (["--hours", "0"], "--hours = 0"),
])
def test_simulate_refuses_out_of_range_options_before_instantiating(controller_fmu, reservoir_fmu, tmp_path, capsys,
                                                                    argv, needle):
    code, err = run_cli(capsys, "simulate", "--strategies", "scenario", "--out", str(tmp_path / "run"),
                        "--controller", str(controller_fmu), "--reservoir", str(reservoir_fmu), "--quiet", *argv)
    assert code == 2
    assert needle in err
    assert "Traceback" not in err
    assert not (tmp_path / "run").exists()


def test_an_unknown_solver_is_refused_in_one_line_naming_the_items_before_any_run(controller_fmu, reservoir_fmu,
                                                                                 tmp_path, capsys):
    # solver is an FMI Enumeration: its items are read from the FMU's modelDescription, so an
    # unknown name is a usage error (exit 2) before the FMUs are instantiated.
    code, err = run_cli(capsys, "simulate", "--strategies", "scenario", "--hours", "2", "--solver", "no-such-solver",
                        "--out", str(tmp_path / "run"), "--controller", str(controller_fmu),
                        "--reservoir", str(reservoir_fmu), "--quiet")
    assert code == 2
    assert ("parameter solver = 'no-such-solver' is not one of structured+clarabel, structured, clarabel "
            "(the items of solver's type Solver in ScenarioMPC.fmu)") in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "run").exists()
    assert not list(tmp_path.glob(".run.partial-*")), "the failed run's folder was left behind"


def test_out_naming_a_file_is_refused(controller_fmu, reservoir_fmu, tmp_path, capsys):
    target = tmp_path / "file.txt"
    target.write_text("keep me\n")
    code, err = run_cli(capsys, "simulate", "--strategies", "scenario", "--hours", "2", "--out", str(target),
                        "--controller", str(controller_fmu), "--reservoir", str(reservoir_fmu), "--quiet")
    assert code == 2
    assert "is not a folder" in err
    assert target.read_text() == "keep me\n"


def test_a_run_replaces_an_earlier_run_whole(controller_fmu, reservoir_fmu, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "stale.txt").write_text("from an earlier run\n")
    code, err = run_cli(capsys, "simulate", "--strategies", "deterministic-climatology", "--hours", "3",
                        "--out", str(out), "--controller", str(controller_fmu), "--reservoir", str(reservoir_fmu),
                        "--quiet")
    assert code == 0, err
    assert (out / "deterministic-climatology" / "timeseries.csv").is_file()
    assert not (out / "stale.txt").exists()
    assert not (out / cli.INCOMPLETE_MARKER).exists()
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def _interruptible() -> None:
    """In the child: SIGINT back to its default, as in a terminal. A test run started in the
    background of a shell without job control (`cmd &`, nohup) inherits SIGINT ignored, and a
    Python started with SIGINT ignored never turns Ctrl-C into KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _simulate_process(controller_fmu, reservoir_fmu, out: Path, scratch_tmp: Path,
                      console_script: bool = False) -> subprocess.Popen:
    """`lario-cosim simulate` of the scenario strategy over the paper's 2160 h, in a child whose
    temporary files (fmpy's extracted FMUs) go to `scratch_tmp`."""
    scratch_tmp.mkdir(exist_ok=True)
    env = {**os.environ, "PYTHONPATH": str(PYTHON_DIR), "TMPDIR": str(scratch_tmp)}
    program = [str(Path(sys.executable).parent / "lario-cosim")] if console_script else \
        [sys.executable, "-m", "lario_cosim.cli"]
    return subprocess.Popen(
        [*program, "simulate", "--strategies", "scenario", "--hours", "2160", "--out", str(out),
         "--controller", str(controller_fmu), "--reservoir", str(reservoir_fmu), "--quiet"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_interruptible)


def _catches(pid: int, signum: int) -> bool:
    """Whether process `pid` has a handler for `signum` (its SigCgt mask in /proc)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next(int(line.split()[1], 16) for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(mask >> (signum - 1) & 1)


def _assert_interrupted_cleanly(process: subprocess.Popen, signum: int, err: str, tmp_path: Path,
                                scratch_tmp: Path) -> None:
    """The command ended with 130 (SIGINT) or 143 (SIGTERM) and one line naming the signal, no
    traceback, no unfinished run folder and no extracted FMU left."""
    name = signal.Signals(signum).name
    assert process.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[signum], err
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"lario-cosim: interrupted by {name}"), err
    assert not list(tmp_path.glob(".run.partial-*")), "the unfinished run's folder was left behind"
    assert not list(scratch_tmp.iterdir()), f"left in TMPDIR: {list(scratch_tmp.iterdir())}"


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_remove_the_unfinished_run_and_keep_the_earlier_one(controller_fmu, reservoir_fmu,
                                                                                tmp_path, signum):
    out = tmp_path / "run"
    out.mkdir()
    (out / "earlier.txt").write_text("an earlier, complete run\n")
    scratch_tmp = tmp_path / "tmp"
    process = _simulate_process(controller_fmu, reservoir_fmu, out, scratch_tmp)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".run.partial-*")) and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(2.0)
    assert process.poll() is None, "the run ended before it was signalled"
    process.send_signal(signum)
    _, err = process.communicate(timeout=120)
    _assert_interrupted_cleanly(process, signum, err, tmp_path, scratch_tmp)
    assert "the unfinished run was removed" in err and f"{out} is unchanged" in err
    assert (out / "earlier.txt").read_text() == "an earlier, complete run\n"
    assert sorted(p.name for p in out.iterdir()) == ["earlier.txt"]


@pytest.mark.parametrize("console_script", [False, True], ids=["python -m", "console script"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("delay_s", [0.0, 0.05, 0.2, 0.5, 1.0])
def test_a_signal_in_the_first_second_ends_with_one_line_and_leaves_nothing(controller_fmu, reservoir_fmu, tmp_path,
                                                                             signum, delay_s, console_script):
    """From the moment lario-cosim's own code runs (its SIGTERM handler is installed: the
    imports, the argument checks, the FMUs' extraction, the first steps)."""
    if console_script and not (Path(sys.executable).parent / "lario-cosim").is_file():
        pytest.skip("no lario-cosim console script beside this Python (make venv installs it)")
    scratch_tmp = tmp_path / "tmp"
    process = _simulate_process(controller_fmu, reservoir_fmu, tmp_path / "run", scratch_tmp, console_script)
    deadline = time.monotonic() + 60
    while not _catches(process.pid, signal.SIGTERM):
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()
        time.sleep(0.002)
    time.sleep(delay_s)
    process.send_signal(signum)
    _, err = process.communicate(timeout=120)
    _assert_interrupted_cleanly(process, signum, err, tmp_path, scratch_tmp)
    assert not (tmp_path / "run").exists()


def _simulate_args(controller_fmu, reservoir_fmu, tmp_path, *argv) -> list[str]:
    return ["simulate", "--hours", "2", "--out", str(tmp_path / "run"), "--controller", str(controller_fmu),
            "--reservoir", str(reservoir_fmu), "--quiet", *argv]


def _refused(capsys, tmp_path, argv, needle) -> None:
    code, err = run_cli(capsys, *argv)
    assert code == 2, err
    assert needle in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "run").exists() and not list(tmp_path.glob(".run.partial-*"))


@pytest.mark.parametrize("argv, needle", [
    (["--strategies", ""], "--strategies '' names no strategy"),
    (["--strategies", ",,,"], "--strategies ',,,' names no strategy"),
    (["--strategies", "scenario,best"], "--strategies 'scenario,best': unknown strategies ['best']"),
    (["--strategies", "scenario", "--scenario-models", "arima"], "--scenario-models 'arima': unknown scenario models ['arima']"),
    (["--strategies", "scenario", "--scenario-models", ","], "--scenario-models ',' names no model"),
    (["--strategies", "scenario", "--seeds", "0"], "--seeds must be >= 1 (got 0)"),
    (["--strategies", "scenario", "--seeds", "1001"], "--seeds must be <= 1000 (got 1001)"),
    (["--strategies", "scenario", "--seed", "2147483647", "--seeds", "3"],
     "--seed 2147483647 --seeds 3 runs the seeds 2147483647 to 2147483649, past the largest seed 2147483647"),
])
def test_simulate_refuses_bad_names_and_counts_in_one_line(controller_fmu, reservoir_fmu, tmp_path, capsys, argv,
                                                           needle):
    _refused(capsys, tmp_path, _simulate_args(controller_fmu, reservoir_fmu, tmp_path, *argv), needle)


def test_the_last_seed_of_the_declared_range_is_accepted(controller_fmu):
    args = cli.build_parser().parse_args(["simulate", "--controller", str(controller_fmu), "--seed", "2147483645",
                                          "--seeds", "3"])
    cli.check_seeds(args)


def _damaged_fmus(tmp_path: Path, controller_fmu: Path) -> dict[str, Path]:
    """A file that is no zip, a truncated FMU, one whose member fails its checksum, a zip with
    no modelDescription.xml."""
    import zipfile

    data = controller_fmu.read_bytes()
    fmus = {"not a zip": tmp_path / "text.fmu", "truncated": tmp_path / "truncated.fmu",
            "corrupted": tmp_path / "corrupted.fmu", "no description": tmp_path / "empty.fmu"}
    fmus["not a zip"].write_text("this is not an FMU\n")
    fmus["truncated"].write_bytes(data[: len(data) // 2])
    # The checksum of modelDescription.xml in the central directory, changed: every member
    # still inflates, one fails its CRC-32.
    corrupted = bytearray(data)
    at = data.find(b"PK\x01\x02")
    while data[at + 46: at + 46 + int.from_bytes(data[at + 28: at + 30], "little")] != b"modelDescription.xml":
        at = data.find(b"PK\x01\x02", at + 4)
        assert at > 0
    corrupted[at + 16] ^= 0xFF
    fmus["corrupted"].write_bytes(bytes(corrupted))
    with zipfile.ZipFile(fmus["no description"], "w") as archive:
        archive.writestr("resources/readme.txt", "no model here")
    return fmus


@pytest.mark.parametrize("case, needle", [
    ("not a zip", "is not an FMU: not a readable zip archive"),
    ("truncated", "is not an FMU: not a readable zip archive"),
    ("corrupted", "is damaged: its member modelDescription.xml fails its checksum"),
    ("no description", "is not an FMU"),
])
def test_a_file_that_is_no_fmu_is_refused_in_one_line(controller_fmu, reservoir_fmu, tmp_path, capsys, case, needle):
    fmu = _damaged_fmus(tmp_path, controller_fmu)[case]
    for option, argv in [("--controller", ["--controller", str(fmu), "--reservoir", str(reservoir_fmu)]),
                         ("--reservoir", ["--controller", str(controller_fmu), "--reservoir", str(fmu)])]:
        _refused(capsys, tmp_path, ["simulate", "--strategies", "scenario", "--hours", "2", "--out",
                                    str(tmp_path / "run"), "--quiet", *argv], f"{option} {fmu} {needle}")
    _refused(capsys, tmp_path, ["replay", "--fmu", str(fmu), "--out", str(tmp_path / "run")], f"--fmu {fmu} {needle}")


def test_the_wrong_model_for_an_option_is_refused_in_one_line(controller_fmu, reservoir_fmu, tmp_path, capsys):
    _refused(capsys, tmp_path, _simulate_args(reservoir_fmu, reservoir_fmu, tmp_path, "--strategies", "scenario"),
             f"--controller {reservoir_fmu} is the Reservoir model; --controller takes the ScenarioMPC FMU")
    _refused(capsys, tmp_path, _simulate_args(controller_fmu, controller_fmu, tmp_path, "--strategies", "scenario"),
             f"--reservoir {controller_fmu} is the ScenarioMPC model; --reservoir takes the Reservoir FMU")
    _refused(capsys, tmp_path, ["montecarlo", "--realizations", "2", "--hours", "2", "--workers", "0",
                                "--controller", str(reservoir_fmu), "--reservoir", str(reservoir_fmu),
                                "--out", str(tmp_path / "run"), "--quiet"], "is the Reservoir model")


@pytest.mark.parametrize("argv, needle", [
    (["--realizations", "0"], "--realizations = 0 is outside the range [1, 10000]"),
    (["--realizations", "1000000000"], "--realizations = 1000000000 is outside the range [1, 10000]"),
    (["--workers", "100000"], "--workers = 100000 is outside the range [0, 1024]"),
    (["--strategies", ""], "--strategies '' names no strategy"),
])
def test_montecarlo_refuses_bad_counts_and_names_in_one_line(controller_fmu, reservoir_fmu, tmp_path, capsys, argv,
                                                             needle):
    _refused(capsys, tmp_path, ["montecarlo", "--hours", "2", "--controller", str(controller_fmu),
                                "--reservoir", str(reservoir_fmu), "--out", str(tmp_path / "run"), "--quiet",
                                *(["--workers", "0"] if "--workers" not in argv else []), *argv], needle)


def test_montecarlo_level_start_nan_is_refused_before_any_task(controller_fmu, reservoir_fmu, tmp_path, capsys):
    code, err = run_cli(capsys, "montecarlo", "--realizations", "2", "--hours", "2", "--workers", "0",
                        "--level-start", "nan", "--out", str(tmp_path / "mc"), "--controller", str(controller_fmu),
                        "--reservoir", str(reservoir_fmu), "--quiet")
    assert code == 2
    assert "--level-start = nan is not a finite number" in err
    assert not (tmp_path / "mc").exists()


def test_montecarlo_level_start_outside_the_declared_range_is_refused(controller_fmu, reservoir_fmu, tmp_path, capsys):
    code, err = run_cli(capsys, "montecarlo", "--realizations", "2", "--hours", "2", "--workers", "0",
                        "--level-start", "100", "--out", str(tmp_path / "mc"), "--controller", str(controller_fmu),
                        "--reservoir", str(reservoir_fmu), "--quiet")
    assert code == 2
    assert "outside the range [-10, 10]" in err


def test_replay_of_1983_to_1987_below_h0_works(reservoir_fmu, lake_data_dir):
    """The record's driest years, with 106 days below h0 = -0.5 m (down to -0.705 m on
    1984-02-13), replayed day by day with the observed inflow and release (ideal actuator) from
    the observed level of 1983-01-01: initialization and every step succeed and the simulated
    level follows the record below h0."""
    first, last = dt.date(1983, 1, 1), dt.date(1987, 12, 31)
    inflow = lake_data.daily("inflow", first, last, lake_data_dir)
    release = lake_data.daily("demand", first, last, lake_data_dir)
    observed = lake_data.daily("level", first, last, lake_data_dir)
    assert np.nanmin(observed) < -0.7
    day_s = 86_400.0
    with Slave(reservoir_fmu, "replay-1983") as lake:
        lake.slave.setupExperiment(startTime=0.0, stopTime=len(inflow) * day_s)
        lake.set(level_start=float(observed[0]), ideal_actuator=True, inflow_from_table=False)
        lake.slave.enterInitializationMode()
        lake.slave.exitInitializationMode()
        simulated = [lake.get("level")]
        restart_errors = []
        for day in range(len(inflow) - 1):
            lake.set(inflow=float(np.nan_to_num(inflow[day])), release_decision=float(np.nan_to_num(release[day])))
            lake.slave.doStep(currentCommunicationPoint=day * day_s, communicationStepSize=day_s)
            simulated.append(lake.get("level"))
            restart_errors.append(simulated[-1] - simulated[-2] - (observed[day + 1] - observed[day]))
        lake.slave.terminate()
    simulated = np.array(simulated)
    assert simulated.min() < -0.5, "the replay never went below h0"
    below = observed < -0.5
    # Each day's change matches the record's (the files close the mass balance), below h0 too.
    daily = np.abs(np.array(restart_errors))
    assert np.nanmedian(daily[below[1:]]) < 0.01


@pytest.mark.parametrize("year", [1984, 1987])
def test_a_replay_of_a_year_starting_below_h0_initializes_and_runs(reservoir_fmu, lake_data_dir, year):
    """Both years start below h0 = -0.5 m in the record (1984-01-01 at -0.57 m, 1987-01-01 at
    -0.505 m: the replay that failed at initialization). From the observed first level, with
    the observed inflow and release and the real release curves, initialization and every daily
    step of the year succeed, the level stays at or above the floor, and nothing is released
    below h0."""
    first, last = dt.date(year, 1, 1), dt.date(year, 12, 31)
    inflow = np.nan_to_num(lake_data.daily("inflow", first, last, lake_data_dir))
    release = np.nan_to_num(lake_data.daily("demand", first, last, lake_data_dir))
    observed = lake_data.daily("level", first, last, lake_data_dir)
    assert observed[0] < -0.5
    day_s = 86_400.0
    with Slave(reservoir_fmu, f"replay-{year}") as lake:
        lake.slave.setupExperiment(startTime=0.0, stopTime=len(inflow) * day_s)
        lake.set(level_start=float(observed[0]), inflow_from_table=False)
        lake.slave.enterInitializationMode()
        lake.slave.exitInitializationMode()
        floor = lake.get("level_floor")
        levels, released = [lake.get("level")], []
        for day in range(len(inflow) - 1):
            lake.set(inflow=float(inflow[day]), release_decision=float(release[day]))
            lake.slave.doStep(currentCommunicationPoint=day * day_s, communicationStepSize=day_s)
            levels.append(lake.get("level"))
            released.append(lake.get("release"))
        lake.slave.terminate()
    levels, released = np.array(levels), np.array(released)
    assert levels[0] == pytest.approx(observed[0])
    assert np.all(np.isfinite(levels)) and levels.min() >= floor - 1e-9
    # A day that starts and ends at or below h0 releases nothing on the real curves.
    dry_days = (levels[:-1] <= -0.5) & (levels[1:] <= -0.5)
    assert np.all(released[dry_days] == 0.0)


def test_a_swallowed_interrupt_still_ends_the_command():
    """A library's `except:` (or a C extension's initialisation) can swallow the exception that
    SIGTERM raises; the signal stays recorded, and the next step, folder or end of the command
    raises again."""
    from lario_cosim import interrupts

    with interrupts.raising():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler runs here
            raise AssertionError("SIGTERM did not raise")
        except BaseException as error:  # noqa: B036 - the swallowing library
            assert isinstance(error, interrupts.Interrupted)
        assert interrupts.received() == signal.SIGTERM
        with pytest.raises(interrupts.Interrupted) as raised:
            with interrupts.deferred():
                raise AssertionError("a deferred block began after the signal")
        assert interrupts.exit_code(raised.value) == 143
        with pytest.raises(interrupts.Interrupted):
            interrupts.checkpoint()
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    # The block's signal ended its command; nothing after it raises for it (the session's
    # next tests ran into it through `deferred` before this rule).
    assert interrupts.received() is None
    interrupts.checkpoint()
    with interrupts.deferred():
        pass
