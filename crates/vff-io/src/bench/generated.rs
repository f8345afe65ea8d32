//! The `generated` suite: worlds made on the fly by the method the BARN authors describe.
//!
//! A square grid of `size` x `size` cells of 0.15 m is filled at random (each cell occupied
//! with probability `fill`; the two side rows are walls), then smoothed `smooth` times: a
//! cell with more than four of its eight neighbours occupied becomes occupied, one with fewer
//! than two becomes free, and any other keeps its state (cells beyond the side walls count as
//! occupied). Every occupied cell is a cylinder of radius 0.075 m, as in BARN. Below the grid
//! two walls lead in from a closed end, and the robot starts in that lead-in, heading into
//! the grid, with the goal beyond the grid's far side. For the default `size = 30` this is
//! BARN's layout exactly: grid x from -4.5 to 0 m and y from 5.1 to 9.6 m, start (-2, 3)
//! heading +y, goal (-2, 13).
//!
//! Each world is checked solvable: a shortest-path search over the free space inflated by
//! `radius` (plus 2 cm, so a disc of that radius has room to spare) must reach the goal. A
//! world that fails the check is drawn again from the next random stream; world `k` of a
//! seed is the same whatever `count` is.

use core::fmt;
use core::str::FromStr;

use vff_core::Vec2;
use vff_core::scenario::{ObstacleKind, ObstacleSpec};
use vff_core::sonar::SimRng;

use super::barn::{CYLINDER_RADIUS, ROBOT_RADIUS, SUCCESS_RADIUS, TIME_LIMIT};
use super::paths::{FreeGrid, RESOLUTION, path_length};
use super::suite::{Rules, SuiteWorld, base_scenario};

/// Side of a grid cell, m (BARN's).
pub const CELL: f64 = 0.15;
/// The lead-in below the grid, m: the grid starts at this y.
pub const LEAD_IN: f64 = 5.1;
/// How far beyond the grid's far side the goal lies, m (BARN: 13 - 9.6).
pub const GOAL_BEYOND: f64 = 3.4;
/// Extra clearance the solvability check demands beyond the robot radius, m.
pub const CHECK_MARGIN: f64 = 0.02;
/// Draws tried for one world before the parameters are declared unsolvable.
pub const MAX_DRAWS: u32 = 1000;

/// Parameters of the generated suite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenParams {
    /// Cells per side of the grid, `5..=200`. Default 30 (BARN).
    pub size: usize,
    /// Initial fill probability, `[0, 0.9]`. Default 0.2.
    pub fill: f64,
    /// Smoothing passes, `0..=20`. Default 4.
    pub smooth: u32,
    /// Number of worlds, `1..=10000`. Default 50.
    pub count: usize,
    /// Seed of the worlds. Default 1.
    pub seed: u64,
    /// The robot radius the solvability check is made for, m, `(0, 1]`. Default 0.2.
    pub radius: f64,
}

impl Default for GenParams {
    fn default() -> Self {
        Self {
            size: 30,
            fill: 0.2,
            smooth: 4,
            count: 50,
            seed: 1,
            radius: ROBOT_RADIUS,
        }
    }
}

impl GenParams {
    /// Check every parameter; the error names it.
    pub fn validate(&self) -> Result<(), String> {
        let bad = |k: &str, v: String, want: &str| Err(format!("generated:{k}={v}: {want}"));
        if !(5..=200).contains(&self.size) {
            return bad(
                "size",
                self.size.to_string(),
                "expected an integer in 5..=200",
            );
        }
        if !(self.fill.is_finite() && (0.0..=0.9).contains(&self.fill)) {
            return bad(
                "fill",
                self.fill.to_string(),
                "expected a probability in [0, 0.9]",
            );
        }
        if self.smooth > 20 {
            return bad(
                "smooth",
                self.smooth.to_string(),
                "expected an integer in 0..=20",
            );
        }
        if !(1..=10_000).contains(&self.count) {
            return bad(
                "count",
                self.count.to_string(),
                "expected an integer in 1..=10000",
            );
        }
        if !(self.radius.is_finite() && self.radius > 0.0 && self.radius <= 1.0) {
            return bad(
                "radius",
                self.radius.to_string(),
                "expected a radius in (0, 1] m",
            );
        }
        Ok(())
    }
}

impl fmt::Display for GenParams {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "size={},fill={},smooth={},count={},seed={},radius={}",
            self.size, self.fill, self.smooth, self.count, self.seed, self.radius
        )
    }
}

