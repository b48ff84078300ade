//! Timestamped tables (`timestamp,value` CSV with a header), held constant within their step.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::DataError;
use crate::time::{epoch_seconds, parse_timestamp};

/// A step-wise constant series: `values[i]` holds from `times_s[i]` until `times_s[i + 1]`;
/// the last value holds for one more step of the same length as the one before it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepTable {
    /// Epoch seconds of each row, strictly increasing.
    pub times_s: Vec<f64>,
    /// The values, finite.
    pub values: Vec<f64>,
}

impl StepTable {
    /// Reads a CSV with a header row, an ISO-8601 timestamp in the first column and the value
    /// in the second. Rows must be sorted and unique; a value that is empty, NaN or infinite is
    /// an error here (a table that drives a plant must be complete).
    pub fn read_csv(path: &Path) -> Result<StepTable, DataError> {
        let text = std::fs::read_to_string(path).map_err(|source| DataError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse_csv(&text, path)
    }

    /// Parses the text of [`StepTable::read_csv`]'s format; `path` only labels the errors,
    /// which name the line and what was expected but never quote the file (it may be any
    /// file a careless parameter named).
    pub fn parse_csv(text: &str, path: &Path) -> Result<StepTable, DataError> {
        let format = |line: usize, message: String| DataError::Format {
            path: path.to_path_buf(),
            message: format!("line {line}: {message}"),
        };
        let mut times_s = Vec::new();
        let mut values = Vec::new();
        for (index, line) in text.lines().enumerate().skip(1) {
            let line_no = index + 1;
            if line.trim().is_empty() {
                continue;
            }
            let mut cells = line.split(',');
            let stamp = cells.next().unwrap_or("");
            let value_cell = cells
                .next()
                .ok_or_else(|| format(line_no, "expected `timestamp,value`".into()))?;
            let time = parse_timestamp(stamp).map_err(|_| {
                format(
                    line_no,
                    "the first column is not an ISO-8601 timestamp".into(),
                )
            })?;
            let value: f64 = value_cell
                .trim()
                .parse()
                .map_err(|_| format(line_no, "the second column is not a number".into()))?;
            if !value.is_finite() {
                return Err(format(line_no, format!("the value {value} is not finite")));
            }
            let t = epoch_seconds(time);
            if let Some(&last) = times_s.last() {
                if t <= last {
                    return Err(format(
                        line_no,
                        "the timestamp is not after the previous row's".into(),
                    ));
                }
            }
            times_s.push(t);
            values.push(value);
        }
        if values.len() < 2 {
            return Err(DataError::Format {
                path: path.to_path_buf(),
                message: format!(
                    "{} data rows; a table needs at least 2 to know its step",
                    values.len()
                ),
            });
        }
        Ok(StepTable { times_s, values })
    }

    /// Checks what [`StepTable::parse_csv`] guarantees, for a table that did not come from it
    /// (one read back from an FMU state): at least two rows, as many times as values, finite
    /// values, finite and strictly increasing times.
    pub fn check(&self) -> Result<(), String> {
        if self.times_s.len() != self.values.len() || self.values.len() < 2 {
            return Err(format!(
                "{} times and {} values; a table needs as many of each, at least 2",
                self.times_s.len(),
                self.values.len()
            ));
        }
        if let Some(i) = self.values.iter().position(|v| !v.is_finite()) {
            return Err(format!("value {i} is not finite"));
        }
        if self.times_s.iter().any(|t| !t.is_finite())
            || self.times_s.windows(2).any(|w| !(w[1] > w[0]))
        {
            return Err("its times are not finite and strictly increasing".into());
        }
        Ok(())
    }

    /// The value that holds at epoch second `t`, or None outside the table.
    pub fn value_at(&self, t: f64) -> Option<f64> {
        let n = self.times_s.len();
        let last_step = self.times_s[n - 1] - self.times_s[n - 2];
        if t < self.times_s[0] || t >= self.times_s[n - 1] + last_step {
            return None;
        }
        let index = self.times_s.partition_point(|&row| row <= t) - 1;
        Some(self.values[index])
    }

    /// The covered span, as epoch seconds [first row, end of last step).
    pub fn span_s(&self) -> (f64, f64) {
        let n = self.times_s.len();
        (
            self.times_s[0],
            2.0 * self.times_s[n - 1] - self.times_s[n - 2],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("lario-steptable-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn holds_values_within_their_step() {
        let table = StepTable::read_csv(&write(
            "ok.csv",
            "ds,y\n2000-01-01,1\n2000-01-02,2\n2000-01-03,3\n",
        ))
        .unwrap();
        let day = crate::time::SECONDS_PER_DAY;
        let t0 = table.times_s[0];
        assert_eq!(table.value_at(t0), Some(1.0));
        assert_eq!(table.value_at(t0 + 0.5 * day), Some(1.0));
        assert_eq!(table.value_at(t0 + day), Some(2.0));
        assert_eq!(table.value_at(t0 + 2.99 * day), Some(3.0));
        assert_eq!(table.value_at(t0 + 3.0 * day), None);
        assert_eq!(table.value_at(t0 - 1.0), None);
    }

    #[test]
    fn refuses_bad_tables_naming_file_and_line() {
        for (name, text, needle) in [
            (
                "unsorted.csv",
                "ds,y\n2000-01-02,1\n2000-01-01,2\n",
                "line 3",
            ),
            ("dup.csv", "ds,y\n2000-01-01,1\n2000-01-01,2\n", "not after"),
            (
                "inf.csv",
                "ds,y\n2000-01-01,inf\n2000-01-02,2\n",
                "not finite",
            ),
            ("short.csv", "ds,y\n2000-01-01,1\n", "at least 2"),
            (
                "text.csv",
                "ds,y\n2000-01-01,abc\n2000-01-02,2\n",
                "not a number",
            ),
            ("date.csv", "ds,y\nyesterday,1\n2000-01-02,2\n", "ISO-8601"),
        ] {
            let message = StepTable::read_csv(&write(name, text))
                .unwrap_err()
                .to_string();
            assert!(
                message.contains(name) && message.contains(needle),
                "{message}"
            );
        }
    }
}
