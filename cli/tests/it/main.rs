//! The application's integration tests (the `wholearm` command, reports, plots,
//! sweeps, the experiment), one binary.

#[path = "../../../tests/it/common/mod.rs"]
mod common;

mod cli;
mod determinism;
mod experiment;
mod plot;
mod replay;
mod serve;
mod sweep;
mod trials;
