//! Geometric queries of a world: ray, cone and surface casts, normals, distances, containment.

use parry2d_f64::bounding_volume::Aabb;
use parry2d_f64::partitioning::BvhNode;
use parry2d_f64::query::{PointQuery, Ray, RayCast};

use super::World;
use super::conv::{PVec, to_parry};
use super::prim::{shifted, surface};
use crate::math::{Vec2, sin_cos};

/// The first thing a ray hits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Distance from the ray's origin, m.
    pub distance: f64,
    /// Index of the obstacle hit, in the list given to [`World::new`].
    pub obstacle: usize,
}

/// The first surface a ray hits, for the acoustic sensor model
/// ([`crate::sonar::SonarModel`]): where, which way the surface faces, and the nearest corner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceHit {
    /// Distance from the ray's origin, m.
    pub distance: f64,
    /// Index of the obstacle hit, in the list given to [`World::new`].
    pub obstacle: usize,
    /// The hit point, m (world frame).
    pub point: Vec2,
    /// Unit normal of the surface at the hit point (for a wall, either side).
    pub normal: Vec2,
    /// The corner of the hit primitive (a box's, a polygon edge's or a wall segment's end
    /// point) nearest to the hit point, m; `None` for a circle.
    pub corner: Option<Vec2>,
    /// For a circle, its centre (m) and radius (m).
    pub circle: Option<(Vec2, f64)>,
    /// The raster cell size (m) when the obstacle hit is part of an occupancy map's raster
    /// ([`Obstacle::rastered`]): then `normal` is the face of a raster cell, not the true
    /// surface's, and `corner` a raster corner.
    ///
    /// [`Obstacle::rastered`]: super::Obstacle::rastered
    pub raster: Option<f64>,
}

impl World {
    /// Distance (m) along the ray from `origin` at angle `dir_angle` (rad) to the first
    /// obstacle surface within `max_range` (m), at time `t` (s). `None` if nothing is hit
    /// within range or an input is not finite (`max_range` may be `+inf`); `Some(0.0)` if
    /// `origin` is inside a solid shape.
    pub fn ray_cast(&self, origin: Vec2, dir_angle: f64, max_range: f64, t: f64) -> Option<f64> {
        self.ray_hit(origin, dir_angle, max_range, t)
            .map(|h| h.distance)
    }

    /// Like [`World::ray_cast`], also saying which obstacle was hit (the static one on an
    /// exact tie).
    pub fn ray_hit(&self, origin: Vec2, dir_angle: f64, max_range: f64, t: f64) -> Option<RayHit> {
        if !(origin.x.is_finite() && origin.y.is_finite() && dir_angle.is_finite()) {
            return None;
        }
        if max_range.is_nan() || max_range < 0.0 {
            return None;
        }
        let (s, c) = sin_cos(dir_angle);
        let ray = Ray::new(to_parry(origin), PVec::new(c, s));
        self.cast(&ray, max_range, t)
    }

    /// Like [`World::ray_hit`], with the surface's normal and nearest corner at the hit
    /// ([`SurfaceHit`]). Angles rad, distances m, time s.
    pub fn surface_hit(
        &self,
        origin: Vec2,
        dir_angle: f64,
        max_range: f64,
        t: f64,
    ) -> Option<SurfaceHit> {
        if !(origin.x.is_finite() && origin.y.is_finite() && dir_angle.is_finite()) {
            return None;
        }
        if max_range.is_nan() || max_range < 0.0 {
            return None;
        }
        let (s, c) = sin_cos(dir_angle);
        let ray = Ray::new(to_parry(origin), PVec::new(c, s));
        let limit = max_range.next_up();
        let mut best: Option<SurfaceHit> = None;
        let mut best_d = limit;
        let statics = &self.statics;
        if let Some((leaf, _)) = self.bvh.cast_ray(&ray, limit, |leaf, so_far| {
            let prim = statics.get(leaf as usize)?;
            prim.cast(&prim.pose, &ray, so_far)
        }) && let Some(prim) = statics.get(leaf as usize)
            && let Some((d, n, corner, circle)) = prim.cast_surface(&prim.pose, &ray, limit)
        {
            best_d = d;
            best = Some(surface(&ray, d, prim.obstacle as usize, n, corner, circle));
        }
        for m in &self.movers {
            let off = self.mover_offset(m, t);
            let aabb = Aabb::new(m.aabb.mins + off, m.aabb.maxs + off);
            if aabb.cast_local_ray(&ray, best_d, true).is_none() {
                continue;
            }
            for prim in self.moving.get(m.prims.clone()).unwrap_or(&[]) {
                let pose = shifted(&prim.pose, off);
                if let Some((d, n, corner, circle)) = prim.cast_surface(&pose, &ray, best_d)
                    && d < best_d
                {
                    best_d = d;
                    best = Some(surface(&ray, d, m.obstacle, n, corner, circle));
                }
            }
        }
        best.filter(|h| h.distance <= max_range).map(|mut h| {
            h.raster = self.obstacles.get(h.obstacle).and_then(|o| o.raster);
            h
        })
    }

