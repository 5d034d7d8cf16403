//! Stage 11: learner updates and next actions, in env order.

use bevy_ecs::prelude::*;

use super::tables::{table_mut, table_ref};
use crate::sim::components::{Eligibility, EnvRng, EnvState, Outcome, Phase};
use crate::sim::plan::{LearnerRef, PolicyKind};
use crate::sim::resources::{LearnSegment, Learners, SimConfig};

/// Sets where this run of a tick's learner part ends ([`LearnSegment`]): after the first
/// env from `start` on whose episode ended at this decision (the reset stage begins its
/// next episode and its first action is chosen now) if a later env of the shard decides
/// at this tick too, else after the shard's last env. With one env per world every
/// learner sees the updates and first actions in env order, one env at a time (the
/// update of env i, its first action, then env i + 1's update); cut so, a world of K
/// envs gives its learners the same sequence whatever K, and with it the same ε = 1/t
/// and the same weights at each choice.
pub fn next_learn_segment(mut seg: ResMut<LearnSegment>, envs: Query<&EnvState>) {
    table_ref!(envs, envs);
    let start = seg.start.min(envs.len());
    let deciding = |e: &EnvState| matches!(e.phase, Phase::Deciding { .. });
    let ended = |e: &EnvState| matches!(e.phase, Phase::Deciding { outcome: Some(_) });
    let cut = (start..envs.len()).find(|&i| ended(&envs[i]) && envs[i + 1..].iter().any(deciding));
    seg.end = cut.map_or(envs.len(), |i| i + 1);
}

/// For every deciding, learner-driven env, in env order: the SARSA(λ) update of the
/// transition (s, a, r, s′) just completed and, unless the episode ended, the next
/// action a′ (ε-greedy while training, greedy otherwise). Terminal states update
/// towards r (a time-out too, when it is a failure state); a time-out under
/// `control.timeout: Truncate` bootstraps from the greedy value of s′ (a time limit,
/// not a state of the MDP). A `NonFinite` ending (the simulation broke) is not learned
/// from.
pub fn update_learners(
    cfg: Res<SimConfig>,
    mut learners: ResMut<Learners>,
    mut envs: Query<&mut EnvState>,
    mut rngs: Query<&mut EnvRng>,
    mut traces: Query<&mut Eligibility>,
    seg: Res<LearnSegment>,
) {
    if learners.0.is_empty() {
        return;
    }
    table_mut!(envs, envs);
    table_mut!(rngs, rngs);
    table_mut!(traces, traces);
    let r = seg.range(envs.len());
    let (envs, rngs, traces) = (&mut envs[r.clone()], &mut rngs[r.clone()], &mut traces[r]);
    let learners = learners.bypass_change_detection();
    let train = matches!(cfg.policy, PolicyKind::Learner { train: true });
    let d = cfg.state_dim;
    let timeout = cfg.scenario.control.timeout;
    for ((env, rng), tr) in envs.iter_mut().zip(rngs.iter_mut()).zip(traces.iter_mut()) {
        let (Some(li), Phase::Deciding { outcome }) = (env.learner, env.phase) else {
            continue;
        };
        let slot = &mut learners.0[li as usize];
        let features = slot.learner.get().features();
        features.encode(&env.obs[..d], &mut slot.phi_next);
        match (&mut slot.learner, tr.0.as_mut()) {
            (LearnerRef::Owned(l), Some(tr)) if train => {
                l.features().encode(&env.prev_obs[..d], &mut slot.phi);
                let a = env.action as usize;
                match outcome {
                    // A broken simulation teaches nothing: no update, traces dropped.
                    Some(Outcome::NonFinite) => tr.clear(),
                    Some(o) if o.is_terminal(timeout) => {
                        l.update(tr, &slot.phi, a, env.reward, None);
                    }
                    Some(Outcome::Timeout) => {
                        let a2 = l.greedy(&slot.phi_next);
                        l.update(tr, &slot.phi, a, env.reward, Some((&slot.phi_next, a2)));
                    }
                    _ => {
                        let a2 = l.choose(&slot.phi_next, &mut rng.0);
                        l.update(tr, &slot.phi, a, env.reward, Some((&slot.phi_next, a2)));
                        env.next_action = Some(a2 as u16);
                    }
                }
            }
            (l, _) => {
                if outcome.is_none() {
                    env.next_action = Some(l.get().greedy(&slot.phi_next) as u16);
                }
            }
        }
    }
}

/// The system form of [`choose_first_actions`], for the part of a tick that shared
/// learners run in ([`super::build_learn_schedule`]): the envs whose episode the reset
/// stage just began get their first action now, so the next tick's act stage applies it
/// without reading a learner.
pub fn choose_pending_first_actions(
    cfg: Res<SimConfig>,
    mut learners: ResMut<Learners>,
    mut envs: Query<&mut EnvState>,
    mut rngs: Query<&mut EnvRng>,
    mut traces: Query<&mut Eligibility>,
    seg: Res<LearnSegment>,
) {
    if learners.0.is_empty() {
        return;
    }
    table_mut!(envs, envs);
    table_mut!(rngs, rngs);
    table_mut!(traces, traces);
    let r = seg.range(envs.len());
    let (envs, rngs, traces) = (&mut envs[r.clone()], &mut rngs[r.clone()], &mut traces[r]);
    choose_first_actions(&cfg, learners.bypass_change_detection(), envs, rngs, traces);
}

/// Chooses the first action of every learner-driven env that starts an episode (in
/// [`Phase::Decide`] with no action chosen yet), in env order, and
/// clears its traces.
pub fn choose_first_actions(
    cfg: &SimConfig,
    learners: &mut Learners,
    envs: &mut [EnvState],
    rngs: &mut [EnvRng],
    traces: &mut [Eligibility],
) {
    let train = matches!(cfg.policy, PolicyKind::Learner { train: true });
    let d = cfg.state_dim;
    for ((env, rng), tr) in envs.iter_mut().zip(rngs.iter_mut()).zip(traces.iter_mut()) {
        let Some(li) = env.learner else {
            continue;
        };
        if env.phase != Phase::Decide || env.next_action.is_some() {
            continue;
        }
        let slot = &mut learners.0[li as usize];
        slot.learner
            .get()
            .features()
            .encode(&env.obs[..d], &mut slot.phi_next);
        let a = match (&mut slot.learner, train) {
            (LearnerRef::Owned(l), true) => {
                if let Some(tr) = tr.0.as_mut() {
                    l.start_episode(tr);
                }
                l.choose(&slot.phi_next, &mut rng.0)
            }
            (l, _) => l.get().greedy(&slot.phi_next),
        };
        env.next_action = Some(a as u16);
    }
}
