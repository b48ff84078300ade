//! Unit tests of the controller, without FMI: every strategy, the horizon tables, the seed,
//! the fallback, the history, the state, and bad configurations. The level constraints
//! ([`chance`]) and the ensemble strategy ([`ensemble`]) have their own files.

use chrono::NaiveDate;

use super::*;
use crate::data::synthetic;
use crate::mpc::{FallbackSource, PlanStatus, ScenarioBound};
use crate::time::{epoch_seconds, parse_timestamp};

mod chance;
mod ensemble;

const HOUR_S: f64 = 3600.0;
/// Small K keeps the tests quick; the paper's 380 is exercised by the closed-loop tests.
const K: usize = 20;

fn epoch(text: &str) -> f64 {
    epoch_seconds(parse_timestamp(text).unwrap())
}

/// A daily climatology whose value is 100 + the day of the year, so a lookup shows its day.
fn climatology() -> DayOfYearTable {
    DayOfYearTable::new("climatology", (1..=365).map(|d| 100.0 + d as f64).collect()).unwrap()
}

/// The synthetic 1999 daily history (one row per day at 00:00).
fn history_1999() -> History {
    let start = NaiveDate::from_ymd_opt(1999, 1, 1).unwrap();
    let series = synthetic::synthetic_daily_inflow(start, 365, 1999);
    let t0 = epoch("1999-01-01");
    History::new(
        (0..365).map(|d| t0 + d as f64 * 86_400.0).collect(),
        series.values,
    )
    .unwrap()
}

fn data() -> ControllerData {
    ControllerData {
        climatology: Some(climatology()),
        demand: DayOfYearTable::new("demand", synthetic::synthetic_demand()).unwrap(),
        history: Some(history_1999()),
    }
}

/// The `prophet-hourly` model, whose forecaster most tests below inspect.
fn config(strategy: Strategy) -> ControllerConfig {
    config_with(strategy, ScenarioModel::ProphetHourly)
}

fn config_with(strategy: Strategy, scenario_model: ScenarioModel) -> ControllerConfig {
    ControllerConfig {
        strategy,
        scenario_model,
        scenario_count: ScenarioCount::Fixed(K),
        ..ControllerConfig::default()
    }
}

fn build(config: ControllerConfig) -> Controller {
    Controller::new(config, data())
        .expect("the controller builds")
        .0
}

fn input(k: usize, forecast: Option<&[f64]>) -> StepInput<'_> {
    StepInput {
        time_s: k as f64 * HOUR_S,
        step_s: HOUR_S,
        level_m: 0.02 - 0.001 * k as f64,
        inflow_m3s: 40.0 + k as f64,
        demand_m3s: 120.0,
        forecast_m3s: forecast,
        // The forecast is also a one-member ensemble (the default `ensemble_members`).
        ensemble: forecast.map(|f| EnsembleInput {
            inflow_m3s: f,
            stride: f.len(),
            weights: &[1.0],
        }),
    }
}

fn run(controller: &mut Controller, steps: std::ops::Range<usize>) -> Vec<StepReport> {
    steps
        .map(|k| controller.step(&input(k, None)).expect("the step succeeds"))
        .collect()
}

fn assert_plan_is_sane(report: &StepReport, config: &ControllerConfig) {
    let p = &config.problem;
    assert_eq!(report.plan.release_plan_m3s.len(), config.horizon_steps);
    for &u in &report.plan.release_plan_m3s {
        assert!(u >= p.release_min_m3s && u <= p.release_max_m3s, "u = {u}");
    }
    assert_eq!(report.release_decision_m3s, report.plan.release_plan_m3s[0]);
    assert!(report.predicted_min_level_m.is_finite());
    assert!(report.next_inflow.p10_m3s <= report.next_inflow.p90_m3s);
}

#[test]
fn every_strategy_plans_within_the_bounds() {
    let forecast: Vec<f64> = (0..HORIZON_MAX).map(|i| 50.0 + i as f64).collect();
    for (strategy, model) in Strategy::ALL
        .into_iter()
        .flat_map(|s| ScenarioModel::ALL.map(|m| (s, m)))
    {
        let config = config_with(strategy, model);
        let mut controller = build(config.clone());
        let expected_k = if strategy == Strategy::Scenario { K } else { 1 };
        assert_eq!(controller.scenarios_per_step(), expected_k);
        assert_eq!(
            controller.inflow_model().map(|m| m.model()),
            strategy.uses_forecaster().then_some(model)
        );
        for k in 0..3 {
            let report = controller.step(&input(k, Some(&forecast))).unwrap();
            assert_plan_is_sane(&report, &config);
            assert_eq!(report.scenarios_used, expected_k, "{strategy:?}");
            assert_eq!(report.plan.status, PlanStatus::Optimal, "{strategy:?}");
            if expected_k == 1 {
                assert_eq!(report.next_inflow.p10_m3s, report.next_inflow.mean_m3s);
                assert_eq!(report.next_inflow.p90_m3s, report.next_inflow.mean_m3s);
            }
        }
    }
}

