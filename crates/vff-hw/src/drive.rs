//! Differential drive on two steppers: `(v, omega)` to wheel step rates, step generation
//! with carried fractions, and odometry from the steps taken.
//!
//! Conventions: `v` in m/s (forward positive), `omega` in rad/s (counter-clockwise
//! positive), wheel rates in steps/s of the wheel (positive drives the robot forward, before
//! the per-side `invert_*` flags map them onto the motors).
//!
//! With wheel radius `r`, track width `b` (distance between the wheel contact points) and
//! `N` steps per wheel turn:
//! `w_left = (v - omega b / 2) / r`, `w_right = (v + omega b / 2) / r` (rad/s), and
//! `steps/s = w N / (2 pi)`. When a wheel would exceed `max_step_rate`, both are scaled by
//! the same factor, which keeps the turning radius `v / omega`.
//!
//! The wheel mapping and the arc odometry are vff-core's ([`kinematics::DiffDrive`],
//! [`kinematics::Odometry`]); this module adds what stepper motors need on top: steps
//! instead of radians, the saturation scaling, the acceleration limit and the step
//! accumulation.

use core::f64::consts::TAU;
use core::fmt;

use vff_core::ParamError;
use vff_core::control::Command;
use vff_core::error::{finite, non_negative, positive};
use vff_core::kinematics;
use vff_core::math::Pose2;

use crate::stepper::{Direction, StepAccumulator, Stepper};

/// The drive's geometry and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveConfig {
    /// Wheel radius, metres (default 0.03).
    pub wheel_radius: f64,
    /// Distance between the two wheels' contact points, metres (default 0.15).
    pub track_width: f64,
    /// Motor steps per wheel turn (default 4096: a 28BYJ-48 half stepping, direct drive).
    pub steps_per_turn: u32,
    /// Highest step rate of either wheel, steps/s (default 800).
    pub max_step_rate: f64,
    /// Highest change of a wheel's step rate, steps/s^2, or `None` for instant rate
    /// changes (default `Some(2000.0)`; steppers that are accelerated too hard skip steps,
    /// and skipped steps make the odometry lie).
    pub max_step_accel: Option<f64>,
    /// The left motor turns backwards for forward motion (mirrored mounting).
    pub invert_left: bool,
    /// The right motor turns backwards for forward motion (mirrored mounting).
    pub invert_right: bool,
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            wheel_radius: 0.03,
            track_width: 0.15,
            steps_per_turn: 4096,
            max_step_rate: 800.0,
            max_step_accel: Some(2000.0),
            invert_left: false,
            invert_right: false,
        }
    }
}

/// Wheel step rates for one `(v, omega)` command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelRates {
    /// Left wheel, steps/s, positive forward.
    pub left: f64,
    /// Right wheel, steps/s, positive forward.
    pub right: f64,
    /// The factor both rates were scaled by to respect `max_step_rate` (1 if not).
    pub scale: f64,
    /// Whether the command exceeded `max_step_rate` and was scaled down.
    pub saturated: bool,
}

impl DriveConfig {
    /// Check every field; the error names the field as `drive.<field>`.
    pub fn validate(&self) -> Result<(), ParamError> {
        let _ = positive("drive.wheel_radius", self.wheel_radius)?;
        let _ = positive("drive.track_width", self.track_width)?;
        if self.steps_per_turn == 0 {
            return Err(ParamError::new(
                "drive.steps_per_turn",
                0.0,
                "an integer >= 1",
            ));
        }
        let _ = positive("drive.max_step_rate", self.max_step_rate)?;
        if let Some(a) = self.max_step_accel {
            let _ = positive("drive.max_step_accel", a)?;
        }
        Ok(())
    }

    /// Distance a wheel rolls per step, metres: `2 pi r / N`.
    pub fn metres_per_step(&self) -> f64 {
        TAU * self.wheel_radius / f64::from(self.steps_per_turn)
    }

    /// Wheel turn per step, radians: `2 pi / N`.
    pub fn radians_per_step(&self) -> f64 {
        TAU / f64::from(self.steps_per_turn)
    }

    /// The drive geometry in vff-core's terms (wheel radius and track width validated).
    pub fn kinematics(&self) -> Result<kinematics::DiffDrive, ParamError> {
        kinematics::DiffDrive::new(self.wheel_radius, self.track_width)
    }

