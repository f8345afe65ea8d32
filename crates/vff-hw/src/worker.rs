//! A [`RangeSensor`] run on a worker thread, so the loop never waits on the bus.
//!
//! At the Raspberry Pi's default 100 kHz, a poll of the SRF-08 and the read of its echo
//! take about 0.87 ms of the loop's 1 ms tick, and a bus that hangs (a slave holding SCL
//! low) blocks the caller until the kernel gives up. [`Threaded`] moves every bus transfer
//! to a thread of its own: [`RangeSensor::start`] and [`RangeSensor::poll`] hand the worker
//! a job and return at once; a later poll collects the answer. A job the worker has not
//! finished within the deadline is an error of that poll ([`ThreadedError::Timeout`]), so
//! a hung bus becomes sensor faults and, after `loop.max_sensor_faults` of them, a halt;
//! the loop keeps ticking meanwhile.
//!
//! The IIO backend ([`crate::iio::IioSrf08`]) has its own worker for the same reason.

use core::fmt;
use core::time::Duration;
use std::string::ToString;
use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::time::Instant;

use crate::fault::{FaultKind, HardwareError};
use crate::robot::{RangePoll, RangeSensor};

/// A job for the worker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Job {
    Start,
    Poll,
}

/// What the worker did.
type Answer<E> = Result<Option<RangePoll>, E>;

/// A finished job and its answer.
type Finished<E> = (Job, Answer<E>);

/// An error of a [`Threaded`] sensor: the sensor's own, or the worker's.
#[derive(Debug, Clone, PartialEq)]
pub enum ThreadedError<E> {
    /// The sensor's error (from the worker).
    Sensor(E),
    /// The worker has not finished a bus transfer within the deadline (a hung bus).
    Timeout {
        /// How long it has been at it, s.
        waited: f64,
    },
    /// The worker thread is gone (it panicked).
    WorkerGone,
}

impl<E: fmt::Debug> fmt::Display for ThreadedError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ThreadedError::Sensor(e) => write!(f, "{e:?}"),
            ThreadedError::Timeout { waited } => write!(
                f,
                "the bus transfer has not returned after {:.1} ms (bus hung?)",
                waited * 1e3
            ),
            ThreadedError::WorkerGone => f.write_str("the sensor's worker thread has stopped"),
        }
    }
}

impl<E: fmt::Debug> core::error::Error for ThreadedError<E> {}

impl<E: HardwareError> HardwareError for ThreadedError<E> {
    fn fault_kind(&self) -> FaultKind {
        match self {
            ThreadedError::Sensor(e) => e.fault_kind(),
            ThreadedError::Timeout { .. } => FaultKind::Timeout,
            ThreadedError::WorkerGone => FaultKind::Disconnected,
        }
    }
}

/// A range sensor whose bus transfers run on a worker thread. See the [module docs](self).
pub struct Threaded<S: RangeSensor> {
    jobs: Sender<Job>,
    answers: Receiver<Finished<S::Error>>,
    in_flight: Option<(Job, Instant)>,
    deadline: Duration,
    nominal: f64,
    limit: f64,
}

impl<S: RangeSensor> fmt::Debug for Threaded<S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Threaded")
            .field("in_flight", &self.in_flight)
            .field("deadline", &self.deadline)
            .finish_non_exhaustive()
    }
}