#[test]
fn the_external_strategy_plans_for_the_given_forecast() {
    let mut controller = build(config(Strategy::External));
    let forecast: Vec<f64> = (0..HORIZON_MAX).map(|i| 300.0 - i as f64).collect();
    let report = controller.step(&input(0, Some(&forecast))).unwrap();
    assert_eq!(report.next_inflow.mean_m3s, 300.0);
    // The predicted minimum level is that of the forecast path under the plan.
    let lake = controller.config().lake;
    let mut storage = lake.storage_m3(input(0, None).level_m);
    let mut lowest = f64::INFINITY;
    for (q, u) in forecast.iter().zip(&report.plan.release_plan_m3s) {
        storage += HOUR_S * (q - u);
        lowest = lowest.min(storage);
    }
    assert_eq!(report.predicted_min_level_m, lake.level_m(lowest));
    // No forecast, or a short one, is an error naming what is missing.
    let err = controller.step(&input(1, None)).unwrap_err().to_string();
    assert!(
        err.contains("needs a forecast of H = 24 values, got 0"),
        "{err}"
    );
    let err = controller
        .step(&input(1, Some(&forecast[..10])))
        .unwrap_err()
        .to_string();
    assert!(err.contains("got 10"), "{err}");
}

#[test]
fn the_climatology_and_the_demand_follow_the_calendar() {
    // FMI time 0 is 2000-03-01 23:00; the 365-day year folds the leap day, so 1 March is day 60.
    let mut config = config(Strategy::DeterministicClimatology);
    config.start_epoch_s = epoch("2000-03-01T23:00:00");
    let mut controller = build(config.clone());
    let demand = synthetic::synthetic_demand();
    let first = controller.step(&input(0, None)).unwrap();
    assert_eq!(first.next_inflow.mean_m3s, 100.0 + 60.0);
    assert_eq!(first.demand_now_m3s, demand[59]);
    // One hour later it is 2 March, day 61.
    let second = controller.step(&input(1, None)).unwrap();
    assert_eq!(second.next_inflow.mean_m3s, 100.0 + 61.0);
    assert_eq!(second.demand_now_m3s, demand[60]);
    assert_eq!(
        controller.date_at(HOUR_S),
        NaiveDate::from_ymd_opt(2000, 3, 2).unwrap()
    );
    // The demand input replaces the table over the whole horizon.
    config.demand_source = DemandSource::Input;
    let mut controller = build(config);
    let report = controller.step(&input(0, None)).unwrap();
    assert_eq!(report.demand_now_m3s, 120.0);
}

#[test]
fn the_nominal_forecast_is_the_forecasters_own() {
    let mut controller = build(config(Strategy::DeterministicForecast));
    // The held-hourly history already covers [t − Δt, t) = 1999-12-31T23:00 at step 0; the
    // step at 01:00 appends the inflow of 00:00–01:00.
    controller.step(&input(0, None)).unwrap();
    let rows = controller.forecaster().unwrap().history().len();
    let report = controller.step(&input(1, None)).unwrap();
    let forecaster = controller.forecaster().unwrap();
    assert_eq!(forecaster.history().len(), rows + 1);
    assert_eq!(
        forecaster.history().last_time_s(),
        epoch("2000-01-01T00:00:00")
    );
    assert_eq!(*forecaster.history().values().last().unwrap(), 41.0);
    // The forecast of the refitted model starts at t.
    let nominal = forecaster.forecast(1).unwrap().yhat[0];
    assert_eq!(report.next_inflow.mean_m3s, nominal);
}

