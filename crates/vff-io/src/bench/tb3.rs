//! The `tb3` suite: the TurtleBot3 world map (`builtin:turtlebot3_world`, a real ROS
//! `map_server` map of the hexagonal arena with its nine pillars) with a fixed list of
//! start/target pairs spread over the free space, for a robot of radius 0.105 m (the
//! TurtleBot3 Burger's).
//!
//! Every pair starts on free space facing its target, and the straight line between them is
//! blocked by a pillar, so each run needs avoidance. Success: the
//! robot's centre within 0.3 m of the target (the usual tolerance of navigation benchmarks)
//! within 100 s, without touching the map's walls.

use std::sync::{Arc, OnceLock};

use vff_core::Vec2;
use vff_core::rosmap::OccupancyMap;
use vff_core::world::World;

use super::paths::{FreeGrid, RESOLUTION, path_length};
use super::suite::{Rules, SuiteWorld, base_scenario};
use crate::rosmap::builtin_map;

/// The map's name in scenarios: `world.map = "builtin:turtlebot3_world"`.
pub const MAP: &str = "builtin:turtlebot3_world";
/// The robot radius of the suite, m (TurtleBot3 Burger).
pub const ROBOT_RADIUS: f64 = 0.105;
/// Success: within this distance of the target, m.
pub const SUCCESS_RADIUS: f64 = 0.3;
/// The time limit, s.
pub const TIME_LIMIT: f64 = 100.0;

/// The start/target pairs `([x, y], [x, y])`, m. The pillars stand on a 1.1 m lattice
/// around the arena's centre (0, 0).
pub const PAIRS: [([f64; 2], [f64; 2]); 24] = [
    // Along the pillar rows and columns, end to end.
    ([-2.0, 0.0], [2.0, 0.0]),
    ([1.85, 1.1], [-1.85, 1.1]),
    ([-1.85, -1.1], [1.85, -1.1]),
    ([0.0, -2.2], [0.0, 2.2]),
    ([-1.1, 1.8], [-1.1, -1.8]),
    ([1.1, -1.8], [1.1, 1.8]),
    // Along the diagonals through the centre pillar.
    ([-1.6, -1.6], [1.6, 1.6]),
    ([1.6, -1.6], [-1.6, 1.6]),
    ([1.3, 1.7], [-1.3, -1.7]),
    ([-1.3, 1.7], [1.3, -1.7]),
    ([1.65, 0.55], [-1.65, -0.55]),
    ([-1.65, 0.55], [1.65, -0.55]),
    // Into the gaps between pillars, past one or two of them.
    ([2.0, 0.0], [-0.55, 0.0]),
    ([0.0, 2.1], [0.0, -0.55]),
    ([-1.85, 1.1], [0.55, 1.1]),
    ([0.0, -2.1], [0.0, 0.55]),
    ([-0.55, 0.55], [0.55, -0.55]),
    ([0.55, 0.55], [-0.55, -0.55]),
    ([0.55, -0.55], [-1.6, 1.6]),
    ([-0.55, -0.55], [1.65, 1.65]),
    // From the sides of the arena to the middle of its far walls, past a corner pillar.
    ([-2.0, 0.6], [0.0, 1.9]),
    ([2.0, -0.6], [0.0, -1.9]),
    ([0.0, -1.9], [-2.0, -0.6]),
    ([0.0, 1.9], [2.0, 0.6]),
];

/// The TurtleBot3 world map and its obstacles, built once.
pub fn map() -> Result<&'static (Arc<OccupancyMap>, World), String> {
    static MAP_WORLD: OnceLock<Result<(Arc<OccupancyMap>, World), String>> = OnceLock::new();
    MAP_WORLD
        .get_or_init(|| {
            let name = MAP.trim_start_matches(crate::rosmap::BUILTIN_MAP_PREFIX);
            let map = builtin_map(name)
                .ok_or_else(|| format!("{MAP} is not built in"))?
                .map_err(|e| e.to_string())?;
            let world = map.to_world(false).map_err(|e| format!("{MAP}: {e}"))?;
            Ok((Arc::new(map), world))
        })
        .as_ref()
        .map_err(Clone::clone)
}

/// The free space of the arena for the suite's robot, and its test.
fn free_space(world: &World) -> FreeGrid {
    FreeGrid::of_world(
        world,
        Vec2::new(-3.2, -3.2),
        Vec2::new(3.2, 3.2),
        RESOLUTION,
        ROBOT_RADIUS,
    )
}

/// Every pair as a suite world; the reference length is the shortest path through the free
/// space.
pub fn suite_worlds() -> Result<Vec<SuiteWorld>, String> {
    let (map, world) = map()?;
    let free = free_space(world);
    PAIRS
        .iter()
        .enumerate()
        .map(|(k, (a, b))| {
            let (start, goal) = (Vec2::new(a[0], a[1]), Vec2::new(b[0], b[1]));
            let path = free.shortest_path(start, goal).ok_or_else(|| {
                format!("tb3 pair {k}: no free path from {a:?} to {b:?} (a bug in the list)")
            })?;
            let d = goal - start;
            let mut s = base_scenario(
                format!("tb3-{k}"),
                format!(
                    "TurtleBot3 world, pair {k}: from ({}, {}) to ({}, {})",
                    a[0], a[1], b[0], b[1]
                ),
                [a[0], a[1], d.y.atan2(d.x)],
                ROBOT_RADIUS,
                *b,
                SUCCESS_RADIUS,
                TIME_LIMIT,
            );
            s.world.map = Some(MAP.to_owned());
            Ok(SuiteWorld {
                suite: "tb3",
                world: k.to_string(),
                scenario: s,
                map: Some(Arc::clone(map)),
                rules: Rules {
                    reference_length: path_length(&path),
                    reference_path: path.into(),
                    expected: None,
                },
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pair_is_on_free_space_with_its_straight_line_blocked() {
        let (_, world) = map().unwrap();
        let free = free_space(world);
        for (k, (a, b)) in PAIRS.iter().enumerate() {
            let (start, goal) = (Vec2::new(a[0], a[1]), Vec2::new(b[0], b[1]));
            for p in [start, goal] {
                let c = world.clearance(p, ROBOT_RADIUS, 0.0);
                assert!(c > 0.1, "pair {k}: {p:?} has clearance {c}");
            }
            let swept = (0..=200).any(|i| {
                let p = start + (goal - start) * (f64::from(i) / 200.0);
                world.clearance(p, ROBOT_RADIUS, 0.0) <= 0.0
            });
            assert!(swept, "pair {k}: the straight line is free");
            let path = free.shortest_path(start, goal).unwrap();
            let straight = (goal - start).norm();
            assert!(path_length(&path) > straight, "pair {k}");
        }
    }

    #[test]
    fn the_pairs_build_scenarios_on_the_builtin_map() {
        let worlds = suite_worlds().unwrap();
        assert!(worlds.len() >= 20);
        let w = &worlds[0];
        let setup = w.scenario.to_setup_with_map(w.map.as_deref()).unwrap();
        assert_eq!(setup.robot.radius, ROBOT_RADIUS);
        assert!(setup.world.len() > 50);
        assert_eq!(w.scenario.world.map.as_deref(), Some(MAP));
    }
}
