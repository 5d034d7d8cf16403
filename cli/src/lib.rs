//! The wholearm application: the thesis experiment and the throughput benchmark built on
//! the [`wholearm`] core, and the `wholearm` command (`src/main.rs`) that runs them. The
//! reports, statistics, sweeps and plots are [`wholearm_lab`]'s, re-exported here.
#![warn(missing_docs)]

pub mod bench;
pub mod experiment;
pub use wholearm_lab::{plot, report, stats, sweep};
