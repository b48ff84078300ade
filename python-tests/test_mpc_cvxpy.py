"""`lario solve` is optimal against an independent cvxpy reference (CLARABEL and
ECOS for the norm form, CLARABEL and OSQP for the quadratic form) on the same instances, and
reports bad input and failed solves as documented."""

import json
import math

import numpy as np
import pytest

from test_mpc_common import cvxpy_problem, instance, objective, run_lario

cp = pytest.importorskip("cvxpy", reason="cvxpy is not installed (pip install -r python-tests/requirements.txt)")


@pytest.fixture(scope="module")
def lario(lario_bin):
    return lario_bin


CASES = [
    ("norm-K50-winter", dict(k=50, storage0_m3=1.0e8, seed=1)),
    ("norm-K380-high", dict(k=380, storage0_m3=2.4e8, seed=2)),
    ("norm-K100-flood", dict(k=100, storage0_m3=2.7e8, seed=3)),
    ("norm-K100-dry", dict(k=100, storage0_m3=4.6e7, seed=4)),
    ("quadratic-K100", dict(k=100, storage0_m3=1.5e8, seed=5, cost="quadratic", c=1e-8)),
]


@pytest.mark.parametrize("name,args", CASES, ids=[c[0] for c in CASES])
def test_objective_matches_cvxpy(lario, tmp_path, name, args):
    problem = instance(**args)
    code, result, err = run_lario(lario, problem, tmp_path)
    assert code == 0, err
    assert result["status"] == "optimal", result["fallback_reason"]
    u = np.asarray(result["release_plan_m3s"])
    assert u.shape == (24,)
    assert np.all(u >= problem["release_min_m3s"]) and np.all(u <= problem["release_max_m3s"])
    j_lario = objective(problem, u)
    assert math.isclose(j_lario, result["objective"], rel_tol=1e-12), (j_lario, result["objective"])

    # ECOS cannot do the quadratic form (cvxpy's conic reformulation of the squared norms ends
    # "infeasible_inaccurate"), so the QP is checked against OSQP at tight tolerances instead.
    if problem["cost"] == "norm":
        solvers = [("CLARABEL", {}), ("ECOS", {})]
    else:
        solvers = [("CLARABEL", {}), ("OSQP", dict(eps_abs=1e-10, eps_rel=1e-10, max_iter=200000, polishing=True))]
    for solver, options in solvers:
        prob, u_ref = cvxpy_problem(problem)
        prob.solve(solver=solver, **options)
        assert prob.status == "optimal", (solver, prob.status)
        ref = np.clip(u_ref.value * 100.0, problem["release_min_m3s"], problem["release_max_m3s"])
        j_ref = objective(problem, ref)
        # lario must be at least as good as the reference, up to a relative 1e-8.
        assert j_lario <= j_ref * (1 + 1e-8), (solver, j_lario, j_ref)
        assert abs(j_lario - j_ref) <= 1e-6 * j_ref, (solver, j_lario, j_ref)


def test_invalid_input_is_refused_naming_the_field(lario, tmp_path):
    problem = instance(k=3, storage0_m3=1.0e8, seed=6)
    problem["release_min_m3s"] = 600.0
    code, _, err = run_lario(lario, problem, tmp_path)
    assert code == 2 and "release_min_m3s" in err, err

    problem = instance(k=3, storage0_m3=1.0e8, seed=6)
    problem["scenarios_m3s"][1] = problem["scenarios_m3s"][1][:20]
    code, _, err = run_lario(lario, problem, tmp_path)
    assert code == 2 and "scenarios_m3s[1]" in err, err

    problem = instance(k=3, storage0_m3=1.0e8, seed=6)
    problem["scenarios_m3s"][0][4] = float("nan")  # json.dumps writes NaN, which is not JSON
    code, _, err = run_lario(lario, problem, tmp_path)
    assert code == 2 and "PROBLEM.json" in err, err


def test_failing_solver_reports_the_fallback(lario, tmp_path):
    problem = instance(k=20, storage0_m3=2.7e8, seed=7)
    code, result, err = run_lario(lario, problem, tmp_path, "--max-iter", "1")
    assert code == 0, err
    assert result["status"] == "fallback"
    assert result["fallback_source"] == "clamped_demand"
    assert result["solver_status"] == "MaxIterations"
    expected = np.clip(problem["demand_m3s"], problem["release_min_m3s"], problem["release_max_m3s"])
    np.testing.assert_allclose(result["release_plan_m3s"], expected, rtol=0, atol=0)
    assert math.isclose(result["objective"], objective(problem, expected), rel_tol=1e-12)
