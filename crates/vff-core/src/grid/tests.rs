//! The grid's tests: the DDA, each update rule, decay, and property tests.

use super::*;

#[test]
fn the_revision_changes_whenever_the_cells_may_have() {
    let mut g = CertaintyGrid::new(GridConfig {
        decay: Some(Decay {
            amount: 1,
            interval: 1.0,
        }),
        ..GridConfig::default()
    })
    .unwrap();
    let mut seen = (g.revision(), g.cells().to_vec());
    let mut changed = |g: &CertaintyGrid, must: bool| {
        let now = (g.revision(), g.cells().to_vec());
        if now.1 != seen.1 {
            assert_ne!(now.0, seen.0, "the cells changed under the same revision");
        }
        assert_eq!(now.0 != seen.0, must);
        seen = now;
    };
    g.update_ray(Vec2::new(0.0, 0.0), 0.3, Some(1.0), 2.0);
    changed(&g, true);
    let _ = (g.cv(0, 0), g.occupied_count(), g.cells().len());
    changed(&g, false);
    // Readings that change nothing leave it alone.
    g.update_ray(Vec2::new(0.0, 0.0), 0.3, Some(f64::NAN), 2.0);
    changed(&g, false);
    g.set_cv(3, 4, 2);
    changed(&g, true);
    g.apply_decay(0.0);
    changed(&g, false);
    g.apply_decay(2.5);
    changed(&g, true);
    g.clear();
    changed(&g, true);
}
use alloc::vec::Vec;
use core::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, SQRT_2};
use proptest::prelude::*;

/// A 10 x 10 grid of 1 m cells from the world origin: cell (i, j) is [i, i+1) x [j, j+1).
fn unit_grid() -> CertaintyGrid {
    CertaintyGrid::new(GridConfig {
        cell_size: 1.0,
        width: 10,
        height: 10,
        origin: Vec2::zeros(),
        ..GridConfig::default()
    })
    .unwrap()
}

fn filled(cv: u8) -> CertaintyGrid {
    let mut g = unit_grid();
    for iy in 0..10 {
        for ix in 0..10 {
            g.set_cv(ix, iy, cv);
        }
    }
    g
}

fn visited(g: &CertaintyGrid, start: Vec2, bearing: f64, length: f64) -> Vec<(usize, usize)> {
    g.ray_cells(start, bearing, length)
        .map(|c| (c.ix, c.iy))
        .collect()
}

/// Cells whose CV differs from `base`, with their CV.
fn changed(g: &CertaintyGrid, base: u8) -> Vec<(usize, usize, u8)> {
    let mut out = Vec::new();
    for iy in 0..g.height() {
        for ix in 0..g.width() {
            if g.cv(ix, iy) != base {
                out.push((ix, iy, g.cv(ix, iy)));
            }
        }
    }
    out
}

/// The cells of a 20 x 20 unit grid that the segment from `(sx, sy)` along `bearing`
/// for `length` crosses through their inside, at least `MARGIN` from every edge and
/// for more than `MARGIN` of its length: the cells a traversal must visit (a ray that
/// only grazes a cell within its corner tolerance may skip it).
fn crossed_cells(sx: f64, sy: f64, bearing: f64, length: f64) -> Vec<(usize, usize)> {
    const MARGIN: f64 = 1e-6;
    let (s, c) = crate::math::sin_cos(bearing);
    let mut out = Vec::new();
    for ix in 0..20usize {
        for iy in 0..20usize {
            let (mut t0, mut t1) = (0.0f64, length);
            let mut inside = true;
            for (g0, d, lo) in [(sx, c, ix as f64), (sy, s, iy as f64)] {
                let (lo, hi) = (lo + MARGIN, lo + 1.0 - MARGIN);
                if d == 0.0 {
                    inside &= g0 > lo && g0 < hi;
                } else {
                    let (a, b) = ((lo - g0) / d, (hi - g0) / d);
                    t0 = t0.max(a.min(b));
                    t1 = t1.min(a.max(b));
                }
            }
            if inside && t1 - t0 > MARGIN {
                out.push((ix, iy));
            }
        }
    }
    out
}

#[test]
fn default_config_is_the_published_setting() {
    let c = GridConfig::default();
    assert_eq!(
        (c.cell_size, c.cv_max, c.increment, c.decrement),
        (0.1, 15, 3, 1)
    );
    assert!(CertaintyGrid::new(c).is_ok());
}

