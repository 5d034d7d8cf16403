//! Training through the pipeline: beats the base policy, is thread-count independent,
//! and policy files round-trip and refuse what does not fit.

use std::path::Path;
use std::sync::Arc;

use wholearm::engine::PolicyKind;
use wholearm::eval::Evaluation;
use wholearm::learner::Sarsa;
use wholearm::scenario::{Scenario, TrainingCase};
use wholearm::train::{
    case_starts, load_policy, save_policy, train_pass, train_seeds, TrainOptions,
};

fn scenario(name: &str) -> Scenario {
    Scenario::load(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(name),
    )
    .unwrap()
}

fn trained(sc: &Scenario, passes: u32, threads: usize) -> Sarsa {
    let starts = case_starts(sc, TrainingCase::Multiple);
    let mut learner = sc.learner.build(sc).unwrap();
    for pass in 0..passes {
        let mut l = train_pass(
            sc,
            vec![learner],
            std::slice::from_ref(&starts),
            1,
            100 + pass as u64,
            threads,
        )
        .unwrap()
        .learners;
        learner = l.remove(0);
    }
    learner
}

fn mean_return(r: &[wholearm::engine::EpisodeRecord]) -> f32 {
    r.iter().map(|r| r.ret).sum::<f32>() / r.len() as f32
}

#[test]
fn default_training_beats_the_base_policy() {
    // The scenario's own `train` defaults (region case, 50 passes, prior), seed 0.
    let sc = scenario("single_arm_small_box.ron");
    let base = Evaluation::new(&sc)
        .rotation(0.0)
        .envs_per_world(1)
        .run(PolicyKind::Base)
        .unwrap()
        .records;
    let run = train_seeds(&sc, &[0], &TrainOptions::new(0, 0), &|_| {})
        .unwrap()
        .remove(0);
    assert_eq!(run.records.len(), 100);
    let successes = |r: &[wholearm::engine::EpisodeRecord]| {
        r.iter()
            .filter(|e| e.outcome == wholearm::components::Outcome::Goal)
            .count()
    };
    assert!(
        successes(&run.records) > successes(&base)
            && mean_return(&run.records) > mean_return(&base),
        "learned {} successes, return {}; base {}, {}",
        successes(&run.records),
        mean_return(&run.records),
        successes(&base),
        mean_return(&base)
    );
}

#[test]
fn training_is_identical_at_one_and_two_threads() {
    let sc = scenario("dual_arm_large_box.ron");
    let a = trained(&sc, 2, 1);
    let b = trained(&sc, 2, 2);
    assert_eq!(a.decisions(), b.decisions());
    assert!(a
        .weights()
        .iter()
        .zip(b.weights())
        .all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(
        a.weights().iter().any(|w| *w != 0.0),
        "training changed nothing"
    );
}

#[test]
fn a_fresh_learner_in_the_pipeline_is_the_base_policy() {
    let sc = scenario("dual_arm_large_box.ron");
    let base = Evaluation::new(&sc)
        .rotation(0.0)
        .envs_per_world(1)
        .run(PolicyKind::Base)
        .unwrap()
        .records;
    let fresh = Arc::new(sc.learner.build(&sc).unwrap());
    let greedy = Evaluation::new(&sc)
        .rotation(0.0)
        .learners(&[fresh])
        .unwrap()
        .records
        .remove(0);
    assert_eq!(base, greedy);
}

#[test]
fn policy_files_round_trip_and_refuse_bad_input() {
    let sc = scenario("single_arm_small_box.ron");
    let learner = trained(&sc, 1, 0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.bin");
    save_policy(&path, &sc, &learner).unwrap();
    let back = load_policy(&path, &sc).unwrap();
    assert_eq!(back.weights(), learner.weights());
    assert_eq!(back.decisions(), learner.decisions());
    assert_eq!(back.alpha(), learner.alpha());

    // Another scenario's state layout does not fit.
    let other = scenario("dual_arm_large_box.ron");
    let e = load_policy(&path, &other).unwrap_err().to_string();
    assert!(e.contains("does not fit"), "{e}");

    // Truncated and corrupted files.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.bin");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = format!("{:#}", load_policy(&cut, &sc).unwrap_err());
    assert!(e.contains("truncated") || e.contains("checksum"), "{e}");
    let mut bad = bytes.clone();
    let mid = bad.len() - 20;
    bad[mid] ^= 0x55;
    let flipped = dir.path().join("flipped.bin");
    std::fs::write(&flipped, &bad).unwrap();
    let e = format!("{:#}", load_policy(&flipped, &sc).unwrap_err());
    assert!(e.contains("checksum"), "{e}");
    let junk = dir.path().join("junk.bin");
    std::fs::write(&junk, b"hello").unwrap();
    let e = format!("{:#}", load_policy(&junk, &sc).unwrap_err());
    assert!(e.contains("not a wholearm policy"), "{e}");
    // No temporary file is left behind.
    assert!(!dir.path().join("policy.bin.tmp").exists());
}

#[test]
fn a_learning_curve_is_the_same_whether_its_evaluations_overlap_training_or_not() {
    // One seed, one env: at two threads each curve evaluation runs beside the next
    // pass's training (a core would idle otherwise), at one thread in line.
    let mut sc = scenario("dual_arm_large_box.ron");
    sc.learner.episodes = 3;
    sc.training.region = 4;
    sc.control.action_cap = 12;
    let at = |threads: usize| {
        let passes = std::sync::Mutex::new(Vec::new());
        let run = train_seeds(&sc, &[7], &TrainOptions::new(1, threads), &|p| {
            passes.lock().unwrap().push(p.clone())
        })
        .unwrap()
        .remove(0);
        (run, passes.into_inner().unwrap())
    };
    let ((a, seen_a), (b, seen_b)) = (at(1), at(2));
    assert_eq!(a.summary, b.summary);
    assert_eq!(a.records, b.records);
    // Every pass is reported once, in order, with its evaluation.
    for seen in [&seen_a, &seen_b] {
        assert_eq!(seen.iter().map(|p| p.pass).collect::<Vec<_>>(), [1, 2, 3]);
        assert!(seen.iter().all(|p| p.greedy.is_some()));
    }
    for (x, y) in seen_a.iter().zip(&seen_b) {
        assert_eq!(x.greedy, y.greedy, "pass {}", x.pass);
        assert_eq!(
            (x.episodes, x.env_steps, x.train_success),
            (y.episodes, y.env_steps, y.train_success)
        );
    }
}
