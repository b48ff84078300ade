//! The caps of the command line's count options, checked while the arguments are parsed, so
//! that no count reaches an allocation unchecked (a `--repeat 1000000000` reserved 8 GB and
//! aborted).
//!
//! Each option's range is given to [`ranged`], whose error names the value and the range
//! (`1000000000 is not in 1..=100000`); clap adds the option's name and exits with status 2.
//! A count whose cap depends on another option (K·H) is checked by [`check_scenario_values`]
//! before the run.

use crate::mpc::problem::{MAX_HORIZON, MAX_SCENARIO_COUNT, MAX_SCENARIO_VALUES};

/// The most solves `lario solve --repeat` and fits `lario forecast --repeat` run: the option
/// is for timing, and keeps one time per run.
pub const MAX_REPEAT: usize = 100_000;

/// The most scenarios K a command draws per forecast: the problem type's cap.
pub const MAX_SCENARIOS: usize = MAX_SCENARIO_COUNT;

/// The longest forecast horizon H in steps: the problem type's cap (one year of hours).
pub const MAX_HORIZON_STEPS: usize = MAX_HORIZON;

/// The most scenario values K·H a command draws: the problem type's cap.
pub const MAX_VALUES: usize = MAX_SCENARIO_VALUES;

/// The longest window in days that `lario verify` takes for a day count (a fit or level
/// window): 100 years, more than the record's 65.
pub const MAX_WINDOW_DAYS: usize = 36_525;

/// The highest AR order of `lario verify --ar-order`: one year of daily residuals, the
/// training window each verification window is fitted on.
pub const MAX_AR_ORDER: usize = 365;

/// A clap value parser for an integer option: any integer is read, negative ones included,
/// and what lies outside `min..=max` is refused by its range.
pub fn ranged<T>(min: i128, max: i128) -> clap::builder::ValueParser
where
    T: TryFrom<i128> + Send + Sync + Clone + 'static,
{
    clap::builder::ValueParser::new(move |text: &str| -> Result<T, String> {
        let value: i128 = text
            .trim()
            .parse()
            .map_err(|_| format!("{text:?} is not an integer"))?;
        if !(min..=max).contains(&value) {
            return Err(format!("{value} is not in {min}..={max}"));
        }
        T::try_from(value).map_err(|_| format!("{value} is not in {min}..={max}"))
    })
}

/// The message when `scenarios` × `horizon` passes [`MAX_VALUES`], naming both options.
pub fn check_scenario_values(
    scenarios_option: &str,
    scenarios: usize,
    horizon_option: &str,
    horizon: usize,
) -> Result<(), String> {
    let values = scenarios.saturating_mul(horizon);
    if values > MAX_VALUES {
        return Err(format!(
            "{scenarios_option} {scenarios} × {horizon_option} {horizon} is {values} values, \
             more than the {MAX_VALUES} supported"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_value_outside_the_range_is_named_with_the_range() {
        let command = clap::Command::new("t").arg(
            clap::Arg::new("repeat")
                .long("repeat")
                .allow_negative_numbers(true)
                .value_parser(ranged::<usize>(1, MAX_REPEAT as i128)),
        );
        for text in ["0", "-1", "100001", "1000000000", "4294967296", "1e3", "x"] {
            let error = command
                .clone()
                .try_get_matches_from(["t", "--repeat", text])
                .unwrap_err()
                .to_string();
            assert!(error.contains("--repeat"), "{text}: {error}");
        }
        let matches = command
            .try_get_matches_from(["t", "--repeat", "100000"])
            .unwrap();
        assert_eq!(matches.get_one::<usize>("repeat"), Some(&MAX_REPEAT));
    }

    #[test]
    fn the_scenario_values_cap_names_both_options() {
        assert!(check_scenario_values("--scenarios", 380, "--horizon", 48).is_ok());
        let error = check_scenario_values("--scenarios", 100_000, "--horizon", 8760).unwrap_err();
        assert!(
            error.contains("--scenarios 100000 × --horizon 8760"),
            "{error}"
        );
    }
}