#[test]
fn invalid_parameters_are_named() {
    let d = GridConfig::default();
    let name = |c: GridConfig| CertaintyGrid::new(c).unwrap_err().name;
    assert_eq!(
        name(GridConfig {
            cell_size: -0.1,
            ..d
        }),
        "grid.cell_size"
    );
    assert_eq!(
        name(GridConfig {
            cell_size: f64::NAN,
            ..d
        }),
        "grid.cell_size"
    );
    assert_eq!(name(GridConfig { width: 0, ..d }), "grid.width");
    assert_eq!(name(GridConfig { height: 0, ..d }), "grid.height");
    assert_eq!(
        name(GridConfig {
            width: 1 << 14,
            height: 1 << 13,
            ..d
        }),
        "grid.height"
    );
    assert_eq!(
        name(GridConfig {
            width: usize::MAX,
            height: usize::MAX,
            ..d
        }),
        "grid.width"
    );
    assert_eq!(
        name(GridConfig {
            origin: Vec2::new(f64::INFINITY, 0.0),
            ..d
        }),
        "grid.origin.x"
    );
    assert_eq!(
        name(GridConfig {
            cell_size: 1e308,
            ..d
        }),
        "grid.origin.x"
    );
    assert_eq!(name(GridConfig { cv_max: 0, ..d }), "grid.cv_max");
    assert_eq!(name(GridConfig { increment: 16, ..d }), "grid.increment");
    assert_eq!(name(GridConfig { increment: 0, ..d }), "grid.increment");
    assert_eq!(name(GridConfig { decrement: 16, ..d }), "grid.decrement");
    let cone = |h| Some(ConicalUpdate { half_angle: h });
    assert_eq!(
        name(GridConfig {
            conical: cone(0.0),
            ..d
        }),
        "grid.conical.half_angle"
    );
    assert_eq!(
        name(GridConfig {
            conical: cone(2.0),
            ..d
        }),
        "grid.conical.half_angle"
    );
    let decay = |amount, interval| Some(Decay { amount, interval });
    assert_eq!(
        name(GridConfig {
            decay: decay(0, 1.0),
            ..d
        }),
        "grid.decay.amount"
    );
    assert_eq!(
        name(GridConfig {
            decay: decay(1, 0.0),
            ..d
        }),
        "grid.decay.interval"
    );
}

#[test]
fn storage_is_row_major_from_the_lowest_row() {
    let mut g = unit_grid();
    g.set_cv(3, 0, 7);
    g.set_cv(2, 1, 9);
    assert_eq!(g.cells()[3], 7);
    assert_eq!(g.cells()[10 + 2], 9);
    assert_eq!(g.row(1)[2], 9);
    assert!(g.row(10).is_empty());
    // Row 1 is above row 0 in the world.
    assert!(g.cell_center(2, 1).y > g.cell_center(3, 0).y);
}

#[test]
fn world_to_cell_uses_half_open_cells_and_rejects_outside() {
    let g = unit_grid();
    assert_eq!(g.world_to_cell(Vec2::new(0.0, 0.0)), Some((0, 0)));
    assert_eq!(g.world_to_cell(Vec2::new(1.0, 2.999)), Some((1, 2)));
    assert_eq!(g.world_to_cell(Vec2::new(9.999, 9.999)), Some((9, 9)));
    assert_eq!(g.world_to_cell(Vec2::new(10.0, 5.0)), None);
    assert_eq!(g.world_to_cell(Vec2::new(-0.001, 5.0)), None);
    assert_eq!(g.world_to_cell(Vec2::new(f64::NAN, 5.0)), None);
    assert!(g.contains(Vec2::new(5.0, 5.0)));
    assert!(!g.contains(Vec2::new(5.0, 10.0)));
}

#[test]
fn cv_outside_is_zero_and_set_cv_clamps() {
    let mut g = unit_grid();
    g.set_cv(4, 4, 200);
    assert_eq!(g.cv(4, 4), 15);
    g.set_cv(40, 4, 5);
    assert_eq!(g.cv(40, 4), 0);
    assert_eq!(g.occupied_count(), 1);
    g.clear();
    assert_eq!(g.occupied_count(), 0);
}

#[test]
fn axis_ray_along_plus_x_decrements_in_front_and_increments_the_hit() {
    let mut g = filled(5);
    g.update_ray(Vec2::new(0.5, 0.5), 0.0, Some(3.0), 6.0);
    // End point (3.5, 0.5) lies in cell (3, 0).
    assert_eq!(changed(&g, 5), [(0, 0, 4), (1, 0, 4), (2, 0, 4), (3, 0, 8)]);
}

#[test]
fn axis_ray_along_minus_y_visits_one_column() {
    let mut g = filled(5);
    g.update_ray(Vec2::new(2.5, 7.5), -PI / 2.0, Some(4.0), 6.0);
    // End point (2.5, 3.5) lies in cell (2, 3).
    assert_eq!(
        changed(&g, 5),
        [(2, 3, 8), (2, 4, 4), (2, 5, 4), (2, 6, 4), (2, 7, 4)]
    );
}

#[test]
fn diagonal_ray_through_corners_steps_diagonally() {
    // From a cell centre at 45 degrees the axis passes exactly through every corner; the
    // tie-break steps diagonally and leaves the side cells, touched at a point, alone.
    let g = unit_grid();
    assert_eq!(
        visited(&g, Vec2::new(0.5, 0.5), FRAC_PI_4, 3.0 * SQRT_2),
        [(0, 0), (1, 1), (2, 2), (3, 3)]
    );
    assert_eq!(
        visited(&g, Vec2::new(5.5, 5.5), 3.0 * FRAC_PI_4, 2.0 * SQRT_2),
        [(5, 5), (4, 6), (3, 7)]
    );
    let mut g = filled(5);
    g.update_ray(Vec2::new(0.5, 0.5), FRAC_PI_4, Some(3.0 * SQRT_2), 6.0);
    assert_eq!(changed(&g, 5), [(0, 0, 4), (1, 1, 4), (2, 2, 4), (3, 3, 8)]);
}

