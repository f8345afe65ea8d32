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

mod conv;
mod error;
mod obstacle;
mod occupancy;
mod prim;
mod query;
mod shape;
#[cfg(test)]
mod test_support;

pub use self::error::{WorldError, WorldErrorKind};
pub use self::obstacle::{Motion, Obstacle, PathMode};
pub use self::occupancy::{MAX_OCCUPANCY_BOXES, MAX_OCCUPANCY_CELLS, occupancy_shapes};
pub use self::query::{RayHit, SurfaceHit};
pub use self::shape::{Geometry, MAX_COORD, Shape};

use alloc::vec::Vec;
use core::ops::Range;

use parry2d_f64::bounding_volume::Aabb;
use parry2d_f64::partitioning::{Bvh, BvhBuildStrategy};

use self::conv::{PVec, to_bounds, to_parry};
use self::error::err;
use self::prim::Prim;
use crate::math::Vec2;

/// A moving obstacle: its primitives (a range of `World::moving`) and their AABB at t = 0.
#[derive(Clone, Debug)]
struct Mover {
    obstacle: usize,
    prims: Range<usize>,
    aabb: Aabb,
}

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
}

fn union_aabb(mut it: impl Iterator<Item = Aabb>) -> Aabb {
    let Some(first) = it.next() else {
        return Aabb::new(PVec::ZERO, PVec::ZERO);
    };
    it.fold(first, |a, b| {
        Aabb::new(a.mins.min(b.mins), a.maxs.max(b.maxs))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::test_support::{v, world_of};
    use alloc::vec;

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
}
