//! Results depend on (scenario, seed, K, envs, start plan), never on the number of
//! threads: evaluation records, result files, packed runs and the CLI.

use crate::common;

use std::path::Path;
use std::process::Command;

use common::{engine, env_states, load, scenarios_dir, DUAL, SINGLE};
use wholearm::engine::{Engine, EngineConfig, LearnerPlan, PolicyKind, StartPlan};
use wholearm::eval::{Evaluation, Summary};
use wholearm_cli::report::write_results;

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn evaluate_gives_identical_records_and_files_at_1_and_2_threads() {
    for file in [SINGLE, DUAL] {
        let sc = load(file);
        let rot = sc.test_region.rotation;
        let one = Evaluation::new(&sc)
            .rotation(rot)
            .seed(3)
            .envs_per_world(1)
            .threads(1)
            .run(PolicyKind::Random)
            .expect("evaluate")
            .records;
        let two = Evaluation::new(&sc)
            .rotation(rot)
            .seed(3)
            .envs_per_world(1)
            .threads(2)
            .run(PolicyKind::Random)
            .expect("evaluate")
            .records;
        assert_eq!(one.len(), 100);
        assert_eq!(one, two, "{file}: records differ between 1 and 2 threads");
        if file == SINGLE {
            // A different seed gives a different random run (the seed is used at all).
            // (In the dual-arm region every random episode from these points times out
            // untouched, whatever the seed.)
            let other = Evaluation::new(&sc)
                .rotation(rot)
                .seed(4)
                .envs_per_world(1)
                .threads(2)
                .run(PolicyKind::Random)
                .expect("evaluate")
                .records;
            assert_ne!(one, other, "{file}: seeds 3 and 4 gave the same run");
        }
        // The base policy's contact-rich episodes too.
        let b1 = Evaluation::new(&sc)
            .rotation(rot)
            .seed(3)
            .envs_per_world(1)
            .threads(1)
            .run(PolicyKind::Base)
            .expect("evaluate")
            .records;
        let b2 = Evaluation::new(&sc)
            .rotation(rot)
            .seed(3)
            .envs_per_world(1)
            .threads(2)
            .run(PolicyKind::Base)
            .expect("evaluate")
            .records;
        assert_eq!(
            b1, b2,
            "{file}: base-policy records differ between 1 and 2 threads"
        );

        let dirs = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
        for (d, recs) in dirs.iter().zip([&one, &two]) {
            let s = Summary::from_records(&sc.name, "random", recs, rot, 3, 1);
            write_results(d.path(), &s, recs).expect("write results");
        }
        for name in ["episodes.csv", "summary.json"] {
            let a = read(&dirs[0].path().join(name));
            let b = read(&dirs[1].path().join(name));
            assert!(!a.is_empty());
            assert!(a == b, "{file}: {name} differs between 1 and 2 threads");
        }
        // No temporary files left behind.
        for d in &dirs {
            let names: Vec<_> = std::fs::read_dir(d.path())
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            assert_eq!(names.len(), 2, "{file}: files written {names:?}");
        }
    }
}

#[test]
fn packed_run_is_identical_at_1_and_2_threads() {
    for (file, policy) in [
        (SINGLE, PolicyKind::Random),
        (DUAL, PolicyKind::Random),
        (DUAL, PolicyKind::Base),
    ] {
        let file = &format!("{file} {policy:?}");
        let sc = load(file.split(' ').next().unwrap());
        let run = |threads: usize| {
            let plan = StartPlan::cycle(sc.test_region.starts(sc.test_region.rotation), 16);
            let mut e = engine(&sc, policy, plan, 8, threads, 9);
            assert_eq!(e.shards.len(), 2, "16 envs at K = 8");
            e.run_ticks(200);
            let stats = serde_json::to_string(&e.stats()).unwrap();
            let states = env_states(&mut e);
            let recs = e.drain_episodes();
            (stats, states, recs)
        };
        let (s1, st1, r1) = run(1);
        let (s2, st2, r2) = run(2);
        assert_eq!(s1, s2, "{file}: run stats differ");
        assert!(s1.contains("\"ticks\":200"), "{file}: {s1}");
        assert_eq!(st1.len(), 16);
        assert_eq!(st2.len(), 16);
        for (a, b) in st1.iter().zip(&st2) {
            assert_eq!(a.index, b.index);
            assert_eq!(a.obs, b.obs, "{file}: env {} obs", a.index);
            assert_eq!(a.prev_obs, b.prev_obs, "{file}: env {} prev_obs", a.index);
            assert_eq!(
                (a.phase, a.actions_taken, a.steps_in_action, a.episodes_done),
                (b.phase, b.actions_taken, b.steps_in_action, b.episodes_done),
                "{file}: env {}",
                a.index
            );
            assert_eq!(a.ret.to_bits(), b.ret.to_bits(), "{file}: env {}", a.index);
        }
        assert_eq!(r1, r2, "{file}: episode records differ");
        // 200 ticks are enough for some decisions in every env.
        assert!(st1
            .iter()
            .all(|s| s.episodes_done > 0 || s.actions_taken > 0));
    }
}

