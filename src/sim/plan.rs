//! What an engine runs: the policy, where episodes start, which learners drive the
//! envs, and the configuration that names them.

use std::sync::Arc;

use crate::learner::{Phi, Sarsa};

/// A fixed policy, or who chooses actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PolicyKind {
    /// Action 0 always: every joint +Δ (the thesis's base policy).
    Base,
    /// Uniformly random actions from each env's own stream.
    Random,
    /// Actions come from the caller through [`ActionBuffer`](super::ActionBuffer) (the batch API).
    External,
    /// A learner chooses: ε-greedy while training, greedy otherwise.
    Learner {
        /// Explore (ε-greedy) and update; `false`: greedy and frozen.
        train: bool,
    },
}

impl std::fmt::Display for PolicyKind {
    /// `base`, `random`, `external`, `learner (training)` or `learner (greedy)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PolicyKind::Base => "base",
            PolicyKind::Random => "random",
            PolicyKind::External => "external",
            PolicyKind::Learner { train: true } => "learner (training)",
            PolicyKind::Learner { train: false } => "learner (greedy)",
        })
    }
}

/// Where every env's episodes start.
#[derive(Debug, Clone)]
pub struct StartPlan {
    /// Start poses (x, y, θ) in the torso frame.
    pub starts: Vec<[f32; 3]>,
    /// Env i's first episode starts at `starts[first[i] % len]`, then cycles.
    pub first: Vec<u32>,
    /// Episodes each env runs before going idle (`None`: unbounded).
    pub episodes_per_env: Option<u32>,
    /// Per env, the episodes it runs before going idle, overriding `episodes_per_env`
    /// when not empty (then one entry per env).
    pub episodes_of_env: Vec<u32>,
    /// Per env, the (seed, stream) of its random stream ([`super::env_rng`]); empty: the
    /// engine's seed and the env's index. Lets one engine run envs exactly as they run in
    /// engines of their own (several training runs in one batch).
    pub streams: Vec<(u64, u64)>,
}

impl StartPlan {
    /// One episode from each start: env i runs start i once (evaluation).
    pub fn each_once(starts: Vec<[f32; 3]>) -> StartPlan {
        let first = (0..starts.len() as u32).collect();
        StartPlan {
            starts,
            first,
            episodes_per_env: Some(1),
            episodes_of_env: Vec::new(),
            streams: Vec::new(),
        }
    }

    /// `envs` envs cycling forever through `starts`, env i beginning at start i.
    pub fn cycle(starts: Vec<[f32; 3]>, envs: usize) -> StartPlan {
        let n = starts.len().max(1) as u32;
        StartPlan {
            starts,
            first: (0..envs as u32).map(|i| i % n).collect(),
            episodes_per_env: None,
            episodes_of_env: Vec::new(),
            streams: Vec::new(),
        }
    }

    /// Episodes env `env` runs before going idle (`None`: unbounded).
    pub fn episodes(&self, env: usize) -> Option<u32> {
        match self.episodes_of_env.get(env) {
            Some(&n) => Some(n),
            None => self.episodes_per_env,
        }
    }

    /// Start pose of env `env`'s episode number `k`.
    pub fn start(&self, env: usize, k: u32) -> [f32; 3] {
        let n = self.starts.len() as u64;
        self.starts[((self.first[env] as u64 + k as u64) % n) as usize]
    }
}

/// Which learners drive the envs.
#[derive(Debug, Clone, Default)]
pub enum LearnerPlan {
    /// No learner (fixed policies, batch API).
    #[default]
    None,
    /// Env i owns learner i (independent runs of a sweep, or one training run); each
    /// is updated online inside its shard. `len()` must equal the number of envs.
    Owned(Vec<Sarsa>),
    /// Shard s's envs share learner s, updated online in env order (parallel data
    /// collection inside a shard). `len()` must equal the number of shards.
    PerShard(Vec<Sarsa>),
    /// Learners each shared by many envs, wherever they are packed: env i trains
    /// `learners[of_env[i]]` with traces of its own. Every tick, the shards collect in
    /// parallel up to the reward stage; then, one shard after another in env order, the
    /// learners are moved into the shard, which runs its learn and reset stages and its
    /// new episodes' first actions. So the updates of one learner come in env order
    /// within a tick and in tick order across ticks, whatever K and the thread count.
    Shared {
        /// The learners.
        learners: Vec<Sarsa>,
        /// Learner index of every env.
        of_env: Vec<u32>,
    },
    /// Frozen learners read by many envs (greedy evaluation): env i uses
    /// `learners[of_env[i]]`.
    Frozen {
        /// The learners.
        learners: Vec<Arc<Sarsa>>,
        /// Learner index of every env.
        of_env: Vec<u32>,
    },
}

/// A learner as a shard holds it.
#[derive(Debug)]
pub enum LearnerRef {
    /// Owned and updated by its env.
    Owned(Sarsa),
    /// Shared and read-only.
    Frozen(Arc<Sarsa>),
}

impl LearnerRef {
    /// The learner.
    pub fn get(&self) -> &Sarsa {
        match self {
            LearnerRef::Owned(l) => l,
            LearnerRef::Frozen(l) => l,
        }
    }
}

/// One learner of a shard and its feature scratch buffers.
#[derive(Debug)]
pub struct LearnerSlot {
    /// The learner.
    pub learner: LearnerRef,
    /// φ(s) scratch.
    pub phi: Phi,
    /// φ(s′) scratch.
    pub phi_next: Phi,
}

/// Engine configuration.
#[derive(Debug, Clone)]
pub struct EngineConfig {
    /// Environments per rapier world (K).
    pub envs_per_world: usize,
    /// Seed of every random stream.
    pub seed: u64,
    /// Rayon threads (0: all cores).
    pub threads: usize,
    /// Who chooses actions.
    pub policy: PolicyKind,
    /// Start states; its `first.len()` is the number of envs.
    pub plan: StartPlan,
    /// Keep a record of every finished episode in [`EpisodeLog`](super::EpisodeLog).
    pub record_episodes: bool,
    /// Learners, with `PolicyKind::Learner`.
    pub learners: LearnerPlan,
}
