//! One convex program of the sequence: the whole window at daily resolution with the maximum
//! release replaced by fixed lines, solved with Clarabel.
//!
//! Variables, in scaled units (flow F = 100 m³/s, deficit D = 100 m³/s; levels in m):
//! x = (h_1 … h_N, r_0 … r_{N−1}, t_0 … t_{N−1}, f_0 … f_{N−1}, y_0 … y_{N−1}, z), with h_e
//! the level at the end of day e − 1, r_d the day's release, t_d ≥ its weighted deficit,
//! f_d ≥ its flood exceedance, y_d ≥ its dry depth and z ≥ the terminal shortfall.
//!
//! Rows (Clarabel's `Ax + s = b`, zero cone first, then one nonnegative cone):
//! - mass balance, h_{d+1} − h_d + g·r_d = g·q_d (g = 86400 s · F / A), h_0 the start level;
//! - an open day's release, r_d = r̂_d + ρ_d (h_a − ĥ_a), the gate fully open from the
//!   episode's entry level h_a (linearised at ĥ_a; `pinned` fixes h_a = ĥ_a);
//! - a controlled day: r_d ≥ MEF; r_d ≤ a h + c at both of its ends for the linear branch
//!   and the tangent at that end's tangent point ([`inner_lines`]; at the start of the
//!   window, where h_0 is data, r_0 ≤ max_release(h_0) exactly);
//!   h ≤ free-spill level − [`SPILL_GUARD_M`] at its ends;
//! - t_d ≥ β_d (w_d + MEF − r_d) (since r_d ≥ MEF, (w − (r − MEF)₊)₊ = (w + MEF − r)₊),
//!   t_d ≥ 0; f_d ≥ h_{d+1} − h_f′, f_d ≥ 0; y_d ≥ h_D′ − h_{d+1}, y_d ≥ 0;
//!   z ≥ h_T − h_N, z ≥ 0.
//!
//! Cost (N/O)·J with O = D² = 1e4: w_i Σ t_d² + (w_f/O) Σ f_d + (w_dry/O) Σ y_d + (N w_T/O) z:
//! a sum with O(1) coefficients, not a mean (clarabel-notes §2b).
//!
//! The mass balance's multipliers are the marginal value of water: Clarabel's z satisfies
//! Px + q + Aᵀz = 0 with ∂(optimal cost)/∂b = −z, and one more metre of level on day d raises
//! b_d by one, so −∂J/∂h = (O/N)·z_d (J per metre of level; per hm³, divide by A/1e6 =
//! 145.9).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::curves::{inner_lines, ReleaseCurves};
use super::BoundError;
use crate::constants as k;
use crate::objectives::{OperatingObjective, Thresholds};
use crate::time::SECONDS_PER_DAY;

/// The flow unit F [m³/s].
const FLOW_UNIT_M3S: f64 = 100.0;
/// The deficit unit D [m³/s].
const DEFICIT_UNIT_M3S: f64 = 100.0;
/// The cost unit O = D².
const COST_UNIT: f64 = DEFICIT_UNIT_M3S * DEFICIT_UNIT_M3S;

/// A controlled day's levels stay this far below the free-spill level \[m\]: the solver's
/// feasibility tolerance must not put a level a hair above it, where the Reservoir's forced
/// spill would take over from the plan.
pub const SPILL_GUARD_M: f64 = 1e-6;

/// One day's data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DayData {
    /// The day's mean inflow [m³/s].
    pub inflow_m3s: f64,
    /// The demand w of its day of year [m³/s].
    pub demand_m3s: f64,
    /// β: 2 from May to August, else 1.
    pub summer_factor: f64,
}

/// How a day's release is made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Regime {
    /// The release is the plan's decision, held all day, within the release curves.
    Controlled,
    /// The gate is fully open (the decision at or above the maximum release all day): the
    /// day's mean release is the Reservoir's, a function of the level where the episode of
    /// open days began, linearised as r̂ + ρ (h_entry − ĥ_entry).
    Open {
        /// The boundary (0 … N) where the episode began.
        entry: usize,
        /// r̂ [m³/s] at the linearisation level.
        release_m3s: f64,
        /// ρ [m³/s per m of entry level].
        sensitivity: f64,
    },
}

/// The entry of an episode of open days: where its linearisation was made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeEntry {
    /// The boundary (1 … N − 1; an episode from the start has its entry level fixed).
    pub entry: usize,
    /// ĥ \[m\].
    pub level_m: f64,
    /// |h − ĥ| ≤ radius \[m\]; ignored when pinned.
    pub radius_m: f64,
    /// h = ĥ exactly: the open days are then exactly the Reservoir's.
    pub pinned: bool,
}

/// Everything one program is built from.
#[derive(Debug, Clone, Copy)]
pub struct ProgramInput<'a> {
    /// h_0 \[m\].
    pub level_start_m: f64,
    /// Every day's data.
    pub days: &'a [DayData],
    /// Every day's regime.
    pub regimes: &'a [Regime],
    /// The episodes' entries.
    pub entries: &'a [EpisodeEntry],
    /// J's weights and thresholds.
    pub objective: &'a OperatingObjective,
    /// The thresholds of the objectives.
    pub thresholds: &'a Thresholds,
    /// The release curves.
    pub curves: &'a ReleaseCurves,
    /// The tangent points at the boundaries 0 … N: the previous program's levels (the first
    /// program's, those of the initial plan).
    pub tangent_at_m: &'a [f64],
    /// Clarabel's tolerances (gap and feasibility).
    pub tolerance: f64,
}

