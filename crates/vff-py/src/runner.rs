//! Running scenarios: `run` (one, optionally recorded) and `run_many` (a pool of Rust
//! threads), both with the GIL released and interruptible with Ctrl-C.
//!
//! Every setup is built (and validated) while the scenario is created, so the threads only
//! read `Setup`s owned by frozen Python objects that stay alive for the whole call.
//!
//! Cancellation: a run's [`Observer::keep_going`] is called at every control update. In
//! `run` the calling thread (normally Python's main thread) takes the GIL back every
//! [`SIGNAL_CHECK_PERIOD`] to let Python run its signal handlers; in `run_many` the waiting
//! thread does that while the workers run, and a `KeyboardInterrupt` sets an [`AtomicBool`]
//! that every worker's observer reads, so they all stop at their next control update.

use core::panic::AssertUnwindSafe;
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::panic::catch_unwind;
use std::path::PathBuf;
use std::time::Instant;

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use vff_core::metrics::{Outcome, Sample};
use vff_core::navigator::Navigator;
use vff_core::sim::{
    NoObserver, Observer, ReadingRecord, RunResult, Setup, SimError, run as sim_run,
};
use vff_io::load::{file_safe_name, unique_name};
use vff_io::pool::CancelObserver;
use vff_io::record::live::{Discard, LiveView, Pace};
use vff_io::record::{RecordOptions, Recorder};

use crate::errors::{VffError, guard, panic_message, record_error, sim_error};
use crate::result::PyRunResult;
use crate::scenario::PyScenario;

/// How often a running simulation lets Python look at pending signals (Ctrl-C).
const SIGNAL_CHECK_PERIOD: Duration = Duration::from_millis(50);

/// Control updates between two looks at the clock in [`SignalCheck`].
const CLOCK_EVERY: u32 = 64;

/// Forwards to `inner`; stops the run when Python reports a pending exception (Ctrl-C).
struct SignalCheck<'a, O: Observer> {
    inner: &'a mut O,
    calls: u32,
    last: Instant,
    interrupted: Option<PyErr>,
}

impl<'a, O: Observer> SignalCheck<'a, O> {
    fn new(inner: &'a mut O) -> Self {
        Self {
            inner,
            calls: 0,
            last: Instant::now(),
            interrupted: None,
        }
    }
}

impl<O: Observer> Observer for SignalCheck<'_, O> {
    fn on_sample(&mut self, sample: &Sample, navigator: &Navigator) {
        self.inner.on_sample(sample, navigator);
    }
    fn on_reading(&mut self, reading: &ReadingRecord, navigator: &Navigator) {
        self.inner.on_reading(reading, navigator);
    }
    fn on_outcome(&mut self, outcome: &Outcome) {
        self.inner.on_outcome(outcome);
    }
    fn keep_going(&mut self, t: f64) -> bool {
        self.calls = self.calls.wrapping_add(1);
        if self.calls.is_multiple_of(CLOCK_EVERY) && self.last.elapsed() >= SIGNAL_CHECK_PERIOD {
            self.last = Instant::now();
            if let Err(e) = Python::attach(|py| py.check_signals()) {
                self.interrupted = Some(e);
                return false;
            }
        }
        self.inner.keep_going(t)
    }
}

/// Why a run in the pool produced no result.
enum Failure {
    Sim(SimError),
    Panic(String),
    /// The run's log could not be created or finished.
    Record(PathBuf, vff_io::record::RecordError),
}

/// One run with `observer`, a panic caught.
fn run_caught(setup: &Setup, observer: &mut dyn Observer) -> Result<RunResult, Failure> {
    match catch_unwind(AssertUnwindSafe(|| sim_run(setup, observer))) {
        Ok(Ok(r)) => Ok(r),
        Ok(Err(e)) => Err(Failure::Sim(e)),
        Err(payload) => Err(Failure::Panic(panic_message(&*payload))),
    }
}

fn failure_error(py: Python<'_>, scenario: &PyScenario, f: &Failure) -> PyErr {
    match f {
        Failure::Sim(e) => sim_error(py, &scenario.inner, e),
        Failure::Panic(m) => VffError::new_err(format!(
            "internal error in vff (please report it): {m} (scenario {:?})",
            scenario.display_name()
        )),
        Failure::Record(path, e) => record_error(py, path, e),
    }
}

