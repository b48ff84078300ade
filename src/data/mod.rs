//! Readers of the Lake Como record and of the simulator's day-of-year tables.
//!
//! The data live outside the repository, in `../shared/data/lake_como/` (see its SOURCE.md);
//! the environment variable `LARIO_DATA` overrides the folder. Nothing here copies them.

pub mod synthetic;
pub mod timeseries;

use std::path::{Path, PathBuf};

use chrono::{Duration, NaiveDate};

/// A data file that could not be read or does not have the expected shape.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file was read but its content is not what was expected.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line where it helps.
        message: String,
    },
}

/// The Lake Como data folder: `$LARIO_DATA` if set, else `../shared/data/lake_como` beside the
/// project root.
pub fn data_dir() -> PathBuf {
    match std::env::var_os("LARIO_DATA") {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/lake_como"),
    }
}

/// Whether the data folder holds the record (the gym4real inflow file is the marker).
pub fn data_available(dir: &Path) -> bool {
    dir.join("gym4real/water_inflow_train.csv").is_file()
}

/// A daily series starting on `start`, one value per calendar day (leap days included).
#[derive(Debug, Clone, PartialEq)]
pub struct DailySeries {
    /// The date of `values[0]`.
    pub start: NaiveDate,
    /// One value per day; NaN where the record has a gap.
    pub values: Vec<f64>,
}

impl DailySeries {
    /// The date of the last value.
    pub fn end(&self) -> NaiveDate {
        self.start + Duration::days(self.values.len() as i64 - 1)
    }

    /// The value on `date`, if the series covers it.
    pub fn on(&self, date: NaiveDate) -> Option<f64> {
        let offset = (date - self.start).num_days();
        usize::try_from(offset)
            .ok()
            .and_then(|i| self.values.get(i).copied())
    }

    /// The sub-series from `from` to `to`, both included.
    pub fn between(&self, from: NaiveDate, to: NaiveDate) -> Option<DailySeries> {
        let first = usize::try_from((from - self.start).num_days()).ok()?;
        let last = usize::try_from((to - self.start).num_days()).ok()?;
        (first <= last && last < self.values.len()).then(|| DailySeries {
            start: from,
            values: self.values[first..=last].to_vec(),
        })
    }
}

/// The observed daily Lake Como record, 1946–2010 (gym4real files, SOURCE.md §A).
#[derive(Debug, Clone)]
pub struct LakeRecord {
    /// Daily mean lake inflow [m³/s].
    pub inflow_m3s: DailySeries,
    /// Daily level at the Malgrate gauge \[m\].
    pub level_m: DailySeries,
    /// Daily release (outflow) [m³/s]; the files call it "demand" (SOURCE.md §A, check 1).
    pub release_m3s: DailySeries,
}

impl LakeRecord {
    /// Reads the six year-by-day files of `dir/gym4real/` and merges train and test years.
    pub fn load(dir: &Path) -> Result<LakeRecord, DataError> {
        let quantity = |stem: &str| -> Result<DailySeries, DataError> {
            let mut years =
                read_year_by_day(&dir.join(format!("gym4real/water_{stem}_train.csv")))?;
            years.extend(read_year_by_day(
                &dir.join(format!("gym4real/water_{stem}_test.csv")),
            )?);
            merge_years(years, &dir.join(format!("gym4real/water_{stem}_*.csv")))
        };
        Ok(LakeRecord {
            inflow_m3s: quantity("inflow")?,
            level_m: quantity("level")?,
            release_m3s: quantity("demand")?,
        })
    }
}

/// One row of a year-by-day file: the year and its 365 or 366 daily values.
type YearRow = (i32, Vec<f64>);

