//! The runs behind every figure: the thesis's problem and learner, the tile grids of
//! Table 4.1, and the groups of seeds trained per (configuration, case, n).

use std::path::Path;

use wholearm::eval::Summary;
use wholearm::learner::{Epsilon, FeatureKind, TraceKind};
use wholearm::scenario::{Scenario, TimeoutMode, TrainingCase};
use wholearm::train::{train_seeds, PassReport, TrainOptions, TrainRun};

use super::{ThesisConfig, ROTATIONS};

/// What each pass of training reports to (a progress bar).
pub(super) type OnPass<'a> = &'a (dyn Fn(&PassReport) + Sync);

/// Which learner configuration a group of runs used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Config {
    /// The thesis's algorithm (Figure 2-4).
    Thesis,
    /// The scenario's own `train` defaults.
    Wholearm,
}

impl Config {
    /// The configuration's name in the CSV files.
    pub(super) fn name(self) -> &'static str {
        match self {
            Config::Thesis => "thesis",
            Config::Wholearm => "wholearm",
        }
    }
}

/// One evaluated pass over every seed: pass, successes, returns, cumulative train secs.
pub(super) type CurvePoint = (usize, Vec<f64>, Vec<f64>, Vec<f64>);

/// The runs of one (configuration, case, n) over every seed.
pub(super) struct Group {
    /// The learner configuration.
    pub(super) config: Config,
    /// The training case.
    pub(super) case: TrainingCase,
    /// Grid divisions per state dimension.
    pub(super) n: usize,
    /// Offset tilings.
    pub(super) tilings: usize,
    /// One run per seed, in seed order.
    pub(super) runs: Vec<TrainRun>,
}

impl Group {
    /// The group's name in the figures and `rotations.csv`.
    pub(super) fn label(&self) -> String {
        match self.config {
            Config::Thesis => format!("thesis {} n={}", self.case.name(), self.n),
            Config::Wholearm => format!(
                "wholearm {} n={}×{}",
                self.case.name(),
                self.n,
                self.tilings
            ),
        }
    }
    /// Every seed's success rate after the last pass.
    pub(super) fn final_success(&self) -> Vec<f64> {
        self.runs.iter().map(|r| r.summary.success_rate).collect()
    }
    /// Every seed's mean return after the last pass.
    pub(super) fn final_return(&self) -> Vec<f64> {
        self.runs.iter().map(|r| r.summary.mean_return).collect()
    }
    /// Per evaluated pass: (pass, successes over seeds, returns, cumulative train secs).
    pub(super) fn curve(&self) -> Vec<CurvePoint> {
        let Some(first) = self.runs.first() else {
            return Vec::new();
        };
        (0..first.passes.len())
            .filter(|&p| self.runs.iter().all(|r| r.passes[p].greedy.is_some()))
            .map(|p| {
                let g = |f: &dyn Fn(&Summary) -> f64| -> Vec<f64> {
                    self.runs
                        .iter()
                        .filter_map(|r| r.passes[p].greedy.as_ref().map(f))
                        .collect()
                };
                (
                    first.passes[p].pass,
                    g(&|s| s.success_rate),
                    g(&|s| s.mean_return),
                    self.runs.iter().map(|r| r.passes[p].train_secs).collect(),
                )
            })
            .collect()
    }
}

/// The thesis's problem and learner (§3.2, Figure 2-4): its reward table (Eq. 3.1: no ε
/// bonus, −0.25 and −0.5 for two and one contacts), a time-out is a −100 failure state,
/// accumulating traces, ε = 1/t, the Dabney–Barto step size from α = 1, no prior for the
/// base action, whatever the scenario's `train` defaults are.
pub(super) fn thesis_problem(mut sc: Scenario) -> Scenario {
    sc.rewards = wholearm::scenario::RewardSpec::default();
    sc.control.timeout = TimeoutMode::Failure;
    sc.learner.alpha = 1.0;
    sc.learner.adaptive_step = true;
    sc.learner.traces = TraceKind::Accumulating;
    sc.learner.epsilon = Epsilon::InverseT;
    sc.learner.default_prior = 0.0;
    sc.learner.features = FeatureKind::Tiles;
    sc.learner.tilings = 1;
    sc.learner.hash_size = None;
    // The thesis's learner is sequential: one env, its episodes one after another.
    sc.learner.envs = 1;
    sc
}

