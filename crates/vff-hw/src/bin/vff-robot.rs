//! `vff-robot`: the VFF robot, on its hardware or hardware-in-the-loop against emulated
//! hardware in a simulated world. Run `vff-robot --help` for the options and exit codes.

use core::cell::RefCell;
use core::sync::atomic::AtomicBool;
use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::rc::Rc;
use std::sync::Arc;
use std::time::Instant;

use vff_core::Vec2;
use vff_core::math::Pose2;
use vff_core::metrics::Outcome;
use vff_core::navigator::Navigator;
use vff_core::record::RecordOptions;
use vff_core::scenario::Scenario;
use vff_core::sonar::SonarModel;
use vff_core::world::{Obstacle, Shape, World};
use vff_hw::config::Config;
use vff_hw::record::{RunRecorder, robot_scene};
use vff_hw::robot::{
    Clock, Drive, Event, RangeSensor, Robot, Status, StopReason, TurretAxis, Watchdog,
};
use vff_hw::sim::{RigConfig, SimRig, build_robot};

const HELP: &str = "\
vff-robot: drive the VFF robot (one SRF-08 on a stepper turret, a stepper differential
drive) to a target, avoiding obstacles. Runs on the robot's hardware, or hardware-in-the-loop:
the same drivers and loop against emulated hardware (an SRF-08 on an emulated I2C bus,
emulated stepper pins) in a simulated world, on a simulated clock faster than real time.

USAGE:
    vff-robot --config ROBOT.toml [--sim WORLD] [--target X,Y] [--record RUN.mcap]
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
    --t-max SECONDS   Stop after this long (simulation default 120 s; hardware: no limit).
    -v, --verbose     Log every reading and drive command too.
    -q, --quiet       Print only the final summary and errors.
    -h, --help        Print this help.
    -V, --version     Print the version.

Without --sim the robot runs on its hardware: the SRF-08 on srf08.bus (/dev/i2c-N) or through
the kernel's IIO driver (srf08.backend = \"iio\"), the motors on the GPIO lines of gpio.chip.
The I2C and GPIO backends need a build with `--features linux`; without it this says so
(exit code 3). The target is --target or robot.target of the config.

