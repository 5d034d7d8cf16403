//! wholearm: learn whole-arm grasping strategies by SARSA(λ) in a batched planar simulator.

pub mod closure;
pub mod learner;
pub mod scenario;
