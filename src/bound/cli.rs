//! `lario bound`: the perfect-foresight bound on windows of the record, beside the historical
//! regulation and the `sop` rule evaluated with the same objective (docs/bound.md).
//!
//! One window (`--start`, `--days`) or full calendar years (`--years test` or a list), one
//! flood weight or a sweep (`--flood-weights`, one bound per weight: the Pareto front of flood
//! days against squared deficit). The summary is JSON (`--out` or standard output); the daily
//! plans, with the baselines' days beside them, go to `--csv`.

use std::fmt::Write as _;
use std::path::PathBuf;

use chrono::NaiveDate;
use serde::Serialize;

use super::baselines;
use super::curves::ReleaseCurves;
use super::window::{Window, MAX_WINDOW_DAYS};
use super::{run, BoundError, BoundRun, BoundSettings, DayRegime, ProgramLog};
use crate::constants::RECORD_TEST_YEARS;
use crate::controller::sop::{SopRule, DEFAULT_MARGIN_M};
use crate::controller::DayOfYearTable;
use crate::data::{data_available, data_dir, load_demand, LakeRecord};
use crate::objectives::{
    defaults, lake_objectives, operating_cost, LakeObjectives, OperatingCost, OperatingObjective,
    Thresholds, Trajectory,
};

/// The most flood weights one sweep may hold.
pub const MAX_SWEEP_WEIGHTS: usize = 64;

/// The arguments of `lario bound`.
#[derive(Debug, Clone, clap::Args)]
pub struct BoundArgs {
    /// First day of the window, YYYY-MM-DD (with --days).
    #[arg(long, requires = "days")]
    pub start: Option<String>,
    /// Days of the window (with --start).
    #[arg(long, requires = "start")]
    pub days: Option<usize>,
    /// Full calendar years instead of a window: `test` (the record's 13 test years) or a comma
    /// list of years.
    #[arg(long, conflicts_with_all = ["start", "days", "level_start"])]
    pub years: Option<String>,
    /// Start level \[m\] (default: the record's level on the first day).
    #[arg(long, allow_negative_numbers = true)]
    pub level_start: Option<f64>,
    /// Flood weight w_f, per m of mean daily exceedance.
    #[arg(long, default_value_t = defaults::FLOOD_WEIGHT, allow_negative_numbers = true)]
    pub flood_weight: f64,
    /// A comma list of flood weights, one bound each (a Pareto sweep); replaces --flood-weight.
    #[arg(long)]
    pub flood_weights: Option<String>,
    /// Deficit weight w_i, per (m³/s)² of squared deficit.
    #[arg(long, default_value_t = defaults::DEFICIT_WEIGHT, allow_negative_numbers = true)]
    pub deficit_weight: f64,
    /// Dry weight w_dry, per m of mean daily depth below the dry level.
    #[arg(long, default_value_t = defaults::DRY_WEIGHT, allow_negative_numbers = true)]
    pub dry_weight: f64,
    /// Terminal weight w_T, per m of end level below --terminal-level.
    #[arg(long, default_value_t = defaults::TERMINAL_WEIGHT, allow_negative_numbers = true)]
    pub terminal_weight: f64,
    /// Terminal target level \[m\] (default: the window's start level).
    #[arg(long, allow_negative_numbers = true)]
    pub terminal_level: Option<f64>,
    /// The surrogate thresholds' margin inside [h_D, h_flo] \[m\].
    #[arg(long, default_value_t = defaults::MARGIN_M, allow_negative_numbers = true)]
    pub margin: f64,
    /// The sop rule's margin above the dry level \[m\].
    #[arg(long, default_value_t = DEFAULT_MARGIN_M, allow_negative_numbers = true)]
    pub sop_margin: f64,
    /// The most programs in the sequence.
    #[arg(long, default_value_t = BoundSettings::default().max_programs)]
    pub max_programs: usize,
    /// The daily plans and baselines as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Summary JSON file (standard output if absent).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress lines on standard error.
    #[arg(long)]
    pub quiet: bool,
}

