"""Shared helpers of the Python checks of `lario solve` (no tests here): synthetic Lake Como
instances, the SI objective, and an independent cvxpy formulation of the same problem. Used by
test_mpc_cvxpy.py and scripts/bench_mpc_vs_cvxpy.py. The `lario` binary is
lario_cosim.paths.lario_binary()."""

import functools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

from lario_cosim import defaults, paths  # noqa: E402


@functools.lru_cache(maxsize=None)
def lake_bounds(controller_fmu=paths.CONTROLLER_FMU):
    """The Lake Como bounds of the ScenarioMPC FMU's modelDescription.xml: storages at the dry
    and flood levels (area·(h − h0)) and the release range [m³, m³/s]."""
    v = defaults.start_values(controller_fmu)
    return {
        "storage_min_m3": v["area"] * (v["dry_level"] - v["h0"]),
        "storage_max_m3": v["area"] * (v["flood_level"] - v["h0"]),
        "release_min_m3s": v["release_min"],
        "release_max_m3s": v["release_max"],
        "dt_s": defaults.default_experiment(controller_fmu).step_s,
        "c": v["storage_weight"],
        "lambda": v["demand_weight"],
    }


def instance(k, storage0_m3, seed, horizon=24, cost="norm", c=None):
    """K AR(1) inflow scenarios around means in [40, 280] m³/s, clipped to [20, 300] m³/s;
    demand 180 + 60 sin(2πt/24) m³/s (the shape of the instances of clarabel-notes §2)."""
    rng = np.random.default_rng(seed)
    scenarios = np.empty((k, horizon))
    for j in range(k):
        mean = rng.uniform(40.0, 280.0)
        dev = 0.0
        for t in range(horizon):
            dev = 0.9 * dev + rng.normal(0.0, 15.0)
            scenarios[j, t] = min(max(mean + dev, 20.0), 300.0)
    demand = 180.0 + 60.0 * np.sin(2.0 * math.pi * np.arange(horizon) / 24.0)
    bounds = lake_bounds()
    return {
        "storage0_m3": storage0_m3,
        "dt_s": bounds["dt_s"],
        "scenarios_m3s": scenarios.tolist(),
        "demand_m3s": demand.tolist(),
        "release_min_m3s": bounds["release_min_m3s"],
        "release_max_m3s": bounds["release_max_m3s"],
        "storage_min_m3": bounds["storage_min_m3"],
        "storage_max_m3": bounds["storage_max_m3"],
        "c": bounds["c"] if c is None else c,
        "lambda": bounds["lambda"],
        "cost": cost,
    }


def objective(problem, u):
    """J(u) in SI units, computed with numpy (independent of both solvers)."""
    q = np.asarray(problem["scenarios_m3s"])
    u = np.asarray(u)
    w = np.asarray(problem["demand_m3s"])
    s = problem["storage0_m3"] + problem["dt_s"] * np.cumsum(q - u[None, :], axis=1)
    to_max = np.sum((problem["storage_max_m3"] - s) ** 2, axis=1)
    to_min = np.sum((s - problem["storage_min_m3"]) ** 2, axis=1)
    d = np.sum((u - w) ** 2)
    if problem.get("cost", "norm") == "norm":
        return problem["c"] * np.mean(np.sqrt(to_max) + np.sqrt(to_min)) + problem["lambda"] * math.sqrt(d)
    return problem["c"] * np.mean(to_max + to_min) + problem["lambda"] * d


def cvxpy_problem(problem):
    """The same problem in cvxpy, in scaled units (storage 1e6 m³, flow 100 m³/s) with the
    shared cumulative release v (the 'cumul' form of clarabel-notes §2). Returns (prob, u)
    with u in m³/s units of 100."""
    import cvxpy as cp

    flow, storage = 100.0, 1e6
    q = np.asarray(problem["scenarios_m3s"])
    k, h = q.shape
    g = problem["dt_s"] * flow / storage
    a = (problem["storage0_m3"] + problem["dt_s"] * np.cumsum(q, axis=1)) / storage
    smax = problem["storage_max_m3"] / storage
    smin = problem["storage_min_m3"] / storage
    w = np.asarray(problem["demand_m3s"]) / flow
    u = cp.Variable(h)
    v = cp.Variable(h)
    cons = [
        v[0] == u[0],
        v[1:] - v[:-1] == u[1:],
        u >= problem["release_min_m3s"] / flow,
        u <= problem["release_max_m3s"] / flow,
    ]
    vv = cp.reshape(v, (1, h), order="C")
    upper = smax - a + g * vv
    lower = a - smin - g * vv
    if problem.get("cost", "norm") == "norm":
        # Objective × K / (c·S): each scenario term has weight 1 (a sum, not a mean).
        scale = problem["c"] * storage
        obj = cp.sum(cp.norm(upper, 2, axis=1) + cp.norm(lower, 2, axis=1)) + k * problem["lambda"] * flow / scale * cp.norm(u - w, 2)
    else:
        ws, wd = problem["c"] * storage**2, problem["lambda"] * flow**2
        scale = max(ws, wd)
        obj = (ws / scale) * (cp.sum_squares(upper) + cp.sum_squares(lower)) / k + (wd / scale) * cp.sum_squares(u - w)
    return cp.Problem(cp.Minimize(obj), cons), u


def run_lario(binary, problem, tmp_path, *extra):
    """Runs `lario solve` on `problem`; returns (returncode, result dict or None, stderr)."""
    src = tmp_path / "problem.json"
    out = tmp_path / "result.json"
    src.write_text(json.dumps(problem))
    if out.exists():
        out.unlink()
    done = subprocess.run(
        [str(binary), "solve", "--input", str(src), "--out", str(out), *extra], capture_output=True, text=True
    )
    result = json.loads(out.read_text()) if done.returncode == 0 else None
    return done.returncode, result, done.stderr
