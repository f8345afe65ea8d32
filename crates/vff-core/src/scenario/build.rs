//! Building the simulation [`Setup`]: [`Scenario::to_setup`] and the per-section builders.

use alloc::borrow::ToOwned;
use alloc::format;
use alloc::string::ToString;

use super::shared::{self, SectionError};
use super::{
    DEFAULT_GRID_MARGIN, DEFAULT_SENSOR_COUNT, EchoModelName, Scenario, ScenarioError,
    ScenarioErrorKind, SensorKindName, SimModeName,
};
use crate::error::positive;
use crate::escape::EscapeConfig;
use crate::grid::GridConfig;
use crate::math::{Pose2, Vec2};
use crate::navigator::{NavigatorConfig, SensorLayoutConfig};
use crate::readings::ReadingConfig;
use crate::rosmap::OccupancyMap;
use crate::safety::SafetyConfig;
use crate::sim::{RobotConfig, SensorKind, Setup, SimConfig, SimError, SimMode};
use crate::sonar::{EchoModel, SonarModel};
use crate::world::World;

impl Scenario {
    /// A shared section's error, located in this file.
    pub(super) fn section_error(&self, e: SectionError) -> ScenarioError {
        self.error_at(&e.key, e.value, e.kind, e.message)
    }

    /// A count: every one of them (sizes, rays, windows, directions) needs at least 1.
    fn usize_of(&self, key: &str, v: Option<i64>, default: usize) -> Result<usize, ScenarioError> {
        shared::count(key, v, default).map_err(|e| self.section_error(e))
    }

    /// An angle given in radians as `key` or in degrees as `key_deg`.
    pub(super) fn angle(
        &self,
        key: &str,
        rad: Option<f64>,
        deg: Option<f64>,
        default: f64,
    ) -> Result<f64, ScenarioError> {
        shared::angle(key, rad, deg, default).map_err(|e| self.section_error(e))
    }

    /// Build the simulation [`Setup`] (no ROS map: `world.map` must be unset).
    pub fn to_setup(&self) -> Result<Setup, ScenarioError> {
        self.to_setup_with_map(None)
    }

