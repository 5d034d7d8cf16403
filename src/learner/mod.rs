//! Linear gradient-descent SARSA(λ) over tile-coded or RBF features.
//!
//! This module knows nothing of grasping: a learner is a feature map, an action count
//! and an update rule, usable on any MDP.

use serde::{Deserialize, Serialize};

/// Which features the learner uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FeatureKind {
    /// Uniform-grid tile coding (one or several offset tilings).
    Tiles,
    /// Gaussian RBFs on the same grid, σ = grid spacing.
    Rbf,
}

/// Eligibility trace kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TraceKind {
    /// e ← γλe + φ.
    Accumulating,
    /// e ← max(γλe, φ) (binary features).
    Replacing,
    /// True online SARSA(λ) with dutch traces (van Seijen et al., 2016).
    Dutch,
}

/// Exploration schedule for ε-greedy action selection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Epsilon {
    /// ε = 1/t, t the learner's 1-based decision count (the thesis).
    InverseT,
    /// A constant ε.
    Constant(f32),
    /// ε falls linearly from `start` to `end` over `decisions` decisions, then stays.
    Linear {
        /// ε at the first decision.
        start: f32,
        /// ε from decision `decisions` on.
        end: f32,
        /// Length of the ramp, decisions.
        decisions: u64,
    },
}
