//! Goal-state checks end to end: the grasp quality ε, the squeeze, the post-grasp hold
//! test and the lift verdict of every recorded goal (run in the episode), the shaped
//! and the held-grasp goal rewards, and that none changes a decision.

use std::sync::OnceLock;

use wholearm::components::{Outcome, Side, Toucher};
use wholearm::engine::{EpisodeRecord, PolicyKind, StartPlan};
use wholearm::eval::{Evaluation, Summary};
use wholearm::scenario::Scenario;

use crate::common::{engine, load_thesis_rewards, DUAL, SINGLE};

/// A bundled scenario with the thesis's goal (the first closure ends the episode) and no
/// squeeze: the mechanism these tests check, setting by setting.
fn load(file: &str) -> Scenario {
    let mut sc = crate::common::load(file);
    sc.hold.goal = wholearm::scenario::GoalCondition::Closure;
    sc.hold.squeeze = 0.0;
    sc
}

/// The base policy's evaluation of `sc` (one episode per test point, K = 1).
fn base_eval(sc: &Scenario, threads: usize) -> Vec<EpisodeRecord> {
    Evaluation::new(sc)
        .rotation(0.0)
        .envs_per_world(1)
        .threads(threads)
        .run(PolicyKind::Base)
        .expect("evaluate")
        .records
}

/// The single-arm base evaluation with the default hold test (shared by the tests).
fn single_base() -> &'static [EpisodeRecord] {
    static R: OnceLock<Vec<EpisodeRecord>> = OnceLock::new();
    R.get_or_init(|| base_eval(&load(SINGLE), 2))
}

/// The single-arm scenario with a quarter of the default disturbance. At the full
/// weight no base-policy goal of either reference scenario holds: the motors press with
/// only the 0.1 rad lead of the last action's targets (a few newtons through the
/// wrist), less than the weight the contacts would have to carry.
fn quarter_load() -> Scenario {
    let mut sc = load(SINGLE);
    sc.hold.force_scale = 0.25;
    sc.hold.torque_scale = 0.25;
    sc
}

/// The first single-arm base goal that holds a quarter of its weight: the scenario and
/// the record.
fn holding_single_grasp() -> (Scenario, EpisodeRecord) {
    static R: OnceLock<Vec<EpisodeRecord>> = OnceLock::new();
    let sc = quarter_load();
    let recs = R.get_or_init(|| base_eval(&sc, 2));
    let r = recs
        .iter()
        .find(|r| r.hold.is_some_and(|h| h.holds))
        .expect("a single-arm base goal that holds a quarter of its weight")
        .clone();
    (sc, r)
}

/// The base policy's episode from `r`'s start under `sc` (its random stream, K = 1).
fn again(sc: &Scenario, r: &EpisodeRecord, k: usize, threads: usize) -> EpisodeRecord {
    let mut starts = sc.test_region.starts(0.0);
    starts.truncate(r.env as usize + 1);
    let (recs, _) = Evaluation::new(sc)
        .starts(starts)
        .envs_per_world(k)
        .threads(threads)
        .run(PolicyKind::Base)
        .map(|e| (e.records, e.k))
        .unwrap();
    recs[r.env as usize].clone()
}

