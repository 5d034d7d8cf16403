//! Feature maps φ: R^d → R^F over a bounded box, and the reusable feature buffer [`Phi`].
//!
//! Two maps share one grid description ([`FeatureLayout`]): binary tile coding
//! ([`TileCoding`], sparse, in `tiles.rs`) and Gaussian radial basis functions ([`Rbf`],
//! dense, in `rbf.rs`). Both order grid cells by the same mixed-radix rule, **dimension
//! 0 least significant**: cell (c_0, …, c_{d−1}) of a grid with D_i divisions in
//! dimension i has index `c_0 + D_0·c_1 + D_0·D_1·c_2 + …`.

use serde::{Deserialize, Serialize};

use super::error::LearnerError;
use super::rbf::{rbf_count, Rbf};
use super::tiles::{tile_count, TileCoding};

/// Which features the learner uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FeatureKind {
    /// Uniform-grid tile coding (one or several offset tilings).
    Tiles,
    /// Gaussian RBFs on the same grid, σ = grid spacing.
    Rbf,
}

/// Grid divisions (tiles) or centres (RBFs): one n for every dimension, or one per
/// dimension (tiles only). Written as a number or as a list.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Divisions {
    /// The same n ≥ 1 in every dimension.
    Uniform(usize),
    /// n_i ≥ 1 for dimension i, one per dimension.
    PerDim(Vec<usize>),
}

impl Divisions {
    /// n of dimension `i`.
    pub fn get(&self, i: usize) -> usize {
        match self {
            Self::Uniform(n) => *n,
            Self::PerDim(n) => n[i],
        }
    }

    /// Checks there is one n ≥ 1 for each of `d` dimensions.
    pub fn check(&self, d: usize) -> Result<(), LearnerError> {
        match self {
            Self::Uniform(0) => Err(LearnerError::ZeroDivisions),
            Self::Uniform(_) => Ok(()),
            Self::PerDim(n) if n.len() != d => Err(LearnerError::BadLayout(format!(
                "{} grid divisions for {d} dimensions",
                n.len()
            ))),
            Self::PerDim(n) if n.contains(&0) => Err(LearnerError::ZeroDivisions),
            Self::PerDim(_) => Ok(()),
        }
    }
}

impl From<usize> for Divisions {
    fn from(n: usize) -> Self {
        Self::Uniform(n)
    }
}

impl From<Vec<usize>> for Divisions {
    fn from(n: Vec<usize>) -> Self {
        Self::PerDim(n)
    }
}

impl std::fmt::Display for Divisions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Uniform(n) => write!(f, "{n}"),
            Self::PerDim(n) => write!(f, "{n:?}"),
        }
    }
}

/// Serialisable description of a feature map: enough to rebuild it exactly with
/// [`FeatureMap::from_layout`], and to count its features without building it
/// ([`Self::num_features`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureLayout {
    /// Tiles or RBFs.
    pub kind: FeatureKind,
    /// Grid divisions (tiles) or centres (RBFs) per dimension, each ≥ 1: one number for
    /// every dimension, or a list (tiles only).
    pub n: Divisions,
    /// Number of offset tilings (tiles only; must be 1 for RBFs).
    #[serde(default = "one")]
    pub tilings: usize,
    /// Hash tiles into this many weights per action (tiles only; `None` for RBFs).
    #[serde(default)]
    pub hash_size: Option<usize>,
    /// A point where tiling 0 has a tile boundary in every dimension (tiles only);
    /// `None` (the default): the lower bounds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<Vec<f32>>,
    /// Per-dimension `[lo, hi]`, lo < hi, both finite. Its length is the state dimension d.
    pub bounds: Vec<[f32; 2]>,
}

fn one() -> usize {
    1
}

