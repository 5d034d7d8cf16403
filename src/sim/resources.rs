//! The resources of a shard world that the systems read and write: the derived problem
//! configuration, the learners, the batch API's action buffer, the start plan, the episode
//! log, run counters, stage times and shard bookkeeping.

use crate::sim::plan::{LearnerSlot, PolicyKind, StartPlan};

use bevy_ecs::prelude::*;

use crate::scenario::ObjectProps;
use crate::scenario::Scenario;
use crate::sim::components::*;
use crate::sim::hold::{GraspState, HoldResult};

/// The learners of a shard, indexed by [`EnvState::learner`].
#[derive(Resource, Debug, Default)]
pub struct Learners(pub Vec<LearnerSlot>);

/// Everything the systems need to know about the problem besides the step parameters
/// ([`StepParams`](crate::sim::step::StepParams), a resource of its own), derived once.
#[derive(Resource, Debug, Clone)]
pub struct SimConfig {
    /// The scenario, shared by every shard of the engine (one copy, not one per shard).
    pub scenario: std::sync::Arc<Scenario>,
    /// Envs per world.
    pub k: usize,
    /// How the envs of a world are placed ([`Layout::for_envs_per_world`] of `k`).
    pub layout: crate::sim::shard::Layout,
    /// Number of envs.
    pub envs: usize,
    /// Links per env (both arms).
    pub links_per_env: usize,
    /// Contact slots per env.
    pub contact_slots: usize,
    /// Length of the state vector.
    pub state_dim: usize,
    /// Arm reach, m.
    pub reach: f32,
    /// Object properties.
    pub object: ObjectProps,
    /// A point inside each convex part of the object, object frame
    /// ([`crate::scenario::part_centres`]): what the tunnelling check tests.
    pub part_centres: Vec<glam::Vec2>,
    /// Discount of the reported return.
    pub gamma: f32,
    /// Who chooses actions.
    pub policy: PolicyKind,
    /// Batch-API mode: envs wait at decision points and reset on the next step.
    pub batch: bool,
    /// Goals are judged before they are scored: the squeeze and the hold test run in the
    /// episode ([`crate::sim::hold`]; [`Engine::set_hold_test`](super::Engine::set_hold_test)).
    pub judge: bool,
    /// Physics steps of the squeeze (`hold.squeeze_time`, at least 1).
    pub squeeze_steps: u64,
    /// Physics steps of each hold-test run (`hold.duration`, at least 1).
    pub run_steps: u64,
}

/// Actions for the next decision of each env (batch API).
#[derive(Resource, Debug, Clone, Default)]
pub struct ActionBuffer(pub Vec<u16>);

impl ActionBuffer {
    /// An entry that releases no env ([`BatchCommand::ReleaseMarked`]).
    pub const HOLD: u16 = u16::MAX;
}

/// What the batch API asks of a shard's envs at the next tick; the act stage carries it
/// out first thing, and it is then spent. The phase machine is the stages' alone: the
/// batch API says what it wants, it does not set phases.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum BatchCommand {
    /// Nothing asked.
    #[default]
    None,
    /// `step`: envs waiting at a decision take their buffered action (`Waiting` →
    /// `Decide`); envs whose episode ended begin their next one (`Ended` → `Reset`).
    Release,
    /// `reset`: every env that is not idle begins its next episode (→ `Reset`).
    ResetAll,
    /// `recv` of the asynchronous batch: the envs whose [`ActionBuffer`] entry is not
    /// [`ActionBuffer::HOLD`] are released as by `Release`; the others keep their phase.
    ReleaseMarked,
    /// `reset_envs`: the envs whose [`ActionBuffer`] entry is not 0 and that are not idle
    /// begin their next episode (→ `Reset`), ended or not; the others keep their phase.
    /// No env acts in that tick, so no world is stepped.
    ResetMarked,
}

/// The start plan as a resource.
#[derive(Resource, Debug, Clone)]
pub struct Starts(pub StartPlan);

