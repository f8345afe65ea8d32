//! The robot's brain: the one type that composes the reading table, the certainty grid, the
//! scan schedule, the VFF force and the controller.
//!
//! Both the simulator and the robot loop drive exactly this type; neither re-implements the
//! per-reading logic. The protocol is:
//!
//! 1. ask [`Navigator::next_angle`] where to point the sonar (robot-frame turret angle);
//! 2. take the reading and hand it over with the pose and time it was taken
//!    ([`Navigator::on_reading`]): the grid gets its HIMM update along the beam axis, the
//!    reading table an entry at the bearing the turret really used, and the next reading is
//!    aimed from that pose: a targeted reading at the target bearing as it is now, and
//!    after the cycle's last reading the next cycle is planned (full circle or targeted
//!    about the target bearing);
//! 3. whenever the drive wants a new command, call [`Navigator::command`] with the current
//!    pose: it forms the VFF force and runs the steering and speed law.
//!
//! Time always comes in as an argument (seconds on any monotonic clock); the navigator never
//! reads a clock and never allocates after construction.

use crate::control::{Command, Controller, ControllerParams};
use crate::error::{ParamError, in_range, positive};
use crate::escape::{Escape, EscapeConfig, Mode as EscapeState, Side, Steer};
use crate::grid::{CertaintyGrid, GridConfig};
use crate::math::{Pose2, Vec2, angle_diff, atan2, heading_of, wrap_angle};
use crate::readings::{ReadingConfig, ReadingTable};
use crate::safety::{Governor, Limit, Reason, SafetyConfig};
use crate::schedule::{CycleKind, ScanSchedule, ScheduleConfig, SensorLayout, TargetedCenter};
use crate::vff::{self, Forces, VffParams};
use crate::vfh::{Vfh, VfhParams};

/// `navigator.method`: how the navigator turns the grid into a heading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// The paper's Virtual Force Field: the resultant of the repulsive and attractive forces.
    #[default]
    Vff,
    /// VFH+ (Ulrich & Borenstein 1998): a gap in the polar histogram ([`crate::vfh`]).
    VfhPlus,
}

/// Everything a [`Navigator`] is built from. The default has the safety governor on and
/// the targeted readings centred on the direction of travel (the governor needs readings
/// where the robot drives); [`NavigatorConfig::paper`] is the published VFF.
#[derive(Debug, Clone, PartialEq)]
pub struct NavigatorConfig {
    /// The certainty grid.
    pub grid: GridConfig,
    /// The reading table.
    pub readings: ReadingConfig,
    /// The scan schedule and sensor timing.
    pub schedule: ScheduleConfig,
    /// One rotating sonar, or a fixed ring.
    pub layout: SensorLayoutConfig,
    /// VFF force parameters.
    pub vff: VffParams,
    /// Steering and speed law.
    pub controller: ControllerParams,
    /// The safety governor: a speed the readings can back (`[safety]`).
    pub safety: SafetyConfig,
    /// Trap detection and escape (`[escape]`).
    pub escape: EscapeConfig,
    /// VFF or VFH+ (`navigator.method`).
    pub method: Method,
    /// VFH+ parameters (`[vfh]`), used with [`Method::VfhPlus`].
    pub vfh: VfhParams,
}

impl Default for NavigatorConfig {
    fn default() -> Self {
        Self {
            grid: GridConfig::default(),
            readings: ReadingConfig::default(),
            schedule: ScheduleConfig {
                targeted_center: TargetedCenter::Travel,
                ..ScheduleConfig::default()
            },
            layout: SensorLayoutConfig::default(),
            vff: VffParams::default(),
            controller: ControllerParams::default(),
            safety: SafetyConfig::default(),
            escape: EscapeConfig::default(),
            method: Method::Vff,
            vfh: VfhParams::default(),
        }
    }
}

impl NavigatorConfig {
    /// The paper's navigator: no safety governor, no trap escape and the targeted readings
    /// about the target line, exactly the published VFF (the behaviour of
    /// `safety.enabled = false` with `escape.mode = "off"`).
    pub fn paper() -> Self {
        let mut c = Self::default();
        c.safety.enabled = false;
        c.escape.mode = crate::escape::EscapeMode::Off;
        c.schedule.targeted_center = TargetedCenter::Target;
        c
    }

    /// Set the robot's radius (m) wherever the navigator needs it: the governor's swept
    /// disc and the escape's clearance.
    pub fn set_robot_radius(&mut self, radius: f64) {
        self.safety.robot_radius = radius;
        self.escape.robot_radius = radius;
        self.vfh.robot_radius = radius;
    }
}