    /// Build the simulation [`Setup`], with the ROS map that `world.map` names already loaded
    /// by the caller (its occupied cells become box obstacles after the scenario's own
    /// obstacles, so obstacle indices of the file are kept). Every engine validation runs;
    /// errors point at the key in the file. Start or target inside an obstacle, outside the
    /// grid or outside the map are errors too.
    pub fn to_setup_with_map(&self, map: Option<&OccupancyMap>) -> Result<Setup, ScenarioError> {
        if self.world.map.is_some() && map.is_none() {
            return Err(self.error_at(
                "world.map",
                None,
                ScenarioErrorKind::Missing,
                "the map file is not loaded: the caller must load it and use to_setup_with_map"
                    .to_owned(),
            ));
        }
        // Robot and target.
        let robot_default = RobotConfig::default();
        let start = self
            .robot
            .start
            .map_or(robot_default.start, |s| Pose2::new(s[0], s[1], s[2]));
        let radius = self.robot.radius.unwrap_or(robot_default.radius);
        let _ = positive("robot.radius", radius).map_err(|e| self.param_error(&e))?;
        let target = match self.target.position {
            Some(p) => Vec2::new(p[0], p[1]),
            None => {
                return Err(self.error_at(
                    "target.position",
                    None,
                    ScenarioErrorKind::Missing,
                    "missing: every scenario needs `position = [x, y]` in [target]".to_owned(),
                ));
            }
        };
        for (key, why) in shared::only_in_robot_configs() {
            let written = match *key {
                "controller.goal_tolerance" => self.controller.goal_tolerance.is_some(),
                _ => false,
            };
            if written {
                return Err(self.error_at(
                    key,
                    None,
                    ScenarioErrorKind::Conflict,
                    format!("not a scenario key: {why}"),
                ));
            }
        }
        let controller = shared::controller(&self.controller, self.target.tolerance);
        let vff = shared::vff(&self.vff).map_err(|e| self.section_error(e))?;
        // Sensor.
        let s = &self.sensor;
        let count = self.usize_of("sensor.count", s.count, DEFAULT_SENSOR_COUNT)?;
        let sensor = match s.kind.unwrap_or(SensorKindName::Rotating) {
            SensorKindName::Rotating => {
                if s.count.is_some() {
                    return Err(self.error_at(
                        "sensor.count",
                        None,
                        ScenarioErrorKind::Conflict,
                        "applies only to sensor.kind = \"ring\" or \"ideal\"".to_owned(),
                    ));
                }
                SensorKind::Rotating
            }
            SensorKindName::Ring => SensorKind::Ring { count },
            SensorKindName::Ideal => SensorKind::Ideal { count },
        };
        let sd = SonarModel::default();
        let sonar = SonarModel {
            beam_width: self.angle(
                "sensor.beam_width",
                s.beam_width,
                s.beam_width_deg,
                sd.beam_width,
            )?,
            rays: self.usize_of("sensor.rays", s.rays, sd.rays)?,
            min_range: s.min_range.unwrap_or(sd.min_range),
            max_range: s.max_range.unwrap_or(sd.max_range),
            quantum: s.quantum.unwrap_or(sd.quantum),
            noise_std: s.noise_std.unwrap_or(sd.noise_std),
            miss_probability: s.miss_probability.unwrap_or(sd.miss_probability),
            echo_model: match s.echo_model {
                None => sd.echo_model,
                Some(EchoModelName::Acoustic) => EchoModel::Acoustic,
                Some(EchoModelName::Nearest) => EchoModel::Nearest,
            },
            critical_angle: self.angle(
                "sensor.critical_angle",
                s.critical_angle,
                s.critical_angle_deg,
                sd.critical_angle,
            )?,
            edge_strength: s.edge_strength.unwrap_or(sd.edge_strength),
            diffuse_strength: s.diffuse_strength.unwrap_or(sd.diffuse_strength),
            firing_groups: self.usize_of(
                "sensor.firing_groups",
                s.firing_groups,
                sd.firing_groups,
            )?,
        };
        // The sonar first: the grid's cone update takes half its beam width.
        sonar.validate().map_err(|e| self.param_error(&e))?;
        if s.firing_groups.is_some() && !matches!(sensor, SensorKind::Ring { .. }) {
            return Err(self.error_at(
                "sensor.firing_groups",
                None,
                ScenarioErrorKind::Conflict,
                "applies only to sensor.kind = \"ring\"".to_owned(),
            ));
        }
        if let SensorKind::Ring { count } = sensor
            && sonar.firing_groups > count
        {
            return Err(self.error_at(
                "sensor.firing_groups",
                None,
                ScenarioErrorKind::Conflict,
                format!("at most sensor.count ({count})"),
            ));
        }
        // Schedule and reading table. A ring or the ideal sensor reads `count` fixed
        // bearings: one table slot each, unless the file says otherwise. With the safety
        // governor on (the default) the readings go where the robot drives; without it, the
        // paper's schedule.
        let default_directions = match sensor {
            SensorKind::Ring { count } | SensorKind::Ideal { count } => count,
            SensorKind::Rotating => ReadingConfig::default().directions,
        };
        let governed = shared::governed(&self.safety, self.is_continuous());
        let (schedule, readings) = shared::schedule(&self.schedule, default_directions, governed)
            .map_err(|e| self.section_error(e))?;
        // Simulation.
        let m = &self.sim;
        let md = SimConfig::default();
        let sim = SimConfig {
            mode: match m.mode {
                None => md.mode,
                Some(SimModeName::Sampled) => SimMode::Sampled,
                Some(SimModeName::Continuous) => SimMode::Continuous,
            },
            control_period: m.control_period.unwrap_or(md.control_period),
            t_max: m.t_max.unwrap_or(md.t_max),
            rtol: m.rtol.unwrap_or(md.rtol),
            atol: m.atol.unwrap_or(md.atol),
            seed: match m.seed {
                None => md.seed,
                Some(seed) => u64::try_from(seed).map_err(|_| {
                    self.error_at(
                        "sim.seed",
                        Some(seed.to_string()),
                        ScenarioErrorKind::Invalid,
                        "expected an integer >= 0".to_owned(),
                    )
                })?,
            },
            stuck_time: m.stuck_time.unwrap_or(md.stuck_time),
            stuck_distance: m.stuck_distance.unwrap_or(md.stuck_distance),
            after_arrival: m.after_arrival.unwrap_or(md.after_arrival),
            zigzag_threshold: m.zigzag_threshold.unwrap_or(md.zigzag_threshold),
        };
        // World.
        let world = self.build_world(map)?;
        // Grid.
        let grid = self.build_grid(&world, start.position(), target, &sonar)?;
        let continuous = sim.mode == SimMode::Continuous;
        // What a reading proves free: with the acoustic model a flat wall at a grazing angle
        // is silent beyond the diffuse echo's reach.
        let free_range = match sensor {
            SensorKind::Rotating | SensorKind::Ring { .. }
                if sonar.echo_model == EchoModel::Acoustic =>
            {
                sonar.diffuse_range()
            }
            _ => SafetyConfig::default().free_range,
        };
        let (safety, escape) = self.build_safety_escape(radius, continuous, free_range)?;
        let vfh = shared::vfh(&self.vfh, radius).map_err(|e| self.section_error(e))?;
        vfh.validate().map_err(|e| self.param_error(&e))?;
        let method = shared::method(&self.navigator);
        let navigator = NavigatorConfig {
            grid,
            readings,
            schedule,
            layout: SensorLayoutConfig {
                layout: sensor.layout(),
                max_range: sonar.max_range,
                beam_half_angle: sensor.beam_half_angle(&sonar),
            },
            vff,
            controller,
            safety,
            escape,
            method,
            vfh,
        };
        let setup = Setup {
            world,
            robot: RobotConfig { start, radius },
            target,
            navigator,
            sensor,
            sonar,
            sim,
        };
        self.check(&setup, map)?;
        Ok(setup)
    }

