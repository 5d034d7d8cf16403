//! Stage 7: envs whose action ended reach a decision point.

use bevy_ecs::prelude::*;

use super::tables::{table_mut, table_ref};
use crate::sim::components::{Arm, EnvState, Link, Phase};
use crate::sim::resources::RunStats;
use crate::sim::step::StepParams;

/// An acting env's action ends when every active joint is within the joint tolerance of
/// its target ([`StepParams::settled`]), after the step cap, or at once when its arms touched or its state went
/// non-finite.
pub fn finish_actions(
    step: Res<StepParams>,
    mut stats: ResMut<RunStats>,
    mut envs: Query<&mut EnvState>,
    links: Query<&Link>,
    arms: Query<&Arm>,
) {
    table_mut!(envs, envs);
    table_ref!(links, links);
    table_ref!(arms, arms);
    let cap = step.step_cap;
    let mut decided = 0;
    for ((env, links), arms) in envs
        .iter_mut()
        .zip(links.chunks(step.links_per_env()))
        .zip(arms.chunks(2))
    {
        if env.phase != Phase::Acting {
            continue;
        }
        env.steps_in_action += 1;
        if step.settled(arms, links)
            || env.steps_in_action >= cap
            || env.arms_touched
            || env.non_finite
        {
            env.phase = Phase::Deciding { outcome: None };
            decided += 1;
        }
    }
    stats.decisions += decided;
}
