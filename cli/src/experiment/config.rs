//! The experiment's settings and the command line that reproduces them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Settings of the thesis experiment.
#[derive(Debug, Clone)]
pub struct ThesisConfig {
    /// Dual-arm scenario file.
    pub dual: PathBuf,
    /// Single-arm scenario file.
    pub single: PathBuf,
    /// Scenario of the extra rotated test (the long rectangle: a square's π/2 is its 0).
    pub long_rectangle: PathBuf,
    /// Seeds per configuration (0..seeds).
    pub seeds: u64,
    /// Passes (episode counts 1..=passes) of the thesis configuration.
    pub passes: u32,
    /// Passes of the wholearm configuration (default: the scenario's `learner.episodes`).
    pub wholearm_passes: Option<usize>,
    /// Tile grids of the thesis configuration (default: every n of Table 4.1).
    pub grids: Option<Vec<usize>>,
    /// Test grid points per side (default: the scenario's; smaller for quick runs).
    pub test_grid: Option<usize>,
    /// Output folder.
    pub out: PathBuf,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Most envs per physics world ([`wholearm::train::TrainOptions::envs_per_world`]).
    pub envs_per_world: usize,
}

impl ThesisConfig {
    /// The defaults: bundled scenarios, 20 seeds, 10 passes, every grid, `runs/thesis/`.
    pub fn new() -> ThesisConfig {
        ThesisConfig {
            dual: PathBuf::from("scenarios/dual_arm_large_box.ron"),
            single: PathBuf::from("scenarios/single_arm_small_box.ron"),
            long_rectangle: PathBuf::from("scenarios/dual_arm_long_rectangle.ron"),
            seeds: 20,
            passes: 10,
            wholearm_passes: None,
            grids: None,
            test_grid: None,
            out: default_out(),
            threads: 0,
            envs_per_world: wholearm::engine::EXACT_ENVS_PER_WORLD,
        }
    }

    /// The command line that reproduces this configuration, every option written out.
    pub fn command(&self) -> String {
        let mut c = format!(
            "wholearm experiment thesis --seeds {} --passes {} --dual {} --single {} --long-rectangle {} --out {}",
            self.seeds,
            self.passes,
            self.dual.display(),
            self.single.display(),
            self.long_rectangle.display(),
            self.out.display()
        );
        if let Some(p) = self.wholearm_passes {
            write!(c, " --wholearm-passes {p}").ok();
        }
        if let Some(g) = &self.grids {
            let g: Vec<String> = g.iter().map(|n| n.to_string()).collect();
            write!(c, " --grids {}", g.join(",")).ok();
        }
        if let Some(g) = self.test_grid {
            write!(c, " --test-grid {g}").ok();
        }
        if self.envs_per_world != wholearm::engine::EXACT_ENVS_PER_WORLD {
            write!(c, " --envs-per-world {}", self.envs_per_world).ok();
        }
        c
    }
}

impl Default for ThesisConfig {
    fn default() -> Self {
        Self::new()
    }
}

/// Where the default report goes.
pub fn default_out() -> PathBuf {
    Path::new("runs").join("thesis")
}
