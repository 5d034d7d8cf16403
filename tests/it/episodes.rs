//! Terminal states and rewards (docs/REFERENCE.md "Terminal states and reward"): the
//! classification of constructed decision points, every outcome reached end to end
//! through the engine and the batch API, and how far the contacts a decision reads can
//! be from the geometry after the step.

use crate::common;

use std::sync::OnceLock;

use common::{engine, load, load_thesis_rewards, run_once, with_single_start, DUAL, SINGLE};
use wholearm::batch::BatchEnv;
use wholearm::components::{EnvState, Outcome, Phase};
use wholearm::engine::{
    start_state, ActionBuffer, Engine, EpisodeRecord, Live, PolicyKind, StartPlan,
};
use wholearm::eval::Evaluation;
use wholearm::scenario::{RewardSpec, Scenario, Shape, TimeoutMode};
use wholearm::shard::{ColliderTag, ShardPhysics};

use rapier2d::parry::query;
use rapier2d::prelude::{ColliderHandle, RigidBodyHandle};

/// Action 13 = digits (1, 1, 1): every joint holds.
const HOLD: u16 = 13;

// --- Decision points constructed in the engine ---------------------------------------
//
// `systems::reward::classify` is `pub` but its module is private (systems/mod.rs), so it
// cannot be called from outside the crate. These tests construct decision points in a
// live engine instead: a one-env engine in batch mode, its `EnvState` edited between
// ticks, the real reward stage classifying. (Goal against too far is the one pair that
// cannot be constructed this way: closure and the object's centre are both recomputed
// from the physics within the tick.)

/// A reward table whose every entry is distinct, to tell the cases apart.
fn distinct_rewards() -> RewardSpec {
    RewardSpec {
        goal: 1.0,
        too_far: -7.0,
        arms_touch: -3.0,
        multi_contact: 0.125,
        one_contact: -0.0625,
        no_contact: -2.0,
        timeout: -11.0,
        quality_bonus: 0.0,
        dropped: None,
    }
}

/// A one-env engine driven tick by tick.
struct Harness {
    e: Engine,
}

impl Harness {
    fn new(sc: &Scenario, start: [f32; 3]) -> Harness {
        // Goals end at their decision (the judgement that may follow is hold.rs's).
        let mut sc = sc.clone();
        sc.hold.enabled = false;
        let mut e = engine(
            &sc,
            PolicyKind::External,
            StartPlan::each_once(vec![start]),
            1,
            1,
            0,
        );
        e.set_hold_test(false);
        Harness { e }
    }

    fn with<R>(&mut self, f: impl FnOnce(&mut EnvState) -> R) -> R {
        let world = &mut self.e.shards[0].world;
        let mut q = world.query::<&mut EnvState>();
        let mut s = q.single_mut(world).expect("one env");
        f(&mut s)
    }

    /// Puts the env straight into `Acting` (no action applied: the motors hold the zero
    /// pose), with `edit` applied to its state; runs one tick; returns the state after.
    fn act_once(&mut self, edit: impl FnOnce(&mut EnvState)) -> EnvState {
        self.with(|s| {
            s.phase = Phase::Acting;
            s.steps_in_action = 0;
            edit(s);
        });
        self.e.tick();
        self.with(|s| s.clone())
    }

    /// One tick; an env waiting at a decision point first gets `action`.
    fn tick(&mut self, action: u16) -> EnvState {
        let waiting = self.with(|s| {
            let w = s.phase == Phase::Waiting;
            if w {
                s.phase = Phase::Decide;
            }
            w
        });
        if waiting {
            self.e.shards[0].world.resource_mut::<ActionBuffer>().0[0] = action;
        }
        self.e.tick();
        self.with(|s| s.clone())
    }
}

fn scenario_with(file: &str, cap: u32) -> Scenario {
    let mut sc = load(file);
    sc.rewards = distinct_rewards();
    sc.control.action_cap = cap;
    sc.control.timeout = TimeoutMode::Failure;
    sc
}

#[test]
fn arms_touch_beats_too_far_and_timeout() {
    for file in [SINGLE, DUAL] {
        let sc = scenario_with(file, 1);
        let mut h = Harness::new(&sc, [0.0, 0.95, 0.0]);
        let s = h.act_once(|s| s.arms_touched = true);
        assert_eq!(s.phase, Phase::Ended(Outcome::ArmsTouch), "{file}");
        assert_eq!(s.outcome(), Some(Outcome::ArmsTouch), "{file}");
        assert_eq!(s.reward, -3.0, "{file}");
    }
}