/// One day of a plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanDay {
    /// The day, YYYY-MM-DD.
    pub date: String,
    /// Controlled or open.
    pub regime: DayRegime,
    /// The day's inflow [m³/s].
    pub inflow_m3s: f64,
    /// The day's demand w [m³/s].
    pub demand_m3s: f64,
    /// The plan's decision [m³/s].
    pub decision_m3s: f64,
    /// The replay's mean release [m³/s].
    pub release_m3s: f64,
    /// The replay's end-of-day level \[m\].
    pub level_end_m: f64,
    /// The marginal value of water added on the day, J per metre of level.
    pub water_value_per_m: f64,
    /// The level at the day's end where the last program's own tangent was taken \[m\].
    pub tangent_level_m: f64,
}

/// The baselines' J under one objective.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BaselineCosts {
    /// The historical regulation.
    pub historical: OperatingCost,
    /// The sop rule.
    pub sop: OperatingCost,
}

/// One bound: one window, one objective.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunOutput {
    /// The objective.
    pub objective: OperatingObjective,
    /// Whether J stopped falling before the last program.
    pub converged: bool,
    /// Every program of the sequence.
    pub programs: Vec<ProgramLog>,
    /// Clarabel's J at the last program's solution.
    pub solver_objective: f64,
    /// J's terms on the plan's own trajectory.
    pub claimed: OperatingCost,
    /// J's terms on the replay.
    pub replayed: OperatingCost,
    /// The replay check.
    pub replay_check: super::replay::ReplayCheck,
    /// The lake's objectives on the replay.
    pub lake: LakeObjectives,
    /// The baselines under the same objective.
    pub baselines: BaselineCosts,
    /// Days with the gate fully open.
    pub open_days: usize,
    /// The plan, day by day.
    pub plan: Vec<PlanDay>,
}

/// One window with its baselines and its bounds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowOutput {
    /// The first day, YYYY-MM-DD.
    pub start: String,
    /// Days.
    pub days: usize,
    /// The start level \[m\].
    pub level_start_m: f64,
    /// The historical regulation's objectives (the record's release through the Reservoir).
    pub historical: LakeObjectives,
    /// The sop rule's objectives.
    pub sop: LakeObjectives,
    /// One bound per flood weight.
    pub runs: Vec<RunOutput>,
}

/// The means over the windows of one flood weight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SummaryRow {
    /// w_f.
    pub flood_weight: f64,
    /// Bound: flood days per year, mean over the windows.
    pub bound_flood_days_per_year: f64,
    /// Bound: squared deficit, mean over the windows.
    pub bound_squared_deficit: f64,
    /// Bound: dry hours, mean over the windows.
    pub bound_dry_hours: f64,
    /// Bound: J, mean.
    pub bound_objective: f64,
    /// Historical: J under the same objective, mean.
    pub historical_objective: f64,
    /// sop: J under the same objective, mean.
    pub sop_objective: f64,
}

/// What `lario bound` writes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoundOutput {
    /// The sequence's settings.
    pub settings: BoundSettings,
    /// The sop rule.
    pub sop_rule: SopRule,
    /// The historical regulation's means over the windows: flood days per year, squared
    /// deficit, dry hours.
    pub historical_means: [f64; 3],
    /// The sop rule's means, as `historical_means`.
    pub sop_means: [f64; 3],
    /// One row per flood weight.
    pub summary: Vec<SummaryRow>,
    /// Every window.
    pub windows: Vec<WindowOutput>,
}

/// The JSON and the files to write.
#[derive(Debug, Clone)]
pub struct CliOutput {
    /// The summary.
    pub json: BoundOutput,
    /// (path, content) of each file: the CSV.
    pub files: Vec<(PathBuf, String)>,
}

fn input(message: String) -> BoundError {
    BoundError::Input(message)
}

/// The windows of the arguments: (start, days, start level).
fn windows_of(args: &BoundArgs) -> Result<Vec<(NaiveDate, usize, Option<f64>)>, BoundError> {
    if let Some(years) = &args.years {
        let years: Vec<i32> = if years.trim() == "test" {
            RECORD_TEST_YEARS.to_vec()
        } else {
            years
                .split(',')
                .map(|y| {
                    y.trim()
                        .parse()
                        .map_err(|_| input(format!("--years: {y:?} is not a year (or use test)")))
                })
                .collect::<Result<_, _>>()?
        };
        return years
            .into_iter()
            .map(|year| {
                let first = NaiveDate::from_ymd_opt(year, 1, 1)
                    .ok_or_else(|| input(format!("--years: {year} is not a year")))?;
                let next = NaiveDate::from_ymd_opt(year + 1, 1, 1)
                    .ok_or_else(|| input(format!("--years: {year} is not a year")))?;
                Ok((first, (next - first).num_days() as usize, None))
            })
            .collect();
    }
    match (&args.start, args.days) {
        (Some(start), Some(days)) => {
            let date = NaiveDate::parse_from_str(start.trim(), "%Y-%m-%d")
                .map_err(|_| input(format!("--start {start:?} is not a date YYYY-MM-DD")))?;
            if days == 0 || days > MAX_WINDOW_DAYS {
                return Err(input(format!(
                    "--days {days} is not in 1..={MAX_WINDOW_DAYS}"
                )));
            }
            Ok(vec![(date, days, args.level_start)])
        }
        _ => Err(input("give --start and --days, or --years".into())),
    }
}

