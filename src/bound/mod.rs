//! The perfect-foresight bound: the whole window's best release plan with the true inflow,
//! an offline convex program at daily resolution solved with Clarabel, checked by replaying
//! the plan through the Reservoir's own dynamics hour by hour (docs/bound.md).
//!
//! # The program
//! A window of N days of the record, each day's inflow q_d its daily mean held for 24 hours
//! (as the Reservoir and the Polimi simulator hold it). On a *controlled* day the plan's
//! decision r_d is held all day, and the plan keeps the Reservoir from ever clipping it:
//!
//! - MEF ≤ r_d ≤ max_release(h) and h ≤ 1.25 m (the free-spill level) at every instant of
//!   the day, so that the Reservoir's release r = min(max_release(h), max(min_release(h), u))
//!   is r_d in every hourly sub-step;
//! - then the level is linear in time within the day, h(t) = h_d + (t/1 day)(h_{d+1} − h_d),
//!   because inflow and release are constant; a constraint that holds at both ends of the day
//!   holds at every instant of it when it is a bound on a monotone function of h:
//!   max_release is non-decreasing in h, so its minimum over the day is at the lower end,
//!   and "h ≤ 1.25 m" holds on a segment if at its ends. The daily program with endpoint
//!   constraints is thus *exact* for the hourly replay: every end-of-hour level the Reservoir
//!   computes lies on the day's line, and every hour releases r_d.
//! - max_release is convex above −0.40 m (the rating curve), so `r ≤ max_release(h)` is not a
//!   convex set; at each end of each day it is replaced by `r ≤ a h + c` for two lines under
//!   the curve ([`curves::inner_lines`]): the linear branch (the curve itself below −0.40 m)
//!   and the rating curve's tangent at a tangent point ĥ. A tangent of a convex curve lies
//!   below it, so every program's plan is one the Reservoir makes (an inner approximation),
//!   tight at ĥ and about 35 m³/s·(h − ĥ)²/m² below the curve elsewhere.
//! - a short sequence of programs moves the tangent points to the plan (the convex–concave
//!   procedure): the first program's points are the levels of a feasible initial plan (every
//!   day the largest release the regime allows, which is also how open days are found,
//!   below); each next program's points are the previous program's levels. The previous
//!   plan is feasible for the next program (its tangents touch the curve at the previous
//!   levels), so J never rises along the sequence; it stops when J falls by less than
//!   [`BoundSettings::tolerance`] (relative) or after [`BoundSettings::max_programs`].
//! - the forced spill above 1.25 m (min_release = max_release = the rating curve) is a
//!   disjunction no convex set inside the feasible region captures without forcing large
//!   releases at every level (a convex function through the rating curve above 1.25 m lies
//!   above its tangent at 1.25 m, about 157 m³/s at 0 m). So a controlled day stays at or
//!   below 1.25 m − [`problem::SPILL_GUARD_M`], and the days on which it cannot are *open*
//!   days, below.
//!
//! The objective is J of [`crate::objectives`] (flood exceedance, Polimi squared deficit, dry
//! depth, terminal shortfall, all on end-of-day levels), convex in (h, r) since r_d ≥ MEF
//! makes the deficit (w + MEF − r)₊.
//!
//! # Open days
//! The initial plan goes day by day releasing the most a controlled day allows (the largest
//! r with r ≤ max_release at both ends; below −0.3 m it holds the level instead). A day on
//! which that plan would start or end within [`BoundSettings::episode_guard_m`] of 1.25 m is
//! an open day: the decision there is at or above max_release all day, so the Reservoir
//! releases max_release(h) hour by hour whatever the level (the forced spill included). An
//! open day's mean release is the Reservoir's, a function of the level where its episode
//! (run of open days) began, linearised (central difference) around the previous program's
//! entry level within a trust region that halves every program; a last program pins the
//! entry levels, so the open days are exactly the Reservoir's. Making a day open is a
//! restriction (the plan could perhaps do better there), chosen because no convex set
//! describes the forced spill. None of the 13 test years has an open day at the defaults;
//! the autumn of 2002 has.
//!
//! # The claim and the replay
//! The plan's own trajectory (controlled days by the daily mass balance, hourly levels on the
//! day's line; open days by the Reservoir fully open from the planned entry level) gives the
//! claimed J. [`run`] replays the decisions through [`crate::models::Reservoir::advance`]
//! (24 hourly sub-steps a day) and requires the replayed J to equal the claimed one to
//! [`BoundSettings::replay_tolerance`] (relative). The mass balance's multipliers of the last
//! program are the marginal value of water on each day.

