//! `wholearm trials` over a sweep: the policies of a folder (`seed-N/policy.bin` of
//! `sweep`, or the one `policy.bin` of `train`), and the trials of every seed's policy
//! summarised per trial and per seed with mean ± 95 % CI over seeds.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;

use wholearm::components::Outcome;
use wholearm::scenario::limits::MAX_SEEDS;
use wholearm::trials::TrialResult;
use wholearm_cli::stats::Estimate;

/// What a `--policy` folder holds.
#[derive(Debug, Clone, PartialEq)]
pub enum FolderPolicies {
    /// `policy.bin` directly (a `train` folder): that one file.
    One(PathBuf),
    /// `seed-N/policy.bin` (a `sweep` folder), in increasing seed order.
    Seeds(Vec<(u64, PathBuf)>),
}

/// The seed of a `seed-N` folder name (N in the form `sweep` writes it: no sign, no
/// leading zeros), if it is one.
fn seed_of(name: &str) -> Option<u64> {
    let n = name.strip_prefix("seed-")?;
    let seed: u64 = n
        .bytes()
        .all(|b| b.is_ascii_digit())
        .then(|| n.parse().ok())??;
    (seed.to_string() == n).then_some(seed)
}

/// The `seed-N` folders of `dir`, in increasing seed order; errors name `dir`.
fn seed_folders(dir: &Path) -> anyhow::Result<Vec<(u64, PathBuf)>> {
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("--policy {}: cannot list the folder", dir.display()))?;
    let mut seeds = Vec::new();
    for entry in entries {
        let entry =
            entry.with_context(|| format!("--policy {}: cannot list the folder", dir.display()))?;
        let path = entry.path();
        if let Some(seed) = entry.file_name().to_str().and_then(seed_of) {
            if path.is_dir() {
                seeds.push((seed, path));
            }
        }
    }
    seeds.sort_by_key(|&(s, _)| s);
    Ok(seeds)
}

/// The policies of the folder `dir` (`--policy DIR`): its `policy.bin` (what `train`
/// writes), or every `seed-N/policy.bin` (what `sweep` writes) in seed order. A folder
/// with neither, with both, or with a `seed-N` folder missing its policy is refused with
/// an error naming it.
pub fn folder_policies(dir: &Path) -> anyhow::Result<FolderPolicies> {
    let d = dir.display();
    let one = dir.join("policy.bin");
    let seeds = seed_folders(dir)?;
    if one.is_file() {
        anyhow::ensure!(
            seeds.is_empty(),
            "--policy {d}: holds both policy.bin (a train run) and seed-N folders (a sweep): \
             pass {} or move one away",
            one.display()
        );
        return Ok(FolderPolicies::One(one));
    }
    if seeds.is_empty() {
        // A `sweep --timeout both` folder keeps its sweeps one level down.
        let mut inner: Vec<String> = std::fs::read_dir(dir)
            .map(|entries| {
                entries
                    .flatten()
                    .map(|e| e.path())
                    .filter(|p| {
                        p.join("policy.bin").is_file()
                            || seed_folders(p).is_ok_and(|s| !s.is_empty())
                    })
                    .map(|p| p.display().to_string())
                    .collect()
            })
            .unwrap_or_default();
        inner.sort();
        let hint = if inner.is_empty() {
            String::new()
        } else {
            format!("; these folders inside it do: {}", inner.join(", "))
        };
        anyhow::bail!(
            "--policy {d}: the folder holds no policy (expected policy.bin, as `train` \
             writes, or seed-N/policy.bin folders, as `sweep` writes){hint}"
        );
    }
    anyhow::ensure!(
        seeds.len() <= MAX_SEEDS,
        "--policy {d}: {} seed folders, at most {MAX_SEEDS} (MAX_SEEDS)",
        seeds.len()
    );
    let mut files = Vec::with_capacity(seeds.len());
    for (seed, folder) in seeds {
        let file = folder.join("policy.bin");
        anyhow::ensure!(
            file.is_file(),
            "--policy {d}: {} has no policy.bin (an unfinished sweep?)",
            folder.display()
        );
        files.push((seed, file));
    }
    Ok(FolderPolicies::Seeds(files))
}

