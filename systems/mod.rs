//! The tick: one run of a shard's schedule advances every acting environment of the
//! shard by one physics step and takes the decisions of the environments whose action
//! just ended. Each shard is its own ECS world with its own schedule; the engine runs
//! many ticks of one shard while its data is hot, shards in parallel on rayon.
//!
//! The stages are the variants of [`Stage`], in run order: the one list
//! (the `stages!` invocation below) makes the enum, [`Stage::ALL`], [`Stage::name`] and the
//! chained schedule, and the schedule times every stage in one place (a lap of the
//! [`StageClock`] after each stage's system, into [`crate::sim::engine::StageTimes`]); the
//! systems themselves do not time anything.
//!
//! Stages 2–7 touch only stepped envs (acting, or a goal's grasp being judged), stages
//! 8–11 only deciding ones (stage 12 moves them on): an env still settling its action
//! skips the decision stages and no env waits for another. Every system is a plain serial loop over its shard's tables: parallelism
//! is across shards.

mod act;
mod action_done;
mod closure;
mod collect_contacts;
mod judge_grasp;
mod learn;
mod pd_control;
mod physics_step;
mod reset;
mod reward;
mod sync;
mod table_friction;
mod tables;

pub use act::apply_actions;
pub use action_done::finish_actions;
pub use closure::check_force_closure;
pub use collect_contacts::{collect_object_contacts, fill_contacts, robot_part};
pub use judge_grasp::judge_grasps;
pub use learn::{next_learn_segment, update_learners};
pub use pd_control::drive_joint_motors;
pub use physics_step::step_physics_worlds;
pub use reset::{begin_episode, reset_finished_envs};
pub use reward::{classify, observe, score_transitions, state_vector};
pub use sync::{right_touches_left, sync_body_state};
pub use table_friction::apply_table_friction;

use std::time::{Duration, Instant};

use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{
    LogLevel, Schedule, ScheduleBuildSettings, ScheduleLabel, SingleThreadedExecutor,
};

/// The tick schedule's label.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct Tick;

