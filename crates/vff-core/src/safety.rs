//! The safety governor: a speed that the sensing can back.
//!
//! The robot may only drive as fast as it can stop inside space that a recent reading has
//! shown free. The governor keeps what the readings showed:
//!
//! - every reading's **free cone**: the sensor's beam from where it stood, out to a little
//!   less than its echo (a sonar hears the nearest reflector anywhere in its cone, so the
//!   whole cone before the echo is free), or out to [`SafetyConfig::no_echo_range`] when
//!   nothing answered;
//! - the robot's own **recent path**: where its disc has just been is free too.
//!
//! Both age: a cone's free range shrinks by [`SafetyConfig::obstacle_speed`] for every
//! second since it was taken (something could have moved in), and a reading older than
//! [`SafetyConfig::max_age`] shows nothing.
//!
//! At each command the governor follows the robot's **swept disc** along the arc the command
//! would drive (radius [`SafetyConfig::robot_radius`], curvature `omega / v`), in steps of
//! [`STEP`]: at each step the disc's leading half-circle must lie in known free space and
//! clear of every occupied cell of the certainty grid. The distance to the first step that
//! fails is the **free distance** `d`. The speed is then limited so the robot can stop within
//! it, keeping [`SafetyConfig::margin`] and reacting after [`SafetyConfig::reaction_time`]:
//! `v * t_r + v^2 / (2 a) <= d - margin`, with `a` = [`SafetyConfig::deceleration`].
//!
//! When the free distance is short because nothing has *looked* there (not because an
//! obstacle is there), the governor says so ([`Limit::reason`] = [`Reason::Unseen`]) and the
//! navigator asks the turret to look along the direction of travel next.
//!
//! Everything is allocation-free after [`Governor::new`]; time comes in as an argument.

use core::f64::consts::PI;

use crate::control::Command;
use crate::error::{ParamError, in_range, non_negative, positive};
use crate::grid::CertaintyGrid;
use crate::math::{Pose2, Vec2, angle_diff, heading_of, norm, sin_cos, sqrt, unit};

/// Log-odds above the prior's from which a cell of a grid with evidence
/// ([`crate::grid::GridUpdate::Bayes`]) blocks the robot's disc, whatever its CV: the
/// navigators read where the echoes most likely came from, the governor does not bet on
/// it. 1.2 (from the default prior 0.2 to about 0.45) was chosen on the generated worlds
/// (issue 22, with a prior of 0.1 then): any echo's share (0.02) cost a fifth of the
/// arrivals to halt the robot at every smear, a CV of 1 (p = 1/2) let 3-7 % of the runs
/// collide.
pub const ECHO_EVIDENCE: f32 = 1.2;

/// Readings the governor remembers (the newest ones).
pub const CONES: usize = 96;
/// Positions of the robot's own path it remembers.
pub const PATH: usize = 64;
/// Step along the swept arc, m.
pub const STEP: f64 = 0.04;
/// Points sampled on the leading half of the disc at every step.
const ARC_POINTS: usize = 7;

/// Parameters of the safety governor (`[safety]` in scenario files).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyConfig {
    /// Whether the governor limits the speed. Default true; `false` gives the navigator's
    /// speed unchanged.
    pub enabled: bool,
    /// The deceleration the robot can brake with, m/s^2, `> 0`. Default 0.5.
    pub deceleration: f64,
    /// Clearance kept at the stopping point, m, `>= 0`. Default 0.05.
    pub margin: f64,
    /// Time before braking takes effect (the control period and the drive's lag), s,
    /// `>= 0`. Default 0.1.
    pub reaction_time: f64,
    /// Readings older than this show nothing free, s, `> 0`. Default 12.
    pub max_age: f64,
    /// How fast something unseen may move into space a reading showed free, m/s, `>= 0`:
    /// a reading's free range shrinks by this per second of its age. Default 0.05.
    pub obstacle_speed: f64,
    /// How far a reading without echo counts as free, m, `> 0` (a sonar may miss a weak or
    /// oblique reflector farther out). Default 2.0.
    pub no_echo_range: f64,
    /// The free range of a reading stops this short of its echo, m, `>= 0` (the echo's own
    /// resolution and the reflector's thickness). Default 0.05.
    pub echo_margin: f64,
    /// The farthest any reading counts as free, echo or not, m, `> 0`. Default `+inf` (no
    /// limit). A sonar whose flat surfaces answer only near normal incidence (the acoustic
    /// sensor model) does not hear a wall that crosses its cone at a grazing angle, before
    /// its echo or without one; only the diffuse echo that every surface gives near by
    /// ([`crate::sonar::SonarModel::diffuse_range`]) bounds where such a wall can be, and the
    /// scenario format sets this to that range for the acoustic model.
    pub free_range: f64,
    /// Certainty value from which a grid cell is an obstacle to the governor, `1..=255`.
    /// Default 3 (one HIMM hit).
    pub occupied_cv: u8,
    /// The robot's radius, m, `> 0`. Default 0.15; the simulator and the robot take it from
    /// `robot.radius`.
    pub robot_radius: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            deceleration: 0.5,
            margin: 0.05,
            reaction_time: 0.1,
            max_age: 12.0,
            obstacle_speed: 0.05,
            no_echo_range: 2.0,
            echo_margin: 0.05,
            free_range: f64::INFINITY,
            occupied_cv: 3,
            robot_radius: 0.15,
        }
    }
}

