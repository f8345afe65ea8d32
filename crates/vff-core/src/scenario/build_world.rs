//! Building the [`World`] from `[world]`, with its [`WorldError`]s mapped back to the keys.

use alloc::borrow::ToOwned;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;

use super::{ObstacleKind, ObstacleSpec, PathModeName, Scenario, ScenarioError, ScenarioErrorKind};
use crate::math::Vec2;
use crate::rosmap::OccupancyMap;
use crate::world::{Motion, Obstacle, PathMode, Shape, World, WorldError, WorldErrorKind};

impl Scenario {
    pub(super) fn build_world(&self, map: Option<&OccupancyMap>) -> Result<World, ScenarioError> {
        let mut obstacles = Vec::with_capacity(self.world.obstacles.len());
        for (i, spec) in self.world.obstacles.iter().enumerate() {
            obstacles.push(self.build_obstacle(i, spec)?);
        }
        if let Some(m) = map {
            let mw = m
                .to_world(self.world.unknown_is_obstacle.unwrap_or(false))
                .map_err(|e| self.world_error("world.map", None, &e))?;
            obstacles.extend(mw.obstacles().iter().cloned());
        }
        World::new(obstacles).map_err(|e| self.world_error("world.obstacles", None, &e))
    }

    fn build_obstacle(&self, i: usize, spec: &ObstacleSpec) -> Result<Obstacle, ScenarioError> {
        let path = format!("world.obstacles[{i}]");
        let motion_keys: &[&str] = &["name", "velocity", "waypoints", "speed", "mode"];
        self.check_keys(&path, spec, motion_keys)?;
        let motion = match (&spec.velocity, &spec.waypoints) {
            (Some(_), Some(_)) => {
                return Err(self.error_at(
                    &format!("{path}.waypoints"),
                    None,
                    ScenarioErrorKind::Conflict,
                    "give either `velocity` or `waypoints`, not both".to_owned(),
                ));
            }
            (Some(v), None) => {
                for k in ["speed", "mode"] {
                    if spec.given().contains(&k) {
                        return Err(self.error_at(
                            &format!("{path}.{k}"),
                            None,
                            ScenarioErrorKind::Conflict,
                            "applies only with `waypoints`".to_owned(),
                        ));
                    }
                }
                Motion::ConstantVelocity {
                    velocity: Vec2::new(v[0], v[1]),
                }
            }
            (None, Some(w)) => {
                let Some(speed) = spec.speed else {
                    return Err(self.error_at(
                        &format!("{path}.waypoints"),
                        None,
                        ScenarioErrorKind::Missing,
                        "waypoints need `speed` (m/s)".to_owned(),
                    ));
                };
                Motion::Waypoints {
                    points: w.iter().map(|p| Vec2::new(p[0], p[1])).collect(),
                    speed,
                    mode: match spec.mode {
                        None | Some(PathModeName::Loop) => PathMode::Loop,
                        Some(PathModeName::Pingpong) => PathMode::PingPong,
                    },
                }
            }
            (None, None) => {
                for k in ["speed", "mode"] {
                    if spec.given().contains(&k) {
                        return Err(self.error_at(
                            &format!("{path}.{k}"),
                            None,
                            ScenarioErrorKind::Conflict,
                            "applies only with `waypoints`".to_owned(),
                        ));
                    }
                }
                Motion::Static
            }
        };
        let shapes = if spec.kind == ObstacleKind::Cluster {
            let list = spec.shapes.as_deref().unwrap_or(&[]);
            if spec.shapes.is_none() {
                return Err(self.missing(&path, "shapes", spec.kind));
            }
            let mut shapes = Vec::with_capacity(list.len());
            for (j, s) in list.iter().enumerate() {
                let sp = format!("{path}.shapes[{j}]");
                if s.kind == ObstacleKind::Cluster {
                    return Err(self.error_at(
                        &format!("{sp}.kind"),
                        Some("\"cluster\"".to_owned()),
                        ScenarioErrorKind::Invalid,
                        "a cluster's shapes cannot be clusters".to_owned(),
                    ));
                }
                self.check_keys(&sp, s, &[])?;
                shapes.push(self.build_shape(&sp, s)?);
            }
            shapes
        } else {
            alloc::vec![self.build_shape(&path, spec)?]
        };
        Obstacle::cluster(spec.name.as_deref().unwrap_or(""), shapes, motion)
            .map_err(|e| self.world_error(&path, Some(spec), &e))
    }