#[test]
fn too_far_beats_timeout() {
    for file in [SINGLE, DUAL] {
        let sc = scenario_with(file, 1);
        let s = Harness::new(&sc, [0.0, 0.95, 0.0]).act_once(|_| {});
        assert_eq!(s.outcome(), Some(Outcome::TooFar), "{file}");
        assert_eq!(s.reward, -7.0, "{file}");
        // Just inside the reach: a time-out, a failure state with its own reward.
        let s = Harness::new(&sc, [0.0, 0.85, 0.0]).act_once(|_| {});
        assert_eq!(s.outcome(), Some(Outcome::Timeout), "{file}");
        assert_eq!(s.reward, -11.0, "{file}");
        assert_eq!(s.ret, -11.0, "{file}");
        assert_eq!(s.contact_count, 0);
        // As a time limit: the learner's reward is the no-contact reward, the reported
        // return still scores the failure.
        let mut sc = sc.clone();
        sc.control.timeout = TimeoutMode::Truncate;
        let s = Harness::new(&sc, [0.0, 0.85, 0.0]).act_once(|_| {});
        assert_eq!(s.outcome(), Some(Outcome::Timeout), "{file}");
        assert_eq!(s.reward, -2.0, "{file}");
        assert_eq!(s.ret, -11.0, "{file}");
    }
}

#[test]
fn non_finite_state_beats_everything() {
    let sc = scenario_with(SINGLE, 1);
    let s = Harness::new(&sc, [0.0, 0.95, 0.0]).act_once(|s| {
        s.arms_touched = true;
        s.non_finite = true;
    });
    assert_eq!(s.outcome(), Some(Outcome::NonFinite));
    assert_eq!(s.reward, 0.0);
    assert!(!Outcome::Timeout.is_terminal(TimeoutMode::Truncate));
    assert!(Outcome::Timeout.is_terminal(TimeoutMode::Failure));
    for o in [Outcome::Goal, Outcome::TooFar, Outcome::ArmsTouch] {
        assert!(o.is_terminal(TimeoutMode::Truncate), "{o:?}");
        assert!(o.is_terminal(TimeoutMode::Failure), "{o:?}");
    }
}

/// Object resting against the torso's front face with a gap of `gap` m: flat (two
/// contact points) or rotated by π/4 (one corner).
fn torso_contact(sc: &Scenario, gap: f32, corner: bool) -> EnvState {
    let h = match sc.object.shape {
        Shape::Box { half_extents } => half_extents[1],
        _ => unreachable!("reference objects are boxes"),
    };
    let (y, theta) = if corner {
        (
            h * std::f32::consts::SQRT_2 + gap,
            std::f32::consts::FRAC_PI_4,
        )
    } else {
        (h + gap, 0.0)
    };
    Harness::new(sc, [0.0, y, theta]).act_once(|_| {})
}

#[test]
fn contact_count_rewards_follow_the_contact_tolerance() {
    // The large box (0.30 wide) cannot rest on the torso between the shoulders (their
    // capsules leave 0.276 m): the dual-arm robot gets the small box here.
    let small = load(SINGLE).object;
    for file in [SINGLE, DUAL] {
        for spec in [RewardSpec::default(), distinct_rewards()] {
            let mut sc = load(file);
            sc.object = small.clone();
            sc.rewards = spec.clone();
            let tol = sc.physics.contact_tolerance;
            for gap in [0.0005, 0.8 * tol] {
                let s = torso_contact(&sc, gap, false);
                assert_eq!(s.outcome(), None, "{file}: {:?}", s.outcome());
                assert_eq!(
                    (s.contact_count, s.reward),
                    (2, spec.multi_contact),
                    "{file}: flat face {gap} m from the torso"
                );
                let s = torso_contact(&sc, gap, true);
                assert_eq!(
                    (s.contact_count, s.reward),
                    (1, spec.one_contact),
                    "{file}: corner {gap} m from the torso"
                );
            }
            // Beyond the tolerance (but inside rapier's prediction distance, 0.02 m):
            // no contact. The definition must not depend on the engine's margins.
            for gap in [1.5 * tol, 0.015] {
                for corner in [false, true] {
                    let s = torso_contact(&sc, gap, corner);
                    assert_eq!(
                        (s.contact_count, s.reward),
                        (0, spec.no_contact),
                        "{file}: gap {gap} m, corner {corner}"
                    );
                }
            }
        }
    }
}

