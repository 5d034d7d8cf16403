//! Throughput benchmark: the whole tick pipeline against a bare rapier loop over the
//! same packing, measured in one process.
//!
//! [`run_bench`] builds two things from one scenario and one start plan
//! ([`wholearm::engine::StartPlan::cycle`] over the test points):
//!
//! * **pipeline**: an [`wholearm::engine::Engine`] (all 11 stages, `policy` choosing
//!   actions: by default the learner with ε = 1, its SARSA(λ) updates applied; `Random`
//!   leaves the learner out), driven by `run_ticks(chunk)` as `wholearm run` drives it;
//! * **bare**: the same rapier worlds ([`wholearm::shard::ShardPhysics::build`] with the same K envs per
//!   world, bodies, joints, motors, dt and solver settings), stepped without ECS, contact
//!   reading, closure test or learning. Per env: a seeded random action (target =
//!   measured angle plus its Δ, clamped, sent with `set_motor_position`) whenever every
//!   active joint is within the joint tolerance of its target or the step cap ran out;
//!   the same top-down table friction; a `ShardPhysics::reset_env` after `action_cap`
//!   actions. Each of these rules is the pipeline's own function ([`wholearm::step`]), so
//!   the two do the same physics work (`bare.rs`). Shards run in parallel (rayon), each
//!   `chunk` steps in a row, as the engine runs them.
//!
//! Both are warmed up (`warmup_ticks`), then measured in `rounds` interleaved rounds —
//! pipeline at `threads`, bare at `threads`, pipeline at 1 thread, bare at 1 thread —
//! so that machine noise (other builds on the same cores) hits all four alike and the
//! ratios stay meaningful even when the absolute figures drift. Each measurement totals
//! `seconds` of wall time. Reported: env physics steps, decisions and episodes per
//! second; ratio = pipeline / bare env steps/s; scaling = pipeline at `threads` / at 1
//! thread; resident memory per env (RSS growth from before building to after warm-up,
//! divided by envs); and the share of each stage in the pipeline's summed thread time.
//!
//! Files: `run.rs` the measurement, `bare.rs` the bare loop, `report.rs` what is reported
//! and printed, `procfs.rs` what the process and machine say about themselves.

mod bare;
mod procfs;
mod report;
mod run;

pub use procfs::{cpu_model, cpu_seconds, git_commit, load_average, resident_bytes};
pub use report::{flatness, k_table, BenchReport, FlatRow, StageShare, Throughput};
pub use run::{run_bench, BENCH_HASH_SIZE};

use anyhow::Context;

use wholearm::engine::PolicyKind;
use wholearm::scenario::Scenario;

/// What to benchmark and for how long.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// The scenario (see [`BenchConfig::load`] to read one from a file).
    pub scenario: Scenario,
    /// Number of environments. Default 4096.
    pub envs: usize,
    /// Environments per rapier world, K. Default 64.
    pub envs_per_world: usize,
    /// Threads of the measured runs (the scaling baseline is always 1). Default 2; 0 means
    /// all cores.
    pub threads: usize,
    /// Wall time of each of the four measurements, s. Default 4.
    pub seconds: f64,
    /// Who chooses the pipeline's actions. Default `PolicyKind::Learner { train: true }`:
    /// tile-coded SARSA(λ) with ε = 1 (uniformly random actions, as in the bare loop) and
    /// an update at every decision; [`PolicyKind::Random`] leaves the learner out.
    pub policy: PolicyKind,
    /// Seed of every random stream (pipeline and bare loop). Default 0.
    pub seed: u64,
    /// Ticks (physics steps) run before measuring. Default 300.
    pub warmup_ticks: u64,
    /// Ticks each shard runs per visit (`run_ticks(chunk)`). Default 32.
    pub chunk: u64,
    /// Interleaved measurement rounds. Default 4.
    pub rounds: usize,
    /// Run rapier with its stock parallel-colour thresholds (64 joints / 32 contact
    /// chunks) instead of wholearm's ([`wholearm::step::PARALLEL_COLOUR_THRESHOLD`]), in
    /// the pipeline and the bare loop alike: what the setting gains. Default false.
    pub stock_colours: bool,
    /// With the learner: one learner shared by every env ([`LearnerPlan::Shared`](
    /// wholearm::engine::LearnerPlan::Shared), updated in env order every tick) instead of
    /// one per world. Default false.
    pub shared_learner: bool,
}