pub mod baselines;
pub mod cli;
pub mod curves;
pub mod episodes;
pub mod problem;
pub mod replay;
pub mod window;

use serde::Serialize;

use crate::constants as k;
use crate::controller::DayOfYearTable;
use crate::objectives::{
    lake_objectives, LakeObjectives, OperatingCost, OperatingObjective, Thresholds, Trajectory,
    HOURS_PER_DAY,
};
use crate::time::SECONDS_PER_DAY;
use curves::ReleaseCurves;
use episodes::{initial_plan, open_episode, open_regimes, Episode};
use problem::{solve_program, DayData, EpisodeEntry, ProgramInput, ProgramSolution, Regime};
use replay::{check_replay, simulate, ReplayCheck};
use window::Window;

/// Why a bound could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BoundError {
    /// Bad input: a window the record does not cover, a bad weight, a start level the plan
    /// cannot start from.
    #[error("{0}")]
    Input(String),
    /// No plan satisfies the program's constraints.
    #[error("infeasible: {0}")]
    Infeasible(String),
    /// Clarabel failed.
    #[error("solver: {0}")]
    Solver(String),
    /// The replay failed or disagrees with the plan.
    #[error("replay: {0}")]
    Replay(String),
}

impl BoundError {
    /// Exit status 2 (bad input) rather than 1.
    pub fn is_bad_input(&self) -> bool {
        matches!(self, BoundError::Input(_))
    }
}

/// A decision at or above the maximum release at every level the Reservoir simulates (the
/// rating curve at 10 m is about 5 450 m³/s): the gate fully open.
pub const FULLY_OPEN_DECISION_M3S: f64 = 1e5;

/// How far above the day's largest maximum release an open day's decision is [m³/s].
const OPEN_DECISION_MARGIN_M3S: f64 = 1.0;

/// The settings of the sequence of programs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoundSettings {
    /// The most programs solved (default 40).
    pub max_programs: usize,
    /// Stop when J falls by less than this fraction (default 1e-8).
    pub tolerance: f64,
    /// Clarabel's gap and feasibility tolerances (default 1e-9).
    pub solver_tolerance: f64,
    /// The replay must give the claimed J to this fraction (default 1e-6).
    pub replay_tolerance: f64,
    /// A day is open when the initial plan would come this close to the free-spill level
    /// \[m\] (default 0.01).
    pub episode_guard_m: f64,
    /// The first trust radius of an episode's entry level \[m\] (default 0.25), halved every
    /// program.
    pub entry_radius_m: f64,
}

impl Default for BoundSettings {
    fn default() -> Self {
        BoundSettings {
            max_programs: 40,
            tolerance: 1e-8,
            solver_tolerance: 1e-9,
            replay_tolerance: 1e-6,
            episode_guard_m: 0.01,
            entry_radius_m: 0.25,
        }
    }
}

impl BoundSettings {
    /// Every setting in range, naming the bad one.
    pub fn check(&self) -> Result<(), BoundError> {
        let bad = |name: &str, value: f64, rule: &str| {
            Err(BoundError::Input(format!("{name} = {value}: {rule}")))
        };
        if !(1..=1000).contains(&self.max_programs) {
            return bad(
                "max_programs",
                self.max_programs as f64,
                "must be in 1..=1000",
            );
        }
        for (name, value) in [
            ("tolerance", self.tolerance),
            ("solver_tolerance", self.solver_tolerance),
            ("replay_tolerance", self.replay_tolerance),
        ] {
            if !(value.is_finite() && value > 0.0 && value < 1.0) {
                return bad(name, value, "must be in (0, 1)");
            }
        }
        if !(self.episode_guard_m.is_finite() && (0.0..=1.0).contains(&self.episode_guard_m)) {
            return bad("episode_guard", self.episode_guard_m, "must be in [0, 1] m");
        }
        if !(self.entry_radius_m.is_finite() && self.entry_radius_m > 0.0) {
            return bad("entry_radius", self.entry_radius_m, "must be > 0 m");
        }
        Ok(())
    }
}

/// How a day's release is made, for the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DayRegime {
    /// The plan's release, held all day within the curves.
    Controlled,
    /// The gate fully open.
    Open,
}

/// One program of the sequence.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProgramLog {
    /// J at the program's solution.
    pub objective: f64,
    /// Clarabel's status.
    pub status: String,
    /// Clarabel's iterations.
    pub solver_iterations: u32,
    /// Setup and solve \[s\].
    pub solve_time_s: f64,
    /// The largest change of a level from the program's tangent points \[m\].
    pub max_level_change_m: f64,
}