/// The first test point where the single-arm base policy reaches the goal, and its
/// record (one evaluation shared by the tests of this file).
fn single_arm_goal() -> &'static EpisodeRecord {
    static GOAL: OnceLock<EpisodeRecord> = OnceLock::new();
    GOAL.get_or_init(|| {
        let sc = load_thesis_rewards(SINGLE);
        let recs = Evaluation::new(&sc)
            .rotation(0.0)
            .envs_per_world(1)
            .threads(1)
            .run(PolicyKind::Base)
            .expect("evaluate")
            .records;
        assert_eq!(recs.len(), 100);
        for r in recs.iter().filter(|r| r.outcome == Outcome::Timeout) {
            assert_eq!(r.steps, sc.control.action_cap, "{r:?}");
        }
        recs.into_iter()
            .find(|r| r.outcome == Outcome::Goal)
            .expect("the base policy succeeds somewhere in the single-arm region")
    })
}

/// Replays the goal episode through the harness with action 0; returns the tick count
/// and the final state; `before_last` edits the state before the last tick.
fn replay_goal(
    sc: &Scenario,
    ticks: Option<usize>,
    before_last: impl FnOnce(&mut EnvState),
) -> (usize, EnvState) {
    let g = single_arm_goal();
    let mut h = Harness::new(sc, g.start);
    let mut n = 0;
    let mut before_last = Some(before_last);
    loop {
        if Some(n + 1) == ticks {
            let phase = h.with(|s| s.phase);
            assert_eq!(phase, Phase::Acting, "the last action settles in one tick");
            let f = before_last.take().unwrap();
            h.with(f);
        }
        let s = h.tick(0);
        n += 1;
        if matches!(s.phase, Phase::Ended(_)) {
            return (n, s);
        }
        assert!(n < 35 * 61, "no end");
    }
}

#[test]
fn goal_beats_timeout_and_arms_touch_beats_goal() {
    let g = single_arm_goal();
    // The goal at the very last allowed action is a goal, not a time-out.
    let sc = scenario_with(SINGLE, g.steps);
    let (ticks, s) = replay_goal(&sc, None, |_| {});
    assert_eq!(s.outcome(), Some(Outcome::Goal), "{g:?}");
    assert_eq!(s.actions_taken, g.steps);
    assert_eq!(s.reward, 1.0);
    assert!(s.closure && s.contact_count >= 2);
    // The same episode with the arms marked touching during the last action.
    let (ticks2, s) = replay_goal(&sc, Some(ticks), |s| s.arms_touched = true);
    assert_eq!(ticks2, ticks, "replay diverged");
    assert!(
        s.closure,
        "the replay's last decision is still in force closure"
    );
    assert_eq!(s.outcome(), Some(Outcome::ArmsTouch));
    assert_eq!(s.reward, -3.0);
}

// --- End to end ----------------------------------------------------------------------

/// Runs a one-env batch from `start` with `action` until its episode ends; returns the
/// rewards, the last step's flags and info, and the observation at the end.
struct BatchEpisode {
    rewards: Vec<f32>,
    terminated: bool,
    truncated: bool,
    outcome: Option<Outcome>,
    contacts: u16,
    closure: bool,
    obs: Vec<f32>,
    /// The last observation entry at every step (the time-left feature when it is on).
    time_left: Vec<f32>,
}

fn batch_episode(sc: &Scenario, start: [f32; 2], action: u16) -> BatchEpisode {
    let sc = with_single_start(sc, start);
    let mut env = BatchEnv::new(&sc, 1, 0, 1).expect("batch env");
    let obs = env.reset().to_vec();
    assert_eq!(
        obs,
        start_state(&sc, [start[0], start[1], 0.0])[..sc.state_dim()]
    );
    let mut rewards = Vec::new();
    let mut time_left = Vec::new();
    for _ in 0..sc.control.action_cap + 1 {
        let s = env.step(&[action]);
        rewards.push(s.rewards[0]);
        time_left.push(*s.obs.last().expect("an observation"));
        if s.terminated[0] || s.truncated[0] {
            return BatchEpisode {
                rewards,
                terminated: s.terminated[0],
                truncated: s.truncated[0],
                outcome: s.infos[0].outcome,
                contacts: s.infos[0].contacts,
                closure: s.infos[0].closure,
                obs: s.obs.to_vec(),
                time_left,
            };
        }
        assert!(s.infos[0].outcome.is_none(), "outcome without a flag");
    }
    panic!("no episode end within the action cap + 1 steps: rewards {rewards:?}");
}

