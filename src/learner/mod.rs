//! Linear gradient-descent SARSA(λ) over tile-coded or RBF features.
//!
//! This module knows nothing of grasping: a learner is a feature map, an action count
//! and an update rule, usable on any MDP whose state is a point of a box in R^d.
//!
//! # Model
//!
//! Q(s, a) = θ_a·φ(s), one weight vector θ_a per action, all weights 0 at the start.
//! Write x = φ(s, a) for the feature vector of the pair (s, a) in the full weight space
//! (φ(s) in action a's block, 0 elsewhere), and x′ = φ(s′, a′) (x′ = 0 when s′ is
//! terminal). Weights are one flat `Vec<f32>`, feature-major: `w[f * n_actions + a]`.
//!
//! # One update ([`Sarsa::update`])
//!
//! ```text
//! δ  = r + γ θ·x′ − θ·x                           (θ before the update)
//! accumulating:  e ← γλ e + x
//! replacing:     e ← max(γλ e, x)                  (element-wise; binary tiles: e_i = 1)
//! dutch:         e ← γλ e + (1 − α γλ e·x) x       (e·x with the previous e)
//! adaptive α:    α ← min(α, 1 / |e·(γ x′ − x)|)    (Dabney & Barto 2012; skipped if 0)
//! acc./repl.:    θ ← θ + α δ e
//! dutch:         θ ← θ + α (δ + Q − Q_old) e − α (Q − Q_old) x ;  Q_old ← θ_old·x′
//! ```
//!
//! where Q = θ·x and Q_old starts each episode at 0 (true online SARSA(λ), van Seijen,
//! Mahmood, Pilarski, Machado & Sutton 2016, "True online temporal-difference learning",
//! JMLR 17). The adaptive rule is applied with the trace e after this step's increment,
//! so α never increases and |α e·(γx′ − x)| ≤ 1 ([`UpdateReport::step_bound`]). For dutch
//! traces the increment uses α from before this step's bound. `next = None` (terminal)
//! makes the target r and clears the traces; a time-limit truncation passes `Some` and
//! the caller then calls [`Sarsa::start_episode`].
//!
//! # Exploration ([`Sarsa::choose`])
//!
//! ε-greedy with ε = [`Epsilon::at`]`(t)`, t the learner's 1-based decision count, which
//! `choose` increments; the random action is uniform over all actions, the greedy one
//! breaks ties by the lowest index.
//!
//! # Sharing
//!
//! One [`Sarsa`] (the weights, α and t) is shared by many environments, each with its
//! own [`Traces`]. Nothing inside depends on threads: applying updates in a fixed order
//! is the caller's job.

mod features;
mod sarsa;

use serde::{Deserialize, Serialize};

pub use features::{hash_tile, splitmix64, FeatureLayout, FeatureMap, Phi, Rbf, TileCoding};
pub use sarsa::{
    Sarsa, SarsaConfig, SarsaMeta, Traces, UpdateReport, DEFAULT_TRACE_CAPACITY, TRACE_PRUNE,
};

/// Errors building a feature map or a learner.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LearnerError {
    /// The bounds list is empty.
    #[error("a feature map needs at least one state dimension")]
    NoDimensions,
    /// A dimension's bounds are not finite with lo < hi.
    #[error("bounds of dimension {dim} are [{lo}, {hi}]; need finite lo < hi")]
    BadBounds {
        /// Dimension index.
        dim: usize,
        /// Lower bound.
        lo: f32,
        /// Upper bound.
        hi: f32,
    },
    /// n = 0.
    #[error("grid divisions n must be at least 1")]
    ZeroDivisions,
    /// tilings = 0.
    #[error("tilings must be at least 1")]
    ZeroTilings,
    /// hash_size = Some(0).
    #[error("hash size must be at least 1")]
    ZeroHashSize,
    /// An RBF layout with tilings ≠ 1 or a hash size.
    #[error("RBF features take neither tilings nor hashing")]
    RbfOptions,
    /// Feature or weight count overflows.
    #[error("feature grid too large: {0}")]
    TooLarge(String),
    /// n_actions = 0.
    #[error("a learner needs at least one action")]
    NoActions,
    /// Hyper-parameter out of range.
    #[error("invalid learner config: {0}")]
    BadConfig(String),
    /// Saved weights of the wrong length.
    #[error("expected {expected} weights, got {got}")]
    WeightLength {
        /// num_features × n_actions.
        expected: usize,
        /// Length given.
        got: usize,
    },
}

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

impl Epsilon {
    /// ε at decision t (1-based; t = 0 is treated as 1).
    ///
    /// `InverseT`: 1/t. `Constant(c)`: c. `Linear`: `start` at t = 1, `end` from
    /// t = `decisions` on, linear between (`end` throughout if `decisions` ≤ 1).
    pub fn at(&self, t: u64) -> f32 {
        let t = t.max(1);
        match *self {
            Epsilon::InverseT => (1.0 / t as f64) as f32,
            Epsilon::Constant(e) => e,
            Epsilon::Linear {
                start,
                end,
                decisions,
            } => {
                if decisions <= 1 || t >= decisions {
                    end
                } else {
                    let frac = (t - 1) as f64 / (decisions - 1) as f64;
                    (start as f64 + (end as f64 - start as f64) * frac) as f32
                }
            }
        }
    }
}
