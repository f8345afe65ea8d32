//! Shapes: their validated constructors, polygon checks and decomposition into primitives.

use alloc::boxed::Box;
use alloc::vec::Vec;

use parry2d_f64::bounding_volume::Aabb;
use parry2d_f64::partitioning::{Bvh, BvhBuildStrategy, BvhNode};
use parry2d_f64::shape::{Ball, ConvexPolygon, Cuboid, Segment};

use super::conv::{PPose, PVec, parry_pose, to_parry};
use super::error::{WorldError, WorldErrorKind, err};
use super::prim::{PolygonPrim, Prim, PrimGeom};
use crate::error::{ParamError, finite, in_range, positive};
use crate::math::{Vec2, norm};

/// The geometry of a validated [`Shape`], in world coordinates (metres, radians).
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// A solid disc.
    Circle {
        /// Centre, m.
        center: Vec2,
        /// Radius, m (> 0).
        radius: f64,
    },
    /// A solid box (rectangle).
    Rectangle {
        /// Centre, m.
        center: Vec2,
        /// Half the side lengths along the box's own x and y axes, m (> 0).
        half_extents: Vec2,
        /// Rotation of the box's x axis from the world x axis, rad.
        rotation: f64,
    },
    /// A thin wall from `a` to `b`.
    Segment {
        /// First end, m.
        a: Vec2,
        /// Second end, m.
        b: Vec2,
    },
    /// Thin walls through `points`; `closed` adds the wall from the last point to the first
    /// (a room).
    Polyline {
        /// The wall's corners, m (>= 2, >= 3 if closed).
        points: Vec<Vec2>,
        /// Whether the last point joins the first.
        closed: bool,
    },
    /// A solid convex polygon, counter-clockwise.
    ConvexPolygon {
        /// Vertices, m, counter-clockwise (>= 3).
        points: Vec<Vec2>,
    },
    /// A solid simple polygon (convex or not), counter-clockwise.
    Polygon {
        /// Vertices, m, counter-clockwise (>= 3).
        points: Vec<Vec2>,
    },
}

/// One validated obstacle shape. Build it with the constructors ([`Shape::circle`], ...),
/// which check every parameter and say precisely what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    geometry: Geometry,
}

/// Key path of the point list in shape errors.
const POINTS: &str = "obstacle.points";

/// The largest coordinate, size or speed magnitude accepted (1e9 m, m/s): far beyond any
/// real scene, and small enough that sums and products of them stay finite.
pub const MAX_COORD: f64 = 1e9;

const COORD_ALLOWED: &str = "a finite number within +-1e9";

/// Check `|x| <= MAX_COORD` (finite).
pub(super) fn coord(name: &'static str, x: f64) -> Result<f64, ParamError> {
    in_range(name, x, -MAX_COORD, MAX_COORD, COORD_ALLOWED)
}

/// Check `0 < x <= MAX_COORD`.
pub(super) fn size(name: &'static str, x: f64) -> Result<f64, ParamError> {
    let _ = positive(name, x)?;
    in_range(name, x, 0.0, MAX_COORD, "a number in (0, 1e9]")
}

pub(super) fn point_ok(p: &Vec2) -> bool {
    p.x.abs() <= MAX_COORD && p.y.abs() <= MAX_COORD
}

pub(super) fn check_vec(
    name_x: &'static str,
    name_y: &'static str,
    v: Vec2,
) -> Result<(), WorldError> {
    let _ = coord(name_x, v.x)?;
    let _ = coord(name_y, v.y)?;
    Ok(())
}

