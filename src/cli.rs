//! Subcommand implementations.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use wholearm::engine::{Engine, EngineConfig, LearnerPlan, PolicyKind, RunStats, StartPlan};
use wholearm::eval::{evaluate, test_starts, write_results, Summary};
use wholearm::learner::{Epsilon, FeatureKind, TraceKind};
use wholearm::scenario::{scenario_stem, Scenario, TrainingCase};
use wholearm::train::{
    case_starts, evaluate_learners, load_policy, new_learner, save_policy, train_pass,
};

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

/// `train` arguments.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Scenario file (.ron).
    pub scenario: PathBuf,
    /// Training case: `single` (the region centre) or `multiple` (six starts).
    #[arg(long, value_parser = ["single", "multiple"])]
    pub case: Option<String>,
    /// Passes over the training starts (default: the scenario's `learner.episodes`).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Grid divisions per state dimension (default: the scenario's `learner.tiles`).
    #[arg(long)]
    pub tiles: Option<usize>,
    /// Features: `tiles` or `rbf` (default: the scenario's).
    #[arg(long, value_parser = ["tiles", "rbf"])]
    pub features: Option<String>,
    /// Offset tilings (default: the scenario's `learner.tilings`).
    #[arg(long)]
    pub tilings: Option<usize>,
    /// Eligibility traces: `accumulating`, `replacing` or `dutch` (true online SARSA(λ)).
    #[arg(long, value_parser = ["accumulating", "replacing", "dutch"])]
    pub traces: Option<String>,
    /// Hash tile indices into this many weights per action.
    #[arg(long)]
    pub hash_size: Option<usize>,
    /// Discount γ.
    #[arg(long)]
    pub gamma: Option<f32>,
    /// Trace decay λ.
    #[arg(long)]
    pub lambda: Option<f32>,
    /// Initial step size α.
    #[arg(long)]
    pub alpha: Option<f32>,
    /// Turn the Dabney–Barto adaptive step-size bound off.
    #[arg(long)]
    pub no_adaptive_step: bool,
    /// Exploration: `inverse-t` (ε = 1/t), `constant:E`, or `linear:START,END,DECISIONS`.
    #[arg(long)]
    pub epsilon: Option<String>,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder (default: runs/<scenario>-train-<case>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// `bench` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Scenario files (default: both reference scenarios).
    pub scenarios: Vec<PathBuf>,
    /// Number of environments.
    #[arg(long, default_value_t = 4096)]
    pub envs: usize,
    /// Environments per physics world (K).
    #[arg(long, default_value_t = 64)]
    pub envs_per_world: usize,
    /// Threads of the measured runs (the scaling baseline is 1).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Seconds per measurement.
    #[arg(long, default_value_t = 4.0)]
    pub seconds: f64,
    /// Leave the SARSA learner out (random actions only).
    #[arg(long)]
    pub no_learning: bool,
    /// Write the figures as JSON (an array, one entry per scenario).
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// `wholearm bench`.
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    let scenarios = if a.scenarios.is_empty() {
        vec![
            PathBuf::from("scenarios/dual_arm_large_box.ron"),
            PathBuf::from("scenarios/single_arm_small_box.ron"),
        ]
    } else {
        a.scenarios.clone()
    };
    let mut json = Vec::new();
    for path in &scenarios {
        let mut cfg = wholearm::bench::BenchConfig::new(load(path)?);
        cfg.envs = a.envs;
        cfg.envs_per_world = a.envs_per_world;
        cfg.threads = a.threads;
        cfg.seconds = a.seconds;
        if a.no_learning {
            cfg.policy = PolicyKind::Random;
        }
        let report = wholearm::bench::run_bench(&cfg)?;
        print!("{}", report.table());
        println!();
        json.push(report.to_json());
        if let Some(p) = &a.json {
            // Rewritten after every scenario so a later failure keeps what was measured.
            let text = serde_json::to_string_pretty(&serde_json::Value::Array(json.clone()))?;
            wholearm::eval::write_atomic(p, text.as_bytes())?;
        }
    }
    Ok(())
}

/// `experiment` arguments.
#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// Which experiment: `thesis`.
    #[arg(value_parser = ["thesis"])]
    pub which: String,
    /// Seeds per configuration.
    #[arg(long, default_value_t = 5)]
    pub seeds: u64,
    /// Passes (episode counts 1..=N).
    #[arg(long, default_value_t = 10)]
    pub passes: u32,
    /// Dual-arm scenario.
    #[arg(long, default_value = "scenarios/dual_arm_large_box.ron")]
    pub dual: PathBuf,
    /// Single-arm scenario.
    #[arg(long, default_value = "scenarios/single_arm_small_box.ron")]
    pub single: PathBuf,
    /// Output folder (default runs/thesis/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// `wholearm experiment`.
