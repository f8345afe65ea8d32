//! The sections a scenario file and a robot configuration share: `[controller]`, `[vff]`,
//! `[schedule]`, `[grid]`, `[safety]`, `[escape]`, `[navigator]` and `[vfh]`.
//!
//! Both files use the same section types ([`ControllerSection`] ...), the same schema check
//! ([`check_robot_sections`] for a robot configuration; a scenario's check covers them as
//! part of the whole file) and the same conversions into the navigator's configs (the
//! functions here), so a key means the same thing, takes the same default and fails with
//! the same message in both. What differs between the two files is passed in: the sensor
//! (a scenario chooses one, the robot has its rotating SRF-08), the automatic grid of a
//! scenario, continuous mode, and a few keys that only one of the two files takes
//! ([`only_in_scenarios`], [`only_in_robot_configs`]).
//!
//! ```
//! use vff_core::scenario::shared;
//! use vff_core::scenario::{GridSection, GridUpdateName, SensorKindName};
//! let mut g = GridSection::default();
//! g.update = Some(GridUpdateName::Axis);
//! g.conical_deg = Some(20.0);
//! let cfg = shared::grid(&g, SensorKindName::Rotating, 0.48, shared::GridGeometry::default())
//!     .unwrap();
//! assert!((cfg.conical.unwrap().half_angle - 20f64.to_radians()).abs() < 1e-15);
//! g.update = Some(GridUpdateName::Cone);
//! let e = shared::grid(&g, SensorKindName::Rotating, 0.48, shared::GridGeometry::default())
//!     .unwrap_err();
//! assert_eq!(e.key, "grid.update");
//! ```

use alloc::borrow::ToOwned;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;

use toml::de::{DeTable, DeValue};

use super::check::Checker;
use super::location::LineIndex;
use super::{
    ConicalSetting, ControllerSection, EscapeModeName, EscapeSection, ForceSourceName, GridSection,
    GridSourceName, GridUpdateName, MethodName, NavigatorSection, SafetySection, ScenarioError,
    ScenarioErrorKind, ScheduleSection, SensorKindName, TargetedCenterName, VffSection, VfhSection,
    default_grid_update,
};
use crate::control::{ControllerParams, ObstacleSlowdown};
use crate::escape::{EscapeConfig, EscapeMode};
use crate::grid::{
    BayesUpdate, ConeUpdate, ConicalUpdate, Decay, GridConfig, GridSource, GridUpdate,
    Triangulation,
};
use crate::math::Vec2;
use crate::navigator::Method;
use crate::readings::ReadingConfig;
use crate::safety::SafetyConfig;
use crate::schedule::{ScheduleConfig, TargetedCenter};
use crate::vff::{ForceSource, VffParams};
use crate::vfh::VfhParams;

/// The shared sections, by their names in a file.
pub const SHARED_SECTIONS: [&str; 8] = [
    "grid",
    "vff",
    "controller",
    "schedule",
    "safety",
    "escape",
    "navigator",
    "vfh",
];

/// Keys of the shared sections that a scenario takes and a robot configuration does not,
/// with what the robot uses instead.
const SCENARIO_ONLY: &[(&str, &str)] = &[
    (
        "grid.margin",
        "the robot's grid is not sized automatically: give grid.origin, grid.width and \
         grid.height",
    ),
    (
        "schedule.ranging_time",
        "on the robot the ranging time follows from srf08.max_range",
    ),
    (
        "schedule.turret_steps_per_turn",
        "on the robot it follows from turret.steps_per_turn and turret.gear_ratio",
    ),
    (
        "schedule.turret_step_rate",
        "on the robot it is turret.step_rate",
    ),
    (
        "schedule.settle_time",
        "on the robot it is turret.settle_time",
    ),
    (
        "grid.source",
        "the robot maps its own readings: the oracle is the simulator's",
    ),
];

