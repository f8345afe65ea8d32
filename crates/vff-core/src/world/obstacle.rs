//! Obstacles (one shape or a cluster) and their motions: static, constant velocity, waypoints.

use alloc::string::String;
use alloc::vec::Vec;

use super::error::{WorldError, WorldErrorKind, err};
use super::shape::{Shape, check_vec, point_ok, size};
use crate::math::{Pose2, Vec2, floor, norm};

/// How a waypoint path continues after its last point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PathMode {
    /// From the last point straight back to the first, round and round.
    #[default]
    Loop,
    /// Back and forth along the path: first to last, last to first, ...
    PingPong,
}

/// How an obstacle moves. Motions translate the obstacle's shapes (no rotation); the shapes
/// are given where the obstacle is at `t = 0`.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Motion {
    /// Never moves.
    #[default]
    Static,
    /// Moves with constant `velocity` (m/s): displacement `velocity * t`.
    ConstantVelocity {
        /// Velocity, m/s.
        velocity: Vec2,
    },
    /// Follows the polyline through `points` at constant `speed` (m/s), starting at
    /// `points[0]` at `t = 0`; the displacement at `t` is `path(t) - points[0]`, so the
    /// shapes are given where the obstacle is when at the first waypoint.
    Waypoints {
        /// Path points, m (>= 1; repeated points are allowed and skipped).
        points: Vec<Vec2>,
        /// Speed along the path, m/s (> 0).
        speed: f64,
        /// What happens after the last point.
        mode: PathMode,
    },
}

impl Motion {
    /// Check the motion's parameters (`"obstacle.motion.velocity.x"`,
    /// `"obstacle.motion.speed"`, `"obstacle.motion.points"`).
    pub fn validate(&self) -> Result<(), WorldError> {
        match self {
            Self::Static => Ok(()),
            Self::ConstantVelocity { velocity } => check_vec(
                "obstacle.motion.velocity.x",
                "obstacle.motion.velocity.y",
                *velocity,
            ),
            Self::Waypoints { points, speed, .. } => {
                let field = "obstacle.motion.points";
                if points.is_empty() {
                    return Err(err(WorldErrorKind::TooFewPoints {
                        field,
                        got: 0,
                        min: 1,
                    }));
                }
                for (i, p) in points.iter().enumerate() {
                    if !point_ok(p) {
                        return Err(err(WorldErrorKind::PointOutOfRange { field, index: i }));
                    }
                }
                let _ = size("obstacle.motion.speed", *speed)?;
                Ok(())
            }
        }
    }

    /// Whether the motion never moves the obstacle.
    pub fn is_static(&self) -> bool {
        match self {
            Self::Static => true,
            Self::ConstantVelocity { velocity } => velocity.x == 0.0 && velocity.y == 0.0,
            Self::Waypoints { points, .. } => points.windows(2).all(|w| w[0] == w[1]),
        }
    }

    /// The translation (m) applied to the obstacle's shapes at time `t` (s). Deterministic
    /// in `t`; a non-finite `t` gives the `t = 0` placement (no displacement).
    pub fn displacement_at(&self, t: f64) -> Vec2 {
        if !t.is_finite() {
            return Vec2::zeros();
        }
        match self {
            Self::Static => Vec2::zeros(),
            Self::ConstantVelocity { velocity } => velocity * t,
            Self::Waypoints {
                points,
                speed,
                mode,
            } => match points.first() {
                Some(p0) => path_point(points, *speed * t, *mode) - p0,
                None => Vec2::zeros(),
            },
        }
    }

    /// The pose (translation only, `theta = 0`) applied to the obstacle's shapes at `t`.
    pub fn pose_at(&self, t: f64) -> Pose2 {
        let d = self.displacement_at(t);
        Pose2::new(d.x, d.y, 0.0)
    }
}