#[test]
fn every_goal_gets_its_quality_and_hold_test_and_no_other_episode_does() {
    let sc = load(SINGLE);
    let recs = single_base();
    let goals: Vec<&EpisodeRecord> = recs.iter().filter(|r| r.outcome == Outcome::Goal).collect();
    assert!(goals.len() >= 10, "{} goals", goals.len());
    for r in recs {
        if r.outcome == Outcome::Goal {
            let eps = r.epsilon.expect("a goal's ε");
            // A goal is in force closure: ε > 0, and at most √(1 + μ²).
            let mu = sc.physics.mu_robot;
            assert!(eps > 0.0 && eps <= (1.0 + mu * mu).sqrt(), "{r:?}");
            let h = r.hold.expect("a goal's hold test (on by default)");
            assert!(h.displacement >= 0.0 && h.rotation >= 0.0, "{r:?}");
            assert_eq!(
                h.holds,
                h.displacement < sc.hold.max_displacement && h.rotation < sc.hold.max_rotation,
                "{r:?}"
            );
        } else {
            assert_eq!((r.epsilon, r.hold), (None, None), "{r:?}");
        }
    }
    // The summary: hold rate over all episodes, mean ε over the goals.
    let s = Summary::from_records(&sc.name, "base", recs, 0.0, 0, 1);
    let held = goals.iter().filter(|r| r.hold.unwrap().holds).count();
    assert_eq!(s.holds, Some(held as u32));
    assert_eq!(s.hold_rate, Some(held as f64 / 100.0));
    assert!(s.hold_rate.unwrap() <= s.success_rate);
    let mean = goals
        .iter()
        .map(|r| f64::from(r.epsilon.unwrap()))
        .sum::<f64>()
        / goals.len() as f64;
    assert!((s.mean_epsilon.unwrap() - mean).abs() < 1e-12);
    let table = s.table();
    assert!(
        table.contains("held-grasp rate") && table.contains(&format!("{held} of")),
        "{table}"
    );
    println!(
        "single-arm base: {} goals, {held} hold, mean ε {:.4}",
        goals.len(),
        s.mean_epsilon.unwrap()
    );
}

#[test]
fn a_base_policy_single_arm_grasp_holds_and_the_test_repeats_exactly() {
    let (sc, r) = holding_single_grasp();
    let h = r.hold.unwrap();
    assert!(
        h.holds && h.displacement < 0.02 && h.rotation < 0.1 && h.failed_run == 0,
        "{r:?}"
    );
    // The same episode again, alone, at K = 4 and on one thread: the same verdict, bit
    // for bit.
    for (k, threads) in [(1, 1), (4, 1), (16, 2)] {
        assert_eq!(again(&sc, &r, k, threads), r, "K = {k}, {threads} threads");
    }
}

#[test]
fn weak_grasps_do_not_hold() {
    let (sc, r) = holding_single_grasp();
    let held = r.hold.unwrap();
    // The full weight (the default), and ten times it: the grasp gives way. The
    // episode up to the goal is the same (the test follows the goal decision).
    let default = load(SINGLE);
    let full = again(&default, &r, 1, 1);
    assert_eq!(
        (full.outcome, full.steps, full.final_pose),
        (r.outcome, r.steps, r.final_pose)
    );
    let h = full.hold.unwrap();
    assert!(!h.holds && h.failed_run > 0, "{h:?}");
    assert_eq!(Some(h), single_base()[r.env as usize].hold);
    let mut strong = sc.clone();
    strong.hold.force_scale = 10.0;
    let h = again(&strong, &r, 1, 1).hold.unwrap();
    assert!(
        !h.holds && (h.displacement >= 0.02 || h.rotation >= 0.1) && h.failed_run == 1,
        "{h:?}"
    );
    // The same holding grasp judged by thresholds below what it moved: not held.
    let mut strict = sc.clone();
    strict.hold.max_displacement = held.displacement;
    assert!(!again(&strict, &r, 1, 1).hold.unwrap().holds);
    let mut strict = sc.clone();
    strict.hold.max_rotation = held.rotation;
    assert!(!again(&strict, &r, 1, 1).hold.unwrap().holds);
    // A smaller force moves it less (the same grasp, a tenth of the weight).
    let mut light = sc.clone();
    light.hold.force_scale = 0.1;
    light.hold.torque_scale = 0.1;
    let h = again(&light, &r, 1, 1).hold.unwrap();
    assert!(
        h.holds && h.displacement <= held.displacement,
        "{h:?} vs {held:?}"
    );
}

#[test]
fn table_friction_in_the_test_only_helps() {
    let (sc, r) = holding_single_grasp();
    let mut with = sc.clone();
    with.hold.table_friction = true;
    let h = again(&with, &r, 1, 1).hold.unwrap();
    let lifted = r.hold.unwrap();
    assert!(h.holds, "{h:?}");
    assert!(
        h.displacement <= lifted.displacement + 1e-4,
        "{h:?} vs {lifted:?}"
    );
}