/// Keys of the shared sections that a robot configuration takes and a scenario does not,
/// with what a scenario uses instead.
const ROBOT_ONLY: &[(&str, &str)] = &[(
    "controller.goal_tolerance",
    "a scenario gives the arrival distance as target.tolerance",
)];

/// The keys of the shared sections that only a scenario takes, each with what a robot
/// configuration uses instead.
pub fn only_in_scenarios() -> &'static [(&'static str, &'static str)] {
    SCENARIO_ONLY
}

/// The keys of the shared sections that only a robot configuration takes, each with what a
/// scenario uses instead.
pub fn only_in_robot_configs() -> &'static [(&'static str, &'static str)] {
    ROBOT_ONLY
}

/// A problem with a key of a shared section, before it is located in a file.
#[derive(Debug, Clone, PartialEq)]
pub struct SectionError {
    /// The dotted key, e.g. `grid.update`.
    pub key: String,
    /// The value used, when it is a number the file may not have written as such.
    pub value: Option<String>,
    /// The kind of problem.
    pub kind: ScenarioErrorKind,
    /// What is wrong / what is allowed.
    pub message: String,
}

impl SectionError {
    fn new(key: &str, value: Option<String>, kind: ScenarioErrorKind, message: String) -> Self {
        Self {
            key: key.to_owned(),
            value,
            kind,
            message,
        }
    }
}

/// An integer key in `lo..=hi`, `allowed` saying so.
fn int(
    key: &str,
    v: Option<i64>,
    default: i64,
    lo: i64,
    hi: i64,
    allowed: &str,
) -> Result<i64, SectionError> {
    let x = v.unwrap_or(default);
    if x < lo || x > hi {
        return Err(SectionError::new(
            key,
            Some(x.to_string()),
            ScenarioErrorKind::Invalid,
            format!("expected {allowed}"),
        ));
    }
    Ok(x)
}

/// A count: every one of them (sizes, rays, windows, directions) needs at least 1.
pub(super) fn count(key: &str, v: Option<i64>, default: usize) -> Result<usize, SectionError> {
    let d = i64::try_from(default).unwrap_or(i64::MAX);
    let x = int(
        key,
        v,
        d,
        1,
        i64::from(u32::MAX),
        "an integer in 1..=4294967295",
    )?;
    Ok(usize::try_from(x).unwrap_or(usize::MAX))
}

/// A byte-sized value (certainty values and their steps).
fn byte(key: &str, v: Option<i64>, default: u8) -> Result<u8, SectionError> {
    let x = int(key, v, i64::from(default), 0, 255, "an integer in 0..=255")?;
    Ok(u8::try_from(x).unwrap_or(u8::MAX))
}

/// A certainty-value threshold: `1..=255`.
fn threshold(key: &str, v: Option<i64>, default: u8) -> Result<u8, SectionError> {
    let x = int(key, v, i64::from(default), 1, 255, "an integer in 1..=255")?;
    Ok(u8::try_from(x).unwrap_or(default))
}

/// An angle given in radians as `key` or in degrees as `key_deg` (never both).
pub fn angle(
    key: &str,
    rad: Option<f64>,
    deg: Option<f64>,
    default: f64,
) -> Result<f64, SectionError> {
    match (rad, deg) {
        (Some(_), Some(_)) => Err(SectionError::new(
            &format!("{key}_deg"),
            None,
            ScenarioErrorKind::Conflict,
            format!("give either `{key}` (radians) or `{key}_deg` (degrees), not both"),
        )),
        (Some(r), None) => Ok(r),
        (None, Some(d)) => Ok(d.to_radians()),
        (None, None) => Ok(default),
    }
}