/// Run the scenario `sc` to its outcome; with `record` (a path), write the run's MCAP log
/// there; with `live` (`HOST:PORT`), stream it to the Foxglove app while it runs, paced to
/// `speed` times real time (`"max"`: unpaced). The GIL is released while it runs; Ctrl-C
/// raises KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (sc, *, record = None, live = None, speed = None))]
pub fn run(
    py: Python<'_>,
    sc: &Bound<'_, PyAny>,
    record: Option<PathBuf>,
    live: Option<String>,
    speed: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyRunResult> {
    guard(|| {
        let sc = expect_scenario(sc, "run")?;
        let scenario = sc.get();
        let setup = &scenario.setup;
        let pace = parse_speed(speed, live.is_some())?;
        // The server lives until the run's messages have gone out (it stops when dropped).
        let view = match &live {
            Some(addr) => {
                Some(LiveView::start(addr).map_err(|e| VffError::new_err(e.to_string()))?)
            }
            None => None,
        };
        let handle = view.as_ref().map(|v| v.handle(pace));
        let (result, interrupted) = match (&record, handle) {
            (None, None) => py.detach(|| {
                let mut inner = NoObserver;
                let mut obs = SignalCheck::new(&mut inner);
                let r = run_caught(setup, &mut obs);
                (r, obs.interrupted)
            }),
            (None, Some(handle)) => {
                let options = RecordOptions {
                    live: Some(handle),
                    ..RecordOptions::default()
                };
                let mut recorder = Recorder::new(Discard::default(), setup, options)
                    .map_err(|e| VffError::new_err(format!("live view: {e}")))?;
                let (r, interrupted) = py.detach(|| {
                    let mut obs = SignalCheck::new(&mut recorder);
                    let r = run_caught(setup, &mut obs);
                    (r, obs.interrupted)
                });
                let _ = recorder.finish();
                (r, interrupted)
            }
            (Some(path), handle) => {
                let options = RecordOptions {
                    scenario_toml: Some(
                        scenario
                            .inner
                            .to_toml_string()
                            .map_err(|e| crate::errors::scenario_error(py, &e))?,
                    ),
                    live: handle,
                    ..RecordOptions::default()
                };
                let mut recorder = Recorder::create(path, setup, options)
                    .map_err(|e| record_error(py, path, &e))?;
                let (r, interrupted) = py.detach(|| {
                    let mut obs = SignalCheck::new(&mut recorder);
                    let r = run_caught(setup, &mut obs);
                    (r, obs.interrupted)
                });
                // Finish the log whatever happened, so the file is complete.
                let finished = recorder.finish();
                if interrupted.is_none() && r.is_ok() {
                    let _ = finished.map_err(|e| record_error(py, path, &e))?;
                }
                (r, interrupted)
            }
        };
        drop(view);
        if let Some(e) = interrupted {
            return Err(e);
        }
        let inner = result.map_err(|f| failure_error(py, scenario, &f))?;
        Ok(PyRunResult {
            inner,
            scenario: sc.clone().unbind(),
        })
    })
}

fn expect_scenario<'a, 'py>(
    obj: &'a Bound<'py, PyAny>,
    what: &str,
) -> PyResult<&'a Bound<'py, PyScenario>> {
    obj.cast::<PyScenario>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what} expects a vff.Scenario, got `{}`",
            obj.get_type()
                .name()
                .map_or_else(|_| "?".to_owned(), |n| n.to_string())
        ))
    })
}

/// What the pool hands back to the thread that holds the Python objects.
struct Pooled {
    results: Vec<Option<Result<RunResult, Failure>>>,
    interrupted: Option<PyErr>,
    spawn_error: Option<String>,
}

/// Where one run of `run_many` is recorded: the log's path and the scenario's text.
struct LogTo {
    path: PathBuf,
    scenario_toml: String,
}

/// One run of `run_many`, recorded to `log` if given (the log finished whatever happened).
fn run_job(setup: &Setup, cancel: &AtomicBool, log: Option<&LogTo>) -> Result<RunResult, Failure> {
    let mut stop = CancelObserver { cancel };
    let Some(log) = log else {
        return run_caught(setup, &mut stop);
    };
    let options = RecordOptions {
        scenario_toml: Some(log.scenario_toml.clone()),
        ..RecordOptions::default()
    };
    let mut rec = Recorder::create(&log.path, setup, options)
        .map_err(|e| Failure::Record(log.path.clone(), e))?;
    let r = run_caught(setup, &mut (&mut stop, &mut rec));
    let finished = rec.finish();
    let r = r?;
    match finished {
        Ok(_) => Ok(r),
        Err(e) => Err(Failure::Record(log.path.clone(), e)),
    }
}