    /// Every key given must belong to the kind (or be one of `extra`).
    fn check_keys(
        &self,
        path: &str,
        spec: &ObstacleSpec,
        extra: &[&str],
    ) -> Result<(), ScenarioError> {
        for k in spec.given() {
            if !spec.kind.keys().contains(&k) && !extra.contains(&k) {
                let takes = spec.kind.keys().join(", ");
                let message = if extra.is_empty()
                    && ["name", "velocity", "waypoints", "speed", "mode"].contains(&k)
                {
                    "a shape inside a cluster takes no name or motion: give them to the cluster"
                        .to_owned()
                } else {
                    format!(
                        "does not apply to kind \"{}\" (it takes: {takes})",
                        spec.kind.name()
                    )
                };
                return Err(self.error_at(
                    &format!("{path}.{k}"),
                    None,
                    ScenarioErrorKind::Conflict,
                    message,
                ));
            }
        }
        Ok(())
    }

    fn missing(&self, path: &str, key: &str, kind: ObstacleKind) -> ScenarioError {
        self.error_at(
            path,
            None,
            ScenarioErrorKind::Missing,
            format!(
                "missing key `{key}` (a {} takes: {})",
                kind.name(),
                kind.keys().join(", ")
            ),
        )
    }

    fn build_shape(&self, path: &str, s: &ObstacleSpec) -> Result<Shape, ScenarioError> {
        let v = |p: [f64; 2]| Vec2::new(p[0], p[1]);
        let r = match s.kind {
            ObstacleKind::Circle => {
                let c = s
                    .center
                    .ok_or_else(|| self.missing(path, "center", s.kind))?;
                let radius = s
                    .radius
                    .ok_or_else(|| self.missing(path, "radius", s.kind))?;
                Shape::circle(v(c), radius)
            }
            ObstacleKind::Box => {
                let c = s
                    .center
                    .ok_or_else(|| self.missing(path, "center", s.kind))?;
                let half = match (s.size, s.half_extents) {
                    (Some(_), Some(_)) => {
                        return Err(self.error_at(
                            &format!("{path}.half_extents"),
                            None,
                            ScenarioErrorKind::Conflict,
                            "give either `size` or `half_extents`, not both".to_owned(),
                        ));
                    }
                    (Some(sz), None) => v(sz) * 0.5,
                    (None, Some(h)) => v(h),
                    (None, None) => return Err(self.missing(path, "size", s.kind)),
                };
                let angle = self.angle(&format!("{path}.angle"), s.angle, s.angle_deg, 0.0)?;
                Shape::rectangle(v(c), half, angle)
            }
            ObstacleKind::Segment => {
                let a = s.from.ok_or_else(|| self.missing(path, "from", s.kind))?;
                let b = s.to.ok_or_else(|| self.missing(path, "to", s.kind))?;
                Shape::segment(v(a), v(b))
            }
            ObstacleKind::Polyline | ObstacleKind::Polygon => {
                let pts: Vec<Vec2> = s
                    .points
                    .as_ref()
                    .ok_or_else(|| self.missing(path, "points", s.kind))?
                    .iter()
                    .map(|p| v(*p))
                    .collect();
                if s.kind == ObstacleKind::Polyline {
                    Shape::polyline(&pts, s.closed.unwrap_or(false))
                } else {
                    Shape::polygon(&pts)
                }
            }
            ObstacleKind::Cluster => return Err(self.missing(path, "shapes", s.kind)),
        };
        r.map_err(|e| self.world_error(path, Some(s), &e))
    }

