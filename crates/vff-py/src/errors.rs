//! The exception hierarchy and the mapping of the engine's errors onto it.
//!
//! ```text
//! Exception
//!  └── VffError            root: anything vff raises of its own
//!       ├── ScenarioError  a bad scenario: key path, file, line, column, value, message
//!       ├── SimulationError the integrator failed
//!       └── RecordError    the MCAP log could not be written
//! ```
//!
//! Wrong argument types raise `TypeError`, bad argument values `ValueError`, missing files
//! `FileNotFoundError` (an `OSError`, with `filename` set). A panic in the engine never
//! reaches Python: [`guard`] turns it into a `VffError` naming it an internal error.

use core::any::Any;
use core::panic::AssertUnwindSafe;
use std::io;
use std::panic::catch_unwind;
use std::path::Path;

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyOSError};
use pyo3::prelude::*;
use vff_core::scenario::{Scenario, ScenarioError as CoreScenarioError};
use vff_core::sim::SimError;
use vff_io::record::RecordError as CoreRecordError;
use vff_io::rosmap::MapLoadError;

create_exception!(
    vff._native,
    VffError,
    PyException,
    "Root of the exceptions vff raises of its own."
);
create_exception!(
    vff._native,
    ScenarioError,
    VffError,
    "A scenario is invalid. Attributes: `key` (dotted key path, e.g. `controller.k1`; empty \
     for syntax errors), `file` (file name, `--set` for an override), `line` and `column` \
     (1-based, or None), `value` (the value as written, or None) and `message` (what is \
     wrong or allowed)."
);
create_exception!(
    vff._native,
    SimulationError,
    VffError,
    "The simulation failed: the integrator could not continue (non-finite state, step-size \
     underflow)."
);
create_exception!(
    vff._native,
    RecordError,
    VffError,
    "The MCAP run log could not be written. Attribute `path`: the log's path, or None."
);

/// A `ScenarioError` carrying the fields of `e` as attributes.
pub fn scenario_error(py: Python<'_>, e: &CoreScenarioError) -> PyErr {
    let err = ScenarioError::new_err(e.to_string());
    if let Err(set) = set_scenario_attrs(py, &err, e) {
        return set;
    }
    err
}

fn set_scenario_attrs(py: Python<'_>, err: &PyErr, e: &CoreScenarioError) -> PyResult<()> {
    let v = err.value(py);
    v.setattr("key", &e.key)?;
    v.setattr("file", &e.file)?;
    v.setattr("line", e.line)?;
    v.setattr("column", e.column)?;
    v.setattr("value", e.value.as_deref())?;
    v.setattr("message", &e.message)?;
    Ok(())
}

/// A `ScenarioError` about `key` with no position (e.g. a map file's content).
pub fn scenario_error_at(py: Python<'_>, file: &str, key: &str, message: String) -> PyErr {
    let e = CoreScenarioError {
        file: file.to_owned(),
        line: None,
        column: None,
        key: key.to_owned(),
        value: None,
        message,
        kind: vff_core::scenario::ScenarioErrorKind::Invalid,
    };
    scenario_error(py, &e)
}

/// An `OSError` (the subclass Python picks from the errno, e.g. `FileNotFoundError`) with
/// `filename` set to `path`, so the message names the file.
pub fn os_error(path: &Path, e: &io::Error) -> PyErr {
    let filename = path.display().to_string();
    // A NUL byte in the path: `ValueError`, as Python's own `open` raises.
    if e.kind() == io::ErrorKind::InvalidInput && path.as_os_str().as_encoded_bytes().contains(&0) {
        return pyo3::exceptions::PyValueError::new_err(format!(
            "{filename:?}: embedded null byte in the path"
        ));
    }
    match e.raw_os_error() {
        Some(errno) => {
            // io::Error's text ends in " (os error N)"; Python shows the errno itself.
            let text = e.to_string();
            let strerror = text
                .strip_suffix(&format!(" (os error {errno})"))
                .unwrap_or(&text)
                .to_owned();
            PyOSError::new_err((errno, strerror, filename))
        }
        None => PyOSError::new_err(format!("{filename}: {e}")),
    }
}

/// Map an error of loading the ROS map that `world.map` names.
pub fn map_error(py: Python<'_>, e: &MapLoadError) -> PyErr {
    match e {
        MapLoadError::Io { path, source } => os_error(path, source),
        MapLoadError::Format { path, message } => scenario_error_at(
            py,
            &path.display().to_string(),
            "world.map",
            format!("the map named by world.map is invalid: {message}"),
        ),
    }
}

/// Map a failed run of `scenario`: integrator failures are `SimulationError`s, everything
/// the scenario could have avoided is a `ScenarioError` located at its key.
pub fn sim_error(py: Python<'_>, scenario: &Scenario, e: &SimError) -> PyErr {
    match e {
        SimError::Ode(_) => SimulationError::new_err(format!("{}: {e}", scenario_label(scenario))),
        SimError::Cancelled { .. } => VffError::new_err(e.to_string()),
        _ => scenario_error(py, &scenario.locate_sim_error(e)),
    }
}

fn scenario_label(scenario: &Scenario) -> String {
    match (scenario.name.as_deref(), scenario.file_name()) {
        (Some(n), _) if !n.trim().is_empty() => n.trim().to_owned(),
        (_, f) if !f.is_empty() => f.to_owned(),
        _ => "scenario".to_owned(),
    }
}

/// Map a recording error; `path` is the log's path.
pub fn record_error(py: Python<'_>, path: &Path, e: &CoreRecordError) -> PyErr {
    let err = RecordError::new_err(e.to_string());
    if let Err(set) = err.value(py).setattr("path", path.display().to_string()) {
        return set;
    }
    err
}

pub use vff_io::pool::panic_message;

/// The `VffError` that stands for a caught panic.
pub fn panic_error(payload: &(dyn Any + Send)) -> PyErr {
    VffError::new_err(format!(
        "internal error in vff (please report it): {}",
        panic_message(payload)
    ))
}

/// Run `f`, turning a panic into a `VffError`, so no panic crosses into Python.
pub fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|payload| Err(panic_error(&*payload)))
}