/// The point at arc length `s` along the waypoint path (wrapped per `mode`).
fn path_point(points: &[Vec2], s: f64, mode: PathMode) -> Vec2 {
    let n = points.len();
    let Some(&first) = points.first() else {
        return Vec2::zeros();
    };
    if !s.is_finite() {
        return first;
    }
    let legs = match mode {
        PathMode::Loop if n > 1 => n,
        _ => n - 1,
    };
    let leg = |i: usize| (points[i], points[(i + 1) % n]);
    let mut total = 0.0;
    for i in 0..legs {
        let (a, b) = leg(i);
        total += norm(b - a);
    }
    if !total.is_finite() || total <= 0.0 {
        return first;
    }
    let mut u = match mode {
        PathMode::Loop => s - floor(s / total) * total,
        PathMode::PingPong => {
            let period = 2.0 * total;
            let v = s - floor(s / period) * period;
            if v > total { period - v } else { v }
        }
    };
    u = u.clamp(0.0, total);
    for i in 0..legs {
        let (a, b) = leg(i);
        let len = norm(b - a);
        if len > 0.0 && u <= len {
            return a + (b - a) * (u / len);
        }
        u -= len;
    }
    // Rounding left a sliver past the last leg: the path's end.
    match mode {
        PathMode::Loop => first,
        PathMode::PingPong => points[n - 1],
    }
}

/// An obstacle: one shape, or a named cluster of shapes moved together, and its motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    name: String,
    pub(super) shapes: Vec<Shape>,
    pub(super) motion: Motion,
    pub(super) raster: Option<f64>,
}

impl Obstacle {
    /// A static obstacle of one shape (no name).
    pub fn fixed(shape: Shape) -> Self {
        Self {
            name: String::new(),
            shapes: alloc::vec![shape],
            motion: Motion::Static,
            raster: None,
        }
    }

    /// An obstacle of one shape with `motion` (validated).
    pub fn moving(shape: Shape, motion: Motion) -> Result<Self, WorldError> {
        Self::cluster("", alloc::vec![shape], motion)
    }

    /// A named cluster: `shapes` (at least one) moved together by `motion` (validated).
    pub fn cluster(name: &str, shapes: Vec<Shape>, motion: Motion) -> Result<Self, WorldError> {
        if shapes.is_empty() {
            return Err(err(WorldErrorKind::EmptyCluster));
        }
        motion.validate()?;
        Ok(Self {
            name: String::from(name),
            shapes,
            motion,
            raster: None,
        })
    }

    /// The same obstacle with the name `name`.
    pub fn named(mut self, name: &str) -> Self {
        self.name = String::from(name);
        self
    }

    /// The same obstacle marked as part of a raster (an occupancy map's merged cells of side
    /// `cell` m): its box faces are the raster's, not the true surface's, which matters to
    /// the acoustic sensor model (see [`SurfaceHit::raster`]).
    ///
    /// [`SurfaceHit::raster`]: super::SurfaceHit::raster
    pub fn rastered(mut self, cell: f64) -> Self {
        self.raster = Some(cell);
        self
    }

    /// The raster cell size (m) if the obstacle is part of an occupancy map's raster.
    pub fn raster_cell(&self) -> Option<f64> {
        self.raster
    }

    /// The obstacle's name (empty if none was given).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The obstacle's shapes, placed as at `t = 0`.
    pub fn shapes(&self) -> &[Shape] {
        &self.shapes
    }

    /// The obstacle's motion.
    pub fn motion(&self) -> &Motion {
        &self.motion
    }

