//! The linear SARSA(λ) learner: weights, Q-values, action choice and the weight half of
//! an update (the trace half is in [`super::traces`]).
//!
//! See the [module documentation](super) for the update equations.

use std::fmt;

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use super::config::check_alpha;
use super::config::{SarsaConfig, TraceKind};
use super::error::LearnerError;
use super::features::{FeatureLayout, FeatureMap, Phi, PhiRepr};
use super::traces::{decay_increment_dense, SparseTraces, TraceRepr, Traces};

/// Default capacity of sparse (tile-coding) traces, entries.
pub const DEFAULT_TRACE_CAPACITY: usize = 4096;

/// Everything about a learner except its weights: serialisable, for policy files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SarsaMeta {
    /// Hyper-parameters.
    pub config: SarsaConfig,
    /// Feature map description.
    pub features: FeatureLayout,
    /// Number of actions.
    pub n_actions: usize,
    /// Current (possibly bounded) step size.
    pub alpha: f32,
    /// Decisions taken so far (the ε schedule's t − 1).
    pub decisions: u64,
}

/// What one [`Sarsa::update`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateReport {
    /// Q(s, a) before the update.
    pub q: f32,
    /// Q(s′, a′) before the update (0 when terminal).
    pub q_next: f32,
    /// TD error δ = r + γQ(s′, a′) − Q(s, a).
    pub delta: f32,
    /// Step size used (after the adaptive bound, if on).
    pub alpha: f32,
    /// α · e·(γφ′ − φ) with the trace e used by this update. With the adaptive bound on,
    /// |step_bound| ≤ 1 (up to rounding).
    pub step_bound: f32,
}

/// Linear SARSA(λ): Q(s, a) = θ_a·φ(s), one weight block per action.
///
/// Weights are one flat `Vec<f32>` of `num_features × n_actions`, **feature-major**:
/// the weight of feature f for action a is `weights()[f * n_actions + a]`
/// ([`Sarsa::weight_index`]), so the Q-values of all actions at one tile are contiguous.
/// Weights start at 0. Nothing inside depends on threads; the caller fixes the order of
/// updates.
///
/// A clone is bit for bit the original, but copies only the blocks of weights that are
/// not all zero into a fresh zeroed table: the OS commits a zeroed table page by page as
/// it is written, and most tiles of a large layout are never visited, so a clone (a
/// curve evaluation's frozen copy, a warm start for many seeds) costs the memory the
/// learner has touched, not the table's size.
pub struct Sarsa {
    config: SarsaConfig,
    features: FeatureMap,
    n_actions: usize,
    weights: Vec<f32>,
    alpha: f32,
    decisions: u64,
    /// The decision count at the first update whose TD error was not finite, saturated
    /// at `u32::MAX`; 0: none (an update follows a decision, so the count is at least 1).
    diverged_at: u32,
}

/// Weights per block of [`sparse_copy`]: one 4 KiB page.
const COPY_BLOCK: usize = 1024;

/// `w` copied into a fresh zeroed vector, skipping the blocks whose every bit is zero
/// (they already are in the copy; a `-0.0` is copied).
fn sparse_copy(w: &[f32]) -> Vec<f32> {
    let mut out = vec![0.0f32; w.len()];
    for (dst, src) in out.chunks_mut(COPY_BLOCK).zip(w.chunks(COPY_BLOCK)) {
        if src.iter().any(|x| x.to_bits() != 0) {
            dst.copy_from_slice(src);
        }
    }
    out
}

impl Clone for Sarsa {
    fn clone(&self) -> Self {
        Self {
            config: self.config.clone(),
            features: self.features.clone(),
            n_actions: self.n_actions,
            weights: sparse_copy(&self.weights),
            alpha: self.alpha,
            decisions: self.decisions,
            diverged_at: self.diverged_at,
        }
    }
}

impl fmt::Debug for Sarsa {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Sarsa")
            .field("config", &self.config)
            .field("features", &self.features.layout())
            .field("n_actions", &self.n_actions)
            .field("weights", &format_args!("[f32; {}]", self.weights.len()))
            .field("alpha", &self.alpha)
            .field("decisions", &self.decisions)
            .finish()
    }
}