/// The sensor layout and its range limit, as the navigator needs them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorLayoutConfig {
    /// Rotating turret or ring.
    pub layout: SensorLayout,
    /// The sensor's maximum range, m: a reading without echo clears the grid up to here, and
    /// a range beyond it counts as no echo. Default 6.0 (SRF-08).
    pub max_range: f64,
    /// Half the angle that one reading shows free, rad, in `(0, pi)`: half the sonar's beam
    /// width (default 27.5 degrees, the SRF-08's 55 degree cone), or for a sensor of exact
    /// rays, half the angle between two rays. The safety governor's free cones use it.
    pub beam_half_angle: f64,
}

impl Default for SensorLayoutConfig {
    fn default() -> Self {
        Self {
            layout: SensorLayout::Rotating,
            max_range: 6.0,
            beam_half_angle: 27.5f64.to_radians(),
        }
    }
}

/// One range reading, as handed to [`Navigator::on_reading`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// The robot's pose when the reading was taken (the sonar sits at the robot's centre).
    pub pose: Pose2,
    /// When it was taken, s.
    pub time: f64,
    /// Sensor angle in the robot frame, rad (0 = straight ahead).
    pub angle: f64,
    /// Measured range to the first echo, m; `None` = no echo within the maximum range.
    pub range: Option<f64>,
}

/// What [`Navigator::on_reading`] did with a reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadingOutcome {
    /// The reading was stored; the cycle goes on.
    Stored,
    /// The reading was the last of its cycle; the next cycle is planned.
    CycleComplete,
}

/// The navigator. See the [module docs](self).
#[derive(Debug, Clone)]
pub struct Navigator {
    grid: CertaintyGrid,
    table: ReadingTable,
    schedule: ScanSchedule,
    controller: Controller,
    vff: VffParams,
    max_range: f64,
    target: Vec2,
    cycle: u64,
    kind: CycleKind,
    index: usize,
    /// The angle of the next reading, aimed when the previous one came in.
    next: f64,
    turret: f64,
    forces: Forces,
    readings: u64,
    skipped: u64,
    /// The turn rate of the last command, rad/s, to predict the heading at a reading.
    omega: f64,
    last_time: Option<f64>,
    governor: Governor,
    escape: Escape,
    /// Where the robot is steering to (world heading, rad), from the last command.
    travel: Option<f64>,
    /// Where the governor asked the turret to look (world heading, rad): no fresh reading
    /// covers the direction of travel. Cleared by the reading that looks there.
    look: Option<f64>,
    centre: TargetedCenter,
    /// The side (+1 counter-clockwise, -1 clockwise) of the current detour round an
    /// obstacle that blocks the method's heading.
    detour: Option<f64>,
    method: Method,
    vfh: Vfh,
    /// The speed of the last command, m/s (VFH+'s turning circles).
    last_v: f64,
}

impl Navigator {
    /// Build a navigator for a robot starting at `start` and heading for `target` (m).
    /// Every parameter is validated; the error names the offending key.
    ///
    /// ```
    /// use vff_core::navigator::{Navigator, NavigatorConfig, Reading};
    /// use vff_core::{Pose2, Vec2};
    /// let mut nav = Navigator::new(NavigatorConfig::default(), Pose2::new(1.0, 1.0, 0.0),
    ///     Vec2::new(4.0, 1.0)).unwrap();
    /// let pose = Pose2::new(1.0, 1.0, 0.0);
    /// // The first cycle is a full scan of 10 readings; nothing echoes.
    /// for k in 0..10 {
    ///     let angle = nav.next_angle();
    ///     nav.on_reading(Reading { pose, time: 0.1 * k as f64, angle, range: None }).unwrap();
    /// }
    /// let cmd = nav.command(pose, 1.0);
    /// assert!(cmd.v > 0.0 && cmd.omega.abs() < 1e-12); // straight at the target
    /// ```
    pub fn new(config: NavigatorConfig, start: Pose2, target: Vec2) -> Result<Self, ParamError> {
        check_pose("robot.start", start)?;
        check_point("target.position", target)?;
        let max_range = positive("sensor.max_range", config.layout.max_range)?;
        let grid = CertaintyGrid::new(config.grid)?;
        let mut schedule = ScanSchedule::new(config.schedule, config.layout.layout)?;
        let table = ReadingTable::with_cycle_length(config.readings, schedule.max_cycle_length())?;
        let controller = Controller::new(config.controller)?;
        config.vff.validate()?;
        let half = in_range(
            "sensor.beam_width",
            config.layout.beam_half_angle,
            1e-6,
            core::f64::consts::PI,
            "a beam half-angle in (0, pi) rad",
        )?;
        let governor = Governor::new(config.safety, half)?;
        let escape = Escape::new(config.escape)?;
        let vfh = Vfh::new(config.vfh)?;
        let tb = target_bearing(start, target);
        let plan = schedule.plan(0, tb, 0.0);
        let next = plan.angles.first().copied().unwrap_or(0.0);
        let (kind, skipped) = (plan.kind, plan.skipped as u64);
        Ok(Self {
            grid,
            table,
            schedule,
            controller,
            vff: config.vff,
            max_range,
            target,
            cycle: 0,
            kind,
            index: 0,
            next,
            turret: 0.0,
            forces: Forces::default(),
            readings: 0,
            skipped,
            omega: 0.0,
            last_time: None,
            governor,
            escape,
            travel: None,
            look: None,
            centre: config.schedule.targeted_center,
            detour: None,
            method: config.method,
            vfh,
            last_v: 0.0,
        })
    }

