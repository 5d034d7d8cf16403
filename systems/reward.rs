//! Stage 10: reward, terminal status and return of each deciding env.

use bevy_ecs::prelude::*;

use super::tables::{table_mut, table_ref};
use crate::grasp::closure::{ContactPoint, MAX_CLOSURE_CONTACTS};
use crate::grasp::quality::QualityScratch;
use crate::scenario::{GoalCondition, RewardSpec, Scenario, TimeoutMode};
use crate::sim::components::{
    Arm, Contact, EnvRng, EnvState, Link, Object, Outcome, Phase, StateVec, MAX_STATE,
};
use crate::sim::hold::GraspCheck;
use crate::sim::noise::perturb_state;
use crate::sim::resources::SimConfig;
use crate::sim::step::StepParams;
use glam::Vec2;

/// The state vector: active joint angles (right arm first), object x, y and θ wrapped
/// into the orientation period (omitted when the period is `None`), then, with
/// `features.time_left`, 1 − actions/action_cap.
pub fn observe(
    sc: &Scenario,
    arms: &[Arm],
    links: &[Link],
    obj: &Object,
    actions_taken: u32,
) -> StateVec {
    let active = Arm::active_links(arms, links).map(|l| l.angle);
    state_vector(sc, active, obj.pose, actions_taken)
}

/// [`observe`] from plain values: the `active` joint angles in order (rad, hugging
/// positive), the object `pose` (x, y, θ) and the actions taken so far.
pub fn state_vector(
    sc: &Scenario,
    active: impl Iterator<Item = f32>,
    pose: [f32; 3],
    actions_taken: u32,
) -> StateVec {
    let mut s = [0.0; MAX_STATE];
    let mut i = 0;
    for angle in active {
        s[i] = angle;
        i += 1;
    }
    s[i] = pose[0];
    s[i + 1] = pose[1];
    i += 2;
    if let Some(p) = sc.features.theta_period {
        s[i] = pose[2].rem_euclid(p);
        i += 1;
    }
    if sc.features.time_left {
        s[i] = time_left(actions_taken, sc.control.action_cap);
    }
    s
}

/// Share of the action budget left after `actions_taken` actions, in [0, 1].
pub fn time_left(actions_taken: u32, action_cap: u32) -> f32 {
    1.0 - actions_taken.min(action_cap) as f32 / action_cap.max(1) as f32
}

/// Classifies a decision point. Precedence: non-finite, arms touch, goal, too far,
/// time out; otherwise the contact-shaped step reward. A time-out gets
/// `rewards.timeout` when it is a failure state and the contact reward when it is a
/// time limit (`truncate`).
#[allow(clippy::too_many_arguments)]
pub fn classify(
    rewards: &RewardSpec,
    non_finite: bool,
    arms_touched: bool,
    closure: bool,
    too_far: bool,
    out_of_actions: bool,
    truncate: bool,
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
        let r = if truncate { step } else { rewards.timeout };
        (r, Some(Outcome::Timeout))
    } else {
        (step, None)
    }
}