impl Sarsa {
    /// A fresh learner: weights 0, α = `config.alpha`, no decisions. Allocates
    /// `num_features × n_actions` zeroed weights (lazily committed by the OS). Errors on
    /// an invalid config, `n_actions == 0` or a weight table larger than an allocation
    /// can be (`isize::MAX` bytes); bounding it by the memory at hand is the caller's
    /// job ([`super::FeatureLayout::num_features`] counts without allocating).
    pub fn new(
        config: SarsaConfig,
        features: FeatureMap,
        n_actions: usize,
    ) -> Result<Self, LearnerError> {
        let len = Self::check(&config, &features, n_actions)?;
        let alpha = config.alpha;
        Ok(Self {
            config,
            features,
            n_actions,
            weights: vec![0.0; len],
            alpha,
            decisions: 0,
            diverged_at: 0,
        })
    }

    /// Rebuilds a saved learner from its metadata and weights (layout as [`Self::weights`]).
    pub fn from_parts(meta: SarsaMeta, weights: Vec<f32>) -> Result<Self, LearnerError> {
        let features = FeatureMap::from_layout(&meta.features)?;
        let len = Self::check(&meta.config, &features, meta.n_actions)?;
        if weights.len() != len {
            return Err(LearnerError::WeightLength {
                expected: len,
                got: weights.len(),
            });
        }
        check_alpha(meta.alpha)?;
        Ok(Self {
            config: meta.config,
            features,
            n_actions: meta.n_actions,
            weights,
            alpha: meta.alpha,
            decisions: meta.decisions,
            diverged_at: 0,
        })
    }

    fn check(
        config: &SarsaConfig,
        features: &FeatureMap,
        n_actions: usize,
    ) -> Result<usize, LearnerError> {
        config.validate()?;
        if n_actions == 0 {
            return Err(LearnerError::NoActions);
        }
        weight_count(features.num_features(), n_actions)
    }

    /// Metadata for saving (everything but the weights).
    pub fn meta(&self) -> SarsaMeta {
        SarsaMeta {
            config: self.config.clone(),
            features: self.features.layout(),
            n_actions: self.n_actions,
            alpha: self.alpha,
            decisions: self.decisions,
        }
    }