#[test]
fn the_same_seed_gives_the_same_scenarios_and_another_seed_others() {
    let reports = |seed: u64| {
        let mut controller = build(ControllerConfig {
            seed,
            ..config(Strategy::Scenario)
        });
        run(&mut controller, 0..3)
    };
    let (a, b, c) = (reports(7), reports(7), reports(8));
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.next_inflow, y.next_inflow);
        assert_eq!(x.plan.release_plan_m3s, y.plan.release_plan_m3s);
    }
    assert!(a
        .iter()
        .zip(&c)
        .all(|(x, z)| x.next_inflow != z.next_inflow));
    // Each step draws afresh (the seed is mixed with the step index).
    assert_ne!(a[1].next_inflow, a[2].next_inflow);
    assert_ne!(step_seed(7, 0.0, HOUR_S), step_seed(7, HOUR_S, HOUR_S));
    assert_eq!(
        step_seed(7, 2.0 * HOUR_S, HOUR_S),
        step_seed(7, 2.0 * HOUR_S, HOUR_S)
    );
}

#[test]
fn scenarios_start_at_fmi_time_when_the_history_is_behind() {
    // The history (held hourly) ends 1999-12-31 23:00 and FMI time 0 is 2000-01-01 05:00. A
    // missing measurement (NaN, skipped as Prophet drops NaN rows) leaves the history five
    // forecast steps behind t: the horizon's first hour is row 5 of the sampled paths.
    let mut config = config(Strategy::Scenario);
    config.start_epoch_s = epoch("2000-01-01T05:00:00");
    let mut controller = build(config.clone());
    let rows = controller.forecaster().unwrap().history().len();
    let report = controller
        .step(&StepInput {
            inflow_m3s: f64::NAN,
            ..input(0, None)
        })
        .unwrap();
    let forecaster = controller.forecaster().unwrap();
    assert_eq!(forecaster.history().len(), rows);
    let skip = 5;
    let sampled = forecaster
        .sample(
            skip + config.horizon_steps,
            K,
            step_seed(config.seed, 0.0, HOUR_S),
        )
        .unwrap();
    let mut first: Vec<f64> = (0..K).map(|k| sampled.yhat[(skip, k)]).collect();
    first.sort_by(f64::total_cmp);
    assert_eq!(
        report.next_inflow.mean_m3s,
        first.iter().sum::<f64>() / K as f64
    );
    assert_eq!(
        report.next_inflow.p90_m3s,
        percentile_of_sorted(&first, 90.0)
    );
    // With the measurement there, the history is current and nothing is skipped.
    let report = controller.step(&input(1, None)).unwrap();
    let forecaster = controller.forecaster().unwrap();
    assert_eq!(
        forecaster.history().last_time_s(),
        epoch("2000-01-01T05:00:00")
    );
    let sampled = forecaster
        .sample(
            config.horizon_steps,
            K,
            step_seed(config.seed, HOUR_S, HOUR_S),
        )
        .unwrap();
    let mut first: Vec<f64> = (0..K).map(|k| sampled.yhat[(0, k)]).collect();
    first.sort_by(f64::total_cmp);
    assert_eq!(
        report.next_inflow.p10_m3s,
        percentile_of_sorted(&first, 10.0)
    );
}

#[test]
fn a_repeated_step_does_not_append_twice() {
    let mut controller = build(config(Strategy::Scenario));
    controller.step(&input(0, None)).unwrap();
    let rows = controller.forecaster().unwrap().history().len();
    controller.step(&input(0, None)).unwrap();
    assert_eq!(controller.forecaster().unwrap().history().len(), rows);
}

#[test]
fn a_failing_solver_gives_the_fallback_and_the_loop_goes_on() {
    let mut config = config(Strategy::DeterministicClimatology);
    config.solver_settings.max_iterations = 1;
    let mut controller = build(config.clone());
    let reports = run(&mut controller, 0..4);
    assert!(reports
        .iter()
        .all(|r| r.plan.status == PlanStatus::Fallback));
    // The first fallback is the demand clamped to the bounds, later ones the shifted plan.
    assert_eq!(
        reports[0].plan.fallback_source,
        Some(FallbackSource::ClampedDemand)
    );
    assert_eq!(reports[0].release_decision_m3s, reports[0].demand_now_m3s);
    for pair in reports.windows(2) {
        assert_eq!(
            pair[1].plan.fallback_source,
            Some(FallbackSource::ShiftedPrevious)
        );
        assert_eq!(
            pair[1].plan.release_plan_m3s[..23],
            pair[0].plan.release_plan_m3s[1..]
        );
    }
    for r in &reports {
        assert_plan_is_sane(r, &config);
    }
}