    /// Map a [`WorldError`] about the obstacle or shape at `path` to its key.
    fn world_error(
        &self,
        path: &str,
        spec: Option<&ObstacleSpec>,
        e: &WorldError,
    ) -> ScenarioError {
        if path == "world.map" {
            return self.map_world_error(e);
        }
        let key_of = |field: &str| -> String {
            let f = field.strip_prefix("obstacle.").unwrap_or(field);
            let f = f
                .strip_suffix(".x")
                .or_else(|| f.strip_suffix(".y"))
                .unwrap_or(f);
            let k = match f {
                "a" => "from",
                "b" => "to",
                "rotation" => {
                    if spec.is_some_and(|s| s.angle_deg.is_some()) {
                        "angle_deg"
                    } else {
                        "angle"
                    }
                }
                "half_extents" => {
                    if spec.is_some_and(|s| s.size.is_some()) {
                        "size"
                    } else {
                        "half_extents"
                    }
                }
                "motion.velocity" => "velocity",
                "motion.points" => "waypoints",
                "motion.speed" => "speed",
                other => other,
            };
            format!("{path}.{k}")
        };
        match &e.kind {
            WorldErrorKind::Param(p) => {
                let key = key_of(p.name);
                let shown = if key.ends_with(".size") {
                    2.0 * p.value
                } else {
                    p.value
                };
                self.error_at(
                    &key,
                    Some(format!("{shown}")),
                    ScenarioErrorKind::Invalid,
                    format!("expected {}", p.allowed),
                )
            }
            WorldErrorKind::PointOutOfRange { field, index } => self.error_at(
                &format!("{}[{index}]", key_of(field)),
                None,
                ScenarioErrorKind::Invalid,
                format!(
                    "expected finite coordinates within +-{} m",
                    crate::world::MAX_COORD
                ),
            ),
            WorldErrorKind::TooFewPoints { field, got, min } => self.error_at(
                &key_of(field),
                None,
                ScenarioErrorKind::Invalid,
                format!(
                    "has {got} points, a {} needs at least {min}",
                    spec.map_or("shape", |s| s.kind.name())
                ),
            ),
            WorldErrorKind::RepeatedPoint { field, index } => self.error_at(
                &format!("{}[{index}]", key_of(field)),
                None,
                ScenarioErrorKind::Invalid,
                "repeats the point before it (zero-length edge)".to_owned(),
            ),
            WorldErrorKind::ZeroArea { field } => self.error_at(
                &key_of(field),
                None,
                ScenarioErrorKind::Invalid,
                "the polygon encloses no area".to_owned(),
            ),
            WorldErrorKind::NotConvex { field, vertex } => self.error_at(
                &key_of(field),
                None,
                ScenarioErrorKind::Invalid,
                format!("not convex at vertex {vertex}"),
            ),
            WorldErrorKind::SelfIntersecting { field, edge, other } => self.error_at(
                &key_of(field),
                None,
                ScenarioErrorKind::Invalid,
                format!("not a simple polygon: edges {edge} and {other} intersect"),
            ),
            WorldErrorKind::EmptyCluster => self.error_at(
                &format!("{path}.shapes"),
                None,
                ScenarioErrorKind::Invalid,
                "a cluster needs at least one shape".to_owned(),
            ),
            WorldErrorKind::TooLarge { .. } => {
                self.error_at(path, None, ScenarioErrorKind::Invalid, e.kind.to_string())
            }
        }
    }

