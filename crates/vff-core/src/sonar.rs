//! A Devantech SRF-08-like ultrasonic range sensor model, and the simulator's seeded RNG.
//!
//! [`SonarModel::measure`] turns the simulated [`World`] into one reading the way the SRF-08
//! reports its first echo, and [`SonarModel::measure_echoes`] into the list of up to
//! [`MAX_ECHOES`] (17) echoes the device keeps:
//! 1. the beam is a cone of `beam_width` (about 55 degrees at -6 dB) sampled by `rays`
//!    sub-rays, each cast to the first surface it meets ([`World::surface_hit`]);
//! 2. with the default [`EchoModel::Acoustic`] each sub-ray's hit is judged the way sound
//!    behaves at 40 kHz (wavelength 8.6 mm, so walls and boxes are acoustic mirrors):
//!    - **specular reflection**: a surface answers only when the angle between the ray and
//!      its normal is at most `critical_angle`; a flat wall at a grazing angle is silent, a
//!      circle (BARN's cylinders) keeps answering from the part that faces the sensor;
//!    - **edges diffract**: a convex corner near a silent hit (a box's corner, a wall's end)
//!      answers from the corner, weaker (`edge_strength`);
//!    - **corners retro-reflect**: a ray mirrored by one surface onto a second one that sends
//!      it back to the sensor (a room's inside corner) answers at the length of the path to
//!      the second surface;
//!    - **beam pattern**: echo amplitude falls off the axis ([`crate::beam::gain`]): an echo
//!      at `theta` off the axis with strength `s` is heard only out to
//!      `max_range * s * gain(theta)` ([`crate::beam::detection_range`]): off the axis it
//!      takes a nearer or a larger reflector;
//!    - **diffuse scattering**: no wall is a perfect mirror, so every surface also answers
//!      weakly whatever its angle (`diffuse_strength`): near by, even a grazing wall is heard
//!      ([`SonarModel::diffuse_range`]);
//!
//!    (Kuc & Siegel 1987, "Physically based simulation model for acoustic sensor robot
//!    navigation", IEEE PAMI 9(6); Leonard & Durrant-Whyte 1992, "Directed Sonar Sensing for
//!    Mobile Robot Navigation": planes answer only at normal incidence, edges weakly from any
//!    side, corners strongly.) With [`EchoModel::Nearest`] (the model before these effects)
//!    every sub-ray's hit answers at full strength: the nearest surface anywhere in the cone;
//! 3. the echoes are sorted; echoes less than [`ECHO_SEPARATION`] apart are one echo (the
//!    pulse is about that long); the first [`MAX_ECHOES`] are kept;
//! 4. with probability `miss_probability` the reading is lost (no echo at all);
//! 5. Gaussian noise of `noise_std` is added (one draw, to every echo: a timing error); an
//!    echo pushed beyond `max_range` is dropped;
//! 6. ranges are quantised down to a whole `quantum` (the SRF-08 reports whole centimetres,
//!    truncated); anything nearer than `min_range` reads `min_range`.
//!
//! [`SonarModel::ring_echoes`] fires several sonars at once (a ring): each also hears the
//! others' pulses (crosstalk) when they come back inside its own cone; firing them in groups
//! that do not overlap avoids it.
//!
//! Randomness comes from [`SimRng`], a small deterministic generator (splitmix64 seeding
//! xoshiro256**): the same seed gives bit-identical readings on every target, with and
//! without `std`. Every reading draws exactly three 64-bit numbers (one for the miss, two
//! for the noise), whatever the outcome, so one reading's randomness never shifts the next
//! one's.

use core::f64::consts::TAU;

use alloc::vec::Vec;

use crate::beam::{detection_range, gain};
use crate::error::{ParamError, in_range, non_negative, positive};
use crate::math::{Vec2, angle_diff, floor, sqrt, unit};
use crate::world::World;

/// The most echoes one reading keeps: the SRF-08's 17 echo registers.
pub const MAX_ECHOES: usize = 17;

/// Echoes nearer to each other than this (m) are one echo: the SRF-08's 8-cycle 40 kHz burst
/// lasts 0.2 ms, 3.4 cm of range, and its detector needs the echo to end before it can see
/// the next one. (A model choice of ours, a little over the burst length.)
pub const ECHO_SEPARATION: f64 = 0.05;

/// Distance (m) from a corner at which [`SonarModel`] probes whether the corner is convex
/// (free space on more than half of a small circle around it): the seams between boxes that
/// make up a flat wall (a map's merged cells) are not edges.
pub const CORNER_PROBE: f64 = 0.01;

/// Radius, in raster cells, over which the surface normal of an occupancy map's raster is
/// smoothed ([`World::smoothed_normal`]): 3 cells (0.15 m on a 5 cm map) turn a
/// staircase back into the wall or the pillar it rasterises.
pub const RASTER_SMOOTHING: f64 = 3.0;

/// A deterministic pseudo-random generator: xoshiro256** seeded through splitmix64.
///
/// Not cryptographic. The same seed always gives the same sequence, bit for bit.
///
/// ```
/// use vff_core::sonar::SimRng;
/// let mut a = SimRng::new(7);
/// let mut b = SimRng::new(7);
/// assert_eq!(a.next_u64(), b.next_u64());
/// let u = a.next_f64();
/// assert!((0.0..1.0).contains(&u));
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SimRng {
    s: [u64; 4],
}

/// One step of splitmix64: advances `state` and returns the next output.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl SimRng {
    /// A generator whose state is four splitmix64 outputs from `seed` (never all zero).
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Self { s }
    }

    /// The next 64 random bits (xoshiro256**).
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A uniform number in `[0, 1)` with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal number (mean 0, standard deviation 1), by the Box-Muller transform
    /// of two uniforms through `libm` (one output per call, nothing cached).
    pub fn normal(&mut self) -> f64 {
        // 1 - u lies in (0, 1], so the logarithm is finite.
        let u1 = 1.0 - self.next_f64();
        let u2 = self.next_f64();
        sqrt(-2.0 * libm::log(u1)) * libm::cos(TAU * u2)
    }
}

