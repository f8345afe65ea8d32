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

use super::encode::{Encoder, GridFrame, Item};
use super::recorder::BATCH_ITEMS;
use super::{LogLevel, RecordError};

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

/// What a [`Recorder`] that does not wait for its writer thread
/// ([`RecordOptions::drop_when_behind`](super::RecordOptions::drop_when_behind)) left out of
/// its log because the writer thread had fallen behind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Dropped {
    /// Trajectory samples (drive commands) not written: their `/robot/pose`, `/tf`,
    /// `/forces` and any `/grid` that was due with them.
    pub samples: u64,
    /// Readings not written (`/sonar` and `/sonar/cone`, fresh and extrapolated).
    pub readings: u64,
    /// VFH+ histograms not written (`/vfh`).
    pub histograms: u64,
    /// Batches of these that the writer thread's full queue turned away.
    pub batches: u64,
}

impl Dropped {
    /// Whether nothing was dropped.
    pub fn is_empty(&self) -> bool {
        self.samples == 0 && self.readings == 0 && self.histograms == 0
    }

    /// Count `item` as dropped (events and the outcome are never dropped).
    fn count(&mut self, item: &Item) {
        match item {
            Item::Sample { .. } => self.samples += 1,
            Item::Reading(_) | Item::Extrapolated { .. } => self.readings += 1,
            Item::Histogram(_) => self.histograms += 1,
            Item::Log { .. } | Item::Outcome { .. } => {}
        }
    }

    fn add(&mut self, other: &Self) {
        self.samples += other.samples;
        self.readings += other.readings;
        self.histograms += other.histograms;
        self.batches += other.batches;
    }
}

/// Drops not yet reported in the log, and the times of the first and last dropped item, s.
#[derive(Debug, Default)]
struct Unreported {
    dropped: Dropped,
    since: f64,
    until: f64,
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
    /// Drop batches the writer thread has no room for instead of waiting for it.
    pub(super) drop_when_behind: bool,
    /// Everything dropped so far.
    pub(super) dropped: Dropped,
    /// Dropped since the last batch the writer thread took.
    unreported: Unreported,
}

/// Where a [`Recorder`]'s items go.
pub(super) enum Sink<W: Write + Seek> {
    Inline(Box<Encoder<W>>),
    Thread(Background<W>),
    /// After `finish`.
    Done,
}

impl<W> Background<W> {
    /// The writer thread's side: its command queue, where it reports, and whether a full
    /// queue drops batches (`drop_when_behind`) or makes the caller wait.
    pub(super) fn new(
        tx: mpsc::SyncSender<Command>,
        done: mpsc::Receiver<Result<W, RecordError>>,
        shared: Arc<Shared>,
        drop_when_behind: bool,
    ) -> Self {
        Self {
            tx: Some(tx),
            done: Some(done),
            shared,
            pending: Vec::with_capacity(BATCH_ITEMS),
            pending_since: 0.0,
            drop_when_behind,
            dropped: Dropped::default(),
            unreported: Unreported::default(),
        }
    }

    /// Send the pending items to the writer thread; pick up its first error into `error`.
    ///
    /// When the recorder drops rather than waits and the writer thread's queue is full, the
    /// batch's samples, readings and histograms are dropped and counted (its events and
    /// outcome stay pending for the next batch), and `true` says that a grid due with them
    /// may be lost. The next batch that gets through starts with a warning event that says
    /// what was dropped.
    pub(super) fn send(&mut self, error: &mut Option<RecordError>) -> bool {
        let mut lost = false;
        if !self.pending.is_empty() {
            let (items, led) = self.take_batch();
            if !self.drop_when_behind {
                let _ = self.tell(Command::Items(items), error);
            } else {
                match self
                    .tx
                    .as_ref()
                    .map(|tx| tx.try_send(Command::Items(items)))
                {
                    Some(Ok(())) => self.unreported = Unreported::default(),
                    Some(Err(mpsc::TrySendError::Full(Command::Items(mut items)))) => {
                        if led {
                            let _ = items.remove(0);
                        }
                        lost = self.drop_batch(items);
                    }
                    // Full with another command cannot be: only items are sent here.
                    Some(Err(mpsc::TrySendError::Full(_))) => {}
                    Some(Err(mpsc::TrySendError::Disconnected(_))) | None => {
                        if error.is_none() {
                            *error = Some(writer_gone());
                        }
                    }
                }
            }
        }
        if error.is_none()
            && let Ok(mut theirs) = self.shared.error.lock()
        {
            *error = theirs.take();
        }
        lost
    }

    /// The pending items as a batch, led by the warning of what was dropped since the writer
    /// thread last took one (if anything was); whether it is so led.
    fn take_batch(&mut self) -> (Vec<Item>, bool) {
        let mut items = core::mem::replace(&mut self.pending, Vec::with_capacity(BATCH_ITEMS));
        let report = self.report();
        let led = report.is_some();
        if let Some(report) = report {
            items.insert(0, report);
        }
        (items, led)
    }

    /// The warning event for what was dropped since the writer thread last took a batch.
    fn report(&self) -> Option<Item> {
        let u = &self.unreported;
        if u.dropped.is_empty() {
            return None;
        }
        let d = u.dropped;
        let total = self.dropped;
        let message = alloc::format!(
            "the log writer fell behind: {} samples, {} readings and {} histograms from {:.3} s \
             to {:.3} s were not written ({} samples, {} readings, {} histograms dropped so far)",
            d.samples,
            d.readings,
            d.histograms,
            u.since,
            u.until,
            total.samples,
            total.readings,
            total.histograms
        );
        Some(Item::Log {
            t: u.until,
            level: LogLevel::Warning,
            message,
        })
    }