impl FeatureLayout {
    /// Features (weights per action) of the map this describes, or the error
    /// [`FeatureMap::from_layout`] would give, computed without building the map: no
    /// allocation and O(d) time, whatever the sizes. The weight table of a learner is
    /// this times its action count.
    pub fn num_features(&self) -> Result<usize, LearnerError> {
        match self.kind {
            FeatureKind::Tiles => tile_count(
                &self.bounds,
                &self.n,
                self.origin.as_deref(),
                self.tilings,
                self.hash_size,
            )
            .map(|(_, features)| features),
            FeatureKind::Rbf => rbf_count(&self.bounds, self.rbf_n()?),
        }
    }

    /// The one n of an RBF layout, refusing the options RBFs do not take.
    fn rbf_n(&self) -> Result<usize, LearnerError> {
        match self.n {
            Divisions::Uniform(n)
                if self.tilings == 1 && self.hash_size.is_none() && self.origin.is_none() =>
            {
                Ok(n)
            }
            _ => Err(LearnerError::RbfOptions),
        }
    }
}

pub(super) fn check_bounds(bounds: &[[f32; 2]]) -> Result<(), LearnerError> {
    if bounds.is_empty() {
        return Err(LearnerError::NoDimensions);
    }
    for (dim, &[lo, hi]) in bounds.iter().enumerate() {
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(LearnerError::BadBounds { dim, lo, hi });
        }
    }
    Ok(())
}

/// A feature map: tile coding or RBFs. Serialises as its [`FeatureLayout`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "FeatureLayout", try_from = "FeatureLayout")]
pub enum FeatureMap {
    /// Sparse binary tile coding.
    Tiles(TileCoding),
    /// Dense Gaussian RBFs.
    Rbf(Rbf),
}

impl FeatureMap {
    /// Tile coding with one n, anchored at the lower bounds; see [`TileCoding::new`].
    pub fn tiles(
        bounds: Vec<[f32; 2]>,
        n: usize,
        tilings: usize,
        hash_size: Option<usize>,
    ) -> Result<Self, LearnerError> {
        TileCoding::new(bounds, n, tilings, hash_size).map(Self::Tiles)
    }

    /// RBFs; see [`Rbf::new`].
    pub fn rbf(bounds: Vec<[f32; 2]>, n: usize) -> Result<Self, LearnerError> {
        Rbf::new(bounds, n).map(Self::Rbf)
    }

    /// Rebuilds a map from its description. RBF layouts must have one n,
    /// `tilings == 1`, no hash size and no origin.
    pub fn from_layout(layout: &FeatureLayout) -> Result<Self, LearnerError> {
        match layout.kind {
            FeatureKind::Tiles => TileCoding::with_grid(
                layout.bounds.clone(),
                layout.n.clone(),
                layout.origin.clone(),
                layout.tilings,
                layout.hash_size,
            )
            .map(Self::Tiles),
            FeatureKind::Rbf => Self::rbf(layout.bounds.clone(), layout.rbf_n()?),
        }
    }

    /// The map's description.
    pub fn layout(&self) -> FeatureLayout {
        match self {
            Self::Tiles(t) => FeatureLayout {
                kind: FeatureKind::Tiles,
                n: t.n(),
                tilings: t.tilings(),
                hash_size: t.hash_size(),
                origin: t.origin(),
                bounds: t.bounds().to_vec(),
            },
            Self::Rbf(r) => FeatureLayout {
                kind: FeatureKind::Rbf,
                n: Divisions::Uniform(r.n()),
                tilings: 1,
                hash_size: None,
                origin: None,
                bounds: r.bounds().to_vec(),
            },
        }
    }

    /// Tiles or RBFs.
    pub fn kind(&self) -> FeatureKind {
        match self {
            Self::Tiles(_) => FeatureKind::Tiles,
            Self::Rbf(_) => FeatureKind::Rbf,
        }
    }

    /// Features (weights) per action, F.
    pub fn num_features(&self) -> usize {
        match self {
            Self::Tiles(t) => t.num_features(),
            Self::Rbf(r) => r.num_features(),
        }
    }

    /// Per-dimension bounds.
    pub fn bounds(&self) -> &[[f32; 2]] {
        match self {
            Self::Tiles(t) => t.bounds(),
            Self::Rbf(r) => r.bounds(),
        }
    }

