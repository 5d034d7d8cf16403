//! Stage 1: envs at a decision point get an action and their joint targets.

use bevy_ecs::prelude::*;

use super::learn::choose_first_actions;
use super::tables::{table_mut, table_ref};
use crate::sim::components::{Arm, Eligibility, EnvRng, EnvState, Link, Phase};
use crate::sim::noise::perturb_targets;
use crate::sim::plan::PolicyKind;
use crate::sim::resources::{ActionBuffer, BatchCommand, Learners, SimConfig};
use crate::sim::step::StepParams;

/// First carries out the batch API's [`BatchCommand`] (envs released from waiting, or
/// sent to their next episode). Then gives every env in [`Phase::Decide`] its action: the learner's pending choice, the
/// batch API's buffer, or the fixed policy; then sets the joint targets of its active
/// arms ([`StepParams::set_arm_targets`]).
#[allow(clippy::too_many_arguments)] // one query per component table the stage reads
pub fn apply_actions(
    cfg: Res<SimConfig>,
    step: Res<StepParams>,
    buffer: Res<ActionBuffer>,
    mut command: ResMut<BatchCommand>,
    mut envs: Query<&mut EnvState>,
    mut rngs: Query<&mut EnvRng>,
    mut links: Query<&mut Link>,
    arms: Query<&Arm>,
    mut learners: ResMut<Learners>,
    mut traces: Query<&mut Eligibility>,
) {
    table_mut!(envs, envs);
    table_mut!(rngs, rngs);
    table_mut!(links, links);
    table_ref!(arms, arms);
    let command = std::mem::take(command.bypass_change_detection());
    if command != BatchCommand::None {
        for (slot, env) in envs.iter_mut().enumerate() {
            env.phase = match (command, env.phase) {
                (_, Phase::Idle) => Phase::Idle,
                (BatchCommand::ResetAll, _) => Phase::Reset,
                (BatchCommand::ReleaseMarked, phase) => {
                    match (
                        buffer.0.get(slot).is_some_and(|&a| a != ActionBuffer::HOLD),
                        phase,
                    ) {
                        (true, Phase::Waiting) => Phase::Decide,
                        (true, Phase::Ended(_)) => Phase::Reset,
                        (_, phase) => phase,
                    }
                }
                (BatchCommand::ResetMarked, phase) => {
                    if buffer.0.get(slot).is_some_and(|&m| m != 0) {
                        Phase::Reset
                    } else {
                        phase
                    }
                }
                (_, Phase::Waiting) => Phase::Decide,
                (_, Phase::Ended(_)) => Phase::Reset,
                (_, phase) => phase,
            };
        }
    }
    if !learners.0.is_empty() {
        table_mut!(traces, traces);
        choose_first_actions(&cfg, learners.bypass_change_detection(), envs, rngs, traces);
    }
    let actions = step.actions;
    for (slot, (((env, rng), links), arms)) in envs
        .iter_mut()
        .zip(rngs.iter_mut())
        .zip(links.chunks_mut(step.links_per_env()))
        .zip(arms.chunks(2))
        .enumerate()
    {
        if env.phase != Phase::Decide {
            continue;
        }
        let a = match (env.next_action.take(), cfg.policy) {
            (Some(a), _) => a as usize,
            (None, PolicyKind::Base) => 0,
            (None, PolicyKind::Random) => step.random_action(&mut rng.0),
            (None, PolicyKind::External) => buffer.0[slot] as usize % actions,
            // The learn stage chooses a learner's actions; without one, the base action.
            (None, PolicyKind::Learner { .. }) => 0,
        };
        env.action = a as u16;
        env.phase = Phase::Acting;
        env.steps_in_action = 0;
        env.arms_touched = false;
        step.set_arm_targets(arms, links, a);
        perturb_targets(&cfg.scenario, &mut rng.0, arms, links);
    }
}
