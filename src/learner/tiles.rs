//! Tile coding: binary features from one or more offset grids over a box.

use std::num::NonZeroUsize;

use super::error::LearnerError;
use super::features::{check_bounds, Divisions};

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

/// Grid tile coding with one or more offset tilings.
///
/// * The grid: n_i divisions of width w_i = (hi_i − lo_i)/n_i in dimension i (one n for
///   every dimension, or one each), with a tile boundary of tiling 0 at the origin o_i,
///   by default the lower bound lo_i. A state's coordinate in dimension i is
///   `floor((x_i − o_i)/w_i)`, computed in f64 from the f32 inputs, counted from the
///   tile holding lo_i. States outside the bounds are clamped onto them. A value exactly
///   at an interior edge belongs to the upper tile and x_i = hi_i to the tile below hi_i;
///   edges are resolved to f64 precision relative to the span hi_i − lo_i (so one f32
///   ulp decides at ordinary magnitudes). NaN maps to tile 0.
/// * One tiling anchored at lo (`tilings == 1`, the thesis): n_i tiles per dimension,
///   Π n_i tiles.
/// * Several tilings (`tilings = T > 1`): tiling k is displaced by
///   `o_{k,i} = frac(k·(2i+1)/T)` tile widths in dimension i (the first odd integers
///   1, 3, 5, …, as in Sutton's tile-coding software): its boundaries lie at
///   `o_i + (j − o_{k,i})·w_i`, so its coordinate is `floor((x_i − o_i)/w_i + o_{k,i})`.
///   Every tiling then has n_i + 1 divisions per dimension so the displaced grid still
///   covers the box (tiling 0 leaves its last division unused).
/// * An origin off the lower bound can put the box across one more tile boundary:
///   [`Self::divisions`] are as many as the tilings need (at least the above).
/// * Features are binary: exactly one active tile per tiling, value 1 (not 1/T). The
///   step size absorbs the T active features: the adaptive rule bounds α by
///   1/|e·(γφ′ − φ)|, which is about 1/T on a fresh trace.
/// * Tiles of a tiling are numbered mixed-radix, dimension 0 least significant. Feature
///   index of tile `t` of tiling k: `k·tiles_per_tiling + t` without hashing,
///   [`hash_tile`]`(k, t, m)` with `hash_size = Some(m)`. Active indices in a
///   [`super::Phi`] are sorted and unique (two tilings hashing to the same row give a
///   single feature of value 1).
#[derive(Debug, Clone, PartialEq)]
pub struct TileCoding {
    bounds: Vec<[f32; 2]>,
    /// Whether n was given as one number, and whether an origin was given (n and the
    /// origin themselves are in `axes`).
    uniform_n: bool,
    given_origin: bool,
    tilings: usize,
    hash_size: Option<NonZeroUsize>,
    axes: Vec<Axis>,
    tiles_per_tiling: u64,
    num_features: usize,
    /// `shifts[k * d + i]`: tiling k's displacement in dimension i and its last cell.
    shifts: Vec<Shift>,
}

/// One dimension of the grid, in tile units u = (x − origin)·n/span.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    origin: f64,
    n: f64,
    span: f64,
    /// u at lo and hi: states are clamped to [lo_u, hi_u].
    lo_u: f64,
    hi_u: f64,
    /// floor(lo_u): cell numbers count from here.
    base: f64,
    /// Cells per tiling in this dimension.
    divisions: usize,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Shift {
    /// Displacement in tile widths, [0, 1).
    offset: f64,
    /// The cell of the closed upper bound.
    last: u64,
}

impl Axis {
    fn new(
        [lo, hi]: [f32; 2],
        n: usize,
        origin: Option<f32>,
        tilings: usize,
        dim: usize,
    ) -> Result<Self, LearnerError> {
        let (lo, hi) = (lo as f64, hi as f64);
        let span = hi - lo;
        let nf = n as f64;
        let (origin, lo_u, hi_u) = match origin {
            None => (lo, 0.0, nf),
            Some(o) => {
                let o = o as f64;
                (o, (lo - o) * nf / span, (hi - o) * nf / span)
            }
        };
        let base = lo_u.floor();
        // The largest displacement of any tiling in this dimension: frac(k·m/T) peaks
        // at (T − gcd(m, T))/T.
        let t = tilings as u128;
        let g = gcd(2 * dim as u128 + 1, t);
        let max_offset = shift_offset(t - g, t);
        let cells = (hi_u + max_offset).ceil() - base;
        let least = n as f64 + (tilings > 1) as u8 as f64;
        let cells = cells.max(least);
        // Tile numbers must stay exact in f64 (a huge n, or an origin far from the box).
        if !(cells.is_finite() && base.abs() < MAX_CELL && cells < MAX_CELL) {
            return Err(LearnerError::TooLarge(format!(
                "{n} divisions of dimension {dim} with tiling 0 at {origin}: tile numbers \
                 beyond 2^52"
            )));
        }
        Ok(Self {
            origin,
            n: nf,
            span,
            lo_u,
            hi_u,
            base,
            divisions: cells as usize,
        })
    }

