//! The tick path does not allocate once every env has been through a reset — except
//! inside rapier2d, whose step allocates a few small buffers every step (listed below).
//!
//! A counting global allocator (System underneath) counts allocations, reallocations
//! and zeroed allocations of every thread while the `COUNTING` flag is up, and files
//! each one under its *site*: the first frame of its backtrace that belongs to one of
//! the crates in [`OWNERS`] (frames of std, core, alloc and container crates are
//! skipped). The test asserts that no site outside rapier2d / parry2d allocates when a
//! shard's schedule runs on the calling thread, that through `Engine::run_ticks` the
//! only extra is rayon's queues (a job-injector block per 63 calls, rarely a crossbeam
//! epoch allocation), and prints the physics sites. `engine_ticks_do_not_allocate_at_all` (ignored) asserts
//! zero including rapier: run it with `-- --ignored` to see whether rapier still does.
//! One test counts (the ignored one runs only on request), so that no other test's
//! thread allocates while counting; a lock guards against running both at once.
//!
//! rapier2d 0.36.1 allocates, per physics step of a world:
//! * `RigidBodySet::take_modified` replaces the modified-bodies list by a new `Vec`, so
//!   the first `bodies[h]` / `get_mut` after a step (table friction, reset) re-grows it;
//! * `StageSync::new` collects one cursor per worker on every solve;
//! * `ImpulseJointSet::select_active_interactions` builds a local `candidates` Vec
//!   whenever the active-set or joint-assembly epoch changed (any body or joint edit);
//! * `flush_modified_joints` after motor-target edits; rarely, broad/narrow-phase pairs.
//!
//! With debug assertions on, `debug_validate_*` in the narrow phase add clones.
//!
//! Set `WHOLEARM_ALLOC_TRACE=N` to print the full backtrace of the first N allocations
//! not in rapier (run with `-- --nocapture`).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering::Relaxed};
use std::sync::Mutex;

use rayon::prelude::*;
use wholearm::components::EnvState;
use wholearm::engine::{Engine, EngineConfig, PolicyKind, StartPlan};
use wholearm::scenario::Scenario;

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static TRACES_LEFT: AtomicUsize = AtomicUsize::new(0);
/// Allocation count per site, for the current window.
static SITES: Mutex<BTreeMap<String, usize>> = Mutex::new(BTreeMap::new());
/// Full backtraces of the first non-physics allocations.
static TRACES: Mutex<Vec<String>> = Mutex::new(Vec::new());
/// Serialises the tests of this file.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

thread_local! {
    /// Set while this thread classifies an allocation (whose own allocations — the
    /// backtrace, the site map — are not counted).
    static IN_HOOK: Cell<bool> = const { Cell::new(false) };
}

/// Crates an allocation site can belong to.
const OWNERS: [&str; 9] = [
    "rapier2d::",
    "parry2d::",
    "wholearm::",
    "bevy_ecs::",
    "bevy_",
    "rayon_core::",
    "rayon::",
    "crossbeam",
    "no_alloc::",
];

/// The physics engine's own sites.
fn is_physics(site: &str) -> bool {
    site.starts_with("rapier2d::") || site.starts_with("parry2d::")
}

/// The first frame of `bt` (a formatted backtrace) owned by one of [`OWNERS`], skipping
/// this file's allocator hooks.
fn site_of(bt: &str) -> String {
    for line in bt.lines() {
        let line = line.trim_start();
        let Some((num, name)) = line.split_once(": ") else {
            continue;
        };
        if num.parse::<usize>().is_err() {
            continue;
        }
        let name = name.trim_start_matches('<');
        if name.starts_with("no_alloc::record") || name.starts_with("no_alloc::Counting") {
            continue;
        }
        // The test harness's own thread (its "has been running for over 60 seconds"
        // notice on a slow machine), never the tick path.
        if name.starts_with("test::") || name.contains("<test::") {
            return "libtest".to_string();
        }
        if OWNERS.iter().any(|o| name.starts_with(o)) {
            // Trim generic arguments and the hash for a stable, short key.
            let short: String = name.chars().take(160).collect();
            return short;
        }
    }
    "unknown".to_string()
}