/// Run every setup on `threads` worker threads of [`vff_io::pool`], while this thread waits
/// and lets Python check its signals. The first real failure cancels the runs not started.
/// With `logs`, run `i` is recorded to `logs[i]`.
fn pool(setups: &[&Setup], threads: usize, logs: Option<&[LogTo]>) -> Pooled {
    let cancel = AtomicBool::new(false);
    let mut interrupted = None;
    let mut last_check = Instant::now();
    let results = vff_io::pool::run(
        setups.len(),
        threads,
        &cancel,
        |i| {
            let r = run_job(setups[i], &cancel, logs.and_then(|l| l.get(i)));
            if matches!(&r, Err(Failure::Panic(_) | Failure::Record(..)))
                || matches!(&r, Err(Failure::Sim(e)) if !matches!(e, SimError::Cancelled { .. }))
            {
                // Fail fast: the first failure is what run_many raises.
                cancel.store(true, Ordering::Relaxed);
            }
            r
        },
        |_, _| {},
        || {
            if interrupted.is_none() && last_check.elapsed() >= SIGNAL_CHECK_PERIOD {
                last_check = Instant::now();
                if let Err(e) = Python::attach(|py| py.check_signals()) {
                    interrupted = Some(e);
                    return false;
                }
            }
            true
        },
        SIGNAL_CHECK_PERIOD,
    );
    match results {
        Ok(results) => Pooled {
            results: results
                .into_iter()
                .map(|r| r.map(|r| r.unwrap_or_else(|p| Err(Failure::Panic(p.0)))))
                .collect(),
            interrupted,
            spawn_error: None,
        },
        Err(e) => Pooled {
            results: Vec::new(),
            interrupted,
            spawn_error: Some(e.to_string()),
        },
    }
}

/// Run every scenario of `scenarios` (an iterable of vff.Scenario) on `threads` Rust
/// threads (None: one per available core) with the GIL released. Returns the results in
/// input order. With `record_dir`, every run's MCAP log goes to `record_dir/NAME.mcap`
/// (the folder is created; NAME is the scenario's name made file-safe, `NAME-2`, ... when
/// names repeat), recorded on the worker threads at once. The first failing run (or log)
/// stops the others and its error is raised, with a note naming the scenario; Ctrl-C stops
/// every run and raises KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (scenarios, *, threads = None, record_dir = None))]
pub fn run_many(
    py: Python<'_>,
    scenarios: &Bound<'_, PyAny>,
    threads: Option<&Bound<'_, PyAny>>,
    record_dir: Option<PathBuf>,
) -> PyResult<Vec<PyRunResult>> {
    guard(|| {
        let threads = thread_count(threads)?;
        let iter = scenarios.try_iter().map_err(|_| {
            PyTypeError::new_err("run_many expects an iterable of vff.Scenario objects")
        })?;
        let mut items: Vec<Bound<'_, PyScenario>> = Vec::new();
        for (i, obj) in iter.enumerate() {
            let obj = obj?;
            let sc = obj.cast::<PyScenario>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "run_many expects vff.Scenario objects; item {i} is `{}`",
                    obj.get_type()
                        .name()
                        .map_or_else(|_| "?".to_owned(), |n| n.to_string())
                ))
            })?;
            items.push(sc.clone());
        }
        if items.is_empty() {
            return Ok(Vec::new());
        }
        let setups: Vec<&Setup> = items.iter().map(|b| &b.get().setup).collect();
        let threads = threads.min(setups.len());
        let logs = match &record_dir {
            None => None,
            Some(dir) => {
                if let Err(e) = std::fs::create_dir_all(dir) {
                    let err = crate::errors::RecordError::new_err(format!(
                        "cannot create the folder `{}` for the logs: {e}",
                        dir.display()
                    ));
                    err.value(py).setattr("path", dir.display().to_string())?;
                    return Err(err);
                }
                let mut used = std::collections::HashMap::new();
                let mut logs = Vec::with_capacity(items.len());
                for sc in &items {
                    let sc = sc.get();
                    let name = file_safe_name(&sc.display_name());
                    let stem = unique_name(&mut used, &name);
                    logs.push(LogTo {
                        path: dir.join(format!("{stem}.mcap")),
                        scenario_toml: sc
                            .inner
                            .to_toml_string()
                            .map_err(|e| crate::errors::scenario_error(py, &e))?,
                    });
                }
                Some(logs)
            }
        };
        let pooled = py.detach(|| pool(&setups, threads, logs.as_deref()));
        if let Some(e) = pooled.interrupted {
            return Err(e);
        }
        if let Some(m) = pooled.spawn_error {
            return Err(VffError::new_err(m));
        }
        // The first real failure, in input order.
        let failed = pooled
            .results
            .iter()
            .enumerate()
            .find_map(|(i, r)| match r {
                Some(Err(Failure::Sim(SimError::Cancelled { .. }))) => None,
                Some(Err(f)) => Some((i, f)),
                _ => None,
            });
        if let Some((i, f)) = failed {
            let sc = items[i].get();
            let err = failure_error(py, sc, f);
            err.add_note(
                py,
                format!("in run_many: scenario {i} ({:?})", sc.display_name()),
            )?;
            return Err(err);
        }
        let mut out = Vec::with_capacity(items.len());
        for (sc, r) in items.iter().zip(pooled.results) {
            match r {
                Some(Ok(inner)) => out.push(PyRunResult {
                    inner,
                    scenario: sc.clone().unbind(),
                }),
                // Unreachable unless a worker died: say so rather than panic.
                _ => {
                    return Err(VffError::new_err(format!(
                        "internal error in vff: no result for scenario {:?}",
                        sc.get().display_name()
                    )));
                }
            }
        }
        Ok(out)
    })
}

