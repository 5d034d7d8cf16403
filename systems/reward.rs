//! Stage 9: reward, terminal status and return of each deciding env.

use std::time::Instant;

use bevy_ecs::prelude::*;

use super::{table_mut, table_ref, Stage};
use crate::components::{EnvState, Link, Object, Outcome, Phase, StateVec, MAX_STATE};
use crate::engine::{SimConfig, StageTimes};
use crate::scenario::{RewardSpec, Scenario};

/// The state vector: active joint angles (right arm first), object x, y and θ wrapped
/// into the orientation period (omitted when the period is `None`).
pub fn observe(sc: &Scenario, links: &[Link], obj: &Object) -> StateVec {
    let mut s = [0.0; MAX_STATE];
    let mut i = 0;
    for l in links.iter().filter(|l| l.active) {
        s[i] = l.angle;
        i += 1;
    }
    s[i] = obj.pose[0];
    s[i + 1] = obj.pose[1];
    if let Some(p) = sc.features.theta_period {
        s[i + 2] = obj.pose[2].rem_euclid(p);
    }
    s
}

/// Classifies a decision point. Precedence: non-finite, arms touch, goal, too far,
/// time out; otherwise the contact-shaped step reward.
pub fn classify(
    rewards: &RewardSpec,
    non_finite: bool,
    arms_touched: bool,
    closure: bool,
    too_far: bool,
    out_of_actions: bool,
    contacts: u16,
) -> (f32, Option<Outcome>) {
    let step = match contacts {
        0 => rewards.no_contact,
        1 => rewards.one_contact,
        _ => rewards.multi_contact,
    };
    if non_finite {
        (0.0, Some(Outcome::NonFinite))
    } else if arms_touched {
        (rewards.arms_touch, Some(Outcome::ArmsTouch))
    } else if closure {
        (rewards.goal, Some(Outcome::Goal))
    } else if too_far {
        (rewards.too_far, Some(Outcome::TooFar))
    } else if out_of_actions {
        (step, Some(Outcome::Timeout))
    } else {
        (step, None)
    }
}

/// Scores every deciding env's transition and moves it on: to the next decision, to
/// waiting for the batch API, or to its episode's end.
pub fn score_transitions(
    cfg: Res<SimConfig>,
    mut times: ResMut<StageTimes>,
    mut envs: Query<&mut EnvState>,
    links: Query<&Link>,
    objects: Query<&Object>,
) {
    let t0 = Instant::now();
    table_mut!(envs, envs);
    table_ref!(links, links);
    table_ref!(objects, objects);
    let sc = &cfg.scenario;
    let (reach, gamma, batch) = (cfg.reach, cfg.gamma, cfg.batch);
    let cap = sc.control.action_cap;
    for ((env, links), obj) in envs
        .iter_mut()
        .zip(links.chunks(cfg.links_per_env))
        .zip(objects.iter())
    {
        if !env.deciding {
            continue;
        }
        env.prev_obs = env.obs;
        env.obs = observe(sc, links, obj);
        env.actions_taken += 1;
        let (r, outcome) = classify(
            &sc.rewards,
            env.non_finite,
            env.arms_touched,
            env.closure,
            obj.com.length() > reach,
            env.actions_taken >= cap,
            env.contact_count,
        );
        env.reward = r;
        env.ret += env.discount * r;
        env.discount *= gamma;
        env.outcome = outcome;
        env.phase = match (outcome, batch) {
            (Some(_), true) => Phase::Ended,
            (Some(_), false) => {
                env.reset_pending = true;
                Phase::Ended
            }
            (None, true) => Phase::Waiting,
            (None, false) => Phase::Decide,
        };
    }
    times.add(Stage::Reward, t0);
}
