//! Many independent jobs on a few threads: the runner behind `vff bench` and Python's
//! `vff.run_many`.
//!
//! Worker threads pull job indices from a shared counter, so a slow job never holds up the
//! others, and results come back in job order whatever the thread count: a run's outcome
//! depends only on its own inputs. The calling thread waits, and every `period` (and after
//! every result) it calls `tick`, which may cancel the rest (Ctrl-C, Python's signals): the
//! workers then take no new jobs, and the running ones should watch the same flag (see
//! [`CancelObserver`]). A job that panics becomes an error message, never a panic in the
//! caller.

use core::panic::AssertUnwindSafe;
use core::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use core::time::Duration;
use std::panic::catch_unwind;
use std::sync::mpsc;
use std::thread;

use vff_core::sim::Observer;

/// How a job ended when it produced no value: it panicked (with this message).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobPanic(pub String);

/// The pool could not start a single worker thread.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpawnError(pub String);

impl core::fmt::Display for SpawnError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "cannot start a worker thread: {}", self.0)
    }
}

impl core::error::Error for SpawnError {}

/// The threads to use when the caller does not say: one per available core.
pub fn default_threads() -> usize {
    thread::available_parallelism().map_or(1, core::num::NonZeroUsize::get)
}

/// The text of a panic payload.
pub fn panic_message(payload: &(dyn core::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".to_owned()
    }
}

/// Run `work(i)` for every `i` in `0..jobs` on `threads` worker threads (at least one, at most
/// `jobs`). Returns one entry per job, in job order: `None` for a job never started because
/// `cancel` was set, `Some(Err)` for one that panicked.
///
/// While the workers run, this thread calls `on_result(i, &result)` as each job finishes,
/// and `tick()` at least every `period`; `tick` returning `false` sets `cancel`.
///
/// ```
/// use core::sync::atomic::AtomicBool;
/// use core::time::Duration;
/// let cancel = AtomicBool::new(false);
/// let squares = vff_io::pool::run(5, 2, &cancel, |i| i * i, |_, _| {}, || true,
///     Duration::from_millis(50)).unwrap();
/// let values: Vec<usize> = squares.into_iter().map(|r| r.unwrap().unwrap()).collect();
/// assert_eq!(values, [0, 1, 4, 9, 16]);
/// ```
pub fn run<R: Send>(
    jobs: usize,
    threads: usize,
    cancel: &AtomicBool,
    work: impl Fn(usize) -> R + Sync,
    mut on_result: impl FnMut(usize, &Result<R, JobPanic>),
    mut tick: impl FnMut() -> bool,
    period: Duration,
) -> Result<Vec<Option<Result<R, JobPanic>>>, SpawnError> {
    let mut results: Vec<Option<Result<R, JobPanic>>> = (0..jobs).map(|_| None).collect();
    if jobs == 0 {
        return Ok(results);
    }
    let threads = threads.clamp(1, jobs);
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<(usize, Result<R, JobPanic>)>();
    let work = &work;
    let mut spawn_error = None;
    thread::scope(|s| {
        let mut spawned = 0;
        for k in 0..threads {
            let tx = tx.clone();
            let next = &next;
            let worker = move || {
                while !cancel.load(Ordering::Relaxed) {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= jobs {
                        break;
                    }
                    let r = catch_unwind(AssertUnwindSafe(|| work(i)))
                        .map_err(|p| JobPanic(panic_message(&*p)));
                    if tx.send((i, r)).is_err() {
                        break;
                    }
                }
            };
            match thread::Builder::new()
                .name(format!("vff-pool-{k}"))
                .spawn_scoped(s, worker)
            {
                Ok(_) => spawned += 1,
                Err(e) => {
                    if spawned == 0 {
                        spawn_error = Some(SpawnError(e.to_string()));
                    }
                    break;
                }
            }
        }
        drop(tx);
        loop {
            match rx.recv_timeout(period) {
                Ok((i, r)) => {
                    on_result(i, &r);
                    results[i] = Some(r);
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            if !cancel.load(Ordering::Relaxed) && !tick() {
                cancel.store(true, Ordering::Relaxed);
            }
        }
    });
    match spawn_error {
        Some(e) => Err(e),
        None => Ok(results),
    }
}

/// An observer that stops a run once a flag is set (a cancelled pool, Ctrl-C).
#[derive(Debug, Clone, Copy)]
pub struct CancelObserver<'a> {
    /// The flag.
    pub cancel: &'a AtomicBool,
}

impl Observer for CancelObserver<'_> {
    fn keep_going(&mut self, _t: f64) -> bool {
        !self.cancel.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: Duration = Duration::from_millis(5);

    #[test]
    fn results_come_back_in_job_order_for_any_thread_count() {
        for threads in [1, 2, 3, 16] {
            let cancel = AtomicBool::new(false);
            let r = run(20, threads, &cancel, |i| i * 3, |_, _| {}, || true, P).unwrap();
            let v: Vec<usize> = r.into_iter().map(|x| x.unwrap().unwrap()).collect();
            assert_eq!(v, (0..20).map(|i| i * 3).collect::<Vec<_>>(), "{threads}");
        }
    }

    #[test]
    fn a_panicking_job_is_an_error_and_the_others_finish() {
        let cancel = AtomicBool::new(false);
        let r = run(
            6,
            2,
            &cancel,
            |i| {
                if i == 3 {
                    panic!("job three broke");
                }
                i
            },
            |_, _| {},
            || true,
            P,
        )
        .unwrap();
        assert_eq!(r[3], Some(Err(JobPanic("job three broke".to_owned()))));
        assert_eq!(r[5], Some(Ok(5)));
    }

    #[test]
    fn a_tick_that_says_stop_leaves_the_rest_unstarted() {
        let cancel = AtomicBool::new(false);
        let seen = core::cell::Cell::new(0);
        let r = run(
            1000,
            1,
            &cancel,
            |i| {
                thread::sleep(Duration::from_millis(1));
                i
            },
            |_, _| seen.set(seen.get() + 1),
            || seen.get() < 3,
            P,
        )
        .unwrap();
        let done = r.iter().filter(|x| x.is_some()).count();
        assert!((3..1000).contains(&done), "{done}");
        assert!(r.last().unwrap().is_none());
        assert!(cancel.load(Ordering::Relaxed));
    }

    #[test]
    fn no_jobs_is_no_results() {
        let cancel = AtomicBool::new(false);
        let r = run(0, 4, &cancel, |i| i, |_, _| {}, || true, P).unwrap();
        assert!(r.is_empty());
    }
}