#[test]
fn a_clone_and_a_serialized_copy_continue_like_the_original() {
    for model in ScenarioModel::ALL {
        clone_and_serialized_copy_continue(model);
    }
}

fn clone_and_serialized_copy_continue(model: ScenarioModel) {
    let mut controller = build(config_with(Strategy::Scenario, model));
    run(&mut controller, 0..3);
    let mut copy = controller.clone();
    let bytes = postcard::to_allocvec(&controller).unwrap();
    let mut restored: Controller = postcard::from_bytes(&bytes).unwrap();
    // The remembered plan is part of the state.
    assert!(controller.planner().previous_plan_m3s().is_some());
    assert_eq!(
        restored.planner().previous_plan_m3s(),
        controller.planner().previous_plan_m3s()
    );
    // Across midnight, so the daily model completes a day and refits in the copies too.
    let first = run(&mut controller, 3..27);
    for other in [run(&mut copy, 3..27), run(&mut restored, 3..27)] {
        for (a, b) in first.iter().zip(&other) {
            // The forecaster's history and fit are state: the scenarios are bit-identical.
            assert_eq!(a.next_inflow, b.next_inflow, "{model}");
            // The backend's caches are not: plans agree to the solver's accuracy.
            let scale = a.release_decision_m3s.abs().max(1.0);
            assert!((a.release_decision_m3s - b.release_decision_m3s).abs() <= 1e-9 * scale);
        }
    }
}

#[test]
fn the_daily_model_knows_the_day_it_is_filling_and_plans_for_its_mean() {
    let mut forecast = build(config_with(
        Strategy::DeterministicForecast,
        ScenarioModel::ProphetDailyAr,
    ));
    let mut scenario = build(config_with(
        Strategy::Scenario,
        ScenarioModel::ProphetDailyAr,
    ));
    // At t = 0 nothing of 1 January is known: the nominal forecast is the model's mean and the
    // scenarios spread.
    let model = forecast.inflow_model().unwrap();
    let mean = model.nominal(epoch("2000-01-01"), HOUR_S, 24).unwrap();
    let report = forecast.step(&input(0, None)).unwrap();
    assert_eq!(report.next_inflow.mean_m3s, mean[0]);
    let report = scenario.step(&input(0, None)).unwrap();
    assert!(report.next_inflow.p10_m3s < report.next_inflow.p90_m3s);
    // The hour -1 measurement was already in the daily history: nothing was added.
    assert!(scenario.inflow_model().unwrap().covered_until_s() == epoch("2000-01-01"));
    // From t = 1 h the day is being filled (41 m³/s, then 42): its remaining hours are the
    // mean so far, in every scenario.
    for (k, day_mean) in [(1, 41.0), (2, 41.5)] {
        let report = forecast.step(&input(k, None)).unwrap();
        assert_eq!(report.next_inflow.mean_m3s, day_mean);
        let report = scenario.step(&input(k, None)).unwrap();
        assert_eq!(report.next_inflow.p10_m3s, day_mean);
        assert_eq!(report.next_inflow.p90_m3s, day_mean);
    }
    let Some(InflowModel::ProphetDailyAr(daily)) = scenario.inflow_model() else {
        panic!("not the daily model")
    };
    assert_eq!(daily.partial_day().unwrap().covered_s, 2.0 * HOUR_S);
    assert_eq!(daily.days(), 365);
}

#[test]
fn k_follows_from_epsilon_and_beta() {
    for (bound, expected) in [
        (ScenarioBound::Explicit, 379),
        (ScenarioBound::CampiGaratti, 258),
    ] {
        let config = ControllerConfig {
            scenario_count: ScenarioCount::FromGuarantee {
                epsilon: 0.2,
                beta: 1e-6,
                bound,
            },
            ..ControllerConfig::default()
        };
        let (controller, _) = Controller::new(config, data()).unwrap();
        assert_eq!(controller.scenarios_per_step(), expected);
    }
}

