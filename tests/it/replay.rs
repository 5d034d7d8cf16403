//! Recorded episodes: the replay of a test point is eval's episode from that point,
//! frame for physics step; scene frames of the batch API.

use std::sync::Arc;

use wholearm::batch::BatchEnv;
use wholearm::components::Outcome;
use wholearm::engine::{EpisodeRecord, PolicyKind};
use wholearm::eval::Evaluation;
use wholearm::replay::{record_episode, Replay, ReplayOptions, ReplayPolicy, ReplayStart};
use wholearm::scenario::{Scenario, TrainingCase};
use wholearm::scene::Outline;
use wholearm::train::{case_starts, train_pass};

use crate::common::{load, DUAL, SINGLE};

fn replay(sc: &Scenario, policy: ReplayPolicy, point: usize, seed: u64) -> Replay {
    record_episode(
        sc,
        &ReplayOptions {
            policy,
            start: ReplayStart::Point(point),
            rotation: None,
            seed,
        },
    )
    .expect("records")
}

/// The replay's record is eval's, and its frames tell the same episode.
fn assert_same_episode(sc: &Scenario, r: &Replay, eval: &EpisodeRecord) {
    let what = format!("point {} ({})", eval.env, r.policy);
    assert_eq!(r.record, *eval, "{what}: replay record vs eval");
    // One frame before the first step and one per step, steps counted 0, 1, 2, …
    for (i, f) in r.frames.iter().enumerate() {
        assert_eq!(f.step as usize, i, "{what}");
    }
    let decisions: Vec<_> = r.decisions().collect();
    assert_eq!(
        decisions.len() as u32,
        eval.steps,
        "{what}: one decision per action"
    );
    for (k, d) in decisions.iter().enumerate() {
        assert_eq!(d.action_number as usize, k + 1, "{what}");
    }
    let last = r.frames.last().unwrap();
    // The episode ends at a decision, or, for a judged goal, at the verdict of its
    // hold test, after the frames of its squeeze and runs.
    assert_eq!(last.decision, eval.hold.is_none(), "{what}");
    assert_eq!(
        last.judging.and_then(|j| j.held),
        eval.hold.map(|h| h.holds),
        "{what}"
    );
    assert_eq!(last.outcome, Some(eval.outcome), "{what}");
    assert_eq!(last.ret, eval.ret, "{what}: return so far at the end");
    assert_eq!(decisions.last().unwrap().object, eval.final_pose, "{what}");
    // The captured contacts and closure verdict are what the decisions saw: the
    // reward of every non-final decision is the contact reward of the contacts
    // captured there, no such decision is in closure, and a goal ends in closure.
    let rw = &sc.rewards;
    // (With `hold.goal: Held` a closure that did not hold is a decision too, scored at
    // its verdict: only the thesis's goal makes every earlier decision unclosed.)
    let closure_ends = sc.hold.goal == wholearm::scenario::GoalCondition::Closure;
    for d in decisions[..decisions.len() - 1]
        .iter()
        .filter(|_| closure_ends)
    {
        let expect = match d.contacts.len() {
            0 => rw.no_contact,
            1 => rw.one_contact,
            _ => rw.multi_contact,
        };
        assert_eq!(d.reward, expect, "{what}: decision {}", d.action_number);
        assert!(!d.closure, "{what}: closure before the end");
    }
    if closure_ends || eval.outcome == Outcome::Goal {
        assert_eq!(
            decisions.last().unwrap().closure,
            eval.outcome == Outcome::Goal,
            "{what}"
        );
    }
    // Between decisions the action and its number hold; frames carry every link.
    for f in &r.frames {
        assert_eq!(f.links.len(), 2 * sc.robot.links.len());
        assert_eq!(f.joints.len(), f.links.len());
    }
}

