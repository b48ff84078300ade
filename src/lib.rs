//! lario: scenario-based model predictive control of water reservoirs, shipped as FMI 2.0
//! co-simulation FMUs.
//!
//! - [`fmi`]: the FMI core both standards share: the model trait and its variable table, the
//!   instance and its call-sequence states, the co-simulation lifecycle (instantiate, doStep,
//!   reset, the FMU state), the guard that keeps panics from the C boundary, logging, bounds,
//!   resources. It names no model and no standard's C API.
//! - [`fmi2`]: the FMI 2.0 ABI layer over the core: its C types, the 34 functions and the
//!   macro that exports them for a list of models, its modelDescription.xml.
//! - [`fmi3`]: the FMI 3.0 ABI layer over the same core and models: arrays, structural
//!   parameters and Configuration Mode, its modelDescription.xml.
//! - [`controller`]: the paper's Algorithm 1 as a plain Rust type, independent of FMI.
//! - [`models`]: the FMUs on top of it, one file per model (Reservoir, ScenarioMPC), and the
//!   one list of models, which exports the C API ([`models::c_api`]).
//! - [`mpc`]: the paper's scenario SOCP and its solvers, independent of FMI.
//! - [`forecast`]: the Prophet-equivalent inflow forecaster and scenario generator.
//! - [`verify`]: forecast verification of the scenario models on the record (`lario verify`).
//! - [`data`]: readers of the Lake Como record and the synthetic default.
//! - [`objectives`]: the lake's objectives (flood days, squared deficit, ...), one definition.
//! - [`bound`]: the perfect-foresight bound (`lario bound`).
//! - [`cli_io`]: the file input and output, the signal handling and the count caps of the
//!   `lario` command line.
//! - [`constants`]: every number taken from the paper or the lake model, with its source.
//! - [`text`]: values as messages echo them, capped.

pub mod bound;
pub mod cli_io;
pub mod constants;
pub mod controller;
pub mod data;
pub mod fmi;
pub mod fmi2;
pub mod fmi3;
pub mod forecast;
pub mod models;
pub mod mpc;
pub mod objectives;
pub mod text;
pub mod time;
pub mod verify;