The log goes to standard error, the summary to standard output. SIGINT or SIGTERM stop the
robot (motors stopped and de-energised); a second SIGINT exits at once. Under systemd with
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
    t_max: Option<f64>,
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
    let scenario = match Scenario::builtin(spec) {
        Some(s) => s,
        None => {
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
            let text = std::fs::read_to_string(path)
                .map_err(|e| Fail(exit::USAGE, format!("{spec}: cannot read the file: {e}")))?;
            Scenario::from_toml_str(&text, spec)
        }
    }
    .map_err(|e| Fail(exit::USAGE, e.to_string()))?;
    let setup = scenario
        .to_setup()
        .map_err(|e| Fail(exit::USAGE, e.to_string()))?;
    Ok(SimWorld {
        name: scenario.name.clone().unwrap_or_else(|| spec.to_owned()),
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

/// The recorder shared by the robot's observer and the end of the run.
type SharedRecorder = Rc<RefCell<Option<RunRecorder<BufWriter<File>>>>>;

/// Create the log of `--record` before anything moves.
fn create_recorder(
    path: &Path,
    config: &Config,
    target: Vec2,
    obstacles: Vec<Obstacle>,
    beam_width: f64,
) -> Result<SharedRecorder, Fail> {
    let scene = robot_scene(config, target, obstacles, beam_width);
    let rec = RunRecorder::create(path, scene, RecordOptions::default())
        .map_err(|e| Fail(exit::IO, format!("--record: {e}")))?;
    Ok(Rc::new(RefCell::new(Some(rec))))
}

/// Finish the log; `Some(message)` if that failed.
fn finish_recorder(rec: Option<&SharedRecorder>) -> Option<(String, u32, bool)> {
    let rec = rec?.borrow_mut().take()?;
    let count = rec.message_count();
    match rec.finish() {
        Ok(_) => Some((String::new(), count, true)),
        Err(e) => Some((e.to_string(), count, false)),
    }
}

/// Install the SIGINT/SIGTERM handlers: the first sets `flag`, a second exits at once.
fn install_signals(flag: &Arc<AtomicBool>) -> Result<(), Fail> {
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let registered = signal_hook::flag::register_conditional_shutdown(
            sig,
            i32::from(exit::INTERRUPTED),
            flag.clone(),
        )
        .and_then(|_| signal_hook::flag::register(sig, flag.clone()));
        if let Err(e) = registered {
            return Err(Fail(
                exit::SAFETY_STOP,
                format!("cannot install the signal handlers: {e}"),
            ));
        }
    }
    Ok(())
}

/// Attach the shutdown flag, the log, the recorder and the systemd notifier to `robot`.
fn decorate<S, T, D, C>(
    robot: Robot<S, T, D, C>,
    shutdown: &Arc<AtomicBool>,
    args: &Args,
    rec: Option<&SharedRecorder>,
) -> Robot<S, T, D, C>
where
    S: RangeSensor,
    T: TurretAxis,
    D: Drive,
    C: Clock,
{
    let (verbose, quiet) = (args.verbose, args.quiet);
    let mut robot = robot
        .with_shutdown_flag(shutdown.clone())
        .with_log(move |e: &Event| {
            if verbose || (!quiet && e.is_notable()) {
                let _ = writeln!(std::io::stderr(), "{e}");
            }
        });
    if let Some(rec) = rec {
        let sink = rec.clone();
        robot = robot.with_observer(move |e: &Event, nav: &Navigator| {
            if let Some(r) = sink.borrow_mut().as_mut() {
                r.on_event(e, nav);
            }
        });
    }
    if let Some(n) = SdNotify::from_env() {
        robot = robot.with_watchdog(n);
    }
    robot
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
    rec: Option<&SharedRecorder>,
    code: u8,
) -> u8 {
    let (Some(path), Some((error, count, ok))) = (path, finish_recorder(rec)) else {
        return code;
    };
    if ok {
        let _ = writeln!(out, "record:         {} ({count} messages)", path.display());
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
    let rec = match &args.record {
        Some(path) => Some(create_recorder(
            path,
            &config,
            target,
            Vec::new(),
            SonarModel::default().beam_width,
        )?),
        None => None,
    };
    let shutdown = Arc::new(AtomicBool::new(false));
    install_signals(&shutdown)?;
    let robot = vff_hw::linux::build_robot(&config, target)
        .map_err(|e| Fail(exit::SAFETY_STOP, format!("setting up the hardware: {e}")))?;
    let mut robot = decorate(robot, &shutdown, args, rec.as_ref());

    let wall = Instant::now();
    let t_max = args.t_max.unwrap_or(f64::INFINITY);
    let status = loop {
        let now = robot.clock().now();
        match robot.run_until(now + 0.5) {
            Ok(Status::Stopped(r)) => break Ok(r),
            Ok(Status::Running) => {}
            Err(e) => break Err(e.to_string()),
        }
        if wall.elapsed().as_secs_f64() >= t_max {
            break robot
                .halt(StopReason::TimeLimit)
                .map(|()| StopReason::TimeLimit)
                .map_err(|e| e.to_string());
        }
    };

    let stats = robot.stats();
    let odo = robot.drive().pose();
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
    drop(robot);
    let code = report_recording(
        &mut out,
        args.record.as_deref(),
        rec.as_ref(),
        exit_code(&status),
    );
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
    let rec = match &args.record {
        Some(path) => Some(create_recorder(
            path, &config, target, obstacles, beam_width,
        )?),
        None => None,
    };
    let shutdown = Arc::new(AtomicBool::new(false));
    install_signals(&shutdown)?;
    let robot = build_robot(&rig, &config, target)
        .map_err(|e| Fail(exit::SAFETY_STOP, format!("building the robot: {e}")))?;
    let mut robot = decorate(robot, &shutdown, args, rec.as_ref());

    let t_max = args.t_max.unwrap_or(SIM_T_MAX);
    let wall = Instant::now();
    let mut collided = false;
    let status = loop {
        let now = rig.time();
        let until = (now + SIM_CHUNK).min(t_max);
        match robot.run_until(until) {
            Ok(Status::Stopped(r)) => break Ok(r),
            Ok(Status::Running) => {}
            Err(e) => {
                break Err(e.to_string());
            }
        }
        if let Some(c) = rig.collision() {
            collided = true;
            let halted = robot
                .halt(StopReason::Requested)
                .map(|()| StopReason::Requested)
                .map_err(|e| e.to_string());
            if let Some(r) = rec.as_ref()
                && let Some(r) = r.borrow_mut().as_mut()
            {
                r.record_outcome(&Outcome::Collided {
                    time: c.time,
                    position: c.position,
                });
            }
            break halted;
        }
        if rig.time() >= t_max {
            break robot
                .halt(StopReason::TimeLimit)
                .map(|()| StopReason::TimeLimit)
                .map_err(|e| e.to_string());
        }
    };

    let stats = robot.stats();
    let odo = robot.drive().pose();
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
    let released = !rig.any_motor_energised();
    let _ = writeln!(
        out,
        "motors:         {}",
        if released {
            "stopped and de-energised"
        } else {
            "WARNING: still energised"
        }
    );
    drop(robot);
    let code = if collided {
        exit::COLLIDED
    } else {
        exit_code(&status)
    };
    let code = report_recording(&mut out, args.record.as_deref(), rec.as_ref(), code);
    let _ = out.flush();
    Ok(code)
}
