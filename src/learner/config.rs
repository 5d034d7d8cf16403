//! The learner's hyper-parameters ([`SarsaConfig`]), its trace kinds and its exploration
//! schedules: the one description of a SARSA(λ) update rule, read from policy files,
//! from a scenario's `learner` section and from code.

use serde::de::MapAccess;
use serde::ser::SerializeStruct;
use serde::{Deserialize, Serialize};

use super::error::LearnerError;

/// Default [`SarsaConfig::trace_prune`]: sparse trace entries whose magnitude falls below
/// this after decay are dropped.
pub const DEFAULT_TRACE_PRUNE: f32 = 1e-4;

/// Eligibility trace kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TraceKind {
    /// e ← γλe + φ.
    Accumulating,
    /// e ← max(γλe, φ) (binary features).
    Replacing,
    /// True online SARSA(λ) (van Seijen et al., 2016): dutch traces
    /// e ← γλe + (1 − αγλ e·φ)φ and the true-online weight update. Files may also call it
    /// `Dutch`, its former name.
    #[serde(alias = "Dutch")]
    TrueOnline,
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

/// Learner hyper-parameters: everything about the update rule and the exploration, none
/// of the features.
///
/// The one type for them: [`crate::scenario::LearnerSpec`] carries a `SarsaConfig` and
/// writes its fields flat in the scenario's `learner` section (through
/// [`SarsaConfig::FIELDS`], [`SarsaConfig::deserialize_field`] and
/// [`SarsaConfig::serialize_fields`]); policy files store it as it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SarsaConfig {
    /// Discount γ ∈ [0, 1]. Default 0.99.
    pub gamma: f32,
    /// Trace decay λ ∈ [0, 1]. Default 0.9.
    pub lambda: f32,
    /// Initial (or fixed) step size α > 0. Default 1.
    pub alpha: f32,
    /// Bound α by the Dabney–Barto (2012) rule at every update. Default true.
    pub adaptive_step: bool,
    /// Eligibility trace kind. Default `Accumulating`.
    pub traces: TraceKind,
    /// Exploration schedule. Default `InverseT` (ε = 1/t).
    pub epsilon: Epsilon,
    /// Prior for the default action 0: every other action's Q-value is offset by −prior
    /// (a fixed bias outside the weights, so Q(s, a) = θ_a·φ(s) − prior·[a ≠ 0]). With
    /// weights at 0 the learner then keeps action 0 until its learned value falls
    /// `prior` below an alternative's. Default 0: plain SARSA(λ).
    #[serde(default)]
    pub default_prior: f32,
    /// Sparse (tile) trace entries whose magnitude falls below this after decay are
    /// dropped; 0 keeps every non-zero entry until the episode ends or the trace list is
    /// full, so the update equals the full-vector one. Dense (RBF) traces are never pruned.
    /// Finite and ≥ 0. Default [`DEFAULT_TRACE_PRUNE`].
    #[serde(
        default = "default_trace_prune",
        skip_serializing_if = "is_default_trace_prune"
    )]
    pub trace_prune: f32,
}

fn default_trace_prune() -> f32 {
    DEFAULT_TRACE_PRUNE
}

fn is_default_trace_prune(v: &f32) -> bool {
    v.to_bits() == DEFAULT_TRACE_PRUNE.to_bits()
}

impl Default for SarsaConfig {
    /// The reference defaults: γ = 0.99, λ = 0.9, α = 1 with the adaptive bound,
    /// accumulating traces, ε = 1/t, no prior, trace entries below 1e-4 dropped.
    fn default() -> Self {
        Self {
            gamma: 0.99,
            lambda: 0.9,
            alpha: 1.0,
            adaptive_step: true,
            traces: TraceKind::Accumulating,
            epsilon: Epsilon::InverseT,
            default_prior: 0.0,
            trace_prune: DEFAULT_TRACE_PRUNE,
        }
    }
}

impl SarsaConfig {
    /// A configuration from the six update-rule fields, without a prior and with the
    /// default pruning.
    pub fn new(
        gamma: f32,
        lambda: f32,
        alpha: f32,
        adaptive_step: bool,
        traces: TraceKind,
        epsilon: Epsilon,
    ) -> Self {
        Self {
            gamma,
            lambda,
            alpha,
            adaptive_step,
            traces,
            epsilon,
            ..Self::default()
        }
    }

