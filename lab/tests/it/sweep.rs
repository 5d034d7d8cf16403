//! Sweeps over seeds: the aggregate follows from the per-seed files, a seed's run in a
//! sweep is the run of that seed alone, and region-case starts cover the test region.

use crate::common;

use common::{load, SINGLE};
use wholearm::scenario::TrainingCase;
use wholearm::train::{pass_starts, train_seeds, TrainOptions};
use wholearm_lab::stats::{t_975, Estimate, SignTest};
use wholearm_lab::sweep::run_sweep;

fn short_scenario() -> wholearm::scenario::Scenario {
    let mut sc = load(SINGLE);
    sc.learner.case = TrainingCase::Region;
    sc.training.region = 3;
    sc.learner.episodes = 2;
    sc.control.action_cap = 8;
    sc.test_region.grid = 4;
    sc
}

fn opts(threads: usize) -> TrainOptions {
    TrainOptions::new(1, threads)
}

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn a_seed_whose_learner_diverges_is_reported_and_loses_nothing_but_its_policy() {
    // A constant step of 10⁶ with no bound: the weights overflow within a few updates.
    let mut sc = short_scenario();
    sc.learner.alpha = 1e6;
    sc.learner.adaptive_step = false;
    let sweep = run_sweep(&sc, &[0, 1], &opts(2), &|_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // A policy file of an earlier sweep into the same folder is not kept.
    let stale = dir.path().join("seed-1/policy.bin");
    std::fs::create_dir_all(stale.parent().unwrap()).unwrap();
    std::fs::write(&stale, b"old").unwrap();
    let summary = sweep.write(dir.path()).unwrap();
    let diverged = summary.diverged();
    assert_eq!(diverged.len(), 2, "{diverged:?}");
    let agg = json(&dir.path().join("sweep.json"));
    for (i, (seed, d)) in diverged.iter().enumerate() {
        assert_eq!(*seed, i as u64);
        assert!((1..=2).contains(&d.pass), "{d:?}");
        assert_eq!(
            agg["per_seed"][i]["diverged"]["pass"].as_u64(),
            Some(d.pass as u64)
        );
        let seed_dir = dir.path().join(format!("seed-{seed}"));
        for f in [
            "summary.json",
            "episodes.csv",
            "curve.csv",
            "train_episodes.csv",
        ] {
            assert!(seed_dir.join(f).is_file(), "{f} of seed {seed}");
        }
        assert!(!seed_dir.join("policy.bin").exists());
    }
    assert!(summary.table().contains("diverged in pass"));
}

#[test]
fn aggregate_matches_the_per_seed_files() {
    let sc = short_scenario();
    let seeds = [3, 0, 7];
    let sweep = run_sweep(&sc, &seeds, &opts(2), &|_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let summary = sweep.write(dir.path()).unwrap();
    let agg = json(&dir.path().join("sweep.json"));
    let mut success = Vec::new();
    let mut ret = Vec::new();
    for (i, s) in seeds.iter().enumerate() {
        let d = dir.path().join(format!("seed-{s}"));
        let per = json(&d.join("summary.json"));
        success.push(per["success_rate"].as_f64().unwrap());
        ret.push(per["mean_return"].as_f64().unwrap());
        assert_eq!(agg["per_seed"][i]["seed"].as_u64(), Some(*s));
        assert_eq!(agg["per_seed"][i]["success"], per["success_rate"]);
        assert_eq!(agg["per_seed"][i]["mean_return"], per["mean_return"]);
        // The per-pass curve ends with the final evaluation.
        let curve = std::fs::read_to_string(d.join("curve.csv")).unwrap();
        let last = curve.lines().last().unwrap();
        let cols: Vec<&str> = last.split(',').collect();
        assert_eq!(cols[0], "2");
        assert_eq!(cols[6].parse::<f64>().unwrap(), success[i]);
        assert!(d.join("policy.bin").is_file());
        assert!(agg["per_seed"][i].get("diverged").is_none());
    }
    let e = Estimate::of(&success);
    assert_eq!(summary.success, e);
    let mean = success.iter().sum::<f64>() / 3.0;
    assert!((agg["success"]["mean"].as_f64().unwrap() - mean).abs() < 1e-12);
    let sd = (success.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 2.0).sqrt();
    assert!((e.ci95 - t_975(2) * sd / 3f64.sqrt()).abs() < 1e-12);
    assert!(
        (agg["mean_return"]["mean"].as_f64().unwrap() - ret.iter().sum::<f64>() / 3.0).abs() < 1e-9
    );
    let base = json(&dir.path().join("base").join("summary.json"));
    assert_eq!(agg["base_success"], base["success_rate"]);
    let above = success
        .iter()
        .filter(|&&s| s > base["success_rate"].as_f64().unwrap())
        .count();
    assert_eq!(summary.seeds_above_base_success, above);
    // The sweep's csv has one row per seed, in order.
    let csv = std::fs::read_to_string(dir.path().join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 3);
    assert!(rows[1].starts_with("0,"));
    // Two evaluated passes: a mean curve of two points over three seeds.
    assert_eq!(summary.curve.len(), 2);
    assert_eq!(summary.curve[1].success, e);
}

#[test]
fn a_seed_in_a_sweep_runs_as_it_does_alone() {
    let sc = short_scenario();
    let all = train_seeds(&sc, &[5, 6], &opts(2), &|_| {}).unwrap();
    let alone = train_seeds(&sc, &[6], &opts(1), &|_| {}).unwrap();
    assert_eq!(all[1].records, alone[0].records);
    assert_eq!(
        all[1].learner.as_ref().unwrap().weights(),
        alone[0].learner.as_ref().unwrap().weights()
    );
    assert_eq!(
        all[1].episodes, alone[0].episodes,
        "training episodes differ"
    );
    assert_ne!(
        all[0].learner.as_ref().unwrap().weights(),
        all[1].learner.as_ref().unwrap().weights()
    );
}

#[test]
fn region_starts_are_fresh_per_pass_inside_the_region_and_off_the_grid() {
    let sc = load(SINGLE);
    let t = &sc.test_region;
    let grid = t.points();
    let a = pass_starts(&sc, TrainingCase::Region, 1, 0);
    assert_eq!(a.len(), sc.training.region);
    assert_eq!(
        a,
        pass_starts(&sc, TrainingCase::Region, 1, 0),
        "not repeatable"
    );
    assert_ne!(
        a,
        pass_starts(&sc, TrainingCase::Region, 1, 1),
        "same every pass"
    );
    assert_ne!(
        a,
        pass_starts(&sc, TrainingCase::Region, 2, 0),
        "same every seed"
    );
    for p in &a {
        for k in 0..2 {
            assert!((p[k] - t.center[k]).abs() <= 0.5 * t.size + 1e-6, "{p:?}");
        }
        assert_eq!(p[2], t.rotation);
        assert!(!grid.iter().any(|g| g[0] == p[0] && g[1] == p[1]), "{p:?}");
    }
    // Many draws fill every quarter of the square.
    let many: Vec<_> = (0..20)
        .flat_map(|pass| pass_starts(&sc, TrainingCase::Region, 0, pass))
        .collect();
    for qx in [false, true] {
        for qy in [false, true] {
            assert!(many
                .iter()
                .any(|p| (p[0] > t.center[0]) == qx && (p[1] > t.center[1]) == qy));
        }
    }
    // Listed cases are the scenario's lists.
    assert_eq!(pass_starts(&sc, TrainingCase::Multiple, 9, 3).len(), 6);
}

#[test]
fn sign_test_and_interval() {
    let t = SignTest::of(&[1.0, 2.0, 3.0, 4.0, 5.0], &[0.0; 5]);
    assert_eq!((t.wins, t.losses, t.ties), (5, 0, 0));
    assert!((t.p_value - 2.0 / 32.0).abs() < 1e-12);
    let t = SignTest::of(&[1.0, 0.0, 0.0], &[0.0, 0.0, 1.0]);
    assert_eq!((t.wins, t.losses, t.ties), (1, 1, 1));
    assert!((t.p_value - 1.0).abs() < 1e-12);
    // Student's t: 12.706 at 1 degree of freedom, 2.262 at 9, → 1.96.
    assert!((t_975(1) - 12.706).abs() < 1e-3);
    assert!((t_975(9) - 2.262).abs() < 1e-3);
    assert!((t_975(100_000) - 1.960).abs() < 1e-3);
    let e = Estimate::of(&[0.5]);
    assert_eq!((e.mean, e.ci95, e.min, e.max), (0.5, 0.0, 0.5, 0.5));
}

#[test]
fn a_resumed_run_equals_the_uninterrupted_run() {
    let mut sc = short_scenario();
    sc.learner.episodes = 3;
    let whole = train_seeds(&sc, &[4], &opts(1), &|_| {}).unwrap().remove(0);
    sc.learner.episodes = 1;
    let first = train_seeds(&sc, &[4], &opts(1), &|_| {}).unwrap().remove(0);
    // Through a policy file, as `train --init policy.bin --first-pass 1` does.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("policy.bin");
    wholearm::train::save_policy(&file, &sc, first.learner.as_ref().unwrap()).unwrap();
    let saved = wholearm::train::load_policy(&file, &sc).unwrap();
    sc.learner.episodes = 2;
    let mut o = opts(1);
    o.init = Some(saved);
    o.first_pass = 1;
    let rest = train_seeds(&sc, &[4], &o, &|_| {}).unwrap().remove(0);
    assert_eq!(
        rest.learner.unwrap().weights(),
        whole.learner.unwrap().weights()
    );
    assert_eq!(rest.records, whole.records);
    assert_eq!(rest.passes.last().unwrap().pass, 3);
}
