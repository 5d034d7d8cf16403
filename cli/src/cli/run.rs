//! `wholearm run`: a large headless batch of a fixed policy, and its throughput.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, ValueEnum};

use wholearm::engine::{
    Engine, EngineConfig, LearnerPlan, PolicyKind, RunStats, StartPlan, EXACT_ENVS_PER_WORLD,
};
use wholearm::scenario::limits::MAX_RUN_EPISODES;
use wholearm_cli::bench::resident_bytes;

use super::{
    check_envs, check_envs_per_world, check_out_file, exactness_note, load, outln, progress,
    ScenarioArg, SeedArg, ThreadsArg,
};

/// The fixed policies `run` runs.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunPolicy {
    /// Action 0 at every decision.
    Base,
    /// A uniformly random action at every decision.
    Random,
}

impl RunPolicy {
    /// The engine's policy.
    fn kind(self) -> PolicyKind {
        match self {
            RunPolicy::Base => PolicyKind::Base,
            RunPolicy::Random => PolicyKind::Random,
        }
    }

    /// Its spelling on the command line.
    fn name(self) -> &'static str {
        match self {
            RunPolicy::Base => "base",
            RunPolicy::Random => "random",
        }
    }
}

/// `run` arguments.
#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    /// Number of parallel environments.
    #[arg(long, default_value_t = 4096)]
    pub envs: usize,
    /// Stop after this many episodes in total (at least 1).
    #[arg(long, default_value_t = 10_000)]
    pub episodes: u64,
    /// Policy: `base` or `random` (no learner runs: `bench` measures the learning
    /// pipeline).
    #[arg(long, value_enum, default_value_t = RunPolicy::Random)]
    pub policy: RunPolicy,
    /// Environments per physics world (default 16, the most at which every env runs bit
    /// for bit as alone; larger K couples envs and says so).
    #[arg(long, default_value_t = EXACT_ENVS_PER_WORLD)]
    pub envs_per_world: usize,
    #[command(flatten)]
    pub streams: SeedArg,
    #[command(flatten)]
    pub workers: ThreadsArg,
    /// Write the run's counters and throughput as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// `wholearm run`.
pub fn run(a: RunArgs) -> anyhow::Result<()> {
    let sc = load(&a.scenario.path)?;
    let policy = a.policy.kind();
    check_envs(a.envs)?;
    check_envs_per_world(a.envs_per_world)?;
    a.workers.check()?;
    anyhow::ensure!(
        (1..=MAX_RUN_EPISODES).contains(&a.episodes),
        "--episodes {}: 1 to {MAX_RUN_EPISODES} (MAX_RUN_EPISODES)",
        a.episodes
    );
    if let Some(p) = &a.json {
        check_out_file(p, "--json")?;
    }
    let plan = StartPlan::cycle(sc.test_region.starts(sc.test_region.rotation), a.envs);
    let mut engine = Engine::new(
        &sc,
        EngineConfig {
            envs_per_world: a.envs_per_world,
            seed: a.streams.seed,
            threads: a.workers.threads,
            policy,
            plan,
            record_episodes: false,
            learners: LearnerPlan::None,
        },
    )?;
    if let Some(note) = exactness_note(engine.config().k) {
        eprintln!("{note}");
    }
    let bar = progress(a.episodes, "episodes")?;
    let rss_start = resident_bytes();
    let t0 = Instant::now();
    // Resident memory once the worlds are warm (a tenth of the run), to compare with the
    // end: flat memory means no growth per tick or per episode.
    let mut rss_warm = None;
    while engine.stats().episodes < a.episodes {
        engine.run_ticks(32);
        let done = engine.stats().episodes;
        if rss_warm.is_none() && done.saturating_mul(10) >= a.episodes {
            rss_warm = Some(resident_bytes());
        }
        bar.set_position(done.min(a.episodes));
    }
    let rss_warm = rss_warm.unwrap_or_else(resident_bytes);
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let rss_end = resident_bytes();
    let s: RunStats = engine.stats().clone();
    if let Some(path) = &a.json {
        let v = serde_json::json!({
            "scenario": sc.name, "envs": a.envs, "envs_per_world": engine.config().k,
            "exact": engine.config().k <= EXACT_ENVS_PER_WORLD,
            "seconds": secs, "env_steps_per_s": s.env_steps as f64 / secs,
            "decisions_per_s": s.decisions as f64 / secs, "stats": s,
            "rss_start_bytes": rss_start, "rss_warm_bytes": rss_warm, "rss_end_bytes": rss_end,
        });
        wholearm::eval::write_atomic(path, serde_json::to_string_pretty(&v)?.as_bytes())?;
    }
    outln!(
        "{} envs (K = {}), policy {} (no learner), {} episodes in {:.2} s\n  env physics steps/s   {:.0}\n  decisions (actions)/s {:.0}\n  episodes/s            {:.0}\n  outcomes: goal {}, too_far {}, arms_touch {}, timeout {}, non_finite {} (tunnelled steps {})\n  resident memory: built {:.1} MiB, warm (10% of the run) {:.1} MiB, end {:.1} MiB ({:.1} KiB per env)",
        a.envs,
        engine.config().k,
        a.policy.name(),
        s.episodes,
        secs,
        s.env_steps as f64 / secs,
        s.decisions as f64 / secs,
        s.episodes as f64 / secs,
        s.goal,
        s.too_far,
        s.arms_touch,
        s.timeout,
        s.non_finite,
        s.tunnelled,
        rss_start as f64 / 1048576.0,
        rss_warm as f64 / 1048576.0,
        rss_end as f64 / 1048576.0,
        rss_end as f64 / 1024.0 / a.envs as f64
    )?;
    let times = engine.stage_times();
    let total: f64 = times.0.iter().map(|d| d.as_secs_f64()).sum();
    outln!("  stage shares:")?;
    for st in wholearm::systems::Stage::ALL {
        let t = times.0[st as usize].as_secs_f64();
        outln!(
            "    {:<18} {:>6.1}%  {:>8.3} s",
            st.name(),
            100.0 * t / total.max(1e-12),
            t
        )?;
    }
    Ok(())
}
