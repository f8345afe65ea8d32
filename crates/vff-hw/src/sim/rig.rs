//! The rig: the emulated world, clock and bus ([`SimRig`]) and the handles the drivers take.

use super::*;

// ---------------------------------------------------------------------------------------
// The rig
// ---------------------------------------------------------------------------------------

/// A collision of the robot's disc with an obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collision {
    /// Simulated time, s.
    pub time: f64,
    /// The robot's true position, m.
    pub position: Vec2,
}

/// A snapshot of one emulated motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorState {
    /// The rotor's position in its units: half steps (unipolar) or 1/32 steps (STEP/DIR).
    pub position: i64,
    /// The position the driver commanded (differs from `position` after missed steps).
    pub commanded: i64,
    /// The output's angle, rad (unwrapped).
    pub angle: f64,
    /// Whether any coil is powered / the driver is enabled.
    pub energised: bool,
    /// Steps decoded.
    pub steps: u64,
    /// Steps the rotor missed (fault injection).
    pub missed: u64,
    /// Coil patterns that are no step (three coils, opposite phases).
    pub invalid_patterns: u64,
    /// STEP pulses ignored because the driver was disabled, asleep, or still waking up.
    pub ignored_pulses: u64,
    /// Simulated time of the last step, s.
    pub last_step_time: Option<f64>,
    /// The pin levels: coils A..D (unipolar) or STEP, DIR, ENABLE, MS1..MS3, SLEEP.
    pub levels: [bool; 7],
}

/// A snapshot of the emulated SRF-08.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorState {
    /// Its current 7-bit address.
    pub address: u8,
    /// Max gain register.
    pub gain: u8,
    /// Range register.
    pub range: u8,
    /// Whether it is ranging.
    pub busy: bool,
    /// Rangings started.
    pub rangings: u64,
    /// Transactions addressed to it or the general call address.
    pub transactions: u64,
    /// Transactions refused (NACK or bus error, injected or busy).
    pub refused: u64,
}

#[derive(Debug)]
struct State {
    pub(super) time: f64,
    pub(super) world: World,
    pub(super) robot_radius: f64,
    pub(super) wheel_radius: f64,
    pub(super) track_width: f64,
    pub(super) pose: Pose2,
    pub(super) motors: [Motor; 3],
    pub(super) sonar: Sonar,
    pub(super) bus: BusEmulation,
    /// Simulated time spent on the bus so far, s.
    bus_time: f64,
    pub(super) faults: Faults,
    fault_rng: SimRng,
    pub(super) collision: Option<Collision>,
    min_clearance: f64,
    checked_pose: Option<Pose2>,
    static_world: bool,
    trace_interval: Option<f64>,
    trace: Vec<(f64, Pose2)>,
    /// Set by [`SimRig::follow_wall_clock`]: the machine's clock at simulated time `.1`.
    wall: Option<(Instant, f64)>,
}

impl State {
    /// The simulated time the machine's clock says, when the rig follows it.
    fn wall_now(&self) -> Option<f64> {
        self.wall
            .map(|(origin, at)| at + origin.elapsed().as_secs_f64())
    }

    /// On the machine's clock: spin until it reaches simulated time `t` (a pulse delay or a
    /// bus transfer takes its time, as on the hardware).
    fn wait_wall(&self, t: f64) {
        while self.wall_now().is_some_and(|w| w < t) {
            core::hint::spin_loop();
        }
    }

    pub(super) fn motor(&self, id: MotorId) -> &Motor {
        &self.motors[id.index()]
    }

    fn turret_bearing(&self) -> f64 {
        self.motor(MotorId::Turret).angle()
    }

    /// Roll wheel `id` by `units` (rotor units) and integrate the true pose over the arc.
    fn roll(&mut self, id: MotorId, units: i64) {
        if self.collision.is_some() {
            return;
        }
        let m = self.motor(id);
        let mut dphi = units as f64 / m.units_per_turn() * TAU;
        if m.spec.reversed {
            dphi = -dphi;
        }
        let ds = dphi * self.wheel_radius;
        let (dl, dr) = match id {
            MotorId::Left => (ds, 0.0),
            MotorId::Right => (0.0, ds),
            MotorId::Turret => return,
        };
        self.pose = arc(self.pose, dl, dr, self.track_width);
    }

