//! The scenario's `learner` section: the features and training of the grasping learner,
//! and the learner's hyper-parameters ([`SarsaConfig`]) written flat beside them.

use std::fmt;
use std::ops::{Deref, DerefMut};

use serde::de::{self, MapAccess, Visitor};
use serde::ser::SerializeStruct;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::learner::{Divisions, FeatureKind, FeatureLayout, LearnerError, SarsaConfig};

/// Learner parameters: the feature grid and the training schedule here, the update rule
/// in [`Self::sarsa`].
///
/// In a file all fields are written flat (`learner: (tiles: 4, gamma: 0.99, …)`), the
/// [`SarsaConfig`] ones included; every field is optional. In code the spec dereferences
/// to its [`SarsaConfig`], so `spec.gamma` is `spec.sarsa.gamma`.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnerSpec {
    /// Feature kind. Default `Tiles`.
    pub features: FeatureKind,
    /// Grid divisions per state dimension, n. Default 4.
    pub tiles: usize,
    /// Number of offset tilings (1 = the thesis's single grid). Default 4.
    pub tilings: usize,
    /// Hash the tile indices into a table of this many weights per action. Default none.
    pub hash_size: Option<usize>,
    /// Training passes over the start states. Default 50.
    pub episodes: usize,
    /// Default training case. Default `Region`.
    pub case: TrainingCase,
    /// Envs that train one learner side by side, each with its own traces and random
    /// stream, every update to the one weight vector (`train --envs`). Default 1.
    pub envs: usize,
    /// γ, λ, α, the adaptive bound, traces, ε, the prior and trace pruning, with the
    /// [`SarsaConfig`] defaults except `default_prior`: 5 here, so the learner keeps the
    /// base policy where it has not found better (0: plain SARSA(λ), the thesis).
    pub sarsa: SarsaConfig,
}

impl Default for LearnerSpec {
    /// The `train` defaults measured across seeds (scenarios/README.md): 4 offset
    /// tilings of n = 4, accumulating traces, 50 passes of the region case, prior 5.
    fn default() -> Self {
        Self {
            features: FeatureKind::Tiles,
            tiles: 4,
            tilings: 4,
            hash_size: None,
            episodes: 50,
            case: TrainingCase::Region,
            envs: 1,
            sarsa: SarsaConfig::default().with_default_prior(5.0),
        }
    }
}

impl Deref for LearnerSpec {
    type Target = SarsaConfig;
    fn deref(&self) -> &SarsaConfig {
        &self.sarsa
    }
}

impl DerefMut for LearnerSpec {
    fn deref_mut(&mut self) -> &mut SarsaConfig {
        &mut self.sarsa
    }
}

impl LearnerSpec {
    /// The feature map these settings give over a state box `bounds`: RBFs take `tiles`
    /// centres per dimension and ignore `tilings` and `hash_size`.
    pub fn feature_layout(&self, bounds: Vec<[f32; 2]>) -> FeatureLayout {
        let rbf = self.features == FeatureKind::Rbf;
        FeatureLayout {
            kind: self.features,
            n: Divisions::Uniform(self.tiles),
            tilings: if rbf { 1 } else { self.tilings },
            hash_size: if rbf { None } else { self.hash_size },
            origin: None,
            bounds,
        }
    }

    /// A fresh learner with these settings for `sc`'s state box and actions: weights 0,
    /// α = `alpha`, no decisions. Its size is checked against
    /// [`crate::scenario::limits`] before anything is allocated; the error names the
    /// setting (`learner.tiles: …`).
    pub fn build(&self, sc: &super::Scenario) -> anyhow::Result<crate::learner::Sarsa> {
        let layout = self.feature_layout(sc.state_bounds());
        super::limits::learner_size(&layout, sc.action_count())
            .map_err(|e| anyhow::anyhow!("learner.{}: {}", e.field, e.reason))?;
        let features = crate::learner::FeatureMap::from_layout(&layout)?;
        Ok(crate::learner::Sarsa::new(
            self.sarsa.clone(),
            features,
            sc.action_count(),
        )?)
    }

