//! The reading table: the seed's "temporary map" of the last range in each scan direction.
//!
//! A single turret-mounted sonar measures one bearing at a time, so the robot keeps the last
//! reading per direction. The circle of world bearings is divided into
//! [`ReadingConfig::directions`] equal sectors; a reading goes to the slot of its **world**
//! bearing (`theta + turret angle`), so a slot stays attached to a direction in the world
//! while the robot turns.
//!
//! - A new reading overwrites the slot's old one: that is how moving obstacles leave the
//!   table. A no-echo reading empties the slot (nothing there up to the maximum range).
//! - [`ReadingTable::begin_cycle`] marks every slot *extrapolated*; a reading recorded in the
//!   current cycle is *fresh*. Fresh slots weigh 1, extrapolated ones
//!   [`ReadingConfig::extrapolated_weight`].
//! - The stored point is the world position of the echo; [`ReadingTable::iter`] re-projects
//!   it into the robot's current frame, so a reading taken a cycle ago still points at the
//!   right place after the robot moved and turned.
//!
//! No allocation after [`ReadingTable::new`].

use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::TAU;

use crate::error::{ParamError, in_range, positive};
use crate::math::{Pose2, Vec2, norm, unit, wrap_angle};

/// Largest number of directions a table may have.
pub const MAX_DIRECTIONS: usize = 4096;

/// Parameters of a [`ReadingTable`]. The configuration keys live under `schedule.`, next to
/// the scan schedule whose directions they mirror.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadingConfig {
    /// Number of direction slots over the full circle, `1..=MAX_DIRECTIONS`; default 10 (one
    /// slot per 36 degrees, the full-scan step).
    pub directions: usize,
    /// Weight of a slot not refreshed in the current cycle, in `[0, 1]`; default 0.5.
    pub extrapolated_weight: f64,
    /// Readings older than this (s, `> 0`) are left out of [`ReadingTable::iter`]; `None`
    /// (default) keeps them until overwritten.
    pub max_age: Option<f64>,
}

impl Default for ReadingConfig {
    fn default() -> Self {
        Self {
            directions: 10,
            extrapolated_weight: 0.5,
            max_age: None,
        }
    }
}

impl ReadingConfig {
    /// Check every parameter; the error names the offending one.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.directions == 0 || self.directions > MAX_DIRECTIONS {
            return Err(ParamError::new(
                "schedule.directions",
                self.directions as f64,
                "an integer in 1..=4096",
            ));
        }
        let _ = in_range(
            "schedule.extrapolated_weight",
            self.extrapolated_weight,
            0.0,
            1.0,
            "a number in [0, 1]",
        )?;
        if let Some(a) = self.max_age {
            let _ = positive("schedule.max_age", a)?;
        }
        Ok(())
    }
}

/// The content of an occupied slot: the last echo seen in that direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slot {
    /// Measured range, m.
    pub range: f64,
    /// World position of the echo, m: sensor position + range along the world bearing.
    pub point: Vec2,
    /// When the reading was taken, s.
    pub time: f64,
    /// Whether it was recorded in the current cycle (since the last
    /// [`ReadingTable::begin_cycle`]).
    pub fresh: bool,
}

/// One occupied slot as seen from the robot's current pose, yielded by
/// [`ReadingTable::iter`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadingView {
    /// Slot index, `0..directions`.
    pub slot: usize,
    /// World position of the echo, m.
    pub point: Vec2,
    /// `point - robot position`, world axes, m.
    pub offset: Vec2,
    /// The point in the robot frame (x ahead, y to the left), m: `pose.to_local(point)`.
    pub local: Vec2,
    /// Distance from the robot to the point, m.
    pub distance: f64,
    /// 1.0 when fresh, [`ReadingConfig::extrapolated_weight`] otherwise.
    pub weight: f64,
    /// Whether the reading was taken in the current cycle.
    pub fresh: bool,
    /// `now - time`, s, clamped at 0.
    pub age: f64,
}

/// The reading table. See the [module docs](self).
#[derive(Debug, Clone)]
pub struct ReadingTable {
    cfg: ReadingConfig,
    slots: Vec<Option<Slot>>,
}