/// One finished episode.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeRecord {
    /// Env index.
    pub env: u32,
    /// Episode number of that env (0-based).
    pub episode: u32,
    /// Start pose (x, y, θ).
    pub start: [f32; 3],
    /// How it ended.
    pub outcome: Outcome,
    /// Discounted return.
    pub ret: f32,
    /// Actions taken.
    pub steps: u32,
    /// Final object pose (x, y, θ).
    pub final_pose: [f32; 3],
    /// Which robot parts touched the object at the last decision (for a goal: the
    /// closing contact set), as a [`crate::sim::components::Toucher::bit`] mask.
    pub touchers: u16,
    /// A goal's grasp quality: the Ferrari–Canny ε of its contacts
    /// ([`crate::sim::hold`]); `None` for any other outcome.
    pub epsilon: Option<f32>,
    /// A goal's squeeze, hold test and lift verdict ([`crate::sim::hold`]), when the engine
    /// judges grasps (`hold.enabled`; in training only with `rewards.dropped`, and not
    /// for the learning curve's evaluations); `None` otherwise.
    pub hold: Option<HoldResult>,
    /// Decisions of the episode in force closure: 1 for a goal with `hold.goal:
    /// Closure`, possibly more with `Held` (closures that did not hold, then the goal),
    /// 0 for an episode that never closed.
    #[serde(default)]
    pub closures: u32,
    /// Physics steps of the episode (env-steps: every tick its world stepped while the
    /// env acted or had its grasp judged).
    #[serde(default)]
    pub env_steps: u32,
}

/// Finished episodes, in (tick, env) order; the capacity is reserved up front and the
/// driver drains it between ticks.
#[derive(Resource, Debug, Default)]
pub struct EpisodeLog {
    /// Whether to record.
    pub enabled: bool,
    /// The records.
    pub records: Vec<EpisodeRecord>,
    /// The contacts of every goal among `records` (its index in `records`), for the
    /// grasp quality that [`Engine::drain_episodes`](super::Engine::drain_episodes)
    /// computes.
    pub grasps: Vec<GraspState>,
}

/// Counters of a run.
#[derive(Resource, Debug, Clone, Default, serde::Serialize)]
pub struct RunStats {
    /// Ticks run.
    pub ticks: u64,
    /// Env physics steps (acting envs stepped).
    pub env_steps: u64,
    /// Decisions (actions completed).
    pub decisions: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Episodes ending in each way: goal, too far, arms touch, time out, non-finite.
    pub goal: u64,
    /// Too-far failures.
    pub too_far: u64,
    /// Arms-touch failures.
    pub arms_touch: u64,
    /// Time-outs.
    pub timeout: u64,
    /// Envs reset because their state became non-finite (or the object tunnelled).
    pub non_finite: u64,
    /// Physics steps at which an object's centre of mass was inside the torso or a link.
    pub tunnelled: u64,
}

impl RunStats {
    /// Counts one finished episode.
    pub fn count(&mut self, o: Outcome) {
        self.episodes += 1;
        match o {
            Outcome::Goal => self.goal += 1,
            Outcome::TooFar => self.too_far += 1,
            Outcome::ArmsTouch => self.arms_touch += 1,
            Outcome::Timeout => self.timeout += 1,
            Outcome::NonFinite => self.non_finite += 1,
        }
    }
}

/// The env slots that the learner part of a tick (learn, reset, first actions;
/// [`crate::sim::systems::build_learn_schedule`]) works on in its current run. A tick of
/// shared learners runs that part once per segment, cut after each env whose episode
/// ended while a later env of the shard decides too, so that the learners see the
/// updates and first actions in env order one env at a time, as they do with one env per
/// world: the new episode's first action before the later envs' updates of the tick
/// ([`crate::sim::systems::next_learn_segment`]). [`LearnSegment::ALL`] everywhere else.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq)]
pub struct LearnSegment {
    /// First slot.
    pub start: usize,
    /// One past the last slot.
    pub end: usize,
}

impl LearnSegment {
    /// Every slot.
    pub const ALL: LearnSegment = LearnSegment {
        start: 0,
        end: usize::MAX,
    };

    /// The slots of the segment among `len`.
    pub fn range(self, len: usize) -> std::ops::Range<usize> {
        self.start.min(len)..self.end.min(len)
    }
}

/// Number of the shard's envs not idle.
#[derive(Resource, Debug, Clone, Default)]
pub struct Live(pub usize);

/// Which envs a shard world holds.
#[derive(Resource, Debug, Clone)]
pub struct ShardInfo {
    /// Shard index.
    pub index: u32,
    /// Global index of its first env.
    pub first_env: u32,
    /// Number of envs.
    pub len: u32,
}
