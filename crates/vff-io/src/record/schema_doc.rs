//! The JSON Schema documents of the schemas, built as JSON trees (tests only: the texts
//! the recorder writes are rendered from these into `schemas/` and checked against them).

use alloc::vec;
use alloc::vec::Vec;
use serde_json::{Map, Value, json};

fn object(title: &str, description: &str, fields: Vec<(&str, Value)>) -> Value {
    let mut props = Map::new();
    let mut required = Vec::new();
    for (k, v) in fields {
        required.push(Value::from(k));
        let _ = props.insert(k.into(), v);
    }
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": props,
        "required": required,
    })
}

fn number(d: &str) -> Value {
    json!({ "type": "number", "description": d })
}

fn uint(d: &str) -> Value {
    json!({ "type": "integer", "minimum": 0, "description": d })
}

fn text(d: &str) -> Value {
    json!({ "type": "string", "description": d })
}

fn boolean(d: &str) -> Value {
    json!({ "type": "boolean", "description": d })
}

fn bytes(d: &str) -> Value {
    json!({ "type": "string", "contentEncoding": "base64", "description": d })
}

fn array(items: Value, d: &str) -> Value {
    json!({ "type": "array", "items": items, "description": d })
}

fn enumeration(title: &str, d: &str, values: &[(&str, u8)]) -> Value {
    let one_of: Vec<Value> = values
        .iter()
        .map(|(name, v)| json!({ "title": name, "const": v }))
        .collect();
    json!({ "title": title, "description": d, "oneOf": one_of })
}

fn timestamp(d: &str) -> Value {
    json!({
        "title": "time",
        "description": d,
        "type": "object",
        "properties": {
            "sec": { "type": "integer", "minimum": 0, "description": "whole seconds" },
            "nsec": {
                "type": "integer", "minimum": 0, "maximum": 999_999_999,
                "description": "nanoseconds past `sec`"
            }
        },
        "required": ["sec", "nsec"]
    })
}

fn duration(d: &str) -> Value {
    json!({
        "title": "duration",
        "description": d,
        "type": "object",
        "properties": {
            "sec": { "type": "integer", "description": "whole seconds" },
            "nsec": {
                "type": "integer", "minimum": 0, "maximum": 999_999_999,
                "description": "nanoseconds past `sec`"
            }
        },
        "required": ["sec", "nsec"]
    })
}

fn xyz(title: &str, d: &str) -> Value {
    object(
        title,
        d,
        vec![
            ("x", number("x coordinate")),
            ("y", number("y coordinate")),
            ("z", number("z coordinate")),
        ],
    )
}

fn vector2(d: &str) -> Value {
    object(
        "foxglove.Vector2",
        d,
        vec![("x", number("x component")), ("y", number("y component"))],
    )
}

fn quaternion(d: &str) -> Value {
    object(
        "foxglove.Quaternion",
        d,
        vec![
            ("x", number("x component")),
            ("y", number("y component")),
            ("z", number("z component")),
            ("w", number("w (scalar) component")),
        ],
    )
}

fn pose(d: &str) -> Value {
    object(
        "foxglove.Pose",
        d,
        vec![
            (
                "position",
                xyz("foxglove.Vector3", "position in the frame of reference"),
            ),
            (
                "orientation",
                quaternion("orientation in the frame of reference"),
            ),
        ],
    )
}

fn color(d: &str) -> Value {
    object(
        "foxglove.Color",
        d,
        vec![
            ("r", number("red, 0 to 1")),
            ("g", number("green, 0 to 1")),
            ("b", number("blue, 0 to 1")),
            ("a", number("opacity, 0 to 1")),
        ],
    )
}

fn point3(d: &str) -> Value {
    xyz("foxglove.Point3", d)
}

fn frame_id() -> Value {
    text("frame of reference")
}

fn frame_transform() -> Value {
    object(
        "foxglove.FrameTransform",
        "transform between two frames: where the child frame's origin and axes are in the parent frame",
        vec![
            ("timestamp", timestamp("time of the transform")),
            ("parent_frame_id", text("the parent frame")),
            ("child_frame_id", text("the child frame")),
            (
                "translation",
                xyz("foxglove.Vector3", "child origin in the parent frame"),
            ),
            (
                "rotation",
                quaternion("child orientation in the parent frame"),
            ),
        ],
    )
}

fn pose_in_frame() -> Value {
    object(
        "foxglove.PoseInFrame",
        "one pose with its time and frame of reference",
        vec![
            ("timestamp", timestamp("time of the pose")),
            ("frame_id", frame_id()),
            ("pose", pose("the pose")),
        ],
    )
}