#[test]
fn bad_configurations_are_refused_with_the_parameter_named() {
    let refused = |config: ControllerConfig, data: ControllerData| {
        Controller::new(config, data).unwrap_err().to_string()
    };
    let base = config(Strategy::Scenario);
    let cases: Vec<(ControllerConfig, &str)> = vec![
        (
            ControllerConfig {
                horizon_steps: 0,
                ..base.clone()
            },
            "parameter horizon = 0 is out of range: 1 to 48",
        ),
        (
            ControllerConfig {
                horizon_steps: 49,
                ..base.clone()
            },
            "parameter horizon = 49",
        ),
        (
            ControllerConfig {
                scenario_count: ScenarioCount::FromGuarantee {
                    epsilon: 1.5,
                    beta: 1e-6,
                    bound: ScenarioBound::Explicit,
                },
                ..base.clone()
            },
            // A range the settings table declares; here the guarantee's own check refuses it.
            "epsilon",
        ),
        (
            ControllerConfig {
                problem: ProblemConfig {
                    release_min_m3s: 100.0,
                    release_max_m3s: 50.0,
                    ..base.problem
                },
                ..base.clone()
            },
            "parameter release_max = 50",
        ),
        (
            ControllerConfig {
                retrain_interval: 0,
                ..base.clone()
            },
            "parameter retrain_interval = 0",
        ),
        (
            ControllerConfig {
                solver: "simplex".into(),
                ..base.clone()
            },
            "parameter solver: unknown solver \"simplex\"",
        ),
        (
            ControllerConfig {
                solver_settings: crate::mpc::SolverSettings {
                    tolerance: 1.5,
                    ..crate::mpc::SolverSettings::DEFAULT
                },
                ..base.clone()
            },
            // The FMU's range is its settings table's; the backend refuses what no solver takes.
            "tolerance",
        ),
    ];
    for (config, needle) in cases {
        let message = refused(config, data());
        assert!(message.contains(needle), "{message:?} lacks {needle:?}");
    }
    // The forecasting strategies need a history that ends before FMI time 0.
    let no_history = ControllerData {
        history: None,
        ..data()
    };
    assert!(refused(base.clone(), no_history).contains("needs a training history"));
    // A start inside the history: the rows before the start day (record::history_window).
    let late = ControllerConfig {
        start_epoch_s: epoch("1999-06-01"),
        ..base.clone()
    };
    let (_, start) = Controller::new(late, data()).unwrap();
    assert_eq!(
        start.history_span_s,
        Some((epoch("1999-01-01"), epoch("1999-05-31")))
    );
    // A start before it: nothing to fit.
    let early = ControllerConfig {
        start_epoch_s: epoch("1999-01-01"),
        ..base.clone()
    };
    assert!(matches!(
        Controller::new(early, data()),
        Err(ControllerError::History(why)) if why.contains("0 row(s)")
    ));
    // The climatology strategy needs a climatology.
    let no_climatology = ControllerData {
        climatology: None,
        ..data()
    };
    assert!(
        refused(config(Strategy::DeterministicClimatology), no_climatology)
            .contains("needs a climatology")
    );
    // The daily model needs a few days of history.
    let history = history_1999();
    let short = ControllerData {
        history: Some(
            History::new(
                history.times_s()[..3].to_vec(),
                history.values()[..3].to_vec(),
            )
            .unwrap(),
        ),
        ..data()
    };
    let err = Controller::new(
        config_with(Strategy::Scenario, ScenarioModel::ProphetDailyAr),
        short,
    )
    .unwrap_err();
    assert!(
        matches!(&err, ControllerError::History(why) if why.contains("3 complete days")),
        "{err}"
    );
    // The others do not.
    let no_history = ControllerData {
        history: None,
        ..data()
    };
    assert!(Controller::new(config(Strategy::External), no_history).is_ok());
}

#[test]
fn a_wrong_step_or_a_nan_input_is_an_error() {
    let mut controller = build(config(Strategy::DeterministicClimatology));
    let err = controller
        .step(&StepInput {
            step_s: 7200.0,
            ..input(0, None)
        })
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("the communication step 7200 s must equal the control step 3600 s"),
        "{err}"
    );
    let err = controller
        .step(&StepInput {
            level_m: f64::NAN,
            ..input(0, None)
        })
        .unwrap_err()
        .to_string();
    assert!(err.contains("storage0_m3"), "{err}");
}

/// The numbers of a report that the clock does not touch, for bit-for-bit comparisons.
fn numbers(report: &StepReport) -> (Vec<f64>, f64, f64, f64, NextInflow, usize) {
    (
        report.plan.release_plan_m3s.clone(),
        report.plan.objective,
        report.release_decision_m3s,
        report.predicted_min_level_m,
        report.next_inflow,
        report.scenarios_used,
    )
}