fn discounted(rewards: &[f32], gamma: f32) -> f32 {
    let (mut ret, mut d) = (0.0, 1.0);
    for r in rewards {
        ret += d * r;
        d *= gamma;
    }
    ret
}

#[test]
fn dual_arm_base_policy_with_nothing_to_grasp_ends_arms_touch() {
    // The object behind the torso (inside the reach, out of the arms' way: they only
    // swing forward): the mirrored arms close until the fingertips meet.
    let sc = load(DUAL);
    let start = [0.0, -0.5];
    let rec = run_once(&sc, PolicyKind::Base, vec![[start[0], start[1], 0.0]], 0).remove(0);
    assert_eq!(rec.outcome, Outcome::ArmsTouch, "{rec:?}");
    assert!(rec.steps > 1, "the fingertips cannot meet in one action");
    assert_eq!(
        rec.final_pose,
        [start[0], start[1], 0.0],
        "the object moved"
    );
    let b = batch_episode(&sc, start, 0);
    assert_eq!(b.outcome, Some(Outcome::ArmsTouch));
    assert!(b.terminated && !b.truncated);
    let mut expected = vec![sc.rewards.no_contact; b.rewards.len() - 1];
    expected.push(sc.rewards.arms_touch);
    assert_eq!(b.rewards, expected);
    assert_eq!(*b.rewards.last().unwrap(), -100.0);
    // The batch API and the engine's own base policy run the same episode.
    assert_eq!(b.rewards.len() as u32, rec.steps);
    let ret = discounted(&b.rewards, sc.learner.gamma);
    assert!(
        (ret - rec.ret).abs() <= 1e-4 * ret.abs(),
        "batch return {ret} vs record {}",
        rec.ret
    );
}

#[test]
fn object_beyond_reach_ends_too_far_at_the_first_decision() {
    for file in [SINGLE, DUAL] {
        let sc = load(file);
        assert!(0.95 > sc.reach());
        for policy in [PolicyKind::Base, PolicyKind::Random] {
            let rec = run_once(&sc, policy, vec![[0.0, 0.95, 0.0]], 1).remove(0);
            assert_eq!(rec.outcome, Outcome::TooFar, "{file} {policy:?}: {rec:?}");
            assert_eq!(rec.steps, 1, "{file}: {rec:?}");
            assert_eq!(rec.ret, sc.rewards.too_far, "{file}: {rec:?}");
        }
        let b = batch_episode(&sc, [0.0, 0.95], HOLD);
        assert_eq!(b.outcome, Some(Outcome::TooFar));
        assert!(b.terminated && !b.truncated);
        assert_eq!(b.rewards, vec![-100.0]);
    }
}

#[test]
fn action_cap_ends_in_a_timeout_failure() {
    let mut sc = load(SINGLE);
    sc.control.action_cap = 3;
    sc.control.timeout = TimeoutMode::Failure;
    assert_eq!(
        wholearm::scenario::ControlSpec::default().timeout,
        TimeoutMode::Failure,
        "the reference problem's time-out is a failure state"
    );
    let g = sc.learner.gamma;
    // Batch API: every joint holds, nothing touches; the third action times out, a
    // terminal failure state with rewards.timeout.
    let b = batch_episode(&sc, [0.0, 0.85], HOLD);
    assert_eq!(b.outcome, Some(Outcome::Timeout));
    assert!(b.terminated && !b.truncated, "time-out is a failure state");
    assert_eq!(b.rewards, vec![-1.0, -1.0, -100.0]);
    assert_eq!(b.contacts, 0);
    // The observation at the end is the (unmoved) start state.
    let s0 = start_state(&sc, [0.0, 0.85, 0.0]);
    for (i, (o, s)) in b.obs.iter().zip(&s0).enumerate() {
        assert!((o - s).abs() < 1e-3, "obs[{i}] {o} vs start {s}");
    }
    // Engine: the base policy moves the arm but reaches nothing in three actions.
    let rec = run_once(&sc, PolicyKind::Base, vec![[0.0, 0.85, 0.0]], 0).remove(0);
    assert_eq!(rec.outcome, Outcome::Timeout, "{rec:?}");
    assert_eq!(rec.steps, 3);
    let expected = -(1.0 + g) - 100.0 * g * g;
    assert!(
        (rec.ret - expected).abs() < 1e-4,
        "{rec:?}, expected {expected}"
    );
}