impl FromStr for GenParams {
    type Err = String;

    /// `KEY=VALUE` pairs separated by commas: `size`, `fill`, `smooth`, `count`, `seed`,
    /// `radius`; the others keep their defaults.
    fn from_str(text: &str) -> Result<Self, String> {
        let mut p = GenParams::default();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let Some((k, v)) = item.split_once('=') else {
                return Err(format!(
                    "generated:{item}: expected KEY=VALUE (keys: size, fill, smooth, count, \
                     seed, radius)"
                ));
            };
            let (k, v) = (k.trim(), v.trim());
            let int = |v: &str| {
                v.parse::<u64>()
                    .map_err(|_| format!("generated:{k}={v}: expected a non-negative integer"))
            };
            let num = |v: &str| {
                v.parse::<f64>()
                    .map_err(|_| format!("generated:{k}={v}: expected a number"))
            };
            match k {
                "size" => p.size = usize::try_from(int(v)?).unwrap_or(usize::MAX),
                "fill" => p.fill = num(v)?,
                "smooth" => p.smooth = u32::try_from(int(v)?).unwrap_or(u32::MAX),
                "count" => p.count = usize::try_from(int(v)?).unwrap_or(usize::MAX),
                "seed" => p.seed = int(v)?,
                "radius" => p.radius = num(v)?,
                other => {
                    return Err(format!(
                        "generated: unknown parameter `{other}` (size, fill, smooth, count, \
                         seed, radius)"
                    ));
                }
            }
        }
        p.validate()?;
        Ok(p)
    }
}

/// A generated grid: `cells[r * size + c]`, row `r` along x (rows 0 and `size - 1` are the
/// side walls), column `c` along y (from the lead-in toward the goal).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CaGrid {
    /// Cells per side.
    pub size: usize,
    /// Occupancy, row-major.
    pub cells: Vec<bool>,
}

impl CaGrid {
    /// Whether cell `(r, c)` is occupied.
    pub fn get(&self, r: usize, c: usize) -> bool {
        self.cells[r * self.size + c]
    }

    /// Set cell `(r, c)`.
    pub fn set(&mut self, r: usize, c: usize, occupied: bool) {
        self.cells[r * self.size + c] = occupied;
    }

    /// The occupied neighbours of `(r, c)` among its eight; cells beyond the side rows
    /// count as occupied, cells beyond the grid's ends (along y) as free.
    fn neighbours(&self, r: usize, c: usize) -> u32 {
        let n = self.size as i64;
        let mut count = 0;
        for dr in -1i64..=1 {
            for dc in -1i64..=1 {
                if dr == 0 && dc == 0 {
                    continue;
                }
                let (rr, cc) = (r as i64 + dr, c as i64 + dc);
                let beyond_side = rr < 0 || rr >= n;
                if beyond_side || ((0..n).contains(&cc) && self.get(rr as usize, cc as usize)) {
                    count += 1;
                }
            }
        }
        count
    }
}

/// Fill and smooth one grid from `rng`.
pub fn cellular_automaton(size: usize, fill: f64, smooth: u32, rng: &mut SimRng) -> CaGrid {
    let mut g = CaGrid {
        size,
        cells: vec![false; size * size],
    };
    for r in 0..size {
        for c in 0..size {
            let wall = r == 0 || r == size - 1;
            let draw = rng.next_f64() < fill;
            g.set(r, c, wall || draw);
        }
    }
    for _ in 0..smooth {
        let mut next = g.clone();
        for r in 0..size {
            for c in 0..size {
                let k = g.neighbours(r, c);
                if k > 4 {
                    next.set(r, c, true);
                } else if k < 2 {
                    next.set(r, c, false);
                }
            }
        }
        g = next;
    }
    g
}

/// The geometry of a generated world of `size` cells per side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// Cells per side.
    pub size: usize,
}

impl Layout {
    /// x of row `r`'s cell centres, m (row `size - 1` at x = -0.075).
    pub fn x(&self, r: usize) -> f64 {
        -0.5 * CELL - CELL * (self.size - 1 - r) as f64
    }

    /// y of column `c`'s cell centres, m.
    pub fn y(&self, c: usize) -> f64 {
        LEAD_IN + (c as f64 + 0.5) * CELL
    }

