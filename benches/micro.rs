//! Criterion micro-benchmarks of the pieces of a tick. Every world is built and warmed up
//! outside `b.iter`, every random stream has a fixed seed.
//!
//! Groups (filter with `cargo bench --bench micro -- <group>`):
//! * `pipeline_tick`: one `Engine::run_ticks(1)` (all 12 stages, Random policy, 2
//!   threads) at 1, 64, 1024 and 4096 envs, K = min(64, envs), dual-arm scenario.
//!   Throughput in elements = env steps.
//! * `physics_step`: `ShardPhysics::step` alone, K = 1 and 64, the arms holding a hugging
//!   pose against the object.
//! * `physics_variants`: the K = 64 step with rapier knobs changed and with the edits a
//!   tick makes (see [`physics_variants`]).
//! * `contact_collection`: reading every env's object contacts out of a K = 64 world, as
//!   `systems/collect_contacts.rs` does (the loop is copied: `fill_contacts` is private).
//! * `force_closure`: `closure::is_force_closure` on 4, 8 and 16 contacts, closing and not.
//! * `grasp_quality`: `quality::ferrari_canny_in` (the Ferrari–Canny ε, a 3-D hull of
//!   the edge wrenches, in a scratch reserved once as the tick calls it) and the
//!   allocating `ferrari_canny` on 4 and 16 contacts, closing and not.
//! * `hold_test`: the base policy's evaluation of each reference scenario with goals
//!   judged (squeeze, 8 force directions and 2 torques of 30 steps each, in the episode)
//!   and not: what the judgement costs.
//! * `sarsa_update`: one `Sarsa::update` (features pre-encoded) for tiles and RBFs at the
//!   grid sizes of the thesis's Table 4.1 (single arm d = 6, n = 2..6; dual arm d = 9,
//!   n = 2..5), 27 actions, episodes of 35 decisions.
//! * `sarsa_decision`: one decision's learner work with tiles: encode s′, choose a′
//!   (ε-greedy), update.

use std::time::Duration;

use criterion::{
    criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode, Throughput,
};
use glam::Vec2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wholearm::systems::fill_contacts;

use rapier2d::prelude::JointAxesMask;
use wholearm::closure::{is_force_closure, ContactPoint};
use wholearm::components::Side;
use wholearm::engine::{Engine, EngineConfig, PolicyKind, StartPlan};
use wholearm::learner::{FeatureMap, Phi, Sarsa, SarsaConfig, Traces};
use wholearm::quality::{ferrari_canny, ferrari_canny_in, QualityScratch};
use wholearm::scenario::Scenario;
use wholearm::shard::{Layout, ShardPhysics};

fn scenario(name: &str) -> Scenario {
    Scenario::bundled(name).expect("bundled scenario")
}

const DUAL: &str = "dual_arm_large_box.ron";
const SINGLE: &str = "single_arm_small_box.ron";

fn short(g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>) {
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
}

fn pipeline_tick(c: &mut Criterion) {
    let sc = scenario(DUAL);
    let mut g = c.benchmark_group("pipeline_tick");
    short(&mut g);
    g.sampling_mode(SamplingMode::Flat);
    for envs in [1usize, 64, 1024, 4096] {
        let plan = StartPlan::cycle(sc.test_region.starts(sc.test_region.rotation), envs);
        let mut engine = Engine::new(
            &sc,
            EngineConfig {
                envs_per_world: envs.min(64),
                seed: 0,
                threads: 2,
                policy: PolicyKind::Random,
                plan,
                record_episodes: false,
                learners: wholearm::engine::LearnerPlan::None,
            },
        )
        .unwrap();
        engine.run_ticks(200);
        g.throughput(Throughput::Elements(envs as u64));
        g.bench_function(BenchmarkId::from_parameter(envs), |b| {
            b.iter(|| engine.run_ticks(1))
        });
    }
    g.finish();
}

