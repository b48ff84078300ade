//! The baselines through the Reservoir's dynamics reproduce the reference numbers of
//! `../shared/docs/operations.md` ("Reference numbers (measured)"): the record's 13 test years
//! as full calendar years from the observed 1 January level, flood days from the level at
//! 24:00, the Polimi squared deficit, dry hours below −0.2 m. The table rounds the squared
//! deficit to a whole number; the counts are exact. Skips without the data folder.
//!
//! The table read the demand by the ordinal day of the year (1 March is day 61 in a leap
//! year); lario reads it by [`lario::time::day_of_year_365`] (29 February repeats 28 February,
//! 1 March is day 60 in every year), the calendar the controller's demand follows. The two
//! agree on common years; on the leap test years (1952, 1996) the demand, hence the squared
//! deficit and the sop rule's releases, differ (docs/bound.md), so those rows are checked only
//! where the demand does not enter: the historical flood days and dry hours.

use chrono::NaiveDate;

use lario::bound::baselines;
use lario::bound::curves::ReleaseCurves;
use lario::bound::window::Window;
use lario::controller::sop::SopRule;
use lario::controller::DayOfYearTable;
use lario::data::{data_available, data_dir, load_demand, LakeRecord};
use lario::objectives::{lake_objectives, LakeObjectives, Thresholds, Trajectory};

/// operations.md: year; historical flood days, squared deficit, dry hours; the no-forecast
/// rule's flood days, squared deficit, dry hours.
const REFERENCE: [(i32, [f64; 3], [f64; 3]); 13] = [
    (1950, [4.0, 1176.0, 703.0], [39.0, 260.0, 0.0]),
    (1952, [11.0, 802.0, 0.0], [96.0, 40.0, 0.0]),
    (1961, [7.0, 1579.0, 1147.0], [153.0, 1485.0, 0.0]),
    (1966, [16.0, 1648.0, 0.0], [86.0, 732.0, 0.0]),
    (1970, [6.0, 3158.0, 193.0], [26.0, 2096.0, 1.0]),
    (1971, [9.0, 1567.0, 1175.0], [102.0, 1085.0, 0.0]),
    (1974, [0.0, 4285.0, 0.0], [26.0, 5191.0, 0.0]),
    (1994, [0.0, 2006.0, 0.0], [156.0, 1929.0, 0.0]),
    (1996, [6.0, 2515.0, 1163.0], [49.0, 2596.0, 1.0]),
    (1998, [0.0, 1569.0, 170.0], [87.0, 2232.0, 0.0]),
    (2007, [0.0, 4886.0, 1548.0], [0.0, 6161.0, 2.0]),
    (2009, [0.0, 843.0, 2789.0], [136.0, 487.0, 0.0]),
    (2010, [3.0, 1021.0, 0.0], [140.0, 191.0, 0.0]),
];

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

fn year(data: &Data, y: i32) -> Window {
    let first = NaiveDate::from_ymd_opt(y, 1, 1).unwrap();
    let days = (NaiveDate::from_ymd_opt(y + 1, 1, 1).unwrap() - first).num_days() as usize;
    Window::from_record(&data.record, first, days, None).unwrap()
}

fn score(data: &Data, t: &Trajectory) -> LakeObjectives {
    lake_objectives(t, &data.demand, &Thresholds::default()).unwrap()
}

fn leap(y: i32) -> bool {
    NaiveDate::from_ymd_opt(y, 2, 29).is_some()
}

#[test]
fn the_reference_has_eleven_common_years() {
    assert_eq!(REFERENCE.iter().filter(|(y, _, _)| !leap(*y)).count(), 11);
}

fn assert_row(what: &str, y: i32, o: &LakeObjectives, expected: [f64; 3]) {
    let got = [o.flood_days as f64, o.squared_deficit, o.dry_hours as f64];
    assert_eq!(
        got[0], expected[0],
        "{what} {y}: flood days {got:?} vs {expected:?}"
    );
    assert!(
        (got[1] - expected[1]).abs() <= 0.5 + 1e-9,
        "{what} {y}: squared deficit {got:?} vs {expected:?}"
    );
    assert_eq!(
        got[2], expected[2],
        "{what} {y}: dry hours {got:?} vs {expected:?}"
    );
}

#[test]
fn the_historical_release_through_the_reservoir_reproduces_operations_md() {
    let Some(data) = data() else { return };
    for (y, historical, _) in REFERENCE {
        let o = score(&data, &baselines::historical(&year(&data, y)).unwrap());
        if leap(y) {
            assert_eq!(o.flood_days as f64, historical[0], "historical {y}: {o:?}");
            assert_eq!(o.dry_hours as f64, historical[2], "historical {y}: {o:?}");
        } else {
            assert_row("historical", y, &o, historical);
        }
    }
}

#[test]
fn the_sop_rule_through_the_reservoir_reproduces_the_no_forecast_rule_of_operations_md() {
    let Some(data) = data() else { return };
    let (rule, curves) = (SopRule::default(), ReleaseCurves::default());
    for (y, _, reference) in REFERENCE.into_iter().filter(|(y, _, _)| !leap(*y)) {
        let o = score(
            &data,
            &baselines::sop(&year(&data, y), &data.demand, &rule, &curves).unwrap(),
        );
        assert_row("sop", y, &o, reference);
    }
}
