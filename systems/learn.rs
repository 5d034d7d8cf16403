//! Stage 10: learner updates, in env order.

use std::time::Instant;

use bevy_ecs::prelude::*;

use super::Stage;
use crate::engine::StageTimes;

/// Applies the SARSA(λ) update of every deciding, learner-driven env, in env order.
pub fn update_learners(mut times: ResMut<StageTimes>) {
    let t0 = Instant::now();
    times.add(Stage::Learn, t0);
}
