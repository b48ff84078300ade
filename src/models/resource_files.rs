//! The names of the files fmu-build puts in each FMU's `resources/`, used as the start values
//! of the file parameters and by the build, so the two cannot disagree.

/// ScenarioMPC: the training inflow history (daily 1999, `timestamp,inflow_m3s`).
pub const HISTORY: &str = "history.csv";
/// ScenarioMPC: the daily climatology, 365 values (day 1 to 365).
pub const CLIMATOLOGY: &str = "climatology.txt";
/// ScenarioMPC: the daily downstream demand, 365 values (day 1 to 365).
pub const DEMAND: &str = "demand.txt";
/// Reservoir: the plant's daily inflow table (1999–2010).
pub const INFLOW_TABLE: &str = "inflow.csv";
/// Both: which data the build used (observed record or synthetic default).
pub const DATA_SOURCE: &str = "DATA_SOURCE.txt";