    /// The unit normal of the solid surface near `point` (m) at time `t`, smoothed over a disc
    /// of `radius` m: from the centroid of the solid part of the disc towards `point` (for a
    /// flat face exactly its normal; for a raster's staircase the normal of the surface it
    /// rasterises). `None` if no part or all of the disc is solid. 37 point queries.
    pub fn smoothed_normal(&self, point: Vec2, radius: f64, t: f64) -> Option<Vec2> {
        let mut sum = Vec2::zeros();
        let mut solid = 0usize;
        let mut total = 0usize;
        for i in -3i32..=3 {
            for j in -3i32..=3 {
                let o = Vec2::new(f64::from(i), f64::from(j)) * (radius / 3.0);
                if o.norm_squared() > radius * radius * (1.0 + 1e-9) {
                    continue;
                }
                total += 1;
                if self.contains_point(point + o, t) {
                    sum += o;
                    solid += 1;
                }
            }
        }
        if solid == 0 || solid == total {
            return None;
        }
        let c = sum / solid as f64;
        let n = -c;
        let len = n.norm();
        (len > 0.0).then(|| n / len)
    }

    /// Cast `ray` (unit direction) against static and moving primitives.
    fn cast(&self, ray: &Ray, max_range: f64, t: f64) -> Option<RayHit> {
        // parry keeps hits strictly below its limit; one ulp more makes `max_range` inclusive.
        let limit = max_range.next_up();
        let mut best_d = limit;
        let mut best: Option<RayHit> = None;
        let statics = &self.statics;
        if let Some((leaf, d)) = self.bvh.cast_ray(ray, limit, |leaf, so_far| {
            let prim = statics.get(leaf as usize)?;
            prim.cast(&prim.pose, ray, so_far)
        }) && let Some(prim) = statics.get(leaf as usize)
        {
            best_d = d;
            best = Some(RayHit {
                distance: d,
                obstacle: prim.obstacle as usize,
            });
        }
        for m in &self.movers {
            let off = self.mover_offset(m, t);
            let aabb = Aabb::new(m.aabb.mins + off, m.aabb.maxs + off);
            if aabb.cast_local_ray(ray, best_d, true).is_none() {
                continue;
            }
            for prim in self.moving.get(m.prims.clone()).unwrap_or(&[]) {
                let pose = shifted(&prim.pose, off);
                if let Some(d) = prim.cast(&pose, ray, best_d)
                    && d < best_d
                {
                    best_d = d;
                    best = Some(RayHit {
                        distance: d,
                        obstacle: m.obstacle,
                    });
                }
            }
        }
        best.filter(|h| h.distance <= max_range)
    }

    /// Reference ray cast that tests every primitive (no hierarchy); for tests.
    #[cfg(test)]
    fn ray_cast_brute_force(&self, origin: Vec2, dir_angle: f64, max_range: f64) -> Option<f64> {
        let (s, c) = sin_cos(dir_angle);
        let ray = Ray::new(to_parry(origin), PVec::new(c, s));
        let mut best: Option<f64> = None;
        for prim in &self.statics {
            if let Some(d) = prim.cast(&prim.pose, &ray, max_range)
                && best.is_none_or(|b| d < b)
            {
                best = Some(d);
            }
        }
        best
    }