/// Sets every active joint's motor target to `q[link index]`, clamped to its limits
/// (mirrored on the left arm).
fn hug(phys: &mut ShardPhysics, sc: &Scenario, q: [f32; 3]) {
    let n = sc.robot.links.len();
    let both = sc.robot.active_arms == wholearm::scenario::ActiveArms::Both;
    for h in phys.envs.clone() {
        for (k, &(_, _, jh)) in h.links.iter().enumerate() {
            let side = if k < n { Side::Right } else { Side::Left };
            if side == Side::Left && !both {
                continue;
            }
            let l = &sc.robot.links[k % n];
            if let Some(j) = phys.joints.get_mut(jh, true) {
                if let Some(rev) = j.data.as_revolute_mut() {
                    let t = q[(k % n).min(2)].clamp(l.limits[0], l.limits[1]);
                    rev.set_motor_position(side.sign() * t, l.kp, l.kd);
                }
            }
        }
    }
}

/// Joint targets (shoulder, elbow, wrist) that wrap the arms round the object at the
/// test points: the motors keep pushing, so the contacts stay.
const HUG: [f32; 3] = [1.0, 1.2, 1.2];

/// A warmed world of `k` envs at the test points, arms hugging the object.
fn hugging_world(sc: &Scenario, k: usize) -> ShardPhysics {
    hugging_world_with(sc, k, |_| {})
}

/// A change to a world's settings.
type Tweak = fn(&mut ShardPhysics);

/// [`hugging_world`] with `tweak` applied to the world before the warm-up.
fn hugging_world_with(sc: &Scenario, k: usize, tweak: Tweak) -> ShardPhysics {
    let starts: Vec<[f32; 3]> = sc
        .test_region
        .starts(sc.test_region.rotation)
        .into_iter()
        .cycle()
        .take(k)
        .collect();
    let mut phys = ShardPhysics::build(sc, k, &starts, Layout::for_envs_per_world(k));
    tweak(&mut phys);
    hug(&mut phys, sc, HUG);
    for _ in 0..240 {
        phys.step();
    }
    phys
}

fn physics_step(c: &mut Criterion) {
    let sc = scenario(DUAL);
    let mut g = c.benchmark_group("physics_step");
    short(&mut g);
    for k in [1usize, 64] {
        let mut phys = hugging_world(&sc, k);
        g.throughput(Throughput::Elements(k as u64));
        g.bench_function(BenchmarkId::from_parameter(k), |b| b.iter(|| phys.step()));
    }
    g.finish();
}

/// Rapier knobs and the edits the tick makes, on the K = 64 hugging world (dual arm):
/// * `baseline`: as the engine builds it (solver iterations from the scenario: 4,
///   contact recycling off);
/// * `touch_objects`: every object fetched with `bodies[h]` (a tracked mutable access)
///   before each step: what `bench`'s bare loop did before it shared the pipeline's
///   table friction, which only reads objects at rest;
/// * `retarget_one_env`: one env's motor targets re-sent (unchanged) before each step,
///   as a decision does;
/// * `solver_iterations_2`, `solver_iterations_1`: fewer solver iterations;
/// * `contact_recycling_on`: rapier's default;
/// * `no_joint_limits`: the revolute joints' limit rows removed (targets are clamped to
///   the limits anyway; only pushes from outside could then carry a joint past them).
fn physics_variants(c: &mut Criterion) {
    let sc = scenario(DUAL);
    let mut g = c.benchmark_group("physics_variants");
    short(&mut g);
    g.throughput(Throughput::Elements(64));
    let cases: [(&str, Tweak); 5] = [
        ("baseline", |_| {}),
        ("no_joint_limits", |p| {
            let joints: Vec<_> = p
                .envs
                .iter()
                .flat_map(|h| h.links.iter().map(|l| l.2))
                .collect();
            for jh in joints {
                if let Some(j) = p.joints.get_mut(jh, true) {
                    j.data.limit_axes = JointAxesMask::empty();
                }
            }
        }),
        ("solver_iterations_2", |p| {
            p.params.num_solver_iterations = 2
        }),
        ("solver_iterations_1", |p| {
            p.params.num_solver_iterations = 1
        }),
        ("contact_recycling_on", |p| {
            p.params.contact_recycling = true
        }),
    ];
    for (name, tweak) in cases {
        let mut phys = hugging_world_with(&sc, 64, tweak);
        g.bench_function(name, |b| b.iter(|| phys.step()));
    }
    let mut phys = hugging_world(&sc, 64);
    let objects: Vec<_> = phys.envs.iter().map(|h| h.object).collect();
    g.bench_function("touch_objects", |b| {
        b.iter(|| {
            for &o in &objects {
                let rb = &mut phys.bodies[o];
                std::hint::black_box(rb.linvel());
            }
            phys.step()
        })
    });
    let mut phys = hugging_world(&sc, 64);
    let n = sc.robot.links.len();
    let joints: Vec<_> = phys.envs[0].links.iter().map(|l| l.2).collect();
    g.bench_function("retarget_one_env", |b| {
        b.iter(|| {
            for (k, &jh) in joints.iter().enumerate() {
                let l = &sc.robot.links[k % n];
                if let Some(j) = phys.joints.get_mut(jh, true) {
                    if let Some(rev) = j.data.as_revolute_mut() {
                        let t = rev.motor().map_or(0.0, |m| m.target_pos);
                        rev.set_motor_position(t, l.kp, l.kd);
                    }
                }
            }
            phys.step()
        })
    });
    g.finish();
}