#[test]
fn diagonal_ray_off_the_corners_is_a_staircase() {
    // From (0.25, 0.5) at 45 degrees: x = 1 at y = 1.25, y = 1 at x = 0.75, ...
    let g = unit_grid();
    assert_eq!(
        visited(&g, Vec2::new(0.25, 0.5), FRAC_PI_4, 2.0 * SQRT_2),
        // End point (2.25, 2.5).
        [(0, 0), (0, 1), (1, 1), (1, 2), (2, 2)]
    );
}

#[test]
fn steep_ray_visits_the_hand_computed_cells() {
    // From (0.2, 0.1) along (1, 3): y = 1, 2 at s = 0.3, 0.633; x = 1 at s = 0.8;
    // y = 3, 4, 5 at s = 0.967, 1.3, 1.633; the segment ends at s = 1.7, point (1.9, 5.2).
    let g = unit_grid();
    let bearing = libm::atan2(3.0, 1.0);
    let length = 1.7 * libm::sqrt(10.0);
    assert_eq!(
        visited(&g, Vec2::new(0.2, 0.1), bearing, length),
        [(0, 0), (0, 1), (0, 2), (1, 2), (1, 3), (1, 4), (1, 5)]
    );
    let last = g
        .ray_cells(Vec2::new(0.2, 0.1), bearing, length)
        .last()
        .unwrap();
    assert!(last.contains_end);
}

#[test]
fn ray_leaving_the_map_stops_at_the_edge() {
    // From (0.3, 2.6) along (2, -1): x = 1, 2, 3, 4, 5 at s = 0.35, 0.85, 1.35, 1.85, 2.35,
    // y = 2, 1, 0 at s = 0.6, 1.6, 2.6 (the last one leaves the map).
    let g = unit_grid();
    let bearing = libm::atan2(-1.0, 2.0);
    let cells: Vec<_> = g.ray_cells(Vec2::new(0.3, 2.6), bearing, 10.0).collect();
    let ij: Vec<_> = cells.iter().map(|c| (c.ix, c.iy)).collect();
    assert_eq!(
        ij,
        [
            (0, 2),
            (1, 2),
            (1, 1),
            (2, 1),
            (3, 1),
            (3, 0),
            (4, 0),
            (5, 0)
        ]
    );
    assert!(cells.iter().all(|c| !c.contains_end));
}

#[test]
fn ray_from_near_the_edge_with_the_echo_outside_only_clears() {
    let mut g = filled(5);
    g.update_ray(Vec2::new(9.95, 5.5), 0.0, Some(2.0), 6.0);
    assert_eq!(changed(&g, 5), [(9, 5, 4)]);
    // Near the left edge pointing out: the own cell only.
    let mut g = filled(5);
    g.update_ray(Vec2::new(0.01, 5.5), PI, Some(2.0), 6.0);
    assert_eq!(changed(&g, 5), [(0, 5, 4)]);
}

#[test]
fn ray_starting_outside_enters_the_map() {
    let g = unit_grid();
    let cells: Vec<_> = g.ray_cells(Vec2::new(-2.5, 0.5), 0.0, 5.0).collect();
    let ij: Vec<_> = cells.iter().map(|c| (c.ix, c.iy)).collect();
    assert_eq!(ij, [(0, 0), (1, 0), (2, 0)]);
    assert!(cells[2].contains_end);
    // Entering from above, going down.
    assert_eq!(
        visited(&g, Vec2::new(4.5, 12.0), -PI / 2.0, 3.5),
        [(4, 9), (4, 8)]
    );
    let mut g = filled(5);
    g.update_ray(Vec2::new(-2.5, 0.5), 0.0, Some(5.0), 6.0);
    assert_eq!(changed(&g, 5), [(0, 0, 4), (1, 0, 4), (2, 0, 8)]);
}

#[test]
fn a_ray_entering_on_a_cell_edge_starts_in_the_cell_it_goes_into() {
    let g = unit_grid();
    // From (-2, 3) just below the horizontal: it enters at (0, 3) exactly (3 - 2e-20
    // rounds to 3), on the edge between rows 2 and 3, and runs in row 2. `floor` would
    // start it in (0, 3), which it only touches along that edge.
    let cells = visited(&g, Vec2::new(-2.0, 3.0), -1e-20, 4.5);
    assert_eq!(cells, [(0, 2), (1, 2), (2, 2)]);
    // Just above the horizontal it runs in row 3.
    let cells = visited(&g, Vec2::new(-2.0, 3.0), 1e-20, 4.5);
    assert_eq!(cells, [(0, 3), (1, 3), (2, 3)]);
    // From above, just left of the vertical x = 4 (cos of this bearing is -9.4e-16; the
    // entry point 0.1 further on rounds to x = 4): column 3, not 4.
    let down_left = -PI / 2.0 - 1e-15;
    assert!(libm::cos(down_left) < 0.0);
    let cells = visited(&g, Vec2::new(4.0, 10.1), down_left, 2.6);
    assert_eq!(cells, [(3, 9), (3, 8), (3, 7)]);
    // From the right, entering on the map's edge x = 10: column 9.
    let cells = visited(&g, Vec2::new(12.0, 0.5), PI, 3.5);
    assert_eq!(cells, [(9, 0), (8, 0)]);
}

