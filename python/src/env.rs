//! `wholearm._core.BatchEnv`: [`wholearm::batch::BatchEnv`] with numpy buffers.

use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use wholearm::batch::{BatchEnv, Step};
use wholearm::scenario::Scenario;

use crate::convert::{
    noise_arg, outcome_code, scenario_arg, timeout_arg, timeout_name, value_error,
};

/// The output buffers, allocated once: every `reset` and `step` overwrites them.
struct Buffers {
    obs: Py<PyArray2<f32>>,
    rewards: Py<PyArray1<f32>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    outcome: Py<PyArray1<i8>>,
    contacts: Py<PyArray1<u16>>,
    closure: Py<PyArray1<bool>>,
}

/// A batch of grasping environments stepped together (the Rust `BatchEnv`).
///
/// `reset` and `step` write into arrays allocated once (the properties `obs`,
/// `rewards`, `terminated`, `truncated`, `outcome`, `contacts`, `closure`) and return
/// them; the next call overwrites them. `wholearm.VectorEnv` is the Gymnasium class on
/// top.
#[pyclass(module = "wholearm._core", name = "BatchEnv")]
pub struct PyBatchEnv {
    env: BatchEnv,
    scenario: Scenario,
    envs_per_world: usize,
    seed: u64,
    actions: Vec<u16>,
    /// `reset_envs`' mask, kept between calls.
    marks: Vec<bool>,
    /// `send`'s ids and actions, kept between calls.
    send_ids: Vec<usize>,
    send_actions: Vec<u16>,
    buf: Buffers,
}

fn copy_step(py: Python<'_>, buf: &Buffers, s: &Step<'_>) -> PyResult<()> {
    let err = |e: numpy::AsSliceError| PyValueError::new_err(e.to_string());
    buf.obs
        .bind(py)
        .readwrite()
        .as_slice_mut()
        .map_err(err)?
        .copy_from_slice(s.obs);
    buf.rewards
        .bind(py)
        .readwrite()
        .as_slice_mut()
        .map_err(err)?
        .copy_from_slice(s.rewards);
    buf.terminated
        .bind(py)
        .readwrite()
        .as_slice_mut()
        .map_err(err)?
        .copy_from_slice(s.terminated);
    buf.truncated
        .bind(py)
        .readwrite()
        .as_slice_mut()
        .map_err(err)?
        .copy_from_slice(s.truncated);
    let mut outcome = buf.outcome.bind(py).readwrite();
    let mut contacts = buf.contacts.bind(py).readwrite();
    let mut closure = buf.closure.bind(py).readwrite();
    let (o, c, f) = (
        outcome.as_slice_mut().map_err(err)?,
        contacts.as_slice_mut().map_err(err)?,
        closure.as_slice_mut().map_err(err)?,
    );
    for (i, info) in s.infos.iter().enumerate() {
        o[i] = outcome_code(info.outcome);
        c[i] = info.contacts;
        f[i] = info.closure;
    }
    Ok(())
}

fn copy_obs(py: Python<'_>, buf: &Buffers, obs: &[f32]) -> PyResult<()> {
    buf.obs
        .bind(py)
        .readwrite()
        .as_slice_mut()
        .map_err(|e| PyValueError::new_err(e.to_string()))?
        .copy_from_slice(obs);
    Ok(())
}