fn contact_collection(c: &mut Criterion) {
    let sc = scenario(DUAL);
    let tol = sc.physics.contact_tolerance;
    let phys = hugging_world(&sc, 64);
    let mut pool = vec![wholearm::components::Contact::default(); 14];
    let offset = |s: usize| phys.envs[s].offset;
    let found: usize = (0..64)
        .map(|s| fill_contacts(&phys, s, offset(s), &mut pool, tol))
        .sum();
    println!("contact_collection: {found} contact points over 64 envs");
    assert!(found >= 64, "the hugging pose should touch the object");
    let mut g = c.benchmark_group("contact_collection");
    short(&mut g);
    g.throughput(Throughput::Elements(64));
    g.bench_function("k64_all_envs", |b| {
        b.iter(|| {
            (0..64)
                .map(|s| fill_contacts(&phys, s, offset(s), &mut pool, tol))
                .sum::<usize>()
        })
    });
    g.finish();
}

/// `m` contacts on a circle of radius 0.15 about `centre`, inward normals, evenly over
/// the angles [a0, a1).
fn circle_contacts(m: usize, centre: Vec2, a0: f32, a1: f32) -> Vec<ContactPoint> {
    (0..m)
        .map(|i| {
            let a = a0 + (a1 - a0) * i as f32 / m as f32;
            let u = Vec2::new(a.cos(), a.sin());
            ContactPoint {
                point: centre + 0.15 * u,
                normal: -u,
            }
        })
        .collect()
}

fn force_closure(c: &mut Criterion) {
    let centre = Vec2::new(0.0, 0.5);
    let mut g = c.benchmark_group("force_closure");
    short(&mut g);
    for m in [4usize, 8, 16] {
        let tau = std::f32::consts::TAU;
        // All around: closing. Only the lower arc (every normal points up by > the
        // friction angle): not closing.
        let cases = [
            ("closing", circle_contacts(m, centre, 0.0, tau), true),
            (
                "open",
                circle_contacts(m, centre, 0.5 * tau + 0.4, tau - 0.4),
                false,
            ),
        ];
        for (name, pts, expect) in cases {
            assert_eq!(
                is_force_closure(&pts, centre, 0.3, 0.1),
                expect,
                "{name} {m}"
            );
            g.bench_with_input(BenchmarkId::new(name, m), &pts, |b, pts| {
                b.iter(|| is_force_closure(std::hint::black_box(pts), centre, 0.3, 0.1))
            });
        }
    }
    g.finish();
}

