//! Robot kinematics: the unicycle model, the differential-drive wheel mapping and odometry.
//!
//! The unicycle: `x' = v cos(theta)`, `y' = v sin(theta)`, `theta' = omega`.
//!
//! A differential drive with wheel radius `r` and track width `b` (distance between the
//! wheel contact points) turns `(v, omega)` into wheel angular rates
//! `w_left = (v - omega b / 2) / r`, `w_right = (v + omega b / 2) / r`, and back.
//! Units: metres, seconds, radians.

use crate::control::Command;
use crate::error::{ParamError, positive};
use crate::math::{Pose2, sin_cos, wrap_angle};

/// The unicycle's state derivative `[x', y', theta']` at heading `theta` under `cmd`.
///
/// ```
/// use vff_core::control::Command;
/// use vff_core::kinematics::unicycle_rhs;
/// let d = unicycle_rhs(0.0, Command::new(1.0, 0.5));
/// assert_eq!(d, [1.0, 0.0, 0.5]);
/// ```
#[inline]
pub fn unicycle_rhs(theta: f64, cmd: Command) -> [f64; 3] {
    let (s, c) = sin_cos(theta);
    [cmd.v * c, cmd.v * s, cmd.omega]
}

/// The exact pose after driving `cmd` for `dt` seconds from `pose` (a circular arc, or a
/// straight line when `omega` is zero). The heading is wrapped into `(-pi, pi]`.
///
/// This is the closed-form solution of the unicycle ODE under a constant command; tests of
/// the integrator and odometry compare against it.
pub fn drive_exact(pose: Pose2, cmd: Command, dt: f64) -> Pose2 {
    let dth = cmd.omega * dt;
    let (s0, c0) = sin_cos(pose.theta);
    let (dx, dy) = if dth.abs() < 1e-9 {
        // Second-order series of the arc: avoids dividing by a vanishing omega.
        let d = cmd.v * dt;
        (d * (c0 - 0.5 * dth * s0), d * (s0 + 0.5 * dth * c0))
    } else {
        let (s1, c1) = sin_cos(pose.theta + dth);
        let rho = cmd.v / cmd.omega;
        (rho * (s1 - s0), -rho * (c1 - c0))
    };
    Pose2::new(pose.x + dx, pose.y + dy, wrap_angle(pose.theta + dth))
}

/// Wheel angular rates of a differential drive, rad/s (positive drives the robot forward).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelRates {
    /// Left wheel, rad/s.
    pub left: f64,
    /// Right wheel, rad/s.
    pub right: f64,
}

/// Geometry of a differential drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiffDrive {
    wheel_radius: f64,
    track_width: f64,
}

impl DiffDrive {
    /// A drive with wheels of `wheel_radius` metres, `track_width` metres apart.
    pub fn new(wheel_radius: f64, track_width: f64) -> Result<Self, ParamError> {
        Ok(Self {
            wheel_radius: positive("drive.wheel_radius", wheel_radius)?,
            track_width: positive("drive.track_width", track_width)?,
        })
    }

    /// Wheel radius, metres.
    pub fn wheel_radius(&self) -> f64 {
        self.wheel_radius
    }

    /// Track width, metres.
    pub fn track_width(&self) -> f64 {
        self.track_width
    }

    /// The wheel rates that realise `cmd`.
    ///
    /// ```
    /// use vff_core::control::Command;
    /// use vff_core::kinematics::DiffDrive;
    /// let d = DiffDrive::new(0.05, 0.2).unwrap();
    /// let w = d.wheel_rates(Command::new(0.1, 0.0));
    /// assert!((w.left - 2.0).abs() < 1e-12 && (w.right - 2.0).abs() < 1e-12);
    /// ```
    pub fn wheel_rates(&self, cmd: Command) -> WheelRates {
        let half = 0.5 * cmd.omega * self.track_width;
        WheelRates {
            left: (cmd.v - half) / self.wheel_radius,
            right: (cmd.v + half) / self.wheel_radius,
        }
    }

    /// The body command produced by the wheel rates `w`.
    pub fn command(&self, w: WheelRates) -> Command {
        let r = self.wheel_radius;
        Command {
            v: 0.5 * r * (w.left + w.right),
            omega: r * (w.right - w.left) / self.track_width,
        }
    }
}

/// Dead-reckoning odometry from wheel rotation increments.
///
/// Each update assumes both wheels turned at constant rates over the interval, so the robot
/// moved along a circular arc; the update is exact for that motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odometry {
    drive: DiffDrive,
    pose: Pose2,
    distance: f64,
}

impl Odometry {
    /// Odometry for `drive` starting at `pose`.
    pub fn new(drive: DiffDrive, pose: Pose2) -> Self {
        Self {
            drive,
            pose,
            distance: 0.0,
        }
    }

