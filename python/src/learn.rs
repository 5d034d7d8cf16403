//! Training, evaluation and greedy policies: `wholearm._core.train`, `evaluate` and
//! `Policy`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use wholearm::components::touchers_name;
use wholearm::engine::{EpisodeRecord, PolicyKind};
use wholearm::eval::{evaluate_base, Evaluation, Summary};
use wholearm::learner::Sarsa;
use wholearm::scenario::Scenario;
use wholearm::train::{load_policy, save_policy, train_seeds, TrainOptions};

use crate::convert::{
    apply_overrides, existing_file, outcome_code, scenario_arg, scenario_error, value_error,
};

/// A learned policy: greedy actions of a trained SARSA(λ) learner.
#[pyclass(module = "wholearm._core", name = "Policy", frozen)]
pub struct PyPolicy {
    learner: Arc<Sarsa>,
    scenario: Scenario,
    name: String,
}

#[pymethods]
impl PyPolicy {
    /// Reads a policy file (`policy.bin`, as `wholearm train` writes it) and checks it
    /// fits `scenario`; without `scenario`, the `config.ron` beside the file (which
    /// `train` writes) is used.
    #[staticmethod]
    #[pyo3(signature = (path, scenario = None))]
    fn load(py: Python<'_>, path: PathBuf, scenario: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        existing_file(&path, "policy")?;
        let sc = match scenario {
            Some(s) => scenario_arg(s)?,
            None => {
                let config = path.with_file_name("config.ron");
                if !config.is_file() {
                    return Err(PyValueError::new_err(format!(
                        "{}: no scenario given and no config.ron beside the policy: pass scenario=",
                        path.display()
                    )));
                }
                Scenario::load(&config).map_err(scenario_error)?
            }
        };
        let learner = py.detach(|| load_policy(&path, &sc)).map_err(value_error)?;
        let name = path
            .parent()
            .and_then(Path::file_name)
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "learned".into());
        Ok(PyPolicy {
            learner: Arc::new(learner),
            scenario: sc,
            name,
        })
    }

    /// Writes the policy file (the format `wholearm eval` and `Policy.load` read).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        save_policy(&path, &self.scenario, &self.learner).map_err(value_error)
    }

    /// Greedy actions of a batch of observations (`n × obs_dim` float32): int64, n.
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let (n, d) = self.shape(&obs)?;
        let x = obs
            .as_slice()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let learner = &self.learner;
        let out = py.detach(|| {
            let mut phi = learner.new_phi();
            (0..n)
                .map(|i| {
                    learner.features().encode(&x[i * d..(i + 1) * d], &mut phi);
                    learner.greedy(&phi) as i64
                })
                .collect::<Vec<i64>>()
        });
        Ok(PyArray1::from_vec(py, out))
    }

    /// Action values of a batch of observations: float32, `n × num_actions`.
    fn q_values<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (n, d) = self.shape(&obs)?;
        let x = obs
            .as_slice()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let a = self.learner.n_actions();
        let out = PyArray2::<f32>::zeros(py, [n, a], false);
        {
            let mut w = out.readwrite();
            let q = w
                .as_slice_mut()
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            let mut phi = self.learner.new_phi();
            for i in 0..n {
                self.learner
                    .features()
                    .encode(&x[i * d..(i + 1) * d], &mut phi);
                self.learner.q_all(&phi, &mut q[i * a..(i + 1) * a]);
            }
        }
        Ok(out)
    }

    /// Length of an observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.scenario.state_dim()
    }

    /// Number of actions.
    #[getter]
    fn num_actions(&self) -> usize {
        self.learner.n_actions()
    }

    /// The policy's label in summaries (its folder's name, or `sarsa-<case>`).
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// Name of the scenario the policy is for.
    #[getter]
    fn scenario_name(&self) -> &str {
        &self.scenario.name
    }

    /// The scenario the policy is for, as JSON text.
    fn scenario_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.scenario).map_err(|e| value_error(e.into()))
    }
}

impl PyPolicy {
    /// A policy of `learner` for `scenario`, labelled `name`.
    pub fn new(learner: Sarsa, scenario: Scenario, name: String) -> PyPolicy {
        PyPolicy {
            learner: Arc::new(learner),
            scenario,
            name,
        }
    }

    /// Whether the policy fits `sc` (state dimension, feature bounds, actions).
    fn fits(&self, sc: &Scenario) -> bool {
        self.scenario.state_dim() == sc.state_dim()
            && self.scenario.state_bounds() == sc.state_bounds()
            && self.learner.n_actions() == sc.action_count()
    }

    /// A copy of the learner to continue training on `sc`; a `ValueError` naming
    /// `what` when it does not fit.
    pub fn learner_for(&self, sc: &Scenario, what: &str) -> PyResult<Sarsa> {
        if !self.fits(sc) {
            return Err(PyValueError::new_err(format!(
                "{what}: the policy for `{}` does not fit scenario `{}`",
                self.scenario.name, sc.name
            )));
        }
        Ok(Sarsa::clone(&self.learner))
    }

