//! The writers of the `Encoder`: one message of one topic each, written by hand as JSON
//! into the encoder's reused buffer and handed to the mcap writer.

use alloc::format;
use std::io::{Seek, Write};

use mcap::records::MessageHeader;

use vff_core::math::{Pose2, Vec2, angle_diff, atan2, norm, wrap_angle};
use vff_core::sim::{ReadingRecord, SensorKind};
use vff_core::vff::Forces;
use vff_core::world::{Geometry, Obstacle};

use super::super::json::{
    PushStr, arrow, base64, color, empty_lists, entity_head, fix, int, line, list, num, pose,
    quat_yaw, string, time, vec3,
};
use super::super::{
    COLOR_ATTRACTIVE, COLOR_MOVING, COLOR_REPULSIVE, COLOR_RESULTANT, COLOR_ROBOT, COLOR_STATIC,
    COLOR_TARGET, FRAME_ROBOT, FRAME_WORLD, IDEAL_FAN_WIDTH, OBSTACLE_HEIGHT, PATH_TURN_RESOLUTION,
    ROBOT_HEIGHT, RecordError, no_echo_range,
};
use super::{Encoder, GridFrame, fresh_intensity, nanos};

impl<W: Write + Seek> Encoder<W> {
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
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"timestamp\":");
        time(&mut s, ns);
        s.push_str(",\"parent_frame_id\":");
        string(&mut s, parent);
        s.push_str(",\"child_frame_id\":");
        string(&mut s, child);
        s.push_str(",\"translation\":");
        vec3(&mut s, num, p.x, p.y, 0.0);
        s.push_str(",\"rotation\":");
        quat_yaw(&mut s, num, p.theta);
        s.push(b'}');
        self.emit(self.ch.tf, ns, &s);
        self.buf = s;
    }

    pub(super) fn write_pose(&mut self, t: f64, p: Pose2) {
        let ns = nanos(t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"timestamp\":");
        time(&mut s, ns);
        s.push_str(",\"frame_id\":\"world\",\"pose\":");
        pose(&mut s, num, p.x, p.y, 0.0, p.theta);
        s.push(b'}');
        self.emit(self.ch.pose, ns, &s);
        self.buf = s;
        self.pose_written = Some(t);
    }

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
        }
    }

    pub(super) fn write_path(&mut self, t: f64) {
        let ns = nanos(t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"timestamp\":");
        time(&mut s, ns);
        s.push_str(",\"frame_id\":\"world\",\"poses\":[");
        for (i, p) in self.path.iter().enumerate() {
            if i > 0 {
                s.push(b',');
            }
            pose(&mut s, fix, p.x, p.y, 0.0, p.theta);
        }
        if let Some(last) = self.last_sample {
            let lp = Pose2::new(last.x, last.y, last.theta);
            if self.path.last() != Some(&lp) {
                if !self.path.is_empty() {
                    s.push(b',');
                }
                pose(&mut s, fix, lp.x, lp.y, 0.0, lp.theta);
            }
        }
        s.push_str("]}");
        self.emit(self.ch.path, ns, &s);
        self.buf = s;
        self.path_written = Some(t);
    }

    pub(super) fn write_grid(&mut self, g: &GridFrame) {
        let meta = g.meta;
        let ns = nanos(g.t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"timestamp\":");
        time(&mut s, ns);
        s.push_str(",\"frame_id\":\"world\",\"pose\":");
        pose(&mut s, num, meta.origin.x, meta.origin.y, 0.0, 0.0);
        s.push_str(",\"column_count\":");
        int(&mut s, meta.width as u64);
        s.push_str(",\"cell_size\":{\"x\":");
        num(&mut s, meta.cell_size);
        s.push_str(",\"y\":");
        num(&mut s, meta.cell_size);
        s.push_str("},\"row_stride\":");
        int(&mut s, meta.width as u64);
        s.push_str(
            ",\"cell_stride\":1,\"fields\":[{\"name\":\"cv\",\"offset\":0,\"type\":1}],\"data\":\"",
        );
        base64(&mut s, &g.cells);
        s.push_str("\"}");
        self.emit(self.ch.grid, ns, &s);
        self.buf = s;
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
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"timestamp\":");
        time(&mut s, ns);
        s.push_str(",\"frame_id\":\"world\",\"pose\":");
        pose(&mut s, fix, origin.x, origin.y, 0.0, bearing);
        s.push_str(",\"start_angle\":");
        fix(&mut s, -0.5 * width);
        s.push_str(",\"end_angle\":");
        fix(&mut s, 0.5 * width);
        s.push_str(",\"ranges\":[");
        for i in 0..rays {
            if i > 0 {
                s.push(b',');
            }
            fix(&mut s, range);
        }
        s.push_str("],\"intensities\":[");
        for i in 0..rays {
            if i > 0 {
                s.push(b',');
            }
            fix(&mut s, intensity);
        }
        s.push_str("]}");
        self.emit(self.ch.sonar, ns, &s);
        self.buf = s;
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
            let mut s = core::mem::take(&mut self.buf);
            s.clear();
            s.push_str("{\"timestamp\":");
            time(&mut s, ns);
            s.push_str(",\"frame_id\":\"world\",\"pose\":");
            pose(&mut s, fix, p.x, p.y, 0.0, p.theta);
            s.push_str(",\"start_angle\":0,\"end_angle\":");
            fix(&mut s, step * (n - 1) as f64);
            s.push_str(",\"ranges\":[");
            for (i, &(range, _)) in rays.iter().enumerate() {
                if i > 0 {
                    s.push(b',');
                }
                fix(&mut s, range);
            }
            s.push_str("],\"intensities\":[");
            for (i, &(_, intensity)) in rays.iter().enumerate() {
                if i > 0 {
                    s.push(b',');
                }
                s.push(if intensity > 0.0 { b'1' } else { b'0' });
            }
            s.push_str("]}");
            self.emit(self.ch.sonar, ns, &s);
            self.buf = s;
        }
        self.ring = rays;
        whole
    }

    pub(super) fn write_forces(&mut self, t: f64, p: Pose2, f: Forces) {
        self.forces_written = Some(t);
        let ns = nanos(t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"deletions\":[],\"entities\":[");
        entity_head(&mut s, ns, FRAME_WORLD, "forces", false);
        s.push_str("\"metadata\":[");
        let parts = [
            ("repulsive", f.repulsive),
            ("attractive", f.attractive),
            ("resultant", f.resultant),
        ];
        for (i, (name, v)) in parts.iter().enumerate() {
            if i > 0 {
                s.push(b',');
            }
            for (j, (axis, c)) in [("x", v.x), ("y", v.y)].into_iter().enumerate() {
                if j > 0 {
                    s.push(b',');
                }
                let _ = write!(s, "{{\"key\":\"{name}_{axis}\",\"value\":\"");
                num(&mut s, c);
                s.push_str("\"}");
            }
        }
        s.push_str("],\"arrows\":[");
        let mut first = true;
        for (v, color) in [
            (f.repulsive, COLOR_REPULSIVE),
            (f.attractive, COLOR_ATTRACTIVE),
            (f.resultant, COLOR_RESULTANT),
        ] {
            let length = norm(v) * self.force_scale;
            if !(length.is_finite() && length > 1e-6) {
                continue;
            }
            if !first {
                s.push(b',');
            }
            first = false;
            arrow(&mut s, p.x, p.y, atan2(v.y, v.x), length, color);
        }
        s.push_str("],");
        empty_lists(&mut s, &["cubes", "spheres", "cylinders", "lines"]);
        s.push_str(",\"triangles\":[],\"texts\":[],\"models\":[]}]}");
        self.emit(self.ch.forces, ns, &s);
        self.buf = s;
    }

    pub(super) fn write_world(&mut self, t: f64) {
        let ns = nanos(t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"deletions\":[],\"entities\":[");
        for (i, o) in self.scene.obstacles.iter().enumerate() {
            obstacle_entity(&mut s, ns, t, i, o);
            s.push(b',');
        }
        // The target.
        entity_head(&mut s, ns, FRAME_WORLD, "target", false);
        s.push_str("\"metadata\":[],\"arrows\":[],\"cubes\":[],\"spheres\":[{\"pose\":");
        let tg = self.scene.target;
        let d = 2.0 * self.scene.goal_tolerance;
        pose(&mut s, fix, tg.x, tg.y, 0.5 * d, 0.0);
        s.push_str(",\"size\":");
        vec3(&mut s, fix, d, d, d);
        s.push_str(",\"color\":");
        color(&mut s, COLOR_TARGET);
        s.push_str(
            "}],\"cylinders\":[],\"lines\":[],\"triangles\":[],\"texts\":[],\"models\":[]},",
        );
        // The robot's footprint, following the robot frame.
        entity_head(&mut s, ns, FRAME_ROBOT, "robot", true);
        s.push_str("\"metadata\":[],\"arrows\":[");
        let r = self.scene.robot_radius;
        arrow(&mut s, 0.0, 0.0, 0.0, 1.5 * r, COLOR_ROBOT);
        s.push_str("],\"cubes\":[],\"spheres\":[],\"cylinders\":[{\"pose\":");
        pose(&mut s, fix, 0.0, 0.0, 0.5 * ROBOT_HEIGHT, 0.0);
        s.push_str(",\"size\":");
        vec3(&mut s, fix, 2.0 * r, 2.0 * r, ROBOT_HEIGHT);
        s.push_str(",\"bottom_scale\":1,\"top_scale\":1,\"color\":");
        color(&mut s, COLOR_ROBOT);
        s.push_str("}],\"lines\":[],\"triangles\":[],\"texts\":[],\"models\":[]}]}");
        self.emit(self.ch.world, ns, &s);
        self.buf = s;
        self.world_written = t;
    }
}