/// One program's solution.
#[derive(Debug, Clone, PartialEq)]
pub struct ProgramSolution {
    /// Every day's release r_d [m³/s].
    pub release_m3s: Vec<f64>,
    /// The levels at the boundaries 0 … N \[m\] (h_0 the start level).
    pub level_m: Vec<f64>,
    /// J at the solver's solution.
    pub objective: f64,
    /// −∂J/∂h of water added on each day, per metre of level.
    pub water_value_per_m: Vec<f64>,
    /// Clarabel's status, `Solved` or `AlmostSolved`.
    pub status: String,
    /// Clarabel's iterations.
    pub solver_iterations: u32,
    /// Wall time of setup and solve \[s\].
    pub solve_time_s: f64,
}

/// Rows under construction: triplets of A, b, in cone order.
struct Rows {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    b: Vec<f64>,
}

impl Rows {
    /// Appends the row Σ coef·x_col (+ s) = rhs.
    fn push(&mut self, terms: &[(usize, f64)], rhs: f64) {
        let row = self.b.len();
        for &(col, val) in terms {
            if val != 0.0 {
                self.rows.push(row);
                self.cols.push(col);
                self.vals.push(val);
            }
        }
        self.b.push(rhs);
    }

    /// Appends Σ coef·x_col + coef_e·h_e (+ s) = rhs; the start level h_0 is data, so for
    /// e = 0 its term moves to the right-hand side.
    fn push_with_level(
        &mut self,
        col: &Columns,
        terms: &[(usize, f64)],
        (e, coef): (usize, f64),
        rhs: f64,
        level_start_m: f64,
    ) {
        if e == 0 {
            self.push(terms, rhs - coef * level_start_m);
        } else {
            let mut all = terms.to_vec();
            all.push((col.level(e), coef));
            self.push(&all, rhs);
        }
    }
}

/// Column indices of the variables.
struct Columns {
    days: usize,
}

impl Columns {
    /// The level at boundary e ≥ 1.
    fn level(&self, e: usize) -> usize {
        e - 1
    }
    fn release(&self, d: usize) -> usize {
        self.days + d
    }
    fn deficit(&self, d: usize) -> usize {
        2 * self.days + d
    }
    fn flood(&self, d: usize) -> usize {
        3 * self.days + d
    }
    fn dry(&self, d: usize) -> usize {
        4 * self.days + d
    }
    fn terminal(&self) -> usize {
        5 * self.days
    }
    fn count(&self) -> usize {
        5 * self.days + 1
    }
}

