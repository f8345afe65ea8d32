//! The `Recorder`: the front that the simulator or the robot loop calls. It copies what
//! the log needs into `Item`s and hands them to the `Encoder`, inline or on the writer
//! thread.

use alloc::borrow::ToOwned;
use alloc::boxed::Box;
use alloc::format;
use alloc::string::ToString;
use alloc::vec::Vec;
use core::fmt;
use core::sync::atomic::Ordering;
use std::fs::File;
use std::io::{self, BufWriter, Seek, Write};
use std::path::Path;
use std::sync::{Arc, mpsc};

use mcap::McapError;

use vff_core::grid::CertaintyGrid;
use vff_core::math::Pose2;
use vff_core::metrics::{Outcome, Sample};
use vff_core::navigator::Navigator;
use vff_core::sim::{Observer, ReadingRecord, Severity};

use super::encode::{Encoder, GridEvidence, GridFrame, GridMeta, Item};
use super::writer::{
    Background, Command, Dropped, Shared, Sink, copy_error, run_on_worker, serve, writer_gone,
};
use super::{LogLevel, RecordError, RecordOptions, RecordScene, TIME_SLACK};

/// The grid as last seen, and when it was last written.
#[derive(Debug, Default)]
struct GridTrack {
    cells: Vec<u8>,
    /// The log-odds as last seen, when the grid keeps evidence (else empty, never copied).
    logodds: Vec<f32>,
    /// The prior's log-odds, when the grid keeps evidence.
    prior: Option<f32>,
    /// The grid's revision when `cells` was last compared with it.
    revision: Option<u64>,
    meta: Option<GridMeta>,
    /// When the cells last changed, s.
    time: f64,
    dirty: bool,
    written: Option<f64>,
}

/// Records a run into an MCAP log; see the [module docs](super) for what goes in.
///
/// Implements [`Observer`], so `sim::run(&setup, &mut recorder)` records a run. Call
/// [`Recorder::finish`] afterwards.
///
/// By default ([`RecordOptions::background`]) the messages are built, compressed and
/// written on a thread of the recorder's own: an observer call only copies the sample or
/// reading (and the grid when it is due) into a queue, so recording barely slows the run
/// or the robot loop, and a slow disk never stalls it. The queue is bounded: a writer that
/// falls far behind makes the observer calls wait rather than eat memory, or, with
/// [`RecordOptions::drop_when_behind`] (the robot's), drops samples and readings and counts
/// them ([`Recorder::dropped`], and a warning in `/events`).
pub struct Recorder<W: Write + Seek> {
    sink: Sink<W>,
    /// How old the first queued item may get before the batch goes to the writer thread, s.
    batch_age: f64,
    /// Holds a live-viewed simulation to the wall clock.
    #[cfg(feature = "live")]
    pacer: Option<Pacer>,
    grid: GridTrack,
    grid_period: f64,
    grid_min_period: f64,
    cycle: u64,
    skipped: u64,
    outcome_seen: bool,
    /// When the next VFH+ histogram is due, s.
    next_vfh: f64,
    /// The first write error seen by this side (a copy of the writer thread's).
    error: Option<RecordError>,
}

impl<W: Write + Seek> fmt::Debug for Recorder<W> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mode = match self.sink {
            Sink::Inline(_) => "inline",
            Sink::Thread(_) => "background",
            Sink::Done => "finished",
        };
        f.debug_struct("Recorder")
            .field("mode", &mode)
            .field("error", &self.error)
            .finish_non_exhaustive()
    }
}

impl Recorder<BufWriter<File>> {
    /// Create (or truncate) the log file at `path` and start recording into it.
    ///
    /// Everything that can fail before the run does fail here, with the path in the error:
    /// the file is created and the header, schemas, channels, metadata and first messages are
    /// flushed to it.
    pub fn create(
        path: impl AsRef<Path>,
        scene: impl Into<RecordScene>,
        options: RecordOptions,
    ) -> Result<Self, RecordError> {
        let path = path.as_ref();
        let scene = scene.into();
        // Check the options before touching the file system.
        options.validate()?;
        scene.validate()?;
        let at = |source: io::Error| RecordError::Create {
            path: path.to_path_buf(),
            source,
        };
        let file = File::create(path).map_err(at)?;
        Recorder::new(BufWriter::new(file), scene, options).map_err(|e| match e {
            RecordError::Write(McapError::Io(source)) => at(source),
            RecordError::Write(other) => at(io::Error::other(other.to_string())),
            other => other,
        })
    }
}