/// `[controller]`, with the arrival distance `goal_tolerance` (a scenario's
/// `target.tolerance`, a robot configuration's `controller.goal_tolerance`).
pub fn controller(c: &ControllerSection, goal_tolerance: Option<f64>) -> ControllerParams {
    let d = ControllerParams::default();
    ControllerParams {
        k1: c.k1.unwrap_or(d.k1),
        k2: c.k2.unwrap_or(d.k2),
        v_max: c.v_max.unwrap_or(d.v_max),
        omega_max: c.omega_max.unwrap_or(d.omega_max),
        goal_tolerance: goal_tolerance.unwrap_or(d.goal_tolerance),
        obstacle_slowdown: c
            .slowdown_repulsion
            .map(|r| ObstacleSlowdown { repulsion_full: r })
            .or(d.obstacle_slowdown),
        turn_slowdown: c.turn_slowdown.unwrap_or(d.turn_slowdown),
        min_speed_fraction: c.min_speed_fraction.unwrap_or(d.min_speed_fraction),
        steer_filter_tau: c.steer_filter_tau.or(d.steer_filter_tau),
    }
}

/// `[vff]`.
pub fn vff(v: &VffSection) -> Result<VffParams, SectionError> {
    let d = VffParams::default();
    Ok(VffParams {
        fcr: v.fcr.unwrap_or(d.fcr),
        fct: v.fct.unwrap_or(d.fct),
        window: count("vff.window", v.window, d.window)?,
        force_source: match v.force_source {
            None => d.force_source,
            Some(ForceSourceName::Grid) => ForceSource::Grid,
            Some(ForceSourceName::Readings) => ForceSource::Readings,
            Some(ForceSourceName::Both) => ForceSource::Both,
        },
        min_distance: v.min_distance.unwrap_or(d.min_distance),
        goal_repulsion_distance: v.goal_repulsion_distance.or(d.goal_repulsion_distance),
    })
}

/// `[schedule]`: the scan schedule (its sensor timing from the section or the defaults; the
/// robot sets its own from the hardware) and the reading table. `directions` is the reading
/// table's default resolution; targeted readings default to the direction of travel when
/// `governed` (the safety governor on), else to the line to the target (the paper's).
pub fn schedule(
    q: &ScheduleSection,
    directions: usize,
    governed: bool,
) -> Result<(ScheduleConfig, ReadingConfig), SectionError> {
    let d = ScheduleConfig::default();
    let schedule = ScheduleConfig {
        full_every: u32::try_from(int(
            "schedule.full_every",
            q.full_every,
            i64::from(d.full_every),
            0,
            i64::from(u32::MAX),
            "an integer >= 1",
        )?)
        .unwrap_or(u32::MAX),
        full_step: angle(
            "schedule.full_step",
            q.full_step,
            q.full_step_deg,
            d.full_step,
        )?,
        targeted_count: count(
            "schedule.targeted_count",
            q.targeted_count,
            d.targeted_count,
        )?,
        targeted_span: angle(
            "schedule.targeted_span",
            q.targeted_span,
            q.targeted_span_deg,
            d.targeted_span,
        )?,
        ranging_time: q.ranging_time.unwrap_or(d.ranging_time),
        turret_steps_per_turn: q.turret_steps_per_turn.unwrap_or(d.turret_steps_per_turn),
        turret_step_rate: q.turret_step_rate.unwrap_or(d.turret_step_rate),
        settle_time: q.settle_time.unwrap_or(d.settle_time),
        targeted_center: match q.targeted_center {
            None if governed => TargetedCenter::Travel,
            None => TargetedCenter::Target,
            Some(TargetedCenterName::Target) => TargetedCenter::Target,
            Some(TargetedCenterName::Travel) => TargetedCenter::Travel,
        },
    };
    let rd = ReadingConfig::default();
    let readings = ReadingConfig {
        directions: count("schedule.directions", q.directions, directions)?,
        extrapolated_weight: q.extrapolated_weight.unwrap_or(rd.extrapolated_weight),
        max_age: q.max_age.or(rd.max_age),
    };
    Ok((schedule, readings))
}

/// Where the grid lies when `grid.origin`, `grid.width` and `grid.height` are not given: a
/// scenario's automatic grid, or [`GridConfig::default`]'s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridGeometry {
    /// Lower-left corner, m.
    pub origin: Vec2,
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
}

