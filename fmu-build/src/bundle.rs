//! The files fmu-build puts in each FMU's `resources/`, made at build time from the data folder
//! (the repository holds no copy of the data), or from the synthetic default without it. The
//! data are read with lario's own readers, and the file names are the ones the models take as
//! the start values of their file parameters ([`lario::models::resource_files`]).

use lario::constants::TRAINING_WINDOW_YEAR;
use std::fmt::Write;
use std::path::Path;

use chrono::NaiveDate;

use lario::data::{self, synthetic, DailySeries, LakeRecord};
use lario::forecast::Climatology;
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

/// Seed of the synthetic default inflow.
pub const SYNTHETIC_SEED: u64 = 2000;

/// First and last day of the bundled plant inflow table.
/// The table starts with the paper's training year, so the controller's history is its first
/// year.
fn inflow_table_span() -> (NaiveDate, NaiveDate) {
    (
        NaiveDate::from_ymd_opt(TRAINING_WINDOW_YEAR, 1, 1).unwrap_or_default(),
        NaiveDate::from_ymd_opt(2010, 12, 31).unwrap_or_default(),
    )
}

/// The daily inflow the plant table holds: observed where the data folder is, else synthetic.
pub fn plant_inflow(data_dir: &Path) -> Result<(DailySeries, DataOrigin), String> {
    let (from, to) = inflow_table_span();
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
        let days = (to - from).num_days() as usize + 1;
        Ok((
            synthetic::synthetic_daily_inflow(from, days, SYNTHETIC_SEED),
            DataOrigin::Synthetic,
        ))
    }
}

/// A daily series as a `timestamp,value` CSV; NaN days are left out (the previous day's value
/// then holds, as a step table does).
pub fn daily_csv(series: &DailySeries, column: &str) -> String {
    let mut out = format!("timestamp,{column}\n");
    for (i, value) in series.values.iter().enumerate() {
        if value.is_finite() {
            let date = series.start + chrono::Duration::days(i as i64);
            let _ = writeln!(out, "{}T00:00:00,{value}", date.format("%Y-%m-%d"));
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
        "ScenarioMPC" => {
            let (inflow, origin) = plant_inflow(data_dir)?;
            let (first, _) = inflow_table_span();
            let last_training_day =
                NaiveDate::from_ymd_opt(TRAINING_WINDOW_YEAR, 12, 31).unwrap_or_default();
            let history = inflow.between(first, last_training_day).ok_or(format!(
                "the inflow series does not cover {TRAINING_WINDOW_YEAR}, the paper's training window"
            ))?;
            let (climatology, demand) = match origin {
                DataOrigin::Observed => {
                    let record = LakeRecord::load(data_dir).map_err(|e| e.to_string())?;
                    let climatology =
                        Climatology::lake_como_inflow(&record).map_err(|e| e.to_string())?;
                    let demand = data::load_demand(data_dir).map_err(|e| e.to_string())?;
                    (climatology.day_means().to_vec(), demand)
                }
                // The synthetic generator's own mean cycle is its exact climatology.
                DataOrigin::Synthetic => {
                    let common_year = NaiveDate::from_ymd_opt(2001, 1, 1).unwrap_or_default();
                    let climatology = (0..365)
                        .map(|d| {
                            synthetic::seasonal_mean_inflow_m3s(
                                common_year + chrono::Duration::days(d),
                            )
                        })
                        .collect();
                    (climatology, synthetic::synthetic_demand())
                }
            };
            Ok(vec![
                ResourceFile {
                    name: resource_files::HISTORY.into(),
                    bytes: daily_csv(&history, "inflow_m3s").into_bytes(),
                },
                ResourceFile {
                    name: resource_files::CLIMATOLOGY.into(),
                    bytes: day_table(&climatology).into_bytes(),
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
