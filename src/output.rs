//! The text outputs of a run: trajectory and readings CSV, the JSON summary, the table.
//!
//! # CSV files
//! Comma-separated, one header line, `\n` line ends, numbers in Rust's shortest round-trip
//! decimal form (`inf` for an infinite clearance in an empty world, `NaN` never occurs in
//! the columns written):
//! - `<name>.csv`, one row per control update: `t,x,y,theta,v,omega,clearance` — time (s),
//!   position (m), heading (rad, in (-pi, pi]), commanded speed (m/s) and turn rate (rad/s)
//!   from that sample on, clearance of the robot's disc to the nearest obstacle (m).
//! - `<name>-readings.csv`, one row per range reading: `t,angle,bearing,range,x,y,theta` —
//!   time (s), sensor angle in the robot frame (rad), world bearing of the beam (rad), range
//!   (m; empty for no echo), the robot's pose when it was taken (m, m, rad).
//!
//! # JSON
//! `--json` prints one object per run on one line (JSON Lines): see [`run_json`].
//!
//! # Run logs
//! `vff inspect` prints a log's summary: see [`inspect_text`].

use core::fmt::Write as _;

use serde_json::{Value, json};
use vff_core::metrics::{Metrics, Outcome, Sample};
use vff_core::sim::{ReadingRecord, RunResult};
use vff_io::record::{LOG_FORMAT, LogSummary, METADATA_NAME};

/// The header of the trajectory CSV.
pub const TRAJECTORY_HEADER: &str = "t,x,y,theta,v,omega,clearance";
/// The header of the readings CSV.
pub const READINGS_HEADER: &str = "t,angle,bearing,range,x,y,theta";

/// The trajectory samples as CSV text (header included).
pub fn trajectory_csv(samples: &[Sample]) -> String {
    let mut s = String::with_capacity(64 * (samples.len() + 1));
    s.push_str(TRAJECTORY_HEADER);
    s.push('\n');
    for p in samples {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{}",
            p.t, p.x, p.y, p.theta, p.v, p.omega, p.clearance
        );
    }
    s
}

/// The readings as CSV text (header included); no echo leaves `range` empty.
pub fn readings_csv(readings: &[ReadingRecord]) -> String {
    let mut s = String::with_capacity(64 * (readings.len() + 1));
    s.push_str(READINGS_HEADER);
    s.push('\n');
    for r in readings {
        let range = r.range.map(|d| d.to_string()).unwrap_or_default();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{}",
            r.t, r.angle, r.bearing, range, r.pose.x, r.pose.y, r.pose.theta
        );
    }
    s
}

/// The unit of a metric (by its [`Metrics::fields`] name), for the table.
pub fn metric_unit(name: &str) -> &'static str {
    match name {
        "time_to_goal" | "duration" => "s",
        "path_length"
        | "straight_line"
        | "min_clearance"
        | "mean_clearance"
        | "max_distance_after_arrival"
        | "final_distance" => "m",
        "total_turning" => "rad",
        "zigzag_index" => "1/m",
        "readings_per_second" => "1/s",
        "mean_speed" => "m/s",
        _ => "",
    }
}

/// Where the outcome was decided: the robot's centre at a collision or when declared stuck.
pub fn outcome_position(outcome: &Outcome) -> Option<(f64, f64)> {
    match outcome {
        Outcome::Collided { position, .. } | Outcome::Stuck { position, .. } => {
            Some((position.x, position.y))
        }
        Outcome::Reached { .. } | Outcome::Timeout { .. } => None,
    }
}

/// One line saying how a run ended, e.g. `reached at t = 7.950 s` or
/// `collided at t = 3.100 s at (1.200, 0.400)`.
pub fn outcome_sentence(outcome: &Outcome) -> String {
    let mut s = format!("{} at t = {:.3} s", outcome.name(), outcome.time());
    if let Some((x, y)) = outcome_position(outcome) {
        let _ = write!(s, " at ({x:.3}, {y:.3})");
    }
    s
}

fn number(x: f64) -> Value {
    // Non-finite numbers have no JSON form: null.
    Value::from(x)
}