/// Items queued on the caller's side before they go to the writer thread in one batch ...
pub(super) const BATCH_ITEMS: usize = 256;
/// ... or once the oldest queued item is this old (simulated or loop time), s, so a robot's
/// log lags its loop by at most about this much.
const BATCH_AGE: f64 = 0.5;
/// ... and while a live view watches, so what it shows lags the run by at most about this
/// much, s.
#[cfg(feature = "live")]
const LIVE_BATCH_AGE: f64 = 0.02;
/// Batches the writer thread may fall behind before the observer calls wait for it.
const QUEUE_BATCHES: usize = 16;

impl<W: Write + Seek + Send + 'static> Recorder<W> {
    /// Start recording into `writer`: writes the header, the schemas and channels, the
    /// metadata, the `start` event, the scene and (for the ring and ideal sensors) the static
    /// `robot -> sonar` transform, flushes, and then (with [`RecordOptions::background`])
    /// starts the writer thread.
    pub fn new(
        writer: W,
        scene: impl Into<RecordScene>,
        options: RecordOptions,
    ) -> Result<Self, RecordError> {
        let background = options.background;
        let drop_when_behind = options.drop_when_behind;
        #[cfg(feature = "live")]
        let (batch_age, pacer) = match options.live.as_ref().map(|l| l.pace) {
            Some(pace) => (LIVE_BATCH_AGE, Pacer::new(pace)),
            None => (BATCH_AGE, None),
        };
        #[cfg(not(feature = "live"))]
        let batch_age = BATCH_AGE;
        let grid_period = options.grid_period;
        let grid_min_period = options.grid_min_period;
        let encoder = Encoder::new(writer, scene.into(), options)?;
        let sink = if background {
            let shared = Arc::new(Shared::default());
            shared.messages.store(encoder.sequence, Ordering::Relaxed);
            let (tx, rx) = mpsc::sync_channel(QUEUE_BATCHES);
            let theirs = Arc::clone(&shared);
            let (done_tx, done) = mpsc::sync_channel(1);
            run_on_worker(Box::new(move || {
                let result = serve(encoder, &rx, &theirs);
                Box::new(move || {
                    let _ = done_tx.send(result);
                })
            }))
            .map_err(|e| {
                RecordError::Write(McapError::Io(io::Error::new(
                    e.kind(),
                    format!("cannot start the log writer thread: {e}"),
                )))
            })?;
            Sink::Thread(Background::new(tx, done, shared, drop_when_behind))
        } else {
            Sink::Inline(Box::new(encoder))
        };
        Ok(Self {
            sink,
            batch_age,
            #[cfg(feature = "live")]
            pacer,
            grid: GridTrack::default(),
            grid_period,
            grid_min_period,
            cycle: 0,
            skipped: 0,
            outcome_seen: false,
            next_vfh: 0.0,
            error: None,
        })
    }

    /// The first write error met so far (recording stopped there), if any. With the writer
    /// thread, an error shows here once the batch it happened in has been handed over (at
    /// most about half a second of run time later) or after [`Recorder::flush`];
    /// [`Recorder::finish`] always reports it.
    pub fn error(&self) -> Option<&RecordError> {
        match &self.sink {
            Sink::Inline(e) => e.error.as_ref(),
            Sink::Thread(_) | Sink::Done => self.error.as_ref(),
        }
    }

    /// What was left out of the log so far because the writer thread had fallen behind
    /// (only with [`RecordOptions::drop_when_behind`]; the log's `/events` say it too).
    pub fn dropped(&self) -> Dropped {
        match &self.sink {
            Sink::Thread(b) => b.dropped,
            Sink::Inline(_) | Sink::Done => Dropped::default(),
        }
    }

    /// Messages written so far (with the writer thread: those it has written, not those still
    /// queued).
    pub fn message_count(&self) -> u32 {
        match &self.sink {
            Sink::Inline(e) => e.sequence,
            Sink::Thread(b) => b.shared.messages.load(Ordering::Relaxed),
            Sink::Done => 0,
        }
    }

    /// Write everything recorded so far, close the current chunk and flush the writer, so it
    /// all survives a crash (a robot may call this every few seconds). With the writer thread
    /// this waits until the thread has done so.
    /// After a write error, returns that error again (recording stays stopped).
    pub fn flush(&mut self) -> Result<(), RecordError> {
        match &mut self.sink {
            Sink::Inline(e) => e.flush(),
            Sink::Thread(b) => {
                let _ = b.send(&mut self.error);
                if let Some(e) = &self.error {
                    return Err(copy_error(e));
                }
                let (reply, answer) = mpsc::sync_channel(1);
                let result = if b.tell(Command::Flush(Some(reply)), &mut self.error) {
                    answer.recv().unwrap_or_else(|_| Err(writer_gone()))
                } else {
                    Err(writer_gone())
                };
                if let Err(e) = &result {
                    let _ = self.error.get_or_insert_with(|| copy_error(e));
                }
                result
            }
            Sink::Done => Ok(()),
        }
    }

    /// Ask for a [`Recorder::flush`] without waiting for it: the writer thread writes what
    /// is queued, closes the chunk and flushes the writer when it gets there, while the caller
    /// goes on (a robot's control loop calls this every few seconds). An error it meets shows
    /// in [`Recorder::error`] later and in [`Recorder::finish`]. Without the writer thread
    /// this is [`Recorder::flush`], its error kept the same way.
    pub fn request_flush(&mut self) {
        match &mut self.sink {
            Sink::Inline(e) => {
                let _ = e.flush();
            }
            Sink::Thread(b) => b.request(Command::Flush(None), &mut self.error),
            Sink::Done => {}
        }
    }

    /// Add an `/events` message at time `t` (s), e.g. a sensor fault.
    pub fn log(&mut self, t: f64, level: LogLevel, message: &str) {
        self.push(
            t,
            Item::Log {
                t,
                level,
                message: message.to_owned(),
            },
        );
    }

    /// Write the final grid and path, the summary and the index, and hand back the writer
    /// (with the writer thread: wait for it to write everything queued, then end it).
    /// Returns the first write error of the run, if any. If the run had no outcome
    /// (cancelled or failed), a warning event says so.
    pub fn finish(mut self) -> Result<W, RecordError> {
        let grid = if self.outcome_seen {
            None
        } else {
            self.final_grid()
        };
        match core::mem::replace(&mut self.sink, Sink::Done) {
            Sink::Inline(e) => e.finish(grid.as_deref()),
            Sink::Thread(mut b) => {
                let sent = b.command(Command::Finish(grid), &mut self.error);
                drop(b.tx.take());
                // No answer: the writer thread panicked (it catches its panics).
                let result = b
                    .done
                    .take()
                    .and_then(|done| done.recv().ok())
                    .unwrap_or_else(|| Err(writer_gone()));
                result.and_then(|w| if sent { Ok(w) } else { Err(writer_gone()) })
            }
            Sink::Done => Err(writer_gone()),
        }
    }

    /// Record one trajectory sample with the navigator's state after it.
    pub fn record_sample(&mut self, sample: &Sample, nav: &Navigator) {
        if nav.method() == vff_core::navigator::Method::VfhPlus
            && sample.t + 1e-9 >= self.next_vfh
            && let Some(d) = nav.vfh().last()
        {
            self.next_vfh = sample.t + vff_core::sim::HISTOGRAM_PERIOD;
            let v = nav.vfh();
            let frame = vff_core::sim::HistogramFrame {
                t: sample.t,
                pose: Pose2::new(sample.x, sample.y, sample.theta),
                sector_width: v.params().sector_width,
                primary: v.primary().iter().map(|&h| h as f32).collect(),
                masked: v.masked().to_vec(),
                direction: d.direction,
            };
            self.push(sample.t, Item::Histogram(Box::new(frame)));
        }
        let grid = self.grid_due(sample.t, nav.grid());
        self.push(
            sample.t,
            Item::Sample {
                sample: *sample,
                turret: nav.turret_angle(),
                forces: *nav.forces(),
                grid,
            },
        );
        #[cfg(feature = "live")]
        if let Some(p) = &mut self.pacer {
            p.wait_for(sample.t);
        }
    }

    /// Record one sonar reading with the navigator's state after it.
    ///
    /// The rotating sonar's reading is written at once, as its own scan. The ring and ideal
    /// sensors fire all `count` directions at one time from one pose: their readings are
    /// collected and written as one scan over the ring when the last one is in (or when
    /// anything else is recorded first).
    pub fn record_reading(&mut self, reading: &ReadingRecord, nav: &Navigator) {
        let t = reading.t;
        self.push(t, Item::Reading(*reading));
        if nav.skipped_readings() > self.skipped {
            let n = nav.skipped_readings() - self.skipped;
            self.skipped = nav.skipped_readings();
            let message = format!(
                "{n} targeted reading{} skipped: across the turret's cable limit ({} so far)",
                if n == 1 { "" } else { "s" },
                self.skipped
            );
            self.log(t, LogLevel::Debug, &message);
        }
        let (cycle, _) = nav.cycle();
        if cycle != self.cycle {
            // The cycle just completed: every echo of an earlier cycle still in the table was
            // used extrapolated in it.
            let table = nav.readings();
            let weight = table.config().extrapolated_weight;
            let done = self.cycle;
            for entry in table.entries() {
                if entry.cycle < done {
                    self.push(
                        t,
                        Item::Extrapolated {
                            t,
                            entry: *entry,
                            weight,
                        },
                    );
                }
            }
            self.cycle = cycle;
        }
    }

    /// Record the run's outcome: its event, the final grid and the final path.
    pub fn record_outcome(&mut self, outcome: &Outcome) {
        let grid = self.final_grid();
        self.push(
            outcome.time(),
            Item::Outcome {
                outcome: *outcome,
                grid,
            },
        );
        self.outcome_seen = true;
    }

    /// Hand `item` (at time `t`, s) to the encoder, or queue it for the writer thread.
    fn push(&mut self, t: f64, item: Item) {
        match &mut self.sink {
            Sink::Inline(e) => e.apply(item),
            Sink::Thread(b) => {
                if b.pending.is_empty() {
                    b.pending_since = t;
                }
                b.pending.push(item);
                if (b.pending.len() >= BATCH_ITEMS || t - b.pending_since >= self.batch_age)
                    && b.send(&mut self.error)
                {
                    // A grid went with the dropped batch: write the next one at once.
                    self.grid.written = None;
                }
            }
            Sink::Done => {}
        }
    }

    /// Track the grid; a copy of it if `/grid` is due at `t` (every `grid_period`, and when
    /// it changed but at most every `grid_min_period`).
    fn grid_due(&mut self, t: f64, grid: &CertaintyGrid) -> Option<Box<GridFrame>> {
        let track = &mut self.grid;
        let revision = grid.revision();
        let cells = grid.cells();
        // The evidence (`None` for the axis and cone updates: nothing more is copied).
        let logodds = grid.logodds();
        let same_layout = track.meta.is_some()
            && track.cells.len() == cells.len()
            && track.prior == grid.prior_logodds()
            && track.logodds.len() == logodds.map_or(0, <[f32]>::len);
        if track.revision == Some(revision) && same_layout {
            // Unchanged since the last look.
        } else if !same_layout {
            track.meta = Some(GridMeta {
                width: grid.width(),
                cell_size: grid.cell_size(),
                origin: grid.origin(),
            });
            track.cells.clear();
            track.cells.extend_from_slice(cells);
            track.logodds.clear();
            track.logodds.extend_from_slice(logodds.unwrap_or(&[]));
            track.prior = grid.prior_logodds();
            track.dirty = true;
            track.time = t;
        } else {
            let mut changed = false;
            if track.cells.as_slice() != cells {
                track.cells.copy_from_slice(cells);
                changed = true;
            }
            // Evidence can change where no CV does (an unknown cell seen free).
            if let Some(l) = logodds
                && track.logodds.as_slice() != l
            {
                track.logodds.copy_from_slice(l);
                changed = true;
            }
            if changed {
                track.dirty = true;
                track.time = t;
            }
        }
        track.revision = Some(revision);
        let due = match track.written {
            None => true,
            Some(tw) => {
                let since = t - tw + TIME_SLACK;
                since >= self.grid_period || (track.dirty && since >= self.grid_min_period)
            }
        };
        if due { self.take_grid(t) } else { None }
    }

    /// The grid as last seen, if it changed after it was last written, stamped with the
    /// time it last changed.
    fn final_grid(&mut self) -> Option<Box<GridFrame>> {
        if self.grid.dirty {
            let t = self.grid.time;
            self.take_grid(t)
        } else {
            None
        }
    }

    /// The grid as a frame at `t` (s), now written.
    fn take_grid(&mut self, t: f64) -> Option<Box<GridFrame>> {
        let track = &mut self.grid;
        let meta = track.meta?;
        track.written = Some(t);
        track.dirty = false;
        Some(Box::new(GridFrame {
            t,
            meta,
            cells: track.cells.clone(),
            evidence: track.prior.map(|prior| GridEvidence {
                logodds: track.logodds.clone(),
                prior,
            }),
        }))
    }
}

