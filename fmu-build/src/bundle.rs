//! The files fmu-build puts in each FMU's `resources/`, made at build time from the data folder
//! (the repository holds no copy of the data), or from the synthetic default without it. The
//! data are read with lario's own readers, and the file names are the ones the models take as
//! the start values of their file parameters ([`lario::models::resource_files`]).

use lario::constants::TRAINING_WINDOW_YEAR;
use std::fmt::Write;
use std::path::Path;

use chrono::NaiveDate;

use lario::data::{self, synthetic, DailySeries, LakeRecord};
use lario::models::resource_files;

/// One file for `resources/`.
#[derive(Debug, Clone)]
pub struct ResourceFile {
    /// File name inside `resources/`.
    pub name: String,
    /// Content.
    pub bytes: Vec<u8>,
}

/// Which data a build used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataOrigin {
    /// The observed Lake Como record from the data folder.
    Observed,
    /// lario's synthetic default ([`lario::data::synthetic`]).
    Synthetic,
}

/// Seed of the synthetic default inflow from the paper's training year on (1999–2010, the
/// series of the builds that bundled only those years).
pub const SYNTHETIC_SEED: u64 = 2000;

/// Seed of the synthetic default inflow before the paper's training year (1946–1998), drawn
/// as a separate series so that 1999–2010 stay what they were.
pub const SYNTHETIC_EARLY_SEED: u64 = 1946;

/// First and last day of the bundled inflow record: the whole record, 1946–2010 (SOURCE.md
/// §A), so both FMUs start on any of its days.
pub fn record_span() -> (NaiveDate, NaiveDate) {
    (
        NaiveDate::from_ymd_opt(1946, 1, 1).unwrap_or_default(),
        NaiveDate::from_ymd_opt(2010, 12, 31).unwrap_or_default(),
    )
}

/// The daily inflow record both FMUs bundle: observed where the data folder is, else the
/// synthetic default (1946–1998 from [`SYNTHETIC_EARLY_SEED`], 1999–2010 from
/// [`SYNTHETIC_SEED`]).
pub fn plant_inflow(data_dir: &Path) -> Result<(DailySeries, DataOrigin), String> {
    let (from, to) = record_span();
    if data::data_available(data_dir) {
        let record = LakeRecord::load(data_dir).map_err(|e| e.to_string())?;
        let series = record.inflow_m3s.between(from, to).ok_or_else(|| {
            format!(
                "the record in {} does not cover {from} to {to}",
                data_dir.display()
            )
        })?;
        Ok((series, DataOrigin::Observed))
    } else {
        let split = NaiveDate::from_ymd_opt(TRAINING_WINDOW_YEAR, 1, 1).unwrap_or_default();
        let days = |a: NaiveDate, b: NaiveDate| (b - a).num_days() as usize;
        let mut series =
            synthetic::synthetic_daily_inflow(from, days(from, split), SYNTHETIC_EARLY_SEED);
        let late = synthetic::synthetic_daily_inflow(split, days(split, to) + 1, SYNTHETIC_SEED);
        series.values.extend(late.values);
        Ok((series, DataOrigin::Synthetic))
    }
}

/// A daily series as a `date,value` CSV (the date alone: a row stands for its day from
/// 00:00); NaN days are left out (the previous day's value then holds, as a step table
/// does).
pub fn daily_csv(series: &DailySeries, column: &str) -> String {
    let mut out = format!("timestamp,{column}\n");
    for (i, value) in series.values.iter().enumerate() {
        if value.is_finite() {
            let date = series.start + chrono::Duration::days(i as i64);
            let _ = writeln!(out, "{},{value}", date.format("%Y-%m-%d"));
        }
    }
    out
}

/// A 365-value day-of-year table, one value per line (the Polimi simulator's format).
fn day_table(values: &[f64]) -> String {
    values.iter().map(|v| format!("{v}\n")).collect()
}

/// What `resources/DATA_SOURCE.txt` says: the data set by name, never the build machine's
/// path (an FMU is shipped; where it was built is nobody's business and means nothing on the
/// machine that runs it).
fn origin_note(origin: DataOrigin, data_dir: &Path) -> String {
    match origin {
        DataOrigin::Observed => {
            let name = data_dir
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "lake_como".into());
            format!(
                "origin: observed\ndata set: {name}, the Lake Como record 1946-2010 (gym4real dam data, Daveonwave/gym4ReaL, CC BY 4.0)\n"
            )
        }
        DataOrigin::Synthetic => format!(
            "origin: synthetic\ndata set: lario's synthetic Lake-Como-like default (src/data/synthetic.rs, seed {SYNTHETIC_SEED}); no data folder was found at build time\n"
        ),
    }
}

/// The resources of the model `model_identifier`.
pub fn resources_for(model_identifier: &str, data_dir: &Path) -> Result<Vec<ResourceFile>, String> {
    match model_identifier {
        "Reservoir" => {
            let (inflow, origin) = plant_inflow(data_dir)?;
            Ok(vec![
                ResourceFile {
                    name: resource_files::INFLOW_TABLE.into(),
                    bytes: daily_csv(&inflow, "inflow_m3s").into_bytes(),
                },
                ResourceFile {
                    name: resource_files::DATA_SOURCE.into(),
                    bytes: origin_note(origin, data_dir).into_bytes(),
                },
            ])
        }
        // The controller takes its history and its climatology from the record at
        // initialization (lario::controller::record): the window before the start, the years
        // it does not simulate.
        "ScenarioMPC" => {
            let (inflow, origin) = plant_inflow(data_dir)?;
            let demand = match origin {
                DataOrigin::Observed => data::load_demand(data_dir).map_err(|e| e.to_string())?,
                DataOrigin::Synthetic => synthetic::synthetic_demand(),
            };
            Ok(vec![
                ResourceFile {
                    name: resource_files::HISTORY.into(),
                    bytes: daily_csv(&inflow, "inflow_m3s").into_bytes(),
                },
                ResourceFile {
                    name: resource_files::DEMAND.into(),
                    bytes: day_table(&demand).into_bytes(),
                },
                ResourceFile {
                    name: resource_files::DATA_SOURCE.into(),
                    bytes: origin_note(origin, data_dir).into_bytes(),
                },
            ])
        }
        other => Err(format!("no resources are defined for model {other:?}")),
    }
}