/// Up to `n` test points whose episode touched or moved the object (a record that
/// tells the trajectory apart: a random policy seldom reaches the object), spread
/// over the grid.
fn pushed(records: &[EpisodeRecord], n: usize) -> Vec<usize> {
    let moved = |r: &EpisodeRecord| {
        r.touchers != 0 || (r.final_pose[0] - r.start[0]).hypot(r.final_pose[1] - r.start[1]) > 1e-3
    };
    let points: Vec<usize> = (0..records.len()).filter(|&i| moved(&records[i])).collect();
    assert!(!points.is_empty(), "no episode reached the object");
    let n = n.min(points.len());
    (0..n)
        .map(|k| points[k * (points.len() - 1) / (n - 1).max(1)])
        .collect()
}

#[test]
fn replays_of_base_and_random_make_evals_decisions() {
    for file in [DUAL, SINGLE] {
        let sc = load(file);
        for (policy, kind, seed) in [
            (ReplayPolicy::Base, PolicyKind::Base, 0),
            (ReplayPolicy::Random, PolicyKind::Random, 7),
        ] {
            let eval = Evaluation::new(&sc)
                .rotation(sc.test_region.rotation)
                .seed(seed)
                .envs_per_world(1)
                .run(kind)
                .unwrap()
                .records;
            for i in pushed(&eval, 3) {
                let r = replay(&sc, policy.clone(), i, seed);
                assert_eq!(r.point, Some(i));
                assert_same_episode(&sc, &r, &eval[i]);
            }
        }
    }
}

#[test]
fn a_random_replay_depends_on_its_seed_and_point() {
    // The comparison above can tell streams apart: another seed, or the stream of
    // another point, gives another episode where the object is pushed.
    let sc = load(SINGLE);
    let eval = Evaluation::new(&sc)
        .rotation(0.0)
        .seed(7)
        .envs_per_world(1)
        .run(PolicyKind::Random)
        .unwrap()
        .records;
    let i = pushed(&eval, 1)[0];
    let other_seed = replay(&sc, ReplayPolicy::Random, i, 8);
    assert_ne!(other_seed.record.final_pose, eval[i].final_pose);
    let here = replay(&sc, ReplayPolicy::Random, i, 7)
        .decisions()
        .map(|f| f.action)
        .collect::<Vec<_>>();
    let j = (i + 1) % eval.len();
    let there = replay(&sc, ReplayPolicy::Random, j, 7)
        .decisions()
        .map(|f| f.action)
        .collect::<Vec<_>>();
    assert_ne!(
        here, there,
        "points {i} and {j} draw from their own streams"
    );
}

#[test]
fn a_replay_at_a_rotation_is_evals_episode_at_that_rotation() {
    let sc = load(DUAL);
    let rotation = 0.6;
    let eval = Evaluation::new(&sc)
        .rotation(rotation)
        .seed(3)
        .envs_per_world(1)
        .run(PolicyKind::Random)
        .unwrap()
        .records;
    let r = record_episode(
        &sc,
        &ReplayOptions {
            policy: ReplayPolicy::Random,
            start: ReplayStart::Point(12),
            rotation: Some(rotation),
            seed: 3,
        },
    )
    .unwrap();
    assert_eq!(r.start[2], rotation);
    assert_same_episode(&sc, &r, &eval[12]);
}

#[test]
fn replays_of_a_learned_policy_make_evals_decisions() {
    let sc = load(SINGLE);
    let starts = case_starts(&sc, TrainingCase::Multiple);
    let mut learner = sc.learner.build(&sc).unwrap();
    for pass in 0..3 {
        let mut l = train_pass(
            &sc,
            vec![learner],
            std::slice::from_ref(&starts),
            1,
            pass,
            1,
        )
        .unwrap()
        .learners;
        learner = l.remove(0);
    }
    let learner = Arc::new(learner);
    let eval = Evaluation::new(&sc)
        .rotation(0.0)
        .learners(&[Arc::clone(&learner)])
        .unwrap()
        .records
        .remove(0);
    let mut actions = std::collections::BTreeSet::new();
    for i in [0usize, 21, 55, 99] {
        let r = replay(&sc, ReplayPolicy::Learner(Arc::clone(&learner)), i, 0);
        assert_eq!(r.policy, "learner");
        assert_same_episode(&sc, &r, &eval[i]);
        actions.extend(r.decisions().filter_map(|f| f.action));
    }
    // A learned policy, not the base action throughout.
    assert!(actions.len() > 1, "actions {actions:?}");
}