    /// The target, m.
    pub fn target(&self) -> Vec2 {
        self.target
    }

    /// Head for a new target: the arrival latch is released; the map is kept.
    pub fn set_target(&mut self, target: Vec2) -> Result<(), ParamError> {
        check_point("target.position", target)?;
        self.target = target;
        self.controller.reset();
        self.escape.reset();
        self.vfh.reset();
        Ok(())
    }

    /// Where to point the sonar for the next reading: robot-frame angle, rad, in `(-pi, pi]`.
    /// It is aimed when the previous reading comes in, from that reading's pose: a targeted
    /// reading at its offset about the target bearing as seen from there, so the readings
    /// stay centred on the target while the robot turns.
    pub fn next_angle(&self) -> f64 {
        self.next
    }

    /// The angles of the current cycle, in order (a targeted cycle's as aimed so far: the
    /// readings still to come as planned at the start of the cycle).
    pub fn cycle_angles(&self) -> &[f64] {
        self.schedule.planned()
    }

    /// Targeted readings skipped so far because they lay across the turret's cable limit
    /// (see [`crate::schedule`]).
    pub fn skipped_readings(&self) -> u64 {
        self.skipped
    }

    /// Index of the next reading within the current cycle.
    pub fn reading_index(&self) -> usize {
        self.index
    }

    /// The current cycle number (0-based) and its kind.
    pub fn cycle(&self) -> (u64, CycleKind) {
        (self.cycle, self.kind)
    }

    /// Readings taken so far.
    pub fn readings_taken(&self) -> u64 {
        self.readings
    }

    /// Where the turret was last pointed (the angle of the last reading, wrapped into
    /// `(-pi, pi]`), rad.
    pub fn turret_angle(&self) -> f64 {
        self.turret
    }

    /// Time the rest of the current cycle will take from the turret's present angle, s.
    pub fn remaining_cycle_time(&self) -> f64 {
        let rest = self.schedule.planned().get(self.index..).unwrap_or(&[]);
        self.schedule.cycle_duration(rest, self.turret)
    }

    /// Time to move the turret to the next angle and range there, s (for a ring, one ranging
    /// fires the whole ring, so each of its readings is reported at the same time).
    pub fn next_reading_time(&self) -> f64 {
        match self.schedule.layout() {
            SensorLayout::Ring { .. } => 0.0,
            SensorLayout::Rotating => {
                let c = self.schedule.config();
                c.turret_move_time(self.turret, self.next_angle()) + c.ranging_time
            }
        }
    }

    /// Take in one reading. The grid gets the HIMM update along the beam axis (a no-echo
    /// reading, or one beyond the maximum range, only clears), the reading table stores it
    /// at the world bearing `pose.theta + angle` (the angle the turret really used), and the
    /// next reading is aimed from `reading.pose`: within a targeted cycle at its offset about
    /// the target bearing from there (a reading across the cable limit is skipped and
    /// counted in [`Navigator::skipped_readings`]), and after the cycle's last reading the
    /// next cycle is planned from there.
    ///
    /// A reading with a non-finite pose or time, or a negative or NaN range, is rejected with
    /// an error and changes nothing.
    pub fn on_reading(&mut self, reading: Reading) -> Result<ReadingOutcome, ParamError> {
        check_pose("reading.pose", reading.pose)?;
        if !reading.time.is_finite() {
            return Err(ParamError::new(
                "reading.time",
                reading.time,
                "a finite time in seconds",
            ));
        }
        if !reading.angle.is_finite() {
            return Err(ParamError::new(
                "reading.angle",
                reading.angle,
                "a finite angle in radians",
            ));
        }
        let range = match reading.range {
            Some(r) if r.is_nan() || r < 0.0 => {
                return Err(ParamError::new(
                    "reading.range",
                    r,
                    "a range >= 0 in metres, or no echo",
                ));
            }
            Some(r) if r > self.max_range => None,
            other => other,
        };
        let origin = reading.pose.position();
        let bearing = reading.pose.theta + reading.angle;
        self.grid.apply_decay(reading.time);
        self.grid
            .update_reading(origin, bearing, range, self.max_range, reading.time);
        self.table.record(origin, bearing, range, reading.time);
        self.governor
            .on_reading(origin, bearing, range, reading.time);
        if let Some(look) = self.look {
            // The look the governor asked for is answered by a reading whose cone holds it.
            if angle_diff(bearing, look).abs() <= self.governor.beam_half_angle() {
                self.look = None;
            }
        }
        self.turret = wrap_angle(reading.angle);
        self.readings += 1;
        self.index += 1;
        if self.aim_next(reading.pose) {
            return Ok(ReadingOutcome::Stored);
        }
        self.cycle += 1;
        self.index = 0;
        self.table.begin_cycle();
        let tb = self.centre_bearing(reading.pose);
        let plan = self.schedule.plan(self.cycle, tb, self.turret);
        self.kind = plan.kind;
        self.skipped += plan.skipped as u64;
        self.next = plan.angles.first().copied().unwrap_or(self.turret);
        if self.kind == CycleKind::Targeted {
            let _more = self.aim_next(reading.pose);
        }
        Ok(ReadingOutcome::CycleComplete)
    }

