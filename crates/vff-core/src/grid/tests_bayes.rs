//! The Bayesian update and the oracle: worked examples with the simulated sonar, and the
//! invariants of the log-odds.

use alloc::vec::Vec;

use super::bayes::cv_of;
use super::*;
use crate::sonar::{SimRng, SonarModel};
use crate::world::{Obstacle, Shape, World};

const POST: f64 = 0.075;

/// A 10 m x 10 m grid of 0.1 m cells from (-5, -2) with the update `update`.
fn grid(update: GridUpdate) -> CertaintyGrid {
    CertaintyGrid::new(GridConfig {
        origin: Vec2::new(-5.0, -2.0),
        width: 100,
        height: 100,
        update,
        ..GridConfig::default()
    })
    .unwrap()
}

fn bayes() -> CertaintyGrid {
    grid(GridUpdate::Bayes(BayesUpdate::default()))
}

fn cone() -> CertaintyGrid {
    grid(GridUpdate::Cone(ConeUpdate::default()))
}

fn posts(centres: &[Vec2]) -> World {
    World::new(
        centres
            .iter()
            .map(|&c| Obstacle::fixed(Shape::circle(c, POST).unwrap()))
            .collect(),
    )
    .unwrap()
}

/// Readings of the default (acoustic) sonar from each pose, at each bearing offset about the
/// direction to `look_at`, one second apart (so each pose is a viewpoint of its own).
fn scan(g: &mut CertaintyGrid, world: &World, poses: &[Vec2], look_at: Vec2, offsets: &[f64]) {
    let sonar = SonarModel::default();
    let mut rng = SimRng::new(1);
    let mut t = 0.0;
    for &p in poses {
        let d = look_at - p;
        let centre = libm::atan2(d.y, d.x);
        for &o in offsets {
            let bearing = centre + o;
            let r = sonar.measure(world, p, bearing, t, &mut rng);
            g.update_reading(p, bearing, r, sonar.max_range, t);
            t += 1.0;
        }
    }
}

/// The largest CV within `radius` m of `p`.
fn max_cv_near(g: &CertaintyGrid, p: Vec2, radius: f64) -> u8 {
    let mut best = 0;
    for iy in 0..g.height() {
        for ix in 0..g.width() {
            if (g.cell_center(ix, iy) - p).norm() <= radius {
                best = best.max(g.cv(ix, iy));
            }
        }
    }
    best
}

/// Two posts 0.5 m apart seen from 2 m away and on the way toward them (to 0.4 m), from poses
/// across a metre: the cone update closes the gap between them (its echoes land on the axis,
/// between the posts), the Bayesian update keeps the gap free and marks both posts.
#[test]
fn two_posts_half_a_metre_apart_leave_the_gap_open() {
    let a = Vec2::new(-0.25, 2.0);
    let b = Vec2::new(0.25, 2.0);
    let world = posts(&[a, b]);
    let poses: Vec<Vec2> = (0..=8)
        .flat_map(|j| (-5..=5).map(move |k| Vec2::new(0.1 * f64::from(k), 0.2 * f64::from(j))))
        .collect();
    let offsets = [-0.47, -0.2, 0.0, 0.2, 0.47];
    let gap = Vec2::new(0.0, 2.0 - POST);
    let mut c = cone();
    scan(&mut c, &world, &poses, Vec2::new(0.0, 2.0), &offsets);
    let mut g = bayes();
    scan(&mut g, &world, &poses, Vec2::new(0.0, 2.0), &offsets);
    // The gap's cells: between the posts' facing sides, more than a post's radius from each.
    // The cells free of both posts: the two between x = -0.1 and 0.1 m at the posts' row.
    let in_gap = max_cv_near(&g, gap, 0.08);
    let cone_gap = max_cv_near(&c, gap, 0.08);
    assert!(
        cone_gap >= 3,
        "the cone update closes the gap (CV {cone_gap})"
    );
    assert_eq!(in_gap, 0, "the Bayesian update keeps the gap open");
    for post in [a, b] {
        assert!(
            max_cv_near(&g, post, POST + 0.1) >= 3,
            "the post at {post:?} is on the map"
        );
    }
}

