//! Eligibility traces: one environment's e (and Q_old for true online SARSA(λ)), kept
//! apart from the shared weights, and the trace half of an update (decay, pruning, the
//! increment along x and e·(γx′ − x)). The weight half is in [`super::sarsa`].

use super::config::TraceKind;

/// "No entry" in [`SparseTraces::slot`].
const NONE: usize = usize::MAX;

/// Eligibility traces of one environment's current episode (plus Q_old for true online
/// SARSA(λ)), separate from the shared weights. Create with
/// [`super::Sarsa::new_traces`]; all storage is allocated then.
///
/// * Tiles: a bounded list of (weight index, value) entries. Each update decays every
///   entry by γλ and drops those with |value| < [`super::SarsaConfig::trace_prune`]
///   (only exact zeros when it is 0); when a new entry is needed and the list is full, the entry of
///   smallest |value| (not among this step's active features) is overwritten. Cost per
///   update is linear in the list length.
/// * RBFs: a dense vector over all weights, same layout as the weights.
#[derive(Debug, Clone)]
pub struct Traces {
    pub(super) repr: TraceRepr,
    pub(super) q_old: f32,
    pub(super) weights_len: usize,
}

#[derive(Debug, Clone)]
pub(super) enum TraceRepr {
    Sparse(SparseTraces),
    Dense { e: Vec<f32>, dirty: bool },
}

/// Sparse traces and the scratch space of one update.
#[derive(Debug, Clone)]
pub(super) struct SparseTraces {
    idx: Vec<usize>,
    val: Vec<f32>,
    cap: usize,
    /// This step's x and x′ as sorted weight indices.
    pub(super) x: Vec<usize>,
    pub(super) xn: Vec<usize>,
    /// Position in `idx` of each entry of `x`.
    slot: Vec<usize>,
}

/// Sums from the decay pass that the increment and the step bound need.
pub(super) struct Decayed {
    /// e_{t−1}·x (before the decay).
    pub(super) ex_old: f32,
    /// The part of γλe_{t−1}·x′ outside x.
    exn_rest: f32,
}

impl SparseTraces {
    /// Empty traces of at most `cap` entries, with scratch for `active` features a step.
    pub(super) fn new(cap: usize, active: usize) -> Self {
        Self {
            idx: Vec::with_capacity(cap),
            val: Vec::with_capacity(cap),
            cap,
            x: Vec::with_capacity(active),
            xn: Vec::with_capacity(active),
            slot: Vec::with_capacity(active),
        }
    }

    /// Sets x = φ(s, a) and x′ = φ(s′, a′) (empty when terminal) from the active
    /// features, as weight indices `f·n_actions + action`.
    pub(super) fn set_pair(
        &mut self,
        active: &[usize],
        a: usize,
        next: Option<(&[usize], usize)>,
        n_actions: usize,
    ) {
        self.x.clear();
        self.x.extend(active.iter().map(|&f| f * n_actions + a));
        self.xn.clear();
        if let Some((next_active, an)) = next {
            self.xn
                .extend(next_active.iter().map(|&f| f * n_actions + an));
        }
    }

    /// Decays every entry by `gl` = γλ, drops those below `prune` and those that are 0
    /// (except x's), and locates x's entries.
    pub(super) fn decay(&mut self, gl: f32, prune: f32) -> Decayed {
        // One-word filters (bit id mod 64) skip most membership searches.
        let bit = |id: usize| 1u64 << (id & 63);
        let mask_x = self.x.iter().fold(0, |m, &i| m | bit(i));
        let mask_xn = self.xn.iter().fold(0, |m, &i| m | bit(i));
        self.slot.clear();
        self.slot.resize(self.x.len(), NONE);
        let mut ex_old = 0.0f32;
        let mut exn_rest = 0.0f32;
        let mut keep = 0;
        for r in 0..self.idx.len() {
            let id = self.idx[r];
            let old = self.val[r];
            let v = old * gl;
            let in_x = if mask_x & bit(id) != 0 {
                self.x.binary_search(&id).ok()
            } else {
                None
            };
            if let Some(j) = in_x {
                ex_old += old;
                self.slot[j] = keep;
            } else if v.abs() < prune || v == 0.0 {
                continue;
            } else if mask_xn & bit(id) != 0 && self.xn.binary_search(&id).is_ok() {
                exn_rest += v;
            }
            self.idx[keep] = id;
            self.val[keep] = v;
            keep += 1;
        }
        self.idx.truncate(keep);
        self.val.truncate(keep);
        Decayed { ex_old, exn_rest }
    }

