//! `vff-robot`: the VFF robot, on its hardware or hardware-in-the-loop against emulated
//! hardware in a simulated world. Run `vff-robot --help` for the options and exit codes.

use core::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

use vff_core::Vec2;
use vff_core::math::Pose2;
use vff_core::metrics::Outcome;
use vff_core::sim::{NoObserver, Observer};
use vff_core::sonar::SonarModel;
use vff_core::world::{Obstacle, Shape, World};
use vff_hw::config::Config;
use vff_hw::jitter::TickJitter;
use vff_hw::record::{RunRecorder, robot_scene};
use vff_hw::restart::{self, Prior};
use vff_hw::robot::{
    Clock, Drive, Event, RangeSensor, Robot, RobotFault, Status, StopReason, TurretAxis, Watchdog,
};
use vff_hw::sim::{RigConfig, SimRig, build_robot};
use vff_hw::stepper::Stepper as _;
use vff_io::record::live::{DEFAULT_ADDR, Discard, LiveView, Pace};
use vff_io::record::{Dropped, RecordOptions};

const HELP: &str = "\
vff-robot: drive the VFF robot (one SRF-08 on a stepper turret, a stepper differential
drive) to a target, avoiding obstacles. Runs on the robot's hardware, or hardware-in-the-loop:
the same drivers and loop against emulated hardware (an SRF-08 on an emulated I2C bus,
emulated stepper pins) in a simulated world, on a simulated clock faster than real time.

USAGE:
    vff-robot --config ROBOT.toml [--sim WORLD] [--target X,Y] [--record RUN.mcap]
              [--live[=ADDR]] [--state FILE [--placed]] [--rt-priority N] [--report-jitter]
              [--t-max SECONDS] [--verbose | --quiet]