    /// The wheel step rates for forward speed `v` (m/s) and turn rate `omega` (rad/s),
    /// scaled together when either exceeds `max_step_rate`.
    ///
    /// ```
    /// use vff_hw::drive::DriveConfig;
    /// let c = DriveConfig { wheel_radius: 0.05, track_width: 0.2, steps_per_turn: 200,
    ///                       max_step_rate: 1000.0, ..DriveConfig::default() };
    /// // 0.1 m/s straight: 2 rad/s per wheel = 200 / pi steps/s.
    /// let w = c.wheel_rates(0.1, 0.0);
    /// assert!((w.left - 200.0 / std::f64::consts::PI).abs() < 1e-9);
    /// assert_eq!(w.left, w.right);
    /// assert!(!w.saturated);
    /// ```
    ///
    /// A configuration whose wheel radius or track width fails [`DriveConfig::validate`]
    /// has no wheel rates: the result is NaN rates with `scale` NaN.
    pub fn wheel_rates(&self, v: f64, omega: f64) -> WheelRates {
        let Ok(geometry) = self.kinematics() else {
            return WheelRates {
                left: f64::NAN,
                right: f64::NAN,
                scale: f64::NAN,
                saturated: false,
            };
        };
        let w = geometry.wheel_rates(Command::new(v, omega));
        let per_rad = f64::from(self.steps_per_turn) / TAU;
        let left = w.left * per_rad;
        let right = w.right * per_rad;
        let peak = left.abs().max(right.abs());
        if peak > self.max_step_rate {
            let scale = self.max_step_rate / peak;
            WheelRates {
                left: left * scale,
                right: right * scale,
                scale,
                saturated: true,
            }
        } else {
            WheelRates {
                left,
                right,
                scale: 1.0,
                saturated: false,
            }
        }
    }

    /// The `(v, omega)` (m/s, rad/s) that wheel step rates `left`, `right` (steps/s)
    /// produce: the inverse of [`DriveConfig::wheel_rates`] without saturation.
    /// NaN for a configuration whose geometry fails [`DriveConfig::validate`].
    pub fn velocity(&self, left: f64, right: f64) -> (f64, f64) {
        let Ok(geometry) = self.kinematics() else {
            return (f64::NAN, f64::NAN);
        };
        let per_step = self.radians_per_step();
        let c = geometry.command(kinematics::WheelRates {
            left: left * per_step,
            right: right * per_step,
        });
        (c.v, c.omega)
    }
}

/// Dead reckoning of a differential drive from wheel steps: vff-core's
/// [`kinematics::Odometry`] fed with the steps counted.
///
/// Each update treats the motion as one circular arc: the wheels roll `ds_l`, `ds_r`
/// (metres, `r dphi`), the heading turns `dtheta = (ds_r - ds_l) / b`, and the robot
/// follows the arc of that length and turn: exact for constant wheel rates between updates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odometry {
    inner: kinematics::Odometry,
    radians_per_step: f64,
}

impl Odometry {
    /// Odometry for the geometry of `config` (validated), starting at `pose`.
    pub fn new(config: &DriveConfig, pose: Pose2) -> Result<Self, ParamError> {
        config.validate()?;
        Ok(Self {
            inner: kinematics::Odometry::new(config.kinematics()?, pose),
            radians_per_step: config.radians_per_step(),
        })
    }

    /// The current pose estimate (metres, radians; heading in `(-pi, pi]`).
    pub fn pose(&self) -> Pose2 {
        self.inner.pose()
    }

    /// Reset the pose estimate (e.g. from an external fix).
    pub fn set_pose(&mut self, pose: Pose2) {
        self.inner.set_pose(pose);
    }

    /// Path length travelled by the robot's centre so far, metres (always >= 0).
    pub fn distance(&self) -> f64 {
        self.inner.distance()
    }

    /// Add `left` and `right` wheel steps (signed, positive forward) and return the new pose.
    pub fn update(&mut self, left: i64, right: i64) -> Pose2 {
        self.inner.update(
            left as f64 * self.radians_per_step,
            right as f64 * self.radians_per_step,
        )
    }
}

/// One of the two wheels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Wheel {
    /// The left wheel.
    Left,
    /// The right wheel.
    Right,
}

/// Errors of the drive. `E` is the steppers' error type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Error<E> {
    /// A wheel's stepper failed; the steps taken before it are in the odometry.
    Motor {
        /// Which wheel.
        wheel: Wheel,
        /// The stepper's error.
        error: E,
    },
    /// An argument was not finite or out of range (`drive.v`, `drive.omega`, `drive.dt`).
    InvalidInput(ParamError),
}