    /// The start pose `[x, y, theta]`: in the lead-in, heading +y (BARN's (-2, 3) for 30).
    pub fn start(&self) -> [f64; 3] {
        [
            -(self.size as f64) / 15.0,
            3.0,
            core::f64::consts::FRAC_PI_2,
        ]
    }

    /// The goal, m.
    pub fn goal(&self) -> [f64; 2] {
        [
            self.start()[0],
            LEAD_IN + CELL * self.size as f64 + GOAL_BEYOND,
        ]
    }

    /// Every cylinder centre of a world with `grid` in it: the grid's occupied cells, the
    /// side walls down through the lead-in and the closed end, m.
    pub fn cylinders(&self, grid: &CaGrid) -> Vec<Vec2> {
        let n = self.size;
        let mut v = Vec::new();
        // The closed end and the lead-in walls, from y = 0.075 up to the grid.
        let lead_rows = (LEAD_IN / CELL).round() as usize;
        for r in 0..n {
            v.push(Vec2::new(self.x(r), 0.5 * CELL));
        }
        for k in 1..lead_rows {
            let y = (k as f64 + 0.5) * CELL;
            v.push(Vec2::new(self.x(0), y));
            v.push(Vec2::new(self.x(n - 1), y));
        }
        for r in 0..n {
            for c in 0..n {
                if grid.get(r, c) {
                    v.push(Vec2::new(self.x(r), self.y(c)));
                }
            }
        }
        v
    }

    /// Free space of a world with `grid` for a disc of `radius`, over the world and the goal.
    pub fn free_space(&self, grid: &CaGrid, radius: f64) -> FreeGrid {
        let min = Vec2::new(self.x(0) - 1.0, -0.5);
        let max = Vec2::new(1.0, self.goal()[1] + 1.0);
        let centres = self.cylinders(grid);
        FreeGrid::from_discs(min, max, RESOLUTION, &centres, radius + CYLINDER_RADIUS)
    }

    /// The reference path of a world with `grid` for a disc of `radius`, or `None` when the
    /// goal cannot be reached.
    pub fn solve(&self, grid: &CaGrid, radius: f64) -> Option<Vec<Vec2>> {
        let free = self.free_space(grid, radius + CHECK_MARGIN);
        let s = self.start();
        let g = self.goal();
        free.shortest_path(Vec2::new(s[0], s[1]), Vec2::new(g[0], g[1]))
    }
}

/// World `index` of the suite with parameters `p`: its grid and reference path.
pub fn generate(p: &GenParams, index: usize) -> Result<(CaGrid, Vec<Vec2>), String> {
    let layout = Layout { size: p.size };
    for draw in 0..MAX_DRAWS {
        let stream = p
            .seed
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add((index as u64) << 20)
            .wrapping_add(u64::from(draw));
        let mut rng = SimRng::new(stream);
        let grid = cellular_automaton(p.size, p.fill, p.smooth, &mut rng);
        if let Some(path) = layout.solve(&grid, p.radius) {
            return Ok((grid, path));
        }
    }
    Err(format!(
        "generated:{p}: world {index} is not solvable in {MAX_DRAWS} draws; lower `fill` or \
         `radius`"
    ))
}