impl SafetyConfig {
    /// Check every field; errors name the `safety.*` key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let _ = positive("safety.deceleration", self.deceleration)?;
        let _ = non_negative("safety.margin", self.margin)?;
        let _ = in_range(
            "safety.reaction_time",
            self.reaction_time,
            0.0,
            10.0,
            "a time in [0, 10] s",
        )?;
        let _ = positive("safety.max_age", self.max_age)?;
        let _ = non_negative("safety.obstacle_speed", self.obstacle_speed)?;
        let _ = positive("safety.no_echo_range", self.no_echo_range)?;
        let _ = non_negative("safety.echo_margin", self.echo_margin)?;
        if self.free_range.is_nan() || self.free_range <= 0.0 {
            return Err(ParamError::new(
                "safety.free_range",
                self.free_range,
                "a range > 0 m (inf for no limit)",
            ));
        }
        if self.occupied_cv == 0 {
            return Err(ParamError::new(
                "safety.occupied_cv",
                0.0,
                "an integer in 1..=255",
            ));
        }
        let _ = positive("robot.radius", self.robot_radius)?;
        Ok(())
    }

    /// The fastest speed (m/s) that stops within `free` m: the root of
    /// `v t_r + v^2 / (2 a) = free - margin` (0 when `free <= margin`).
    pub fn speed_for(&self, free: f64) -> f64 {
        let d = free - self.margin;
        if d.is_nan() || d <= 0.0 {
            return 0.0;
        }
        let (a, t) = (self.deceleration, self.reaction_time);
        a * (sqrt(t * t + 2.0 * d / a) - t)
    }

    /// The distance (m) a robot at `v` m/s needs to stop, margin included.
    pub fn stopping_distance(&self, v: f64) -> f64 {
        let v = v.abs();
        v * self.reaction_time + v * v / (2.0 * self.deceleration) + self.margin
    }
}

/// One reading's free cone.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Cone {
    apex: Vec2,
    bearing: f64,
    half: f64,
    /// Free range when taken, m.
    free: f64,
    time: f64,
}

/// Why the free distance ends where it does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reason {
    /// The whole checked arc is known free: the speed is not limited.
    Clear,
    /// An occupied grid cell lies in the robot's way.
    Obstacle,
    /// No recent reading covers the robot's way there: look before driving on.
    Unseen,
}

/// What the governor decided at a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// The free distance along the swept arc, m (the checked horizon when nothing stops it).
    pub free: f64,
    /// Why it ends there.
    pub reason: Reason,
    /// The speed limit it gives, m/s.
    pub v_max: f64,
    /// The direction of travel checked, world frame, rad.
    pub direction: f64,
}

/// The governor. See the [module docs](self).
#[derive(Debug, Clone)]
pub struct Governor {
    cfg: SafetyConfig,
    half_angle: f64,
    cones: [Cone; CONES],
    n_cones: usize,
    next_cone: usize,
    path: [Vec2; PATH],
    n_path: usize,
    next_path: usize,
    last: Option<Limit>,
}

