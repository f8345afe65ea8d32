//! The writers of the `Encoder`: one message of one topic each, built as Foxglove's
//! protobuf type, encoded into the encoder's reused buffer and handed to the mcap writer.

use alloc::format;
use alloc::string::ToString;
use alloc::vec::Vec;
use std::io::{Seek, Write};

use foxglove::Encode;
use foxglove::messages::{
    CubePrimitive, CylinderPrimitive, FrameTransform, Grid, KeyValuePair, LaserScan,
    PackedElementField, Point3, PoseInFrame, PosesInFrame, SceneEntity, SceneUpdate,
    SpherePrimitive, TriangleListPrimitive, Vector2,
};
use mcap::records::MessageHeader;

use vff_core::math::{Pose2, Vec2, angle_diff, atan2, norm, sin_cos, wrap_angle};
use vff_core::sim::{ReadingRecord, SensorKind};
use vff_core::vff::Forces;

/// The field number of `poses` in `foxglove.PosesInFrame`.
const POSES_TAG: u32 = 3;
use vff_core::world::{Geometry, Obstacle};

use super::super::proto::{arrow, color, entity, line, pose, quat_yaw, time, vec3};
use super::super::{
    COLOR_ATTRACTIVE, COLOR_CONE, COLOR_CONE_NO_ECHO, COLOR_MOVING, COLOR_REPULSIVE,
    COLOR_RESULTANT, COLOR_ROBOT, COLOR_STATIC, COLOR_TARGET, FRAME_ROBOT, FRAME_SONAR,
    FRAME_WORLD, GRID_FIELD_CV, GRID_FIELD_OCCUPANCY, IDEAL_FAN_WIDTH, LINE_Z, OBSTACLE_HEIGHT,
    PATH_TURN_RESOLUTION, ROBOT_HEIGHT, RecordError, no_echo_range,
};
use super::{Encoder, GridFrame, fresh_intensity, nanos};

/// The latched state of `/world`, and of the static `robot -> sonar` transform: a live
/// view's client that subscribes after they were sent gets the latest at once.
pub(super) const LATCH_WORLD: &str = "world";
/// See [`LATCH_WORLD`].
pub(super) const LATCH_SONAR_TF: &str = "tf robot->sonar";

impl<W: Write + Seek> Encoder<W> {
    /// Keep the next message as the latest state under `key` for the live view's late
    /// subscribers (no-op without a live view).
    pub(super) fn latch(&mut self, key: &'static str) {
        #[cfg(feature = "live")]
        {
            self.latch = Some(key);
        }
        #[cfg(not(feature = "live"))]
        let _ = key;
    }

    /// Encode `msg` into the reused buffer and write it on `channel_id` at `log_time` ns.
    pub(super) fn emit_msg<M: Encode>(&mut self, channel_id: u16, log_time: u64, msg: &M) {
        let mut buf = core::mem::take(&mut self.buf);
        buf.clear();
        match msg.encode(&mut buf) {
            Ok(()) => self.emit(channel_id, log_time, &buf),
            Err(e) => {
                let _ = self.error.get_or_insert(RecordError::Encode(e.to_string()));
            }
        }
        self.buf = buf;
    }

    pub(super) fn emit(&mut self, channel_id: u16, log_time: u64, data: &[u8]) {
        if self.error.is_some() {
            return;
        }
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        match self.writer.write_to_known_channel(&header, data) {
            Ok(()) => self.sequence = self.sequence.wrapping_add(1),
            Err(e) => self.error = Some(RecordError::Write(e)),
        }
        #[cfg(feature = "live")]
        {
            let latch = self.latch.take();
            if let Some(live) = &self.opts.live
                && let Some(index) = self.ch.topic_index(channel_id)
            {
                match latch {
                    Some(key) => live.send_latched(index, key, log_time, data),
                    None => live.send(index, log_time, data),
                }
            }
        }
    }

    /// The end of every topic: the last firing, the last grid (`grid`, if it changed after
    /// it was last written), the last sample's transform, pose and forces, the path, and the
    /// world if it moves.
    pub(super) fn write_final(&mut self, grid: Option<&GridFrame>) {
        self.flush_batch();
        if let Some(g) = grid {
            self.write_grid(g);
        }
        let t = self.t_last;
        if let Some(last) = self.last_sample {
            // The topics that skip samples end at the last one.
            let pose = Pose2::new(last.x, last.y, last.theta);
            if self.tf_written != Some(last.t) {
                self.write_tf(last.t, FRAME_WORLD, FRAME_ROBOT, pose);
                self.tf_written = Some(last.t);
            }
            if self.pose_written != Some(last.t) {
                self.write_pose(last.t, pose);
            }
            if self.forces_written != Some(last.t) {
                let f = self.last_forces;
                self.write_forces(last.t, pose, f);
            }
            self.write_path(t);
        }
        if self.any_moving {
            self.write_world(t);
        }
    }

    pub(super) fn write_tf(&mut self, t: f64, parent: &str, child: &str, p: Pose2) {
        let ns = nanos(t);
        let msg = FrameTransform {
            timestamp: Some(time(ns)),
            parent_frame_id: parent.into(),
            child_frame_id: child.into(),
            translation: Some(vec3(p.x, p.y, 0.0)),
            rotation: Some(quat_yaw(p.theta)),
        };
        self.emit_msg(self.ch.tf, ns, &msg);
    }

