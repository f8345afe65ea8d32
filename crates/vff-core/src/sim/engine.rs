//! The loop itself: one run's state ([`Sim`]), its sampled and continuous integration, and
//! the ODE systems and events they integrate (the held command, the paper's continuous
//! right-hand side, collision and arrival).

use alloc::vec::Vec;

use super::{
    HISTOGRAM_PERIOD, HistogramFrame, Observer, ReadingRecord, RunResult, SensorKind, Setup,
    SimError, SimMode, check,
};
use crate::control::{Command, Controller};
use crate::grid::GridSource;
use crate::kinematics::unicycle_rhs;
use crate::math::{Pose2, Vec2, norm, unit, wrap_angle};
use crate::metrics::{MetricsInput, Outcome, Sample, compute};
use crate::navigator::{Navigator, Reading};
use crate::ode::{Advance, DenseSolution, Direction, Event, OdeOptions, OdeSystem, Rk23, Stepped};
use crate::sonar::{SimRng, Transducer};
use crate::vff::{Forces, VffParams, attractive, repulsion};
use crate::world::{Motion, World};

/// The unicycle under a held command.
struct Held {
    cmd: Command,
}

impl OdeSystem<3> for Held {
    fn rhs(&mut self, _t: f64, y: &[f64; 3], dydt: &mut [f64; 3]) {
        *dydt = unicycle_rhs(y[2], self.cmd);
    }
}

/// Collision: the clearance of the robot's disc falls through zero. Checked inside long
/// steps too, at least every `max_interval` seconds.
struct CollisionEvent<'a> {
    world: &'a World,
    radius: f64,
    max_interval: f64,
}

impl<'a> CollisionEvent<'a> {
    /// The collision event of `setup`: checked at least every time the robot (at up to
    /// `v_max`) and the fastest obstacle could close half the robot's radius between them,
    /// so a long step cannot carry the disc through a thin wall unseen (a graze shallower
    /// than about `radius / 32` can still go unnoticed).
    fn new(setup: &'a Setup) -> Self {
        let closing = setup.navigator.controller.v_max + fastest_obstacle(&setup.world);
        Self {
            world: &setup.world,
            radius: setup.robot.radius,
            max_interval: 0.5 * setup.robot.radius / closing,
        }
    }
}

/// The highest speed of any obstacle of `world`, m/s.
fn fastest_obstacle(world: &World) -> f64 {
    world
        .obstacles()
        .iter()
        .map(|o| match o.motion() {
            Motion::Static => 0.0,
            Motion::ConstantVelocity { velocity } => norm(*velocity),
            Motion::Waypoints { speed, .. } => *speed,
        })
        .fold(0.0, f64::max)
}

impl Event<3> for CollisionEvent<'_> {
    fn value(&mut self, t: f64, y: &[f64; 3]) -> f64 {
        let c = self.world.clearance(Vec2::new(y[0], y[1]), self.radius, t);
        // An empty world has infinite clearance; keep the event function finite.
        c.min(1.0e9)
    }
    fn direction(&self) -> Direction {
        Direction::Falling
    }
    fn terminal(&self) -> bool {
        true
    }
    fn max_interval(&self) -> f64 {
        self.max_interval
    }
}

/// Arrival: the distance to the target falls through the goal tolerance; checked inside
/// long steps too, so the robot cannot cross the tolerance circle between two step ends.
/// Once `armed` is off (after arrival) it never triggers.
struct ArrivalEvent {
    target: Vec2,
    tolerance: f64,
    max_interval: f64,
    armed: bool,
}

impl Event<3> for ArrivalEvent {
    fn value(&mut self, _t: f64, y: &[f64; 3]) -> f64 {
        if !self.armed {
            return 1.0;
        }
        norm(self.target - Vec2::new(y[0], y[1])) - self.tolerance
    }
    fn direction(&self) -> Direction {
        Direction::Falling
    }
    fn terminal(&self) -> bool {
        true
    }
    fn max_interval(&self) -> f64 {
        self.max_interval
    }
}

/// The paper's continuous model: ideal rays, force and steering law inside the RHS.
struct ContinuousRhs<'a> {
    world: &'a World,
    bearings: &'a [f64],
    max_range: f64,
    vff: VffParams,
    cv: f64,
    controller: Controller,
    target: Vec2,
    stopped: bool,
}