    /// A pin write of `motor`.
    pub(super) fn pin(
        &mut self,
        id: MotorId,
        role: PinRole,
        high: bool,
    ) -> Result<(), SimPinError> {
        if self.faults.pin_failure.is_some_and(|f| f.motor == id) {
            self.faults.pin_failure = None;
            return Err(SimPinError { motor: id });
        }
        let time = self.time;
        let every = self.faults.missed_step_every[id.index()];
        let motor = &mut self.motors[id.index()];
        let Some(units) = motor.set(role, high, time) else {
            return Ok(());
        };
        motor.steps += 1;
        motor.commanded += units;
        motor.last_step_time = Some(time);
        if every > 0 && motor.steps.is_multiple_of(u64::from(every)) {
            motor.missed += 1;
            return Ok(());
        }
        motor.position += units;
        self.roll(id, units);
        Ok(())
    }

    /// Advance the clock to `t` and check for a collision at the new time.
    fn advance_to(&mut self, t: f64) {
        if t > self.time {
            self.time = t;
        }
        self.sonar.update(self.time);
        self.check_collision();
        if let Some(dt) = self.trace_interval {
            let due = self.trace.last().is_none_or(|(t0, _)| self.time - t0 >= dt);
            if due {
                self.trace.push((self.time, self.pose));
            }
        }
    }

    fn check_collision(&mut self) {
        if self.collision.is_some() || (self.static_world && self.checked_pose == Some(self.pose)) {
            return;
        }
        self.checked_pose = Some(self.pose);
        let c = self
            .world
            .clearance(self.pose.position(), self.robot_radius, self.time);
        if c < self.min_clearance {
            self.min_clearance = c;
        }
        if c.is_nan() || c <= 0.0 {
            self.collision = Some(Collision {
                time: self.time,
                position: self.pose.position(),
            });
        }
    }

    // ---- the SRF-08 ----

