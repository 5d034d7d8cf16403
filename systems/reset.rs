//! Stage 12: finished episodes are logged; their envs respawn in place.

use bevy_ecs::prelude::*;

use super::tables::{table_mut, table_ref};
use crate::sim::components::start_state;
use crate::sim::components::{Arm, Contact, EnvRng, EnvState, Link, Object, Outcome, Phase};
use crate::sim::episode::TableFriction;
use crate::sim::hold::{begin_squeeze, GraspCheck, GraspState};
use crate::sim::noise::{draw_episode, perturb_state};
use crate::sim::resources::{
    EpisodeLog, EpisodeRecord, LearnSegment, Live, RunStats, SimConfig, Starts,
};
use crate::sim::shard::ShardPhysics;

/// Moves every deciding env of the current [`LearnSegment`] (all envs, except in the
/// learner part of a tick of shared learners) on, in env order: a goal to be judged starts its squeeze
/// ([`begin_squeeze`]); an ended episode is logged and its env reset at its next start (batch API: parked in `Ended` until the next `step`), a
/// continuing one goes to its next decision (batch API: `Waiting`). Every env in
/// `Reset` is reset in place — or, when its episodes are used up, retired: `Idle`, its
/// bodies out of the simulation.
#[allow(clippy::too_many_arguments)]
pub fn reset_finished_envs(
    cfg: Res<SimConfig>,
    starts: Res<Starts>,
    mut log: ResMut<EpisodeLog>,
    mut stats: ResMut<RunStats>,
    mut live: ResMut<Live>,
    mut shard: ResMut<ShardPhysics>,
    mut envs: Query<&mut EnvState>,
    mut links: Query<&mut Link>,
    arms: Query<&Arm>,
    mut objects: Query<&mut Object>,
    contacts: Query<&Contact>,
    mut rngs: Query<&mut EnvRng>,
    mut checks: Query<&mut GraspCheck>,
    seg: Res<LearnSegment>,
) {
    table_mut!(envs, envs);
    table_mut!(links, links);
    table_ref!(arms, arms);
    table_mut!(objects, objects);
    table_ref!(contacts, contacts);
    table_mut!(rngs, rngs);
    table_mut!(checks, checks);
    let shard = shard.bypass_change_detection();
    let sc = &cfg.scenario;
    let plan = &starts.0;
    let l = cfg.links_per_env;
    let r = seg.range(envs.len());
    for (slot, ((((((env, links), arms), obj), pool), rng), check)) in envs
        .iter_mut()
        .zip(links.chunks_mut(l))
        .zip(arms.chunks(2))
        .zip(objects.iter_mut())
        .zip(contacts.chunks(cfg.contact_slots))
        .zip(rngs.iter_mut())
        .zip(checks.iter_mut())
        .enumerate()
        .skip(r.start)
        .take(r.len())
    {
        if env.phase == Phase::Squeeze {
            begin_squeeze(sc, check, arms, links, obj.pose, obj.com);
            env.phase = Phase::Judging { part: 0, step: 0 };
            continue;
        }
        if let Phase::Deciding { outcome } = env.phase {
            env.phase = match (outcome, cfg.batch) {
                (Some(outcome), batch) => {
                    stats.count(outcome);
                    if log.enabled {
                        // A judged goal's object has since been squeezed and shaken:
                        // its record keeps the goal decision's pose.
                        let judged = cfg.judge && outcome == Outcome::Goal;
                        let (pose, com) = if judged {
                            (check.goal_pose, check.goal_com)
                        } else {
                            (obj.pose, obj.com)
                        };
                        if outcome == Outcome::Goal {
                            let record = log.records.len() as u32;
                            log.grasps.push(GraspState::capture(pool, com, record));
                        }
                        log.records.push(EpisodeRecord {
                            env: env.index,
                            episode: env.episodes_done,
                            start: env.start,
                            outcome,
                            ret: env.ret,
                            steps: env.actions_taken,
                            final_pose: pose,
                            touchers: env.touchers,
                            epsilon: None,
                            hold: if judged { check.result } else { None },
                            closures: env.closures,
                            env_steps: env.env_steps,
                        });
                    }
                    env.episodes_done += 1;
                    if batch {
                        Phase::Ended(outcome)
                    } else {
                        Phase::Reset
                    }
                }
                (None, true) => Phase::Waiting,
                (None, false) => Phase::Decide,
            };
        }
        if env.phase != Phase::Reset {
            continue;
        }
        if env.episodes_left == 0 {
            env.phase = Phase::Idle;
            live.0 -= 1;
            shard.retire_env(slot);
            continue;
        }
        if env.episodes_left != u32::MAX {
            env.episodes_left -= 1;
        }
        let (start, physics) = draw_episode(
            sc,
            &mut rng.0,
            plan.start(env.index as usize, env.start_cursor),
        );
        env.start_cursor = env.start_cursor.wrapping_add(1);
        shard.reset_env(sc, slot, env.offset, start);
        if sc.noise.draws_physics() {
            shard.apply_episode_physics(sc, slot, &physics);
        }
        obj.physics = physics;
        obj.table = TableFriction::new(physics.mu_table, &sc.physics, &cfg.object);
        for link in links.iter_mut() {
            link.angle = 0.0;
            link.velocity = 0.0;
            link.target = 0.0;
            link.target_dirty = false;
        }
        obj.pose = start;
        obj.com = glam::Vec2::new(start[0], start[1]);
        obj.speed = 0.0;
        let mut obs = start_state(sc, start);
        perturb_state(sc, &mut rng.0, &mut obs);
        begin_episode(env, obs, start, cfg.batch);
    }
}

/// Clears an env's episode state for a new episode from `start`.
pub fn begin_episode(
    env: &mut EnvState,
    obs: crate::sim::components::StateVec,
    start: [f32; 3],
    batch: bool,
) {
    env.phase = if batch { Phase::Waiting } else { Phase::Decide };
    env.start = start;
    env.obs = obs;
    env.prev_obs = obs;
    env.next_action = None;
    env.steps_in_action = 0;
    env.actions_taken = 0;
    env.ret = 0.0;
    env.discount = 1.0;
    env.reward = 0.0;
    env.arms_touched = false;
    env.non_finite = false;
    env.contact_count = 0;
    env.touchers = 0;
    env.closure = false;
    env.closures = 0;
    env.env_steps = 0;
}