    /// The translation applied to the shapes at time `t` (see [`Motion::pose_at`]).
    pub fn pose_at(&self, t: f64) -> Pose2 {
        self.motion.pose_at(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::World;
    use crate::world::test_support::{close, v};
    use alloc::vec;
    use core::f64::consts::FRAC_PI_2;

    #[test]
    fn constant_velocity_moves_linearly() {
        let m = Motion::ConstantVelocity {
            velocity: v(1.0, -0.5),
        };
        assert_eq!(m.pose_at(0.0), Pose2::new(0.0, 0.0, 0.0));
        assert_eq!(m.pose_at(2.0), Pose2::new(2.0, -1.0, 0.0));
        assert_eq!(Motion::Static.pose_at(5.0), Pose2::new(0.0, 0.0, 0.0));
    }

    #[test]
    fn waypoint_loop_goes_round_the_closed_path() {
        // Square of side 1 at speed 1: perimeter 4 s.
        let m = Motion::Waypoints {
            points: vec![v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)],
            speed: 1.0,
            mode: PathMode::Loop,
        };
        let at = |t: f64| m.displacement_at(t);
        assert!((at(0.5) - v(0.5, 0.0)).norm() < 1e-12);
        assert!((at(1.5) - v(1.0, 0.5)).norm() < 1e-12);
        assert!((at(3.5) - v(0.0, 0.5)).norm() < 1e-12); // the closing leg
        assert!((at(4.25) - v(0.25, 0.0)).norm() < 1e-12); // second lap
        assert!((at(-0.5) - v(0.0, 0.5)).norm() < 1e-12); // before t = 0, on the closing leg
    }

    #[test]
    fn waypoint_ping_pong_reverses_at_the_ends() {
        // Path (0,0) -> (2,0) -> (2,2), length 4, at 2 m/s: end at t = 2, back at t = 4.
        let m = Motion::Waypoints {
            points: vec![v(10.0, 0.0), v(12.0, 0.0), v(12.0, 2.0)],
            speed: 2.0,
            mode: PathMode::PingPong,
        };
        let at = |t: f64| m.displacement_at(t);
        assert!((at(0.5) - v(1.0, 0.0)).norm() < 1e-12);
        assert!((at(1.5) - v(2.0, 1.0)).norm() < 1e-12);
        assert!((at(2.0) - v(2.0, 2.0)).norm() < 1e-12);
        assert!((at(2.5) - v(2.0, 1.0)).norm() < 1e-12);
        assert!((at(3.5) - v(1.0, 0.0)).norm() < 1e-12);
        assert!((at(4.0) - v(0.0, 0.0)).norm() < 1e-12);
        assert!((at(4.5) - v(1.0, 0.0)).norm() < 1e-12);
        // Deterministic: the same t gives the same bits.
        assert_eq!(at(123.456), at(123.456));
    }

    #[test]
    fn degenerate_waypoints_stay_put() {
        let m = Motion::Waypoints {
            points: vec![v(1.0, 1.0)],
            speed: 1.0,
            mode: PathMode::Loop,
        };
        assert_eq!(m.displacement_at(7.0), Vec2::zeros());
        assert!(m.is_static());
        assert_eq!(
            Motion::ConstantVelocity {
                velocity: v(1.0, 0.0)
            }
            .displacement_at(f64::NAN),
            Vec2::zeros()
        );
    }

    #[test]
    fn moving_obstacle_is_seen_where_its_motion_puts_it() {
        // A disc starting at (5, 0) moving +y at 1 m/s.
        let disc = Shape::circle(v(5.0, 0.0), 0.5).unwrap();
        let mover = Obstacle::moving(
            disc,
            Motion::ConstantVelocity {
                velocity: v(0.0, 1.0),
            },
        )
        .unwrap();
        let w = World::new(vec![mover]).unwrap();
        assert!(close(
            w.ray_cast(v(0.0, 0.0), 0.0, 10.0, 0.0).unwrap(),
            4.5,
            1e-12
        ));
        assert_eq!(w.ray_cast(v(0.0, 0.0), 0.0, 10.0, 2.0), None);
        assert!(close(
            w.ray_cast(v(0.0, 2.0), 0.0, 10.0, 2.0).unwrap(),
            4.5,
            1e-12
        ));
        assert!(close(w.distance(v(5.0, 3.0), 2.0), 0.5, 1e-12));
        assert!(w.contains_point(v(5.0, 2.0), 2.0));
        assert!(!w.contains_point(v(5.0, 0.0), 2.0));
        let b = w.bounds_at(2.0).unwrap();
        assert!(close(b.min.y, 1.5, 1e-12) && close(b.max.y, 2.5, 1e-12));
    }

    #[test]
    fn cluster_moves_all_its_shapes_and_reports_its_index() {
        let shapes = vec![
            Shape::circle(v(0.0, 5.0), 0.5).unwrap(),
            Shape::rectangle(v(1.0, 5.0), v(0.2, 0.2), 0.0).unwrap(),
        ];
        let cart = Obstacle::cluster(
            "cart",
            shapes,
            Motion::ConstantVelocity {
                velocity: v(1.0, 0.0),
            },
        )
        .unwrap();
        let wall = Obstacle::fixed(Shape::segment(v(-10.0, 8.0), v(10.0, 8.0)).unwrap());
        let w = World::new(vec![wall, cart]).unwrap();
        assert_eq!(w.obstacles()[1].name(), "cart");
        // At t = 2 the box is at x = 3: a ray up x = 3 hits its bottom at y = 4.8.
        let hit = w.ray_hit(v(3.0, 0.0), FRAC_PI_2, 10.0, 2.0).unwrap();
        assert!(close(hit.distance, 4.8, 1e-12));
        assert_eq!(hit.obstacle, 1);
        // At t = 0 the same ray reaches the wall.
        let hit = w.ray_hit(v(3.0, 0.0), FRAC_PI_2, 10.0, 0.0).unwrap();
        assert!(close(hit.distance, 8.0, 1e-12));
        assert_eq!(hit.obstacle, 0);
    }
}