#[pymethods]
impl PyBatchEnv {
    /// `BatchEnv(scenario, num_envs, seed=0, envs_per_world=1, timeout=None,
    /// noise=None)`: builds `num_envs` environments of `scenario` (a path or a dict), env
    /// random streams from `seed`, `envs_per_world` to a physics world; `timeout`
    /// ("failure" or "truncate") overrides the scenario's `control.timeout`, `noise`
    /// ("off", a noise file path or a dict of the section) its `noise` section.
    #[new]
    #[pyo3(signature = (scenario, num_envs, seed = 0, envs_per_world = 1, timeout = None, noise = None))]
    fn new(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        num_envs: usize,
        seed: u64,
        envs_per_world: usize,
        timeout: Option<&str>,
        noise: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mut sc = scenario_arg(scenario)?;
        timeout_arg(&mut sc, timeout)?;
        noise_arg(&mut sc, noise)?;
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        if envs_per_world == 0 {
            return Err(PyValueError::new_err("envs_per_world must be at least 1"));
        }
        let env = py
            .detach(|| BatchEnv::new(&sc, num_envs, seed, envs_per_world))
            .map_err(value_error)?;
        let d = env.obs_dim();
        let buf = Buffers {
            obs: PyArray2::zeros(py, [num_envs, d], false).unbind(),
            rewards: PyArray1::zeros(py, num_envs, false).unbind(),
            terminated: PyArray1::zeros(py, num_envs, false).unbind(),
            truncated: PyArray1::zeros(py, num_envs, false).unbind(),
            outcome: PyArray1::from_vec(py, vec![-1i8; num_envs]).unbind(),
            contacts: PyArray1::zeros(py, num_envs, false).unbind(),
            closure: PyArray1::zeros(py, num_envs, false).unbind(),
        };
        Ok(PyBatchEnv {
            env,
            scenario: sc,
            envs_per_world,
            seed,
            actions: vec![0; num_envs],
            marks: vec![false; num_envs],
            send_ids: Vec::with_capacity(num_envs),
            send_actions: Vec::with_capacity(num_envs),
            buf,
        })
    }

