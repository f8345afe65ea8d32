//! The writer thread of a `Recorder`: the commands it is sent, the pool of idle writer
//! threads that later recorders reuse, and the errors it reports.

use alloc::borrow::ToOwned;
use alloc::boxed::Box;
use alloc::string::ToString;
use alloc::vec::Vec;
use core::sync::atomic::{AtomicU32, Ordering};
use std::io::{self, Seek, Write};
use std::sync::{Arc, Mutex, mpsc};
use std::thread;

use mcap::McapError;

use super::RecordError;
use super::encode::{Encoder, GridFrame, Item};
use super::recorder::BATCH_ITEMS;

// For the links of the docs.
#[cfg(doc)]
use super::Recorder;

/// What the writer thread is told.
pub(super) enum Command {
    /// Items to write, in order.
    Items(Vec<Item>),
    /// Write the items so far, close the chunk, flush the writer, and answer (if asked to).
    Flush(Option<mpsc::SyncSender<Result<(), RecordError>>>),
    /// The run is over: write the end (with the last grid when the run had no outcome), the
    /// summary and the index, and return the writer.
    Finish(Option<Box<GridFrame>>),
}

/// What the writer thread reports as it goes.
#[derive(Debug, Default)]
pub(super) struct Shared {
    /// Messages written so far.
    pub(super) messages: AtomicU32,
    /// A copy of the first write error, once there is one.
    error: Mutex<Option<RecordError>>,
}

/// The writer thread of a [`Recorder`] and the items not yet sent to it.
pub(super) struct Background<W> {
    pub(super) tx: Option<mpsc::SyncSender<Command>>,
    /// Where the writer thread hands back the writer (or the first error) when it is done.
    pub(super) done: Option<mpsc::Receiver<Result<W, RecordError>>>,
    pub(super) shared: Arc<Shared>,
    pub(super) pending: Vec<Item>,
    /// Time of the first pending item, s.
    pub(super) pending_since: f64,
}

/// Where a [`Recorder`]'s items go.
pub(super) enum Sink<W: Write + Seek> {
    Inline(Box<Encoder<W>>),
    Thread(Background<W>),
    /// After `finish`.
    Done,
}

impl<W> Background<W> {
    /// Send the pending items to the writer thread; pick up its first error into `error`.
    pub(super) fn send(&mut self, error: &mut Option<RecordError>) {
        if !self.pending.is_empty() {
            let items = core::mem::replace(&mut self.pending, Vec::with_capacity(BATCH_ITEMS));
            let _ = self.tell(Command::Items(items), error);
        }
        if error.is_none()
            && let Ok(mut theirs) = self.shared.error.lock()
        {
            *error = theirs.take();
        }
    }

    /// Send the pending items, then `command`; whether the writer thread took it (if not,
    /// `error` says the thread is gone).
    pub(super) fn command(&mut self, command: Command, error: &mut Option<RecordError>) -> bool {
        self.send(error);
        self.tell(command, error)
    }

    /// Send `command` alone; see [`Background::command`].
    pub(super) fn tell(&self, command: Command, error: &mut Option<RecordError>) -> bool {
        let sent = self.tx.as_ref().is_some_and(|tx| tx.send(command).is_ok());
        if !sent && error.is_none() {
            *error = Some(writer_gone());
        }
        sent
    }
}

/// A recorder's writer job: it runs on a worker thread and returns what hands its result
/// over, which the worker calls once it is idle again.
type Job = Box<dyn FnOnce() -> Box<dyn FnOnce() + Send> + Send>;

/// Idle writer threads at most kept for later recorders.
const IDLE_WORKERS: usize = 8;

/// Writer threads waiting for their next recorder: starting a thread for each log cost about
/// as much as writing a short log.
static IDLE: Mutex<Vec<mpsc::Sender<Job>>> = Mutex::new(Vec::new());

/// Run `job` on an idle writer thread, or on a new one.
pub(super) fn run_on_worker(job: Job) -> io::Result<()> {
    let idle = IDLE.lock().ok().and_then(|mut idle| idle.pop());
    let job = match idle {
        Some(worker) => match worker.send(job) {
            Ok(()) => return Ok(()),
            // That worker is gone; start another.
            Err(mpsc::SendError(job)) => job,
        },
        None => job,
    };
    let (tx, rx) = mpsc::channel::<Job>();
    tx.send(job)
        .map_err(|_| io::Error::other("the new worker's queue closed"))?;
    let _detached = thread::Builder::new()
        .name("vff-record".to_owned())
        .spawn(move || worker(&rx, &tx))?;
    Ok(())
}