    /// The nearest echo of a cone: the smallest [`World::ray_cast`] distance over `rays`
    /// sub-rays spread evenly from `bearing - half_angle` to `bearing + half_angle` (both
    /// edges included; one ray means the centre ray only, and 0 is taken as 1). Angles rad,
    /// distances m, time s.
    pub fn cone_cast(
        &self,
        origin: Vec2,
        bearing: f64,
        half_angle: f64,
        rays: usize,
        max_range: f64,
        t: f64,
    ) -> Option<f64> {
        if !half_angle.is_finite() {
            return None;
        }
        let half = half_angle.abs();
        let n = rays.max(1);
        let mut limit = max_range;
        let mut best = None;
        for i in 0..n {
            let a = if n == 1 {
                bearing
            } else {
                bearing - half + 2.0 * half * (i as f64) / ((n - 1) as f64)
            };
            if let Some(d) = self.ray_cast(origin, a, limit, t) {
                limit = d;
                best = Some(d);
            }
        }
        best
    }

    /// Signed distance (m) from `point` to the nearest obstacle surface at time `t`: positive
    /// outside, negative inside a solid shape, `+inf` in an empty world, `NaN` for a
    /// non-finite point.
    pub fn distance(&self, point: Vec2, t: f64) -> f64 {
        if !(point.x.is_finite() && point.y.is_finite()) {
            return f64::NAN;
        }
        let p = to_parry(point);
        let statics = &self.statics;
        let mut best = f64::INFINITY;
        // A node's distance bounds its leaves' signed distances from below, except that a
        // leaf can be negative only if its box contains the point: such nodes get -MAX.
        if let Some((_, d)) = self.bvh.find_best(
            f64::INFINITY,
            |node: &BvhNode, _| {
                let d = node.aabb().distance_to_local_point(p, true);
                if d > 0.0 { d } else { f64::MIN }
            },
            |leaf, _| {
                let prim = statics.get(leaf as usize)?;
                Some(prim.signed_distance(&prim.pose, p))
            },
        ) {
            best = d;
        }
        for m in &self.movers {
            let aabb = self.mover_aabb(m, t);
            let bound = aabb.distance_to_local_point(p, true);
            if bound > best.max(0.0) {
                continue;
            }
            let off = self.mover_offset(m, t);
            for prim in self.moving.get(m.prims.clone()).unwrap_or(&[]) {
                let d = prim.signed_distance(&shifted(&prim.pose, off), p);
                if d < best {
                    best = d;
                }
            }
        }
        best
    }

    /// Clearance (m) of a disc of `radius` m centred at `position`: `distance - radius`.
    pub fn clearance(&self, position: Vec2, radius: f64, t: f64) -> f64 {
        self.distance(position, t) - radius
    }

    /// Whether a disc of `radius` m at `position` touches or overlaps an obstacle at `t`
    /// (clearance `<= 0`). A non-finite position or radius counts as a collision.
    pub fn collides(&self, position: Vec2, radius: f64, t: f64) -> bool {
        let c = self.clearance(position, radius, t);
        c.is_nan() || c <= 0.0
    }