impl Governor {
    /// A governor for a sensor whose beam has the half-angle `beam_half_angle` (rad, in
    /// `(0, pi)`; for exact rays, half the angle between two rays).
    pub fn new(cfg: SafetyConfig, beam_half_angle: f64) -> Result<Self, ParamError> {
        cfg.validate()?;
        let half = in_range(
            "sensor.beam_width",
            beam_half_angle,
            1e-6,
            PI,
            "a beam half-angle in (0, pi) rad",
        )?;
        let zero = Cone {
            apex: Vec2::zeros(),
            bearing: 0.0,
            half: 0.0,
            free: 0.0,
            time: f64::NEG_INFINITY,
        };
        Ok(Self {
            cfg,
            half_angle: half,
            cones: [zero; CONES],
            n_cones: 0,
            next_cone: 0,
            path: [Vec2::zeros(); PATH],
            n_path: 0,
            next_path: 0,
            last: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SafetyConfig {
        &self.cfg
    }

    /// The half-angle of one reading's free cone, rad.
    pub fn beam_half_angle(&self) -> f64 {
        self.half_angle
    }

    /// The decision of the last [`Governor::limit`], if any.
    pub fn last(&self) -> Option<&Limit> {
        self.last.as_ref()
    }

    /// Forget every reading and the path (e.g. when the robot is carried elsewhere).
    pub fn clear(&mut self) {
        self.n_cones = 0;
        self.n_path = 0;
        self.last = None;
    }

    /// Take in a reading taken at `time` (s) from `apex` (m, world) along the world bearing
    /// `bearing` (rad): `Some(range)` (m) frees the cone up to the echo, `None` (no echo) up
    /// to [`SafetyConfig::no_echo_range`].
    pub fn on_reading(&mut self, apex: Vec2, bearing: f64, range: Option<f64>, time: f64) {
        let free = match range {
            Some(r) => r - self.cfg.echo_margin,
            None => self.cfg.no_echo_range,
        }
        .min(self.cfg.free_range);
        if !(free > 0.0 && apex.x.is_finite() && apex.y.is_finite() && bearing.is_finite()) {
            return;
        }
        self.cones[self.next_cone] = Cone {
            apex,
            bearing,
            half: self.half_angle,
            free,
            time,
        };
        self.next_cone = (self.next_cone + 1) % CONES;
        self.n_cones = (self.n_cones + 1).min(CONES);
    }

    /// Take in the robot's position (m): its disc there is free space. Positions closer than
    /// half the robot's radius to the last one kept are skipped.
    pub fn on_pose(&mut self, position: Vec2) {
        if !(position.x.is_finite() && position.y.is_finite()) {
            return;
        }
        if self.n_path > 0 {
            let last = self.path[(self.next_path + PATH - 1) % PATH];
            if norm(position - last) < 0.5 * self.cfg.robot_radius {
                return;
            }
        }
        self.path[self.next_path] = position;
        self.next_path = (self.next_path + 1) % PATH;
        self.n_path = (self.n_path + 1).min(PATH);
    }

    /// Whether point `p` (m) is known free at `now` (s): inside a recent reading's cone
    /// before its (aged) free range, within the robot's disc at one of its recent
    /// positions, or within the robot's present disc grown by the margin.
    fn known_free(&self, p: Vec2, here: Vec2, now: f64) -> bool {
        let r = self.cfg.robot_radius;
        let grown = r + self.cfg.margin;
        if (p - here).norm_squared() <= grown * grown {
            return true;
        }
        for q in self.path.iter().take(self.n_path) {
            if (p - *q).norm_squared() <= r * r {
                return true;
            }
        }
        // Newest first: the first cone that holds the point decides.
        for k in 0..self.n_cones {
            let c = &self.cones[(self.next_cone + CONES - 1 - k) % CONES];
            let age = now - c.time;
            if age > self.cfg.max_age {
                continue;
            }
            let free = c.free - self.cfg.obstacle_speed * age.max(0.0);
            let d = p - c.apex;
            let dist2 = d.norm_squared();
            if dist2 > free * free {
                continue;
            }
            if dist2 < 1e-18 || angle_diff(c.bearing, heading_of(d)).abs() <= c.half {
                return true;
            }
        }
        false
    }

    /// Whether a disc of the robot's radius at `p` overlaps an occupied grid cell (the cell
    /// as the square it is): a CV of at least `occupied_cv`, or with log-odds evidence
    /// ([`crate::grid::GridUpdate::Bayes`]) more than [`ECHO_EVIDENCE`] above the prior.
    fn blocked(&self, grid: &CertaintyGrid, p: Vec2) -> bool {
        let r = self.cfg.robot_radius;
        let s = grid.cell_size();
        let h = 0.5 * s;
        let reach = r + h * core::f64::consts::SQRT_2;
        let cells = (reach / s) as usize * 2 + 3;
        let Some(rect) = grid.window_bounds(p, cells | 1) else {
            return false;
        };
        // With log-odds evidence, any echo's evidence above the prior blocks: an echo says
        // "something on this arc", and the governor does not bet on which arc cell it was.
        let suspect = grid.logodds().zip(grid.prior_logodds());
        let width = grid.width();
        for iy in rect.iy0..rect.iy1 {
            let row = grid.row(iy);
            for ix in rect.ix0..rect.ix1 {
                let echoed = suspect.is_some_and(|(l, prior)| {
                    l.get(iy * width + ix)
                        .is_some_and(|&x| x > prior + ECHO_EVIDENCE)
                });
                if echoed || row.get(ix).copied().unwrap_or(0) >= self.cfg.occupied_cv {
                    let c = grid.cell_center(ix, iy);
                    let dx = ((c.x - p.x).abs() - h).max(0.0);
                    let dy = ((c.y - p.y).abs() - h).max(0.0);
                    if dx * dx + dy * dy < r * r {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// Limit `cmd`, the navigator's command for a robot at `pose` at `now` (s), to a speed
    /// that stops within the known free space of its swept arc. Records the decision
    /// ([`Governor::last`]). With the governor disabled, or for a command that does not
    /// drive forward, `cmd` comes back unchanged.
    pub fn limit(&mut self, grid: &CertaintyGrid, pose: Pose2, now: f64, cmd: Command) -> Command {
        if !self.cfg.enabled || cmd.v.is_nan() || cmd.v <= 0.0 {
            self.last = None;
            return cmd;
        }
        let horizon = self.cfg.stopping_distance(cmd.v) + STEP;
        let (free, reason, direction) = self.free_distance(grid, pose, now, cmd, horizon);
        let v_max = if reason == Reason::Clear {
            cmd.v
        } else {
            self.cfg.speed_for(free)
        };
        self.last = Some(Limit {
            free,
            reason,
            v_max,
            direction,
        });
        Command::new(cmd.v.min(v_max), cmd.omega)
    }

    /// The free distance (m, up to `horizon`) of a straight drive from `pose` along its
    /// heading, and why it ends: what [`Governor::limit`] would find for a command that does
    /// not turn. Records nothing; a disabled governor still answers.
    pub fn free_straight(
        &self,
        grid: &CertaintyGrid,
        pose: Pose2,
        now: f64,
        horizon: f64,
    ) -> (f64, Reason) {
        let (free, reason, _) =
            self.free_distance(grid, pose, now, Command::new(1.0, 0.0), horizon.max(STEP));
        (free, reason)
    }

    /// The free distance along the arc of `cmd` from `pose`, up to `horizon` m; why it ends;
    /// and the heading at its end (world, rad).
    fn free_distance(
        &self,
        grid: &CertaintyGrid,
        pose: Pose2,
        now: f64,
        cmd: Command,
        horizon: f64,
    ) -> (f64, Reason, f64) {
        let here = pose.position();
        let kappa = if cmd.v > 1e-9 { cmd.omega / cmd.v } else { 0.0 };
        let r = self.cfg.robot_radius;
        let steps = libm::ceil(horizon / STEP).max(1.0) as usize;
        let mut theta = pose.theta;
        for k in 1..=steps {
            let s = k as f64 * STEP;
            // The disc's centre after s metres of the arc (straight when kappa is tiny).
            let (p, th) = arc_point(pose, kappa, s);
            theta = th;
            if self.blocked(grid, p) {
                return ((s - STEP).max(0.0), Reason::Obstacle, th);
            }
            for j in 0..ARC_POINTS {
                let a = th - 0.5 * PI + PI * j as f64 / (ARC_POINTS - 1) as f64;
                let q = p + unit(a) * r;
                if !self.known_free(q, here, now) {
                    return ((s - STEP).max(0.0), Reason::Unseen, th);
                }
            }
        }
        (horizon, Reason::Clear, theta)
    }
}

/// The pose's position after `s` m along an arc of curvature `kappa` (1/m) from `pose`, and
/// the heading there.
fn arc_point(pose: Pose2, kappa: f64, s: f64) -> (Vec2, f64) {
    let th = pose.theta + kappa * s;
    if kappa.abs() < 1e-6 {
        let (sn, cs) = sin_cos(pose.theta);
        return (pose.position() + Vec2::new(cs, sn) * s, th);
    }
    let (s0, c0) = sin_cos(pose.theta);
    let (s1, c1) = sin_cos(th);
    let p = pose.position() + Vec2::new(s1 - s0, c0 - c1) / kappa;
    (p, th)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridConfig;

    fn grid() -> CertaintyGrid {
        CertaintyGrid::new(GridConfig {
            width: 100,
            height: 100,
            origin: Vec2::new(-5.0, -5.0),
            ..GridConfig::default()
        })
        .unwrap()
    }

    fn governor() -> Governor {
        Governor::new(SafetyConfig::default(), 27.5f64.to_radians()).unwrap()
    }

    const FULL: Command = Command { v: 0.3, omega: 0.0 };

    #[test]
    fn stopping_distance_and_speed_are_inverse() {
        let c = SafetyConfig::default();
        for v in [0.05, 0.1, 0.3, 1.0] {
            let d = c.stopping_distance(v);
            assert!((c.speed_for(d) - v).abs() < 1e-12, "{v}");
        }
        assert_eq!(c.speed_for(c.margin), 0.0);
        assert_eq!(c.speed_for(-1.0), 0.0);
    }

    #[test]
    fn with_fresh_readings_in_free_space_it_keeps_full_speed() {
        let mut g = governor();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        // Three readings ahead, nothing echoing within 2 m.
        for b in [-0.47, 0.0, 0.47] {
            g.on_reading(Vec2::zeros(), b, None, 0.0);
        }
        let cmd = g.limit(&grid(), pose, 0.1, FULL);
        assert_eq!(cmd, FULL);
        assert_eq!(g.last().unwrap().reason, Reason::Clear);
    }

    #[test]
    fn a_wall_not_yet_sensed_stops_the_robot_before_it() {
        let mut g = governor();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        // Nothing looked ahead: the robot may only move within its own disc and margin.
        let cmd = g.limit(&grid(), pose, 0.0, FULL);
        assert!(cmd.v < 0.05, "{cmd:?}");
        assert_eq!(g.last().unwrap().reason, Reason::Unseen);
        // The three readings ahead echo at 0.6 m (the wall's nearest point is in every cone):
        // free up to 0.55 m. At full speed the robot needs 0.17 m to stop: it may drive on.
        for b in [-0.47, 0.0, 0.47] {
            g.on_reading(Vec2::zeros(), b, Some(0.6), 0.0);
        }
        assert_eq!(g.limit(&grid(), pose, 0.0, FULL), FULL);
        // 0.25 m on, the disc's nose may come only 0.15 m further (to 0.55 m): it slows.
        let on = Pose2::new(0.25, 0.0, 0.0);
        let cmd = g.limit(&grid(), on, 0.0, FULL);
        let l = *g.last().unwrap();
        assert!((l.free - 0.12).abs() < 1e-9, "{l:?}");
        assert_eq!(l.reason, Reason::Unseen);
        assert!((cmd.v - SafetyConfig::default().speed_for(0.12)).abs() < 1e-12);
        assert!(cmd.v < FULL.v && cmd.v > 0.1, "{cmd:?}");
        // Closer in, it stops: 0.35 m on, its nose is 0.05 m from the end of the free cone.
        let near = Pose2::new(0.35, 0.0, 0.0);
        let cmd = g.limit(&grid(), near, 0.0, FULL);
        assert_eq!(cmd.v, 0.0, "{:?}", g.last());
    }

    #[test]
    fn an_occupied_cell_in_the_way_limits_the_speed() {
        let mut g = governor();
        let mut gr = grid();
        // The cell [0.3, 0.4] x [0, 0.1]: the disc's nose reaches 0.36 m within the stopping
        // distance at full speed.
        let (ix, iy) = gr.world_to_cell(Vec2::new(0.35, 0.0)).unwrap();
        gr.set_cv(ix, iy, 15);
        for b in [-0.47, 0.0, 0.47] {
            g.on_reading(Vec2::zeros(), b, None, 0.0);
        }
        let _ = g.limit(&gr, Pose2::new(0.0, 0.0, 0.0), 0.0, FULL);
        assert_eq!(g.last().unwrap().reason, Reason::Obstacle);
        // The same cell beside the path (1 m to the left) does not.
        let mut gr = grid();
        let (ix, iy) = gr.world_to_cell(Vec2::new(0.35, 1.0)).unwrap();
        gr.set_cv(ix, iy, 15);
        let cmd = g.limit(&gr, Pose2::new(0.0, 0.0, 0.0), 0.0, FULL);
        assert_eq!(cmd, FULL);
    }

    #[test]
    fn a_stale_reading_slows_the_robot() {
        let mut g = governor();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        for b in [-0.47, 0.0, 0.47] {
            g.on_reading(Vec2::zeros(), b, None, 0.0);
        }
        assert_eq!(g.limit(&grid(), pose, 1.0, FULL), FULL);
        // 11 s on, the free range has shrunk by 0.55 m but still covers the stop.
        assert_eq!(g.limit(&grid(), pose, 11.0, FULL), FULL);
        // Past max_age it shows nothing.
        let cmd = g.limit(&grid(), pose, 13.0, FULL);
        assert!(cmd.v < 0.05, "{cmd:?}");
        assert_eq!(g.last().unwrap().reason, Reason::Unseen);
    }

    #[test]
    fn the_governor_follows_the_arc_of_a_turn() {
        let mut g = governor();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        // Readings only straight ahead; a hard left turn leaves that cone.
        g.on_reading(Vec2::zeros(), 0.0, None, 0.0);
        g.on_reading(Vec2::zeros(), 0.47, None, 0.0);
        g.on_reading(Vec2::zeros(), -0.47, None, 0.0);
        assert_eq!(g.limit(&grid(), pose, 0.0, FULL), FULL);
        assert_eq!(g.last().unwrap().reason, Reason::Clear);
        // A 0.15 m radius arc: within its stopping distance the disc swings out past 54.5
        // degrees, beyond the cones.
        let turn = Command::new(0.3, 2.0);
        let cmd = g.limit(&grid(), pose, 0.0, turn);
        let l = *g.last().unwrap();
        assert_eq!(l.reason, Reason::Unseen, "{l:?}");
        assert!(cmd.v < turn.v && cmd.omega == turn.omega, "{cmd:?}");
        let (p, th) = arc_point(pose, 2.0 / 0.3, core::f64::consts::FRAC_PI_2 * 0.15);
        assert!((p - Vec2::new(0.15, 0.15)).norm() < 1e-9 && (th - PI / 2.0).abs() < 1e-6);
    }

    #[test]
    fn disabled_it_changes_nothing_and_bad_settings_are_named() {
        let mut g = Governor::new(
            SafetyConfig {
                enabled: false,
                ..SafetyConfig::default()
            },
            0.48,
        )
        .unwrap();
        assert_eq!(g.limit(&grid(), Pose2::default(), 0.0, FULL), FULL);
        let bad = |c: SafetyConfig| Governor::new(c, 0.48).unwrap_err().name;
        let d = SafetyConfig::default();
        assert_eq!(
            bad(SafetyConfig {
                deceleration: 0.0,
                ..d
            }),
            "safety.deceleration"
        );
        assert_eq!(bad(SafetyConfig { margin: -1.0, ..d }), "safety.margin");
        assert_eq!(
            bad(SafetyConfig {
                occupied_cv: 0,
                ..d
            }),
            "safety.occupied_cv"
        );
        assert_eq!(
            bad(SafetyConfig {
                max_age: f64::NAN,
                ..d
            }),
            "safety.max_age"
        );
    }
}