/// A JSON object written in the order its members are added (scripts and people reading
/// the output see the metrics in [`Metrics::fields`] order).
#[derive(Debug, Default)]
struct OrderedObject {
    text: String,
}

impl OrderedObject {
    fn member(&mut self, key: &str, value: &str) -> &mut Self {
        self.text.push(if self.text.is_empty() { '{' } else { ',' });
        self.text.push_str(&Value::from(key).to_string());
        self.text.push(':');
        self.text.push_str(value);
        self
    }

    fn value(&mut self, key: &str, value: Value) -> &mut Self {
        self.member(key, &value.to_string())
    }

    fn finish(&mut self) -> String {
        if self.text.is_empty() {
            self.text.push('{');
        }
        self.text.push('}');
        core::mem::take(&mut self.text)
    }
}

/// The metrics as a JSON object keyed by name, in [`Metrics::fields`] order (NaN and
/// infinities as `null`).
pub fn metrics_json(metrics: &Metrics) -> String {
    let mut o = OrderedObject::default();
    for (name, value) in metrics.fields() {
        let _ = o.value(name, number(value));
    }
    o.finish()
}

/// The files written for a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputFiles {
    /// The trajectory CSV.
    pub trajectory: String,
    /// The readings CSV.
    pub readings: String,
    /// The SVG picture.
    pub svg: String,
    /// The MCAP run log, when the run was recorded.
    pub log: Option<String>,
}

/// One run's summary as one line of JSON, members in this order:
///
/// ```text
/// {"scenario": "paper-fig2b", "source": "--builtin paper-fig2b",
///  "outcome": "reached", "outcome_time": 12.45, "outcome_position": null,
///  "metrics": {"time_to_goal": 12.45, ..., "mean_speed": 0.25},
///  "stats": {"nfev": 1168, "naccept": 292, "nreject": 0},
///  "samples": 290, "readings": 3480,
///  "files": {"trajectory": "out/paper-fig2b.csv", "readings": "...", "svg": "...",
///            "log": "out/run.mcap"}}
/// ```
///
/// `outcome_time` is when the outcome was decided (the arrival time for `reached`), s;
/// `outcome_position` is `[x, y]` (m) for `collided` and `stuck`, else `null`; the metrics
/// are those of [`Metrics::fields`] with NaN (e.g. `time_to_goal` of a run that did not
/// arrive) as `null`; `files.log` is the MCAP run log, `null` when the run was not recorded.
pub fn run_json(name: &str, source: &str, result: &RunResult, files: &OutputFiles) -> String {
    let position = outcome_position(&result.outcome)
        .map_or(Value::Null, |(x, y)| json!([number(x), number(y)]));
    let stats = OrderedObject::default()
        .value("nfev", result.stats.nfev.into())
        .value("naccept", result.stats.naccept.into())
        .value("nreject", result.stats.nreject.into())
        .finish();
    let file_obj = OrderedObject::default()
        .value("trajectory", files.trajectory.as_str().into())
        .value("readings", files.readings.as_str().into())
        .value("svg", files.svg.as_str().into())
        .value("log", files.log.as_deref().map_or(Value::Null, Value::from))
        .finish();
    OrderedObject::default()
        .value("scenario", name.into())
        .value("source", source.into())
        .value("outcome", result.outcome.name().into())
        .value("outcome_time", number(result.outcome.time()))
        .value("outcome_position", position)
        .member("metrics", &metrics_json(&result.metrics))
        .member("stats", &stats)
        .value("samples", result.samples.len().into())
        .value("readings", result.readings.len().into())
        .member("files", &file_obj)
        .finish()
}

fn format_value(name: &str, v: f64) -> String {
    if v.is_nan() {
        "-".to_owned()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.to_owned()
    } else if matches!(name, "readings" | "turn_reversals") {
        format!("{v:.0}")
    } else {
        // No "-0.0000" for a value that rounds to zero.
        let v = if v.abs() < 5e-5 { 0.0 } else { v };
        format!("{v:.4}")
    }
}