impl Default for GridGeometry {
    fn default() -> Self {
        let d = GridConfig::default();
        Self {
            origin: d.origin,
            width: d.width,
            height: d.height,
        }
    }
}

/// `[grid]` for a sensor of `kind` whose cone has `half_angle` (rad): the update rule
/// defaults to [`default_grid_update`] of the sensor, and gives way to the unweighted arc
/// when `grid.conical` asks for it. Not validated: the caller runs
/// [`GridConfig::validate`].
pub fn grid(
    g: &GridSection,
    kind: SensorKindName,
    half_angle: f64,
    geometry: GridGeometry,
) -> Result<GridConfig, SectionError> {
    let d = GridConfig::default();
    let conical = match (g.conical, g.conical_deg) {
        (Some(_), Some(_)) => {
            return Err(SectionError::new(
                "grid.conical_deg",
                None,
                ScenarioErrorKind::Conflict,
                "give either `conical` (true/false or radians) or `conical_deg`, not both"
                    .to_owned(),
            ));
        }
        (None, None) | (Some(ConicalSetting::Enabled(false)), None) => None,
        (Some(ConicalSetting::Enabled(true)), None) => Some(ConicalUpdate::default()),
        (Some(ConicalSetting::HalfAngle(h)), None) => Some(ConicalUpdate { half_angle: h }),
        (None, Some(deg)) => Some(ConicalUpdate {
            half_angle: deg.to_radians(),
        }),
    };
    let name = g.update.unwrap_or_else(|| default_grid_update(kind));
    let arc = g.conical.is_some() || g.conical_deg.is_some();
    if name != GridUpdateName::Axis && arc && g.update.is_some() {
        let arc = if g.conical_deg.is_some() {
            "grid.conical_deg"
        } else {
            "grid.conical"
        };
        return Err(SectionError::new(
            "grid.update",
            None,
            ScenarioErrorKind::Conflict,
            format!(
                "give either grid.update = \"{}\" or `{arc}` (the old unweighted arc), \
                 not both",
                name.name()
            ),
        ));
    }
    let update = match name {
        // A default of "cone" or "bayes" gives way to the arc the file asks for.
        _ if arc => GridUpdate::Axis,
        GridUpdateName::Axis => GridUpdate::Axis,
        GridUpdateName::Bayes => {
            let d = BayesUpdate::default();
            GridUpdate::Bayes(BayesUpdate {
                half_angle,
                p_detect: g.p_detect.unwrap_or(d.p_detect),
                p_false: g.p_false.unwrap_or(d.p_false),
                prior: g.prior.unwrap_or(d.prior),
                clear_range: g.clear_range.unwrap_or(d.clear_range),
                triangulation: match g.triangulate {
                    Some(true) => Some(Triangulation::default()),
                    _ => None,
                },
                ..d
            })
        }
        GridUpdateName::Cone => GridUpdate::Cone(ConeUpdate { half_angle }),
    };
    let bayes = matches!(update, GridUpdate::Bayes(_));
    let truth = g.source == Some(GridSourceName::Truth);
    for (key, given, applies) in [
        ("grid.p_detect", g.p_detect.is_some(), bayes),
        ("grid.p_false", g.p_false.is_some(), bayes),
        ("grid.prior", g.prior.is_some(), bayes),
        ("grid.clear_range", g.clear_range.is_some(), bayes),
        ("grid.triangulate", g.triangulate.is_some(), bayes),
        ("grid.occupied_cv", g.occupied_cv.is_some(), bayes || truth),
    ] {
        if given && !applies {
            let what = if key == "grid.occupied_cv" {
                "grid.update = \"bayes\" or grid.source = \"truth\""
            } else {
                "grid.update = \"bayes\""
            };
            return Err(SectionError::new(
                key,
                None,
                ScenarioErrorKind::Conflict,
                format!("{key} applies only with {what}"),
            ));
        }
    }
    let decay = if g.decay_amount.is_some() || g.decay_interval.is_some() {
        let (Some(_), Some(interval)) = (g.decay_amount, g.decay_interval) else {
            let missing = if g.decay_amount.is_none() {
                "grid.decay_amount"
            } else {
                "grid.decay_interval"
            };
            return Err(SectionError::new(
                missing,
                None,
                ScenarioErrorKind::Missing,
                "missing: decay needs both grid.decay_amount and grid.decay_interval".to_owned(),
            ));
        };
        Some(Decay {
            amount: byte("grid.decay_amount", g.decay_amount, 1)?,
            interval,
        })
    } else {
        None
    };
    Ok(GridConfig {
        cell_size: g.cell_size.unwrap_or(d.cell_size),
        width: count("grid.width", g.width, geometry.width)?,
        height: count("grid.height", g.height, geometry.height)?,
        origin: g.origin.map_or(geometry.origin, |o| Vec2::new(o[0], o[1])),
        cv_max: byte("grid.cv_max", g.cv_max, d.cv_max)?,
        increment: byte("grid.increment", g.increment, d.increment)?,
        decrement: byte("grid.decrement", g.decrement, d.decrement)?,
        conical,
        update,
        source: match g.source.unwrap_or(GridSourceName::Sensor) {
            GridSourceName::Sensor => GridSource::Sensor,
            GridSourceName::Truth => GridSource::Truth {
                half_angle: if kind == SensorKindName::Ideal {
                    0.0
                } else {
                    half_angle
                },
            },
        },
        occupied_cv: threshold("grid.occupied_cv", g.occupied_cv, d.occupied_cv)?,
        decay,
    })
}