    /// The engine's validations of a whole setup ([`sim::check`], the same `sim::run`
    /// makes before running), plus the start and the target inside the ROS map.
    fn check(&self, setup: &Setup, map: Option<&OccupancyMap>) -> Result<(), ScenarioError> {
        if setup.sim.mode == SimMode::Continuous {
            // Written at all, even at its default, a sampled-only key is a mistake here.
            for &(key, why) in &crate::sim::SAMPLED_ONLY {
                let written = match key {
                    "vff.force_source" => self.vff.force_source.is_some(),
                    "vff.window" => self.vff.window.is_some(),
                    "controller.steer_filter_tau" => self.controller.steer_filter_tau.is_some(),
                    _ => false,
                };
                if written {
                    let e = SimError::NotInContinuousMode { key, why };
                    return Err(self.locate_sim_error(&e));
                }
            }
        }
        let _ = crate::sim::check(setup).map_err(|e| self.locate_sim_error(&e))?;
        let Some(m) = map else {
            return Ok(());
        };
        for (what, p) in [
            ("robot.start", setup.robot.start.position()),
            ("target.position", setup.target),
        ] {
            let local = m.origin().to_local(p);
            let w = m.width() as f64 * m.resolution();
            let h = m.height() as f64 * m.resolution();
            if !(local.x >= 0.0 && local.y >= 0.0 && local.x <= w && local.y <= h) {
                return Err(self.error_at(
                    what,
                    None,
                    ScenarioErrorKind::Invalid,
                    format!("outside the map ({w} m x {h} m from its origin)"),
                ));
            }
        }
        Ok(())
    }

    fn is_continuous(&self) -> bool {
        self.sim.mode == Some(SimModeName::Continuous)
    }