    fn shape(&self, obs: &PyReadonlyArray2<'_, f32>) -> PyResult<(usize, usize)> {
        let s = obs.shape();
        let d = self.scenario.state_dim();
        if s[1] != d {
            return Err(PyValueError::new_err(format!(
                "obs: expected observations of length {d} (scenario `{}`), got shape ({}, {})",
                self.scenario.name, s[0], s[1]
            )));
        }
        Ok((s[0], d))
    }
}

/// Episode records as columns (numpy arrays keyed by the `episodes.csv` header).
fn columns<'py>(py: Python<'py>, records: &[EpisodeRecord]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&EpisodeRecord) -> f32| records.iter().map(f).collect::<Vec<f32>>();
    d.set_item(
        "point",
        PyArray1::from_vec(py, records.iter().map(|r| r.env as i32).collect()),
    )?;
    d.set_item(
        "episode",
        PyArray1::from_vec(py, records.iter().map(|r| r.episode as i32).collect()),
    )?;
    d.set_item("start_x", PyArray1::from_vec(py, col(&|r| r.start[0])))?;
    d.set_item("start_y", PyArray1::from_vec(py, col(&|r| r.start[1])))?;
    d.set_item("start_theta", PyArray1::from_vec(py, col(&|r| r.start[2])))?;
    d.set_item(
        "outcome",
        PyArray1::from_vec(
            py,
            records
                .iter()
                .map(|r| outcome_code(Some(r.outcome)))
                .collect(),
        ),
    )?;
    d.set_item("return", PyArray1::from_vec(py, col(&|r| r.ret)))?;
    d.set_item(
        "steps",
        PyArray1::from_vec(py, records.iter().map(|r| r.steps as i32).collect()),
    )?;
    d.set_item("final_x", PyArray1::from_vec(py, col(&|r| r.final_pose[0])))?;
    d.set_item("final_y", PyArray1::from_vec(py, col(&|r| r.final_pose[1])))?;
    d.set_item(
        "final_theta",
        PyArray1::from_vec(py, col(&|r| r.final_pose[2])),
    )?;
    d.set_item(
        "touchers",
        records
            .iter()
            .map(|r| touchers_name(r.touchers))
            .collect::<Vec<String>>(),
    )?;
    d.set_item(
        "epsilon",
        PyArray1::from_vec(py, col(&|r| r.epsilon.unwrap_or(f32::NAN))),
    )?;
    d.set_item(
        "holds",
        PyArray1::from_vec(
            py,
            records
                .iter()
                .map(|r| r.hold.map_or(-1i8, |h| h.holds as i8))
                .collect(),
        ),
    )?;
    d.set_item(
        "hold_displacement",
        PyArray1::from_vec(py, col(&|r| r.hold.map_or(f32::NAN, |h| h.displacement))),
    )?;
    d.set_item(
        "hold_rotation",
        PyArray1::from_vec(py, col(&|r| r.hold.map_or(f32::NAN, |h| h.rotation))),
    )?;
    let int = |f: &dyn Fn(&wholearm::hold::HoldResult) -> i8| -> Vec<i8> {
        records
            .iter()
            .map(|r| r.hold.as_ref().map_or(-1, f))
            .collect()
    };
    d.set_item(
        "hold_failed_run",
        PyArray1::from_vec(py, int(&|h| h.failed_run as i8)),
    )?;
    d.set_item("lifts", PyArray1::from_vec(py, int(&|h| h.lifts as i8)))?;
    d.set_item(
        "lift",
        PyArray1::from_vec(py, col(&|r| r.hold.map_or(f32::NAN, |h| h.lift))),
    )?;
    d.set_item(
        "squeeze_shift",
        PyArray1::from_vec(py, col(&|r| r.hold.map_or(f32::NAN, |h| h.squeeze_shift))),
    )?;
    Ok(d)
}

fn json<T: serde::Serialize>(v: &T) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| value_error(e.into()))
}

/// Checks a `threads` argument (0: every core) against the CLI's bound.
pub fn check_threads(threads: usize) -> PyResult<()> {
    // The same bound as the CLI's `--threads`: more workers than this only thrash.
    const MAX_THREADS: usize = 1024;
    if threads > MAX_THREADS {
        return Err(PyValueError::new_err(format!(
            "threads = {threads}: at most {MAX_THREADS} (0: every core)"
        )));
    }
    Ok(())
}

