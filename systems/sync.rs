//! Stage 5: joint angles and object poses back into components; arms touching and
//! non-finite states detected at every physics step.

use bevy_ecs::prelude::*;

use super::tables::{table_mut, table_ref};
use crate::sim::components::{Arm, EnvState, Link, Object, Phase, Side};
use crate::sim::resources::{RunStats, SimConfig};
use crate::sim::shard::{ColliderTag, ShardPhysics};
use crate::sim::step::StepParams;
use rapier2d::prelude::{ColliderHandle, Pose};

/// Copies the measured state of every stepped env (acting, or being judged) into its
/// components; while acting, whether the right arm's links (its [`Arm`]'s rows) touch
/// the left arm's is watched.
#[allow(clippy::too_many_arguments)] // one query per component table the stage reads
pub fn sync_body_state(
    cfg: Res<SimConfig>,
    step: Res<StepParams>,
    shard: Res<ShardPhysics>,
    mut envs: Query<&mut EnvState>,
    mut links: Query<&mut Link>,
    mut objects: Query<&mut Object>,
    arms: Query<&Arm>,
    mut stats: ResMut<RunStats>,
) {
    table_mut!(envs, envs);
    table_mut!(links, links);
    table_mut!(objects, objects);
    table_ref!(arms, arms);
    let shard: &ShardPhysics = &shard;
    let l = cfg.links_per_env;
    let tol = step.contact_tolerance;
    if !shard.awake {
        return;
    }
    for (slot, (((env, links), obj), arms)) in envs
        .iter_mut()
        .zip(links.chunks_mut(l))
        .zip(objects.iter_mut())
        .zip(arms.chunks(2))
        .enumerate()
    {
        if !env.phase.is_stepped() {
            continue;
        }
        let mut finite = true;
        for link in links.iter_mut() {
            let Some((angle, velocity)) = shard.joint_angle(link.joint) else {
                continue;
            };
            link.angle = link.side.sign() * angle;
            link.velocity = link.side.sign() * velocity;
            finite &= link.angle.is_finite() && link.velocity.is_finite();
        }
        let rb = &shard.bodies[obj.body];
        let t = rb.translation() - env.offset;
        obj.pose = [t.x, t.y, rb.rotation().angle()];
        obj.com = rb.center_of_mass() - env.offset;
        obj.speed = rb.linvel().length();
        finite &= obj.pose.iter().all(|v| v.is_finite()) && obj.speed.is_finite();
        let tunnelled = finite && tunnelled(&cfg, shard, links, rb.position(), env.offset);
        stats.tunnelled += tunnelled as u64;
        env.non_finite |= !finite || tunnelled;
        if env.phase == Phase::Acting && !env.arms_touched {
            // Touching is mutual: the right arm's links against the left arm's.
            let right = links[arms[0].link_range()].iter().map(|l| l.collider);
            env.arms_touched = right_touches_left(shard, slot as u32, right, tol);
        }
    }
}

/// True when one of the `right` arm's colliders of env `slot` is within `tol` of a
/// left-arm link of that env (read from the narrow phase's manifolds).
pub fn right_touches_left(
    shard: &ShardPhysics,
    slot: u32,
    mut right: impl Iterator<Item = ColliderHandle>,
    tol: f32,
) -> bool {
    right.any(|collider| {
        shard.narrow.contact_pairs_with(collider).any(|pair| {
            let other = if pair.collider1 == collider {
                pair.collider2
            } else {
                pair.collider1
            };
            let left = matches!(
                shard.colliders.get(other).and_then(|c| ColliderTag::decode(c.user_data)),
                Some(ColliderTag::Link { slot: s, side: Side::Left, .. }) if s == slot
            );
            left && pair
                .manifolds()
                .iter()
                .any(|m| m.points.iter().any(|p| p.dist <= tol))
        })
    })
}

/// True when a point inside one of the object's convex parts (`cfg.part_centres`, placed
/// by the object body's pose `object`; env at `offset`) lies inside the torso box or
/// inside a link capsule: the object has tunnelled into the robot. The centre of mass
/// would not do: a non-convex object's may lie outside it, where a link may rightly be.
fn tunnelled(
    cfg: &SimConfig,
    shard: &ShardPhysics,
    links: &[Link],
    object: &Pose,
    offset: glam::Vec2,
) -> bool {
    let robot = &cfg.scenario.robot;
    cfg.part_centres.iter().any(|&centre| {
        let world = *object * centre;
        let d = (world - offset - glam::Vec2::from(robot.torso_center)).abs();
        if d.x < robot.torso_half_extents[0] && d.y < robot.torso_half_extents[1] {
            return true;
        }
        links.iter().any(|link| {
            let rb = &shard.bodies[link.body];
            let axis = *rb.rotation() * glam::Vec2::X * link.half_length;
            let (a, ab) = (rb.translation() - axis, 2.0 * axis);
            let t = ((world - a).dot(ab) / ab.length_squared().max(1e-12)).clamp(0.0, 1.0);
            (a + ab * t - world).length() < link.radius
        })
    })
}
