//! `wholearm experiment`: the thesis's simulation experiments.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, ValueEnum};

use wholearm::learner::FeatureKind;
use wholearm::scenario::limits::{learner_size, MAX_PASSES, MAX_TEST_GRID};

use super::{
    check_seed_count, load, outln, prepare_out_dir, PassProgress, ThreadsArg, TrainWorldsArg,
};

/// The experiments `experiment` runs.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Experiment {
    // The thesis's simulation experiments (Chapter 4).
    Thesis,
}

/// `experiment` arguments.
#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// Which experiment: `thesis`.
    #[arg(value_enum)]
    pub which: Experiment,
    /// Seeds per configuration (0..S), at least 2.
    #[arg(long, default_value_t = 20, allow_negative_numbers = true, value_parser = super::parse_seed)]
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
    #[command(flatten)]
    pub worlds: TrainWorldsArg,
    #[command(flatten)]
    pub workers: ThreadsArg,
}

/// `wholearm experiment`.
pub fn experiment(a: ExperimentArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.seeds >= 2 && a.passes >= 1,
        "--seeds must be at least 2 and --passes at least 1"
    );
    check_seed_count(a.seeds, "--seeds")?;
    a.workers.check()?;
    a.worlds.check()?;
    anyhow::ensure!(
        a.passes as usize <= MAX_PASSES,
        "--passes {}: at most {MAX_PASSES} (MAX_PASSES)",
        a.passes
    );
    if let Some(p) = a.wholearm_passes {
        anyhow::ensure!(
            (1..=MAX_PASSES).contains(&p),
            "--wholearm-passes {p}: 1 to {MAX_PASSES} (MAX_PASSES)"
        );
    }
    if let Some(g) = &a.grids {
        anyhow::ensure!(
            !g.is_empty() && g.iter().all(|&n| (1..=64).contains(&n)),
            "--grids: 1 to 64 divisions each"
        );
        // The thesis learner (one tiling, no hashing) of every grid must fit each scenario.
        for path in [&a.dual, &a.single, &a.long_rectangle] {
            let sc = load(path)?;
            for &n in g {
                let thesis = wholearm::learner::FeatureLayout {
                    kind: FeatureKind::Tiles,
                    n: wholearm::learner::Divisions::Uniform(n),
                    tilings: 1,
                    hash_size: None,
                    origin: None,
                    bounds: sc.state_bounds(),
                };
                learner_size(&thesis, sc.action_count()).map_err(|e| {
                    anyhow::anyhow!("--grids {n} on {}: {}", path.display(), e.reason)
                })?;
            }
        }
    }
    if let Some(g) = a.test_grid {
        anyhow::ensure!(
            (1..=MAX_TEST_GRID).contains(&g),
            "--test-grid: 1 to {MAX_TEST_GRID} points per side (MAX_TEST_GRID)"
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
        threads: a.workers.threads,
        envs_per_world: a.worlds.envs_per_world,
    };
    let planned = wholearm_cli::experiment::planned_passes(&cfg)?;
    prepare_out_dir(&cfg.out)?;
    let bar = PassProgress::new(planned)?;
    let t0 = Instant::now();
    let report = wholearm_cli::experiment::run_thesis(&cfg, &|r| bar.pass(r))?;
    bar.finish();
    outln!(
        "wrote {} in {:.1} s",
        report.display(),
        t0.elapsed().as_secs_f64()
    )?;
    Ok(())
}
