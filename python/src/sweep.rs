//! Sweeps task by task (`wholearm.sweep`, `wholearm.tune`): one seed's training and the
//! base policy's evaluation as self-contained calls whose results are text (and a
//! policy file's bytes) that can cross processes and machines, and the sweep folder
//! written from those results by the code `wholearm sweep` writes it with.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use serde::{Deserialize, Serialize};
use wholearm::engine::EpisodeRecord;
use wholearm::eval::{evaluate_base, Summary};
use wholearm::learner::Sarsa;
use wholearm::scenario::Scenario;
use wholearm::train::{save_policy, train_seeds, Divergence, PassReport, TrainOptions, TrainRun};
use wholearm_lab::sweep::Sweep;

use crate::convert::{apply_overrides, scenario_arg, value_error};
use crate::learn::{check_threads, PyPolicy};

/// One seed's training run as a task result (everything of a [`TrainRun`] that
/// `wholearm sweep` writes, except the learner, which travels as policy-file bytes).
#[derive(Serialize, Deserialize)]
struct RunResult {
    /// The caller's key for this task (it names the settings the run was made with).
    key: String,
    seed: u64,
    episodes: Vec<(usize, EpisodeRecord)>,
    passes: Vec<PassReport>,
    records: Vec<EpisodeRecord>,
    summary: Summary,
    /// Where the learner diverged (no policy then).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    diverged: Option<Divergence>,
}

/// The base policy's evaluation as a task result.
#[derive(Serialize, Deserialize)]
struct BaseResult {
    key: String,
    summary: Summary,
    records: Vec<EpisodeRecord>,
}

fn json<T: Serialize>(v: &T) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| value_error(e.into()))
}

/// A learner as the bytes of its policy file (`save_policy`'s output, exactly).
fn policy_bytes(sc: &Scenario, learner: &Sarsa) -> anyhow::Result<Vec<u8>> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("policy.bin");
    save_policy(&path, sc, learner)?;
    Ok(std::fs::read(&path)?)
}

/// Trains `scenario` (a path or dict, already resolved) with one seed, exactly as one
/// seed of `wholearm sweep` (greedy evaluation every `eval_every` passes and after the
/// last; engines on `threads` threads, 0: every core). Returns the run as JSON text (with
/// `key` inside it) and the policy file's bytes (None when the learner diverged). Releases the GIL.
#[pyfunction]
#[pyo3(signature = (scenario, seed, eval_every, threads, key))]
pub fn sweep_train<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    seed: u64,
    eval_every: usize,
    threads: usize,
    key: String,
) -> PyResult<(String, Option<Bound<'py, PyBytes>>)> {
    let sc = scenario_arg(scenario)?;
    check_threads(threads)?;
    let (run, policy) = py
        .detach(|| -> anyhow::Result<_> {
            let opts = TrainOptions::new(eval_every, threads);
            let mut run = train_seeds(&sc, &[seed], &opts, &|_| {})?.remove(0);
            let learner = run
                .learner
                .take()
                .ok_or_else(|| anyhow::anyhow!("training kept no learner"))?;
            // A diverged learner has no policy; its figures still go back.
            let policy = match run.diverged {
                None => Some(policy_bytes(&sc, &learner)?),
                Some(_) => None,
            };
            Ok((run, policy))
        })
        .map_err(value_error)?;
    let result = RunResult {
        key,
        seed: run.seed,
        episodes: run.episodes,
        passes: run.passes,
        records: run.records,
        summary: run.summary,
        diverged: run.diverged,
    };
    Ok((json(&result)?, policy.map(|p| PyBytes::new(py, &p))))
}

/// Evaluates the base policy on `scenario` over the test points (`wholearm sweep`'s
/// `base/`); returns the result as JSON text with `key` inside it.
#[pyfunction]
#[pyo3(signature = (scenario, threads, key))]
pub fn sweep_base(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    threads: usize,
    key: String,
) -> PyResult<String> {
    let sc = scenario_arg(scenario)?;
    check_threads(threads)?;
    let (records, summary) = py
        .detach(|| evaluate_base(&sc, sc.test_region.rotation, threads))
        .map_err(value_error)?;
    json(&BaseResult {
        key,
        summary,
        records,
    })
}

/// The key inside a task result (`sweep_train`'s or `sweep_base`'s JSON text); a
/// `ValueError` for text that is not one.
#[pyfunction]
pub fn sweep_result_key(text: &str) -> PyResult<String> {
    #[derive(Deserialize)]
    struct Key {
        key: String,
    }
    serde_json::from_str::<Key>(text)
        .map(|k| k.key)
        .map_err(|e| PyValueError::new_err(format!("not a sweep task result: {e}")))
}