/// The flood weights of the arguments.
fn flood_weights(args: &BoundArgs) -> Result<Vec<f64>, BoundError> {
    let Some(list) = &args.flood_weights else {
        return Ok(vec![args.flood_weight]);
    };
    let weights: Vec<f64> = list
        .split(',')
        .map(|w| {
            w.trim()
                .parse::<f64>()
                .map_err(|_| input(format!("--flood-weights: {w:?} is not a number")))
        })
        .collect::<Result<_, _>>()?;
    if weights.is_empty() || weights.len() > MAX_SWEEP_WEIGHTS {
        return Err(input(format!(
            "--flood-weights: {} weights, expected 1 to {MAX_SWEEP_WEIGHTS}",
            weights.len()
        )));
    }
    Ok(weights)
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, count) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if count == 0 {
        f64::NAN
    } else {
        sum / count as f64
    }
}

/// The plan's days for the output.
fn plan_days(window: &Window, demand: &DayOfYearTable, run: &BoundRun) -> Vec<PlanDay> {
    (0..window.days())
        .map(|d| PlanDay {
            date: window.date(d).to_string(),
            regime: run.plan.regime[d],
            inflow_m3s: window.inflow_m3s[d],
            demand_m3s: window.demand_m3s(demand, d),
            decision_m3s: run.plan.decision_m3s[d],
            release_m3s: run.replayed.release_mean_m3s[d],
            level_end_m: run.replayed.level_end_of_day_m(d),
            water_value_per_m: run.plan.water_value_per_m[d],
            tangent_level_m: run.plan.tangent_levels_m[d + 1],
        })
        .collect()
}