/// A writer thread: run jobs, and between them wait in [`IDLE`] (or end if it is full).
fn worker(rx: &mpsc::Receiver<Job>, me: &mpsc::Sender<Job>) {
    while let Ok(job) = rx.recv() {
        // A panic drops the job's result channel: its recorder then reports the writer gone.
        let deliver = std::panic::catch_unwind(core::panic::AssertUnwindSafe(job));
        let parked = match IDLE.lock() {
            Ok(mut idle) if idle.len() < IDLE_WORKERS => {
                idle.push(me.clone());
                true
            }
            _ => false,
        };
        // Deliver after parking, so the recorder that waited can hand its successor this
        // thread.
        if let Ok(deliver) = deliver {
            deliver();
        }
        if !parked {
            return;
        }
    }
}

/// The writer thread: encodes and writes every item it is sent, until told to finish (or
/// until the recorder is dropped, when it finishes too).
pub(super) fn serve<W: Write + Seek>(
    mut encoder: Encoder<W>,
    rx: &mpsc::Receiver<Command>,
    shared: &Shared,
) -> Result<W, RecordError> {
    let mut reported = false;
    while let Ok(command) = rx.recv() {
        match command {
            Command::Items(items) => {
                for item in items {
                    encoder.apply(item);
                }
            }
            Command::Flush(reply) => {
                let result = encoder.flush();
                if let Some(reply) = reply {
                    let _ = reply.send(result);
                }
            }
            Command::Finish(grid) => return encoder.finish(grid.as_deref()),
        }
        shared.messages.store(encoder.sequence, Ordering::Relaxed);
        if !reported
            && let Some(e) = &encoder.error
            && let Ok(mut slot) = shared.error.lock()
        {
            *slot = Some(copy_error(e));
            reported = true;
        }
    }
    encoder.finish(None)
}

/// The error a recorder reports when its writer thread is gone.
pub(super) fn writer_gone() -> RecordError {
    RecordError::Write(McapError::Io(io::Error::other(
        "the log writer thread stopped",
    )))
}

/// A copy of a write error (the original stays where it happened), as an I/O error of the
/// same kind and text.
pub(super) fn copy_error(e: &RecordError) -> RecordError {
    let io = match e {
        RecordError::Write(McapError::Io(io)) => io::Error::new(io.kind(), io.to_string()),
        RecordError::Write(other) => io::Error::other(other.to_string()),
        RecordError::Create { source, .. } => io::Error::new(source.kind(), e.to_string()),
        other => io::Error::other(other.to_string()),
    };
    RecordError::Write(McapError::Io(io))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::RecordOptions;
    use crate::record::tests::{ideal, record};
    use alloc::vec;
    use vff_core::math::Vec2;
    use vff_core::sim::{SensorKind, Setup};
    use vff_core::world::{Motion, Obstacle, Shape, World};

    /// The scenes of the mode tests: the ideal sensor, the rotating sonar, a moving obstacle.
    fn mode_scenes() -> Vec<Setup> {
        let mut rotating = ideal();
        rotating.sensor = SensorKind::Rotating;
        let mut moving = ideal();
        let walker = Obstacle::moving(
            Shape::circle(Vec2::new(-0.5, 1.5), 0.1).unwrap(),
            Motion::ConstantVelocity {
                velocity: Vec2::new(0.0, -0.2),
            },
        )
        .unwrap();
        moving.world = World::new(vec![walker]).unwrap();
        vec![ideal(), rotating, moving]
    }

    #[test]
    fn the_writer_thread_writes_the_same_bytes_as_inline_recording() {
        for s in mode_scenes() {
            let inline = record(
                &s,
                RecordOptions {
                    background: false,
                    ..RecordOptions::default()
                },
            );
            let background = record(&s, RecordOptions::default());
            assert_eq!(inline.0.samples, background.0.samples);
            assert!(inline.1.len() > 1000);
            assert!(
                inline.1 == background.1,
                "{:?}: the logs differ ({} and {} bytes)",
                s.sensor,
                inline.1.len(),
                background.1.len()
            );
        }
    }
}