    /// Whether `point` is inside a solid shape at time `t` (walls and rooms have no inside).
    pub fn contains_point(&self, point: Vec2, t: f64) -> bool {
        if !(point.x.is_finite() && point.y.is_finite()) {
            return false;
        }
        let p = to_parry(point);
        let statics = &self.statics;
        let mut leaves = self
            .bvh
            .leaves(|node: &BvhNode| node.aabb().contains_local_point(p));
        if leaves.any(|leaf| {
            statics
                .get(leaf as usize)
                .is_some_and(|prim| prim.contains(&prim.pose, p))
        }) {
            return true;
        }
        self.movers.iter().any(|m| {
            if !self.mover_aabb(m, t).contains_local_point(p) {
                return false;
            }
            let off = self.mover_offset(m, t);
            self.moving
                .get(m.prims.clone())
                .unwrap_or(&[])
                .iter()
                .any(|prim| prim.contains(&shifted(&prim.pose, off), p))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Shape;
    use crate::world::test_support::{close, v, world_of};
    use alloc::vec;
    use alloc::vec::Vec;
    use core::f64::consts::{FRAC_PI_2, FRAC_PI_6, PI};

    /// A tiny deterministic generator for the randomised tests (splitmix64).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    #[test]
    fn ray_hits_circle_from_outside_at_hand_computed_distance() {
        // Circle at (5, 1) radius 2; ray along +x from the origin hits at x = 5 - sqrt(3).
        let w = world_of(vec![Shape::circle(v(5.0, 1.0), 2.0).unwrap()]);
        let d = w.ray_cast(v(0.0, 0.0), 0.0, 10.0, 0.0).unwrap();
        assert!(close(d, 5.0 - libm::sqrt(3.0), 1e-12), "{d}");
    }

    #[test]
    fn ray_hits_box_rotated_30_degrees_on_its_face() {
        // A 2 x 2 box at (4, 0) rotated 30 deg. Its face nearest the origin is the line
        // through (4 - cos30, -sin30) with normal (-cos30, -sin30); the +x ray meets it at
        // x = 4 - 1 / cos30 (the face passes within the box's extent there).
        let w = world_of(vec![
            Shape::rectangle(v(4.0, 0.0), v(1.0, 1.0), FRAC_PI_6).unwrap(),
        ]);
        let d = w.ray_cast(v(0.0, 0.0), 0.0, 10.0, 0.0).unwrap();
        let expected = 4.0 - 1.0 / libm::cos(FRAC_PI_6);
        assert!(close(d, expected, 1e-12), "{d} vs {expected}");
    }

    #[test]
    fn ray_hits_segment_at_an_angle() {
        // Wall x = 3, ray at 45 degrees from the origin: distance 3 * sqrt(2).
        let w = world_of(vec![Shape::segment(v(3.0, -10.0), v(3.0, 10.0)).unwrap()]);
        let d = w.ray_cast(v(0.0, 0.0), PI / 4.0, 10.0, 0.0).unwrap();
        assert!(close(d, 3.0 * libm::sqrt(2.0), 1e-12), "{d}");
    }

    #[test]
    fn ray_from_inside_a_room_hits_its_walls() {
        let room = Shape::room(&[v(0.0, 0.0), v(10.0, 0.0), v(10.0, 5.0), v(0.0, 5.0)]).unwrap();
        let w = world_of(vec![room]);
        let o = v(2.0, 1.0);
        assert!(close(w.ray_cast(o, 0.0, 20.0, 0.0).unwrap(), 8.0, 1e-12));
        assert!(close(
            w.ray_cast(o, FRAC_PI_2, 20.0, 0.0).unwrap(),
            4.0,
            1e-12
        ));
        assert!(close(w.ray_cast(o, PI, 20.0, 0.0).unwrap(), 2.0, 1e-12));
        assert!(close(
            w.ray_cast(o, -FRAC_PI_2, 20.0, 0.0).unwrap(),
            1.0,
            1e-12
        ));
        // The room's inside is free space.
        assert!(!w.contains_point(o, 0.0));
        assert!(close(w.distance(o, 0.0), 1.0, 1e-12));
    }

    #[test]
    fn ray_hits_convex_polygon() {
        // Triangle with its left edge on x = 2 between y = -1 and y = 1.
        let tri = Shape::convex_polygon(&[v(2.0, -1.0), v(4.0, 0.0), v(2.0, 1.0)]).unwrap();
        let w = world_of(vec![tri]);
        let d = w.ray_cast(v(0.0, 0.5), 0.0, 10.0, 0.0).unwrap();
        assert!(close(d, 2.0, 1e-9), "{d}");
        // Through the slanted edge from the right: edge from (4,0) to (2,1): x = 4 - 2y.
        let d = w.ray_cast(v(10.0, 0.5), PI, 20.0, 0.0).unwrap();
        assert!(close(d, 7.0, 1e-9), "{d}");
    }

    #[test]
    fn ray_hits_non_convex_polygon_inside_its_notch() {
        // A U shape opening upward: outer 0..6 x 0..4, notch 2..4 x 1..4.
        let u = Shape::polygon(&[
            v(0.0, 0.0),
            v(6.0, 0.0),
            v(6.0, 4.0),
            v(4.0, 4.0),
            v(4.0, 1.0),
            v(2.0, 1.0),
            v(2.0, 4.0),
            v(0.0, 4.0),
        ])
        .unwrap();
        let w = world_of(vec![u]);
        // Straight down into the notch from above: hits its floor at y = 1.
        let d = w.ray_cast(v(3.0, 10.0), -FRAC_PI_2, 20.0, 0.0).unwrap();
        assert!(close(d, 9.0, 1e-12), "{d}");
        // From the notch sideways: hits the notch's wall at x = 4.
        let d = w.ray_cast(v(3.0, 2.0), 0.0, 20.0, 0.0).unwrap();
        assert!(close(d, 1.0, 1e-12), "{d}");
        // The notch is outside, the arms are inside.
        assert!(!w.contains_point(v(3.0, 2.0), 0.0));
        assert!(w.contains_point(v(1.0, 2.0), 0.0));
        // Signed distance inside an arm: 0.5 to the arm's nearest side.
        assert!(close(w.distance(v(1.5, 2.0), 0.0), -0.5, 1e-12));
    }

    #[test]
    fn a_miss_returns_none() {
        let w = world_of(vec![Shape::circle(v(5.0, 0.0), 1.0).unwrap()]);
        assert_eq!(w.ray_cast(v(0.0, 0.0), FRAC_PI_2, 10.0, 0.0), None);
        assert_eq!(w.ray_cast(v(0.0, 0.0), PI, 10.0, 0.0), None);
        assert_eq!(World::empty().ray_cast(v(0.0, 0.0), 0.0, 10.0, 0.0), None);
    }

    #[test]
    fn max_range_is_respected_and_inclusive() {
        let w = world_of(vec![Shape::segment(v(3.0, -1.0), v(3.0, 1.0)).unwrap()]);
        assert_eq!(w.ray_cast(v(0.0, 0.0), 0.0, 2.99, 0.0), None);
        assert_eq!(w.ray_cast(v(0.0, 0.0), 0.0, 3.0, 0.0), Some(3.0));
        assert_eq!(w.ray_cast(v(0.0, 0.0), 0.0, f64::INFINITY, 0.0), Some(3.0));
    }

    #[test]
    fn ray_starting_inside_a_solid_shape_hits_at_zero() {
        let w = world_of(vec![
            Shape::circle(v(0.0, 0.0), 1.0).unwrap(),
            Shape::rectangle(v(10.0, 0.0), v(1.0, 1.0), 0.3).unwrap(),
        ]);
        assert_eq!(w.ray_cast(v(0.2, 0.1), 1.0, 10.0, 0.0), Some(0.0));
        assert_eq!(w.ray_cast(v(10.2, 0.1), 2.0, 10.0, 0.0), Some(0.0));
    }

    #[test]
    fn non_finite_inputs_give_no_hit_and_nan_distance() {
        let w = world_of(vec![Shape::circle(v(5.0, 0.0), 1.0).unwrap()]);
        assert_eq!(w.ray_cast(v(f64::NAN, 0.0), 0.0, 10.0, 0.0), None);
        assert_eq!(w.ray_cast(v(0.0, 0.0), f64::INFINITY, 10.0, 0.0), None);
        assert_eq!(w.ray_cast(v(0.0, 0.0), 0.0, f64::NAN, 0.0), None);
        assert!(w.distance(v(f64::NAN, 0.0), 0.0).is_nan());
        assert!(w.collides(v(f64::NAN, 0.0), 0.1, 0.0));
    }

    #[test]
    fn cone_cast_finds_an_object_the_centre_ray_misses() {
        // A post at bearing 20 degrees, 3 m away; the centre ray (0 degrees) misses it.
        let c = v(3.0 * libm::cos(0.349), 3.0 * libm::sin(0.349));
        let w = world_of(vec![Shape::circle(c, 0.1).unwrap()]);
        assert_eq!(w.ray_cast(v(0.0, 0.0), 0.0, 6.0, 0.0), None);
        let half = 27.5f64.to_radians();
        let d = w.cone_cast(v(0.0, 0.0), 0.0, half, 7, 6.0, 0.0).unwrap();
        // The edge-adjacent sub-ray at 2/3 * 27.5 = 18.33 deg passes 3 m * sin(1.67 deg)
        // = 0.087 m from the post's centre: inside its 0.1 m radius, so it echoes near 2.9 m.
        assert!(d > 2.85 && d < 3.0, "{d}");
        // One ray is the centre ray alone.
        assert_eq!(w.cone_cast(v(0.0, 0.0), 0.0, half, 1, 6.0, 0.0), None);
    }

    #[test]
    fn cone_cast_returns_the_nearest_of_its_sub_rays() {
        let w = world_of(vec![
            Shape::segment(v(5.0, -10.0), v(5.0, 10.0)).unwrap(),
            Shape::circle(v(2.0, 1.0), 0.3).unwrap(),
        ]);
        let d = w.cone_cast(v(0.0, 0.0), 0.0, 0.5, 11, 10.0, 0.0).unwrap();
        assert!(d < 2.2, "{d}");
    }

    #[test]
    fn clearance_and_collision_of_a_disc() {
        let w = world_of(vec![
            Shape::circle(v(0.0, 0.0), 1.0).unwrap(),
            Shape::rectangle(v(5.0, 0.0), v(1.0, 2.0), 0.0).unwrap(),
        ]);
        // 3 m from the circle's centre: 2 m from its surface, 1 m from the box's face x = 4.
        assert!(close(w.distance(v(3.0, 0.0), 0.0), 1.0, 1e-12));
        assert!(close(w.clearance(v(3.0, 0.0), 0.25, 0.0), 0.75, 1e-12));
        assert!(!w.collides(v(3.0, 0.0), 0.25, 0.0));
        assert!(w.collides(v(3.0, 0.0), 1.0, 0.0)); // touching counts
        assert!(w.collides(v(3.0, 0.0), 1.5, 0.0));
        // Inside the box, 0.5 from its face x = 4: signed distance -0.5.
        assert!(close(w.distance(v(4.5, 0.0), 0.0), -0.5, 1e-12));
        // Inside the circle, 0.25 deep.
        assert!(close(w.distance(v(0.75, 0.0), 0.0), -0.25, 1e-12));
        assert!(w.contains_point(v(0.75, 0.0), 0.0));
        assert_eq!(World::empty().distance(v(0.0, 0.0), 0.0), f64::INFINITY);
    }

    #[test]
    fn bvh_matches_brute_force_on_a_random_world() {
        let mut rng = Lcg(42);
        let mut shapes = Vec::new();
        for i in 0..1000 {
            let c = v(rng.range(0.0, 50.0), rng.range(0.0, 50.0));
            let s = match i % 4 {
                0 => Shape::circle(c, rng.range(0.05, 0.6)).unwrap(),
                1 => Shape::rectangle(
                    c,
                    v(rng.range(0.05, 0.6), rng.range(0.05, 0.6)),
                    rng.range(-PI, PI),
                )
                .unwrap(),
                2 => {
                    let a = rng.range(-PI, PI);
                    let l = rng.range(0.1, 1.5);
                    Shape::segment(c, c + v(l * libm::cos(a), l * libm::sin(a))).unwrap()
                }
                _ => Shape::convex_polygon(&[
                    c,
                    c + v(rng.range(0.2, 0.8), 0.0),
                    c + v(0.0, rng.range(0.2, 0.8)),
                ])
                .unwrap(),
            };
            shapes.push(s);
        }
        let w = world_of(shapes);
        let mut hits = 0;
        for _ in 0..1000 {
            let o = v(rng.range(-5.0, 55.0), rng.range(-5.0, 55.0));
            let a = rng.range(-PI, PI);
            let r = rng.range(0.5, 20.0);
            let fast = w.ray_cast(o, a, r, 0.0);
            let slow = w.ray_cast_brute_force(o, a, r);
            assert_eq!(fast, slow, "ray from {o:?} at {a} range {r}");
            hits += usize::from(fast.is_some());
        }
        // The test means something only if many rays hit.
        assert!(hits > 300, "{hits}");
    }

    #[test]
    fn distance_matches_brute_force_on_a_random_world() {
        let mut rng = Lcg(7);
        let mut shapes = Vec::new();
        for i in 0..200 {
            let c = v(rng.range(0.0, 20.0), rng.range(0.0, 20.0));
            shapes.push(if i % 2 == 0 {
                Shape::circle(c, rng.range(0.1, 1.0)).unwrap()
            } else {
                Shape::rectangle(c, v(rng.range(0.1, 1.0), rng.range(0.1, 1.0)), rng.next())
                    .unwrap()
            });
        }
        let w = world_of(shapes);
        for _ in 0..300 {
            let p = v(rng.range(-2.0, 22.0), rng.range(-2.0, 22.0));
            let fast = w.distance(p, 0.0);
            let slow = w
                .statics
                .iter()
                .map(|prim| prim.signed_distance(&prim.pose, to_parry(p)))
                .fold(f64::INFINITY, f64::min);
            assert_eq!(fast, slow, "at {p:?}");
            let inside = w
                .statics
                .iter()
                .any(|prim| prim.contains(&prim.pose, to_parry(p)));
            assert_eq!(w.contains_point(p, 0.0), inside, "at {p:?}");
        }
    }
}
