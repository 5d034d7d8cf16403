//! `wholearm._core`: the Rust half of the `wholearm` Python package.
//!
//! Everything here is a thin layer over the public API of the `wholearm` crate
//! ([`wholearm::batch::BatchEnv`], [`wholearm::train`], [`wholearm::eval`]); the
//! Python package (`python/wholearm/`) builds the Gymnasium classes on top.
//! Long calls (a batch step, training, evaluation) release the GIL; a batch step copies
//! into numpy arrays allocated once per environment, so a step creates no Python
//! object per env.

use pyo3::prelude::*;

mod convert;
mod env;
mod learn;
mod reference;
mod sweep;

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<env::PyBatchEnv>()?;
    m.add_class::<learn::PyPolicy>()?;
    m.add_class::<sweep::PyTrainer>()?;
    m.add_function(wrap_pyfunction!(convert::scenario_json, m)?)?;
    m.add_function(wrap_pyfunction!(convert::check, m)?)?;
    m.add_function(wrap_pyfunction!(learn::train, m)?)?;
    m.add_function(wrap_pyfunction!(learn::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(reference::reference_rollout, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_train, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_base, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_result_key, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_write, m)?)?;
    m.add("OUTCOMES", convert::OUTCOMES.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
