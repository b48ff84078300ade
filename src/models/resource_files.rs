//! The names of the files fmu-build puts in each FMU's `resources/`, used as the start values
//! of the file parameters and by the build, so the two cannot disagree.

/// Both: the daily inflow record 1946–2010 (`timestamp,inflow_m3s`, one row a day): the
/// Reservoir's inflow table, the ScenarioMPC's history and climatology source.
pub const RECORD: &str = "inflow.csv";
/// ScenarioMPC: the inflow record the training history is taken from ([`RECORD`]).
pub const HISTORY: &str = RECORD;
/// ScenarioMPC: the daily downstream demand, 365 values (day 1 to 365).
pub const DEMAND: &str = "demand.txt";
/// Reservoir: the plant's daily inflow table ([`RECORD`]).
pub const INFLOW_TABLE: &str = RECORD;
/// Both: which data the build used (observed record or synthetic default).
pub const DATA_SOURCE: &str = "DATA_SOURCE.txt";