impl<E> From<ParamError> for Error<E> {
    fn from(e: ParamError) -> Self {
        Error::InvalidInput(e)
    }
}

impl<E: fmt::Debug> fmt::Display for Error<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Motor { wheel, error } => write!(f, "{wheel:?} wheel motor error: {error:?}"),
            Error::InvalidInput(p) => write!(f, "drive: {p}"),
        }
    }
}

impl<E: fmt::Debug> core::error::Error for Error<E> {}

/// Whole steps taken by each wheel in one [`DiffDrive::tick`], signed, positive forward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WheelSteps {
    /// Left wheel steps.
    pub left: i64,
    /// Right wheel steps.
    pub right: i64,
}

/// A differential drive on two steppers of the same type, with odometry.
///
/// Use: [`DiffDrive::set_velocity`] whenever a new command arrives, and
/// [`DiffDrive::tick`] with the elapsed time, often: each tick takes the whole steps due
/// (fractions carry over) and updates the pose. Call it at least every
/// `1 / max_step_rate` seconds so each wheel takes at most one step per tick; with longer
/// ticks the steps due are taken back to back. [`DiffDrive::stop`] stops at once and
/// releases both motors.
#[derive(Debug)]
pub struct DiffDrive<S> {
    config: DriveConfig,
    left: S,
    right: S,
    target: WheelRates,
    rate_left: f64,
    rate_right: f64,
    acc_left: StepAccumulator,
    acc_right: StepAccumulator,
    odometry: Odometry,
    total: WheelSteps,
}

