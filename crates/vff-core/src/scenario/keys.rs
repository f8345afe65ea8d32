//! The schema of a scenario file (every key and its TOML type) and the did-you-mean suggestion.

use alloc::borrow::ToOwned;
use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;

/// The TOML type a key takes.
#[derive(Debug, Clone, Copy)]
pub(super) enum Ty {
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
    pub(super) fn expected(&self) -> String {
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
pub(super) struct Field {
    pub(super) key: &'static str,
    pub(super) ty: Ty,
}

const fn f(key: &'static str, ty: Ty) -> Field {
    Field { key, ty }
}

const ROBOT: &[Field] = &[f("start", Ty::Pose), f("radius", Ty::Num)];
const TARGET: &[Field] = &[f("position", Ty::Vec2), f("tolerance", Ty::Num)];
const CONTROLLER: &[Field] = &[
    f("k1", Ty::Num),
    f("k2", Ty::Num),
    f("v_max", Ty::Num),
    f("omega_max", Ty::Num),
    f("steer_filter_tau", Ty::Num),
    f("turn_slowdown", Ty::Bool),
    f("slowdown_repulsion", Ty::Num),
    f("min_speed_fraction", Ty::Num),
];
const VFF: &[Field] = &[
    f("fct", Ty::Num),
    f("fcr", Ty::Num),
    f("window", Ty::Int),
    f("force_source", Ty::Choice(&["grid", "readings", "both"])),
    f("min_distance", Ty::Num),
    f("goal_repulsion_distance", Ty::Num),
];
const SENSOR: &[Field] = &[
    f("kind", Ty::Choice(&["rotating", "ring", "ideal"])),
    f("count", Ty::Int),
    f("beam_width", Ty::Num),
    f("beam_width_deg", Ty::Num),
    f("rays", Ty::Int),
    f("min_range", Ty::Num),
    f("max_range", Ty::Num),
    f("quantum", Ty::Num),
    f("noise_std", Ty::Num),
    f("miss_probability", Ty::Num),
    f("echo_model", Ty::Choice(&["acoustic", "nearest"])),
    f("critical_angle", Ty::Num),
    f("critical_angle_deg", Ty::Num),
    f("edge_strength", Ty::Num),
    f("diffuse_strength", Ty::Num),
    f("firing_groups", Ty::Int),
];
const SCHEDULE: &[Field] = &[
    f("full_every", Ty::Int),
    f("full_step", Ty::Num),
    f("full_step_deg", Ty::Num),
    f("targeted_count", Ty::Int),
    f("targeted_span", Ty::Num),
    f("targeted_span_deg", Ty::Num),
    f("directions", Ty::Int),
    f("extrapolated_weight", Ty::Num),
    f("max_age", Ty::Num),
    f("ranging_time", Ty::Num),
    f("turret_steps_per_turn", Ty::Num),
    f("turret_step_rate", Ty::Num),
    f("settle_time", Ty::Num),
    f("targeted_center", Ty::Choice(&["target", "travel"])),
];
const SAFETY: &[Field] = &[
    f("enabled", Ty::Bool),
    f("deceleration", Ty::Num),
    f("margin", Ty::Num),
    f("reaction_time", Ty::Num),
    f("max_age", Ty::Num),
    f("obstacle_speed", Ty::Num),
    f("no_echo_range", Ty::Num),
    f("echo_margin", Ty::Num),
    f("free_range", Ty::Num),
    f("occupied_cv", Ty::Int),
];
const NAVIGATOR: &[Field] = &[f("method", Ty::Choice(&["vff", "vfh+"]))];
const VFH: &[Field] = &[
    f("sector_width", Ty::Num),
    f("sector_width_deg", Ty::Num),
    f("window", Ty::Int),
    f("safety_distance", Ty::Num),
    f("threshold_low", Ty::Num),
    f("threshold_high", Ty::Num),
    f("wide_sectors", Ty::Int),
    f("mu1", Ty::Num),
    f("mu2", Ty::Num),
    f("mu3", Ty::Num),
    f("speed_density", Ty::Num),
];
const ESCAPE: &[Field] = &[
    f("mode", Ty::Choice(&["off", "wall-follow"])),
    f("window", Ty::Num),
    f("progress", Ty::Num),
    f("follow_distance", Ty::Num),
    f("sense_range", Ty::Num),
    f("line_tolerance", Ty::Num),
    f("leave_gain", Ty::Num),
    f("max_follow_time", Ty::Num),
    f("follow_speed", Ty::Num),
    f("occupied_cv", Ty::Int),
];
const GRID: &[Field] = &[
    f("cell_size", Ty::Num),
    f("cv_max", Ty::Int),
    f("increment", Ty::Int),
    f("decrement", Ty::Int),
    f("origin", Ty::Vec2),
    f("width", Ty::Int),
    f("height", Ty::Int),
    f("margin", Ty::Num),
    f("conical", Ty::NumOrBool),
    f("conical_deg", Ty::Num),
    f("update", Ty::Choice(&["axis", "cone"])),
    f("decay_amount", Ty::Int),
    f("decay_interval", Ty::Num),
];
const SIM: &[Field] = &[
    f("mode", Ty::Choice(&["sampled", "continuous"])),
    f("control_period", Ty::Num),
    f("t_max", Ty::Num),
    f("rtol", Ty::Num),
    f("atol", Ty::Num),
    f("seed", Ty::Int),
    f("stuck_time", Ty::Num),
    f("stuck_distance", Ty::Num),
    f("after_arrival", Ty::Num),
    f("zigzag_threshold", Ty::Num),
];
const WORLD: &[Field] = &[
    f("map", Ty::Str),
    f("unknown_is_obstacle", Ty::Bool),
    f("obstacles", Ty::Obstacles),
];
const KINDS: &[&str] = &["circle", "box", "segment", "polyline", "polygon", "cluster"];
pub(super) const OBSTACLE: &[Field] = &[
    f("kind", Ty::Choice(KINDS)),
    f("name", Ty::Str),
    f("center", Ty::Vec2),
    f("radius", Ty::Num),
    f("size", Ty::Vec2),
    f("half_extents", Ty::Vec2),
    f("angle", Ty::Num),
    f("angle_deg", Ty::Num),
    f("from", Ty::Vec2),
    f("to", Ty::Vec2),
    f("points", Ty::Points),
    f("closed", Ty::Bool),
    f("shapes", Ty::Shapes),
    f("velocity", Ty::Vec2),
    f("waypoints", Ty::Points),
    f("speed", Ty::Num),
    f("mode", Ty::Choice(&["loop", "pingpong"])),
];
pub(super) const TOP: &[Field] = &[
    f("name", Ty::Str),
    f("description", Ty::Str),
    f("robot", Ty::Table(ROBOT)),
    f("target", Ty::Table(TARGET)),
    f("controller", Ty::Table(CONTROLLER)),
    f("vff", Ty::Table(VFF)),
    f("sensor", Ty::Table(SENSOR)),
    f("schedule", Ty::Table(SCHEDULE)),
    f("grid", Ty::Table(GRID)),
    f("sim", Ty::Table(SIM)),
    f("safety", Ty::Table(SAFETY)),
    f("escape", Ty::Table(ESCAPE)),
    f("navigator", Ty::Table(NAVIGATOR)),
    f("vfh", Ty::Table(VFH)),
    f("world", Ty::Table(WORLD)),
];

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
    use super::*;

    #[test]
    fn edit_distance_counts_insertions_deletions_and_substitutions() {
        assert_eq!(edit_distance("k3", "k2"), 1);
        assert_eq!(edit_distance("controler", "controller"), 1);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(suggest("zzzzzz", ["k1", "k2"].into_iter()), None);
    }
}
