#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod batch;
pub mod closure;
pub mod components;
pub mod engine;
pub mod eval;
pub mod hold;
pub mod learner;
pub mod quality;
pub mod replay;
pub mod scenario;
pub mod scene;
pub mod shard;
pub mod step;
pub mod systems;
pub mod train;