    /// Aim the reading at `index` and on, from a robot at `pose`: the first one not across
    /// the cable limit becomes [`Navigator::next_angle`] (`true`); the skipped ones are
    /// counted; `false` when the cycle has no reading left.
    ///
    /// A targeted reading is aimed at its offset about the target bearing as it will be
    /// when the reading is taken, after the turret's move and the ranging: seen from the
    /// heading the robot will have turned to by then at the turn rate of the last command,
    /// but not past the heading of the last resultant force, which it is turning toward
    /// (two rounds of the estimate, as the move time depends on the angle). Without the
    /// estimate, a robot turning at 2 rad/s outruns its turret (about 1.2 rad/s) and the
    /// readings land behind the target.
    fn aim_next(&mut self, pose: Pose2) -> bool {
        let cfg = *self.schedule.config();
        while self.index < self.schedule.planned().len() {
            let mut aimed = self.schedule.aim(self.index, self.centre_bearing(pose));
            if self.kind == CycleKind::Targeted && self.omega != 0.0 {
                let limit = angle_diff(pose.theta, heading_of(self.forces.resultant)).abs();
                for _ in 0..2 {
                    let Some(angle) = aimed else { break };
                    let dt = cfg.turret_move_time(self.turret, angle) + cfg.ranging_time;
                    let turn = (self.omega * dt).clamp(-limit, limit);
                    let ahead = Pose2::new(pose.x, pose.y, pose.theta + turn);
                    aimed = self.schedule.aim(self.index, self.centre_bearing(ahead));
                }
            }
            match aimed {
                Some(angle) => {
                    self.next = angle;
                    return true;
                }
                None => {
                    self.skipped += 1;
                    self.index += 1;
                }
            }
        }
        false
    }

    /// The drive command for a robot at `pose` at time `time` (s). Forms the VFF force from
    /// the grid and/or the reading table and runs the controller; `dt` for the steering
    /// filter is the time since the previous call. Until the first cycle (a full scan, or
    /// the whole ring) is complete the command is [`Command::STOP`]: the robot does not
    /// drive blind.
    ///
    /// Then, in this order: the arrival latch (an arrived robot stays stopped); the trap
    /// escape ([`crate::escape`]), which may replace the method's heading by a
    /// boundary-following one or stop a robot whose target is unreachable; and the safety
    /// governor ([`crate::safety`]), which caps the speed at what the readings can back.
    /// When the governor finds the way ahead unseen, the next targeted readings look along
    /// the direction of travel.
    pub fn command(&mut self, pose: Pose2, time: f64) -> Command {
        if self.cycle == 0 {
            // No full picture yet: a robot that drives before its first full scan is blind
            // in every direction it has not looked.
            self.last_time = Some(time);
            return Command::STOP;
        }
        self.forces = vff::forces(&self.vff, &self.grid, &self.table, pose, self.target, time);
        let dt = self.last_time.map_or(0.0, |t0| time - t0);
        self.last_time = Some(time);
        self.governor.on_pose(pose.position());
        let mut cmd = self.controller.update(pose, self.target, &self.forces, dt);
        if self.controller.arrived() {
            self.travel = None;
            self.look = None;
            self.omega = 0.0;
            return cmd;
        }
        let resultant = heading_of(self.forces.resultant);
        self.travel = resultant.is_finite().then_some(resultant);
        if self.method == Method::VfhPlus {
            let p = *self.controller.params();
            let d = self
                .vfh
                .step(&self.grid, pose, self.last_v, p.omega_max, self.target);
            self.travel = d.direction;
            cmd = match d.direction {
                Some(dir) => {
                    let v = p.v_max * d.speed.max(p.min_speed_fraction);
                    self.toward(pose, dir, v)
                }
                // Every direction blocked: stand (the escape, when on, takes over).
                None => Command::STOP,
            };
        }
        match self.escape.update(&self.grid, pose, self.target, time) {
            Steer::Method if self.method == Method::VfhPlus => {}
            Steer::Method => {
                // The method steers into an obstacle the governor will not let it reach
                // (the repulsion is not yet strong enough to turn it): turn to the nearest
                // open heading instead of standing in front of it.
                if let Some(beta) = self.travel
                    && cmd.v > 0.0
                {
                    // The side of a detour sticks until the method's heading is open again,
                    // or the robot would swing from side to side in front of the obstacle.
                    let first = self
                        .detour
                        .unwrap_or(if angle_diff(pose.theta, beta) >= 0.0 {
                            1.0
                        } else {
                            -1.0
                        });
                    let h = self.open_heading(pose, time, beta, cmd.v, &[first, -first]);
                    if h == beta {
                        self.detour = None;
                    } else {
                        self.detour = Some(if angle_diff(beta, h) >= 0.0 {
                            1.0
                        } else {
                            -1.0
                        });
                        cmd = self.toward(pose, h, cmd.v);
                        self.travel = Some(h);
                    }
                }
            }
            Steer::Toward { heading, speed } => {
                let v = speed * self.controller.params().v_max;
                let away = match self.escape.mode() {
                    EscapeState::Following {
                        side: Side::Left, ..
                    } => -1.0,
                    _ => 1.0,
                };
                // The follower aims at the boundary's tangent; in clutter the tangent can
                // run into the next obstacle: turn away from the boundary until it is open.
                let heading = self.open_heading(pose, time, heading, v, &[away]);
                cmd = self.toward(pose, heading, v);
                self.travel = Some(heading);
            }
            Steer::Stop => {
                cmd = Command::STOP;
                self.travel = None;
            }
        }
        cmd = self.governor.limit(&self.grid, pose, time, cmd);
        if let Some(l) = self.governor.last()
            && l.reason == Reason::Unseen
        {
            self.look = Some(l.direction);
        }
        self.omega = if cmd.omega.is_finite() {
            cmd.omega
        } else {
            0.0
        };
        self.last_v = if cmd.v.is_finite() { cmd.v } else { 0.0 };
        cmd
    }

