//! The built-in scenarios: their TOML texts, compiled in, and their groups.

use alloc::format;

use super::{Scenario, ScenarioError};

const BUILTINS: &[(&str, &str)] = &[
    (
        "paper-fig1",
        include_str!("../../../../scenarios/paper-fig1.toml"),
    ),
    (
        "paper-fig2a",
        include_str!("../../../../scenarios/paper-fig2a.toml"),
    ),
    (
        "paper-fig2b",
        include_str!("../../../../scenarios/paper-fig2b.toml"),
    ),
    (
        "quadrant-ne",
        include_str!("../../../../scenarios/quadrant-ne.toml"),
    ),
    (
        "quadrant-nw",
        include_str!("../../../../scenarios/quadrant-nw.toml"),
    ),
    (
        "quadrant-sw",
        include_str!("../../../../scenarios/quadrant-sw.toml"),
    ),
    (
        "quadrant-se",
        include_str!("../../../../scenarios/quadrant-se.toml"),
    ),
    ("u-trap", include_str!("../../../../scenarios/u-trap.toml")),
    (
        "narrow-gap",
        include_str!("../../../../scenarios/narrow-gap.toml"),
    ),
    (
        "narrow-gap-fits",
        include_str!("../../../../scenarios/narrow-gap-fits.toml"),
    ),
    (
        "corridor",
        include_str!("../../../../scenarios/corridor.toml"),
    ),
    (
        "moving-obstacle",
        include_str!("../../../../scenarios/moving-obstacle.toml"),
    ),
    ("ring12", include_str!("../../../../scenarios/ring12.toml")),
    (
        "rotating",
        include_str!("../../../../scenarios/rotating.toml"),
    ),
];

/// The TOML text of the built-in scenario `name` (see [`builtin_names`]).
pub fn builtin(name: &str) -> Option<&'static str> {
    BUILTINS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The names of the built-in scenarios, in a fixed order.
pub fn builtin_names() -> impl Iterator<Item = &'static str> {
    BUILTINS.iter().map(|(n, _)| *n)
}

/// Named groups of built-in scenarios, run together: `quadrants` is the four quadrant
/// scenarios (a scenario has one target, so "targets in each of the four quadrants" is four
/// files).
pub const BUILTIN_GROUPS: &[(&str, &[&str])] = &[(
    "quadrants",
    &["quadrant-ne", "quadrant-nw", "quadrant-sw", "quadrant-se"],
)];

/// The built-in scenarios of group `name`, if it is one.
pub fn builtin_group(name: &str) -> Option<&'static [&'static str]> {
    BUILTIN_GROUPS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, members)| *members)
}

impl Scenario {
    /// The built-in scenario `name`, parsed (error messages name `<name>.toml`).
    pub fn builtin(name: &str) -> Option<Result<Self, ScenarioError>> {
        builtin(name).map(|t| Self::from_toml_str(t, &format!("{name}.toml")))
    }
}

#[cfg(test)]
mod tests {
    use alloc::vec::Vec;

    use super::*;

    #[test]
    fn builtin_groups_name_existing_scenarios() {
        let members = builtin_group("quadrants").unwrap();
        assert_eq!(members.len(), 4);
        for m in members {
            assert!(builtin(m).is_some(), "{m}");
        }
        assert!(builtin_group("paper-fig1").is_none());
    }

    #[test]
    fn every_builtin_parses_and_builds_a_setup() {
        let names: Vec<&str> = builtin_names().collect();
        assert_eq!(names.len(), 14);
        for name in names {
            let s = Scenario::builtin(name)
                .unwrap()
                .unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(s.name.as_deref(), Some(name));
            let setup = s.to_setup().unwrap_or_else(|e| panic!("{e}"));
            assert!(setup.navigator.grid.width > 0);
        }
        assert!(builtin("no-such").is_none());
    }

    #[test]
    fn builtins_round_trip_through_toml_text() {
        for name in builtin_names() {
            let s = Scenario::builtin(name).unwrap().unwrap();
            let text = s.to_toml_string().unwrap();
            let back =
                Scenario::from_toml_str(&text, "rt.toml").unwrap_or_else(|e| panic!("{e}\n{text}"));
            assert_eq!(back, s, "{name}");
        }
    }

    #[test]
    fn every_builtin_runs_through_the_simulator() {
        // Each takes a few milliseconds in debug. Outcomes are not asserted (the worlds are
        // untuned) except for the obstacle-free paper-fig1, which must arrive.
        for name in builtin_names() {
            let setup = Scenario::builtin(name)
                .unwrap()
                .unwrap()
                .to_setup()
                .unwrap();
            let r = crate::sim::run(&setup, &mut crate::sim::NoObserver)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            if name == "paper-fig1" {
                assert_eq!(r.outcome.name(), "reached");
            }
        }
    }
}
