//! The closed-loop simulator: a robot, a world, a target and the [`Navigator`].
//!
//! Two modes:
//!
//! - [`SimMode::Sampled`], the robot as built: the sensor takes its readings one after the
//!   other, each costing its turret move and its ranging time while the robot keeps driving;
//!   each reading updates the grid and the reading table at the pose where it was taken; the
//!   controller updates every `control_period` and its command is held in between; the
//!   kinematics are integrated with RK23 between updates, with the collision as an event.
//! - [`SimMode::Continuous`], the paper's `ode23` model: the ideal sensor's exact rays are
//!   evaluated inside the ODE right-hand side, the force and the steering law too, and one
//!   RK23 integration covers the whole run with arrival and collision as events. The output
//!   samples every `control_period`, and the ideal readings that feed the grid and the
//!   readings log, are taken from the integration's dense output, as `solve_ivp(t_eval=...)`
//!   and `ode23` give them; no step is cut at an output time. The repulsion is the
//!   [`repulsion`](crate::vff::repulsion) law applied to each ray's hit point with the grid's `cv_max` as its
//!   certainty (what `force_source = "readings"` computes from fresh readings); the
//!   controller is its memoryless law ([`Controller::law`](crate::control::Controller::law): the steering law and the
//!   slow-downs). Settings that only the sampled loop has are rejected by [`check`] when
//!   they differ from their defaults: `vff.force_source`, `vff.window` and
//!   `controller.steer_filter_tau` ([`SimError::NotInContinuousMode`]). The grid settings
//!   shape the map that is built from the readings, logged and drawn; the continuous
//!   dynamics do not read that map.
//!
//! The same [`Setup`] and seed give bit-identical results: all randomness comes from the
//! seeded [`SimRng`](crate::sonar::SimRng) and all floating point goes through libm.

use alloc::vec::Vec;
use core::fmt;

use crate::error::{ParamError, non_negative, positive};
use crate::grid::CertaintyGrid;
use crate::math::{Pose2, Vec2, wrap_angle};
use crate::metrics::{Metrics, Outcome, Sample};
use crate::navigator::{Navigator, NavigatorConfig};
use crate::ode::{DenseSolution, OdeError, Stats};
use crate::schedule::SensorLayout;
use crate::sonar::SonarModel;
use crate::vff::VffParams;
use crate::world::World;

/// The loop itself.
mod engine;

/// Which simulation model runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SimMode {
    /// The robot as built: discrete readings and control updates (default).
    #[default]
    Sampled,
    /// The paper's model: force inside the ODE right-hand side, one integration (see the
    /// [module docs](self) for what it uses and what it rejects).
    Continuous,
}

/// The simulated range sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorKind {
    /// One SRF-08-like sonar on a stepper turret, following the scan schedule.
    Rotating,
    /// `count` fixed SRF-08-like sonars fired together every ranging time.
    Ring {
        /// Number of sonars (12 or 24 traditionally).
        count: usize,
    },
    /// The seed's MATLAB model: `count` instantaneous exact rays at fixed bearings
    /// (`k * 2 pi / count`), read at every control update.
    Ideal {
        /// Number of rays (12 = one every 30 degrees).
        count: usize,
    },
}

impl SensorKind {
    /// The scan-schedule layout the navigator uses for this sensor.
    pub fn layout(&self) -> SensorLayout {
        match *self {
            SensorKind::Rotating => SensorLayout::Rotating,
            SensorKind::Ring { count } | SensorKind::Ideal { count } => {
                SensorLayout::Ring { count }
            }
        }
    }

    /// Half the angle one reading shows free, rad (the safety governor's free cone): half
    /// the sonar's beam width, or for the ideal sensor's exact rays half the angle between
    /// two rays (capped below pi).
    pub fn beam_half_angle(&self, sonar: &SonarModel) -> f64 {
        match *self {
            SensorKind::Rotating | SensorKind::Ring { .. } => 0.5 * sonar.beam_width,
            SensorKind::Ideal { count } => {
                (core::f64::consts::PI / count.max(1) as f64).min(core::f64::consts::PI - 1e-6)
            }
        }
    }

    /// The sensor's name in scenario files: `rotating`, `ring` or `ideal`.
    pub fn name(&self) -> &'static str {
        match self {
            SensorKind::Rotating => "rotating",
            SensorKind::Ring { .. } => "ring",
            SensorKind::Ideal { .. } => "ideal",
        }
    }
}

/// Simulation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Sampled (default) or continuous.
    pub mode: SimMode,
    /// Controller update period, s. Default 0.05. In continuous mode, the output sampling
    /// period (samples and ideal readings, from the dense output).
    pub control_period: f64,
    /// Time limit, s. Default 120.
    pub t_max: f64,
    /// RK23 relative tolerance. Default 1e-3.
    pub rtol: f64,
    /// RK23 absolute tolerance (m and rad). Default 1e-6.
    pub atol: f64,
    /// Seed of the sensor-noise RNG. Default 0.
    pub seed: u64,
    /// The run is `stuck` when the distance to the target has not shrunk by
    /// `stuck_distance` within this many seconds. Default 20.
    pub stuck_time: f64,
    /// Progress (m) that counts against `stuck_time`. Default 0.05.
    pub stuck_distance: f64,
    /// Keep simulating this long after the first arrival (s), to show the robot stays.
    /// Default 2. The run still ends at `t_max` at the latest (as `reached`): the time
    /// after arrival is part of the run's time budget.
    pub after_arrival: f64,
    /// |omega| (rad/s) above which a turn counts for the zigzag index. Default 0.1.
    pub zigzag_threshold: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            mode: SimMode::Sampled,
            control_period: 0.05,
            t_max: 120.0,
            rtol: 1e-3,
            atol: 1e-6,
            seed: 0,
            stuck_time: 20.0,
            stuck_distance: 0.05,
            after_arrival: 2.0,
            zigzag_threshold: 0.1,
        }
    }
}

impl SimConfig {
    /// Check every field; errors name the `sim.*` key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let _ = positive("sim.control_period", self.control_period)?;
        let _ = positive("sim.t_max", self.t_max)?;
        let _ = positive("sim.rtol", self.rtol)?;
        let _ = positive("sim.atol", self.atol)?;
        let _ = positive("sim.stuck_time", self.stuck_time)?;
        let _ = non_negative("sim.stuck_distance", self.stuck_distance)?;
        let _ = non_negative("sim.after_arrival", self.after_arrival)?;
        let _ = non_negative("sim.zigzag_threshold", self.zigzag_threshold)?;
        // A period longer than the run would hold every reading until one far-off update.
        if self.control_period > self.t_max {
            return Err(ParamError::new(
                "sim.control_period",
                self.control_period,
                "a period no longer than sim.t_max",
            ));
        }
        if self.t_max / self.control_period > 1.0e8 {
            return Err(ParamError::new(
                "sim.control_period",
                self.control_period,
                "a period giving at most 1e8 control updates over sim.t_max",
            ));
        }
        Ok(())
    }
}

/// The robot: where it starts and how big it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotConfig {
    /// Start pose `[x, y, theta]`, m and rad.
    pub start: Pose2,
    /// Radius of the robot's disc footprint, m. Default 0.15.
    pub radius: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            start: Pose2::default(),
            radius: 0.15,
        }
    }
}

