"""Running a campaign's tasks: serially in this process, on a LocalCluster of single-threaded
worker processes, or on an existing Dask scheduler; each finished task is recorded at once
(`store.record_result`), so an interruption loses nothing that finished.

A task is `function(task, *payload(task), *shared)`: `payload` gives what differs per task (its
case), `shared` what every task takes (the FMUs as `FmuSource`, settings). With `upload`, the
FmuSources among `shared` are sent to every worker once (`Client.scatter(broadcast=True)`) and
cached there by sha256. A task never raises: it returns {"ok": True, "columns": ...} or
{"ok": False, "error": ..., "traceback": ...} (`guarded`).
"""

from __future__ import annotations

import hashlib
import os
import socket
import tempfile
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

from tqdm import tqdm

from . import store
from .store import CampaignError, Task


@dataclass(frozen=True)
class FmuSource:
    """An FMU as a worker finds it: a path (shared file system) or its bytes (uploaded)."""

    name: str
    path: str
    sha256: str
    data: bytes | None = None

    def local_path(self) -> Path:
        """The FMU on this host: the shared path, or the uploaded bytes cached by hash."""
        if self.data is None:
            path = Path(self.path)
            if not path.is_file():
                raise FileNotFoundError(f"{path} is not visible on host {socket.gethostname()}; "
                                        "use --fmu-transfer upload")
            return path
        path = Path(tempfile.gettempdir()) / "lario-fmus" / self.sha256 / self.name
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            partial = path.with_suffix(f".{os.getpid()}.part")
            partial.write_bytes(self.data)
            os.replace(partial, path)
        return path


def fmu_source(path: Path, upload: bool) -> FmuSource:
    if not path.is_file():
        raise CampaignError(f"{path} does not exist; run `make fmus` first")
    data = path.read_bytes()
    return FmuSource(path.name, str(path.resolve()), hashlib.sha256(data).hexdigest(), data if upload else None)


@dataclass
class CampaignRun:
    """What one invocation did."""

    tasks_total: int
    tasks_skipped: int
    tasks_run: int = 0
    tasks_failed: int = 0
    elapsed_s: float = 0.0
    interrupted: bool = False
    executor: str = ""


def guarded(body: Callable[[], dict]) -> dict:
    """Runs one task's `body` (returning its columns and extras): its result, or its error with
    the traceback, never an exception; with the wall time and the worker."""
    started = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    # A campaign runs one closed loop per core already: the controller's solver must not start
    # a helper thread per solve (StructuredSettings::threads, automatic unless LARIO_THREADS).
    os.environ.setdefault("LARIO_THREADS", "1")
    try:
        result = {"ok": True, **body()}
    except Exception as error:  # noqa: BLE001 - a task's failure is data, recorded by the caller
        result = {"ok": False, "error": f"{type(error).__name__}: {error}", "traceback": traceback.format_exc()}
    return {**result, "wall_time_s": time.perf_counter() - started, "worker": worker}


def run_tasks(out: Path, tasks: list[Task], function: Callable, payload: Callable[[Task], tuple], shared: tuple,
              fmus: dict[str, FmuSource], workers: int | None = None, scheduler: str | None = None,
              upload: bool = False, progress: bool = True, on_result: Callable[[Task, dict], None] | None = None,
              key_prefix: str = "lario") -> CampaignRun:
    """Runs the tasks of `tasks` not finished in `out` (module doc) and records each; appends
    this invocation to runs.jsonl (`fmus` by role, for their sha256). `workers = 0`: serially,
    without Dask. A KeyboardInterrupt stops it (`interrupted`); what finished is on disk."""
    pending = [t for t in tasks if not store.task_file(out, t).is_file()]
    run = CampaignRun(tasks_total=len(tasks), tasks_skipped=len(tasks) - len(pending))
    hashes = {role: source.sha256 for role, source in fmus.items()}
    if run.tasks_skipped:
        print(f"{run.tasks_skipped} of {len(tasks)} tasks already finished in {out / 'tasks'}: skipped")
        if set(store.fmu_hashes(out)) - {(hashes.get("controller"), hashes.get("reservoir"))}:
            print("warning: the FMUs differ from those of an earlier invocation of this campaign; "
                  "the report lists the FMU versions used")
    started = time.perf_counter()
    bar = tqdm(total=len(pending), desc="tasks", unit="task", disable=not progress)

    def finished(task: Task, result: dict) -> None:
        store.record_result(out, task, result)
        run.tasks_run += 1
        if not result["ok"]:
            run.tasks_failed += 1
            tqdm.write(f"task {task.name} failed: {result['error']}")
        bar.set_postfix(failed=run.tasks_failed)
        bar.update()
        if on_result:
            on_result(task, result)

    try:
        if workers == 0:
            run.executor = "serial"
            for task in pending:
                finished(task, function(task, *payload(task), *shared))
        else:
            _run_on_dask(pending, function, payload, shared, finished, run, workers, scheduler, upload, key_prefix)
    except KeyboardInterrupt:
        run.interrupted = True
    finally:
        bar.close()
        run.elapsed_s = time.perf_counter() - started
        store.append_invocation(out, {**asdict(run), "workers": workers, "scheduler": scheduler,
                                      "fmu_sha256": hashes})
    if run.interrupted:
        done = sum(store.task_file(out, t).is_file() for t in tasks)
        print(f"interrupted: {done} of {len(tasks)} tasks finished are in {out / 'tasks'}; "
              "rerun the same command to resume")
    return run


def _run_on_dask(pending: list[Task], function: Callable, payload: Callable[[Task], tuple], shared: tuple,
                 finished: Callable[[Task, dict], None], run: CampaignRun, workers: int | None,
                 scheduler: str | None, upload: bool, key_prefix: str) -> None:
    """Submits one Dask task per pending task and records each as it completes."""
    import logging

    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as error:
            raise CampaignError(f"cannot reach the Dask scheduler {scheduler}: {error}") from error
        run.executor = f"dask scheduler {scheduler}"
    else:
        workers = workers or os.cpu_count() or 1
        # Processes, 1 thread each: an FMU instance lives in its process. A free HTTP port: other
        # campaigns or clusters may run on the same machine.
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
        run.executor = f"dask LocalCluster, {workers} worker processes x 1 thread"
    futures = {}
    try:
        if upload:
            positions = [i for i, value in enumerate(shared) if isinstance(value, FmuSource)]
            scattered = client.scatter([shared[i] for i in positions], broadcast=True)
            shared = tuple(scattered[positions.index(i)] if i in positions else value for i, value in enumerate(shared))
        for task in pending:
            future = client.submit(function, task, *payload(task), *shared, pure=False,
                                   key=f"{key_prefix}-{task.name}-{time.time_ns()}")
            futures[future] = task
        for future in as_completed(futures):
            task = futures.pop(future)
            try:
                result = future.result()
            except Exception as error:  # noqa: BLE001 - e.g. a worker died (KilledWorker)
                result = {"ok": False, "error": f"{type(error).__name__}: {error}",
                          "traceback": traceback.format_exc(), "wall_time_s": float("nan"), "worker": "?"}
            finished(task, result)
    finally:
        client.cancel(list(futures))
        client.close()
        if cluster is not None:
            cluster.close()
