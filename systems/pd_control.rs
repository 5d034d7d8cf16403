//! Stage 2: changed joint targets go to the joints' force-based motors.

use bevy_ecs::prelude::*;

use super::tables::table_mut;
use crate::sim::components::Link;
use crate::sim::shard::ShardPhysics;

/// Sends every changed target to its joint's motor ([`crate::sim::step::drive_motors`]).
pub fn drive_joint_motors(mut shard: ResMut<ShardPhysics>, mut links: Query<&mut Link>) {
    table_mut!(links, links);
    let shard = shard.bypass_change_detection();
    crate::sim::step::drive_motors(&mut shard.joints, links);
}
