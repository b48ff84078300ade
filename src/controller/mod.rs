//! Algorithm 1 of the paper as a plain Rust type, with no FMI in it.
//!
//! Each [`Controller::step`] at FMI time t (the start of the step [t, t + Δt)):
//! 1. appends the inflow measured over the step that just ended, [t − Δt, t), to the
//!    forecaster's expanding history and refits it (every `retrain_interval` points);
//! 2. builds the inflow over the horizon [t, t + H·Δt) from the [`Strategy`]: K sampled
//!    scenarios, the daily climatology, the forecaster's nominal forecast, the caller's
//!    external forecast (the oracle when it is the true future), or the caller's weighted
//!    ensemble forecast (optionally with own scenarios added), or, for the `sop` rule, the
//!    last step's inflow held;
//! 3. solves the scenario problem (the `sop` strategy applies its rule instead, [`sop`]) from the measured level and the demand over the horizon
//!    through the [`ReleasePlanner`] (which owns the previous plan, the warm start and the
//!    fallback);
//! 4. reports the plan, whose first move is the release decision for [t, t + Δt), with the
//!    step's diagnostics.
//!
//! [`Controller::advance`] takes a communication step of any length on the controller's own
//! clock ([`Clock`]): one step at each multiple of Δt from the start that falls in it, with the
//! inputs held, and the decision held between two of them (a step of 1800 s plans every other
//! step; one of 15 552 s plans at t, t + Δt, …, t + 4Δt and holds the fifth period's decision
//! over its last 1152 s); [`Controller::first_plan`] is the plan a master can read before the
//! first step, made without changing the controller.
//!
//! The ScenarioMPC FMU (`crate::models::scenario_mpc`) maps its variables to
//! [`ControllerConfig`], [`StepInput`] and [`StepReport`] and does nothing else.

mod chance;
mod clock;
pub mod config;
pub mod horizon;
mod operating;
pub mod record;
pub mod sop;

use std::time::Instant;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

pub use chance::Assessment;
pub use clock::Clock;
pub use config::{
    defaults, ControllerConfig, DemandSource, Objective, ScenarioCount, ScenarioModel, Strategy,
    ENSEMBLE_AUGMENT_MAX, ENSEMBLE_INFLOW_MAX_M3S, ENSEMBLE_MEMBERS_MAX, ENSEMBLE_WEIGHT_MAX,
    HORIZON_DAYS_MAX, HORIZON_MAX, SCENARIO_COUNT_MAX,
};
pub use horizon::{Calendar, DayOfYearTable};

use crate::forecast::sample::{
    percentile_of_sorted, INTERVAL_LOWER_PERCENTILE, INTERVAL_UPPER_PERCENTILE,
};
use crate::forecast::{Forecaster, History, InflowModel};
use crate::mpc::{InflowScenarios, ProblemConfig, ReleasePlan, ReleasePlanner, ScenarioProblem};
use crate::text::{short_count, short_number};

/// The most values the forecaster may draw for one step: (steps from the newest observation
/// to t, plus H) × paths. 16 Mi f64 values are 128 MiB; at K = 380 they bridge a history that
/// ends five years before t.
pub const MAX_SAMPLED_VALUES: usize = 1 << 24;

/// The most control periods one communication step may span: 31 days of hourly periods. Each
/// period is a full refit, sample and solve, so a longer step (`fmi2DoStep` of 1e7 s, or 1e300 s,
/// which passes the whole-multiple test within its rounding) would block the importer for
/// minutes or for ever.
pub const MAX_PERIODS_PER_STEP: usize = 31 * 24;

/// Why the controller could not be built or could not step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// A setting is out of range; `name` is the FMU parameter's name.
    #[error("parameter {name} = {value} is out of range: {rule}")]
    Parameter {
        /// The parameter.
        name: String,
        /// Its value as text.
        value: String,
        /// The rule it breaks.
        rule: String,
    },
    /// The tables, the forecaster or the backend could not be set up.
    #[error("{0}")]
    Setup(String),
    /// The training history is unusable (e.g. it runs past FMI time 0).
    #[error("{0}")]
    History(String),
    /// A step could not be taken (bad input, a failed forecast); the controller is unchanged
    /// apart from the history, which may hold the new measurement.
    #[error("{0}")]
    Step(String),
}

/// The data a controller is built from besides its configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerData {
    /// Daily climatology, by day of the 365-day year (needed by the strategy
    /// deterministic-climatology, ignored by the others).
    pub climatology: Option<DayOfYearTable>,
    /// Daily downstream demand, by day of the 365-day year (demand source table).
    pub demand: DayOfYearTable,
    /// The inflow record the forecaster's training history is taken from: its rows in the
    /// window of `history_days` before the start day ([`record::history_window`]; needed by
    /// the strategies that use the forecaster, ignored by the others). Daily values are held
    /// for each hour of an hourly control step.
    pub history: Option<History>,
}

