//! Many envs, one learner (`LearnerPlan::Shared`, `learner.envs`): a shared learner
//! driven by one env each is the owned learner bit for bit, and a learner trained by
//! many envs is the same at any thread count and any packing.

use wholearm::engine::{Engine, EngineConfig, EpisodeRecord, LearnerPlan, PolicyKind, StartPlan};
use wholearm::learner::Sarsa;
use wholearm::scenario::{FieldError, Scenario, TrainingCase};
use wholearm::train::{case_starts, pass_starts, train_seeds, TrainOptions};

use crate::common::load as scenario;

/// Trains with `learners` for two episodes per env (of at most 12 actions) over the
/// multiple-case starts, K envs per world; the learners and the records in (env,
/// episode) order.
fn run(
    sc: &Scenario,
    learners: LearnerPlan,
    envs: usize,
    k: usize,
    threads: usize,
) -> (Vec<Sarsa>, Vec<EpisodeRecord>) {
    let mut sc = sc.clone();
    sc.control.action_cap = 12;
    let sc = &sc;
    let starts = case_starts(sc, TrainingCase::Multiple);
    let mut plan = StartPlan::cycle(starts, envs);
    plan.episodes_per_env = Some(2);
    let mut engine = Engine::new(
        sc,
        EngineConfig {
            envs_per_world: k,
            seed: 7,
            threads,
            policy: PolicyKind::Learner { train: true },
            plan,
            record_episodes: true,
            learners,
        },
    )
    .expect("engine builds");
    engine.run_until_idle(256, |_| {});
    let mut records = engine.drain_episodes();
    records.sort_by_key(|r| (r.env, r.episode));
    (engine.take_learners(), records)
}

fn same_weights(a: &Sarsa, b: &Sarsa) -> bool {
    a.decisions() == b.decisions()
        && a.weights()
            .iter()
            .zip(b.weights())
            .all(|(x, y)| x.to_bits() == y.to_bits())
}

fn same_records(a: &[EpisodeRecord], b: &[EpisodeRecord]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            (x.env, x.episode, x.outcome, x.steps) == (y.env, y.episode, y.outcome, y.steps)
                && x.ret.to_bits() == y.ret.to_bits()
                && x.final_pose.map(f32::to_bits) == y.final_pose.map(f32::to_bits)
        })
}

#[test]
fn a_shared_learner_of_one_env_each_is_the_owned_learner_bit_for_bit() {
    let sc = scenario("dual_arm_large_box.ron");
    let fresh = sc.learner.build(&sc).unwrap();
    let envs = 4;
    let (owned, owned_records) = run(
        &sc,
        LearnerPlan::Owned(vec![fresh.clone(); envs]),
        envs,
        1,
        1,
    );
    assert!(owned.iter().all(|l| l.weights().iter().any(|w| *w != 0.0)));
    for (k, threads) in [(1, 1), (4, 2)] {
        let (shared, records) = run(
            &sc,
            LearnerPlan::Shared {
                learners: vec![fresh.clone(); envs],
                of_env: (0..envs as u32).collect(),
            },
            envs,
            k,
            threads,
        );
        assert_eq!(shared.len(), envs);
        assert!(
            owned.iter().zip(&shared).all(|(a, b)| same_weights(a, b)),
            "K = {k}, {threads} threads: the shared learners differ from the owned ones"
        );
        assert!(
            same_records(&owned_records, &records),
            "K = {k}: records differ"
        );
    }
}

#[test]
fn envs_sharing_a_learner_give_the_same_learner_at_any_thread_count_and_packing() {
    let sc = scenario("single_arm_small_box.ron");
    let fresh = sc.learner.build(&sc).unwrap();
    let plan = || LearnerPlan::Shared {
        learners: vec![fresh.clone(); 2],
        of_env: vec![0, 1, 0, 1, 0, 1, 0, 1],
    };
    let (a, ra) = run(&sc, plan(), 8, 1, 1);
    assert_eq!(ra.len(), 16);
    for (k, threads) in [(1, 2), (4, 2), (16, 1)] {
        let (b, rb) = run(&sc, plan(), 8, k, threads);
        assert!(
            a.iter().zip(&b).all(|(x, y)| same_weights(x, y)),
            "K = {k}, {threads} threads: the learners differ"
        );
        assert!(
            same_records(&ra, &rb),
            "K = {k}, {threads} threads: records differ"
        );
    }
    // Each learner took the updates of its four envs: more decisions than any one
    // env's episodes, and the two learners differ.
    let decisions: u64 = ra
        .iter()
        .filter(|r| r.env % 2 == 0)
        .map(|r| r.steps as u64)
        .sum();
    assert_eq!(a[0].decisions(), decisions);
    assert!(!same_weights(&a[0], &a[1]));
}

