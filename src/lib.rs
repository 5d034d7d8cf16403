#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod batch;
pub mod closure;
pub mod components;
pub mod engine;
pub mod eval;
pub mod hold;
pub mod learner;
pub mod noise;
pub mod probe;
pub mod quality;
pub mod replay;
pub mod scenario;
pub mod scene;
pub mod serve;
pub mod shard;
pub mod step;
#[path = "../systems/mod.rs"]
pub mod systems;
pub mod train;
pub mod trials;
