//! The schema of a scenario file (every key and its TOML type) and the did-you-mean suggestion.

use alloc::borrow::ToOwned;
use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;

use super::sections::{
    ConicalSetting, ControllerSection, EscapeSection, GridSection, NavigatorSection, ObstacleKind,
    PathModeName, RobotSection, SafetySection, ScheduleSection, SensorSection, SimSection,
    TargetSection, VffSection, VfhSection,
};

/// The TOML type a key takes.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Ty {
    Num,
    Int,
    Bool,
    Str,
    Choice(&'static [&'static str]),
    Vec2,
    Pose,
    NumOrBool,
    Points,
    Table(&'static [Field]),
    Obstacles,
    Shapes,
}

impl Ty {
    pub(crate) fn expected(&self) -> String {
        match self {
            Ty::Num => "a number".into(),
            Ty::Int => "an integer".into(),
            Ty::Bool => "a boolean (true or false)".into(),
            Ty::Str => "a string".into(),
            Ty::Choice(c) => {
                let list: Vec<String> = c.iter().map(|s| format!("\"{s}\"")).collect();
                format!("one of {}", list.join(", "))
            }
            Ty::Vec2 => "an array of 2 numbers [x, y]".into(),
            Ty::Pose => "an array of 3 numbers [x, y, theta]".into(),
            Ty::NumOrBool => "true, false or a half-angle in radians".into(),
            Ty::Points => "an array of [x, y] points".into(),
            Ty::Table(_) => "a table".into(),
            Ty::Obstacles => "an array of tables ([[world.obstacles]])".into(),
            Ty::Shapes => "an array of shape tables ({ kind = ..., ... })".into(),
        }
    }
}

/// One key of the schema.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Field {
    /// The key as written.
    pub(crate) key: &'static str,
    /// Its TOML type.
    pub(crate) ty: Ty,
    /// Its documentation: what it is, its unit and its default.
    pub(crate) doc: &'static str,
}

/// The schema type of a section field's Rust type.
pub(crate) trait KeyType {
    /// The TOML type a file writes it as.
    const TY: Ty;
}

impl KeyType for f64 {
    const TY: Ty = Ty::Num;
}
impl KeyType for i64 {
    const TY: Ty = Ty::Int;
}
impl KeyType for bool {
    const TY: Ty = Ty::Bool;
}
impl KeyType for String {
    const TY: Ty = Ty::Str;
}
impl KeyType for [f64; 2] {
    const TY: Ty = Ty::Vec2;
}
impl KeyType for [f64; 3] {
    const TY: Ty = Ty::Pose;
}
impl KeyType for ConicalSetting {
    const TY: Ty = Ty::NumOrBool;
}

const fn f(key: &'static str, ty: Ty, doc: &'static str) -> Field {
    Field { key, ty, doc }
}

