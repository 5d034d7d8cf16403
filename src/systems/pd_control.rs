//! Stage 2: changed joint targets go to the joints' force-based motors.

use std::time::Instant;

use bevy_ecs::prelude::*;

use super::{table_mut, Stage};
use crate::components::Link;
use crate::engine::StageTimes;
use crate::shard::ShardPhysics;

/// Sends every changed target to its joint's motor ([`crate::step::drive_motors`]).
pub fn drive_joint_motors(
    mut times: ResMut<StageTimes>,
    mut shard: ResMut<ShardPhysics>,
    mut links: Query<&mut Link>,
) {
    let t0 = Instant::now();
    table_mut!(links, links);
    let shard = shard.bypass_change_detection();
    crate::step::drive_motors(&mut shard.joints, links);
    times.add(Stage::PdControl, t0);
}