/// What was done when the controller was built.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerStart {
    /// Rows the forecaster was fitted on (0 without a forecaster), in the scenario model's
    /// unit (hours for `prophet-hourly`, days for `prophet-daily-ar`).
    pub history_rows: usize,
    /// Time of that fit \[s\].
    pub fit_time_s: f64,
    /// The first and last timestamps of the training history fitted [epoch s] (`None`
    /// without a forecaster).
    pub history_span_s: Option<(f64, f64)>,
}

/// One step's inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInput<'a> {
    /// FMI time t at the start of the step \[s\].
    pub time_s: f64,
    /// The step Δt \[s\]: the control step of the configuration for [`Controller::step`], any
    /// finite positive communication step for [`Controller::advance`].
    pub step_s: f64,
    /// The measured level at t \[m\].
    pub level_m: f64,
    /// The mean inflow over [t − Δt, t) \[m³/s\].
    pub inflow_m3s: f64,
    /// The demand of the step \[m³/s\], used over the horizon when the demand source is the
    /// input.
    pub demand_m3s: f64,
    /// The external forecast, at least H values \[m³/s\] (strategy external).
    pub forecast_m3s: Option<&'a [f64]>,
    /// The external ensemble forecast (strategy ensemble).
    pub ensemble: Option<EnsembleInput<'a>>,
}

/// An external ensemble forecast: M members of at least H values each, with their weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnsembleInput<'a> {
    /// Member m's inflow for hour h (both 0-based) is `inflow_m3s[m·stride + h]` \[m³/s\]:
    /// finite, 0 to [`ENSEMBLE_INFLOW_MAX_M3S`].
    pub inflow_m3s: &'a [f64],
    /// The distance between two members in `inflow_m3s` (≥ H; the FMU's is
    /// [`HORIZON_MAX`]).
    pub stride: usize,
    /// The weight of each member, M values: finite, 0 to [`ENSEMBLE_WEIGHT_MAX`], not all
    /// zero; relative (normalised by their sum).
    pub weights: &'a [f64],
}

/// The inflow the scenarios give for the first step of the horizon, over the K scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NextInflow {
    /// Mean \[m³/s\].
    pub mean_m3s: f64,
    /// 10th percentile \[m³/s\].
    pub p10_m3s: f64,
    /// 90th percentile \[m³/s\].
    pub p90_m3s: f64,
}

/// One step's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// The plan, its status and the backend's account of the solve.
    pub plan: ReleasePlan,
    /// The plan's first move, for [t, t + Δt) \[m³/s\].
    pub release_decision_m3s: f64,
    /// The demand w of the step, as planned for \[m³/s\].
    pub demand_now_m3s: f64,
    /// The lowest level over the horizon and the scenarios under the plan \[m\].
    pub predicted_min_level_m: f64,
    /// The scenarios' inflow of the first step.
    pub next_inflow: NextInflow,
    /// K of the step's problem.
    pub scenarios_used: usize,
    /// Time spent appending the measurement and refitting \[s\].
    pub refit_time_s: f64,
    /// Time spent building the horizon's inflow (sampling for the scenario strategy) \[s\].
    pub sample_time_s: f64,
    /// What the scenarios guarantee about the plan, and its empirical check.
    pub assessment: Assessment,
    /// The plans of the communication step this report ends ([`Controller::advance`]; 1 for
    /// [`Controller::step`]).
    pub plans: usize,
}

/// The controller: Algorithm 1 (see the module documentation).
///
/// `Clone` and serde capture its whole state (the scenario model's history, its fit and the
/// day being filled, the planner's remembered plans); the backend's caches are rebuilt.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Controller {
    config: ControllerConfig,
    scenario_count: usize,
    calendar: Calendar,
    climatology: Option<DayOfYearTable>,
    demand: DayOfYearTable,
    forecaster: ForecasterSlot,
    planner: ReleasePlanner,
    clock: Clock,
}