    /// Features per action over a state box of `bounds`, counted without allocating
    /// the map (see [`FeatureLayout::num_features`]); the weight table is this times
    /// the action count.
    pub fn num_features(&self, bounds: &[[f32; 2]]) -> Result<usize, LearnerError> {
        self.feature_layout(bounds.to_vec()).num_features()
    }
}

/// The section's own fields, then the [`SarsaConfig`] ones.
const OWN_FIELDS: [&str; 7] = [
    "features",
    "tiles",
    "tilings",
    "hash_size",
    "episodes",
    "case",
    "envs",
];
const FIELDS: [&str; 15] = concat(OWN_FIELDS, SarsaConfig::FIELDS);

const fn concat<const A: usize, const B: usize, const C: usize>(
    a: [&'static str; A],
    b: [&'static str; B],
) -> [&'static str; C] {
    assert!(A + B == C);
    let mut out = [""; C];
    let mut i = 0;
    while i < A {
        out[i] = a[i];
        i += 1;
    }
    while i < C {
        out[i] = b[i - A];
        i += 1;
    }
    out
}

impl Serialize for LearnerSpec {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let len = OWN_FIELDS.len() + self.sarsa.serialized_len();
        let mut s = serializer.serialize_struct("LearnerSpec", len)?;
        s.serialize_field("features", &self.features)?;
        s.serialize_field("tiles", &self.tiles)?;
        s.serialize_field("tilings", &self.tilings)?;
        s.serialize_field("hash_size", &self.hash_size)?;
        self.sarsa.serialize_fields(&mut s)?;
        s.serialize_field("episodes", &self.episodes)?;
        s.serialize_field("case", &self.case)?;
        s.serialize_field("envs", &self.envs)?;
        s.end()
    }
}

impl<'de> Deserialize<'de> for LearnerSpec {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_struct("LearnerSpec", &FIELDS, SpecVisitor)
    }
}

struct SpecVisitor;

impl<'de> Visitor<'de> for SpecVisitor {
    type Value = LearnerSpec;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("struct LearnerSpec")
    }

    /// Every field is optional (the default fills in), unknown and repeated ones are
    /// refused, as the derived scenario sections do.
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<LearnerSpec, A::Error> {
        let mut spec = LearnerSpec::default();
        let mut seen = 0u32;
        while let Some(key) = map.next_key::<String>()? {
            let Some(index) = FIELDS.iter().position(|f| *f == key) else {
                return Err(de::Error::unknown_field(&key, &FIELDS));
            };
            if seen & (1 << index) != 0 {
                return Err(de::Error::duplicate_field(FIELDS[index]));
            }
            seen |= 1 << index;
            match key.as_str() {
                "features" => spec.features = map.next_value()?,
                "tiles" => spec.tiles = map.next_value()?,
                "tilings" => spec.tilings = map.next_value()?,
                "hash_size" => spec.hash_size = map.next_value()?,
                "episodes" => spec.episodes = map.next_value()?,
                "case" => spec.case = map.next_value()?,
                "envs" => spec.envs = map.next_value()?,
                other => {
                    let known = spec.sarsa.deserialize_field(other, &mut map)?;
                    debug_assert!(known, "FIELDS lists `{other}`");
                }
            }
        }
        Ok(spec)
    }
}

/// Which training case `train` uses by default.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrainingCase {
    /// Train from `training.single`.
    Single,
    /// Train from `training.multiple`.
    Multiple,
    /// Train from `training.region` random starts per pass over the test region.
    Region,
}

impl TrainingCase {
    /// Lower-case name (`single`, `multiple`, `region`), as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            TrainingCase::Single => "single",
            TrainingCase::Multiple => "multiple",
            TrainingCase::Region => "region",
        }
    }

    /// Parses [`TrainingCase::name`].
    pub fn parse(name: &str) -> Option<TrainingCase> {
        match name {
            "single" => Some(TrainingCase::Single),
            "multiple" => Some(TrainingCase::Multiple),
            "region" => Some(TrainingCase::Region),
            _ => None,
        }
    }
}