/// Reads a gym4real year-by-day CSV: header `year,0,1,...,365`, one row per year, leap years
/// with 366 values, other years with 365 plus a trailing `nan`. Rows are in no order.
pub fn read_year_by_day(path: &Path) -> Result<Vec<YearRow>, DataError> {
    let text = read_text(path)?;
    let format = |line: usize, message: String| DataError::Format {
        path: path.to_path_buf(),
        message: format!("line {line}: {message}"),
    };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, header)) if header.starts_with("year,") => {}
        _ => return Err(format(1, "expected a header starting with `year,`".into())),
    }
    let mut rows = Vec::new();
    for (index, line) in lines {
        let line_no = index + 1;
        if line.trim().is_empty() {
            continue;
        }
        let mut cells = line.split(',');
        let year_cell = cells.next().unwrap_or("");
        let year = year_cell
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|y| y.fract() == 0.0)
            .ok_or_else(|| format(line_no, format!("year {year_cell:?} is not a whole number")))?
            as i32;
        let days_in_year = if NaiveDate::from_ymd_opt(year, 2, 29).is_some() {
            366
        } else {
            365
        };
        let mut values = Vec::with_capacity(days_in_year);
        for (day, cell) in cells.enumerate() {
            let value: f64 = cell.trim().parse().map_err(|_| {
                format(
                    line_no,
                    format!("day {day} of {year}: {cell:?} is not a number"),
                )
            })?;
            if day < days_in_year {
                if value.is_infinite() {
                    return Err(format(line_no, format!("day {day} of {year} is infinite")));
                }
                values.push(value);
            }
        }
        if values.len() != days_in_year {
            return Err(format(
                line_no,
                format!(
                    "{year} has {} values, expected {days_in_year}",
                    values.len()
                ),
            ));
        }
        rows.push((year, values));
    }
    Ok(rows)
}

/// Sorts year rows into one chronological series; refuses duplicated or missing years.
fn merge_years(mut years: Vec<YearRow>, label: &Path) -> Result<DailySeries, DataError> {
    years.sort_by_key(|(year, _)| *year);
    let format = |message: String| DataError::Format {
        path: label.to_path_buf(),
        message,
    };
    let first_year = years.first().ok_or_else(|| format("no years".into()))?.0;
    for pair in years.windows(2) {
        if pair[1].0 != pair[0].0 + 1 {
            return Err(format(format!(
                "years jump from {} to {}",
                pair[0].0, pair[1].0
            )));
        }
    }
    Ok(DailySeries {
        start: NaiveDate::from_ymd_opt(first_year, 1, 1)
            .ok_or_else(|| format("bad year".into()))?,
        values: years.into_iter().flat_map(|(_, v)| v).collect(),
    })
}

/// Reads a 365-line day-of-year table of the Polimi simulator (comoDemand.txt, MEF_como.txt):
/// one value per line, day 1 to 365, no leap day.
pub fn read_day_of_year_table(path: &Path) -> Result<Vec<f64>, DataError> {
    let text = read_text(path)?;
    parse_day_of_year_table(&text, path)
}

/// Parses the text of [`read_day_of_year_table`]'s format; `path` only labels the errors,
/// which name the line and what was expected but never quote the file.
pub fn parse_day_of_year_table(text: &str, path: &Path) -> Result<Vec<f64>, DataError> {
    let mut values = Vec::with_capacity(365);
    for (index, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let value: f64 = line.trim().parse().map_err(|_| DataError::Format {
            path: path.to_path_buf(),
            message: format!("line {}: expected one number per line", index + 1),
        })?;
        if !value.is_finite() {
            return Err(DataError::Format {
                path: path.to_path_buf(),
                message: format!("line {}: {value} is not finite", index + 1),
            });
        }
        values.push(value);
    }
    if values.len() != 365 {
        return Err(DataError::Format {
            path: path.to_path_buf(),
            message: format!(
                "{} values, expected 365 (one per day of year)",
                values.len()
            ),
        });
    }
    Ok(values)
}

/// The downstream demand w, 365 daily values [m³/s] (MG `data/comoDemand.txt`).
pub fn load_demand(dir: &Path) -> Result<Vec<f64>, DataError> {
    read_day_of_year_table(&dir.join("lakecomo_polimi/comoDemand.txt"))
}