    /// State dimension d.
    pub fn dim(&self) -> usize {
        self.bounds().len()
    }

    /// Whether encodings are sparse (tiles) rather than dense (RBFs).
    pub fn is_sparse(&self) -> bool {
        matches!(self, Self::Tiles(_))
    }

    /// Upper bound on the number of non-zero features of one state: T for tiles, F for
    /// RBFs.
    pub fn max_active(&self) -> usize {
        match self {
            Self::Tiles(t) => t.tilings(),
            Self::Rbf(r) => r.num_features(),
        }
    }

    /// A feature buffer sized for this map (the only allocation; reuse it).
    pub fn new_phi(&self) -> Phi {
        let repr = match self {
            Self::Tiles(t) => PhiRepr::Sparse(Vec::with_capacity(t.tilings())),
            Self::Rbf(r) => PhiRepr::Dense {
                values: vec![0.0; r.num_features()],
                scratch: vec![0.0; r.n() * r.dim()],
            },
        };
        Phi {
            repr,
            num_features: self.num_features(),
        }
    }

    /// φ(state) into `out` (a buffer from [`Self::new_phi`] of this map). Does not
    /// allocate. Panics if `state.len() != dim()` or `out` belongs to another map kind.
    pub fn encode(&self, state: &[f32], out: &mut Phi) {
        assert_eq!(state.len(), self.dim(), "state dimension");
        assert_eq!(
            out.num_features,
            self.num_features(),
            "Phi from another map"
        );
        match (self, &mut out.repr) {
            (Self::Tiles(t), PhiRepr::Sparse(idx)) => t.encode_into(state, idx),
            (Self::Rbf(r), PhiRepr::Dense { values, scratch }) => {
                r.encode_into(state, values, scratch)
            }
            _ => panic!("Phi from another feature kind"),
        }
    }
}

impl From<FeatureMap> for FeatureLayout {
    fn from(map: FeatureMap) -> Self {
        map.layout()
    }
}

impl TryFrom<FeatureLayout> for FeatureMap {
    type Error = LearnerError;
    fn try_from(layout: FeatureLayout) -> Result<Self, Self::Error> {
        Self::from_layout(&layout)
    }
}

/// A feature vector φ(s): sparse (active indices, value 1 each) or dense (all values).
///
/// Allocated once by [`FeatureMap::new_phi`] and overwritten by [`FeatureMap::encode`].
#[derive(Debug, Clone, PartialEq)]
pub struct Phi {
    repr: PhiRepr,
    num_features: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) enum PhiRepr {
    /// Sorted, unique active feature indices; each feature has value 1.
    Sparse(Vec<usize>),
    /// All F values; `scratch` holds per-dimension Gaussian factors.
    Dense { values: Vec<f32>, scratch: Vec<f64> },
}

impl Phi {
    /// Active feature indices (sorted, unique; each of value 1), for sparse features.
    pub fn active(&self) -> Option<&[usize]> {
        match &self.repr {
            PhiRepr::Sparse(idx) => Some(idx),
            PhiRepr::Dense { .. } => None,
        }
    }
    /// All feature values, for dense features.
    pub fn values(&self) -> Option<&[f32]> {
        match &self.repr {
            PhiRepr::Sparse(_) => None,
            PhiRepr::Dense { values, .. } => Some(values),
        }
    }
    /// Whether this buffer is sparse.
    pub fn is_sparse(&self) -> bool {
        matches!(self.repr, PhiRepr::Sparse(_))
    }
    /// Length F of the (conceptual) feature vector.
    pub fn num_features(&self) -> usize {
        self.num_features
    }
    /// φ_i (O(active) for sparse buffers).
    pub fn get(&self, i: usize) -> f32 {
        match &self.repr {
            PhiRepr::Sparse(idx) => {
                if idx.binary_search(&i).is_ok() {
                    1.0
                } else {
                    0.0
                }
            }
            PhiRepr::Dense { values, .. } => values[i],
        }
    }
    pub(crate) fn repr(&self) -> &PhiRepr {
        &self.repr
    }
}
