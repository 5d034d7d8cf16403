//! Components and resources of the grasping world.
//!
//! Each shard is its own ECS world holding K environments; its rapier world is the
//! [`crate::sim::shard::ShardPhysics`] resource. The entities of a shard world, and the
//! components that make them:
//!
//! | entity | components | one per |
//! |---|---|---|
//! | env | [`EnvState`], [`EnvRng`], [`Eligibility`], [`crate::sim::hold::GraspCheck`] | environment |
//! | link | [`Link`] | link (2 × links per env, right arm first) |
//! | arm | [`Arm`] | arm (2 per env, right first): its run of link rows, action digits |
//! | object | [`Object`] | environment |
//! | contact | [`Contact`] | contact slot (a fixed pool per env) |
//!
//! Every kind of entity is spawned in environment order and never changes archetype, so
//! each kind lives in one table whose rows are in env order: the systems take those
//! tables as slices and walk them in step (`chunks(per-env count)`), without collecting
//! or allocating. The torso has no entity (nothing reads it; its rapier body and
//! collider are in [`crate::sim::shard::EnvHandles`]).

use bevy_ecs::prelude::*;
use glam::Vec2;
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::{ColliderHandle, ImpulseJointHandle, RigidBodyHandle};

use crate::grasp::closure::ContactPoint;
use crate::learner::Traces;
use crate::scenario::{ActiveArms, Scenario};

/// Longest state vector: two arms of at most 4 links, x, y, θ, time left.
pub const MAX_STATE: usize = 12;

/// A fixed-size state vector (only the first `state_dim` entries are used).
pub type StateVec = [f32; MAX_STATE];

/// Where an environment is in its cycle. One tick of the CLI's loop takes an env
/// `Decide` → `Acting` (act stage) → … → `Deciding` (action_done stage, the tick its
/// action ends) → `Decide` again, or, if the episode ended, reset in place and `Decide`
/// (reset stage) — or `Idle` once its episodes are used up. Under the batch API the
/// reset stage parks it instead: `Waiting` at a decision point, `Ended` after an
/// episode's end, until the next `step` makes it `Decide` or `Reset`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// At a decision point: the next act stage gives it an action.
    Decide,
    /// Settling an action: stepped until its joints reach their targets.
    Acting,
    /// Its action ended at this tick: the decision stages (collect_contacts … learn)
    /// process it, the reward stage sets `outcome` (`Some` when the episode ended), and
    /// the reset stage logs an ended episode and moves the env on.
    Deciding {
        /// How the episode ended, if it did at this decision.
        outcome: Option<Outcome>,
    },
    /// Its episode reached force closure and the grasp is to be judged (`hold`): the
    /// reset stage starts the squeeze.
    Squeeze,
    /// The grasp's squeeze (`part` 0) or hold-test run `part` (1 = the first
    /// disturbance), `step` physics steps into it: stepped like an acting env, judged by
    /// the judge_grasp stage ([`crate::sim::hold`]).
    Judging {
        /// 0: the squeeze; k ≥ 1: disturbance k of the hold test.
        part: u8,
        /// Physics steps taken in this part.
        step: u16,
    },
    /// The hold test's verdict is in (this tick): the reward stage scores the goal.
    Judged {
        /// Whether the grasp held.
        held: bool,
    },
    /// Batch API: reached a decision point and waits for the next `step`.
    Waiting,
    /// Batch API: its episode ended this way; the next `step` resets it.
    Ended(Outcome),
    /// Reset (or retired, when its episodes are used up) at this tick's reset stage.
    Reset,
    /// Ran out of start states: no longer stepped or decided, its bodies out of the
    /// simulation ([`crate::sim::shard::ShardPhysics::retire_env`]).
    Idle,
}