/// The plan and what it claims.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundPlan {
    /// Every day's decision [m³/s] (on open days, 1 m³/s above the day's largest maximum
    /// release).
    pub decision_m3s: Vec<f64>,
    /// Every day's regime.
    pub regime: Vec<DayRegime>,
    /// The plan's own trajectory.
    pub claimed: Trajectory,
    /// The last program's marginal value of water, J per metre of level added on each day.
    pub water_value_per_m: Vec<f64>,
    /// J at the last program's solution (Clarabel's objective).
    pub solver_objective: f64,
    /// The levels at the boundaries 0 … N where the last program's tangents were taken (the
    /// previous program's levels).
    pub tangent_levels_m: Vec<f64>,
    /// Every program solved.
    pub programs: Vec<ProgramLog>,
    /// Whether J stopped falling before `max_programs`.
    pub converged: bool,
}

/// A bound on one window for one objective, replayed.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundRun {
    /// The plan.
    pub plan: BoundPlan,
    /// J's terms on the plan's own trajectory.
    pub claimed_cost: OperatingCost,
    /// J's terms on the replay.
    pub replayed_cost: OperatingCost,
    /// The replay's agreement with the claim.
    pub replay_check: ReplayCheck,
    /// The Reservoir's trajectory under the plan.
    pub replayed: Trajectory,
    /// The lake's objectives on the replay.
    pub lake: LakeObjectives,
}

/// The plan's trajectory and decisions from the last program's releases: controlled days by
/// the daily mass balance (hourly levels on the day's line), open days by the Reservoir fully
/// open from the level the plan reaches at the episode's start.
fn claimed_trajectory(
    window: &Window,
    episodes: &[Episode],
    release_m3s: &[f64],
    curves: &ReleaseCurves,
) -> Result<(Trajectory, Vec<f64>), BoundError> {
    let n = window.days();
    let mut level = window.level_start_m;
    let mut hourly = Vec::with_capacity(HOURS_PER_DAY * n);
    let mut releases = Vec::with_capacity(n);
    let mut decisions = Vec::with_capacity(n);
    let mut d = 0;
    while d < n {
        if let Some(&episode) = episodes.iter().find(|e| e.first == d) {
            let open = open_episode(window, episode, level)?;
            for i in 0..=episode.last - episode.first {
                let hours = &open.level_end_of_hour_m[HOURS_PER_DAY * i..HOURS_PER_DAY * (i + 1)];
                // The levels at the start of the day's hours: its start and all but its end.
                let day_start = hourly.last().copied().unwrap_or(window.level_start_m);
                let highest = std::iter::once(day_start)
                    .chain(hours[..HOURS_PER_DAY - 1].iter().copied())
                    .fold(f64::NEG_INFINITY, f64::max);
                // 1 m³/s above the day's largest maximum release, so that the replay's last
                // digits cannot make the decision, rather than the curve, the binding side.
                decisions.push(curves.max_release_m3s(highest) + OPEN_DECISION_MARGIN_M3S);
                releases.push(open.release_mean_m3s[i]);
                hourly.extend_from_slice(hours);
            }
            level = *hourly.last().unwrap_or(&level);
            d = episode.last + 1;
            continue;
        }
        let r = release_m3s[d];
        let next = level + SECONDS_PER_DAY * (window.inflow_m3s[d] - r) / k::LAKE_AREA_M2;
        hourly.extend(
            (1..=HOURS_PER_DAY).map(|i| level + (next - level) * i as f64 / HOURS_PER_DAY as f64),
        );
        releases.push(r);
        decisions.push(r);
        level = next;
        d += 1;
    }
    Ok((
        Trajectory {
            start: window.start,
            level_start_m: window.level_start_m,
            level_end_of_hour_m: hourly,
            release_mean_m3s: releases,
        },
        decisions,
    ))
}

