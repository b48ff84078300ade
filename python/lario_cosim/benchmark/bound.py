"""The perfect-foresight bound in the benchmark: `lario bound` (docs/bound.md) on each case's
window, its plans replayed through the Reservoir FMU as runs of the case, and the check that
no run beats it.

- `compute`: one `lario bound` per case (the case's first day, days and start level, the sweep
  of flood weights), kept in DIR/bound/<case>.json with the request it answers; a rerun whose
  request is the same reads it instead of running the command again.
- The runs: the plan at the benchmark's flood weight (`FLOOD_WEIGHT`, lario bound's default)
  is the run `perfect-foresight`, a task of the campaign like the historical release: the
  plan's daily decisions held for each hour, played into the Reservoir FMU by the master
  (`closed_loop.run_plant`), scored by the same metrics as every run. The other weights of the
  sweep are tasks too (`perfect-foresight@flood-weight-<w>`), outside the report's tables:
  their flood days and squared deficit are the front of the Pareto plot.
- `check`: on every case and weight, every finished run scored with the bound's objective
  (`metrics.operating_cost`, the same weights and convex forms) against the J the bound claims;
  the bound's own replay through the FMU must give that J to `TOLERANCE` (relative), and a run
  below it is flagged, not hidden (DIR/bound_check.csv, the report).
"""

from __future__ import annotations

import datetime as dt
import json
import math
import os
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import paths
from ..campaigns import store
from ..defaults import RUN_SEPARATOR
from ..metrics import MetricSettings, OperatingObjective, days_of_run, operating_cost

#: The run name of the bound in the benchmark's tables.
BOUND = "perfect-foresight"
#: The `lario` subcommand that computes it.
COMMAND = "bound"
#: The flood weight w_f of the run `perfect-foresight` (lario bound's default: 1 cm above the
#: flood level every day weighs as 1 000 (m3/s)^2 of squared deficit).
FLOOD_WEIGHT = 1e5
#: The default sweep of the flood weight (the front), docs/bound.md's.
FLOOD_WEIGHTS = (0.0, 1e3, 1e4, 1e5, 1e6)
#: The objective a run is scored by where the case has no bound (the bound not run): lario
#: bound's at FLOOD_WEIGHT, whose other weights are src/objectives.rs's defaults (deficit 1,
#: dry 1e5, no terminal term, margin 1 mm).
DEFAULT_OBJECTIVE = OperatingObjective(flood_weight=FLOOD_WEIGHT, deficit_weight=1.0, dry_weight=1e5,
                                       terminal_weight=0.0, terminal_level_m=0.0, margin_m=0.001)
#: The replay of a plan must give the J it claims to this fraction; a run whose J is below the
#: bound's by more than this fraction beats it.
TOLERANCE = 1e-6
#: DIR/<FOLDER>/<case>.json: the bound of each case.
FOLDER = "bound"
#: The baselines lario bound scores beside its plan (its JSON's `baselines` keys), which are
#: also the names of the benchmark's runs of the same rules.
BASELINES = ("historical", "sop")


class BoundFailure(RuntimeError):
    """`lario bound` failed on a case (its message says why)."""


def unavailable() -> str | None:
    """None when the `lario` binary has the bound command, else why the bound is not run."""
    try:
        binary = paths.lario_binary()
    except paths.MissingBuild as missing:
        return f"no lario binary to compute it ({missing})"
    done = subprocess.run([str(binary), COMMAND, "--help"], capture_output=True, text=True)
    if done.returncode != 0:
        return f"this lario binary ({binary}) has no `{COMMAND}` command"
    return None


def weights_of(sweep) -> list[float]:
    """The sweep's flood weights with the run's own, sorted, each once."""
    weights = sorted({float(w) for w in sweep} | {FLOOD_WEIGHT})
    bad = [w for w in weights if not (math.isfinite(w) and w >= 0)]
    if bad:
        raise ValueError(f"flood weights {bad}: each must be finite and >= 0")
    return weights


