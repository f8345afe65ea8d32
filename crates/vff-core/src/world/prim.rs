//! The primitives (internal) a world's shapes decompose into: parry shapes with their poses.

use alloc::boxed::Box;
use alloc::vec::Vec;

use parry2d_f64::bounding_volume::Aabb;
use parry2d_f64::query::{PointQuery, Ray, RayCast};
use parry2d_f64::shape::{Ball, ConvexPolygon, Cuboid, Polyline, Segment};

use super::SurfaceHit;
use super::conv::{PPose, PVec};
use crate::math::Vec2;

/// A non-convex polygon: its boundary for rays and distances, its vertices for insideness.
#[derive(Clone, Debug)]
pub(super) struct PolygonPrim {
    boundary: Polyline,
    vertices: Vec<PVec>,
    local_aabb: Aabb,
}

impl PolygonPrim {
    pub(super) fn new(vertices: Vec<PVec>) -> Self {
        let n = vertices.len() as u32;
        let indices: Vec<[u32; 2]> = (0..n).map(|i| [i, (i + 1) % n]).collect();
        let boundary = Polyline::new(vertices.clone(), Some(indices));
        let local_aabb = boundary.local_aabb();
        Self {
            boundary,
            vertices,
            local_aabb,
        }
    }

    /// Even-odd point-in-polygon test in the polygon's frame (boundary points count as
    /// outside here; the boundary itself is at distance 0 either way).
    fn contains_local(&self, p: PVec) -> bool {
        if !self.local_aabb.contains_local_point(p) {
            return false;
        }
        let v = &self.vertices;
        let n = v.len();
        let mut inside = false;
        let mut j = n.wrapping_sub(1);
        for i in 0..n {
            let (a, b) = (v[i], v[j]);
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                if p.x < x {
                    inside = !inside;
                }
            }
            j = i;
        }
        inside
    }
}

#[derive(Clone, Debug)]
pub(super) enum PrimGeom {
    Ball(Ball),
    Cuboid(Cuboid),
    Segment(Segment),
    Convex(ConvexPolygon),
    Polygon(Box<PolygonPrim>),
}

/// One BVH leaf: a parry shape at `pose`, belonging to obstacle number `obstacle`.
#[derive(Clone, Debug)]
pub(super) struct Prim {
    pub(super) pose: PPose,
    pub(super) geom: PrimGeom,
    pub(super) obstacle: u32,
}

/// A [`SurfaceHit`] from parry's answer.
pub(super) fn surface(
    ray: &Ray,
    d: f64,
    obstacle: usize,
    normal: PVec,
    corner: Option<PVec>,
    circle: Option<(PVec, f64)>,
) -> SurfaceHit {
    let v = |p: PVec| Vec2::new(p.x, p.y);
    SurfaceHit {
        distance: d,
        obstacle,
        point: v(ray.origin + ray.dir * d),
        normal: v(normal),
        corner: corner.map(v),
        circle: circle.map(|(c, r)| (v(c), r)),
        raster: None,
    }
}

/// `pose` moved by `offset`.
#[inline]
pub(super) fn shifted(pose: &PPose, offset: PVec) -> PPose {
    PPose::from_parts(pose.translation + offset, pose.rotation)
}

impl Prim {
    pub(super) fn aabb(&self, pose: &PPose) -> Aabb {
        match &self.geom {
            PrimGeom::Ball(s) => s.aabb(pose),
            PrimGeom::Cuboid(s) => s.aabb(pose),
            PrimGeom::Segment(s) => s.aabb(pose),
            PrimGeom::Convex(s) => s.aabb(pose),
            PrimGeom::Polygon(s) => s.boundary.aabb(pose),
        }
    }

    /// Distance along `ray` (unit direction) to the first hit within `max`, 0 if the ray
    /// starts inside a solid primitive.
    #[inline]
    pub(super) fn cast(&self, pose: &PPose, ray: &Ray, max: f64) -> Option<f64> {
        match &self.geom {
            PrimGeom::Ball(s) => s.cast_ray(pose, ray, max, true),
            PrimGeom::Cuboid(s) => s.cast_ray(pose, ray, max, true),
            PrimGeom::Segment(s) => s.cast_ray(pose, ray, max, true),
            PrimGeom::Convex(s) => s.cast_ray(pose, ray, max, true),
            PrimGeom::Polygon(s) => {
                if s.contains_local(pose.inverse_transform_point(ray.origin)) {
                    Some(0.0)
                } else {
                    s.boundary.cast_ray(pose, ray, max, true)
                }
            }
        }
    }