/// Everything a run needs.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The world of obstacles.
    pub world: World,
    /// The robot.
    pub robot: RobotConfig,
    /// The target position, m.
    pub target: Vec2,
    /// The navigator (grid, reading table, schedule, VFF, controller). Its
    /// `layout` is set from [`Setup::sensor`] and its `max_range` from the sonar.
    pub navigator: NavigatorConfig,
    /// The sensor arrangement.
    pub sensor: SensorKind,
    /// The sonar model (beam, range limits, noise); the ideal sensor uses only its
    /// `max_range`.
    pub sonar: SonarModel,
    /// Simulation settings.
    pub sim: SimConfig,
}

/// Why a run could not be made.
#[derive(Debug, Clone, PartialEq)]
pub enum SimError {
    /// A parameter is out of range.
    Param(ParamError),
    /// The integrator failed (non-finite state, step-size underflow, ...).
    Ode(OdeError),
    /// The robot's disc overlaps an obstacle at the start.
    StartInsideObstacle {
        /// The start position, m.
        position: Vec2,
        /// Its (negative) clearance, m.
        clearance: f64,
    },
    /// The target lies inside an obstacle.
    TargetInsideObstacle {
        /// The target, m.
        position: Vec2,
    },
    /// The start or the target lies outside the certainty grid.
    OutsideGrid {
        /// `"robot.start"` or `"target.position"`.
        what: &'static str,
        /// The point, m.
        position: Vec2,
    },
    /// Continuous mode evaluates exact rays inside the ODE, so it needs `sensor.kind = "ideal"`.
    ContinuousNeedsIdealSensor {
        /// The sensor given.
        sensor: &'static str,
    },
    /// A setting that only the sampled loop has was changed from its default in a continuous
    /// run.
    NotInContinuousMode {
        /// The scenario key, e.g. `"vff.window"`.
        key: &'static str,
        /// Why it does not apply.
        why: &'static str,
    },
    /// The observer asked to stop (e.g. Ctrl-C) at this time, s.
    Cancelled {
        /// Simulated time reached, s.
        time: f64,
    },
}

impl From<ParamError> for SimError {
    fn from(e: ParamError) -> Self {
        SimError::Param(e)
    }
}

impl From<OdeError> for SimError {
    fn from(e: OdeError) -> Self {
        SimError::Ode(e)
    }
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Param(e) => write!(f, "{e}"),
            SimError::Ode(e) => write!(f, "integrator failed: {e}"),
            SimError::StartInsideObstacle {
                position,
                clearance,
            } => write!(
                f,
                "robot.start ({}, {}) is inside an obstacle: the robot's disc overlaps it by {:.3} m",
                position.x, position.y, -clearance
            ),
            SimError::TargetInsideObstacle { position } => write!(
                f,
                "target.position ({}, {}) is inside an obstacle",
                position.x, position.y
            ),
            SimError::OutsideGrid { what, position } => write!(
                f,
                "{what} ({}, {}) is outside the certainty grid; enlarge [grid] or move it",
                position.x, position.y
            ),
            SimError::ContinuousNeedsIdealSensor { sensor } => write!(
                f,
                "sim.mode = \"continuous\" needs sensor.kind = \"ideal\" (got \"{sensor}\")"
            ),
            SimError::NotInContinuousMode { key, why } => {
                write!(
                    f,
                    "{key} does not apply in sim.mode = \"continuous\": {why}"
                )
            }
            SimError::Cancelled { time } => write!(f, "run cancelled at t = {time:.3} s"),
        }
    }
}

impl core::error::Error for SimError {}

/// A range reading as the simulator recorded it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadingRecord {
    /// When the reading completed, s.
    pub t: f64,
    /// Sensor angle in the robot frame, rad.
    pub angle: f64,
    /// World bearing of the beam axis, rad.
    pub bearing: f64,
    /// Range, m; `None` = no echo.
    pub range: Option<f64>,
    /// The robot's pose when it was taken.
    pub pose: Pose2,
}

/// How much an [`Observer::on_message`] matters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Severity {
    /// Worth knowing: an arrival, a stop that was asked for.
    Info,
    /// Something went wrong that the loop copes with: a sensor fault, an overrun, a stop at
    /// the time limit.
    Warning,
    /// A failure that stopped the robot.
    Error,
    /// A failure that leaves the robot unsafe (a motor that could not be de-energised).
    Fatal,
}

/// Hooks into every loop that produces samples and readings: the simulator ([`run`]), the
/// robot loop and its hardware-in-the-loop runs (vff-hw's `Robot::run_until_observed`).
/// A recorder, a progress bar or a live view plugs into any of them the same way.
///
/// All methods have empty defaults.
pub trait Observer {
    /// A trajectory sample was recorded (every control update; on a robot every drive
    /// command, at the odometry pose). `navigator` is the navigator's state after the
    /// update.
    fn on_sample(&mut self, _sample: &Sample, _navigator: &Navigator) {}
    /// A reading was taken and handed to the navigator.
    fn on_reading(&mut self, _reading: &ReadingRecord, _navigator: &Navigator) {}
    /// Something happened at time `t` (s) that is not a sample or a reading, said in
    /// `text` (the robot loop's faults, overruns and stops; the simulator sends none).
    fn on_message(&mut self, _t: f64, _severity: Severity, _text: &str) {}
    /// The run ended.
    fn on_outcome(&mut self, _outcome: &Outcome) {}
    /// Called at every control update; return `false` to cancel the run.
    fn keep_going(&mut self, _t: f64) -> bool {
        true
    }
}

/// An observer that does nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoObserver;

impl Observer for NoObserver {}

impl<T: Observer + ?Sized> Observer for &mut T {
    fn on_sample(&mut self, sample: &Sample, navigator: &Navigator) {
        (**self).on_sample(sample, navigator);
    }

    fn on_reading(&mut self, reading: &ReadingRecord, navigator: &Navigator) {
        (**self).on_reading(reading, navigator);
    }

    fn on_message(&mut self, t: f64, severity: Severity, text: &str) {
        (**self).on_message(t, severity, text);
    }

    fn on_outcome(&mut self, outcome: &Outcome) {
        (**self).on_outcome(outcome);
    }

    fn keep_going(&mut self, t: f64) -> bool {
        (**self).keep_going(t)
    }
}

/// Two observers as one, e.g. a recorder and a cancel flag: `(&mut a, &mut b)`. Both see
/// every call, in order; the run goes on while both say so (both are asked).
impl<A: Observer, B: Observer> Observer for (A, B) {
    fn on_sample(&mut self, sample: &Sample, navigator: &Navigator) {
        self.0.on_sample(sample, navigator);
        self.1.on_sample(sample, navigator);
    }

    fn on_reading(&mut self, reading: &ReadingRecord, navigator: &Navigator) {
        self.0.on_reading(reading, navigator);
        self.1.on_reading(reading, navigator);
    }

    fn on_message(&mut self, t: f64, severity: Severity, text: &str) {
        self.0.on_message(t, severity, text);
        self.1.on_message(t, severity, text);
    }

    fn on_outcome(&mut self, outcome: &Outcome) {
        self.0.on_outcome(outcome);
        self.1.on_outcome(outcome);
    }