/// Writes a sweep folder from task results, as `wholearm sweep` writes it: `config.ron`,
/// `base/`, `seed-S/` (summary, episodes, curve, training episodes; the policy files are
/// the caller's), `sweep.csv`, `sweep_curve.csv`, `sweep.json` and the charts. `runs`
/// are `sweep_train` results in seed order. Returns the readable table and
/// `sweep.json`'s text.
#[pyfunction]
pub fn sweep_write(
    py: Python<'_>,
    out: PathBuf,
    scenario: &Bound<'_, PyAny>,
    base: &str,
    runs: Vec<String>,
) -> PyResult<(String, String)> {
    let sc = scenario_arg(scenario)?;
    let base: BaseResult = serde_json::from_str(base)
        .map_err(|e| PyValueError::new_err(format!("base result: {e}")))?;
    let runs = runs
        .iter()
        .enumerate()
        .map(|(i, text)| {
            let r: RunResult = serde_json::from_str(text)
                .map_err(|e| PyValueError::new_err(format!("run result {i}: {e}")))?;
            Ok(TrainRun {
                seed: r.seed,
                learner: None,
                episodes: r.episodes,
                passes: r.passes,
                records: r.records,
                summary: r.summary,
                rotated: Vec::new(),
                diverged: r.diverged,
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    if runs.is_empty() {
        return Err(PyValueError::new_err("a sweep needs at least one run"));
    }
    let sweep = Sweep {
        scenario: sc,
        runs,
        base: base.summary,
        base_records: base.records,
    };
    let summary = py.detach(|| sweep.write(&out)).map_err(value_error)?;
    Ok((summary.table(), json(&summary)?))
}

/// Training one pass at a time (`wholearm.tune`): each `train_pass` continues the run
/// exactly where the last one stopped, so N calls give the run `train(episodes=N)`
/// gives, pass for pass.
#[pyclass(module = "wholearm._core", name = "Trainer")]
pub struct PyTrainer {
    /// The scenario as given (overrides applied).
    scenario: Scenario,
    /// The same with one pass per training call.
    one_pass: Scenario,
    seed: u64,
    threads: usize,
    learner: Option<Sarsa>,
    passes: usize,
}

#[pymethods]
impl PyTrainer {
    /// `Trainer(scenario, overrides=None, seed=0, threads=0, init=None, first_pass=0)`:
    /// the scenario with the keyword overrides of `train`; `init` and `first_pass`
    /// continue a saved run (a policy saved after `first_pass` passes).
    #[new]
    #[pyo3(signature = (scenario, overrides = None, seed = 0, threads = 0, init = None, first_pass = 0))]
    fn new(
        scenario: &Bound<'_, PyAny>,
        overrides: Option<&Bound<'_, PyDict>>,
        seed: u64,
        threads: usize,
        init: Option<&Bound<'_, PyPolicy>>,
        first_pass: usize,
    ) -> PyResult<Self> {
        let sc = apply_overrides(&scenario_arg(scenario)?, overrides)?;
        check_threads(threads)?;
        let learner = match init {
            Some(p) => Some(p.get().learner_for(&sc, "init")?),
            None => None,
        };
        let mut one_pass = sc.clone();
        one_pass.learner.episodes = 1;
        // Each pass's evaluation is a point of the learning curve, which `train` does
        // not hold-test (only its last evaluation) unless its episodes depend on the
        // verdict (`hold.goal: Held`, `rewards.dropped`): the same here.
        if !sc.judges(false) {
            one_pass.hold.enabled = false;
        }
        Ok(PyTrainer {
            scenario: sc,
            one_pass,
            seed,
            threads,
            learner,
            passes: first_pass,
        })
    }

    /// Trains one more pass and evaluates the greedy policy over the test points;
    /// returns the pass's report as JSON text (`pass`, `episodes` of this pass,
    /// `train_success`, `train_return`, `train_secs` of this pass, `greedy`). Releases
    /// the GIL.
    fn train_pass(&mut self, py: Python<'_>) -> PyResult<String> {
        let opts = TrainOptions {
            init: self.learner.take(),
            first_pass: self.passes,
            ..TrainOptions::new(1, self.threads)
        };
        let (sc, seed) = (&self.one_pass, self.seed);
        let mut run = py
            .detach(|| train_seeds(sc, &[seed], &opts, &|_| {}))
            .map_err(value_error)?
            .remove(0);
        self.learner = run.learner.take();
        self.passes += 1;
        let report = run
            .passes
            .pop()
            .ok_or_else(|| PyValueError::new_err("a pass made no report"))?;
        json(&report)
    }

    /// Passes trained so far (with `first_pass`).
    #[getter]
    fn passes(&self) -> usize {
        self.passes
    }

    /// The policy as trained so far (a copy); `None` before the first pass of a fresh
    /// run.
    fn policy(&self) -> Option<PyPolicy> {
        self.learner
            .as_ref()
            .map(|l| PyPolicy::new(l.clone(), self.scenario.clone(), self.label()))
    }

    /// The scenario trained on (overrides applied), RON text.
    fn config(&self) -> String {
        self.scenario.to_ron_string()
    }

    /// The scenario trained on (overrides applied), JSON text.
    fn scenario_json(&self) -> PyResult<String> {
        json(&self.scenario)
    }
}

impl PyTrainer {
    fn label(&self) -> String {
        format!("sarsa-{}", self.scenario.learner.case.name())
    }
}
