//! Stage 6: the squeeze and hold test of every goal being judged ([`crate::sim::hold`]).

use bevy_ecs::prelude::*;

use super::tables::table_mut;
use crate::scenario::GoalCondition;
use crate::sim::components::{EnvState, Link, Object, Phase};
use crate::sim::hold::{begin_run, disturbance, end_runs, run_count, snapshot, wrap_angle};
use crate::sim::hold::{GraspCheck, HoldResult};
use crate::sim::resources::SimConfig;
use crate::sim::shard::ShardPhysics;
use crate::sim::step::StepParams;

/// Advances every env in [`Phase::Judging`] by the physics step just taken: the squeeze
/// (part 0) counts its steps and, at its end, the squeezed grasp is copied into the env's
/// [`GraspCheck`], the lift verdict read and the first disturbance applied; a
/// disturbance run (part k ≥ 1) measures how far the object moved from the squeezed
/// grasp and ends the test at the first step beyond a threshold, or moves on to the next
/// run (bodies back at the snapshot) when its time is up. A finished test leaves the env
/// [`Phase::Judged`] for the reward stage. With `hold.goal: Held` a grasp that did not
/// hold is put back at its squeezed state, from which the episode goes on.
#[allow(clippy::too_many_arguments)] // one query per component table the stage reads
pub fn judge_grasps(
    cfg: Res<SimConfig>,
    step: Res<StepParams>,
    mut shard: ResMut<ShardPhysics>,
    mut envs: Query<&mut EnvState>,
    mut links: Query<&mut Link>,
    mut objects: Query<&mut Object>,
    mut checks: Query<&mut GraspCheck>,
) {
    table_mut!(envs, envs);
    table_mut!(checks, checks);
    if !envs
        .iter()
        .any(|e| matches!(e.phase, Phase::Judging { .. }))
    {
        return;
    }
    table_mut!(links, links);
    table_mut!(objects, objects);
    let shard = shard.bypass_change_detection();
    let spec = &cfg.scenario.hold;
    let runs = run_count(spec);
    let gravity = cfg.scenario.physics.gravity;
    for (slot, (((env, links), obj), check)) in envs
        .iter_mut()
        .zip(links.chunks_mut(cfg.links_per_env))
        .zip(objects.iter_mut())
        .zip(checks.iter_mut())
        .enumerate()
    {
        let Phase::Judging { part, step: n } = env.phase else {
            continue;
        };
        let n = n + 1;
        let mass = obj.physics.mass;
        let run = |k: u32| disturbance(spec, k, mass, cfg.object.gyration_radius, gravity);
        if part == 0 {
            if u64::from(n) < cfg.squeeze_steps {
                env.phase = Phase::Judging { part, step: n };
                continue;
            }
            snapshot(shard, env.offset, links, obj.body, check);
            let normal = normal_impulse(shard, slot) / step.dt;
            let lift = obj.physics.mu_robot * normal / (mass * gravity).max(1e-12);
            let shift = (check.com - check.goal_com).length();
            let shift = if shift.is_finite() {
                shift
            } else {
                f32::INFINITY
            };
            check.result = Some(HoldResult {
                holds: false,
                displacement: 0.0,
                rotation: 0.0,
                lifts: lift >= 1.0 && shift < spec.max_displacement,
                lift,
                squeeze_shift: shift,
                failed_run: 0,
            });
            if !check.com.is_finite() || env.non_finite {
                if let Some(r) = check.result.as_mut() {
                    r.failed_run = 1;
                }
                // A broken squeeze: no state to go on from.
                env.non_finite = true;
                finish(shard, obj, env, check, f32::INFINITY, f32::INFINITY, false);
                continue;
            }
            begin_run(shard, env.offset, links, obj.body, check, run(0));
            env.phase = Phase::Judging { part: 1, step: 0 };
            continue;
        }
        let d = (obj.com - check.com).length();
        let r = wrap_angle(obj.pose[2] - check.object.angle).abs();
        let broken = !(d.is_finite() && r.is_finite()) || env.non_finite;
        let (d, r) = if broken {
            (f32::INFINITY, f32::INFINITY)
        } else {
            (d, r)
        };
        let result = check.result.get_or_insert(HoldResult {
            holds: false,
            displacement: 0.0,
            rotation: 0.0,
            lifts: false,
            lift: 0.0,
            squeeze_shift: 0.0,
            failed_run: 0,
        });
        result.displacement = result.displacement.max(d);
        result.rotation = result.rotation.max(r);
        let (worst_d, worst_r) = (result.displacement, result.rotation);
        if worst_d >= spec.max_displacement || worst_r >= spec.max_rotation {
            result.failed_run = part;
            finish(shard, obj, env, check, worst_d, worst_r, false);
            if spec.goal == GoalCondition::Held {
                resume_from_squeeze(shard, env, links, obj, check);
                // What the load did (a tunnelled object) is undone with it.
                env.non_finite = false;
            }
        } else if u64::from(n) < cfg.run_steps {
            env.phase = Phase::Judging { part, step: n };
        } else if u32::from(part) < runs {
            begin_run(
                shard,
                env.offset,
                links,
                obj.body,
                check,
                run(u32::from(part)),
            );
            env.phase = Phase::Judging {
                part: part + 1,
                step: 0,
            };
        } else {
            finish(shard, obj, env, check, worst_d, worst_r, true);
        }
    }
}