#[test]
fn action_cap_as_a_time_limit_truncates_with_the_last_step_reward() {
    let mut sc = load(SINGLE);
    sc.control.action_cap = 3;
    sc.control.timeout = TimeoutMode::Truncate;
    let g = sc.learner.gamma;
    let b = batch_episode(&sc, [0.0, 0.85], HOLD);
    assert_eq!(b.outcome, Some(Outcome::Timeout));
    assert!(b.truncated && !b.terminated, "a time limit truncates");
    assert_eq!(b.rewards, vec![-1.0, -1.0, -1.0]);
    // The reported return scores the time-out as a failure all the same, so policies
    // trained either way compare.
    let rec = run_once(&sc, PolicyKind::Base, vec![[0.0, 0.85, 0.0]], 0).remove(0);
    assert_eq!(rec.outcome, Outcome::Timeout, "{rec:?}");
    let expected = -(1.0 + g) - 100.0 * g * g;
    assert!(
        (rec.ret - expected).abs() < 1e-4,
        "{rec:?}, expected {expected}"
    );
}

#[test]
fn time_left_feature_counts_down_the_action_budget() {
    let mut sc = load(SINGLE);
    sc.control.action_cap = 4;
    sc.features.time_left = true;
    assert_eq!(sc.state_dim(), 7);
    assert_eq!(sc.state_bounds()[6], [0.0, 1.0]);
    assert_eq!(start_state(&sc, [0.0, 0.85, 0.0])[6], 1.0);
    let b = batch_episode(&sc, [0.0, 0.85], HOLD);
    assert_eq!(b.outcome, Some(Outcome::Timeout));
    // Every step's observation ends in the budget left after it: 3/4, 2/4, 1/4, 0.
    assert_eq!(b.time_left, vec![0.75, 0.5, 0.25, 0.0]);
}

#[test]
fn single_arm_base_policy_reaches_goal_with_force_closure() {
    let sc = load_thesis_rewards(SINGLE);
    let goal = single_arm_goal();
    assert_eq!(goal.outcome, Outcome::Goal);
    let g = sc.learner.gamma;
    // Every step before the goal was non-terminal: return = Σ γ^k r_k + γ^(n-1) · 10,
    // each r_k in [-1, -0.25].
    let tail = g.powi(goal.steps as i32 - 1) * sc.rewards.goal;
    let before: f32 = (0..goal.steps - 1).map(|k| g.powi(k as i32)).sum();
    let (lo, hi) = (tail - before, tail - 0.25 * before);
    assert!(
        goal.ret >= lo - 1e-4 && goal.ret <= hi + 1e-4,
        "{goal:?}: return outside [{lo}, {hi}]"
    );
    // The same episode through the batch API: closure with at least two contacts.
    let b = batch_episode(&sc, [goal.start[0], goal.start[1]], 0);
    assert_eq!(b.outcome, Some(Outcome::Goal));
    assert!(b.terminated && !b.truncated);
    assert!(b.closure, "goal without closure");
    assert!(
        b.contacts >= 2,
        "force closure from {} contacts",
        b.contacts
    );
    assert_eq!(*b.rewards.last().unwrap(), sc.rewards.goal);
    assert_eq!(b.rewards.len() as u32, goal.steps);
    let ret = discounted(&b.rewards, g);
    assert!(
        (ret - goal.ret).abs() <= 1e-4,
        "batch return {ret} vs record {}",
        goal.ret
    );
    assert!(
        (b.obs[3] - goal.final_pose[0]).abs() < 1e-5
            && (b.obs[4] - goal.final_pose[1]).abs() < 1e-5,
        "batch final obs {:?} vs record {:?}",
        b.obs,
        goal.final_pose
    );
}