fn read_text(path: &Path) -> Result<String, DataError> {
    std::fs::read_to_string(path).map_err(|source| DataError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Mean of the finite values, or NaN when there are none.
pub fn finite_mean(values: &[f64]) -> f64 {
    let (sum, count) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if count == 0 {
        f64::NAN
    } else {
        sum / count as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record() -> Option<LakeRecord> {
        let dir = data_dir();
        if !data_available(&dir) {
            eprintln!(
                "skipped: no Lake Como data at {} (set LARIO_DATA)",
                dir.display()
            );
            return None;
        }
        Some(LakeRecord::load(&dir).expect("the record loads"))
    }

    #[test]
    fn record_matches_source_md_reference_values() {
        let Some(record) = record() else { return };
        let d = |y, m, day| NaiveDate::from_ymd_opt(y, m, day).unwrap();
        assert_eq!(record.inflow_m3s.start, d(1946, 1, 1));
        assert_eq!(record.inflow_m3s.end(), d(2010, 12, 31));
        // SOURCE.md §A.4: 2000-01-01 level 0.025 m, inflow 40.8 m³/s; 1999-01-01 inflow 52.6.
        assert_eq!(record.level_m.on(d(2000, 1, 1)), Some(0.025));
        assert_eq!(record.inflow_m3s.on(d(2000, 1, 1)), Some(40.8));
        assert_eq!(record.inflow_m3s.on(d(1999, 1, 1)), Some(52.6));
        // SOURCE.md §A.4: the first 90 days of 2000 have mean inflow 68.256 m³/s.
        let jan_mar = record
            .inflow_m3s
            .between(d(2000, 1, 1), d(2000, 3, 30))
            .unwrap();
        assert!((finite_mean(&jan_mar.values) - 68.256).abs() < 1e-3);
        // SOURCE.md §A.4: 1946-1999 inflow mean 157.610 m³/s.
        let old = record
            .inflow_m3s
            .between(d(1946, 1, 1), d(1999, 12, 31))
            .unwrap();
        assert!((finite_mean(&old.values) - 157.610).abs() < 1e-3);
        // Largest daily inflow 1849.7 on 2002-11-26 (SOURCE.md §A.2).
        assert_eq!(record.inflow_m3s.on(d(2002, 11, 26)), Some(1849.7));
    }

    #[test]
    fn demand_table_matches_source_md() {
        let dir = data_dir();
        if !data_available(&dir) {
            return;
        }
        let demand = load_demand(&dir).unwrap();
        // SOURCE.md §B: sum 51138.011, min 66.824 on day 81, max 226.158 on day 164.
        assert!((demand.iter().sum::<f64>() - 51138.011).abs() < 1e-6);
        assert_eq!(demand[80], 66.824);
        assert_eq!(demand[163], 226.158);
    }

    #[test]
    fn bad_files_give_errors_naming_the_path() {
        let dir = std::env::temp_dir().join(format!("lario-data-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("bad.txt");
        std::fs::write(&bad, "1\n2\nx\n").unwrap();
        let message = read_day_of_year_table(&bad).unwrap_err().to_string();
        assert!(
            message.contains("bad.txt") && message.contains("line 3"),
            "{message}"
        );
        std::fs::write(&bad, "1\n2\n").unwrap();
        assert!(read_day_of_year_table(&bad)
            .unwrap_err()
            .to_string()
            .contains("expected 365"));
        let missing = read_day_of_year_table(&dir.join("missing.txt"))
            .unwrap_err()
            .to_string();
        assert!(missing.contains("missing.txt"), "{missing}");
        let csv = dir.join("years.csv");
        std::fs::write(&csv, "year,0,1\n1999,1,2\n").unwrap();
        assert!(read_year_by_day(&csv)
            .unwrap_err()
            .to_string()
            .contains("expected 365"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
