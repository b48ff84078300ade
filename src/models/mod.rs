//! The FMUs built on [`crate::fmi2`], one file per model.
