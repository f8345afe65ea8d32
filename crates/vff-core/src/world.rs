//! The simulated world: static and moving obstacles, ray and cone casts, clearance.
//!
//! A [`World`] is built once from a list of [`Obstacle`]s and then answers geometric queries
//! at a time `t` (seconds; moving obstacles are placed by their [`Motion`] at that time):
//! [`World::ray_cast`], [`World::cone_cast`] (the sonar's first echo), [`World::distance`],
//! [`World::clearance`], [`World::collides`], [`World::contains_point`] and
//! [`World::bounds`].
//!
//! # Shapes
//! Every [`Shape`] is validated by its constructor and is one of:
//! - **solid** shapes, which have an inside: [`Shape::circle`], [`Shape::rectangle`] (a box:
//!   centre, half extents, rotation), [`Shape::convex_polygon`] and [`Shape::polygon`] (any
//!   simple polygon, convex or not);
//! - **walls**, which are thin and have no inside: [`Shape::segment`] and
//!   [`Shape::polyline`] (open, or closed: a closed polyline is a *room*, and the space it
//!   encloses is free).
//!
//! A non-convex [`Shape::polygon`] is kept whole: its boundary is a parry `Polyline` (with its
//! own bounding-volume tree) for rays and distances, and an even-odd point-in-polygon test
//! decides what is inside. This is exact (no decomposition seams) for rays, distances and
//! containment alike.
//!
//! Coordinates, sizes and speeds must be finite and within [`MAX_COORD`] (1e9 m) in
//! magnitude, so that no later sum or product overflows.
//!
//! # Conventions
//! - Distances and coordinates are metres, angles radians counter-clockwise from the world x
//!   axis, times seconds.
//! - **A ray that starts inside a solid shape hits it at distance 0.** A sonar buried in an
//!   obstacle hears an immediate echo (which the sensor model then clamps to its minimum
//!   range). A ray starting inside a room is *not* inside anything: it hits the walls.
//! - A hit counts when its distance is `<= max_range`.
//! - [`World::distance`] is a signed distance: positive outside every obstacle, `0` on a
//!   surface, negative inside a solid shape (minus the depth to that shape's boundary; where
//!   solid shapes overlap, the most negative value among them). Walls only give distances
//!   `>= 0`. An empty world is at distance `+inf` everywhere.
//! - Non-finite query inputs never panic: ray and cone casts return `None`, distances `NaN`.
//!
//! # Performance
//! Static obstacles are decomposed into primitives (one per circle, box, convex polygon,
//! polygon, and one per wall segment) held in parry's bounding-volume hierarchy, so the cost
//! of a ray grows about logarithmically with the number of obstacles. Moving obstacles are
//! kept in a plain list (they are expected to be few) with a bounding box each. Queries do
//! not allocate (parry's traversal keeps its stack inline for trees up to 32 levels deep).
//!
//! # Occupancy maps
//! [`World::from_occupancy`] turns an occupancy grid (for instance a ROS map, see
//! [`crate::rosmap`]) into boxes: occupied cells are merged into horizontal runs along each
//! row, and runs with the same columns in consecutive rows are merged into one box.

use alloc::boxed::Box;
use alloc::string::String;
use alloc::vec::Vec;
use core::fmt;
use core::ops::Range;

use parry2d_f64::bounding_volume::Aabb;
use parry2d_f64::partitioning::{Bvh, BvhBuildStrategy, BvhNode};
use parry2d_f64::query::{PointQuery, Ray, RayCast};
use parry2d_f64::shape::{Ball, ConvexPolygon, Cuboid, Polyline, Segment};

use crate::error::{ParamError, finite, in_range, positive};
use crate::math::{Pose2, Vec2, floor, norm, sin_cos};

use self::conv::{PPose, PVec, parry_pose, to_bounds, to_parry};

// ---------------------------------------------------------------------------------------------
// Conversion between our nalgebra types and parry's glam types (the only place that does it).
// ---------------------------------------------------------------------------------------------