    /// Like [`Prim::cast`], with the surface normal at the hit (unit, sign unspecified for
    /// walls) and the primitive's corner nearest to the hit point (`None` for a circle).
    #[allow(clippy::type_complexity)]
    pub(super) fn cast_surface(
        &self,
        pose: &PPose,
        ray: &Ray,
        max: f64,
    ) -> Option<(f64, PVec, Option<PVec>, Option<(PVec, f64)>)> {
        let hit = match &self.geom {
            PrimGeom::Ball(s) => s.cast_ray_and_get_normal(pose, ray, max, true),
            PrimGeom::Cuboid(s) => s.cast_ray_and_get_normal(pose, ray, max, true),
            PrimGeom::Segment(s) => s.cast_ray_and_get_normal(pose, ray, max, true),
            PrimGeom::Convex(s) => s.cast_ray_and_get_normal(pose, ray, max, true),
            PrimGeom::Polygon(s) => s.boundary.cast_ray_and_get_normal(pose, ray, max, true),
        }?;
        let d = hit.time_of_impact;
        let p = ray.origin + ray.dir * d;
        let nearest = |corners: &mut dyn Iterator<Item = PVec>| {
            corners.min_by(|a, b| {
                (*a - p)
                    .length_squared()
                    .total_cmp(&(*b - p).length_squared())
            })
        };
        let corner = match &self.geom {
            PrimGeom::Ball(_) => None,
            PrimGeom::Cuboid(s) => {
                let h = s.half_extents;
                nearest(
                    &mut [
                        PVec::new(h.x, h.y),
                        PVec::new(-h.x, h.y),
                        PVec::new(-h.x, -h.y),
                        PVec::new(h.x, -h.y),
                    ]
                    .into_iter()
                    .map(|c| pose.transform_point(c)),
                )
            }
            PrimGeom::Segment(s) => {
                nearest(&mut [s.a, s.b].into_iter().map(|c| pose.transform_point(c)))
            }
            PrimGeom::Convex(s) => {
                nearest(&mut s.points().iter().map(|c| pose.transform_point(*c)))
            }
            PrimGeom::Polygon(s) => match hit.feature {
                parry2d_f64::shape::FeatureId::Face(i) if (i as usize) < s.vertices.len() => {
                    let seg = s.boundary.segment(i);
                    nearest(&mut [seg.a, seg.b].into_iter().map(|c| pose.transform_point(c)))
                }
                _ => nearest(&mut s.vertices.iter().map(|c| pose.transform_point(*c))),
            },
        };
        let n = hit.normal;
        let len = n.length();
        let normal = if len > 0.0 && len.is_finite() {
            n / len
        } else {
            -ray.dir
        };
        let circle = match &self.geom {
            PrimGeom::Ball(b) => Some((pose.translation, b.radius)),
            _ => None,
        };
        Some((d, normal, corner, circle))
    }

    /// Signed distance from `p` to the primitive's surface (negative inside a solid one).
    #[inline]
    pub(super) fn signed_distance(&self, pose: &PPose, p: PVec) -> f64 {
        match &self.geom {
            PrimGeom::Ball(s) => (p - pose.translation).length() - s.radius,
            PrimGeom::Cuboid(s) => s.distance_to_point(pose, p, false),
            PrimGeom::Segment(s) => s.distance_to_point(pose, p, true),
            PrimGeom::Convex(s) => s.distance_to_point(pose, p, false),
            PrimGeom::Polygon(s) => {
                let local = pose.inverse_transform_point(p);
                let proj = s.boundary.project_local_point(local, false);
                let d = (proj.point - local).length();
                if s.contains_local(local) { -d } else { d }
            }
        }
    }

    /// Whether `p` is inside the (solid) primitive.
    #[inline]
    pub(super) fn contains(&self, pose: &PPose, p: PVec) -> bool {
        match &self.geom {
            PrimGeom::Ball(s) => s.contains_point(pose, p),
            PrimGeom::Cuboid(s) => s.contains_point(pose, p),
            PrimGeom::Segment(_) => false,
            PrimGeom::Convex(s) => s.contains_point(pose, p),
            PrimGeom::Polygon(s) => s.contains_local(pose.inverse_transform_point(p)),
        }
    }
}
