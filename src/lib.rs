#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

// The core, as layers: each layer imports only the layers above it in this list
// (ARCHITECTURE.md, "The core's layers").
pub mod front;
pub mod grasp;
pub mod learner;
pub mod run;
pub mod scenario;
pub mod sim;

// Every module also under its name at the crate root, the paths of the API since 0.1.
pub use front::{batch, probe, replay, scene, serve};
pub use grasp::{closure, quality};
pub use run::{eval, train, trials};
pub use sim::{components, engine, hold, noise, shard, step, systems};
