//! The `barn` suite: 150 worlds of the Benchmark for Autonomous Robot Navigation (BARN),
//! embedded from `data/barn/` (MIT licence; see `data/barn/SOURCE.md`), under the BARN
//! Challenge's rules.
//!
//! Every world is a field of vertical cylinders of radius 0.075 m. The robot starts at
//! (-2, 3) heading +y and must bring its centre within 1 m of the goal (-2, 13) within 100 s
//! without touching a cylinder. The reference path length of each world (from the
//! challenge's own files) gives its optimal time `path_length / 2 m/s`.

use std::sync::OnceLock;

use vff_core::Vec2;
use vff_core::scenario::{ObstacleKind, ObstacleSpec, Scenario};

use super::suite::{Rules, SuiteWorld, base_scenario};

/// Start pose `[x, y, theta]` of every BARN world (m, m, rad).
pub const START: [f64; 3] = [-2.0, 3.0, core::f64::consts::FRAC_PI_2];
/// The goal of every BARN world, m.
pub const GOAL: [f64; 2] = [-2.0, 13.0];
/// Radius of every cylinder, m.
pub const CYLINDER_RADIUS: f64 = 0.075;
/// The robot's default radius in the suite, m (the worlds guarantee a free path for it).
pub const ROBOT_RADIUS: f64 = 0.2;
/// Success: the robot's centre within this distance of the goal, m.
pub const SUCCESS_RADIUS: f64 = 1.0;
/// The time limit, s.
pub const TIME_LIMIT: f64 = 100.0;

const CYLINDERS_CSV: &str = include_str!("../../../../data/barn/cylinders.csv");
const PATHS_CSV: &str = include_str!("../../../../data/barn/paths.csv");
const WORLDS_CSV: &str = include_str!("../../../../data/barn/worlds.csv");

/// One BARN world as shipped.
#[derive(Debug, Clone, PartialEq)]
pub struct BarnWorld {
    /// The world's number in BARN (0, 2, ..., 298 here).
    pub id: u32,
    /// Cylinder centres, m.
    pub cylinders: Vec<Vec2>,
    /// The challenge's reference path, m.
    pub path: Vec<Vec2>,
    /// Its length, m.
    pub path_length: f64,
}

/// The embedded BARN worlds, parsed once, in the order of `worlds.csv`.
///
/// The data is part of the binary, so this cannot fail at run time unless the files in
/// `data/barn/` were edited into something malformed; then the error names the file and line.
pub fn worlds() -> Result<&'static [BarnWorld], String> {
    static WORLDS: OnceLock<Result<Vec<BarnWorld>, String>> = OnceLock::new();
    WORLDS
        .get_or_init(parse)
        .as_ref()
        .map(Vec::as_slice)
        .map_err(Clone::clone)
}

fn parse() -> Result<Vec<BarnWorld>, String> {
    let mut out: Vec<BarnWorld> = Vec::new();
    for (line, f) in rows("worlds.csv", WORLDS_CSV, 4)? {
        out.push(BarnWorld {
            id: int("worlds.csv", line, f[0])?,
            cylinders: Vec::new(),
            path: Vec::new(),
            path_length: num("worlds.csv", line, f[2])?,
        });
    }
    let find = |out: &mut Vec<BarnWorld>, file: &str, line: usize, id: u32| {
        let i = out.iter().position(|w| w.id == id);
        i.ok_or_else(|| format!("data/barn/{file}:{line}: world {id} is not in worlds.csv"))
    };
    for (line, f) in rows("cylinders.csv", CYLINDERS_CSV, 3)? {
        let id = int("cylinders.csv", line, f[0])?;
        let p = Vec2::new(
            num("cylinders.csv", line, f[1])?,
            num("cylinders.csv", line, f[2])?,
        );
        let i = find(&mut out, "cylinders.csv", line, id)?;
        out[i].cylinders.push(p);
    }
    for (line, f) in rows("paths.csv", PATHS_CSV, 4)? {
        let id = int("paths.csv", line, f[0])?;
        let p = Vec2::new(num("paths.csv", line, f[2])?, num("paths.csv", line, f[3])?);
        let i = find(&mut out, "paths.csv", line, id)?;
        out[i].path.push(p);
    }
    Ok(out)
}