#[test]
fn the_squeeze_presses_the_grasp_and_the_lift_verdict_reads_it() {
    // Without a squeeze the motors keep the last action's small lead; with one, every
    // contact presses harder: the friction the contacts could carry (the lift ratio)
    // grows on every goal, and the squeeze moves the object a little.
    let plain = load(DUAL);
    let mut squeezed = plain.clone();
    squeezed.hold.squeeze = 0.3;
    let a = base_eval(&plain, 2);
    let b = base_eval(&squeezed, 2);
    let mut goals = 0;
    for (a, b) in a.iter().zip(&b) {
        assert_eq!(
            (a.outcome, a.steps, a.final_pose, a.ret),
            (b.outcome, b.steps, b.final_pose, b.ret)
        );
        let (Some(ha), Some(hb)) = (a.hold, b.hold) else {
            assert_eq!((a.hold, b.hold), (None, None));
            continue;
        };
        goals += 1;
        assert!(hb.lift > ha.lift, "{ha:?} {hb:?}");
        assert!(ha.lift.is_finite() && ha.lift >= 0.0 && hb.squeeze_shift >= 0.0);
        assert_eq!(
            hb.lifts,
            hb.lift >= 1.0 && hb.squeeze_shift < squeezed.hold.max_displacement
        );
    }
    assert!(goals >= 10, "{goals} goals");
}

#[test]
fn a_dropped_grasp_earns_the_dropped_reward() {
    // The base policy ignores rewards, so the episodes are the same; a goal that does not
    // hold earns `rewards.dropped` instead of `rewards.goal` (its return changes by
    // γ^(actions − 1) · (dropped − goal)), every other return is unchanged.
    let plain = load_thesis_rewards(SINGLE);
    let mut judged = plain.clone();
    judged.rewards.dropped = Some(-5.0);
    let a = base_eval(&plain, 2);
    let b = base_eval(&judged, 2);
    let gamma = plain.learner.gamma;
    let (mut dropped, mut held) = (0, 0);
    for (a, b) in a.iter().zip(&b) {
        assert_eq!((a.outcome, a.steps, a.hold), (b.outcome, b.steps, b.hold));
        match a.hold {
            Some(h) if !h.holds => {
                dropped += 1;
                let want = gamma.powi(a.steps as i32 - 1) * (-5.0 - plain.rewards.goal);
                assert!(((b.ret - a.ret) - want).abs() < 1e-4, "{a:?}\n{b:?}");
            }
            _ => {
                held += a.hold.is_some() as u32;
                assert_eq!(a.ret, b.ret);
            }
        }
    }
    assert!(dropped > 0, "{dropped} dropped, {held} held");
}

/// Records with the goal-state fields (and the physics steps the hold test adds)
/// cleared.
fn strip(recs: &[EpisodeRecord]) -> Vec<EpisodeRecord> {
    recs.iter()
        .map(|r| EpisodeRecord {
            hold: None,
            env_steps: 0,
            ..r.clone()
        })
        .collect()
}

#[test]
fn the_hold_test_changes_no_trajectory_and_repeats_at_any_thread_count() {
    for file in [SINGLE, DUAL] {
        let on = load(file);
        let mut off = on.clone();
        off.hold.enabled = false;
        let a = base_eval(&on, 1);
        let b = base_eval(&on, 2);
        assert_eq!(a, b, "{file}: the hold test depends on the threads");
        let c = base_eval(&off, 2);
        assert!(c.iter().all(|r| r.hold.is_none()), "{file}");
        // Two-contact grasps (the dual-arm base policy closes on the two fingertips)
        // let the object slip out under its weight (the test stops at the first run
        // that breaks a threshold).
        let tip = |side| Toucher::Link { side, index: 2 }.bit();
        let fingertips = tip(Side::Right) | tip(Side::Left);
        let pinched = a
            .iter()
            .filter(|r| r.outcome == Outcome::Goal && r.touchers == fingertips);
        assert_eq!(pinched.clone().count() > 0, file == DUAL, "{file}");
        for r in pinched {
            let h = r.hold.unwrap();
            assert!(!h.holds && h.failed_run > 0, "{file}: {r:?}");
        }
        assert_eq!(
            strip(&a),
            strip(&c),
            "{file}: the hold test changed a record"
        );
        // ... only the physics steps it took: a judged goal's squeeze and test runs.
        for (x, y) in a.iter().zip(&c) {
            let judged = x.hold.is_some();
            assert_eq!(x.env_steps > y.env_steps, judged, "{file}: {x:?} / {y:?}");
        }
        let s = Summary::from_records(&off.name, "base", &c, 0.0, 0, 1);
        assert_eq!((s.hold_rate, s.holds), (None, None), "{file}");
        assert!(s.table().contains("not tested"));
    }
}