impl ContinuousRhs<'_> {
    /// The command at `pose` at time `t` (s): [`Controller::law`] under the ideal forces, or
    /// [`Command::STOP`] once arrived.
    fn command(&self, t: f64, pose: Pose2) -> Command {
        if self.stopped {
            return Command::STOP;
        }
        self.controller.law(pose, &self.forces(t, pose))
    }

    /// VFF forces from exact rays at the robot-frame bearings: each hit point pushes by the
    /// [`repulsion`] law with certainty `cv`, away from itself.
    fn forces(&self, t: f64, pose: Pose2) -> Forces {
        let origin = pose.position();
        let mut rep = Vec2::zeros();
        for &b in self.bearings {
            let dir = pose.theta + b;
            if let Some(d) = self.world.ray_cast(origin, dir, self.max_range, t) {
                // The hit point lies d along the beam: away from it is back along the beam.
                rep += repulsion(&self.vff, self.cv, unit(dir) * -d);
            }
        }
        Forces::from_parts(rep, attractive(&self.vff, origin, self.target))
    }
}

impl OdeSystem<3> for ContinuousRhs<'_> {
    fn rhs(&mut self, t: f64, y: &[f64; 3], dydt: &mut [f64; 3]) {
        let pose = Pose2::new(y[0], y[1], y[2]);
        *dydt = unicycle_rhs(y[2], self.command(t, pose));
    }
}

/// The body of [`run`](super::run).
pub(super) fn run(setup: &Setup, observer: &mut dyn Observer) -> Result<RunResult, SimError> {
    let nav = check(setup)?;
    let options = OdeOptions::<3>::with_tolerances(setup.sim.rtol, setup.sim.atol);
    options.validate()?;
    let rk = Rk23::new(options)?;
    let truth = matches!(nav.grid().config().source, GridSource::Truth { .. })
        .then(|| Truth::of(setup, nav.grid()));
    let mut sim = Sim {
        setup,
        truth,
        nav,
        rk,
        rng: SimRng::new(setup.sim.seed),
        samples: Vec::new(),
        readings: Vec::new(),
        ranging_time: 0.0,
        arrival: None,
        best_distance: f64::INFINITY,
        last_progress: 0.0,
        bearings: Vec::new(),
        histograms: Vec::new(),
        next_histogram: 0.0,
        dense: DenseSolution::new(
            0.0,
            [
                setup.robot.start.x,
                setup.robot.start.y,
                setup.robot.start.theta,
            ],
            true,
        ),
    };
    if let SensorKind::Ideal { count } | SensorKind::Ring { count } = setup.sensor {
        sim.bearings = sim.nav.cycle_angles().to_vec();
        debug_assert_eq!(sim.bearings.len(), count);
    }
    let outcome = match setup.sim.mode {
        SimMode::Sampled => sim.run_sampled(observer)?,
        SimMode::Continuous => sim.run_continuous(observer)?,
    };
    observer.on_outcome(&outcome);
    let start = setup.robot.start.position();
    let metrics = compute(
        &sim.samples,
        &MetricsInput {
            target: setup.target,
            start,
            arrival: sim.arrival,
            readings: sim.readings.len(),
            ranging_time: sim.ranging_time,
            zigzag_threshold: setup.sim.zigzag_threshold,
            goal_tolerance: setup.navigator.controller.goal_tolerance,
        },
    );
    Ok(RunResult {
        outcome,
        metrics,
        stats: sim.rk.stats(),
        grid: sim.nav.grid().clone(),
        samples: sim.samples,
        readings: sim.readings,
        dense: sim.dense,
        histograms: sim.histograms,
    })
}

/// The true occupancy of the grid's cells for the oracle ([`GridSource::Truth`]): a cell is
/// occupied when an obstacle comes within half a cell of its centre.
enum Truth {
    /// A world without moving obstacles: one flag per cell, row-major, made at the start.
    Static(Vec<bool>),
    /// A world with moving obstacles: asked of the world at each reading's time.
    Moving,
}

impl Truth {
    /// The truth of `setup`'s world on the grid `grid`.
    fn of(setup: &Setup, grid: &crate::grid::CertaintyGrid) -> Self {
        let world = &setup.world;
        if world
            .obstacles()
            .iter()
            .any(|o| !matches!(o.motion(), Motion::Static))
        {
            return Truth::Moving;
        }
        let half_cell = 0.5 * grid.cell_size();
        let mut mask = Vec::with_capacity(grid.width() * grid.height());
        for iy in 0..grid.height() {
            for ix in 0..grid.width() {
                mask.push(world.distance(grid.cell_center(ix, iy), 0.0) <= half_cell);
            }
        }
        Truth::Static(mask)
    }
}