#[test]
fn ray_missing_the_map_or_with_bad_input_visits_nothing() {
    let g = unit_grid();
    assert!(visited(&g, Vec2::new(-1.0, -1.0), PI, 100.0).is_empty());
    assert!(visited(&g, Vec2::new(-1.0, 5.0), 0.0, 0.5).is_empty());
    // Along the map's top edge (y = 10 is outside).
    assert!(visited(&g, Vec2::new(-1.0, 10.0), 0.0, 20.0).is_empty());
    assert!(visited(&g, Vec2::new(1.0, 1.0), f64::NAN, 1.0).is_empty());
    assert!(visited(&g, Vec2::new(1.0, 1.0), 0.0, -1.0).is_empty());
    assert!(visited(&g, Vec2::new(f64::INFINITY, 1.0), 0.0, 1.0).is_empty());
    // A huge length is bounded by the map.
    assert_eq!(visited(&g, Vec2::new(0.5, 0.5), 0.0, 1e300).len(), 10);
    let mut g = filled(5);
    g.update_ray(Vec2::new(1.0, 1.0), 0.0, Some(f64::NAN), 6.0);
    g.update_ray(Vec2::new(1.0, 1.0), 0.0, Some(-1.0), 6.0);
    g.update_ray(Vec2::new(1.0, 1.0), 0.0, Some(1.0), f64::INFINITY);
    g.update_ray(Vec2::new(1.0, 1.0), 0.0, Some(1.0), 0.0);
    assert!(changed(&g, 5).is_empty());
}

#[test]
fn echo_in_the_own_cell_only_increments_it() {
    let mut g = filled(5);
    g.update_ray(Vec2::new(3.5, 3.5), 0.0, Some(0.2), 6.0);
    assert_eq!(changed(&g, 5), [(3, 3, 8)]);
}

#[test]
fn end_point_on_a_boundary_belongs_to_the_cell_beyond() {
    let g = unit_grid();
    let cells: Vec<_> = g.ray_cells(Vec2::new(0.5, 0.5), 0.0, 1.5).collect();
    assert_eq!(cells.len(), 3);
    assert_eq!((cells[2].ix, cells[2].contains_end), (2, true));
}

#[test]
fn repeated_echoes_saturate_at_cv_max() {
    let mut g = unit_grid();
    for _ in 0..10 {
        g.update_ray(Vec2::new(0.5, 0.5), 0.0, Some(3.0), 6.0);
    }
    assert_eq!(g.cv(3, 0), 15);
    assert_eq!(g.cv(2, 0), 0);
}

#[test]
fn repeated_clearing_saturates_at_zero() {
    let mut g = filled(2);
    for _ in 0..5 {
        g.update_ray(Vec2::new(0.5, 0.5), 0.0, None, 3.0);
    }
    assert_eq!(g.cv(0, 0), 0);
    assert_eq!(g.cv(3, 0), 0);
    assert_eq!(g.cv(4, 0), 2);
}

#[test]
fn no_echo_only_clears_up_to_max_range_including_the_last_cell() {
    let mut g = filled(5);
    g.update_ray(Vec2::new(0.5, 0.5), 0.0, None, 3.0);
    assert_eq!(changed(&g, 5), [(0, 0, 4), (1, 0, 4), (2, 0, 4), (3, 0, 4)]);
}

#[test]
fn range_beyond_max_range_is_treated_as_no_echo() {
    let mut a = filled(5);
    let mut b = filled(5);
    a.update_ray(Vec2::new(0.5, 0.5), 0.3, Some(7.0), 3.0);
    b.update_ray(Vec2::new(0.5, 0.5), 0.3, None, 3.0);
    assert_eq!(a.cells(), b.cells());
    let mut c = filled(5);
    c.update_ray(Vec2::new(0.5, 0.5), 0.3, Some(f64::INFINITY), 3.0);
    assert_eq!(c.cells(), b.cells());
}

#[test]
fn window_is_clipped_at_each_edge() {
    let g = unit_grid();
    let w = |x, y| g.window_bounds(Vec2::new(x, y), 5);
    let r = |ix0, iy0, ix1, iy1| Some(CellRect { ix0, iy0, ix1, iy1 });
    assert_eq!(w(5.5, 5.5), r(3, 3, 8, 8));
    assert_eq!(w(0.5, 5.5), r(0, 3, 3, 8)); // left
    assert_eq!(w(9.5, 5.5), r(7, 3, 10, 8)); // right
    assert_eq!(w(5.5, 0.5), r(3, 0, 8, 3)); // bottom
    assert_eq!(w(5.5, 9.5), r(3, 7, 8, 10)); // top
    assert_eq!(w(0.2, 9.9), r(0, 7, 3, 10)); // corner
    // Centre outside, window still overlapping.
    assert_eq!(w(-0.5, 5.5), r(0, 3, 2, 8));
    assert_eq!(w(-3.5, 5.5), None);
    assert_eq!(w(5.5, 12.5), None);
    assert_eq!(w(f64::NAN, 5.5), None);
    assert_eq!(g.window_bounds(Vec2::new(5.5, 5.5), 0), None);
    assert_eq!(g.window_bounds(Vec2::new(5.5, 5.5), 101), r(0, 0, 10, 10));
    assert_eq!(r(3, 3, 8, 8).unwrap().cell_count(), 25);
}