impl<W: Write + Seek> Drop for Recorder<W> {
    /// A recorder dropped without [`Recorder::finish`] still closes its log: the writer
    /// thread writes what was queued and the end, and the drop waits for it.
    fn drop(&mut self) {
        if let Sink::Thread(b) = &mut self.sink {
            let mut ignored = None;
            let _ = b.send(&mut ignored);
            drop(b.tx.take());
            if let Some(done) = b.done.take() {
                let _ = done.recv();
            }
        }
    }
}

impl<W: Write + Seek + Send + 'static> Observer for Recorder<W> {
    fn on_sample(&mut self, sample: &Sample, navigator: &Navigator) {
        self.record_sample(sample, navigator);
    }

    fn on_reading(&mut self, reading: &ReadingRecord, navigator: &Navigator) {
        self.record_reading(reading, navigator);
    }

    fn on_message(&mut self, t: f64, severity: Severity, text: &str) {
        self.log(t, LogLevel::from(severity), text);
    }

    fn on_outcome(&mut self, outcome: &Outcome) {
        self.record_outcome(outcome);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::encode::nanos;
    use crate::record::tests::{ideal, ideal_log, messages, on, record, setup};
    use crate::record::{TOPIC_EVENTS, TOPIC_GRID, TOPIC_POSE, summarize};
    use std::io::Cursor;
    use vff_core::math::Vec2;
    use vff_core::sim::{NoObserver, SensorKind, run};
    use vff_core::world::World;

    #[test]
    fn the_grid_follows_its_period_and_min_period() {
        let opts = RecordOptions::default();
        let (result, _, msgs) = ideal_log();
        let mut times: Vec<f64> = on(msgs, TOPIC_GRID)
            .map(|m| m.log_time as f64 * 1e-9)
            .collect();
        times.sort_by(f64::total_cmp);
        assert_eq!(times[0], 0.0);
        let dt = result.samples[1].t - result.samples[0].t;
        for w in times.windows(2) {
            let gap = w[1] - w[0];
            assert!(gap >= opts.grid_min_period - 1e-6, "{gap}");
            assert!(gap <= opts.grid_period + dt + 1e-6, "{gap}");
        }
        // The grid changes nearly every cycle, so it is written about every min period.
        let span = result.samples.last().unwrap().t;
        assert!(
            times.len() as f64 > 0.5 * span / opts.grid_min_period,
            "{}",
            times.len()
        );
    }

    #[test]
    fn a_change_of_evidence_alone_makes_the_grid_due() {
        use crate::record::tests::{decode_base64, post};
        use vff_core::grid::{BayesUpdate, GridUpdate};
        use vff_core::navigator::Reading;
        let mut s = setup(post(), SensorKind::Rotating);
        s.navigator.grid.update = GridUpdate::Bayes(BayesUpdate::default());
        let mut nav = vff_core::sim::check(&s).unwrap();
        let opts = RecordOptions {
            background: false,
            ..RecordOptions::default()
        };
        let mut rec = Recorder::new(Cursor::new(Vec::new()), &s, opts).unwrap();
        let sample = |t: f64| Sample {
            t,
            x: 0.0,
            y: 0.0,
            theta: 0.0,
            v: 0.0,
            omega: 0.0,
            clearance: 1.0,
        };
        rec.record_sample(&sample(0.0), &nav);
        // A reading without echo away from the post: free evidence only, every CV stays 0.
        let _ = nav
            .on_reading(Reading {
                pose: Pose2::new(0.0, 0.0, 0.0),
                time: 0.1,
                angle: 0.0,
                range: None,
            })
            .unwrap();
        assert!(nav.grid().cells().iter().all(|&c| c == 0));
        let unknown = nav.grid().unknown_count().unwrap();
        assert!(unknown < 80 * 80);
        // Past the min period (0.5 s) but not the period (1 s): due only as a change.
        rec.record_sample(&sample(0.6), &nav);
        let bytes = rec.finish().unwrap().into_inner();
        let msgs = messages(&bytes);
        let grids: Vec<_> = on(&msgs, TOPIC_GRID).collect();
        assert_eq!(grids.len(), 2);
        assert_eq!(grids[1].log_time, nanos(0.6));
        let data = decode_base64(grids[1].json["data"].as_str().unwrap());
        let seen = data[1..]
            .iter()
            .step_by(2)
            .filter(|&&o| o as i8 != -1)
            .count();
        assert_eq!(seen, 80 * 80 - unknown);
        assert!(data.iter().step_by(2).all(|&cv| cv == 0));
    }

    #[test]
    fn create_in_a_missing_directory_is_an_error_naming_the_path() {
        let path = std::env::temp_dir()
            .join("vff-no-such-dir-8c1f")
            .join("run.mcap");
        let e = Recorder::create(&path, &ideal(), RecordOptions::default()).unwrap_err();
        assert!(matches!(e, RecordError::Create { .. }), "{e:?}");
        let text = e.to_string();
        assert!(text.contains(&path.display().to_string()), "{text}");
    }

    #[test]
    fn create_writes_a_readable_file() {
        let dir = std::env::temp_dir().join(format!("vff-record-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let s = ideal();
        let rec = Recorder::create(&path, &s, RecordOptions::default()).unwrap();
        // Before the run, the start has reached the file already.
        let early = summarize(&std::fs::read(&path).unwrap()).unwrap();
        assert_eq!(early.topic(TOPIC_EVENTS).unwrap().message_count, 1);
        let mut rec = rec;
        let _ = run(&s, &mut rec).unwrap();
        let _ = rec.finish().unwrap();
        let done = summarize(&std::fs::read(&path).unwrap()).unwrap();
        assert!(done.complete && done.message_count > 100);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A writer that fails once more than `limit` bytes were written.
    struct Failing {
        inner: Cursor<Vec<u8>>,
        limit: u64,
    }

    impl Write for Failing {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.inner.position() + buf.len() as u64 > self.limit {
                return Err(io::Error::new(io::ErrorKind::StorageFull, "disk full"));
            }
            self.inner.write(buf)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl Seek for Failing {
        fn seek(&mut self, pos: io::SeekFrom) -> io::Result<u64> {
            self.inner.seek(pos)
        }
    }

    #[test]
    fn a_full_disk_is_an_error_at_start_or_from_finish() {
        let s = ideal();
        let tiny = Failing {
            inner: Cursor::new(Vec::new()),
            limit: 100,
        };
        let e = Recorder::new(tiny, &s, RecordOptions::default()).unwrap_err();
        assert!(e.to_string().contains("disk full"), "{e}");
        let plain = run(&s, &mut NoObserver).unwrap();
        for background in [false, true] {
            let some = Failing {
                inner: Cursor::new(Vec::new()),
                limit: 40_000,
            };
            let opts = RecordOptions {
                background,
                ..RecordOptions::default()
            };
            let mut rec = Recorder::new(some, &s, opts).unwrap();
            let r = run(&s, &mut rec).unwrap();
            // The run goes on unchanged; the recorder says what went wrong.
            assert_eq!(r.samples, plain.samples);
            if !background {
                assert!(rec.error().is_some());
            }
            // The writer thread's error is known here at the latest.
            let e = rec.flush().unwrap_err();
            assert!(e.to_string().contains("disk full"), "{e}");
            assert!(rec.error().is_some(), "background {background}");
            assert!(rec.flush().is_err(), "the error sticks");
            match rec.finish() {
                Err(e) => {
                    assert!(matches!(e, RecordError::Write(_)), "{e:?}");
                    assert!(e.to_string().contains("disk full"), "{e}");
                }
                Ok(_) => panic!("finish must report the failed writes"),
            }
        }
    }

    #[test]
    fn flush_hands_everything_so_far_to_the_file() {
        let dir = std::env::temp_dir().join(format!("vff-record-flush-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("flushed.mcap");
        let s = ideal();
        let mut rec = Recorder::create(&path, &s, RecordOptions::default()).unwrap();
        struct Until<'a> {
            rec: &'a mut Recorder<BufWriter<File>>,
            t_end: f64,
        }
        impl Observer for Until<'_> {
            fn on_sample(&mut self, s: &Sample, n: &Navigator) {
                self.rec.record_sample(s, n);
            }
            fn on_reading(&mut self, r: &ReadingRecord, n: &Navigator) {
                self.rec.record_reading(r, n);
            }
            fn keep_going(&mut self, t: f64) -> bool {
                t < self.t_end
            }
        }
        let _ = run(
            &s,
            &mut Until {
                rec: &mut rec,
                t_end: 3.0,
            },
        );
        rec.flush().unwrap();
        // Everything recorded so far is in the file now, while the recorder is still open.
        let bytes = std::fs::read(&path).unwrap();
        let cut = summarize(&bytes).unwrap();
        assert!(!cut.complete);
        assert_eq!(cut.message_count, u64::from(rec.message_count()));
        assert!(cut.topic(TOPIC_POSE).is_some_and(|t| t.message_count >= 50));
        // A flush asked for without waiting reaches the file too.
        let before = rec.message_count();
        rec.log(3.5, LogLevel::Warning, "a sensor fault");
        rec.request_flush();
        let mut seen = 0;
        for _ in 0..500 {
            let bytes = std::fs::read(&path).unwrap();
            seen = summarize(&bytes).unwrap().message_count;
            if seen > u64::from(before) {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        assert_eq!(
            seen,
            u64::from(before) + 1,
            "the requested flush wrote the event"
        );
        drop(rec);
        // Dropped without finish: the writer thread still closed the log.
        let whole = summarize(&std::fs::read(&path).unwrap()).unwrap();
        assert!(whole.complete);
        assert!(whole.message_count > cut.message_count);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_targeted_reading_skipped_at_the_cable_limit_is_noted_in_the_events() {
        // The target nearly straight behind the start: the first targeted window straddles
        // the turret's cable limit.
        let mut s = setup(World::empty(), SensorKind::Rotating);
        s.target = Vec2::new(-1.0, 0.05);
        s.sim.t_max = 10.0;
        let (result, bytes) = record(&s, RecordOptions::default());
        let msgs = messages(&bytes);
        let notes: Vec<_> = on(&msgs, TOPIC_EVENTS)
            .filter(|m| m.json["message"].as_str().unwrap().contains("cable limit"))
            .collect();
        assert!(!notes.is_empty());
        assert_eq!(notes[0].json["level"], 1);
        // The first note comes with the last reading of the full scan, which planned the
        // targeted cycle.
        let tenth = result.readings[9].t;
        assert_eq!(notes[0].log_time, nanos(tenth));
    }

    #[test]
    fn a_cancelled_run_is_logged_as_such() {
        struct Stop<'a>(&'a mut Recorder<Cursor<Vec<u8>>>);
        impl Observer for Stop<'_> {
            fn on_sample(&mut self, s: &Sample, n: &Navigator) {
                self.0.on_sample(s, n);
            }
            fn on_reading(&mut self, r: &ReadingRecord, n: &Navigator) {
                self.0.on_reading(r, n);
            }
            fn keep_going(&mut self, t: f64) -> bool {
                t < 1.0
            }
        }
        let s = ideal();
        let mut rec = Recorder::new(Cursor::new(Vec::new()), &s, RecordOptions::default()).unwrap();
        assert!(run(&s, &mut Stop(&mut rec)).is_err());
        let bytes = rec.finish().unwrap().into_inner();
        let msgs = messages(&bytes);
        let last = on(&msgs, TOPIC_EVENTS).last().unwrap();
        assert_eq!(last.json["level"], 3);
        assert!(last.json["message"].as_str().unwrap().starts_with("end"));
    }
}

/// Holds a simulated run to the wall clock for a live view: simulated time `t` is shown no
/// earlier than `speed` times the wall-clock time since the first sample.
#[cfg(feature = "live")]
#[derive(Debug)]
struct Pacer {
    speed: f64,
    start: Option<(std::time::Instant, f64)>,
}

#[cfg(feature = "live")]
impl Pacer {
    fn new(pace: super::live::Pace) -> Option<Self> {
        match pace {
            super::live::Pace::Speed(speed) => Some(Self { speed, start: None }),
            super::live::Pace::Max | super::live::Pace::None => None,
        }
    }

    /// Sleep until the wall clock reaches simulated time `t`.
    fn wait_for(&mut self, t: f64) {
        let now = std::time::Instant::now();
        let (wall0, t0) = *self.start.get_or_insert((now, t));
        let due = (t - t0) / self.speed;
        if !(due.is_finite() && due > 0.0) {
            return;
        }
        let target = wall0 + core::time::Duration::from_secs_f64(due.min(1e9));
        if let Some(left) = target.checked_duration_since(now) {
            std::thread::sleep(left);
        }
    }
}