/// A wall across the view, seen at normal incidence from poses that approach it, becomes a
/// line of occupied cells at its range and nothing in front of it.
#[test]
fn a_wall_at_normal_incidence_is_a_line_of_cells() {
    let wall = World::new(alloc::vec![Obstacle::fixed(
        Shape::segment(Vec2::new(-3.0, 2.0), Vec2::new(3.0, 2.0)).unwrap()
    )])
    .unwrap();
    let mut g = bayes();
    let poses: Vec<Vec2> = (0..=5)
        .flat_map(|j| (-5..=5).map(move |k| Vec2::new(0.2 * f64::from(k), 0.15 * f64::from(j))))
        .collect();
    let sonar = SonarModel::default();
    let mut rng = SimRng::new(3);
    for (k, &p) in poses.iter().enumerate() {
        let bearing = core::f64::consts::FRAC_PI_2;
        let r = sonar.measure(&wall, p, bearing, k as f64, &mut rng);
        assert!(r.is_some_and(|r| (r - (2.0 - p.y)).abs() < 0.02), "{r:?}");
        g.update_reading(p, bearing, r, sonar.max_range, k as f64);
    }
    let mut occupied_rows = Vec::new();
    let mut columns = Vec::new();
    for iy in 0..g.height() {
        for ix in 0..g.width() {
            if g.cv(ix, iy) > 0 {
                occupied_rows.push(iy);
                columns.push(ix);
            }
        }
    }
    // The wall's face at y = 2 is the edge between two rows; either may hold it.
    let row_of_wall = g.world_to_cell(Vec2::new(0.0, 1.99)).unwrap().1;
    assert!(!occupied_rows.is_empty());
    assert!(
        occupied_rows.iter().all(|&r| r.abs_diff(row_of_wall) <= 1),
        "every occupied cell lies on the wall's row: {occupied_rows:?} vs {row_of_wall}"
    );
    // It spans at least the poses' width (2 m, 20 cells) along the wall.
    let span = columns.iter().max().unwrap() - columns.iter().min().unwrap();
    assert!(span >= 20, "span {span}");
    // The cells in front of the wall are known free.
    let (ix, iy) = g.world_to_cell(Vec2::new(0.05, 1.0)).unwrap();
    assert!(g.probability(ix, iy).unwrap() < 0.2);
}

/// A phantom: echoes of a post off the axis, taken from a row of viewpoints along the axis,
/// put their evidence on the axis cell too; later cones from other places that pass it
/// without an echo clear it.
#[test]
fn a_phantom_placed_by_echoes_is_removed_by_later_free_cones() {
    let mut g = bayes();
    let up = core::f64::consts::FRAC_PI_2;
    let phantom = Vec2::new(0.0, 1.5);
    for k in 0..4 {
        let o = Vec2::new(0.0, -0.15 * f64::from(k));
        g.update_reading(o, up, Some(1.5 - o.y), 6.0, 2.0 * f64::from(k));
    }
    let (px, py) = g.world_to_cell(phantom).unwrap();
    let placed = g.probability(px, py).unwrap();
    assert!(
        placed > 0.15,
        "the echoes raise the axis cell above the prior: p = {placed}"
    );
    // Later readings from other poses see through it.
    for (k, x) in [-0.6, -0.3, 0.3, 0.6].into_iter().enumerate() {
        let p = Vec2::new(x, 0.0);
        let d = phantom - p;
        g.update_reading(p, libm::atan2(d.y, d.x), None, 6.0, 10.0 + 2.0 * k as f64);
    }
    assert_eq!(g.cv(px, py), 0, "the phantom is gone");
    assert!(g.probability(px, py).unwrap() < 0.05);
}

/// One echo over an arc of unknown cells claims none of them strongly: the arc's cells stay
/// below the governor's default threshold (CV 3).
#[test]
fn one_echo_over_unknown_cells_claims_no_cell_strongly() {
    let mut g = bayes();
    g.update_reading(Vec2::new(0.0, 0.0), 0.3, Some(3.0), 6.0, 0.0);
    assert!(
        g.cells().iter().all(|&c| c < 3),
        "max {:?}",
        g.cells().iter().max()
    );
}