#[test]
fn an_explicit_start_is_checked_and_recorded() {
    let sc = load(DUAL);
    let r = record_episode(
        &sc,
        &ReplayOptions {
            policy: ReplayPolicy::Base,
            start: ReplayStart::At([0.05, 0.45, 0.3]),
            rotation: None,
            seed: 0,
        },
    )
    .unwrap();
    assert_eq!(r.point, None);
    assert_eq!(r.start, [0.05, 0.45, 0.3]);
    assert_eq!(r.frames[0].object, [0.05, 0.45, 0.3]);
    assert!(r.frames[0].contacts.is_empty() && r.frames[0].action.is_none());
    // The base action is action 0: every driven joint +Δ.
    assert_eq!(r.frames[1].action, Some(0));
    assert!(r.frames[1].deltas.iter().all(|&d| d == 1));
    for (start, needle) in [
        ([0.0, 0.02, 0.0], "overlaps the torso"),
        ([0.0, 2.0, 0.0], "beyond the arm's reach"),
        ([f32::NAN, 0.4, 0.0], "finite"),
    ] {
        let e = record_episode(
            &sc,
            &ReplayOptions {
                policy: ReplayPolicy::Base,
                start: ReplayStart::At(start),
                rotation: None,
                seed: 0,
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains(needle), "{start:?}: {e}");
    }
    let e = record_episode(
        &sc,
        &ReplayOptions {
            policy: ReplayPolicy::Base,
            start: ReplayStart::Point(100),
            rotation: None,
            seed: 0,
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("0 to 99"), "{e}");
}

#[test]
fn the_geometry_outlines_every_object_shape() {
    for file in crate::common::bundled_files() {
        let sc = Scenario::load(&file).unwrap();
        let g = wholearm::scene::SceneGeometry::new(&sc).unwrap();
        assert!(!g.object.is_empty(), "{}", file.display());
        for o in &g.object {
            match o {
                Outline::Polygon { vertices } => assert!(vertices.len() >= 3),
                Outline::Circle { radius, .. } => assert!(*radius > 0.0),
            }
        }
        assert_eq!(g.test_points.len(), sc.test_region.grid.pow(2));
    }
    let l = load("dual_arm_l_shape.ron");
    let g = wholearm::scene::SceneGeometry::new(&l).unwrap();
    assert_eq!(g.object.len(), 2, "the L is two boxes");
}

#[test]
fn batch_scene_frames_follow_the_env() {
    let sc = load(DUAL);
    let mut env = BatchEnv::new(&sc, 3, 0, 1).unwrap();
    env.reset();
    let before = env.scene(1);
    let start = sc.test_region.starts(0.0)[1];
    assert_eq!(before.object, start);
    assert_eq!((before.step, before.action_number), (0, 0));
    assert!(!before.decision && before.action.is_none());
    let (d, joints) = (env.obs_dim(), 2 * sc.robot.links.len());
    let mut steps = 0;
    for k in 1..=6 {
        let step = env.step(&[0, 4, 0]);
        let (obs, ended) = (step.obs[d..2 * d].to_vec(), step.infos[1].outcome);
        let f = env.scene(1);
        assert!(f.decision, "action {k}");
        assert_eq!((f.action, f.action_number), (Some(4), k));
        assert!(f.step > steps, "step {} after {steps}", f.step);
        steps = f.step;
        // The frame's joint angles and object position are the observation's.
        assert_eq!(&f.joints[..], &obs[..joints]);
        assert_eq!(&f.object[..2], &obs[joints..joints + 2]);
        assert_eq!(f.outcome, ended);
        if ended.is_some() {
            break;
        }
    }
}
