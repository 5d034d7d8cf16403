//! Subcommand implementations.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use wholearm::engine::{Engine, EngineConfig, LearnerPlan, PolicyKind, RunStats, StartPlan};
use wholearm::eval::{evaluate, test_starts, Summary};
use wholearm::learner::{Epsilon, FeatureKind, TraceKind};
use wholearm::scenario::{scenario_stem, Scenario, TimeoutMode, TrainingCase};
use wholearm::train::{
    evaluate_learners, load_policy, save_policy, train_seeds, TrainOptions, TrainRun,
};
use wholearm_cli::plot::{line_chart, Series};
use wholearm_cli::report::{write_curve, write_results};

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

/// Learner and problem settings that override the scenario's (`train` and `sweep`).
#[derive(Args, Debug, Clone, Default)]
pub struct Overrides {
    /// Training case: `single` (the region centre), `multiple` (six starts) or
    /// `region` (fresh random starts over the test region every pass).
    #[arg(long, value_parser = ["single", "multiple", "region"])]
    pub case: Option<String>,
    /// Episodes per pass of the `region` case (default: the scenario's `training.region`).
    #[arg(long)]
    pub region_starts: Option<usize>,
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
    /// Eligibility traces: `accumulating`, `replacing` or `true-online` (true online
    /// SARSA(λ) with dutch traces; `dutch` is accepted too).
    #[arg(long, value_parser = ["accumulating", "replacing", "true-online", "dutch"])]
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
    /// Prior for the base action (`learner.default_prior`): other actions start this
    /// far below it.
    #[arg(long)]
    pub prior: Option<f32>,
    /// Exploration: `inverse-t` (ε = 1/t), `constant:E`, or `linear:START,END,DECISIONS`.
    #[arg(long)]
    pub epsilon: Option<String>,
    /// Time-out semantics: `failure` (terminal, `rewards.timeout`) or `truncate` (a time
    /// limit: the learner bootstraps). `sweep` also takes `both`: the sweep once with
    /// each, side by side, with a paired test between them.
    #[arg(long, value_parser = ["failure", "truncate", "both"])]
    pub timeout: Option<String>,
    /// Put the share of the action budget left into the state (`features.time_left`):
    /// `on` or `off`.
    #[arg(long, value_parser = ["on", "off"])]
    pub time_left: Option<String>,
}

impl Overrides {
    /// Applies the overrides to `sc` and validates the result.
    pub fn apply(&self, sc: &mut Scenario, file: &Path) -> anyhow::Result<()> {
        let spec = &mut sc.learner;
        if let Some(c) = &self.case {
            spec.case = TrainingCase::parse(c).context("unknown --case")?;
        }
        if let Some(n) = self.episodes {
            spec.episodes = n;
        }
        if let Some(n) = self.tiles {
            spec.tiles = n;
        }
        if let Some(n) = self.tilings {
            spec.tilings = n;
        }
        if let Some(t) = &self.traces {
            spec.traces = match t.as_str() {
                "replacing" => TraceKind::Replacing,
                "true-online" | "dutch" => TraceKind::TrueOnline,
                _ => TraceKind::Accumulating,
            };
        }
        if let Some(m) = self.hash_size {
            spec.hash_size = Some(m);
        }
        if let Some(v) = self.gamma {
            spec.gamma = v;
        }
        if let Some(v) = self.lambda {
            spec.lambda = v;
        }
        if let Some(v) = self.alpha {
            spec.alpha = v;
        }
        if self.no_adaptive_step {
            spec.adaptive_step = false;
        }
        if let Some(v) = self.prior {
            spec.default_prior = v;
        }
        if let Some(e) = &self.epsilon {
            spec.epsilon = parse_epsilon(e)?;
        }
        if let Some(f) = &self.features {
            spec.features = if f == "rbf" {
                FeatureKind::Rbf
            } else {
                FeatureKind::Tiles
            };
        }
        if let Some(n) = self.region_starts {
            sc.training.region = n;
        }
        match self.timeout.as_deref() {
            Some("truncate") => sc.control.timeout = TimeoutMode::Truncate,
            Some("failure") => sc.control.timeout = TimeoutMode::Failure,
            Some(_) => anyhow::bail!("--timeout both: only `sweep` runs both semantics"),
            None => {}
        }
        if let Some(t) = &self.time_left {
            sc.features.time_left = t == "on";
        }
        // Overrides go through the same validation as the file.
        sc.validate().map_err(|(field, reason)| {
            anyhow::anyhow!(
                "{}: field `{field}` (from the command line): {reason}",
                file.display()
            )
        })
    }
}