/// Readings from one viewpoint are not independent: repeating a reading from the same place
/// within a second changes nothing; from a new viewpoint it adds evidence.
#[test]
fn one_viewpoint_counts_once() {
    let mut g = bayes();
    let o = Vec2::new(0.0, 0.0);
    g.update_reading(o, 0.0, Some(2.0), 6.0, 0.0);
    let once = g.logodds().unwrap().to_vec();
    g.update_reading(o, 0.0, Some(2.0), 6.0, 0.5);
    g.update_reading(o, 0.0, Some(2.0), 6.0, 0.9);
    assert!(
        g.logodds().unwrap() == once.as_slice(),
        "the same viewpoint added evidence"
    );
    // A second later: a new viewpoint.
    g.update_reading(o, 0.0, Some(2.0), 6.0, 1.5);
    assert!(g.logodds().unwrap() != once.as_slice());
    // Moved by a cell: a new viewpoint too.
    let before = g.logodds().unwrap().to_vec();
    g.update_reading(Vec2::new(0.0, 0.1), 0.0, Some(2.0), 6.0, 1.6);
    assert!(g.logodds().unwrap() != before.as_slice());
}

/// Free evidence reaches only as far as a small reflector would answer: `clear_range`
/// times the beam gain.
#[test]
fn free_evidence_stops_where_a_small_reflector_would_not_answer() {
    let mut g = grid(GridUpdate::Bayes(BayesUpdate {
        clear_range: 2.0,
        ..BayesUpdate::default()
    }));
    g.update_reading(Vec2::new(0.05, 0.05), 0.0, None, 6.0, 0.0);
    let at = |g: &CertaintyGrid, x: f64, y: f64| {
        let (ix, iy) = g.world_to_cell(Vec2::new(x, y)).unwrap();
        g.is_unknown(ix, iy).unwrap()
    };
    assert!(!at(&g, 1.85, 0.05), "on the axis within 2 m: known");
    assert!(at(&g, 2.25, 0.05), "on the axis past 2 m: unknown");
    // At 25 degrees off the axis the gain is about 0.56: reach about 1.1 m.
    let (s, c) = libm::sincos(25f64.to_radians());
    assert!(!at(&g, 0.05 + 0.9 * c, 0.05 + 0.9 * s));
    assert!(at(&g, 0.05 + 1.4 * c, 0.05 + 1.4 * s));
}

/// Unknown is not free: cells no reading reached are unknown, cells a reading crossed are
/// not; without evidence (the cone update) the grid cannot say.
#[test]
fn unknown_cells_read_as_unknown() {
    let mut g = bayes();
    assert_eq!(g.unknown_count(), Some(100 * 100));
    let (ix, iy) = g.world_to_cell(Vec2::new(1.0, 0.05)).unwrap();
    assert_eq!(g.is_unknown(ix, iy), Some(true));
    assert!(
        (g.probability(ix, iy).unwrap() - BayesUpdate::default().prior).abs() < 1e-6,
        "the prior"
    );
    g.update_reading(Vec2::new(0.05, 0.05), 0.0, Some(3.0), 6.0, 0.0);
    assert_eq!(g.is_unknown(ix, iy), Some(false));
    assert!(g.unknown_count().unwrap() < 100 * 100);
    let c = cone();
    assert_eq!(c.is_unknown(ix, iy), None);
    assert_eq!(c.logodds(), None);
    g.clear();
    assert_eq!(g.unknown_count(), Some(100 * 100));
}

