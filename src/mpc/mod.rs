//! The paper's scenario SOCP (Section 3.2), its solvers and strategies. Independent of FMI.

pub mod cli;
pub mod structured;