    /// Count `items` as dropped, keeping its events and outcome pending; whether a grid was
    /// among the dropped.
    fn drop_batch(&mut self, items: Vec<Item>) -> bool {
        let mut batch = Dropped {
            batches: 1,
            ..Dropped::default()
        };
        let mut grid = false;
        for item in items {
            let t = match &item {
                Item::Sample {
                    sample, grid: g, ..
                } => {
                    grid |= g.is_some();
                    sample.t
                }
                Item::Reading(r) => r.t,
                Item::Extrapolated { t, .. } => *t,
                Item::Histogram(h) => h.t,
                Item::Log { .. } | Item::Outcome { .. } => {
                    self.pending.push(item);
                    continue;
                }
            };
            if self.unreported.dropped.is_empty() && batch.is_empty() {
                self.unreported.since = t;
            }
            self.unreported.until = t;
            batch.count(&item);
        }
        self.dropped.add(&batch);
        self.unreported.dropped.add(&batch);
        grid
    }

    /// Send the pending items (waiting for room, and with the report of what was dropped, if
    /// anything was), then `command`; whether the writer thread took it (if not, `error` says
    /// the thread is gone). For what waits anyway: the end of the run, an awaited flush.
    pub(super) fn command(&mut self, command: Command, error: &mut Option<RecordError>) -> bool {
        if !self.pending.is_empty() || !self.unreported.dropped.is_empty() {
            let (items, _) = self.take_batch();
            self.unreported = Unreported::default();
            let _ = self.tell(Command::Items(items), error);
        }
        self.tell(command, error)
    }

    /// Send the pending items, then `command` if the writer thread has room for it now (a
    /// recorder that drops rather than waits); otherwise as [`Background::command`].
    pub(super) fn request(&mut self, command: Command, error: &mut Option<RecordError>) {
        let _ = self.send(error);
        if !self.drop_when_behind {
            let _ = self.tell(command, error);
            return;
        }
        match self.tx.as_ref().map(|tx| tx.try_send(command)) {
            Some(Ok(())) | Some(Err(mpsc::TrySendError::Full(_))) => {}
            Some(Err(mpsc::TrySendError::Disconnected(_))) | None => {
                if error.is_none() {
                    *error = Some(writer_gone());
                }
            }
        }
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

    /// A log in memory whose writes wait while its gate is shut, like a stuck SD card.
    #[derive(Clone, Default)]
    struct Gated {
        log: Arc<Mutex<std::io::Cursor<Vec<u8>>>>,
        shut: Arc<(Mutex<bool>, std::sync::Condvar)>,
    }

    impl Gated {
        fn shut(&self, shut: bool) {
            *self.shut.0.lock().unwrap() = shut;
            self.shut.1.notify_all();
        }
    }

    impl Write for Gated {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            let (lock, cvar) = &*self.shut;
            let mut shut = lock.lock().unwrap();
            while *shut {
                shut = cvar.wait(shut).unwrap();
            }
            self.log.lock().unwrap().write(buf)
        }

        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl Seek for Gated {
        fn seek(&mut self, pos: io::SeekFrom) -> io::Result<u64> {
            self.log.lock().unwrap().seek(pos)
        }
    }

    #[test]
    fn a_recorder_that_drops_goes_on_while_its_writer_is_stuck_and_says_what_it_dropped() {
        use crate::record::tests::{messages, on};
        use crate::record::{Recorder, TOPIC_EVENTS, TOPIC_POSE, TOPIC_SONAR};
        use vff_core::sim::run;
        let s = ideal();
        let log = Gated::default();
        let options = RecordOptions {
            drop_when_behind: true,
            chunk_size: 1024,
            ..RecordOptions::default()
        };
        let mut rec = Recorder::new(log.clone(), &s, options).unwrap();
        // From here every write waits: the writer thread sticks at its first chunk, its
        // queue fills, and a recorder that waited would hold the run there for ever.
        log.shut(true);
        let result = run(&s, &mut rec).unwrap();
        assert_eq!(result.outcome.name(), "reached");
        let dropped = rec.dropped();
        assert!(dropped.samples > 0 && dropped.readings > 0, "{dropped:?}");
        assert!(dropped.batches > 0);
        log.shut(false);
        let _ = rec.finish().unwrap();
        let bytes = log.log.lock().unwrap().get_ref().clone();
        // The log is complete and well-formed, minus what was dropped.
        let msgs = messages(&bytes);
        let poses = on(&msgs, TOPIC_POSE).count() as u64;
        assert_eq!(poses + dropped.samples, result.samples.len() as u64);
        assert!(on(&msgs, TOPIC_SONAR).count() > 0);
        // The warnings add up to the drops, and the outcome is still there.
        let mut told = (0, 0);
        for m in on(&msgs, TOPIC_EVENTS) {
            let text = m.json["message"].as_str().unwrap();
            if let Some(rest) = text.strip_prefix("the log writer fell behind: ") {
                assert_eq!(m.json["level"], 3, "{text}");
                let n: Vec<u64> = rest.split(' ').filter_map(|w| w.parse().ok()).collect();
                told.0 += n[0];
                told.1 += n[1];
            }
        }
        assert_eq!(told, (dropped.samples, dropped.readings));
        assert!(
            on(&msgs, TOPIC_EVENTS)
                .any(|m| m.json["message"].as_str().unwrap().starts_with("arrival:")),
        );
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