fn poses_in_frame() -> Value {
    object(
        "foxglove.PosesInFrame",
        "a sequence of poses with one time and frame of reference",
        vec![
            ("timestamp", timestamp("time of the poses")),
            ("frame_id", frame_id()),
            ("poses", array(pose("one pose"), "the poses, in order")),
        ],
    )
}

fn grid() -> Value {
    let numeric = enumeration(
        "foxglove.NumericType",
        "element type; integers are little-endian",
        &[
            ("UNKNOWN", 0),
            ("UINT8", 1),
            ("INT8", 2),
            ("UINT16", 3),
            ("INT16", 4),
            ("UINT32", 5),
            ("INT32", 6),
            ("FLOAT32", 7),
            ("FLOAT64", 8),
        ],
    );
    let field = object(
        "foxglove.PackedElementField",
        "one named value inside each cell",
        vec![
            ("name", text("field name")),
            ("offset", uint("byte offset of the field within a cell")),
            ("type", numeric),
        ],
    );
    object(
        "foxglove.Grid",
        "a 2D grid of cells in the x-y plane of `pose`",
        vec![
            ("timestamp", timestamp("time of the grid")),
            ("frame_id", frame_id()),
            (
                "pose",
                pose("the corner of the grid's first cell (row 0, column 0)"),
            ),
            ("column_count", uint("number of columns")),
            (
                "cell_size",
                vector2("cell size along x and y, relative to `pose`"),
            ),
            (
                "row_stride",
                uint("bytes from one row to the next in `data`"),
            ),
            (
                "cell_stride",
                uint("bytes from one cell to the next within a row"),
            ),
            ("fields", array(field, "the fields of each cell")),
            (
                "data",
                bytes("cells, row-major, row 0 nearest the pose's origin"),
            ),
        ],
    )
}

fn laser_scan() -> Value {
    object(
        "foxglove.LaserScan",
        "ranges at equally spaced bearings in the x-y plane of `pose`",
        vec![
            ("timestamp", timestamp("time of the scan")),
            ("frame_id", frame_id()),
            (
                "pose",
                pose("origin of the scan; bearing 0 is its +x axis, counter-clockwise positive"),
            ),
            ("start_angle", number("bearing of the first range, rad")),
            ("end_angle", number("bearing of the last range, rad")),
            (
                "ranges",
                array(
                    number("distance, m"),
                    "distances at equal steps from start_angle to end_angle",
                ),
            ),
            (
                "intensities",
                array(number("intensity"), "intensity of each range"),
            ),
        ],
    )
}

