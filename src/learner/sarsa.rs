//! The linear SARSA(λ) learner, its configuration and its per-episode eligibility traces.
//!
//! See the [module documentation](super) for the update equations.

use std::fmt;

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use super::features::{FeatureLayout, FeatureMap, Phi, PhiRepr};
use super::{Epsilon, LearnerError, TraceKind};

/// Default capacity of sparse (tile-coding) traces, entries.
pub const DEFAULT_TRACE_CAPACITY: usize = 4096;

/// Sparse trace entries whose magnitude falls below this after decay are dropped.
pub const TRACE_PRUNE: f32 = 1e-4;

/// Learner hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SarsaConfig {
    /// Discount γ ∈ [0, 1].
    pub gamma: f32,
    /// Trace decay λ ∈ [0, 1].
    pub lambda: f32,
    /// Initial (or fixed) step size α > 0.
    pub alpha: f32,
    /// Bound α by the Dabney–Barto (2012) rule at every update.
    pub adaptive_step: bool,
    /// Eligibility trace kind.
    pub traces: TraceKind,
    /// Exploration schedule.
    pub epsilon: Epsilon,
    /// Prior for the default action 0: every other action's Q-value is offset by −prior
    /// (a fixed bias outside the weights, so Q(s, a) = θ_a·φ(s) − prior·[a ≠ 0]). With
    /// weights at 0 the learner then keeps action 0 until its learned value falls
    /// `prior` below an alternative's. 0 (the default) is plain SARSA(λ).
    #[serde(default)]
    pub default_prior: f32,
}

impl Default for SarsaConfig {
    /// The reference defaults: γ = 0.99, λ = 0.9, α = 1 with the adaptive bound,
    /// accumulating traces, ε = 1/t.
    fn default() -> Self {
        Self {
            gamma: 0.99,
            lambda: 0.9,
            alpha: 1.0,
            adaptive_step: true,
            traces: TraceKind::Accumulating,
            epsilon: Epsilon::InverseT,
            default_prior: 0.0,
        }
    }
}

