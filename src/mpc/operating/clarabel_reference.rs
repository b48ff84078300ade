//! The operating problem's rows ([`OperatingRows`]) on Clarabel: the same G, h, P and c as
//! the structured interior point reads, as a sparse QP with one nonnegative cone. The reference
//! the tests hold [`super::ipm`] to, and its fallback in the controller.

use std::panic::{catch_unwind, AssertUnwindSafe};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::{
    OperatingError, OperatingProblem, OperatingRows, OperatingSolution, COST_UNIT, FLOW_UNIT_M3S,
};

/// Solves `problem` (validated here) with Clarabel at `tolerance`.
pub fn solve(
    problem: &OperatingProblem,
    tolerance: f64,
) -> Result<OperatingSolution, OperatingError> {
    problem.validate()?;
    let rows = OperatingRows::of(problem);
    solve_rows(&rows, tolerance)
}

/// Solves the rows of a validated problem with Clarabel.
pub fn solve_rows(
    rows: &OperatingRows,
    tolerance: f64,
) -> Result<OperatingSolution, OperatingError> {
    let n = rows.steps();
    let r = rows.hinges.len();
    let nx = 2 * n + r;
    let m = 4 * n + 2 * r;
    // Columns in order; the rows of each ascending.
    let mut colptr = Vec::with_capacity(nx + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        rowval.extend([j, n + j, 2 * n + j]);
        nzval.extend([1.0, -1.0, -rows.beta[j]]);
        for (i, hinge) in rows.hinges.iter().enumerate() {
            if hinge.step >= j {
                rowval.push(4 * n + i);
                nzval.push(-hinge.sign * rows.g[j]);
            }
        }
        colptr.push(rowval.len());
    }
    for j in 0..n {
        rowval.extend([2 * n + j, 3 * n + j]);
        nzval.extend([-1.0, -1.0]);
        colptr.push(rowval.len());
    }
    for i in 0..r {
        rowval.extend([4 * n + i, 4 * n + r + i]);
        nzval.extend([-1.0, -1.0]);
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(m, nx, colptr, rowval, nzval);
    let mut b = vec![0.0; m];
    for j in 0..n {
        b[j] = rows.upper[j];
        b[n + j] = -rows.lower[j];
        b[2 * n + j] = -rows.b[j];
    }
    for (i, hinge) in rows.hinges.iter().enumerate() {
        b[4 * n + i] = -hinge.offset_m;
    }
    // P on the e block (upper triangle of a diagonal).
    let mut p_colptr = vec![0; nx + 1];
    let mut p_rowval = Vec::new();
    let mut p_nzval = Vec::new();
    for col in 0..nx {
        if (n..2 * n).contains(&col) && rows.p[col - n] > 0.0 {
            p_rowval.push(col);
            p_nzval.push(rows.p[col - n]);
        }
        p_colptr[col + 1] = p_rowval.len();
    }
    let p = CscMatrix::new(nx, nx, p_colptr, p_rowval, p_nzval);
    let mut q = vec![0.0; nx];
    q[..n].copy_from_slice(&rows.linear);
    for (i, hinge) in rows.hinges.iter().enumerate() {
        q[2 * n + i] = hinge.cost;
    }
    let cones = [SupportedConeT::NonnegativeConeT(m)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(500)
        .tol_gap_abs(tolerance * 1e-3)
        .tol_gap_rel(tolerance)
        .tol_feas(tolerance)
        .build()
        .map_err(|e| OperatingError(format!("Clarabel settings: {e}")))?;
    let solved = catch_unwind(AssertUnwindSafe(|| {
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
            .map_err(|e| format!("Clarabel setup: {e}"))?;
        solver.solve();
        Ok::<_, String>(solver.solution)
    }))
    .map_err(|_| OperatingError("Clarabel panicked".into()))?
    .map_err(OperatingError)?;
    let converged = matches!(solved.status, SolverStatus::Solved);
    let release_m3s = (0..n)
        .map(|j| {
            (solved.x[j] * FLOW_UNIT_M3S)
                .clamp(rows.lower[j] * FLOW_UNIT_M3S, rows.upper[j] * FLOW_UNIT_M3S)
        })
        .collect();
    Ok(OperatingSolution {
        release_m3s,
        cost: (solved.obj_val + rows.constant) * COST_UNIT,
        converged,
        iterations: solved.iterations,
        backend: "operating-clarabel",
        gap: (solved.obj_val - solved.obj_val_dual).abs() * COST_UNIT,
    })
}