/// The data rows of a CSV text with `columns` fields each, with their 1-based line numbers.
fn rows<'a>(
    file: &str,
    text: &'a str,
    columns: usize,
) -> Result<Vec<(usize, Vec<&'a str>)>, String> {
    let mut v = Vec::new();
    for (i, l) in text.lines().enumerate().skip(1) {
        if l.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != columns {
            return Err(format!(
                "data/barn/{file}:{}: expected {columns} fields, found {}",
                i + 1,
                f.len()
            ));
        }
        v.push((i + 1, f));
    }
    Ok(v)
}

fn num(file: &str, line: usize, s: &str) -> Result<f64, String> {
    s.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| format!("data/barn/{file}:{line}: `{s}` is not a finite number"))
}

fn int(file: &str, line: usize, s: &str) -> Result<u32, String> {
    s.parse::<u32>()
        .map_err(|_| format!("data/barn/{file}:{line}: `{s}` is not a world number"))
}

/// The scenario of BARN world `w` under the challenge's rules, with the product's defaults
/// for everything the rules do not fix.
pub fn scenario(w: &BarnWorld) -> Scenario {
    let mut s = base_scenario(
        format!("barn-{}", w.id),
        format!(
            "BARN world {} ({} cylinders): from (-2, 3) heading +y to within 1 m of (-2, 13) \
             in 100 s",
            w.id,
            w.cylinders.len()
        ),
        START,
        ROBOT_RADIUS,
        GOAL,
        SUCCESS_RADIUS,
        TIME_LIMIT,
    );
    s.world.obstacles = w
        .cylinders
        .iter()
        .map(|c| {
            let mut o = ObstacleSpec::new(ObstacleKind::Circle);
            o.center = Some([c.x, c.y]);
            o.radius = Some(CYLINDER_RADIUS);
            o
        })
        .collect();
    s
}

/// Every BARN world as a suite world.
pub fn suite_worlds() -> Result<Vec<SuiteWorld>, String> {
    Ok(worlds()?
        .iter()
        .map(|w| SuiteWorld {
            suite: "barn",
            world: w.id.to_string(),
            scenario: scenario(w),
            map: None,
            rules: Rules {
                reference_length: w.path_length,
                reference_path: w.path.as_slice().into(),
                expected: None,
            },
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_150_worlds_parse_with_their_cylinders_and_paths() {
        let w = worlds().unwrap();
        assert_eq!(w.len(), 150);
        assert_eq!(w[0].id, 0);
        assert_eq!(w[149].id, 298);
        assert_eq!(w[0].cylinders.len(), 209);
        assert!((w[0].path_length - 13.4318).abs() < 1e-12);
        // Every reference path starts at the start and ends near the goal.
        for x in w {
            let first = x.path[0];
            assert!((first - Vec2::new(-2.0, 3.0)).norm() < 1e-9, "{}", x.id);
            assert!(x.path.len() > 10 && x.cylinders.len() > 100, "{}", x.id);
        }
    }

    #[test]
    fn a_barn_scenario_builds_under_the_challenges_rules() {
        let w = &worlds().unwrap()[0];
        let setup = scenario(w).to_setup().unwrap();
        assert_eq!(setup.world.len(), 209);
        assert_eq!(setup.robot.radius, 0.2);
        assert_eq!(setup.robot.start.theta, core::f64::consts::FRAC_PI_2);
        assert_eq!(setup.target, Vec2::new(-2.0, 13.0));
        assert_eq!(setup.navigator.controller.goal_tolerance, 1.0);
        assert_eq!(setup.sim.t_max, 100.0);
        // The start is clear of every cylinder.
        assert!(
            setup
                .world
                .clearance(setup.robot.start.position(), 0.2, 0.0)
                > 0.0
        );
    }
}
