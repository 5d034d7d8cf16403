//! Results depend on (scenario, seed, K, envs, start plan), never on the number of
//! threads: evaluation records, result files, packed runs and the CLI; and the K envs
//! packed into one physics world never interact (an env's results at K ≤ 16 are its
//! results alone).

mod common;

use std::path::Path;
use std::process::Command;

use common::{engine, env_states, load, scenarios_dir, DUAL, SINGLE};
use wholearm::components::{Object, Phase};
use wholearm::engine::{Engine, EngineConfig, LearnerPlan, PolicyKind, StartPlan};
use wholearm::eval::{evaluate, test_starts, write_results, Summary};
use wholearm::shard::{env_cell, env_offset, group_colour, ColliderTag, ShardPhysics};

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn evaluate_gives_identical_records_and_files_at_1_and_2_threads() {
    for file in [SINGLE, DUAL] {
        let sc = load(file);
        let rot = sc.test_region.rotation;
        let one = evaluate(&sc, PolicyKind::Random, rot, 3, 1, 1).expect("evaluate");
        let two = evaluate(&sc, PolicyKind::Random, rot, 3, 1, 2).expect("evaluate");
        assert_eq!(one.len(), 100);
        assert_eq!(one, two, "{file}: records differ between 1 and 2 threads");
        if file == SINGLE {
            // A different seed gives a different random run (the seed is used at all).
            // (In the dual-arm region every random episode from these points times out
            // untouched, whatever the seed.)
            let other = evaluate(&sc, PolicyKind::Random, rot, 4, 1, 2).expect("evaluate");
            assert_ne!(one, other, "{file}: seeds 3 and 4 gave the same run");
        }
        // The base policy's contact-rich episodes too.
        let b1 = evaluate(&sc, PolicyKind::Base, rot, 3, 1, 1).expect("evaluate");
        let b2 = evaluate(&sc, PolicyKind::Base, rot, 3, 1, 2).expect("evaluate");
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
            let plan = StartPlan::cycle(test_starts(&sc, sc.test_region.rotation), 16);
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
        .current_dir(env!("CARGO_MANIFEST_DIR"))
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
    let recs = evaluate(&sc, PolicyKind::Random, 0.0, 5, 1, 1).unwrap();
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
/// number, else every core. Printed for [`zero_threads_means_rayon_num_threads`], which
/// runs this test in child processes under different `RAYON_NUM_THREADS`.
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
            .args(["pool_probe", "--exact", "--nocapture", "--test-threads=1"])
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

// --- Packing: K envs in one world never interact -------------------------------------

/// Every cell at the origin: the envs of a world overlap exactly.
fn overlapping(file: &str) -> wholearm::scenario::Scenario {
    let mut sc = load(file);
    sc.physics.env_spacing = 0.0;
    sc
}

#[test]
fn envs_packed_on_top_of_each_other_run_as_if_alone() {
    // With every cell at the origin, the envs of a world occupy the same space: only the
    // collision groups (K = 4) or the groups and the contact filter (K = 12, beyond the
    // nine group colours) keep them apart. Each env's episode must be bit for bit the
    // one it has in a world of its own.
    for file in [SINGLE, DUAL] {
        let sc = overlapping(file);
        let rot = sc.test_region.rotation;
        for policy in [PolicyKind::Base, PolicyKind::Random] {
            let alone = evaluate(&sc, policy, rot, 7, 1, 1).expect("evaluate");
            for k in [4, 12] {
                let packed = evaluate(&sc, policy, rot, 7, k, 1).expect("evaluate");
                assert_eq!(
                    alone, packed,
                    "{file} {policy:?}: K = {k} differs from K = 1"
                );
            }
        }
    }
}

#[test]
fn contacts_never_pair_colliders_of_two_envs() {
    // Overlapping envs, stepped through whole episodes: no contact pair of the narrow
    // phase (every pair the broad phase let through and the filters kept) joins two envs.
    for file in [SINGLE, DUAL] {
        let sc = overlapping(file);
        for k in [2, 9, 10, 16] {
            let plan = StartPlan::cycle(test_starts(&sc, sc.test_region.rotation), k);
            let mut e = engine(&sc, PolicyKind::Base, plan, k, 1, 3);
            let mut pairs = 0;
            for _ in 0..400 {
                e.tick();
                let phys = e.shards[0].world.resource::<ShardPhysics>();
                for pair in phys.narrow.contact_pairs() {
                    let slot = |h: rapier2d::prelude::ColliderHandle| {
                        ColliderTag::decode(phys.colliders[h].user_data)
                            .expect("tagged")
                            .slot()
                    };
                    let (a, b) = (slot(pair.collider1), slot(pair.collider2));
                    if pair.manifolds().iter().all(|m| m.points.is_empty()) {
                        continue; // a pair the filters emptied
                    }
                    assert_eq!(
                        a, b,
                        "{file} K = {k}: a contact pair joins envs {a} and {b}"
                    );
                    pairs += 1;
                }
            }
            assert!(pairs > 0, "{file} K = {k}: no contact pair at all");
        }
    }
}

/// Bodies (links, then the object) of env `slot` of shard 0: position and angle.
fn env_body_poses(e: &Engine, slot: usize) -> Vec<(f32, f32, f32)> {
    let phys = e.shards[0].world.resource::<ShardPhysics>();
    let h = &phys.envs[slot];
    h.links
        .iter()
        .map(|l| l.0)
        .chain([h.object])
        .map(|b| {
            let rb = &phys.bodies[b];
            let t = rb.translation();
            (t.x, t.y, rb.rotation().angle())
        })
        .collect()
}

#[test]
fn retired_env_stays_put_and_leaves_its_neighbour_alone() {
    // Two envs in one world, one base-policy episode each: env 0 from the start whose
    // episode ends with the object moving fastest, env 1 from the one that lasts longest.
    // Once env 0 has used up its episodes its world is still stepped for env 1. Env 0's
    // bodies must not move from where its episode ended (no table friction acts on a
    // retired env: its object used to slide on), and env 1's episode must be the one it
    // has alone. (Both cells at the origin, so that env 1 computes at the coordinates
    // it has alone.)
    for file in [SINGLE, DUAL] {
        let sc = overlapping(file);
        let starts = test_starts(&sc, sc.test_region.rotation);
        // Each start alone: its episode's length in ticks and the object's speed at the end.
        let ends: Vec<(usize, f32)> = starts
            .iter()
            .map(|&start| {
                let mut e = engine(
                    &sc,
                    PolicyKind::Base,
                    StartPlan::each_once(vec![start]),
                    1,
                    1,
                    0,
                );
                let mut ticks = 0;
                while e.live() > 0 {
                    e.tick();
                    ticks += 1;
                }
                let mut q = e.shards[0].world.query::<&Object>();
                (ticks, q.single(&e.shards[0].world).unwrap().speed)
            })
            .collect();
        let long = (0..ends.len()).max_by_key(|&i| ends[i].0).unwrap();
        let fast = (0..ends.len())
            .filter(|&i| ends[i].0 + 30 < ends[long].0)
            .max_by(|&a, &b| ends[a].1.total_cmp(&ends[b].1))
            .expect("episodes of different lengths");
        assert!(
            ends[fast].1 > 0.05,
            "{file}: no episode ends with the object moving"
        );

        let plan = StartPlan::each_once(vec![starts[fast], starts[long]]);
        let mut e = engine(&sc, PolicyKind::Base, plan.clone(), 2, 1, 0);
        assert_eq!(e.shards.len(), 1);
        let mut retired_at = None;
        let mut checked = 0;
        while e.live() > 0 {
            e.tick();
            let idle = env_states(&mut e)[0].phase == Phase::Idle;
            match (&retired_at, idle) {
                (None, true) => retired_at = Some(env_body_poses(&e, 0)),
                (Some(at), _) => {
                    assert_eq!(at, &env_body_poses(&e, 0), "{file}: the retired env moved");
                    checked += 1;
                }
                _ => {}
            }
        }
        assert!(
            checked >= 30,
            "{file}: {checked} ticks after the retirement"
        );
        let recs = e.drain_episodes();
        let alone = engine_records(&sc, PolicyKind::Base, &plan, 0);
        assert_eq!(
            recs, alone,
            "{file}: the episodes changed with a retired neighbour"
        );
    }
}

/// The records of `plan` run with one env per world.
fn engine_records(
    sc: &wholearm::scenario::Scenario,
    policy: PolicyKind,
    plan: &StartPlan,
    seed: u64,
) -> Vec<wholearm::engine::EpisodeRecord> {
    let mut e = engine(sc, policy, plan.clone(), 1, 1, seed);
    e.run_until_idle(64, |_| {});
    e.drain_episodes()
}

#[test]
fn packed_cells_fill_a_square_around_the_origin() {
    // K = 1024 envs at the default 10 m spacing: cells within 16 cells (160 m) of the
    // origin in x and y (a square of 33 × 33 cells), all distinct, where the old layout of
    // 8 columns reached 1270 m.
    let sc = load(SINGLE);
    let d = sc.physics.env_spacing;
    for k in [1usize, 2, 9, 10, 25, 64, 1000, 1024, 4096] {
        let offsets: Vec<glam::Vec2> = (0..k).map(|s| env_offset(&sc, s)).collect();
        let max = offsets
            .iter()
            .map(|o| o.x.abs().max(o.y.abs()))
            .fold(0.0, f32::max);
        let side = (k as f64).sqrt().ceil() as f32;
        assert!(max <= 0.5 * side * d, "K = {k}: a cell at {max} m");
        let mut cells: Vec<(i64, i64)> = (0..k).map(env_cell).collect();
        cells.sort_unstable();
        cells.dedup();
        assert_eq!(cells.len(), k, "K = {k}: two envs share a cell");
        if k == 1024 {
            assert_eq!(max, 16.0 * d);
        }
    }
    assert_eq!(
        env_offset(&sc, 0),
        glam::Vec2::ZERO,
        "K = 1 stays at the origin"
    );
    // The first nine envs have nine different group colours; envs of one colour are at
    // least three cells apart.
    let colours: std::collections::BTreeSet<usize> = (0..9).map(group_colour).collect();
    assert_eq!(colours.len(), 9);
    for a in 0..200 {
        for b in a + 1..200 {
            if group_colour(a) == group_colour(b) {
                let ((xa, ya), (xb, yb)) = (env_cell(a), env_cell(b));
                assert!((xa - xb).abs().max((ya - yb).abs()) >= 3, "slots {a}, {b}");
            }
        }
    }
}