    /// One transaction: its effect at the current time, then the clock advances by its
    /// bits on the bus (the caller waits for the transfer, as on the loop's thread).
    pub(super) fn i2c(
        &mut self,
        address: u8,
        ops: &mut [Operation<'_>],
    ) -> Result<(), SimI2cError> {
        let result = self.i2c_effect(address, ops);
        if self.bus.clock_hz > 0.0 {
            let lengths: Vec<usize> = ops
                .iter()
                .map(|o| match o {
                    Operation::Write(b) => b.len(),
                    Operation::Read(b) => b.len(),
                })
                .collect();
            let bits = i2c_bits(&lengths, result.is_ok());
            let dt = bits as f64 / self.bus.clock_hz;
            self.bus_time += dt;
            let t = self.time + dt;
            self.wait_wall(t);
            self.advance_to(t);
        }
        result
    }

    fn i2c_effect(&mut self, address: u8, ops: &mut [Operation<'_>]) -> Result<(), SimI2cError> {
        let now = self.time;
        self.sonar.update(now);
        let general_call = address == 0;
        let nack = Err(self.bus.nack.error());
        if address != self.sonar.address && !general_call {
            return nack;
        }
        self.sonar.transactions += 1;
        if self.faults.dead_sensor {
            self.sonar.refused += 1;
            return nack;
        }
        if self.faults.nack_probability > 0.0
            && self.fault_rng.next_f64() < self.faults.nack_probability
        {
            self.sonar.refused += 1;
            return nack;
        }
        if self.faults.bus_error_probability > 0.0
            && self.fault_rng.next_f64() < self.faults.bus_error_probability
        {
            self.sonar.refused += 1;
            return Err(SimI2cError(ErrorKind::Bus));
        }
        let has_read = ops.iter().any(|o| matches!(o, Operation::Read(_)));
        if general_call && has_read {
            return nack;
        }
        if self.sonar.is_busy() {
            // A write of data (a command, a register value) is not acknowledged; a write of
            // the register pointer alone goes by, and the read after it sees the idle bus.
            let data_write = ops
                .iter()
                .any(|o| matches!(o, Operation::Write(b) if b.len() > 1));
            let refuse = data_write || self.sonar.config.busy == BusyBehaviour::Nack;
            if refuse {
                self.sonar.refused += 1;
                return nack;
            }
            for op in ops.iter_mut() {
                if let Operation::Read(buf) = op {
                    buf.fill(0xFF);
                }
            }
            return Ok(());
        }
        // Adjacent operations of one kind form one transfer (embedded-hal's contract): the
        // first byte of a write transfer sets the register pointer.
        let mut prev_write = false;
        for op in ops.iter_mut() {
            match op {
                Operation::Write(bytes) => {
                    let mut bytes = bytes.iter().copied();
                    if !prev_write && let Some(first) = bytes.next() {
                        self.sonar.pointer = usize::from(first);
                    }
                    for b in bytes {
                        let reg = self.sonar.pointer;
                        self.write_register(reg, b);
                        self.sonar.pointer = reg.saturating_add(1);
                    }
                    prev_write = true;
                }
                Operation::Read(buf) => {
                    for b in buf.iter_mut() {
                        *b = self
                            .sonar
                            .registers
                            .get(self.sonar.pointer)
                            .copied()
                            .unwrap_or(0);
                        self.sonar.pointer = self.sonar.pointer.saturating_add(1);
                    }
                    prev_write = false;
                }
            }
        }
        Ok(())
    }

    fn write_register(&mut self, reg: usize, value: u8) {
        match reg {
            0 => self.command(value),
            1 => self.sonar.gain = value.min(31),
            2 => self.sonar.range = value,
            _ => {}
        }
    }

    pub(super) fn command(&mut self, value: u8) {
        const UNLOCK: [u8; 3] = [0xA0, 0xAA, 0xA5];
        let step = usize::from(self.sonar.unlock);
        if step == UNLOCK.len() {
            self.sonar.unlock = 0;
            if value & 1 == 0 && value >= 0xE0 {
                self.sonar.address = value >> 1;
                return;
            }
        } else if UNLOCK.get(step) == Some(&value) {
            self.sonar.unlock += 1;
            return;
        } else {
            self.sonar.unlock = u8::from(value == UNLOCK[0]);
            if value == UNLOCK[0] {
                return;
            }
        }
        let (unit, ann) = match value {
            0x50 => (SrfUnit::Inches, false),
            0x51 => (SrfUnit::Centimetres, false),
            0x52 => (SrfUnit::Microseconds, false),
            0x53 => (SrfUnit::Inches, true),
            0x54 => (SrfUnit::Centimetres, true),
            0x55 => (SrfUnit::Microseconds, true),
            _ => return,
        };
        self.start_ranging(unit, ann);
    }

    fn start_ranging(&mut self, unit: SrfUnit, ann: bool) {
        let now = self.time;
        let ranging = 1e-3 + 2.0 * self.sonar.max_range() / SOUND;
        self.sonar.rangings += 1;
        self.sonar.busy_until = Some(if self.faults.stuck_busy {
            f64::INFINITY
        } else {
            now + ranging
        });
        if self.faults.stuck_echo {
            self.sonar.pending = None;
            return;
        }
        let limit = self.sonar.max_range().min(self.sonar.gain_reach());
        let bearing = self.pose.theta + self.turret_bearing();
        let origin = self.pose.position();
        let model = SonarModel {
            max_range: limit,
            quantum: 0.0,
            min_range: self.sonar.config.sonar.min_range.min(limit * 0.5),
            ..self.sonar.config.sonar
        };
        // The same acoustic model as the simulator's sonar, echo list included.
        let all = model.measure_echoes(&self.world, origin, bearing, now, &mut self.sonar.rng);
        let dropped = self.faults.dropped_echo_probability > 0.0
            && self.fault_rng.next_f64() < self.faults.dropped_echo_probability;
        let mut echoes = [0.0f64; SRF_ECHOES];
        let mut n = 0;
        if !dropped {
            for (slot, &d) in echoes.iter_mut().zip(all.as_slice()) {
                *slot = d;
                n += 1;
            }
        }
        let mut regs = self.sonar.registers;
        regs[0] = self.sonar.config.revision;
        regs[1] = self.sonar.config.light;
        for b in regs[SRF_FIRST_ECHO..].iter_mut() {
            *b = 0;
        }
        let word = |regs: &mut [u8; SRF_REGISTERS], slot: usize, v: u16| {
            let at = SRF_FIRST_ECHO + 2 * slot;
            let [hi, lo] = v.to_be_bytes();
            if let Some(r) = regs.get_mut(at) {
                *r = hi;
            }
            if let Some(r) = regs.get_mut(at + 1) {
                *r = lo;
            }
        };
        if ann {
            if n > 0 {
                word(&mut regs, 0, unit.encode(echoes[0]));
            }
            for &d in &echoes[..n] {
                let t_us = 2.0 * d / SOUND * 1e6;
                let bin = (t_us / 2048.0).floor() as usize;
                let strength = (255.0 / (1.0 + d)).round() as u8;
                if let Some(b) = regs.get_mut(SRF_FIRST_BIN + bin) {
                    *b = (*b).max(strength.max(1));
                }
            }
        } else {
            for (slot, &d) in echoes[..n].iter().enumerate() {
                word(&mut regs, slot, unit.encode(d));
            }
        }
        self.sonar.pending = Some(regs);
    }
}

/// The pose after the left and right wheels roll `dl`, `dr` metres: one circular arc.
pub(super) fn arc(pose: Pose2, dl: f64, dr: f64, track: f64) -> Pose2 {
    let ds = 0.5 * (dl + dr);
    let dtheta = (dr - dl) / track;
    let h = 0.5 * dtheta;
    let chord = if h.abs() < 1e-6 {
        ds * (1.0 - h * h / 6.0)
    } else {
        ds * sin_cos(h).0 / h
    };
    let (s, c) = sin_cos(pose.theta + h);
    Pose2::new(
        pose.x + chord * c,
        pose.y + chord * s,
        wrap_angle(pose.theta + dtheta),
    )
}

/// The emulated robot: world, true pose, motors, SRF-08 and clock, shared by the
/// emulated devices it hands out. Cloning shares the same rig.
#[derive(Debug, Clone)]
pub struct SimRig {
    state: Rc<RefCell<State>>,
}

impl SimRig {
    /// A rig from `config` (validated), at time 0.
    pub fn new(config: RigConfig) -> Result<Self, ParamError> {
        config.validate()?;
        let state = State {
            time: 0.0,
            robot_radius: config.robot_radius,
            wheel_radius: config.wheel_radius,
            track_width: config.track_width,
            pose: config.start,
            motors: [
                Motor::new(config.turret),
                Motor::new(config.left),
                Motor::new(config.right),
            ],
            sonar: Sonar::new(config.srf08),
            bus: config.bus,
            bus_time: 0.0,
            faults: config.faults,
            fault_rng: SimRng::new(config.srf08.seed ^ 0x5eed_fa17),
            collision: None,
            min_clearance: f64::INFINITY,
            checked_pose: None,
            static_world: config
                .world
                .obstacles()
                .iter()
                .all(|o| o.motion().is_static()),
            trace_interval: None,
            trace: Vec::new(),
            wall: None,
            world: config.world,
        };
        let rig = Self {
            state: Rc::new(RefCell::new(state)),
        };
        rig.state.borrow_mut().check_collision();
        Ok(rig)
    }

    /// The I2C bus with the SRF-08 on it.
    pub fn i2c(&self) -> SimI2c {
        SimI2c {
            state: self.state.clone(),
        }
    }

    /// The pin of `motor` in `role`. Pins of roles the motor's driver does not have are
    /// accepted and do nothing.
    pub fn pin(&self, motor: MotorId, role: PinRole) -> SimPin {
        SimPin {
            state: self.state.clone(),
            motor,
            role,
        }
    }

    /// The four coil pins IN1..IN4 of a unipolar `motor`.
    pub fn coil_pins(&self, motor: MotorId) -> [SimPin; 4] {
        [0u8, 1, 2, 3].map(|i| self.pin(motor, PinRole::Coil(i)))
    }

    /// The STEP/DIR pins of `motor`: `(step, dir, enable, [ms1, ms2, ms3])`.
    pub fn step_dir_pins(&self, motor: MotorId) -> (SimPin, SimPin, SimPin, [SimPin; 3]) {
        (
            self.pin(motor, PinRole::Step),
            self.pin(motor, PinRole::Dir),
            self.pin(motor, PinRole::Enable),
            [0u8, 1, 2].map(|i| self.pin(motor, PinRole::Mode(i))),
        )
    }

    /// The loop's clock.
    pub fn clock(&self) -> SimClock {
        SimClock {
            state: self.state.clone(),
        }
    }

    /// A delay that advances the simulated time (for STEP/DIR pulse timing).
    pub fn delay(&self) -> SimDelay {
        SimDelay {
            state: self.state.clone(),
        }
    }

    /// The simulated time, s.
    pub fn time(&self) -> f64 {
        self.state.borrow().time
    }

    /// From now on, let the simulated time follow this machine's monotonic clock, to run
    /// the loop in real time against the emulated hardware (`vff-robot --sim
    /// --report-jitter`): [`SimClock::sleep_until`] really sleeps, and reads of the clock
    /// catch up with the time that has passed; pulse delays and bus transfers spin for
    /// their time. The simulated time then runs at the wall's pace from where it is. Not
    /// for tests: their timing would depend on the machine's load.
    pub fn follow_wall_clock(&self) {
        let mut s = self.state.borrow_mut();
        s.wall = Some((Instant::now(), s.time));
    }

    /// The simulated time spent on the I2C bus so far (at [`BusEmulation::clock_hz`]), s.
    pub fn bus_time(&self) -> f64 {
        self.state.borrow().bus_time
    }

    /// Let `seconds` of simulated time pass at once, as when the loop's thread is held up
    /// (preempted, blocked on a page fault or a slow write): the clock jumps, nothing
    /// moves meanwhile. Non-finite or negative values do nothing.
    pub fn stall(&self, seconds: f64) {
        if seconds.is_finite() && seconds > 0.0 {
            let mut s = self.state.borrow_mut();
            let t = s.time + seconds;
            s.advance_to(t);
        }
    }

    /// The robot's true pose.
    pub fn true_pose(&self) -> Pose2 {
        self.state.borrow().pose
    }

    /// The turret's true angle, rad, robot frame, wrapped into `(-pi, pi]`.
    pub fn turret_angle(&self) -> f64 {
        wrap_angle(self.state.borrow().turret_bearing())
    }

    /// A snapshot of `motor`.
    pub fn motor(&self, motor: MotorId) -> MotorState {
        let s = self.state.borrow();
        let m = s.motor(motor);
        MotorState {
            position: m.position,
            commanded: m.commanded,
            angle: m.angle(),
            energised: m.energised(),
            steps: m.steps,
            missed: m.missed,
            invalid_patterns: m.invalid_patterns,
            ignored_pulses: m.ignored_pulses,
            last_step_time: m.last_step_time,
            levels: m.levels,
        }
    }

    /// Whether any of the three motors is energised.
    pub fn any_motor_energised(&self) -> bool {
        MotorId::ALL.iter().any(|&m| self.motor(m).energised)
    }

    /// A snapshot of the SRF-08.
    pub fn sensor(&self) -> SensorState {
        let s = self.state.borrow();
        SensorState {
            address: s.sonar.address,
            gain: s.sonar.gain,
            range: s.sonar.range,
            busy: s.sonar.is_busy(),
            rangings: s.sonar.rangings,
            transactions: s.sonar.transactions,
            refused: s.sonar.refused,
        }
    }

    /// The first collision, if the robot touched an obstacle.
    pub fn collision(&self) -> Option<Collision> {
        self.state.borrow().collision
    }

    /// The smallest clearance between the robot's disc and the obstacles so far, m.
    pub fn min_clearance(&self) -> f64 {
        self.state.borrow().min_clearance
    }

    /// The injected faults.
    pub fn faults(&self) -> Faults {
        self.state.borrow().faults
    }

    /// Replace the injected faults (validated).
    pub fn set_faults(&self, faults: Faults) -> Result<(), ParamError> {
        faults.validate()?;
        self.state.borrow_mut().faults = faults;
        Ok(())
    }

    /// Record the true pose at most every `interval` s of simulated time (`None` stops).
    pub fn set_trace(&self, interval: Option<f64>) {
        self.state.borrow_mut().trace_interval = interval.filter(|d| d.is_finite() && *d >= 0.0);
    }

    /// The recorded `(time, true pose)` samples.
    pub fn trace(&self) -> Vec<(f64, Pose2)> {
        self.state.borrow().trace.clone()
    }

    /// The world.
    pub fn with_world<R>(&self, f: impl FnOnce(&World) -> R) -> R {
        f(&self.state.borrow().world)
    }
}

/// The emulated I2C bus of a [`SimRig`].
#[derive(Debug, Clone)]
pub struct SimI2c {
    state: Rc<RefCell<State>>,
}

impl i2c::ErrorType for SimI2c {
    type Error = SimI2cError;
}

impl I2c for SimI2c {
    fn transaction(
        &mut self,
        address: u8,
        operations: &mut [Operation<'_>],
    ) -> Result<(), Self::Error> {
        self.state.borrow_mut().i2c(address, operations)
    }
}

/// An output pin wired to an emulated motor.
#[derive(Debug, Clone)]
pub struct SimPin {
    state: Rc<RefCell<State>>,
    pub(super) motor: MotorId,
    pub(super) role: PinRole,
}

impl SimPin {
    /// The motor and role.
    pub fn wiring(&self) -> (MotorId, PinRole) {
        (self.motor, self.role)
    }
}

impl digital::ErrorType for SimPin {
    type Error = SimPinError;
}

impl OutputPin for SimPin {
    fn set_low(&mut self) -> Result<(), SimPinError> {
        self.state.borrow_mut().pin(self.motor, self.role, false)
    }

    fn set_high(&mut self) -> Result<(), SimPinError> {
        self.state.borrow_mut().pin(self.motor, self.role, true)
    }
}

/// The simulated clock: [`Clock::sleep_until`] jumps to the deadline, so a run goes as fast
/// as the code runs (after [`SimRig::follow_wall_clock`], it waits for the deadline on the
/// machine's clock instead).
#[derive(Debug, Clone)]
pub struct SimClock {
    state: Rc<RefCell<State>>,
}

impl Clock for SimClock {
    fn now(&self) -> f64 {
        let mut s = self.state.borrow_mut();
        if let Some(t) = s.wall_now() {
            s.advance_to(t);
        }
        s.time
    }

    fn sleep_until(&mut self, deadline: f64) {
        let mut s = self.state.borrow_mut();
        let Some((origin, at)) = s.wall else {
            s.advance_to(deadline);
            return;
        };
        // Against the absolute deadline on the machine's clock, as StdClock sleeps.
        if let Some(wake) = Duration::try_from_secs_f64(deadline - at)
            .ok()
            .and_then(|d| origin.checked_add(d))
        {
            let now = Instant::now();
            if wake > now {
                std::thread::sleep(wake - now);
            }
        }
        if let Some(t) = s.wall_now() {
            s.advance_to(t);
        }
    }
}

/// A delay that advances the simulated time by what it is asked to wait.
#[derive(Debug, Clone)]
pub struct SimDelay {
    state: Rc<RefCell<State>>,
}

impl DelayNs for SimDelay {
    fn delay_ns(&mut self, ns: u32) {
        let mut s = self.state.borrow_mut();
        // Following the wall clock, a delay starts from now, as a real one does: the
        // simulated time may lag behind the wall after a sleep that woke late.
        if let Some(w) = s.wall_now() {
            s.advance_to(w);
        }
        let t = s.time + f64::from(ns) * 1e-9;
        s.wait_wall(t);
        s.time = t;
    }
}