    /// Resets every env and returns the observation buffer (`num_envs × obs_dim`).
    ///
    /// With `seed`, the batch is rebuilt with that seed: every env back at its first
    /// start (env i at test point i), exactly as a new `BatchEnv(…, seed=seed)`.
    /// Without, each env moves on to its next start (right after construction: the
    /// first starts). Only the observation buffer is written.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        if let Some(seed) = seed {
            let (sc, n, k) = (&self.scenario, self.env.num_envs(), self.envs_per_world);
            self.env = py
                .detach(|| BatchEnv::new(sc, n, seed, k))
                .map_err(value_error)?;
            self.seed = seed;
        }
        let env = &mut self.env;
        let obs: &[f32] = py.detach(move || env.reset());
        copy_obs(py, &self.buf, obs)?;
        Ok(self.buf.obs.bind(py).clone())
    }

    /// Asynchronous mode: resets every env and makes all of them ready at simulated time
    /// 0 (the next `recv` returns the first `batch_size`). Only the observation buffer is
    /// written.
    fn async_reset(&mut self, py: Python<'_>) -> PyResult<()> {
        let env = &mut self.env;
        py.detach(move || env.async_reset());
        copy_obs(py, &self.buf, self.env.obs_of_all())
    }

    /// Asynchronous mode: gives `actions[j]` (int64, each in `0..num_actions`) to env
    /// `env_ids[j]` (int64); each must have been handed back by `recv` since it last
    /// acted. Nothing runs until `recv`. `ValueError` for wrong lengths, bad ids or
    /// actions, an env in flight or with a result not received, before anything is sent.
    fn send(
        &mut self,
        actions: PyReadonlyArray1<'_, i64>,
        env_ids: PyReadonlyArray1<'_, i64>,
    ) -> PyResult<()> {
        let n = self.env.num_envs() as i64;
        let k = self.env.num_actions() as i64;
        let (a, ids) = (actions.as_array(), env_ids.as_array());
        self.send_ids.clear();
        self.send_actions.clear();
        for (j, (&x, &i)) in a.iter().zip(ids.iter()).enumerate() {
            if !(0..k).contains(&x) {
                return Err(PyValueError::new_err(format!(
                    "actions[{j}] = {x}: an action is an integer in 0..{k}"
                )));
            }
            if !(0..n).contains(&i) {
                return Err(PyValueError::new_err(format!(
                    "env_ids[{j}] = {i}: out of range (num_envs {n})"
                )));
            }
            self.send_actions.push(x as u16);
            self.send_ids.push(i as usize);
        }
        if a.len() != ids.len() {
            return Err(PyValueError::new_err(format!(
                "send: {} actions for {} env ids",
                a.len(),
                ids.len()
            )));
        }
        self.env
            .send(&self.send_actions, &self.send_ids)
            .map_err(value_error)
    }

    /// Asynchronous mode: runs the sent envs to their next decisions and returns the ids
    /// (int64) of up to `batch_size` ready envs, earliest simulated time first (ties by
    /// id); fills the buffers (read them at those ids). The GIL is released meanwhile.
    fn recv<'py>(
        &mut self,
        py: Python<'py>,
        batch_size: usize,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let env = &mut self.env;
        let ids: Vec<i64> = py.detach(move || {
            let got = env.recv(batch_size);
            got.ids.iter().map(|&i| i as i64).collect()
        });
        copy_step(py, &self.buf, &self.env.last_step())?;
        Ok(PyArray1::from_vec(py, ids))
    }

    /// Sends the envs marked in `mask` (a bool array of length `num_envs`) to their next
    /// episode at their next start, ended or not, and returns the observation buffer:
    /// the marked rows are the new episodes' first observations, the others unchanged.
    /// No env is stepped; the reward, flag and info buffers keep the last step's values.
    /// The next `step` takes every env's action. Raises `ValueError` for a wrong length.
    fn reset_envs<'py>(
        &mut self,
        py: Python<'py>,
        mask: PyReadonlyArray1<'_, bool>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let n = self.env.num_envs();
        let m = mask.as_array();
        if m.len() != n {
            return Err(PyValueError::new_err(format!(
                "reset_mask: expected shape ({n},), got ({},)",
                m.len()
            )));
        }
        for (slot, &x) in self.marks.iter_mut().zip(m.iter()) {
            *slot = x;
        }
        let (env, marks) = (&mut self.env, &self.marks);
        let obs: &[f32] = py.detach(move || env.reset_envs(marks));
        copy_obs(py, &self.buf, obs)?;
        Ok(self.buf.obs.bind(py).clone())
    }

    /// Applies one action per env (an int64 array of length `num_envs`, each in
    /// `0..num_actions`) and runs until every env reaches its next decision; fills the
    /// buffers. The GIL is released while the engine runs. An env whose episode ended at
    /// the previous step is reset instead (its action is ignored; next-step autoreset).
    ///
    /// Raises `ValueError` for a wrong length or an action out of range, before anything
    /// is stepped.
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArray1<'_, i64>) -> PyResult<()> {
        let n = self.env.num_envs();
        let a = actions.as_array();
        if a.len() != n {
            return Err(PyValueError::new_err(format!(
                "actions: expected shape ({n},), got ({},)",
                a.len()
            )));
        }
        let k = self.env.num_actions() as i64;
        for (i, (&x, slot)) in a.iter().zip(self.actions.iter_mut()).enumerate() {
            if !(0..k).contains(&x) {
                return Err(PyValueError::new_err(format!(
                    "actions[{i}] = {x}: an action is an integer in 0..{k}"
                )));
            }
            *slot = x as u16;
        }
        let (env, acts) = (&mut self.env, &self.actions);
        let step = py.detach(move || env.step(acts));
        copy_step(py, &self.buf, &step)
    }

    /// Steps through `actions` (`steps × num_envs` int64, one row per step) in a Rust
    /// loop over the Rust `BatchEnv::step` with the GIL released: the Rust batch API
    /// without Python in the loop, for benchmarks. The buffers receive the last step's
    /// results only. Raises `ValueError` for a wrong shape or an action out of range,
    /// before anything is stepped.
    fn step_rows(&mut self, py: Python<'_>, actions: PyReadonlyArray2<'_, i64>) -> PyResult<()> {
        let n = self.env.num_envs();
        let shape = actions.shape();
        if shape[1] != n {
            return Err(PyValueError::new_err(format!(
                "actions: expected shape (steps, {n}), got ({}, {})",
                shape[0], shape[1]
            )));
        }
        let k = self.env.num_actions() as i64;
        let rows: Vec<u16> = actions
            .as_array()
            .iter()
            .map(|&x| {
                if (0..k).contains(&x) {
                    Ok(x as u16)
                } else {
                    Err(PyValueError::new_err(format!(
                        "actions: {x} is not an action in 0..{k}"
                    )))
                }
            })
            .collect::<PyResult<_>>()?;
        if rows.is_empty() {
            return Ok(());
        }
        let env = &mut self.env;
        let last = rows.len() - n;
        let step = py.detach(move || {
            for row in rows[..last].chunks_exact(n) {
                env.step(row);
            }
            env.step(&rows[last..])
        });
        copy_step(py, &self.buf, &step)
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.env.num_envs()
    }

    /// Length of one observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.env.obs_dim()
    }

    /// Number of actions (3^driven joints).
    #[getter]
    fn num_actions(&self) -> usize {
        self.env.num_actions()
    }

    /// Environments per physics world.
    #[getter]
    fn envs_per_world(&self) -> usize {
        self.envs_per_world
    }

    /// The seed of the last build (construction or `reset(seed=…)`).
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// The time-out semantics in force: "failure" or "truncate".
    #[getter]
    fn timeout(&self) -> &'static str {
        timeout_name(self.scenario.control.timeout)
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> &str {
        &self.scenario.name
    }

    /// The scenario, as JSON text.
    fn scenario_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.scenario).map_err(|e| value_error(e.into()))
    }

    /// Lower and upper bound of every observation dimension (the scenario's feature
    /// bounds), as two float32 arrays.
    fn bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let b = self.scenario.state_bounds();
        let lo: Vec<f32> = b.iter().map(|x| x[0]).collect();
        let hi: Vec<f32> = b.iter().map(|x| x[1]).collect();
        (PyArray1::from_vec(py, lo), PyArray1::from_vec(py, hi))
    }

    /// The engine's counters since the last build: ticks, env_steps (physics steps of
    /// acting envs), decisions, episodes and outcomes.
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text =
            serde_json::to_string(&self.env.engine().stats()).map_err(|e| value_error(e.into()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// Observations, `num_envs × obs_dim` float32 (overwritten by every reset and step).
    #[getter]
    fn obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.buf.obs.bind(py).clone()
    }

    /// Rewards of the last step, float32.
    #[getter]
    fn rewards<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        self.buf.rewards.bind(py).clone()
    }

    /// Terminal flags of the last step, bool.
    #[getter]
    fn terminated<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.buf.terminated.bind(py).clone()
    }

    /// Truncation flags of the last step, bool.
    #[getter]
    fn truncated<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.buf.truncated.bind(py).clone()
    }

    /// Outcome codes of the last step, int8: -1 (none) or an index into `OUTCOMES`.
    #[getter]
    fn outcome<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i8>> {
        self.buf.outcome.bind(py).clone()
    }

    /// Robot–object contact points at the last decision, uint16.
    #[getter]
    fn contacts<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u16>> {
        self.buf.contacts.bind(py).clone()
    }

    /// Whether those contacts are in force closure, bool.
    #[getter]
    fn closure<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.buf.closure.bind(py).clone()
    }

    /// Env `env`'s current state drawn as an RGB image, a `height × width × 3` uint8
    /// array (torso, links coloured per arm, the object — green in force closure — its
    /// contacts with their friction cones, the table and the test region). Nothing is
    /// stepped.
    #[pyo3(signature = (env = 0, width = 400, height = 400))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        env: usize,
        width: u32,
        height: u32,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let n = self.env.num_envs();
        if env >= n {
            return Err(PyValueError::new_err(format!(
                "env {env}: the envs are 0 to {}",
                n - 1
            )));
        }
        let max = wholearm_render::raster::MAX_SIDE;
        if !(1..=max).contains(&width) || !(1..=max).contains(&height) {
            return Err(PyValueError::new_err(format!(
                "render size {width} × {height}: 1 to {max} px a side"
            )));
        }
        let batch = &mut self.env;
        let rgb = py.detach(|| wholearm_render::render_env(batch, env, width, height));
        PyArray1::from_vec(py, rgb).reshape([height as usize, width as usize, 3])
    }
}
