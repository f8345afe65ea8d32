//! The emulated SRF-08: its registers, ranging and answers from the sonar model.

use super::*;

// ---------------------------------------------------------------------------------------
// The SRF-08
// ---------------------------------------------------------------------------------------

/// Number of readable registers, 0..=35.
pub(super) const SRF_REGISTERS: usize = 36;
/// First echo register.
pub(super) const SRF_FIRST_ECHO: usize = 2;
/// First ANN bin register.
pub(super) const SRF_FIRST_BIN: usize = 4;
/// Echo slots.
pub(super) const SRF_ECHOES: usize = vff_core::sonar::MAX_ECHOES;
/// Speed of sound of the emulation, m/s.
pub(super) const SOUND: f64 = 343.0;
/// Range register step, m.
const RANGE_STEP: f64 = 0.043;
/// Range of the power-up range register (255), m.
pub(super) const FULL_RANGE: f64 = 256.0 * RANGE_STEP;
/// The analogue gain of each max gain register value (the Linux `srf08` driver's table).
pub(super) const ANALOGUE_GAIN: [f64; 32] = [
    94.0, 97.0, 100.0, 103.0, 107.0, 110.0, 114.0, 118.0, 123.0, 128.0, 133.0, 139.0, 145.0, 152.0,
    159.0, 168.0, 177.0, 187.0, 199.0, 212.0, 227.0, 245.0, 265.0, 288.0, 317.0, 352.0, 395.0,
    450.0, 524.0, 626.0, 777.0, 1025.0,
];

/// The unit of a ranging command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SrfUnit {
    Inches,
    Centimetres,
    Microseconds,
}

impl SrfUnit {
    pub(super) fn encode(self, range: f64) -> u16 {
        let v = match self {
            SrfUnit::Inches => (range / 0.0254 + 1e-9).floor(),
            SrfUnit::Centimetres => (range * 100.0 + 1e-9).floor(),
            SrfUnit::Microseconds => (2.0 * range / SOUND * 1e6).round(),
        };
        // 0 would mean "no echo" and 0xFFFF "busy".
        v.clamp(1.0, 65534.0) as u16
    }
}

#[derive(Debug, Clone)]
pub(super) struct Sonar {
    pub(super) config: Srf08Emulation,
    pub(super) address: u8,
    pub(super) gain: u8,
    pub(super) range: u8,
    pub(super) registers: [u8; SRF_REGISTERS],
    pub(super) busy_until: Option<f64>,
    pub(super) pending: Option<[u8; SRF_REGISTERS]>,
    pub(super) pointer: usize,
    pub(super) unlock: u8,
    pub(super) rng: SimRng,
    pub(super) rangings: u64,
    pub(super) transactions: u64,
    pub(super) refused: u64,
}

impl Sonar {
    pub(super) fn new(config: Srf08Emulation) -> Self {
        let mut registers = [0u8; SRF_REGISTERS];
        registers[0] = config.revision;
        registers[1] = config.light;
        Self {
            config,
            address: config.address,
            gain: 31,
            range: 255,
            registers,
            busy_until: None,
            pending: None,
            pointer: 0,
            unlock: 0,
            rng: SimRng::new(config.seed),
            rangings: 0,
            transactions: 0,
            refused: 0,
        }
    }

    pub(super) fn max_range(&self) -> f64 {
        (f64::from(self.range) + 1.0) * RANGE_STEP
    }

    pub(super) fn gain_reach(&self) -> f64 {
        let g = ANALOGUE_GAIN
            .get(usize::from(self.gain))
            .copied()
            .unwrap_or(1025.0);
        FULL_RANGE * (g / 1025.0).sqrt()
    }

    /// Finish a ranging whose time has come.
    pub(super) fn update(&mut self, now: f64) {
        if let Some(until) = self.busy_until
            && now >= until
        {
            self.busy_until = None;
            if let Some(regs) = self.pending.take() {
                self.registers = regs;
            }
        }
    }

    pub(super) fn is_busy(&self) -> bool {
        self.busy_until.is_some()
    }
}