#[test]
fn train_with_many_envs_is_identical_at_any_thread_count_and_packing() {
    let mut sc = scenario("dual_arm_large_box.ron");
    sc.learner.envs = 4;
    sc.learner.episodes = 2;
    sc.training.region = 6;
    sc.control.action_cap = 12;
    let seeds = [3, 5];
    let at = |threads: usize, k: usize| {
        let mut opts = TrainOptions::new(0, threads);
        opts.envs_per_world = k;
        train_seeds(&sc, &seeds, &opts, &|_| {}).unwrap()
    };
    let a = at(1, 1);
    for (threads, k) in [(2, 4), (2, 16)] {
        let b = at(threads, k);
        for (x, y) in a.iter().zip(&b) {
            let (lx, ly) = (x.learner.as_ref().unwrap(), y.learner.as_ref().unwrap());
            assert!(
                same_weights(lx, ly),
                "seed {}: {threads} threads, K = {k}: the learners differ",
                x.seed
            );
            assert_eq!(x.summary, y.summary, "seed {}", x.seed);
        }
    }
    // The episodes come back in the run's order, from the starts the run's seed draws
    // per pass, whatever the envs: episode e of pass p started at pass_starts(p)[e].
    for run in &a {
        assert_eq!(run.episodes.len(), 12);
        for (i, (pass, r)) in run.episodes.iter().enumerate() {
            let starts = pass_starts(&sc, sc.learner.case, run.seed, *pass as u64);
            assert_eq!((r.env, r.episode as usize), (0, i % 6));
            assert_eq!(r.start, starts[i % 6], "seed {} episode {i}", run.seed);
        }
    }
}

#[test]
fn a_new_episodes_first_action_waits_for_no_later_envs_update_at_any_packing() {
    // Seed 3 of the dual box, 16 envs training one learner: in pass 2 an env's episode
    // ends at a tick at which a later env of its world of 8 decides too. With one env per
    // world the learner sees that env's update, its next episode's first action, then the
    // later env's update; a world of 8 once ran the learner part of the tick for all its
    // envs at once (every update, then the first actions), so the first action was chosen
    // from other weights and another t of ε = 1/t, and the run took another course.
    let mut sc = scenario("dual_arm_large_box.ron");
    sc.learner.episodes = 3;
    let at = |k: usize| {
        let mut opts = TrainOptions::new(0, 2);
        opts.envs_per_world = k;
        train_seeds(&sc, &[3], &opts, &|_| {}).unwrap().remove(0)
    };
    let (a, b) = (at(1), at(8));
    let records = |r: &wholearm::train::TrainRun| -> Vec<EpisodeRecord> {
        r.episodes.iter().map(|(_, e)| e.clone()).collect()
    };
    assert!(
        same_records(&records(&a), &records(&b)),
        "K = 8: the training episodes differ from K = 1"
    );
    assert!(
        same_weights(a.learner.as_ref().unwrap(), b.learner.as_ref().unwrap()),
        "K = 8: the learner differs from K = 1"
    );
}

#[test]
fn the_envs_of_a_learner_are_checked() {
    for (envs, why) in [(0, "must be ≥ 1"), (1_000_000, "at most")] {
        let mut sc = scenario("dual_arm_large_box.ron");
        sc.learner.envs = envs;
        let FieldError { field, reason } = sc.validate().expect_err("envs accepted");
        assert!(
            field == "learner.envs" && reason.contains(why),
            "envs {envs}: {field}: {reason}"
        );
    }
}