/// The trials of one seed's policy.
#[derive(Debug, Clone)]
pub struct SeedRun {
    /// The policy's seed (its `seed-N` folder).
    pub seed: u64,
    /// `run_trials` of that policy.
    pub results: Vec<TrialResult>,
}

/// The noiseless episode reached the goal.
fn nominal_goal(r: &TrialResult) -> bool {
    r.nominal
        .as_ref()
        .is_some_and(|n| n.outcome == Outcome::Goal)
}

/// The noiseless episode reached a goal whose grasp passed the hold test.
fn nominal_held(r: &TrialResult) -> bool {
    r.nominal
        .as_ref()
        .is_some_and(|n| n.outcome == Outcome::Goal && n.hold.is_some_and(|h| h.holds))
}

/// One trial over every seed's policy (a row of `trials_seeds.csv`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedsTrial {
    /// Its number in the thesis's table.
    pub trial: u32,
    /// Start pose run: x, m.
    pub x: f32,
    /// Start pose run: y, m.
    pub y: f32,
    /// Start pose run: orientation, rad.
    pub theta: f32,
    /// Why the pose could not be run, if so (the same for every seed).
    pub refused: Option<String>,
    /// Policies (seeds) run.
    pub seeds: usize,
    /// Seeds whose noiseless episode is a goal.
    pub nominal_goals: usize,
    /// Seeds whose noiseless goal passes the hold test.
    pub nominal_held: usize,
    /// Success probability with noise over seeds (`None` if refused).
    pub p_goal: Option<Estimate>,
    /// Hold rate with noise over seeds (`None` if refused).
    pub hold_rate: Option<Estimate>,
    /// The thesis's simulator called it a success.
    pub thesis_simulated: bool,
    /// The PR2 lifted the object.
    pub thesis_real: bool,
}

/// One seed's policy over every runnable trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedTotal {
    /// The policy's seed.
    pub seed: u64,
    /// Trials run (not refused).
    pub runnable: usize,
    /// Runnable trials whose noiseless episode is a goal.
    pub nominal_goals: usize,
    /// Runnable trials whose noiseless goal holds.
    pub nominal_held: usize,
    /// Mean success probability with noise over the runnable trials (`None` without).
    pub p_goal: Option<f64>,
    /// Mean hold rate with noise over the runnable trials (`None` without).
    pub hold_rate: Option<f64>,
    /// Share of the runnable trials where "noiseless goal that holds" equals "the PR2
    /// lifted" (`None` without runnable trials).
    pub pr2_agreement: Option<f64>,
}

/// The trials of every seed's policy (`trials_seeds.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedsSummary {
    /// What the trials are.
    pub task: String,
    /// The `--policy` folder.
    pub policy: String,
    /// Noisy repeats per trial and seed.
    pub repeats: usize,
    /// Seed of the random streams (the same draws for every policy).
    pub stream_seed: u64,
    /// The poses were moved to the scenario's test region (`--relative`).
    pub relative: bool,
    /// The policies' seeds, in order.
    pub seeds: Vec<u64>,
    /// One entry per trial.
    pub trials: Vec<SeedsTrial>,
    /// One entry per seed.
    pub per_seed: Vec<SeedTotal>,
    /// Mean P(goal) over runnable trials, over seeds (`None` if no trial ran).
    pub p_goal: Option<Estimate>,
    /// Mean hold rate over runnable trials, over seeds.
    pub hold_rate: Option<Estimate>,
    /// PR2 agreement over seeds.
    pub pr2_agreement: Option<Estimate>,
    /// Trials the thesis's simulator called a success.
    pub thesis_simulated: usize,
    /// Trials the PR2 lifted.
    pub thesis_real: usize,
}