/// Check finiteness and consecutive repeats, dropping an explicit closing point that repeats
/// the first one when `closed`. Returns the cleaned points.
fn clean_points(
    field: &'static str,
    points: &[Vec2],
    closed: bool,
    min: usize,
) -> Result<Vec<Vec2>, WorldError> {
    for (i, p) in points.iter().enumerate() {
        if !point_ok(p) {
            return Err(err(WorldErrorKind::PointOutOfRange { field, index: i }));
        }
    }
    let mut pts: Vec<Vec2> = points.to_vec();
    if closed && pts.len() > min && pts.first() == pts.last() {
        let _ = pts.pop();
    }
    if pts.len() < min {
        return Err(err(WorldErrorKind::TooFewPoints {
            field,
            got: pts.len(),
            min,
        }));
    }
    for i in 1..pts.len() {
        if pts[i] == pts[i - 1] {
            return Err(err(WorldErrorKind::RepeatedPoint { field, index: i }));
        }
    }
    if closed && pts.first() == pts.last() {
        return Err(err(WorldErrorKind::RepeatedPoint { field, index: 0 }));
    }
    Ok(pts)
}

/// Twice the signed area of a closed ring (positive when counter-clockwise).
fn twice_signed_area(pts: &[Vec2]) -> f64 {
    let n = pts.len();
    let mut a = 0.0;
    for i in 0..n {
        let p = pts[i];
        let q = pts[(i + 1) % n];
        a += p.x * q.y - q.x * p.y;
    }
    a
}

/// Orientation of `c` relative to the directed line `a -> b`: `1` left, `-1` right, `0` on it.
fn orient(a: Vec2, b: Vec2, c: Vec2) -> i8 {
    let v = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if v > 0.0 {
        1
    } else if v < 0.0 {
        -1
    } else {
        0
    }
}

/// Whether `c`, known to be collinear with `a`-`b`, lies within the segment's bounding box.
fn on_segment(a: Vec2, b: Vec2, c: Vec2) -> bool {
    c.x >= a.x.min(b.x) && c.x <= a.x.max(b.x) && c.y >= a.y.min(b.y) && c.y <= a.y.max(b.y)
}

/// Whether the closed segments `p1-p2` and `q1-q2` share a point.
fn segments_intersect(p1: Vec2, p2: Vec2, q1: Vec2, q2: Vec2) -> bool {
    let d1 = orient(q1, q2, p1);
    let d2 = orient(q1, q2, p2);
    let d3 = orient(p1, p2, q1);
    let d4 = orient(p1, p2, q2);
    if d1 * d2 < 0 && d3 * d4 < 0 {
        return true;
    }
    (d1 == 0 && on_segment(q1, q2, p1))
        || (d2 == 0 && on_segment(q1, q2, p2))
        || (d3 == 0 && on_segment(p1, p2, q1))
        || (d4 == 0 && on_segment(p1, p2, q2))
}

/// Check that a closed ring is a simple polygon: non-adjacent edges never meet and adjacent
/// edges do not fold back onto each other. The edges go into a bounding-volume hierarchy
/// and each is tested only against the edges whose boxes touch its own: O(n log n) for
/// any polygon whose edges' boxes overlap boundedly (every real outline), where testing
/// every pair took over 20 s at 100,000 vertices. The error is the one the all-pairs test
/// reported: the lowest edge with a problem, and its lowest partner.
fn check_simple(field: &'static str, pts: &[Vec2]) -> Result<(), WorldError> {
    let n = pts.len();
    let edge = |i: usize| (pts[i], pts[(i + 1) % n]);
    let boxes: Vec<Aabb> = (0..n)
        .map(|i| {
            let (a, b) = edge(i);
            let (a, b) = (to_parry(a), to_parry(b));
            Aabb::new(a.min(b), a.max(b))
        })
        .collect();
    let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &boxes);
    for (i, &bx) in boxes.iter().enumerate() {
        let (a, b) = edge(i);
        // The next edge shares vertex i+1: it must not run back along this one.
        let (_, c) = edge((i + 1) % n);
        if orient(a, b, c) == 0 && (b - a).dot(&(c - b)) < 0.0 {
            let j = (i + 1) % n;
            return Err(err(WorldErrorKind::SelfIntersecting {
                field,
                edge: i.min(j),
                other: i.max(j),
            }));
        }
        let first = bvh
            .leaves(|node: &BvhNode| {
                let nb = node.aabb();
                nb.mins.cmple(bx.maxs).all() && bx.mins.cmple(nb.maxs).all()
            })
            .map(|leaf| leaf as usize)
            // Later, non-adjacent edges (the last edge is adjacent to edge 0).
            .filter(|&j| j >= i + 2 && !(i == 0 && j == n - 1))
            .filter(|&j| {
                let (p, q) = edge(j);
                segments_intersect(a, b, p, q)
            })
            .min();
        if let Some(j) = first {
            return Err(err(WorldErrorKind::SelfIntersecting {
                field,
                edge: i,
                other: j,
            }));
        }
    }
    Ok(())
}