#[test]
fn draining_mid_run_leaves_the_checks_alone() {
    // Draining after every tick gives the same records, checks included, as one drain
    // at the end (K = 4: the grasps of several envs of a world at once).
    let sc = load(SINGLE);
    let starts = sc.test_region.starts(0.0)[..24].to_vec();
    let plan = || StartPlan::each_once(starts.clone());
    let mut whole = engine(&sc, PolicyKind::Base, plan(), 4, 2, 0);
    whole.run_until_idle(64, |_| {});
    let whole = whole.drain_episodes();
    let mut ticked = engine(&sc, PolicyKind::Base, plan(), 4, 1, 0);
    let mut drained = Vec::new();
    while ticked.live() > 0 {
        ticked.run_ticks(1);
        drained.extend(ticked.drain_episodes());
    }
    drained.sort_by_key(|r| (r.env, r.episode));
    assert_eq!(drained, whole);
    assert!(whole.iter().filter(|r| r.hold.is_some()).count() >= 10);
}

#[test]
fn training_episodes_get_their_quality_and_a_hold_test_only_when_rewarded() {
    let sc = load(SINGLE);
    let l = sc.learner.build(&sc).unwrap();
    let starts = vec![sc.test_region.starts(0.0)[..12].to_vec()];
    let recs = wholearm::train::train_pass(&sc, vec![l], &starts, 1, 0, 1)
        .unwrap()
        .records;
    assert!(recs.iter().all(|r| r.hold.is_none()));
    for r in &recs {
        assert_eq!(r.epsilon.is_some(), r.outcome == Outcome::Goal, "{r:?}");
    }
    // When the reward depends on the verdict, training goals are judged.
    let mut judged = sc.clone();
    judged.rewards.dropped = Some(0.0);
    let l = judged.learner.build(&judged).unwrap();
    let recs = wholearm::train::train_pass(&judged, vec![l], &starts, 1, 0, 1)
        .unwrap()
        .records;
    assert!(recs.iter().any(|r| r.outcome == Outcome::Goal));
    for r in &recs {
        assert_eq!(r.hold.is_some(), r.outcome == Outcome::Goal, "{r:?}");
    }
}

#[test]
fn the_quality_bonus_adds_k_epsilon_to_the_goal_reward() {
    // The base policy ignores rewards, so the episodes are the same; a goal's return
    // gains γ^(actions − 1) · k · ε, every other return is unchanged.
    let mut plain = load_thesis_rewards(SINGLE);
    plain.hold.enabled = false;
    let mut shaped = plain.clone();
    let k = 4.0f32;
    shaped.rewards.quality_bonus = k;
    let a = base_eval(&plain, 2);
    let b = base_eval(&shaped, 2);
    let gamma = plain.learner.gamma;
    let mut goals = 0;
    for (a, b) in a.iter().zip(&b) {
        assert_eq!(
            (a.outcome, a.steps, a.final_pose, a.epsilon),
            (b.outcome, b.steps, b.final_pose, b.epsilon)
        );
        if a.outcome == Outcome::Goal {
            goals += 1;
            let want = gamma.powi(a.steps as i32 - 1) * k * a.epsilon.unwrap();
            assert!(
                ((b.ret - a.ret) - want).abs() < 1e-4,
                "{a:?}\n{b:?}: gained {} want {want}",
                b.ret - a.ret
            );
            assert!(want > 0.0);
        } else {
            assert_eq!(a.ret, b.ret);
        }
    }
    assert!(goals > 0);
}

