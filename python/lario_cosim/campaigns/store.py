"""The folder of a campaign (the Monte Carlo campaign, the benchmark): what is finished is on
disk, one file per task, so a campaign killed at any point resumes where it stopped.

Layout of DIR:
    campaign.json          the campaign's settings; a rerun must match its identity keys
    tasks/<case>__<run>.csv          a finished task: a one-line JSON header, then its time series
    tasks/<case>__<run>.error.json   a failed task: the error and its traceback
    runs.jsonl             one line per invocation: tasks run, failed, skipped, wall time, FMUs

Every file is written to a temporary name and renamed (`write_atomic`), so a file that exists
is complete; a rerun skips the tasks whose .csv exists and retries the failed ones.
"""

from __future__ import annotations

import csv
import datetime as dt
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: The first line of a task file (the name is the Monte Carlo campaign's, which came first).
TASK_HEADER = "# lario-montecarlo-task "
SETTINGS = "campaign.json"
INVOCATIONS = "runs.jsonl"


class CampaignError(ValueError):
    """Bad campaign input or a campaign folder that does not match the command."""


@dataclass(frozen=True)
class Task:
    """One closed loop of a campaign: a case (`realization`, the Monte Carlo campaign's name for
    it) and a run name (`strategy`, `strategy@model`)."""

    realization: str
    strategy: str

    @property
    def name(self) -> str:
        return f"{self.realization}__{self.strategy}"


def task_file(out: Path, task: Task) -> Path:
    return out / "tasks" / f"{task.name}.csv"


def error_file(out: Path, task: Task) -> Path:
    return out / "tasks" / f"{task.name}.error.json"


def write_atomic(path: Path, text: str) -> None:
    """Writes via a temporary file and a rename: a file that exists is complete."""
    partial = path.with_name(path.name + ".part")
    partial.write_text(text)
    os.replace(partial, path)


def record_result(out: Path, task: Task, result: dict) -> None:
    """Writes a finished task's CSV (and drops an older error file), or its error file. A
    result's `info` (a dict) joins the task's header."""
    info = {"realization": task.realization, "strategy": task.strategy, "wall_time_s": result["wall_time_s"],
            "worker": result["worker"], "finished_utc": now_utc(), **result.get("info", {})}
    if not result["ok"]:
        write_atomic(error_file(out, task), json.dumps({**info, "error": result["error"],
                                                          "traceback": result["traceback"]}, indent=1) + "\n")
        return
    columns = result["columns"]
    names = list(columns)
    lines = [TASK_HEADER + json.dumps(info), ",".join(names)]
    for i in range(len(columns[names[0]])):
        lines.append(",".join(repr(float(columns[n][i])) for n in names))
    write_atomic(task_file(out, task), "\n".join(lines) + "\n")
    error_file(out, task).unlink(missing_ok=True)


def read_task(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """A task file's header (realization, strategy, wall time, worker) and its columns."""
    with open(path, newline="") as handle:
        info = json.loads(handle.readline().removeprefix(TASK_HEADER))
        rows = list(csv.reader(handle))
    names, values = rows[0], np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
    return info, {name: values[:, i] for i, name in enumerate(names)}


def fmu_hashes(out: Path) -> list[tuple[str, str]]:
    """The (controller, reservoir) sha256 pairs of the earlier invocations, in order."""
    runs = invocations(out)
    pairs = [(r["fmu_sha256"]["controller"], r["fmu_sha256"]["reservoir"]) for r in runs if "fmu_sha256" in r]
    return list(dict.fromkeys(pairs))


def now_utc() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


def open_campaign(out: Path, identity: dict, keys: tuple[str, ...], aliases: dict[str, str] | None = None) -> dict | None:
    """Creates DIR and DIR/tasks; returns the saved settings when DIR holds a campaign, None for
    a new one. CampaignError naming the keys when the saved identity differs from `identity`
    on `keys` (`aliases` maps a key to its older name in earlier campaign.json files)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "tasks").mkdir(exist_ok=True)
    path = out / SETTINGS
    if not path.is_file():
        return None
    saved = json.loads(path.read_text())
    for key, older in (aliases or {}).items():
        if key not in saved and older in saved:
            saved[key] = saved[older]
    differing = [k for k in keys if k in identity and saved.get(k) != identity[k]]
    if differing:
        raise CampaignError(f"{out} holds a campaign with other settings ({', '.join(differing)}: "
                            f"{ {k: saved.get(k) for k in differing} }); use another --out or the same settings")
    return saved


def save_settings(out: Path, settings: dict) -> None:
    write_atomic(out / SETTINGS, json.dumps(settings, indent=1) + "\n")


def load_settings(out: Path) -> dict:
    return json.loads((out / SETTINGS).read_text())


def append_invocation(out: Path, record: dict) -> None:
    """One line of runs.jsonl for this invocation (appended, so earlier ones are kept)."""
    with open(out / INVOCATIONS, "a") as log:
        log.write(json.dumps({**record, "finished_utc": now_utc()}) + "\n")


def invocations(out: Path) -> list[dict]:
    path = out / INVOCATIONS
    return [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []


def task_status(out: Path, task: Task) -> str:
    """ok (its .csv exists), failed (its .error.json) or missing."""
    if task_file(out, task).is_file():
        return "ok"
    return "failed" if error_file(out, task).is_file() else "missing"


def task_error(out: Path, task: Task) -> str:
    return json.loads(error_file(out, task).read_text())["error"]