/// The log-odds stay finite and within their clamps over a million updates, and every CV
/// is the mapping of its cell's log-odds.
#[test]
fn logodds_stay_finite_and_bounded_over_a_million_updates() {
    let mut g = CertaintyGrid::new(GridConfig {
        origin: Vec2::new(-0.5, -0.5),
        width: 10,
        height: 10,
        update: GridUpdate::Bayes(BayesUpdate::default()),
        ..GridConfig::default()
    })
    .unwrap();
    let mut rng = SimRng::new(7);
    let b = BayesUpdate::default();
    for k in 0..1_000_000u32 {
        let o = Vec2::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5);
        let bearing = 6.3 * rng.next_f64();
        let r = match k % 3 {
            0 => None,
            _ => Some(0.8 * rng.next_f64()),
        };
        g.update_reading(o, bearing, r, 1.0, 0.01 * f64::from(k));
    }
    let l = g.logodds().unwrap();
    assert!(
        l.iter()
            .all(|&x| x.is_finite() && x >= b.logodds_min && x <= b.logodds_max)
    );
    for (&x, &c) in l.iter().zip(g.cells()) {
        assert_eq!(c, cv_of(x, b.logodds_max, 15));
    }
}

/// The CV is monotone in the probability, 0 at or below 1/2 and `occupied_cv` at the clamp.
#[test]
fn cv_is_monotone_in_the_probability() {
    for occupied in [1u8, 6, 15] {
        let mut last = 0;
        for k in -400..=350 {
            let l = 0.01 * k as f32;
            let c = cv_of(l, 3.5, occupied);
            assert!(c >= last);
            if l <= 0.0 {
                assert_eq!(c, 0);
            }
            last = c;
        }
        assert_eq!(last, occupied);
    }
}

/// The oracle writes the truth into the reading's cone only: occupied cells at
/// `occupied_cv`, free ones at 0, nothing outside the cone or past the range; the readings
/// themselves leave the grid alone.
#[test]
fn the_oracle_writes_the_truth_inside_the_cone_only() {
    let mut g = CertaintyGrid::new(GridConfig {
        origin: Vec2::new(-5.0, -2.0),
        width: 100,
        height: 100,
        source: GridSource::Truth {
            half_angle: 27.5f64.to_radians(),
        },
        occupied_cv: 6,
        ..GridConfig::default()
    })
    .unwrap();
    let post = Vec2::new(0.0, 2.0);
    let before = g.revision();
    g.update_reading(
        Vec2::zeros(),
        core::f64::consts::FRAC_PI_2,
        Some(1.9),
        6.0,
        0.0,
    );
    assert_eq!(g.revision(), before, "the sensor's evidence is not applied");
    let truth = |_: usize, _: usize, c: Vec2| (c - post).norm() <= POST + 0.05;
    g.write_truth(
        Vec2::zeros(),
        core::f64::consts::FRAC_PI_2,
        Some(1.93),
        6.0,
        truth,
    );
    let (ix, iy) = g.world_to_cell(Vec2::new(0.0, 1.95)).unwrap();
    assert_eq!(g.cv(ix, iy), 6, "the post's facing cell");
    let (fx, fy) = g.world_to_cell(Vec2::new(0.0, 1.0)).unwrap();
    assert_eq!((g.cv(fx, fy), g.is_unknown(fx, fy)), (0, Some(false)));
    // Beyond the echo and outside the cone: untouched.
    let (bx, by) = g.world_to_cell(Vec2::new(0.0, 2.1)).unwrap();
    assert_eq!(g.is_unknown(bx, by), Some(true));
    let (sx, sy) = g.world_to_cell(Vec2::new(1.5, 0.5)).unwrap();
    assert_eq!(g.is_unknown(sx, sy), Some(true));
    // Under the sensor source the oracle does nothing.
    let mut s = bayes();
    s.write_truth(Vec2::zeros(), 0.0, Some(1.0), 6.0, |_, _, _| true);
    assert_eq!(s.occupied_count(), 0);
}