#[test]
fn decay_subtracts_once_per_elapsed_interval() {
    let mut g = CertaintyGrid::new(GridConfig {
        cell_size: 1.0,
        width: 4,
        height: 1,
        origin: Vec2::zeros(),
        decay: Some(Decay {
            amount: 2,
            interval: 1.0,
        }),
        ..GridConfig::default()
    })
    .unwrap();
    g.set_cv(0, 0, 7);
    g.set_cv(1, 0, 1);
    g.apply_decay(10.0); // starts the clock
    assert_eq!((g.cv(0, 0), g.cv(1, 0)), (7, 1));
    g.apply_decay(10.5);
    assert_eq!(g.cv(0, 0), 7);
    g.apply_decay(11.0);
    assert_eq!((g.cv(0, 0), g.cv(1, 0), g.cv(2, 0)), (5, 0, 0));
    g.apply_decay(13.2); // two intervals, the remainder carries over
    assert_eq!(g.cv(0, 0), 1);
    assert_eq!(g.last_decay_time(), Some(13.0));
    g.apply_decay(13.9);
    assert_eq!(g.cv(0, 0), 1);
    g.apply_decay(14.0);
    assert_eq!(g.cv(0, 0), 0);
}

#[test]
fn decay_without_config_or_with_time_going_back_changes_nothing() {
    let mut g = filled(5);
    g.apply_decay(0.0);
    g.apply_decay(100.0);
    assert!(changed(&g, 5).is_empty());
    let mut g = CertaintyGrid::new(GridConfig {
        decay: Some(Decay {
            amount: 1,
            interval: 1.0,
        }),
        ..GridConfig::default()
    })
    .unwrap();
    g.set_cv(0, 0, 5);
    g.apply_decay(5.0);
    g.apply_decay(2.0); // restarts the clock at 2
    g.apply_decay(f64::NAN);
    assert_eq!(g.cv(0, 0), 5);
    g.apply_decay(3.0);
    assert_eq!(g.cv(0, 0), 4);
}

fn cone_grid(half_angle_deg: f64) -> CertaintyGrid {
    let mut g = CertaintyGrid::new(GridConfig {
        cell_size: 1.0,
        width: 21,
        height: 21,
        origin: Vec2::zeros(),
        conical: Some(ConicalUpdate {
            half_angle: half_angle_deg.to_radians(),
        }),
        ..GridConfig::default()
    })
    .unwrap();
    for iy in 0..21 {
        for ix in 0..21 {
            g.set_cv(ix, iy, 5);
        }
    }
    g
}

#[test]
fn conical_update_marks_the_arc_and_clears_the_inside() {
    // Sensor at the centre of cell (10, 10), beam along +x, half-angle 30 degrees, echo
    // at 5 m. Cell offsets (i, j) from the sensor are integers; the arc holds the centres
    // with 4.5 <= |(i, j)| <= 5.5 and |atan(j / i)| <= 30 deg: (5, 0), (5, +-1), (5, +-2).
    // Inside (|(i, j)| < 4.5, in the cone): (0..=4, 0), (2..=4, +-1), (4, +-2).
    let mut g = cone_grid(30.0);
    g.update_ray(Vec2::new(10.5, 10.5), 0.0, Some(5.0), 6.0);
    let mut arc: Vec<_> = changed(&g, 5)
        .into_iter()
        .filter(|c| c.2 == 8)
        .map(|c| (c.0 as i64 - 10, c.1 as i64 - 10))
        .collect();
    arc.sort();
    assert_eq!(arc, [(5, -2), (5, -1), (5, 0), (5, 1), (5, 2)]);
    let mut inside: Vec<_> = changed(&g, 5)
        .into_iter()
        .filter(|c| c.2 == 4)
        .map(|c| (c.0 as i64 - 10, c.1 as i64 - 10))
        .collect();
    inside.sort();
    assert_eq!(
        inside,
        [
            (0, 0),
            (1, 0),
            (2, -1),
            (2, 0),
            (2, 1),
            (3, -1),
            (3, 0),
            (3, 1),
            (4, -2),
            (4, -1),
            (4, 0),
            (4, 1),
            (4, 2)
        ]
    );
    assert_eq!(changed(&g, 5).len(), 18);
}

#[test]
fn conical_no_echo_only_clears_the_cone() {
    let mut g = cone_grid(30.0);
    g.update_ray(Vec2::new(10.5, 10.5), PI, None, 2.0);
    // |(i, j)| <= 2 with i <= 0 and |j| <= 0.577 |i|: (0, 0), (-1, 0), (-2, 0).
    let mut cells: Vec<_> = changed(&g, 5)
        .into_iter()
        .map(|c| (c.0 as i64 - 10, c.1 as i64 - 10, c.2))
        .collect();
    cells.sort();
    assert_eq!(cells, [(-2, 0, 4), (-1, 0, 4), (0, 0, 4)]);
}

#[test]
fn narrow_cone_still_marks_the_echo_cell() {
    let mut g = cone_grid(0.5);
    g.update_ray(Vec2::new(10.2, 10.7), 0.3, Some(4.0), 6.0);
    let hit = g
        .world_to_cell(Vec2::new(10.2, 10.7) + crate::math::unit(0.3) * 4.0)
        .unwrap();
    assert_eq!(g.cv(hit.0, hit.1), 8);
}

