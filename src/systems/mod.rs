//! The tick: one run of a shard's schedule advances every acting environment of the
//! shard by one physics step and takes the decisions of the environments whose action
//! just ended. Each shard is its own ECS world with its own schedule; the engine runs
//! many ticks of one shard while its data is hot, shards in parallel on rayon.
//!
//! Stages, in run order ([`Stage`] lists them; [`build_schedule`] chains them once):
//!
//! 1. **act** ([`apply_actions`]): envs at a decision point get an action (policy,
//!    learner or the batch API's buffer) and their joint targets (measured angle + Δ,
//!    clamped to the limits).
//! 2. **pd_control** ([`drive_joint_motors`]): changed targets go to the joints'
//!    force-based motors (the PD law solved implicitly by rapier).
//! 3. **table_friction** ([`apply_table_friction`]): top-down Coulomb friction on each
//!    object, never reversing its motion.
//! 4. **physics_step** ([`step_physics_worlds`]): one rapier step per shard with an
//!    acting env.
//! 5. **sync** ([`sync_body_state`]): joint angles and object pose back into
//!    components; arms touching and non-finite states detected at every step.
//! 6. **action_done** ([`finish_actions`]): envs whose joints are within tolerance,
//!    whose step cap ran out, or whose arms touched, reach a decision point.
//! 7. **collect_contacts** ([`collect_object_contacts`]): robot–object contact points
//!    (distance ≤ tolerance) into each deciding env's contact slots.
//! 8. **closure** ([`check_force_closure`]): the force-closure test on those contacts.
//! 9. **reward** ([`score_transitions`]): reward, terminal status and return.
//! 10. **learn** ([`update_learners`]): SARSA(λ) updates and next actions, in env order.
//! 11. **reset** ([`reset_finished_envs`]): finished episodes are logged and their envs
//!     respawn in place at their next start.
//!
//! Stages 2–6 touch only acting envs, stages 7–11 only deciding ones: an env still
//! settling its action skips the decision stages and no env waits for another. Every
//! system is a plain serial loop over its shard's tables: parallelism is across shards.

mod act;
mod action_done;
mod closure;
mod collect_contacts;
mod learn;
mod pd_control;
mod physics_step;
mod reset;
mod reward;
mod sync;
mod table_friction;

pub use act::apply_actions;
pub use action_done::finish_actions;
pub use closure::check_force_closure;
pub use collect_contacts::{collect_object_contacts, fill_contacts};
pub use learn::update_learners;
pub use pd_control::drive_joint_motors;
pub use physics_step::step_physics_worlds;
pub use reset::reset_finished_envs;
pub use reward::{classify, observe, score_transitions};
pub use sync::sync_body_state;
pub use table_friction::apply_table_friction;

use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{
    LogLevel, Schedule, ScheduleBuildSettings, ScheduleLabel, SingleThreadedExecutor,
};

/// The tick schedule's label.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct Tick;

/// The stages of a tick, in run order.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// 1. Choose actions and set joint targets.
    Act,
    /// 2. Send changed targets to the joint motors.
    PdControl,
    /// 3. Table friction on the objects.
    TableFriction,
    /// 4. One physics step per shard.
    PhysicsStep,
    /// 5. Read poses back; detect arms touching.
    Sync,
    /// 6. Mark envs whose action ended.
    ActionDone,
    /// 7. Contacts of deciding envs.
    CollectContacts,
    /// 8. Force closure of deciding envs.
    Closure,
    /// 9. Rewards and terminal states.
    Reward,
    /// 10. Learner updates.
    Learn,
    /// 11. Log and reset finished episodes.
    Reset,
}

/// Number of stages.
pub const STAGE_COUNT: usize = 11;

impl Stage {
    /// All stages in run order.
    pub const ALL: [Stage; STAGE_COUNT] = [
        Stage::Act,
        Stage::PdControl,
        Stage::TableFriction,
        Stage::PhysicsStep,
        Stage::Sync,
        Stage::ActionDone,
        Stage::CollectContacts,
        Stage::Closure,
        Stage::Reward,
        Stage::Learn,
        Stage::Reset,
    ];

    /// Stage name as printed by `bench`.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Act => "act",
            Stage::PdControl => "pd_control",
            Stage::TableFriction => "table_friction",
            Stage::PhysicsStep => "physics_step",
            Stage::Sync => "sync",
            Stage::ActionDone => "action_done",
            Stage::CollectContacts => "collect_contacts",
            Stage::Closure => "closure",
            Stage::Reward => "reward",
            Stage::Learn => "learn",
            Stage::Reset => "reset",
        }
    }
}

/// Builds the tick schedule: single-threaded executor (rayon is the one pool), stages
/// ordered as [`Stage::ALL`] lists them, ambiguities an error.
pub fn build_schedule() -> Schedule {
    let mut s = Schedule::new(Tick);
    s.set_executor(SingleThreadedExecutor::new());
    s.set_build_settings(ScheduleBuildSettings {
        ambiguity_detection: LogLevel::Error,
        ..Default::default()
    });
    // The run order is written once, in `Stage::ALL`.
    for pair in Stage::ALL.windows(2) {
        s.configure_sets(pair[0].before(pair[1]));
    }
    s.add_systems((
        apply_actions.in_set(Stage::Act),
        drive_joint_motors.in_set(Stage::PdControl),
        apply_table_friction.in_set(Stage::TableFriction),
        step_physics_worlds.in_set(Stage::PhysicsStep),
        sync_body_state.in_set(Stage::Sync),
        finish_actions.in_set(Stage::ActionDone),
        collect_object_contacts.in_set(Stage::CollectContacts),
        check_force_closure.in_set(Stage::Closure),
        score_transitions.in_set(Stage::Reward),
        update_learners.in_set(Stage::Learn),
        reset_finished_envs.in_set(Stage::Reset),
    ));
    s
}

/// Binds `$name` to the one table of `$query` as a mutable slice (empty if no entity),
/// bypassing change detection. Every kind of entity lives in one table of its shard's
/// world (see [`crate::components`]), rows in env order.
macro_rules! table_mut {
    ($query:expr, $name:ident) => {
        let mut __iter = $query
            .contiguous_iter_mut()
            .expect("component tables are dense");
        let mut __table = __iter.next();
        debug_assert!(__iter.next().is_none(), "one table per entity kind");
        let $name = match __table.as_mut() {
            Some(t) => t.bypass_change_detection(),
            None => &mut [],
        };
    };
}
pub(crate) use table_mut;

/// Binds `$name` to the one table of `$query` as a shared slice.
macro_rules! table_ref {
    ($query:expr, $name:ident) => {
        let mut __iter = $query
            .contiguous_iter()
            .expect("component tables are dense");
        let $name: &[_] = __iter.next().unwrap_or(&[]);
    };
}
pub(crate) use table_ref;