/// `Some(Estimate::of(values))`, `None` for no values.
fn estimate(values: &[f64]) -> Option<Estimate> {
    (!values.is_empty()).then(|| Estimate::of(values))
}

impl SeedsSummary {
    /// Summarises `runs` (one per seed, each over the same trial file).
    pub fn of(
        task: &str,
        policy: &str,
        repeats: usize,
        stream_seed: u64,
        relative: bool,
        runs: &[SeedRun],
    ) -> anyhow::Result<SeedsSummary> {
        let first = runs.first().context("no policies to summarise")?;
        for r in runs {
            anyhow::ensure!(
                r.results.len() == first.results.len()
                    && r.results
                        .iter()
                        .zip(&first.results)
                        .all(|(a, b)| a.trial == b.trial),
                "seed {}: not the trials of seed {}",
                r.seed,
                first.seed
            );
        }
        let trials: Vec<SeedsTrial> = first
            .results
            .iter()
            .enumerate()
            .map(|(i, r0)| {
                let all: Vec<&TrialResult> = runs.iter().map(|r| &r.results[i]).collect();
                let refused = r0.refused.clone();
                let ran = refused.is_none();
                let p: Vec<f64> = all.iter().map(|r| r.success_probability).collect();
                let h: Vec<f64> = all.iter().map(|r| r.hold_rate).collect();
                SeedsTrial {
                    trial: r0.trial.trial,
                    x: r0.start[0],
                    y: r0.start[1],
                    theta: r0.start[2],
                    seeds: runs.len(),
                    nominal_goals: all.iter().filter(|r| nominal_goal(r)).count(),
                    nominal_held: all.iter().filter(|r| nominal_held(r)).count(),
                    p_goal: ran.then(|| Estimate::of(&p)),
                    hold_rate: ran.then(|| Estimate::of(&h)),
                    thesis_simulated: r0.trial.simulated,
                    thesis_real: r0.trial.real,
                    refused,
                }
            })
            .collect();
        let per_seed: Vec<SeedTotal> = runs
            .iter()
            .map(|run| {
                let ran: Vec<&TrialResult> = run
                    .results
                    .iter()
                    .filter(|r| r.refused.is_none() && r.nominal.is_some())
                    .collect();
                let n = ran.len();
                let mean = |f: &dyn Fn(&TrialResult) -> f64| {
                    (n > 0).then(|| ran.iter().map(|r| f(r)).sum::<f64>() / n as f64)
                };
                SeedTotal {
                    seed: run.seed,
                    runnable: n,
                    nominal_goals: ran.iter().filter(|r| nominal_goal(r)).count(),
                    nominal_held: ran.iter().filter(|r| nominal_held(r)).count(),
                    p_goal: mean(&|r| r.success_probability),
                    hold_rate: mean(&|r| r.hold_rate),
                    pr2_agreement: mean(&|r| f64::from(u8::from(nominal_held(r) == r.trial.real))),
                }
            })
            .collect();
        let over_seeds = |f: fn(&SeedTotal) -> Option<f64>| {
            estimate(&per_seed.iter().filter_map(f).collect::<Vec<f64>>())
        };
        Ok(SeedsSummary {
            task: task.to_string(),
            policy: policy.to_string(),
            repeats,
            stream_seed,
            relative,
            seeds: runs.iter().map(|r| r.seed).collect(),
            p_goal: over_seeds(|s| s.p_goal),
            hold_rate: over_seeds(|s| s.hold_rate),
            pr2_agreement: over_seeds(|s| s.pr2_agreement),
            thesis_simulated: trials.iter().filter(|t| t.thesis_simulated).count(),
            thesis_real: trials.iter().filter(|t| t.thesis_real).count(),
            trials,
            per_seed,
        })
    }