#[test]
fn reset_env_is_clean_episodes_do_not_depend_on_the_previous_one() {
    // Env 0 runs start A then B, env 1 runs B then A, each in its own world: the episode
    // from a start must be the same whether it is the env's first or follows another.
    for file in [SINGLE, DUAL] {
        let sc = load(file);
        let pts = sc.test_region.starts(0.0);
        let (a, b) = (pts[44], pts[57]);
        let plan = StartPlan {
            starts: vec![a, b],
            first: vec![0, 1],
            episodes_per_env: Some(2),
            episodes_of_env: Vec::new(),
            streams: Vec::new(),
        };
        let mut e = engine(&sc, PolicyKind::Base, plan, 1, 1, 0);
        e.run_until_idle(64, |_| {});
        let recs = e.drain_episodes();
        assert_eq!(recs.len(), 4);
        let strip = |r: &wholearm::engine::EpisodeRecord| {
            (r.start, r.outcome, r.ret, r.steps, r.final_pose)
        };
        assert_eq!(strip(&recs[0]), strip(&recs[3]), "{file}: start A");
        assert_eq!(strip(&recs[1]), strip(&recs[2]), "{file}: start B");
    }
}

// --- When contacts are read ----------------------------------------------------------

/// Centre of mass and angle of every body of a shard, by handle.
/// Signed distance of two placed shapes (negative: penetration), if parry answers.
fn signed_distance(
    p1: &rapier2d::prelude::Pose,
    s1: &dyn rapier2d::parry::shape::Shape,
    p2: &rapier2d::prelude::Pose,
    s2: &dyn rapier2d::parry::shape::Shape,
) -> Option<f32> {
    // Parry's contact query now and then finds no answer for touching shapes: then the
    // distance query, which is exact while they are apart.
    match query::contact(p1, s1, p2, s2, 1.0) {
        Ok(Some(c)) => Some(c.dist),
        _ => match query::distance(p1, s1, p2, s2) {
            Ok(d) if d.distance > 0.0 => Some(d.distance),
            _ => None,
        },
    }
}

fn body_poses(
    phys: &ShardPhysics,
) -> std::collections::HashMap<RigidBodyHandle, (glam::Vec2, f32)> {
    phys.bodies
        .iter()
        .map(|(h, rb)| (h, (rb.center_of_mass(), rb.rotation().angle())))
        .collect()
}

