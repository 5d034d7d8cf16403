//! Subcommand implementations.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use wholearm::engine::{Engine, EngineConfig, PolicyKind, RunStats, StartPlan};
use wholearm::eval::{evaluate, test_starts, write_results, Summary};
use wholearm::scenario::{scenario_stem, Scenario};

/// `eval` arguments.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Scenario file (.ron).
    pub scenario: PathBuf,
    /// Policy: `base`, `random`, or a saved policy file.
    #[arg(long, default_value = "base")]
    pub policy: String,
    /// Object rotation at every test point, rad (default: the scenario's).
    #[arg(long)]
    pub rotation: Option<f32>,
    /// Output folder (default: runs/<scenario>-<policy>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seed of the random streams.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Environments per physics world (default 1: no test point depends on another).
    #[arg(long, default_value_t = 1)]
    pub envs_per_world: usize,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// `run` arguments.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Scenario file (.ron).
    pub scenario: PathBuf,
    /// Number of parallel environments.
    #[arg(long, default_value_t = 4096)]
    pub envs: usize,
    /// Stop after this many episodes in total.
    #[arg(long, default_value_t = 10_000)]
    pub episodes: u64,
    /// Policy: `base` or `random`.
    #[arg(long, default_value = "random")]
    pub policy: String,
    /// Environments per physics world (default 64: packed for throughput).
    #[arg(long, default_value_t = 64)]
    pub envs_per_world: usize,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Write the run's counters and throughput as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// A fixed policy by name.
fn fixed_policy(name: &str) -> anyhow::Result<PolicyKind> {
    match name {
        "base" => Ok(PolicyKind::Base),
        "random" => Ok(PolicyKind::Random),
        other => anyhow::bail!("unknown policy `{other}` (expected `base` or `random`)"),
    }
}

fn load(path: &Path) -> anyhow::Result<Scenario> {
    Ok(Scenario::load(path)?)
}

/// `wholearm check`.
pub fn check(path: &Path) -> anyhow::Result<()> {
    let sc = load(path)?;
    println!(
        "{}: ok — {} ({} links per arm, {} actions, state dimension {}, {} test points, reach {:.3} m)",
        path.display(),
        sc.name,
        sc.robot.links.len(),
        sc.action_count(),
        sc.state_dim(),
        sc.test_region.grid * sc.test_region.grid,
        sc.reach()
    );
    Ok(())
}

/// `wholearm eval`.
pub fn eval(a: EvalArgs) -> anyhow::Result<()> {
    let sc = load(&a.scenario)?;
    let policy = fixed_policy(&a.policy)?;
    let rotation = a.rotation.unwrap_or(sc.test_region.rotation);
    anyhow::ensure!(rotation.is_finite(), "--rotation must be finite");
    let t0 = Instant::now();
    let records = evaluate(&sc, policy, rotation, a.seed, a.envs_per_world, a.threads)?;
    let wall = t0.elapsed();
    let summary = Summary::from_records(
        &sc.name,
        &a.policy,
        &records,
        rotation,
        a.seed,
        a.envs_per_world,
    );
    let out = a.out.unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", scenario_stem(&a.scenario), a.policy))
    });
    print!("{}", summary.table());
    println!("wall time     {:.3} s", wall.as_secs_f64());
    write_results(&out, &summary, &records)?;
    println!("wrote         {}", out.display());
    Ok(())
}

/// `wholearm run`.
pub fn run(a: RunArgs) -> anyhow::Result<()> {
    let sc = load(&a.scenario)?;
    let policy = fixed_policy(&a.policy)?;
    anyhow::ensure!(a.envs > 0, "--envs must be at least 1");
    let plan = StartPlan::cycle(test_starts(&sc, sc.test_region.rotation), a.envs);
    let mut engine = Engine::new(
        &sc,
        EngineConfig {
            envs_per_world: a.envs_per_world,
            seed: a.seed,
            threads: a.threads,
            policy,
            plan,
            record_episodes: false,
        },
    )?;
    let bar = if std::io::stderr().is_terminal() {
        let b = ProgressBar::new(a.episodes);
        b.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} episodes {per_sec} eta {eta}")
                .context("progress template")?,
        );
        b
    } else {
        ProgressBar::hidden()
    };
    let t0 = Instant::now();
    while engine.stats().episodes < a.episodes {
        engine.run_ticks(32);
        bar.set_position(engine.stats().episodes.min(a.episodes));
    }
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let s: RunStats = engine.stats().clone();
    println!(
        "{} envs (K = {}), {} episodes in {:.2} s\n  env physics steps/s  {:.0}\n  decisions/s          {:.0}\n  episodes/s           {:.0}\n  outcomes: goal {}, too_far {}, arms_touch {}, timeout {}, non_finite {}",
        a.envs,
        engine.config().k,
        s.episodes,
        secs,
        s.env_steps as f64 / secs,
        s.decisions as f64 / secs,
        s.episodes as f64 / secs,
        s.goal,
        s.too_far,
        s.arms_touch,
        s.timeout,
        s.non_finite
    );
    let times = engine.stage_times();
    let total: f64 = times.0.iter().map(|d| d.as_secs_f64()).sum();
    println!("  stage shares:");
    for st in wholearm::systems::Stage::ALL {
        let t = times.0[st as usize].as_secs_f64();
        println!(
            "    {:<18} {:>6.1}%  {:>8.3} s",
            st.name(),
            100.0 * t / total.max(1e-12),
            t
        );
    }
    if let Some(path) = a.json {
        let v = serde_json::json!({
            "scenario": sc.name, "envs": a.envs, "envs_per_world": engine.config().k,
            "seconds": secs, "env_steps_per_s": s.env_steps as f64 / secs,
            "decisions_per_s": s.decisions as f64 / secs, "stats": s,
        });
        wholearm::eval::write_atomic(&path, serde_json::to_string_pretty(&v)?.as_bytes())?;
    }
    Ok(())
}
