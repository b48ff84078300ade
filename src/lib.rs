//! lario: scenario-based model predictive control of water reservoirs, shipped as FMI 2.0
//! co-simulation FMUs.
//!
//! - [`fmi2`]: the generic FMI 2.0 co-simulation export layer (the 34 C functions, the
//!   call-sequence state machine, logging, FMU state, modelDescription.xml generation).
//! - [`controller`]: the paper's Algorithm 1 as a plain Rust type, independent of FMI.
//! - [`models`]: the FMUs on top of it, one file per model (Reservoir, ScenarioMPC).
//! - [`mpc`]: the paper's scenario SOCP, its solvers and strategies, independent of FMI.
//! - [`forecast`]: the Prophet-equivalent inflow forecaster and scenario generator.
//! - [`data`]: readers of the Lake Como record and the synthetic default.
//! - [`constants`]: every number taken from the paper or the lake model, with its source.

pub mod constants;
pub mod controller;
pub mod data;
pub mod fmi2;
pub mod forecast;
pub mod models;
pub mod mpc;
pub mod time;