/// Clean a polygon's ring, reject zero area and self-intersection, and orient it CCW.
/// Returns the ring and whether it had to be reversed.
fn polygon_ring(points: &[Vec2]) -> Result<(Vec<Vec2>, bool), WorldError> {
    let mut pts = clean_points(POINTS, points, true, 3)?;
    check_simple(POINTS, &pts)?;
    let area2 = twice_signed_area(&pts);
    let (mut lo, mut hi) = (pts[0], pts[0]);
    for p in &pts {
        lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
    }
    let d = hi - lo;
    if area2.is_nan() || area2.abs() <= 1e-12 * (d.x * d.x + d.y * d.y) {
        return Err(err(WorldErrorKind::ZeroArea { field: POINTS }));
    }
    let reversed = area2 < 0.0;
    if reversed {
        pts.reverse();
    }
    Ok((pts, reversed))
}

impl Shape {
    /// A solid disc of `radius` metres centred at `center`.
    ///
    /// ```
    /// use vff_core::world::Shape;
    /// use vff_core::Vec2;
    /// assert!(Shape::circle(Vec2::new(1.0, 2.0), 0.5).is_ok());
    /// assert!(Shape::circle(Vec2::new(1.0, 2.0), -0.5).is_err());
    /// ```
    pub fn circle(center: Vec2, radius: f64) -> Result<Self, WorldError> {
        check_vec("obstacle.center.x", "obstacle.center.y", center)?;
        let _ = size("obstacle.radius", radius)?;
        Ok(Self {
            geometry: Geometry::Circle { center, radius },
        })
    }

    /// A solid box centred at `center` with half side lengths `half_extents` (m, along the
    /// box's own axes), its x axis rotated `rotation` radians from the world x axis.
    pub fn rectangle(center: Vec2, half_extents: Vec2, rotation: f64) -> Result<Self, WorldError> {
        check_vec("obstacle.center.x", "obstacle.center.y", center)?;
        let _ = size("obstacle.half_extents.x", half_extents.x)?;
        let _ = size("obstacle.half_extents.y", half_extents.y)?;
        let _ = finite("obstacle.rotation", rotation)?;
        Ok(Self {
            geometry: Geometry::Rectangle {
                center,
                half_extents,
                rotation,
            },
        })
    }

    /// A thin wall from `a` to `b` (distinct points).
    pub fn segment(a: Vec2, b: Vec2) -> Result<Self, WorldError> {
        check_vec("obstacle.a.x", "obstacle.a.y", a)?;
        check_vec("obstacle.b.x", "obstacle.b.y", b)?;
        if a == b {
            return Err(err(WorldErrorKind::RepeatedPoint {
                field: "obstacle.b",
                index: 1,
            }));
        }
        Ok(Self {
            geometry: Geometry::Segment { a, b },
        })
    }

    /// Thin walls through `points` (at least 2 distinct consecutive points; 3 if `closed`).
    /// A `closed` polyline also has the wall from the last point back to the first; if the
    /// list already ends with its first point, that repeat is dropped. The walls may cross
    /// each other.
    pub fn polyline(points: &[Vec2], closed: bool) -> Result<Self, WorldError> {
        let min = if closed { 3 } else { 2 };
        let points = clean_points(POINTS, points, closed, min)?;
        Ok(Self {
            geometry: Geometry::Polyline { points, closed },
        })
    }

    /// A room: the closed polyline through `points`, whose inside is free space.
    pub fn room(points: &[Vec2]) -> Result<Self, WorldError> {
        Self::polyline(points, true)
    }