impl ReadingTable {
    /// An empty table after validating `cfg` (the only allocation).
    ///
    /// ```
    /// use vff_core::readings::{ReadingConfig, ReadingTable};
    /// use vff_core::{Pose2, Vec2};
    /// let mut t = ReadingTable::new(ReadingConfig::default()).unwrap();
    /// t.record(Vec2::zeros(), 0.0, Some(2.0), 0.0);
    /// let r = t.iter(Pose2::new(1.0, 0.0, 0.0), 0.0).next().unwrap();
    /// assert!((r.local - Vec2::new(1.0, 0.0)).norm() < 1e-12);
    /// ```
    pub fn new(cfg: ReadingConfig) -> Result<Self, ParamError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            slots: vec![None; cfg.directions],
        })
    }

    /// The configuration the table was built with.
    pub fn config(&self) -> &ReadingConfig {
        &self.cfg
    }

    /// Number of direction slots.
    pub fn directions(&self) -> usize {
        self.slots.len()
    }

    /// The slot of world bearing `bearing` (radians):
    /// `round(wrap(bearing) / (2 pi / directions)) mod directions`, with `wrap` into
    /// `(-pi, pi]`. Slot `k` is centred on bearing `k * 2 pi / directions`, so slot 0 spans
    /// `[-pi/n, pi/n)` about the world x axis and `+pi` and `-pi` share a slot. A non-finite
    /// bearing gives slot 0.
    pub fn slot_index(&self, bearing: f64) -> usize {
        let n = self.slots.len();
        if !bearing.is_finite() || n == 0 {
            return 0;
        }
        let q = libm::round(wrap_angle(bearing) / (TAU / n as f64));
        // |q| <= n / 2 + 1, so the conversion is exact.
        (q as i64).rem_euclid(n as i64) as usize
    }

    /// The content of slot `index`, `None` when empty or out of range.
    pub fn slot(&self, index: usize) -> Option<&Slot> {
        self.slots.get(index).and_then(Option::as_ref)
    }

    /// Mark every slot extrapolated (not fresh): call at the start of a scan cycle.
    pub fn begin_cycle(&mut self) {
        for s in self.slots.iter_mut().flatten() {
            s.fresh = false;
        }
    }

    /// Record a reading taken at time `t` (s) by a sensor at `sensor_position` (m, world)
    /// along `bearing_world` (rad): `Some(range)` (m) stores the echo, fresh, overwriting the
    /// slot; `None` (no echo) empties the slot. A reading with a non-finite position, bearing
    /// or time, or a range that is NaN, infinite or negative, is ignored.
    pub fn record(
        &mut self,
        sensor_position: Vec2,
        bearing_world: f64,
        range: Option<f64>,
        t: f64,
    ) {
        if !(sensor_position.x.is_finite()
            && sensor_position.y.is_finite()
            && bearing_world.is_finite()
            && t.is_finite())
        {
            return;
        }
        let content = match range {
            Some(r) if !(r.is_finite() && r >= 0.0) => return,
            Some(r) => Some(Slot {
                range: r,
                point: sensor_position + unit(bearing_world) * r,
                time: t,
                fresh: true,
            }),
            None => None,
        };
        let i = self.slot_index(bearing_world);
        if let Some(slot) = self.slots.get_mut(i) {
            *slot = content;
        }
    }

    /// Empty every slot.
    pub fn clear(&mut self) {
        self.slots.fill(None);
    }

    /// The occupied slots, seen from the robot at `pose` at time `now` (s), in slot order.
    /// Slots older than [`ReadingConfig::max_age`] are left out. No allocation.
    pub fn iter(&self, pose: Pose2, now: f64) -> Iter<'_> {
        Iter {
            table: self,
            pose,
            now,
            next: 0,
        }
    }
}

/// Iterator over a table's occupied slots; see [`ReadingTable::iter`].
#[derive(Debug, Clone)]
pub struct Iter<'a> {
    table: &'a ReadingTable,
    pose: Pose2,
    now: f64,
    next: usize,
}