    pub(super) fn write_pose(&mut self, t: f64, p: Pose2) {
        let ns = nanos(t);
        let msg = PoseInFrame {
            timestamp: Some(time(ns)),
            frame_id: FRAME_WORLD.into(),
            pose: Some(pose(p.x, p.y, 0.0, p.theta)),
        };
        self.emit_msg(self.ch.pose, ns, &msg);
        self.pose_written = Some(t);
    }

    /// Keep `p` in the path if it is far enough from the last pose kept.
    pub(super) fn extend_path(&mut self, p: Pose2) {
        let keep = match self.path.last() {
            None => true,
            Some(q) => {
                norm(p.position() - q.position()) >= self.opts.path_resolution
                    || angle_diff(q.theta, p.theta).abs() >= PATH_TURN_RESOLUTION
            }
        };
        if keep {
            self.path.push(p);
            prost::encoding::message::encode(
                POSES_TAG,
                &pose(p.x, p.y, 0.0, p.theta),
                &mut self.path_poses,
            );
        }
    }

    pub(super) fn write_path(&mut self, t: f64) {
        let ns = nanos(t);
        // The header fields (tags 1 and 2), then the poses (tag 3) as kept encoded, then the
        // newest pose: the bytes that encoding the whole message would give, as prost writes
        // the fields in tag order.
        let head = PosesInFrame {
            timestamp: Some(time(ns)),
            frame_id: FRAME_WORLD.into(),
            poses: Vec::new(),
        };
        let mut buf = core::mem::take(&mut self.buf);
        buf.clear();
        prost::Message::encode_raw(&head, &mut buf);
        buf.extend_from_slice(&self.path_poses);
        if let Some(last) = self.last_sample {
            let lp = Pose2::new(last.x, last.y, last.theta);
            if self.path.last() != Some(&lp) {
                prost::encoding::message::encode(
                    POSES_TAG,
                    &pose(lp.x, lp.y, 0.0, lp.theta),
                    &mut buf,
                );
            }
        }
        self.emit(self.ch.path, ns, &buf);
        self.buf = buf;
        self.path_written = Some(t);
    }

    /// A `foxglove.Grid` of `g`: one `UINT8` field `cv` per cell (`cell_stride` 1); when the
    /// grid keeps evidence, each cell's `cv` followed by its `occupancy` (`INT8`, ROS's
    /// convention: -1 unknown, else the probability in percent; `cell_stride` 2).
    pub(super) fn write_grid(&mut self, g: &GridFrame) {
        use foxglove::messages::packed_element_field::NumericType;
        let meta = g.meta;
        let ns = nanos(g.t);
        let width = u32::try_from(meta.width).unwrap_or(u32::MAX);
        let cv = PackedElementField {
            name: GRID_FIELD_CV.into(),
            offset: 0,
            r#type: NumericType::Uint8 as i32,
        };
        let (cell_stride, fields, data) = match &g.evidence {
            Some(ev) if ev.logodds.len() == g.cells.len() => {
                let mut data = Vec::with_capacity(2 * g.cells.len());
                for (&c, &l) in g.cells.iter().zip(&ev.logodds) {
                    data.extend([c, ev.occupancy(l).cast_unsigned()]);
                }
                let occupancy = PackedElementField {
                    name: GRID_FIELD_OCCUPANCY.into(),
                    offset: 1,
                    r#type: NumericType::Int8 as i32,
                };
                (2, alloc::vec![cv, occupancy], data)
            }
            // Without evidence: the one field of the logs before it, byte for byte.
            _ => (1, alloc::vec![cv], g.cells.clone()),
        };
        let msg = Grid {
            timestamp: Some(time(ns)),
            frame_id: FRAME_WORLD.into(),
            pose: Some(pose(meta.origin.x, meta.origin.y, 0.0, 0.0)),
            column_count: width,
            cell_size: Some(Vector2 {
                x: meta.cell_size,
                y: meta.cell_size,
            }),
            row_stride: width.saturating_mul(cell_stride),
            cell_stride,
            fields,
            data: data.into(),
        };
        self.emit_msg(self.ch.grid, ns, &msg);
    }

    /// One `LaserScan` at time `t`: a fan across the beam from `origin` along the world
    /// `bearing`, at `range` (`None`: no echo).
    pub(super) fn write_scan(
        &mut self,
        t: f64,
        origin: Vec2,
        bearing: f64,
        range: Option<f64>,
        intensity: f64,
    ) {
        let ns = nanos(t);
        let (rays, width) = match self.scene.sensor {
            SensorKind::Ideal { .. } => (2, IDEAL_FAN_WIDTH),
            _ => (self.opts.sonar_fan_rays, self.scene.beam_width),
        };
        let range = range.unwrap_or(no_echo_range(self.scene.max_range));
        let msg = LaserScan {
            timestamp: Some(time(ns)),
            frame_id: FRAME_WORLD.into(),
            pose: Some(pose(origin.x, origin.y, 0.0, bearing)),
            start_angle: -0.5 * width,
            end_angle: 0.5 * width,
            ranges: alloc::vec![range; rays],
            intensities: alloc::vec![intensity; rays],
        };
        self.emit_msg(self.ch.sonar, ns, &msg);
    }