/// Bad parameters of the Bayesian update are named.
#[test]
fn bad_bayes_parameters_are_named() {
    let bad = |b: BayesUpdate| {
        CertaintyGrid::new(GridConfig {
            update: GridUpdate::Bayes(b),
            ..GridConfig::default()
        })
        .unwrap_err()
        .name
    };
    let d = BayesUpdate::default();
    assert_eq!(bad(BayesUpdate { p_detect: 1.0, ..d }), "grid.p_detect");
    assert_eq!(bad(BayesUpdate { p_false: 0.0, ..d }), "grid.p_false");
    assert_eq!(bad(BayesUpdate { prior: 1.0, ..d }), "grid.prior");
    assert_eq!(
        bad(BayesUpdate {
            clear_range: f64::NAN,
            ..d
        }),
        "grid.clear_range"
    );
    assert_eq!(
        bad(BayesUpdate {
            logodds_min: -1.0,
            ..d
        }),
        "grid.logodds_min"
    );
    assert_eq!(
        bad(BayesUpdate {
            logodds_max: f32::INFINITY,
            ..d
        }),
        "grid.logodds_max"
    );
    assert_eq!(
        bad(BayesUpdate {
            half_angle: 2.0,
            ..d
        }),
        "grid.update.half_angle"
    );
    let e = CertaintyGrid::new(GridConfig {
        occupied_cv: 16,
        ..GridConfig::default()
    })
    .unwrap_err();
    assert_eq!(e.name, "grid.occupied_cv");
}

#[test]
fn zz_debug_wall() {
    extern crate std;
    let mut g = bayes();
    for j in 0..=5 {
        for k in -5..=5 {
            let p = Vec2::new(0.2 * f64::from(k), 0.15 * f64::from(j));
            g.update_reading(
                p,
                core::f64::consts::FRAC_PI_2,
                Some(2.0 - p.y),
                6.0,
                (j * 20 + k + 10) as f64,
            );
        }
        let mut best = (0.0, 0, 0);
        for iy in 0..g.height() {
            for ix in 0..g.width() {
                let pr = g.probability(ix, iy).unwrap();
                if pr > best.0 {
                    best = (pr, ix, iy);
                }
            }
        }
        let c = g.cell_center(best.1, best.2);
        std::println!("{j}: best {:.3} at {:.2},{:.2}", best.0, c.x, c.y);
    }
}

/// A post seen by the sonar from three poses 0.3 m apart, each reading aimed 15 degrees off
/// it: the arcs meet at the post, and with triangulation the most likely cell lies within
/// one cell of the post's facing side; without it the echoes stay spread over their arcs.
#[test]
fn a_post_is_triangulated_within_one_cell_from_three_poses() {
    let post = Vec2::new(0.3, 2.0);
    let world = posts(&[post]);
    let sonar = SonarModel::default();
    let run = |triangulation: Option<Triangulation>| {
        let mut g = grid(GridUpdate::Bayes(BayesUpdate {
            triangulation,
            ..BayesUpdate::default()
        }));
        let mut rng = SimRng::new(5);
        for (k, x) in [-0.3, 0.0, 0.3].into_iter().enumerate() {
            let p = Vec2::new(x, 0.0);
            let d = post - p;
            let bearing = libm::atan2(d.y, d.x) + 15f64.to_radians();
            let t = 2.0 * k as f64;
            let r = sonar.measure(&world, p, bearing, t, &mut rng);
            assert!(r.is_some(), "the post answers from {p:?}");
            g.update_reading(p, bearing, r, sonar.max_range, t);
        }
        // The most likely cell.
        let mut best = (f32::NEG_INFINITY, Vec2::zeros());
        let l = g.logodds().unwrap();
        for iy in 0..g.height() {
            for ix in 0..g.width() {
                let v = l[iy * g.width() + ix];
                if v > best.0 {
                    best = (v, g.cell_center(ix, iy));
                }
            }
        }
        let (ix, iy) = g.world_to_cell(best.1).unwrap();
        (best.1, g.probability(ix, iy).unwrap())
    };
    let (at, p) = run(Some(Triangulation::default()));
    let facing = post - Vec2::new(0.0, POST);
    assert!(
        (at - facing).norm() <= 0.1 * core::f64::consts::SQRT_2 + 1e-9,
        "the triangulated cell {at:?} is within a cell of the post's face {facing:?}"
    );
    assert!(p > 0.5, "and more likely occupied than not: {p}");
    let (_, p_arcs) = run(None);
    assert!(
        p_arcs < p,
        "the arcs alone claim less: {p_arcs} against {p}"
    );
}
