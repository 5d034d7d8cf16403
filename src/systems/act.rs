//! Stage 1: envs at a decision point get an action and their joint targets.

use bevy_ecs::prelude::*;
use rand::RngExt;

use super::learn::choose_first_actions;
use super::table_mut;
use crate::components::{Eligibility, EnvRng, EnvState, Link, Phase};
use crate::engine::{ActionBuffer, Learners, PolicyKind, SimConfig};

/// Joint delta of `digit` (0: +Δ, 1: 0, 2: −Δ).
fn digit_delta(digit: usize, delta: f32) -> f32 {
    match digit {
        0 => delta,
        1 => 0.0,
        _ => -delta,
    }
}

/// Sets the targets of one env's links for `action`: base-3 digits, the first link of
/// the first driven arm most significant; mirrored arms share one set of digits.
pub fn set_targets(links: &mut [Link], action: usize, driven: usize, delta: f32) {
    let n = links.len() / 2;
    for (k, link) in links.iter_mut().enumerate() {
        if !link.active {
            continue;
        }
        // Digit position of this joint among the driven joints.
        let pos = if driven > n { k } else { k % n };
        let digit = (action / 3usize.pow((driven - 1 - pos) as u32)) % 3;
        let d = digit_delta(digit, delta);
        link.target = (link.angle + d).clamp(link.limits[0], link.limits[1]);
        link.target_dirty = true;
    }
}

/// Gives every env in [`Phase::Decide`] its action: the learner's pending choice, the
/// batch API's buffer, or the fixed policy; then sets its joint targets.
#[allow(clippy::too_many_arguments)] // one query per component table the stage reads
pub fn apply_actions(
    cfg: Res<SimConfig>,
    buffer: Res<ActionBuffer>,
    mut envs: Query<&mut EnvState>,
    mut rngs: Query<&mut EnvRng>,
    mut links: Query<&mut Link>,
    mut learners: ResMut<Learners>,
    mut traces: Query<&mut Eligibility>,
) {
    table_mut!(envs, envs);
    table_mut!(rngs, rngs);
    table_mut!(links, links);
    if !learners.0.is_empty() {
        table_mut!(traces, traces);
        let train = matches!(cfg.policy, PolicyKind::Learner { train: true });
        choose_first_actions(
            train,
            cfg.state_dim,
            learners.bypass_change_detection(),
            envs,
            rngs,
            traces,
        );
    }
    let actions = cfg.actions;
    let driven = cfg.scenario.driven_joints();
    let delta = cfg.scenario.control.delta;
    for (slot, ((env, rng), links)) in envs
        .iter_mut()
        .zip(rngs.iter_mut())
        .zip(links.chunks_mut(cfg.links_per_env))
        .enumerate()
    {
        if env.phase != Phase::Decide {
            continue;
        }
        let a = match (env.next_action.take(), cfg.policy) {
            (Some(a), _) => a as usize,
            (None, PolicyKind::Base) => 0,
            (None, PolicyKind::Random) => rng.0.random_range(0..actions),
            (None, PolicyKind::External) => buffer.0[slot] as usize % actions,
            // The learn stage chooses a learner's actions; without one, the base action.
            (None, PolicyKind::Learner { .. }) => 0,
        };
        env.action = a as u16;
        env.phase = Phase::Acting;
        env.steps_in_action = 0;
        env.arms_touched = false;
        set_targets(links, a, driven, delta);
    }
}
