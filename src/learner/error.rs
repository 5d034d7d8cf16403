//! What can go wrong building a feature map or a learner.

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
    /// An RBF layout with tilings ≠ 1, a hash size, an origin or per-dimension n.
    #[error("RBF features take one n and no tilings, hashing or origin")]
    RbfOptions,
    /// Feature or weight count overflows.
    #[error("feature grid too large: {0}")]
    TooLarge(String),
    /// n_actions = 0.
    #[error("a learner needs at least one action")]
    NoActions,
    /// A hyper-parameter out of range.
    #[error("invalid learner setting `{field}`: {reason}")]
    BadParameter {
        /// The [`SarsaConfig`] field (or `alpha` for a step size set later).
        field: &'static str,
        /// What is wrong with its value.
        reason: String,
    },
    /// A feature-map option that does not fit the map (e.g. one origin per dimension).
    #[error("invalid feature layout: {0}")]
    BadLayout(String),
    /// Saved weights of the wrong length.
    #[error("expected {expected} weights, got {got}")]
    WeightLength {
        /// num_features × n_actions.
        expected: usize,
        /// Length given.
        got: usize,
    },
}