impl Phase {
    /// True for the phases the physics steps: acting on an action, or a goal's grasp
    /// being judged.
    pub fn is_stepped(self) -> bool {
        matches!(self, Phase::Acting | Phase::Judging { .. })
    }
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Outcome {
    /// The contacts hold the object in force closure.
    Goal,
    /// The object's centre left the arm's reach.
    TooFar,
    /// A right-arm link touched a left-arm link.
    ArmsTouch,
    /// The action cap ran out: a failure state (`control.timeout: Failure`) or a time
    /// limit (`Truncate`).
    Timeout,
    /// The simulation produced a non-finite state; the env was reset.
    NonFinite,
}

impl Outcome {
    /// Name used in CSV and JSON output.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Goal => "goal",
            Outcome::TooFar => "too_far",
            Outcome::ArmsTouch => "arms_touch",
            Outcome::Timeout => "timeout",
            Outcome::NonFinite => "non_finite",
        }
    }

    /// True for a terminal state of the MDP: every outcome but a time-out, and a
    /// time-out too when the scenario makes it a failure state.
    pub fn is_terminal(self, timeout: crate::scenario::TimeoutMode) -> bool {
        !matches!(self, Outcome::Timeout) || timeout == crate::scenario::TimeoutMode::Failure
    }
}

/// Per-environment episode state.
#[derive(Component, Debug, Clone)]
pub struct EnvState {
    /// Global environment index.
    pub index: u32,
    /// Cycle phase (with the outcome of an episode that ended).
    pub phase: Phase,
    /// Origin of this env's cell in its shard's world, m.
    pub offset: Vec2,
    /// Action being executed.
    pub action: u16,
    /// Action already chosen for the next decision (by the learner), if any.
    pub next_action: Option<u16>,
    /// Physics steps spent on the current action.
    pub steps_in_action: u32,
    /// Actions taken in this episode.
    pub actions_taken: u32,
    /// Discounted return so far.
    pub ret: f32,
    /// γ^actions_taken.
    pub discount: f32,
    /// Reward of the last transition.
    pub reward: f32,
    /// A right-arm link touched a left-arm link during the current action.
    pub arms_touched: bool,
    /// The state became non-finite, or the object tunnelled into the robot, during the
    /// current action: the episode ends and the env is reset.
    pub non_finite: bool,
    /// Robot–object contact points at the last decision.
    pub contact_count: u16,
    /// Which robot parts touched the object at the last decision ([`Toucher::bit`]).
    pub touchers: u16,
    /// Force closure at the last decision.
    pub closure: bool,
    /// Decisions of this episode in force closure (with `hold.goal: Held`, a closure
    /// that did not hold lets the episode go on).
    pub closures: u32,
    /// Physics steps this env took in this episode (its squeeze and hold test too).
    pub env_steps: u32,
    /// Episodes finished by this env.
    pub episodes_done: u32,
    /// Start pose of the current episode (x, y, θ in the torso frame).
    pub start: [f32; 3],
    /// Which start of the env's start list comes next.
    pub start_cursor: u32,
    /// Episodes this env still has to start (u32::MAX: unbounded).
    pub episodes_left: u32,
    /// State at the last decision point.
    pub obs: StateVec,
    /// State at the decision before (the `s` of the last transition).
    pub prev_obs: StateVec,
    /// Which learner drives this env, if any.
    pub learner: Option<u16>,
}

impl EnvState {
    /// How its episode ended, while the env is at that decision (`Deciding`) or waits
    /// to be reset after it (`Ended`); `None` otherwise.
    pub fn outcome(&self) -> Option<Outcome> {
        // (A goal being judged has no outcome yet: `Squeeze`, `Judging`, `Judged`.)
        match self.phase {
            Phase::Deciding { outcome } => outcome,
            Phase::Ended(outcome) => Some(outcome),
            _ => None,
        }
    }
}

/// Per-environment random stream, derived from (seed, env index).
#[derive(Component)]
pub struct EnvRng(pub ChaCha8Rng);

/// Per-environment eligibility traces (`None` unless a learner drives the env).
#[derive(Component, Default)]
pub struct Eligibility(pub Option<Traces>);

/// Which side an arm is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The right arm (+x), counter-clockwise hugging.
    Right,
    /// The left arm (-x), the mirror image.
    Left,
}

impl Side {
    /// +1 for the right arm, -1 for the left: rapier angle = sign × joint angle.
    pub fn sign(self) -> f32 {
        match self {
            Side::Right => 1.0,
            Side::Left => -1.0,
        }
    }
}