#[test]
fn conical_update_near_the_map_edge_is_clipped() {
    let mut g = cone_grid(27.5);
    g.update_ray(Vec2::new(0.5, 20.5), FRAC_PI_4, Some(5.0), 6.0);
    g.update_ray(Vec2::new(-3.0, -3.0), FRAC_PI_4, Some(5.0), 6.0);
    g.update_ray(Vec2::new(-30.0, -30.0), PI, Some(5.0), 6.0);
    // The own cell is cleared; nothing else of the beam is in the map.
    assert_eq!(g.cv(0, 20), 4);
    assert!(g.occupied_count() > 0);
}

/// A 21 x 21 grid of 1 m cells, every CV `cv`, with the beam-aware cone update of
/// `half_angle_deg`.
fn beam_grid(half_angle_deg: f64, cv: u8) -> CertaintyGrid {
    let mut g = CertaintyGrid::new(GridConfig {
        cell_size: 1.0,
        width: 21,
        height: 21,
        origin: Vec2::zeros(),
        update: GridUpdate::Cone(ConeUpdate {
            half_angle: half_angle_deg.to_radians(),
        }),
        ..GridConfig::default()
    })
    .unwrap();
    for iy in 0..21 {
        for ix in 0..21 {
            g.set_cv(ix, iy, cv);
        }
    }
    g
}

/// The cells whose CV differs from `base`, as offsets from cell (10, 10), sorted.
fn changed_about_centre(g: &CertaintyGrid, base: u8) -> Vec<(i64, i64, u8)> {
    let mut cells: Vec<_> = changed(g, base)
        .into_iter()
        .map(|c| (c.0 as i64 - 10, c.1 as i64 - 10, c.2))
        .collect();
    cells.sort();
    cells
}

#[test]
fn cone_echo_weights_the_arc_by_the_beam() {
    // Sensor at the centre of cell (10, 10), beam along +x, half-angle 30 degrees, echo at
    // 5 m. The arc (4.5 <= d <= 5.5 in the cone) is (5, 0), (5, +-1) at 11.3 degrees and
    // (5, +-2) at 21.8 degrees: gain^2 = 1, 0.82, 0.48, so +3, +2 and +1.
    let mut g = beam_grid(30.0, 5);
    g.update_ray(Vec2::new(10.5, 10.5), 0.0, Some(5.0), 8.0);
    let arc: Vec<_> = changed_about_centre(&g, 5)
        .into_iter()
        .filter(|c| c.2 > 5)
        .collect();
    assert_eq!(
        arc,
        [(5, -2, 6), (5, -1, 7), (5, 0, 8), (5, 1, 7), (5, 2, 6)]
    );
}

#[test]
fn cone_echo_clears_the_inside_only_within_the_detection_range() {
    // Inside the cone before 4.5 m: (0..=4, 0), (2..=4, +-1) and (4, +-2). With an 8 m
    // reach all are within the detection range (at (4, 2), 26.6 degrees off the axis, a
    // reflector answers out to 8 * 0.58 = 4.65 m > 4.47 m).
    let inside = |max_range: f64| {
        let mut g = beam_grid(30.0, 5);
        g.update_ray(Vec2::new(10.5, 10.5), 0.0, Some(5.0), max_range);
        changed_about_centre(&g, 5)
            .into_iter()
            .filter(|c| c.2 < 5)
            .map(|c| (c.0, c.1))
            .collect::<Vec<_>>()
    };
    let near = [
        (0, 0),
        (1, 0),
        (2, -1),
        (2, 0),
        (2, 1),
        (3, -1),
        (3, 0),
        (3, 1),
        (4, -1),
        (4, 0),
        (4, 1),
    ];
    let mut all = near.to_vec();
    all.extend([(4, -2), (4, 2)]);
    all.sort();
    assert_eq!(inside(8.0), all);
    // With a 6 m reach a reflector at (4, 2) answers only out to 3.49 m: not known free.
    assert_eq!(inside(6.0), near);
}

#[test]
fn cone_echo_adds_evidence_off_the_axis_only_where_some_is() {
    // An empty grid but for (5, 1): the echo at 5 m raises the axis cell (5, 0) by the
    // full increment and (5, 1) by its weight; the empty arc cells stay empty.
    let mut g = beam_grid(30.0, 0);
    g.set_cv(15, 11, 4);
    g.update_ray(Vec2::new(10.5, 10.5), 0.0, Some(5.0), 8.0);
    assert_eq!(changed_about_centre(&g, 0), [(5, 0, 3), (5, 1, 6)]);
}

#[test]
fn cone_echo_off_the_cell_centres_still_marks_the_axis_cell() {
    // A cone narrower than a cell holds no cell centre on the arc but the axis cell's.
    let mut g = beam_grid(0.5, 0);
    g.update_ray(Vec2::new(10.2, 10.7), 0.3, Some(4.0), 6.0);
    let hit = g
        .world_to_cell(Vec2::new(10.2, 10.7) + crate::math::unit(0.3) * 4.0)
        .unwrap();
    assert_eq!(g.cv(hit.0, hit.1), 3);
    assert_eq!(g.occupied_count(), 1);
}

