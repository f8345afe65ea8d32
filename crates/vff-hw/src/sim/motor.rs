//! The emulated motors: coils or STEP/DIR pins in, rotor position and missed steps out.

use super::*;

// ---------------------------------------------------------------------------------------
// The motors
// ---------------------------------------------------------------------------------------

/// Half steps per full step of a unipolar motor (positions count half steps).
const UNIPOLAR_UNITS: f64 = 2.0;
/// 1/32 steps per full step of a STEP/DIR motor (positions count 1/32 steps).
const STEP_DIR_UNITS: f64 = 32.0;

/// Which pin of a motor a [`SimPin`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PinRole {
    /// Coil input IN1..IN4 (0..=3) of a unipolar motor.
    Coil(u8),
    /// STEP.
    Step,
    /// DIR.
    Dir,
    /// Active-low ENABLE.
    Enable,
    /// Active-low SLEEP.
    Sleep,
    /// Microstep pin MS1..MS3 / MODE0..MODE2 (0..=2).
    Mode(u8),
    /// Wired to nothing: writes succeed and do nothing.
    Unwired,
}

impl PinRole {
    pub(super) fn slot(self) -> usize {
        match self {
            PinRole::Coil(i) => usize::from(i.min(3)),
            PinRole::Step => 0,
            PinRole::Dir => 1,
            PinRole::Enable => 2,
            PinRole::Mode(i) => 3 + usize::from(i.min(2)),
            PinRole::Sleep => 6,
            // Never stored (see `Motor::set`).
            PinRole::Unwired => 0,
        }
    }
}

/// The half-step phase (0 = A, 1 = AB, ..., 7 = DA) of an energised coil pattern; `None`
/// for all off or a pattern that is no phase (three coils, opposite coils).
pub(super) fn phase_of(coils: [bool; 4]) -> Option<Option<i64>> {
    let phase = match coils {
        [false, false, false, false] => return Some(None),
        [true, false, false, false] => 0,
        [true, true, false, false] => 1,
        [false, true, false, false] => 2,
        [false, true, true, false] => 3,
        [false, false, true, false] => 4,
        [false, false, true, true] => 5,
        [false, false, false, true] => 6,
        [true, false, false, true] => 7,
        _ => return None,
    };
    Some(Some(phase))
}

/// The microstep divisor selected by mode pin levels, from the chips' datasheets.
pub(super) fn microstep_divisor(table: ModeTable, levels: [bool; 3]) -> u32 {
    match (table, levels) {
        (_, [false, false, false]) => 1,
        (_, [true, false, false]) => 2,
        (_, [false, true, false]) => 4,
        (_, [true, true, false]) => 8,
        (ModeTable::A4988, [true, true, true]) => 16,
        // A4988 combinations the datasheet leaves undefined: the part steps in full steps.
        (ModeTable::A4988, _) => 1,
        (ModeTable::Drv8825, [false, false, true]) => 16,
        (ModeTable::Drv8825, _) => 32,
    }
}

/// The wake time of a STEP/DIR chip after SLEEP goes high, s, by its pin table.
fn wake_time(table: ModeTable) -> f64 {
    let timing = match table {
        ModeTable::A4988 => DriverTiming::A4988,
        ModeTable::Drv8825 => DriverTiming::DRV8825,
    };
    f64::from(timing.wake_ns) * 1e-9
}

#[derive(Debug, Clone)]
pub(super) struct Motor {
    pub(super) spec: MotorSpec,
    pub(super) levels: [bool; 7],
    /// STEP/DIR with a SLEEP pin: when SLEEP last went high, s (`None` while asleep).
    woke_at: Option<f64>,
    /// Unipolar: the field's half-step phase.
    pub(super) phase: i64,
    /// Position the driver commanded, units.
    pub(super) commanded: i64,
    /// Position the rotor reached, units (differs after missed steps).
    pub(super) position: i64,
    pub(super) steps: u64,
    pub(super) missed: u64,
    pub(super) invalid_patterns: u64,
    pub(super) ignored_pulses: u64,
    pub(super) last_step_time: Option<f64>,
}