impl<S> Threaded<S>
where
    S: RangeSensor + Send + 'static,
    S::Error: Send + 'static,
{
    /// Move `sensor` (set up already) to a worker thread named `name`; a transfer that
    /// takes longer than `deadline` is a [`ThreadedError::Timeout`]. The sensor's ranging
    /// time and range limit are read now (they do not change once it is set up).
    pub fn spawn(sensor: S, name: &str, deadline: Duration) -> std::io::Result<Self> {
        let nominal = sensor.nominal_ranging_time();
        let limit = sensor.range_limit();
        let (jobs, inbox) = mpsc::channel::<Job>();
        let (outbox, answers) = mpsc::channel();
        let mut sensor = sensor;
        let _ = std::thread::Builder::new()
            .name(name.to_string())
            .spawn(move || {
                // Ends when the robot drops its end of the channel.
                while let Ok(job) = inbox.recv() {
                    let answer = match job {
                        Job::Start => sensor.start().map(|()| None),
                        Job::Poll => sensor.poll().map(Some),
                    };
                    if outbox.send((job, answer)).is_err() {
                        break;
                    }
                }
            })?;
        Ok(Self {
            jobs,
            answers,
            in_flight: None,
            deadline,
            nominal,
            limit,
        })
    }

    fn submit(&mut self, job: Job) -> Result<(), ThreadedError<S::Error>> {
        self.jobs.send(job).map_err(|_| ThreadedError::WorkerGone)?;
        self.in_flight = Some((job, Instant::now()));
        Ok(())
    }

    /// The answer of the job in flight if it is in; a timeout past the deadline.
    fn collect(&mut self) -> Result<Option<Finished<S::Error>>, ThreadedError<S::Error>> {
        let Some((_, since)) = self.in_flight else {
            return Ok(None);
        };
        match self.answers.try_recv() {
            Ok(a) => {
                self.in_flight = None;
                Ok(Some(a))
            }
            Err(TryRecvError::Empty) => {
                let waited = since.elapsed();
                if waited > self.deadline {
                    Err(ThreadedError::Timeout {
                        waited: waited.as_secs_f64(),
                    })
                } else {
                    Ok(None)
                }
            }
            Err(TryRecvError::Disconnected) => Err(ThreadedError::WorkerGone),
        }
    }
}