/// Parameters of the simulated SRF-08-like sonar. Validate with [`SonarModel::validate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SonarModel {
    /// Full width of the beam cone, rad, in `(0, pi)`. Default 55 degrees.
    pub beam_width: f64,
    /// Sub-rays sampling the cone, >= 1 (1 = the acoustic axis only). Default 15: 3.9 degrees
    /// apart, so a post 0.15 m wide (BARN's cylinders) falls on a sub-ray out to 2.2 m. A real
    /// SRF-08 hears it anywhere in its cone, and the safety governor trusts the cone before
    /// the echo as free; with 7 sub-rays (9.2 degrees apart) such a post hid between two of
    /// them from 1 m on.
    pub rays: usize,
    /// Minimum range, m; nearer echoes read this. Default 0.03.
    pub min_range: f64,
    /// Maximum range, m (> `min_range`); farther echoes are not heard. Default 6.0.
    pub max_range: f64,
    /// Reading resolution, m (readings are truncated to whole quanta; 0 = none).
    /// Default 0.01 (whole centimetres).
    pub quantum: f64,
    /// Standard deviation of the additive Gaussian range noise, m. Default 0.
    pub noise_std: f64,
    /// Probability that an echo is lost, in `[0, 1]`. Default 0.
    pub miss_probability: f64,
    /// How surfaces answer: [`EchoModel::Acoustic`] (default) or [`EchoModel::Nearest`].
    pub echo_model: EchoModel,
    /// Largest angle between a sub-ray and a surface's normal at which the surface still
    /// answers (acoustic model), rad, in `[0, pi/2]`. Default 10 degrees: at normal incidence
    /// only, as Kuc & Siegel's and Leonard & Durrant-Whyte's models have it, with 10 degrees
    /// for surfaces that are not perfect mirrors (our choice; 2.5 sub-ray spacings at the
    /// default 15 rays, so the normal of a wall in the cone is always sampled).
    pub critical_angle: f64,
    /// Relative strength of an edge's (a convex corner's) echo, in `[0, 1]`, 1 being a
    /// surface facing the sensor (acoustic model). Default 0.25: an edge on the axis answers
    /// out to a quarter of `max_range`.
    pub edge_strength: f64,
    /// Relative strength of the diffuse echo that every surface gives whatever its angle
    /// (acoustic model), in `[0, 1]`: no real wall is a perfect mirror, so near by even a
    /// grazing wall answers. Default 0.25, as strong as an edge: out to 1.5 m on the axis at
    /// the default range (a model choice, measured on the generated suite among 0.1, 0.17
    /// and 0.25: it is also how far the safety governor trusts a reading, and 0.6 m leaves a
    /// robot of 0.2 m radius no room to move; see [`SonarModel::diffuse_range`]).
    pub diffuse_strength: f64,
    /// For a ring of sonars: fire them in this many interleaved groups, one group per
    /// ranging time (sonar `i` in group `i mod firing_groups`), `>= 1`. Default 1: all
    /// together, as fast as the ring goes, with crosstalk between neighbours whose cones
    /// overlap; 2 with 12 sonars puts 60 degrees between sonars fired together (more than
    /// the 55 degree beam) at half the rate.
    pub firing_groups: usize,
}

/// How the simulated sonar turns the surfaces in its cone into echoes; see the
/// [module documentation](self).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EchoModel {
    /// Specular surfaces, diffracting edges, retro-reflecting corners and the beam pattern
    /// (the default).
    #[default]
    Acoustic,
    /// Every surface in the cone answers at full strength: the nearest one anywhere in the
    /// cone (the model before the acoustic one; kept for comparisons).
    Nearest,
}

impl EchoModel {
    /// The name used in scenario files (`sensor.echo_model`).
    pub fn name(self) -> &'static str {
        match self {
            EchoModel::Acoustic => "acoustic",
            EchoModel::Nearest => "nearest",
        }
    }
}

/// The echoes of one reading, nearest first, at most [`MAX_ECHOES`]; ranges in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Echoes {
    ranges: [f64; MAX_ECHOES],
    len: usize,
}

impl Default for Echoes {
    fn default() -> Self {
        Self::NONE
    }
}

impl Echoes {
    /// No echo at all.
    pub const NONE: Echoes = Echoes {
        ranges: [0.0; MAX_ECHOES],
        len: 0,
    };

    /// The echoes, nearest first.
    pub fn as_slice(&self) -> &[f64] {
        self.ranges.get(..self.len).unwrap_or(&[])
    }

    /// The first (nearest) echo, the one the SRF-08 reports in its first register.
    pub fn first(&self) -> Option<f64> {
        self.as_slice().first().copied()
    }

    /// Number of echoes.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there is no echo.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn push(&mut self, r: f64) {
        if let Some(slot) = self.ranges.get_mut(self.len) {
            *slot = r;
            self.len += 1;
        }
    }
}

/// One sonar of a ring fired together ([`SonarModel::ring_echoes`]): where it is and where
/// its acoustic axis points, world frame (m, rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transducer {
    /// Position, m.
    pub position: Vec2,
    /// Bearing of the acoustic axis, rad.
    pub bearing: f64,
}

impl Default for SonarModel {
    fn default() -> Self {
        Self {
            beam_width: 55f64.to_radians(),
            rays: 15,
            min_range: 0.03,
            max_range: 6.0,
            quantum: 0.01,
            noise_std: 0.0,
            miss_probability: 0.0,
            echo_model: EchoModel::Acoustic,
            critical_angle: 10f64.to_radians(),
            edge_strength: 0.25,
            diffuse_strength: 0.25,
            firing_groups: 1,
        }
    }
}

/// Slack (in quanta) absorbing the binary representation error of decimal ranges, so that
/// a true 0.29 m reads 29 cm and not 28.
const QUANTUM_SLACK: f64 = 1e-9;