    /// `[safety]` and `[escape]` for a robot of `radius` m. In continuous mode (the paper's
    /// model, which has neither) both default to off.
    fn build_safety_escape(
        &self,
        radius: f64,
        continuous: bool,
        free_range: f64,
    ) -> Result<(SafetyConfig, EscapeConfig), ScenarioError> {
        let safety = shared::safety(&self.safety, radius, continuous, free_range)
            .map_err(|e| self.section_error(e))?;
        let escape = shared::escape(&self.escape, radius).map_err(|e| self.section_error(e))?;
        safety.validate().map_err(|err| self.param_error(&err))?;
        escape.validate().map_err(|err| self.param_error(&err))?;
        Ok((safety, escape))
    }

    fn build_grid(
        &self,
        world: &World,
        start: Vec2,
        target: Vec2,
        sonar: &SonarModel,
    ) -> Result<GridConfig, ScenarioError> {
        let g = &self.grid;
        let gd = GridConfig::default();
        let cell_size = g.cell_size.unwrap_or(gd.cell_size);
        let _ = positive("grid.cell_size", cell_size).map_err(|e| self.param_error(&e))?;
        let margin = g.margin.unwrap_or(DEFAULT_GRID_MARGIN);
        let _ =
            crate::error::non_negative("grid.margin", margin).map_err(|e| self.param_error(&e))?;
        // The automatic box: world bounds, start and target, plus the margin.
        let mut lo = Vec2::new(start.x.min(target.x), start.y.min(target.y));
        let mut hi = Vec2::new(start.x.max(target.x), start.y.max(target.y));
        if let Some(b) = world.bounds() {
            lo = Vec2::new(lo.x.min(b.min.x), lo.y.min(b.min.y));
            hi = Vec2::new(hi.x.max(b.max.x), hi.y.max(b.max.y));
        }
        lo -= Vec2::new(margin, margin);
        hi += Vec2::new(margin, margin);
        let origin = match g.origin {
            Some(o) => Vec2::new(o[0], o[1]),
            None => Vec2::new(
                libm::floor(lo.x / cell_size) * cell_size,
                libm::floor(lo.y / cell_size) * cell_size,
            ),
        };
        let cells = |extent: f64| -> i64 {
            let n = libm::ceil(extent / cell_size - 1e-9);
            if n.is_finite() && n >= 1.0 {
                (n as i64).min(i64::from(u32::MAX))
            } else {
                1
            }
        };
        let auto_w = cells(hi.x - origin.x);
        let auto_h = cells(hi.y - origin.y);
        let geometry = shared::GridGeometry {
            origin,
            width: usize::try_from(auto_w).unwrap_or(1),
            height: usize::try_from(auto_h).unwrap_or(1),
        };
        let kind = self.sensor.kind.unwrap_or(SensorKindName::Rotating);
        let cfg = shared::grid(g, kind, 0.5 * sonar.beam_width, geometry)
            .map_err(|e| self.section_error(e))?;
        cfg.validate().map_err(|e| {
            // A size the user did not write (the automatic grid, saturated at u32::MAX for
            // a huge world) is not theirs to blame: say what made it and what to set.
            let automatic = match e.name {
                "grid.width" => g.width.is_none(),
                "grid.height" => g.height.is_none(),
                _ => false,
            };
            if !automatic {
                return self.param_error(&e);
            }
            let key = if g.cell_size.is_some() {
                "grid.cell_size"
            } else {
                "grid"
            };
            self.error_at(
                key,
                None,
                ScenarioErrorKind::Invalid,
                format!(
                    "the automatic grid, {} x {} cells of {} m covering the world, the start \
                     and the target, is larger than the {} cells a grid may have; set a \
                     larger grid.cell_size, or grid.width, grid.height and grid.origin",
                    auto_w,
                    auto_h,
                    crate::error::Number(cell_size),
                    crate::grid::MAX_CELLS
                ),
            )
        })?;
        Ok(cfg)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{MIN, parse, setup_of};
    use super::super::{GridUpdateName, default_grid_update};
    use super::*;
    use crate::control::ControllerParams;
    use crate::escape::EscapeMode;
    use crate::grid::{ConeUpdate, GridSource, GridUpdate};
    use crate::vff::VffParams;

    #[test]
    fn ring_and_ideal_sensors_get_one_table_slot_per_bearing() {
        let text = "[target]\nposition = [2, 0]\n[sensor]\nkind = \"ring\"\ncount = 24\n";
        let setup = Scenario::from_toml_str(text, "t.toml")
            .unwrap()
            .to_setup()
            .unwrap();
        assert_eq!(setup.navigator.readings.directions, 24);
        let text =
            "[target]\nposition = [2, 0]\n[sensor]\nkind = \"ideal\"\n[schedule]\ndirections = 8\n";
        let setup = Scenario::from_toml_str(text, "t.toml")
            .unwrap()
            .to_setup()
            .unwrap();
        assert_eq!(
            setup.navigator.readings.directions, 8,
            "an explicit value wins"
        );
        let text = "[target]\nposition = [2, 0]\n";
        let setup = Scenario::from_toml_str(text, "t.toml")
            .unwrap()
            .to_setup()
            .unwrap();
        assert_eq!(setup.navigator.readings.directions, 10);
    }

    #[test]
    fn omitted_keys_take_the_engine_defaults() {
        let setup = setup_of(MIN).unwrap();
        let n = &setup.navigator;
        assert_eq!(n.controller, ControllerParams::default());
        assert_eq!(n.vff, VffParams::default());
        // The navigator's defaults: the governor on, the readings where the robot drives.
        assert_eq!(n.schedule, NavigatorConfig::default().schedule);
        assert!(n.safety.enabled);
        assert_eq!(n.safety.robot_radius, setup.robot.radius);
        assert_eq!(n.escape.mode, EscapeMode::Off);
        assert_eq!(n.readings, ReadingConfig::default());
        assert_eq!(setup.sonar, SonarModel::default());
        assert_eq!(setup.sim, SimConfig::default());
        assert_eq!(setup.robot, RobotConfig::default());
        assert_eq!(setup.sensor, SensorKind::Rotating);
        let g = GridConfig::default();
        assert_eq!(
            (
                n.grid.cell_size,
                n.grid.cv_max,
                n.grid.increment,
                n.grid.decrement
            ),
            (g.cell_size, g.cv_max, g.increment, g.decrement)
        );
        assert_eq!(n.grid.conical, None);
        assert_eq!(n.grid.decay, None);
    }

    #[test]
    fn automatic_grid_covers_world_start_and_target_with_the_margin() {
        let text = "[robot]\nstart = [0, 0, 0]\n[target]\nposition = [3.0, 1.0]\n[[world.obstacles]]\nkind = \"circle\"\ncenter = [1.0, -2.0]\nradius = 0.5\n";
        let g = setup_of(text).unwrap().navigator.grid;
        // x from 0 - 2 to 3 + 2 (7 m); y from -2.5 - 2 to 1 + 2 (7.5 m), in 0.1 m cells.
        assert!(
            (g.origin.x - -2.0).abs() < 1e-9 && (g.origin.y - -4.5).abs() < 1e-9,
            "{:?}",
            g.origin
        );
        assert_eq!((g.width, g.height), (70, 75));
    }

    #[test]
    fn count_and_automatic_grid_errors_name_what_the_user_wrote() {
        let e = setup_of("[target]\nposition = [1, 0]\n[sensor]\nrays = 4294967296\n").unwrap_err();
        assert_eq!(e.key, "sensor.rays");
        assert!(e.message.contains("1..=4294967295"), "{e}");
        let e = setup_of("[target]\nposition = [1, 0]\n[sensor]\nrays = 0\n").unwrap_err();
        assert!(e.message.contains("1..=4294967295"), "{e}");
        // A target 1e8 m away: the automatic grid cannot be sized.
        let e = setup_of("[target]\nposition = [1e8, 0]\n[grid]\ncell_size = 0.1\n").unwrap_err();
        let shown = e.to_string();
        assert_eq!(
            (e.key.as_str(), e.line),
            ("grid.cell_size", Some(4)),
            "{shown}"
        );
        assert!(
            shown.contains("automatic grid") && !shown.contains("= 4294967295"),
            "{shown}"
        );
        let e = setup_of("[target]\nposition = [1e8, 0]\n").unwrap_err();
        assert_eq!(e.key, "grid", "{e}");
        // A width the user wrote is still theirs.
        let e = setup_of("[target]\nposition = [1, 0]\n[grid]\nwidth = 4294967295\n").unwrap_err();
        assert_eq!(e.key, "grid.width", "{e}");
    }

    #[test]
    fn degrees_keys_convert_to_radians() {
        let s = setup_of("[target]\nposition = [2, 0]\n[schedule]\nfull_step_deg = 45\n[grid]\nconical_deg = 20\n").unwrap();
        assert!((s.navigator.schedule.full_step - core::f64::consts::FRAC_PI_4).abs() < 1e-15);
        assert!((s.navigator.grid.conical.unwrap().half_angle - 20f64.to_radians()).abs() < 1e-15);
    }

    #[test]
    fn grid_update_cone_takes_half_the_beam_width() {
        let s = setup_of("[target]\nposition = [2, 0]\n[grid]\nupdate = \"cone\"\n").unwrap();
        assert_eq!(
            s.navigator.grid.update,
            GridUpdate::Cone(ConeUpdate {
                half_angle: 0.5 * SonarModel::default().beam_width
            })
        );
        assert_eq!(s.navigator.grid.conical, None);
        let s = setup_of(
            "[target]\nposition = [2, 0]\n[sensor]\nkind = \"ring\"\nbeam_width_deg = 40\n[grid]\nupdate = \"cone\"\n",
        )
        .unwrap();
        let GridUpdate::Cone(c) = s.navigator.grid.update else {
            panic!("expected the cone update");
        };
        assert!((c.half_angle - 20f64.to_radians()).abs() < 1e-15);
        let s = setup_of("[target]\nposition = [2, 0]\n[grid]\nupdate = \"axis\"\n").unwrap();
        assert_eq!(s.navigator.grid.update, GridUpdate::Axis);
        // As an override, and a value that is neither.
        let mut sc = parse(MIN).unwrap();
        sc.set_override("grid.update", "\"cone\"").unwrap();
        assert!(matches!(
            sc.to_setup().unwrap().navigator.grid.update,
            GridUpdate::Cone(_)
        ));
        let e = parse("[target]\nposition = [2, 0]\n[grid]\nupdate = \"arc\"\n").unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("grid.update", Some(4)));
        assert!(e.to_string().contains("\"axis\""), "{e}");
    }