    /// The heading nearest to `heading` (15 degrees at a time, up to 180, on the sides
    /// `sides` gives: +1 counter-clockwise, -1 clockwise, tried in that order) along which
    /// no obstacle of the grid stops a robot at `v` m/s within its stopping distance: where
    /// the governor would let it drive. Space not yet seen does not count against a
    /// heading (the governor slows for it and the turret looks there). `heading` when the
    /// governor is off or every heading is blocked.
    fn open_heading(&self, pose: Pose2, time: f64, heading: f64, v: f64, sides: &[f64]) -> f64 {
        if !self.governor.config().enabled {
            return heading;
        }
        let need = self.governor.config().stopping_distance(v) + 0.5 * crate::safety::STEP;
        let open = |h: f64| {
            let probe = Pose2::new(pose.x, pose.y, h);
            let (free, reason) = self.governor.free_straight(&self.grid, probe, time, need);
            reason != Reason::Obstacle || free >= need
        };
        for k in 0..=12 {
            for &side in sides {
                let h = wrap_angle(heading + side * f64::from(k) * 15f64.to_radians());
                if open(h) {
                    return h;
                }
                if k == 0 {
                    break;
                }
            }
        }
        heading
    }

    /// A drive command toward the world heading `heading` at up to `v` m/s: turn at `k2`
    /// times the heading error (saturated), with no speed beyond 90 degrees of error.
    fn toward(&self, pose: Pose2, heading: f64, v: f64) -> Command {
        let p = self.controller.params();
        let err = angle_diff(pose.theta, heading);
        let omega = (p.k2 * err).clamp(-p.omega_max, p.omega_max);
        Command::new(v * libm::cos(err).max(0.0), omega)
    }

    /// The bearing (robot frame, rad) targeted readings are centred on, for a robot at
    /// `pose`: where the governor asked to look, else the direction of travel with
    /// `schedule.targeted_center = "travel"`, else the target bearing (the paper's).
    fn centre_bearing(&self, pose: Pose2) -> f64 {
        let world = match (self.look, self.centre) {
            (Some(h), _) => Some(h),
            (None, TargetedCenter::Travel) => self.travel,
            (None, TargetedCenter::Target) => None,
        };
        match world {
            Some(h) => wrap_angle(h - pose.theta),
            None => target_bearing(pose, self.target),
        }
    }

    /// The safety governor's decision at the last [`Navigator::command`] (`None` when it
    /// did not limit: disabled, arrived, or not driving forward).
    pub fn safety_limit(&self) -> Option<&Limit> {
        self.governor.last()
    }

    /// What the trap escape is doing.
    pub fn escape_state(&self) -> EscapeState {
        self.escape.mode()
    }

    /// Traps detected so far.
    pub fn traps(&self) -> u32 {
        self.escape.traps()
    }

    /// The method in use.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The VFH+ state: the histograms and the decision of the last command (meaningful with
    /// [`Method::VfhPlus`]).
    pub fn vfh(&self) -> &Vfh {
        &self.vfh
    }

    /// The forces of the last [`Navigator::command`].
    pub fn forces(&self) -> &Forces {
        &self.forces
    }

