//! Stage 3: top-down Coulomb friction between the table and each object.

use bevy_ecs::prelude::*;

use super::table_ref;
use crate::components::{EnvState, Object, Phase};
use crate::shard::ShardPhysics;
use crate::step::StepParams;

/// Takes one step of table friction ([`crate::step::TableFriction::apply`]) off the
/// object of every env the coming physics step integrates: when any env of the shard
/// acts, every env that is not idle is stepped, so every such object slides on the
/// table. Objects at rest are only read.
pub fn apply_table_friction(
    step: Res<StepParams>,
    mut shard: ResMut<ShardPhysics>,
    envs: Query<&EnvState>,
    objects: Query<&Object>,
) {
    table_ref!(envs, envs);
    table_ref!(objects, objects);
    let shard = shard.bypass_change_detection();
    if envs.iter().any(|e| e.phase == Phase::Acting) {
        for (env, obj) in envs.iter().zip(objects) {
            if env.phase != Phase::Idle {
                step.table.apply(&mut shard.bodies, obj.body);
            }
        }
    }
}