pub fn experiment(a: ExperimentArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.seeds >= 1 && a.passes >= 1,
        "--seeds and --passes must be at least 1"
    );
    let cfg = wholearm::experiment::ThesisConfig {
        dual: a.dual,
        single: a.single,
        seeds: a.seeds,
        passes: a.passes,
        out: a.out.unwrap_or_else(wholearm::experiment::default_out),
        threads: a.threads,
    };
    let t0 = Instant::now();
    let report = wholearm::experiment::run_thesis(&cfg)?;
    println!(
        "wrote {} in {:.1} s",
        report.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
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
    let rotation = a.rotation.unwrap_or(sc.test_region.rotation);
    anyhow::ensure!(rotation.is_finite(), "--rotation must be finite");
    let t0 = Instant::now();
    let (records, label) = match fixed_policy(&a.policy) {
        Ok(policy) => (
            evaluate(&sc, policy, rotation, a.seed, a.envs_per_world, a.threads)?,
            a.policy.clone(),
        ),
        Err(_) if Path::new(&a.policy).is_file() => {
            let learner = Arc::new(load_policy(Path::new(&a.policy), &sc)?);
            let mut r = evaluate_learners(&sc, &[learner], rotation, a.seed, a.threads)?;
            let label = Path::new(&a.policy)
                .parent()
                .and_then(|p| p.file_name())
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "learned".into());
            (r.remove(0), label)
        }
        Err(e) => return Err(e.context(format!("`{}` is not a policy file either", a.policy))),
    };
    let wall = t0.elapsed();
    let summary = Summary::from_records(
        &sc.name,
        &label,
        &records,
        rotation,
        a.seed,
        a.envs_per_world,
    );
    let out = a.out.unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", scenario_stem(&a.scenario), label))
    });
    print!("{}", summary.table());
    println!("wall time     {:.3} s", wall.as_secs_f64());
    write_results(&out, &summary, &records)?;
    println!("wrote         {}", out.display());
    Ok(())
}

/// `wholearm train`.
pub fn train(a: TrainArgs) -> anyhow::Result<()> {
    let mut sc = load(&a.scenario)?;
    let spec = &mut sc.learner;
    if let Some(c) = &a.case {
        spec.case = if c == "single" {
            TrainingCase::Single
        } else {
            TrainingCase::Multiple
        };
    }
    if let Some(n) = a.episodes {
        spec.episodes = n;
    }
    if let Some(n) = a.tiles {
        spec.tiles = n;
    }
    if let Some(n) = a.tilings {
        spec.tilings = n;
    }
    if let Some(t) = &a.traces {
        spec.traces = match t.as_str() {
            "replacing" => TraceKind::Replacing,
            "dutch" => TraceKind::Dutch,
            _ => TraceKind::Accumulating,
        };
    }
    if let Some(m) = a.hash_size {
        spec.hash_size = Some(m);
    }
    if let Some(v) = a.gamma {
        spec.gamma = v;
    }
    if let Some(v) = a.lambda {
        spec.lambda = v;
    }
    if let Some(v) = a.alpha {
        spec.alpha = v;
    }
    if a.no_adaptive_step {
        spec.adaptive_step = false;
    }
    if let Some(e) = &a.epsilon {
        spec.epsilon = parse_epsilon(e)?;
    }
    if let Some(f) = &a.features {
        spec.features = if f == "rbf" {
            FeatureKind::Rbf
        } else {
            FeatureKind::Tiles
        };
    }
    // Overrides go through the same validation as the file.
    sc.validate().map_err(|(field, reason)| {
        anyhow::anyhow!(
            "{}: field `{field}` (from the command line): {reason}",
            a.scenario.display()
        )
    })?;
    let case = sc.learner.case;
    let case_name = if case == TrainingCase::Single {
        "single"
    } else {
        "multiple"
    };
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-train-{case_name}", scenario_stem(&a.scenario)))
    });
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    wholearm::eval::write_atomic(&out.join("config.ron"), sc.to_ron_string().as_bytes())?;
    let starts = case_starts(&sc, case);
    let passes = sc.learner.episodes;
    let bar = progress(passes as u64, "passes")?;
    let t0 = Instant::now();
    let mut learner = new_learner(&sc, &sc.learner)?;
    let mut curve = String::from("episode,pass,start_x,start_y,start_theta,outcome,return,steps\n");
    let mut episode = 0;
    for pass in 0..passes {
        let (mut l, records) = train_pass(
            &sc,
            vec![learner],
            std::slice::from_ref(&starts),
            1,
            pass_seed(a.seed, pass as u64),
            a.threads,
        )?;
        learner = l.remove(0);
        for r in &records {
            curve.push_str(&format!(
                "{episode},{pass},{},{},{},{},{},{}\n",
                r.start[0],
                r.start[1],
                r.start[2],
                r.outcome.as_str(),
                r.ret,
                r.steps
            ));
            episode += 1;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let train_secs = t0.elapsed().as_secs_f64();
    wholearm::eval::write_atomic(&out.join("curve.csv"), curve.as_bytes())?;
    save_policy(&out.join("policy.bin"), &sc, &learner)?;
    let learner = Arc::new(learner);
    let rotation = sc.test_region.rotation;
    let mut records = evaluate_learners(&sc, &[learner], rotation, a.seed, a.threads)?;
    let records = records.remove(0);
    let label = format!("sarsa-{case_name}");
    let summary = Summary::from_records(&sc.name, &label, &records, rotation, a.seed, 1);
    write_results(&out, &summary, &records)?;
    println!(
        "trained {} passes over {} start(s) ({episode} episodes) in {train_secs:.2} s",
        passes,
        starts.len()
    );
    print!("{}", summary.table());
    println!("wrote         {}", out.display());
    Ok(())
}

/// Parses `--epsilon`: `inverse-t`, `constant:E` or `linear:START,END,DECISIONS`.
fn parse_epsilon(text: &str) -> anyhow::Result<Epsilon> {
    let bad = || {
        anyhow::anyhow!(
            "--epsilon `{text}`: expected inverse-t, constant:E or linear:START,END,DECISIONS"
        )
    };
    match text.split_once(':') {
        None if text == "inverse-t" => Ok(Epsilon::InverseT),
        Some(("constant", e)) => Ok(Epsilon::Constant(e.trim().parse().map_err(|_| bad())?)),
        Some(("linear", rest)) => {
            let v: Vec<&str> = rest.split(',').map(str::trim).collect();
            let [start, end, n] = v[..] else {
                return Err(bad());
            };
            Ok(Epsilon::Linear {
                start: start.parse().map_err(|_| bad())?,
                end: end.parse().map_err(|_| bad())?,
                decisions: n.parse().map_err(|_| bad())?,
            })
        }
        _ => Err(bad()),
    }
}

/// The seed of training pass `pass`: a fresh random stream per pass.
fn pass_seed(seed: u64, pass: u64) -> u64 {
    wholearm::learner::splitmix64(seed ^ pass.wrapping_mul(0x9e37_79b9_7f4a_7c15))
}

/// Resident memory of this process, bytes (4 KiB pages; 0 where /proc is unavailable).
fn resident_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .nth(1)
                .and_then(|p| p.parse::<u64>().ok())
        })
        .map_or(0, |pages| pages * 4096)
}