impl SonarModel {
    /// Check every parameter; errors name it as `"sensor.<field>"`.
    pub fn validate(&self) -> Result<(), ParamError> {
        if !(self.beam_width > 0.0 && self.beam_width < core::f64::consts::PI) {
            return Err(ParamError::new(
                "sensor.beam_width",
                self.beam_width,
                "an angle in (0, pi) rad",
            ));
        }
        if self.rays == 0 {
            return Err(ParamError::new("sensor.rays", 0.0, "an integer >= 1"));
        }
        let _ = non_negative("sensor.min_range", self.min_range)?;
        let _ = positive("sensor.max_range", self.max_range)?;
        if self.max_range <= self.min_range {
            return Err(ParamError::new(
                "sensor.max_range",
                self.max_range,
                "a finite number > sensor.min_range",
            ));
        }
        let _ = non_negative("sensor.quantum", self.quantum)?;
        let _ = non_negative("sensor.noise_std", self.noise_std)?;
        let _ = in_range(
            "sensor.miss_probability",
            self.miss_probability,
            0.0,
            1.0,
            "a probability in [0, 1]",
        )?;
        let _ = in_range(
            "sensor.critical_angle",
            self.critical_angle,
            0.0,
            core::f64::consts::FRAC_PI_2,
            "an angle in [0, pi/2] rad",
        )?;
        let _ = in_range(
            "sensor.edge_strength",
            self.edge_strength,
            0.0,
            1.0,
            "a relative strength in [0, 1]",
        )?;
        let _ = in_range(
            "sensor.diffuse_strength",
            self.diffuse_strength,
            0.0,
            1.0,
            "a relative strength in [0, 1]",
        )?;
        if self.firing_groups == 0 {
            return Err(ParamError::new(
                "sensor.firing_groups",
                0.0,
                "an integer >= 1",
            ));
        }
        Ok(())
    }

    /// `self` if valid, else the first invalid parameter.
    pub fn validated(self) -> Result<Self, ParamError> {
        self.validate().map(|()| self)
    }

    /// How far on the axis any surface answers, whatever its angle (m): the diffuse echo's
    /// reach, `max_range * diffuse_strength` with the acoustic model, `max_range` with the
    /// nearest-surface one. Nothing nearer than this in the cone can be silent.
    pub fn diffuse_range(&self) -> f64 {
        match self.echo_model {
            EchoModel::Acoustic => self.max_range * self.diffuse_strength,
            EchoModel::Nearest => self.max_range,
        }
    }

    /// Half the beam width, rad.
    pub fn half_angle(&self) -> f64 {
        0.5 * self.beam_width
    }

    /// Truncate a range (m) to a whole number of quanta (unchanged if `quantum` is 0).
    pub fn quantise(&self, range: f64) -> f64 {
        if self.quantum > 0.0 {
            floor(range / self.quantum + QUANTUM_SLACK) * self.quantum
        } else {
            range
        }
    }

    /// One reading from `origin` (m, world frame) with the acoustic axis at `bearing_world`
    /// (rad, world frame) at time `t` (s): the range in metres, or `None` for no echo.
    /// See the [module documentation](self) for the steps. The model should be validated;
    /// an invalid one gives meaningless readings but never panics.
    ///
    /// ```
    /// use vff_core::sonar::{SimRng, SonarModel};
    /// use vff_core::world::{Obstacle, Shape, World};
    /// use vff_core::Vec2;
    /// let wall = Shape::segment(Vec2::new(1.234, -5.0), Vec2::new(1.234, 5.0)).unwrap();
    /// let world = World::new(vec![Obstacle::fixed(wall)]).unwrap();
    /// let sonar = SonarModel::default();
    /// let mut rng = SimRng::new(1);
    /// let r = sonar.measure(&world, Vec2::zeros(), 0.0, 0.0, &mut rng).unwrap();
    /// assert!((r - 1.23).abs() < 1e-12); // whole centimetres, truncated
    /// ```
    pub fn measure(
        &self,
        world: &World,
        origin: Vec2,
        bearing_world: f64,
        t: f64,
        rng: &mut SimRng,
    ) -> Option<f64> {
        self.measure_echoes(world, origin, bearing_world, t, rng)
            .first()
    }

    /// Every echo of one reading from `origin` (m) with the axis at `bearing_world` (rad,
    /// world frame) at time `t` (s), nearest first (see the [module documentation](self));
    /// its [`Echoes::first`] is [`SonarModel::measure`]'s reading. Draws three numbers from
    /// `rng`, like `measure`.
    pub fn measure_echoes(
        &self,
        world: &World,
        origin: Vec2,
        bearing_world: f64,
        t: f64,
        rng: &mut SimRng,
    ) -> Echoes {
        let me = Transducer {
            position: origin,
            bearing: bearing_world,
        };
        let mut raw = Vec::new();
        self.collect(world, me, me, t, &mut raw);
        self.finish(&mut raw, rng)
    }

    /// The readings of `sonars` fired at the same moment `t` (s), one [`Echoes`] per sonar in
    /// order, three draws from `rng` per sonar. Each sonar hears its own pulse and, with the
    /// acoustic model, every other one's whose echo comes back inside its own cone
    /// (crosstalk: the echo of a surface near a neighbour's axis, heard off this sonar's
    /// axis, or a neighbour's pulse mirrored by a wall into this sonar). Only sonars whose
    /// cones overlap (axes less than a beam width apart) can hear each other. Fire the ring in
    /// groups of sonars whose cones do not overlap and there is no crosstalk.
    pub fn ring_echoes(
        &self,
        world: &World,
        sonars: &[Transducer],
        t: f64,
        rng: &mut SimRng,
    ) -> Vec<Echoes> {
        let mut out = Vec::with_capacity(sonars.len());
        let mut raw = Vec::new();
        for rx in sonars {
            raw.clear();
            self.collect(world, *rx, *rx, t, &mut raw);
            if self.echo_model == EchoModel::Acoustic {
                for tx in sonars {
                    let apart = angle_diff(tx.bearing, rx.bearing).abs();
                    if core::ptr::eq(tx, rx) || apart.is_nan() || apart >= self.beam_width {
                        continue;
                    }
                    self.collect(world, *tx, *rx, t, &mut raw);
                }
            }
            out.push(self.finish(&mut raw, rng));
        }
        out
    }