const WORLD: &[Field] = &[
    f(
        "map",
        Ty::Str,
        "Path of a ROS `map.yaml`, relative to the scenario file.",
    ),
    f(
        "unknown_is_obstacle",
        Ty::Bool,
        "Whether the map's unknown cells are obstacles. Default false.",
    ),
    f(
        "obstacles",
        Ty::Obstacles,
        "`[[world.obstacles]]`: the obstacles.",
    ),
];
pub(super) const OBSTACLE: &[Field] = &[
    f("kind", Ty::Choice(ObstacleKind::NAMES), "The shape kind."),
    f("name", Ty::Str, "Optional name."),
    f("center", Ty::Vec2, "Centre `[x, y]`, m (circle, box)."),
    f("radius", Ty::Num, "Radius, m (circle)."),
    f("size", Ty::Vec2, "Full side lengths `[w, h]`, m (box)."),
    f("half_extents", Ty::Vec2, "Half side lengths, m (box)."),
    f("angle", Ty::Num, "Rotation, rad (box). Default 0."),
    f("angle_deg", Ty::Num, "`angle` in degrees."),
    f("from", Ty::Vec2, "Wall start `[x, y]`, m (segment)."),
    f("to", Ty::Vec2, "Wall end `[x, y]`, m (segment)."),
    f("points", Ty::Points, "Vertices, m (polyline, polygon)."),
    f("closed", Ty::Bool, "Closed polyline. Default false."),
    f("shapes", Ty::Shapes, "The shapes of a cluster."),
    f("velocity", Ty::Vec2, "Constant velocity `[vx, vy]`, m/s."),
    f("waypoints", Ty::Points, "Waypoint path `[[x, y], ...]`, m."),
    f("speed", Ty::Num, "Speed along the waypoints, m/s."),
    f(
        "mode",
        Ty::Choice(PathModeName::NAMES),
        "How a waypoint path continues.",
    ),
];
pub(super) const TOP: &[Field] = &[
    f("name", Ty::Str, "Short name."),
    f("description", Ty::Str, "What the scenario shows."),
    f(
        "robot",
        Ty::Table(RobotSection::FIELDS),
        "The start pose and the footprint.",
    ),
    f("target", Ty::Table(TargetSection::FIELDS), "Where to go."),
    f(
        "controller",
        Ty::Table(ControllerSection::FIELDS),
        "The steering and speed law.",
    ),
    f("vff", Ty::Table(VffSection::FIELDS), "The force law."),
    f(
        "sensor",
        Ty::Table(SensorSection::FIELDS),
        "The sensor and the sonar model.",
    ),
    f(
        "schedule",
        Ty::Table(ScheduleSection::FIELDS),
        "The scan schedule, the sensor timing and the reading table.",
    ),
    f(
        "grid",
        Ty::Table(GridSection::FIELDS),
        "The certainty grid.",
    ),
    f("sim", Ty::Table(SimSection::FIELDS), "The simulator."),
    f(
        "safety",
        Ty::Table(SafetySection::FIELDS),
        "The safety governor.",
    ),
    f(
        "escape",
        Ty::Table(EscapeSection::FIELDS),
        "Trap detection and escape.",
    ),
    f(
        "navigator",
        Ty::Table(NavigatorSection::FIELDS),
        "Which method turns the grid into a heading.",
    ),
    f("vfh", Ty::Table(VfhSection::FIELDS), "VFH+."),
    f(
        "world",
        Ty::Table(WORLD),
        "A ROS map and a list of obstacles.",
    ),
];

/// One key of the scenario format: its dotted path (`controller.k1`; an obstacle's keys as
/// `world.obstacles[].radius`), the TOML type it takes and its documentation (meaning, unit,
/// default).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyInfo {
    /// The dotted path.
    pub path: String,
    /// What the file must write, e.g. `a number` or `one of "axis", "cone"`.
    pub expected: String,
    /// What the key is, its unit and its default.
    pub doc: &'static str,
}

/// Every key of the scenario format, in the schema's order: the table the checker, the
/// overrides and the robot configuration's shared sections use.
///
/// ```
/// let keys = vff_core::scenario::schema_keys();
/// let k1 = keys.iter().find(|k| k.path == "controller.k1").unwrap();
/// assert_eq!(k1.expected, "a number");
/// assert!(k1.doc.contains("Default 0.5"));
/// assert!(keys.iter().any(|k| k.path == "world.obstacles[].radius"));
/// ```
pub fn schema_keys() -> Vec<KeyInfo> {
    fn walk(prefix: &str, fields: &[Field], out: &mut Vec<KeyInfo>) {
        for f in fields {
            let path = if prefix.is_empty() {
                f.key.to_owned()
            } else {
                format!("{prefix}.{}", f.key)
            };
            match f.ty {
                Ty::Table(sub) => walk(&path, sub, out),
                Ty::Obstacles => {
                    out.push(KeyInfo {
                        path: path.clone(),
                        expected: f.ty.expected(),
                        doc: f.doc,
                    });
                    walk(&format!("{path}[]"), OBSTACLE, out);
                }
                _ => out.push(KeyInfo {
                    path,
                    expected: f.ty.expected(),
                    doc: f.doc,
                }),
            }
        }
    }
    let mut out = Vec::new();
    walk("", TOP, &mut out);
    out
}

/// Levenshtein distance between `a` and `b` (characters).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = alloc::vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        core::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The nearest of `candidates` to `word`, if it is close (at most 2 edits, or a third of
/// the word).
pub(super) fn suggest<'a>(word: &str, candidates: impl Iterator<Item = &'a str>) -> Option<String> {
    let limit = 2.max(word.chars().count() / 3);
    // Ties go to the candidate whose characters are nearest in code point (`k3` -> `k2`).
    let gap = |c: &str| -> u32 {
        word.chars()
            .zip(c.chars())
            .map(|(a, b)| u32::from(a).abs_diff(u32::from(b)))
            .sum()
    };
    candidates
        .map(|c| (edit_distance(word, c), gap(c), c))
        .filter(|(d, _, _)| *d <= limit)
        .min_by_key(|(d, g, _)| (*d, *g))
        .map(|(_, _, c)| c.to_owned())
}