mod conv {
    use super::{Aabb, Bounds, Vec2, sin_cos};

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
}

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// What is wrong with an obstacle, a shape, a motion or an occupancy grid.
#[derive(Debug, Clone, PartialEq)]
pub enum WorldErrorKind {
    /// A scalar parameter is not finite or out of range; the name is its key path, e.g.
    /// `"obstacle.radius"` or `"obstacle.motion.speed"`.
    Param(ParamError),
    /// Point `index` of the list `field` (e.g. `"obstacle.points"`) has a coordinate that
    /// is not finite or exceeds [`MAX_COORD`] in magnitude.
    PointOutOfRange {
        /// The point list's key path.
        field: &'static str,
        /// Index of the offending point.
        index: usize,
    },
    /// The list `field` has fewer points than the shape needs.
    TooFewPoints {
        /// The point list's key path.
        field: &'static str,
        /// How many points were given (after dropping a repeated closing point).
        got: usize,
        /// How many are needed.
        min: usize,
    },
    /// Point `index` of `field` equals the point before it (a zero-length edge); for a closed
    /// shape, index 0 means the last point equals the first.
    RepeatedPoint {
        /// The point list's key path.
        field: &'static str,
        /// Index of the repeated point.
        index: usize,
    },
    /// The polygon `field` encloses (next to) no area: a sliver thinner than 1e-12 of its
    /// size. (Exactly collinear points are reported as [`Self::SelfIntersecting`], since
    /// their edges fold back onto each other.)
    ZeroArea {
        /// The point list's key path.
        field: &'static str,
    },
    /// The polygon `field` turns the wrong way at `vertex`, so it is not convex.
    NotConvex {
        /// The point list's key path.
        field: &'static str,
        /// Index of the reflex vertex.
        vertex: usize,
    },
    /// Edges `edge` and `other` of the polygon `field` cross or touch, so it is not simple
    /// (edge `i` runs from point `i` to point `i + 1`, the last one back to point 0).
    SelfIntersecting {
        /// The point list's key path.
        field: &'static str,
        /// Index of the first edge.
        edge: usize,
        /// Index of the second edge.
        other: usize,
    },
    /// A cluster obstacle was given no shapes.
    EmptyCluster,
    /// A count is too large (an occupancy grid with too many cells, or too many primitives).
    TooLarge {
        /// What was counted, e.g. `"map.cells"`.
        field: &'static str,
        /// The count.
        value: usize,
        /// The largest count accepted.
        max: usize,
    },
}

/// An invalid obstacle, shape, motion or occupancy grid.
///
/// `obstacle` is the index of the obstacle in the list given to [`World::new`], when known;
/// shape and motion constructors do not know it and leave it `None`, and a caller building
/// obstacles from a list (a scenario file, say) attaches it with [`WorldError::at_obstacle`].
#[derive(Debug, Clone, PartialEq)]
pub struct WorldError {
    /// Index of the offending obstacle, if known.
    pub obstacle: Option<usize>,
    /// What is wrong.
    pub kind: WorldErrorKind,
}

impl WorldError {
    /// An error of `kind` for no particular obstacle.
    pub const fn new(kind: WorldErrorKind) -> Self {
        Self {
            obstacle: None,
            kind,
        }
    }

    /// The same error, attributed to obstacle number `index`.
    pub fn at_obstacle(mut self, index: usize) -> Self {
        self.obstacle = Some(index);
        self
    }
}

impl From<ParamError> for WorldError {
    fn from(e: ParamError) -> Self {
        Self::new(WorldErrorKind::Param(e))
    }
}

impl fmt::Display for WorldErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Param(e) => write!(f, "{e}"),
            Self::PointOutOfRange { field, index } => write!(
                f,
                "`{field}[{index}]` has a coordinate that is not a finite number within \
                 +-{MAX_COORD} m"
            ),
            Self::TooFewPoints { field, got, min } => {
                write!(f, "`{field}` has {got} points, at least {min} are needed")
            }
            Self::RepeatedPoint { field, index } => write!(
                f,
                "`{field}[{index}]` repeats the point before it (zero-length edge)"
            ),
            Self::ZeroArea { field } => {
                write!(f, "`{field}` encloses no area (a degenerate sliver)")
            }
            Self::NotConvex { field, vertex } => {
                write!(
                    f,
                    "`{field}` is not convex: it turns the wrong way at vertex {vertex}"
                )
            }
            Self::SelfIntersecting { field, edge, other } => write!(
                f,
                "`{field}` is not a simple polygon: edges {edge} and {other} intersect"
            ),
            Self::EmptyCluster => write!(f, "a cluster obstacle needs at least one shape"),
            Self::TooLarge { field, value, max } => {
                write!(f, "`{field}` = {value} is too large (at most {max})")
            }
        }
    }
}

