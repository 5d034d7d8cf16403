//! The learner and problem options of `train` and `sweep`, converted into the core's
//! [`LearnerOverrides`] (which checks them as it does the file).

use std::path::Path;

use clap::{Args, ValueEnum};

use wholearm::learner::{FeatureKind, TraceKind};
use wholearm::scenario::{
    parse_epsilon, FieldError, LearnerOverrides, Scenario, TimeoutMode, TrainingCase,
};

use super::NoiseArg;

// The variants below carry `//` comments, not doc comments: clap would print a doc
// comment as the value's help, and the options' help lists the values by name only.

/// `--case`: `single`, `multiple` or `region` ([`TrainingCase`]).
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum CaseValue {
    // The region centre.
    Single,
    // The six starts.
    Multiple,
    // Fresh random starts over the test region every pass.
    Region,
}

impl From<CaseValue> for TrainingCase {
    fn from(c: CaseValue) -> TrainingCase {
        match c {
            CaseValue::Single => TrainingCase::Single,
            CaseValue::Multiple => TrainingCase::Multiple,
            CaseValue::Region => TrainingCase::Region,
        }
    }
}

/// `--features`: `tiles` or `rbf` ([`FeatureKind`]).
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeaturesValue {
    // Tile coding.
    Tiles,
    // Gaussian RBFs.
    Rbf,
}

impl From<FeaturesValue> for FeatureKind {
    fn from(f: FeaturesValue) -> FeatureKind {
        match f {
            FeaturesValue::Tiles => FeatureKind::Tiles,
            FeaturesValue::Rbf => FeatureKind::Rbf,
        }
    }
}

/// `--traces`: `accumulating`, `replacing`, `true-online` or `dutch` ([`TraceKind`]).
/// `dutch`, the former name of `true-online`, is a value of its own rather than an
/// alias so that the help and the errors keep listing it.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum TracesValue {
    // e ← γλe + φ.
    Accumulating,
    // e ← max(γλe, φ).
    Replacing,
    // True online SARSA(λ).
    TrueOnline,
    // `true-online` by its former name.
    Dutch,
}

impl From<TracesValue> for TraceKind {
    fn from(t: TracesValue) -> TraceKind {
        match t {
            TracesValue::Accumulating => TraceKind::Accumulating,
            TracesValue::Replacing => TraceKind::Replacing,
            TracesValue::TrueOnline | TracesValue::Dutch => TraceKind::TrueOnline,
        }
    }
}

/// `--timeout`: `failure`, `truncate` or (`sweep` only) `both` ([`TimeoutMode`]).
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeoutValue {
    // A terminal failure state.
    Failure,
    // A time limit.
    Truncate,
    // The sweep once with each.
    Both,
}

/// `on` or `off`.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Switch {
    // On.
    On,
    // Off.
    Off,
}