/// Solves the sequence of programs for `window` under `objective`.
pub fn plan(
    window: &Window,
    demand: &DayOfYearTable,
    thresholds: &Thresholds,
    objective: &OperatingObjective,
    settings: &BoundSettings,
) -> Result<BoundPlan, BoundError> {
    settings.check()?;
    objective.check().map_err(BoundError::Input)?;
    let curves = ReleaseCurves::default();
    let lowest = curves.lowest_controlled_level_m();
    if window.level_start_m < lowest {
        return Err(BoundError::Input(format!(
            "the start level {} m is below {lowest:.4} m, where the maximum release falls under \
             the environmental flow and the release is no longer a decision",
            window.level_start_m
        )));
    }
    let days: Vec<DayData> = window.day_data(demand);
    let n = days.len();
    let (initial, runs) = initial_plan(window, &curves, settings.episode_guard_m)?;
    let mut entries: Vec<EpisodeEntry> = runs
        .iter()
        .filter(|e| e.first > 0)
        .map(|e| EpisodeEntry {
            entry: e.first,
            level_m: initial[e.first],
            radius_m: settings.entry_radius_m,
            pinned: false,
        })
        .collect();
    let entry_level = |entries: &[EpisodeEntry], episode: &Episode| {
        entries
            .iter()
            .find(|e| e.entry == episode.first)
            .map_or(window.level_start_m, |e| e.level_m)
    };
    let solve = |entries: &[EpisodeEntry], tangent_at: &[f64]| {
        let mut regimes = vec![Regime::Controlled; n];
        for episode in &runs {
            open_regimes(
                window,
                *episode,
                entry_level(entries, episode),
                &mut regimes,
            )?;
        }
        solve_program(&ProgramInput {
            level_start_m: window.level_start_m,
            days: &days,
            regimes: &regimes,
            entries,
            objective,
            thresholds,
            curves: &curves,
            tangent_at_m: tangent_at,
            tolerance: settings.solver_tolerance,
        })
    };
    let mut programs = Vec::new();
    let mut log = |solution: &ProgramSolution, previous: &[f64]| {
        let change = previous
            .iter()
            .zip(&solution.level_m)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        programs.push(ProgramLog {
            objective: solution.objective,
            status: solution.status.clone(),
            solver_iterations: solution.solver_iterations,
            solve_time_s: solution.solve_time_s,
            max_level_change_m: change,
        });
    };
    let mut iterate = initial;
    let mut solution = solve(&entries, &iterate)?;
    log(&solution, &iterate);
    let mut converged = false;
    for _ in 1..settings.max_programs {
        let previous = solution.objective;
        let entry_moves = entries
            .iter()
            .map(|e| (solution.level_m[e.entry] - e.level_m).abs())
            .fold(0.0, f64::max);
        for entry in &mut entries {
            entry.level_m = solution.level_m[entry.entry];
            entry.radius_m = (entry.radius_m / 2.0).max(1e-9);
        }
        iterate = solution.level_m.clone();
        let next = solve(&entries, &iterate)?;
        log(&next, &iterate);
        let fall = previous - next.objective;
        solution = next;
        if fall.abs() <= settings.tolerance * previous.abs().max(1.0) && entry_moves <= 1e-7 {
            converged = true;
            break;
        }
    }
    if !entries.is_empty() {
        // The last program pins every episode's entry, so its open days are the Reservoir's.
        for entry in &mut entries {
            entry.level_m = solution.level_m[entry.entry];
            entry.pinned = true;
        }
        iterate = solution.level_m.clone();
        let pinned = solve(&entries, &iterate)?;
        log(&pinned, &iterate);
        solution = pinned;
    }
    let (claimed, decision_m3s) =
        claimed_trajectory(window, &runs, &solution.release_m3s, &curves)?;
    let regime = (0..n)
        .map(|d| {
            if runs.iter().any(|e| (e.first..=e.last).contains(&d)) {
                DayRegime::Open
            } else {
                DayRegime::Controlled
            }
        })
        .collect();
    Ok(BoundPlan {
        decision_m3s,
        regime,
        claimed,
        water_value_per_m: solution.water_value_per_m,
        solver_objective: solution.objective,
        tangent_levels_m: iterate,
        programs,
        converged,
    })
}

/// [`plan`], then the replay through the Reservoir and its check.
pub fn run(
    window: &Window,
    demand: &DayOfYearTable,
    thresholds: &Thresholds,
    objective: &OperatingObjective,
    settings: &BoundSettings,
) -> Result<BoundRun, BoundError> {
    let plan = plan(window, demand, thresholds, objective, settings)?;
    let replayed = simulate(window, |state| plan.decision_m3s[state.day])?;
    let (replay_check, claimed_cost, replayed_cost) = check_replay(
        &plan.claimed,
        &replayed,
        demand,
        thresholds,
        objective,
        settings.replay_tolerance,
    )?;
    let lake = lake_objectives(&replayed, demand, thresholds)
        .map_err(|e| BoundError::Replay(e.to_string()))?;
    Ok(BoundRun {
        plan,
        claimed_cost,
        replayed_cost,
        replay_check,
        replayed,
        lake,
    })
}