/// `[safety]` for a robot of `radius` m: on by default unless `continuous` (the paper's
/// model has no governor); `free_range` is how far a reading shows free space unless the
/// section says (the acoustic sonars' diffuse range). Not validated.
pub fn safety(
    a: &SafetySection,
    radius: f64,
    continuous: bool,
    free_range: f64,
) -> Result<SafetyConfig, SectionError> {
    let d = SafetyConfig::default();
    Ok(SafetyConfig {
        enabled: a.enabled.unwrap_or(d.enabled && !continuous),
        deceleration: a.deceleration.unwrap_or(d.deceleration),
        margin: a.margin.unwrap_or(d.margin),
        reaction_time: a.reaction_time.unwrap_or(d.reaction_time),
        max_age: a.max_age.unwrap_or(d.max_age),
        obstacle_speed: a.obstacle_speed.unwrap_or(d.obstacle_speed),
        no_echo_range: a.no_echo_range.unwrap_or(d.no_echo_range),
        echo_margin: a.echo_margin.unwrap_or(d.echo_margin),
        free_range: a.free_range.unwrap_or(free_range),
        occupied_cv: threshold("safety.occupied_cv", a.occupied_cv, d.occupied_cv)?,
        robot_radius: radius,
    })
}

/// Whether the safety governor is on: the section's `enabled`, else on unless `continuous`.
pub fn governed(a: &SafetySection, continuous: bool) -> bool {
    a.enabled
        .unwrap_or(SafetyConfig::default().enabled && !continuous)
}

/// `[escape]` for a robot of `radius` m. Not validated.
pub fn escape(e: &EscapeSection, radius: f64) -> Result<EscapeConfig, SectionError> {
    let d = EscapeConfig::default();
    Ok(EscapeConfig {
        mode: match e.mode {
            None => d.mode,
            Some(EscapeModeName::Off) => EscapeMode::Off,
            Some(EscapeModeName::WallFollow) => EscapeMode::WallFollow,
        },
        window: e.window.unwrap_or(d.window),
        progress: e.progress.unwrap_or(d.progress),
        follow_distance: e.follow_distance.unwrap_or(d.follow_distance),
        sense_range: e.sense_range.unwrap_or(d.sense_range),
        line_tolerance: e.line_tolerance.unwrap_or(d.line_tolerance),
        leave_gain: e.leave_gain.unwrap_or(d.leave_gain),
        max_follow_time: e.max_follow_time.unwrap_or(d.max_follow_time),
        follow_speed: e.follow_speed.unwrap_or(d.follow_speed),
        occupied_cv: threshold("escape.occupied_cv", e.occupied_cv, d.occupied_cv)?,
        robot_radius: radius,
    })
}