    /// The readings collected in [`Self::batch`] as one scan over the ring; if they do not
    /// make a whole ring (a run cut inside a firing), each as its own scan instead.
    pub(super) fn flush_batch(&mut self) {
        if self.batch.is_empty() {
            return;
        }
        let batch = core::mem::take(&mut self.batch);
        if !self.write_ring_scan(&batch) {
            for r in &batch {
                self.write_scan(
                    r.t,
                    r.pose.position(),
                    r.bearing,
                    r.range,
                    fresh_intensity(r),
                );
            }
        }
        self.batch = batch;
        self.batch.clear();
    }

    /// One `LaserScan` of a whole ring firing: `pose` = the robot at the readings, so ray
    /// `k` lies at `k * 2 pi / count` in the robot frame, as the ring's sonar `k` does.
    /// Returns `false` (writing nothing) unless `batch` holds exactly one reading per sonar
    /// at one time and pose.
    fn write_ring_scan(&mut self, batch: &[ReadingRecord]) -> bool {
        let n = batch.len();
        let (Some(first), SensorKind::Ring { count } | SensorKind::Ideal { count }) =
            (batch.first(), self.scene.sensor)
        else {
            return false;
        };
        if n != count {
            return false;
        }
        let step = core::f64::consts::TAU / n as f64;
        let no_echo = no_echo_range(self.scene.max_range);
        let mut rays = core::mem::take(&mut self.ring);
        rays.clear();
        rays.resize(n, (f64::NAN, 0.0));
        let mut whole = true;
        for r in batch {
            let mut a = wrap_angle(r.angle);
            if a < 0.0 {
                a += core::f64::consts::TAU;
            }
            let k = (a / step).round();
            let ok =
                r.t == first.t && r.pose == first.pose && (a - k * step).abs() < 1e-6 && k >= 0.0;
            let slot = if ok {
                rays.get_mut(k as usize % n)
            } else {
                None
            };
            match slot {
                Some(slot) if slot.0.is_nan() => {
                    *slot = (r.range.unwrap_or(no_echo), fresh_intensity(r));
                }
                _ => whole = false,
            }
        }
        if whole {
            let ns = nanos(first.t);
            let p = first.pose;
            let msg = LaserScan {
                timestamp: Some(time(ns)),
                frame_id: FRAME_WORLD.into(),
                pose: Some(pose(p.x, p.y, 0.0, p.theta)),
                start_angle: 0.0,
                end_angle: step * (n - 1) as f64,
                ranges: rays.iter().map(|&(r, _)| r).collect(),
                intensities: rays
                    .iter()
                    .map(|&(_, i)| if i > 0.0 { 1.0 } else { 0.0 })
                    .collect(),
            };
            self.emit_msg(self.ch.sonar, ns, &msg);
            let cones: Vec<(f64, Option<f64>)> = batch.iter().map(|r| (r.angle, r.range)).collect();
            self.write_cones(first.t, &cones);
        }
        self.ring = rays;
        whole
    }

    /// `/sonar/cone`: the cones of the sonars at `angle` (rad, in the `sonar` frame) with
    /// their echo `range` (`None`: none), each a triangle fan from the sensor out to the echo:
    /// the apex and the points of the arc once each, the triangles as indices into them. The
    /// cones with an echo are one triangle list in their color, those without another.
    pub(super) fn write_cones(&mut self, t: f64, cones: &[(f64, Option<f64>)]) {
        /// Triangles per cone.
        const FAN: usize = 8;
        let ns = nanos(t);
        let half = match self.scene.sensor {
            SensorKind::Ideal { .. } => 0.5 * IDEAL_FAN_WIDTH,
            _ => 0.5 * self.scene.beam_width,
        };
        let no_echo = no_echo_range(self.scene.max_range);
        let list = |c: [f64; 4]| TriangleListPrimitive {
            pose: Some(pose(0.0, 0.0, LINE_Z, 0.0)),
            color: Some(color(c)),
            ..TriangleListPrimitive::default()
        };
        let (mut echo, mut none) = (list(COLOR_CONE), list(COLOR_CONE_NO_ECHO));
        // The arc's directions about the cone's axis, turned to each cone's angle below.
        let mut arc = [(0.0, 0.0); FAN + 1];
        for (k, d) in arc.iter_mut().enumerate() {
            *d = sin_cos(-half + 2.0 * half * k as f64 / FAN as f64);
        }
        for &(angle, range) in cones {
            let (r, fan) = match range {
                Some(r) => (r, &mut echo),
                None => (no_echo, &mut none),
            };
            let apex = u32::try_from(fan.points.len()).unwrap_or(u32::MAX);
            fan.points.push(Point3::default());
            let (sa, ca) = sin_cos(angle);
            for &(s, c) in &arc {
                fan.points.push(Point3 {
                    x: r * (ca * c - sa * s),
                    y: r * (sa * c + ca * s),
                    z: 0.0,
                });
            }
            for k in 0..FAN as u32 {
                fan.indices.extend([apex, apex + 1 + k, apex + 2 + k]);
            }
        }
        let mut e = entity(ns, FRAME_SONAR, "cone".into(), false);
        e.triangles = [echo, none]
            .into_iter()
            .filter(|l| !l.points.is_empty())
            .collect();
        let msg = SceneUpdate {
            deletions: Vec::new(),
            entities: alloc::vec![e],
        };
        self.emit_msg(self.ch.cone, ns, &msg);
    }