impl SarsaConfig {
    /// A configuration from all its fields.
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
            default_prior: 0.0,
        }
    }

    /// The same configuration with [`Self::default_prior`] set.
    pub fn with_default_prior(mut self, prior: f32) -> Self {
        self.default_prior = prior;
        self
    }

    /// Checks γ, λ ∈ [0, 1], α finite and > 0, and ε values in [0, 1].
    pub fn validate(&self) -> Result<(), LearnerError> {
        let unit = |x: f32| (0.0..=1.0).contains(&x);
        if !unit(self.gamma) {
            return Err(LearnerError::BadConfig(format!(
                "gamma {} ∉ [0, 1]",
                self.gamma
            )));
        }
        if !unit(self.lambda) {
            return Err(LearnerError::BadConfig(format!(
                "lambda {} ∉ [0, 1]",
                self.lambda
            )));
        }
        if !(self.alpha.is_finite() && self.alpha > 0.0) {
            return Err(LearnerError::BadConfig(format!(
                "alpha {} must be finite and > 0",
                self.alpha
            )));
        }
        if !(self.default_prior.is_finite() && self.default_prior >= 0.0) {
            return Err(LearnerError::BadConfig(format!(
                "default_prior {} must be finite and ≥ 0",
                self.default_prior
            )));
        }
        let ok = match self.epsilon {
            Epsilon::InverseT => true,
            Epsilon::Constant(e) => unit(e),
            Epsilon::Linear { start, end, .. } => unit(start) && unit(end),
        };
        if !ok {
            return Err(LearnerError::BadConfig(format!(
                "epsilon {:?} outside [0, 1]",
                self.epsilon
            )));
        }
        Ok(())
    }
}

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
#[derive(Clone)]
pub struct Sarsa {
    config: SarsaConfig,
    features: FeatureMap,
    n_actions: usize,
    weights: Vec<f32>,
    alpha: f32,
    decisions: u64,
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

const NONE: usize = usize::MAX;

impl Sarsa {
    /// A fresh learner: weights 0, α = `config.alpha`, no decisions. Allocates
    /// `num_features × n_actions` zeroed weights (lazily committed by the OS). Errors on
    /// an invalid config, `n_actions == 0` or a weight count overflowing `usize`.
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
        if !(meta.alpha.is_finite() && meta.alpha > 0.0) {
            return Err(LearnerError::BadConfig(format!(
                "alpha {} must be finite and > 0",
                meta.alpha
            )));
        }
        Ok(Self {
            config: meta.config,
            features,
            n_actions: meta.n_actions,
            weights,
            alpha: meta.alpha,
            decisions: meta.decisions,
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
        features
            .num_features()
            .checked_mul(n_actions)
            .ok_or_else(|| {
                LearnerError::TooLarge(format!(
                    "{} features × {n_actions} actions",
                    features.num_features()
                ))
            })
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
    /// Overrides the current step size (e.g. when loading).
    pub fn set_alpha(&mut self, alpha: f32) {
        self.alpha = alpha;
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
    /// [`Self::greedy`]. So with ε = 1/t the first decision is random.
    pub fn choose<R: Rng + ?Sized>(&mut self, phi: &Phi, rng: &mut R) -> usize {
        self.decisions += 1;
        let eps = self.config.epsilon.at(self.decisions);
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
        let repr = match &self.features {
            FeatureMap::Tiles(t) => {
                let active = t.tilings();
                let cap = capacity.max(active);
                TraceRepr::Sparse(SparseTraces {
                    idx: Vec::with_capacity(cap),
                    val: Vec::with_capacity(cap),
                    cap,
                    x: Vec::with_capacity(active),
                    xn: Vec::with_capacity(active),
                    slot: Vec::with_capacity(active),
                })
            }
            FeatureMap::Rbf(_) => TraceRepr::Dense {
                e: vec![0.0; self.weights.len()],
                dirty: false,
            },
        };
        Traces {
            repr,
            q_old: 0.0,
            weights_len: self.weights.len(),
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

    fn bound_alpha(&mut self, dot: f32) -> f32 {
        if self.config.adaptive_step && dot != 0.0 {
            self.alpha = self.alpha.min(1.0 / dot.abs());
        }
        self.alpha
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
        let na = self.n_actions;
        let gamma = self.config.gamma;
        let gl = gamma * self.config.lambda;
        let kind = self.config.traces;

        // x = φ(s, a) and x′ = φ(s′, a′) as sorted weight indices.
        st.x.clear();
        st.x.extend(active.iter().map(|&f| f * na + a));
        st.xn.clear();
        if let Some((next_active, an)) = next {
            st.xn.extend(next_active.iter().map(|&f| f * na + an));
        }
        let (b, b_next) = (self.bias(a), next.map_or(0.0, |(_, an)| self.bias(an)));
        let w = &self.weights;
        let q: f32 = b + st.x.iter().map(|&i| w[i]).sum::<f32>();
        let q_next: f32 = b_next + st.xn.iter().map(|&i| w[i]).sum::<f32>();
        let delta = reward + gamma * q_next - q;

        // Pass 1: decay by γλ, prune, locate x's entries; collect e_{t−1}·x and the part
        // of e_t·x′ outside x.
        // One-word filters (bit id mod 64) skip most membership searches.
        let bit = |id: usize| 1u64 << (id & 63);
        let mask_x = st.x.iter().fold(0, |m, &i| m | bit(i));
        let mask_xn = st.xn.iter().fold(0, |m, &i| m | bit(i));
        st.slot.clear();
        st.slot.resize(st.x.len(), NONE);
        let mut ex_old = 0.0f32;
        let mut exn_rest = 0.0f32;
        let mut keep = 0;
        for r in 0..st.idx.len() {
            let id = st.idx[r];
            let old = st.val[r];
            let v = old * gl;
            let in_x = if mask_x & bit(id) != 0 {
                st.x.binary_search(&id).ok()
            } else {
                None
            };
            if let Some(j) = in_x {
                ex_old += old;
                st.slot[j] = keep;
            } else if v.abs() < TRACE_PRUNE {
                continue;
            } else if mask_xn & bit(id) != 0 && st.xn.binary_search(&id).is_ok() {
                exn_rest += v;
            }
            st.idx[keep] = id;
            st.val[keep] = v;
            keep += 1;
        }
        st.idx.truncate(keep);
        st.val.truncate(keep);

        // Increment along x.
        let dutch_inc = 1.0 - self.alpha * gl * ex_old;
        for j in 0..st.x.len() {
            let s = if st.slot[j] == NONE {
                st.insert(j, &mut exn_rest)
            } else {
                st.slot[j]
            };
            st.slot[j] = s;
            let cur = st.val[s];
            st.val[s] = match kind {
                TraceKind::Accumulating => cur + 1.0,
                TraceKind::Replacing => cur.max(1.0),
                TraceKind::Dutch => cur + dutch_inc,
            };
        }

        // e_t·(γx′ − x) and the adaptive bound.
        let (mut ex, mut exn_in_x) = (0.0f32, 0.0f32);
        for (&i, &s) in st.x.iter().zip(&st.slot) {
            let v = st.val[s];
            ex += v;
            if st.xn.binary_search(&i).is_ok() {
                exn_in_x += v;
            }
        }
        let dot = gamma * (exn_rest + exn_in_x) - ex;
        let alpha = self.bound_alpha(dot);

        // Pass 2: θ ← θ + step·e (+ the dutch correction along x).
        let w = &mut self.weights;
        let step = match kind {
            TraceKind::Dutch => alpha * (delta + q - *q_old),
            _ => alpha * delta,
        };
        for (&i, &v) in st.idx.iter().zip(&st.val) {
            w[i] += step * v;
        }
        if kind == TraceKind::Dutch {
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
        let gamma = self.config.gamma;
        let gl = gamma * self.config.lambda;
        let kind = self.config.traces;
        let (b, b_next) = (self.bias(a), next.map_or(0.0, |(_, an)| self.bias(an)));
        let w = &self.weights;
        let dot_block = |v: &[f32], b: usize, src: &[f32]| -> f32 {
            v.iter()
                .enumerate()
                .map(|(f, &p)| p * src[f * na + b])
                .sum()
        };
        let q = b + dot_block(phi, a, w);
        let q_next = next.map_or(0.0, |(pn, an)| b_next + dot_block(pn, an, w));
        let delta = reward + gamma * q_next - q;
        let dutch_inc = if kind == TraceKind::Dutch {
            1.0 - self.alpha * gl * dot_block(phi, a, e)
        } else {
            0.0
        };

        // e ← γλe + increment along x, accumulating e·(γx′ − x).
        let mut dot = 0.0f32;
        for (f, block) in e.chunks_exact_mut(na).enumerate() {
            for v in block.iter_mut() {
                *v *= gl;
            }
            let p = phi[f];
            block[a] = match kind {
                TraceKind::Accumulating => block[a] + p,
                TraceKind::Replacing => block[a].max(p),
                TraceKind::Dutch => block[a] + dutch_inc * p,
            };
            dot -= p * block[a];
            if let Some((pn, an)) = next {
                dot += gamma * pn[f] * block[an];
            }
        }
        let alpha = self.bound_alpha(dot);

        let w = &mut self.weights;
        let step = match kind {
            TraceKind::Dutch => alpha * (delta + q - *q_old),
            _ => alpha * delta,
        };
        for (wi, &ei) in w.iter_mut().zip(e.iter()) {
            *wi += step * ei;
        }
        if kind == TraceKind::Dutch {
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

/// Eligibility traces of one environment's current episode (plus Q_old for dutch
/// traces), separate from the shared weights. Create with [`Sarsa::new_traces`]; all
/// storage is allocated then.
///
/// * Tiles: a bounded list of (weight index, value) entries. Each update decays every
///   entry by γλ and drops those with |value| < [`TRACE_PRUNE`]; when a new entry is
///   needed and the list is full, the entry of smallest |value| (not among this step's
///   active features) is overwritten. Cost per update is linear in the list length.
/// * RBFs: a dense vector over all weights, same layout as the weights.
#[derive(Debug, Clone)]
pub struct Traces {
    repr: TraceRepr,
    q_old: f32,
    weights_len: usize,
}

#[derive(Debug, Clone)]
enum TraceRepr {
    Sparse(SparseTraces),
    Dense { e: Vec<f32>, dirty: bool },
}

#[derive(Debug, Clone)]
struct SparseTraces {
    idx: Vec<usize>,
    val: Vec<f32>,
    cap: usize,
    /// Scratch: this step's x and x′ weight indices, and x's entry positions.
    x: Vec<usize>,
    xn: Vec<usize>,
    slot: Vec<usize>,
}

impl SparseTraces {
    /// Adds an entry of value 0 for `x[j]`, evicting if full; returns its position.
    fn insert(&mut self, j: usize, exn_rest: &mut f32) -> usize {
        let id = self.x[j];
        if self.idx.len() < self.cap {
            self.idx.push(id);
            self.val.push(0.0);
            return self.idx.len() - 1;
        }
        let mut victim = NONE;
        let mut smallest = f32::INFINITY;
        for (r, (&i, &v)) in self.idx.iter().zip(&self.val).enumerate() {
            if v.abs() < smallest && self.x.binary_search(&i).is_err() {
                smallest = v.abs();
                victim = r;
            }
        }
        debug_assert!(victim != NONE, "capacity below active feature count");
        if self.xn.binary_search(&self.idx[victim]).is_ok() {
            *exn_rest -= self.val[victim];
        }
        self.idx[victim] = id;
        self.val[victim] = 0.0;
        victim
    }
}

impl Traces {
    /// Resets to the start of an episode: every trace 0, Q_old 0.
    pub fn clear(&mut self) {
        self.q_old = 0.0;
        match &mut self.repr {
            TraceRepr::Sparse(st) => {
                st.idx.clear();
                st.val.clear();
            }
            TraceRepr::Dense { e, dirty } => {
                if *dirty {
                    e.fill(0.0);
                    *dirty = false;
                }
            }
        }
    }

    /// Whether these are sparse (tile) traces.
    pub fn is_sparse(&self) -> bool {
        matches!(self.repr, TraceRepr::Sparse(_))
    }

    /// Stored entries: the list length for sparse traces, the non-zero count for dense.
    pub fn len(&self) -> usize {
        match &self.repr {
            TraceRepr::Sparse(st) => st.idx.len(),
            TraceRepr::Dense { e, .. } => e.iter().filter(|&&v| v != 0.0).count(),
        }
    }

    /// Whether every trace is 0.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Maximum entries of sparse traces (`None` for dense).
    pub fn capacity(&self) -> Option<usize> {
        match &self.repr {
            TraceRepr::Sparse(st) => Some(st.cap),
            TraceRepr::Dense { .. } => None,
        }
    }

    /// The trace of weight `index` (as in [`Sarsa::weight_index`]).
    pub fn get(&self, index: usize) -> f32 {
        match &self.repr {
            TraceRepr::Sparse(st) => st
                .idx
                .iter()
                .position(|&i| i == index)
                .map_or(0.0, |r| st.val[r]),
            TraceRepr::Dense { e, .. } => e[index],
        }
    }

    /// Q_old of true online SARSA(λ) (0 for the other kinds).
    pub fn q_old(&self) -> f32 {
        self.q_old
    }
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
