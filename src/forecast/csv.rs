//! Reader of timestamped history CSV files (`ds,y` as Prophet's input).
//!
//! Format: a header row, then one row per observation; the first column is an ISO-8601
//! timestamp (`2000-01-01`, `2000-01-01 13:00`, `2000-01-01T13:00:00Z`, ...), the second the
//! value; further columns are ignored. Empty, `nan` or `NaN` values are missing and the row is
//! skipped, as Prophet drops NaN `y`. Errors name the file and the line.

use std::path::Path;

use super::error::ForecastError;
use super::history::History;
use crate::time::{epoch_seconds, parse_timestamp};

/// Reads a history CSV; see the module doc for the format and the rules.
pub fn read_history_csv(path: &Path) -> Result<History, ForecastError> {
    let bytes = std::fs::read(path).map_err(|source| ForecastError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let text = String::from_utf8(bytes).map_err(|e| ForecastError::CsvFile {
        path: path.to_path_buf(),
        message: format!("not UTF-8 text ({e})"),
    })?;
    parse_history_csv(&text, path)
}

/// Parses the text of a history CSV; `path` only labels the errors.
pub fn parse_history_csv(text: &str, path: &Path) -> Result<History, ForecastError> {
    let line_error = |line: usize, message: String| ForecastError::CsvLine {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((header_index, header)) = lines.next() else {
        return Err(ForecastError::CsvFile {
            path: path.to_path_buf(),
            message: "the file is empty".into(),
        });
    };
    let first_cell = header
        .split(',')
        .next()
        .unwrap_or("")
        .trim()
        .trim_matches('"');
    if parse_timestamp(first_cell).is_ok() {
        return Err(line_error(
            header_index + 1,
            "expected a header row (e.g. `ds,y`), found data".into(),
        ));
    }
    let mut times = Vec::new();
    let mut values = Vec::new();
    let mut previous: Option<(f64, usize)> = None;
    for (index, line) in lines {
        let line_no = index + 1;
        let mut cells = line.split(',').map(|c| c.trim().trim_matches('"'));
        let stamp_cell = cells.next().unwrap_or("");
        let value_cell = cells
            .next()
            .ok_or_else(|| line_error(line_no, "expected two columns: timestamp,value".into()))?;
        let stamp = parse_timestamp(stamp_cell).map_err(|e| line_error(line_no, e.to_string()))?;
        let t = epoch_seconds(stamp);
        let y = parse_value(value_cell).map_err(|m| line_error(line_no, m))?;
        if let Some((p, p_line)) = previous {
            if t == p {
                return Err(line_error(
                    line_no,
                    format!("duplicate timestamp {stamp_cell} (also on line {p_line})"),
                ));
            }
            if t < p {
                return Err(line_error(
                    line_no,
                    format!("timestamp {stamp_cell} is before line {p_line}'s (rows must be sorted by time)"),
                ));
            }
        }
        previous = Some((t, line_no));
        times.push(t);
        values.push(y);
    }
    let usable = values.iter().filter(|v| !v.is_nan()).count();
    if usable < 2 {
        return Err(ForecastError::CsvFile {
            path: path.to_path_buf(),
            message: format!("{usable} data rows with a value; at least 2 are needed"),
        });
    }
    History::new(times, values).map_err(|e| ForecastError::CsvFile {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// A value cell: a finite number, or empty/`nan` for a missing value. ±inf is refused.
fn parse_value(cell: &str) -> Result<f64, String> {
    if cell.is_empty() || cell.eq_ignore_ascii_case("nan") {
        return Ok(f64::NAN);
    }
    let value: f64 = cell
        .parse()
        .map_err(|_| format!("value {cell:?} is not a number"))?;
    if value.is_infinite() {
        return Err(format!("value {cell:?} is infinite"));
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<History, ForecastError> {
        parse_history_csv(text, Path::new("h.csv"))
    }

    #[test]
    fn reads_prophet_style_csv() {
        let h = parse("ds,y\n2000-01-01 00:00:00,1.5\n2000-01-01 01:00:00,nan\n2000-01-01 02:00:00,\n2000-01-01T03:00:00Z,2\n").unwrap();
        assert_eq!(h.values(), &[1.5, 2.0]);
        assert_eq!(h.times_s()[1] - h.times_s()[0], 3.0 * 3600.0);
    }

    #[test]
    fn bad_files_name_file_and_line() {
        let cases = [
            ("", "empty"),
            ("ds,y\n", "0 data rows"),
            ("ds,y\n2000-01-01,1\n", "1 data rows"),
            ("ds,y\n2000-01-01,1\n2000-01-02,nan\n", "1 data rows"),
            ("2000-01-01,1\n2000-01-02,2\n", "line 1: expected a header"),
            (
                "ds,y\n2000-01-01,1\n2000-01-02,inf\n",
                "line 3: value \"inf\" is infinite",
            ),
            ("ds,y\n2000-01-01,1\n2000-01-02,-inf\n", "line 3"),
            (
                "ds,y\n2000-01-01,1\n2000-01-02,abc\n",
                "line 3: value \"abc\"",
            ),
            (
                "ds,y\n2000-01-01,1\n01/02/2000,2\n",
                "line 3: not an ISO-8601",
            ),
            (
                "ds,y\n2000-01-02,1\n2000-01-01,2\n",
                "line 3: timestamp 2000-01-01 is before line 2",
            ),
            (
                "ds,y\n2000-01-01,1\n2000-01-01,2\n",
                "line 3: duplicate timestamp",
            ),
            ("ds,y\n2000-01-01\n", "line 2: expected two columns"),
        ];
        for (text, want) in cases {
            let message = parse(text).unwrap_err().to_string();
            assert!(
                message.starts_with("h.csv") && message.contains(want),
                "{text:?}: {message}"
            );
        }
        let missing = read_history_csv(Path::new("/nonexistent/x.csv"))
            .unwrap_err()
            .to_string();
        assert!(missing.contains("/nonexistent/x.csv"), "{missing}");
    }
}