/// Declares the stages once, in run order: each line is a stage's doc, its variant, its
/// name (as `bench` prints it) and its system.
macro_rules! stages {
    ($( $(#[doc = $doc:literal])* $variant:ident ($name:ident) => $system:path; )+) => {
        /// The stages of a tick, in run order.
        #[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum Stage {
            $( $(#[doc = $doc])* $variant, )+
        }

        /// Number of stages.
        pub const STAGE_COUNT: usize = [$(Stage::$variant),+].len();

        impl Stage {
            /// All stages in run order.
            pub const ALL: [Stage; STAGE_COUNT] = [$(Stage::$variant),+];

            /// Stage name as printed by `bench` (the system's file in `systems/`).
            pub fn name(self) -> &'static str {
                match self {
                    $( Stage::$variant => stringify!($name), )+
                }
            }
        }

        /// Adds the stages `keep` selects to `s`: each its system, then the lap that
        /// times it, the stages chained in run order.
        fn add_stages(s: &mut Schedule, keep: fn(Stage) -> bool) {
            s.configure_sets(($(Stage::$variant,)+).chain());
            $(
                if keep(Stage::$variant) {
                    s.add_systems(
                        ($system, lap(Stage::$variant)).chain().in_set(Stage::$variant),
                    );
                }
            )+
        }
    };
}

stages! {
    /// 1. Envs at a decision point get an action (policy, learner or the batch API's
    /// buffer) and their joint targets (measured angle + Δ, clamped to the limits).
    Act(act) => apply_actions;
    /// 2. Changed targets go to the joints' force-based motors (the PD law solved
    /// implicitly by rapier).
    PdControl(pd_control) => drive_joint_motors;
    /// 3. Top-down Coulomb friction on each object, never reversing its motion.
    TableFriction(table_friction) => apply_table_friction;
    /// 4. One rapier step per shard with an acting env.
    PhysicsStep(physics_step) => step_physics_worlds;
    /// 5. Joint angles and object pose back into components; arms touching and
    /// non-finite states detected at every step.
    Sync(sync) => sync_body_state;
    /// 6. Goals being judged: the squeeze, then the hold test's disturbance runs, each
    /// step measured; a finished test leaves its verdict for the reward stage.
    JudgeGrasp(judge_grasp) => judge_grasps;
    /// 7. Envs whose joints are within tolerance, whose step cap ran out, or whose arms
    /// touched, reach a decision point (`Phase::Deciding`).
    ActionDone(action_done) => finish_actions;
    /// 8. Robot–object contact points (distance ≤ tolerance) into each deciding env's
    /// contact slots.
    CollectContacts(collect_contacts) => collect_object_contacts;
    /// 9. The force-closure test on those contacts.
    Closure(closure) => check_force_closure;
    /// 10. Reward, terminal status and return.
    Reward(reward) => score_transitions;
    /// 11. SARSA(λ) updates and next actions, in env order.
    Learn(learn) => update_learners;
    /// 12. Finished episodes are logged and their envs respawn in place at their next
    /// start (or retire); deciding envs move on to their next phase.
    Reset(reset) => reset_finished_envs;
}

/// Accumulated wall time of each stage, indexed by [`Stage`] (`times.0[Stage::Act as
/// usize]`), charged by the schedule's laps (this module).
#[derive(Resource, Debug, Clone, Default)]
pub struct StageTimes(pub [Duration; STAGE_COUNT]);

/// When the last stage of the running tick ended (or the tick began).
#[derive(Resource, Debug, Clone, Copy)]
pub struct StageClock(pub Instant);

impl Default for StageClock {
    fn default() -> Self {
        StageClock(Instant::now())
    }
}

/// Starts a tick's clock.
fn start_clock(mut clock: ResMut<StageClock>) {
    clock.0 = Instant::now();
}

/// The system that charges the time since the previous lap to `stage`.
fn lap(stage: Stage) -> impl FnMut(ResMut<StageTimes>, ResMut<StageClock>) {
    move |mut times, mut clock| {
        let now = Instant::now();
        times.0[stage as usize] += now - clock.0;
        clock.0 = now;
    }
}

/// Builds the tick schedule: single-threaded executor (rayon is the one pool), the
/// stages chained in run order, each timed by its lap, ambiguities an error.
pub fn build_schedule() -> Schedule {
    tick_schedule(|_| true)
}

/// The tick's stages before [`Stage::Learn`]: what a shard runs in parallel with the
/// others when its envs share learners with envs of other shards
/// ([`crate::sim::engine::LearnerPlan::Shared`]); [`build_learn_schedule`] runs the rest, one
/// shard after another in env order.
pub fn build_collect_schedule() -> Schedule {
    tick_schedule(|st| (st as usize) < Stage::Learn as usize)
}

/// The tick's [`Stage::Learn`] and [`Stage::Reset`], then the first action of every
/// learner-driven env that starts an episode (charged to [`Stage::Act`], whose work it
/// does ahead of the next tick): the part of a tick that reads and updates shared
/// learners, run shard by shard in env order with the learners moved in, once per
/// [`crate::sim::resources::LearnSegment`] of the shard ([`learn::next_learn_segment`] sets
/// each segment's end first).
pub fn build_learn_schedule() -> Schedule {
    let mut s = tick_schedule(|st| (st as usize) >= Stage::Learn as usize);
    s.add_systems(
        learn::next_learn_segment
            .after(start_clock)
            .before(Stage::Learn),
    );
    s.add_systems(
        (learn::choose_pending_first_actions, lap(Stage::Act))
            .chain()
            .after(Stage::Reset),
    );
    s
}

fn tick_schedule(keep: fn(Stage) -> bool) -> Schedule {
    let mut s = Schedule::new(Tick);
    s.set_executor(SingleThreadedExecutor::new());
    s.set_build_settings(ScheduleBuildSettings {
        ambiguity_detection: LogLevel::Error,
        ..Default::default()
    });
    s.add_systems(start_clock.before(Stage::Act));
    add_stages(&mut s, keep);
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_are_listed_once_in_run_order_with_names_from_the_variants() {
        for (i, st) in Stage::ALL.iter().enumerate() {
            assert_eq!(*st as usize, i, "{st:?}");
            // The name is the variant in snake case (and the system's file).
            let mut snake = String::new();
            for (k, c) in format!("{st:?}").chars().enumerate() {
                if c.is_uppercase() && k > 0 {
                    snake.push('_');
                }
                snake.push(c.to_ascii_lowercase());
            }
            assert_eq!(st.name(), snake);
            let file = format!("{}/systems/{}.rs", env!("CARGO_MANIFEST_DIR"), st.name());
            assert!(std::path::Path::new(&file).exists(), "{file}");
        }
        assert_eq!(STAGE_COUNT, 12);
    }
}
