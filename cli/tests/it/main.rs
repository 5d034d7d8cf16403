//! The application's integration tests (the `wholearm` command, reports, the
//! experiment), one binary.

#[path = "../../../tests/it/common/mod.rs"]
mod common;

mod cli;
mod determinism;
mod experiment;
mod replay;
mod serve;
mod trials;