/// Scores every deciding env's transition: its reward, return and outcome (the reset
/// stage moves it on). With `rewards.quality_bonus` k ≠ 0 a goal earns `goal + k·ε`,
/// ε the Ferrari–Canny quality of its contacts ([`goal_quality`]). When the engine
/// judges grasps ([`SimConfig::judge`]), a goal is not scored at its decision: the env
/// goes to [`Phase::Squeeze`], and is scored when the verdict comes back
/// ([`Phase::Judged`], [`goal_reward`]).
#[allow(clippy::too_many_arguments)] // one query per component table the stage reads
pub fn score_transitions(
    cfg: Res<SimConfig>,
    step: Res<StepParams>,
    mut envs: Query<&mut EnvState>,
    links: Query<&Link>,
    arms: Query<&Arm>,
    objects: Query<&Object>,
    contacts: Query<&Contact>,
    mut rngs: Query<&mut EnvRng>,
    checks: Query<&GraspCheck>,
    mut scratch: Local<QualityScratch>,
) {
    table_mut!(envs, envs);
    table_ref!(links, links);
    table_ref!(arms, arms);
    table_ref!(objects, objects);
    table_ref!(contacts, contacts);
    table_mut!(rngs, rngs);
    table_ref!(checks, checks);
    let sc = &cfg.scenario;
    let (reach, gamma) = (cfg.reach, cfg.gamma);
    let cap = step.action_cap;
    let truncate = sc.control.timeout == TimeoutMode::Truncate;
    for ((((((env, links), arms), obj), pool), rng), check) in envs
        .iter_mut()
        .zip(links.chunks(cfg.links_per_env))
        .zip(arms.chunks(2))
        .zip(objects.iter())
        .zip(contacts.chunks(cfg.contact_slots))
        .zip(rngs.iter_mut())
        .zip(checks.iter())
    {
        let outcome = match env.phase {
            Phase::Judged { held: false } if sc.hold.goal == GoalCondition::Held => {
                // Not a goal: the decision is scored as if out of closure, and the
                // episode goes on from the squeezed grasp (or ends for another reason).
                let (r, outcome) = classify(
                    &sc.rewards,
                    env.non_finite,
                    false,
                    false,
                    check.goal_com.length() > reach,
                    env.actions_taken >= cap,
                    truncate,
                    env.contact_count,
                );
                env.reward = match (outcome, sc.rewards.dropped) {
                    (None, Some(dropped)) => dropped,
                    _ => r,
                };
                outcome
            }
            Phase::Judged { held } => {
                env.reward = goal_reward(&cfg, Some(held), pool, check.goal_com, &mut scratch);
                Some(Outcome::Goal)
            }
            Phase::Deciding { .. } => {
                env.prev_obs = env.obs;
                env.actions_taken += 1;
                env.obs = observe(sc, arms, links, obj, env.actions_taken);
                perturb_state(sc, &mut rng.0, &mut env.obs);
                let (r, outcome) = classify(
                    &sc.rewards,
                    env.non_finite,
                    env.arms_touched,
                    env.closure,
                    obj.com.length() > reach,
                    env.actions_taken >= cap,
                    truncate,
                    env.contact_count,
                );
                if outcome == Some(Outcome::Goal) {
                    env.closures += 1;
                    if cfg.judge {
                        // Scored when the squeeze and the hold test have judged it.
                        env.phase = Phase::Squeeze;
                        continue;
                    }
                    env.reward = goal_reward(&cfg, None, pool, obj.com, &mut scratch);
                } else {
                    env.reward = r;
                }
                outcome
            }
            _ => continue,
        };
        // The reported return scores a time-out as the failure it is, whatever the
        // learner was told: returns of policies trained either way compare.
        let scored = if outcome == Some(Outcome::Timeout) {
            sc.rewards.timeout
        } else {
            env.reward
        };
        env.ret += env.discount * scored;
        env.discount *= gamma;
        env.phase = Phase::Deciding { outcome };
    }
}

/// The reward of a goal whose contacts are the active slots of `pool` around an object
/// whose centre of mass was at `com`, judged `held` (`None`: not judged): `rewards.goal`
/// plus `quality_bonus × ε` ([`goal_quality`]) — or `rewards.dropped` for a grasp that
/// failed the hold test, when the scenario sets it. ε is computed in `scratch`,
/// without allocating.
pub fn goal_reward(
    cfg: &SimConfig,
    held: Option<bool>,
    pool: &[Contact],
    com: Vec2,
    scratch: &mut QualityScratch,
) -> f32 {
    let r = &cfg.scenario.rewards;
    match (held, r.dropped) {
        (Some(false), Some(dropped)) => dropped,
        _ if r.quality_bonus != 0.0 => {
            r.goal + r.quality_bonus * goal_quality(cfg, pool, com, scratch)
        }
        _ => r.goal,
    }
}

/// The Ferrari–Canny ε of an env's contacts `pool` (its active slots) holding an object
/// whose centre of mass is at `com` (μ = `physics.mu_robot`, torques over the radius of
/// gyration): what the shaped goal
/// reward and the goal's record ([`crate::sim::hold::GraspState::epsilon`]) both use, on the
/// same contacts, bit for bit. It works in `scratch` ([`QualityScratch::default`] holds
/// every contact slot's wrenches), so the tick calls it without allocating.
pub fn goal_quality(
    cfg: &SimConfig,
    pool: &[Contact],
    com: Vec2,
    scratch: &mut QualityScratch,
) -> f32 {
    let mut pts = [ContactPoint::default(); MAX_CLOSURE_CONTACTS];
    let mut n = 0;
    for c in pool.iter().filter(|c| c.active).take(MAX_CLOSURE_CONTACTS) {
        pts[n] = c.point;
        n += 1;
    }
    crate::grasp::quality::ferrari_canny_in(
        scratch,
        &pts[..n],
        com,
        cfg.scenario.physics.mu_robot,
        cfg.object.gyration_radius,
    )
    .unwrap_or(0.0)
}