    fn shift(&self, k: usize, dim: usize, tilings: usize) -> Shift {
        let num = (k as u128 * (2 * dim as u128 + 1)) % tilings as u128;
        let offset = shift_offset(num, tilings as u128);
        // The closed upper bound belongs to the cell below it when it is an edge.
        let last = (self.hi_u + offset).ceil() - 1.0 - self.base;
        Shift {
            offset,
            last: last as u64,
        }
    }

    #[inline]
    fn coord(&self, s: Shift, x: f32) -> u64 {
        let u = ((x as f64 - self.origin) * self.n / self.span).clamp(self.lo_u, self.hi_u);
        (((u + s.offset).floor() - self.base) as u64).min(s.last)
    }
}

/// Tile numbers (and cell counts) stay below this, so f64 holds them exactly.
const MAX_CELL: f64 = (1u64 << 52) as f64;

fn shift_offset(num: u128, tilings: u128) -> f64 {
    num as f64 / tilings as f64
}

fn gcd(mut a: u128, mut b: u128) -> u128 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// Checks the options shared by [`TileCoding::new`] and [`tile_count`].
fn check_options(
    bounds: &[[f32; 2]],
    n: &Divisions,
    origin: Option<&[f32]>,
    tilings: usize,
    hash_size: Option<usize>,
) -> Result<(), LearnerError> {
    check_bounds(bounds)?;
    let d = bounds.len();
    n.check(d)?;
    if let Some(o) = origin {
        if o.len() != d {
            return Err(LearnerError::BadLayout(format!(
                "{} origin coordinates for {d} dimensions",
                o.len()
            )));
        }
        if let Some(i) = o.iter().position(|v| !v.is_finite()) {
            return Err(LearnerError::BadLayout(format!(
                "origin of dimension {i} is {}; need a finite value",
                o[i]
            )));
        }
    }
    if tilings == 0 {
        return Err(LearnerError::ZeroTilings);
    }
    if hash_size == Some(0) {
        return Err(LearnerError::ZeroHashSize);
    }
    Ok(())
}

/// Tiles per tiling and features per action of a tile coding, computed without building
/// it (no allocation, O(d) time): what [`TileCoding::new`] would report as
/// [`TileCoding::tiles_per_tiling`] and [`TileCoding::num_features`], or its error.
pub fn tile_count(
    bounds: &[[f32; 2]],
    n: &Divisions,
    origin: Option<&[f32]>,
    tilings: usize,
    hash_size: Option<usize>,
) -> Result<(u64, usize), LearnerError> {
    check_options(bounds, n, origin, tilings, hash_size)?;
    let mut tiles = 1u64;
    for (i, &b) in bounds.iter().enumerate() {
        let axis = Axis::new(b, n.get(i), origin.map(|o| o[i]), tilings, i)?;
        tiles = tiles
            .checked_mul(axis.divisions as u64)
            .ok_or_else(|| too_large(tilings, n, bounds.len()))?;
    }
    let features = match hash_size {
        Some(m) => m,
        None => usize::try_from(tiles)
            .ok()
            .and_then(|t| t.checked_mul(tilings))
            .ok_or_else(|| too_large(tilings, n, bounds.len()))?,
    };
    Ok((tiles, features))
}

fn too_large(tilings: usize, n: &Divisions, d: usize) -> LearnerError {
    let grid = match n {
        Divisions::Uniform(n) => format!("{n}^{d}"),
        Divisions::PerDim(n) => format!("{n:?}"),
    };
    LearnerError::TooLarge(format!(
        "{tilings} tilings of a {grid} grid (use hash_size)"
    ))
}

impl TileCoding {
    /// Builds a tile coding with one `n` for every dimension, anchored at the lower
    /// bounds. Errors on empty or invalid bounds, `n == 0`, `tilings == 0`,
    /// `hash_size == Some(0)`, or a grid whose feature count overflows `usize` (use
    /// hashing for those).
    pub fn new(
        bounds: Vec<[f32; 2]>,
        n: usize,
        tilings: usize,
        hash_size: Option<usize>,
    ) -> Result<Self, LearnerError> {
        Self::with_grid(bounds, Divisions::Uniform(n), None, tilings, hash_size)
    }