fn grasp_quality(c: &mut Criterion) {
    let centre = Vec2::new(0.0, 0.5);
    let mut g = c.benchmark_group("grasp_quality");
    short(&mut g);
    let tau = std::f32::consts::TAU;
    for m in [4usize, 16] {
        // The force_closure cases, plus a closing grasp with the symmetry broken
        // (normals tilted off radial by up to ±0.15 rad, inside the friction angle
        // atan 0.3), so the torques differ and the hull has no coplanar facets.
        let mut jittered = circle_contacts(m, centre, 0.0, tau);
        for (i, c) in jittered.iter_mut().enumerate() {
            let u = Vec2::from_angle(0.3 * ((i * 7919 % 13) as f32 / 12.0 - 0.5));
            c.normal = u.rotate(c.normal);
        }
        let cases = [
            ("closing", circle_contacts(m, centre, 0.0, tau), true),
            ("closing_jittered", jittered, true),
            (
                "open",
                circle_contacts(m, centre, 0.5 * tau + 0.4, tau - 0.4),
                false,
            ),
        ];
        for (name, pts, expect) in cases {
            let eps = ferrari_canny(&pts, centre, 0.3, 0.1).expect("finite grasp");
            assert_eq!(eps > 0.0, expect, "{name} {m}: ε {eps}");
            assert_eq!(is_force_closure(&pts, centre, 0.3, 0.1), expect);
            // In a scratch reserved once, as the tick's shaped goal reward calls it, and
            // allocating its buffers per call.
            let mut scratch = QualityScratch::default();
            g.bench_with_input(BenchmarkId::new(name, m), &pts, |b, pts| {
                b.iter(|| {
                    ferrari_canny_in(&mut scratch, std::hint::black_box(pts), centre, 0.3, 0.1)
                })
            });
            g.bench_with_input(
                BenchmarkId::new(format!("{name}_allocating"), m),
                &pts,
                |b, pts| b.iter(|| ferrari_canny(std::hint::black_box(pts), centre, 0.3, 0.1)),
            );
        }
    }
    g.finish();
}

/// What judging goals costs: the base policy's evaluation from every test point of each
/// reference scenario (K = 16, one thread), goals judged (squeeze and hold test in the
/// episode) and not.
fn hold_test(c: &mut Criterion) {
    let mut g = c.benchmark_group("hold_test");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for name in [SINGLE, DUAL] {
        // The thesis's goal (the first closure ends the episode), so that the episodes
        // are the same judged or not (with `hold.goal: Held` they are always judged).
        let mut sc = scenario(name);
        sc.hold.goal = wholearm::scenario::GoalCondition::Closure;
        for judge in [false, true] {
            let label = format!("{}/{}", sc.name, if judge { "judged" } else { "unjudged" });
            g.bench_function(BenchmarkId::from_parameter(label), |b| {
                b.iter(|| {
                    let mut engine = Engine::new(
                        &sc,
                        EngineConfig {
                            envs_per_world: 16,
                            seed: 0,
                            threads: 1,
                            policy: PolicyKind::Base,
                            plan: StartPlan::each_once(
                                sc.test_region.starts(sc.test_region.rotation),
                            ),
                            record_episodes: true,
                            learners: wholearm::engine::LearnerPlan::None,
                        },
                    )
                    .unwrap();
                    engine.set_hold_test(judge);
                    engine.run_until_idle(64, |_| {});
                    std::hint::black_box(engine.drain_episodes())
                })
            });
        }
    }
    g.finish();
}

/// A learner, its traces, a random walk of `len` states inside the bounds, and actions.
struct Learning {
    learner: Sarsa,
    traces: Traces,
    phis: Vec<Phi>,
    actions: Vec<usize>,
    states: Vec<Vec<f32>>,
    next: Phi,
    i: usize,
}

/// Decisions per episode (the scenarios' action cap).
const EPISODE: usize = 35;

impl Learning {
    fn new(map: FeatureMap, bounds: &[[f32; 2]], len: usize, encode_all: bool) -> Learning {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut s: Vec<f32> = bounds.iter().map(|b| 0.5 * (b[0] + b[1])).collect();
        let mut states = Vec::with_capacity(len);
        for _ in 0..len {
            for (x, b) in s.iter_mut().zip(bounds) {
                let step = 0.05 * (b[1] - b[0]) * (rng.random::<f32>() - 0.5);
                *x = (*x + step).clamp(b[0], b[1]);
            }
            states.push(s.clone());
        }
        let learner = Sarsa::new(SarsaConfig::default(), map, 27).unwrap();
        let phis = if encode_all {
            states
                .iter()
                .map(|s| {
                    let mut p = learner.new_phi();
                    learner.features().encode(s, &mut p);
                    p
                })
                .collect()
        } else {
            Vec::new()
        };
        let actions = (0..len).map(|_| rng.random_range(0..27)).collect();
        let traces = learner.new_traces();
        let next = learner.new_phi();
        Learning {
            learner,
            traces,
            phis,
            actions,
            states,
            next,
            i: 0,
        }
    }

