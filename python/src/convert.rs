//! Scenarios from Python (a path or a dict), keyword overrides, outcome codes and error
//! conversion.

use std::path::{Path, PathBuf};

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use serde_json::{Map, Value};
use wholearm::components::Outcome;
use wholearm::scenario::{FieldError, Scenario, ScenarioError, TimeoutMode};

/// Outcome names by code: `OUTCOMES[code]`; code -1 means "no outcome" (the episode
/// goes on).
pub const OUTCOMES: [&str; 5] = ["goal", "too_far", "arms_touch", "timeout", "non_finite"];

/// The code of an outcome in [`OUTCOMES`], -1 for none.
pub fn outcome_code(o: Option<Outcome>) -> i8 {
    match o {
        None => -1,
        Some(Outcome::Goal) => 0,
        Some(Outcome::TooFar) => 1,
        Some(Outcome::ArmsTouch) => 2,
        Some(Outcome::Timeout) => 3,
        Some(Outcome::NonFinite) => 4,
    }
}

/// A `ValueError` carrying an error and its causes, as the CLI prints them.
pub fn value_error(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(format!("{e:#}"))
}

/// A scenario error as a Python exception: `FileNotFoundError` / `OSError` for a file
/// that cannot be read, `ValueError` for one that is malformed or invalid; the message is
/// the one `wholearm check` prints after `error: `.
pub fn scenario_error(e: ScenarioError) -> PyErr {
    let kind = match &e {
        ScenarioError::Io { error, .. } => Some(error.kind()),
        _ => None,
    };
    let msg = format!("{:#}", anyhow::Error::from(e));
    match kind {
        Some(std::io::ErrorKind::NotFound) => PyFileNotFoundError::new_err(msg),
        Some(_) => PyOSError::new_err(msg),
        None => PyValueError::new_err(msg),
    }
}

/// Python's `json.dumps(obj, allow_nan=False)`.
fn to_json(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<String> {
    let kw = PyDict::new(py);
    kw.set_item("allow_nan", false)?;
    py.import("json")?
        .call_method("dumps", (obj,), Some(&kw))?
        .extract()
}

/// A scenario from a path (`str` or `os.PathLike`) or from a dict such as
/// `load_scenario` returns; validated either way.
pub fn scenario_arg(obj: &Bound<'_, PyAny>) -> PyResult<Scenario> {
    let py = obj.py();
    if obj.is_instance_of::<PyDict>() {
        let text = to_json(py, obj).map_err(|e| {
            PyValueError::new_err(format!("scenario dict: not representable as JSON: {e}"))
        })?;
        let sc: Scenario = serde_json::from_str(&text)
            .map_err(|e| PyValueError::new_err(format!("scenario dict: {e}")))?;
        sc.validate().map_err(|FieldError { field, reason }| {
            PyValueError::new_err(format!("scenario dict: field `{field}`: {reason}"))
        })?;
        return Ok(sc);
    }
    let path: PathBuf = obj.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "scenario: expected a path (str or os.PathLike) or a dict from load_scenario, got {}",
            obj.get_type()
                .name()
                .map_or_else(|_| "?".into(), |n| n.to_string())
        ))
    })?;
    Scenario::load(&path).map_err(scenario_error)
}

/// A time-out override: `"failure"`, `"truncate"` or `None` (the scenario's).
/// `noise=`: `None` keeps the scenario's section, `"off"` turns it off, a path reads a
/// noise file (as `--noise FILE`), a dict gives the section's fields
/// (`{"start": [0.01, 0.01, 0.05], "actuator": 0.01, …}`). Validated with the scenario.
pub fn noise_arg(sc: &mut Scenario, noise: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
    let Some(obj) = noise else { return Ok(()) };
    let here = Path::new("scenario");
    let with = if obj.is_instance_of::<PyDict>() {
        let text = to_json(obj.py(), obj).map_err(|e| {
            PyValueError::new_err(format!("noise dict: not representable as JSON: {e}"))
        })?;
        let spec: wholearm::scenario::NoiseSpec = serde_json::from_str(&text)
            .map_err(|e| PyValueError::new_err(format!("noise dict: {e}")))?;
        let mut s = sc.clone();
        s.noise = spec;
        s.validate().map_err(|FieldError { field, reason }| {
            PyValueError::new_err(format!("noise dict: field `{field}`: {reason}"))
        })?;
        s
    } else {
        let text: PathBuf = obj.extract().map_err(|_| {
            PyTypeError::new_err("noise: expected \"off\", a noise file path or a dict")
        })?;
        let path = (text.as_os_str() != "off").then_some(text.as_path());
        sc.with_noise(path, here)
            .map_err(|e| PyValueError::new_err(e.to_string()))?
    };
    *sc = with;
    Ok(())
}

pub fn timeout_arg(sc: &mut Scenario, timeout: Option<&str>) -> PyResult<()> {
    match timeout {
        None => {}
        Some("failure") => sc.control.timeout = TimeoutMode::Failure,
        Some("truncate") => sc.control.timeout = TimeoutMode::Truncate,
        Some(other) => {
            return Err(PyValueError::new_err(format!(
                "timeout `{other}`: expected \"failure\", \"truncate\" or None"
            )))
        }
    }
    Ok(())
}

/// The name of a time-out mode, as `timeout=` takes it.
pub fn timeout_name(mode: TimeoutMode) -> &'static str {
    match mode {
        TimeoutMode::Failure => "failure",
        TimeoutMode::Truncate => "truncate",
    }
}

