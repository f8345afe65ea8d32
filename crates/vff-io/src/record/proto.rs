//! The parts the messages are built from, as Foxglove's protobuf types
//! ([`foxglove::messages`]): times, poses, colours, arrows, entities and lines; and the
//! schema of each topic.

use alloc::string::String;
use alloc::vec::Vec;

use foxglove::Encode;
use foxglove::messages::{
    ArrowPrimitive, Color, FrameTransform, Grid, LaserScan, LinePrimitive, Log, Point3,
    PoseInFrame, PosesInFrame, Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector3,
};
use vff_core::math::{Vec2, sin_cos};

use super::{LINE_THICKNESS, LINE_Z};

/// The time `ns` nanoseconds after the start of the run.
pub(super) fn time(ns: u64) -> Timestamp {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    // Below 1e9: fits, and `new` has nothing to carry.
    let nsec = (ns % 1_000_000_000) as u32;
    Timestamp::new(sec, nsec)
}

pub(super) fn vec3(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

/// The quaternion of a rotation by `yaw` (rad) about z.
pub(super) fn quat_yaw(yaw: f64) -> Quaternion {
    let (s, c) = sin_cos(0.5 * yaw);
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: s,
        w: c,
    }
}

pub(super) fn pose(x: f64, y: f64, z: f64, yaw: f64) -> foxglove::messages::Pose {
    foxglove::messages::Pose {
        position: Some(vec3(x, y, z)),
        orientation: Some(quat_yaw(yaw)),
    }
}

pub(super) fn color(c: [f64; 4]) -> Color {
    let [r, g, b, a] = c;
    Color { r, g, b, a }
}

/// An arrow from `(x, y)` along `yaw`, `length` m long in all.
pub(super) fn arrow(x: f64, y: f64, yaw: f64, length: f64, c: [f64; 4]) -> ArrowPrimitive {
    let head = (0.25 * length).min(0.08);
    ArrowPrimitive {
        pose: Some(pose(x, y, 0.05, yaw)),
        shaft_length: length - head,
        shaft_diameter: 0.02,
        head_length: head,
        head_diameter: 0.05,
        color: Some(color(c)),
    }
}

/// An empty `SceneEntity` at `ns` in `frame`, named `id`.
pub(super) fn entity(ns: u64, frame: &str, id: String, frame_locked: bool) -> SceneEntity {
    SceneEntity {
        timestamp: Some(time(ns)),
        frame_id: frame.into(),
        id,
        lifetime: Some(foxglove::messages::Duration::new(0, 0)),
        frame_locked,
        ..SceneEntity::default()
    }
}

/// A line strip (`loop_ = false`) or loop through `points`, moved by `d`.
pub(super) fn line(loop_: bool, d: Vec2, points: &[Vec2], c: [f64; 4]) -> LinePrimitive {
    use foxglove::messages::line_primitive::Type;
    LinePrimitive {
        r#type: if loop_ {
            Type::LineLoop as i32
        } else {
            Type::LineStrip as i32
        },
        pose: Some(pose(d.x, d.y, LINE_Z, 0.0)),
        thickness: LINE_THICKNESS,
        scale_invariant: false,
        points: points
            .iter()
            .map(|p| Point3 {
                x: p.x,
                y: p.y,
                z: 0.0,
            })
            .collect(),
        color: Some(color(c)),
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// Foxglove's schema named `name` (`foxglove.Grid`, ...): its protobuf descriptor set.
pub(super) fn schema(name: &str) -> Option<foxglove::Schema> {
    match name {
        "foxglove.FrameTransform" => FrameTransform::get_schema(),
        "foxglove.PoseInFrame" => PoseInFrame::get_schema(),
        "foxglove.PosesInFrame" => PosesInFrame::get_schema(),
        "foxglove.Grid" => Grid::get_schema(),
        "foxglove.LaserScan" => LaserScan::get_schema(),
        "foxglove.SceneUpdate" => SceneUpdate::get_schema(),
        "foxglove.Log" => Log::get_schema(),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_split_into_seconds_and_nanoseconds() {
        let t = time(12_345_678_901);
        assert_eq!((t.sec(), t.nsec()), (12, 345_678_901));
        assert_eq!(time(u64::MAX).sec(), u32::MAX);
    }

    #[test]
    fn every_topic_has_foxglove_s_protobuf_schema() {
        for (_, name) in super::super::TOPICS {
            let s = schema(name).unwrap_or_else(|| panic!("{name}"));
            assert_eq!((s.name.as_str(), s.encoding.as_str()), (name, "protobuf"));
            assert!(!s.data.is_empty());
        }
        assert!(schema("foxglove.Nothing").is_none());
    }
}