/// Learner and problem settings that override the scenario's (`train` and `sweep`).
#[derive(Args, Debug, Clone, Default)]
pub struct Overrides {
    /// Training case: `single` (the region centre), `multiple` (six starts) or
    /// `region` (fresh random starts over the test region every pass).
    #[arg(long, value_enum)]
    pub case: Option<CaseValue>,
    /// Episodes per pass of the `region` case (default: the scenario's `training.region`).
    #[arg(long)]
    pub region_starts: Option<usize>,
    /// Passes over the training starts (default: the scenario's `learner.episodes`).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Envs that train the one learner side by side, each with its own traces and
    /// random stream, a pass's episodes dealt out among them (default: the scenario's
    /// `learner.envs`).
    #[arg(long)]
    pub envs: Option<usize>,
    /// Grid divisions per state dimension (default: the scenario's `learner.tiles`).
    #[arg(long)]
    pub tiles: Option<usize>,
    /// Features: `tiles` or `rbf` (default: the scenario's).
    #[arg(long, value_enum)]
    pub features: Option<FeaturesValue>,
    /// Offset tilings (default: the scenario's `learner.tilings`).
    #[arg(long)]
    pub tilings: Option<usize>,
    /// Eligibility traces: `accumulating`, `replacing` or `true-online` (true online
    /// SARSA(λ) with dutch traces; `dutch` is accepted too).
    #[arg(long, value_enum)]
    pub traces: Option<TracesValue>,
    /// Hash tile indices into this many weights per action.
    #[arg(long)]
    pub hash_size: Option<usize>,
    /// Discount γ.
    #[arg(long)]
    pub gamma: Option<f32>,
    /// Trace decay λ.
    #[arg(long)]
    pub lambda: Option<f32>,
    /// Initial step size α.
    #[arg(long)]
    pub alpha: Option<f32>,
    /// Turn the Dabney–Barto adaptive step-size bound off.
    #[arg(long)]
    pub no_adaptive_step: bool,
    /// Object orientations of the training starts, rad, e.g. `0,0.3927,0.7854`
    /// (`training.rotations`: start k of pass p takes rotation (k + p) mod count).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub rotations: Option<Vec<f32>>,
    /// Object orientation of the test points, rad (`test_region.rotation`: the greedy
    /// evaluations); the training starts keep the file's orientation unless
    /// `--rotations` gives theirs.
    #[arg(long, allow_negative_numbers = true)]
    pub test_rotation: Option<f32>,
    #[command(flatten)]
    pub uncertainty: NoiseArg,
    /// Prior for the base action (`learner.default_prior`): other actions start this
    /// far below it.
    #[arg(long)]
    pub prior: Option<f32>,
    /// Exploration: `inverse-t` (ε = 1/t), `constant:E`, or `linear:START,END,DECISIONS`.
    #[arg(long)]
    pub epsilon: Option<String>,
    /// Time-out semantics: `failure` (terminal, `rewards.timeout`) or `truncate` (a time
    /// limit: the learner bootstraps). `sweep` also takes `both`: the sweep once with
    /// each, side by side, with a paired test between them.
    #[arg(long, value_enum)]
    pub timeout: Option<TimeoutValue>,
    /// Put the share of the action budget left into the state (`features.time_left`):
    /// `on` or `off`.
    #[arg(long, value_enum)]
    pub time_left: Option<Switch>,
}

impl Overrides {
    /// The options as the core's overrides (`--timeout both` is the caller's to split).
    pub fn to_learner_overrides(&self) -> anyhow::Result<LearnerOverrides> {
        let timeout = match self.timeout {
            Some(TimeoutValue::Truncate) => Some(TimeoutMode::Truncate),
            Some(TimeoutValue::Failure) => Some(TimeoutMode::Failure),
            Some(TimeoutValue::Both) => {
                anyhow::bail!("--timeout both: only `sweep` runs both semantics")
            }
            None => None,
        };
        let epsilon = match &self.epsilon {
            Some(e) => Some(parse_epsilon(e).map_err(|m| anyhow::anyhow!("--epsilon {m}"))?),
            None => None,
        };
        Ok(LearnerOverrides {
            case: self.case.map(TrainingCase::from),
            region_starts: self.region_starts,
            episodes: self.episodes,
            envs: self.envs,
            features: self.features.map(FeatureKind::from),
            tiles: self.tiles,
            tilings: self.tilings,
            hash_size: self.hash_size,
            traces: self.traces.map(TraceKind::from),
            gamma: self.gamma,
            lambda: self.lambda,
            alpha: self.alpha,
            adaptive_step: self.no_adaptive_step.then_some(false),
            default_prior: self.prior,
            epsilon,
            timeout,
            time_left: self.time_left.map(|t| t == Switch::On),
        })
    }

    /// Applies the overrides to `sc` and validates the result as the file is
    /// (`file` names it in errors).
    pub fn apply(&self, sc: &mut Scenario, file: &Path) -> anyhow::Result<()> {
        let o = self.to_learner_overrides()?;
        sc.apply_overrides(&o)
            .map_err(|FieldError { field, reason }| {
                anyhow::anyhow!(
                    "{}: field `{field}` (from the command line): {reason}",
                    file.display()
                )
            })?;
        if let Some(t) = self.test_rotation {
            if sc.training.rotations.is_empty() {
                sc.training.rotations = vec![sc.test_region.rotation];
            }
            sc.test_region.rotation = t;
        }
        if let Some(r) = &self.rotations {
            sc.training.rotations = r.clone();
        }
        if self.test_rotation.is_some() || self.rotations.is_some() {
            sc.validate().map_err(|FieldError { field, reason }| {
                anyhow::anyhow!(
                    "{}: field `{field}` (from --rotations or --test-rotation): {reason}",
                    file.display()
                )
            })?;
        }
        if let Some(n) = &self.uncertainty.noise {
            *sc = super::apply_noise(sc, n, file)?;
        }
        Ok(())
    }
}