/// `load_scenario`'s Rust half: the validated scenario as JSON text, with `train`'s
/// keyword overrides applied when given.
#[pyfunction]
#[pyo3(signature = (scenario, overrides = None))]
pub fn scenario_json(
    scenario: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let sc = apply_overrides(&scenario_arg(scenario)?, overrides)?;
    serde_json::to_string(&sc).map_err(|e| value_error(e.into()))
}

/// `check`'s Rust half: loads and validates a scenario file and returns what it
/// describes (the figures `wholearm check` prints).
#[pyfunction]
pub fn check<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let sc = Scenario::load(&path).map_err(scenario_error)?;
    let d = PyDict::new(py);
    d.set_item("path", path)?;
    d.set_item("name", &sc.name)?;
    d.set_item("links_per_arm", sc.robot.links.len())?;
    d.set_item("actions", sc.action_count())?;
    d.set_item("state_dim", sc.state_dim())?;
    d.set_item("test_points", sc.test_region.grid * sc.test_region.grid)?;
    d.set_item("reach", sc.reach())?;
    Ok(d)
}

/// Keyword names that stand for a scenario field (the `wholearm train` flags).
fn alias(key: &str) -> Option<&'static str> {
    Some(match key {
        "lambda_" | "lam" => "learner.lambda",
        "prior" => "learner.default_prior",
        "timeout" => "control.timeout",
        "time_left" => "features.time_left",
        "region_starts" => "training.region",
        _ => return None,
    })
}

/// Fields whose values are enum variants: Python spells them in snake case
/// (`"inverse_t"`, `"region"`, `"truncate"`), serde in camel case.
const ENUM_FIELDS: [&str; 5] = [
    "learner.case",
    "learner.features",
    "learner.traces",
    "learner.epsilon",
    "control.timeout",
];

/// `inverse_t`, `inverse-t` → `InverseT`; a name already in camel case is kept.
fn camel(name: &str) -> String {
    name.split(['_', '-'])
        .map(|w| {
            let mut c = w.chars();
            c.next()
                .map(|f| f.to_uppercase().chain(c).collect::<String>())
                .unwrap_or_default()
        })
        .collect()
}

/// An enum value from Python: a name, or a one-key dict `{name: payload}`; a bare
/// number for `learner.epsilon` is a constant ε.
fn enum_value(field: &str, v: Value) -> Value {
    match v {
        Value::String(s) => Value::String(camel(&s)),
        Value::Number(n) if field == "learner.epsilon" => {
            Value::Object(Map::from_iter([("Constant".to_string(), Value::Number(n))]))
        }
        Value::Object(m) if m.len() == 1 => {
            Value::Object(m.into_iter().map(|(k, v)| (camel(&k), v)).collect())
        }
        other => other,
    }
}

/// Applies keyword overrides to a scenario and validates the result. A key is a
/// learner field (`episodes`, `tiles`, `alpha`, …), one of the aliases `lambda_`,
/// `prior`, `timeout`, `time_left`, `region_starts`, or a dotted path to any scenario
/// field (`"control.action_cap"`).
pub fn apply_overrides(sc: &Scenario, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Scenario> {
    let Some(overrides) = overrides else {
        return Ok(sc.clone());
    };
    if overrides.is_empty() {
        return Ok(sc.clone());
    }
    let py = overrides.py();
    let mut tree = serde_json::to_value(sc).map_err(|e| value_error(e.into()))?;
    for (k, v) in overrides.iter() {
        let key: String = k
            .cast::<PyString>()
            .map_err(|_| PyTypeError::new_err("override names must be strings"))?
            .to_string();
        let path = match alias(&key) {
            Some(p) => p.to_string(),
            None if key.contains('.') => key.clone(),
            None => format!("learner.{key}"),
        };
        let text =
            to_json(py, &v).map_err(|e| PyValueError::new_err(format!("argument `{key}`: {e}")))?;
        let mut value: Value = serde_json::from_str(&text).map_err(|e| value_error(e.into()))?;
        if ENUM_FIELDS.contains(&path.as_str()) {
            value = enum_value(&path, value);
        }
        let slot = path
            .split('.')
            .try_fold(&mut tree, |node, part| node.get_mut(part))
            .ok_or_else(|| {
                let learner: Vec<String> = serde_json::to_value(&sc.learner)
                    .ok()
                    .and_then(|v| v.as_object().map(|m| m.keys().cloned().collect()))
                    .unwrap_or_default();
                PyTypeError::new_err(format!(
                    "unknown argument `{key}`: expected a learner field ({}), one of lambda_, \
                     prior, timeout, time_left, region_starts, or a dotted scenario field \
                     such as \"control.action_cap\"",
                    learner.join(", ")
                ))
            })?;
        *slot = value;
        // Deserialise after each override so that an error names its argument.
        serde_json::from_value::<Scenario>(tree.clone())
            .map_err(|e| PyValueError::new_err(format!("argument `{key}` ({path}): {e}")))?;
    }
    let out: Scenario = serde_json::from_value(tree).map_err(|e| value_error(e.into()))?;
    out.validate().map_err(|FieldError { field, reason }| {
        PyValueError::new_err(format!(
            "{}: field `{field}` (from the arguments): {reason}",
            sc.name
        ))
    })?;
    Ok(out)
}

/// A path argument that must name an existing file.
pub fn existing_file(path: &Path, what: &str) -> PyResult<()> {
    if path.is_file() {
        Ok(())
    } else {
        Err(PyFileNotFoundError::new_err(format!(
            "{}: no such {what} file",
            path.display()
        )))
    }
}