/// `train` arguments.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Scenario file (.ron).
    pub scenario: PathBuf,
    #[command(flatten)]
    pub overrides: Overrides,
    /// Warm start from a saved policy (resume training: its step size and decision
    /// count carry on).
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// With `--init`: the passes the saved policy has done, so the passes continue its
    /// numbering (starts and random streams) and the result equals an uninterrupted run.
    #[arg(long, default_value_t = 0)]
    pub first_pass: usize,
    /// Evaluate the greedy policy over the test points after every N passes (and the last) for the
    /// curve (0: only after the last pass).
    #[arg(long, default_value_t = 5)]
    pub eval_every: usize,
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

/// `sweep` arguments.
#[derive(Args, Debug)]
pub struct SweepArgs {
    /// Scenario file (.ron).
    pub scenario: PathBuf,
    #[command(flatten)]
    pub overrides: Overrides,
    /// Seeds: a range `A..B` (B excluded), `A..=B`, or a list `1,5,9`.
    #[arg(long, default_value = "0..10")]
    pub seeds: String,
    /// Evaluate the greedy policy after every N passes for the mean curve (0: only
    /// after the last pass).
    #[arg(long, default_value_t = 5)]
    pub eval_every: usize,
    /// Output folder (default: runs/<scenario>-sweep-<case>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores); seeds run in parallel.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// Most seeds in one sweep.
const MAX_SEEDS: usize = 10_000;

/// Parses `--seeds`: `A..B`, `A..=B` or `a,b,c`.
pub fn parse_seeds(text: &str) -> anyhow::Result<Vec<u64>> {
    let bad = || anyhow::anyhow!("--seeds `{text}`: expected A..B, A..=B or a list 1,2,3");
    let seeds: Vec<u64> = if let Some((a, b)) = text.split_once("..=") {
        let (a, b): (u64, u64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        anyhow::ensure!(
            a <= b && b - a < MAX_SEEDS as u64,
            "--seeds `{text}`: empty or more than {MAX_SEEDS} seeds"
        );
        (a..=b).collect()
    } else if let Some((a, b)) = text.split_once("..") {
        let (a, b): (u64, u64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        anyhow::ensure!(
            a < b && b - a <= MAX_SEEDS as u64,
            "--seeds `{text}`: empty or more than {MAX_SEEDS} seeds"
        );
        (a..b).collect()
    } else {
        text.split(',')
            .map(|s| s.trim().parse().map_err(|_| bad()))
            .collect::<anyhow::Result<_>>()?
    };
    anyhow::ensure!(
        !seeds.is_empty() && seeds.len() <= MAX_SEEDS,
        "--seeds `{text}`: 1 to {MAX_SEEDS} seeds"
    );
    let mut sorted = seeds.clone();
    sorted.sort_unstable();
    sorted.dedup();
    anyhow::ensure!(
        sorted.len() == seeds.len(),
        "--seeds `{text}`: a seed is listed twice"
    );
    Ok(seeds)
}

/// `wholearm sweep`.
pub fn sweep(a: SweepArgs) -> anyhow::Result<()> {
    let both = a.overrides.timeout.as_deref() == Some("both");
    let mut overrides = a.overrides.clone();
    if both {
        overrides.timeout = None;
    }
    let mut sc = load(&a.scenario)?;
    overrides.apply(&mut sc, &a.scenario)?;
    check_threads(a.threads)?;
    let seeds = parse_seeds(&a.seeds)?;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!(
            "{}-sweep-{}",
            scenario_stem(&a.scenario),
            sc.learner.case.name()
        ))
    });
    let modes: Vec<(Option<&str>, TimeoutMode)> = if both {
        vec![
            (Some("failure"), TimeoutMode::Failure),
            (Some("truncate"), TimeoutMode::Truncate),
        ]
    } else {
        vec![(None, sc.control.timeout)]
    };
    let total = (modes.len() * seeds.len() * sc.learner.episodes) as u64;
    let bar = progress(total, "passes")?;
    let t0 = Instant::now();
    let opts = TrainOptions::new(a.eval_every, a.threads);
    let mut summaries = Vec::new();
    for (sub, mode) in &modes {
        sc.control.timeout = *mode;
        let result = wholearm_cli::sweep::run_sweep(&sc, &seeds, &opts, &|| bar.inc(1))?;
        let dir = sub.map_or_else(|| out.clone(), |s| out.join(s));
        // Written before the next sweep starts: a later failure keeps it.
        summaries.push(result.write(&dir)?);
    }
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    for s in &summaries {
        print!("{}", s.table());
    }
    if let [f, t] = &summaries[..] {
        let fs: Vec<f64> = f.per_seed.iter().map(|r| r.success).collect();
        let ts: Vec<f64> = t.per_seed.iter().map(|r| r.success).collect();
        let test = wholearm_cli::stats::SignTest::of(&ts, &fs);
        println!(
            "truncate vs failure (success, paired by seed): {}–{} (ties {}), sign test p = {:.3}",
            test.wins, test.losses, test.ties, test.p_value
        );
    }
    println!("wall time {secs:.1} s\nwrote     {}", out.display());
    Ok(())
}

