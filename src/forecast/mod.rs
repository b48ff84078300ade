//! The Prophet-equivalent inflow forecaster and scenario generator.

pub mod cli;