/// One arm of an env: its links (a run of the env's [`Link`] rows, upper arm first),
/// whether the policy drives it, and which digits of an action move its joints. Every
/// env has two, right then
/// left, in env order (rows `2·slot` and `2·slot + 1` of the shard's arm table).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct Arm {
    /// Its side.
    pub side: Side,
    /// Whether the policy moves it (`robot.active_arms`); an idle arm holds its pose.
    pub active: bool,
    /// Its first link among the env's links (the right arm's come first).
    pub first_link: u8,
    /// Its number of links.
    pub links: u8,
    /// The base-3 digit of an action (most significant first) that drives its first
    /// joint; its joint j reads digit `first_digit + j`. A mirrored left arm reads the
    /// right arm's digits (0), an independent one the digits after them.
    pub first_digit: u8,
}

impl Arm {
    /// The two arms of an env of `sc`, right then left.
    pub fn pair(sc: &crate::scenario::Scenario) -> [Arm; 2] {
        let n = sc.robot.links.len() as u8;
        let both = sc.robot.active_arms == crate::scenario::ActiveArms::Both;
        // Independent arms: the left arm's joints take the digits after the right's.
        let left_digit = if sc.driven_joints() > usize::from(n) {
            n
        } else {
            0
        };
        [
            Arm {
                side: Side::Right,
                active: true,
                first_link: 0,
                links: n,
                first_digit: 0,
            },
            Arm {
                side: Side::Left,
                active: both,
                first_link: n,
                links: n,
                first_digit: left_digit,
            },
        ]
    }

    /// Its rows in the env's links.
    pub fn link_range(&self) -> std::ops::Range<usize> {
        let first = usize::from(self.first_link);
        first..first + usize::from(self.links)
    }

    /// The two arms of env `slot` of a shard's `world`, right then left (outside the
    /// tick: a query over the world).
    pub fn of_env(world: &mut bevy_ecs::world::World, slot: usize) -> Vec<Arm> {
        world
            .query::<&Arm>()
            .iter(world)
            .skip(2 * slot)
            .take(2)
            .copied()
            .collect()
    }

    /// Whether row `k` of the env's links belongs to an active arm of `arms`.
    pub fn drives(arms: &[Arm], k: usize) -> bool {
        arms.iter().any(|a| a.active && a.link_range().contains(&k))
    }

    /// The links of one env's active `arms` among its `links`, in row order (right arm
    /// first): the joints the policy moves.
    pub fn active_links<'a>(
        arms: &'a [Arm],
        links: &'a [Link],
    ) -> impl Iterator<Item = &'a Link> + 'a {
        links
            .iter()
            .enumerate()
            .filter(|&(k, _)| Arm::drives(arms, k))
            .map(|(_, l)| l)
    }

    /// [`Arm::active_links`], mutable.
    pub fn active_links_mut<'a>(
        arms: &'a [Arm],
        links: &'a mut [Link],
    ) -> impl Iterator<Item = &'a mut Link> + 'a {
        links
            .iter_mut()
            .enumerate()
            .filter(|&(k, _)| Arm::drives(arms, k))
            .map(|(_, l)| l)
    }
}

/// A link and the motorised joint at its proximal end.
#[derive(Component, Debug, Clone)]
pub struct Link {
    /// Side of its arm.
    pub side: Side,
    /// Index along the arm, 0 = upper arm.
    pub index: u8,
    /// Rapier body.
    pub body: RigidBodyHandle,
    /// Rapier collider.
    pub collider: ColliderHandle,
    /// Rapier joint to the parent (torso or previous link).
    pub joint: ImpulseJointHandle,
    /// Half the capsule's segment length, m.
    pub half_length: f32,
    /// Capsule radius, m.
    pub radius: f32,
    /// Joint limits, rad (hugging positive).
    pub limits: [f32; 2],
    /// Motor stiffness, N·m/rad.
    pub kp: f32,
    /// Motor damping, N·m·s/rad.
    pub kd: f32,
    /// Measured joint angle, rad (hugging positive).
    pub angle: f32,
    /// Measured joint velocity, rad/s.
    pub velocity: f32,
    /// Desired angle, rad.
    pub target: f32,
    /// The target changed and the motor has not been told yet.
    pub target_dirty: bool,
}