/// After a grasp that did not hold (`hold.goal: Held`): the env's bodies back at the
/// squeezed grasp, at its velocities, with no load, and the components that mirror them
/// (joint angles and velocities, object pose) read again, so that the episode goes on
/// from there.
fn resume_from_squeeze(
    shard: &mut ShardPhysics,
    env: &EnvState,
    links: &mut [Link],
    obj: &mut Object,
    check: &GraspCheck,
) {
    begin_run(
        shard,
        env.offset,
        links,
        obj.body,
        check,
        crate::sim::hold::Disturbance::NONE,
    );
    for link in links.iter_mut() {
        if let Some((angle, velocity)) = shard.joint_angle(link.joint) {
            link.angle = link.side.sign() * angle;
            link.velocity = link.side.sign() * velocity;
        }
    }
    let o = &check.object;
    obj.pose = [o.position.x, o.position.y, o.angle];
    obj.com = check.com;
    obj.speed = o.linvel.length();
}

/// Ends an env's test with the verdict `held` (worst displacement `d`, turn `r`).
fn finish(
    shard: &mut ShardPhysics,
    obj: &Object,
    env: &mut EnvState,
    check: &mut GraspCheck,
    d: f32,
    r: f32,
    held: bool,
) {
    end_runs(shard, obj.body);
    // (A frame with no step into its action after the first is a verdict, not a
    // decision: `scene::capture`.)
    env.steps_in_action = 0;
    if let Some(result) = check.result.as_mut() {
        result.holds = held;
        result.displacement = d;
        result.rotation = r;
    }
    env.phase = Phase::Judged { held };
}

/// The sum of the normal impulses of env `slot`'s object contacts with the robot over
/// the last step, N·s (the lift verdict's Σ Nᵢ·dt).
fn normal_impulse(shard: &ShardPhysics, slot: usize) -> f32 {
    let mut impulse = 0.0;
    for &c in &shard.envs[slot].object_colliders {
        for pair in shard.narrow.contact_pairs_with(c) {
            let other = if pair.collider1 == c {
                pair.collider2
            } else {
                pair.collider1
            };
            if super::collect_contacts::robot_part(shard, other).is_some() {
                for m in pair.manifolds() {
                    impulse += m.points.iter().map(|p| p.data.impulse.abs()).sum::<f32>();
                }
            }
        }
    }
    impulse
}