#[test]
fn cone_no_echo_clears_to_max_range_on_the_axis_and_half_of_it_at_the_edge() {
    // Half-angle 45 degrees, so the diagonal cells (k, k) lie on the -6 dB edge, where a
    // reflector answers out to 8 / 2 = 4 m: (2, 2) at 2.83 m is cleared, (3, 3) at
    // 4.24 m is not. On the axis (8, 0) at 8 m is cleared, (9, 0) is not.
    let mut g = beam_grid(45.0, 5);
    g.update_ray(Vec2::new(10.5, 10.5), 0.0, None, 8.0);
    let cv = |i: i64, j: i64| g.cv((10 + i) as usize, (10 + j) as usize);
    assert_eq!((cv(0, 0), cv(8, 0), cv(9, 0)), (4, 4, 5));
    assert_eq!((cv(1, 1), cv(2, 2), cv(3, 3)), (4, 4, 5));
    assert_eq!((cv(2, -2), cv(3, -3)), (4, 5));
    // Outside the cone and behind the sensor nothing changes.
    assert_eq!((cv(2, 3), cv(-1, 0), cv(0, 1)), (5, 5, 5));
    // Nothing is raised, and every lowered cell lies in the cone within the reach.
    for (i, j, v) in changed_about_centre(&g, 5) {
        assert_eq!(v, 4);
        let (x, y) = (i as f64, j as f64);
        assert!(i >= 0 && j.abs() <= i && x.hypot(y) <= 8.0, "({i}, {j})");
    }
}

#[test]
fn cone_update_near_the_map_edge_is_clipped_and_clears_the_own_cell() {
    let mut g = beam_grid(27.5, 5);
    // From the top-left corner cell pointing out of the map: only the own cell changes.
    g.update_ray(Vec2::new(0.5, 20.5), 3.0 * FRAC_PI_4, Some(5.0), 6.0);
    assert_eq!(changed(&g, 5), [(0, 20, 4)]);
    // From outside the map nothing is in reach.
    g.update_ray(Vec2::new(-30.0, -30.0), PI, Some(5.0), 6.0);
    assert_eq!(changed(&g, 5), [(0, 20, 4)]);
    // Near the right edge, the beam half out of the map: the arc at 3 m is clipped.
    let mut g = beam_grid(27.5, 5);
    g.update_ray(Vec2::new(18.5, 10.5), 0.0, Some(3.0), 6.0);
    assert!(changed(&g, 5).iter().all(|c| c.0 >= 18));
    assert_eq!(g.cv(20, 10), 4);
    // A sensor near its cell's far edge: the own cell's centre lies behind it, and the
    // cell is cleared anyway.
    let mut g = beam_grid(27.5, 5);
    g.update_ray(Vec2::new(10.95, 10.5), 0.0, Some(3.0), 6.0);
    assert_eq!(g.cv(10, 10), 4);
    assert_eq!(g.cv(13, 10), 8);
}

#[test]
fn cone_update_excludes_the_arc_and_checks_its_half_angle() {
    let d = GridConfig::default();
    let name = |c: GridConfig| CertaintyGrid::new(c).unwrap_err().name;
    let cone = |h| GridUpdate::Cone(ConeUpdate { half_angle: h });
    assert_eq!(d.update, GridUpdate::Axis);
    assert_eq!(
        name(GridConfig {
            update: cone(0.4),
            conical: Some(ConicalUpdate::default()),
            ..d
        }),
        "grid.conical"
    );
    for h in [0.0, -0.1, 1.6, f64::NAN] {
        assert_eq!(
            name(GridConfig {
                update: cone(h),
                ..d
            }),
            "grid.update.half_angle"
        );
    }
    assert!(
        CertaintyGrid::new(GridConfig {
            update: cone(FRAC_PI_2),
            ..d
        })
        .is_ok()
    );
}

