//! The core's integration tests, one binary (one link instead of one per file).
//! The learner's tests (`tests/learner.rs`) and the allocation audit (`tests/no_alloc.rs`)
//! stay binaries of their own: each installs a counting global allocator.

mod common;

mod batch;
mod closure;
mod episodes;
mod hold;
mod noise;
mod packing;
mod physics;
mod quality;
mod replay;
mod scenario_validation;
mod scenarios_run;
mod serve;
mod shared;
mod training;
mod trials;