/// Refuses thread counts beyond what a machine could have.
fn check_threads(threads: usize) -> anyhow::Result<()> {
    anyhow::ensure!(threads <= 1024, "--threads {threads}: at most 1024");
    Ok(())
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
        let mut cfg = wholearm_cli::bench::BenchConfig::new(load(path)?);
        cfg.envs = a.envs;
        cfg.envs_per_world = a.envs_per_world;
        cfg.threads = a.threads;
        cfg.seconds = a.seconds;
        if a.no_learning {
            cfg.policy = PolicyKind::Random;
        }
        let report = wholearm_cli::bench::run_bench(&cfg)?;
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
    /// Seeds per configuration (0..S), at least 2.
    #[arg(long, default_value_t = 20)]
    pub seeds: u64,
    /// Passes of the thesis configuration (episode counts 1..=N).
    #[arg(long, default_value_t = 10)]
    pub passes: u32,
    /// Passes of the wholearm-defaults configuration (default: each scenario's).
    #[arg(long)]
    pub wholearm_passes: Option<usize>,
    /// Tile grids of the thesis configuration, e.g. `2,3,4` (default: Table 4.1's).
    #[arg(long, value_delimiter = ',')]
    pub grids: Option<Vec<usize>>,
    /// Test points per side of the test region (default: the scenarios' 10).
    #[arg(long)]
    pub test_grid: Option<usize>,
    /// Dual-arm scenario.
    #[arg(long, default_value = "scenarios/dual_arm_large_box.ron")]
    pub dual: PathBuf,
    /// Single-arm scenario.
    #[arg(long, default_value = "scenarios/single_arm_small_box.ron")]
    pub single: PathBuf,
    /// Scenario of the extra rotated test.
    #[arg(long, default_value = "scenarios/dual_arm_long_rectangle.ron")]
    pub long_rectangle: PathBuf,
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
        a.seeds >= 2 && a.passes >= 1,
        "--seeds must be at least 2 and --passes at least 1"
    );
    anyhow::ensure!(a.seeds <= MAX_SEEDS as u64, "--seeds: at most {MAX_SEEDS}");
    check_threads(a.threads)?;
    if let Some(g) = &a.grids {
        anyhow::ensure!(
            !g.is_empty() && g.iter().all(|&n| (1..=64).contains(&n)),
            "--grids: 1 to 64 divisions each"
        );
    }
    if let Some(g) = a.test_grid {
        anyhow::ensure!(
            (1..=100).contains(&g),
            "--test-grid: 1 to 100 points per side"
        );
    }
    let cfg = wholearm_cli::experiment::ThesisConfig {
        dual: a.dual,
        single: a.single,
        long_rectangle: a.long_rectangle,
        seeds: a.seeds,
        passes: a.passes,
        wholearm_passes: a.wholearm_passes,
        grids: a.grids,
        test_grid: a.test_grid,
        out: a.out.unwrap_or_else(wholearm_cli::experiment::default_out),
        threads: a.threads,
    };
    let bar = progress(wholearm_cli::experiment::planned_passes(&cfg)?, "passes")?;
    let t0 = Instant::now();
    let report = wholearm_cli::experiment::run_thesis(&cfg, &|| bar.inc(1))?;
    bar.finish_and_clear();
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
    a.overrides.apply(&mut sc, &a.scenario)?;
    check_threads(a.threads)?;
    let case = sc.learner.case;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!(
            "{}-train-{}",
            scenario_stem(&a.scenario),
            case.name()
        ))
    });
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    wholearm::eval::write_atomic(&out.join("config.ron"), sc.to_ron_string().as_bytes())?;
    let init = match &a.init {
        Some(p) => Some(load_policy(p, &sc)?),
        None => None,
    };
    let rotation = sc.test_region.rotation;
    let (_, base) = wholearm::eval::evaluate_base(&sc, rotation, a.threads)?;
    let passes = sc.learner.episodes;
    let bar = progress(passes as u64, "passes")?;
    let opts = TrainOptions {
        init,
        first_pass: a.first_pass,
        ..TrainOptions::new(a.eval_every, a.threads)
    };
    let t0 = Instant::now();
    let run = train_seeds(&sc, &[a.seed], &opts, &|| bar.inc(1))?.remove(0);
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    write_curve(&out, &run)?;
    let learner = run.learner.as_ref().context("train keeps its learner")?;
    save_policy(&out.join("policy.bin"), &sc, learner)?;
    write_results(&out, &run.summary, &run.records)?;
    write_train_plot(&out, &run, &base)?;
    let train_secs = run.passes.last().map_or(0.0, |p| p.train_secs);
    println!(
        "trained {passes} passes ({} episodes, case {}) in {train_secs:.2} s ({wall:.2} s with evaluations)",
        run.episodes.len(),
        case.name()
    );
    print!("{}", side_by_side(&run.summary, &base));
    println!("wrote         {}", out.display());
    Ok(())
}

