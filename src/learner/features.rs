//! Feature maps φ: R^d → R^F over a bounded box, and the reusable feature buffer [`Phi`].
//!
//! Two maps share one grid description ([`FeatureLayout`]): binary tile coding
//! ([`TileCoding`], sparse) and Gaussian radial basis functions ([`Rbf`], dense). Both
//! order grid cells by the same mixed-radix rule, **dimension 0 least significant**:
//! cell (c_0, …, c_{d−1}) of a grid with D divisions per dimension has index
//! `c_0 + D·c_1 + D²·c_2 + …`.

use serde::{Deserialize, Serialize};

use super::{FeatureKind, LearnerError};

/// Serialisable description of a feature map: enough to rebuild it exactly with
/// [`FeatureMap::from_layout`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureLayout {
    /// Tiles or RBFs.
    pub kind: FeatureKind,
    /// Grid divisions (tiles) or centres (RBFs) per dimension, n ≥ 1.
    pub n: usize,
    /// Number of offset tilings (tiles only; must be 1 for RBFs).
    #[serde(default = "one")]
    pub tilings: usize,
    /// Hash tiles into this many weights per action (tiles only; `None` for RBFs).
    #[serde(default)]
    pub hash_size: Option<usize>,
    /// Per-dimension `[lo, hi]`, lo < hi, both finite. Its length is the state dimension d.
    pub bounds: Vec<[f32; 2]>,
}

fn one() -> usize {
    1
}

