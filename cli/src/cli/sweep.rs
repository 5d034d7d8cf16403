//! `wholearm sweep`: the training of `train` over a list of seeds.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use wholearm::scenario::limits::MAX_SEEDS;
use wholearm::scenario::{scenario_stem, TimeoutMode};
use wholearm::train::TrainOptions;

use super::overrides::TimeoutValue;
use super::{
    check_threads, load, out, outln, prepare_out_dir, Overrides, PassProgress, ScenarioArg,
    TrainWorldsArg,
};

/// `sweep` arguments.
#[derive(Args, Debug)]
pub struct SweepArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    #[command(flatten)]
    pub overrides: Overrides,
    /// Seeds: a range `A..B` (B excluded), `A..=B`, or a list `1,5,9`.
    #[arg(long, default_value = "0..10", allow_hyphen_values = true)]
    pub seeds: String,
    /// Evaluate the greedy policy after every N passes for the mean curve (0: only
    /// after the last pass).
    #[arg(long, default_value_t = 5)]
    pub eval_every: usize,
    /// Output folder (default: runs/SCENARIO-sweep-CASE/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub worlds: TrainWorldsArg,
    /// Worker threads (default: all cores); seeds run in parallel.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// Parses `--seeds`: `A..B`, `A..=B` or `a,b,c`, seeds non-negative integers.
pub fn parse_seeds(text: &str) -> anyhow::Result<Vec<u64>> {
    let bad = || {
        anyhow::anyhow!(
            "--seeds `{text}`: expected A..B, A..=B or a list 1,2,3 of non-negative integers"
        )
    };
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
        anyhow::ensure!(
            text.split(',').count() <= MAX_SEEDS,
            "--seeds: more than {MAX_SEEDS} seeds"
        );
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
    let both = a.overrides.timeout == Some(TimeoutValue::Both);
    let mut overrides = a.overrides.clone();
    if both {
        overrides.timeout = None;
    }
    let mut sc = load(&a.scenario.path)?;
    overrides.apply(&mut sc, &a.scenario.path)?;
    check_threads(a.threads)?;
    a.worlds.check()?;
    let seeds = parse_seeds(&a.seeds)?;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!(
            "{}-sweep-{}",
            scenario_stem(&a.scenario.path),
            sc.learner.case.name()
        ))
    });
    prepare_out_dir(&out)?;
    let modes: Vec<(Option<&str>, TimeoutMode)> = if both {
        vec![
            (Some("failure"), TimeoutMode::Failure),
            (Some("truncate"), TimeoutMode::Truncate),
        ]
    } else {
        vec![(None, sc.control.timeout)]
    };
    let total = (modes.len() * seeds.len() * sc.learner.episodes) as u64;
    let bar = PassProgress::new(total)?;
    let t0 = Instant::now();
    let opts = TrainOptions {
        envs_per_world: a.worlds.envs_per_world,
        ..TrainOptions::new(a.eval_every, a.threads)
    };
    let mut summaries = Vec::new();
    for (sub, mode) in &modes {
        sc.control.timeout = *mode;
        let result = wholearm_cli::sweep::run_sweep(&sc, &seeds, &opts, &|r| bar.pass(r))?;
        let dir = sub.map_or_else(|| out.clone(), |s| out.join(s));
        // Written before the next sweep starts: a later failure keeps it.
        summaries.push(result.write(&dir)?);
    }
    bar.finish();
    let secs = t0.elapsed().as_secs_f64();
    for s in &summaries {
        out!("{}", s.table())?;
    }
    if let [f, t] = &summaries[..] {
        let fs: Vec<f64> = f.per_seed.iter().map(|r| r.success).collect();
        let ts: Vec<f64> = t.per_seed.iter().map(|r| r.success).collect();
        let test = wholearm_cli::stats::SignTest::of(&ts, &fs);
        outln!(
            "truncate vs failure (success, paired by seed): {}–{} (ties {}), sign test p = {:.3}",
            test.wins,
            test.losses,
            test.ties,
            test.p_value
        )?;
    }
    outln!("wall time {secs:.1} s\nwrote     {}", out.display())?;
    let diverged: Vec<String> = summaries
        .iter()
        .flat_map(|s| s.diverged())
        .map(|(seed, d)| format!("seed {seed} {d}"))
        .collect();
    anyhow::ensure!(
        diverged.is_empty(),
        "{}; those seeds have no policy.bin, every other file is written (a smaller step \
         size, --alpha, or fewer envs, --envs, keeps a learner finite)",
        diverged.join(", ")
    );
    Ok(())
}