    /// Whether the robot has arrived (latched; see [`crate::control`]).
    pub fn arrived(&self) -> bool {
        self.controller.arrived()
    }

    /// The certainty grid.
    pub fn grid(&self) -> &CertaintyGrid {
        &self.grid
    }

    /// **The simulator's oracle** ([`crate::grid::GridSource::Truth`]): write the true
    /// occupancy into the cone of `reading` (one already given to
    /// [`on_reading`](Self::on_reading), which leaves the grid alone under this source);
    /// `occupied(ix, iy, centre)` says whether an obstacle reaches into a cell. See
    /// [`CertaintyGrid::write_truth`]. Does nothing under the sensor source.
    pub fn write_truth(
        &mut self,
        reading: &Reading,
        occupied: impl FnMut(usize, usize, crate::math::Vec2) -> bool,
    ) {
        let range = reading.range.filter(|&r| r <= self.max_range);
        self.grid.write_truth(
            reading.pose.position(),
            reading.pose.theta + reading.angle,
            range,
            self.max_range,
            occupied,
        );
    }

    /// The reading table.
    pub fn readings(&self) -> &ReadingTable {
        &self.table
    }

    /// The scan schedule.
    pub fn schedule(&self) -> &ScanSchedule {
        &self.schedule
    }

    /// The VFF parameters.
    pub fn vff_params(&self) -> &VffParams {
        &self.vff
    }

    /// The sensor's maximum range, m.
    pub fn max_range(&self) -> f64 {
        self.max_range
    }
}

/// Robot-frame bearing of `target` seen from `pose`, rad.
pub fn target_bearing(pose: Pose2, target: Vec2) -> f64 {
    let d = target - pose.position();
    angle_diff(pose.theta, atan2(d.y, d.x))
}

fn check_pose(name: &'static str, p: Pose2) -> Result<(), ParamError> {
    for v in [p.x, p.y, p.theta] {
        if !v.is_finite() {
            return Err(ParamError::new(name, v, "a finite pose [x, y, theta]"));
        }
    }
    Ok(())
}