/// `train`'s Rust half: trains one SARSA(λ) learner on `scenario` with the keyword
/// overrides applied (exactly `wholearm train` with the matching flags) and returns a dict:
/// `summary` / `base` / `passes` (JSON text), `episodes` and `train_episodes` (columns),
/// `policy` (a `Policy`) and `config` (the resolved scenario, RON text).
#[pyfunction]
#[pyo3(signature = (scenario, overrides = None, seed = 0, eval_every = 5, threads = 0, init = None, first_pass = 0))]
#[allow(clippy::too_many_arguments)]
pub fn train<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    overrides: Option<&Bound<'py, PyDict>>,
    seed: u64,
    eval_every: usize,
    threads: usize,
    init: Option<&Bound<'py, PyPolicy>>,
    first_pass: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = apply_overrides(&scenario_arg(scenario)?, overrides)?;
    check_threads(threads)?;
    let init = match init {
        Some(p) => Some(p.get().learner_for(&sc, "init")?),
        None => None,
    };
    let opts = TrainOptions {
        init,
        first_pass,
        ..TrainOptions::new(eval_every, threads)
    };
    let rotation = sc.test_region.rotation;
    let (base, run) = py
        .detach(|| -> anyhow::Result<_> {
            let (_, base) = evaluate_base(&sc, rotation, threads)?;
            let run = train_seeds(&sc, &[seed], &opts, &|_| {})?.remove(0);
            Ok((base, run))
        })
        .map_err(value_error)?;
    let d = PyDict::new(py);
    d.set_item("summary", json(&run.summary)?)?;
    d.set_item("base", json(&base)?)?;
    d.set_item("passes", json(&run.passes)?)?;
    d.set_item("episodes", columns(py, &run.records)?)?;
    let (passes, train_records): (Vec<usize>, Vec<EpisodeRecord>) =
        run.episodes.iter().cloned().unzip();
    let train_cols = columns(py, &train_records)?;
    train_cols.set_item(
        "pass",
        PyArray1::from_vec(py, passes.iter().map(|&p| p as i32).collect()),
    )?;
    d.set_item("train_episodes", train_cols)?;
    d.set_item("config", sc.to_ron_string())?;
    let learner = run
        .learner
        .ok_or_else(|| PyValueError::new_err("training kept no learner"))?;
    let policy = PyPolicy::new(learner, sc, run.summary.policy.clone());
    d.set_item("policy", Bound::new(py, policy)?)?;
    Ok(d)
}

/// `evaluate`'s Rust half: one episode of `policy` ("base", "random" or a `Policy`)
/// from every test point, as `wholearm eval`; returns `(summary JSON text, columns)`.
#[pyfunction]
#[pyo3(signature = (scenario, policy, seed = 0, rotation = None, envs_per_world = 16, threads = 0))]
pub fn evaluate<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    policy: &Bound<'py, PyAny>,
    seed: u64,
    rotation: Option<f32>,
    envs_per_world: usize,
    threads: usize,
) -> PyResult<(String, Bound<'py, PyDict>)> {
    let sc = scenario_arg(scenario)?;
    check_threads(threads)?;
    if envs_per_world == 0 {
        return Err(PyValueError::new_err("envs_per_world must be at least 1"));
    }
    let rotation = rotation.unwrap_or(sc.test_region.rotation);
    if !rotation.is_finite() {
        return Err(PyValueError::new_err("rotation must be finite"));
    }
    let (records, label, k) = if let Ok(p) = policy.cast::<PyPolicy>() {
        let p = p.get();
        if !p.fits(&sc) {
            return Err(PyValueError::new_err(format!(
                "policy: trained for `{}`, does not fit scenario `{}`",
                p.scenario.name, sc.name
            )));
        }
        let learner = Arc::clone(&p.learner);
        let (r, k) = py
            .detach(|| {
                Evaluation::new(&sc)
                    .rotation(rotation)
                    .seed(seed)
                    .envs_per_world(envs_per_world)
                    .threads(threads)
                    .learners(&[learner])
                    .map(|e| (e.records, e.k))
            })
            .map_err(value_error)?;
        (r.into_iter().next().unwrap_or_default(), p.name.clone(), k)
    } else {
        let name: String = policy.extract().map_err(|_| {
            PyTypeError::new_err("policy: expected \"base\", \"random\" or a wholearm.Policy")
        })?;
        let kind = match name.as_str() {
            "base" => PolicyKind::Base,
            "random" => PolicyKind::Random,
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown policy `{other}` (expected \"base\", \"random\" or a wholearm.Policy)"
                )))
            }
        };
        let (r, k) = py
            .detach(|| {
                Evaluation::new(&sc)
                    .rotation(rotation)
                    .seed(seed)
                    .envs_per_world(envs_per_world)
                    .threads(threads)
                    .run(kind)
                    .map(|e| (e.records, e.k))
            })
            .map_err(value_error)?;
        (r, name, k)
    };
    let summary = Summary::from_records(&sc.name, &label, &records, rotation, seed, k);
    Ok((json(&summary)?, columns(py, &records)?))
}
