//! The thesis's robot trials (Tables 4.2 and 4.3) in simulation: start poses from a
//! trial file, each run once without noise (the simulator's verdict) and R times with
//! the scenario's noise (a success probability and a hold rate), beside what the thesis
//! recorded on the PR2.
//!
//! A trial file (`scenarios/trials/*.ron`) is RON: `task`, `thesis_center` (the test
//! region centre the thesis's poses lie around, m) and `trials`, each with `trial`
//! (its number), `x`, `y` (m, torso frame), `theta` (rad), `real` (the PR2 lifted the
//! object), `simulated` (the thesis's simulator called the final state a success) and an
//! optional `note`.

use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::learner::Sarsa;
use crate::run::eval::Evaluation;
use crate::scenario::{FieldError, NoiseSpec, Scenario, ScenarioError};
use crate::sim::components::Outcome;
use crate::sim::engine::{EpisodeRecord, PolicyKind};

/// One robot trial of the thesis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trial {
    /// Its number in the thesis's table.
    pub trial: u32,
    /// Object x, m (torso frame).
    pub x: f32,
    /// Object y, m.
    pub y: f32,
    /// Object orientation, rad.
    pub theta: f32,
    /// The PR2 lifted the object (the thesis's "Success (reality)").
    pub real: bool,
    /// The thesis's simulator called the final state a success.
    pub simulated: bool,
    /// What the thesis says of the trial.
    #[serde(default)]
    pub note: String,
}

/// A trial file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialFile {
    /// What the trials are.
    pub task: String,
    /// The test-region centre the thesis's poses lie around, m.
    pub thesis_center: [f32; 2],
    /// The trials.
    pub trials: Vec<Trial>,
}

impl TrialFile {
    /// Reads a trial file; errors name the file (and line:column for syntax).
    pub fn load(path: &Path) -> Result<TrialFile, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|error| ScenarioError::Io {
            file: path.to_path_buf(),
            error,
        })?;
        let f: TrialFile = ron::from_str(&text).map_err(|e| ScenarioError::Syntax {
            file: path.to_path_buf(),
            line: e.span.start.line,
            column: e.span.start.col,
            reason: e.code.to_string(),
        })?;
        let invalid = |field: String, reason: String| ScenarioError::Invalid {
            file: path.to_path_buf(),
            field,
            reason,
        };
        if f.trials.is_empty() || f.trials.len() > 1000 {
            return Err(invalid("trials".into(), "1 to 1000 trials".into()));
        }
        for (i, t) in f.trials.iter().enumerate() {
            if ![t.x, t.y, t.theta].iter().all(|v| v.is_finite()) {
                return Err(invalid(
                    format!("trials[{i}]"),
                    "x, y, theta must be finite".into(),
                ));
            }
        }
        if !f.thesis_center.iter().all(|v| v.is_finite()) {
            return Err(invalid("thesis_center".into(), "must be finite".into()));
        }
        Ok(f)
    }
}

/// The policy of a trial run.
#[derive(Debug, Clone)]
pub enum TrialPolicy {
    /// Action 0 always.
    Base,
    /// A learned policy, greedy.
    Learner(Arc<Sarsa>),
}

/// What a trial gave in simulation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialResult {
    /// The trial.
    pub trial: Trial,
    /// The start pose run (the trial's, moved with `relative`).
    pub start: [f32; 3],
    /// Why the pose could not be run (beyond reach, overlapping the robot), if so.
    pub refused: Option<String>,
    /// The episode without noise.
    pub nominal: Option<EpisodeRecord>,
    /// Share of the noisy repeats that reached the goal.
    pub success_probability: f64,
    /// Share of the noisy repeats whose goal held.
    pub hold_rate: f64,
    /// Mean ε of the noisy repeats' goals (`None` without goals).
    pub mean_epsilon: Option<f64>,
    /// Noisy repeats run.
    pub repeats: usize,
}

impl TrialResult {
    /// The simulator's verdict without noise: a goal.
    pub fn simulated(&self) -> Option<bool> {
        self.nominal.as_ref().map(|r| r.outcome == Outcome::Goal)
    }
}