impl Motor {
    pub(super) fn new(spec: MotorSpec) -> Self {
        let mut levels = [false; 7];
        let phase = match spec.driver {
            MotorDriver::Unipolar { sequence } => {
                // The rotor rests where the driver's phase 0 pattern holds it.
                let first = sequence.pattern(0);
                phase_of(first).flatten().unwrap_or(0)
            }
            MotorDriver::StepDir { enable, .. } => {
                if enable {
                    levels[PinRole::Enable.slot()] = true;
                }
                0
            }
        };
        Self {
            spec,
            levels,
            woke_at: None,
            phase,
            commanded: 0,
            position: 0,
            steps: 0,
            missed: 0,
            invalid_patterns: 0,
            ignored_pulses: 0,
            last_step_time: None,
        }
    }

    pub(super) fn units_per_turn(&self) -> f64 {
        let per_full = match self.spec.driver {
            MotorDriver::Unipolar { .. } => UNIPOLAR_UNITS,
            MotorDriver::StepDir { .. } => STEP_DIR_UNITS,
        };
        per_full * self.spec.full_steps_per_turn
    }

    /// The output angle, rad (unwrapped; sign per `reversed`).
    pub(super) fn angle(&self) -> f64 {
        let a = self.position as f64 / self.units_per_turn() * TAU;
        if self.spec.reversed { -a } else { a }
    }

    pub(super) fn energised(&self) -> bool {
        match self.spec.driver {
            MotorDriver::Unipolar { .. } => self.levels[..4].iter().any(|&l| l),
            MotorDriver::StepDir { enable, sleep, .. } => {
                (!enable || !self.levels[PinRole::Enable.slot()])
                    && (!sleep || self.levels[PinRole::Sleep.slot()])
            }
        }
    }

    /// Apply a pin level at `time` (s); the units the rotor moved (signed) if it was a
    /// step.
    pub(super) fn set(&mut self, role: PinRole, high: bool, time: f64) -> Option<i64> {
        if role == PinRole::Unwired {
            return None;
        }
        let slot = role.slot();
        let old = self.levels[slot];
        self.levels[slot] = high;
        match self.spec.driver {
            MotorDriver::Unipolar { .. } => {
                if !matches!(role, PinRole::Coil(_)) || old == high {
                    return None;
                }
                let coils = [
                    self.levels[0],
                    self.levels[1],
                    self.levels[2],
                    self.levels[3],
                ];
                match phase_of(coils) {
                    Some(Some(p)) => {
                        let d = (p - self.phase).rem_euclid(8);
                        self.phase = p;
                        match d {
                            0 => None,
                            4 => {
                                // Opposite phase: the rotor cannot tell which way to go.
                                self.invalid_patterns += 1;
                                None
                            }
                            d if d > 4 => Some(d - 8),
                            d => Some(d),
                        }
                    }
                    Some(None) => None,
                    None => {
                        self.invalid_patterns += 1;
                        None
                    }
                }
            }
            MotorDriver::StepDir {
                table,
                sleep,
                mode_pins,
                ..
            } => {
                if role == PinRole::Sleep && sleep && old != high {
                    self.woke_at = high.then_some(time);
                }
                if role != PinRole::Step || old || !high {
                    return None;
                }
                let waking = sleep && self.woke_at.is_none_or(|t| time < t + wake_time(table));
                if !self.energised() || waking {
                    self.ignored_pulses += 1;
                    return None;
                }
                let divisor = if mode_pins {
                    microstep_divisor(table, [self.levels[3], self.levels[4], self.levels[5]])
                } else {
                    1
                };
                let units = (STEP_DIR_UNITS as i64) / i64::from(divisor);
                let forward = self.levels[PinRole::Dir.slot()];
                Some(if forward { units } else { -units })
            }
        }
    }
}