fn scene_update() -> Value {
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        "removal of entities shown earlier",
        vec![
            (
                "timestamp",
                timestamp("only entities older than this are removed"),
            ),
            (
                "type",
                enumeration(
                    "foxglove.SceneEntityDeletionType",
                    "what to remove",
                    &[("MATCHING_ID", 0), ("ALL", 1)],
                ),
            ),
            ("id", text("the entity id to remove (MATCHING_ID)")),
        ],
    );
    let arrow = object(
        "foxglove.ArrowPrimitive",
        "an arrow along the +x axis of its pose",
        vec![
            ("pose", pose("tail position and direction")),
            ("shaft_length", number("shaft length, m")),
            ("shaft_diameter", number("shaft diameter, m")),
            ("head_length", number("head length, m")),
            ("head_diameter", number("head diameter, m")),
            ("color", color("colour")),
        ],
    );
    let cube = object(
        "foxglove.CubePrimitive",
        "a box",
        vec![
            ("pose", pose("centre and orientation")),
            ("size", xyz("foxglove.Vector3", "side lengths, m")),
            ("color", color("colour")),
        ],
    );
    let sphere = object(
        "foxglove.SpherePrimitive",
        "a sphere or ellipsoid",
        vec![
            ("pose", pose("centre and orientation")),
            (
                "size",
                xyz("foxglove.Vector3", "diameters along x, y and z, m"),
            ),
            ("color", color("colour")),
        ],
    );
    let cylinder = object(
        "foxglove.CylinderPrimitive",
        "a cylinder or truncated cone with flat faces perpendicular to z",
        vec![
            ("pose", pose("centre and orientation")),
            ("size", xyz("foxglove.Vector3", "bounding box size, m")),
            (
                "bottom_scale",
                number("bottom face diameter over the box's, 0 to 1"),
            ),
            (
                "top_scale",
                number("top face diameter over the box's, 0 to 1"),
            ),
            ("color", color("colour")),
        ],
    );
    let line = object(
        "foxglove.LinePrimitive",
        "points joined by lines",
        vec![
            (
                "type",
                enumeration(
                    "foxglove.LineType",
                    "how points are joined",
                    &[("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)],
                ),
            ),
            ("pose", pose("origin of the points")),
            ("thickness", number("line thickness")),
            (
                "scale_invariant",
                boolean("thickness in screen pixels (true) or metres (false)"),
            ),
            ("points", array(point3("a point"), "the points")),
            ("color", color("colour of the whole line")),
            (
                "colors",
                array(color("colour"), "per-point colours (optional)"),
            ),
            (
                "indices",
                array(uint("index"), "indices into points (empty: all in order)"),
            ),
        ],
    );
    let triangles = object(
        "foxglove.TriangleListPrimitive",
        "triangles, three points each",
        vec![
            ("pose", pose("origin of the points")),
            ("points", array(point3("a vertex"), "vertices")),
            ("color", color("colour of all triangles")),
            (
                "colors",
                array(color("colour"), "per-vertex colours (optional)"),
            ),
            (
                "indices",
                array(uint("index"), "indices into points (empty: all in order)"),
            ),
        ],
    );
    let text_prim = object(
        "foxglove.TextPrimitive",
        "a text label",
        vec![
            ("pose", pose("position and orientation")),
            ("billboard", boolean("always face the camera")),
            ("font_size", number("font size")),
            (
                "scale_invariant",
                boolean("font size in screen pixels (true) or metres (false)"),
            ),
            ("color", color("colour")),
            ("text", text("the text")),
        ],
    );
    let model = object(
        "foxglove.ModelPrimitive",
        "a 3D model from a URL or embedded data",
        vec![
            ("pose", pose("origin and orientation")),
            ("scale", xyz("foxglove.Vector3", "scale along each axis")),
            ("color", color("colour when override_color is set")),
            (
                "override_color",
                boolean("use `color` instead of the model's"),
            ),
            ("url", text("where to load the model from")),
            ("media_type", text("media type of `data`")),
            ("data", bytes("embedded model")),
        ],
    );
    let key_value = object(
        "foxglove.KeyValuePair",
        "a key and its value",
        vec![("key", text("key")), ("value", text("value"))],
    );
    let entity = object(
        "foxglove.SceneEntity",
        "one thing in the 3D scene, made of primitives in one frame",
        vec![
            ("timestamp", timestamp("time of the entity")),
            ("frame_id", frame_id()),
            (
                "id",
                text("identifier; an entity replaces an earlier one with the same id"),
            ),
            (
                "lifetime",
                duration("how long after `timestamp` the entity disappears (0: until replaced)"),
            ),
            (
                "frame_locked",
                boolean("follow its frame as it moves (true) or stay put (false)"),
            ),
            ("metadata", array(key_value, "user metadata")),
            ("arrows", array(arrow, "arrows")),
            ("cubes", array(cube, "boxes")),
            ("spheres", array(sphere, "spheres")),
            ("cylinders", array(cylinder, "cylinders")),
            ("lines", array(line, "lines")),
            ("triangles", array(triangles, "triangle lists")),
            ("texts", array(text_prim, "texts")),
            ("models", array(model, "models")),
        ],
    );
    object(
        "foxglove.SceneUpdate",
        "entities to remove, then entities to add or replace",
        vec![
            ("deletions", array(deletion, "removals")),
            ("entities", array(entity, "additions and replacements")),
        ],
    )
}

fn log() -> Value {
    object(
        "foxglove.Log",
        "a log message",
        vec![
            ("timestamp", timestamp("time of the message")),
            (
                "level",
                enumeration(
                    "foxglove.LogLevel",
                    "severity",
                    &[
                        ("UNKNOWN", 0),
                        ("DEBUG", 1),
                        ("INFO", 2),
                        ("WARNING", 3),
                        ("ERROR", 4),
                        ("FATAL", 5),
                    ],
                ),
            ),
            ("message", text("the message")),
            ("name", text("process or node name")),
            ("file", text("source file")),
            ("line", uint("line in the source file")),
        ],
    )
}

/// The JSON Schema document of the well-known schema `name` (`Value::Null` for a name
/// this module does not know).
pub(crate) fn document(name: &str) -> Value {
    match name {
        "foxglove.FrameTransform" => frame_transform(),
        "foxglove.PoseInFrame" => pose_in_frame(),
        "foxglove.PosesInFrame" => poses_in_frame(),
        "foxglove.Grid" => grid(),
        "foxglove.LaserScan" => laser_scan(),
        "foxglove.SceneUpdate" => scene_update(),
        "foxglove.Log" => log(),
        _ => Value::Null,
    }
}
