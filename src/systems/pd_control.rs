//! Stage 2: changed joint targets go to the joints' force-based motors.

use bevy_ecs::prelude::*;

use super::table_mut;
use crate::components::Link;
use crate::shard::ShardPhysics;

/// Sends every dirty target to its motor: τ = Kp (q* − q) − Kd q̇, saturated at τ_max,
/// solved implicitly by rapier's `ForceBased` motor. Only changed joints are touched,
/// since each edit makes rapier re-assemble the world's joint constraints.
pub fn drive_joint_motors(mut shard: ResMut<ShardPhysics>, mut links: Query<&mut Link>) {
    table_mut!(links, links);
    let shard = shard.bypass_change_detection();
    for link in links.iter_mut().filter(|l| l.target_dirty) {
        link.target_dirty = false;
        if let Some(j) = shard.joints.get_mut(link.joint, true) {
            if let Some(rev) = j.data.as_revolute_mut() {
                rev.set_motor_position(link.side.sign() * link.target, link.kp, link.kd);
            }
        }
    }
}