    /// A solid convex polygon. The vertices may be given clockwise or counter-clockwise (they
    /// are stored counter-clockwise); collinear vertices are allowed; a repeated closing
    /// point is dropped. Errors name a non-convex vertex, crossing edges or zero area.
    pub fn convex_polygon(points: &[Vec2]) -> Result<Self, WorldError> {
        let (pts, reversed) = polygon_ring(points)?;
        let n = pts.len();
        for i in 0..n {
            let a = pts[(i + n - 1) % n];
            let b = pts[i];
            let c = pts[(i + 1) % n];
            let e1 = b - a;
            let e2 = c - b;
            let cross = e1.x * e2.y - e1.y * e2.x;
            if cross < -1e-12 * norm(e1) * norm(e2) {
                // Report the index in the caller's order.
                let vertex = if reversed { n - 1 - i } else { i };
                return Err(err(WorldErrorKind::NotConvex {
                    field: POINTS,
                    vertex,
                }));
            }
        }
        Ok(Self {
            geometry: Geometry::ConvexPolygon { points: pts },
        })
    }

    /// A solid simple polygon, convex or not (vertices in either order, stored
    /// counter-clockwise; a repeated closing point is dropped). Edges must not cross or
    /// touch except at shared vertices of neighbouring edges.
    pub fn polygon(points: &[Vec2]) -> Result<Self, WorldError> {
        let (pts, _) = polygon_ring(points)?;
        Ok(Self {
            geometry: Geometry::Polygon { points: pts },
        })
    }

    /// The shape's geometry.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// Whether the shape has an inside (circle, box, polygons) rather than being a wall.
    pub fn is_solid(&self) -> bool {
        !matches!(
            self.geometry,
            Geometry::Segment { .. } | Geometry::Polyline { .. }
        )
    }

