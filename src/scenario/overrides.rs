//! Learner and problem settings that replace a scenario's (the options of `train` and
//! `sweep`), applied and checked by the same rules as the file.

use super::validate::check_learner;
use super::{
    Epsilon, FeatureKind, FieldError, LearnerSpec, Scenario, TimeoutMode, TraceKind, TrainingCase,
};

/// Settings that replace a scenario's; `None` keeps the scenario's value.
///
/// [`LearnerSpec::apply`] takes the learner's own fields, [`Scenario::apply_overrides`]
/// all of them and then validates the whole scenario, so an override is held to the
/// same bounds ([`super::limits`]) as the file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LearnerOverrides {
    /// Training case (`learner.case`).
    pub case: Option<TrainingCase>,
    /// Episodes per pass of the region case (`training.region`).
    pub region_starts: Option<usize>,
    /// Training passes (`learner.episodes`).
    pub episodes: Option<usize>,
    /// Envs per learner (`learner.envs`).
    pub envs: Option<usize>,
    /// Feature kind (`learner.features`).
    pub features: Option<FeatureKind>,
    /// Grid divisions per state dimension (`learner.tiles`).
    pub tiles: Option<usize>,
    /// Offset tilings (`learner.tilings`).
    pub tilings: Option<usize>,
    /// Hash the tiles into this many weights per action (`learner.hash_size`).
    pub hash_size: Option<usize>,
    /// Eligibility traces (`learner.traces`).
    pub traces: Option<TraceKind>,
    /// Discount γ (`learner.gamma`).
    pub gamma: Option<f32>,
    /// Trace decay λ (`learner.lambda`).
    pub lambda: Option<f32>,
    /// Initial step size α (`learner.alpha`).
    pub alpha: Option<f32>,
    /// The Dabney–Barto adaptive step-size bound on or off (`learner.adaptive_step`).
    pub adaptive_step: Option<bool>,
    /// Prior for the base action (`learner.default_prior`).
    pub default_prior: Option<f32>,
    /// Exploration (`learner.epsilon`).
    pub epsilon: Option<Epsilon>,
    /// Time-out semantics (`control.timeout`).
    pub timeout: Option<TimeoutMode>,
    /// The share of the action budget left in the state (`features.time_left`).
    pub time_left: Option<bool>,
}

/// `Some(v)` replaces `*slot`.
fn set<T: Clone>(slot: &mut T, value: &Option<T>) {
    if let Some(v) = value {
        *slot = v.clone();
    }
}

impl LearnerSpec {
    /// Replaces the learner fields `o` sets (case, passes, features, tiles, tilings, hash
    /// size, traces, γ, λ, α, adaptive step, prior, ε) and checks every learner value
    /// and its bound. On error the spec is unchanged; the error is the dotted field
    /// (`learner.tilings`) and the reason. Sizes that depend on the rest of the scenario
    /// (weights = features × actions) are checked by [`Scenario::apply_overrides`].
    pub fn apply(&mut self, o: &LearnerOverrides) -> Result<(), FieldError> {
        let mut spec = self.clone();
        set(&mut spec.case, &o.case);
        set(&mut spec.episodes, &o.episodes);
        set(&mut spec.envs, &o.envs);
        set(&mut spec.features, &o.features);
        set(&mut spec.tiles, &o.tiles);
        set(&mut spec.tilings, &o.tilings);
        if o.hash_size.is_some() {
            spec.hash_size = o.hash_size;
        }
        set(&mut spec.traces, &o.traces);
        set(&mut spec.gamma, &o.gamma);
        set(&mut spec.lambda, &o.lambda);
        set(&mut spec.alpha, &o.alpha);
        set(&mut spec.adaptive_step, &o.adaptive_step);
        set(&mut spec.default_prior, &o.default_prior);
        set(&mut spec.epsilon, &o.epsilon);
        check_learner(&spec)?;
        *self = spec;
        Ok(())
    }
}

impl Scenario {
    /// Applies every override (the learner's through [`LearnerSpec::apply`], then
    /// `training.region`, `control.timeout`, `features.time_left`) and validates the
    /// whole scenario, as [`Scenario::validate`] does a file. On error the scenario is
    /// unchanged.
    pub fn apply_overrides(&mut self, o: &LearnerOverrides) -> Result<(), FieldError> {
        let mut sc = self.clone();
        sc.learner.apply(o)?;
        set(&mut sc.training.region, &o.region_starts);
        set(&mut sc.control.timeout, &o.timeout);
        set(&mut sc.features.time_left, &o.time_left);
        sc.validate()?;
        *self = sc;
        Ok(())
    }
}

/// Parses an exploration schedule: `inverse-t` (ε = 1/t), `constant:E` or
/// `linear:START,END,DECISIONS`. The values are checked by validation, not here.
pub fn parse_epsilon(text: &str) -> Result<Epsilon, String> {
    let bad = || format!("`{text}`: expected inverse-t, constant:E or linear:START,END,DECISIONS");
    match text.split_once(':') {
        None if text == "inverse-t" => Ok(Epsilon::InverseT),
        Some(("constant", e)) => Ok(Epsilon::Constant(e.trim().parse().map_err(|_| bad())?)),
        Some(("linear", rest)) => {
            let v: Vec<&str> = rest.split(',').map(str::trim).collect();
            let [start, end, n] = v[..] else {
                return Err(bad());
            };
            Ok(Epsilon::Linear {
                start: start.parse().map_err(|_| bad())?,
                end: end.parse().map_err(|_| bad())?,
                decisions: n.parse().map_err(|_| bad())?,
            })
        }
        _ => Err(bad()),
    }
}
