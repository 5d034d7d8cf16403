//! The Rust batch API driven from Rust alone, for comparisons: a reference rollout
//! (what `BatchEnv` returns for a given action sequence, collected in plain Rust
//! vectors). `BatchEnv.step_rows` (env.rs) is the Rust loop the benchmark times.

use numpy::{PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use wholearm::batch::BatchEnv;

use crate::convert::{outcome_code, scenario_arg, timeout_arg, value_error};

/// Actions `steps × num_envs` as u16 rows, range-checked.
fn action_rows(actions: &PyReadonlyArray2<'_, i64>, n_actions: usize) -> PyResult<Vec<u16>> {
    let a = actions.as_array();
    let k = n_actions as i64;
    a.iter()
        .map(|&x| {
            if (0..k).contains(&x) {
                Ok(x as u16)
            } else {
                Err(PyValueError::new_err(format!(
                    "actions: {x} is not an action in 0..{k}"
                )))
            }
        })
        .collect()
}

/// Steps a fresh Rust `BatchEnv(scenario, num_envs, seed, envs_per_world)` through
/// `actions` (`steps × num_envs`), calling `reset()` first and again before each step
/// listed in `reset_before`, and returns everything it reported, stacked: `reset_obs`
/// (`resets × num_envs × obs_dim`, one per reset), `obs` (`steps × num_envs × obs_dim`),
/// `rewards`, `terminated`, `truncated`, `outcome`, `contacts`, `closure`
/// (`steps × num_envs`). Nothing of the Python package's buffers is involved.
#[pyfunction]
#[pyo3(signature = (scenario, num_envs, actions, seed = 0, envs_per_world = 1, timeout = None, reset_before = Vec::new()))]
#[allow(clippy::too_many_arguments)]
pub fn reference_rollout<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    num_envs: usize,
    actions: PyReadonlyArray2<'py, i64>,
    seed: u64,
    envs_per_world: usize,
    timeout: Option<&str>,
    reset_before: Vec<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut sc = scenario_arg(scenario)?;
    timeout_arg(&mut sc, timeout)?;
    let shape = actions.shape();
    let (steps, n) = (shape[0], shape[1]);
    if n != num_envs {
        return Err(PyValueError::new_err(format!(
            "actions: expected {num_envs} columns, got {n}"
        )));
    }
    let rows = action_rows(&actions, sc.action_count())?;
    let run = py.detach(|| -> anyhow::Result<_> {
        let mut env = BatchEnv::new(&sc, num_envs, seed, envs_per_world)?;
        let d = env.obs_dim();
        let mut reset_obs: Vec<f32> = env.reset().to_vec();
        let mut resets = 1;
        let mut obs = Vec::with_capacity(steps * n * d);
        let (mut rew, mut term, mut trunc) = (Vec::new(), Vec::new(), Vec::new());
        let (mut outc, mut cont, mut clos) = (Vec::new(), Vec::new(), Vec::new());
        for t in 0..steps {
            if reset_before.contains(&t) {
                reset_obs.extend_from_slice(env.reset());
                resets += 1;
            }
            let s = env.step(&rows[t * n..(t + 1) * n]);
            obs.extend_from_slice(s.obs);
            rew.extend_from_slice(s.rewards);
            term.extend_from_slice(s.terminated);
            trunc.extend_from_slice(s.truncated);
            for info in s.infos {
                outc.push(outcome_code(info.outcome));
                cont.push(info.contacts);
                clos.push(info.closure);
            }
        }
        Ok((
            d, resets, reset_obs, obs, rew, term, trunc, outc, cont, clos,
        ))
    });
    let (d, resets, reset_obs, obs, rew, term, trunc, outc, cont, clos) =
        run.map_err(value_error)?;
    let out = PyDict::new(py);
    let shaped3 = |v: Vec<f32>, a: usize| -> PyResult<Bound<'py, PyArray3<f32>>> {
        PyArray1::from_vec(py, v)
            .reshape([a, n, d])
            .map_err(|e| PyValueError::new_err(e.to_string()))
    };
    out.set_item("reset_obs", shaped3(reset_obs, resets)?)?;
    out.set_item("obs", shaped3(obs, steps)?)?;
    macro_rules! shaped2 {
        ($v:expr) => {
            PyArray1::from_vec(py, $v)
                .reshape([steps, n])
                .map_err(|e| PyValueError::new_err(e.to_string()))?
        };
    }
    out.set_item("rewards", shaped2!(rew))?;
    out.set_item("terminated", shaped2!(term))?;
    out.set_item("truncated", shaped2!(trunc))?;
    out.set_item("outcome", shaped2!(outc))?;
    out.set_item("contacts", shaped2!(cont))?;
    out.set_item("closure", shaped2!(clos))?;
    Ok(out)
}