/// A progress bar on a terminal, hidden otherwise.
fn progress(len: u64, unit: &str) -> anyhow::Result<ProgressBar> {
    if std::io::stderr().is_terminal() {
        let b = ProgressBar::new(len);
        b.set_style(
            ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {unit} eta {{eta}}"))
                .context("progress template")?,
        );
        Ok(b)
    } else {
        Ok(ProgressBar::hidden())
    }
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
            learners: LearnerPlan::None,
        },
    )?;
    let bar = progress(a.episodes, "episodes")?;
    let rss_start = resident_bytes();
    let t0 = Instant::now();
    // Resident memory once the worlds are warm (a tenth of the run), to compare with the
    // end: flat memory means no growth per tick or per episode.
    let mut rss_warm = None;
    while engine.stats().episodes < a.episodes {
        engine.run_ticks(32);
        let done = engine.stats().episodes;
        if rss_warm.is_none() && done * 10 >= a.episodes {
            rss_warm = Some(resident_bytes());
        }
        bar.set_position(done.min(a.episodes));
    }
    let rss_warm = rss_warm.unwrap_or_else(resident_bytes);
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let rss_end = resident_bytes();
    let s: RunStats = engine.stats().clone();
    println!(
        "{} envs (K = {}), {} episodes in {:.2} s\n  env physics steps/s  {:.0}\n  decisions/s          {:.0}\n  episodes/s           {:.0}\n  outcomes: goal {}, too_far {}, arms_touch {}, timeout {}, non_finite {} (tunnelled steps {})\n  resident memory: built {:.1} MiB, warm (10% of the run) {:.1} MiB, end {:.1} MiB ({:.1} KiB per env)",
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
        s.non_finite,
        s.tunnelled,
        rss_start as f64 / 1048576.0,
        rss_warm as f64 / 1048576.0,
        rss_end as f64 / 1048576.0,
        rss_end as f64 / 1024.0 / a.envs as f64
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
            "rss_start_bytes": rss_start, "rss_warm_bytes": rss_warm, "rss_end_bytes": rss_end,
        });
        wholearm::eval::write_atomic(&path, serde_json::to_string_pretty(&v)?.as_bytes())?;
    }
    Ok(())
}
