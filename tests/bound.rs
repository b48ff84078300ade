//! The perfect-foresight bound on the record: the replay matches the claim, no baseline beats
//! it, a brute-force search on small windows finds nothing better, the water values are the
//! objective's sensitivity, and the open days of the 2002 flood replay exactly. Every test
//! skips (passes with a note) without the Lake Como data folder.

use chrono::NaiveDate;

use lario::bound::baselines;
use lario::bound::curves::ReleaseCurves;
use lario::bound::problem::SPILL_GUARD_M;
use lario::bound::window::Window;
use lario::bound::{plan, run, BoundSettings, DayRegime};
use lario::controller::sop::SopRule;
use lario::controller::DayOfYearTable;
use lario::data::{data_available, data_dir, load_demand, LakeRecord};
use lario::objectives::{
    operating_cost, OperatingObjective, Thresholds, Trajectory, HOURS_PER_DAY,
};

struct Data {
    record: LakeRecord,
    demand: DayOfYearTable,
}

fn data() -> Option<Data> {
    let dir = data_dir();
    if !data_available(&dir) {
        eprintln!(
            "skipped: no Lake Como data at {} (set LARIO_DATA)",
            dir.display()
        );
        return None;
    }
    Some(Data {
        record: LakeRecord::load(&dir).expect("the record loads"),
        demand: DayOfYearTable::new("demand", load_demand(&dir).unwrap()).unwrap(),
    })
}

fn date(y: i32, m: u32, d: u32) -> NaiveDate {
    NaiveDate::from_ymd_opt(y, m, d).unwrap()
}

fn year(data: &Data, y: i32) -> Window {
    let days = (date(y + 1, 1, 1) - date(y, 1, 1)).num_days() as usize;
    Window::from_record(&data.record, date(y, 1, 1), days, None).unwrap()
}

fn cost(data: &Data, t: &Trajectory, objective: &OperatingObjective) -> f64 {
    operating_cost(t, &data.demand, &Thresholds::default(), objective)
        .unwrap()
        .total
}

#[test]
fn a_test_years_plan_replays_to_the_objective_it_claims() {
    let Some(data) = data() else { return };
    let window = year(&data, 2010);
    let objective = OperatingObjective::with_terminal_level(window.level_start_m);
    let bound = run(
        &window,
        &data.demand,
        &Thresholds::default(),
        &objective,
        &BoundSettings::default(),
    )
    .unwrap();
    let check = bound.replay_check;
    assert!(check.passed, "{check:?}");
    assert!(check.relative_difference < 1e-6, "{check:?}");
    assert!(check.max_level_difference_m < 1e-9, "{check:?}");
    assert!(check.max_release_difference_m3s < 1e-6, "{check:?}");
    assert!(bound.plan.converged, "{:?}", bound.plan.programs);
    // The sequence never raises J, and Clarabel's J is the claimed one.
    for pair in bound.plan.programs.windows(2) {
        assert!(
            pair[1].objective <= pair[0].objective * (1.0 + 1e-7),
            "{:?}",
            bound.plan.programs
        );
    }
    let solver_gap =
        (bound.plan.solver_objective - check.claimed_objective).abs() / check.claimed_objective;
    assert!(solver_gap < 1e-6, "{solver_gap}");
    assert!(bound
        .plan
        .regime
        .iter()
        .all(|r| *r == DayRegime::Controlled));
    // The plan stays inside the controlled band the replay needs.
    let curves = ReleaseCurves::default();
    assert!(bound.lake.max_level_m <= curves.free_spill_level_m - SPILL_GUARD_M + 1e-9);
}

#[test]
fn no_baseline_beats_the_bound_under_the_same_objective() {
    let Some(data) = data() else { return };
    for y in [1994, 2007] {
        let window = year(&data, y);
        let historical = baselines::historical(&window).unwrap();
        let sop = baselines::sop(
            &window,
            &data.demand,
            &SopRule::default(),
            &ReleaseCurves::default(),
        )
        .unwrap();
        for flood_weight in [1e3, 1e6] {
            let objective = OperatingObjective {
                flood_weight,
                ..OperatingObjective::with_terminal_level(window.level_start_m)
            };
            let bound = run(
                &window,
                &data.demand,
                &Thresholds::default(),
                &objective,
                &BoundSettings::default(),
            )
            .unwrap();
            let j = bound.replay_check.replayed_objective;
            let (h, s) = (
                cost(&data, &historical, &objective),
                cost(&data, &sop, &objective),
            );
            assert!(
                j <= h && j <= s,
                "{y} w_f {flood_weight}: bound {j}, historical {h}, sop {s}"
            );
        }
    }
}