/// The suite's worlds.
pub fn suite_worlds(p: &GenParams) -> Result<Vec<SuiteWorld>, String> {
    p.validate()?;
    let layout = Layout { size: p.size };
    (0..p.count)
        .map(|k| {
            let (grid, path) = generate(p, k)?;
            let cylinders = layout.cylinders(&grid);
            let mut s = base_scenario(
                format!("generated-{k}"),
                format!("generated world {k} ({}; {} cylinders)", p, cylinders.len()),
                layout.start(),
                ROBOT_RADIUS,
                layout.goal(),
                SUCCESS_RADIUS,
                TIME_LIMIT,
            );
            s.world.obstacles = cylinders
                .iter()
                .map(|c| {
                    let mut o = ObstacleSpec::new(ObstacleKind::Circle);
                    o.center = Some([c.x, c.y]);
                    o.radius = Some(CYLINDER_RADIUS);
                    o
                })
                .collect();
            Ok(SuiteWorld {
                suite: "generated",
                world: k.to_string(),
                scenario: s,
                map: None,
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
    fn the_default_layout_is_barns() {
        let l = Layout { size: 30 };
        assert!((l.x(0) + 4.425).abs() < 1e-12 && (l.x(29) + 0.075).abs() < 1e-12);
        assert!((l.y(0) - 5.175).abs() < 1e-12 && (l.y(29) - 9.525).abs() < 1e-12);
        assert_eq!(l.start(), [-2.0, 3.0, core::f64::consts::FRAC_PI_2]);
        assert!((l.goal()[1] - 13.0).abs() < 1e-12);
        // An empty grid still has BARN's walls: 30 + 2 x 33 lead-in + 2 x 30 side rows.
        let mut empty = CaGrid {
            size: 30,
            cells: vec![false; 900],
        };
        for c in 0..30 {
            empty.set(0, c, true);
            empty.set(29, c, true);
        }
        assert_eq!(l.cylinders(&empty).len(), 30 + 2 * 33 + 2 * 30);
    }

    #[test]
    fn smoothing_follows_the_neighbour_rule() {
        // A lone cell (0 neighbours) is cleared; a free cell with 5 occupied neighbours fills.
        let mut g = CaGrid {
            size: 7,
            cells: vec![false; 49],
        };
        g.set(3, 1, true);
        for (r, c) in [(2, 4), (2, 5), (3, 5), (4, 5), (4, 4)] {
            g.set(r, c, true);
        }
        assert_eq!(g.neighbours(3, 1), 0);
        assert_eq!(g.neighbours(3, 4), 5);
        // Beyond the side rows counts as occupied: a corner of row 0 sees 3 outside.
        assert_eq!(g.neighbours(0, 0), 3);
        let mut rng = SimRng::new(0);
        let walls_only = cellular_automaton(7, 0.0, 3, &mut rng);
        for c in 0..7 {
            assert!(walls_only.get(0, c) && walls_only.get(6, c));
            assert!(!walls_only.get(3, c));
        }
    }

    #[test]
    fn same_seed_same_world_and_other_seeds_differ() {
        let p = GenParams {
            count: 3,
            ..GenParams::default()
        };
        let a = generate(&p, 2).unwrap();
        let b = generate(&GenParams { count: 10, ..p }, 2).unwrap();
        assert_eq!(a, b, "world 2 does not depend on the count");
        let c = generate(&GenParams { seed: 2, ..p }, 2).unwrap();
        assert_ne!(a.0, c.0);
        assert_ne!(generate(&p, 1).unwrap().0, a.0);
    }

    #[test]
    fn every_generated_world_passes_its_check_and_its_path_is_clear() {
        let p = GenParams {
            count: 8,
            ..GenParams::default()
        };
        for w in suite_worlds(&p).unwrap() {
            let setup = w.scenario.to_setup().unwrap();
            let l = w.rules.reference_length;
            assert!(l > 10.0 && l < 20.0, "world {}: {l}", w.world);
            assert!(
                setup
                    .world
                    .clearance(setup.robot.start.position(), 0.2, 0.0)
                    > 0.0
            );
        }
    }

    #[test]
    fn a_world_with_its_passage_closed_is_rejected() {
        let l = Layout { size: 30 };
        let mut g = CaGrid {
            size: 30,
            cells: vec![false; 900],
        };
        for c in 0..30 {
            g.set(0, c, true);
            g.set(29, c, true);
        }
        assert!(l.solve(&g, 0.2).is_some(), "an empty grid is open");
        // A wall across the grid at column 10 with one gap of 4 free cells: 0.6 m between the
        // cylinders' surfaces, room for the 0.4 m disc and the check's margin.
        for r in 0..30 {
            g.set(r, 10, !(12..16).contains(&r));
        }
        assert!(l.solve(&g, 0.2).is_some(), "the gap is open");
        // Close the gap: no way through.
        for r in 12..16 {
            g.set(r, 10, true);
        }
        assert!(l.solve(&g, 0.2).is_none(), "the closed wall is rejected");
    }

    #[test]
    fn parameters_parse_and_bad_ones_are_named() {
        let p: GenParams = "count=5, seed=3,fill=0.3,smooth=2,size=20,radius=0.15"
            .parse()
            .unwrap();
        assert_eq!((p.count, p.seed, p.size, p.smooth), (5, 3, 20, 2));
        assert_eq!(p.to_string().parse::<GenParams>().unwrap(), p);
        let e = "fill=2".parse::<GenParams>().unwrap_err();
        assert!(e.contains("fill=2"), "{e}");
        assert!(
            "colour=red"
                .parse::<GenParams>()
                .unwrap_err()
                .contains("unknown parameter")
        );
        assert!(
            "count"
                .parse::<GenParams>()
                .unwrap_err()
                .contains("KEY=VALUE")
        );
    }
}
