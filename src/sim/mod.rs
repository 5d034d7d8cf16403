//! The simulation: what an env is made of ([`components`], [`episode`]), how it steps
//! ([`step`], [`shard`]), its uncertainty ([`noise`]), the hold test of its grasps
//! ([`hold`]), what the engine gives the tick's systems ([`plan`], [`resources`]), the
//! tick itself ([`systems`], the repository's top-level `systems/`) and the
//! [`engine`] that runs many envs with it. Each file imports only the files before it in
//! this list.

pub mod components;
pub mod engine;
pub mod episode;
pub mod hold;
pub mod noise;
pub mod plan;
pub mod resources;
pub mod shard;
pub mod step;
#[path = "../../systems/mod.rs"]
pub mod systems;