fn record() {
    if !COUNTING.load(Relaxed) || IN_HOOK.try_with(Cell::get).unwrap_or(true) {
        return;
    }
    ALLOCS.fetch_add(1, Relaxed);
    let _ = IN_HOOK.try_with(|h| {
        h.set(true);
        let bt = std::backtrace::Backtrace::force_capture().to_string();
        let site = site_of(&bt);
        if !is_physics(&site)
            && !site.starts_with("crossbeam_deque")
            && TRACES_LEFT.load(Relaxed) > 0
        {
            TRACES_LEFT.fetch_sub(1, Relaxed);
            if let Ok(mut t) = TRACES.lock() {
                t.push(bt);
            }
        }
        if let Ok(mut m) = SITES.lock() {
            *m.entry(site).or_default() += 1;
        }
        h.set(false);
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        record();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        record();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        record();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// What one counting window saw.
#[derive(Debug, Default)]
struct Window {
    /// Allocations in rapier2d / parry2d.
    physics: usize,
    /// Allocations anywhere else, by site.
    other: BTreeMap<String, usize>,
    /// Physics allocations by site.
    physics_sites: BTreeMap<String, usize>,
}

impl Window {
    fn total(&self) -> usize {
        self.physics + self.other.values().sum::<usize>()
    }
}

/// Counts and files the allocations made while `f` runs.
fn count(f: impl FnOnce()) -> Window {
    SITES.lock().unwrap().clear();
    ALLOCS.store(0, Relaxed);
    COUNTING.store(true, Relaxed);
    f();
    COUNTING.store(false, Relaxed);
    let sites = std::mem::take(&mut *SITES.lock().unwrap());
    let mut w = Window::default();
    for (site, n) in sites {
        if is_physics(&site) {
            w.physics += n;
            w.physics_sites.insert(site, n);
        } else {
            w.other.insert(site, n);
        }
    }
    assert_eq!(w.total(), ALLOCS.load(Relaxed));
    w
}

fn init_tracing() {
    let traces: usize = std::env::var("WHOLEARM_ALLOC_TRACE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    TRACES_LEFT.store(traces, Relaxed);
}

fn print_traces() {
    for t in TRACES.lock().unwrap().drain(..) {
        eprintln!("allocation outside the physics engine:\n{t}");
    }
}

fn scenario(name: &str) -> Scenario {
    Scenario::bundled(name).expect("bundled scenario")
}

/// Every env's finished episodes, in shard order.
fn episodes_done(engine: &mut Engine) -> Vec<u32> {
    let mut out = Vec::new();
    for s in &mut engine.shards {
        let mut q = s.world.query::<&EnvState>();
        out.extend(q.iter(&s.world).map(|e| e.episodes_done));
    }
    out
}

const ENVS: usize = 8;
const TICKS: u64 = 300;

/// A warmed engine of 4 envs per world: every env has finished, and been reset after, an
/// episode.
fn warm_engine(sc: &Scenario, policy: PolicyKind) -> Engine {
    warm_engine_k(sc, policy, 4, ENVS, false)
}

/// A warmed engine of `envs` envs, `k` per world; with a learner, one per world or (with
/// `shared`) one for every env.
fn warm_engine_k(sc: &Scenario, policy: PolicyKind, k: usize, envs: usize, shared: bool) -> Engine {
    let plan = StartPlan::cycle(sc.test_region.starts(sc.test_region.rotation), envs);
    let mut engine = Engine::new(
        sc,
        EngineConfig {
            envs_per_world: k,
            seed: 1,
            threads: 1,
            policy,
            plan,
            record_episodes: false,
            learners: if matches!(policy, PolicyKind::Learner { .. }) {
                let mut spec = sc.learner.clone();
                spec.hash_size = Some(4096);
                let l = spec.build(sc).unwrap();
                if shared {
                    wholearm::engine::LearnerPlan::Shared {
                        learners: vec![l],
                        of_env: vec![0; envs],
                    }
                } else {
                    wholearm::engine::LearnerPlan::PerShard(vec![l; envs.div_ceil(k)])
                }
            } else {
                wholearm::engine::LearnerPlan::None
            },
        },
    )
    .unwrap();
    let mut warm = 0;
    while warm < 300
        || engine.stats().episodes <= envs as u64
        || episodes_done(&mut engine).contains(&0)
    {
        engine.run_ticks(50);
        warm += 50;
        assert!(
            warm < 50_000,
            "{} {policy:?}: an env never finished",
            sc.name
        );
    }
    engine
}

const POLICIES: [PolicyKind; 3] = [
    PolicyKind::Random,
    PolicyKind::Base,
    PolicyKind::Learner { train: true },
];

const SCENARIOS: [&str; 2] = ["dual_arm_large_box.ron", "single_arm_small_box.ron"];

/// Counts three windows of `TICKS` ticks: each shard's schedule run directly on this
/// thread, `run_ticks(1)` per tick through the engine's pool, and one `run_ticks(TICKS)`.
fn count_ticks(engine: &mut Engine) -> [Window; 3] {
    let direct = count(|| {
        for _ in 0..TICKS {
            for s in &mut engine.shards {
                s.run(1);
            }
        }
    });
    let per_tick = count(|| {
        for _ in 0..TICKS {
            engine.run_ticks(1);
        }
    });
    let one_call = count(|| engine.run_ticks(TICKS));
    [direct, per_tick, one_call]
}

#[test]
fn engine_ticks_allocate_only_inside_rapier_and_rayon() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    init_tracing();
    let mut failures = Vec::new();
    // The six reference cases at K = 4, one world of 12 envs (beyond the nine
    // collision-group colours, where the contact filter runs), and goals rewarded by
    // their ε (computed in the tick) on both arms' scenarios, and a learner shared by
    // every env (`train --envs`: learned shard by shard at every tick).
    let train = PolicyKind::Learner { train: true };
    let cases = SCENARIOS
        .iter()
        .flat_map(|&name| {
            POLICIES
                .iter()
                .map(move |&p| (name, p, 4, ENVS, 0.0, false))
        })
        .chain([(SCENARIOS[1], PolicyKind::Base, 12, 12, 0.0, false)])
        .chain(SCENARIOS.map(|name| (name, train, 4, ENVS, 50.0, false)))
        .chain(SCENARIOS.map(|name| (name, train, 4, ENVS, 50.0, true)));
    for (name, policy, k, envs, bonus, shared) in cases {
        let mut sc = scenario(name);
        sc.rewards.quality_bonus = bonus;
        {
            let mut engine = warm_engine_k(&sc, policy, k, envs, shared);
            let before = engine.stats();
            assert!(before.episodes > envs as u64, "{name} {policy:?}");
            let windows = count_ticks(&mut engine);
            let resets = engine.stats().episodes - before.episodes;
            assert!(resets > 0, "{name} {policy:?}: no reset while counting");
            let shard_steps = 3 * TICKS as usize * engine.shards.len();
            let physics: usize = windows.iter().map(|w| w.physics).sum();
            println!(
                "{name} {policy:?} K = {k}: {resets} resets; outside rapier: direct {:?}, \
                 run_ticks(1)x{TICKS} {:?}, run_ticks({TICKS}) {:?}; inside rapier {physics} \
                 ({:.2} per world step)",
                windows[0].other,
                windows[1].other,
                windows[2].other,
                physics as f64 / shard_steps as f64
            );
            let mut sites = BTreeMap::<&str, usize>::new();
            for w in &windows {
                for (s, n) in &w.physics_sites {
                    *sites.entry(s).or_default() += n;
                }
            }
            for (s, n) in sites {
                println!("    {n:>6}  {s}");
            }
            // Direct runs: nothing outside rapier. Through the pool: rayon's injector blocks
            // only, amortised (one install per run_ticks call).
            let calls = [0, TICKS as usize, 1];
            for ((label, w), calls) in ["direct", "run_ticks(1)", "run_ticks(n)"]
                .iter()
                .zip(&windows)
                .zip(calls)
            {
                let ours: BTreeMap<_, _> = w
                    .other
                    .iter()
                    .filter(|(s, _)| !is_injector(s) && s.as_str() != "libtest")
                    .collect();
                let injector: usize = w
                    .other
                    .iter()
                    .filter(|(s, _)| is_injector(s))
                    .map(|(_, n)| n)
                    .sum();
                let allowed = if calls == 0 {
                    0
                } else {
                    injector_allowance(calls)
                };
                if !ours.is_empty() || injector > allowed {
                    failures.push(format!("{name} {policy:?} {label}: {:?}", w.other));
                }
            }
        }
    }
    print_traces();
    check_rayon();
    assert!(
        failures.is_empty(),
        "the tick path allocated outside rapier (WHOLEARM_ALLOC_TRACE=5 shows where):\n{}",
        failures.join("\n")
    );
}

/// Rayon's `install` from outside the pool queues the job on the pool's global injector
/// (a `crossbeam_deque::Injector`), which allocates a new block of 63 slots every 63
/// jobs: allocations amortised to 1/63 per `install`. Now and then crossbeam's epoch
/// reclamation allocates too (`crossbeam_epoch::Owned::init`: a worker deque's buffer
/// or a garbage bag).
const INJECTOR_BLOCK: usize = 63;

/// The allowance for `calls` installs from outside the pool.
fn injector_allowance(calls: usize) -> usize {
    calls / INJECTOR_BLOCK + 4
}

/// Rayon's queues (crossbeam).
fn is_injector(site: &str) -> bool {
    site.starts_with("crossbeam_deque::") || site.starts_with("crossbeam_epoch::")
}

/// Rayon itself: `install` from outside the pool plus a `par_iter_mut` over two items.
fn check_rayon() {
    const CALLS: usize = 10_000;
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut items = vec![0u64; 2];
        // Warm the pool (thread start-up, the caller's latch).
        for _ in 0..100 {
            pool.install(|| items.par_iter_mut().for_each(|x| *x += 1));
        }
        let w = count(|| {
            for _ in 0..CALLS {
                pool.install(|| items.par_iter_mut().for_each(|x| *x += 1));
            }
        });
        println!(
            "rayon, {threads} threads: {} allocations in {CALLS} install + par_iter_mut: {:?}",
            w.total(),
            w.other
        );
        print_traces();
        assert!(
            w.other.keys().all(|s| is_injector(s)),
            "{threads} threads: {w:?}"
        );
        assert!(
            w.total() <= injector_allowance(CALLS),
            "{threads} threads: {w:?}"
        );
    }
}

/// The goal: no allocation at all per tick. Fails while rapier2d allocates in its step.
#[test]
#[ignore = "rapier2d 0.36.1 allocates in every step (see the file's doc)"]
fn engine_ticks_do_not_allocate_at_all() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let mut failures = Vec::new();
    for name in SCENARIOS {
        let sc = scenario(name);
        for policy in POLICIES {
            let mut engine = warm_engine(&sc, policy);
            let n: usize = count_ticks(&mut engine).iter().map(Window::total).sum();
            if n > 0 {
                failures.push(format!("{name} {policy:?}: {n}"));
            }
        }
    }
    assert!(failures.is_empty(), "allocations: {failures:?}");
}
