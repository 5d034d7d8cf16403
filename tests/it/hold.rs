//! Goal-state checks end to end: the grasp quality ε and the post-grasp hold test of
//! every recorded goal, the shaped goal reward, and that neither changes a trajectory.

use std::sync::OnceLock;

use wholearm::components::{Outcome, Side, Toucher};
use wholearm::engine::{Engine, EpisodeLog, EpisodeRecord, PolicyKind, StartPlan};
use wholearm::eval::{evaluate, test_starts, Summary};
use wholearm::hold::{hold_test, scratch_world, GraspState};
use wholearm::scenario::Scenario;
use wholearm::step::StepParams;

use crate::common::{engine, load, DUAL, SINGLE};

/// The base policy's evaluation of `sc` (one episode per test point, K = 1).
fn base_eval(sc: &Scenario, threads: usize) -> Vec<EpisodeRecord> {
    evaluate(sc, PolicyKind::Base, 0.0, 0, 1, threads).expect("evaluate")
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

/// The grasp states of the goal episodes of the base policy from `starts`, captured by
/// the reset stage (read before the records are taken), with the engine.
fn grasps(sc: &Scenario, starts: Vec<[f32; 3]>) -> (Engine, Vec<GraspState>) {
    let mut e = engine(sc, PolicyKind::Base, StartPlan::each_once(starts), 1, 1, 0);
    e.run_until_idle(64, |_| {});
    let mut out = Vec::new();
    for s in &e.shards {
        out.extend(s.world.resource::<EpisodeLog>().grasps.iter().cloned());
    }
    (e, out)
}

/// The first single-arm base goal that holds a quarter of its weight: the scenario,
/// the engine that made the grasp, the grasp and the record.
fn holding_single_grasp() -> (Scenario, Engine, GraspState, EpisodeRecord) {
    static R: OnceLock<Vec<EpisodeRecord>> = OnceLock::new();
    let sc = quarter_load();
    let recs = R.get_or_init(|| base_eval(&sc, 2));
    let r = recs
        .iter()
        .find(|r| r.hold.is_some_and(|h| h.holds))
        .expect("a single-arm base goal that holds a quarter of its weight")
        .clone();
    let (e, mut g) = grasps(&sc, vec![r.start]);
    assert_eq!(g.len(), 1, "one goal, one grasp");
    (sc, e, g.remove(0), r)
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
        table.contains("hold rate") && table.contains(&format!("{held} of")),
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
    let (sc, e, g, r) = holding_single_grasp();
    let h = r.hold.unwrap();
    assert!(
        h.holds && h.displacement < 0.02 && h.rotation < 0.1,
        "{r:?}"
    );
    // The test from the captured grasp state is the record's, and repeats bit for bit.
    let step = *e.step_params();
    let object = &e.config().object;
    assert_eq!(hold_test(&sc, &step, object, &g), h);
    assert_eq!(hold_test(&sc, &step, object, &g), h);
    assert_eq!(g.epsilon(&sc, object), r.epsilon.unwrap());
    // The grasp state: the object where the record leaves it, contacts on both sides.
    assert!(g.contacts().len() >= 2);
    let p = g.object.position;
    assert!((p.x - r.final_pose[0]).abs() < 1e-4 && (p.y - r.final_pose[1]).abs() < 1e-4);
    // The scratch world puts the object back where the grasp had it.
    let w = scratch_world(&sc, &g);
    let rb = &w.bodies[w.envs[0].object];
    assert!((rb.translation() - p).length() < 1e-6);
}

#[test]
fn weak_grasps_do_not_hold() {
    let (sc, e, g, r) = holding_single_grasp();
    let step: StepParams = *e.step_params();
    let object = e.config().object;
    let held = r.hold.unwrap();
    // The full weight (the default), and ten times it: the squeeze gives way.
    let default = load(SINGLE);
    let h = hold_test(&default, &step, &object, &g);
    assert!(!h.holds && h.displacement > held.displacement, "{h:?}");
    assert_eq!(Some(h), single_base()[r.env as usize].hold);
    let mut strong = sc.clone();
    strong.hold.force_scale = 10.0;
    let h = hold_test(&strong, &step, &object, &g);
    assert!(!h.holds && h.displacement >= 0.02, "{h:?}");
    assert!(h.displacement > held.displacement);
    // No grasp at all: the object 2 m clear of the robot moves freely, ½ (g/4) t² ≈
    // 0.31 m under a quarter of its weight.
    let mut free = g.clone();
    free.object.position.x += 2.0;
    free.com.x += 2.0;
    let h = hold_test(&sc, &step, &object, &free);
    let free_fall = 0.5 * 0.25 * sc.physics.gravity * sc.hold.duration.powi(2);
    assert!(
        !h.holds && (h.displacement - free_fall).abs() < 0.01,
        "{h:?}"
    );
    // The same holding grasp judged by thresholds below what it moved: not held.
    let mut strict = sc.clone();
    strict.hold.max_displacement = held.displacement;
    assert!(!hold_test(&strict, &step, &object, &g).holds);
    let mut strict = sc.clone();
    strict.hold.max_rotation = held.rotation;
    assert!(!hold_test(&strict, &step, &object, &g).holds);
    // A smaller force moves it less (the same grasp, a tenth of the weight).
    let mut light = sc.clone();
    light.hold.force_scale = 0.1;
    light.hold.torque_scale = 0.1;
    let h = hold_test(&light, &step, &object, &g);
    assert!(
        h.holds && h.displacement <= held.displacement,
        "{h:?} vs {held:?}"
    );
}

#[test]
fn table_friction_in_the_test_only_helps() {
    let (sc, e, g, r) = holding_single_grasp();
    let mut with = sc.clone();
    with.hold.table_friction = true;
    let h = hold_test(&with, e.step_params(), &e.config().object, &g);
    let lifted = r.hold.unwrap();
    assert!(h.holds, "{h:?}");
    assert!(
        h.displacement <= lifted.displacement + 1e-4,
        "{h:?} vs {lifted:?}"
    );
}

/// Records with the goal-state fields cleared.
fn strip(recs: &[EpisodeRecord]) -> Vec<EpisodeRecord> {
    recs.iter()
        .map(|r| EpisodeRecord {
            hold: None,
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
        // let the object slip out under its weight.
        let tip = |side| Toucher::Link { side, index: 2 }.bit();
        let fingertips = tip(Side::Right) | tip(Side::Left);
        let pinched = a
            .iter()
            .filter(|r| r.outcome == Outcome::Goal && r.touchers == fingertips);
        assert_eq!(pinched.clone().count() > 0, file == DUAL, "{file}");
        for r in pinched {
            let h = r.hold.unwrap();
            assert!(!h.holds && h.displacement > 0.1, "{file}: {r:?}");
        }
        assert_eq!(strip(&a), c, "{file}: the hold test changed a record");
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
    let starts = test_starts(&sc, 0.0)[..24].to_vec();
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
fn training_episodes_get_their_quality_but_no_hold_test() {
    let sc = load(SINGLE);
    let l = wholearm::train::new_learner(&sc, &sc.learner).unwrap();
    let starts = vec![test_starts(&sc, 0.0)[..12].to_vec()];
    let (_, recs) = wholearm::train::train_pass(&sc, vec![l], &starts, 1, 0, 1).unwrap();
    assert!(recs.iter().all(|r| r.hold.is_none()));
    for r in &recs {
        assert_eq!(r.epsilon.is_some(), r.outcome == Outcome::Goal, "{r:?}");
    }
}

#[test]
fn the_quality_bonus_adds_k_epsilon_to_the_goal_reward() {
    // The base policy ignores rewards, so the episodes are the same; a goal's return
    // gains γ^(actions − 1) · k · ε, every other return is unchanged.
    let plain = load(SINGLE);
    let mut shaped = plain.clone();
    let k = 4.0f32;
    shaped.rewards.quality_bonus = k;
    shaped.hold.enabled = false;
    let a = single_base();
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
    let run = wholearm::train::train_seeds(&sc, &[0], &opts, &|| {})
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
