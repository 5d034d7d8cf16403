//! The experiment layer of wholearm, between the [`wholearm`] core and its front ends:
//! result files of evaluations and training runs ([`report`]), statistics over seeds
//! ([`stats`]), sweeps of one training over many seeds beside the base policy
//! ([`sweep`]) and SVG figures ([`plot`]).
//!
//! The `wholearm` command (`wholearm-cli`, which re-exports these modules) and the
//! Python extension (`wholearm-py`) write their folders with this code, so a sweep
//! folder is the same file for file whichever wrote it. No command-line or
//! progress-bar crates are among its dependencies.
#![warn(missing_docs)]

pub mod plot;
pub mod report;
pub mod stats;
pub mod sweep;
