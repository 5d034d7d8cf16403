//! Stage 4: one rapier step per shard that has an acting env.

use std::time::Instant;

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use super::{table_mut, table_ref, Stage};
use crate::components::{EnvState, Phase};
use crate::engine::{RunStats, SimConfig, StageTimes};
use crate::shard::ShardPhysics;

/// Steps every shard with at least one acting env, shards in parallel. A shard whose
/// envs all wait (decided, ended or idle) is not stepped; in a packed shard with one
/// acting env, its waiting neighbours are stepped too (their motors hold them).
pub fn step_physics_worlds(
    cfg: Res<SimConfig>,
    mut times: ResMut<StageTimes>,
    mut stats: ResMut<RunStats>,
    mut shards: Query<&mut ShardPhysics>,
    envs: Query<&EnvState>,
) {
    let t0 = Instant::now();
    table_mut!(shards, shards);
    table_ref!(envs, envs);
    let stepped: u64 = shards
        .par_iter_mut()
        .zip(envs.par_chunks(cfg.k))
        .map(|(shard, envs)| {
            let acting = envs.iter().filter(|e| e.phase == Phase::Acting).count() as u64;
            shard.awake = acting > 0;
            if shard.awake {
                shard.step();
            }
            acting
        })
        .sum();
    stats.ticks += 1;
    stats.env_steps += stepped;
    times.add(Stage::PhysicsStep, t0);
}