    /// The sub-ray bearings of a cone about `bearing`: `rays` of them, edges included.
    fn sub_ray(&self, bearing: f64, i: usize) -> f64 {
        let n = self.rays.max(1);
        if n == 1 {
            bearing
        } else {
            let half = self.half_angle();
            bearing - half + 2.0 * half * (i as f64) / ((n - 1) as f64)
        }
    }

    /// Push the echo ranges that `rx` hears of the pulse sent by `tx` (the same sonar for its
    /// own echo) into `out`: noiseless, unsorted, each one heard by the beam pattern.
    fn collect(&self, world: &World, tx: Transducer, rx: Transducer, t: f64, out: &mut Vec<f64>) {
        let half = self.half_angle();
        let own = tx == rx;
        let spacing = if self.rays > 1 {
            2.0 * half / ((self.rays - 1) as f64)
        } else {
            0.0
        };
        for i in 0..self.rays.max(1) {
            let a = self.sub_ray(tx.bearing, i);
            let Some(mut hit) = world.surface_hit(tx.position, a, self.max_range, t) else {
                continue;
            };
            if let Some(cell) = hit.raster {
                // A map's raster: its cell faces are not the surface. The surface's normal is
                // the raster's smoothed over a few cells; its corners are the raster's.
                let n = world
                    .smoothed_normal(hit.point, RASTER_SMOOTHING * cell, t)
                    .unwrap_or(hit.normal);
                hit.normal = n;
                hit.corner = None;
            }
            let off_tx = angle_diff(tx.bearing, a);
            if self.echo_model == EchoModel::Nearest {
                out.push(hit.distance);
                continue;
            }
            let dir = unit(a);
            // A curved surface answers from its point facing the sensor, a flat one from the
            // foot of the perpendicular from the sensor (the image-source model), when that
            // point is in the cone and in sight; the sub-ray only found the reflector.
            // A ray that meets a corner exactly has no one normal: the corner is an edge.
            let on_corner = hit.corner.is_some_and(|c| (c - hit.point).norm() < 1e-6);
            if !on_corner && let Some(r) = self.facing_echo(world, tx, rx, &hit, dir, t) {
                if let Some(r) = r {
                    out.push(r);
                }
                continue;
            }
            let dn = dir.dot(&hit.normal);
            // The ray mirrored by the surface.
            let mirrored = dir - hit.normal * (2.0 * dn);
            // Heard by `rx`: the path length over two, the receiver's off-axis angle, and the
            // one-way pattern of both ends (the two-way pattern is the product of the two).
            let heard = |point: Vec2, path_in: f64, strength: f64| -> Option<f64> {
                let back = point - rx.position;
                let d_back = back.norm();
                let off_rx = if d_back > 0.0 {
                    angle_diff(rx.bearing, libm::atan2(back.y, back.x))
                } else {
                    0.0
                };
                let g = sqrt(gain(off_tx, half) * gain(off_rx, half));
                let range = 0.5 * (path_in + d_back);
                (g > 0.0 && range <= detection_range(0.0, half, self.max_range, strength * g))
                    .then_some(range)
            };
            // Specular: the mirrored ray heads back to the receiver (within twice the critical
            // angle, the deviation of a ray at the critical angle from its own way back).
            let to_rx = rx.position - hit.point;
            let back_dir = if to_rx.norm() > 1e-9 {
                to_rx / to_rx.norm()
            } else {
                -dir
            };
            let deviation = libm::acos(mirrored.dot(&back_dir).clamp(-1.0, 1.0));
            if deviation <= 2.0 * self.critical_angle && !on_corner {
                if let Some(r) = heard(hit.point, hit.distance, 1.0) {
                    out.push(r);
                }
                continue;
            }
            // An edge near a silent hit answers from the edge, weaker, in every direction.
            if let Some(corner) = hit.corner {
                let footprint = 0.5 * spacing * hit.distance + CORNER_PROBE;
                if (corner - hit.point).norm() <= footprint
                    && convex_corner(world, corner, t)
                    && let Some(r) =
                        heard(corner, (corner - tx.position).norm(), self.edge_strength)
                {
                    out.push(r);
                }
            }
            // A corner reflector: the mirrored ray meets a second surface that sends it back.
            if own {
                let rest = self.max_range - hit.distance;
                let start = hit.point + mirrored * 1e-6;
                let ma = libm::atan2(mirrored.y, mirrored.x);
                // A second surface right at the first (the ray leaving a corner, or starting
                // inside the solid by rounding) is the same reflector, not a mirror.
                if rest > 0.0
                    && let Some(second) = world.surface_hit(start, ma, rest, t)
                    && second.distance > ECHO_SEPARATION
                {
                    let m2 = mirrored - second.normal * (2.0 * mirrored.dot(&second.normal));
                    let home = tx.position - second.point;
                    let d_home = home.norm();
                    let dev = if d_home > 1e-9 {
                        libm::acos(m2.dot(&(home / d_home)).clamp(-1.0, 1.0))
                    } else {
                        0.0
                    };
                    // Half the way out, across and home (a corner reflector's path).
                    let range = 0.5 * (hit.distance + second.distance + d_home);
                    if dev <= 2.0 * self.critical_angle
                        && range <= detection_range(off_tx, half, self.max_range, 1.0)
                    {
                        out.push(range);
                    }
                }
            }
            // Whatever else it does, the surface scatters a little back: heard near by.
            if let Some(r) = heard(hit.point, hit.distance, self.diffuse_strength) {
                out.push(r);
            }
        }
    }

