//! Conversion between our nalgebra types and parry's glam types (the only place that does it).

use parry2d_f64::bounding_volume::Aabb;

use super::Bounds;
use crate::math::{Vec2, sin_cos};

/// parry's 2-D vector (glam `DVec2`).
pub(super) type PVec = parry2d_f64::math::Vector;
/// parry's 2-D rigid transform (glamx `DPose2`).
pub(super) type PPose = parry2d_f64::math::Pose;

/// nalgebra vector -> parry vector.
#[inline]
pub(super) fn to_parry(v: Vec2) -> PVec {
    PVec::new(v.x, v.y)
}

/// parry vector -> nalgebra vector.
#[inline]
pub(super) fn from_parry(v: PVec) -> Vec2 {
    Vec2::new(v.x, v.y)
}

/// A parry pose from a translation and a rotation angle. The rotation is built from
/// `libm` sine and cosine so that it is bit-identical with and without `std`.
#[inline]
pub(super) fn parry_pose(translation: Vec2, angle: f64) -> PPose {
    let (s, c) = sin_cos(angle);
    PPose::from_parts(
        to_parry(translation),
        parry2d_f64::math::Rot2::from_cos_sin_unchecked(c, s),
    )
}

/// parry AABB -> our bounds.
#[inline]
pub(super) fn to_bounds(aabb: &Aabb) -> Bounds {
    Bounds {
        min: from_parry(aabb.mins),
        max: from_parry(aabb.maxs),
    }
}
