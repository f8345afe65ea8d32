//! The benchmark: `_bench` (the rows of `vff bench`'s runs.csv as columns) and
//! `_bench_plan` (the worlds a benchmark would run), behind `vff.bench` in
//! `python/vff/_bench.py`.
//!
//! The runs go through the same pool as `vff bench` (`vff_io::bench::run`), with the GIL
//! released; Python's signals are checked every 100 ms, so Ctrl-C stops the runs and raises
//! `KeyboardInterrupt`.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use vff_io::bench::report::RUN_COLUMNS;
use vff_io::bench::{self, BenchError, BenchSpec, Row, Suite, WorldFilter};

use crate::errors::{VffError, guard, scenario_error};

fn usage(e: String) -> PyErr {
    PyValueError::new_err(e)
}

fn suites(names: &[String]) -> PyResult<Vec<Suite>> {
    names
        .iter()
        .map(|s| s.parse::<Suite>().map_err(usage))
        .collect()
}

/// Plan a benchmark without running it (every suite, key and value is checked, as by
/// `_bench`): for each of `suites`, the names of its selected worlds, in order.
#[pyfunction]
#[pyo3(signature = (suites, overrides, matrix, repeats, seed, worlds))]
pub fn _bench_plan(
    py: Python<'_>,
    suites: Vec<String>,
    overrides: Vec<(String, String)>,
    matrix: Vec<(String, Vec<String>)>,
    repeats: u32,
    seed: u64,
    worlds: Option<String>,
) -> PyResult<Vec<Vec<String>>> {
    guard(|| {
        let parsed = self::suites(&suites)?;
        let spec = spec(parsed.clone(), overrides, matrix, repeats, seed, worlds)?;
        let plan = plan(py, &spec)?;
        let mut out: Vec<Vec<String>> = vec![Vec::new(); parsed.len()];
        // The plan's worlds come suite by suite, in the order given.
        let mut k = 0;
        for w in &plan.worlds {
            while k < parsed.len() && parsed[k].name() != w.suite {
                k += 1;
            }
            if let Some(v) = out.get_mut(k) {
                v.push(w.world.clone());
            }
        }
        Ok(out)
    })
}

fn spec(
    suites: Vec<Suite>,
    overrides: Vec<(String, String)>,
    matrix: Vec<(String, Vec<String>)>,
    repeats: u32,
    seed: u64,
    worlds: Option<String>,
) -> PyResult<BenchSpec> {
    Ok(BenchSpec {
        suites,
        overrides,
        matrix,
        repeats,
        seed,
        worlds: match worlds {
            Some(w) => w.parse::<WorldFilter>().map_err(usage)?,
            None => WorldFilter::all(),
        },
    })
}

fn plan(py: Python<'_>, spec: &BenchSpec) -> PyResult<bench::Plan> {
    match bench::plan(spec) {
        Ok(p) => Ok(p),
        Err(BenchError::Scenario(e)) => Err(scenario_error(py, &e)),
        Err(e @ (BenchError::Suite(_) | BenchError::Spawn(_))) => {
            Err(VffError::new_err(e.to_string()))
        }
        Err(e) => Err(usage(e.to_string())),
    }
}

/// Run a benchmark and return its rows as a dict of columns (`runs.csv`'s columns, NaN for
/// missing numbers, None for missing text). See `vff.bench`.
#[pyfunction]
#[pyo3(signature = (suites, overrides, matrix, repeats, seed, threads, worlds))]
#[allow(clippy::too_many_arguments)]
pub fn _bench<'py>(
    py: Python<'py>,
    suites: Vec<String>,
    overrides: Vec<(String, String)>,
    matrix: Vec<(String, Vec<String>)>,
    repeats: u32,
    seed: u64,
    threads: Option<usize>,
    worlds: Option<String>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let spec = spec(
            self::suites(&suites)?,
            overrides,
            matrix,
            repeats,
            seed,
            worlds,
        )?;
        let plan = plan(py, &spec)?;
        let threads = threads.unwrap_or_else(vff_io::pool::default_threads).max(1);
        let mut interrupted: Option<PyErr> = None;
        let result = py.detach(|| {
            bench::run(
                &plan,
                threads,
                |_, _| {},
                || match Python::attach(|py| py.check_signals()) {
                    Ok(()) => true,
                    Err(e) => {
                        interrupted = Some(e);
                        false
                    }
                },
            )
        });
        if let Some(e) = interrupted {
            return Err(e);
        }
        let result = result.map_err(|e| VffError::new_err(e.to_string()))?;
        columns(py, &result.rows)
    })
}

/// The rows as a dict of columns, in `runs.csv`'s order.
fn columns<'py>(py: Python<'py>, rows: &[Row]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let text = |f: &dyn Fn(&Row) -> Option<String>| -> Vec<Option<String>> {
        rows.iter().map(f).collect()
    };
    let num = |f: &dyn Fn(&Row) -> f64| -> Vec<f64> { rows.iter().map(f).collect() };
    for col in RUN_COLUMNS {
        match col {
            "suite" => d.set_item(col, text(&|r| Some(r.suite.to_owned())))?,
            "world" => d.set_item(col, text(&|r| Some(r.world.clone())))?,
            "configuration" => d.set_item(col, text(&|r| Some(r.configuration.clone())))?,
            "seed" => d.set_item(col, rows.iter().map(|r| r.seed).collect::<Vec<u64>>())?,
            "outcome" => d.set_item(col, text(&|r| Some(r.outcome.to_owned())))?,
            "expected" => d.set_item(col, text(&|r| r.expected.map(str::to_owned)))?,
            "error" => d.set_item(col, text(&|r| r.error.clone()))?,
            "time" => d.set_item(col, num(&|r| r.time))?,
            "time_to_goal" => d.set_item(col, num(&|r| r.time_to_goal))?,
            "path_length" => d.set_item(col, num(&|r| r.path_length))?,
            "reference_length" => d.set_item(col, num(&|r| r.reference_length))?,
            "path_ratio" => d.set_item(col, num(&|r| r.path_ratio))?,
            "min_clearance" => d.set_item(col, num(&|r| r.min_clearance))?,
            "zigzag_index" => d.set_item(col, num(&|r| r.zigzag_index))?,
            "score" => d.set_item(col, num(&|r| r.score))?,
            "score_vmax" => d.set_item(col, num(&|r| r.score_vmax))?,
            "v_max" => d.set_item(col, num(&|r| r.v_max))?,
            "readings_per_second" => d.set_item(col, num(&|r| r.readings_per_second))?,
            "final_distance" => d.set_item(col, num(&|r| r.final_distance))?,
            "map_precision" => d.set_item(col, num(&|r| r.map_precision))?,
            "map_recall" => d.set_item(col, num(&|r| r.map_recall))?,
            "false_blocking" => d.set_item(col, num(&|r| r.false_blocking))?,
            other => {
                return Err(VffError::new_err(format!(
                    "internal error in vff: runs.csv column `{other}` has no Python column"
                )));
            }
        }
    }
    Ok(d)
}