/// The human-readable report of one run: the outcome line, an aligned table of the metrics
/// with their units (`-` for a metric that does not apply, such as `time_to_goal` of a run
/// that did not arrive), the integrator statistics and the files written.
pub fn run_table(name: &str, source: &str, result: &RunResult, files: &OutputFiles) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{name}: {}  ({source})",
        outcome_sentence(&result.outcome)
    );
    let fields = result.metrics.fields();
    let width = fields.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
    for (n, v) in fields {
        let value = format_value(n, v);
        let unit = metric_unit(n);
        let line = format!("  {n:<width$}  {value:>12}  {unit}");
        let _ = writeln!(s, "{}", line.trim_end());
    }
    let st = &result.stats;
    let _ = writeln!(
        s,
        "  {:<width$}  nfev {}, naccept {}, nreject {}",
        "integrator", st.nfev, st.naccept, st.nreject
    );
    let _ = write!(
        s,
        "  {:<width$}  {}, {}, {}",
        "files", files.trajectory, files.readings, files.svg
    );
    if let Some(log) = &files.log {
        let _ = write!(s, ", {log}");
    }
    s.push('\n');
    s
}

/// Lines of the scenario `vff inspect` shows without `--scenario`.
pub const INSPECT_SCENARIO_LINES: usize = 12;