fn check_bounds(bounds: &[[f32; 2]]) -> Result<(), LearnerError> {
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

/// SplitMix64 finaliser (Steele, Lea & Flood 2014; the `splitmix64` generator's output
/// function): a fixed, well-mixing bijection on `u64`.
#[inline]
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The tile hash: tile `index` (mixed-radix, within its tiling) of tiling `tiling` goes
/// to weight row `splitmix64(splitmix64(tiling) ^ index) mod m`.
///
/// Deterministic across runs, platforms and thread counts.
#[inline]
pub fn hash_tile(tiling: usize, index: u64, m: usize) -> usize {
    (splitmix64(splitmix64(tiling as u64) ^ index) % m as u64) as usize
}

/// Uniform-grid tile coding with one or more offset tilings.
///
/// * One tiling (`tilings == 1`, the thesis): n divisions of width w_i = (hi_i − lo_i)/n
///   per dimension, n^d tiles. A state's coordinate in dimension i is
///   `c_i = floor((x_i − lo_i)/w_i)`, computed in f64 from the f32 inputs; states outside
///   the bounds are clamped into the edge tiles, and x_i = hi_i falls in the last tile.
///   A value exactly at an interior edge belongs to the upper tile; edges are resolved to
///   f64 precision relative to the span hi_i − lo_i (so one f32 ulp decides at ordinary
///   magnitudes). NaN maps to tile 0.
/// * Several tilings (`tilings = T > 1`): tiling k is displaced by
///   `o_{k,i} = frac(k·(2i+1)/T)` tile widths in dimension i (the first odd integers
///   1, 3, 5, …, as in Sutton's tile-coding software): its boundaries lie at
///   `lo_i + (j − o_{k,i})·w_i`, so `c_i = floor((x_i − lo_i)/w_i + o_{k,i})`. Every tiling
///   then has n + 1 divisions per dimension so the displaced grid still covers the box
///   ((n+1)^d tiles per tiling; tiling 0 leaves its last division unused).
/// * Features are binary: exactly one active tile per tiling, value 1 (not 1/T). The
///   step size absorbs the T active features: the adaptive rule bounds α by
///   1/|e·(γφ′ − φ)|, which is about 1/T on a fresh trace.
/// * Feature index of tile `t` of tiling k: `k·tiles_per_tiling + t` without hashing,
///   [`hash_tile`]`(k, t, m)` with `hash_size = Some(m)`. Active indices in a [`Phi`] are
///   sorted and unique (two tilings hashing to the same row give a single feature of
///   value 1).
#[derive(Debug, Clone, PartialEq)]
pub struct TileCoding {
    bounds: Vec<[f32; 2]>,
    n: usize,
    tilings: usize,
    hash_size: Option<usize>,
    divisions: usize,
    tiles_per_tiling: u64,
    num_features: usize,
    /// `offsets[k * d + i]`: displacement of tiling k in dimension i, tile widths, [0, 1).
    offsets: Vec<f64>,
}

impl TileCoding {
    /// Builds a tile coding. Errors on empty or invalid bounds, `n == 0`, `tilings == 0`,
    /// `hash_size == Some(0)`, or a grid whose feature count overflows `usize` (use
    /// hashing for those).
    pub fn new(
        bounds: Vec<[f32; 2]>,
        n: usize,
        tilings: usize,
        hash_size: Option<usize>,
    ) -> Result<Self, LearnerError> {
        check_bounds(&bounds)?;
        if n == 0 {
            return Err(LearnerError::ZeroDivisions);
        }
        if tilings == 0 {
            return Err(LearnerError::ZeroTilings);
        }
        if hash_size == Some(0) {
            return Err(LearnerError::ZeroHashSize);
        }
        let d = bounds.len();
        let divisions = if tilings == 1 { n } else { n + 1 };
        let too_large = || {
            LearnerError::TooLarge(format!(
                "{tilings} tilings of {divisions}^{d} tiles (use hash_size)"
            ))
        };
        let tiles_per_tiling = u32::try_from(d)
            .ok()
            .and_then(|d| (divisions as u64).checked_pow(d))
            .ok_or_else(too_large)?;
        let num_features = match hash_size {
            Some(m) => m,
            None => usize::try_from(tiles_per_tiling)
                .ok()
                .and_then(|t| t.checked_mul(tilings))
                .ok_or_else(too_large)?,
        };
        let mut offsets = Vec::with_capacity(tilings * d);
        for k in 0..tilings {
            for i in 0..d {
                let num = (k as u64 * (2 * i as u64 + 1)) % tilings as u64;
                offsets.push(num as f64 / tilings as f64);
            }
        }
        Ok(Self {
            bounds,
            n,
            tilings,
            hash_size,
            divisions,
            tiles_per_tiling,
            num_features,
            offsets,
        })
    }

    /// State dimension d.
    pub fn dim(&self) -> usize {
        self.bounds.len()
    }
    /// Per-dimension bounds.
    pub fn bounds(&self) -> &[[f32; 2]] {
        &self.bounds
    }
    /// Nominal divisions per dimension, n.
    pub fn n(&self) -> usize {
        self.n
    }
    /// Number of tilings T.
    pub fn tilings(&self) -> usize {
        self.tilings
    }
    /// Hash table size per action, if hashing.
    pub fn hash_size(&self) -> Option<usize> {
        self.hash_size
    }
    /// Divisions per dimension actually used by each tiling: n for one tiling, n + 1 for
    /// several.
    pub fn divisions(&self) -> usize {
        self.divisions
    }
    /// Tiles per tiling, `divisions^d`.
    pub fn tiles_per_tiling(&self) -> u64 {
        self.tiles_per_tiling
    }
    /// Weights per action: `tilings × tiles_per_tiling`, or the hash size.
    pub fn num_features(&self) -> usize {
        self.num_features
    }
    /// Displacement of tiling `k` in dimension `i`, in tile widths, in [0, 1).
    pub fn offset(&self, k: usize, i: usize) -> f64 {
        self.offsets[k * self.dim() + i]
    }

    #[inline]
    fn coord(&self, k: usize, i: usize, x: f32) -> u64 {
        let [lo, hi] = self.bounds[i];
        let n = self.n as f64;
        let u = ((x as f64 - lo as f64) * n / (hi as f64 - lo as f64)).clamp(0.0, n);
        let off = self.offsets[k * self.bounds.len() + i];
        // Without displacement the closed upper bound belongs to the last tile.
        let last = if off == 0.0 { self.n - 1 } else { self.n };
        ((u + off).floor() as usize).min(last) as u64
    }

    /// Per-dimension tile coordinates of `state` in tiling `k` (each in
    /// `0..divisions()`), written to `out[..d]`.
    pub fn coords(&self, state: &[f32], k: usize, out: &mut [usize]) {
        assert_eq!(state.len(), self.dim(), "state dimension");
        for (i, (&x, o)) in state.iter().zip(out.iter_mut()).enumerate() {
            *o = self.coord(k, i, x) as usize;
        }
    }

    /// Mixed-radix index of `state`'s tile within tiling `k` (before the tiling offset
    /// `k·tiles_per_tiling` and before hashing).
    #[inline]
    pub fn tile_index(&self, state: &[f32], k: usize) -> u64 {
        assert_eq!(state.len(), self.dim(), "state dimension");
        let mut index = 0u64;
        let mut stride = 1u64;
        for (i, &x) in state.iter().enumerate() {
            index += self.coord(k, i, x) * stride;
            stride = stride.wrapping_mul(self.divisions as u64);
        }
        index
    }

    /// Feature (weight row) of tile `index` of tiling `k`.
    #[inline]
    pub fn feature(&self, k: usize, index: u64) -> usize {
        match self.hash_size {
            Some(m) => hash_tile(k, index, m),
            None => k * self.tiles_per_tiling as usize + index as usize,
        }
    }

    fn encode_into(&self, state: &[f32], out: &mut Vec<usize>) {
        out.clear();
        for k in 0..self.tilings {
            out.push(self.feature(k, self.tile_index(state, k)));
        }
        if self.hash_size.is_some() && self.tilings > 1 {
            out.sort_unstable();
            out.dedup();
        }
    }
}

/// Gaussian radial basis functions centred on a grid, dense.
///
/// n centres per dimension, evenly spaced from lo to hi inclusive (n ≥ 2), with
/// σ_i = the spacing (hi_i − lo_i)/(n − 1); for n = 1 the single centre is the midpoint
/// and σ_i = hi_i − lo_i. All n^d features are evaluated:
/// φ_j(s) = exp(−½ Σ_i ((s_i − c_{j,i})/σ_i)²), which factorises over dimensions, so an
/// encode costs d·n exponentials and n^d multiplications. States are not clamped.
/// Feature j is the mixed-radix index of its centre (dimension 0 least significant).
#[derive(Debug, Clone, PartialEq)]
pub struct Rbf {
    bounds: Vec<[f32; 2]>,
    n: usize,
    num_features: usize,
}

impl Rbf {
    /// Builds an RBF map. Errors on empty or invalid bounds, `n == 0`, or n^d
    /// overflowing `usize`.
    pub fn new(bounds: Vec<[f32; 2]>, n: usize) -> Result<Self, LearnerError> {
        check_bounds(&bounds)?;
        if n == 0 {
            return Err(LearnerError::ZeroDivisions);
        }
        let d = bounds.len();
        let num_features = u32::try_from(d)
            .ok()
            .and_then(|d| n.checked_pow(d))
            .ok_or_else(|| LearnerError::TooLarge(format!("{n}^{d} RBF centres")))?;
        Ok(Self {
            bounds,
            n,
            num_features,
        })
    }
    /// State dimension d.
    pub fn dim(&self) -> usize {
        self.bounds.len()
    }
    /// Per-dimension bounds.
    pub fn bounds(&self) -> &[[f32; 2]] {
        &self.bounds
    }
    /// Centres per dimension, n.
    pub fn n(&self) -> usize {
        self.n
    }
    /// n^d.
    pub fn num_features(&self) -> usize {
        self.num_features
    }
    /// Centre `j` (0-based, `j < n`) in dimension `i`.
    pub fn centre(&self, i: usize, j: usize) -> f32 {
        let [lo, hi] = self.bounds[i];
        if self.n == 1 {
            ((lo as f64 + hi as f64) / 2.0) as f32
        } else {
            (lo as f64 + j as f64 * self.sigma(i) as f64) as f32
        }
    }
    /// Width σ in dimension `i`.
    pub fn sigma(&self, i: usize) -> f32 {
        let [lo, hi] = self.bounds[i];
        let span = hi as f64 - lo as f64;
        if self.n == 1 {
            span as f32
        } else {
            (span / (self.n - 1) as f64) as f32
        }
    }

    fn encode_into(&self, state: &[f32], values: &mut [f32], scratch: &mut [f64]) {
        let n = self.n;
        for (i, &x) in state.iter().enumerate() {
            let [lo, hi] = self.bounds[i];
            let (lo, hi) = (lo as f64, hi as f64);
            let (origin, sigma) = if n == 1 {
                ((lo + hi) / 2.0, hi - lo)
            } else {
                (lo, (hi - lo) / (n - 1) as f64)
            };
            let u = (x as f64 - origin) / sigma;
            for (j, g) in scratch[i * n..(i + 1) * n].iter_mut().enumerate() {
                let z = u - j as f64;
                *g = (-0.5 * z * z).exp();
            }
        }
        // Tensor product, dimension 0 least significant, expanded in place.
        values[0] = 1.0;
        let mut size = 1;
        for i in 0..state.len() {
            let g = &scratch[i * n..(i + 1) * n];
            let (head, tail) = values.split_at_mut(size);
            for m in 1..n {
                let gm = g[m] as f32;
                for (t, &h) in tail[(m - 1) * size..m * size].iter_mut().zip(head.iter()) {
                    *t = h * gm;
                }
            }
            let g0 = g[0] as f32;
            for h in head.iter_mut() {
                *h *= g0;
            }
            size *= n;
        }
    }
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
    /// Tile coding; see [`TileCoding::new`].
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

    /// Rebuilds a map from its description. RBF layouts must have `tilings == 1` and
    /// `hash_size == None`.
    pub fn from_layout(layout: &FeatureLayout) -> Result<Self, LearnerError> {
        match layout.kind {
            FeatureKind::Tiles => Self::tiles(
                layout.bounds.clone(),
                layout.n,
                layout.tilings,
                layout.hash_size,
            ),
            FeatureKind::Rbf => {
                if layout.tilings != 1 || layout.hash_size.is_some() {
                    return Err(LearnerError::RbfOptions);
                }
                Self::rbf(layout.bounds.clone(), layout.n)
            }
        }
    }

    /// The map's description.
    pub fn layout(&self) -> FeatureLayout {
        match self {
            Self::Tiles(t) => FeatureLayout {
                kind: FeatureKind::Tiles,
                n: t.n,
                tilings: t.tilings,
                hash_size: t.hash_size,
                bounds: t.bounds.clone(),
            },
            Self::Rbf(r) => FeatureLayout {
                kind: FeatureKind::Rbf,
                n: r.n,
                tilings: 1,
                hash_size: None,
                bounds: r.bounds.clone(),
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
            Self::Tiles(t) => t.num_features,
            Self::Rbf(r) => r.num_features,
        }
    }

    /// State dimension d.
    pub fn dim(&self) -> usize {
        match self {
            Self::Tiles(t) => t.dim(),
            Self::Rbf(r) => r.dim(),
        }
    }

    /// Whether encodings are sparse (tiles) rather than dense (RBFs).
    pub fn is_sparse(&self) -> bool {
        matches!(self, Self::Tiles(_))
    }

    /// Upper bound on the number of non-zero features of one state: T for tiles, F for
    /// RBFs.
    pub fn max_active(&self) -> usize {
        match self {
            Self::Tiles(t) => t.tilings,
            Self::Rbf(r) => r.num_features,
        }
    }

    /// A feature buffer sized for this map (the only allocation; reuse it).
    pub fn new_phi(&self) -> Phi {
        let repr = match self {
            Self::Tiles(t) => PhiRepr::Sparse(Vec::with_capacity(t.tilings)),
            Self::Rbf(r) => PhiRepr::Dense {
                values: vec![0.0; r.num_features],
                scratch: vec![0.0; r.n * r.dim()],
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rbf_tensor_product_matches_direct_formula() {
        let bounds = vec![[0.0, 1.0], [-2.0, 2.0], [0.5, 0.75]];
        let map = Rbf::new(bounds.clone(), 3).unwrap();
        let fm = FeatureMap::Rbf(map.clone());
        let mut phi = fm.new_phi();
        let s = [0.3f32, 1.1, 0.9];
        fm.encode(&s, &mut phi);
        let v = phi.values().unwrap();
        for (j, &got) in v.iter().enumerate() {
            let c = [j % 3, (j / 3) % 3, j / 9];
            let mut sq = 0.0f64;
            for i in 0..3 {
                let z = (s[i] - map.centre(i, c[i])) as f64 / map.sigma(i) as f64;
                sq += z * z;
            }
            let want = (-0.5 * sq).exp() as f32;
            assert!((got - want).abs() <= 1e-6 * want.max(1e-30) + 1e-12, "{j}");
        }
    }

    #[test]
    fn offsets_follow_odd_integers() {
        let t = TileCoding::new(vec![[0.0, 1.0]; 3], 4, 4, None).unwrap();
        assert_eq!(t.offset(0, 0), 0.0);
        assert_eq!(t.offset(1, 0), 0.25);
        assert_eq!(t.offset(1, 1), 0.75);
        assert_eq!(t.offset(1, 2), 0.25); // 5/4 mod 1
        assert_eq!(t.offset(2, 1), 0.5); // 6/4 mod 1
        assert_eq!(t.divisions(), 5);
        assert_eq!(t.num_features(), 4 * 125);
    }

    #[test]
    fn splitmix_known_value() {
        // First output of splitmix64 seeded with 0 (reference implementation).
        assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
    }
}