proptest! {
    #[test]
    fn cell_center_maps_back_to_its_cell(
        ix in 0usize..37,
        iy in 0usize..23,
        cs in 0.01f64..2.0,
        ox in -100.0f64..100.0,
        oy in -100.0f64..100.0,
    ) {
        let g = CertaintyGrid::new(GridConfig {
            cell_size: cs, width: 37, height: 23, origin: Vec2::new(ox, oy),
            ..GridConfig::default()
        }).unwrap();
        prop_assert_eq!(g.world_to_cell(g.cell_center(ix, iy)), Some((ix, iy)));
    }

    #[test]
    fn any_point_maps_to_the_cell_containing_it(
        fx in 0.0f64..1.0,
        fy in 0.0f64..1.0,
        cs in 0.01f64..2.0,
        ox in -100.0f64..100.0,
        oy in -100.0f64..100.0,
    ) {
        let g = CertaintyGrid::new(GridConfig {
            cell_size: cs, width: 37, height: 23, origin: Vec2::new(ox, oy),
            ..GridConfig::default()
        }).unwrap();
        let p = Vec2::new(ox + fx * 37.0 * cs, oy + fy * 23.0 * cs);
        let (ix, iy) = g.world_to_cell(p).unwrap();
        let c = g.cell_center(ix, iy);
        let tol = 1e-9 * (1.0 + ox.abs().max(oy.abs()));
        prop_assert!((p.x - c.x).abs() <= 0.5 * cs + tol);
        prop_assert!((p.y - c.y).abs() <= 0.5 * cs + tol);
    }

    #[test]
    fn dda_visits_a_connected_chain_once_ending_at_the_hit_cell(
        sx in 0.0f64..20.0,
        sy in 0.0f64..20.0,
        bearing in -PI..PI,
        length in 0.0f64..30.0,
    ) {
        let g = CertaintyGrid::new(GridConfig {
            cell_size: 1.0, width: 20, height: 20, origin: Vec2::zeros(),
            ..GridConfig::default()
        }).unwrap();
        let start = Vec2::new(sx, sy);
        let cells: Vec<_> = g.ray_cells(start, bearing, length).collect();
        prop_assert!(!cells.is_empty());
        prop_assert_eq!(Some((cells[0].ix, cells[0].iy)), g.world_to_cell(start));
        for w in cells.windows(2) {
            let dx = w[1].ix as i64 - w[0].ix as i64;
            let dy = w[1].iy as i64 - w[0].iy as i64;
            prop_assert!(dx.abs() <= 1 && dy.abs() <= 1 && (dx, dy) != (0, 0));
        }
        let mut ij: Vec<_> = cells.iter().map(|c| (c.ix, c.iy)).collect();
        ij.sort();
        ij.dedup();
        prop_assert_eq!(ij.len(), cells.len());
        // Every cell the segment crosses is visited.
        for cell in crossed_cells(sx, sy, bearing, length) {
            prop_assert!(ij.binary_search(&cell).is_ok(), "crossed {:?} not visited", cell);
        }
        // Every visited cell's square meets the segment (1e-9 slack).
        let (s, c) = crate::math::sin_cos(bearing);
        for cell in &cells {
            let (lo_x, hi_x) = (cell.ix as f64 - 1e-9, cell.ix as f64 + 1.0 + 1e-9);
            let (lo_y, hi_y) = (cell.iy as f64 - 1e-9, cell.iy as f64 + 1.0 + 1e-9);
            let (mut t0, mut t1) = (0.0f64, length);
            for (g0, d, lo, hi) in [(sx, c, lo_x, hi_x), (sy, s, lo_y, hi_y)] {
                if d == 0.0 {
                    prop_assert!(g0 >= lo && g0 <= hi);
                } else {
                    let (a, b) = ((lo - g0) / d, (hi - g0) / d);
                    t0 = t0.max(a.min(b));
                    t1 = t1.min(a.max(b));
                }
            }
            prop_assert!(t0 <= t1 + 1e-9, "cell {:?} not on the segment", cell);
        }
        let end = start + Vec2::new(c, s) * length;
        let end_cell = g.world_to_cell(end);
        let last = cells[cells.len() - 1];
        prop_assert!(cells[..cells.len() - 1].iter().all(|c| !c.contains_end));
        let near_boundary = (end.x - libm::round(end.x)).abs() < 1e-6
            || (end.y - libm::round(end.y)).abs() < 1e-6;
        if let (Some(e), false) = (end_cell, near_boundary) {
            prop_assert!(last.contains_end);
            prop_assert_eq!((last.ix, last.iy), e);
        } else if end_cell.is_none() {
            prop_assert!(!last.contains_end);
        }
    }

    #[test]
    fn dda_from_anywhere_stays_in_the_map_and_on_the_segment(
        sx in -15.0f64..35.0,
        sy in -15.0f64..35.0,
        bearing in -PI..PI,
        length in 0.0f64..60.0,
    ) {
        let g = CertaintyGrid::new(GridConfig {
            cell_size: 1.0, width: 20, height: 20, origin: Vec2::zeros(),
            ..GridConfig::default()
        }).unwrap();
        let start = Vec2::new(sx, sy);
        let cells: Vec<_> = g.ray_cells(start, bearing, length).collect();
        prop_assert!(cells.len() < 40);
        let (s, c) = crate::math::sin_cos(bearing);
        for w in cells.windows(2) {
            let dx = w[1].ix as i64 - w[0].ix as i64;
            let dy = w[1].iy as i64 - w[0].iy as i64;
            prop_assert!(dx.abs() <= 1 && dy.abs() <= 1 && (dx, dy) != (0, 0));
        }
        // Every cell of the map the segment crosses is visited.
        let ij: Vec<_> = cells.iter().map(|c| (c.ix, c.iy)).collect();
        for cell in crossed_cells(sx, sy, bearing, length) {
            prop_assert!(ij.contains(&cell), "crossed {:?} not visited", cell);
        }
        for cell in &cells {
            prop_assert!(cell.ix < 20 && cell.iy < 20);
            // Distance from the cell centre to the segment is at most half a diagonal.
            let v = Vec2::new(cell.ix as f64 + 0.5 - sx, cell.iy as f64 + 0.5 - sy);
            let t = (v.x * c + v.y * s).clamp(0.0, length);
            let gap = (v - Vec2::new(c, s) * t).norm();
            prop_assert!(gap <= 0.5 * SQRT_2 + 1e-9, "cell {:?} is {} away", cell, gap);
        }
        // Starting inside, the first cell is the start's cell.
        if let Some(first) = g.world_to_cell(start) {
            prop_assert_eq!((cells[0].ix, cells[0].iy), first);
        }
    }
}