    /// Hyper-parameters.
    pub fn config(&self) -> &SarsaConfig {
        &self.config
    }
    /// The feature map.
    pub fn features(&self) -> &FeatureMap {
        &self.features
    }
    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }
    /// Features per action, F.
    pub fn num_features(&self) -> usize {
        self.features.num_features()
    }
    /// All weights, feature-major (`[f * n_actions + a]`).
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }
    /// All weights, mutable.
    pub fn weights_mut(&mut self) -> &mut [f32] {
        &mut self.weights
    }
    /// Position of feature `f`'s weight for action `a` in [`Self::weights`].
    pub fn weight_index(&self, f: usize, a: usize) -> usize {
        f * self.n_actions + a
    }
    /// Current step size.
    pub fn alpha(&self) -> f32 {
        self.alpha
    }
    /// Overrides the current step size (e.g. when loading). Refuses α that is not finite
    /// and > 0, leaving the step size as it was.
    pub fn set_alpha(&mut self, alpha: f32) -> Result<(), LearnerError> {
        check_alpha(alpha)?;
        self.alpha = alpha;
        Ok(())
    }
    /// Decisions taken so far by [`Self::choose`].
    pub fn decisions(&self) -> u64 {
        self.decisions
    }
    /// Overrides the decision count (e.g. when loading).
    pub fn set_decisions(&mut self, decisions: u64) {
        self.decisions = decisions;
    }
    /// A feature buffer for this learner's map.
    pub fn new_phi(&self) -> Phi {
        self.features.new_phi()
    }

    /// The fixed part of Q(·, a): −default_prior for every action but 0.
    fn bias(&self, a: usize) -> f32 {
        if a == 0 {
            0.0
        } else {
            -self.config.default_prior
        }
    }

    /// Q-values of actions `a0 .. a0 + out.len()`.
    fn q_range(&self, phi: &Phi, a0: usize, out: &mut [f32]) {
        let na = self.n_actions;
        let len = out.len();
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.bias(a0 + k);
        }
        match phi.repr() {
            PhiRepr::Sparse(active) => {
                for &f in active {
                    let row = &self.weights[f * na + a0..f * na + a0 + len];
                    for (o, &w) in out.iter_mut().zip(row) {
                        *o += w;
                    }
                }
            }
            PhiRepr::Dense { values, .. } => {
                for (f, &p) in values.iter().enumerate() {
                    if p == 0.0 {
                        continue;
                    }
                    let row = &self.weights[f * na + a0..f * na + a0 + len];
                    for (o, &w) in out.iter_mut().zip(row) {
                        *o += p * w;
                    }
                }
            }
        }
    }

    /// Q(s, a) = θ_a·φ(s) (− default_prior for a ≠ 0).
    pub fn q(&self, phi: &Phi, a: usize) -> f32 {
        assert!(a < self.n_actions, "action {a} out of range");
        let mut out = [0.0];
        self.q_range(phi, a, &mut out);
        out[0]
    }

    /// Q(s, ·) for every action into `out` (length `n_actions`).
    pub fn q_all(&self, phi: &Phi, out: &mut [f32]) {
        assert_eq!(out.len(), self.n_actions, "q_all buffer length");
        self.q_range(phi, 0, out);
    }

    /// argmax_a Q(s, a), ties to the lowest action index (an untrained learner picks 0).
    /// Does not allocate.
    pub fn greedy(&self, phi: &Phi) -> usize {
        const CHUNK: usize = 32;
        let mut buf = [0.0f32; CHUNK];
        let (mut best, mut best_q) = (0, f32::NEG_INFINITY);
        for a0 in (0..self.n_actions).step_by(CHUNK) {
            let len = (self.n_actions - a0).min(CHUNK);
            self.q_range(phi, a0, &mut buf[..len]);
            for (k, &q) in buf[..len].iter().enumerate() {
                if q > best_q {
                    best_q = q;
                    best = a0 + k;
                }
            }
        }
        best
    }

    /// ε that the next [`Self::choose`] will use: the schedule at t = decisions + 1.
    pub fn epsilon(&self) -> f32 {
        self.config.epsilon.at(self.decisions + 1)
    }

    /// ε-greedy choice. Increments the decision count t (1-based) and uses ε(t): draws
    /// u ~ U[0, 1) and, if u < ε, an action uniform over all actions; otherwise
    /// [`Self::greedy`]. So with ε = 1/t the first decision is random. At ε = 0 it is
    /// [`Self::greedy`] and draws nothing from `rng`.
    pub fn choose<R: Rng + ?Sized>(&mut self, phi: &Phi, rng: &mut R) -> usize {
        self.decisions += 1;
        let eps = self.config.epsilon.at(self.decisions);
        if eps <= 0.0 {
            return self.greedy(phi);
        }
        let u: f32 = rng.random();
        if u < eps {
            rng.random_range(0..self.n_actions)
        } else {
            self.greedy(phi)
        }
    }

    /// Fresh traces for one environment, [`DEFAULT_TRACE_CAPACITY`] entries if sparse.
    pub fn new_traces(&self) -> Traces {
        self.new_traces_with_capacity(DEFAULT_TRACE_CAPACITY)
    }

    /// Fresh traces; `capacity` bounds sparse (tile) traces and is raised to at least the
    /// number of tilings. Dense (RBF) traces hold every weight and ignore it.
    pub fn new_traces_with_capacity(&self, capacity: usize) -> Traces {
        match &self.features {
            FeatureMap::Tiles(t) => {
                let active = t.tilings();
                Traces::sparse(capacity.max(active), active, self.weights.len())
            }
            FeatureMap::Rbf(_) => Traces::dense(self.weights.len()),
        }
    }

    /// Clears `tr` for a new episode (traces 0, Q_old 0).
    pub fn start_episode(&self, tr: &mut Traces) {
        tr.clear();
    }

    /// One SARSA(λ) step for the transition (s, a, r, s′, a′) of the environment owning
    /// `tr`: `phi` = φ(s); `next = Some((φ(s′), a′))`, or `None` when s′ is terminal
    /// (target r; the traces are then cleared). Pass `Some` for a time-limit truncation
    /// and call [`Self::start_episode`] afterwards. Does not allocate.
    ///
    /// Panics if an action is out of range or `tr`/`phi` belong to another learner kind.
    pub fn update(
        &mut self,
        tr: &mut Traces,
        phi: &Phi,
        a: usize,
        reward: f32,
        next: Option<(&Phi, usize)>,
    ) -> UpdateReport {
        assert!(a < self.n_actions, "action {a} out of range");
        if let Some((_, an)) = next {
            assert!(an < self.n_actions, "next action {an} out of range");
        }
        assert_eq!(
            tr.weights_len,
            self.weights.len(),
            "traces of another learner"
        );
        let report = match (&mut tr.repr, phi.repr()) {
            (TraceRepr::Sparse(st), PhiRepr::Sparse(active)) => {
                let next = next.map(|(p, an)| (p.active().expect("next Phi must be sparse"), an));
                self.update_sparse(st, &mut tr.q_old, active, a, reward, next)
            }
            (TraceRepr::Dense { e, dirty }, PhiRepr::Dense { values, .. }) => {
                let next = next.map(|(p, an)| (p.values().expect("next Phi must be dense"), an));
                *dirty = true;
                self.update_dense(e, &mut tr.q_old, values, a, reward, next)
            }
            _ => panic!("Phi and Traces of different feature kinds"),
        };
        if next.is_none() {
            tr.clear();
        }
        report
    }

    /// (γ, γλ) of this learner.
    fn discounts(&self) -> (f32, f32) {
        let gamma = self.config.gamma;
        (gamma, gamma * self.config.lambda)
    }

    /// The biases of a and a′ (0 for a terminal s′).
    fn biases<T>(&self, a: usize, next: Option<(T, usize)>) -> (f32, f32) {
        (self.bias(a), next.map_or(0.0, |(_, an)| self.bias(an)))
    }

    /// Remembers the first update whose TD error `delta` is not finite: the weights
    /// have grown without bound (one branch an update; [`Self::diverged_at`]).
    fn note_divergence(&mut self, delta: f32) {
        if !delta.is_finite() && self.diverged_at == 0 {
            self.diverged_at = u32::try_from(self.decisions.max(1)).unwrap_or(u32::MAX);
        }
    }

    /// The decision count (t, at most `u32::MAX`) at the first update whose TD error was
    /// not finite, if any since this learner was made or loaded: the learner diverged there, and its
    /// weights are no longer a policy ([`crate::train::save_policy`] refuses them).
    pub fn diverged_at(&self) -> Option<u64> {
        (self.diverged_at > 0).then_some(u64::from(self.diverged_at))
    }

    /// The step size after the adaptive bound for e·(γx′ − x) = `dot`.
    fn bound_alpha(&mut self, dot: f32) -> f32 {
        if self.config.adaptive_step && dot != 0.0 {
            self.alpha = self.alpha.min(1.0 / dot.abs());
        }
        self.alpha
    }

    /// 1 − αγλ e_{t−1}·x, the dutch trace increment (used by true online traces only).
    fn dutch_increment(&self, gl: f32, ex_old: f32) -> f32 {
        1.0 - self.alpha * gl * ex_old
    }

    /// The multiplier of e in θ ← θ + step·e, with α after the bound.
    fn trace_step(&self, alpha: f32, delta: f32, q: f32, q_old: f32) -> f32 {
        match self.config.traces {
            TraceKind::TrueOnline => alpha * (delta + q - q_old),
            _ => alpha * delta,
        }
    }

    fn update_sparse(
        &mut self,
        st: &mut SparseTraces,
        q_old: &mut f32,
        active: &[usize],
        a: usize,
        reward: f32,
        next: Option<(&[usize], usize)>,
    ) -> UpdateReport {
        let (gamma, gl) = self.discounts();
        st.set_pair(active, a, next, self.n_actions);
        let (b, b_next) = self.biases(a, next);
        let w = &self.weights;
        let q: f32 = b + st.x.iter().map(|&i| w[i]).sum::<f32>();
        let q_next: f32 = b_next + st.xn.iter().map(|&i| w[i]).sum::<f32>();
        let delta = reward + gamma * q_next - q;
        self.note_divergence(delta);

        let sums = st.decay(gl, self.config.trace_prune);
        let dutch_inc = self.dutch_increment(gl, sums.ex_old);
        let dot = st.increment(self.config.traces, dutch_inc, gamma, sums);
        let alpha = self.bound_alpha(dot);

        // θ ← θ + step·e (+ the true-online correction along x).
        let step = self.trace_step(alpha, delta, q, *q_old);
        let w = &mut self.weights;
        for (i, v) in st.entries() {
            w[i] += step * v;
        }
        if self.config.traces == TraceKind::TrueOnline {
            let c = alpha * (q - *q_old);
            for &i in &st.x {
                w[i] -= c;
            }
            *q_old = q_next;
        }
        UpdateReport {
            q,
            q_next,
            delta,
            alpha,
            step_bound: alpha * dot,
        }
    }

    fn update_dense(
        &mut self,
        e: &mut [f32],
        q_old: &mut f32,
        phi: &[f32],
        a: usize,
        reward: f32,
        next: Option<(&[f32], usize)>,
    ) -> UpdateReport {
        let na = self.n_actions;
        let (gamma, gl) = self.discounts();
        let kind = self.config.traces;
        let (b, b_next) = self.biases(a, next);
        let dot_block = |v: &[f32], b: usize, src: &[f32]| -> f32 {
            v.iter()
                .enumerate()
                .map(|(f, &p)| p * src[f * na + b])
                .sum()
        };
        let w = &self.weights;
        let q = b + dot_block(phi, a, w);
        let q_next = next.map_or(0.0, |(pn, an)| b_next + dot_block(pn, an, w));
        let delta = reward + gamma * q_next - q;
        self.note_divergence(delta);
        let dutch_inc = if kind == TraceKind::TrueOnline {
            self.dutch_increment(gl, dot_block(phi, a, e))
        } else {
            0.0
        };

        let dot = decay_increment_dense(e, phi, a, next, na, kind, (gamma, gl), dutch_inc);
        let alpha = self.bound_alpha(dot);

        let step = self.trace_step(alpha, delta, q, *q_old);
        let w = &mut self.weights;
        for (wi, &ei) in w.iter_mut().zip(e.iter()) {
            *wi += step * ei;
        }
        if kind == TraceKind::TrueOnline {
            let c = alpha * (q - *q_old);
            for (f, &p) in phi.iter().enumerate() {
                w[f * na + a] -= c * p;
            }
            *q_old = q_next;
        }
        UpdateReport {
            q,
            q_next,
            delta,
            alpha,
            step_bound: alpha * dot,
        }
    }
}

