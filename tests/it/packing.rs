//! The K envs packed into one physics world never interact: an env's results at K ≤ 16
//! are its results alone, even with every env in the same place; a retired env stays
//! where its episode ended; the cells fill a square around the origin.

use crate::common;

use common::{engine, env_states, load, DUAL, SINGLE};
use wholearm::components::{Object, Phase};
use wholearm::engine::{Engine, PolicyKind, StartPlan};
use wholearm::eval::Evaluation;
use wholearm::shard::{env_cell, env_offset, group_colour, ColliderTag, ShardPhysics};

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
            let alone = Evaluation::new(&sc)
                .rotation(rot)
                .seed(7)
                .envs_per_world(1)
                .threads(1)
                .run(policy)
                .expect("evaluate")
                .records;
            for k in [4, 12] {
                let packed = Evaluation::new(&sc)
                    .rotation(rot)
                    .seed(7)
                    .envs_per_world(k)
                    .threads(1)
                    .run(policy)
                    .expect("evaluate")
                    .records;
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
            let plan = StartPlan::cycle(sc.test_region.starts(sc.test_region.rotation), k);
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
    shard_body_poses(e, 0, slot)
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
        let starts = sc.test_region.starts(sc.test_region.rotation);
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

/// Each env's episodes, in order, and at the end of the run the poses of its bodies,
/// from a run of `plan` at K envs per world.
type PackedRun = (
    Vec<wholearm::engine::EpisodeRecord>,
    Vec<Vec<(f32, f32, f32)>>,
);

fn run_packed(
    sc: &wholearm::scenario::Scenario,
    policy: PolicyKind,
    plan: &StartPlan,
    k: usize,
    seed: u64,
) -> PackedRun {
    let mut e = engine(sc, policy, plan.clone(), k, 2, seed);
    e.run_until_idle(64, |_| {});
    let mut r = e.drain_episodes();
    r.sort_by_key(|r| (r.env, r.episode));
    let k = e.config().k;
    let poses = (0..plan.first.len())
        .map(|i| shard_body_poses(&e, i / k, i % k))
        .collect();
    (r, poses)
}

/// Bodies (links, then the object) of env `slot` of shard `shard`: position and angle in
/// the env's cell.
fn shard_body_poses(e: &Engine, shard: usize, slot: usize) -> Vec<(f32, f32, f32)> {
    let phys = e.shards[shard].world.resource::<ShardPhysics>();
    let h = &phys.envs[slot];
    h.links
        .iter()
        .map(|l| l.0)
        .chain([h.object])
        .map(|b| {
            let rb = &phys.bodies[b];
            let t = rb.translation() - h.offset;
            (t.x, t.y, rb.rotation().angle())
        })
        .collect()
}

#[test]
fn every_bundled_scenario_runs_exactly_as_alone_at_the_default_k() {
    // Every bundled scenario, K = 9 (the collision groups alone), 10 (the contact filter
    // too) and the default EXACT_ENVS_PER_WORLD (16), at the layout each K gets: 24 envs of
    // three episodes each (worlds of 9 + 9 + 6, 10 + 10 + 4, 16 + 8), env i starting at
    // test point 7i, so world-mates start from different
    // points, end their episodes at different ticks and then begin new ones: at any tick
    // they are at different phases (acting, deciding, resetting, retired). Random actions
    // (each env's own stream) and the base policy. Every env's records (outcome, return,
    // actions, final object pose, touchers) and the final poses of all its bodies must be
    // bit for bit the ones it has alone.
    use wholearm::engine::EXACT_ENVS_PER_WORLD;
    for path in common::bundled_files() {
        let sc = wholearm::scenario::Scenario::load(&path).expect("bundled scenario");
        let points = sc.test_region.starts(sc.test_region.rotation);
        let n = points.len() as u32;
        let plan = StartPlan {
            starts: points,
            first: (0..24).map(|i| (7 * i) % n).collect(),
            episodes_per_env: Some(3),
            episodes_of_env: Vec::new(),
            streams: Vec::new(),
        };
        for policy in [PolicyKind::Random, PolicyKind::Base] {
            let (alone, alone_poses) = run_packed(&sc, policy, &plan, 1, 5);
            assert_eq!(alone.len(), 72);
            for k in [9, 10, EXACT_ENVS_PER_WORLD] {
                let (packed, poses) = run_packed(&sc, policy, &plan, k, 5);
                for (a, p) in alone.iter().zip(&packed) {
                    assert_eq!(
                        a,
                        p,
                        "{}: {policy:?}, K = {k}: env {} episode {} differs from K = 1",
                        path.display(),
                        a.env,
                        a.episode
                    );
                }
                assert_eq!(alone.len(), packed.len());
                for (i, (a, p)) in alone_poses.iter().zip(&poses).enumerate() {
                    assert_eq!(
                        a,
                        p,
                        "{}: {policy:?}, K = {k}: env {i} ends with other body poses",
                        path.display()
                    );
                }
            }
        }
    }
}