    /// `trials_seeds.csv`: one row per trial.
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "trial,x,y,theta,refused,seeds,nominal_goals,nominal_held,p_goal_mean,p_goal_ci95,p_goal_min,hold_mean,hold_ci95,hold_min,thesis_simulated,thesis_real\n",
        );
        let cols = |e: &Option<Estimate>| {
            e.map_or(",,".to_string(), |e| {
                format!("{:.4},{:.4},{:.4}", e.mean, e.ci95, e.min)
            })
        };
        for t in &self.trials {
            s.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{},{}\n",
                t.trial,
                t.x,
                t.y,
                t.theta,
                t.refused.as_deref().unwrap_or("").replace(',', ";"),
                t.seeds,
                t.nominal_goals,
                t.nominal_held,
                cols(&t.p_goal),
                cols(&t.hold_rate),
                t.thesis_simulated,
                t.thesis_real
            ));
        }
        s
    }

    /// The thesis's table with every seed's simulation beside it: noiseless goals and
    /// held goals as "k/n seeds", P(goal) and hold rate as mean ± 95 % CI over seeds,
    /// then one total line per seed and the mean ± CI over seeds.
    pub fn table(&self) -> String {
        let pm = |e: &Option<Estimate>| e.map_or("-".to_string(), |e| e.pm(2));
        let f2 = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        let row = |label: &str, goals: &str, held: &str, p: &str, h: &str, right: &str| {
            format!("{label:<31}  {goals:<15}  {held:<12}  {p:>13}  {h:>13}  | {right}\n")
        };
        let n = self.seeds.len();
        let total = self.trials.len();
        let mut s = row(
            "trial  start (m, m, rad)",
            "goal, no noise",
            "goal held",
            "P(goal) noise",
            "hold rate",
            "thesis sim   PR2 lifted",
        );
        for t in &self.trials {
            let (goals, held) = match &t.refused {
                Some(_) => ("refused".to_string(), "-".to_string()),
                None => (
                    format!("{}/{} seeds", t.nominal_goals, t.seeds),
                    format!("{}/{} seeds", t.nominal_held, t.seeds),
                ),
            };
            s.push_str(&row(
                &format!(
                    "{:>5}  ({:>6.3}, {:>6.3}, {:>5.3})",
                    t.trial, t.x, t.y, t.theta
                ),
                &goals,
                &held,
                &pm(&t.p_goal),
                &pm(&t.hold_rate),
                &format!(
                    "{:<10}   {}",
                    super::yes(t.thesis_simulated),
                    super::yes(t.thesis_real)
                ),
            ));
        }
        for p in &self.per_seed {
            s.push_str(&row(
                &format!("seed {}: {} run of {total}", p.seed, p.runnable),
                &format!("{}/{} trials", p.nominal_goals, p.runnable),
                &format!("{}/{} trials", p.nominal_held, p.runnable),
                &f2(p.p_goal),
                &f2(p.hold_rate),
                &format!("PR2 agreement {}", f2(p.pr2_agreement)),
            ));
        }
        let counts = |f: fn(&SeedTotal) -> usize| {
            let v: Vec<f64> = self.per_seed.iter().map(|p| f(p) as f64).collect();
            Estimate::of(&v).pm(1)
        };
        s.push_str(&row(
            &format!("mean ± 95 % CI over {n} seeds"),
            &counts(|p| p.nominal_goals),
            &counts(|p| p.nominal_held),
            &pm(&self.p_goal),
            &pm(&self.hold_rate),
            &format!("PR2 agreement {}", pm(&self.pr2_agreement)),
        ));
        s.push_str(&row(
            &format!("thesis, of {total} trials"),
            "",
            "",
            "",
            "",
            &format!("{:<10}   {}", self.thesis_simulated, self.thesis_real),
        ));
        s.push_str(
            "PR2 agreement: the share of a seed's trials run where its noiseless goal holds exactly when the PR2 lifted",
        );
        s
    }
}