    fn keep_going(&mut self, t: f64) -> bool {
        let first = self.0.keep_going(t);
        self.1.keep_going(t) && first
    }
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// How it ended.
    pub outcome: Outcome,
    /// Trajectory samples at every control update (and the final state).
    pub samples: Vec<Sample>,
    /// Every reading, in order.
    pub readings: Vec<ReadingRecord>,
    /// Summary metrics.
    pub metrics: Metrics,
    /// Integrator statistics over the whole run.
    pub stats: Stats,
    /// The final certainty grid.
    pub grid: CertaintyGrid,
    /// Dense output of the pose `[x, y, theta]` (theta unwrapped) over the whole run.
    pub dense: DenseSolution<3>,
    /// With `navigator.method = "vfh+"`: the polar histograms and the chosen direction every
    /// [`HISTOGRAM_PERIOD`] seconds (empty for VFF and in continuous mode).
    pub histograms: Vec<HistogramFrame>,
}

/// How often (s of simulated time) a VFH+ run keeps its histograms in
/// [`RunResult::histograms`]: every fifth control update at the default 50 ms.
pub const HISTOGRAM_PERIOD: f64 = 0.25;

/// VFH+'s view at one control update (see [`crate::vfh`]).
#[derive(Debug, Clone, PartialEq)]
pub struct HistogramFrame {
    /// Time, s.
    pub t: f64,
    /// The robot's pose.
    pub pose: Pose2,
    /// Sector width, rad: sector `k` is centred on the world direction `k * sector_width`.
    pub sector_width: f64,
    /// The primary polar histogram, `CV^2` units, one value per sector.
    pub primary: Vec<f32>,
    /// The masked histogram: `true` = blocked (by the binary histogram or the turning circles).
    pub masked: Vec<bool>,
    /// The chosen direction, world frame, rad; `None` when every direction was blocked.
    pub direction: Option<f64>,
}

impl RunResult {
    /// The pose at time `t` (s) from the dense output, heading wrapped into `(-pi, pi]`;
    /// `None` outside the run.
    pub fn pose_at(&self, t: f64) -> Option<Pose2> {
        self.dense
            .sample(t)
            .map(|y| Pose2::new(y[0], y[1], wrap_angle(y[2])))
    }
}

/// The settings that only the sampled loop has, as `(scenario key, why it does not apply in
/// continuous mode)`. [`check`] rejects a continuous setup that changes one of them from its
/// default ([`SimError::NotInContinuousMode`]); the scenario format rejects writing them at
/// all in a continuous scenario.
pub const SAMPLED_ONLY: [(&str, &str); 7] = [
    (
        "vff.force_source",
        "the continuous model's repulsion always comes from the ideal sensor's exact rays \
         inside the right-hand side (the readings law with every ray fresh)",
    ),
    (
        "vff.window",
        "the continuous model's repulsion comes from the exact rays, not from the grid's \
         active window",
    ),
    (
        "controller.steer_filter_tau",
        "the steering filter acts on the sampled controller's updates; the continuous model \
         evaluates the memoryless law inside the ODE",
    ),
    (
        "safety.enabled",
        "the safety governor caps the sampled controller's commands from the readings; the \
         continuous model is the paper's, without it",
    ),
    (
        "escape.mode",
        "the trap escape is a state machine over the sampled controller's updates; the \
         continuous model is the paper's, without it",
    ),
    (
        "vff.goal_repulsion_distance",
        "the continuous model's force law is the paper's exact-ray VFF, without the \
         goal-scaled repulsion",
    ),
    (
        "navigator.method",
        "the continuous model integrates the paper's VFF; VFH+ chooses among the histogram's \
         openings at each sampled update",
    ),
];

/// The first of [`SAMPLED_ONLY`] that `setup` changes from its default, as an error.
fn continuous_conflict(setup: &Setup) -> Option<SimError> {
    let vd = VffParams::default();
    let nav = &setup.navigator;
    let changed = [
        nav.vff.force_source != vd.force_source,
        nav.vff.window != vd.window,
        nav.controller.steer_filter_tau.is_some(),
        nav.safety.enabled,
        nav.escape.mode != crate::escape::EscapeMode::Off,
        nav.vff.goal_repulsion_distance.is_some(),
        nav.method != crate::navigator::Method::Vff,
    ];
    SAMPLED_ONLY
        .iter()
        .zip(changed)
        .find(|(_, changed)| *changed)
        .map(|(&(key, why), _)| SimError::NotInContinuousMode { key, why })
}

/// The most sensor readings a run may take (each is kept for the readings log: about
/// 1 GB at this count).
pub const MAX_READINGS: f64 = 1.0e7;

/// The most ray casts a run's sensor may make (readings times `sensor.rays` sub-rays).
pub const MAX_RAY_CASTS: f64 = 1.0e8;

/// The sensor's workload over `sim.t_max`, bounded by [`MAX_READINGS`] and
/// [`MAX_RAY_CASTS`]: an upper estimate of the readings (a ring fires `count` sonars every
/// `schedule.ranging_time`, the turret one sonar at most that often, the ideal sensor
/// `count` rays every `sim.control_period`) and of their rays.
fn check_workload(setup: &Setup) -> Result<(), ParamError> {
    let t_max = setup.sim.t_max;
    let ranging = setup.navigator.schedule.ranging_time;
    // The acoustic model casts up to three rays per sub-ray (the hit, the check that its
    // facing point is in sight, the mirrored ray), and a ring sonar also hears the pulses of
    // the neighbours whose cones overlap its own.
    let acoustic = setup.sonar.echo_model == crate::sonar::EchoModel::Acoustic;
    let per_ray = if acoustic { 3 } else { 1 };
    let sub_rays = setup.sonar.rays.saturating_mul(per_ray);
    let (interval_key, interval, per, rays) = match setup.sensor {
        SensorKind::Rotating => ("schedule.ranging_time", ranging, 1.0, sub_rays),
        SensorKind::Ring { count } => {
            let overlapping = if acoustic {
                let n = count as f64 * setup.sonar.beam_width / core::f64::consts::PI;
                (n as usize + 1).min(count.saturating_sub(1))
            } else {
                0
            };
            (
                "schedule.ranging_time",
                ranging,
                count as f64 / setup.sonar.firing_groups.max(1) as f64,
                sub_rays.saturating_mul(1 + overlapping),
            )
        }
        SensorKind::Ideal { count } => (
            "sim.control_period",
            setup.sim.control_period,
            count as f64,
            1,
        ),
    };
    if !(interval.is_finite() && interval > 0.0) {
        return Ok(()); // rejected with its own message by the validations that follow
    }
    let readings = (t_max / interval + 1.0) * per;
    if readings > MAX_READINGS {
        return Err(ParamError::new(
            interval_key,
            interval,
            "a period giving at most 1e7 sensor readings over sim.t_max",
        ));
    }
    if readings * rays as f64 > MAX_RAY_CASTS {
        return Err(ParamError::new(
            "sensor.rays",
            rays as f64,
            "fewer sub-rays: at most 1e8 ray casts over sim.t_max (readings times sensor.rays)",
        ));
    }
    Ok(())
}