def run_name(weight: float) -> str:
    """The run of the plan at flood weight `weight`: `perfect-foresight` at the benchmark's
    weight, `perfect-foresight@flood-weight-<w>` for the other points of the sweep."""
    return BOUND if float(weight) == FLOOD_WEIGHT else f"{BOUND}{RUN_SEPARATOR}flood-weight-{float(weight):g}"


def is_bound_run(name: str) -> bool:
    return name == BOUND or name.startswith(f"{BOUND}{RUN_SEPARATOR}")


def result_file(out: Path, case: str) -> Path:
    return out / FOLDER / f"{case}.json"


def compute(out: Path, case: str, first: dt.date, days: int, level_start_m: float, sweep) -> Path:
    """DIR/bound/<case>.json: `lario bound` on `days` days from `first` at `level_start_m`, one
    bound per flood weight of `sweep` (and the run's); the kept file when it answers the same
    request. BoundFailure with the command's message when it fails (exit 1: a replay that
    disagrees, an infeasible program; exit 2: input it refuses)."""
    path = result_file(out, case)
    request = {"start": first.isoformat(), "days": int(days), "level_start_m": float(level_start_m),
               "flood_weights": weights_of(sweep)}
    if path.is_file() and json.loads(path.read_text()).get("request") == request:
        return path
    binary = paths.lario_binary()
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=path.parent) as scratch:
        summary = Path(scratch) / "bound.json"
        argv = [str(binary), COMMAND, "--start", request["start"], "--days", str(request["days"]), "--level-start",
                repr(request["level_start_m"]), "--flood-weights", ",".join(repr(w) for w in request["flood_weights"]),
                "--out", str(summary), "--quiet"]
        done = subprocess.run(argv, capture_output=True, text=True)
        if done.returncode != 0:
            message = done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "(no message)"
            raise BoundFailure(f"lario bound on {case} ({request['start']} + {days} d) exited with "
                               f"{done.returncode}: {message}")
        answer = json.loads(summary.read_text())
    store.write_atomic(path, json.dumps({"request": request, "command": argv[1:], "lario_bound": answer}) + "\n")
    return path


@dataclass(frozen=True)
class CaseBound:
    """One case's bounds: its window and, per flood weight, lario bound's run (objective, the
    claimed and replayed J, the replay check, the plan)."""

    case: str
    start: dt.date
    days: int
    level_start_m: float
    runs: dict[float, dict]

    @property
    def weights(self) -> list[float]:
        return sorted(self.runs)

    def inflow_m3s(self) -> np.ndarray:
        """The daily inflow the bound planned for (the record's)."""
        return np.array([day["inflow_m3s"] for day in self.runs[self.weights[0]]["plan"]])

    def release_schedule_m3s(self, weight: float, hours: int) -> np.ndarray:
        """The plan's daily decisions held for each hour, `hours` of them (its whole days)."""
        decisions = np.array([day["decision_m3s"] for day in self.runs[float(weight)]["plan"]])
        if hours != 24 * len(decisions):
            raise ValueError(f"{self.case}: the plan has {len(decisions)} days, the run {hours} hours")
        return np.repeat(decisions, 24)

    def objective(self, weight: float) -> OperatingObjective:
        return OperatingObjective.from_json(self.runs[float(weight)]["objective"])

    def claimed(self, weight: float) -> float:
        """The J the bound claims (its plan's own trajectory)."""
        return float(self.runs[float(weight)]["claimed"]["total"])

    def baseline(self, weight: float, name: str) -> float | None:
        """lario bound's J of the historical regulation or sop under the same objective."""
        value = self.runs[float(weight)]["baselines"].get(name)
        return None if value is None else float(value["total"])


def load(out: Path, case: str) -> CaseBound:
    """The bounds kept for `case` (`compute` wrote them)."""
    data = json.loads(result_file(out, case).read_text())
    window = data["lario_bound"]["windows"][0]
    runs = {float(r["objective"]["flood_weight"]): r for r in window["runs"]}
    return CaseBound(case, dt.date.fromisoformat(window["start"]), int(window["days"]), float(window["level_start_m"]),
                     runs)