/// The state of one run.
struct Sim<'a> {
    setup: &'a Setup,
    nav: Navigator,
    rk: Rk23<3>,
    rng: SimRng,
    samples: Vec<Sample>,
    readings: Vec<ReadingRecord>,
    ranging_time: f64,
    arrival: Option<f64>,
    best_distance: f64,
    last_progress: f64,
    bearings: Vec<f64>,
    histograms: Vec<HistogramFrame>,
    next_histogram: f64,
    dense: DenseSolution<3>,
    /// The oracle's true occupancy, with [`GridSource::Truth`].
    truth: Option<Truth>,
}

impl Sim<'_> {
    /// Keep VFH+'s histograms of the command just made, every [`HISTOGRAM_PERIOD`].
    fn record_histogram(&mut self, t: f64, pose: Pose2) {
        if self.nav.method() != crate::navigator::Method::VfhPlus || t + 1e-9 < self.next_histogram
        {
            return;
        }
        let Some(decision) = self.nav.vfh().last() else {
            return;
        };
        self.next_histogram = t + HISTOGRAM_PERIOD;
        let v = self.nav.vfh();
        self.histograms.push(HistogramFrame {
            t,
            pose,
            sector_width: v.params().sector_width,
            primary: v.primary().iter().map(|&h| h as f32).collect(),
            masked: v.masked().to_vec(),
            direction: decision.direction,
        });
    }

    fn pose(&self) -> Pose2 {
        let y = self.rk.y();
        Pose2::new(y[0], y[1], wrap_angle(y[2]))
    }

    fn clearance(&self, pose: Pose2, t: f64) -> f64 {
        self.setup
            .world
            .clearance(pose.position(), self.setup.robot.radius, t)
    }

    fn record_sample(&mut self, t: f64, pose: Pose2, cmd: Command, observer: &mut dyn Observer) {
        let s = Sample {
            t,
            x: pose.x,
            y: pose.y,
            theta: pose.theta,
            v: cmd.v,
            omega: cmd.omega,
            clearance: self.clearance(pose, t),
        };
        self.samples.push(s);
        observer.on_sample(&s, &self.nav);
    }

    /// One reading at robot-frame `angle` from `pose` at time `t`, handed to the navigator.
    fn take_reading(
        &mut self,
        t: f64,
        pose: Pose2,
        angle: f64,
        exact: bool,
        observer: &mut dyn Observer,
    ) -> Result<(), SimError> {
        let bearing = pose.theta + angle;
        let origin = pose.position();
        let sonar = &self.setup.sonar;
        let range = if exact {
            self.setup
                .world
                .ray_cast(origin, bearing, sonar.max_range, t)
        } else {
            sonar.measure(&self.setup.world, origin, bearing, t, &mut self.rng)
        };
        self.deliver_reading(t, pose, angle, range, observer)
    }

    /// Fire the ring's sonars of firing group `group` together at `t` (each hears the others'
    /// pulses: [`SonarModel::ring_echoes`]) and hand their first echoes to the navigator.
    fn fire_ring_group(
        &mut self,
        t: f64,
        pose: Pose2,
        group: usize,
        observer: &mut dyn Observer,
    ) -> Result<(), SimError> {
        let groups = self.setup.sonar.firing_groups.max(1);
        let fired: Vec<(usize, Transducer)> = self
            .bearings
            .iter()
            .enumerate()
            .filter(|(i, _)| i % groups == group % groups)
            .map(|(i, a)| {
                (
                    i,
                    Transducer {
                        position: pose.position(),
                        bearing: pose.theta + a,
                    },
                )
            })
            .collect();
        let sonars: Vec<Transducer> = fired.iter().map(|(_, s)| *s).collect();
        let echoes = self
            .setup
            .sonar
            .ring_echoes(&self.setup.world, &sonars, t, &mut self.rng);
        for ((i, _), e) in fired.iter().zip(echoes) {
            let angle = self.bearings[*i];
            self.deliver_reading(t, pose, angle, e.first(), observer)?;
        }
        Ok(())
    }

    /// Hand one reading to the navigator, keep it and tell the observer.
    fn deliver_reading(
        &mut self,
        t: f64,
        pose: Pose2,
        angle: f64,
        range: Option<f64>,
        observer: &mut dyn Observer,
    ) -> Result<(), SimError> {
        let bearing = pose.theta + angle;
        let reading = Reading {
            pose,
            time: t,
            angle,
            range,
        };
        let _ = self.nav.on_reading(reading)?;
        if let Some(truth) = &self.truth {
            let world = &self.setup.world;
            let half_cell = 0.5 * self.nav.grid().cell_size();
            let width = self.nav.grid().width();
            self.nav
                .write_truth(&reading, |ix, iy, centre| match truth {
                    Truth::Static(mask) => mask.get(iy * width + ix).copied().unwrap_or(false),
                    Truth::Moving => world.distance(centre, t) <= half_cell,
                });
        }
        let rec = ReadingRecord {
            t,
            angle,
            bearing: wrap_angle(bearing),
            range,
            pose,
        };
        self.readings.push(rec);
        observer.on_reading(&rec, &self.nav);
        Ok(())
    }

    /// Progress bookkeeping at a control update; `Some(outcome)` ends the run.
    fn check_end(&mut self, t: f64, pose: Pose2) -> Option<Outcome> {
        let d = norm(self.setup.target - pose.position());
        if let Some(ta) = self.arrival {
            // The time after arrival counts in the run's budget: it ends by `t_max`.
            if t >= ta + self.setup.sim.after_arrival || t >= self.setup.sim.t_max {
                return Some(Outcome::Reached { time: ta });
            }
            return None;
        }
        if d < self.best_distance - self.setup.sim.stuck_distance {
            self.best_distance = d;
            self.last_progress = t;
        } else if t - self.last_progress > self.setup.sim.stuck_time {
            return Some(Outcome::Stuck {
                time: t,
                position: pose.position(),
            });
        }
        if t >= self.setup.sim.t_max {
            return Some(Outcome::Timeout { time: t });
        }
        None
    }

    fn run_sampled(&mut self, observer: &mut dyn Observer) -> Result<Outcome, SimError> {
        let setup = self.setup;
        let period = setup.sim.control_period;
        let start = setup.robot.start;
        let mut held = Held { cmd: Command::STOP };
        self.rk.reset(
            &mut held,
            0.0,
            [start.x, start.y, start.theta],
            f64::INFINITY,
        )?;
        let ranging = self.nav.schedule().config().ranging_time;
        let mut t = 0.0;
        let mut k: u64 = 0;
        let mut next_control: f64 = 0.0;
        let mut ring_group = 0usize;
        let mut next_reading = match setup.sensor {
            SensorKind::Rotating => self.nav.next_reading_time(),
            SensorKind::Ring { .. } => ranging,
            SensorKind::Ideal { .. } => f64::INFINITY,
        };
        loop {
            let t_next = next_control.min(next_reading);
            if t_next > t {
                let mut collision = CollisionEvent::new(setup);
                let dense = &mut self.dense;
                let adv = self.rk.advance_to_observed(
                    &mut held,
                    t_next,
                    &mut [&mut collision],
                    |_| {},
                    |s| dense.push(*s),
                )?;
                if let Advance::Event(hit) = adv {
                    let pose = Pose2::new(hit.y[0], hit.y[1], wrap_angle(hit.y[2]));
                    self.record_sample(hit.t, pose, Command::STOP, observer);
                    return Ok(Outcome::Collided {
                        time: hit.t,
                        position: pose.position(),
                    });
                }
                t = t_next;
            }
            let pose = self.pose();
            if next_reading <= t {
                match setup.sensor {
                    SensorKind::Rotating => {
                        let angle = self.nav.next_angle();
                        self.take_reading(t, pose, angle, false, observer)?;
                        self.ranging_time += ranging;
                        next_reading = t + self.nav.next_reading_time();
                    }
                    SensorKind::Ring { .. } => {
                        self.fire_ring_group(t, pose, ring_group, observer)?;
                        ring_group += 1;
                        self.ranging_time += ranging;
                        next_reading = t + ranging;
                    }
                    SensorKind::Ideal { .. } => next_reading = f64::INFINITY,
                }
            }
            if next_control <= t {
                if let SensorKind::Ideal { .. } = setup.sensor {
                    for i in 0..self.bearings.len() {
                        let angle = self.bearings[i];
                        self.take_reading(t, pose, angle, true, observer)?;
                    }
                }
                let cmd = self.nav.command(pose, t);
                if self.nav.arrived() && self.arrival.is_none() {
                    self.arrival = Some(t);
                }
                held.cmd = cmd;
                self.rk.refresh(&mut held)?;
                self.record_histogram(t, pose);
                self.record_sample(t, pose, cmd, observer);
                if !observer.keep_going(t) {
                    return Err(SimError::Cancelled { time: t });
                }
                if let Some(outcome) = self.check_end(t, pose) {
                    return Ok(outcome);
                }
                k += 1;
                next_control = k as f64 * period;
            }
        }
    }

    /// The continuous model: one integration from 0 to the last output time, stepped with
    /// [`Rk23::step_events`]; the output times `k * control_period` that fall in each step
    /// are sampled from its interpolant. Arrival stops the robot (the right-hand side
    /// becomes zero, one slope refresh) and the integration goes on; a collision ends it.
    fn run_continuous(&mut self, observer: &mut dyn Observer) -> Result<Outcome, SimError> {
        let setup = self.setup;
        let period = setup.sim.control_period;
        let start = setup.robot.start;
        let bearings = core::mem::take(&mut self.bearings);
        let mut rhs = ContinuousRhs {
            world: &setup.world,
            bearings: &bearings,
            max_range: setup.sonar.max_range,
            vff: setup.navigator.vff,
            cv: f64::from(self.nav.grid().cv_max()),
            controller: Controller::new(setup.navigator.controller)?,
            target: setup.target,
            stopped: false,
        };
        let y0 = [start.x, start.y, start.theta];
        let t_end = last_output_time(setup.sim.t_max, period);
        self.rk.reset(&mut rhs, 0.0, y0, t_end)?;
        let mut collision = CollisionEvent::new(setup);
        let tolerance = setup.navigator.controller.goal_tolerance;
        let mut arrival = ArrivalEvent {
            target: setup.target,
            tolerance,
            max_interval: 0.5 * tolerance / setup.navigator.controller.v_max,
            armed: true,
        };
        if let Some(outcome) = self.continuous_output(0.0, &y0, &rhs, observer)? {
            return Ok(outcome);
        }
        let mut k: u64 = 1;
        loop {
            let stepped =
                self.rk
                    .step_events(&mut rhs, &mut [&mut collision, &mut arrival], |_| {})?;
            let Some(step) = self.rk.dense().copied() else {
                // Nothing left to integrate (the bound was reached): the end checks below
                // always stop the run at t_end first, so this is a safety net.
                return Ok(Outcome::Timeout { time: self.rk.t() });
            };
            self.dense.push(step);
            loop {
                let t = k as f64 * period;
                if t > step.t_end() {
                    break;
                }
                let y = if t == step.t_end() {
                    *self.rk.y()
                } else {
                    step.eval(t)
                };
                if let Some(outcome) = self.continuous_output(t, &y, &rhs, observer)? {
                    self.dense.truncate(t);
                    return Ok(outcome);
                }
                k += 1;
            }
            match stepped {
                Stepped::Running => {}
                Stepped::Finished => return Ok(Outcome::Timeout { time: self.rk.t() }),
                Stepped::Event(hit) if hit.index == 0 => {
                    let pose = Pose2::new(hit.y[0], hit.y[1], wrap_angle(hit.y[2]));
                    self.record_sample(hit.t, pose, Command::STOP, observer);
                    return Ok(Outcome::Collided {
                        time: hit.t,
                        position: pose.position(),
                    });
                }
                Stepped::Event(hit) => {
                    // Arrived: from here on the robot stands still (the arrival latch).
                    self.arrival = Some(hit.t);
                    rhs.stopped = true;
                    arrival.armed = false;
                    self.rk.refresh(&mut rhs)?;
                    if let Some(outcome) = self.continuous_output(hit.t, &hit.y, &rhs, observer)? {
                        return Ok(outcome);
                    }
                }
            }
        }
    }

    /// One output of the continuous model at time `t` in state `y`: the ideal readings (for
    /// the grid and the readings log), the sample, the observer's say and the end checks.
    fn continuous_output(
        &mut self,
        t: f64,
        y: &[f64; 3],
        rhs: &ContinuousRhs<'_>,
        observer: &mut dyn Observer,
    ) -> Result<Option<Outcome>, SimError> {
        let pose = Pose2::new(y[0], y[1], wrap_angle(y[2]));
        for &angle in rhs.bearings {
            self.take_reading(t, pose, angle, true, observer)?;
        }
        let cmd = rhs.command(t, pose);
        self.record_sample(t, pose, cmd, observer);
        if !observer.keep_going(t) {
            return Err(SimError::Cancelled { time: t });
        }
        Ok(self.check_end(t, pose))
    }
}

/// The first output time `k * period` at or after `t_max` (s): where the sampled loop's end
/// checks stop a run that has not ended before, and the end of the continuous integration.
fn last_output_time(t_max: f64, period: f64) -> f64 {
    let mut k = libm::ceil(t_max / period);
    while k > 0.0 && (k - 1.0) * period >= t_max {
        k -= 1.0;
    }
    while k * period < t_max {
        k += 1.0;
    }
    k * period
}