    /// An error in the world made of the loaded map: located at `world.map` (the map has no
    /// keys in the scenario), naming the map file and the map's own field.
    fn map_world_error(&self, e: &WorldError) -> ScenarioError {
        use crate::error::Number;
        let file = self.world.map.as_deref().unwrap_or("");
        let what = match &e.kind {
            WorldErrorKind::TooLarge {
                field: "map.boxes",
                value,
                max,
            } => format!(
                "its occupied cells merge into {value} boxes, more than the {max} a map world \
                 may have (a map this fragmented needs fewer, larger occupied areas)"
            ),
            WorldErrorKind::TooLarge { field, value, max } => format!(
                "its `{}` = {value} is too large (at most {max})",
                field.strip_prefix("map.").unwrap_or(field)
            ),
            // The map's YAML fields, as the file writes them.
            WorldErrorKind::Param(p) if p.name.starts_with("map.") => format!(
                "its `{}` = {} is invalid: expected {}",
                p.name["map.".len()..].replace("origin.yaw", "origin[2]"),
                Number(p.value),
                p.allowed
            ),
            // A cell's box: from the resolution and the origin.
            WorldErrorKind::Param(p) => format!(
                "a cell box gets `{}` = {}, expected {}: check the map's resolution and origin",
                p.name.strip_prefix("obstacle.").unwrap_or(p.name),
                Number(p.value),
                p.allowed
            ),
            other => other.to_string(),
        };
        self.error_at(
            "world.map",
            None,
            ScenarioErrorKind::Invalid,
            format!("map `{file}`: {what}"),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::parse;
    use super::*;
    use crate::math::Pose2;

    #[test]
    fn a_map_scenario_needs_the_loaded_map_and_adds_its_obstacles() {
        use crate::rosmap::{MapYaml, OccupancyMap, parse_pgm};
        let text = "[world]\nmap = \"m.yaml\"\n[robot]\nstart = [0.25, 0.25, 0]\n[target]\nposition = [1.75, 0.25]\n[[world.obstacles]]\nkind = \"circle\"\ncenter = [1.0, 1.5]\nradius = 0.1\n";
        let s = parse(text).unwrap();
        let e = s.to_setup().unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("world.map", Some(2)));
        let yaml = MapYaml::parse("image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n").unwrap();
        // 4 x 4 pixels, one occupied at the top-left (map cell (0, 3)).
        let mut bytes = b"P5\n4 4\n255\n".to_vec();
        bytes.extend_from_slice(&[0, 254, 254, 254]);
        bytes.extend_from_slice(&[254; 12]);
        let map = OccupancyMap::from_ros(&yaml, &parse_pgm(&bytes).unwrap()).unwrap();
        let setup = s.to_setup_with_map(Some(&map)).unwrap();
        assert_eq!(setup.world.len(), 2);
        assert!(setup.world.contains_point(Vec2::new(0.25, 1.75), 0.0));
        let mut out = s.clone();
        out.set_override("target.position", "[2.5, 0.25]").unwrap();
        let e = out.to_setup_with_map(Some(&map)).unwrap_err();
        assert!(e.to_string().contains("outside the map"), "{e}");
    }

    #[test]
    fn map_world_errors_name_the_map_file_and_its_own_fields() {
        use crate::rosmap::{MapYaml, OccupancyMap, parse_pgm};
        let text = "[world]\nmap = \"m.yaml\"\n[robot]\nstart = [0.25, 0.25, 0]\n[target]\nposition = [1.75, 0.25]\n";
        let s = parse(text).unwrap();
        // A resolution no world can hold, printed short.
        let yaml = MapYaml::parse("image: m.pgm\nresolution: 1e300\norigin: [0, 0, 0]\n").unwrap();
        let mut bytes = b"P5\n2 2\n255\n".to_vec();
        bytes.extend_from_slice(&[0, 254, 254, 254]);
        {
            let map = OccupancyMap::from_ros(&yaml, &parse_pgm(&bytes).unwrap()).unwrap();
            let e = s.to_setup_with_map(Some(&map)).unwrap_err();
            let shown = e.to_string();
            assert_eq!(e.key, "world.map", "{shown}");
            assert!(
                shown.contains("map `m.yaml`") && shown.contains("1e300"),
                "{shown}"
            );
            assert!(
                !shown.contains("world.map.map") && shown.len() < 300,
                "{shown}"
            );
        }
        // A checkerboard: one box per occupied cell, past the limit.
        let mut map = OccupancyMap::new(1024, 1024, 0.05, Pose2::default()).unwrap();
        for iy in 0..1024 {
            for ix in 0..1024 {
                assert!(map.set(ix, iy, if (ix + iy) % 2 == 0 { 100 } else { 0 }));
            }
        }
        let e = s.to_setup_with_map(Some(&map)).unwrap_err();
        let shown = e.to_string();
        assert_eq!((e.key.as_str(), e.line), ("world.map", Some(2)), "{shown}");
        assert!(
            shown.contains("map `m.yaml`") && shown.contains("524288 boxes"),
            "{shown}"
        );
    }
}