/// Builds and solves the program.
pub fn solve_program(input: &ProgramInput) -> Result<ProgramSolution, BoundError> {
    let started = Instant::now();
    let n = input.days.len();
    let col = Columns { days: n };
    let g = SECONDS_PER_DAY * FLOW_UNIT_M3S / k::LAKE_AREA_M2;
    let mef = input.thresholds.environmental_flow_m3s;
    let spill = input.curves.free_spill_level_m - SPILL_GUARD_M;
    let h_flood = input.objective.flood_threshold_m(input.thresholds);
    let h_dry = input.objective.dry_threshold_m(input.thresholds);
    let mut rows = Rows {
        rows: Vec::new(),
        cols: Vec::new(),
        vals: Vec::new(),
        b: Vec::new(),
    };
    // Zero cone: mass balance, then the open days' releases and the pinned entries.
    for (d, day) in input.days.iter().enumerate() {
        let terms = [(col.level(d + 1), 1.0), (col.release(d), g)];
        let rhs = g * day.inflow_m3s / FLOW_UNIT_M3S;
        rows.push_with_level(&col, &terms, (d, -1.0), rhs, input.level_start_m);
    }
    for (d, regime) in input.regimes.iter().enumerate() {
        if let Regime::Open {
            entry,
            release_m3s,
            sensitivity,
        } = *regime
        {
            let linearised_at = input
                .entries
                .iter()
                .find(|e| e.entry == entry)
                .map_or(input.level_start_m, |e| e.level_m);
            // F r_d − ρ h_a = r̂ − ρ ĥ_a
            let terms = [(col.release(d), FLOW_UNIT_M3S)];
            let rhs = release_m3s - sensitivity * linearised_at;
            rows.push_with_level(
                &col,
                &terms,
                (entry, -sensitivity),
                rhs,
                input.level_start_m,
            );
        }
    }
    for entry in input.entries.iter().filter(|e| e.pinned && e.entry > 0) {
        rows.push(&[(col.level(entry.entry), 1.0)], entry.level_m);
    }
    let zero_rows = rows.b.len();

    // Nonnegative cone: Σ coef·x ≤ rhs.
    for (d, day) in input.days.iter().enumerate() {
        if input.regimes[d] == Regime::Controlled {
            let r = col.release(d);
            rows.push(&[(r, -1.0)], -mef / FLOW_UNIT_M3S);
            for e in [d, d + 1] {
                if e == 0 {
                    let top = input.curves.max_release_m3s(input.level_start_m);
                    rows.push(&[(r, 1.0)], top / FLOW_UNIT_M3S);
                    continue;
                }
                for line in inner_lines(input.curves, input.tangent_at_m[e]) {
                    // F r − a h ≤ c
                    rows.push(
                        &[(r, FLOW_UNIT_M3S), (col.level(e), -line.slope)],
                        line.intercept,
                    );
                }
            }
            rows.push(&[(col.level(d + 1), 1.0)], spill);
            if d > 0 && input.regimes[d - 1] != Regime::Controlled {
                rows.push(&[(col.level(d), 1.0)], spill);
            }
        }
        // t ≥ β (w + MEF − F r)/D, t ≥ 0.
        let beta = day.summer_factor;
        rows.push(
            &[
                (col.deficit(d), -1.0),
                (col.release(d), -beta * FLOW_UNIT_M3S / DEFICIT_UNIT_M3S),
            ],
            -beta * (day.demand_m3s + mef) / DEFICIT_UNIT_M3S,
        );
        rows.push(&[(col.deficit(d), -1.0)], 0.0);
        rows.push(&[(col.level(d + 1), 1.0), (col.flood(d), -1.0)], h_flood);
        rows.push(&[(col.flood(d), -1.0)], 0.0);
        rows.push(&[(col.level(d + 1), -1.0), (col.dry(d), -1.0)], -h_dry);
        rows.push(&[(col.dry(d), -1.0)], 0.0);
    }
    for entry in input.entries.iter().filter(|e| !e.pinned && e.entry > 0) {
        let h = col.level(entry.entry);
        rows.push(&[(h, 1.0)], entry.level_m + entry.radius_m);
        rows.push(&[(h, -1.0)], -(entry.level_m - entry.radius_m));
    }
    rows.push(
        &[(col.level(n), -1.0), (col.terminal(), -1.0)],
        -input.objective.terminal_level_m,
    );
    rows.push(&[(col.terminal(), -1.0)], 0.0);

    let m = rows.b.len();
    let count = col.count();
    let a = CscMatrix::new_from_triplets(m, count, rows.rows, rows.cols, rows.vals);
    let objective = input.objective;
    let p_diagonal =
        2.0 * objective.deficit_weight * DEFICIT_UNIT_M3S * DEFICIT_UNIT_M3S / COST_UNIT;
    let deficit_columns: Vec<usize> = (0..n).map(|d| col.deficit(d)).collect();
    let p = CscMatrix::new_from_triplets(
        count,
        count,
        deficit_columns.clone(),
        deficit_columns,
        vec![p_diagonal; n],
    );
    let mut q = vec![0.0; count];
    for d in 0..n {
        q[col.flood(d)] = objective.flood_weight / COST_UNIT;
        q[col.dry(d)] = objective.dry_weight / COST_UNIT;
    }
    q[col.terminal()] = n as f64 * objective.terminal_weight / COST_UNIT;
    let cones = [
        SupportedConeT::ZeroConeT(zero_rows),
        SupportedConeT::NonnegativeConeT(m - zero_rows),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(500)
        .tol_gap_abs(input.tolerance)
        .tol_gap_rel(input.tolerance)
        .tol_feas(input.tolerance)
        .build()
        .map_err(|e| BoundError::Solver(format!("Clarabel settings: {e}")))?;
    let solved = catch_unwind(AssertUnwindSafe(|| {
        let mut solver = DefaultSolver::new(&p, &q, &a, &rows.b, &cones, settings)
            .map_err(|e| format!("Clarabel setup: {e}"))?;
        solver.solve();
        Ok::<_, String>(solver.solution)
    }))
    .map_err(|_| BoundError::Solver("Clarabel panicked".into()))?
    .map_err(BoundError::Solver)?;
    match solved.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            return Err(BoundError::Infeasible(
                "no plan keeps the lake within the release curves and below the free-spill \
                 level on its controlled days"
                    .into(),
            ))
        }
        other => return Err(BoundError::Solver(format!("Clarabel stopped: {other:?}"))),
    }
    let x = &solved.x;
    if x.iter().any(|v| !v.is_finite()) {
        return Err(BoundError::Solver(
            "Clarabel returned a non-finite solution".into(),
        ));
    }
    let mut level_m = vec![input.level_start_m];
    level_m.extend((1..=n).map(|e| x[col.level(e)]));
    let scale = COST_UNIT / n as f64;
    Ok(ProgramSolution {
        release_m3s: (0..n).map(|d| x[col.release(d)] * FLOW_UNIT_M3S).collect(),
        level_m,
        objective: solved.obj_val * scale,
        water_value_per_m: solved.z[..n].iter().map(|z| z * scale).collect(),
        status: format!("{:?}", solved.status),
        solver_iterations: solved.iterations,
        solve_time_s: started.elapsed().as_secs_f64(),
    })
}
