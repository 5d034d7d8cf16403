//! Stage 3: top-down Coulomb friction between the table and each object.

use bevy_ecs::prelude::*;

use super::tables::table_ref;
use crate::sim::components::{EnvState, Object, Phase};
use crate::sim::resources::SimConfig;
use crate::sim::shard::ShardPhysics;

/// Takes one step of table friction ([`crate::sim::episode::TableFriction::apply`]) off the
/// object of every env the coming physics step integrates: when any env of the shard
/// is stepped, every env that is not idle is, so every such object slides on the table
/// (with its episode's friction) — except an object under the hold test's disturbances,
/// which is lifted off the table (unless `hold.table_friction`). Objects at rest are
/// only read.
pub fn apply_table_friction(
    cfg: Res<SimConfig>,
    mut shard: ResMut<ShardPhysics>,
    envs: Query<&EnvState>,
    objects: Query<&Object>,
) {
    table_ref!(envs, envs);
    table_ref!(objects, objects);
    let shard = shard.bypass_change_detection();
    let lifted_keeps_table = cfg.scenario.hold.table_friction;
    if envs.iter().any(|e| e.phase.is_stepped()) {
        for (env, obj) in envs.iter().zip(objects) {
            let lifted = matches!(env.phase, Phase::Judging { part, .. } if part > 0);
            if env.phase != Phase::Idle && (!lifted || lifted_keeps_table) {
                obj.table.apply(&mut shard.bodies, obj.body);
            }
        }
    }
}
