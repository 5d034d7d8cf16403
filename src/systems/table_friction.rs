//! Stage 3: top-down Coulomb friction between the table and each object.

use bevy_ecs::prelude::*;
use rapier2d::prelude::Vector;

use super::table_ref;
use crate::components::{EnvState, Object, Phase};
use crate::engine::SimConfig;
use crate::shard::ShardPhysics;

/// Takes the impulse of one step of table friction off the object of every env the
/// coming physics step integrates (when any env of the shard acts, every env that is not
/// idle is stepped, so every such object slides on the table): the linear speed drops by
/// μ g dt and the spin by μ m g r_f dt / I (r_f the footprint's mean lever arm), each
/// clamped at zero so friction never reverses the motion.
pub fn apply_table_friction(
    cfg: Res<SimConfig>,
    mut shard: ResMut<ShardPhysics>,
    envs: Query<&EnvState>,
    objects: Query<&Object>,
) {
    table_ref!(envs, envs);
    table_ref!(objects, objects);
    let shard = shard.bypass_change_detection();
    let p = &cfg.scenario.physics;
    let dv = p.mu_table * p.gravity * p.dt;
    let o = &cfg.object;
    let dw = p.mu_table * o.mass * p.gravity * o.friction_radius * p.dt / o.inertia.max(1e-12);
    if !envs.iter().any(|e| e.phase == Phase::Acting) {
        return;
    }
    for (env, obj) in envs.iter().zip(objects) {
        if env.phase == Phase::Idle {
            continue;
        }
        // Read first and write only what changes: a mutable borrow marks the body
        // modified, which makes rapier rebuild the world's joint constraints.
        let Some(rb) = shard.bodies.get(obj.body) else {
            continue;
        };
        let (v, w) = (rb.linvel(), rb.angvel());
        if v == Vector::ZERO && w == 0.0 {
            continue;
        }
        let speed = v.length();
        let nv = if speed <= dv {
            Vector::ZERO
        } else {
            v * (1.0 - dv / speed)
        };
        let nw = if w.abs() <= dw {
            0.0
        } else {
            w - dw * w.signum()
        };
        if let Some(rb) = shard.bodies.get_mut(obj.body) {
            rb.set_linvel(nv, true);
            rb.set_angvel(nw, true);
        }
    }
}