/// The best plan over every combination of the candidate releases of each day, each checked
/// against the real curves at both ends of its day (exact for a constant release, the module
/// docs say why) and scored by the objectives module on its own trajectory: (J, releases).
fn brute_force(
    data: &Data,
    window: &Window,
    objective: &OperatingObjective,
    candidates: &[Vec<f64>],
) -> (f64, Vec<f64>) {
    let curves = ReleaseCurves::default();
    let area = lario::constants::LAKE_AREA_M2;
    let top = curves.free_spill_level_m - SPILL_GUARD_M;
    let n = window.days();
    let mut best = (f64::INFINITY, Vec::new());
    let mut index = vec![0usize; n];
    'all: loop {
        let mut level = window.level_start_m;
        let mut hourly = Vec::with_capacity(HOURS_PER_DAY * n);
        let mut releases = Vec::with_capacity(n);
        let mut feasible = true;
        for (d, &i) in index.iter().enumerate() {
            let r = candidates[d][i];
            let next = level + 86_400.0 * (window.inflow_m3s[d] - r) / area;
            let within = r >= 5.0
                && r <= curves.max_release_m3s(level)
                && r <= curves.max_release_m3s(next)
                && next <= top;
            if !within {
                feasible = false;
                break;
            }
            hourly.extend((1..=HOURS_PER_DAY).map(|h| level + (next - level) * h as f64 / 24.0));
            releases.push(r);
            level = next;
        }
        if feasible {
            let trajectory = Trajectory {
                start: window.start,
                level_start_m: window.level_start_m,
                level_end_of_hour_m: hourly,
                release_mean_m3s: releases.clone(),
            };
            let j = cost(data, &trajectory, objective);
            if j < best.0 {
                best = (j, releases);
            }
        }
        for (slot, options) in index.iter_mut().zip(candidates) {
            *slot += 1;
            if *slot < options.len() {
                continue 'all;
            }
            *slot = 0;
        }
        break;
    }
    best
}

/// The grid search refined twice around its best point: steps of 0.5, 0.005 and 5e-5 m³/s.
fn refined_search(data: &Data, window: &Window, objective: &OperatingObjective) -> f64 {
    let around = |centre: f64, half: f64, step: f64| -> Vec<f64> {
        (0..=(2.0 * half / step).round() as usize)
            .map(|i| centre - half + step * i as f64)
            .filter(|r| *r >= 5.0)
            .collect()
    };
    let coarse: Vec<Vec<f64>> = (0..window.days())
        .map(|_| around(252.5, 247.5, 0.5))
        .collect();
    let (mut j, mut plan) = brute_force(data, window, objective, &coarse);
    for (half, step) in [(0.5, 0.005), (0.005, 5e-5)] {
        assert!(j.is_finite(), "no feasible plan on the grid");
        let fine: Vec<Vec<f64>> = plan.iter().map(|&r| around(r, half, step)).collect();
        (j, plan) = brute_force(data, window, objective, &fine);
    }
    j
}

