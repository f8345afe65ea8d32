//! The error of an invalid obstacle, shape, motion or occupancy grid.

use core::fmt;

use super::MAX_COORD;
use crate::error::ParamError;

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
///
/// [`World::new`]: super::World::new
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

pub(super) fn err(kind: WorldErrorKind) -> WorldError {
    WorldError::new(kind)
}