    #[test]
    fn grid_update_cone_with_conical_is_an_error_naming_both() {
        for arc in ["conical = true", "conical = false", "conical_deg = 20"] {
            let text = format!("[target]\nposition = [2, 0]\n[grid]\nupdate = \"cone\"\n{arc}\n");
            let e = setup_of(&text).unwrap_err();
            assert_eq!(e.kind, ScenarioErrorKind::Conflict, "{arc}");
            assert_eq!((e.key.as_str(), e.line), ("grid.update", Some(4)), "{arc}");
            let msg = e.to_string();
            let key = arc.split(' ').next().unwrap();
            assert!(
                msg.contains("grid.update") && msg.contains(&format!("grid.{key}")),
                "{msg}"
            );
        }
        // "axis" with the arc is today's conical update.
        let s =
            setup_of("[target]\nposition = [2, 0]\n[grid]\nupdate = \"axis\"\nconical = true\n")
                .unwrap();
        assert_eq!(s.navigator.grid.update, GridUpdate::Axis);
        assert!(s.navigator.grid.conical.is_some());
    }

    #[test]
    fn grid_update_defaults_per_sensor_kind_and_the_ideal_sensor_keeps_the_axis() {
        for (kind, update) in [
            (SensorKindName::Rotating, GridUpdateName::Bayes),
            (SensorKindName::Ring, GridUpdateName::Bayes),
            (SensorKindName::Ideal, GridUpdateName::Axis),
        ] {
            assert_eq!(default_grid_update(kind), update, "{kind:?}");
        }
        for (kind, bayes) in [("rotating", true), ("ring", true), ("ideal", false)] {
            let text = format!("[target]\nposition = [2, 0]\n[sensor]\nkind = \"{kind}\"\n");
            let s = setup_of(&text).unwrap();
            assert_eq!(
                matches!(s.navigator.grid.update, GridUpdate::Bayes(b)
                    if b.half_angle == 0.5 * SonarModel::default().beam_width),
                bayes,
                "{kind}"
            );
        }
        // The sonars' update takes half the beam; "axis" gives the paper's update back.
        let s = setup_of("[target]\nposition = [2, 0]\n[grid]\nupdate = \"axis\"\n").unwrap();
        assert_eq!(s.navigator.grid.update, GridUpdate::Axis);
        // The user may still ask for the cone with exact rays.
        let s = setup_of(
            "[target]\nposition = [2, 0]\n[sensor]\nkind = \"ideal\"\n[grid]\nupdate = \"cone\"\n",
        )
        .unwrap();
        assert!(matches!(s.navigator.grid.update, GridUpdate::Cone(_)));
    }