    /// Builds a tile coding with `n.get(i)` divisions in dimension i and, if given, a tile
    /// boundary of tiling 0 at `origin[i]` (instead of at the lower bound). Errors as
    /// [`Self::new`], on lists that are not one entry per dimension, on an origin so far
    /// from the bounds that tile numbers lose precision, and on a displacement table
    /// (`tilings × d` entries) that cannot be allocated.
    pub fn with_grid(
        bounds: Vec<[f32; 2]>,
        n: Divisions,
        origin: Option<Vec<f32>>,
        tilings: usize,
        hash_size: Option<usize>,
    ) -> Result<Self, LearnerError> {
        let (tiles_per_tiling, num_features) =
            tile_count(&bounds, &n, origin.as_deref(), tilings, hash_size)?;
        let d = bounds.len();
        let axes = (0..d)
            .map(|i| {
                Axis::new(
                    bounds[i],
                    n.get(i),
                    origin.as_ref().map(|o| o[i]),
                    tilings,
                    i,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let table = || {
            LearnerError::TooLarge(format!(
                "{tilings} tilings × {d} dimensions: the displacement table does not fit in \
                 memory"
            ))
        };
        let mut shifts = Vec::new();
        shifts
            .try_reserve_exact(tilings.checked_mul(d).ok_or_else(table)?)
            .map_err(|_| table())?;
        for k in 0..tilings {
            for (i, axis) in axes.iter().enumerate() {
                shifts.push(axis.shift(k, i, tilings));
            }
        }
        Ok(Self {
            bounds,
            uniform_n: matches!(n, Divisions::Uniform(_)),
            given_origin: origin.is_some(),
            tilings,
            hash_size: hash_size.and_then(NonZeroUsize::new),
            axes,
            tiles_per_tiling,
            num_features,
            shifts,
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
    /// Nominal divisions n_i, as given (one number or a list).
    pub fn n(&self) -> Divisions {
        if self.uniform_n {
            Divisions::Uniform(self.axes[0].n as usize)
        } else {
            Divisions::PerDim(self.axes.iter().map(|a| a.n as usize).collect())
        }
    }
    /// The origin, if one was given (otherwise tiling 0 is anchored at the lower bounds).
    pub fn origin(&self) -> Option<Vec<f32>> {
        self.given_origin
            .then(|| self.axes.iter().map(|a| a.origin as f32).collect())
    }
    /// Number of tilings T.
    pub fn tilings(&self) -> usize {
        self.tilings
    }
    /// Hash table size per action, if hashing.
    pub fn hash_size(&self) -> Option<usize> {
        self.hash_size.map(NonZeroUsize::get)
    }
    /// Divisions of dimension `i` used by each tiling: n_i for one tiling anchored at
    /// the lower bound, n_i + 1 for several, more if the origin requires.
    pub fn divisions(&self, i: usize) -> usize {
        self.axes[i].divisions
    }
    /// Tiles per tiling, the product of the divisions.
    pub fn tiles_per_tiling(&self) -> u64 {
        self.tiles_per_tiling
    }
    /// Weights per action: `tilings × tiles_per_tiling`, or the hash size.
    pub fn num_features(&self) -> usize {
        self.num_features
    }
    /// Displacement of tiling `k` in dimension `i`, in tile widths, in [0, 1).
    pub fn offset(&self, k: usize, i: usize) -> f64 {
        self.shifts[k * self.dim() + i].offset
    }

    #[inline]
    fn coord(&self, k: usize, i: usize, x: f32) -> u64 {
        self.axes[i].coord(self.shifts[k * self.axes.len() + i], x)
    }

    /// Per-dimension tile coordinates of `state` in tiling `k` (each in
    /// `0..divisions(i)`), written to `out[..d]`.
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
            stride = stride.wrapping_mul(self.axes[i].divisions as u64);
        }
        index
    }

    /// Feature (weight row) of tile `index` of tiling `k`.
    #[inline]
    pub fn feature(&self, k: usize, index: u64) -> usize {
        match self.hash_size {
            Some(m) => hash_tile(k, index, m.get()),
            None => k * self.tiles_per_tiling as usize + index as usize,
        }
    }

    pub(super) fn encode_into(&self, state: &[f32], out: &mut Vec<usize>) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_follow_odd_integers() {
        let t = TileCoding::new(vec![[0.0, 1.0]; 3], 4, 4, None).unwrap();
        assert_eq!(t.offset(0, 0), 0.0);
        assert_eq!(t.offset(1, 0), 0.25);
        assert_eq!(t.offset(1, 1), 0.75);
        assert_eq!(t.offset(1, 2), 0.25); // 5/4 mod 1
        assert_eq!(t.offset(2, 1), 0.5); // 6/4 mod 1
        assert_eq!(t.divisions(0), 5);
        assert_eq!(t.num_features(), 4 * 125);
    }

    #[test]
    fn largest_offset_is_found_without_the_table() {
        for tilings in 1..40 {
            for dim in 0..6 {
                let t = tilings as u128;
                let g = gcd(2 * dim as u128 + 1, t);
                let from_table = (0..tilings)
                    .map(|k| shift_offset((k as u128 * (2 * dim as u128 + 1)) % t, t))
                    .fold(0.0, f64::max);
                assert_eq!(shift_offset(t - g, t), from_table, "T {tilings}, dim {dim}");
            }
        }
    }

    #[test]
    fn splitmix_known_value() {
        // First output of splitmix64 seeded with 0 (reference implementation).
        assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
    }
}