impl fmt::Display for WorldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.obstacle {
            Some(i) => write!(f, "obstacle {i}: {}", self.kind),
            None => write!(f, "{}", self.kind),
        }
    }
}

impl core::error::Error for WorldError {}

fn err(kind: WorldErrorKind) -> WorldError {
    WorldError::new(kind)
}

// ---------------------------------------------------------------------------------------------
// Shapes
// ---------------------------------------------------------------------------------------------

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
fn coord(name: &'static str, x: f64) -> Result<f64, ParamError> {
    in_range(name, x, -MAX_COORD, MAX_COORD, COORD_ALLOWED)
}

/// Check `0 < x <= MAX_COORD`.
fn size(name: &'static str, x: f64) -> Result<f64, ParamError> {
    let _ = positive(name, x)?;
    in_range(name, x, 0.0, MAX_COORD, "a number in (0, 1e9]")
}

fn point_ok(p: &Vec2) -> bool {
    p.x.abs() <= MAX_COORD && p.y.abs() <= MAX_COORD
}

fn check_vec(name_x: &'static str, name_y: &'static str, v: Vec2) -> Result<(), WorldError> {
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
    fn push_prims(&self, obstacle: u32, out: &mut Vec<Prim>) {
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

// ---------------------------------------------------------------------------------------------
// Motion
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// Obstacles
// ---------------------------------------------------------------------------------------------

/// An obstacle: one shape, or a named cluster of shapes moved together, and its motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    name: String,
    shapes: Vec<Shape>,
    motion: Motion,
    raster: Option<f64>,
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

// ---------------------------------------------------------------------------------------------
// Primitives (internal)
// ---------------------------------------------------------------------------------------------

/// A non-convex polygon: its boundary for rays and distances, its vertices for insideness.
#[derive(Clone, Debug)]
struct PolygonPrim {
    boundary: Polyline,
    vertices: Vec<PVec>,
    local_aabb: Aabb,
}

impl PolygonPrim {
    fn new(vertices: Vec<PVec>) -> Self {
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
enum PrimGeom {
    Ball(Ball),
    Cuboid(Cuboid),
    Segment(Segment),
    Convex(ConvexPolygon),
    Polygon(Box<PolygonPrim>),
}

/// One BVH leaf: a parry shape at `pose`, belonging to obstacle number `obstacle`.
#[derive(Clone, Debug)]
struct Prim {
    pose: PPose,
    geom: PrimGeom,
    obstacle: u32,
}

/// A [`SurfaceHit`] from parry's answer.
fn surface(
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
fn shifted(pose: &PPose, offset: PVec) -> PPose {
    PPose::from_parts(pose.translation + offset, pose.rotation)
}

impl Prim {
    fn aabb(&self, pose: &PPose) -> Aabb {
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
    fn cast(&self, pose: &PPose, ray: &Ray, max: f64) -> Option<f64> {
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
    fn cast_surface(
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
    fn signed_distance(&self, pose: &PPose, p: PVec) -> f64 {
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
    fn contains(&self, pose: &PPose, p: PVec) -> bool {
        match &self.geom {
            PrimGeom::Ball(s) => s.contains_point(pose, p),
            PrimGeom::Cuboid(s) => s.contains_point(pose, p),
            PrimGeom::Segment(_) => false,
            PrimGeom::Convex(s) => s.contains_point(pose, p),
            PrimGeom::Polygon(s) => s.contains_local(pose.inverse_transform_point(p)),
        }
    }
}

/// A moving obstacle: its primitives (a range of `World::moving`) and their AABB at t = 0.
#[derive(Clone, Debug)]
struct Mover {
    obstacle: usize,
    prims: Range<usize>,
    aabb: Aabb,
}

// ---------------------------------------------------------------------------------------------
// World
// ---------------------------------------------------------------------------------------------

/// An axis-aligned bounding box, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Lower-left corner, m.
    pub min: Vec2,
    /// Upper-right corner, m.
    pub max: Vec2,
}

impl Bounds {
    /// The smallest box holding both `self` and `other`.
    pub fn union(&self, other: &Bounds) -> Bounds {
        Bounds {
            min: Vec2::new(self.min.x.min(other.min.x), self.min.y.min(other.min.y)),
            max: Vec2::new(self.max.x.max(other.max.x), self.max.y.max(other.max.y)),
        }
    }

    /// Whether `p` lies inside or on the box.
    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }
}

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
    pub raster: Option<f64>,
}

/// The most cells [`World::from_occupancy`] accepts (2^28).
pub const MAX_OCCUPANCY_CELLS: usize = 1 << 28;

/// The most boxes [`occupancy_shapes`] makes of one grid (2^18): a map whose occupied
/// cells cannot be merged (a checkerboard) would otherwise become one obstacle per cell,
/// gigabytes of world and picture.
pub const MAX_OCCUPANCY_BOXES: usize = 1 << 18;

/// The most primitives a world can hold (parry indexes BVH leaves with `u32`).
pub const MAX_PRIMITIVES: usize = u32::MAX as usize;

/// The simulated world: static obstacles in a bounding-volume hierarchy, moving obstacles in a
/// list. See the [module documentation](self) for the conventions.
#[derive(Clone, Debug)]
pub struct World {
    obstacles: Vec<Obstacle>,
    statics: Vec<Prim>,
    bvh: Bvh,
    moving: Vec<Prim>,
    movers: Vec<Mover>,
}

impl Default for World {
    fn default() -> Self {
        Self::empty()
    }
}

impl World {
    /// A world with no obstacles.
    pub fn empty() -> Self {
        Self {
            obstacles: Vec::new(),
            statics: Vec::new(),
            bvh: Bvh::new(),
            moving: Vec::new(),
            movers: Vec::new(),
        }
    }

    /// Build a world from `obstacles` (indices into this list identify obstacles in
    /// [`RayHit`]). Obstacles whose motion never moves them go into the hierarchy.
    ///
    /// Fails only if the obstacles decompose into more than [`MAX_PRIMITIVES`] primitives.
    ///
    /// ```
    /// use vff_core::world::{Obstacle, Shape, World};
    /// use vff_core::Vec2;
    /// let wall = Shape::segment(Vec2::new(2.0, -1.0), Vec2::new(2.0, 1.0)).unwrap();
    /// let world = World::new(vec![Obstacle::fixed(wall)]).unwrap();
    /// let d = world.ray_cast(Vec2::zeros(), 0.0, 6.0, 0.0).unwrap();
    /// assert!((d - 2.0).abs() < 1e-12);
    /// ```
    pub fn new(obstacles: Vec<Obstacle>) -> Result<Self, WorldError> {
        let mut statics = Vec::new();
        let mut moving = Vec::new();
        let mut movers = Vec::new();
        for (i, obstacle) in obstacles.iter().enumerate() {
            let id = u32::try_from(i).map_err(|_| {
                err(WorldErrorKind::TooLarge {
                    field: "world.obstacles",
                    value: obstacles.len(),
                    max: MAX_PRIMITIVES,
                })
            })?;
            if obstacle.motion.is_static() {
                for shape in &obstacle.shapes {
                    shape.push_prims(id, &mut statics);
                }
            } else {
                let start = moving.len();
                for shape in &obstacle.shapes {
                    shape.push_prims(id, &mut moving);
                }
                let prims = start..moving.len();
                let aabb = union_aabb(moving[prims.clone()].iter().map(|p| p.aabb(&p.pose)));
                movers.push(Mover {
                    obstacle: i,
                    prims,
                    aabb,
                });
            }
            if statics.len() > MAX_PRIMITIVES || moving.len() > MAX_PRIMITIVES {
                return Err(err(WorldErrorKind::TooLarge {
                    field: "world.primitives",
                    value: statics.len().max(moving.len()),
                    max: MAX_PRIMITIVES,
                })
                .at_obstacle(i));
            }
        }
        let leaves: Vec<Aabb> = statics.iter().map(|p| p.aabb(&p.pose)).collect();
        let bvh = if leaves.is_empty() {
            Bvh::new()
        } else {
            Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves)
        };
        Ok(Self {
            obstacles,
            statics,
            bvh,
            moving,
            movers,
        })
    }

    /// A world of boxes from an occupancy grid: see [`occupancy_shapes`]. Each box is one
    /// static obstacle.
    pub fn from_occupancy(
        width: usize,
        height: usize,
        resolution: f64,
        origin: Pose2,
        occupied: impl Fn(usize, usize) -> bool,
    ) -> Result<Self, WorldError> {
        let shapes = occupancy_shapes(width, height, resolution, origin, occupied)?;
        Self::new(
            shapes
                .into_iter()
                .map(|s| Obstacle::fixed(s).rastered(resolution))
                .collect(),
        )
    }

    /// The obstacles, in the order given to [`World::new`].
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// Number of obstacles.
    pub fn len(&self) -> usize {
        self.obstacles.len()
    }

    /// Whether the world has no obstacles.
    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty()
    }

    /// Number of static primitives in the hierarchy (one per circle, box and polygon, one per
    /// wall segment).
    pub fn static_primitive_count(&self) -> usize {
        self.statics.len()
    }

    /// The box holding every obstacle as placed at `t = 0`, or `None` for an empty world.
    pub fn bounds(&self) -> Option<Bounds> {
        self.bounds_at(0.0)
    }

    /// The box holding every obstacle as placed at time `t`, or `None` for an empty world.
    pub fn bounds_at(&self, t: f64) -> Option<Bounds> {
        let mut out = if self.statics.is_empty() {
            None
        } else {
            Some(to_bounds(&self.bvh.root_aabb()))
        };
        for m in &self.movers {
            let b = to_bounds(&self.mover_aabb(m, t));
            out = Some(match out {
                Some(o) => o.union(&b),
                None => b,
            });
        }
        out
    }

    fn mover_offset(&self, m: &Mover, t: f64) -> PVec {
        match self.obstacles.get(m.obstacle) {
            Some(o) => to_parry(o.motion.displacement_at(t)),
            None => PVec::ZERO,
        }
    }

    fn mover_aabb(&self, m: &Mover, t: f64) -> Aabb {
        let off = self.mover_offset(m, t);
        Aabb::new(m.aabb.mins + off, m.aabb.maxs + off)
    }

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

fn union_aabb(mut it: impl Iterator<Item = Aabb>) -> Aabb {
    let Some(first) = it.next() else {
        return Aabb::new(PVec::ZERO, PVec::ZERO);
    };
    it.fold(first, |a, b| {
        Aabb::new(a.mins.min(b.mins), a.maxs.max(b.maxs))
    })
}

/// Boxes covering the occupied cells of a `width` x `height` occupancy grid of `resolution`
/// m cells.
///
/// Cell `(ix, iy)` (column `ix` from the left, row `iy` from the bottom, so row 0 has the
/// lowest y) covers `[ix, ix + 1] x [iy, iy + 1]` cell sizes in the grid frame, whose origin
/// is the cell grid's lower-left corner at `origin` (x, y in m) and whose x axis is rotated
/// by `origin.theta` (yaw, rad) - the ROS map convention. `occupied(ix, iy)` is called once
/// per cell. Occupied cells are merged into horizontal runs per row, and a run with the same
/// columns as a run in the row below extends that box upward, so a solid rectangle of cells
/// becomes one box.
///
/// Errors: `"map.resolution"` (> 0), `"map.origin.x"`, `"map.origin.y"`, `"map.origin.yaw"`
/// (finite), `"map.cells"` (`width * height <= MAX_OCCUPANCY_CELLS`), `"map.boxes"` (the
/// merged boxes, all counted, `<= MAX_OCCUPANCY_BOXES`).
pub fn occupancy_shapes(
    width: usize,
    height: usize,
    resolution: f64,
    origin: Pose2,
    occupied: impl Fn(usize, usize) -> bool,
) -> Result<Vec<Shape>, WorldError> {
    let _ = size("map.resolution", resolution)?;
    let _ = coord("map.origin.x", origin.x)?;
    let _ = coord("map.origin.y", origin.y)?;
    let _ = finite("map.origin.yaw", origin.theta)?;
    let cells = width.saturating_mul(height);
    if cells > MAX_OCCUPANCY_CELLS {
        return Err(err(WorldErrorKind::TooLarge {
            field: "map.cells",
            value: cells,
            max: MAX_OCCUPANCY_CELLS,
        }));
    }
    // Open boxes: (first column, end column (exclusive), first row), sorted by column.
    let mut open: Vec<(usize, usize, usize)> = Vec::new();
    let mut next_open: Vec<(usize, usize, usize)> = Vec::new();
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut shapes = Vec::new();
    let mut boxes = 0usize;
    let mut emit = |x0: usize, x1: usize, y0: usize, y1: usize| -> Result<(), WorldError> {
        // Past the limit the boxes are only counted, for the error's figure.
        boxes += 1;
        if boxes > MAX_OCCUPANCY_BOXES {
            shapes.clear();
            return Ok(());
        }
        let local = Vec2::new(
            (x0 + x1) as f64 * 0.5 * resolution,
            (y0 + y1) as f64 * 0.5 * resolution,
        );
        let half = Vec2::new(
            (x1 - x0) as f64 * 0.5 * resolution,
            (y1 - y0) as f64 * 0.5 * resolution,
        );
        shapes.push(Shape::rectangle(
            origin.to_world(local),
            half,
            origin.theta,
        )?);
        Ok(())
    };
    for iy in 0..=height {
        runs.clear();
        if iy < height {
            let mut ix = 0;
            while ix < width {
                if occupied(ix, iy) {
                    let start = ix;
                    while ix < width && occupied(ix, iy) {
                        ix += 1;
                    }
                    runs.push((start, ix));
                } else {
                    ix += 1;
                }
            }
        }
        next_open.clear();
        let mut k = 0; // index into `open`
        for &(x0, x1) in &runs {
            // Close the open boxes that start left of this run (they cannot continue).
            while let Some(&(o0, o1, oy)) = open.get(k) {
                if o0 >= x0 {
                    break;
                }
                emit(o0, o1, oy, iy)?;
                k += 1;
            }
            match open.get(k) {
                Some(&(o0, o1, oy)) if o0 == x0 && o1 == x1 => {
                    next_open.push((x0, x1, oy));
                    k += 1;
                }
                Some(&(o0, o1, oy)) if o0 == x0 => {
                    emit(o0, o1, oy, iy)?;
                    next_open.push((x0, x1, iy));
                    k += 1;
                }
                _ => next_open.push((x0, x1, iy)),
            }
        }
        for &(o0, o1, oy) in open.get(k..).unwrap_or(&[]) {
            emit(o0, o1, oy, iy)?;
        }
        core::mem::swap(&mut open, &mut next_open);
    }
    if boxes > MAX_OCCUPANCY_BOXES {
        return Err(err(WorldErrorKind::TooLarge {
            field: "map.boxes",
            value: boxes,
            max: MAX_OCCUPANCY_BOXES,
        }));
    }
    Ok(shapes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;
    use core::f64::consts::{FRAC_PI_2, FRAC_PI_6, PI};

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

    fn v(x: f64, y: f64) -> Vec2 {
        Vec2::new(x, y)
    }

    fn world_of(shapes: Vec<Shape>) -> World {
        World::new(shapes.into_iter().map(Obstacle::fixed).collect()).unwrap()
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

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
    fn bounds_cover_all_obstacles() {
        let w = world_of(vec![
            Shape::circle(v(0.0, 0.0), 1.0).unwrap(),
            Shape::segment(v(3.0, -2.0), v(4.0, 5.0)).unwrap(),
        ]);
        let b = w.bounds().unwrap();
        assert_eq!(b.min, v(-1.0, -2.0));
        assert_eq!(b.max, v(4.0, 5.0));
        assert_eq!(World::empty().bounds(), None);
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

    #[test]
    fn occupancy_runs_merge_into_few_boxes_and_honour_yaw() {
        // A 4 x 3 block of occupied cells plus one lone cell, 0.5 m cells.
        let occ = |ix: usize, iy: usize| (1..5).contains(&ix) && iy < 3 || (ix == 7 && iy == 5);
        let shapes = occupancy_shapes(10, 8, 0.5, Pose2::new(0.0, 0.0, 0.0), occ).unwrap();
        assert_eq!(shapes.len(), 2);
        let w = World::from_occupancy(10, 8, 0.5, Pose2::new(0.0, 0.0, 0.0), occ).unwrap();
        // The block spans x 0.5..2.5, y 0..1.5.
        assert!(close(
            w.ray_cast(v(0.0, 1.0), 0.0, 10.0, 0.0).unwrap(),
            0.5,
            1e-12
        ));
        assert!(close(
            w.ray_cast(v(1.0, 3.0), -FRAC_PI_2, 10.0, 0.0).unwrap(),
            1.5,
            1e-12
        ));
        // The lone cell covers x 3.5..4, y 2.5..3.
        assert!(w.contains_point(v(3.75, 2.75), 0.0));
        // With yaw 90 degrees about origin (1, 1), grid x points along world +y.
        let w = World::from_occupancy(10, 8, 0.5, Pose2::new(1.0, 1.0, FRAC_PI_2), occ).unwrap();
        // Lone cell centre in grid (3.75, 2.75) -> world (1 - 2.75, 1 + 3.75).
        assert!(w.contains_point(v(-1.75, 4.75), 0.0));
        assert!(!w.contains_point(v(3.75, 2.75), 0.0));
    }

    #[test]
    fn occupancy_merges_identical_runs_vertically_only() {
        // Rows 0-1: columns 0..3; row 2: columns 0..2 (different run): 2 boxes.
        let occ = |ix: usize, iy: usize| (iy < 2 && ix < 3) || (iy == 2 && ix < 2);
        let shapes = occupancy_shapes(5, 5, 1.0, Pose2::default(), occ).unwrap();
        assert_eq!(shapes.len(), 2);
        // A checkerboard cannot merge at all.
        let checker = |ix: usize, iy: usize| (ix + iy).is_multiple_of(2);
        assert_eq!(
            occupancy_shapes(4, 4, 1.0, Pose2::default(), checker)
                .unwrap()
                .len(),
            8
        );
        // A checkerboard of 1024 x 1024 cells would be 524288 boxes: refused, counted.
        let e = occupancy_shapes(1024, 1024, 0.05, Pose2::default(), checker).unwrap_err();
        assert_eq!(
            e.kind,
            WorldErrorKind::TooLarge {
                field: "map.boxes",
                value: 1024 * 1024 / 2,
                max: MAX_OCCUPANCY_BOXES
            }
        );
        // A solid map of the same size is one box.
        let full = occupancy_shapes(1024, 1024, 0.05, Pose2::default(), |_, _| true).unwrap();
        assert_eq!(full.len(), 1);
    }

    #[test]
    fn occupancy_rejects_bad_parameters() {
        let e = occupancy_shapes(2, 2, 0.0, Pose2::default(), |_, _| true).unwrap_err();
        assert!(matches!(e.kind, WorldErrorKind::Param(p) if p.name == "map.resolution"));
        let e =
            occupancy_shapes(2, 2, 0.1, Pose2::new(0.0, 0.0, f64::NAN), |_, _| true).unwrap_err();
        assert!(matches!(e.kind, WorldErrorKind::Param(p) if p.name == "map.origin.yaw"));
        let e = occupancy_shapes(usize::MAX, 2, 0.1, Pose2::default(), |_, _| true).unwrap_err();
        assert!(matches!(
            e.kind,
            WorldErrorKind::TooLarge {
                field: "map.cells",
                ..
            }
        ));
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