impl BenchConfig {
    /// The defaults for `scenario`: 4096 envs, K = 64, 2 threads, 4 s per measurement.
    pub fn new(scenario: Scenario) -> BenchConfig {
        BenchConfig {
            scenario,
            envs: 4096,
            envs_per_world: 64,
            threads: 2,
            seconds: 4.0,
            policy: PolicyKind::Learner { train: true },
            seed: 0,
            warmup_ticks: 300,
            chunk: 32,
            rounds: 4,
            stock_colours: false,
            shared_learner: false,
        }
    }

    /// The defaults for the scenario file at `path`.
    pub fn load(path: impl AsRef<std::path::Path>) -> anyhow::Result<BenchConfig> {
        let path = path.as_ref();
        let sc = Scenario::load(path).with_context(|| format!("loading {}", path.display()))?;
        Ok(BenchConfig::new(sc))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wholearm::systems::STAGE_COUNT;

    fn scenario(name: &str) -> Scenario {
        Scenario::bundled(name).expect("bundled scenario")
    }

    #[test]
    fn bench_tiny_config_reports_positive_finite_figures() {
        for name in ["dual_arm_large_box.ron", "single_arm_small_box.ron"] {
            let mut cfg = BenchConfig::new(scenario(name));
            cfg.envs = 16;
            cfg.envs_per_world = 4;
            cfg.seconds = 0.2;
            cfg.warmup_ticks = 50;
            cfg.rounds = 2;
            let r = run_bench(&cfg).unwrap();
            assert_eq!((r.envs, r.k, r.threads), (16, 4, 2));
            for t in [r.pipeline, r.pipeline_1thread, r.bare, r.bare_1thread] {
                for v in [t.seconds, t.env_steps_per_s, t.decisions_per_s] {
                    assert!(v.is_finite() && v > 0.0, "{name}: {t:?}");
                }
                assert!(t.episodes_per_s.is_finite() && t.episodes_per_s >= 0.0);
            }
            for v in [
                r.ratio,
                r.ratio_1thread,
                r.scaling,
                r.bare_scaling,
                r.stage_coverage,
            ] {
                assert!(v.is_finite() && v > 0.0, "{name}: {v}");
            }
            // RSS is process-wide (other tests run alongside): only sane, not positive.
            assert!(r.memory_per_env_bytes.is_finite() && r.memory_per_env_bytes >= 0.0);
            assert!(r.bare_memory_per_env_bytes.is_finite());
            assert_eq!(r.stages.len(), STAGE_COUNT);
            let sum: f64 = r.stages.iter().map(|s| s.percent).sum();
            assert!((sum - 100.0).abs() < 1e-6, "{sum}");
            assert!(r
                .stages
                .iter()
                .any(|s| s.stage == "physics_step" && s.percent > 0.0));
            let j = r.to_json();
            for key in [
                "ratio",
                "scaling",
                "pipeline",
                "bare",
                "stages",
                "memory_per_env_bytes",
                "commit",
                "cpu",
                "k",
                "threads",
                "envs",
            ] {
                assert!(j.get(key).is_some(), "missing {key}");
            }
            assert!(r.table().contains(&r.scenario));
        }
    }

    #[test]
    fn bench_rejects_empty_config() {
        let mut cfg = BenchConfig::new(scenario("single_arm_small_box.ron"));
        cfg.envs = 0;
        assert!(run_bench(&cfg).is_err());
        cfg.envs = 4;
        cfg.seconds = 0.0;
        assert!(run_bench(&cfg).is_err());
    }
}
