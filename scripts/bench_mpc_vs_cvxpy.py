#!/usr/bin/env python3
"""Solve the same synthetic Lake Como instances (H = 24) with `lario solve` (Clarabel in Rust,
unless --lario-solver names another backend) and with cvxpy (CLARABEL and ECOS, the 'cumul'
formulation in scaled units), in one run, and print the time ratio and the objective difference
side by side.

Times: lario = median `solve_time_s` over --repeat in-process solves re-using the built
solver (the MPC loop; the first solve includes the setup, and is also shown); cvxpy = median
wall time of `prob.solve()` (including cvxpy's compilation) and of the solver's own
`solve_time`. Objectives are recomputed in SI units from each plan by the same numpy code.

Usage: scripts/bench_mpc_vs_cvxpy.py [--sizes 1 380 9500] [--repeat 5] [--lario PATH] [--lario-solver NAME]
Needs cvxpy, clarabel, ecos (python-tests/requirements.txt) and a built `lario` (`make fmus`).
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python-tests"))
from test_mpc_common import cvxpy_problem, instance, objective  # noqa: E402

from lario_cosim import paths  # noqa: E402  (test_mpc_common puts python/ on the path)


def run_lario(binary, problem, repeat, solver):
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp) / "p.json", Path(tmp) / "r.json"
        src.write_text(json.dumps(problem))
        subprocess.run([str(binary), "solve", "--input", str(src), "--out", str(out), "--repeat", str(repeat),
                        "--solver", solver], check=True)
        result = json.loads(out.read_text())
    u = np.asarray(result["release_plan_m3s"])
    return {
        "time": result["solve_time_s"],
        "first": result["solve_times_s"][0],
        "solver_time": result["solve_time_s"],
        "iters": result["iterations"],
        "obj": objective(problem, u),
        "status": result["status"],
    }


def run_cvxpy(problem, solver, repeat):
    walls, inner = [], []
    for _ in range(repeat):
        prob, u = cvxpy_problem(problem)
        start = time.perf_counter()
        prob.solve(solver=solver)
        walls.append(time.perf_counter() - start)
        inner.append(prob.solver_stats.solve_time or float("nan"))
    plan = np.clip(u.value * 100.0, problem["release_min_m3s"], problem["release_max_m3s"])
    return {
        "time": statistics.median(walls),
        "first": walls[0],
        "solver_time": statistics.median(inner),
        "iters": prob.solver_stats.num_iters,
        "obj": objective(problem, plan),
        "status": prob.status,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 380, 9500])
    parser.add_argument("--repeat", type=int, default=5, help="repeats per tool (1 for cvxpy at K >= 5000)")
    parser.add_argument("--solvers", nargs="+", default=["CLARABEL", "ECOS"])
    parser.add_argument("--lario", type=Path, default=None)
    parser.add_argument("--lario-solver", default="clarabel",
                        help="lario's backend (default clarabel: the same algorithm as cvxpy's CLARABEL)")
    args = parser.parse_args()
    try:
        binary = args.lario or paths.lario_binary()
    except paths.MissingBuild as error:
        sys.exit(f"{error} (or pass --lario)")

    print(f"lario: {binary}")
    header = f"{'K':>6} {'tool':<16} {'median s':>10} {'first s':>9} {'solver s':>9} {'iters':>5} {'ratio/lario':>11} {'objective (SI)':>18} {'obj - lario':>12} status"
    print(header)
    print("-" * len(header))
    for k in args.sizes:
        problem = instance(k=k, storage0_m3=1.0e8, seed=20260 + k)
        rows = [(f"lario ({args.lario_solver})", run_lario(binary, problem, args.repeat, args.lario_solver))]
        for solver in args.solvers:
            reps = 1 if k >= 5000 else args.repeat
            rows.append((f"cvxpy {solver}", run_cvxpy(problem, solver, reps)))
        base = rows[0][1]
        for name, r in rows:
            print(
                f"{k:>6} {name:<16} {r['time']:>10.4f} {r['first']:>9.4f} {r['solver_time']:>9.4f} {r['iters']!s:>5} "
                f"{r['time'] / base['time']:>11.2f} {r['obj']:>18.6f} {r['obj'] - base['obj']:>12.2e} {r['status']}"
            )
        sys.stdout.flush()


if __name__ == "__main__":
    main()
