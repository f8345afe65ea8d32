//! Occupancy grids (ROS maps) as worlds of merged boxes.

use alloc::vec::Vec;

use super::error::{WorldError, WorldErrorKind, err};
use super::shape::{Shape, coord, size};
use super::{Obstacle, World};
use crate::error::finite;
use crate::math::{Pose2, Vec2};

/// The most cells [`World::from_occupancy`] accepts (2^28).
pub const MAX_OCCUPANCY_CELLS: usize = 1 << 28;

/// The most boxes [`occupancy_shapes`] makes of one grid (2^18): a map whose occupied
/// cells cannot be merged (a checkerboard) would otherwise become one obstacle per cell,
/// gigabytes of world and picture.
pub const MAX_OCCUPANCY_BOXES: usize = 1 << 18;

impl World {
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
    use crate::world::test_support::{close, v};
    use core::f64::consts::FRAC_PI_2;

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
}