/// One obstacle as a `SceneEntity` placed as at time `t`.
fn obstacle_entity(s: &mut Vec<u8>, ns: u64, t: f64, index: usize, o: &Obstacle) {
    let moving = !o.motion().is_static();
    let c = if moving { COLOR_MOVING } else { COLOR_STATIC };
    let d = o.pose_at(t).position();
    let id = format!("obstacle/{index}");
    entity_head(s, ns, FRAME_WORLD, &id, false);
    s.push_str("\"metadata\":[{\"key\":\"name\",\"value\":");
    string(s, o.name());
    s.push_str("},{\"key\":\"moving\",\"value\":");
    s.push_str(if moving { "\"true\"" } else { "\"false\"" });
    s.push_str("}],\"arrows\":[],\"cubes\":[");
    let shapes = o.shapes();
    list(s, shapes, |s, sh| match sh.geometry() {
        Geometry::Rectangle {
            center,
            half_extents,
            rotation,
        } => {
            s.push_str("{\"pose\":");
            pose(
                s,
                fix,
                center.x + d.x,
                center.y + d.y,
                0.5 * OBSTACLE_HEIGHT,
                *rotation,
            );
            s.push_str(",\"size\":");
            vec3(
                s,
                fix,
                2.0 * half_extents.x,
                2.0 * half_extents.y,
                OBSTACLE_HEIGHT,
            );
            s.push_str(",\"color\":");
            color(s, c);
            s.push(b'}');
            true
        }
        _ => false,
    });
    s.push_str("],\"spheres\":[],\"cylinders\":[");
    list(s, shapes, |s, sh| match sh.geometry() {
        Geometry::Circle { center, radius } => {
            s.push_str("{\"pose\":");
            pose(
                s,
                fix,
                center.x + d.x,
                center.y + d.y,
                0.5 * OBSTACLE_HEIGHT,
                0.0,
            );
            s.push_str(",\"size\":");
            vec3(s, fix, 2.0 * radius, 2.0 * radius, OBSTACLE_HEIGHT);
            s.push_str(",\"bottom_scale\":1,\"top_scale\":1,\"color\":");
            color(s, c);
            s.push(b'}');
            true
        }
        _ => false,
    });
    s.push_str("],\"lines\":[");
    list(s, shapes, |s, sh| match sh.geometry() {
        Geometry::Segment { a, b } => {
            line(s, 0, d, &[*a, *b], c);
            true
        }
        Geometry::Polyline { points, closed } => {
            line(s, if *closed { 1 } else { 0 }, d, points, c);
            true
        }
        Geometry::ConvexPolygon { points } | Geometry::Polygon { points } => {
            line(s, 1, d, points, c);
            true
        }
        _ => false,
    });
    s.push_str("],\"triangles\":[],\"texts\":[],\"models\":[]}");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::tests::{
        decode_base64, f, ideal_log, messages, ns_of, on, post, record, setup, yaw_of,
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