/// Check `setup` the way [`run`] does before running it, and build its navigator.
///
/// In order: the `sim.*` and `sensor.*` parameters, `robot.radius`, the sensor count,
/// continuous mode needing the ideal sensor and leaving the sampled-only settings at their
/// defaults ([`SimError::NotInContinuousMode`]), the navigator's parameters, the start and
/// the target inside the grid, the start disc clear of obstacles and the target outside
/// them.
/// The navigator's layout, maximum range and beam half-angle are taken from
/// [`Setup::sensor`] and the sonar, and the radius of the safety governor's swept disc and
/// of the escape's clearance from [`Setup::robot`].
pub fn check(setup: &Setup) -> Result<Navigator, SimError> {
    setup.sim.validate()?;
    setup.sonar.validate()?;
    check_workload(setup)?;
    let _ = positive("robot.radius", setup.robot.radius)?;
    let mut nav = setup.navigator.clone();
    nav.layout.layout = setup.sensor.layout();
    nav.layout.max_range = setup.sonar.max_range;
    nav.layout.beam_half_angle = setup.sensor.beam_half_angle(&setup.sonar);
    nav.set_robot_radius(setup.robot.radius);
    if let SensorKind::Ring { count } | SensorKind::Ideal { count } = setup.sensor
        && !(1..=360).contains(&count)
    {
        return Err(ParamError::new("sensor.count", count as f64, "an integer in 1..=360").into());
    }
    if setup.sim.mode == SimMode::Continuous && !matches!(setup.sensor, SensorKind::Ideal { .. }) {
        return Err(SimError::ContinuousNeedsIdealSensor {
            sensor: setup.sensor.name(),
        });
    }
    if setup.sim.mode == SimMode::Continuous
        && let Some(e) = continuous_conflict(setup)
    {
        return Err(e);
    }
    let navigator = Navigator::new(nav, setup.robot.start, setup.target)?;
    let start = setup.robot.start.position();
    for (what, p) in [("robot.start", start), ("target.position", setup.target)] {
        if !navigator.grid().contains(p) {
            return Err(SimError::OutsideGrid { what, position: p });
        }
    }
    let clearance = setup.world.clearance(start, setup.robot.radius, 0.0);
    if clearance <= 0.0 {
        return Err(SimError::StartInsideObstacle {
            position: start,
            clearance,
        });
    }
    if setup.world.contains_point(setup.target, 0.0) {
        return Err(SimError::TargetInsideObstacle {
            position: setup.target,
        });
    }
    Ok(navigator)
}