impl Iterator for Iter<'_> {
    type Item = ReadingView;

    fn next(&mut self) -> Option<ReadingView> {
        let cfg = &self.table.cfg;
        while let Some(entry) = self.table.slots.get(self.next) {
            let slot = self.next;
            self.next += 1;
            let Some(s) = entry else {
                continue;
            };
            let age = (self.now - s.time).max(0.0);
            if cfg.max_age.is_some_and(|m| age > m) {
                continue;
            }
            let offset = s.point - self.pose.position();
            return Some(ReadingView {
                slot,
                point: s.point,
                offset,
                local: self.pose.to_local(s.point),
                distance: norm(offset),
                weight: if s.fresh {
                    1.0
                } else {
                    cfg.extrapolated_weight
                },
                fresh: s.fresh,
                age,
            });
        }
        None
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        (0, Some(self.table.slots.len().saturating_sub(self.next)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec::Vec;
    use core::f64::consts::{FRAC_PI_2, PI};

    fn table() -> ReadingTable {
        ReadingTable::new(ReadingConfig::default()).unwrap()
    }

    fn close(a: Vec2, b: Vec2) -> bool {
        (a - b).norm() < 1e-12
    }

    #[test]
    fn invalid_parameters_are_named() {
        let d = ReadingConfig::default();
        let name = |c: ReadingConfig| ReadingTable::new(c).unwrap_err().name;
        assert_eq!(
            name(ReadingConfig {
                extrapolated_weight: 1.5,
                ..d
            }),
            "schedule.extrapolated_weight"
        );
        assert_eq!(
            name(ReadingConfig {
                extrapolated_weight: f64::NAN,
                ..d
            }),
            "schedule.extrapolated_weight"
        );
        assert_eq!(
            name(ReadingConfig { directions: 0, ..d }),
            "schedule.directions"
        );
        assert_eq!(
            name(ReadingConfig {
                max_age: Some(0.0),
                ..d
            }),
            "schedule.max_age"
        );
    }

    #[test]
    fn a_new_reading_overwrites_the_slot() {
        let mut t = table();
        t.record(Vec2::zeros(), 0.0, Some(2.0), 0.0);
        // 0.2 rad rounds to slot 0 as well (slot width 36 degrees).
        t.record(Vec2::zeros(), 0.2, Some(1.0), 1.0);
        let all: Vec<_> = t.iter(Pose2::default(), 1.0).collect();
        assert_eq!(all.len(), 1);
        assert!(close(all[0].point, unit(0.2)));
        assert_eq!(t.slot(0).unwrap().range, 1.0);
    }

    #[test]
    fn fresh_slots_weigh_one_and_extrapolated_ones_less() {
        let mut t = table();
        t.record(Vec2::zeros(), 0.0, Some(2.0), 0.0);
        t.begin_cycle();
        t.record(Vec2::zeros(), 1.75, Some(3.0), 1.0);
        let all: Vec<_> = t.iter(Pose2::default(), 1.5).collect();
        assert_eq!(all.len(), 2);
        assert_eq!((all[0].slot, all[0].fresh, all[0].weight), (0, false, 0.5));
        assert_eq!(all[0].age, 1.5);
        // 1.75 rad is 2.79 slots of 36 degrees: slot 3.
        assert_eq!((all[1].slot, all[1].fresh, all[1].weight), (3, true, 1.0));
        assert_eq!(all[1].age, 0.5);
    }

    #[test]
    fn points_are_reprojected_after_the_robot_moved_and_turned() {
        let mut t = table();
        // Robot at the origin: echo 2 m along world +y, at (0, 2).
        t.record(Vec2::zeros(), FRAC_PI_2, Some(2.0), 0.0);
        // Now at (1, 0) facing +y: the point is (-1, 2) away in world axes, which is 2 m
        // ahead and 1 m to the left in the robot frame.
        let pose = Pose2::new(1.0, 0.0, FRAC_PI_2);
        let r = t.iter(pose, 0.0).next().unwrap();
        assert!(close(r.point, Vec2::new(0.0, 2.0)));
        assert!(close(r.offset, Vec2::new(-1.0, 2.0)));
        assert!(close(r.local, Vec2::new(2.0, 1.0)));
        assert!((r.distance - libm::sqrt(5.0)).abs() < 1e-12);
        // Facing backwards (-x) from (3, 2): the point is 3 m straight ahead.
        let r = t.iter(Pose2::new(3.0, 2.0, PI), 0.0).next().unwrap();
        assert!(close(r.local, Vec2::new(3.0, 0.0)));
    }

    #[test]
    fn no_echo_empties_the_slot() {
        let mut t = table();
        t.record(Vec2::zeros(), 1.0, Some(2.0), 0.0);
        t.record(Vec2::new(0.5, 0.0), 1.1, None, 1.0);
        assert_eq!(t.iter(Pose2::default(), 1.0).count(), 0);
        assert!(t.slot(t.slot_index(1.0)).is_none());
    }

    #[test]
    fn invalid_readings_are_ignored() {
        let mut t = table();
        t.record(Vec2::zeros(), 0.0, Some(2.0), 0.0);
        t.record(Vec2::zeros(), 0.0, Some(f64::NAN), 1.0);
        t.record(Vec2::zeros(), 0.0, Some(-1.0), 1.0);
        t.record(Vec2::zeros(), 0.0, None, f64::NAN);
        t.record(Vec2::new(f64::INFINITY, 0.0), 0.0, None, 1.0);
        assert_eq!(t.slot(0).unwrap().range, 2.0);
    }

    #[test]
    fn slots_older_than_max_age_are_dropped() {
        let mut t = ReadingTable::new(ReadingConfig {
            max_age: Some(1.0),
            ..ReadingConfig::default()
        })
        .unwrap();
        t.record(Vec2::zeros(), 0.0, Some(2.0), 0.0);
        t.record(Vec2::zeros(), PI, Some(2.0), 0.8);
        assert_eq!(t.iter(Pose2::default(), 0.5).count(), 2);
        assert_eq!(t.iter(Pose2::default(), 1.0).count(), 2);
        let left: Vec<_> = t.iter(Pose2::default(), 1.5).map(|r| r.slot).collect();
        assert_eq!(left, [5]);
        assert_eq!(t.iter(Pose2::default(), 2.0).count(), 0);
    }

    #[test]
    fn slot_mapping_wraps_across_plus_minus_pi() {
        let t = table();
        let deg = |d: f64| t.slot_index(d.to_radians());
        assert_eq!(t.slot_index(PI), 5);
        assert_eq!(t.slot_index(-PI), 5);
        assert_eq!(deg(179.0), 5);
        assert_eq!(deg(-179.0), 5);
        assert_eq!(deg(-163.0), 5);
        assert_eq!(deg(-145.0), 6);
        assert_eq!(deg(0.0), 0);
        assert_eq!(deg(17.0), 0);
        assert_eq!(deg(-17.0), 0);
        assert_eq!(deg(19.0), 1);
        assert_eq!(deg(-36.0), 9);
        assert_eq!(deg(360.0), 0);
        assert_eq!(deg(396.0), 1);
        assert_eq!(t.slot_index(f64::NAN), 0);
        let one = ReadingTable::new(ReadingConfig {
            directions: 1,
            ..ReadingConfig::default()
        })
        .unwrap();
        assert_eq!(one.slot_index(PI), 0);
    }

    #[test]
    fn slots_stay_with_the_world_bearing_when_the_robot_turns() {
        let mut t = table();
        // World bearing 1 rad measured at heading 0 (turret +1 rad), then at heading 2.5
        // (turret -1.5 rad): the same slot.
        t.record(Vec2::zeros(), 0.0 + 1.0, Some(2.0), 0.0);
        t.record(Vec2::zeros(), 2.5 - 1.5, Some(1.0), 1.0);
        assert_eq!(t.iter(Pose2::default(), 1.0).count(), 1);
    }

    #[test]
    fn begin_cycle_and_clear() {
        let mut t = table();
        t.record(Vec2::zeros(), 0.0, Some(2.0), 0.0);
        assert!(t.slot(0).unwrap().fresh);
        t.begin_cycle();
        assert!(!t.slot(0).unwrap().fresh);
        t.clear();
        assert_eq!(t.iter(Pose2::default(), 0.0).count(), 0);
        assert_eq!(t.directions(), 10);
    }
}