    /// The increment along x (each entry of x has value 1), then e·(γx′ − x) with the
    /// incremented traces. `dutch_inc` = 1 − αγλ e_{t−1}·x is used by true online traces.
    pub(super) fn increment(
        &mut self,
        kind: TraceKind,
        dutch_inc: f32,
        gamma: f32,
        mut sums: Decayed,
    ) -> f32 {
        for j in 0..self.x.len() {
            let s = if self.slot[j] == NONE {
                self.insert(j, &mut sums.exn_rest)
            } else {
                self.slot[j]
            };
            self.slot[j] = s;
            let cur = self.val[s];
            self.val[s] = match kind {
                TraceKind::Accumulating => cur + 1.0,
                TraceKind::Replacing => cur.max(1.0),
                TraceKind::TrueOnline => cur + dutch_inc,
            };
        }
        let (mut ex, mut exn_in_x) = (0.0f32, 0.0f32);
        for (&i, &s) in self.x.iter().zip(&self.slot) {
            let v = self.val[s];
            ex += v;
            if self.xn.binary_search(&i).is_ok() {
                exn_in_x += v;
            }
        }
        gamma * (sums.exn_rest + exn_in_x) - ex
    }

    /// The stored (weight index, value) entries.
    pub(super) fn entries(&self) -> impl Iterator<Item = (usize, f32)> + '_ {
        self.idx.iter().copied().zip(self.val.iter().copied())
    }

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

/// Dense traces: e ← γλe plus the increment along x = φ(s, a) (`phi` in action `a`'s
/// block), then e·(γx′ − x). `dutch_inc` as in [`SparseTraces::increment`].
#[allow(clippy::too_many_arguments)]
pub(super) fn decay_increment_dense(
    e: &mut [f32],
    phi: &[f32],
    a: usize,
    next: Option<(&[f32], usize)>,
    n_actions: usize,
    kind: TraceKind,
    (gamma, gl): (f32, f32),
    dutch_inc: f32,
) -> f32 {
    let mut dot = 0.0f32;
    for (f, block) in e.chunks_exact_mut(n_actions).enumerate() {
        for v in block.iter_mut() {
            *v *= gl;
        }
        let p = phi[f];
        block[a] = match kind {
            TraceKind::Accumulating => block[a] + p,
            TraceKind::Replacing => block[a].max(p),
            TraceKind::TrueOnline => block[a] + dutch_inc * p,
        };
        dot -= p * block[a];
        if let Some((pn, an)) = next {
            dot += gamma * pn[f] * block[an];
        }
    }
    dot
}

impl Traces {
    /// Sparse traces of at most `cap` entries for `active` features a step.
    pub(super) fn sparse(cap: usize, active: usize, weights_len: usize) -> Self {
        Self {
            repr: TraceRepr::Sparse(SparseTraces::new(cap, active)),
            q_old: 0.0,
            weights_len,
        }
    }

    /// Dense traces over all `weights_len` weights.
    pub(super) fn dense(weights_len: usize) -> Self {
        Self {
            repr: TraceRepr::Dense {
                e: vec![0.0; weights_len],
                dirty: false,
            },
            q_old: 0.0,
            weights_len,
        }
    }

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

    /// The trace of weight `index` (as in [`super::Sarsa::weight_index`]).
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