/// The report of `vff inspect` on the log at `path`:
///
/// ```text
/// out/run.mcap: complete log, 650 messages over 10.600 s (t = 0.000 to 10.600 s)
///   topic        schema                    messages
///   /events      foxglove.Log                     2
///   ...
/// run: vff-core 0.1.0, sensor ideal, sim sampled
/// log format: vff-run-log/2, messages protobuf
/// scenario (first 12 of 95 lines; `vff inspect out/run.mcap --scenario` prints it all):
///   name = "paper-fig2b"
///   ...
/// ```
///
/// An incomplete log (no summary section: the run was killed or the file cut) says so;
/// its counts cover the chunks that were completed.
pub fn inspect_text(path: &str, log: &LogSummary) -> String {
    let mut s = String::new();
    let state = if log.complete {
        "complete log"
    } else {
        "INCOMPLETE log (no summary section: cut short; read up to its last complete chunk)"
    };
    let _ = write!(
        s,
        "{path}: {state}, {} messages over {:.3} s",
        log.message_count,
        log.duration()
    );
    if let (Some(a), Some(b)) = (log.start_ns, log.end_ns) {
        let _ = write!(
            s,
            " (t = {:.3} to {:.3} s)",
            a as f64 * 1e-9,
            b as f64 * 1e-9
        );
    }
    s.push('\n');
    let tw = log
        .topics
        .iter()
        .map(|t| t.topic.len())
        .chain([5])
        .max()
        .unwrap_or(5);
    let sw = log
        .topics
        .iter()
        .map(|t| t.schema_name.len())
        .chain([6])
        .max()
        .unwrap_or(6);
    let _ = writeln!(
        s,
        "  {:<tw$}  {:<sw$}  {:>8}",
        "topic", "schema", "messages"
    );
    for t in &log.topics {
        let _ = writeln!(
            s,
            "  {:<tw$}  {:<sw$}  {:>8}",
            t.topic, t.schema_name, t.message_count
        );
    }
    if let Some(meta) = log.metadata(METADATA_NAME) {
        let get = |k: &str| meta.get(k).map_or("?", String::as_str);
        let _ = writeln!(
            s,
            "run: vff-core {}, sensor {}, sim {}",
            get("vff_core_version"),
            get("sensor.kind"),
            get("sim.mode")
        );
        let format = get("log_format");
        let encoding = log
            .topics
            .first()
            .map_or("?", |t| t.message_encoding.as_str());
        let _ = write!(s, "log format: {format}, messages {encoding}");
        if format != LOG_FORMAT {
            let _ = write!(
                s,
                " (written by an earlier vff; this one writes {LOG_FORMAT})"
            );
        }
        s.push('\n');
    }
    match log.scenario() {
        Some(text) => {
            let lines: Vec<&str> = text.lines().collect();
            let shown = lines.len().min(INSPECT_SCENARIO_LINES);
            if shown < lines.len() {
                let _ = writeln!(
                    s,
                    "scenario (first {shown} of {} lines; `vff inspect {path} --scenario` prints it all):",
                    lines.len()
                );
            } else {
                let _ = writeln!(s, "scenario:");
            }
            for l in lines.iter().take(shown) {
                let _ = writeln!(s, "  {l}");
            }
        }
        None => s.push_str("scenario: not recorded in this log\n"),
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use vff_core::Vec2;

    fn sample(t: f64) -> Sample {
        Sample {
            t,
            x: 0.5,
            y: -0.25,
            theta: 0.1,
            v: 0.3,
            omega: -0.2,
            clearance: f64::INFINITY,
        }
    }

    #[test]
    fn trajectory_csv_has_header_and_round_trip_numbers() {
        let csv = trajectory_csv(&[sample(0.0), sample(0.05)]);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], TRAJECTORY_HEADER);
        assert_eq!(lines[1], "0,0.5,-0.25,0.1,0.3,-0.2,inf");
        let t: f64 = lines[2].split(',').next().unwrap().parse().unwrap();
        assert_eq!(t, 0.05);
        assert_eq!(lines.len(), 3);
    }

    #[test]
    fn readings_csv_leaves_range_empty_without_echo() {
        let r = ReadingRecord {
            t: 0.065,
            angle: 0.0,
            bearing: 1.5,
            range: None,
            pose: vff_core::Pose2::new(1.0, 2.0, 0.5),
        };
        let hit = ReadingRecord {
            range: Some(0.75),
            ..r
        };
        let csv = readings_csv(&[r, hit]);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], READINGS_HEADER);
        assert_eq!(lines[1], "0.065,0,1.5,,1,2,0.5");
        assert_eq!(lines[2], "0.065,0,1.5,0.75,1,2,0.5");
    }

    #[test]
    fn metrics_json_turns_nan_into_null() {
        let m = Metrics {
            time_to_goal: f64::NAN,
            path_length: 2.5,
            ..Metrics::default()
        };
        let text = metrics_json(&m);
        let j: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(j["time_to_goal"], Value::Null);
        assert_eq!(j["path_length"], json!(2.5));
        assert_eq!(j.as_object().map(|o| o.len()), Some(m.fields().len()));
    }

    #[test]
    fn metrics_json_keeps_the_fields_order() {
        let text = metrics_json(&Metrics::default());
        let first = Metrics::default().fields()[0].0;
        assert!(text.starts_with(&format!("{{\"{first}\":")), "{text}");
        let positions: Vec<usize> = Metrics::default()
            .fields()
            .iter()
            .map(|(n, _)| text.find(&format!("\"{n}\":")).unwrap())
            .collect();
        assert!(positions.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn ordered_object_escapes_keys_and_handles_empty() {
        let text = OrderedObject::default().value("a\"b", json!(1)).finish();
        assert_eq!(text, "{\"a\\\"b\":1}");
        assert_eq!(OrderedObject::default().finish(), "{}");
    }

    #[test]
    fn collision_sentence_gives_time_and_place() {
        let o = Outcome::Collided {
            time: 3.1,
            position: Vec2::new(1.2, 0.4),
        };
        assert_eq!(
            outcome_sentence(&o),
            "collided at t = 3.100 s at (1.200, 0.400)"
        );
        assert_eq!(outcome_position(&o), Some((1.2, 0.4)));
        assert_eq!(
            outcome_sentence(&Outcome::Reached { time: 7.95 }),
            "reached at t = 7.950 s"
        );
    }

    #[test]
    fn every_metric_with_a_dimension_has_a_unit() {
        for (name, _) in Metrics::default().fields() {
            let dimensionless = matches!(
                name,
                "path_ratio" | "turn_reversals" | "readings" | "sensing_fraction"
            );
            assert_eq!(metric_unit(name).is_empty(), dimensionless, "{name}");
        }
    }

    #[test]
    fn table_values_show_nan_as_dash_and_counts_without_decimals() {
        assert_eq!(format_value("time_to_goal", f64::NAN), "-");
        assert_eq!(format_value("readings", 240.0), "240");
        assert_eq!(format_value("min_clearance", f64::INFINITY), "inf");
        assert_eq!(format_value("path_ratio", 1.23456), "1.2346");
        assert_eq!(format_value("min_clearance", -1e-9), "0.0000");
    }
}
