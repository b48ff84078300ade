//! The FMI 2.0 ABI layer over the FMI core ([`crate::fmi`]), in the role of the Reference FMUs'
//! `fmi2Functions.c`: the standard's C types, the 34 common and co-simulation functions (each
//! turns its C arguments into Rust values, checks what only FMI 2.0 has and calls the core),
//! `export_fmi2!`, which exports them for a list of models, and the FMI 2.0
//! modelDescription.xml. It names no model and shares nothing with [`crate::fmi3`].
//!
//! - [`types`]: the standard's C types, declared once.
//! - [`export`]: the 34 functions, generic over the models; `export_fmi2!` exports them.
//! - [`xml`]: modelDescription.xml from the variable table.

#![warn(clippy::undocumented_unsafe_blocks)]

pub mod export;
pub mod types;
pub mod xml;

pub(crate) use export::export_fmi2;