    #[test]
    fn the_bayesian_keys_are_read_checked_and_named_where_they_are_wrong() {
        let s = setup_of(
            "[target]\nposition = [2, 0]\n[grid]\nupdate = \"bayes\"\np_detect = 0.7\np_false = 0.1\nprior = 0.3\nclear_range = 2.5\noccupied_cv = 9\n",
        )
        .unwrap();
        let GridUpdate::Bayes(b) = s.navigator.grid.update else {
            panic!("expected the Bayesian update");
        };
        assert_eq!(
            (b.p_detect, b.p_false, b.prior, b.clear_range),
            (0.7, 0.1, 0.3, 2.5)
        );
        assert_eq!(s.navigator.grid.occupied_cv, 9);
        assert_eq!(b.triangulation, None, "off by default");
        let s = setup_of("[target]\nposition = [2, 0]\n[grid]\ntriangulate = true\n").unwrap();
        assert!(matches!(
            s.navigator.grid.update,
            GridUpdate::Bayes(b) if b.triangulation == Some(crate::grid::Triangulation::default())
        ));
        // A value out of range: the key, its line and column.
        let e = setup_of("[target]\nposition = [2, 0]\n[grid]\nprior = 1.5\n").unwrap_err();
        assert_eq!(
            (e.key.as_str(), e.line, e.column),
            ("grid.prior", Some(4), Some(9))
        );
        let e = setup_of("[target]\nposition = [2, 0]\n[grid]\noccupied_cv = 16\n").unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("grid.occupied_cv", Some(4)));
        // A Bayesian key with another update says so, where it is written.
        let e =
            setup_of("[target]\nposition = [2, 0]\n[grid]\nupdate = \"cone\"\np_detect = 0.7\n")
                .unwrap_err();
        assert_eq!(
            (e.key.as_str(), e.line, e.kind.clone()),
            ("grid.p_detect", Some(5), ScenarioErrorKind::Conflict)
        );
        assert!(e.to_string().contains("grid.update = \"bayes\""), "{e}");
        // The oracle with the ideal sensor writes the rays' cells; with a sonar its cone.
        let s = setup_of(
            "[target]\nposition = [2, 0]\n[sensor]\nkind = \"ideal\"\n[grid]\nsource = \"truth\"\n",
        )
        .unwrap();
        assert_eq!(
            s.navigator.grid.source,
            GridSource::Truth { half_angle: 0.0 }
        );
        let s = setup_of("[target]\nposition = [2, 0]\n[grid]\nsource = \"truth\"\n").unwrap();
        assert_eq!(
            s.navigator.grid.source,
            GridSource::Truth {
                half_angle: 0.5 * SonarModel::default().beam_width
            }
        );
        let e = setup_of("[target]\nposition = [2, 0]\n[grid]\nsource = \"oracle\"\n").unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("grid.source", Some(4)));
    }
}