    pub(super) fn write_forces(&mut self, t: f64, p: Pose2, f: Forces) {
        self.forces_written = Some(t);
        let ns = nanos(t);
        let mut e = entity(ns, FRAME_WORLD, "forces".into(), false);
        for (name, v) in [
            ("repulsive", f.repulsive),
            ("attractive", f.attractive),
            ("resultant", f.resultant),
        ] {
            for (axis, c) in [("x", v.x), ("y", v.y)] {
                e.metadata.push(KeyValuePair {
                    key: format!("{name}_{axis}"),
                    value: c.to_string(),
                });
            }
        }
        for (v, c) in [
            (f.repulsive, COLOR_REPULSIVE),
            (f.attractive, COLOR_ATTRACTIVE),
            (f.resultant, COLOR_RESULTANT),
        ] {
            let length = norm(v) * self.force_scale;
            if length.is_finite() && length > 1e-6 {
                e.arrows.push(arrow(p.x, p.y, atan2(v.y, v.x), length, c));
            }
        }
        let msg = SceneUpdate {
            deletions: Vec::new(),
            entities: alloc::vec![e],
        };
        self.emit_msg(self.ch.forces, ns, &msg);
    }

    pub(super) fn write_world(&mut self, t: f64) {
        let ns = nanos(t);
        let mut entities: Vec<SceneEntity> = self
            .scene
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| obstacle_entity(ns, t, i, o))
            .collect();
        // The target.
        let mut target = entity(ns, FRAME_WORLD, "target".into(), false);
        let tg = self.scene.target;
        let d = 2.0 * self.scene.goal_tolerance;
        target.spheres.push(SpherePrimitive {
            pose: Some(pose(tg.x, tg.y, 0.5 * d, 0.0)),
            size: Some(vec3(d, d, d)),
            color: Some(color(COLOR_TARGET)),
        });
        entities.push(target);
        // The robot's footprint, following the robot frame.
        let mut robot = entity(ns, FRAME_ROBOT, "robot".into(), true);
        let r = self.scene.robot_radius;
        robot
            .arrows
            .push(arrow(0.0, 0.0, 0.0, 1.5 * r, COLOR_ROBOT));
        robot.cylinders.push(CylinderPrimitive {
            pose: Some(pose(0.0, 0.0, 0.5 * ROBOT_HEIGHT, 0.0)),
            size: Some(vec3(2.0 * r, 2.0 * r, ROBOT_HEIGHT)),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: Some(color(COLOR_ROBOT)),
        });
        entities.push(robot);
        let msg = SceneUpdate {
            deletions: Vec::new(),
            entities,
        };
        self.latch(LATCH_WORLD);
        self.emit_msg(self.ch.world, ns, &msg);
        self.world_written = t;
    }
}