/// `[vfh]` for a robot of `radius` m. Not validated.
pub fn vfh(h: &VfhSection, radius: f64) -> Result<VfhParams, SectionError> {
    let d = VfhParams::default();
    Ok(VfhParams {
        sector_width: angle(
            "vfh.sector_width",
            h.sector_width,
            h.sector_width_deg,
            d.sector_width,
        )?,
        window: count("vfh.window", h.window, d.window)?,
        safety_distance: h.safety_distance.unwrap_or(d.safety_distance),
        threshold_low: h.threshold_low.unwrap_or(d.threshold_low),
        threshold_high: h.threshold_high.unwrap_or(d.threshold_high),
        wide_sectors: count("vfh.wide_sectors", h.wide_sectors, d.wide_sectors)?,
        mu1: h.mu1.unwrap_or(d.mu1),
        mu2: h.mu2.unwrap_or(d.mu2),
        mu3: h.mu3.unwrap_or(d.mu3),
        speed_density: h.speed_density.unwrap_or(d.speed_density),
        robot_radius: radius,
    })
}

/// `[navigator]`: the method (VFF unless the section says VFH+).
pub fn method(n: &NavigatorSection) -> Method {
    match n.method {
        None | Some(MethodName::Vff) => Method::Vff,
        Some(MethodName::VfhPlus) => Method::VfhPlus,
    }
}