    /// The current pose estimate.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Total distance travelled by the robot centre, metres.
    pub fn distance(&self) -> f64 {
        self.distance
    }

    /// Reset the estimate to `pose`.
    pub fn set_pose(&mut self, pose: Pose2) {
        self.pose = pose;
    }

    /// Advance by the wheel rotations `d_left`, `d_right` (radians of wheel turn).
    pub fn update(&mut self, d_left: f64, d_right: f64) -> Pose2 {
        let r = self.drive.wheel_radius;
        let sl = r * d_left;
        let sr = r * d_right;
        let ds = 0.5 * (sl + sr);
        let dth = (sr - sl) / self.drive.track_width;
        // Driving ds with turn dth over unit time is the constant command (ds, dth).
        self.pose = drive_exact(self.pose, Command::new(ds, dth), 1.0);
        self.distance += ds.abs();
        self.pose
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::{PI, TAU};

    #[test]
    fn exact_drive_straight_and_quarter_circle() {
        let p = drive_exact(Pose2::new(1.0, 2.0, 0.0), Command::new(0.5, 0.0), 2.0);
        assert!((p.x - 2.0).abs() < 1e-12 && (p.y - 2.0).abs() < 1e-12 && p.theta == 0.0);
        // Radius 1 m, a quarter turn counter-clockwise from heading 0: ends at (1, 1) facing +y.
        let p = drive_exact(Pose2::default(), Command::new(1.0, 1.0), PI / 2.0);
        assert!((p.x - 1.0).abs() < 1e-12, "{p:?}");
        assert!((p.y - 1.0).abs() < 1e-12, "{p:?}");
        assert!((p.theta - PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn exact_drive_is_continuous_as_omega_vanishes() {
        let a = drive_exact(Pose2::new(0.0, 0.0, 0.3), Command::new(1.0, 1e-10), 1.0);
        let b = drive_exact(Pose2::new(0.0, 0.0, 0.3), Command::new(1.0, 1e-8), 1.0);
        assert!((a.x - b.x).abs() < 1e-8 && (a.y - b.y).abs() < 1e-8);
    }

    #[test]
    fn wheel_mapping_round_trips_and_matches_formula() {
        let d = DiffDrive::new(0.03, 0.15).unwrap();
        let cmd = Command::new(0.2, -1.3);
        let w = d.wheel_rates(cmd);
        assert!((w.left - (0.2 + 1.3 * 0.075) / 0.03).abs() < 1e-12);
        assert!((w.right - (0.2 - 1.3 * 0.075) / 0.03).abs() < 1e-12);
        let back = d.command(w);
        assert!((back.v - cmd.v).abs() < 1e-12 && (back.omega - cmd.omega).abs() < 1e-12);
    }

    #[test]
    fn spin_in_place_turns_wheels_opposite() {
        let d = DiffDrive::new(0.05, 0.2).unwrap();
        let w = d.wheel_rates(Command::new(0.0, 1.0));
        assert!((w.left + w.right).abs() < 1e-12 && w.right > 0.0);
    }

    #[test]
    fn odometry_of_a_full_circle_returns_to_the_start() {
        let d = DiffDrive::new(0.05, 0.2).unwrap();
        let mut o = Odometry::new(d, Pose2::new(1.0, -1.0, 0.5));
        // Left wheel on a 0.4 m radius circle, right on 0.6 m: centre radius 0.5 m.
        let n = 1000;
        let left_total = TAU * 0.4 / 0.05;
        let right_total = TAU * 0.6 / 0.05;
        for _ in 0..n {
            let _ = o.update(left_total / n as f64, right_total / n as f64);
        }
        let p = o.pose();
        assert!(
            (p.x - 1.0).abs() < 1e-9 && (p.y + 1.0).abs() < 1e-9,
            "{p:?}"
        );
        assert!((wrap_angle(p.theta - 0.5)).abs() < 1e-9);
        assert!((o.distance() - TAU * 0.5).abs() < 1e-9);
    }

    #[test]
    fn odometry_matches_the_body_command() {
        let d = DiffDrive::new(0.04, 0.3).unwrap();
        let cmd = Command::new(0.25, 0.8);
        let w = d.wheel_rates(cmd);
        let mut o = Odometry::new(d, Pose2::default());
        let dt = 0.7;
        let p = o.update(w.left * dt, w.right * dt);
        let q = drive_exact(Pose2::default(), cmd, dt);
        assert!((p.x - q.x).abs() < 1e-12 && (p.y - q.y).abs() < 1e-12);
    }

    #[test]
    fn bad_geometry_is_rejected_with_its_key() {
        assert_eq!(
            DiffDrive::new(0.0, 0.2).unwrap_err().name,
            "drive.wheel_radius"
        );
        assert_eq!(
            DiffDrive::new(0.05, f64::NAN).unwrap_err().name,
            "drive.track_width"
        );
    }
}
