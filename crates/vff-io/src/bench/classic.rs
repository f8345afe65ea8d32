//! The `classic` suite: the built-in scenarios (the paper's figures, the quadrants, the
//! trap, the gap, the corridor, the moving obstacle, the ring and the turret sonar), each
//! with its own settings and the outcome it is meant to show.

use vff_core::Vec2;
use vff_core::scenario::{Scenario, builtin_names};

use super::paths::{FreeGrid, RESOLUTION, path_length};
use super::suite::{Rules, SuiteWorld};

/// The outcome each built-in scenario shows with the default settings; the ones not listed
/// are expected to reach their target.
pub const EXPECTED: &[(&str, &str)] = &[
    // VFF's local minimum: the published method cannot leave the U.
    ("u-trap", "stuck"),
];

/// The expected outcome of built-in scenario `name`.
pub fn expected(name: &str) -> &'static str {
    EXPECTED
        .iter()
        .find(|(n, _)| *n == name)
        .map_or("reached", |(_, o)| *o)
}

/// Every built-in scenario as a suite world.
pub fn suite_worlds() -> Result<Vec<SuiteWorld>, String> {
    builtin_names()
        .map(|name| {
            let scenario = match Scenario::builtin(name) {
                Some(Ok(s)) => s,
                Some(Err(e)) => return Err(e.to_string()),
                None => return Err(format!("no built-in scenario `{name}`")),
            };
            let setup = scenario.to_setup().map_err(|e| e.to_string())?;
            let path = shortest_path(&setup);
            Ok(SuiteWorld {
                suite: "classic",
                world: name.to_owned(),
                rules: Rules {
                    reference_length: path.as_deref().map_or_else(
                        || (setup.target - setup.robot.start.position()).norm(),
                        path_length,
                    ),
                    reference_path: path.unwrap_or_default().into(),
                    expected: Some(expected(name)),
                },
                scenario,
                map: None,
            })
        })
        .collect()
}

/// The shortest path from the start to the target through the free space at `t = 0`, if
/// the search finds one (the reference length is then the straight line, and the world has
/// no reference path).
fn shortest_path(setup: &vff_core::sim::Setup) -> Option<Vec<Vec2>> {
    let start = setup.robot.start.position();
    let goal = setup.target;
    let (mut min, mut max) = (start.inf(&goal), start.sup(&goal));
    if let Some(b) = setup.world.bounds() {
        min = min.inf(&b.min);
        max = max.sup(&b.max);
    }
    let pad = Vec2::new(1.0, 1.0);
    let r = setup.robot.radius;
    let free = FreeGrid::of_world(&setup.world, min - pad, max + pad, RESOLUTION, r);
    free.shortest_path(start, goal)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_is_in_the_suite_with_an_expectation() {
        let worlds = suite_worlds().unwrap();
        assert_eq!(worlds.len(), builtin_names().count());
        let u = worlds.iter().find(|w| w.world == "u-trap").unwrap();
        assert_eq!(u.rules.expected, Some("stuck"));
        let f = worlds.iter().find(|w| w.world == "paper-fig2b").unwrap();
        assert_eq!(f.rules.expected, Some("reached"));
        // paper-fig2b goes round a cluster: longer than the straight line.
        let s = f.scenario.to_setup().unwrap();
        assert!(f.rules.reference_length > (s.target - s.robot.start.position()).norm());
    }
}