    /// The echo of `hit`'s reflector from its facing point, if the model has one there:
    /// `Some(Some(range))` heard, `Some(None)` the facing point answers but too weakly to be
    /// heard, `None` no facing point in the cone and in sight (judge the sub-ray's own hit).
    /// A circle faces the sensor at the point nearest to it; a flat surface that the sub-ray
    /// meets within the critical angle at the foot of the perpendicular from the sensor.
    fn facing_echo(
        &self,
        world: &World,
        tx: Transducer,
        rx: Transducer,
        hit: &crate::world::SurfaceHit,
        dir: Vec2,
        t: f64,
    ) -> Option<Option<f64>> {
        let half = self.half_angle();
        let point = match hit.circle {
            Some((c, radius)) => {
                let to_c = c - tx.position;
                let d = to_c.norm();
                if d <= radius {
                    return None;
                }
                c - to_c * (radius / d)
            }
            None => {
                let dn = dir.dot(&hit.normal);
                if libm::acos(dn.abs().min(1.0)) > self.critical_angle {
                    return None;
                }
                // The foot of the perpendicular: the hit point moved along the surface.
                let n = if dn < 0.0 { hit.normal } else { -hit.normal };
                let depth = (hit.point - tx.position).dot(&(-n));
                tx.position - n * depth
            }
        };
        let to = point - tx.position;
        let dist = to.norm();
        let bearing = libm::atan2(to.y, to.x);
        let off_tx = angle_diff(tx.bearing, bearing);
        if dist.is_nan() || dist <= 0.0 || gain(off_tx, half) <= 0.0 {
            return None;
        }
        // In sight: the ray towards the point meets the same surface there.
        // (On a raster, any of its cells, within a cell: the raster's boxes are one surface.)
        let slack = hit.raster.map_or(0.01, |c| c.max(0.01));
        let seen = world.surface_hit(tx.position, bearing, dist + 2.0 * slack, t)?;
        let same = seen.obstacle == hit.obstacle || (seen.raster.is_some() && hit.raster.is_some());
        if (seen.distance - dist).abs() > slack || !same {
            return None;
        }
        let back = point - rx.position;
        let off_rx = angle_diff(rx.bearing, libm::atan2(back.y, back.x));
        let g = sqrt(gain(off_tx, half) * gain(off_rx, half));
        let range = 0.5 * (dist + back.norm());
        Some((g > 0.0 && range <= detection_range(0.0, half, self.max_range, g)).then_some(range))
    }

    /// Sort, merge, miss, noise, quantise: the device's echo list from the raw ranges.
    fn finish(&self, raw: &mut [f64], rng: &mut SimRng) -> Echoes {
        let lost = rng.next_f64() < self.miss_probability;
        let noise = rng.normal() * self.noise_std;
        let mut out = Echoes::NONE;
        if lost {
            return out;
        }
        raw.sort_unstable_by(f64::total_cmp);
        let mut last: Option<f64> = None;
        for &r in raw.iter() {
            if last.is_some_and(|l| r - l < ECHO_SEPARATION) {
                last = Some(r);
                continue;
            }
            last = Some(r);
            let noisy = r + noise;
            if noisy.is_nan() || noisy > self.max_range {
                continue;
            }
            let q = self.quantise(noisy);
            out.push(if q < self.min_range {
                self.min_range
            } else {
                q
            });
            if out.len() == MAX_ECHOES {
                break;
            }
        }
        out
    }
}

