//! The FMUs built on [`crate::fmi2`], one file per model. One library serves them all: the GUID
//! passed to fmi2Instantiate picks the model, and fmu-build packages the same `.so` under each
//! model's identifier.

pub mod reservoir;
pub mod resource_files;
pub mod scenario_mpc;

use crate::fmi2::ModelEntry;

pub use reservoir::Reservoir;
pub use scenario_mpc::ScenarioMpc;

static REGISTRY: [ModelEntry; 2] = [
    ModelEntry::of::<Reservoir>(),
    ModelEntry::of::<ScenarioMpc>(),
];

/// Every model this library exports.
pub fn registry() -> &'static [ModelEntry] {
    &REGISTRY
}

/// The model with this identifier.
pub fn by_identifier(model_identifier: &str) -> Option<&'static ModelEntry> {
    registry()
        .iter()
        .find(|e| e.info.model_identifier == model_identifier)
}
