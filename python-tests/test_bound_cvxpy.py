"""`lario bound`'s last program, rebuilt here from its documented formulation (docs/bound.md)
and solved by cvxpy with ECOS and CLARABEL: the same optimum, and lario's plan is feasible for
it and scores the same objective. The tangent points come from the plan's output; the release
curves, the fixed tangents and the objective are written here again from lake-como-model.md
§3.3 and docs/bound.md, not imported."""

from __future__ import annotations

import datetime as dt
import json
import math
import subprocess

import numpy as np
import pytest

from lario_cosim import paths

cp = pytest.importorskip("cvxpy", reason="cvxpy is not installed (pip install -r python-tests/requirements.txt)")

AREA_M2 = 145.9e6  # lake-como-model.md §1
MEF_M3S = 5.0
FLOOD_LEVEL_M, DRY_LEVEL_M, FREE_SPILL_M = 1.24, -0.2, 1.25
C_R, ALPHA, BETA = 33.37, -2.5, 2.015
LINEAR_SLOPE, LINEAR_INTERCEPT, LINEAR_TOP = 1488.1, 744.05, -0.40
SPILL_GUARD_M = 1e-6
DAY_S = 86400.0


def rating(h: float) -> float:
    return C_R * max(h - ALPHA, 0.0) ** BETA


def max_release(h: float) -> float:
    if h <= -0.5:
        return 0.0
    if h <= LINEAR_TOP:
        return LINEAR_SLOPE * h + LINEAR_INTERCEPT
    return rating(h)


def tangent(at: float) -> tuple[float, float]:
    at = max(at, LINEAR_TOP)
    slope = BETA * C_R * (at - ALPHA) ** (BETA - 1.0)
    return slope, rating(at) - slope * at


def lines(at: float) -> list[tuple[float, float]]:
    """docs/bound.md: the linear branch and the rating curve's tangent at the tangent point."""
    return [(LINEAR_SLOPE, LINEAR_INTERCEPT), tangent(at)]


def summer(day: dt.date) -> float:
    cumulative = [0, 31, 59, 90, 120, 151, 181, 212, 243, 273, 304, 334]
    doy = cumulative[day.month - 1] + min(day.day, 28 if day.month == 2 else 31)
    return 2.0 if 121 <= doy <= 243 else 1.0


def program(window: dict, run: dict):
    plan = run["plan"]
    objective = run["objective"]
    n = len(plan)
    h0 = window["level_start_m"]
    q = np.array([p["inflow_m3s"] for p in plan])
    w = np.array([p["demand_m3s"] for p in plan])
    beta = np.array([summer(dt.date.fromisoformat(p["date"])) for p in plan])
    tangent_at = [None] + [p["tangent_level_m"] for p in plan]
    # Flows in 100 m³/s and the cost times N/1e4 keep ECOS's interior point well scaled; the
    # objective returned below is J in its own units.
    h = cp.Variable(n + 1)
    flow = cp.Variable(n)
    r = 100.0 * flow
    constraints = [h[0] == h0, h[1:] == h[:-1] + DAY_S * (q - r) / AREA_M2, r >= MEF_M3S]
    constraints.append(h[1:] <= FREE_SPILL_M - SPILL_GUARD_M)
    constraints.append(r[0] <= max_release(h0))
    for d in range(n):
        for e in (d, d + 1):
            if e == 0:
                continue
            for slope, intercept in lines(tangent_at[e]):
                constraints.append(r[d] <= slope * h[e] + intercept)
    flood = FLOOD_LEVEL_M - objective["margin_m"]
    dry = DRY_LEVEL_M + objective["margin_m"]
    deficit = cp.pos(cp.multiply(beta, (w + MEF_M3S) / 100.0 - flow))
    scaled = (
        objective["flood_weight"] / 1e4 * cp.sum(cp.pos(h[1:] - flood))
        + objective["deficit_weight"] * cp.sum_squares(deficit)
        + objective["dry_weight"] / 1e4 * cp.sum(cp.pos(dry - h[1:]))
        + objective["terminal_weight"] * n / 1e4 * cp.pos(objective["terminal_level_m"] - h[n])
    )
    return cp.Problem(cp.Minimize(scaled), constraints), h, flow, constraints, 1e4 / n


@pytest.mark.parametrize("start,days,flood_weight", [("2010-07-01", 45, "1e5"), ("2007-06-15", 60, "1e3")])
def test_the_last_program_has_cvxpys_optimum(lario_bin, lake_data_dir, tmp_path, start, days, flood_weight):
    out = tmp_path / "bound.json"
    subprocess.run(
        [str(lario_bin), "bound", "--start", start, "--days", str(days), "--flood-weight", flood_weight,
         "--quiet", "--out", str(out)],
        check=True,
        env={paths.DATA_ENV: str(lake_data_dir), "PATH": "/usr/bin:/bin"},
    )
    result = json.loads(out.read_text())
    window = result["windows"][0]
    run = window["runs"][0]
    assert all(p["regime"] == "controlled" for p in run["plan"])
    problem, h, flow, constraints, unit = program(window, run)
    for solver in ("ECOS", "CLARABEL"):
        problem.solve(solver=solver)
        assert problem.status == "optimal", solver
        j = problem.value * unit
        assert math.isclose(j, run["solver_objective"], rel_tol=1e-6), (solver, j, run["solver_objective"])
    # lario's plan is feasible for the program rebuilt here and scores the same J.
    releases = np.array([p["decision_m3s"] for p in run["plan"]])
    flow.value = releases / 100.0
    levels = [window["level_start_m"]]
    for p, release in zip(run["plan"], releases):
        levels.append(levels[-1] + DAY_S * (p["inflow_m3s"] - release) / AREA_M2)
    h.value = np.array(levels)
    for constraint in constraints:
        assert constraint.violation().max() <= 1e-6, constraint
    assert math.isclose(problem.objective.value * unit, run["claimed"]["total"], rel_tol=1e-9)
    assert math.isclose(run["claimed"]["total"], run["replayed"]["total"], rel_tol=1e-6)