#[test]
fn a_step_of_several_control_periods_is_one_step_per_period_with_the_inputs_held() {
    for strategy in [Strategy::Scenario, Strategy::DeterministicClimatology] {
        let mut multi = build(config(strategy));
        let mut single = multi.clone();
        let held = input(0, None);
        let report = multi
            .advance(&StepInput {
                step_s: 3.0 * HOUR_S,
                ..held
            })
            .unwrap()
            .expect("a step of three periods plans");
        assert_eq!(report.plans, 3);
        let singles: Vec<StepReport> = (0..3)
            .map(|j| {
                single
                    .step(&StepInput {
                        time_s: j as f64 * HOUR_S,
                        ..held
                    })
                    .unwrap()
            })
            .collect();
        assert_eq!(numbers(&report), numbers(&singles[2]), "{strategy:?}");
        // Both are now at the same point: the next period gives the same plan.
        let next = input(3, None);
        assert_eq!(
            numbers(&multi.step(&next).unwrap()),
            numbers(&single.step(&next).unwrap()),
            "{strategy:?}"
        );
        if strategy.uses_forecaster() {
            assert_eq!(
                multi.forecaster().unwrap().history().len(),
                single.forecaster().unwrap().history().len()
            );
        }
    }
}

#[test]
fn a_step_of_one_control_period_is_exactly_a_step() {
    let mut advanced = build(config(Strategy::Scenario));
    let mut stepped = advanced.clone();
    for k in 0..3 {
        assert_eq!(
            numbers(&advanced.advance(&input(k, None)).unwrap().unwrap()),
            numbers(&stepped.step(&input(k, None)).unwrap())
        );
    }
}

/// A controller stepped by `step_s` from 0 for `steps` communication steps with the same
/// inputs at every point: what each doStep reported (None: no plan time in it).
fn stepped_by(step_s: f64, steps: usize) -> Vec<Option<StepReport>> {
    let mut controller = build(config(Strategy::Scenario));
    (0..steps)
        .map(|n| {
            controller
                .advance(&StepInput {
                    time_s: n as f64 * step_s,
                    step_s,
                    ..input(0, None)
                })
                .unwrap()
        })
        .collect()
}

#[test]
fn any_communication_step_plans_on_the_controllers_own_clock() {
    // With the same inputs everywhere, the plans do not depend on the communication steps:
    // the plan at each multiple of the control step is the hourly run's.
    let hourly = stepped_by(HOUR_S, 9);
    let hour = |k: usize| numbers(hourly[k].as_ref().unwrap());
    // 15 552 s = 4 periods and 1 152 s of the fifth: plans at 0, 1, 2, 3, 4 h, then at 5, 6, 7,
    // 8 h (18 000 to 28 800 s lie in [15 552, 31 104)).
    let long = stepped_by(15_552.0, 2);
    let (first, second) = (long[0].as_ref().unwrap(), long[1].as_ref().unwrap());
    assert_eq!((first.plans, second.plans), (5, 4));
    assert_eq!(numbers(first), hour(4));
    assert_eq!(numbers(second), hour(8));
    // 1 800 s: a plan every other step, the decision held in between.
    let half = stepped_by(1800.0, 6);
    for (n, report) in half.iter().enumerate() {
        match report {
            Some(report) => {
                assert_eq!(n % 2, 0, "step {n} planned");
                assert_eq!(report.plans, 1);
                assert_eq!(numbers(report), hour(n / 2), "step {n}");
            }
            None => assert_eq!(n % 2, 1, "step {n} did not plan"),
        }
    }
}

#[test]
fn between_two_plans_the_inflow_is_averaged_and_the_level_not_read() {
    let mut halves = build(config(Strategy::Scenario));
    let mut hours = halves.clone();
    let at = |time_s: f64, step_s: f64, level_m: f64, inflow_m3s: f64| StepInput {
        time_s,
        step_s,
        level_m,
        inflow_m3s,
        ..input(0, None)
    };
    halves
        .advance(&at(0.0, 1800.0, 0.02, 40.0))
        .unwrap()
        .unwrap();
    // A level read between two plans would change the plan: it is not read.
    assert!(halves
        .advance(&at(1800.0, 1800.0, 9.0, 40.0))
        .unwrap()
        .is_none());
    // The hour [0, 3600) was measured as 40 over its first half and 50 over its second.
    let averaged = halves
        .advance(&at(3600.0, 1800.0, 0.01, 50.0))
        .unwrap()
        .unwrap();
    hours
        .advance(&at(0.0, HOUR_S, 0.02, 40.0))
        .unwrap()
        .unwrap();
    let expected = hours
        .advance(&at(3600.0, HOUR_S, 0.01, 45.0))
        .unwrap()
        .unwrap();
    assert_eq!(numbers(&averaged), numbers(&expected));
    assert_eq!(
        halves.forecaster().unwrap().history().values(),
        hours.forecaster().unwrap().history().values()
    );
}