def same_inflow(bound: CaseBound, hourly_inflow_m3s: np.ndarray) -> str | None:
    """None when the case's hourly inflow (daily values held) is the bound's daily inflow, else
    the first day on which they differ: a bound of another inflow is not the case's."""
    planned = bound.inflow_m3s()
    hours = 24 * len(planned)
    if len(hourly_inflow_m3s) < hours:
        return f"the case has {len(hourly_inflow_m3s)} hours of inflow, the bound {len(planned)} days"
    daily = np.asarray(hourly_inflow_m3s[:hours], dtype=float).reshape(-1, 24)
    off = np.flatnonzero(~np.isclose(daily, planned[:, None], rtol=1e-12, atol=1e-9).all(axis=1))
    if off.size:
        d = int(off[0])
        return (f"on {bound.start + dt.timedelta(days=d)} the case's inflow is {daily[d, 0]} m3/s, the record's "
                f"(the bound's) {planned[d]} m3/s: the bound is not this case's")
    return None


def relative(a: float, b: float) -> float:
    """(a - b) / max(|a|, |b|), 0 when both are 0 (lario bound's replay check's scale)."""
    scale = max(abs(a), abs(b))
    return (a - b) / scale if scale > 0 else 0.0


#: The columns of DIR/bound_check.csv.
CHECK_COLUMNS = ["case", "flood_weight", "run", "objective", "bound_objective", "relative_difference", "verdict",
                 "lario_bound_objective", "lario_bound_relative_difference"]


def check(out: Path, case_names: list[str], runs: list[str], weights: list[float],
          settings: MetricSettings) -> list[dict]:
    """One row per (case, flood weight, finished run): the run's J under that weight's objective
    (its task file, `metrics.operating_cost`) against the J the bound claims. The verdict of the
    bound's own replay at that weight (`run_name(w)`): `replay gives the claim` or `REPLAY
    DIFFERS`; of any other run: `above the bound`, `at the bound` (within TOLERANCE) or `BEATS
    THE BOUND`. Where lario bound scored the same trajectory (the historical release, its replay
    of the plan) its J is beside (`lario_bound_objective`): the scoring's cross-check."""
    rows = []
    for case in case_names:
        if not result_file(out, case).is_file():
            continue
        bound = load(out, case)
        scored: dict[str, object] = {}
        for name in dict.fromkeys([*runs, *(run_name(w) for w in weights)]):
            path = store.task_file(out, store.Task(case, name))
            if path.is_file():
                info, columns = store.read_task(path)
                start = dt.datetime.fromisoformat(info["start"]) if "start" in info else None
                scored[name] = days_of_run(columns, start)
        for weight in (w for w in weights if w in bound.runs):
            objective, claim = bound.objective(weight), bound.claimed(weight)
            own = run_name(weight)
            for name, days in scored.items():
                if is_bound_run(name) and name != own or days is None:
                    continue
                if len(days.days_of_year) != bound.days:
                    raise ValueError(f"{case}, {name}: {len(days.days_of_year)} whole days, the bound {bound.days}: "
                                     "the run is not of the bound's window")
                value = operating_cost(days, objective, settings)["total"]
                difference = relative(value, claim)
                if name == own:
                    verdict = "replay gives the claim" if abs(difference) <= TOLERANCE else "REPLAY DIFFERS"
                    reference = float(bound.runs[weight]["replayed"]["total"])
                else:
                    verdict = ("BEATS THE BOUND" if difference < -TOLERANCE else
                               "at the bound" if difference <= TOLERANCE else "above the bound")
                    reference = bound.baseline(weight, name) if name in BASELINES else None
                rows.append({"case": case, "flood_weight": weight, "run": name, "objective": value,
                             "bound_objective": claim, "relative_difference": difference, "verdict": verdict,
                             "lario_bound_objective": reference,
                             "lario_bound_relative_difference": None if reference is None else
                             abs(relative(value, reference))})
    return rows


def write_check(rows: list[dict], path: Path) -> None:
    import csv

    partial = path.with_name(path.name + ".part")
    with open(partial, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=CHECK_COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: repr(v) if isinstance(v, float) else ("" if v is None else v) for k, v in row.items()})
    os.replace(partial, path)
