//! wholearm: learn whole-arm grasping strategies by SARSA(λ) in a batched planar simulator.

pub mod batch;
pub mod bench;
pub mod closure;
pub mod components;
pub mod engine;
pub mod eval;
pub mod learner;
pub mod scenario;
pub mod shard;
#[path = "../systems/mod.rs"]
pub mod systems;
