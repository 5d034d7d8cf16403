#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod batch;
pub mod bench;
pub mod closure;
pub mod components;
pub mod engine;
pub mod eval;
pub mod experiment;
pub mod learner;
pub mod plot;
pub mod scenario;
pub mod shard;
pub mod stats;
pub mod step;
pub mod sweep;
#[path = "../systems/mod.rs"]
pub mod systems;
pub mod train;