#[cfg(test)]
mod tests {
    use super::super::{ObstacleSpec, WorldSection};
    use super::*;

    /// The field names serde's derive gives a struct: a deserializer that records what
    /// `deserialize_struct` is asked for and stops.
    fn serde_fields<T: for<'de> serde::Deserialize<'de>>() -> Vec<&'static str> {
        struct Probe<'a>(&'a mut Vec<&'static str>);
        impl<'de> serde::Deserializer<'de> for Probe<'_> {
            type Error = serde::de::value::Error;
            fn deserialize_any<V: serde::de::Visitor<'de>>(
                self,
                _: V,
            ) -> Result<V::Value, Self::Error> {
                Err(serde::de::Error::custom("probe"))
            }
            fn deserialize_struct<V: serde::de::Visitor<'de>>(
                self,
                _: &'static str,
                fields: &'static [&'static str],
                _: V,
            ) -> Result<V::Value, Self::Error> {
                self.0.extend_from_slice(fields);
                Err(serde::de::Error::custom("probe"))
            }
            serde::forward_to_deserialize_any! {
                bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
                byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map enum
                identifier ignored_any
            }
        }
        let mut names = Vec::new();
        let _ = T::deserialize(Probe(&mut names));
        names
    }

    fn keys_of(fields: &[Field]) -> Vec<&'static str> {
        fields.iter().map(|f| f.key).collect()
    }

    #[test]
    fn every_table_of_the_schema_is_exactly_the_keys_serde_reads() {
        assert_eq!(keys_of(WORLD), serde_fields::<WorldSection>());
        assert_eq!(keys_of(OBSTACLE), serde_fields::<ObstacleSpec>());
        assert_eq!(keys_of(TOP), serde_fields::<super::super::Scenario>());
        assert_eq!(
            keys_of(ControllerSection::FIELDS),
            serde_fields::<ControllerSection>()
        );
        assert_eq!(keys_of(GridSection::FIELDS), serde_fields::<GridSection>());
    }

    #[test]
    fn the_scenario_format_document_lists_every_key() {
        let doc = include_str!("../../../../docs/scenario-format.md");
        // The key table: `| **[section]** `key` | ...` starts a section, `| `key` | ...`
        // continues it; a row may name several keys, `(deg)` says the key has a `_deg` twin.
        let mut rows: Vec<(String, String)> = Vec::new();
        let mut section = String::new();
        for line in doc.lines().filter(|l| l.starts_with("| ")) {
            let first = line.split(" | ").next().unwrap_or("");
            let mut cell = first.trim_start_matches("| ");
            if let Some(rest) = cell.strip_prefix("**[") {
                let (name, after) = rest.split_once("]**").unwrap_or((rest, ""));
                section = name.to_owned();
                cell = after;
            }
            for key in cell.split('`').skip(1).step_by(2) {
                rows.push((format!("{section}.{key}"), line.to_owned()));
            }
        }
        let robot_only: Vec<&str> = super::super::shared::only_in_robot_configs()
            .iter()
            .map(|(k, _)| *k)
            .collect();
        for k in schema_keys() {
            let path = k.path.as_str();
            if path.starts_with("world.obstacles") || robot_only.contains(&path) {
                continue;
            }
            let path = path.strip_prefix('.').unwrap_or(path);
            let path = if matches!(path, "name" | "description") {
                format!(".{path}")
            } else {
                path.to_owned()
            };
            let documented = match path.strip_suffix("_deg") {
                Some(base) => rows.iter().any(|(p, row)| p == base && row.contains("deg")),
                None => rows.iter().any(|(p, _)| *p == path),
            };
            assert!(
                documented,
                "docs/scenario-format.md does not document `{path}`"
            );
        }
    }

    #[test]
    fn every_key_is_documented_in_the_schema() {
        for k in schema_keys() {
            assert!(!k.doc.trim().is_empty(), "{} has no documentation", k.path);
        }
    }

    #[test]
    fn edit_distance_counts_insertions_deletions_and_substitutions() {
        assert_eq!(edit_distance("k3", "k2"), 1);
        assert_eq!(edit_distance("controler", "controller"), 1);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(suggest("zzzzzz", ["k1", "k2"].into_iter()), None);
    }
}