/// One obstacle as a `SceneEntity` placed as at time `t`.
fn obstacle_entity(ns: u64, t: f64, index: usize, o: &Obstacle) -> SceneEntity {
    let moving = !o.motion().is_static();
    let c = if moving { COLOR_MOVING } else { COLOR_STATIC };
    let d = o.pose_at(t).position();
    let mut e = entity(ns, FRAME_WORLD, format!("obstacle/{index}"), false);
    e.metadata.push(KeyValuePair {
        key: "name".into(),
        value: o.name().into(),
    });
    e.metadata.push(KeyValuePair {
        key: "moving".into(),
        value: if moving { "true" } else { "false" }.into(),
    });
    for sh in o.shapes() {
        match sh.geometry() {
            Geometry::Rectangle {
                center,
                half_extents,
                rotation,
            } => e.cubes.push(CubePrimitive {
                pose: Some(pose(
                    center.x + d.x,
                    center.y + d.y,
                    0.5 * OBSTACLE_HEIGHT,
                    *rotation,
                )),
                size: Some(vec3(
                    2.0 * half_extents.x,
                    2.0 * half_extents.y,
                    OBSTACLE_HEIGHT,
                )),
                color: Some(color(c)),
            }),
            Geometry::Circle { center, radius } => e.cylinders.push(CylinderPrimitive {
                pose: Some(pose(
                    center.x + d.x,
                    center.y + d.y,
                    0.5 * OBSTACLE_HEIGHT,
                    0.0,
                )),
                size: Some(vec3(2.0 * radius, 2.0 * radius, OBSTACLE_HEIGHT)),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(color(c)),
            }),
            Geometry::Segment { a, b } => e.lines.push(line(false, d, &[*a, *b], c)),
            Geometry::Polyline { points, closed } => e.lines.push(line(*closed, d, points, c)),
            Geometry::ConvexPolygon { points } | Geometry::Polygon { points } => {
                e.lines.push(line(true, d, points, c));
            }
        }
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::encode::GridEvidence;
    use crate::record::tests::{
        decode, decode_base64, f, ideal_log, messages, ns_of, on, post, record, setup, yaw_of,
    };
    use crate::record::{
        RecordOptions, Recorder, TOPIC_FORCES, TOPIC_GRID, TOPIC_PATH, TOPIC_POSE, TOPIC_SONAR,
        TOPIC_WORLD,
    };
    use alloc::collections::BTreeMap;
    use alloc::string::String;
    use alloc::vec;
    use std::io::Cursor;
    use vff_core::world::{Motion, Shape, World};

    #[test]
    fn every_pose_message_equals_the_trajectory_sample_at_its_time() {
        let (result, _, msgs) = ideal_log();
        let poses: Vec<_> = on(msgs, TOPIC_POSE).collect();
        assert_eq!(poses.len(), result.samples.len());
        for (m, s) in poses.iter().zip(&result.samples) {
            assert_eq!(m.log_time, nanos(s.t));
            assert_eq!(ns_of(&m.json["timestamp"]), nanos(s.t));
            assert_eq!(m.json["frame_id"], "world");
            let p = &m.json["pose"];
            assert!((f(&p["position"]["x"]) - s.x).abs() < 1e-12, "{s:?}");
            assert!((f(&p["position"]["y"]) - s.y).abs() < 1e-12, "{s:?}");
            assert_eq!(f(&p["position"]["z"]), 0.0);
            let dtheta = angle_diff(s.theta, yaw_of(&p["orientation"]));
            assert!(dtheta.abs() < 1e-9, "{s:?}");
        }
    }

    #[test]
    fn the_last_grid_message_holds_the_final_grid() {
        let (result, bytes) = record(
            &setup(post(), SensorKind::Rotating),
            RecordOptions::default(),
        );
        let msgs = messages(&bytes);
        let grids: Vec<_> = on(&msgs, TOPIC_GRID).collect();
        let last = grids.iter().max_by_key(|m| m.log_time).unwrap();
        let g = &last.json;
        let data = decode_base64(g["data"].as_str().unwrap());
        assert_eq!(data, result.grid.cells());
        // The post is in the final map (the rotating sonar keeps seeing it).
        assert!(result.grid.occupied_count() > 0);
        assert_eq!(g["column_count"], 80);
        assert_eq!(g["row_stride"], 80);
        assert_eq!(g["cell_stride"], 1);
        assert_eq!(f(&g["cell_size"]["x"]), result.grid.cell_size());
        assert_eq!(f(&g["pose"]["position"]["x"]), -4.0);
        assert_eq!(f(&g["pose"]["position"]["y"]), -4.0);
        assert_eq!(g["fields"][0]["name"], "cv");
        assert_eq!(g["fields"][0]["type"], 1);
    }

    /// The raw bytes and log time (ns) of every `/grid` message, in file order.
    fn raw_grids(bytes: &[u8]) -> Vec<(u64, Vec<u8>)> {
        mcap::MessageStream::new(bytes)
            .unwrap()
            .map(Result::unwrap)
            .filter(|m| m.channel.topic == TOPIC_GRID)
            .map(|m| (m.log_time, m.data.into_owned()))
            .collect()
    }

    /// The `/grid` message of the logs before the occupancy field: the CVs as one `UINT8`
    /// field `cv` (the encoder's code before it, kept here to hold today's bytes to it).
    fn one_field_grid(
        log_time: u64,
        width: u32,
        cell_size: f64,
        origin: Vec2,
        cells: &[u8],
    ) -> Vec<u8> {
        use foxglove::messages::packed_element_field::NumericType;
        let msg = Grid {
            timestamp: Some(time(log_time)),
            frame_id: FRAME_WORLD.into(),
            pose: Some(pose(origin.x, origin.y, 0.0, 0.0)),
            column_count: width,
            cell_size: Some(Vector2 {
                x: cell_size,
                y: cell_size,
            }),
            row_stride: width,
            cell_stride: 1,
            fields: vec![PackedElementField {
                name: "cv".into(),
                offset: 0,
                r#type: NumericType::Uint8 as i32,
            }],
            data: cells.to_vec().into(),
        };
        let mut buf = Vec::new();
        msg.encode(&mut buf).unwrap();
        buf
    }

    #[test]
    fn a_grid_without_evidence_is_written_as_before_byte_for_byte() {
        use vff_core::grid::{ConeUpdate, GridUpdate};
        // The cone update (and the paper's axis update): no log-odds, so one field.
        for update in [GridUpdate::Cone(ConeUpdate::default()), GridUpdate::Axis] {
            let mut s = setup(post(), SensorKind::Rotating);
            s.navigator.grid.update = update;
            let (result, bytes) = record(&s, RecordOptions::default());
            assert!(result.grid.logodds().is_none());
            let grids = raw_grids(&bytes);
            assert!(grids.len() > 10, "{}", grids.len());
            let origin = Vec2::new(-4.0, -4.0);
            let size = result.grid.cell_size();
            for (log_time, data) in &grids {
                let cells = decode_base64(decode("foxglove.Grid", data)["data"].as_str().unwrap());
                assert_eq!(cells.len(), 80 * 80);
                assert_eq!(
                    data,
                    &one_field_grid(*log_time, 80, size, origin, &cells),
                    "{update:?}"
                );
            }
            // The last is the final grid.
            let (t, last) = grids.iter().max_by_key(|(t, _)| *t).unwrap();
            assert_eq!(
                last,
                &one_field_grid(*t, 80, size, origin, result.grid.cells())
            );
        }
    }

    #[test]
    fn a_grid_with_evidence_carries_its_occupancy_minus_one_where_unknown() {
        use vff_core::grid::{BayesUpdate, GridSource, GridUpdate};
        let mut bayes = setup(post(), SensorKind::Rotating);
        bayes.navigator.grid.update = GridUpdate::Bayes(BayesUpdate::default());
        let mut truth = setup(post(), SensorKind::Rotating);
        truth.navigator.grid.source = GridSource::Truth { half_angle: 0.2 };
        for s in [bayes, truth] {
            let (result, bytes) = record(&s, RecordOptions::default());
            let g = &result.grid;
            let logodds = g.logodds().unwrap();
            let msgs = messages(&bytes);
            let last = on(&msgs, TOPIC_GRID).max_by_key(|m| m.log_time).unwrap();
            let j = &last.json;
            assert_eq!(j["column_count"], 80);
            assert_eq!(j["cell_stride"], 2);
            assert_eq!(j["row_stride"], 160);
            let fields = j["fields"].as_array().unwrap();
            assert_eq!(fields.len(), 2);
            assert_eq!(fields[0]["name"], "cv");
            assert_eq!(fields[0]["offset"], 0);
            assert_eq!(fields[0]["type"], 1);
            assert_eq!(fields[1]["name"], "occupancy");
            assert_eq!(fields[1]["offset"], 1);
            assert_eq!(fields[1]["type"], 2);
            let data = decode_base64(j["data"].as_str().unwrap());
            assert_eq!(data.len(), 2 * 80 * 80);
            let cv: Vec<u8> = data.iter().step_by(2).copied().collect();
            let occupancy: Vec<i8> = data[1..].iter().step_by(2).map(|&b| b as i8).collect();
            assert_eq!(cv, g.cells());
            let (mut unknown, mut known) = (0, 0);
            for iy in 0..80 {
                for ix in 0..80 {
                    let o = occupancy[iy * 80 + ix];
                    if g.is_unknown(ix, iy).unwrap() {
                        assert_eq!(o, -1, "({ix}, {iy})");
                        assert_eq!(g.cv(ix, iy), 0);
                        unknown += 1;
                    } else {
                        let p = g.probability(ix, iy).unwrap();
                        assert_eq!(f64::from(o), (100.0 * p).round(), "({ix}, {iy}): {p}");
                        known += 1;
                    }
                }
            }
            assert_eq!(Some(unknown), g.unknown_count());
            assert!(unknown > 0 && known > 0, "{unknown} unknown, {known} known");
            // Some cell is seen occupied, and some free.
            assert!(
                occupancy.iter().any(|&o| o > 50)
                    && occupancy.iter().any(|&o| (0..20).contains(&o))
            );
            assert_eq!(logodds.len(), 80 * 80);
            // Every grid message of the run has the two fields.
            assert!(on(&msgs, TOPIC_GRID).all(|m| m.json["fields"].as_array().unwrap().len() == 2));
        }
    }

    #[test]
    fn occupancy_is_minus_one_only_at_the_prior_and_else_the_rounded_percent() {
        let ev = GridEvidence {
            logodds: Vec::new(),
            prior: -1.386_294_4,
        };
        assert_eq!(ev.occupancy(ev.prior), -1);
        assert_eq!(ev.occupancy(ev.prior + 1e-6), 20);
        assert_eq!(ev.occupancy(0.0), 50);
        assert_eq!(ev.occupancy(-4.0), 2);
        assert_eq!(ev.occupancy(3.5), 97);
        assert_eq!(ev.occupancy(f32::INFINITY), 100);
        assert_eq!(ev.occupancy(f32::NEG_INFINITY), 0);
    }

    #[test]
    fn a_reading_without_echo_lies_past_the_maximum_range_with_zero_intensity() {
        let mut s = setup(World::empty(), SensorKind::Ideal { count: 12 });
        s.robot.start.theta = 0.75 * core::f64::consts::PI;
        let (result, bytes) = record(&s, RecordOptions::default());
        assert!(result.readings.iter().all(|r| r.range.is_none()));
        let msgs = messages(&bytes);
        let scans: Vec<_> = on(&msgs, TOPIC_SONAR).collect();
        assert_eq!(scans.len(), result.readings.len() / 12);
        for m in scans {
            let j = &m.json;
            for k in 0..12 {
                assert_eq!(f(&j["ranges"][k]), no_echo_range(6.0));
                assert_eq!(f(&j["intensities"][k]), 0.0);
            }
        }
    }

    #[test]
    fn an_ideal_firing_is_one_scan_over_the_ring() {
        let (result, _, msgs) = ideal_log();
        let scans: Vec<_> = on(msgs, TOPIC_SONAR).collect();
        // One firing of the 12 rays per control update.
        assert_eq!(scans.len() * 12, result.readings.len());
        for (m, firing) in scans.iter().zip(result.readings.chunks(12)) {
            let j = &m.json;
            let r0 = &firing[0];
            assert_eq!(m.log_time, nanos(r0.t));
            assert_eq!(j["frame_id"], "world");
            assert!((f(&j["pose"]["position"]["x"]) - r0.pose.x).abs() < 1e-6);
            let yaw = yaw_of(&j["pose"]["orientation"]);
            assert!(angle_diff(r0.pose.theta, yaw).abs() < 1e-5);
            assert_eq!(f(&j["start_angle"]), 0.0);
            let step = core::f64::consts::TAU / 12.0;
            assert!((f(&j["end_angle"]) - 11.0 * step).abs() < 1e-6);
            let ranges = j["ranges"].as_array().unwrap();
            assert_eq!(ranges.len(), 12);
            // Ray k is the reading at robot angle k * 30 degrees.
            for r in firing {
                let mut a = wrap_angle(r.angle);
                if a < 0.0 {
                    a += core::f64::consts::TAU;
                }
                let k = (a / step).round() as usize % 12;
                match r.range {
                    Some(d) => {
                        assert!((f(&ranges[k]) - d).abs() < 1e-6, "{k}: {d}");
                        assert_eq!(f(&j["intensities"][k]), 1.0);
                    }
                    None => assert_eq!(f(&ranges[k]), no_echo_range(6.0)),
                }
            }
        }
    }

    /// The corners of an entity's triangles, three by three, resolving each list's indices;
    /// the lists are those of the cones with an echo, then those without, in their colors.
    fn triangles(entity: &serde_json::Value, echoes: &[bool]) -> Vec<serde_json::Value> {
        let lists = entity["triangles"].as_array().unwrap();
        let mut out = Vec::new();
        let mut lists = lists.iter();
        for (echo, colour) in [(true, COLOR_CONE), (false, COLOR_CONE_NO_ECHO)] {
            if !echoes.contains(&echo) {
                continue;
            }
            let list = lists.next().unwrap();
            let want = color(colour);
            assert_eq!(f(&list["color"]["a"]), want.a);
            assert_eq!(f(&list["color"]["r"]), want.r);
            let points = list["points"].as_array().unwrap();
            let indices = list["indices"].as_array().unwrap();
            assert_eq!(
                indices.len(),
                24 * echoes.iter().filter(|&&e| e == echo).count()
            );
            out.extend(
                indices
                    .iter()
                    .map(|i| points[i.as_u64().unwrap() as usize].clone()),
            );
        }
        assert!(lists.next().is_none());
        out
    }

    #[test]
    fn sonar_cones_are_triangle_fans_out_to_each_echo_in_the_sonar_frame() {
        use crate::record::TOPIC_SONAR_CONE;
        // The ideal sensor: one entity per firing, 12 cones of 8 triangles.
        let (result, _, msgs) = ideal_log();
        let cones: Vec<_> = on(msgs, TOPIC_SONAR_CONE).collect();
        assert_eq!(cones.len() * 12, result.readings.len());
        for (m, firing) in cones.iter().zip(result.readings.chunks(12)) {
            let e = &m.json["entities"][0];
            assert_eq!(
                (e["frame_id"].as_str(), e["id"].as_str()),
                (Some("sonar"), Some("cone"))
            );
            let echoes: Vec<bool> = firing.iter().map(|r| r.range.is_some()).collect();
            let points = triangles(e, &echoes);
            assert_eq!(points.len(), 12 * 8 * 3);
            // The cones with an echo first, then the others, each in firing order.
            let order = firing
                .iter()
                .filter(|r| r.range.is_some())
                .chain(firing.iter().filter(|r| r.range.is_none()));
            for (k, r) in order.enumerate() {
                let fan = &points[k * 24..(k + 1) * 24];
                let reach = r.range.unwrap_or(no_echo_range(6.0));
                for tri in fan.chunks(3) {
                    assert_eq!((f(&tri[0]["x"]), f(&tri[0]["y"])), (0.0, 0.0));
                    for p in &tri[1..] {
                        let d = f(&p["x"]).hypot(f(&p["y"]));
                        assert!((d - reach).abs() < 1e-9, "{d} vs {reach}");
                        let a = atan2(f(&p["y"]), f(&p["x"]));
                        assert!(angle_diff(a, r.angle).abs() <= 1.0f64.to_radians() + 1e-9);
                    }
                }
            }
        }
        // The rotating sonar: a cone per reading, at the turret's angle (0 in its frame),
        // as wide as the beam.
        let s = setup(post(), SensorKind::Rotating);
        let (result, bytes) = record(&s, RecordOptions::default());
        let msgs = messages(&bytes);
        let cones: Vec<_> = on(&msgs, TOPIC_SONAR_CONE).collect();
        assert_eq!(cones.len(), result.readings.len());
        let half = 0.5 * s.sonar.beam_width;
        for (m, r) in cones.iter().zip(&result.readings) {
            assert_eq!(m.log_time, nanos(r.t));
            let points = triangles(&m.json["entities"][0], &[r.range.is_some()]);
            assert_eq!(points.len(), 8 * 3);
            let a_first = atan2(f(&points[1]["y"]), f(&points[1]["x"]));
            let a_last = atan2(f(&points[23]["y"]), f(&points[23]["x"]));
            assert!((a_first + half).abs() < 1e-9 && (a_last - half).abs() < 1e-9);
        }
    }

    #[test]
    fn a_ring_firing_is_one_scan_and_a_cut_firing_keeps_its_readings() {
        let s = setup(post(), SensorKind::Ring { count: 12 });
        let mut rec = Recorder::new(Cursor::new(Vec::new()), &s, RecordOptions::default()).unwrap();
        let nav = vff_core::sim::check(&s).unwrap();
        let reading = |k: usize, t: f64| ReadingRecord {
            t,
            angle: wrap_angle(k as f64 * core::f64::consts::TAU / 12.0),
            bearing: 0.0,
            range: Some(1.0 + 0.1 * k as f64),
            pose: Pose2::new(0.5, 0.25, 0.3),
        };
        // A whole firing (in the schedule's sorted order), then five readings of a firing
        // the run ends inside.
        for k in [7, 8, 9, 10, 11, 0, 1, 2, 3, 4, 5, 6] {
            rec.record_reading(&reading(k, 0.065), &nav);
        }
        for k in 0..5 {
            rec.record_reading(&reading(k, 0.13), &nav);
        }
        let bytes = rec.finish().unwrap().into_inner();
        let msgs = messages(&bytes);
        let scans: Vec<_> = on(&msgs, TOPIC_SONAR).collect();
        assert_eq!(scans.len(), 1 + 5);
        let ranges = scans[0].json["ranges"].as_array().unwrap();
        for (k, r) in ranges.iter().enumerate() {
            assert!((f(r) - (1.0 + 0.1 * k as f64)).abs() < 1e-9, "{k}");
        }
        // The cut firing: each reading as its own beam fan at its bearing.
        for m in &scans[1..] {
            assert_eq!(m.log_time, nanos(0.13));
            assert_eq!(m.json["ranges"].as_array().unwrap().len(), 9);
        }
    }

    #[test]
    fn moving_obstacles_are_shown_where_they_are() {
        let crossing = Obstacle::moving(
            Shape::circle(Vec2::new(1.5, -1.2), 0.15).unwrap(),
            Motion::ConstantVelocity {
                velocity: Vec2::new(0.0, 0.1),
            },
        )
        .unwrap();
        let mut s = setup(
            World::new(vec![crossing]).unwrap(),
            SensorKind::Ideal { count: 12 },
        );
        s.target = Vec2::new(3.0, 0.0);
        let (result, bytes) = record(&s, RecordOptions::default());
        let msgs = messages(&bytes);
        let world: Vec<_> = on(&msgs, TOPIC_WORLD).collect();
        let span = result.samples.last().unwrap().t;
        assert!(world.len() as f64 >= span - 1.0, "{} updates", world.len());
        for m in &world {
            let t = m.log_time as f64 * 1e-9;
            let e = &m.json["entities"];
            let cyl = &e[0]["cylinders"][0];
            assert!((f(&cyl["pose"]["position"]["y"]) - (-1.2 + 0.1 * t)).abs() < 1e-6);
            assert!((f(&cyl["size"]["x"]) - 0.3).abs() < 1e-6);
            assert_eq!(e[1]["id"], "target");
            assert_eq!(f(&e[1]["spheres"][0]["pose"]["position"]["x"]), 3.0);
            assert_eq!(e[2]["frame_locked"], true);
        }
    }

    #[test]
    fn force_arrows_point_along_the_forces() {
        let (result, _, msgs) = ideal_log();
        let forces: Vec<_> = on(msgs, TOPIC_FORCES).collect();
        let span = result.samples.last().unwrap().t;
        let period = RecordOptions::default().forces_period;
        assert!(forces.len() as f64 >= span / period, "{}", forces.len());
        assert!(forces.len() < result.samples.len());
        assert!(
            forces
                .iter()
                .all(|m| result.samples.iter().any(|s| nanos(s.t) == m.log_time))
        );
        // Late in the run the attractive force (Fct = 1) is a 0.5 m green arrow toward the
        // target (unless the robot sits on it).
        let m = forces[forces.len() / 2];
        let e = &m.json["entities"][0];
        let meta: BTreeMap<String, f64> = e["metadata"]
            .as_array()
            .unwrap()
            .iter()
            .map(|kv| {
                let v: f64 = kv["value"].as_str().unwrap().parse().unwrap();
                (kv["key"].as_str().unwrap().to_owned(), v)
            })
            .collect();
        let (ax, ay) = (meta["attractive_x"], meta["attractive_y"]);
        assert!((ax.hypot(ay) - 1.0).abs() < 1e-9);
        let green = e["arrows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|a| f(&a["color"]["g"]) > 0.7)
            .unwrap();
        let length = f(&green["shaft_length"]) + f(&green["head_length"]);
        assert!((length - 0.5).abs() < 1e-5, "{length}");
        let yaw = yaw_of(&green["pose"]["orientation"]);
        assert!(angle_diff(atan2(ay, ax), yaw).abs() < 1e-5);
    }

    #[test]
    fn the_path_ends_at_the_final_pose_and_grows() {
        let (result, _, msgs) = ideal_log();
        let paths: Vec<_> = on(msgs, TOPIC_PATH).collect();
        let lens: Vec<usize> = paths
            .iter()
            .map(|m| m.json["poses"].as_array().unwrap().len())
            .collect();
        assert!(lens.windows(2).all(|w| w[1] >= w[0]), "{lens:?}");
        let last = paths.last().unwrap().json["poses"]
            .as_array()
            .unwrap()
            .last()
            .unwrap()
            .clone();
        let end = result.samples.last().unwrap();
        assert!((f(&last["position"]["x"]) - end.x).abs() < 1e-6);
        assert!((f(&last["position"]["y"]) - end.y).abs() < 1e-6);
        let span = end.t;
        assert!(
            paths.len() as f64 >= span,
            "{} paths over {span} s",
            paths.len()
        );
    }
}