impl Controller {
    /// Builds the controller: validates the configuration, resolves K, fits the forecaster
    /// on the history (for the strategies that use it) and builds the backend.
    pub fn new(
        config: ControllerConfig,
        data: ControllerData,
    ) -> Result<(Controller, ControllerStart), ControllerError> {
        config.check_capacity()?;
        config.validate()?;
        let scenario_count = config.scenario_count.resolve(config.decision_variables())?;
        let mut start = ControllerStart {
            history_rows: 0,
            fit_time_s: 0.0,
            history_span_s: None,
        };
        let forecaster = if config.uses_forecaster() {
            let history = data.history.ok_or_else(|| {
                ControllerError::Setup(format!(
                    "the {} strategy needs a training history",
                    config.strategy.name()
                ))
            })?;
            let history =
                record::history_window(&history, config.start_epoch_s, config.history_days)?;
            let history_span_s = Some((history.times_s()[0], history.last_time_s()));
            let (forecaster, fit_time_s) = fit_forecaster(&config, history)?;
            start = ControllerStart {
                history_rows: forecaster.rows(),
                fit_time_s,
                history_span_s,
            };
            Some(forecaster)
        } else {
            None
        };
        if config.strategy == Strategy::DeterministicClimatology && data.climatology.is_none() {
            return Err(ControllerError::Setup(
                "the deterministic-climatology strategy needs a climatology".into(),
            ));
        }
        let planner = ReleasePlanner::with_solver(&config.solver, config.solver_settings)
            .map_err(|e| ControllerError::Setup(format!("parameter solver: {e}")))?;
        Ok((
            Controller {
                calendar: Calendar {
                    start_epoch_s: config.start_epoch_s,
                },
                config,
                scenario_count,
                climatology: data.climatology,
                demand: data.demand,
                forecaster: ForecasterSlot(forecaster),
                planner,
                clock: Clock::default(),
            },
            start,
        ))
    }

    /// The control step Δt \[s\]: the period of the plan's moves.
    pub fn control_step_s(&self) -> f64 {
        self.config.problem.dt_s
    }

