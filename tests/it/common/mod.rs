//! Helpers shared by the engine's integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use wholearm::components::EnvState;
use wholearm::engine::{Engine, EngineConfig, EpisodeRecord, LearnerPlan, PolicyKind, StartPlan};
use wholearm::scenario::Scenario;

/// The single-arm reference scenario.
pub const SINGLE: &str = "single_arm_small_box.ron";
/// The dual-arm reference scenario.
pub const DUAL: &str = "dual_arm_large_box.ron";

/// The repository root (the core crate's folder; the application crate lives in `cli/`).
pub fn repo_root() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    if manifest.join("scenarios").is_dir() {
        manifest.to_path_buf()
    } else {
        manifest.join("..")
    }
}

/// `scenarios/` of the repository.
pub fn scenarios_dir() -> PathBuf {
    repo_root().join("scenarios")
}

/// Loads (and validates) a bundled scenario by file name.
pub fn load(file: &str) -> Scenario {
    let path = scenarios_dir().join(file);
    Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A bundled scenario with the thesis's goal and reward table (§3.2, Eq. 3.1): the first
/// force closure is the goal (after the squeeze and hold test, which still run), −0.25
/// for two or more contacts, −0.5 for one, no ε bonus. The tests of the reward
/// arithmetic and of the thesis's reference episodes use it whatever the bundled
/// defaults are (docs/LEARNING.md "Holding").
pub fn load_thesis_rewards(file: &str) -> Scenario {
    let mut sc = load(file);
    sc.hold.goal = wholearm::scenario::GoalCondition::Closure;
    sc.rewards.multi_contact = -0.25;
    sc.rewards.one_contact = -0.5;
    sc.rewards.quality_bonus = 0.0;
    sc
}

/// Every bundled scenario file, sorted.
pub fn bundled_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(scenarios_dir())
        .expect("scenarios/ exists")
        .map(|e| e.expect("readable entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    files
}

/// A scenario whose test region (and hence the batch API's start cycle) is the one
/// point `start`: the engine never validates starts, so any pose will do.
pub fn with_single_start(sc: &Scenario, start: [f32; 2]) -> Scenario {
    let mut sc = sc.clone();
    sc.test_region.center = start;
    sc.test_region.size = 0.0;
    sc.test_region.grid = 1;
    sc
}

/// An engine recording episodes.
pub fn engine(
    sc: &Scenario,
    policy: PolicyKind,
    plan: StartPlan,
    k: usize,
    threads: usize,
    seed: u64,
) -> Engine {
    Engine::new(
        sc,
        EngineConfig {
            envs_per_world: k,
            seed,
            threads,
            policy,
            plan,
            record_episodes: true,
            learners: LearnerPlan::None,
        },
    )
    .expect("engine builds")
}

/// One episode of `policy` from each of `starts` (one env per start, K = 1), records in
/// start order.
pub fn run_once(
    sc: &Scenario,
    policy: PolicyKind,
    starts: Vec<[f32; 3]>,
    seed: u64,
) -> Vec<EpisodeRecord> {
    let n = starts.len();
    let mut e = engine(sc, policy, StartPlan::each_once(starts), 1, 1, seed);
    e.run_until_idle(64, |_| {});
    let recs = e.drain_episodes();
    assert_eq!(recs.len(), n, "one record per start");
    recs
}

/// Every env state of an engine, in env order.
pub fn env_states(engine: &mut Engine) -> Vec<EnvState> {
    let mut out = Vec::new();
    for s in &mut engine.shards {
        let mut q = s.world.query::<&EnvState>();
        out.extend(q.iter(&s.world).cloned());
    }
    out.sort_by_key(|e| e.index);
    out
}

/// Asserts every number of a record is finite and its step count plausible.
pub fn assert_record_sane(sc: &Scenario, r: &EpisodeRecord, what: &str) {
    assert!(r.ret.is_finite(), "{what}: return {}", r.ret);
    assert!(
        r.final_pose.iter().all(|v| v.is_finite()),
        "{what}: final pose {:?}",
        r.final_pose
    );
    assert!(
        (1..=sc.control.action_cap).contains(&r.steps),
        "{what}: {} steps",
        r.steps
    );
    assert_ne!(
        r.outcome,
        wholearm::components::Outcome::NonFinite,
        "{what}: non-finite state"
    );
}