/// Run `setup` to its outcome, with `observer` hooked in.
///
/// ```
/// use vff_core::sim::{run, NoObserver, Setup, SensorKind, SimConfig, RobotConfig};
/// use vff_core::navigator::NavigatorConfig;
/// use vff_core::grid::GridConfig;
/// use vff_core::sonar::SonarModel;
/// use vff_core::world::World;
/// use vff_core::{Pose2, Vec2};
/// let setup = Setup {
///     world: World::empty(),
///     robot: RobotConfig { start: Pose2::new(0.5, 0.5, 0.0), radius: 0.15 },
///     target: Vec2::new(2.5, 0.5),
///     navigator: NavigatorConfig {
///         grid: GridConfig { width: 40, height: 20, origin: Vec2::zeros(), ..GridConfig::default() },
///         ..NavigatorConfig::default()
///     },
///     sensor: SensorKind::Ideal { count: 12 },
///     sonar: SonarModel::default(),
///     sim: SimConfig::default(),
/// };
/// let result = run(&setup, &mut NoObserver).unwrap();
/// assert_eq!(result.outcome.name(), "reached");
/// ```
pub fn run(setup: &Setup, observer: &mut dyn Observer) -> Result<RunResult, SimError> {
    engine::run(setup, observer)
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Command;
    use crate::grid::GridConfig;
    use crate::math::norm;
    use crate::world::{Motion, Obstacle, Shape};
    use alloc::vec;

    /// The test fixture (vff-io's recorder tests keep a copy): start (0, 0, 0), target
    /// (-1, 1), robot radius 0.1 m, an 8 m x 8 m grid, Fcr 0.003, v_max 0.15 m/s.
    fn setup(world: World, sensor: SensorKind, mode: SimMode) -> Setup {
        let mut navigator = NavigatorConfig {
            grid: GridConfig {
                width: 80,
                height: 80,
                origin: Vec2::new(-4.0, -4.0),
                ..GridConfig::default()
            },
            ..NavigatorConfig::default()
        };
        navigator.vff.fcr = 0.003;
        navigator.controller.v_max = 0.15;
        if mode == SimMode::Continuous {
            // The paper's model: no governor and no escape.
            navigator.safety.enabled = false;
            navigator.escape.mode = crate::escape::EscapeMode::Off;
        }
        Setup {
            world,
            robot: RobotConfig {
                start: Pose2::new(0.0, 0.0, 0.0),
                radius: 0.1,
            },
            target: Vec2::new(-1.0, 1.0),
            navigator,
            sensor,
            sonar: SonarModel::default(),
            sim: SimConfig {
                mode,
                t_max: 60.0,
                ..SimConfig::default()
            },
        }
    }

    /// A post of radius 0.15 m at (-0.5, 0.5), on the line from the start to the target.
    fn post() -> World {
        World::new(vec![Obstacle::fixed(
            Shape::circle(Vec2::new(-0.5, 0.5), 0.15).unwrap(),
        )])
        .unwrap()
    }

    #[test]
    fn empty_world_path_is_a_straight_line() {
        for mode in [SimMode::Sampled, SimMode::Continuous] {
            let mut s = setup(World::empty(), SensorKind::Ideal { count: 12 }, mode);
            s.robot.start.theta = 0.75 * core::f64::consts::PI; // facing the target
            let r = run(&s, &mut NoObserver).unwrap();
            assert_eq!(r.outcome.name(), "reached", "{mode:?}");
            // Lateral deviation from the start-target line stays tiny.
            let dir = s.target / norm(s.target);
            for smp in &r.samples {
                let lateral = (smp.x * dir.y - smp.y * dir.x).abs();
                assert!(lateral < 0.02, "{mode:?}: {lateral} at t = {}", smp.t);
            }
            assert!(r.metrics.path_ratio < 1.02, "{:?}", r.metrics);
        }
    }

    /// The continuous model in free space against scipy 1.17.1's `solve_ivp(method="RK23")`
    /// on the same equations and tolerances (`benches/scipy_continuous.py` wrote these
    /// figures): `nfev`, accepted steps, and the arrival time and pose. The run integrates
    /// once over the whole span, so its cost is scipy's, plus two evaluations at the arrival
    /// (the slope at the crossing, and again once the robot is stopped).
    #[test]
    fn continuous_mode_costs_what_scipy_rk23_costs() {
        /// One free-space problem and scipy's figures for it.
        struct Case {
            name: &'static str,
            target: Vec2,
            gains: (f64, f64, f64),
            nfev: u64,
            steps: u64,
            t_arrive: f64,
            pose: [f64; 3],
        }
        let cases = [
            Case {
                name: "paper-fig1",
                target: Vec2::new(3.0, 0.0),
                gains: (0.5, 3.0, 2.0),
                nfev: 38,
                steps: 9,
                t_arrive: 9.666666666666666,
                pose: [2.9, 0.0, 0.0],
            },
            Case {
                name: "paper-fig2b-free",
                target: Vec2::new(-1.0, 1.0),
                gains: (7.0, 5.0, 10.0),
                nfev: 74,
                steps: 22,
                t_arrive: 4.612703569677683,
                pose: [-0.9243163394481727, 0.9346395874747123, 2.428333443524899],
            },
        ];
        for Case {
            name,
            target,
            gains: (k1, k2, omega_max),
            nfev,
            steps,
            t_arrive,
            pose,
        } in cases
        {
            let mut s = setup(
                World::empty(),
                SensorKind::Ideal { count: 12 },
                SimMode::Continuous,
            );
            s.target = target;
            s.navigator.grid.origin = Vec2::new(-4.0, -4.0);
            s.navigator.controller = crate::control::ControllerParams {
                k1,
                k2,
                omega_max,
                ..Default::default()
            };
            s.sim.t_max = 120.0;
            s.sim.after_arrival = 0.0;
            let r = run(&s, &mut NoObserver).unwrap();
            assert_eq!(r.outcome.name(), "reached", "{name}: {:?}", r.outcome);
            let ratio = r.stats.nfev as f64 / nfev as f64;
            assert!(
                ratio <= 1.2,
                "{name}: {} evaluations against scipy's {nfev} ({ratio:.2}x), {:?}",
                r.stats.nfev,
                r.stats
            );
            assert_eq!(r.stats.nfev, nfev + 2, "{name}: {:?}", r.stats);
            assert_eq!(r.stats.naccept, steps, "{name}: {:?}", r.stats);
            // The trajectories agree: the same arrival, and the samples on the same path.
            let t = r.outcome.time();
            assert!((t - t_arrive).abs() < 1e-9, "{name}: arrived at {t}");
            let end = r.samples.last().unwrap();
            for (got, want) in [end.x, end.y, end.theta].iter().zip(pose) {
                assert!((got - want).abs() < 1e-9, "{name}: {end:?} vs {pose:?}");
            }
            assert!(r.samples.len() as f64 > t / s.sim.control_period);
        }
    }

    #[test]
    fn continuous_outputs_come_from_the_dense_output_of_one_integration() {
        let s = setup(post(), SensorKind::Ideal { count: 12 }, SimMode::Continuous);
        let r = run(&s, &mut NoObserver).unwrap();
        assert_eq!(r.outcome.name(), "reached", "{:?}", r.metrics);
        // Steps are not cut at the output times: fewer accepted steps than outputs, and
        // steps longer than the output period.
        let ta = r.metrics.time_to_goal;
        let steps = r.dense.steps();
        assert!(steps.iter().any(|d| d.h() > 2.0 * s.sim.control_period));
        assert!(
            (steps.len() as f64) < ta / s.sim.control_period,
            "{}",
            steps.len()
        );
        // The outputs: every control period, plus the arrival, each from the dense output,
        // and each with its ideal readings taken at the same pose and time.
        let period = s.sim.control_period;
        for (i, smp) in r.samples.iter().enumerate() {
            let on_grid = (smp.t / period - libm::round(smp.t / period)).abs() < 1e-9;
            assert!(
                on_grid || (smp.t - ta).abs() < 1e-12,
                "sample {i} at {}",
                smp.t
            );
            let p = r.pose_at(smp.t).unwrap();
            assert!((p.x - smp.x).abs() < 1e-12 && (p.y - smp.y).abs() < 1e-12);
            let rays: Vec<_> = r.readings.iter().filter(|q| q.t == smp.t).collect();
            assert_eq!(rays.len(), 12, "readings at {}", smp.t);
            assert!(rays.iter().all(|q| q.pose.x == smp.x && q.pose.y == smp.y));
        }
        let last = r.samples.last().unwrap();
        assert_eq!(r.dense.t_end(), last.t);
        assert!(last.t >= ta + s.sim.after_arrival);
    }

    #[test]
    fn continuous_mode_honours_the_slowdowns() {
        // The robot starts facing away from the target: it turns round at omega_max first.
        let mut s = setup(
            World::empty(),
            SensorKind::Ideal { count: 12 },
            SimMode::Continuous,
        );
        s.robot.start.theta = -0.2 * core::f64::consts::PI;
        let plain = run(&s, &mut NoObserver).unwrap();
        s.navigator.controller.turn_slowdown = true;
        let slowed = run(&s, &mut NoObserver).unwrap();
        assert_eq!(slowed.outcome.name(), "reached");
        let v_max = s.navigator.controller.v_max;
        let floor = s.navigator.controller.min_speed_fraction * v_max;
        // While turning at the limit the speed is at its floor; without the slow-down it is
        // v_max throughout.
        assert!(
            plain.samples[1..10]
                .iter()
                .all(|q| (q.v - v_max).abs() < 1e-12)
        );
        let turning = slowed.samples[1];
        assert!((turning.omega.abs() - s.navigator.controller.omega_max).abs() < 1e-12);
        assert!((turning.v - floor).abs() < 1e-12, "{turning:?}");
        for q in &slowed.samples {
            let want = (1.0 - q.omega.abs() / s.navigator.controller.omega_max).max(0.1) * v_max;
            assert!(q.v == 0.0 || (q.v - want).abs() < 1e-9, "{q:?}");
        }
        assert!(slowed.metrics.path_ratio < plain.metrics.path_ratio);
        // The obstacle slow-down: near the post the robot drives slower.
        let mut s = setup(post(), SensorKind::Ideal { count: 12 }, SimMode::Continuous);
        let fast = run(&s, &mut NoObserver).unwrap();
        s.navigator.controller.obstacle_slowdown = Some(crate::control::ObstacleSlowdown {
            repulsion_full: 1.0,
        });
        let slow = run(&s, &mut NoObserver).unwrap();
        assert_eq!(slow.outcome.name(), "reached");
        assert_eq!(fast.outcome.name(), "reached");
        assert!(
            slow.metrics.mean_speed < 0.9 * fast.metrics.mean_speed,
            "{:?}",
            slow.metrics
        );
        assert!(slow.metrics.time_to_goal > fast.metrics.time_to_goal);
    }

    #[test]
    fn every_sensor_avoids_a_post_on_the_line() {
        // (sensor, mode, the clearance the robot keeps from the post, m). Reaching implies
        // no collision; the margin is the behaviour: the ideal rays see the post all the
        // time, the single sonar later (one reading every half second, mapped on the beam
        // axis), so it passes closer. Its targeted readings aimed once per cycle passed the
        // post at 2 mm.
        for (sensor, mode, margin) in [
            (SensorKind::Ideal { count: 12 }, SimMode::Sampled, 0.08),
            (SensorKind::Ideal { count: 12 }, SimMode::Continuous, 0.08),
            (SensorKind::Rotating, SimMode::Sampled, 0.01),
        ] {
            let r = run(&setup(post(), sensor, mode), &mut NoObserver).unwrap();
            assert_eq!(
                r.outcome.name(),
                "reached",
                "{sensor:?} {mode:?}: {:?}",
                r.metrics
            );
            assert!(
                r.metrics.min_clearance > margin,
                "{sensor:?} {mode:?}: {}",
                r.metrics.min_clearance
            );
            // It went round the post: the straight line would run through it.
            assert!(r.metrics.path_ratio > 1.2, "{:?}", r.metrics);
            assert!(r.metrics.max_distance_after_arrival <= 0.1 + 1e-9);
        }
    }

    #[test]
    fn the_readings_and_both_force_sources_drive_round_the_post() {
        use crate::vff::ForceSource;
        // With the old 10-slot table, 12 ideal rays shared slots, readings overwrote each
        // other and the robot ran into the post with force_source = "readings".
        for source in [ForceSource::Readings, ForceSource::Both] {
            for sensor in [
                SensorKind::Ideal { count: 12 },
                SensorKind::Ring { count: 12 },
                SensorKind::Rotating,
            ] {
                if source == ForceSource::Both && matches!(sensor, SensorKind::Ring { .. }) {
                    // In front of the post the ring's doubled repulsion (grid and table)
                    // balances the attraction: VFF's local minimum, reported as stuck.
                    continue;
                }
                let mut s = setup(post(), sensor, SimMode::Sampled);
                s.navigator.vff.force_source = source;
                // The paper's VFF: this checks the force sources, not the governor (with it,
                // the rotating sonar's "both" stops in front of the post: see the notes of
                // the safety issue).
                s.navigator.safety.enabled = false;
                // The force sources, not the sensor: the cone's nearest surface.
                s.sonar.echo_model = crate::sonar::EchoModel::Nearest;
                let r = run(&s, &mut NoObserver).unwrap();
                assert_eq!(
                    r.outcome.name(),
                    "reached",
                    "{source:?} {sensor:?}: {:?}",
                    r.metrics
                );
                assert!(
                    r.metrics.min_clearance > 0.04,
                    "{source:?} {sensor:?}: {}",
                    r.metrics.min_clearance
                );
                assert!(
                    r.metrics.path_ratio > 1.2,
                    "{source:?} {sensor:?}: {:?}",
                    r.metrics
                );
                // The source matters: the path is not the grid-only one.
                s.navigator.vff.force_source = ForceSource::Grid;
                let grid = run(&s, &mut NoObserver).unwrap();
                assert_ne!(grid.samples, r.samples, "{source:?} {sensor:?}");
            }
        }
    }

    #[test]
    fn driving_blind_into_a_wall_is_a_collision_at_the_right_place() {
        let wall = World::new(vec![Obstacle::fixed(
            Shape::segment(Vec2::new(-0.6, -2.0), Vec2::new(-0.6, 2.0)).unwrap(),
        )])
        .unwrap();
        for mode in [SimMode::Sampled, SimMode::Continuous] {
            let mut s = setup(wall.clone(), SensorKind::Ideal { count: 12 }, mode);
            s.navigator.vff.fcr = 0.0;
            // Blind on purpose: without repulsion and without the governor, which would stop
            // the robot before the wall (its own test, below).
            s.navigator.safety.enabled = false;
            s.target = Vec2::new(-2.0, 0.0);
            s.robot.start = Pose2::new(0.0, 0.0, core::f64::consts::PI);
            let r = run(&s, &mut NoObserver).unwrap();
            match r.outcome {
                Outcome::Collided { position, .. } => {
                    assert!((position.x + 0.5).abs() < 1e-6, "{mode:?} {position:?}");
                }
                o => panic!("{mode:?}: expected a collision, got {o:?}"),
            }
        }
    }

    /// A U open toward the start (0, 0), its base at x = -1 across the line to (-2, 0), and
    /// a robot in its mouth facing the base.
    fn u_trap(sensor: SensorKind) -> Setup {
        let u = Shape::polyline(
            &[
                Vec2::new(-0.6, 1.0),
                Vec2::new(-1.0, 1.0),
                Vec2::new(-1.0, -1.0),
                Vec2::new(-0.6, -1.0),
            ],
            false,
        )
        .unwrap();
        let mut s = setup(
            World::new(vec![Obstacle::fixed(u)]).unwrap(),
            sensor,
            SimMode::Sampled,
        );
        s.target = Vec2::new(-2.0, 0.0);
        s.robot.start = Pose2::new(0.0, 0.0, core::f64::consts::PI);
        s
    }

    #[test]
    fn a_u_shaped_trap_is_reported_as_stuck() {
        let mut s = u_trap(SensorKind::Ideal { count: 12 });
        s.sim.stuck_time = 8.0;
        let r = run(&s, &mut NoObserver).unwrap();
        assert_eq!(r.outcome.name(), "stuck", "{:?}", r.outcome);
    }

    /// The U trap with the rotating sonar, time for the escape, and the escape `escape`.
    fn u_trap_setup(escape: crate::escape::EscapeMode) -> Setup {
        let mut s = u_trap(SensorKind::Rotating);
        s.sim.t_max = 150.0;
        s.sim.stuck_time = 60.0;
        s.navigator.escape.mode = escape;
        // The escape's logic, on the sensor it was written against: with the acoustic model
        // the trap's flat walls go silent at grazing angles (see the sonar's own tests).
        s.sonar.echo_model = crate::sonar::EchoModel::Nearest;
        s
    }

    #[test]
    fn the_escape_leaves_the_u_trap_that_holds_the_paper_vff() {
        use crate::escape::EscapeMode;
        let off = run(&u_trap_setup(EscapeMode::Off), &mut NoObserver).unwrap();
        assert_eq!(off.outcome.name(), "stuck", "{:?}", off.outcome);
        let on = run(&u_trap_setup(EscapeMode::WallFollow), &mut NoObserver).unwrap();
        assert_eq!(on.outcome.name(), "reached", "{:?}", on.outcome);
        assert!(on.metrics.min_clearance > 0.0, "{:?}", on.metrics);
    }

    #[test]
    fn the_escape_stops_for_an_unreachable_target_instead_of_circling() {
        use crate::escape::EscapeMode;
        // The target inside a closed square: following goes round, then round the other
        // way, and the robot stops; it does not circle until the time limit.
        let square = Shape::polyline(
            &[
                Vec2::new(-1.6, -0.6),
                Vec2::new(-2.8, -0.6),
                Vec2::new(-2.8, 0.6),
                Vec2::new(-1.6, 0.6),
            ],
            true,
        )
        .unwrap();
        let mut s = u_trap_setup(EscapeMode::WallFollow);
        s.world = World::new(vec![Obstacle::fixed(square)]).unwrap();
        s.target = Vec2::new(-2.2, 0.0);
        s.navigator.escape.max_follow_time = 40.0;
        s.sim.t_max = 400.0;
        s.sim.stuck_time = 30.0;
        let r = run(&s, &mut NoObserver).unwrap();
        assert_eq!(r.outcome.name(), "stuck", "{:?}", r.outcome);
        assert!(r.metrics.duration < 300.0, "{:?}", r.metrics);
        assert!(r.metrics.min_clearance > 0.0, "{:?}", r.metrics);
    }

    #[test]
    fn the_governor_stops_a_robot_before_a_wall_it_cannot_feel() {
        // No repulsion at all: only the governor stands between the robot and the wall.
        let wall = World::new(vec![Obstacle::fixed(
            Shape::segment(Vec2::new(-0.6, -2.0), Vec2::new(-0.6, 2.0)).unwrap(),
        )])
        .unwrap();
        for sensor in [SensorKind::Rotating, SensorKind::Ideal { count: 12 }] {
            let mut s = setup(wall.clone(), sensor, SimMode::Sampled);
            s.navigator.vff.fcr = 0.0;
            s.target = Vec2::new(-2.0, 0.0);
            s.robot.start = Pose2::new(0.0, 0.0, core::f64::consts::PI);
            s.sim.t_max = 30.0;
            s.sim.stuck_time = 100.0;
            let r = run(&s, &mut NoObserver).unwrap();
            assert!(
                !matches!(r.outcome, Outcome::Collided { .. }),
                "{sensor:?}: {:?}",
                r.outcome
            );
            // It stopped before the wall, keeping the governor's margin, and it stands
            // still there.
            let last = r.samples.last().unwrap();
            assert!(last.x > -0.6 + 0.1, "{sensor:?}: {last:?}");
            assert!(
                r.metrics.min_clearance >= 0.0,
                "{sensor:?}: {:?}",
                r.metrics
            );
        }
    }

    #[test]
    fn a_gap_of_one_and_a_half_diameters_is_passed_by_vfh_and_not_by_vff() {
        use crate::navigator::Method;
        // A wall across the way at x = -1 with a gap 0.9 m wide (1.5 diameters of a robot
        // of radius 0.3 m) on the line to the target.
        let wall = |y0: f64, y1: f64| {
            let c = Vec2::new(-1.0, 0.5 * (y0 + y1));
            let h = Vec2::new(0.05, 0.5 * (y1 - y0));
            Obstacle::fixed(Shape::rectangle(c, h, 0.0).unwrap())
        };
        let world = World::new(vec![wall(-3.5, -0.45), wall(0.45, 3.5)]).unwrap();
        let mut s = setup(world, SensorKind::Ideal { count: 72 }, SimMode::Sampled);
        s.robot.radius = 0.3;
        // The default repulsion (the fixture's is weaker).
        s.navigator.vff.fcr = VffParams::default().fcr;
        s.target = Vec2::new(-2.0, 0.0);
        s.robot.start = Pose2::new(0.0, 0.0, core::f64::consts::PI);
        s.sim.t_max = 60.0;
        s.sim.stuck_time = 20.0;
        let vff = run(&s, &mut NoObserver).unwrap();
        assert_ne!(vff.outcome.name(), "reached", "{:?}", vff.outcome);
        assert_ne!(vff.outcome.name(), "collided", "{:?}", vff.outcome);
        s.navigator.method = Method::VfhPlus;
        s.navigator.vfh.safety_distance = 0.02;
        let vfh = run(&s, &mut NoObserver).unwrap();
        assert_eq!(vfh.outcome.name(), "reached", "{:?}", vfh.outcome);
        assert!(vfh.metrics.min_clearance > 0.0, "{:?}", vfh.metrics);
        // Through the gap, not round the wall's ends 3.5 m away.
        assert!(vfh.metrics.path_ratio < 1.5, "{:?}", vfh.metrics);
        // The histograms are kept every 0.25 s for VFH+ (none for VFF): 72 sectors of 5
        // degrees, the gap's direction open in them while the robot heads through.
        assert!(vff.histograms.is_empty());
        let h = &vfh.histograms;
        assert!(h.len() as f64 >= vfh.outcome.time() / HISTOGRAM_PERIOD - 1.0);
        assert!(
            h.windows(2)
                .all(|w| (w[1].t - w[0].t - HISTOGRAM_PERIOD).abs() < 1e-6)
        );
        assert!(
            h.iter()
                .all(|f| f.primary.len() == 72 && f.masked.len() == 72)
        );
        let near = h
            .iter()
            .find(|f| f.pose.x < -0.5 && f.pose.x > -0.8)
            .unwrap();
        let west = near.masked[36];
        assert!(!west, "the direction through the gap (180 degrees) is open");
        assert!(near.masked.iter().any(|&b| b), "the wall blocks the rest");
    }

    #[test]
    fn same_seed_gives_bit_identical_runs_and_noise_matters() {
        let mut s = setup(post(), SensorKind::Rotating, SimMode::Sampled);
        s.sonar.noise_std = 0.02;
        s.sonar.miss_probability = 0.05;
        s.sim.t_max = 20.0;
        let a = run(&s, &mut NoObserver).unwrap();
        let b = run(&s, &mut NoObserver).unwrap();
        assert_eq!(a.samples, b.samples);
        assert_eq!(a.readings, b.readings);
        s.sim.seed = 99;
        let c = run(&s, &mut NoObserver).unwrap();
        assert_ne!(a.readings, c.readings);
    }

    #[test]
    fn a_moving_obstacle_is_avoided() {
        // A disc crossing the straight path from below at 0.1 m/s.
        let crossing = Obstacle::moving(
            Shape::circle(Vec2::new(1.5, -1.2), 0.15).unwrap(),
            Motion::ConstantVelocity {
                velocity: Vec2::new(0.0, 0.1),
            },
        )
        .unwrap();
        let mut s = setup(
            World::new(vec![crossing]).unwrap(),
            SensorKind::Ideal { count: 12 },
            SimMode::Sampled,
        );
        s.target = Vec2::new(3.0, 0.0);
        let r = run(&s, &mut NoObserver).unwrap();
        assert_eq!(r.outcome.name(), "reached", "{:?}", r.metrics);
        // It keeps away from the disc as it crosses; driving straight on, blind to it, it
        // would meet it.
        assert!(
            r.metrics.min_clearance > 0.15,
            "{}",
            r.metrics.min_clearance
        );
        s.navigator.vff.fcr = 0.0;
        let blind = run(&s, &mut NoObserver).unwrap();
        assert_eq!(blind.outcome.name(), "collided", "{:?}", blind.outcome);
    }

    #[test]
    fn the_dense_output_follows_the_exact_arc_between_the_samples() {
        // In sampled mode the command is held between control updates, so between two
        // samples the robot drives the exact arc of the first one's command: the dense
        // output inside the steps must lie on it.
        let r = run(
            &setup(post(), SensorKind::Ideal { count: 12 }, SimMode::Sampled),
            &mut NoObserver,
        )
        .unwrap();
        let mut worst: f64 = 0.0;
        let mut moving = 0;
        for w in r.samples.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            if a.v == 0.0 && a.omega == 0.0 {
                continue;
            }
            moving += 1;
            for x in [0.25, 0.5, 0.75] {
                let t = a.t + x * (b.t - a.t);
                let exact = crate::kinematics::drive_exact(
                    Pose2::new(a.x, a.y, a.theta),
                    Command::new(a.v, a.omega),
                    t - a.t,
                );
                let p = r.pose_at(t).unwrap();
                let err = (p.x - exact.x)
                    .abs()
                    .max((p.y - exact.y).abs())
                    .max(crate::math::angle_diff(exact.theta, p.theta).abs());
                worst = worst.max(err);
            }
        }
        assert!(moving > 100, "{moving}");
        // rtol 1e-3 and atol 1e-6 on steps of at most one 50 ms period.
        assert!(worst < 1e-5, "dense output off the arc by {worst}");
        assert!(r.pose_at(-1.0).is_none());
        assert!(r.pose_at(r.samples.last().unwrap().t + 1.0).is_none());
    }

    #[test]
    fn bad_setups_are_clear_errors() {
        let mut s = setup(post(), SensorKind::Ideal { count: 12 }, SimMode::Sampled);
        s.robot.start = Pose2::new(-0.5, 0.45, 0.0);
        assert!(matches!(
            run(&s, &mut NoObserver),
            Err(SimError::StartInsideObstacle { .. })
        ));
        let mut s = setup(post(), SensorKind::Ideal { count: 12 }, SimMode::Sampled);
        s.target = Vec2::new(-0.5, 0.5);
        assert!(matches!(
            run(&s, &mut NoObserver),
            Err(SimError::TargetInsideObstacle { .. })
        ));
        let mut s = setup(post(), SensorKind::Ideal { count: 12 }, SimMode::Sampled);
        s.target = Vec2::new(10.0, 0.0);
        assert!(matches!(
            run(&s, &mut NoObserver),
            Err(SimError::OutsideGrid {
                what: "target.position",
                ..
            })
        ));
        let s = setup(post(), SensorKind::Rotating, SimMode::Continuous);
        assert!(matches!(
            run(&s, &mut NoObserver),
            Err(SimError::ContinuousNeedsIdealSensor { sensor: "rotating" })
        ));
        for (key, change) in [
            ("vff.force_source", 0),
            ("vff.window", 1),
            ("controller.steer_filter_tau", 2),
        ] {
            let mut s = setup(post(), SensorKind::Ideal { count: 12 }, SimMode::Continuous);
            match change {
                0 => s.navigator.vff.force_source = crate::vff::ForceSource::Readings,
                1 => s.navigator.vff.window = 21,
                _ => s.navigator.controller.steer_filter_tau = Some(0.2),
            }
            match run(&s, &mut NoObserver) {
                Err(e @ SimError::NotInContinuousMode { key: k, .. }) => {
                    assert_eq!(k, key);
                    assert!(alloc::format!("{e}").starts_with(key), "{e}");
                }
                other => panic!("{key}: {other:?}"),
            }
            s.sim.mode = SimMode::Sampled;
            assert!(check(&s).is_ok(), "{key} is fine in sampled mode");
        }
        let mut s = setup(post(), SensorKind::Rotating, SimMode::Sampled);
        s.sim.control_period = 0.0;
        match run(&s, &mut NoObserver) {
            Err(SimError::Param(e)) => assert_eq!(e.name, "sim.control_period"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn unbounded_workloads_are_rejected_before_running() {
        // A control period longer than the run: readings would pile up until the update.
        let mut s = setup(post(), SensorKind::Ring { count: 12 }, SimMode::Sampled);
        s.sim.t_max = 10.0;
        s.sim.control_period = 1e5;
        match check(&s) {
            Err(SimError::Param(e)) => assert_eq!(e.name, "sim.control_period", "{e}"),
            Err(other) => panic!("{other:?}"),
            Ok(_) => panic!("accepted"),
        }
        // A ring ranging every microsecond: 1.2e9 readings over 100 s.
        let mut s = setup(post(), SensorKind::Ring { count: 12 }, SimMode::Sampled);
        s.navigator.schedule.ranging_time = 1e-6;
        match check(&s) {
            Err(SimError::Param(e)) => assert_eq!(e.name, "schedule.ranging_time", "{e}"),
            Err(other) => panic!("{other:?}"),
            Ok(_) => panic!("accepted"),
        }
        // 100000 sub-rays a reading.
        for sensor in [SensorKind::Ring { count: 12 }, SensorKind::Rotating] {
            let mut s = setup(post(), sensor, SimMode::Sampled);
            s.sim.t_max = 120.0;
            s.sonar.rays = 100_000;
            match check(&s) {
                Err(SimError::Param(e)) => assert_eq!(e.name, "sensor.rays", "{e}"),
                Err(other) => panic!("{other:?}"),
                Ok(_) => panic!("{sensor:?} with 100000 rays accepted"),
            }
        }
        // The ideal sensor's readings come with the control updates.
        let mut s = setup(post(), SensorKind::Ideal { count: 360 }, SimMode::Sampled);
        s.sim.t_max = 1e4;
        s.sim.control_period = 1e-3;
        match check(&s) {
            Err(SimError::Param(e)) => assert_eq!(e.name, "sim.control_period", "{e}"),
            Err(other) => panic!("{other:?}"),
            Ok(_) => panic!("accepted"),
        }
        // The defaults are far inside the budgets.
        for sensor in [
            SensorKind::Ring { count: 12 },
            SensorKind::Rotating,
            SensorKind::Ideal { count: 12 },
        ] {
            assert!(check(&setup(post(), sensor, SimMode::Sampled)).is_ok());
        }
    }

    #[test]
    fn the_time_after_arrival_ends_by_t_max() {
        for mode in [SimMode::Sampled, SimMode::Continuous] {
            let mut s = setup(post(), SensorKind::Ideal { count: 12 }, mode);
            let reached = run(&s, &mut NoObserver).unwrap();
            let ta = reached.outcome.time();
            s.sim.t_max = ta + 1.0;
            s.sim.after_arrival = 1e9;
            let r = run(&s, &mut NoObserver).unwrap();
            assert_eq!(r.outcome, Outcome::Reached { time: ta }, "{mode:?}");
            let end = r.samples.last().unwrap().t;
            assert!(
                end <= s.sim.t_max + s.sim.control_period + 1e-9,
                "{mode:?}: ran to {end}"
            );
        }
    }

    #[test]
    fn an_observer_can_cancel_a_run() {
        struct StopAt(f64);
        impl Observer for StopAt {
            fn keep_going(&mut self, t: f64) -> bool {
                t < self.0
            }
        }
        let s = setup(post(), SensorKind::Ideal { count: 12 }, SimMode::Sampled);
        match run(&s, &mut StopAt(1.0)) {
            Err(SimError::Cancelled { time }) => assert!((1.0..1.1).contains(&time)),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_pair_of_observers_sees_everything_twice_and_either_can_cancel() {
        #[derive(Default)]
        struct Count {
            samples: usize,
            readings: usize,
            outcomes: usize,
            asked: usize,
            stop_at: Option<f64>,
        }
        impl Observer for Count {
            fn on_sample(&mut self, _: &Sample, _: &Navigator) {
                self.samples += 1;
            }
            fn on_reading(&mut self, _: &ReadingRecord, _: &Navigator) {
                self.readings += 1;
            }
            fn on_outcome(&mut self, _: &Outcome) {
                self.outcomes += 1;
            }
            fn keep_going(&mut self, t: f64) -> bool {
                self.asked += 1;
                self.stop_at.is_none_or(|s| t < s)
            }
        }
        let s = setup(post(), SensorKind::Ideal { count: 12 }, SimMode::Sampled);
        let (mut a, mut b) = (Count::default(), Count::default());
        let r = run(&s, &mut (&mut a, &mut b)).unwrap();
        for c in [&a, &b] {
            assert_eq!(c.samples, r.samples.len());
            assert_eq!(c.readings, r.readings.len());
            assert_eq!(c.outcomes, 1);
        }
        assert_eq!(a.asked, b.asked);
        // The second says stop: the first is still asked every time, and the run stops.
        let mut a = Count::default();
        let mut b = Count {
            stop_at: Some(1.0),
            ..Count::default()
        };
        match run(&s, &mut (&mut a, &mut b)) {
            Err(SimError::Cancelled { time }) => assert!((1.0..1.1).contains(&time)),
            other => panic!("{other:?}"),
        }
        assert_eq!(a.asked, b.asked);
        assert_eq!(a.outcomes, 0);
    }
}