/// Runs `lario bound`.
pub fn run_cli(args: &BoundArgs) -> Result<CliOutput, BoundError> {
    let windows = windows_of(args)?;
    let weights = flood_weights(args)?;
    let settings = BoundSettings {
        max_programs: args.max_programs,
        ..BoundSettings::default()
    };
    settings.check()?;
    let rule = SopRule {
        margin_m: args.sop_margin,
        ..SopRule::default()
    };
    rule.check().map_err(input)?;
    let dir = data_dir();
    if !data_available(&dir) {
        return Err(input(format!(
            "no Lake Como record at {} (set LARIO_DATA)",
            dir.display()
        )));
    }
    let record = LakeRecord::load(&dir).map_err(|e| input(e.to_string()))?;
    let demand = DayOfYearTable::new(
        "comoDemand.txt",
        load_demand(&dir).map_err(|e| input(e.to_string()))?,
    )
    .map_err(|e| input(e.to_string()))?;
    let thresholds = Thresholds::default();
    let curves = ReleaseCurves::default();
    let mut outputs = Vec::with_capacity(windows.len());
    let mut csv = String::from(
        "window_start,flood_weight,date,regime,inflow_m3s,demand_m3s,decision_m3s,release_m3s,\
         level_end_m,water_value_per_m,historical_release_m3s,historical_level_end_m,\
         sop_release_m3s,sop_level_end_m,observed_level_m\n",
    );
    for (start, days, level_start) in windows {
        let window = Window::from_record(&record, start, days, level_start)?;
        let historical = baselines::historical(&window)?;
        let sop = baselines::sop(&window, &demand, &rule, &curves)?;
        let score = |t: &Trajectory| {
            lake_objectives(t, &demand, &thresholds).map_err(|e| BoundError::Replay(e.to_string()))
        };
        let mut runs = Vec::with_capacity(weights.len());
        for &flood_weight in &weights {
            let objective = OperatingObjective {
                flood_weight,
                deficit_weight: args.deficit_weight,
                dry_weight: args.dry_weight,
                terminal_weight: args.terminal_weight,
                terminal_level_m: args.terminal_level.unwrap_or(window.level_start_m),
                margin_m: args.margin,
            };
            objective.check().map_err(input)?;
            let bound = run(&window, &demand, &thresholds, &objective, &settings)?;
            if !args.quiet {
                eprintln!(
                    "lario bound: {start} ({days} days), flood weight {flood_weight:e}: J = {:.6} \
                     ({} programs), replay relative difference {:.1e}",
                    bound.replay_check.replayed_objective,
                    bound.plan.programs.len(),
                    bound.replay_check.relative_difference
                );
            }
            if !bound.replay_check.passed {
                return Err(BoundError::Replay(format!(
                    "{start} ({days} days), flood weight {flood_weight}: the replay gives J = {} \
                     against the claimed {} (relative difference {:e} > {:e})",
                    bound.replay_check.replayed_objective,
                    bound.replay_check.claimed_objective,
                    bound.replay_check.relative_difference,
                    bound.replay_check.tolerance
                )));
            }
            let cost = |t: &Trajectory| {
                operating_cost(t, &demand, &thresholds, &objective)
                    .map_err(|e| BoundError::Replay(e.to_string()))
            };
            let baselines = BaselineCosts {
                historical: cost(&historical)?,
                sop: cost(&sop)?,
            };
            let plan = plan_days(&window, &demand, &bound);
            for (d, day) in plan.iter().enumerate() {
                let _ = writeln!(
                    csv,
                    "{start},{flood_weight},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                    day.date,
                    match day.regime {
                        DayRegime::Controlled => "controlled",
                        DayRegime::Open => "open",
                    },
                    day.inflow_m3s,
                    day.demand_m3s,
                    day.decision_m3s,
                    day.release_m3s,
                    day.level_end_m,
                    day.water_value_per_m,
                    historical.release_mean_m3s[d],
                    historical.level_end_of_day_m(d),
                    sop.release_mean_m3s[d],
                    sop.level_end_of_day_m(d),
                    window.observed_level_m[d],
                );
            }
            runs.push(RunOutput {
                objective,
                converged: bound.plan.converged,
                programs: bound.plan.programs.clone(),
                solver_objective: bound.plan.solver_objective,
                claimed: bound.claimed_cost,
                replayed: bound.replayed_cost,
                replay_check: bound.replay_check,
                lake: bound.lake.clone(),
                baselines,
                open_days: bound
                    .plan
                    .regime
                    .iter()
                    .filter(|r| **r == DayRegime::Open)
                    .count(),
                plan,
            });
        }
        outputs.push(WindowOutput {
            start: start.to_string(),
            days,
            level_start_m: window.level_start_m,
            historical: score(&historical)?,
            sop: score(&sop)?,
            runs,
        });
    }
    let summary = weights
        .iter()
        .enumerate()
        .map(|(i, &flood_weight)| {
            let runs = || outputs.iter().map(move |w| &w.runs[i]);
            SummaryRow {
                flood_weight,
                bound_flood_days_per_year: mean(runs().map(|r| r.lake.flood_days_per_year)),
                bound_squared_deficit: mean(runs().map(|r| r.lake.squared_deficit)),
                bound_dry_hours: mean(runs().map(|r| r.lake.dry_hours as f64)),
                bound_objective: mean(runs().map(|r| r.replayed.total)),
                historical_objective: mean(runs().map(|r| r.baselines.historical.total)),
                sop_objective: mean(runs().map(|r| r.baselines.sop.total)),
            }
        })
        .collect();
    let means = |pick: fn(&WindowOutput) -> &LakeObjectives| {
        [
            mean(outputs.iter().map(|w| pick(w).flood_days_per_year)),
            mean(outputs.iter().map(|w| pick(w).squared_deficit)),
            mean(outputs.iter().map(|w| pick(w).dry_hours as f64)),
        ]
    };
    let json = BoundOutput {
        settings,
        sop_rule: rule,
        historical_means: means(|w| &w.historical),
        sop_means: means(|w| &w.sop),
        summary,
        windows: outputs,
    };
    let files = args
        .csv
        .iter()
        .map(|path| (path.clone(), csv.clone()))
        .collect();
    Ok(CliOutput { json, files })
}
