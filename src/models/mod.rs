//! The FMUs built on the FMI core [`crate::fmi`], one file per model. One library serves them all: the GUID
//! passed to fmi2Instantiate picks the model, and fmu-build packages the same `.so` under each
//! model's identifier. This is the one place that lists the models: [`MODELS`] and the exported
//! C API in [`c_api`] come from the one `export_fmi2!` (of [`crate::fmi2::export`]) below; the
//! FMI 3.0 instantiate functions over the same list come from `export_fmi3!` ([`c_api3`]).

pub mod reservoir;
pub mod resource_files;
pub mod scenario_mpc;
#[cfg(test)]
mod settings_checks;

use crate::fmi::ModelEntry;

pub use reservoir::Reservoir;
pub use scenario_mpc::ScenarioMpc;

crate::fmi2::export_fmi2! {
    /// Every model this library exports, in the order fmu-build packages them, then the FMI
    /// 2.0 variant of ScenarioMPC with the ensemble inputs (`ScenarioMPCEnsemble`, FMI 2.0 only:
    /// see [`crate::fmi::model::Fmi2Variant`]).
    pub static MODELS = [Reservoir, ScenarioMpc] and fmi2_variant_of [ScenarioMpc];
    /// The library's C API: the 34 FMI 2.0 common and co-simulation functions under the
    /// standard's unprefixed names, serving every model of [`MODELS`].
    pub mod c_api;
}

/// Checks that every value of a flow table is a possible flow, 0 to
/// [`crate::constants::FLOW_MAX_M3S`]; the error names the parameter, the file and the first bad row
/// (1-based, after the header).
pub(crate) fn check_flows(
    parameter: &str,
    path: &std::path::Path,
    values: &[f64],
) -> Result<(), String> {
    match values
        .iter()
        .position(|v| !(0.0..=crate::constants::FLOW_MAX_M3S).contains(v))
    {
        None => Ok(()),
        Some(i) => Err(format!(
            "parameter {parameter}: {}, value {} = {} m3/s is not a possible flow (0 to {} m3/s)",
            path.display(),
            i + 1,
            crate::text::short_number(values[i]),
            crate::text::short_number(crate::constants::FLOW_MAX_M3S)
        )),
    }
}

/// Every model this library exports, each interface one entry (the FMI 2.0 variants after the
/// models; [`ModelEntry::serves`] says which standard an entry is for).
pub fn registry() -> &'static [ModelEntry] {
    &MODELS
}

/// The model with this identifier.
pub fn by_identifier(model_identifier: &str) -> Option<&'static ModelEntry> {
    registry()
        .iter()
        .find(|e| e.info.model_identifier == model_identifier)
}

crate::fmi3::export_fmi3! {
    crate::models::MODELS;
    /// The FMI 3.0 instantiate functions over [`MODELS`] (the rest of the FMI 3.0 C API is in
    /// [`crate::fmi3::c_api`]).
    pub mod c_api3;
}