OPTIONS:
    --config PATH     The robot configuration (TOML): bus, address, pins, steps per turn,
                      wheel radius, track width, VFF, schedule and loop parameters.
    --sim WORLD       Run against the emulation in a simulated world. WORLD is `post` (built
                      in: a post of radius 0.15 m at (-0.5, 0.5) between the start (0, 0, 0)
                      and the target (-1, 1)), the name of a built-in scenario (paper-fig2b,
                      quadrant-ne, ...), or the path of a scenario file. The world, the start
                      pose, the target and the sonar model come from it; the robot (geometry,
                      wiring, parameters) from --config.
    --target X,Y      The target in metres. Without it: the scenario's target in simulation,
                      robot.target of the config on hardware.
    --record PATH     Record the run to an MCAP log that Foxglove opens: the simulator's
                      topics (/robot/pose and /tf at every drive command, with the odometry
                      pose; /sonar, /grid, /forces, /robot/path, /world) and /events with the
                      sensor faults, errors and the stop reason. The file is created before
                      anything moves (exit code 3 if it cannot be) and flushed every 5 s.
                      On hardware the loop never waits for it: what a slow card cannot take
                      is dropped and counted (in /events and on the record: line).
    --live[=ADDR]     Stream the run live to the Foxglove app over its WebSocket protocol (in
                      Foxglove: Open connection > Foxglove WebSocket > ws://ADDR), the same
                      topics as --record. ADDR is HOST:PORT, default 127.0.0.1:8765 (this
                      machine only); to watch from another machine give its address, e.g.
                      --live=0.0.0.0:8765 (anyone who can reach the robot then sees the run).
                      Sending never waits: a viewer that falls behind loses the oldest
                      messages. With --sim the run is held to real time while watched.
    --state FILE      The run-state file (the systemd unit gives /var/lib/vff-robot/state).
                      It says `running` while the robot may move and `stopped` (with the
                      turret's position) once a run has ended with its motors released. A
                      start that finds `running` (the last run crashed or was killed) refuses
                      to move (exit code 7): the pose and the turret angle are unknown.
    --placed          The robot stands at robot.start with the sonar facing forward: start
                      even though the last run did not end cleanly.
    --rt-priority N   Hardware (or --sim with --report-jitter): lock the memory (mlockall)
                      and run the loop thread on SCHED_FIFO at priority N (1..=99) once the
                      helper threads are started (they stay SCHED_OTHER). Needs RLIMIT_RTPRIO
                      / RLIMIT_MEMLOCK (systemd: LimitRTPRIO=, LimitMEMLOCK=); a refusal is
                      logged and the run goes on.
    --report-jitter   Record how late each tick of the loop starts after its deadline and
                      print the median, the 99th percentile and the maximum. With --sim the
                      emulation then runs on this machine's clock, in real time instead of
                      faster: the figures are this machine's wake-up latency plus the loop's
                      (and the emulation's) own work. Give --t-max to bound such a run.
    --t-max SECONDS   Stop after this long (simulation default 120 s; hardware: no limit).
    -v, --verbose     Log every reading and drive command too.
    -q, --quiet       Print only the final summary and errors.
    -h, --help        Print this help.
    -V, --version     Print the version.

Without --sim the robot runs on its hardware: the SRF-08 on srf08.bus (/dev/i2c-N) or through
the kernel's IIO driver (srf08.backend = \"iio\"), the motors on the GPIO lines of gpio.chip.
The I2C and GPIO backends need a build with `--features linux`; without it this says so
(exit code 3). The target is --target or robot.target of the config.

The log goes to standard error (through a queue: a slow terminal never holds up the loop;
lines it cannot take are dropped and counted), the summary to standard output. SIGINT or
SIGTERM stop the robot (motors stopped and de-energised); a second one stops it too and
exits as soon as the motors are released, without finishing the --record log; a third exits
at once, whatever the motors do (a last resort for a hung driver). Under systemd with
Type=notify, READY=1, WATCHDOG=1 (every half WatchdogSec, while the loop is healthy) and
STOPPING=1 are sent to $NOTIFY_SOCKET.

EXIT CODES:
    0   arrived at the target
    1   stopped for safety: sensor faults, stale or stuck sensor data, a motor or navigator
        error (the log says which), or the hardware could not be set up; motors stopped
        and de-energised
    2   usage, configuration or scenario error (the message names the file, line, key, value)
    3   a file could not be written (--record, at the start or while finishing the log),
        or the hardware backends are not in this build (built without `--features linux`)
    4   time limit reached before arrival; motors stopped and de-energised
    5   interrupted by SIGINT or SIGTERM; motors stopped and de-energised
    6   simulation only: the robot collided with an obstacle
    7   refused to start: the last run did not end cleanly (see --state, --placed)
";

/// Exit codes (documented in HELP).
mod exit {
    pub const ARRIVED: u8 = 0;
    pub const SAFETY_STOP: u8 = 1;
    pub const USAGE: u8 = 2;
    pub const IO: u8 = 3;
    pub const TIME_LIMIT: u8 = 4;
    pub const INTERRUPTED: u8 = 5;
    pub const COLLIDED: u8 = 6;
    pub const REFUSED: u8 = 7;
}

/// Simulated seconds run between checks for collisions.
const SIM_CHUNK: f64 = 0.1;
/// Default time limit of a simulated run, s.
const SIM_T_MAX: f64 = 120.0;

#[derive(Debug, Default)]
struct Args {
    config: Option<PathBuf>,
    sim: Option<String>,
    target: Option<Vec2>,
    record: Option<PathBuf>,
    live: Option<String>,
    t_max: Option<f64>,
    state: Option<PathBuf>,
    placed: bool,
    rt_priority: Option<i32>,
    report_jitter: bool,
    verbose: bool,
    quiet: bool,
}

/// A command-line error: the message and the exit code.
struct Fail(u8, String);

fn parse_args() -> Result<Option<Args>, Fail> {
    let mut args = Args::default();
    let mut it = std::env::args().skip(1);
    let usage = |m: String| {
        Fail(
            exit::USAGE,
            format!("{m}\nRun `vff-robot --help` for usage."),
        )
    };
    while let Some(a) = it.next() {
        let (name, inline) = match a.split_once('=') {
            Some((n, v)) if n.starts_with("--") => (n.to_owned(), Some(v.to_owned())),
            _ => (a.clone(), None),
        };
        let mut value = |name: &str| -> Result<String, Fail> {
            match inline.clone().or_else(|| it.next()) {
                Some(v) => Ok(v),
                None => Err(usage(format!("`{name}` needs a value"))),
            }
        };
        match name.as_str() {
            "-h" | "--help" => {
                print!("{HELP}");
                return Ok(None);
            }
            "-V" | "--version" => {
                println!("vff-robot {}", env!("CARGO_PKG_VERSION"));
                return Ok(None);
            }
            "--config" => args.config = Some(PathBuf::from(value("--config")?)),
            "--sim" => args.sim = Some(value("--sim")?),
            "--record" => args.record = Some(PathBuf::from(value("--record")?)),
            "--live" => args.live = Some(inline.clone().unwrap_or_else(|| DEFAULT_ADDR.to_owned())),
            "--state" => args.state = Some(PathBuf::from(value("--state")?)),
            "--placed" => args.placed = true,
            "--report-jitter" => args.report_jitter = true,
            "--rt-priority" => {
                let v = value("--rt-priority")?;
                match v.parse::<i32>() {
                    Ok(p) if (1..=99).contains(&p) => args.rt_priority = Some(p),
                    _ => {
                        return Err(usage(format!(
                            "`--rt-priority {v}`: expected a SCHED_FIFO priority in 1..=99"
                        )));
                    }
                }
            }
            "--target" => {
                let v = value("--target")?;
                let parsed = v
                    .split_once(',')
                    .and_then(|(x, y)| {
                        Some((x.trim().parse::<f64>().ok()?, y.trim().parse::<f64>().ok()?))
                    })
                    .filter(|(x, y)| x.is_finite() && y.is_finite());
                match parsed {
                    Some((x, y)) => args.target = Some(Vec2::new(x, y)),
                    None => {
                        return Err(usage(format!(
                            "`--target {v}`: expected two finite numbers in metres, `X,Y` (e.g. `--target -1,1`)"
                        )));
                    }
                }
            }
            "--t-max" => {
                let v = value("--t-max")?;
                match v.parse::<f64>() {
                    Ok(t) if t.is_finite() && t > 0.0 => args.t_max = Some(t),
                    _ => {
                        return Err(usage(format!(
                            "`--t-max {v}`: expected a time in seconds > 0"
                        )));
                    }
                }
            }
            "-v" | "--verbose" => args.verbose = true,
            "-q" | "--quiet" => args.quiet = true,
            other => return Err(usage(format!("unknown argument `{other}`"))),
        }
    }
    if args.verbose && args.quiet {
        return Err(usage(
            "`--verbose` and `--quiet` exclude each other".to_owned(),
        ));
    }
    Ok(Some(args))
}

/// The simulated world of `--sim`: obstacles, start, target, sonar model.
struct SimWorld {
    name: String,
    world: World,
    start: Pose2,
    target: Vec2,
    sonar: SonarModel,
}

fn load_world(spec: &str) -> Result<SimWorld, Fail> {
    if spec == "post" {
        let post = Shape::circle(Vec2::new(-0.5, 0.5), 0.15)
            .and_then(|s| World::new(vec![Obstacle::fixed(s).named("post")]))
            .map_err(|e| Fail(exit::USAGE, format!("built-in world `post`: {e}")))?;
        return Ok(SimWorld {
            name: "post".to_owned(),
            world: post,
            start: Pose2::new(0.0, 0.0, 0.0),
            target: Vec2::new(-1.0, 1.0),
            sonar: SonarModel::default(),
        });
    }
    let loaded = if vff_core::scenario::builtin(spec).is_some() {
        vff_io::load::load_builtin(spec, &[])
    } else {
        let path = std::path::Path::new(spec);
        if !path.exists() {
            let names: Vec<&str> = vff_core::scenario::builtin_names().collect();
            return Err(Fail(
                exit::USAGE,
                format!(
                    "`--sim {spec}`: no such file, and not a built-in world (post, {})",
                    names.join(", ")
                ),
            ));
        }
        vff_io::load::load_file(path, &[])
    }
    .map_err(|e| Fail(exit::USAGE, e.to_string()))?;
    let vff_io::load::Loaded {
        scenario, setup, ..
    } = loaded;
    Ok(SimWorld {
        name: scenario.name.unwrap_or_else(|| spec.to_owned()),
        world: setup.world,
        start: setup.robot.start,
        target: setup.target,
        sonar: setup.sonar,
    })
}

/// systemd notifications over `$NOTIFY_SOCKET`.
struct SdNotify {
    socket: std::os::unix::net::UnixDatagram,
    addr: std::os::unix::net::SocketAddr,
}

impl SdNotify {
    /// The notifier, if `$NOTIFY_SOCKET` is set and usable.
    fn from_env() -> Option<Self> {
        let path = std::env::var_os("NOTIFY_SOCKET")?;
        let path = path.to_str()?.to_owned();
        let addr = if let Some(name) = path.strip_prefix('@') {
            abstract_addr(name)?
        } else {
            std::os::unix::net::SocketAddr::from_pathname(&path).ok()?
        };
        let socket = std::os::unix::net::UnixDatagram::unbound().ok()?;
        Some(Self { socket, addr })
    }

    fn send(&self, msg: &str) {
        // Best effort: a lost notification must not stop the robot.
        let _ = self.socket.send_to_addr(msg.as_bytes(), &self.addr);
    }

    /// Half of `$WATCHDOG_USEC`, the interval systemd wants keep-alives at, s.
    fn watchdog_interval() -> Option<f64> {
        let usec: f64 = std::env::var("WATCHDOG_USEC").ok()?.parse().ok()?;
        (usec > 0.0).then_some(usec * 1e-6 / 2.0)
    }
}

#[cfg(target_os = "linux")]
fn abstract_addr(name: &str) -> Option<std::os::unix::net::SocketAddr> {
    use std::os::linux::net::SocketAddrExt as _;
    std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes()).ok()
}

#[cfg(not(target_os = "linux"))]
fn abstract_addr(_name: &str) -> Option<std::os::unix::net::SocketAddr> {
    None
}

impl Watchdog for SdNotify {
    fn ready(&mut self) {
        self.send("READY=1");
    }

    fn keep_alive(&mut self) {
        self.send("WATCHDOG=1");
    }

    fn stopping(&mut self) {
        self.send("STOPPING=1");
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(code) => ExitCode::from(code),
        Err(Fail(code, msg)) => {
            eprintln!("vff-robot: {msg}");
            ExitCode::from(code)
        }
    }
}

/// The log of `--record`.
type LogRecorder = RunRecorder<BufWriter<File>>;

/// The live view of `--live` and, without `--record`, the recorder that feeds it.
struct Watch {
    view: LiveView,
    recorder: Option<RunRecorder<Discard>>,
}

/// Start the live view of `--live` (before anything moves), paced as `pace` says.
fn start_live(args: &Args) -> Result<Option<LiveView>, Fail> {
    let Some(addr) = &args.live else {
        return Ok(None);
    };
    let view = LiveView::start(addr).map_err(|e| Fail(exit::USAGE, format!("--live: {e}")))?;
    if !args.quiet {
        eprintln!(
            "vff-robot: live view on {}: in Foxglove, Open connection > Foxglove WebSocket",
            view.url()
        );
    }
    Ok(Some(view))
}

/// The recorders of a run: the log of `--record` (also streaming to the live view, if any),
/// or, with only `--live`, one that keeps nothing and streams. `pace` is the live view's
/// (`Pace::None` on hardware, whose recorders drop rather than wait).
fn create_recorders(
    args: &Args,
    config: &Config,
    target: Vec2,
    obstacles: Vec<Obstacle>,
    beam_width: f64,
    pace: Pace,
) -> Result<(Option<LogRecorder>, Option<Watch>), Fail> {
    let view = start_live(args)?;
    let live = view.as_ref().map(|v| v.handle(pace));
    let scene = robot_scene(config, target, obstacles, beam_width);
    let options = RecordOptions {
        live,
        // Unpaced is the hardware's wall-clock loop: it must never wait for its log, so
        // what the writer thread has no room for is dropped and counted. The emulation's
        // loop runs on simulated time and waits for a complete log.
        drop_when_behind: matches!(pace, Pace::None),
        ..RecordOptions::default()
    };
    match (&args.record, view) {
        (Some(path), view) => {
            let rec = RunRecorder::create(path, scene, options)
                .map_err(|e| Fail(exit::IO, format!("--record: {e}")))?;
            Ok((
                Some(rec),
                view.map(|view| Watch {
                    view,
                    recorder: None,
                }),
            ))
        }
        (None, Some(view)) => {
            let rec = RunRecorder::new(Discard::default(), scene, options)
                .map_err(|e| Fail(exit::USAGE, format!("--live: {e}")))?;
            Ok((
                None,
                Some(Watch {
                    view,
                    recorder: Some(rec),
                }),
            ))
        }
        (None, None) => Ok((None, None)),
    }
}

/// Send what the live view's own recorder still holds, then stop the server.
fn finish_watch(watch: Option<Watch>) {
    if let Some(w) = watch {
        if let Some(r) = w.recorder {
            let _ = r.finish();
        }
        w.view.stop();
    }
}

/// Finish the log: its error message (empty if none), messages, whether it succeeded, and
/// what its writer thread dropped.
fn finish_recorder(rec: Option<LogRecorder>) -> Option<(String, u32, bool, Dropped)> {
    let rec = rec?;
    let count = rec.message_count();
    let dropped = rec.dropped();
    match rec.finish() {
        Ok(_) => Some((String::new(), count, true, dropped)),
        Err(e) => Some((e.to_string(), count, false, dropped)),
    }
}

/// What the signal handlers tell the main thread.
struct Signals {
    /// Set by the first SIGINT/SIGTERM: the loop halts at its next tick.
    shutdown: Arc<AtomicBool>,
    /// Signals received.
    count: Arc<AtomicUsize>,
    /// Set once the loop has ended with the motors released: from then on a second signal
    /// exits at once (the rest is only the log).
    released: Arc<AtomicBool>,
}

impl Signals {
    /// Whether a second signal came: exit as soon as the motors are released.
    fn hurry(&self) -> bool {
        self.count.load(Ordering::SeqCst) >= 2
    }
}

/// Install the SIGINT/SIGTERM handlers: each sets the shutdown flag (the loop halts and
/// releases the motors at its next tick) and counts. The second exits as soon as the
/// motors are released (at once if they are already); the third exits at once.
fn install_signals() -> Result<Signals, Fail> {
    let signals = Signals {
        shutdown: Arc::new(AtomicBool::new(false)),
        count: Arc::new(AtomicUsize::new(0)),
        released: Arc::new(AtomicBool::new(false)),
    };
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let (flag, count, released) = (
            signals.shutdown.clone(),
            signals.count.clone(),
            signals.released.clone(),
        );
        // SAFETY: the handler only does atomic loads, stores and adds, and `_exit` through
        // signal-hook's async-signal-safe `exit`.
        let registered = unsafe {
            signal_hook::low_level::register(sig, move || {
                flag.store(true, Ordering::SeqCst);
                let n = count.fetch_add(1, Ordering::SeqCst) + 1;
                if n >= 3 || (n >= 2 && released.load(Ordering::SeqCst)) {
                    signal_hook::low_level::exit(i32::from(exit::INTERRUPTED));
                }
            })
        };
        if let Err(e) = registered {
            return Err(Fail(
                exit::SAFETY_STOP,
                format!("cannot install the signal handlers: {e}"),
            ));
        }
    }
    Ok(signals)
}

/// Check the run state before anything moves: refuse after an unclean end unless the
/// operator says the robot is placed; mark the run as started. The previous run's turret
/// position, if it ended cleanly.
fn begin_run(args: &Args) -> Result<Option<i64>, Fail> {
    let Some(path) = args.state.as_deref() else {
        return Ok(None);
    };
    let prior = restart::read(path).map_err(|e| Fail(exit::IO, e.to_string()))?;
    let turret = match prior {
        Prior::Unclean if !args.placed => {
            return Err(Fail(exit::REFUSED, Prior::refusal(path)));
        }
        Prior::Stopped { turret_steps } if !args.placed => Some(turret_steps),
        _ => None,
    };
    restart::mark_running(path).map_err(|e| Fail(exit::IO, e.to_string()))?;
    Ok(turret)
}

/// Mark the run as ended cleanly if its motors are `released`; otherwise (a motor error
/// ended it) the file keeps saying `running`, so the next start needs `--placed`.
fn end_run(args: &Args, turret_steps: i64, released: bool) {
    let Some(path) = args.state.as_deref() else {
        return;
    };
    if !released {
        eprintln!(
            "vff-robot: {} still says `running`: the run ended without every motor released, \
             so the next start needs --placed",
            path.display()
        );
        return;
    }
    if let Err(e) = restart::mark_stopped(path, turret_steps) {
        eprintln!("vff-robot: {e}");
    }
}

/// The loop has ended (`released`: with every motor released). After a second signal,
/// exit now without finishing the log; once released, a later second signal exits at once
/// from its handler.
fn exit_in_a_hurry(signals: &Signals, released: bool) {
    signals.released.store(released, Ordering::SeqCst);
    if signals.hurry() {
        eprintln!(
            "vff-robot: second signal: {}; the log is not finished",
            if released {
                "motors stopped and de-energised"
            } else {
                "WARNING: motors may still be energised"
            }
        );
        std::process::exit(i32::from(exit::INTERRUPTED));
    }
}

/// Log lines queued for standard error at most; more are dropped and counted.
const LOG_QUEUE: usize = 1024;

/// The log's writer thread: the loop only queues lines (never blocking on a slow
/// terminal or journal); lines that do not fit are dropped and counted.
struct Logger {
    tx: std::sync::mpsc::SyncSender<String>,
    dropped: Arc<AtomicUsize>,
    thread: std::thread::JoinHandle<()>,
    /// Told by the writer once it has written everything queued.
    done: std::sync::mpsc::Receiver<()>,
}

/// How long the end of a run waits for the log's writer to empty its queue, s.
const LOG_DRAIN: core::time::Duration = core::time::Duration::from_secs(2);

impl Logger {
    fn spawn() -> Result<Self, Fail> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<String>(LOG_QUEUE);
        let (done_tx, done) = std::sync::mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("vff-log".to_owned())
            .spawn(move || {
                for line in rx {
                    let _ = writeln!(std::io::stderr(), "{line}");
                }
                let _ = done_tx.send(());
            })
            .map_err(|e| {
                Fail(
                    exit::SAFETY_STOP,
                    format!("cannot start the log thread: {e}"),
                )
            })?;
        Ok(Self {
            tx,
            dropped: Arc::new(AtomicUsize::new(0)),
            thread,
            done,
        })
    }

    /// A sink for the robot's log.
    fn sink(&self, verbose: bool, quiet: bool) -> impl FnMut(&Event) + 'static {
        let (tx, dropped) = (self.tx.clone(), self.dropped.clone());
        move |e: &Event| {
            if (verbose || (!quiet && e.is_notable())) && tx.try_send(e.to_string()).is_err() {
                let _ = dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Write out what is queued (the robot, holding the other senders, is gone), waiting
    /// at most [`LOG_DRAIN`]: a standard error that takes nothing (a stalled pipe or
    /// journal) holds up neither the loop nor the program's exit; its lines are lost.
    fn finish(self) {
        let dropped = self.dropped.load(Ordering::Relaxed);
        drop(self.tx);
        if self.done.recv_timeout(LOG_DRAIN).is_err() {
            return;
        }
        let _ = self.thread.join();
        if dropped > 0 {
            eprintln!("vff-robot: {dropped} log lines dropped (standard error too slow)");
        }
    }
}

/// Lock the memory and raise the loop thread, as `--rt-priority` asks (hardware only);
/// a refusal is reported and the run goes on.
fn go_realtime(args: &Args) {
    if let Some(p) = args.rt_priority {
        for r in [vff_hw::rt::lock_memory(), vff_hw::rt::set_fifo(p)] {
            if let Err(e) = r {
                eprintln!("vff-robot: warning: {e}");
            }
        }
    }
}

/// Attach the shutdown flag, the log and the systemd notifier to `robot`.
fn decorate<S, T, D, C>(
    robot: Robot<S, T, D, C>,
    shutdown: &Arc<AtomicBool>,
    args: &Args,
    logger: &Logger,
) -> Robot<S, T, D, C>
where
    S: RangeSensor,
    T: TurretAxis,
    D: Drive,
    C: Clock,
{
    let mut robot = robot
        .with_shutdown_flag(shutdown.clone())
        .with_log(logger.sink(args.verbose, args.quiet));
    if let Some(n) = SdNotify::from_env() {
        robot = robot.with_watchdog(n);
    }
    robot
}

/// Run `robot` until its clock reaches `until` (s) or it halts, as
/// [`Robot::run_until_observed`] with `observer`; with `jitter`, tick by tick, recording how
/// late each tick started.
fn run_for<S, T, D, C>(
    robot: &mut Robot<S, T, D, C>,
    until: f64,
    jitter: Option<&mut TickJitter>,
    observer: &mut dyn Observer,
) -> Result<Status, RobotFault<T, D>>
where
    S: RangeSensor,
    T: TurretAxis,
    D: Drive,
    C: Clock,
{
    let Some(jitter) = jitter else {
        return robot.run_until_observed(until, observer);
    };
    loop {
        let status = robot.step_observed(observer)?;
        jitter.record(robot.tick_lateness());
        if status != Status::Running || robot.clock().now() >= until {
            return Ok(status);
        }
    }
}

/// The summary's jitter line, if the ticks were recorded.
fn report_jitter(out: &mut impl std::io::Write, jitter: Option<&TickJitter>, clock: &str) {
    if let Some(j) = jitter {
        let _ = writeln!(out, "tick lateness:  {} on {clock}", j.summary());
    }
}

/// The exit code of a run that ended with `status`.
fn exit_code(status: &Result<StopReason, String>) -> u8 {
    match status {
        Ok(StopReason::Arrived) => exit::ARRIVED,
        Ok(StopReason::TimeLimit) => exit::TIME_LIMIT,
        Ok(StopReason::Shutdown) => exit::INTERRUPTED,
        Ok(_) | Err(_) => exit::SAFETY_STOP,
    }
}

/// Print the recording's line of the summary; the exit code after it.
fn report_recording(
    out: &mut impl std::io::Write,
    path: Option<&Path>,
    rec: Option<LogRecorder>,
    code: u8,
) -> u8 {
    let (Some(path), Some((error, count, ok, dropped))) = (path, finish_recorder(rec)) else {
        return code;
    };
    if ok {
        let behind = if dropped.is_empty() {
            String::new()
        } else {
            format!(
                "; the writer fell behind: {} samples, {} readings dropped",
                dropped.samples, dropped.readings
            )
        };
        let _ = writeln!(
            out,
            "record:         {} ({count} messages{behind})",
            path.display()
        );
        code
    } else {
        let _ = writeln!(out, "record:         {} FAILED: {error}", path.display());
        eprintln!("vff-robot: --record: {error}");
        if code == exit::ARRIVED {
            exit::IO
        } else {
            code
        }
    }
}

fn run() -> Result<u8, Fail> {
    let Some(args) = parse_args()? else {
        return Ok(exit::ARRIVED);
    };
    let Some(config_path) = args.config.clone() else {
        return Err(Fail(
            exit::USAGE,
            "`--config ROBOT.toml` is required\nRun `vff-robot --help` for usage.".to_owned(),
        ));
    };
    let mut config = Config::load(&config_path).map_err(|e| Fail(exit::USAGE, e.to_string()))?;
    if let Some(interval) = SdNotify::watchdog_interval() {
        config.looping.watchdog_interval = interval;
    }
    match args.sim.clone() {
        Some(sim) => run_sim(&args, &config_path, config, &sim),
        None => run_hardware(&args, &config_path, config),
    }
}

/// Check that `p` lies in the certainty grid of `config`.
fn check_in_grid(config: &Config, config_path: &Path, what: &str, p: Vec2) -> Result<(), Fail> {
    let grid = config.navigator.grid;
    let max = grid.origin + Vec2::new(grid.width as f64, grid.height as f64) * grid.cell_size;
    if p.x >= grid.origin.x && p.y >= grid.origin.y && p.x < max.x && p.y < max.y {
        return Ok(());
    }
    Err(Fail(
        exit::USAGE,
        format!(
            "{what} ({}, {}) is outside the certainty grid ({}, {})..({}, {}) of \
             {}; enlarge [grid] (origin, width, height)",
            p.x,
            p.y,
            grid.origin.x,
            grid.origin.y,
            max.x,
            max.y,
            config_path.display()
        ),
    ))
}

#[cfg(not(feature = "linux"))]
fn run_hardware(_args: &Args, config_path: &Path, config: Config) -> Result<u8, Fail> {
    let _ = config_path;
    Err(Fail(
        exit::IO,
        format!(
            "real hardware is not available in this build: the Linux backends (the SRF-08 on \
             {} or through the kernel's IIO driver, GPIO lines on {}) need a build with \
             `--features linux` (cargo build --release -p vff-hw --features linux). Run \
             against the emulation with `--sim post` (or a scenario).",
            config.srf08.bus, config.gpio_chip
        ),
    ))
}

#[cfg(feature = "linux")]
fn run_hardware(args: &Args, config_path: &Path, config: Config) -> Result<u8, Fail> {
    let Some(target) = args.target.or(config.robot.target) else {
        return Err(Fail(
            exit::USAGE,
            format!(
                "no target: give `--target X,Y` or robot.target in {}",
                config_path.display()
            ),
        ));
    };
    check_in_grid(
        &config,
        config_path,
        "the start",
        config.robot.start.position(),
    )?;
    check_in_grid(&config, config_path, "the target", target)?;
    // The robot's loop runs on the wall clock: the live view is not paced.
    let (mut rec, mut watch) = create_recorders(
        args,
        &config,
        target,
        Vec::new(),
        SonarModel::default().beam_width,
        Pace::None,
    )?;
    let signals = install_signals()?;
    let turret_steps = begin_run(args)?;
    let robot = vff_hw::linux::build_robot(&config, target)
        .map_err(|e| Fail(exit::SAFETY_STOP, format!("setting up the hardware: {e}")))?;
    let logger = Logger::spawn()?;
    let mut robot = decorate(robot, &signals.shutdown, args, &logger);
    let mut none = NoObserver;
    let observer: &mut dyn Observer = match (rec.as_mut(), watch.as_mut()) {
        (Some(r), _) => r,
        (
            None,
            Some(Watch {
                recorder: Some(w), ..
            }),
        ) => w,
        _ => &mut none,
    };
    if let Some(steps) = turret_steps {
        // The last run ended cleanly; the released turret stayed where it was.
        robot.turret_mut().stepper_mut().set_position(steps);
    }
    // Every helper thread is running: only the loop thread goes real-time.
    go_realtime(args);

    let wall = Instant::now();
    let t_max = args.t_max.unwrap_or(f64::INFINITY);
    let mut jitter = args.report_jitter.then(TickJitter::new);
    let status = loop {
        let now = robot.clock().now();
        match run_for(&mut robot, now + 0.5, jitter.as_mut(), observer) {
            Ok(Status::Stopped(r)) => break Ok(r),
            Ok(Status::Running) => {}
            Err(e) => break Err(e.to_string()),
        }
        if wall.elapsed().as_secs_f64() >= t_max {
            break robot
                .halt_observed(StopReason::TimeLimit, observer)
                .map(|()| StopReason::TimeLimit)
                .map_err(|e| e.to_string());
        }
    };

    let stats = robot.stats();
    let odo = robot.drive().pose();
    let turret = robot.turret().stepper().position();
    drop(robot);
    logger.finish();
    end_run(args, turret, status.is_ok());
    exit_in_a_hurry(&signals, status.is_ok());
    let mut out = std::io::stdout().lock();
    let outcome = match &status {
        Ok(r) => r.to_string(),
        Err(e) => format!("stopped by an error: {e}"),
    };
    let _ = writeln!(out, "outcome:        {outcome}");
    let _ = writeln!(out, "time:           {:.3} s", wall.elapsed().as_secs_f64());
    let _ = writeln!(
        out,
        "pose:           ({:.3}, {:.3}, {:.3} rad) by odometry",
        odo.x, odo.y, odo.theta
    );
    let _ = writeln!(
        out,
        "target:         ({:.3}, {:.3}), {:.3} m away (odometry)",
        target.x,
        target.y,
        (target - odo.position()).norm()
    );
    let _ = writeln!(
        out,
        "loop:           {} readings, {} sensor faults, {} commands, {} ticks, {} overruns (max {:.3} ms late)",
        stats.readings,
        stats.sensor_faults,
        stats.commands,
        stats.ticks,
        stats.overruns,
        stats.max_lateness * 1e3
    );
    report_jitter(&mut out, jitter.as_ref(), "the robot's clock");
    finish_watch(watch);
    let code = report_recording(&mut out, args.record.as_deref(), rec, exit_code(&status));
    let _ = out.flush();
    Ok(code)
}

fn run_sim(args: &Args, config_path: &Path, mut config: Config, sim: &str) -> Result<u8, Fail> {
    let world = load_world(sim)?;
    config.robot.start = world.start;
    let target = args.target.unwrap_or(world.target);
    check_in_grid(&config, config_path, "the start", world.start.position())?;
    check_in_grid(&config, config_path, "the target", target)?;
    let obstacles = world.world.obstacles().to_vec();
    let beam_width = world.sonar.beam_width;
    let rig_config = RigConfig::for_config(
        &config,
        world.world,
        world.start,
        config.robot.radius,
        world.sonar,
    );
    let rig = SimRig::new(rig_config).map_err(|e| Fail(exit::USAGE, e.to_string()))?;
    if rig.collision().is_some() {
        return Err(Fail(
            exit::USAGE,
            format!(
                "the start ({}, {}) is inside an obstacle of `{}` for a robot of radius {} m",
                world.start.x, world.start.y, world.name, config.robot.radius
            ),
        ));
    }
    // The emulation runs faster than real time: watched, it is held to real time.
    let (mut rec, mut watch) = create_recorders(
        args,
        &config,
        target,
        obstacles,
        beam_width,
        Pace::Speed(1.0),
    )?;
    let signals = install_signals()?;
    // The emulated turret starts at zero in every run: only the refusal applies.
    let _ = begin_run(args)?;
    let robot = build_robot(&rig, &config, target)
        .map_err(|e| Fail(exit::SAFETY_STOP, format!("building the robot: {e}")))?;
    let logger = Logger::spawn()?;
    let mut robot = decorate(robot, &signals.shutdown, args, &logger);
    let mut none = NoObserver;
    let observer: &mut dyn Observer = match (rec.as_mut(), watch.as_mut()) {
        (Some(r), _) => r,
        (
            None,
            Some(Watch {
                recorder: Some(w), ..
            }),
        ) => w,
        _ => &mut none,
    };

    let t_max = args.t_max.unwrap_or(SIM_T_MAX);
    let mut jitter = args.report_jitter.then(TickJitter::new);
    if jitter.is_some() {
        // Real time against the emulation, on this thread, raised as on the robot.
        go_realtime(args);
        rig.follow_wall_clock();
    }
    let wall = Instant::now();
    let mut collided = false;
    let status = loop {
        let now = rig.time();
        let until = (now + SIM_CHUNK).min(t_max);
        match run_for(&mut robot, until, jitter.as_mut(), observer) {
            Ok(Status::Stopped(r)) => break Ok(r),
            Ok(Status::Running) => {}
            Err(e) => {
                break Err(e.to_string());
            }
        }
        if let Some(c) = rig.collision() {
            collided = true;
            let halted = robot
                .halt_observed(StopReason::Requested, observer)
                .map(|()| StopReason::Requested)
                .map_err(|e| e.to_string());
            observer.on_outcome(&Outcome::Collided {
                time: c.time,
                position: c.position,
            });
            break halted;
        }
        if rig.time() >= t_max {
            break robot
                .halt_observed(StopReason::TimeLimit, observer)
                .map(|()| StopReason::TimeLimit)
                .map_err(|e| e.to_string());
        }
    };

    let stats = robot.stats();
    let odo = robot.drive().pose();
    let turret = robot.turret().stepper().position();
    drop(robot);
    logger.finish();
    let released = !rig.any_motor_energised();
    end_run(args, turret, released && status.is_ok());
    exit_in_a_hurry(&signals, released);
    let truth = rig.true_pose();
    let mut out = std::io::stdout().lock();
    let outcome = match (&status, collided) {
        (_, true) => {
            let c = rig.collision();
            format!(
                "collided with an obstacle at ({:.3}, {:.3}), t = {:.3} s",
                c.map_or(truth.x, |c| c.position.x),
                c.map_or(truth.y, |c| c.position.y),
                c.map_or(rig.time(), |c| c.time)
            )
        }
        (Ok(r), false) => r.to_string(),
        (Err(e), false) => format!("stopped by an error: {e}"),
    };
    let _ = writeln!(out, "world:          {}", world.name);
    let _ = writeln!(out, "outcome:        {outcome}");
    let _ = writeln!(
        out,
        "time:           {:.3} s simulated, {:.3} s wall",
        rig.time(),
        wall.elapsed().as_secs_f64()
    );
    let _ = writeln!(
        out,
        "pose:           ({:.3}, {:.3}, {:.3} rad) by odometry, ({:.3}, {:.3}, {:.3} rad) true",
        odo.x, odo.y, odo.theta, truth.x, truth.y, truth.theta
    );
    let _ = writeln!(
        out,
        "target:         ({:.3}, {:.3}), {:.3} m away (true)",
        target.x,
        target.y,
        (target - truth.position()).norm()
    );
    let _ = writeln!(out, "min clearance:  {:.3} m", rig.min_clearance());
    let _ = writeln!(
        out,
        "loop:           {} readings, {} sensor faults, {} commands, {} ticks, {} overruns (max {:.3} ms late)",
        stats.readings,
        stats.sensor_faults,
        stats.commands,
        stats.ticks,
        stats.overruns,
        stats.max_lateness * 1e3
    );
    report_jitter(
        &mut out,
        jitter.as_ref(),
        "this machine's clock (real time)",
    );
    let _ = writeln!(
        out,
        "motors:         {}",
        if released {
            "stopped and de-energised"
        } else {
            "WARNING: still energised"
        }
    );
    let code = if collided {
        exit::COLLIDED
    } else {
        exit_code(&status)
    };
    finish_watch(watch);
    let code = report_recording(&mut out, args.record.as_deref(), rec, code);
    let _ = out.flush();
    Ok(code)
}