#[test]
fn one_communication_step_plans_at_most_744_periods_and_says_so() {
    let controller = build(config(Strategy::DeterministicClimatology));
    let max = MAX_PERIODS_PER_STEP as f64 * HOUR_S;
    assert_eq!(
        controller.plans_in(0.0, max).unwrap(),
        (MAX_PERIODS_PER_STEP, 0.0)
    );
    // An importer's rounding of t + h - t is not a different step.
    assert_eq!(controller.plans_in(0.0, 4.0 * HOUR_S + 2e-9).unwrap().0, 4);
    assert_eq!(controller.plans_in(0.0, HOUR_S - 1e-9).unwrap().0, 1);
    assert_eq!(controller.plans_in(0.0, 5400.0).unwrap().0, 2);
    for (step_s, periods) in [
        (max + HOUR_S, "spans 745 control steps"),
        (max + 1.0, "spans 745 control steps"),
        (1e300, "e296 control steps"),
    ] {
        let err = controller.plans_in(0.0, step_s).unwrap_err().to_string();
        assert!(
            err.contains(periods)
                && err.contains(&format!(
                    "more than the {MAX_PERIODS_PER_STEP} one doStep may take"
                )),
            "{step_s}: {err}"
        );
        assert!(!err.contains("7.45e2"), "{err}");
    }
    for step_s in [0.0, -3600.0, f64::NAN, f64::INFINITY] {
        let err = controller.plans_in(0.0, step_s).unwrap_err().to_string();
        assert!(
            err.contains("not a finite positive step"),
            "{step_s}: {err}"
        );
    }
}

#[test]
fn the_first_plan_is_the_first_steps_plan_and_leaves_the_controller_as_it_was() {
    for strategy in Strategy::ALL {
        let forecast: Vec<f64> = (0..24).map(|i| 50.0 + i as f64).collect();
        let fresh = build(config(strategy));
        let mut planned = fresh.clone();
        let first = planned.first_plan(&input(0, Some(&forecast))).unwrap();
        assert_plan_is_sane(&first, planned.config());
        // The same inputs at the first step: the same numbers, from the same state.
        let mut untouched = fresh.clone();
        let expected = untouched.step(&input(0, Some(&forecast))).unwrap();
        assert_eq!(numbers(&first), numbers(&expected), "{strategy:?}");
        assert_eq!(
            numbers(&planned.step(&input(0, Some(&forecast))).unwrap()),
            numbers(&expected),
            "{strategy:?}"
        );
        // Other inputs at the first step: planned afresh, as if there had been no first plan.
        let other = StepInput {
            level_m: 0.3,
            inflow_m3s: 90.0,
            ..input(0, Some(&forecast))
        };
        let mut planned = fresh.clone();
        planned.first_plan(&input(0, Some(&forecast))).unwrap();
        assert_eq!(
            numbers(&planned.step(&other).unwrap()),
            numbers(&fresh.clone().step(&other).unwrap()),
            "{strategy:?}"
        );
    }
}

#[test]
fn the_sop_strategy_decides_by_its_rule_from_the_measured_level_and_the_last_inflow() {
    let config = ControllerConfig {
        sop_margin_m: 0.01,
        ..config(Strategy::Sop)
    };
    let mut controller = build(config.clone());
    assert!(controller.inflow_model().is_none(), "no forecaster");
    let rule = sop::SopRule {
        margin_m: 0.01,
        ..sop::SopRule::default()
    };
    let curves = crate::bound::curves::ReleaseCurves::default();
    // Well above the margin: the demand of the hour; just above it: what keeps the level on
    // it with the last inflow held; below it: the environmental flow.
    for level_m in [0.5, -0.185, -0.3] {
        let step = StepInput {
            level_m,
            ..input(0, None)
        };
        let report = controller.step(&step).unwrap();
        let expected = rule.decision_m3s(&sop::SopInput {
            level_m,
            inflow_last_m3s: step.inflow_m3s,
            demand_m3s: report.demand_now_m3s,
            step_s: HOUR_S,
            min_release_m3s: curves.min_release_m3s(level_m),
            max_release_m3s: curves.max_release_m3s(level_m),
        });
        assert_eq!(report.release_decision_m3s, expected, "level {level_m}");
        assert_eq!(report.plan.backend, "sop");
        assert_eq!(report.plan.status, PlanStatus::Optimal);
        assert_eq!(report.scenarios_used, 1);
        // The plan is the rule over the horizon with the inflow held: the predicted level
        // never goes below the margin unless it started there.
        if level_m > -0.19 {
            assert!(
                report.predicted_min_level_m >= -0.19 - 1e-9,
                "{}",
                report.predicted_min_level_m
            );
        }
    }
    let at_demand = controller
        .step(&StepInput {
            level_m: 0.5,
            ..input(1, None)
        })
        .unwrap();
    assert_eq!(at_demand.release_decision_m3s, at_demand.demand_now_m3s);
    let below = controller
        .step(&StepInput {
            level_m: -0.3,
            ..input(2, None)
        })
        .unwrap();
    assert_eq!(
        below.release_decision_m3s,
        crate::constants::ENVIRONMENTAL_FLOW_M3S
    );
}