    /// Checks a controller read back from an FMU state, whose fields are input like any
    /// other: the configuration is valid, K is what it resolves to (so no step allocates a
    /// size the configuration did not allow), the planner's plans span the horizon, and the
    /// forecaster is there exactly when the strategy uses one.
    pub fn check_restored(&self) -> Result<(), ControllerError> {
        self.config.check_capacity()?;
        self.config.validate()?;
        let k = self
            .config
            .scenario_count
            .resolve(self.config.decision_variables())?;
        let restored = |why: String| ControllerError::Setup(format!("the controller {why}"));
        if k != self.scenario_count {
            return Err(restored(format!(
                "holds K = {}, its configuration gives {k}",
                self.scenario_count
            )));
        }
        if self.calendar.start_epoch_s != self.config.start_epoch_s {
            return Err(restored("calendar does not start at start_date".into()));
        }
        if self.config.uses_forecaster() != self.forecaster.0.is_some() {
            return Err(restored(format!(
                "has {} forecaster for the {} strategy",
                if self.forecaster.0.is_some() {
                    "a"
                } else {
                    "no"
                },
                self.config.strategy.name()
            )));
        }
        if self.config.strategy == Strategy::DeterministicClimatology && self.climatology.is_none()
        {
            return Err(restored("has no climatology for its strategy".into()));
        }
        for table in self.climatology.iter().chain([&self.demand]) {
            DayOfYearTable::new("a restored table", table.values().to_vec())?;
        }
        self.clock
            .check(self.config.problem.dt_s)
            .map_err(|why| restored(format!("clock {why}")))?;
        self.planner
            .check_horizon(self.config.horizon_steps)
            .map_err(restored)
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// K of the scenario strategy, M + A of the ensemble strategy (1 for the others).
    pub fn scenarios_per_step(&self) -> usize {
        match self.config.strategy {
            Strategy::Scenario => self.scenario_count,
            Strategy::Ensemble => self.config.ensemble_members + self.config.ensemble_augment,
            _ => 1,
        }
    }

    /// The scenario model, for the strategies that use one.
    pub fn inflow_model(&self) -> Option<&InflowModel> {
        self.forecaster.0.as_ref()
    }

    /// The `prophet-hourly` forecaster, when it is the scenario model.
    pub fn forecaster(&self) -> Option<&Forecaster> {
        match self.forecaster.0.as_ref() {
            Some(InflowModel::ProphetHourly(f)) => Some(f),
            _ => None,
        }
    }

    /// The planner (its previous plan, its backend).
    pub fn planner(&self) -> &ReleasePlanner {
        &self.planner
    }

    /// The calendar of FMI time.
    pub fn calendar(&self) -> &Calendar {
        &self.calendar
    }

    /// The control periods a communication step from `time_s` by `step_s` plans: the number of
    /// the controller's plan times (see [`Clock`]) in [t, t + h), and the first of them (t
    /// itself when a plan time is within the clock's tolerance of it). Refused: a step that
    /// plans more than [`MAX_PERIODS_PER_STEP`] periods, and a clock that does not fit the
    /// communication point (a corrupt FMU state: its next plan time is before t, or more than
    /// a control step after it).
    pub fn plans_in(&self, time_s: f64, step_s: f64) -> Result<(usize, f64), ControllerError> {
        let dt_s = self.config.problem.dt_s;
        if !(time_s.is_finite() && step_s.is_finite() && step_s > 0.0) {
            return Err(ControllerError::Step(format!(
                "the communication step from t = {} s by {} s is not a finite positive step",
                short_number(time_s),
                short_number(step_s)
            )));
        }
        let tolerance = self.clock.tolerance_s(time_s, step_s);
        let next_s = self.clock.next_plan_s(time_s, dt_s);
        if next_s < time_s - tolerance || next_s > time_s + dt_s + tolerance {
            return Err(ControllerError::Step(format!(
                "the controller's next plan time {} s does not follow the communication point \
                 {} s (it plans every {dt_s} s from {} s): a corrupt FMU state",
                short_number(next_s),
                short_number(time_s),
                short_number(self.clock.origin_s.unwrap_or(time_s))
            )));
        }
        let first_s = if (next_s - time_s).abs() <= tolerance {
            time_s
        } else {
            next_s
        };
        let plans = ((time_s + step_s - tolerance - first_s) / dt_s)
            .ceil()
            .max(0.0);
        if plans > MAX_PERIODS_PER_STEP as f64 {
            return Err(ControllerError::Step(format!(
                "the communication step {} s from t = {} s spans {} control steps of {dt_s} s, \
                 more than the {MAX_PERIODS_PER_STEP} one doStep may take (each plans once)",
                short_number(step_s),
                short_number(time_s),
                short_count(plans)
            )));
        }
        Ok((plans as usize, first_s))
    }

    /// A communication step [t, t + h) of any length, on the controller's own clock: one
    /// [`Controller::step`] at each of its plan times in the step (every control period Δt from
    /// the first communication point; see [`Controller::plans_in`]), with the level, demand and
    /// forecast of `input` held, and the decision held between plan times. The inflow of a plan
    /// is the mean of the inflow measurements since the previous plan, each weighted by the
    /// time it covers after that plan (the `inflow` input at a communication point is the mean
    /// over the communication step that ended there; after t it is held): with steps of Δt, or
    /// whole multiples of it, that is the input itself, exactly. Reports the last plan of the
    /// step with the timings summed over its plans and [`StepReport::plans`] set, or `None`
    /// when no plan time falls in the step (the previous decision holds).
    pub fn advance(
        &mut self,
        input: &StepInput<'_>,
    ) -> Result<Option<StepReport>, ControllerError> {
        let dt_s = self.config.problem.dt_s;
        let (plans, first_s) = self.plans_in(input.time_s, input.step_s)?;
        let mut clock = std::mem::take(&mut self.clock);
        clock.start(input.time_s, dt_s);
        clock.measure(input.inflow_m3s, input.time_s, dt_s);
        let (mut refit_s, mut sample_s, mut solve_s) = (0.0, 0.0, 0.0);
        let mut last: Option<StepReport> = None;
        let mut outcome = Ok(());
        for j in 0..plans {
            let plan_s = first_s + j as f64 * dt_s;
            // The input, held from t, stands for the inflow of [t, plan time).
            clock.measure(input.inflow_m3s, plan_s, dt_s);
            let inflow_m3s = clock.take_mean(plan_s).unwrap_or(input.inflow_m3s);
            match self.step(&StepInput {
                time_s: plan_s,
                step_s: dt_s,
                inflow_m3s,
                ..*input
            }) {
                Ok(report) => {
                    refit_s += report.refit_time_s;
                    sample_s += report.sample_time_s;
                    solve_s += report.plan.solve_time_s;
                    last = Some(report);
                }
                Err(e) => {
                    outcome = Err(e);
                    break;
                }
            }
        }
        self.clock = clock;
        outcome?;
        Ok(last.map(|mut report| {
            if plans > 1 {
                report.refit_time_s = refit_s;
                report.sample_time_s = sample_s;
                report.plan.solve_time_s = solve_s;
            }
            report.plans = plans;
            report
        }))
    }

    /// The controller's clock (its plan times and the inflow measured since the last plan).
    pub fn clock(&self) -> &Clock {
        &self.clock
    }

    /// The plan of the first control period, made when leaving initialization from the
    /// inputs set there, so a master has a decision before the first step (an engine that
    /// steps every unit at once applies it over the first period). It is computed on a copy:
    /// the controller's state is unchanged, so the first [`Controller::step`] at the same time
    /// plans again from the inputs it is then given, and gives the same numbers when they are
    /// the same.
    pub fn first_plan(&self, input: &StepInput<'_>) -> Result<StepReport, ControllerError> {
        self.clone().step(&StepInput {
            step_s: self.config.problem.dt_s,
            ..*input
        })
    }

    /// One control period of Algorithm 1 (see the module documentation); `input.step_s` must
    /// be the control step.
    pub fn step(&mut self, input: &StepInput<'_>) -> Result<StepReport, ControllerError> {
        let control_step_s = self.config.problem.dt_s;
        if (input.step_s - control_step_s).abs() > 1e-6 {
            return Err(ControllerError::Step(format!(
                "the communication step {} s must equal the control step {control_step_s} s of the plan",
                input.step_s
            )));
        }
        let horizon_end_s = input.time_s + self.config.horizon_steps as f64 * control_step_s;
        for time_s in [input.time_s - input.step_s, horizon_end_s] {
            self.calendar
                .check_time(time_s)
                .map_err(ControllerError::Step)?;
        }
        let started = Instant::now();
        self.append_measurement(input.time_s, input.step_s, input.inflow_m3s)?;
        let refit_time_s = started.elapsed().as_secs_f64();
        let seed = step_seed(self.config.seed, input.time_s, input.step_s);
        let (problem, plan, sample_time_s) = if self.config.objective == Objective::Operating
            && self.config.strategy != Strategy::Sop
        {
            self.operating_plan(input, seed)?
        } else {
            self.paper_plan(input, seed)?
        };
        let assessment = self.assess(input, &problem, &plan.release_plan_m3s)?;
        Ok(StepReport {
            release_decision_m3s: plan.release_plan_m3s[0],
            demand_now_m3s: problem.demand_m3s[0],
            predicted_min_level_m: self
                .config
                .lake
                .level_m(problem.lowest_storage_m3(&plan.release_plan_m3s)),
            next_inflow: next_inflow(&problem),
            scenarios_used: problem.scenario_count(),
            refit_time_s,
            sample_time_s,
            assessment,
            plan,
            plans: 1,
        })
    }

    /// The paper's plan: the step's scenarios over the hourly horizon and eq. (MPC) (or the
    /// sop rule); the problem, the plan and the sampling time.
    fn paper_plan(
        &mut self,
        input: &StepInput<'_>,
        seed: u64,
    ) -> Result<(ScenarioProblem, ReleasePlan, f64), ControllerError> {
        let sampling = Instant::now();
        let (scenarios, scenario_weights) = if self.config.strategy == Strategy::Ensemble {
            let (scenarios, weights) = self.ensemble_over_horizon(input, seed)?;
            (scenarios, Some(weights))
        } else {
            (
                self.inflow_over_horizon(input, self.scenario_count, seed)?,
                None,
            )
        };
        let sample_time_s = sampling.elapsed().as_secs_f64();
        let problem = ScenarioProblem {
            storage0_m3: self.config.lake.storage_m3(input.level_m),
            config: ProblemConfig {
                dt_s: input.step_s,
                ..self.config.problem
            },
            scenarios_m3s: scenarios,
            demand_m3s: self.demand_over_horizon(input),
            scenario_weights,
        };
        let plan = if self.config.strategy == Strategy::Sop {
            self.sop_plan(input, &problem)?
        } else {
            self.planner
                .plan(&problem)
                .map_err(|e| ControllerError::Step(format!("the step's problem is invalid: {e}")))?
        };
        Ok((problem, plan, sample_time_s))
    }

    /// The `sop` strategy's plan: the rule ([`sop::SopRule`]) decided at the measured level
    /// for the step, then applied hour by hour over the horizon with the problem's inflow
    /// path (the last step's, held) and demand, the level following the mass balance. The
    /// release curves are the Reservoir's defaults ([`crate::bound::curves::ReleaseCurves`]),
    /// the rule of `lario bound`'s sop baseline, so the two give the same decisions. No solver
    /// runs: the plan is reported `optimal` with backend `sop` and solver status `rule`.
    fn sop_plan(
        &self,
        input: &StepInput<'_>,
        problem: &ScenarioProblem,
    ) -> Result<ReleasePlan, ControllerError> {
        let started = Instant::now();
        let lake = self.config.lake;
        let rule = sop::SopRule {
            dry_level_m: lake.level_m(self.config.problem.storage_min_m3),
            margin_m: self.config.sop_margin_m,
            area_m2: lake.area_m2,
            ..sop::SopRule::default()
        };
        rule.check().map_err(ControllerError::Setup)?;
        let curves = crate::bound::curves::ReleaseCurves::default();
        let inflow = problem.scenarios_m3s.as_slice();
        let mut level_m = input.level_m;
        let mut release_plan_m3s = Vec::with_capacity(problem.demand_m3s.len());
        for (h, &demand_m3s) in problem.demand_m3s.iter().enumerate() {
            let u = rule.decision_m3s(&sop::SopInput {
                level_m,
                // The rule knows the step that just ended; over the horizon the held inflow.
                inflow_last_m3s: if h == 0 {
                    input.inflow_m3s
                } else {
                    inflow[h - 1]
                },
                demand_m3s,
                step_s: input.step_s,
                min_release_m3s: curves.min_release_m3s(level_m),
                max_release_m3s: curves.max_release_m3s(level_m),
            });
            level_m += input.step_s * (inflow[h] - u) / lake.area_m2;
            release_plan_m3s.push(u);
        }
        let objective = crate::mpc::objective(problem, &release_plan_m3s)
            .map_err(|e| ControllerError::Step(format!("the sop plan's objective: {e}")))?;
        Ok(ReleasePlan {
            release_plan_m3s,
            objective,
            status: crate::mpc::PlanStatus::Optimal,
            fallback_reason: None,
            fallback_source: None,
            backend: "sop".into(),
            solver_status: "rule".into(),
            iterations: 0,
            solve_time_s: started.elapsed().as_secs_f64(),
            suboptimality_bound: None,
            warm_start_next_m3s: None,
            attempts: Vec::new(),
        })
    }

    /// The date of FMI time `time_s`.
    pub fn date_at(&self, time_s: f64) -> chrono::NaiveDate {
        self.calendar.date_at(time_s)
    }

    /// Appends the mean inflow of [t − Δt, t) to the history, stamped at t − Δt, unless the
    /// history already covers that time (a repeated step).
    fn append_measurement(
        &mut self,
        time_s: f64,
        step_s: f64,
        inflow_m3s: f64,
    ) -> Result<(), ControllerError> {
        let Some(forecaster) = self.forecaster.0.as_mut() else {
            return Ok(());
        };
        let stamp = self.config.start_epoch_s + time_s - step_s;
        forecaster.observe(stamp, step_s, inflow_m3s).map_err(|e| {
            ControllerError::Step(format!("cannot append the inflow measurement: {e}"))
        })?;
        Ok(())
    }

    fn demand_over_horizon(&self, input: &StepInput<'_>) -> Vec<f64> {
        self.demand_over_steps(input, self.config.horizon_steps)
    }

    /// The demand of each of `h` control steps from the step's time.
    fn demand_over_steps(&self, input: &StepInput<'_>, h: usize) -> Vec<f64> {
        match self.config.demand_source {
            DemandSource::Input => vec![input.demand_m3s; h],
            DemandSource::Table => {
                self.demand
                    .over_horizon(&self.calendar, input.time_s, input.step_s, h)
            }
        }
    }

    /// The ensemble strategy's scenarios and weights: the M members of `input.ensemble`
    /// (checked: M = `ensemble_members` weights and rows of H values, every inflow finite and
    /// in [0, [`ENSEMBLE_INFLOW_MAX_M3S`]], every weight finite and in
    /// [0, [`ENSEMBLE_WEIGHT_MAX`]], not all zero; the error names the FMU variable, 1-based),
    /// then A = `ensemble_augment` paths of the own scenario model from `seed`. Without
    /// augmentation the weights are the members' as given; with it the members share
    /// M/(M + A) in their proportions and each own path has 1/(M + A).
    fn ensemble_over_horizon(
        &self,
        input: &StepInput<'_>,
        seed: u64,
    ) -> Result<(InflowScenarios, Vec<f64>), ControllerError> {
        let horizon = self.config.horizon_steps;
        let members = self.config.ensemble_members;
        let bad = |what: String| ControllerError::Step(format!("strategy ensemble: {what}"));
        let ensemble = input
            .ensemble
            .ok_or_else(|| bad("no ensemble forecast was given".into()))?;
        if ensemble.weights.len() != members
            || ensemble.stride < horizon
            || ensemble.inflow_m3s.len() < (members - 1) * ensemble.stride + horizon
        {
            return Err(bad(format!(
                "{} weights and {} inflow values of stride {} do not hold members = {members} \
                 members of H = {horizon} hours",
                ensemble.weights.len(),
                ensemble.inflow_m3s.len(),
                ensemble.stride
            )));
        }
        for (m, &w) in ensemble.weights.iter().enumerate() {
            if !(w.is_finite() && (0.0..=ENSEMBLE_WEIGHT_MAX).contains(&w)) {
                return Err(bad(format!(
                    "input ensemble_weights[{}] = {w} is out of range: a finite weight from 0 \
                     to {ENSEMBLE_WEIGHT_MAX:e}",
                    m + 1
                )));
            }
        }
        if ensemble.weights.iter().all(|&w| w == 0.0) {
            return Err(bad(format!(
                "inputs ensemble_weights[1..{members}] are all 0: at least one member needs a \
                 positive weight"
            )));
        }
        let augment = self.config.ensemble_augment;
        let mut values = Vec::with_capacity((members + augment) * horizon);
        for m in 0..members {
            let row = &ensemble.inflow_m3s[m * ensemble.stride..m * ensemble.stride + horizon];
            if let Some(h) = row
                .iter()
                .position(|q| !(q.is_finite() && (0.0..=ENSEMBLE_INFLOW_MAX_M3S).contains(q)))
            {
                return Err(bad(format!(
                    "input ensemble[{},{}] = {} is out of range: a finite inflow from 0 to \
                     {ENSEMBLE_INFLOW_MAX_M3S:e} m3/s",
                    m + 1,
                    h + 1,
                    row[h]
                )));
            }
            values.extend_from_slice(row);
        }
        if augment == 0 {
            let scenarios =
                InflowScenarios::new(horizon, values).map_err(|e| bad(e.to_string()))?;
            return Ok((scenarios, ensemble.weights.to_vec()));
        }
        let own = self.inflow_over_horizon_of(Strategy::Scenario, input, augment, seed)?;
        values.extend_from_slice(own.as_slice());
        let total: f64 = ensemble.weights.iter().sum();
        let n = (members + augment) as f64;
        let mut weights: Vec<f64> = ensemble
            .weights
            .iter()
            .map(|w| w / total * (members as f64 / n))
            .collect();
        weights.extend(std::iter::repeat_n(1.0 / n, augment));
        let scenarios = InflowScenarios::new(horizon, values).map_err(|e| bad(e.to_string()))?;
        Ok((scenarios, weights))
    }

    /// The inflow paths the step plans for; the scenario strategy samples `count` paths from
    /// `seed` (the planning scenarios, or the empirical check's fresh ones).
    fn inflow_over_horizon(
        &self,
        input: &StepInput<'_>,
        count: usize,
        seed: u64,
    ) -> Result<InflowScenarios, ControllerError> {
        self.inflow_over_horizon_of(self.config.strategy, input, count, seed)
    }

    /// [`Controller::inflow_over_horizon`] as strategy `strategy` makes them.
    fn inflow_over_horizon_of(
        &self,
        strategy: Strategy,
        input: &StepInput<'_>,
        count: usize,
        seed: u64,
    ) -> Result<InflowScenarios, ControllerError> {
        self.inflow_over_steps(strategy, input, count, seed, self.config.horizon_steps)
    }

    /// The inflow paths of `strategy` over `horizon` control steps from the step's time.
    fn inflow_over_steps(
        &self,
        strategy: Strategy,
        input: &StepInput<'_>,
        count: usize,
        seed: u64,
        horizon: usize,
    ) -> Result<InflowScenarios, ControllerError> {
        let single = |path: Vec<f64>| {
            InflowScenarios::single(path).map_err(|e| ControllerError::Step(e.to_string()))
        };
        match strategy {
            Strategy::DeterministicClimatology => {
                let climatology = self.climatology.as_ref().ok_or_else(|| {
                    ControllerError::Step("the controller has no climatology".into())
                })?;
                single(climatology.over_horizon(
                    &self.calendar,
                    input.time_s,
                    input.step_s,
                    horizon,
                ))
            }
            Strategy::External => {
                let forecast = input.forecast_m3s.unwrap_or_default();
                if forecast.len() < horizon {
                    return Err(ControllerError::Step(format!(
                        "the external strategy needs a forecast of H = {horizon} values, got {}",
                        forecast.len()
                    )));
                }
                single(forecast[..horizon].to_vec())
            }
            Strategy::Ensemble => Err(ControllerError::Step(
                "the ensemble strategy's paths come with weights (ensemble_over_horizon)".into(),
            )),
            // What the rule assumes: the inflow of the step that just ended, held.
            Strategy::Sop => single(vec![input.inflow_m3s; horizon]),
            Strategy::Scenario | Strategy::DeterministicForecast => {
                let model = self.forecaster.0.as_ref().ok_or_else(|| {
                    ControllerError::Step("the forecaster is not initialized".into())
                })?;
                let start_s = self.config.start_epoch_s + input.time_s;
                // The sampler draws every step from the newest observation to the horizon's
                // end, for every path: a history that ends long before t (a history file that
                // stops early, a restored state) would otherwise size that draw unchecked.
                let (behind_s, model_step_s) = match model {
                    InflowModel::ProphetHourly(f) => (
                        start_s - (f.history().last_time_s() + f.step_s()),
                        f.step_s(),
                    ),
                    InflowModel::ProphetDailyAr(_) => {
                        (start_s - model.covered_until_s(), input.step_s)
                    }
                };
                let skip = (behind_s / model_step_s).round().max(0.0);
                let paths = if strategy == Strategy::DeterministicForecast {
                    1
                } else {
                    count
                };
                let drawn = (skip + horizon as f64) * paths as f64;
                if !(drawn <= MAX_SAMPLED_VALUES as f64) {
                    return Err(ControllerError::Step(format!(
                        "the scenario model's history ends {skip} steps before t = {} s: \
                         sampling {paths} path(s) over them and the horizon is {drawn:e} values, \
                         more than the {MAX_SAMPLED_VALUES} supported",
                        input.time_s
                    )));
                }
                if strategy == Strategy::DeterministicForecast {
                    let forecast = model
                        .nominal(start_s, input.step_s, horizon)
                        .map_err(|e| ControllerError::Step(format!("forecast: {e}")))?;
                    return single(forecast);
                }
                let values = model
                    .scenarios(start_s, input.step_s, horizon, count, seed)
                    .map_err(|e| ControllerError::Step(format!("scenario sampling: {e}")))?;
                InflowScenarios::new(horizon, values)
                    .map_err(|e| ControllerError::Step(e.to_string()))
            }
        }
    }
}

/// The sampler's seed of a step: the configured seed mixed with the step index, so every step
/// draws fresh scenarios and a run is reproducible.
fn step_seed(seed: u64, time_s: f64, step_s: f64) -> u64 {
    let step_index = (time_s / step_s).round() as u64;
    // The golden-ratio multiplier spreads consecutive seeds over the 64-bit range.
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(step_index)
}

/// Mean and predictive interval (p10, p90) of the scenarios' first values; with weights, the
/// weighted mean and the percentiles of the scenarios of positive weight.
fn next_inflow(problem: &ScenarioProblem) -> NextInflow {
    let scenarios = &problem.scenarios_m3s;
    let mut first: Vec<f64> = scenarios
        .rows()
        .enumerate()
        .filter(|&(k, _)| problem.scenario_counts(k))
        .map(|(_, row)| row[0])
        .collect();
    first.sort_by(f64::total_cmp);
    // Unweighted: the sum of the sorted values, as before weights existed (bit for bit).
    let mean_m3s = match problem.scenario_probabilities() {
        Some(p) => scenarios.rows().zip(&p).map(|(row, p)| p * row[0]).sum(),
        None => first.iter().sum::<f64>() / first.len() as f64,
    };
    NextInflow {
        mean_m3s,
        p10_m3s: percentile_of_sorted(&first, INTERVAL_LOWER_PERCENTILE),
        p90_m3s: percentile_of_sorted(&first, INTERVAL_UPPER_PERCENTILE),
    }
}

/// Checks that the history ends before FMI time 0 and fits the scenario model cold
/// (`prophet-hourly` holds daily values for each hour of an hourly control step). Returns it
/// with the fit time.
fn fit_forecaster(
    config: &ControllerConfig,
    history: History,
) -> Result<(InflowModel, f64), ControllerError> {
    if history.last_time_s() >= config.start_epoch_s {
        return Err(ControllerError::History(
            "it runs past start_date: a training history must end before FMI time 0".into(),
        ));
    }
    let started = Instant::now();
    let model = InflowModel::fit(
        &config.inflow_model_settings(),
        history,
        config.problem.dt_s,
    )
    .map_err(|e| match e {
        crate::forecast::ForecastError::InvalidHistory(why) => ControllerError::History(why),
        other => ControllerError::Setup(format!("forecaster fit: {other}")),
    })?;
    let fit_time_s = started.elapsed().as_secs_f64();
    // A daily row stands for its whole day (held hourly, or a day's mean).
    if model.covered_until_s() > config.start_epoch_s + 1e-6 {
        return Err(ControllerError::History(
            "it runs past start_date: a training history must end before FMI time 0".into(),
        ));
    }
    Ok((model, fit_time_s))
}

/// The scenario model with its state serialized through its own byte format.
#[derive(Debug, Clone)]
struct ForecasterSlot(Option<InflowModel>);

impl Serialize for ForecasterSlot {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let bytes = match &self.0 {
            Some(f) => Some(f.to_bytes().map_err(serde::ser::Error::custom)?),
            None => None,
        };
        bytes.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for ForecasterSlot {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let bytes: Option<Vec<u8>> = Option::deserialize(deserializer)?;
        match bytes {
            Some(b) => InflowModel::from_bytes(&b)
                .map(|f| ForecasterSlot(Some(f)))
                .map_err(serde::de::Error::custom),
            None => Ok(ForecasterSlot(None)),
        }
    }
}

#[cfg(test)]
mod tests;