/// The object on the table.
#[derive(Component, Debug, Clone)]
pub struct Object {
    /// Rapier body.
    pub body: RigidBodyHandle,
    /// Pose in the torso frame: x, y (the body origin), θ.
    pub pose: [f32; 3],
    /// Centre of mass in the torso frame.
    pub com: Vec2,
    /// Linear speed, m/s.
    pub speed: f32,
    /// The physical parameters of the episode (the scenario's, or the noise section's
    /// draw).
    pub physics: crate::sim::episode::EpisodePhysics,
    /// The table friction of the episode.
    pub table: crate::sim::episode::TableFriction,
}

/// Which robot part touches the object at a contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Toucher {
    /// The torso.
    #[default]
    Torso,
    /// Link `index` of the arm on `side`.
    Link {
        /// The arm.
        side: Side,
        /// The link index.
        index: u8,
    },
}

impl Toucher {
    /// This toucher's bit in a contact-owner mask: bit 0 the torso, bits 1–4 the right
    /// arm's links 0–3, bits 5–8 the left arm's links 0–3.
    pub fn bit(self) -> u16 {
        match self {
            Toucher::Torso => 1,
            Toucher::Link {
                side: Side::Right,
                index,
            } => 1 << (1 + index.min(3)),
            Toucher::Link {
                side: Side::Left,
                index,
            } => 1 << (5 + index.min(3)),
        }
    }

    /// Every toucher a contact-owner mask can name, in bit order: the torso, then the
    /// right arm's links 0–3, then the left arm's.
    pub const ALL: [Toucher; 9] = [
        Toucher::Torso,
        Toucher::Link {
            side: Side::Right,
            index: 0,
        },
        Toucher::Link {
            side: Side::Right,
            index: 1,
        },
        Toucher::Link {
            side: Side::Right,
            index: 2,
        },
        Toucher::Link {
            side: Side::Right,
            index: 3,
        },
        Toucher::Link {
            side: Side::Left,
            index: 0,
        },
        Toucher::Link {
            side: Side::Left,
            index: 1,
        },
        Toucher::Link {
            side: Side::Left,
            index: 2,
        },
        Toucher::Link {
            side: Side::Left,
            index: 3,
        },
    ];

    /// Its name: `torso`, or `r0`…`r3` / `l0`…`l3` (the arm's links from the shoulder).
    pub fn name(self) -> String {
        match self {
            Toucher::Torso => "torso".to_string(),
            Toucher::Link { side, index } => {
                let arm = if side == Side::Right { 'r' } else { 'l' };
                format!("{arm}{index}")
            }
        }
    }
}

/// A contact-owner mask ([`Toucher::bit`]) as text: its touchers' names
/// ([`Toucher::name`]) in bit order, joined by `+`; empty for no contact.
pub fn touchers_name(mask: u16) -> String {
    let names: Vec<String> = Toucher::ALL
        .iter()
        .filter(|t| mask & t.bit() != 0)
        .map(|t| t.name())
        .collect();
    names.join("+")
}

/// Bit of the torso in a contact-owner mask.
pub const TORSO_BIT: u16 = 1;
/// Bits of the right arm's links in a contact-owner mask.
pub const RIGHT_ARM_BITS: u16 = 0b1_1110;
/// Bits of the left arm's links in a contact-owner mask.
pub const LEFT_ARM_BITS: u16 = 0b1_1110_0000;

/// One slot of an environment's contact pool, refilled in place at each decision.
#[derive(Component, Debug, Clone, Default)]
pub struct Contact {
    /// Whether the slot holds a contact of the last decision.
    pub active: bool,
    /// Point and inward normal, in the torso frame.
    pub point: ContactPoint,
    /// What touches the object (the episode records' contact-owner mask is made of
    /// these).
    pub toucher: Toucher,
}

/// The state vector of an env at its zero pose with the object at `start`.
pub fn start_state(sc: &Scenario, start: [f32; 3]) -> StateVec {
    let mut s = [0.0; MAX_STATE];
    let arms = if sc.robot.active_arms == ActiveArms::Both {
        2
    } else {
        1
    };
    let j = arms * sc.robot.links.len();
    s[j] = start[0];
    s[j + 1] = start[1];
    if let Some(p) = sc.features.theta_period {
        s[j + 2] = start[2].rem_euclid(p);
    }
    if sc.features.time_left {
        s[sc.state_dim() - 1] = 1.0;
    }
    s
}