fn operating_config(strategy: Strategy, days: usize) -> ControllerConfig {
    ControllerConfig {
        objective: Objective::Operating,
        horizon_days: days,
        ..config_with(strategy, ScenarioModel::ProphetDailyAr)
    }
}

#[test]
fn the_operating_objective_plans_over_weeks_for_every_forecasting_strategy() {
    for strategy in [
        Strategy::Scenario,
        Strategy::DeterministicForecast,
        Strategy::DeterministicClimatology,
        Strategy::Sop,
    ] {
        let config = operating_config(strategy, 30);
        let mut controller = build(config.clone());
        for report in run(&mut controller, 0..3) {
            assert_plan_is_sane(&report, &config);
            assert_eq!(report.plan.status, PlanStatus::Optimal, "{strategy:?}");
            if strategy != Strategy::Sop {
                assert_eq!(report.plan.backend, "operating-ipm", "{strategy:?}");
                // The plan's objective is the operating cost, its gap the certificate.
                let gap = report.plan.suboptimality_bound.unwrap();
                assert!(
                    gap >= 0.0 && gap <= 1e-6 * report.plan.objective.max(1.0),
                    "{gap}"
                );
            }
        }
    }
}

#[test]
fn a_dry_start_under_the_operating_objective_releases_less_than_the_demand() {
    // From just above the dry level, the deficit now costs less than the dry depth and the
    // terminal shortfall the scenarios' low inflow would bring: the plan hedges.
    let config = operating_config(Strategy::DeterministicClimatology, 30);
    let mut controller = build(config);
    let report = controller
        .step(&StepInput {
            level_m: -0.15,
            ..input(0, None)
        })
        .unwrap();
    let demand = report.demand_now_m3s + crate::constants::ENVIRONMENTAL_FLOW_M3S;
    assert!(
        report.release_decision_m3s < demand - 1.0,
        "release {} against demand + MEF {demand}",
        report.release_decision_m3s
    );
}

#[test]
fn horizon_days_needs_the_operating_objective_and_a_forecasting_strategy() {
    let paper = ControllerConfig {
        horizon_days: 10,
        ..config(Strategy::Scenario)
    };
    let err = Controller::new(paper, data()).unwrap_err().to_string();
    assert!(
        err.contains("horizon_days") && err.contains("objective"),
        "{err}"
    );
    let external = operating_config(Strategy::External, 10);
    let err = Controller::new(external, data()).unwrap_err().to_string();
    assert!(
        err.contains("horizon_days") && err.contains("external"),
        "{err}"
    );
    let ensemble = operating_config(Strategy::Ensemble, 0);
    let err = Controller::new(ensemble, data()).unwrap_err().to_string();
    assert!(
        err.contains("objective") && err.contains("ensemble"),
        "{err}"
    );
    // External keeps the hourly horizon and plans for the given forecast.
    let forecast: Vec<f64> = (0..HORIZON_MAX).map(|i| 80.0 + i as f64).collect();
    let mut external = build(operating_config(Strategy::External, 0));
    let report = external.step(&input(0, Some(&forecast))).unwrap();
    assert_eq!(report.plan.backend, "operating-ipm");
    let long = operating_config(Strategy::Scenario, HORIZON_DAYS_MAX + 1);
    let err = Controller::new(long, data()).unwrap_err().to_string();
    assert!(err.contains("horizon_days"), "{err}");
}
