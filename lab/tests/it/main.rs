//! The integration tests of the experiment layer (sweeps, statistics, plots), one binary.

#[path = "../../../tests/it/common/mod.rs"]
mod common;

mod plot;
mod sweep;