/// Grid sizes of Table 4.1.
pub(super) fn table_grids(sc: &Scenario) -> Vec<usize> {
    if sc.state_dim() > 6 {
        vec![2, 3, 4, 5]
    } else {
        vec![2, 3, 4, 5, 6]
    }
}

/// Loads a scenario with the experiment's test-grid override, the hold test off: the
/// experiment reports what the thesis did (success, failure modes, return), and the
/// hold test of every goal of its final evaluations (13–15 ms each) cost 49 s of the
/// 20-seed run's 1504 s for figures no table shows (`eval` and `trials` report
/// holding).
pub(super) fn load(path: &Path, cfg: &ThesisConfig) -> anyhow::Result<Scenario> {
    let mut sc = Scenario::load(path)?;
    if let Some(g) = cfg.test_grid {
        sc.test_region.grid = g;
    }
    sc.hold.enabled = false;
    Ok(sc)
}

/// The grid whose runs draw the maps and the rotated test: the scenario's own n.
pub(super) fn map_grid(sc: &Scenario, grids: &[usize]) -> usize {
    if grids.contains(&sc.learner.tiles) {
        sc.learner.tiles
    } else {
        grids[grids.len() / 2]
    }
}

/// Trains every thesis-configuration group of one scenario (the wholearm group is
/// [`train_wholearm`]).
pub(super) fn train_groups(
    sc: &Scenario,
    grids: &[usize],
    cfg: &ThesisConfig,
    on_pass: OnPass<'_>,
) -> anyhow::Result<Vec<Group>> {
    let seeds: Vec<u64> = (0..cfg.seeds).collect();
    let map_n = map_grid(sc, grids);
    let mut groups = Vec::new();
    for case in [TrainingCase::Single, TrainingCase::Multiple] {
        for &n in grids {
            let mut s = thesis_problem(sc.clone());
            s.learner.tiles = n;
            s.learner.case = case;
            s.learner.episodes = cfg.passes as usize;
            let mut opts = TrainOptions::new(1, cfg.threads);
            opts.envs_per_world = cfg.envs_per_world;
            opts.keep_learner = false;
            if case == TrainingCase::Multiple && n == map_n {
                opts.rotations = ROTATIONS[1..].to_vec();
            }
            let runs = train_seeds(&s, &seeds, &opts, on_pass)?;
            groups.push(Group {
                config: Config::Thesis,
                case,
                n,
                tilings: 1,
                runs,
            });
        }
    }
    Ok(groups)
}

/// The scenario's own `train` defaults over every seed, with the rotated tests.
pub(super) fn train_wholearm(
    sc: &Scenario,
    cfg: &ThesisConfig,
    on_pass: OnPass<'_>,
) -> anyhow::Result<Group> {
    let seeds: Vec<u64> = (0..cfg.seeds).collect();
    let mut s = sc.clone();
    if let Some(p) = cfg.wholearm_passes {
        s.learner.episodes = p;
    }
    let mut opts = TrainOptions::new((s.learner.episodes / 10).max(1), cfg.threads);
    opts.envs_per_world = cfg.envs_per_world;
    opts.keep_learner = false;
    opts.rotations = ROTATIONS[1..].to_vec();
    let runs = train_seeds(&s, &seeds, &opts, on_pass)?;
    Ok(Group {
        config: Config::Wholearm,
        case: s.learner.case,
        n: s.learner.tiles,
        tilings: s.learner.tilings,
        runs,
    })
}

/// The long rectangle's groups, for the rotated test only: the thesis multiple case at
/// the scenario's n, and the scenario's defaults.
pub(super) fn train_long_rectangle(
    sc: &Scenario,
    cfg: &ThesisConfig,
    on_pass: OnPass<'_>,
) -> anyhow::Result<Vec<Group>> {
    let n = sc.learner.tiles;
    let mut s = thesis_problem(sc.clone());
    s.learner.tiles = n;
    s.learner.case = TrainingCase::Multiple;
    s.learner.episodes = cfg.passes as usize;
    let mut opts = TrainOptions::new(0, cfg.threads);
    opts.envs_per_world = cfg.envs_per_world;
    opts.keep_learner = false;
    opts.rotations = ROTATIONS[1..].to_vec();
    let seeds: Vec<u64> = (0..cfg.seeds).collect();
    let runs = train_seeds(&s, &seeds, &opts, on_pass)?;
    Ok(vec![
        Group {
            config: Config::Thesis,
            case: TrainingCase::Multiple,
            n,
            tilings: 1,
            runs,
        },
        train_wholearm(sc, cfg, on_pass)?,
    ])
}