impl<S: Stepper> DiffDrive<S> {
    /// A drive on the `left` and `right` steppers with `config` (validated), at rest, the
    /// pose estimate starting at `pose`.
    pub fn new(config: DriveConfig, left: S, right: S, pose: Pose2) -> Result<Self, ParamError> {
        let odometry = Odometry::new(&config, pose)?;
        Ok(Self {
            config,
            left,
            right,
            target: WheelRates {
                scale: 1.0,
                ..WheelRates::default()
            },
            rate_left: 0.0,
            rate_right: 0.0,
            acc_left: StepAccumulator::new(),
            acc_right: StepAccumulator::new(),
            odometry,
            total: WheelSteps::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DriveConfig {
        &self.config
    }

    /// The left stepper.
    pub fn left(&self) -> &S {
        &self.left
    }

    /// The right stepper.
    pub fn right(&self) -> &S {
        &self.right
    }

    /// Give the steppers back: `(left, right)`.
    pub fn destroy(self) -> (S, S) {
        (self.left, self.right)
    }

    /// The robot's pose estimate from odometry.
    pub fn pose(&self) -> Pose2 {
        self.odometry.pose()
    }

    /// Reset the pose estimate.
    pub fn set_pose(&mut self, pose: Pose2) {
        self.odometry.set_pose(pose);
    }

    /// The odometry.
    pub fn odometry(&self) -> &Odometry {
        &self.odometry
    }

    /// Total wheel steps taken since construction, signed, positive forward.
    pub fn total_steps(&self) -> WheelSteps {
        self.total
    }

    /// The commanded (target) wheel rates.
    pub fn target(&self) -> WheelRates {
        self.target
    }

    /// The wheel rates being driven now (after acceleration limiting), steps/s.
    pub fn rates(&self) -> (f64, f64) {
        (self.rate_left, self.rate_right)
    }

    /// The `(v, omega)` (m/s, rad/s) being driven now.
    pub fn velocity(&self) -> (f64, f64) {
        self.config.velocity(self.rate_left, self.rate_right)
    }

    /// Command forward speed `v` (m/s) and turn rate `omega` (rad/s); returns the wheel
    /// rates, `saturated` if they had to be scaled down. Both must be finite.
    pub fn set_velocity(&mut self, v: f64, omega: f64) -> Result<WheelRates, ParamError> {
        let v = finite("drive.v", v)?;
        let omega = finite("drive.omega", omega)?;
        self.target = self.config.wheel_rates(v, omega);
        Ok(self.target)
    }

    /// Advance by `dt` seconds (finite, >= 0): move the wheel rates toward the target within
    /// `max_step_accel` (both wheels by the same fraction of their change), take the whole
    /// steps due on each wheel (alternating left and right) and update the odometry.
    pub fn tick(&mut self, dt: f64) -> Result<WheelSteps, Error<S::Error>> {
        let dt = non_negative("drive.dt", dt)?;
        self.limit_rates(dt);
        let due = WheelSteps {
            left: self.acc_left.advance(self.rate_left, dt),
            right: self.acc_right.advance(self.rate_right, dt),
        };
        let mut done = WheelSteps::default();
        let result = self.take_steps(due, &mut done);
        let _ = self.odometry.update(done.left, done.right);
        self.total.left += done.left;
        self.total.right += done.right;
        result.map(|()| done)
    }

    /// Stop at once: zero target and rates, drop the carried fractions, release both
    /// motors (both are tried; the first error is returned).
    pub fn stop(&mut self) -> Result<(), Error<S::Error>> {
        self.target = WheelRates {
            scale: 1.0,
            ..WheelRates::default()
        };
        self.rate_left = 0.0;
        self.rate_right = 0.0;
        self.acc_left.reset();
        self.acc_right.reset();
        self.release()
    }

    /// De-energise both motors without changing the commanded rates.
    pub fn release(&mut self) -> Result<(), Error<S::Error>> {
        let l = self.left.release().map_err(|error| Error::Motor {
            wheel: Wheel::Left,
            error,
        });
        let r = self.right.release().map_err(|error| Error::Motor {
            wheel: Wheel::Right,
            error,
        });
        l.and(r)
    }

    fn limit_rates(&mut self, dt: f64) {
        let dl = self.target.left - self.rate_left;
        let dr = self.target.right - self.rate_right;
        let fraction = match self.config.max_step_accel {
            Some(a) => {
                let change = dl.abs().max(dr.abs());
                if change > a * dt {
                    a * dt / change
                } else {
                    1.0
                }
            }
            None => 1.0,
        };
        if fraction >= 1.0 {
            self.rate_left = self.target.left;
            self.rate_right = self.target.right;
        } else {
            self.rate_left += dl * fraction;
            self.rate_right += dr * fraction;
        }
    }

    fn take_steps(
        &mut self,
        due: WheelSteps,
        done: &mut WheelSteps,
    ) -> Result<(), Error<S::Error>> {
        let n = due.left.unsigned_abs().max(due.right.unsigned_abs());
        for i in 0..n {
            if i < due.left.unsigned_abs() {
                let sign = due.left.signum();
                let dir = motor_direction(sign, self.config.invert_left);
                self.left.step(dir).map_err(|error| Error::Motor {
                    wheel: Wheel::Left,
                    error,
                })?;
                done.left += sign;
            }
            if i < due.right.unsigned_abs() {
                let sign = due.right.signum();
                let dir = motor_direction(sign, self.config.invert_right);
                self.right.step(dir).map_err(|error| Error::Motor {
                    wheel: Wheel::Right,
                    error,
                })?;
                done.right += sign;
            }
        }
        Ok(())
    }
}

/// The motor direction for a wheel step of sign `sign` (non-zero).
fn motor_direction(sign: i64, invert: bool) -> Direction {
    let forward = if sign > 0 {
        Direction::Forward
    } else {
        Direction::Reverse
    };
    if invert { forward.reversed() } else { forward }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;
    use vff_core::math::wrap_angle;

    fn cfg() -> DriveConfig {
        DriveConfig {
            wheel_radius: 0.05,
            track_width: 0.2,
            steps_per_turn: 200,
            max_step_rate: 1000.0,
            max_step_accel: None,
            invert_left: false,
            invert_right: false,
        }
    }

    #[test]
    fn straight_line_drives_both_wheels_equally() {
        let w = cfg().wheel_rates(0.5, 0.0);
        // 0.5 m/s / 0.05 m = 10 rad/s = 10 * 200 / 2pi steps/s.
        let expected = 10.0 * 200.0 / TAU;
        assert!((w.left - expected).abs() < 1e-9 && (w.right - expected).abs() < 1e-9);
        assert!(!w.saturated);
        assert_eq!(w.scale, 1.0);
    }

    #[test]
    fn spin_in_place_drives_wheels_oppositely() {
        // omega 1 rad/s: wheel speed b/2 = 0.1 m/s, 2 rad/s.
        let w = cfg().wheel_rates(0.0, 1.0);
        let expected = 2.0 * 200.0 / TAU;
        assert!((w.right - expected).abs() < 1e-9);
        assert!((w.left + expected).abs() < 1e-9);
    }

    #[test]
    fn saturation_scales_both_and_keeps_the_radius() {
        let c = cfg();
        let (v, omega) = (3.0, 5.0); // radius 0.6 m
        let w = c.wheel_rates(v, omega);
        assert!(w.saturated);
        assert!(w.scale < 1.0);
        assert!((w.left.abs().max(w.right.abs()) - 1000.0).abs() < 1e-9);
        let (v2, omega2) = c.velocity(w.left, w.right);
        assert!((v2 / omega2 - 0.6).abs() < 1e-12, "{}", v2 / omega2);
        assert!((v2 - v * w.scale).abs() < 1e-12);
    }

    #[test]
    fn velocity_inverts_wheel_rates() {
        let c = cfg();
        let w = c.wheel_rates(0.2, -0.7);
        let (v, omega) = c.velocity(w.left, w.right);
        assert!((v - 0.2).abs() < 1e-12 && (omega + 0.7).abs() < 1e-12);
    }

    #[test]
    fn odometry_straight_line() {
        let mut o = Odometry::new(&cfg(), Pose2::new(1.0, 2.0, PI / 2.0)).unwrap();
        // 200 steps = one turn = 0.1 pi metres.
        let p = o.update(200, 200);
        assert!((p.x - 1.0).abs() < 1e-12);
        assert!((p.y - (2.0 + 0.1 * PI)).abs() < 1e-12);
        assert!((p.theta - PI / 2.0).abs() < 1e-12);
        assert!((o.distance() - 0.1 * PI).abs() < 1e-12);
    }

    #[test]
    fn odometry_one_arc_matches_the_exact_circle() {
        // Left 100, right 300 steps: ds = 0.1 pi, dtheta = 0.1 pi / 0.2 = pi / 2: a quarter
        // circle of radius ds / dtheta = 0.2 m, ending at (0.2, 0.2) facing +y.
        let mut o = Odometry::new(&cfg(), Pose2::default()).unwrap();
        let p = o.update(100, 300);
        assert!((p.x - 0.2).abs() < 1e-12, "{p:?}");
        assert!((p.y - 0.2).abs() < 1e-12, "{p:?}");
        assert!((p.theta - PI / 2.0).abs() < 1e-12, "{p:?}");
    }

    #[test]
    fn odometry_full_circle_returns_to_start() {
        // dtheta per update = r (2pi/N) (1) / b = 0.05 * 2pi / 200 / 0.2: 800 updates a turn.
        let start = Pose2::new(0.3, -0.4, 1.0);
        let mut o = Odometry::new(&cfg(), start).unwrap();
        for _ in 0..800 {
            let _ = o.update(3, 4);
        }
        let p = o.pose();
        assert!((p.x - start.x).abs() < 1e-9, "{p:?}");
        assert!((p.y - start.y).abs() < 1e-9, "{p:?}");
        assert!(wrap_angle(p.theta - start.theta).abs() < 1e-9, "{p:?}");
    }

    #[test]
    fn spin_in_place_keeps_position() {
        let mut o = Odometry::new(&cfg(), Pose2::default()).unwrap();
        let p = o.update(-100, 100); // 0.05 pi m each way: pi / 2
        assert!(p.x.abs() < 1e-15 && p.y.abs() < 1e-15);
        assert!((p.theta - PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn config_errors_name_the_key() {
        let bad = |c: DriveConfig| c.validate().unwrap_err().name;
        assert_eq!(
            bad(DriveConfig {
                wheel_radius: 0.0,
                ..cfg()
            }),
            "drive.wheel_radius"
        );
        assert_eq!(
            bad(DriveConfig {
                track_width: f64::NAN,
                ..cfg()
            }),
            "drive.track_width"
        );
        assert_eq!(
            bad(DriveConfig {
                steps_per_turn: 0,
                ..cfg()
            }),
            "drive.steps_per_turn"
        );
        assert_eq!(
            bad(DriveConfig {
                max_step_rate: -1.0,
                ..cfg()
            }),
            "drive.max_step_rate"
        );
        assert_eq!(
            bad(DriveConfig {
                max_step_accel: Some(0.0),
                ..cfg()
            }),
            "drive.max_step_accel"
        );
        assert!(DriveConfig::default().validate().is_ok());
    }
}