/// Whether `corner` is a convex corner of the solids around it: free space at more than half
/// of eight points [`CORNER_PROBE`] away (6 of 8 at a box's corner, 4 at a seam between two
/// boxes of one flat wall, fewer inside a concave corner). Walls have no inside, so a wall's
/// end always counts.
fn convex_corner(world: &World, corner: Vec2, t: f64) -> bool {
    let free = (0..8)
        .filter(|k| {
            let a = (f64::from(*k) + 0.5) * core::f64::consts::FRAC_PI_4;
            !world.contains_point(corner + unit(a) * CORNER_PROBE, t)
        })
        .count();
    free >= 5
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{Obstacle, Shape};
    use alloc::vec;
    use alloc::vec::Vec;

    fn wall_at(x: f64) -> World {
        let s = Shape::segment(Vec2::new(x, -50.0), Vec2::new(x, 50.0)).unwrap();
        World::new(vec![Obstacle::fixed(s)]).unwrap()
    }

    /// The acoustic axis alone, nearest-surface model.
    fn narrow() -> SonarModel {
        SonarModel {
            rays: 1,
            echo_model: EchoModel::Nearest,
            ..SonarModel::default()
        }
    }

    #[test]
    fn default_model_is_valid_and_srf08_like() {
        let m = SonarModel::default();
        assert!(m.validate().is_ok());
        assert!((m.beam_width - 0.9599310885968813).abs() < 1e-15);
        assert_eq!(
            (m.rays, m.min_range, m.max_range, m.quantum),
            (15, 0.03, 6.0, 0.01)
        );
    }

    #[test]
    fn invalid_parameters_are_named() {
        let bad = |m: SonarModel| m.validate().unwrap_err().name;
        let d = SonarModel::default();
        assert_eq!(
            bad(SonarModel {
                beam_width: 0.0,
                ..d
            }),
            "sensor.beam_width"
        );
        assert_eq!(
            bad(SonarModel {
                beam_width: 4.0,
                ..d
            }),
            "sensor.beam_width"
        );
        assert_eq!(bad(SonarModel { rays: 0, ..d }), "sensor.rays");
        assert_eq!(
            bad(SonarModel {
                min_range: -0.1,
                ..d
            }),
            "sensor.min_range"
        );
        assert_eq!(
            bad(SonarModel {
                max_range: 0.02,
                ..d
            }),
            "sensor.max_range"
        );
        assert_eq!(
            bad(SonarModel {
                max_range: f64::INFINITY,
                ..d
            }),
            "sensor.max_range"
        );
        assert_eq!(
            bad(SonarModel {
                quantum: -0.01,
                ..d
            }),
            "sensor.quantum"
        );
        assert_eq!(
            bad(SonarModel {
                noise_std: f64::NAN,
                ..d
            }),
            "sensor.noise_std"
        );
        assert_eq!(
            bad(SonarModel {
                miss_probability: 1.5,
                ..d
            }),
            "sensor.miss_probability"
        );
    }

    #[test]
    fn reading_is_truncated_to_whole_centimetres() {
        let mut rng = SimRng::new(3);
        let m = narrow();
        let r = m
            .measure(&wall_at(2.3456), Vec2::zeros(), 0.0, 0.0, &mut rng)
            .unwrap();
        assert!((r - 2.34).abs() < 1e-12, "{r}");
        // An exact decimal distance keeps its centimetre (no off-by-one from 0.29 / 0.01).
        let r = m
            .measure(&wall_at(0.29), Vec2::zeros(), 0.0, 0.0, &mut rng)
            .unwrap();
        assert!((r - 0.29).abs() < 1e-12, "{r}");
        // Quantum 0 passes the range through.
        let m0 = SonarModel { quantum: 0.0, ..m };
        let r = m0
            .measure(&wall_at(2.3456), Vec2::zeros(), 0.0, 0.0, &mut rng)
            .unwrap();
        assert!((r - 2.3456).abs() < 1e-12, "{r}");
    }

    #[test]
    fn cone_reading_is_the_nearest_echo_in_the_beam() {
        // A wall at x = 2 seen along bearing 40 degrees: the sub-rays run from 40 - 27.5
        // to 40 + 27.5 degrees; the nearest is the edge one at 12.5 degrees, 2 / cos(12.5 deg) =
        // 2.0487 m -> 2.04 m (the axis alone would read 2 / cos 40 = 2.61 m).
        let mut rng = SimRng::new(3);
        let nearest = SonarModel {
            echo_model: EchoModel::Nearest,
            ..SonarModel::default()
        };
        let r = nearest
            .measure(
                &wall_at(2.0),
                Vec2::zeros(),
                40f64.to_radians(),
                0.0,
                &mut rng,
            )
            .unwrap();
        assert!((r - 2.04).abs() < 1e-12, "{r}");
        let r = narrow()
            .measure(
                &wall_at(2.0),
                Vec2::zeros(),
                40f64.to_radians(),
                0.0,
                &mut rng,
            )
            .unwrap();
        assert!((r - 2.61).abs() < 1e-12, "{r}");
    }

    #[test]
    fn no_echo_beyond_max_range() {
        let mut rng = SimRng::new(3);
        let m = narrow();
        assert_eq!(
            m.measure(&wall_at(6.5), Vec2::zeros(), 0.0, 0.0, &mut rng),
            None
        );
        assert_eq!(
            m.measure(&World::empty(), Vec2::zeros(), 0.0, 0.0, &mut rng),
            None
        );
        let r = m
            .measure(&wall_at(6.0), Vec2::zeros(), 0.0, 0.0, &mut rng)
            .unwrap();
        assert!((r - 6.0).abs() < 1e-12, "{r}");
    }

    #[test]
    fn near_object_reads_min_range() {
        let mut rng = SimRng::new(3);
        let m = narrow();
        let r = m.measure(&wall_at(0.01), Vec2::zeros(), 0.0, 0.0, &mut rng);
        assert_eq!(r, Some(0.03));
        // A sensor inside an obstacle hears an immediate echo: also the minimum.
        let post = Shape::circle(Vec2::zeros(), 0.5).unwrap();
        let w = World::new(vec![Obstacle::fixed(post)]).unwrap();
        assert_eq!(m.measure(&w, Vec2::zeros(), 0.0, 0.0, &mut rng), Some(0.03));
    }

    #[test]
    fn noise_has_the_configured_mean_and_spread() {
        let m = SonarModel {
            rays: 1,
            quantum: 0.0,
            noise_std: 0.05,
            ..SonarModel::default()
        };
        let w = wall_at(2.0);
        let mut rng = SimRng::new(11);
        let n = 10_000;
        let xs: Vec<f64> = (0..n)
            .map(|_| m.measure(&w, Vec2::zeros(), 0.0, 0.0, &mut rng).unwrap())
            .collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
        let std = sqrt(var);
        // Standard error of the mean 0.0005 m; of the std about 0.00035 m.
        assert!((mean - 2.0).abs() < 0.002, "mean {mean}");
        assert!((std - 0.05).abs() < 0.0015, "std {std}");
    }

    #[test]
    fn echoes_are_lost_at_the_miss_probability() {
        let m = SonarModel {
            rays: 1,
            miss_probability: 0.3,
            ..SonarModel::default()
        };
        let w = wall_at(2.0);
        let mut rng = SimRng::new(5);
        let n = 10_000;
        let lost = (0..n)
            .filter(|_| m.measure(&w, Vec2::zeros(), 0.0, 0.0, &mut rng).is_none())
            .count();
        let rate = lost as f64 / n as f64;
        // Binomial standard error 0.0046.
        assert!((rate - 0.3).abs() < 0.02, "{rate}");
    }

    #[test]
    fn same_seed_gives_identical_readings_and_different_seeds_differ() {
        let m = SonarModel {
            noise_std: 0.03,
            miss_probability: 0.1,
            quantum: 0.0,
            ..SonarModel::default()
        };
        let w = wall_at(3.0);
        let run = |seed: u64| -> Vec<Option<u64>> {
            let mut rng = SimRng::new(seed);
            (0..200)
                .map(|i| {
                    m.measure(&w, Vec2::zeros(), 0.01 * i as f64, 0.0, &mut rng)
                        .map(f64::to_bits)
                })
                .collect()
        };
        assert_eq!(run(42), run(42));
        assert_ne!(run(42), run(43));
    }

    #[test]
    fn rng_is_uniform_and_normal_has_unit_variance() {
        let mut rng = SimRng::new(2024);
        let n = 20_000;
        let us: Vec<f64> = (0..n).map(|_| rng.next_f64()).collect();
        assert!(us.iter().all(|u| (0.0..1.0).contains(u)));
        let mean_u = us.iter().sum::<f64>() / n as f64;
        assert!((mean_u - 0.5).abs() < 0.01, "{mean_u}");
        let zs: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let mean = zs.iter().sum::<f64>() / n as f64;
        let var = zs.iter().map(|z| z * z).sum::<f64>() / n as f64 - mean * mean;
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.04, "{var}");
    }

    #[test]
    fn splitmix64_matches_its_reference_output() {
        // The first output of splitmix64 from state 0 (Vigna's reference implementation).
        let mut s = 0u64;
        assert_eq!(splitmix64(&mut s), 0xe220_a839_7b1d_cdaf);
    }

    // ---- the acoustic model (issue 17's worked examples) ----

    fn deg(d: f64) -> f64 {
        d.to_radians()
    }

    /// A wall at x = 2 seen with the axis at `incidence` from its normal.
    fn wall_reading(m: &SonarModel, incidence_deg: f64) -> Option<f64> {
        m.measure(
            &wall_at(2.0),
            Vec2::zeros(),
            deg(incidence_deg),
            0.0,
            &mut SimRng::new(5),
        )
    }

    #[test]
    fn a_flat_wall_answers_only_while_its_normal_is_within_reach_of_the_critical_angle() {
        // Sub-rays span the axis +- 27.5 degrees; a wall answers from a sub-ray at most
        // `critical_angle` from its normal, at that sub-ray's range, if the beam pattern
        // hears it there.
        let m = SonarModel::default();
        assert_eq!(m.critical_angle, deg(10.0));
        assert_eq!(wall_reading(&m, 0.0), Some(2.0));
        // 20 degrees: the normal is inside the cone, the sub-ray nearest to it (0.36 degrees
        // off the normal, 19.6 off the axis: heard out to 4.2 m) reads 2.00 m.
        assert_eq!(wall_reading(&m, 20.0), Some(2.0));
        // 40 and 60: every sub-ray is 12.5 degrees or more off the normal: silent (the
        // nearest-surface model reads 2.04 m at 40 degrees, through the cone's edge).
        assert_eq!(wall_reading(&m, 40.0), None);
        assert_eq!(wall_reading(&m, 60.0), None);
        // A 15 degree critical angle hears the 40 degree wall through the cone's edge
        // (12.5 degrees off the normal, 27.5 off the axis: heard out to 3 m), not the 60.
        let wide = SonarModel {
            critical_angle: deg(15.0),
            ..m
        };
        assert_eq!(wall_reading(&wide, 40.0), Some(2.04));
        assert_eq!(wall_reading(&wide, 60.0), None);
        // And with the previous model every incidence answers.
        let nearest = SonarModel {
            echo_model: EchoModel::Nearest,
            ..m
        };
        // 2 / cos 32.5 degrees = 2.372 m through the cone's edge.
        assert_eq!(wall_reading(&nearest, 60.0), Some(2.37));
    }

    #[test]
    fn a_cylinder_answers_from_any_side() {
        let post = World::new(vec![Obstacle::fixed(
            Shape::circle(Vec2::new(1.0, 1.0), 0.075).unwrap(),
        )])
        .unwrap();
        let m = SonarModel::default();
        for k in 0..12 {
            let a = f64::from(k) * deg(30.0);
            let from = Vec2::new(1.0, 1.0) - unit(a) * 2.0;
            let r = m.measure(&post, from, a, 0.0, &mut SimRng::new(1));
            assert_eq!(r, Some(1.92), "seen along {} degrees", k * 30);
            // Off the axis too, while the beam pattern hears it (20 degrees: 4.3 m).
            let r = m.measure(&post, from, a + deg(20.0), 0.0, &mut SimRng::new(1));
            assert!(r.is_some_and(|r| (1.92..1.96).contains(&r)), "{r:?}");
        }
    }

    #[test]
    fn two_reflectors_in_the_cone_give_two_echoes_nearest_first() {
        let posts = World::new(vec![
            Obstacle::fixed(Shape::circle(Vec2::new(2.5, -0.4), 0.1).unwrap()),
            Obstacle::fixed(Shape::circle(Vec2::new(1.2, 0.3), 0.1).unwrap()),
        ])
        .unwrap();
        let m = SonarModel::default();
        let e = m.measure_echoes(&posts, Vec2::zeros(), 0.0, 0.0, &mut SimRng::new(2));
        assert_eq!(e.len(), 2, "{e:?}");
        let (near, far) = (e.as_slice()[0], e.as_slice()[1]);
        let d = |c: Vec2| c.norm() - 0.1;
        assert!((near - d(Vec2::new(1.2, 0.3))).abs() < 0.02, "{e:?}");
        assert!((far - d(Vec2::new(2.5, -0.4))).abs() < 0.02, "{e:?}");
        assert_eq!(
            e.first(),
            m.measure(&posts, Vec2::zeros(), 0.0, 0.0, &mut SimRng::new(2))
        );
        // The far post alone beyond the beam pattern's reach at its angle is not heard:
        // 25 degrees off the axis at 2.6 m is heard (3.4 m), at 3.9 m it is not.
        let far_post = |x: f64| {
            let c = unit(deg(25.0)) * x;
            World::new(vec![Obstacle::fixed(Shape::circle(c, 0.1).unwrap())]).unwrap()
        };
        assert!(
            m.measure(&far_post(2.7), Vec2::zeros(), 0.0, 0.0, &mut SimRng::new(2))
                .is_some()
        );
        assert!(
            m.measure(&far_post(4.0), Vec2::zeros(), 0.0, 0.0, &mut SimRng::new(2))
                .is_none()
        );
    }

    #[test]
    fn a_box_corner_on_answers_from_its_edge_weakly_and_a_seam_in_a_flat_wall_does_not() {
        let boxed = |at: f64| {
            World::new(vec![Obstacle::fixed(
                Shape::rectangle(Vec2::new(at, 0.0), Vec2::new(0.2, 0.2), deg(45.0)).unwrap(),
            )])
            .unwrap()
        };
        let m = SonarModel::default();
        // Both faces 45 degrees off every sub-ray that hits them: only the edge answers, at
        // the corner's distance, out to a quarter of the range (1.5 m).
        let corner = 1.4 - 0.2 * core::f64::consts::SQRT_2;
        let r = m.measure(&boxed(1.4), Vec2::zeros(), 0.0, 0.0, &mut SimRng::new(1));
        assert!(r.is_some_and(|r| (r - corner).abs() < 0.011), "{r:?}");
        assert_eq!(
            m.measure(&boxed(2.4), Vec2::zeros(), 0.0, 0.0, &mut SimRng::new(1)),
            None
        );
        // Two boxes side by side make one flat face at x = 1.9; seen at 40 degrees, near the
        // seam, it is as silent as a wall.
        let two = World::new(vec![
            Obstacle::fixed(
                Shape::rectangle(Vec2::new(2.0, -0.5), Vec2::new(0.1, 0.5), 0.0).unwrap(),
            ),
            Obstacle::fixed(
                Shape::rectangle(Vec2::new(2.0, 0.5), Vec2::new(0.1, 0.5), 0.0).unwrap(),
            ),
        ])
        .unwrap();
        let from = Vec2::new(0.0, -1.9 * deg(40.0).tan());
        assert_eq!(
            m.measure(&two, from, deg(40.0), 0.0, &mut SimRng::new(1)),
            None
        );
    }

    #[test]
    fn an_inside_corner_reflects_the_pulse_back() {
        // Walls x = 2 and y = 2 meeting at (2, 2), seen along the diagonal: every sub-ray
        // meets a wall 45 degrees or more off its normal, but two mirrors at right angles
        // send it home: about the corner's distance, 2.83 m.
        let corner = World::new(vec![Obstacle::fixed(
            Shape::polyline(
                &[
                    Vec2::new(2.0, -3.0),
                    Vec2::new(2.0, 2.0),
                    Vec2::new(-3.0, 2.0),
                ],
                false,
            )
            .unwrap(),
        )])
        .unwrap();
        let m = SonarModel::default();
        let r = m.measure(&corner, Vec2::zeros(), deg(45.0), 0.0, &mut SimRng::new(1));
        assert!(
            r.is_some_and(|r| (r - 2.0 * core::f64::consts::SQRT_2).abs() < 0.05),
            "{r:?}"
        );
    }

    #[test]
    fn a_ring_fired_together_hears_crosstalk_and_fired_in_turn_does_not() {
        // A wall at x = 4. Sonar A looks along its normal, sonar B 25 degrees off it. B alone
        // hears nothing: the wall's normal is 25 degrees off B's axis, heard only to 3.4 m.
        // Fired together, A's echo comes back 25 degrees off B's axis, at A's full strength
        // on the way out: heard to 4.5 m, B reads the wall at 4 m (crosstalk).
        let wall = wall_at(4.0);
        let m = SonarModel::default();
        let a = Transducer {
            position: Vec2::zeros(),
            bearing: 0.0,
        };
        let b = Transducer {
            position: Vec2::zeros(),
            bearing: deg(25.0),
        };
        let mut rng = SimRng::new(9);
        let together = m.ring_echoes(&wall, &[a, b], 0.0, &mut rng);
        assert_eq!(together[0].first(), Some(4.0));
        assert_eq!(together[1].first(), Some(4.0), "crosstalk: {together:?}");
        let alone_a = m.ring_echoes(&wall, &[a], 0.0, &mut rng);
        let alone_b = m.ring_echoes(&wall, &[b], 0.0, &mut rng);
        assert_eq!(alone_a[0].first(), Some(4.0));
        assert_eq!(alone_b[0].first(), None);
        // A single reading is a ring of one.
        assert_eq!(
            alone_b[0].first(),
            m.measure(&wall, Vec2::zeros(), deg(25.0), 0.0, &mut rng)
        );
        // The nearest-surface model has no crosstalk (B reads its cone's nearest surface).
        let nearest = SonarModel {
            echo_model: EchoModel::Nearest,
            ..m
        };
        let n = nearest.ring_echoes(&wall, &[a, b], 0.0, &mut rng);
        assert_eq!(
            n[1].first(),
            nearest.measure(&wall, Vec2::zeros(), deg(25.0), 0.0, &mut rng)
        );
    }

    #[test]
    fn every_reading_draws_three_numbers_whatever_the_model() {
        let w = wall_at(2.0);
        for m in [
            SonarModel::default(),
            SonarModel {
                echo_model: EchoModel::Nearest,
                ..SonarModel::default()
            },
        ] {
            let mut a = SimRng::new(4);
            let mut b = SimRng::new(4);
            let _ = m.measure_echoes(&w, Vec2::zeros(), deg(70.0), 0.0, &mut a);
            let _ = m.ring_echoes(&w, &[], 0.0, &mut b);
            for _ in 0..3 {
                let _ = b.next_u64();
            }
            assert_eq!(a, b);
        }
    }

    #[test]
    fn a_rastered_diagonal_wall_answers_like_the_wall_it_rasterises() {
        // A wall along y = x drawn as 5 cm cells (a staircase whose faces are all axis
        // aligned). Seen along its normal it answers; seen 60 degrees off its normal (at 15
        // degrees to a raster face, which a raster-face model would hear) it is silent.
        let world = World::from_occupancy(
            200,
            200,
            0.05,
            crate::math::Pose2::new(-5.0, -5.0, 0.0),
            |ix, iy| {
                let (x, y) = (ix as f64, iy as f64);
                (y - x).abs() <= 2.0
            },
        )
        .unwrap();
        let m = SonarModel::default();
        let from = Vec2::new(1.0, -1.0);
        let normal = deg(135.0);
        let r = m.measure(&world, from, normal, 0.0, &mut SimRng::new(1));
        assert!(r.is_some_and(|r| (1.25..1.38).contains(&r)), "{r:?}");
        assert_eq!(
            m.measure(&world, from, normal + deg(60.0), 0.0, &mut SimRng::new(1)),
            None
        );
        // The smoothed normal of the raster is the diagonal's (to within 10 degrees; a
        // raster face's would be 45 degrees off).
        let n = world
            .smoothed_normal(Vec2::new(0.1, -0.05), 0.15, 0.0)
            .unwrap();
        let off = libm::acos(n.dot(&unit(deg(-45.0))));
        assert!(off < deg(10.0), "{n:?}: {} degrees", off.to_degrees());
    }
}
