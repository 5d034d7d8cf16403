//! Gaussian radial basis functions on a grid over a box: dense features.

use super::error::LearnerError;
use super::features::check_bounds;

/// Features of an RBF map of `n` centres per dimension over `bounds`, computed without
/// building it: what [`Rbf::new`] would report as [`Rbf::num_features`], or its error.
/// The map holds one f32 per feature in every feature buffer, so n^d must fit in an
/// allocation (`isize::MAX` bytes) as well as in `usize`.
pub fn rbf_count(bounds: &[[f32; 2]], n: usize) -> Result<usize, LearnerError> {
    check_bounds(bounds)?;
    if n == 0 {
        return Err(LearnerError::ZeroDivisions);
    }
    let d = bounds.len();
    let max = isize::MAX as usize / std::mem::size_of::<f32>();
    u32::try_from(d)
        .ok()
        .and_then(|d| n.checked_pow(d))
        .filter(|&f| f <= max && n.checked_mul(d).is_some_and(|s| s <= max / 2))
        .ok_or_else(|| LearnerError::TooLarge(format!("{n}^{d} RBF centres")))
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
    /// Builds an RBF map. Errors on empty or invalid bounds, `n == 0`, or n^d values
    /// larger than an allocation can be (`isize::MAX` bytes).
    pub fn new(bounds: Vec<[f32; 2]>, n: usize) -> Result<Self, LearnerError> {
        let num_features = rbf_count(&bounds, n)?;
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

    pub(super) fn encode_into(&self, state: &[f32], values: &mut [f32], scratch: &mut [f64]) {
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

#[cfg(test)]
mod tests {
    use super::super::features::FeatureMap;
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
}