/// `num_features × n_actions`, refused when the product or its size in bytes overflows.
pub(crate) fn weight_count(num_features: usize, n_actions: usize) -> Result<usize, LearnerError> {
    num_features
        .checked_mul(n_actions)
        .filter(|&len| len <= isize::MAX as usize / std::mem::size_of::<f32>())
        .ok_or_else(|| {
            LearnerError::TooLarge(format!(
                "{num_features} features × {n_actions} actions do not fit in memory"
            ))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn learner(kind: TraceKind, tilings: usize) -> Sarsa {
        let cfg = SarsaConfig {
            traces: kind,
            ..SarsaConfig::default()
        };
        let fm = FeatureMap::tiles(vec![[0.0, 1.0]; 2], 4, tilings, None).unwrap();
        Sarsa::new(cfg, fm, 3).unwrap()
    }

    #[test]
    fn a_clone_is_bit_for_bit_the_learner_though_it_skips_zero_blocks() {
        // 8 tilings of 10³ tiles × 27 actions = 216 000 weights: 211 blocks.
        let fm = FeatureMap::tiles(vec![[0.0, 1.0]; 3], 9, 8, None).unwrap();
        let mut l = Sarsa::new(SarsaConfig::default(), fm, 27).unwrap();
        let n = l.weights.len();
        assert!(n > 3 * COPY_BLOCK, "{n} weights");
        l.weights[5] = 1.5;
        l.weights[COPY_BLOCK + 7] = -0.0; // a block whose only non-zero bits are a sign
        l.weights[n - 1] = f32::MIN_POSITIVE;
        l.decisions = 12;
        l.diverged_at = 3;
        let c = l.clone();
        let bits = |w: &[f32]| w.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&c.weights), bits(&l.weights));
        assert_eq!(c.weights[COPY_BLOCK + 7].to_bits(), (-0.0f32).to_bits());
        assert_eq!((c.decisions, c.diverged_at, c.alpha), (12, 3, l.alpha));
        assert_eq!(c.meta(), l.meta());
    }

    #[test]
    fn first_accumulating_step_matches_hand_computation() {
        let mut l = learner(TraceKind::Accumulating, 1);
        let mut tr = l.new_traces();
        let (mut p, mut pn) = (l.new_phi(), l.new_phi());
        l.features().encode(&[0.1, 0.1], &mut p);
        l.features().encode(&[0.6, 0.1], &mut pn);
        // e = x; e·(γx′ − x) = −1 (x′ disjoint) → α stays 1; θ_x += 1·(−1).
        let rep = l.update(&mut tr, &p, 0, -1.0, Some((&pn, 0)));
        assert_eq!(rep.delta, -1.0);
        assert_eq!(rep.alpha, 1.0);
        assert_eq!(l.q(&p, 0), -1.0);
        assert_eq!(tr.get(l.weight_index(0, 0)), 1.0);
        // Second step: e decays to γλ and x′ gets 1.
        let rep = l.update(&mut tr, &pn, 0, -1.0, None);
        assert!((rep.delta - -1.0).abs() < 1e-6);
        assert!(tr.is_empty(), "terminal clears traces");
    }

    #[test]
    fn a_non_finite_td_error_marks_where_the_learner_diverged() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut l = learner(TraceKind::Accumulating, 1);
        let mut tr = l.new_traces();
        let (mut p, mut pn) = (l.new_phi(), l.new_phi());
        l.features().encode(&[0.1, 0.1], &mut p);
        l.features().encode(&[0.6, 0.1], &mut pn);
        l.choose(&p, &mut rng);
        l.update(&mut tr, &p, 0, -1.0, Some((&pn, 0)));
        assert_eq!(l.diverged_at(), None, "a finite update");
        l.choose(&pn, &mut rng);
        l.update(&mut tr, &pn, 0, f32::INFINITY, Some((&p, 0)));
        assert_eq!(l.diverged_at(), Some(2));
        // The first divergence is kept.
        l.choose(&p, &mut rng);
        l.update(&mut tr, &p, 0, f32::NAN, None);
        assert_eq!(l.diverged_at(), Some(2));
    }

    #[test]
    fn same_tile_step_bounds_alpha() {
        // Staying in the same tile with the same action: e·(γx − x) = (γ − 1)·1, so
        // α stays; with 4 tilings a fresh trace gives |γ·0 − 4| → α = 1/4.
        let mut l = learner(TraceKind::Replacing, 4);
        let mut tr = l.new_traces();
        let (mut p, mut pn) = (l.new_phi(), l.new_phi());
        l.features().encode(&[0.1, 0.1], &mut p);
        l.features().encode(&[0.9, 0.9], &mut pn);
        let rep = l.update(&mut tr, &p, 1, 1.0, Some((&pn, 2)));
        assert!((rep.alpha - 0.25).abs() < 1e-7);
        assert!(
            (l.q(&p, 1) - 1.0).abs() < 1e-6,
            "one step fits the target exactly"
        );
    }

    #[test]
    fn eviction_keeps_capacity() {
        let cfg = SarsaConfig {
            gamma: 1.0,
            lambda: 1.0,
            ..SarsaConfig::default()
        };
        let fm = FeatureMap::tiles(vec![[0.0, 100.0]], 100, 1, None).unwrap();
        let mut l = Sarsa::new(cfg, fm, 1).unwrap();
        let mut tr = l.new_traces_with_capacity(8);
        let (mut p, mut pn) = (l.new_phi(), l.new_phi());
        for s in 0..50 {
            l.features().encode(&[s as f32 + 0.5], &mut p);
            l.features().encode(&[s as f32 + 1.5], &mut pn);
            l.update(&mut tr, &p, 0, 0.0, Some((&pn, 0)));
            assert!(tr.len() <= 8);
        }
        assert_eq!(tr.len(), 8);
    }
}
