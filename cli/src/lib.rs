//! The wholearm application: the reports, plots, sweeps, the thesis experiment and the
//! throughput benchmark built on the [`wholearm`] core, and the `wholearm` command
//! (`src/main.rs`) that runs them.
#![warn(missing_docs)]

pub mod bench;
pub mod experiment;
pub mod plot;
pub mod report;
pub mod stats;
pub mod sweep;