    /// The same configuration with [`Self::default_prior`] set.
    pub fn with_default_prior(mut self, prior: f32) -> Self {
        self.default_prior = prior;
        self
    }

    /// The same configuration with [`Self::trace_prune`] set.
    pub fn with_trace_prune(mut self, threshold: f32) -> Self {
        self.trace_prune = threshold;
        self
    }

    /// Checks γ, λ ∈ [0, 1], α finite and > 0, the prior and the pruning threshold
    /// finite and ≥ 0, and ε values in [0, 1]. The error names the field.
    pub fn validate(&self) -> Result<(), LearnerError> {
        let bad =
            |field: &'static str, reason: String| LearnerError::BadParameter { field, reason };
        let unit = |x: f32| (0.0..=1.0).contains(&x);
        if !unit(self.gamma) {
            return Err(bad("gamma", format!("{} ∉ [0, 1]", self.gamma)));
        }
        if !unit(self.lambda) {
            return Err(bad("lambda", format!("{} ∉ [0, 1]", self.lambda)));
        }
        check_alpha(self.alpha)?;
        for (field, v) in [
            ("default_prior", self.default_prior),
            ("trace_prune", self.trace_prune),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(field, format!("{v} must be finite and ≥ 0")));
            }
        }
        let ok = match self.epsilon {
            Epsilon::InverseT => true,
            Epsilon::Constant(e) => unit(e),
            Epsilon::Linear { start, end, .. } => unit(start) && unit(end),
        };
        if !ok {
            return Err(bad("epsilon", format!("{:?} outside [0, 1]", self.epsilon)));
        }
        Ok(())
    }

    /// The field names, in the order [`Self::serialize_fields`] writes them.
    pub const FIELDS: [&'static str; 8] = [
        "gamma",
        "lambda",
        "alpha",
        "adaptive_step",
        "traces",
        "epsilon",
        "default_prior",
        "trace_prune",
    ];

    /// Reads the value of field `key` from `map` into `self`; `Ok(false)` if `key` names
    /// no field (the value is then left unread). For a struct that writes these fields
    /// among its own (a scenario's `learner` section).
    pub fn deserialize_field<'de, A: MapAccess<'de>>(
        &mut self,
        key: &str,
        map: &mut A,
    ) -> Result<bool, A::Error> {
        match key {
            "gamma" => self.gamma = map.next_value()?,
            "lambda" => self.lambda = map.next_value()?,
            "alpha" => self.alpha = map.next_value()?,
            "adaptive_step" => self.adaptive_step = map.next_value()?,
            "traces" => self.traces = map.next_value()?,
            "epsilon" => self.epsilon = map.next_value()?,
            "default_prior" => self.default_prior = map.next_value()?,
            "trace_prune" => self.trace_prune = map.next_value()?,
            _ => return Ok(false),
        }
        Ok(true)
    }

    /// Writes every field into `s` (`trace_prune` only when it is not the default, as
    /// the derived form does).
    pub fn serialize_fields<S: SerializeStruct>(&self, s: &mut S) -> Result<(), S::Error> {
        s.serialize_field("gamma", &self.gamma)?;
        s.serialize_field("lambda", &self.lambda)?;
        s.serialize_field("alpha", &self.alpha)?;
        s.serialize_field("adaptive_step", &self.adaptive_step)?;
        s.serialize_field("traces", &self.traces)?;
        s.serialize_field("epsilon", &self.epsilon)?;
        s.serialize_field("default_prior", &self.default_prior)?;
        if is_default_trace_prune(&self.trace_prune) {
            s.skip_field("trace_prune")
        } else {
            s.serialize_field("trace_prune", &self.trace_prune)
        }
    }

    /// How many fields [`Self::serialize_fields`] writes.
    pub fn serialized_len(&self) -> usize {
        Self::FIELDS.len() - is_default_trace_prune(&self.trace_prune) as usize
    }
}

/// α must be finite and > 0 (the initial step size, a saved one, or one set later).
pub(crate) fn check_alpha(alpha: f32) -> Result<(), LearnerError> {
    if alpha.is_finite() && alpha > 0.0 {
        Ok(())
    } else {
        Err(LearnerError::BadParameter {
            field: "alpha",
            reason: format!("{alpha} must be finite and > 0"),
        })
    }
}