#[test]
fn a_training_run_hold_tests_its_last_evaluation_only() {
    // A small run: a 3 × 3 test grid where the base policy succeeds, 4 region starts
    // per pass, 3 passes, evaluated after each: the curve's evaluations skip the hold
    // test, the last one runs it. A vanishing step size keeps the greedy policy the
    // base action (the default prior), so every evaluation has goals.
    let mut sc = load(SINGLE);
    sc.learner.alpha = 1e-9;
    sc.test_region.grid = 3;
    sc.test_region.center = [0.25, 0.5];
    sc.test_region.size = 0.1;
    sc.training.region = 4;
    sc.learner.episodes = 3;
    let opts = wholearm::train::TrainOptions::new(1, 1);
    let run = wholearm::train::train_seeds(&sc, &[0], &opts, &|_| {})
        .unwrap()
        .remove(0);
    let greedy: Vec<&Summary> = run
        .passes
        .iter()
        .filter_map(|p| p.greedy.as_ref())
        .collect();
    assert_eq!(greedy.len(), 3);
    for g in &greedy[..2] {
        assert!(g.successes > 0 && g.hold_rate.is_none(), "{g:?}");
    }
    assert!(run.summary.hold_rate.is_some(), "{:?}", run.summary);
    assert_eq!(&run.summary, *greedy.last().unwrap());
    let goals = run.records.iter().filter(|r| r.outcome == Outcome::Goal);
    assert!(goals
        .clone()
        .all(|r| r.hold.is_some() && r.epsilon.is_some()));
}

#[test]
fn with_held_as_the_goal_a_closure_that_drops_is_a_step_and_the_episode_goes_on() {
    // The base policy under `hold.goal: Held`: every goal holds; a closure that does not
    // hold no longer ends the episode, so some episodes close more than once, and the
    // share of episodes ending in a held grasp is at least what `Closure` gives.
    let closure = load(DUAL);
    let mut held = closure.clone();
    held.hold.goal = wholearm::scenario::GoalCondition::Held;
    held.hold.squeeze = 0.2;
    let a = base_eval(&closure, 2);
    let b = base_eval(&held, 2);
    assert_eq!(base_eval(&held, 1), b, "Held depends on the threads");
    let mut goals = 0;
    for (a, b) in a.iter().zip(&b) {
        assert_eq!(a.closures, (a.outcome == Outcome::Goal) as u32, "{a:?}");
        if b.outcome == Outcome::Goal {
            goals += 1;
            assert!(b.hold.unwrap().holds, "{b:?}");
            assert!(b.closures >= 1);
        } else {
            assert_eq!(b.hold, None, "{b:?}");
        }
        // The same start: up to the first closure the episodes are the same.
        if a.outcome != Outcome::Goal {
            assert_eq!(
                (a.outcome, a.steps, a.ret),
                (b.outcome, b.steps, b.ret),
                "{a:?}\n{b:?}"
            );
        }
    }
    assert!(
        b.iter().any(|r| r.closures > 1),
        "no episode went on past a dropped closure"
    );
    let (sa, sb) = (
        Summary::from_records(&closure.name, "base", &a, 0.0, 0, 1),
        Summary::from_records(&held.name, "base", &b, 0.0, 0, 1),
    );
    assert_eq!(sb.hold_rate, Some(sb.success_rate));
    assert!(sb.closure_rate >= sb.success_rate);
    assert_eq!(sa.closure_rate, sa.success_rate);
    assert!(goals > 0);
    // Packed K = 16 runs every env as alone, the judgement included.
    let (c, _) = Evaluation::new(&held)
        .starts(held.test_region.starts(0.0))
        .envs_per_world(16)
        .threads(2)
        .run(PolicyKind::Base)
        .map(|e| (e.records, e.k))
        .unwrap();
    assert_eq!(c, b);
}