#[test]
fn read_contacts_are_one_step_behind_the_poses_within_the_motion_bound() {
    // rapier computes contacts before it integrates, so the contacts and the arms-touch
    // test read after a step describe the geometry of one step earlier
    // (src/sim/shard.rs, "When contacts are read"). Over whole base- and random-policy
    // episodes, every contact pair the decisions read (the object against the torso or a
    // link, a right-arm link against a left-arm one): its distance as read (the deepest
    // manifold point) against the true signed distance of the two shapes after the step
    // differs by at most how far the two colliders' points moved in that step: for each
    // body |Δ centre of mass| + |Δθ| × (its collider's reach about the centre of mass),
    // i.e. dt × the largest relative point speed. Measured (--nocapture): worst 10.7 mm
    // against a 16 mm bound, at ~1 m/s; about 1 % of the pairs read are on the other side
    // of the 5 mm contact tolerance after the step.
    let mut worst = (0.0f32, 0.0f32); // (error, the bound it was checked against)
    let mut worst_bound = 0.0f32;
    let (mut pairs, mut unresolved, mut flipped) = (0usize, 0usize, 0usize);
    let mut worst_pre = 0.0f32;
    for file in [SINGLE, DUAL] {
        let sc = load(file);
        let starts: Vec<_> = sc.test_region.starts(0.0).into_iter().step_by(7).collect();
        for policy in [PolicyKind::Base, PolicyKind::Random] {
            // The hold test puts bodies back at the squeezed grasp between its runs (a
            // teleport, not a step): the bound is about the steps of the episode.
            let mut sc = sc.clone();
            sc.hold.enabled = false;
            let mut e = engine(&sc, policy, StartPlan::each_once(starts.clone()), 1, 1, 5);
            while e.live() > 0 {
                let before: Vec<_> = e
                    .shards
                    .iter()
                    .map(|s| body_poses(s.world.resource::<ShardPhysics>()))
                    .collect();
                let before_c: Vec<
                    std::collections::HashMap<ColliderHandle, rapier2d::prelude::Pose>,
                > = e
                    .shards
                    .iter()
                    .map(|s| {
                        s.world
                            .resource::<ShardPhysics>()
                            .colliders
                            .iter()
                            .map(|(h, c)| (h, *c.position()))
                            .collect()
                    })
                    .collect();
                let ran_before: Vec<usize> = e
                    .shards
                    .iter()
                    .map(|s| s.world.resource::<Live>().0)
                    .collect();
                e.tick();
                for (k, ((s, before), before_cols)) in
                    e.shards.iter().zip(&before).zip(&before_c).enumerate()
                {
                    let phys = s.world.resource::<ShardPhysics>();
                    if !phys.awake || ran_before[k] == 0 {
                        continue; // not stepped this tick
                    }
                    let moved = |c: ColliderHandle| -> f32 {
                        let co = &phys.colliders[c];
                        let b = co.parent().expect("attached");
                        let rb = &phys.bodies[b];
                        let (com0, a0) = before[&b];
                        let com = rb.center_of_mass();
                        let turn = (rb.rotation().angle() - a0 + std::f32::consts::PI)
                            .rem_euclid(std::f32::consts::TAU)
                            - std::f32::consts::PI;
                        let aabb = co.compute_aabb();
                        let reach = [
                            aabb.mins,
                            aabb.maxs,
                            glam::Vec2::new(aabb.mins.x, aabb.maxs.y),
                            glam::Vec2::new(aabb.maxs.x, aabb.mins.y),
                        ]
                        .iter()
                        .map(|p| (*p - com).length())
                        .fold(0.0, f32::max);
                        (com - com0).length() + turn.abs() * reach
                    };
                    for pair in phys.narrow.contact_pairs() {
                        let tag =
                            |c: ColliderHandle| ColliderTag::decode(phys.colliders[c].user_data);
                        let read = match (tag(pair.collider1), tag(pair.collider2)) {
                            (Some(ColliderTag::Object { .. }), _)
                            | (_, Some(ColliderTag::Object { .. })) => true,
                            (
                                Some(ColliderTag::Link { side: a, .. }),
                                Some(ColliderTag::Link { side: b, .. }),
                            ) => a != b,
                            _ => false,
                        };
                        let d_read = pair
                            .manifolds()
                            .iter()
                            .flat_map(|m| m.points.iter().map(|p| p.dist))
                            .fold(f32::INFINITY, f32::min);
                        if !read || !d_read.is_finite() {
                            continue;
                        }
                        let (c1, c2) = (
                            &phys.colliders[pair.collider1],
                            &phys.colliders[pair.collider2],
                        );
                        let (p1, p2) = (c1.position(), c2.position());
                        let Some(now) = signed_distance(p1, c1.shape(), p2, c2.shape()) else {
                            unresolved += 1;
                            continue;
                        };
                        let (q1, q2) =
                            (&before_cols[&pair.collider1], &before_cols[&pair.collider2]);
                        if let Some(pre) = signed_distance(q1, c1.shape(), q2, c2.shape()) {
                            worst_pre = worst_pre.max((pre - d_read).abs());
                        }
                        let bound = moved(pair.collider1) + moved(pair.collider2);
                        let error = (now - d_read).abs();
                        assert!(
                            error <= bound + 1e-5,
                            "{file} {policy:?}: contact read at {d_read} m, {now} m after the \
                             step, but the shapes moved at most {bound} m"
                        );
                        let tol = sc.physics.contact_tolerance;
                        flipped += ((d_read <= tol) != (now <= tol)) as usize;
                        if error > worst.0 {
                            worst = (error, bound);
                        }
                        worst_bound = worst_bound.max(bound);
                        pairs += 1;
                    }
                }
            }
        }
    }
    println!(
        "{pairs} contact pairs read ({unresolved} touching pairs without a distance query \
         answer): worst error against the geometry after the step {:.3} mm (its bound \
         {:.3} mm), against the geometry before it {:.4} mm; largest one-step motion {:.3} \
         mm; {flipped} pairs on the other side of the contact tolerance after the step",
        1e3 * worst.0,
        1e3 * worst.1,
        1e3 * worst_pre,
        1e3 * worst_bound
    );
    assert!(pairs > 1000, "too few contacts to measure: {pairs}");
    assert!(
        unresolved * 100 < pairs,
        "{unresolved} of {pairs} pairs unmeasured"
    );
    assert!(worst.0 > 0.0, "contacts read after the step are exact?");
    // What is read is the geometry before the step (up to the manifolds' own rounding of
    // the contact features).
    assert!(
        worst_pre < 1e-3,
        "read contacts off the pre-step geometry by {worst_pre} m"
    );
}