/// Check the shared sections of a robot configuration (TOML `text`, named `file` in errors)
/// against the schema, exactly as a scenario's are checked: unknown keys with a
/// did-you-mean, wrong types, unknown choice strings; and the keys that only a scenario
/// takes ([`only_in_scenarios`]) with what the robot uses instead. Other sections are left
/// to the caller. A syntax error is reported too.
///
/// ```
/// use vff_core::scenario::shared::check_robot_sections;
/// let e = check_robot_sections("[turret]\npins = [1, 2, 3, 4]\n[controller]\nk3 = 1\n", "r.toml")
///     .unwrap_err();
/// assert_eq!(e.to_string(), "r.toml:4:1: unknown key `controller.k3`; did you mean `k2`?");
/// let e = check_robot_sections("[grid]\nmargin = 2\n", "r.toml").unwrap_err();
/// assert_eq!(e.key, "grid.margin");
/// assert!(check_robot_sections("[controller]\ngoal_tolerance = 0.2\n", "r.toml").is_ok());
/// ```
pub fn check_robot_sections(text: &str, file: &str) -> Result<(), ScenarioError> {
    let lines = LineIndex::new(text);
    let tree = DeTable::parse(text).map_err(|e| {
        let (line, column) = match e.span() {
            Some(s) => {
                let (l, c) = lines.line_col(s.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        ScenarioError {
            file: file.to_owned(),
            line,
            column,
            key: String::new(),
            value: None,
            message: e.message().trim().to_owned(),
            kind: ScenarioErrorKind::Syntax,
        }
    })?;
    let mut checker = Checker {
        text,
        lines: LineIndex::new(text),
        file,
        locs: Vec::new(),
    };
    let mut sections: Vec<_> = tree
        .get_ref()
        .iter()
        .filter(|(k, _)| SHARED_SECTIONS.contains(&k.get_ref().as_ref()))
        .collect();
    sections.sort_by_key(|(k, _)| k.span().start);
    for (k, v) in sections {
        let name: &str = k.get_ref();
        let fields = super::keys::TOP
            .iter()
            .find(|f| f.key == name)
            .map(|f| f.ty)
            .unwrap_or(super::keys::Ty::Table(&[]));
        // A key the robot does not take is said so before its value's type is judged.
        if let DeValue::Table(t) = v.get_ref() {
            let mut written: Vec<_> = t.iter().collect();
            written.sort_by_key(|(k, _)| k.span().start);
            for (key, _) in written {
                let path = format!("{name}.{}", key.get_ref());
                if let Some((_, why)) = SCENARIO_ONLY.iter().find(|(k, _)| *k == path) {
                    let (line, column) = checker.lines.line_col(key.span().start);
                    return Err(ScenarioError {
                        file: file.to_owned(),
                        line: Some(line),
                        column: Some(column),
                        key: path,
                        value: None,
                        message: format!("not a robot configuration key: {why}"),
                        kind: ScenarioErrorKind::Conflict,
                    });
                }
            }
        }
        checker.value(name, v, fields)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_sections_are_checked_like_a_scenario_and_other_sections_are_left_alone() {
        // A robot-only section, and a robot-only key of a shared section.
        assert!(
            check_robot_sections(
                "[srf08]\nbus = \"/dev/i2c-1\"\n[controller]\ngoal_tolerance = 0.2\nk1 = 1\n",
                "r.toml"
            )
            .is_ok()
        );
        let e = check_robot_sections("[vff]\nforce_source = \"grids\"\n", "r.toml").unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("vff.force_source", Some(2)));
        assert!(e.message.contains("did you mean \"grid\""), "{e}");
        let e = check_robot_sections("[vfh]\nwindow = 2.5\n", "r.toml").unwrap_err();
        assert_eq!(e.kind, ScenarioErrorKind::WrongType);
        for (key, _) in only_in_scenarios() {
            let (section, k) = key.split_once('.').unwrap();
            let e = check_robot_sections(&format!("[{section}]\n{k} = 1\n"), "r.toml").unwrap_err();
            assert_eq!(
                (e.key.as_str(), e.kind.clone()),
                (*key, ScenarioErrorKind::Conflict)
            );
            assert!(e.message.contains("not a robot configuration key"), "{e}");
        }
        let e = check_robot_sections("[grid\n", "r.toml").unwrap_err();
        assert_eq!(e.kind, ScenarioErrorKind::Syntax);
    }

    #[test]
    fn the_keys_one_file_alone_takes_are_keys_of_the_schema() {
        for (key, _) in only_in_scenarios().iter().chain(only_in_robot_configs()) {
            let (section, k) = key.split_once('.').unwrap();
            assert!(SHARED_SECTIONS.contains(&section), "{key}");
            let Some(super::super::keys::Ty::Table(fields)) = super::super::keys::TOP
                .iter()
                .find(|f| f.key == section)
                .map(|f| f.ty)
            else {
                panic!("{section} is not a table of the schema");
            };
            assert!(fields.iter().any(|f| f.key == k), "{key}");
        }
    }

    #[test]
    fn integer_keys_name_their_range_and_the_value_used() {
        let v = VffSection {
            window: Some(0),
            ..VffSection::default()
        };
        let e = vff(&v).unwrap_err();
        assert_eq!(e.key, "vff.window");
        assert_eq!(e.value.as_deref(), Some("0"));
        assert!(e.message.contains("1..=4294967295"), "{e:?}");
        let a = SafetySection {
            occupied_cv: Some(0),
            ..SafetySection::default()
        };
        let e = safety(&a, 0.2, false, 1.5).unwrap_err();
        assert!(e.message.contains("1..=255"), "{e:?}");
    }

    #[test]
    fn the_schedule_aims_where_the_robot_drives_only_when_governed() {
        let q = ScheduleSection::default();
        assert_eq!(
            schedule(&q, 10, true).unwrap().0.targeted_center,
            TargetedCenter::Travel
        );
        assert_eq!(
            schedule(&q, 10, false).unwrap().0.targeted_center,
            TargetedCenter::Target
        );
        assert!(!governed(&SafetySection::default(), true));
        assert!(governed(&SafetySection::default(), false));
    }
}
