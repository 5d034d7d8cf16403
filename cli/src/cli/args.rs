//! Options that several commands declare alike, each one struct flattened into the
//! commands' arguments (`#[command(flatten)]`), with the check it needs beside it.

use std::path::PathBuf;

use clap::Args;

use wholearm::engine::EXACT_ENVS_PER_WORLD;

use super::{check_envs_per_world, check_threads, parse_seed};

/// The scenario file, the first positional argument of most commands.
#[derive(Args, Debug, Clone)]
pub struct ScenarioArg {
    /// Scenario file (.ron).
    #[arg(id = "scenario", value_name = "SCENARIO")]
    pub path: PathBuf,
}

/// `--threads`: worker threads, all cores by default.
#[derive(Args, Debug, Clone)]
pub struct ThreadsArg {
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

impl ThreadsArg {
    /// Refuses counts beyond [`wholearm::scenario::limits::MAX_THREADS`].
    pub fn check(&self) -> anyhow::Result<()> {
        check_threads(self.threads)
    }
}

/// `--envs-per-world` of the commands that train: training batches and evaluations.
#[derive(Args, Debug, Clone)]
pub struct TrainWorldsArg {
    /// Most environments per physics world in training batches and evaluations
    /// (default 16, the most at which every env runs bit for bit as alone; 1 = one world
    /// per env; larger K couples envs).
    #[arg(long, default_value_t = EXACT_ENVS_PER_WORLD)]
    pub envs_per_world: usize,
}

impl TrainWorldsArg {
    /// Refuses K outside 1..=[`wholearm::scenario::limits::MAX_ENVS_PER_WORLD`].
    pub fn check(&self) -> anyhow::Result<()> {
        check_envs_per_world(self.envs_per_world)
    }
}

/// `--seed` of the commands that run episodes from given starts: the seed of their
/// random streams.
#[derive(Args, Debug, Clone)]
pub struct StreamSeedArg {
    /// Seed of the random streams (a non-negative integer).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true, value_parser = parse_seed)]
    pub seed: u64,
}

/// `--seed` of `train` and `run`.
#[derive(Args, Debug, Clone)]
pub struct SeedArg {
    /// Seed (a non-negative integer).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true, value_parser = parse_seed)]
    pub seed: u64,
}

/// `--noise FILE|off`: the uncertainty in place of the scenario's own.
#[derive(Args, Debug, Clone, Default)]
pub struct NoiseArg {
    /// Uncertainty: a noise file (the scenario's `noise` section as RON, e.g.
    /// `scenarios/noise/moderate.ron`) or `off` (default: the scenario's own section).
    #[arg(long, value_name = "FILE|off")]
    pub noise: Option<String>,
}
