//! `vff._native`: the pyo3 extension module behind the `vff` Python package.
//!
//! It holds no algorithm: it converts types (TOML values, numpy arrays, pandas frames),
//! releases the GIL around runs and maps the engine's errors onto a small exception
//! hierarchy (see [`errors`]). The public Python API is `python/vff/__init__.py`, which
//! re-exports these names; `python/vff/_native.pyi` types them.
//!
//! - [`scenario`]: `Scenario` (builtin, from_toml, from_toml_str, from_dict,
//!   with_overrides, to_dict, to_toml);
//! - [`result`]: `RunResult` (numpy trajectory, readings DataFrame, grid and its log-odds
//!   evidence, metrics, dense output sampling);
//! - [`runner`]: `run`, `run_many` (Rust threads, GIL released, Ctrl-C), `list_scenarios`;
//! - [`bench`]: `_bench` and `_bench_plan`, behind `vff.bench`;
//! - [`convert`]: Python <-> TOML values.

pub mod bench;
pub mod convert;
pub mod errors;
pub mod result;
pub mod runner;
pub mod scenario;

use pyo3::prelude::*;

/// The extension module `vff._native`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<scenario::PyScenario>()?;
    m.add_class::<result::PyRunResult>()?;
    m.add_function(wrap_pyfunction!(runner::run, m)?)?;
    m.add_function(wrap_pyfunction!(runner::run_many, m)?)?;
    m.add_function(wrap_pyfunction!(runner::list_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(runner::_bench_run, m)?)?;
    m.add_function(wrap_pyfunction!(bench::_bench, m)?)?;
    m.add_function(wrap_pyfunction!(bench::_bench_plan, m)?)?;
    m.add("VffError", py.get_type::<errors::VffError>())?;
    m.add("ScenarioError", py.get_type::<errors::ScenarioError>())?;
    m.add("SimulationError", py.get_type::<errors::SimulationError>())?;
    m.add("RecordError", py.get_type::<errors::RecordError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