/// The learned policy's figures beside the base policy's.
fn side_by_side(l: &Summary, b: &Summary) -> String {
    let f = |s: &Summary| {
        format!(
            "{:.1}% ({})|{}/{}/{}|{:.3}|{:.2}",
            100.0 * s.success_rate,
            s.successes,
            s.failures.timeout,
            s.failures.arms_touch,
            s.failures.too_far,
            s.mean_return,
            s.mean_steps
        )
    };
    let (lv, bv) = (f(l), f(b));
    let rows = [
        "success rate",
        "timeout/arms/far",
        "mean return",
        "mean steps",
    ];
    let mut t = format!(
        "scenario      {}\n{:<17} {:>16} {:>16}\n",
        l.scenario, "", l.policy, "base"
    );
    for ((name, x), y) in rows.iter().zip(lv.split('|')).zip(bv.split('|')) {
        t.push_str(&format!("{name:<17} {x:>16} {y:>16}\n"));
    }
    t
}

/// `curve.svg`: greedy success and return after each evaluated pass, base beside.
fn write_train_plot(out: &Path, run: &TrainRun, base: &Summary) -> anyhow::Result<()> {
    let pts: Vec<(f64, &Summary)> = run
        .passes
        .iter()
        .filter_map(|p| p.greedy.as_ref().map(|g| (p.pass as f64, g)))
        .collect();
    if pts.len() < 2 {
        return Ok(());
    }
    let series = |f: &dyn Fn(&Summary) -> f64, name: &str| Series {
        name: name.into(),
        points: pts.iter().map(|(x, g)| (*x, f(g))).collect(),
        spread: None,
    };
    let flat = |v: f64| Series {
        name: "base policy".into(),
        points: pts.iter().map(|(x, _)| (*x, v)).collect(),
        spread: None,
    };
    line_chart(
        &out.join("curve_success.svg"),
        &format!(
            "{}: greedy success after each pass (seed {})",
            base.scenario, run.seed
        ),
        "pass",
        "success over the test points (%)",
        &[
            series(&|g| 100.0 * g.success_rate, "learned (greedy)"),
            flat(100.0 * base.success_rate),
        ],
    )?;
    line_chart(
        &out.join("curve_return.svg"),
        &format!(
            "{}: greedy mean return after each pass (seed {})",
            base.scenario, run.seed
        ),
        "pass",
        "mean discounted return",
        &[
            series(&|g| g.mean_return, "learned (greedy)"),
            flat(base.mean_return),
        ],
    )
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