/// Runs `wholearm eval` on the single-arm scenario with the random policy, seed 5,
/// under `RAYON_NUM_THREADS=threads`; returns the output folder.
fn cli_eval(threads: &str) -> tempfile::TempDir {
    let out = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .args(["eval", "scenarios/single_arm_small_box.ron"])
        .args(["--policy", "random", "--seed", "5", "--out"])
        .arg(out.path())
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .expect("wholearm runs");
    assert!(
        o.status.success(),
        "wholearm eval failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

#[test]
fn cli_eval_files_are_identical_at_1_and_2_rayon_threads() {
    let a = cli_eval("1");
    let b = cli_eval("2");
    let ca = read(&a.path().join("episodes.csv"));
    let cb = read(&b.path().join("episodes.csv"));
    assert_eq!(ca.iter().filter(|&&c| c == b'\n').count(), 101);
    assert!(ca == cb, "episodes.csv differs between 1 and 2 threads");
    assert!(
        read(&a.path().join("summary.json")) == read(&b.path().join("summary.json")),
        "summary.json differs"
    );
    // And it is the library's evaluation of the same problem.
    let sc = load(SINGLE);
    let recs = Evaluation::new(&sc)
        .rotation(0.0)
        .seed(5)
        .envs_per_world(1)
        .threads(1)
        .run(PolicyKind::Random)
        .unwrap()
        .records;
    let d = tempfile::tempdir().unwrap();
    write_results(
        d.path(),
        &Summary::from_records(&sc.name, "random", &recs, 0.0, 5, 1),
        &recs,
    )
    .unwrap();
    assert!(
        read(&d.path().join("episodes.csv")) == ca,
        "CLI and library differ"
    );
}

/// The size of the pool an engine built with `threads = 0` (what the CLI passes by
/// default) actually has: rayon's default, `RAYON_NUM_THREADS` if set to a positive
/// number, else every core. A test of its own, and the probe that
/// [`zero_threads_means_rayon_num_threads`] runs in child processes under different
/// `RAYON_NUM_THREADS` (which the global pool reads once, at its start).
#[test]
fn pool_probe() {
    let expected = std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let sc = load(SINGLE);
    let e = Engine::new(
        &sc,
        EngineConfig {
            envs_per_world: 1,
            seed: 0,
            threads: 0,
            policy: PolicyKind::Base,
            plan: StartPlan::each_once(vec![[0.0, 0.5, 0.0]]),
            record_episodes: false,
            learners: LearnerPlan::None,
        },
    )
    .unwrap();
    let threads = e.install(rayon::current_num_threads);
    println!("POOL_THREADS={threads}");
    assert_eq!(threads, expected, "threads = 0 must mean rayon's default");
}

#[test]
fn zero_threads_means_rayon_num_threads() {
    for n in ["1", "2", "3"] {
        let o = Command::new(std::env::current_exe().unwrap())
            .args([
                "determinism::pool_probe",
                "--exact",
                "--nocapture",
                "--test-threads=1",
            ])
            .env("RAYON_NUM_THREADS", n)
            .output()
            .expect("test binary runs");
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "probe failed: {out}");
        assert!(
            out.contains(&format!("POOL_THREADS={n}\n")) && out.contains("1 passed"),
            "RAYON_NUM_THREADS={n} not honoured by an engine with threads = 0: {out}"
        );
    }
    assert!(scenarios_dir().join(SINGLE).exists());
}
