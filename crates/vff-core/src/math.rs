//! Small geometric helpers: [`Pose2`], angle wrapping and the shortest rotational difference.
//!
//! Angles are radians, counter-clockwise from the world x axis. Floating-point functions go
//! through [`libm`] so that results are the same with and without `std`, on every target: a
//! scenario and a seed give bit-identical runs.

use core::f64::consts::{PI, TAU};

/// A 2-D vector in metres (positions, offsets) or force units (forces).
pub type Vec2 = nalgebra::Vector2<f64>;

/// A planar pose: position in metres and heading `theta` in radians.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// x position, metres.
    pub x: f64,
    /// y position, metres.
    pub y: f64,
    /// Heading, radians counter-clockwise from the world x axis.
    pub theta: f64,
}

impl Pose2 {
    /// A pose at `(x, y)` metres with heading `theta` radians.
    ///
    /// ```
    /// use vff_core::Pose2;
    /// let p = Pose2::new(1.0, 2.0, 0.5);
    /// assert_eq!(p.position().x, 1.0);
    /// ```
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// The position as a vector, metres.
    pub fn position(&self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }

    /// Whether all three components are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }

    /// Transform a point given in this pose's frame (robot frame) into the world frame.
    pub fn to_world(&self, local: Vec2) -> Vec2 {
        let (s, c) = sin_cos(self.theta);
        Vec2::new(
            self.x + c * local.x - s * local.y,
            self.y + s * local.x + c * local.y,
        )
    }

    /// Transform a world point into this pose's frame (robot frame).
    pub fn to_local(&self, world: Vec2) -> Vec2 {
        let (s, c) = sin_cos(self.theta);
        let d = world - self.position();
        Vec2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
    }
}

/// Wrap an angle into `(-pi, pi]`.
///
/// Non-finite input is returned unchanged (NaN stays NaN) so that callers' finiteness checks
/// still see it.
///
/// ```
/// use vff_core::math::wrap_angle;
/// use core::f64::consts::PI;
/// assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
/// assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
/// ```
pub fn wrap_angle(a: f64) -> f64 {
    if !a.is_finite() {
        return a;
    }
    if a > -PI && a <= PI {
        return a;
    }
    let mut r = libm::fmod(a, TAU);
    if r <= -PI {
        r += TAU;
    } else if r > PI {
        r -= TAU;
    }
    r
}

/// The shortest rotation from `from` to `to`, in `(-pi, pi]`: `wrap(to - from)`.
///
/// This is the heading error the steering law uses; subtracting raw angles instead makes a
/// robot spin the long way round when the desired direction crosses +-pi.
///
/// ```
/// use vff_core::math::angle_diff;
/// // From 170 degrees to -170 degrees is +20 degrees, not -340.
/// let d = angle_diff(170f64.to_radians(), (-170f64).to_radians());
/// assert!((d - 20f64.to_radians()).abs() < 1e-12);
/// ```
pub fn angle_diff(from: f64, to: f64) -> f64 {
    wrap_angle(to - from)
}

/// `sqrt` through libm (same result with and without std).
#[inline]
pub fn sqrt(x: f64) -> f64 {
    libm::sqrt(x)
}

/// `atan2(y, x)` through libm.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// `(sin a, cos a)` through libm.
#[inline]
pub fn sin_cos(a: f64) -> (f64, f64) {
    libm::sincos(a)
}

/// `floor` through libm.
#[inline]
pub fn floor(x: f64) -> f64 {
    libm::floor(x)
}

/// `x^e` through libm.
#[inline]
pub fn powf(x: f64, e: f64) -> f64 {
    libm::pow(x, e)
}

/// `exp` through libm.
#[inline]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

/// Euclidean length of a vector through libm.
#[inline]
pub fn norm(v: Vec2) -> f64 {
    libm::hypot(v.x, v.y)
}

/// The direction of `v` in radians, `atan2(v.y, v.x)`.
#[inline]
pub fn heading_of(v: Vec2) -> f64 {
    atan2(v.y, v.x)
}

/// The unit vector at angle `a`.
#[inline]
pub fn unit(a: f64) -> Vec2 {
    let (s, c) = sin_cos(a);
    Vec2::new(c, s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn wrap_keeps_values_in_range_unchanged() {
        for a in [-3.0, -1.0, 0.0, 1.0, 3.0, PI] {
            assert_eq!(wrap_angle(a), a);
        }
    }

    #[test]
    fn wrap_maps_minus_pi_to_plus_pi() {
        assert_eq!(wrap_angle(-PI), PI);
    }

    #[test]
    fn angle_diff_takes_the_short_way_across_pi() {
        let d = angle_diff(3.0, -3.0);
        assert!((d - (TAU - 6.0)).abs() < 1e-12, "{d}");
        let d = angle_diff(-3.0, 3.0);
        assert!((d + (TAU - 6.0)).abs() < 1e-12, "{d}");
    }

    #[test]
    fn pose_frames_round_trip() {
        let p = Pose2::new(1.0, -2.0, 0.7);
        let w = Vec2::new(3.0, 4.0);
        let back = p.to_world(p.to_local(w));
        assert!((back - w).norm() < 1e-12);
        // A point one metre ahead of a robot facing +y is at (x, y + 1).
        let q = Pose2::new(0.0, 0.0, PI / 2.0);
        let ahead = q.to_world(Vec2::new(1.0, 0.0));
        assert!((ahead - Vec2::new(0.0, 1.0)).norm() < 1e-12);
    }

    proptest! {
        #[test]
        fn wrap_lands_in_half_open_interval(a in -1.0e6f64..1.0e6) {
            let w = wrap_angle(a);
            prop_assert!(w > -PI && w <= PI, "wrap({}) = {}", a, w);
            // Same direction: sin and cos agree.
            prop_assert!((libm::sin(w) - libm::sin(a)).abs() < 1e-6);
            prop_assert!((libm::cos(w) - libm::cos(a)).abs() < 1e-6);
        }

        #[test]
        fn angle_diff_is_at_most_pi(a in -10.0f64..10.0, b in -10.0f64..10.0) {
            let d = angle_diff(a, b);
            prop_assert!(d.abs() <= PI + 1e-12);
            prop_assert!((wrap_angle(a + d) - wrap_angle(b)).abs() < 1e-9
                || (wrap_angle(a + d) - wrap_angle(b)).abs() > TAU - 1e-9);
        }
    }
}