fn check_point(name: &'static str, p: Vec2) -> Result<(), ParamError> {
    for v in [p.x, p.y] {
        if !v.is_finite() {
            return Err(ParamError::new(name, v, "a finite point [x, y]"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridConfig;
    use crate::schedule::CycleKind;
    use core::f64::consts::{FRAC_PI_2, PI, TAU};

    fn config() -> NavigatorConfig {
        NavigatorConfig {
            grid: GridConfig {
                width: 100,
                height: 100,
                origin: Vec2::new(-5.0, -5.0),
                ..GridConfig::default()
            },
            ..NavigatorConfig::default()
        }
    }

    fn nav(start: Pose2, target: Vec2) -> Navigator {
        Navigator::new(config(), start, target).unwrap()
    }

    /// Feed one whole cycle with the ranges `range_at(world_bearing)`.
    fn feed_cycle(n: &mut Navigator, pose: Pose2, t: f64, range_at: impl Fn(f64) -> Option<f64>) {
        let count = n.cycle_angles().len();
        for _ in 0..count {
            let angle = n.next_angle();
            let bearing = crate::math::wrap_angle(pose.theta + angle);
            let _ = n
                .on_reading(Reading {
                    pose,
                    time: t,
                    angle,
                    range: range_at(bearing),
                })
                .unwrap();
        }
    }

    #[test]
    fn stands_still_until_the_first_full_scan_is_complete() {
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let mut n = nav(pose, Vec2::new(3.0, 0.0));
        assert_eq!(n.command(pose, 0.0), Command::STOP);
        feed_cycle(&mut n, pose, 0.5, |_| None);
        let cmd = n.command(pose, 1.0);
        assert!(cmd.v > 0.0);
        assert!(cmd.omega.abs() < 1e-12);
    }

    #[test]
    fn cycles_follow_the_schedule_and_aim_at_the_target() {
        let pose = Pose2::new(0.0, 0.0, 0.0);
        // Target straight to the left: bearing +90 degrees in the robot frame.
        let mut n = nav(pose, Vec2::new(0.0, 3.0));
        assert_eq!(n.cycle(), (0, CycleKind::Full));
        assert_eq!(n.cycle_angles().len(), 10);
        feed_cycle(&mut n, pose, 0.0, |_| None);
        assert_eq!(n.cycle(), (1, CycleKind::Targeted));
        let mut angles: alloc::vec::Vec<i64> = n
            .cycle_angles()
            .iter()
            .map(|a| libm::round(a.to_degrees()) as i64)
            .collect();
        angles.sort();
        assert_eq!(angles, [63, 90, 117]);
        for _ in 0..4 {
            feed_cycle(&mut n, pose, 1.0, |_| None);
        }
        assert_eq!(n.cycle(), (5, CycleKind::Full));
        assert_eq!(n.readings_taken(), 10 + 4 * 3);
    }

    #[test]
    fn a_wall_ahead_is_mapped_and_pushes_the_robot_back() {
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let mut n = nav(pose, Vec2::new(4.0, 0.0));
        // A wall 0.6 m ahead seen by every beam within 30 degrees of forward.
        let wall = |b: f64| (b.abs() < 0.55).then(|| 0.6 / libm::cos(b));
        for k in 0..5 {
            feed_cycle(&mut n, pose, k as f64, wall);
        }
        let ahead = n.grid().world_to_cell(Vec2::new(0.6, 0.0)).unwrap();
        assert!(
            n.grid().cv(ahead.0, ahead.1) > 0,
            "the wall cell is occupied"
        );
        let _ = n.command(pose, 5.0);
        let f = *n.forces();
        assert!(
            f.repulsive.x < 0.0,
            "repulsion points away from the wall: {f:?}"
        );
        assert!(f.attractive.x > 0.0);
    }

    #[test]
    fn a_new_reading_overwrites_an_obstacle_that_moved_away() {
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let mut n = nav(pose, Vec2::new(4.0, 0.0));
        feed_cycle(&mut n, pose, 0.0, |b| (b.abs() < 0.1).then_some(1.0));
        let ahead = |n: &Navigator| n.readings().entries().iter().any(|e| e.bearing == 0.0);
        assert!(ahead(&n));
        // The obstacle leaves: the next reading straight ahead has no echo.
        feed_cycle(&mut n, pose, 1.0, |_| None);
        assert!(!ahead(&n));
    }

    /// Hand `n` one reading.
    fn take(
        n: &mut Navigator,
        pose: Pose2,
        time: f64,
        angle: f64,
        range: Option<f64>,
    ) -> ReadingOutcome {
        n.on_reading(Reading {
            pose,
            time,
            angle,
            range,
        })
        .unwrap()
    }

    /// Finish the first (full) cycle at `pose`, so the next one is targeted.
    fn past_the_full_scan(start: Pose2, target: Vec2) -> Navigator {
        let mut n = nav(start, target);
        feed_cycle(&mut n, start, 0.0, |_| None);
        assert_eq!(n.cycle().1, CycleKind::Targeted);
        n
    }

    #[test]
    fn targeted_readings_are_aimed_when_each_is_taken() {
        // The target 4 m straight ahead; during the targeted cycle the robot turns left by
        // 20 degrees per reading, so the target's robot-frame bearing moves right by as
        // much. Each reading is aimed from the pose of the one before.
        let target = Vec2::new(4.0, 0.0);
        let mut n = past_the_full_scan(Pose2::new(0.0, 0.0, 0.0), target);
        let d = |a: f64| libm::round(a.to_degrees()) as i64;
        // Planned from heading 0, starting at the end nearer the turret (at 180 after the
        // full scan): +27 first.
        assert_eq!(
            n.cycle_angles()
                .iter()
                .map(|&a| d(a))
                .collect::<alloc::vec::Vec<_>>(),
            [27, 0, -27]
        );
        let mut taken = alloc::vec::Vec::new();
        let mut world_bearings = alloc::vec::Vec::new();
        for k in 0..3 {
            let pose = Pose2::new(0.0, 0.0, (20.0 * k as f64).to_radians());
            let angle = n.next_angle();
            taken.push(d(angle));
            world_bearings.push(d(pose.theta + angle));
            let _ = take(&mut n, pose, 1.0 + k as f64, angle, Some(3.0));
        }
        // Reading k is aimed from the heading of reading k - 1 (0, 0, 20 degrees): the
        // target-bearing offsets +27, 0 and -27 from there.
        assert_eq!(taken, [27, 0, -27 - 20]);
        // So in the world the window follows the target (bearing 0), one reading's turn
        // behind: +27, +20, -7. Planned once per cycle, the angles 27, 0, -27 would have
        // been taken at 27, 20 and 13 degrees, all on one side of the target.
        assert_eq!(world_bearings, [27, 20, -7]);
        // All three keep their own entry in the reading table, at the bearing really used.
        let mut got: alloc::vec::Vec<i64> = n
            .readings()
            .entries()
            .iter()
            .map(|e| d(e.bearing))
            .collect();
        got.sort();
        assert_eq!(got, [-7, 20, 27]);
        assert_eq!(n.cycle().0, 2);
    }

    #[test]
    fn a_targeted_reading_is_aimed_where_the_target_will_be_when_it_is_taken() {
        // The target 90 degrees to the left; the robot has started turning toward it at
        // the turn-rate limit. The window is 117, 90, 63 degrees (from the turret at 180).
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let mut n = past_the_full_scan(pose, Vec2::new(0.0, 3.0));
        let cmd = n.command(pose, 1.0);
        assert_eq!(cmd.omega, 2.0);
        let first = n.next_angle();
        assert!((first - 117f64.to_radians()).abs() < 1e-12);
        let _ = take(&mut n, pose, 1.0, first, None);
        // The centre reading: seen from this pose the target bears 90 degrees, but the turret
        // needs about 1.2 s to get round and range, in which the robot turns more than the
        // 90 degrees to face the target (its resultant), so it stops there and the target will
        // be straight ahead.
        assert!(
            n.next_angle().abs() < 1e-9,
            "{}",
            n.next_angle().to_degrees()
        );
        // Standing still (no turn commanded), the same reading aims at 90 degrees.
        let mut still = past_the_full_scan(pose, Vec2::new(0.0, 3.0));
        let _ = take(&mut still, pose, 1.0, first, None);
        assert!((still.next_angle() - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn a_targeted_reading_across_the_cable_limit_is_skipped() {
        // The target nearly straight behind: bearing 170 degrees. The window 143..197 would
        // need the turret to unwind almost a full turn for the reading at 197 (-163).
        let start = Pose2::new(0.0, 0.0, 0.0);
        let target = Vec2::new(-4.0, 4.0 * libm::tan(10f64.to_radians()));
        let mut n = past_the_full_scan(start, target);
        assert_eq!(n.skipped_readings(), 1);
        let planned: alloc::vec::Vec<i64> = n
            .cycle_angles()
            .iter()
            .map(|a| libm::round(a.to_degrees()) as i64)
            .collect();
        assert_eq!(planned, [170, 143]);
        let mut turret = n.turret_angle();
        for k in 0..2 {
            let angle = n.next_angle();
            // No move of the cycle passes through the back.
            assert!((angle - turret).abs() < 1.0, "{turret} -> {angle}");
            turret = angle;
            let _ = take(&mut n, start, 1.0 + k as f64, angle, None);
        }
        assert_eq!(n.cycle().0, 2, "the cycle ends after its two readings");
        // The robot turns during a cycle so that the next reading moves across the limit:
        // it is skipped when it is aimed. The target bears 175.7 degrees: the plan is
        // 175.7 then 148.7 (202.7 is across the limit).
        let target = Vec2::new(-4.0, 0.3);
        let mut n = past_the_full_scan(start, target);
        assert_eq!((n.cycle_angles().len(), n.skipped_readings()), (2, 1));
        // The first reading is taken after a turn to the right by 60 degrees: from there the
        // target bears 235.7 degrees, and the second reading, 27 degrees short of it, would
        // be at 208.7, across the limit from this cycle's window.
        let turned = Pose2::new(0.0, 0.0, -60f64.to_radians());
        let angle = n.next_angle();
        let outcome = take(&mut n, turned, 1.0, angle, None);
        assert_eq!(outcome, ReadingOutcome::CycleComplete);
        assert_eq!((n.cycle().0, n.skipped_readings()), (2, 2));
    }

    #[test]
    fn the_turret_angle_is_kept_wrapped() {
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let mut n = nav(pose, Vec2::new(3.0, 0.0));
        let _ = take(&mut n, pose, 0.0, TAU + 0.1, None);
        assert!((n.turret_angle() - 0.1).abs() < 1e-12);
        let _ = take(&mut n, pose, 0.1, -PI, None);
        assert_eq!(n.turret_angle(), PI);
    }

    #[test]
    fn arrival_is_latched_through_the_navigator() {
        let pose = Pose2::new(0.0, 0.0, PI);
        let mut n = nav(pose, Vec2::new(0.05, 0.0));
        feed_cycle(&mut n, pose, 0.0, |_| None);
        assert_eq!(n.command(pose, 1.0), Command::STOP);
        assert!(n.arrived());
        n.set_target(Vec2::new(2.0, 0.0)).unwrap();
        assert!(!n.arrived());
        assert!(n.command(pose, 2.0).v > 0.0);
    }

    #[test]
    fn bad_readings_are_rejected_and_change_nothing() {
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let mut n = nav(pose, Vec2::new(4.0, 0.0));
        let r = Reading {
            pose,
            time: 0.0,
            angle: 0.0,
            range: Some(f64::NAN),
        };
        assert_eq!(n.on_reading(r).unwrap_err().name, "reading.range");
        let r = Reading {
            pose: Pose2::new(f64::INFINITY, 0.0, 0.0),
            range: Some(1.0),
            ..r
        };
        assert_eq!(n.on_reading(r).unwrap_err().name, "reading.pose");
        assert_eq!(n.readings_taken(), 0);
        assert_eq!(n.grid().occupied_count(), 0);
    }

    #[test]
    fn invalid_configuration_names_the_key() {
        let mut c = config();
        c.layout.max_range = 0.0;
        let e = Navigator::new(c, Pose2::default(), Vec2::new(1.0, 0.0)).unwrap_err();
        assert_eq!(e.name, "sensor.max_range");
        let e = Navigator::new(config(), Pose2::default(), Vec2::new(f64::NAN, 0.0)).unwrap_err();
        assert_eq!(e.name, "target.position");
    }
}
