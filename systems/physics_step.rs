//! Stage 4: one rapier step of the shard's world, if any of its envs is acting.

use bevy_ecs::prelude::*;

use super::tables::table_mut;
use crate::sim::components::EnvState;
use crate::sim::resources::RunStats;
use crate::sim::shard::ShardPhysics;

/// Steps the shard's world when at least one env is acting or having its grasp judged.
/// When none is (all decided, ended or idle), the world is not stepped; in a packed
/// shard with one stepped env, its waiting neighbours are stepped too (their motors hold
/// them).
pub fn step_physics_worlds(
    mut stats: ResMut<RunStats>,
    mut shard: ResMut<ShardPhysics>,
    mut envs: Query<&mut EnvState>,
) {
    table_mut!(envs, envs);
    let shard = shard.bypass_change_detection();
    let mut acting = 0;
    for env in envs.iter_mut().filter(|e| e.phase.is_stepped()) {
        env.env_steps += 1;
        acting += 1;
    }
    shard.awake = acting > 0;
    if shard.awake {
        shard.step();
    }
    stats.ticks += 1;
    stats.env_steps += acting;
}