#[test]
fn on_small_windows_a_brute_force_search_finds_no_better_plan() {
    let Some(data) = data() else { return };
    // Two days (grids of 991² and 201² plans): the rising lake of May 2010 from 1.10 m, its flood
    // threshold 2 cm lower than the default so that the maximum release binds and the flood
    // term counts, and a dry spell of August 2007 from just above the dry threshold (deficit
    // against dry depth).
    for (start, level, flood_weight, margin_m) in [
        (date(2010, 5, 12), Some(1.10), 1e5, 0.02),
        (date(2010, 5, 12), Some(1.10), 1e3, 0.02),
        (date(2007, 8, 18), Some(-0.17), 1e5, 0.001),
    ] {
        let window = Window::from_record(&data.record, start, 2, level).unwrap();
        let objective = OperatingObjective {
            flood_weight,
            margin_m,
            ..OperatingObjective::with_terminal_level(window.level_start_m)
        };
        let bound = run(
            &window,
            &data.demand,
            &Thresholds::default(),
            &objective,
            &BoundSettings::default(),
        )
        .unwrap();
        assert!(bound.replay_check.passed, "{:?}", bound.replay_check);
        assert!(bound
            .plan
            .regime
            .iter()
            .all(|r| *r == DayRegime::Controlled));
        let j = bound.replay_check.replayed_objective;
        let grid = refined_search(&data, &window, &objective);
        assert!(
            j <= grid * (1.0 + 1e-9),
            "{start}: bound {j} > grid search {grid}"
        );
        // The last grid is 5e-5 m³/s fine around the search's optimum: the two agree.
        assert!(
            grid - j <= 1e-5 * grid.abs().max(1.0),
            "{start}: bound {j}, grid {grid}"
        );
    }
}

#[test]
fn the_water_values_are_the_objectives_sensitivity_to_the_inflow() {
    let Some(data) = data() else { return };
    let window = Window::from_record(&data.record, date(2007, 6, 1), 60, None).unwrap();
    let objective = OperatingObjective::with_terminal_level(window.level_start_m);
    let settings = BoundSettings::default();
    let solve = |w: &Window| {
        plan(
            w,
            &data.demand,
            &Thresholds::default(),
            &objective,
            &settings,
        )
        .unwrap()
    };
    let base = solve(&window);
    // 1 m³/s more or less on day d for a day: ±86 400 m³, ±0.592 mm of level.
    let dq = 1.0;
    let dh = 86_400.0 * dq / lario::constants::LAKE_AREA_M2;
    for d in [5, 30, 50] {
        let mut wetter = window.clone();
        wetter.inflow_m3s[d] += dq;
        let mut drier = window.clone();
        drier.inflow_m3s[d] -= dq;
        let numeric =
            (solve(&drier).solver_objective - solve(&wetter).solver_objective) / (2.0 * dh);
        let dual = base.water_value_per_m[d];
        assert!(
            (numeric - dual).abs() <= 0.02 * dual.abs().max(1.0),
            "day {d}: finite difference {numeric}, multiplier {dual}"
        );
    }
}

#[test]
fn the_2002_flood_is_planned_with_the_gate_open_and_replays_exactly() {
    let Some(data) = data() else { return };
    let window = Window::from_record(&data.record, date(2002, 10, 1), 92, None).unwrap();
    let objective = OperatingObjective::with_terminal_level(window.level_start_m);
    let bound = run(
        &window,
        &data.demand,
        &Thresholds::default(),
        &objective,
        &BoundSettings::default(),
    )
    .unwrap();
    let open = bound
        .plan
        .regime
        .iter()
        .filter(|r| **r == DayRegime::Open)
        .count();
    assert!(open > 0, "no open day in the 2002 flood");
    assert!(bound.replay_check.passed, "{:?}", bound.replay_check);
    assert!(
        bound.replay_check.max_level_difference_m < 1e-9,
        "{:?}",
        bound.replay_check
    );
    // Every policy is above the fully open lake, which reached 2.59 m; the bound's peak is
    // the Reservoir's own, above 2.5 m.
    assert!(bound.lake.max_level_m > 2.5, "{}", bound.lake.max_level_m);
    let historical = baselines::historical(&window).unwrap();
    assert!(
        bound.replay_check.replayed_objective <= cost(&data, &historical, &objective),
        "the bound is worse than the historical regulation in 2002"
    );
}

#[test]
fn a_start_the_plan_cannot_control_is_refused_by_name() {
    let Some(data) = data() else { return };
    let window = Window::from_record(&data.record, date(1984, 2, 1), 10, Some(-0.6)).unwrap();
    let objective = OperatingObjective::with_terminal_level(-0.6);
    let err = plan(
        &window,
        &data.demand,
        &Thresholds::default(),
        &objective,
        &BoundSettings::default(),
    )
    .unwrap_err();
    assert!(
        err.is_bad_input() && err.to_string().contains("start level"),
        "{err}"
    );
    let err = Window::from_record(&data.record, date(1940, 1, 1), 10, None).unwrap_err();
    assert!(err.to_string().contains("1946-01-01"), "{err}");
}