    /// Append the shape's primitives to `out`, tagged with obstacle number `obstacle`.
    pub(super) fn push_prims(&self, obstacle: u32, out: &mut Vec<Prim>) {
        let identity = PPose::IDENTITY;
        match &self.geometry {
            Geometry::Circle { center, radius } => out.push(Prim {
                pose: parry_pose(*center, 0.0),
                geom: PrimGeom::Ball(Ball::new(*radius)),
                obstacle,
            }),
            Geometry::Rectangle {
                center,
                half_extents,
                rotation,
            } => out.push(Prim {
                pose: parry_pose(*center, *rotation),
                geom: PrimGeom::Cuboid(Cuboid::new(to_parry(*half_extents))),
                obstacle,
            }),
            Geometry::Segment { a, b } => out.push(Prim {
                pose: identity,
                geom: PrimGeom::Segment(Segment::new(to_parry(*a), to_parry(*b))),
                obstacle,
            }),
            Geometry::Polyline { points, closed } => {
                let n = points.len();
                let edges = if *closed { n } else { n.saturating_sub(1) };
                for i in 0..edges {
                    let a = points[i];
                    let b = points[(i + 1) % n];
                    out.push(Prim {
                        pose: identity,
                        geom: PrimGeom::Segment(Segment::new(to_parry(a), to_parry(b))),
                        obstacle,
                    });
                }
            }
            Geometry::ConvexPolygon { points } => {
                let verts: Vec<PVec> = points.iter().map(|p| to_parry(*p)).collect();
                let geom = match ConvexPolygon::from_convex_polyline(verts.clone()) {
                    Some(poly) => PrimGeom::Convex(poly),
                    // Cannot happen for a validated polygon; the general polygon is exact too.
                    None => PrimGeom::Polygon(Box::new(PolygonPrim::new(verts))),
                };
                out.push(Prim {
                    pose: identity,
                    geom,
                    obstacle,
                });
            }
            Geometry::Polygon { points } => {
                let verts: Vec<PVec> = points.iter().map(|p| to_parry(*p)).collect();
                out.push(Prim {
                    pose: identity,
                    geom: PrimGeom::Polygon(Box::new(PolygonPrim::new(verts))),
                    obstacle,
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::test_support::{close, v, world_of};
    use crate::world::{Motion, Obstacle, PathMode};
    use alloc::vec;

    /// The all-pairs simplicity test the BVH version replaced, as the reference.
    fn check_simple_all_pairs(pts: &[Vec2]) -> Option<(usize, usize)> {
        let n = pts.len();
        let edge = |i: usize| (pts[i], pts[(i + 1) % n]);
        for i in 0..n {
            let (a, b) = edge(i);
            let (_, c) = edge((i + 1) % n);
            if orient(a, b, c) == 0 && (b - a).dot(&(c - b)) < 0.0 {
                let j = (i + 1) % n;
                return Some((i.min(j), i.max(j)));
            }
            for j in (i + 2)..n {
                if i == 0 && j == n - 1 {
                    continue;
                }
                let (p, q) = edge(j);
                if segments_intersect(a, b, p, q) {
                    return Some((i, j));
                }
            }
        }
        None
    }

    #[test]
    fn the_simplicity_test_agrees_with_all_pairs_on_random_rings() {
        // Small random rings on a coarse lattice: crossings, touchings and collinear folds.
        let mut rng = crate::sonar::SimRng::new(7);
        for case in 0..4000 {
            let n = 3 + (rng.next_u64() % 9) as usize;
            let pts: Vec<Vec2> = (0..n)
                .map(|_| v((rng.next_u64() % 5) as f64, (rng.next_u64() % 5) as f64))
                .collect();
            let want = check_simple_all_pairs(&pts);
            let got = match check_simple(POINTS, &pts) {
                Ok(()) => None,
                Err(WorldError {
                    kind: WorldErrorKind::SelfIntersecting { edge, other, .. },
                    ..
                }) => Some((edge, other)),
                Err(e) => panic!("case {case}: {e}"),
            };
            assert_eq!(got, want, "case {case}: {pts:?}");
        }
    }

    #[test]
    fn a_polygon_of_100000_vertices_is_checked_in_near_linear_time() {
        // A star with 100,000 vertices: simple, and 5e9 edge pairs for the all-pairs test
        // (minutes). The BVH test takes well under a second even unoptimised.
        let n = 100_000;
        let star: Vec<Vec2> = (0..n)
            .map(|k| {
                let a = core::f64::consts::TAU * k as f64 / n as f64;
                let r = if k % 2 == 0 { 10.0 } else { 9.999 };
                v(r * libm::cos(a), r * libm::sin(a))
            })
            .collect();
        let start = std::time::Instant::now();
        assert!(Shape::polygon(&star).is_ok());
        // One crossing far along the ring is still found, and named like all-pairs does.
        let mut bent = star.clone();
        bent[n / 2] = v(0.0, 0.0);
        bent[n / 2 + 1] = v(20.0, 0.5);
        let e = Shape::polygon(&bent).unwrap_err();
        assert!(
            matches!(e.kind, WorldErrorKind::SelfIntersecting { .. }),
            "{e}"
        );
        let took = start.elapsed().as_secs_f64();
        assert!(
            took < 20.0,
            "two checks of 100,000 vertices took {took:.1} s"
        );
    }

    #[test]
    fn constructors_name_what_is_wrong() {
        let e = Shape::circle(v(2e9, 0.0), 1.0).unwrap_err();
        assert!(matches!(e.kind, WorldErrorKind::Param(p) if p.name == "obstacle.center.x"));
        let e = Shape::polygon(&[v(0.0, 0.0), v(1e10, 0.0), v(0.0, 1.0)]).unwrap_err();
        assert_eq!(
            e.kind,
            WorldErrorKind::PointOutOfRange {
                field: "obstacle.points",
                index: 1
            }
        );
        let e = Shape::circle(v(0.0, 0.0), 0.0).unwrap_err();
        assert!(matches!(e.kind, WorldErrorKind::Param(p) if p.name == "obstacle.radius"));
        let e = Shape::rectangle(v(0.0, f64::NAN), v(1.0, 1.0), 0.0).unwrap_err();
        assert!(matches!(e.kind, WorldErrorKind::Param(p) if p.name == "obstacle.center.y"));
        let e = Shape::rectangle(v(0.0, 0.0), v(1.0, -1.0), 0.0).unwrap_err();
        assert!(matches!(e.kind, WorldErrorKind::Param(p) if p.name == "obstacle.half_extents.y"));
        let e = Shape::segment(v(1.0, 1.0), v(1.0, 1.0)).unwrap_err();
        assert!(matches!(e.kind, WorldErrorKind::RepeatedPoint { .. }));
        let e = Shape::polyline(&[v(0.0, 0.0)], false).unwrap_err();
        assert_eq!(
            e.kind,
            WorldErrorKind::TooFewPoints {
                field: "obstacle.points",
                got: 1,
                min: 2
            }
        );
        let e = Shape::polyline(&[v(0.0, 0.0), v(1.0, f64::INFINITY)], false).unwrap_err();
        assert_eq!(
            e.kind,
            WorldErrorKind::PointOutOfRange {
                field: "obstacle.points",
                index: 1
            }
        );
        // Collinear points fold back on themselves; a sliver too thin to matter has no area.
        let e = Shape::polygon(&[v(0.0, 0.0), v(1.0, 1.0), v(2.0, 2.0)]).unwrap_err();
        assert!(
            matches!(e.kind, WorldErrorKind::SelfIntersecting { .. }),
            "{e}"
        );
        let e = Shape::polygon(&[v(0.0, 0.0), v(1.0, 0.0), v(2.0, 1e-13)]).unwrap_err();
        assert!(matches!(e.kind, WorldErrorKind::ZeroArea { .. }), "{e}");
        // A bow tie crosses itself: edges 0 and 2.
        let e = Shape::polygon(&[v(0.0, 0.0), v(2.0, 2.0), v(2.0, 0.0), v(0.0, 2.0)]).unwrap_err();
        assert!(
            matches!(
                e.kind,
                WorldErrorKind::SelfIntersecting {
                    edge: 0,
                    other: 2,
                    ..
                }
            ),
            "{e}"
        );
        // An arrowhead is simple but not convex, at vertex 2.
        let arrow = [
            v(0.0, 0.0),
            v(4.0, 0.0),
            v(2.0, 1.0),
            v(4.0, 3.0),
            v(0.0, 3.0),
        ];
        assert!(Shape::polygon(&arrow).is_ok());
        let e = Shape::convex_polygon(&arrow).unwrap_err();
        assert!(
            matches!(e.kind, WorldErrorKind::NotConvex { vertex: 2, .. }),
            "{e}"
        );
        let e = Obstacle::cluster("empty", vec![], Motion::Static).unwrap_err();
        assert_eq!(e.kind, WorldErrorKind::EmptyCluster);
        let e = Obstacle::moving(
            Shape::circle(v(0.0, 0.0), 1.0).unwrap(),
            Motion::Waypoints {
                points: vec![v(0.0, 0.0)],
                speed: 0.0,
                mode: PathMode::Loop,
            },
        )
        .unwrap_err()
        .at_obstacle(4);
        assert_eq!(e.obstacle, Some(4));
        let s = alloc::format!("{e}");
        assert!(
            s.contains("obstacle 4") && s.contains("obstacle.motion.speed"),
            "{s}"
        );
    }

    #[test]
    fn clockwise_convex_polygon_is_reoriented_and_closing_point_dropped() {
        let cw = [
            v(0.0, 0.0),
            v(0.0, 1.0),
            v(1.0, 1.0),
            v(1.0, 0.0),
            v(0.0, 0.0),
        ];
        let s = Shape::convex_polygon(&cw).unwrap();
        let Geometry::ConvexPolygon { points } = s.geometry() else {
            panic!("not a convex polygon");
        };
        assert_eq!(points.len(), 4);
        assert!(twice_signed_area(points) > 0.0);
        let w = world_of(vec![s]);
        assert!(w.contains_point(v(0.5, 0.5), 0.0));
        assert!(close(w.distance(v(0.5, 0.5), 0.0), -0.5, 1e-9));
        assert!(close(w.distance(v(2.0, 0.5), 0.0), 1.0, 1e-9));
    }
}
