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
//! true online:   e ← γλ e + (1 − α γλ e·x) x       (dutch traces; e·x with the previous e)
//! adaptive α:    α ← min(α, 1 / |e·(γ x′ − x)|)    (Dabney & Barto 2012; skipped if 0)
//! acc./repl.:    θ ← θ + α δ e
//! true online:   θ ← θ + α (δ + Q − Q_old) e − α (Q − Q_old) x ;  Q_old ← θ_old·x′
//! ```
//!
//! where Q = θ·x and Q_old starts each episode at 0 (true online SARSA(λ), van Seijen,
//! Mahmood, Pilarski, Machado & Sutton 2016, "True online temporal-difference learning",
//! JMLR 17). The adaptive rule is applied with the trace e after this step's increment,
//! so α never increases and |α e·(γx′ − x)| ≤ 1 ([`UpdateReport::step_bound`]). For true
//! online traces the increment uses α from before this step's bound. Sparse trace
//! entries below [`SarsaConfig::trace_prune`] are dropped after the decay (0: none). `next = None` (terminal)
//! makes the target r and clears the traces; a time-limit truncation passes `Some` and
//! the caller then calls [`Sarsa::start_episode`].
//!
//! # Exploration ([`Sarsa::choose`])
//!
//! ε-greedy with ε = [`Epsilon::at`]`(t)`, t the learner's 1-based decision count, which
//! `choose` increments; the random action is uniform over all actions, the greedy one
//! breaks ties by the lowest index. At ε = 0 no random number is drawn.
//!
//! # Files
//!
//! `config.rs` the hyper-parameters ([`SarsaConfig`], [`TraceKind`], [`Epsilon`]);
//! `features.rs` the feature-map description and buffer ([`FeatureLayout`],
//! [`FeatureMap`], [`Phi`]), `tiles.rs` and `rbf.rs` the two maps; `sarsa.rs` the
//! learner and the weight update; `traces.rs` the eligibility traces and their part of
//! the update.
//!
//! # Sharing
//!
//! One [`Sarsa`] (the weights, α and t) is shared by many environments, each with its
//! own [`Traces`]. Nothing inside depends on threads: applying updates in a fixed order
//! is the caller's job.

mod config;
mod error;
mod features;
mod rbf;
mod sarsa;
mod tiles;
mod traces;

pub use config::{Epsilon, SarsaConfig, TraceKind, DEFAULT_TRACE_PRUNE};
pub use error::LearnerError;
pub use features::{Divisions, FeatureKind, FeatureLayout, FeatureMap, Phi};
pub use rbf::{rbf_count, Rbf};
pub use sarsa::{Sarsa, SarsaMeta, UpdateReport, DEFAULT_TRACE_CAPACITY};
pub use tiles::{hash_tile, splitmix64, tile_count, TileCoding};
pub use traces::Traces;