    /// One update on pre-encoded features; every 35th transition is terminal.
    fn update(&mut self) -> f32 {
        let len = self.phis.len();
        let (i, j) = (self.i, (self.i + 1) % len);
        self.i = j;
        let terminal = (i + 1) % EPISODE == 0;
        let next = (!terminal).then(|| (&self.phis[j], self.actions[j]));
        let r = if terminal { 10.0 } else { -1.0 };
        self.learner
            .update(&mut self.traces, &self.phis[i], self.actions[i], r, next)
            .delta
    }

    /// One decision: encode s′ into a spare buffer, choose a′ ε-greedily, update.
    fn decide(&mut self, rng: &mut ChaCha8Rng) -> usize {
        let len = self.states.len();
        let (i, j) = (self.i, (self.i + 1) % len);
        self.i = j;
        let terminal = (i + 1) % EPISODE == 0;
        self.learner
            .features()
            .encode(&self.states[j], &mut self.next);
        let a_next = self.learner.choose(&self.next, rng);
        let next = (!terminal).then_some((&self.next, a_next));
        let r = if terminal { 10.0 } else { -1.0 };
        self.learner
            .update(&mut self.traces, &self.phis[i], self.actions[i], r, next);
        a_next
    }
}

/// A row of Table 4.1: (label, state bounds, grid sizes n).
type GridRow = (&'static str, Vec<[f32; 2]>, Vec<usize>);

/// The rows of Table 4.1.
fn table_4_1() -> Vec<GridRow> {
    let single = scenario(SINGLE).state_bounds();
    let dual = scenario(DUAL).state_bounds();
    assert_eq!((single.len(), dual.len()), (6, 9));
    vec![
        ("single_d6", single, (2..=6).collect()),
        ("dual_d9", dual, (2..=5).collect()),
    ]
}

fn sarsa_update(c: &mut Criterion) {
    let mut g = c.benchmark_group("sarsa_update");
    short(&mut g);
    for (label, bounds, ns) in table_4_1() {
        for &n in &ns {
            let map = FeatureMap::tiles(bounds.clone(), n, 1, None).unwrap();
            let mut l = Learning::new(map, &bounds, 8 * EPISODE, true);
            g.bench_function(BenchmarkId::new(format!("tiles/{label}"), n), |b| {
                b.iter(|| l.update())
            });
        }
    }
    // RBFs are dense: an update touches all n^d × 27 weights and traces. A ring of 8
    // pre-encoded states (the cost does not depend on the state).
    g.sampling_mode(SamplingMode::Flat);
    for (label, bounds, ns) in table_4_1() {
        for &n in &ns {
            let map = FeatureMap::rbf(bounds.clone(), n).unwrap();
            let weights = map.num_features() * 27;
            if weights > 60_000_000 {
                println!("sarsa_update/rbf/{label}/{n}: skipped ({weights} weights)");
                continue;
            }
            if weights > 1_000_000 {
                g.sample_size(10);
            }
            let mut l = Learning::new(map, &bounds, 8, true);
            g.bench_function(BenchmarkId::new(format!("rbf/{label}"), n), |b| {
                b.iter(|| l.update())
            });
        }
    }
    g.finish();
}

fn sarsa_decision(c: &mut Criterion) {
    let mut g = c.benchmark_group("sarsa_decision");
    short(&mut g);
    for (label, bounds, ns) in table_4_1() {
        for &n in &ns {
            let map = FeatureMap::tiles(bounds.clone(), n, 1, None).unwrap();
            let mut l = Learning::new(map, &bounds, 8 * EPISODE, true);
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            g.bench_function(BenchmarkId::new(format!("tiles/{label}"), n), |b| {
                b.iter(|| l.decide(&mut rng))
            });
        }
    }
    g.finish();
}

criterion_group!(
    benches,
    pipeline_tick,
    physics_step,
    physics_variants,
    contact_collection,
    force_closure,
    grasp_quality,
    hold_test,
    sarsa_update,
    sarsa_decision
);
criterion_main!(benches);