/// `threads`: None -> the available parallelism; else an int >= 1.
fn thread_count(threads: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
    let Some(obj) = threads.filter(|t| !t.is_none()) else {
        return Ok(vff_io::pool::default_threads());
    };
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(PyTypeError::new_err("threads must be an int >= 1 or None"));
    }
    let n: i64 = obj
        .extract()
        .map_err(|_| PyTypeError::new_err("threads must be an int >= 1 or None"))?;
    if n < 1 {
        return Err(PyValueError::new_err(format!(
            "threads must be >= 1 (or None for one per core), got {n}"
        )));
    }
    Ok(usize::try_from(n).unwrap_or(usize::MAX))
}

/// Benchmark helper: run `sc` `n` times in Rust with the GIL released, without building
/// Python results; returns the total wall time, s.
#[pyfunction]
pub fn _bench_run(py: Python<'_>, sc: &Bound<'_, PyAny>, n: usize) -> PyResult<f64> {
    guard(|| {
        let sc = expect_scenario(sc, "_bench_run")?;
        let scenario = sc.get();
        let setup = &scenario.setup;
        let (elapsed, failure) = py.detach(|| {
            let start = Instant::now();
            for _ in 0..n {
                if let Err(f) = run_caught(setup, &mut NoObserver) {
                    return (start.elapsed(), Some(f));
                }
            }
            (start.elapsed(), None)
        });
        if let Some(f) = failure {
            return Err(failure_error(py, scenario, &f));
        }
        Ok(elapsed.as_secs_f64())
    })
}

/// The built-in scenarios' names, in a fixed order.
#[pyfunction]
pub fn list_scenarios() -> Vec<&'static str> {
    vff_core::scenario::builtin_names().collect()
}

/// `speed`: a number > 0 (times real time) or `"max"`; only with `live`.
fn parse_speed(speed: Option<&Bound<'_, PyAny>>, live: bool) -> PyResult<Pace> {
    let Some(speed) = speed else {
        return Ok(Pace::Speed(1.0));
    };
    if !live {
        return Err(PyValueError::new_err(
            "speed paces a live view: give live=\"127.0.0.1:8765\" too",
        ));
    }
    if let Ok(text) = speed.extract::<String>() {
        return if text == "max" {
            Ok(Pace::Max)
        } else {
            Err(PyValueError::new_err(format!(
                "speed = {text:?}: expected a number > 0 or \"max\""
            )))
        };
    }
    match speed.extract::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(Pace::Speed(x)),
        _ => Err(PyValueError::new_err(format!(
            "speed = {}: expected a number > 0 or \"max\"",
            speed
                .repr()
                .map_or_else(|_| "?".to_owned(), |r| r.to_string())
        ))),
    }
}