/// Runs every trial of `file` on `sc`: once with the noise off, `repeats` times with
/// `noise` (env j of the noisy run is repeat j / T of trial j mod T, random stream
/// (seed, j)). With `relative`, each pose moves by the offset from the file's
/// `thesis_center` to the scenario's test-region centre.
#[allow(clippy::too_many_arguments)]
pub fn run_trials(
    sc: &Scenario,
    noise: &NoiseSpec,
    policy: &TrialPolicy,
    file: &TrialFile,
    repeats: usize,
    relative: bool,
    seed: u64,
    envs_per_world: usize,
    threads: usize,
) -> anyhow::Result<Vec<TrialResult>> {
    anyhow::ensure!(repeats >= 1, "repeats: at least 1");
    let shift = if relative {
        [
            sc.test_region.center[0] - file.thesis_center[0],
            sc.test_region.center[1] - file.thesis_center[1],
        ]
    } else {
        [0.0, 0.0]
    };
    let mut results: Vec<TrialResult> = file
        .trials
        .iter()
        .map(|t| {
            let start = [t.x + shift[0], t.y + shift[1], t.theta];
            TrialResult {
                trial: t.clone(),
                start,
                refused: sc.check_start_pose(start).err(),
                nominal: None,
                success_probability: 0.0,
                hold_rate: 0.0,
                mean_epsilon: None,
                repeats: 0,
            }
        })
        .collect();
    let runnable: Vec<usize> = (0..results.len())
        .filter(|&i| results[i].refused.is_none())
        .collect();
    if runnable.is_empty() {
        return Ok(results);
    }
    let starts: Vec<[f32; 3]> = runnable.iter().map(|&i| results[i].start).collect();
    let mut quiet = sc.clone();
    quiet.noise = NoiseSpec::default();
    let mut noisy = sc.clone();
    noisy.noise = noise.clone();
    noisy.validate().map_err(|FieldError { field, reason }| {
        anyhow::anyhow!("noise: field `{field}`: {reason}")
    })?;
    let run = |s: &Scenario, starts: Vec<[f32; 3]>| -> anyhow::Result<Vec<EpisodeRecord>> {
        Ok(match policy {
            TrialPolicy::Base => {
                Evaluation::new(s)
                    .starts(starts)
                    .seed(seed)
                    .envs_per_world(envs_per_world)
                    .threads(threads)
                    .run(PolicyKind::Base)?
                    .records
            }
            TrialPolicy::Learner(l) => {
                let mut r = Evaluation::new(s)
                    .starts(starts)
                    .seed(seed)
                    .envs_per_world(envs_per_world)
                    .threads(threads)
                    .learners(std::slice::from_ref(l))?
                    .records;
                r.remove(0)
            }
        })
    };
    let nominal = run(&quiet, starts.clone())?;
    let n = starts.len();
    let repeated: Vec<[f32; 3]> = starts.into_iter().cycle().take(n * repeats).collect();
    let noisy_records = run(&noisy, repeated)?;
    for (k, &i) in runnable.iter().enumerate() {
        let res = &mut results[i];
        res.nominal = Some(nominal[k].clone());
        let mine: Vec<&EpisodeRecord> = noisy_records
            .iter()
            .filter(|r| r.env as usize % n == k)
            .collect();
        let goals: Vec<&&EpisodeRecord> =
            mine.iter().filter(|r| r.outcome == Outcome::Goal).collect();
        let holds = goals
            .iter()
            .filter(|r| r.hold.is_some_and(|h| h.holds))
            .count();
        let eps: Vec<f64> = goals
            .iter()
            .filter_map(|r| r.epsilon)
            .map(f64::from)
            .collect();
        res.repeats = mine.len();
        res.success_probability = goals.len() as f64 / mine.len().max(1) as f64;
        res.hold_rate = holds as f64 / mine.len().max(1) as f64;
        res.mean_epsilon = (!eps.is_empty()).then(|| eps.iter().sum::<f64>() / eps.len() as f64);
    }
    Ok(results)
}
