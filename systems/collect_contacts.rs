//! Stage 8: robot–object contact points of the deciding envs into their contact slots.

use bevy_ecs::prelude::*;

use super::tables::table_mut;
use crate::grasp::closure::ContactPoint;
use crate::sim::components::{Contact, EnvState, Phase, Toucher};
use crate::sim::resources::SimConfig;
use crate::sim::shard::{ColliderTag, ShardPhysics};
use crate::sim::step::StepParams;
use rapier2d::prelude::ColliderHandle;

/// Refills each deciding env's contact pool in place from its shard's contact
/// manifolds: every tracked point between the object and a link or the torso whose
/// distance is at most the contact tolerance, with its point on the object's surface
/// and the inward normal, in the torso frame.
pub fn collect_object_contacts(
    cfg: Res<SimConfig>,
    step: Res<StepParams>,
    shard: Res<ShardPhysics>,
    mut envs: Query<&mut EnvState>,
    mut contacts: Query<&mut Contact>,
) {
    table_mut!(envs, envs);
    table_mut!(contacts, contacts);
    let shard: &ShardPhysics = &shard;
    let slots = cfg.contact_slots;
    let tol = step.contact_tolerance;
    for (slot, (env, pool)) in envs.iter_mut().zip(contacts.chunks_mut(slots)).enumerate() {
        if matches!(env.phase, Phase::Deciding { .. }) {
            let n = fill_contacts(shard, slot, env.offset, pool, tol);
            env.contact_count = n as u16;
            env.touchers = pool[..n].iter().fold(0, |m, c| m | c.toucher.bit());
        }
    }
}

/// The robot part a collider of `shard` is (torso or link), `None` for anything else.
pub fn robot_part(shard: &ShardPhysics, collider: ColliderHandle) -> Option<Toucher> {
    match shard
        .colliders
        .get(collider)
        .and_then(|c| ColliderTag::decode(c.user_data))
    {
        Some(ColliderTag::Torso { .. }) => Some(Toucher::Torso),
        Some(ColliderTag::Link { side, index, .. }) => Some(Toucher::Link { side, index }),
        _ => None,
    }
}

/// Fills `pool` with the object contacts of env `slot` (cell origin `offset`) of
/// `shard`, points and normals in the env's torso frame; returns how many were found (at
/// most the pool's size).
pub fn fill_contacts(
    shard: &ShardPhysics,
    slot: usize,
    offset: glam::Vec2,
    pool: &mut [Contact],
    tol: f32,
) -> usize {
    for c in pool.iter_mut() {
        c.active = false;
    }
    let mut n = 0;
    for &obj in &shard.envs[slot].object_colliders {
        for pair in shard.narrow.contact_pairs_with(obj) {
            let obj_first = pair.collider1 == obj;
            let other = if obj_first {
                pair.collider2
            } else {
                pair.collider1
            };
            let Some(toucher) = robot_part(shard, other) else {
                continue;
            };
            let obj_pos = shard.colliders[obj].position();
            for m in pair.manifolds() {
                let inward = if obj_first {
                    -m.data.normal
                } else {
                    m.data.normal
                };
                for p in m.points.iter().filter(|p| p.dist <= tol) {
                    if n == pool.len() {
                        return n;
                    }
                    let local = if obj_first { p.local_p1 } else { p.local_p2 };
                    let world = *obj_pos * local;
                    pool[n] = Contact {
                        active: true,
                        point: ContactPoint {
                            point: world - offset,
                            normal: inward,
                        },
                        toucher,
                    };
                    n += 1;
                }
            }
        }
    }
    n
}
