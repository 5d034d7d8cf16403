//! Stage 3: top-down Coulomb friction between the table and each object.

use std::time::Instant;

use bevy_ecs::prelude::*;
use rapier2d::prelude::Vector;

use super::{table_ref, Stage};
use crate::components::{EnvState, Object, Phase};
use crate::engine::{SimConfig, StageTimes};
use crate::shard::ShardPhysics;

/// Takes the impulse of one step of table friction off the object of every env the
/// coming physics step integrates (when any env of the shard acts, every env that is not
/// idle is stepped, so every such object slides on the table): the linear speed drops by
/// μ g dt and the spin by μ m g r_f dt / I (r_f the footprint's mean lever arm), each
/// clamped at zero so friction never reverses the motion.
pub fn apply_table_friction(
    cfg: Res<SimConfig>,
    mut times: ResMut<StageTimes>,
    mut shard: ResMut<ShardPhysics>,
    envs: Query<&EnvState>,
    objects: Query<&Object>,
) {
    let t0 = Instant::now();
    table_ref!(envs, envs);
    table_ref!(objects, objects);
    let shard = shard.bypass_change_detection();
    let p = &cfg.scenario.physics;
    let dv = p.mu_table * p.gravity * p.dt;
    let o = &cfg.object;
    let dw = p.mu_table * o.mass * p.gravity * o.friction_radius * p.dt / o.inertia.max(1e-12);
    if !envs.iter().any(|e| e.phase == Phase::Acting) {
        times.add(Stage::TableFriction, t0);
        return;
    }
    for (env, obj) in envs.iter().zip(objects) {
        if env.phase == Phase::Idle {
            continue;
        }
        let rb = &mut shard.bodies[obj.body];
        let v = rb.linvel();
        let speed = v.length();
        if speed > 0.0 {
            let nv = if speed <= dv {
                Vector::ZERO
            } else {
                v * (1.0 - dv / speed)
            };
            rb.set_linvel(nv, true);
        }
        let w = rb.angvel();
        if w != 0.0 {
            let nw = if w.abs() <= dw {
                0.0
            } else {
                w - dw * w.signum()
            };
            rb.set_angvel(nw, true);
        }
    }
    times.add(Stage::TableFriction, t0);
}