impl<S> RangeSensor for Threaded<S>
where
    S: RangeSensor + Send + 'static,
    S::Error: Send + 'static,
{
    type Error = ThreadedError<S::Error>;

    /// Hand the worker the start of a ranging; returns at once. A transfer still in
    /// flight (a hung bus) is a [`ThreadedError::Timeout`] past the deadline, else it is
    /// waited for by the next poll. A failed start shows at the next poll.
    fn start(&mut self) -> Result<(), Self::Error> {
        if self.in_flight.is_some() {
            // The previous job: collect it if it is in (its answer no longer matters).
            let _ = self.collect()?;
            if self.in_flight.is_some() {
                return Err(ThreadedError::Timeout {
                    waited: self
                        .in_flight
                        .map_or(0.0, |(_, t)| t.elapsed().as_secs_f64()),
                });
            }
        }
        self.submit(Job::Start)
    }

    /// Busy while a job is in flight; then the answer of a poll, or a new poll job.
    fn poll(&mut self) -> Result<RangePoll, Self::Error> {
        match self.collect()? {
            None if self.in_flight.is_some() => Ok(RangePoll::Busy),
            Some((Job::Poll, Ok(Some(p)))) => Ok(p),
            Some((_, Err(e))) => Err(ThreadedError::Sensor(e)),
            // Nothing in flight, or the start went through: ask for a poll.
            _ => {
                self.submit(Job::Poll)?;
                Ok(RangePoll::Busy)
            }
        }
    }

    fn nominal_ranging_time(&self) -> f64 {
        self.nominal
    }

    fn range_limit(&self) -> f64 {
        self.limit
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::sync::atomic::{AtomicU64, Ordering};
    use std::sync::{Arc, Condvar, Mutex};

    /// A gate the test opens: every transfer of a [`Gated`] sensor waits at it, so the
    /// test knows for certain whether a call returned while a transfer was still going on
    /// (no wall-clock bound that a busy machine could break).
    #[derive(Default)]
    struct Gate {
        open: Mutex<bool>,
        changed: Condvar,
    }

    impl Gate {
        fn open(&self) {
            *self.open.lock().unwrap() = true;
            self.changed.notify_all();
        }

        /// Wait until the gate is open (at most 10 s, so a broken test cannot hang).
        fn pass(&self) {
            let open = self.open.lock().unwrap();
            let _ = self
                .changed
                .wait_timeout_while(open, Duration::from_secs(10), |open| !*open)
                .unwrap();
        }
    }

    /// A sensor whose every transfer waits at `gate`; done after 3 polls. `begun` and
    /// `done` count the transfers entered and finished.
    struct Gated {
        gate: Arc<Gate>,
        begun: Arc<AtomicU64>,
        done: Arc<AtomicU64>,
        polls: u64,
    }

    impl Gated {
        fn transfer(&self) {
            let _ = self.begun.fetch_add(1, Ordering::SeqCst);
            self.gate.pass();
            let _ = self.done.fetch_add(1, Ordering::SeqCst);
        }
    }

    impl RangeSensor for Gated {
        type Error = core::convert::Infallible;
        fn start(&mut self) -> Result<(), Self::Error> {
            self.transfer();
            self.polls = 0;
            Ok(())
        }
        fn poll(&mut self) -> Result<RangePoll, Self::Error> {
            self.transfer();
            self.polls += 1;
            Ok(if self.polls >= 3 {
                RangePoll::Done(Some(1.5))
            } else {
                RangePoll::Busy
            })
        }
        fn nominal_ranging_time(&self) -> f64 {
            0.036
        }
        fn range_limit(&self) -> f64 {
            6.0
        }
    }

    struct Harness {
        gate: Arc<Gate>,
        begun: Arc<AtomicU64>,
        done: Arc<AtomicU64>,
        sensor: Threaded<Gated>,
    }

    fn harness(name: &str, deadline: Duration) -> Harness {
        let (gate, begun, done) = (Arc::new(Gate::default()), Arc::default(), Arc::default());
        let sensor = Gated {
            gate: Arc::clone(&gate),
            begun: Arc::clone(&begun),
            done: Arc::clone(&done),
            polls: 0,
        };
        Harness {
            sensor: Threaded::spawn(sensor, name, deadline).unwrap(),
            gate,
            begun,
            done,
        }
    }

    /// Wait (at most 10 s) until the worker has entered `n` transfers.
    fn wait_for_transfers(count: &AtomicU64, n: u64) {
        let t0 = Instant::now();
        while count.load(Ordering::SeqCst) < n && t0.elapsed() < Duration::from_secs(10) {
            std::thread::yield_now();
        }
        assert!(
            count.load(Ordering::SeqCst) >= n,
            "the worker never got there"
        );
    }

    #[test]
    fn the_loop_never_waits_for_a_transfer_and_gets_the_reading() {
        let mut h = harness("test-sensor", Duration::from_secs(60));
        // The start's transfer is held at the gate: start and poll return meanwhile.
        h.sensor.start().unwrap();
        wait_for_transfers(&h.begun, 1);
        assert_eq!(h.sensor.poll(), Ok(RangePoll::Busy));
        assert_eq!(h.sensor.poll(), Ok(RangePoll::Busy));
        assert_eq!(
            h.done.load(Ordering::SeqCst),
            0,
            "returned while the bus was busy"
        );
        // Let the transfers through: the reading arrives through later polls.
        h.gate.open();
        let t0 = Instant::now();
        let result = loop {
            match h.sensor.poll().unwrap() {
                RangePoll::Done(r) => break r,
                RangePoll::Busy => std::thread::yield_now(),
            }
            assert!(t0.elapsed() < Duration::from_secs(10), "no reading");
        };
        assert_eq!(result, Some(1.5));
        // One start and three polls went to the bus, no more.
        assert_eq!(h.done.load(Ordering::SeqCst), 4);
        assert_eq!(h.sensor.nominal_ranging_time(), 0.036);
    }

    #[test]
    fn a_hung_transfer_is_a_timeout_not_a_blocked_loop() {
        let mut h = harness("test-hung", Duration::from_millis(20));
        h.sensor.start().unwrap();
        wait_for_transfers(&h.begun, 1);
        assert_eq!(h.sensor.poll(), Ok(RangePoll::Busy));
        std::thread::sleep(Duration::from_millis(30));
        // The worker is still stuck in the transfer, and the poll says so instead of
        // waiting for it.
        let e = h.sensor.poll().unwrap_err();
        assert_eq!(h.done.load(Ordering::SeqCst), 0);
        assert!(
            matches!(e, ThreadedError::Timeout { waited } if waited >= 0.02),
            "{e:?}"
        );
        assert!(e.to_string().contains("bus hung"), "{e}");
        // A new ranging cannot be started on the hung bus either.
        assert!(matches!(
            h.sensor.start(),
            Err(ThreadedError::Timeout { .. })
        ));
        h.gate.open();
    }
}
