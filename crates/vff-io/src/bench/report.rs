//! The files and text of a benchmark: `runs.csv`, `summary.csv`, the JSON summary and the
//! table printed on the terminal.

use serde_json::{Map, Value, json};

use super::stats::Rate;
use super::{Row, Summary};

/// The columns of `runs.csv`, in order (new columns go at the end, so that readers of the
/// older files keep working).
pub const RUN_COLUMNS: [&str; 22] = [
    "suite",
    "world",
    "configuration",
    "seed",
    "outcome",
    "expected",
    "time",
    "time_to_goal",
    "path_length",
    "reference_length",
    "path_ratio",
    "min_clearance",
    "zigzag_index",
    "score",
    "score_vmax",
    "v_max",
    "readings_per_second",
    "final_distance",
    "error",
    "map_precision",
    "map_recall",
    "false_blocking",
];

/// The summary's means, `summary.csv`'s and the JSON's names, in order.
pub const SUMMARY_MEANS: [&str; 7] = [
    "mean_score",
    "mean_score_vmax",
    "median_time_to_goal",
    "mean_readings_per_second",
    "mean_map_precision",
    "mean_map_recall",
    "mean_false_blocking",
];

/// The values of [`SUMMARY_MEANS`] for `s`, in order.
fn summary_means(s: &Summary) -> [f64; 7] {
    [
        s.mean_score,
        s.mean_score_vmax,
        s.median_time_to_goal,
        s.mean_readings_per_second,
        s.mean_map_precision,
        s.mean_map_recall,
        s.mean_false_blocking,
    ]
}

/// The outcome rates of a summary, by name, in the order of the tables.
pub const OUTCOMES: [&str; 4] = ["reached", "collided", "timeout", "stuck"];

/// The published reference on BARN: ROS move_base's DWA with a 2D lidar (the BARN
/// Challenge's baseline), success rate.
pub const BARN_DWA_SUCCESS: (f64, f64) = (0.85, 0.88);

/// A CSV field: quoted when it holds a comma, a quote or a line break.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

/// A number for CSV: empty when not finite, else the shortest text that reads back exactly.
fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        String::new()
    }
}

/// `runs.csv`: a header and one line per row.
pub fn runs_csv(rows: &[Row]) -> String {
    let mut out = RUN_COLUMNS.join(",");
    out.push('\n');
    for r in rows {
        let cells = [
            field(r.suite),
            field(&r.world),
            field(&r.configuration),
            r.seed.to_string(),
            r.outcome.to_owned(),
            r.expected.unwrap_or("").to_owned(),
            num(r.time),
            num(r.time_to_goal),
            num(r.path_length),
            num(r.reference_length),
            num(r.path_ratio),
            num(r.min_clearance),
            num(r.zigzag_index),
            num(r.score),
            num(r.score_vmax),
            num(r.v_max),
            num(r.readings_per_second),
            num(r.final_distance),
            field(r.error.as_deref().unwrap_or("")),
            num(r.map_precision),
            num(r.map_recall),
            num(r.false_blocking),
        ];
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

fn rate_of<'a>(s: &'a Summary, name: &str) -> &'a Rate {
    match name {
        "reached" => &s.reached,
        "collided" => &s.collided,
        "timeout" => &s.timeout,
        _ => &s.stuck,
    }
}

/// `summary.csv`: one line per suite and configuration; each rate with its 95 % interval
/// (`_low`, `_high`).
pub fn summary_csv(summaries: &[Summary]) -> String {
    let mut head = vec!["suite".to_owned(), "configuration".to_owned()];
    head.push("runs".to_owned());
    head.push("errors".to_owned());
    for o in OUTCOMES.iter().chain(&["as_expected"]) {
        head.push((*o).to_owned());
        head.push(format!("{o}_low"));
        head.push(format!("{o}_high"));
    }
    for h in SUMMARY_MEANS {
        head.push(h.to_owned());
    }
    let mut out = head.join(",");
    out.push('\n');
    for s in summaries {
        let mut cells = vec![
            field(s.suite),
            field(&s.configuration),
            s.runs.to_string(),
            s.errors.to_string(),
        ];
        for o in OUTCOMES {
            let r = rate_of(s, o);
            cells.extend([num(r.rate), num(r.low), num(r.high)]);
        }
        match &s.as_expected {
            Some(r) => cells.extend([num(r.rate), num(r.low), num(r.high)]),
            None => cells.extend([String::new(), String::new(), String::new()]),
        }
        cells.extend(summary_means(s).map(num));
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

fn json_num(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

fn rate_json(r: &Rate) -> Value {
    json!({
        "count": r.count,
        "rate": json_num(r.rate),
        "low": json_num(r.low),
        "high": json_num(r.high),
    })
}

/// The summary as one JSON document: `{"summaries": [...], "runs": n, "unfinished": k}`.
pub fn summary_json(summaries: &[Summary], runs: usize, unfinished: usize) -> String {
    let list: Vec<Value> = summaries
        .iter()
        .map(|s| {
            let mut m = Map::new();
            let _ = m.insert("suite".into(), json!(s.suite));
            let _ = m.insert("configuration".into(), json!(s.configuration));
            let _ = m.insert("runs".into(), json!(s.runs));
            let _ = m.insert("errors".into(), json!(s.errors));
            for o in OUTCOMES {
                let _ = m.insert(o.into(), rate_json(rate_of(s, o)));
            }
            let _ = m.insert(
                "as_expected".into(),
                s.as_expected.as_ref().map_or(Value::Null, rate_json),
            );
            for (name, x) in SUMMARY_MEANS.iter().zip(summary_means(s)) {
                let _ = m.insert((*name).into(), json_num(x));
            }
            Value::Object(m)
        })
        .collect();
    json!({ "summaries": list, "runs": runs, "unfinished": unfinished }).to_string()
}

/// `0.29 [0.22, 0.37]`.
pub fn rate_text(r: &Rate) -> String {
    if r.runs == 0 {
        return "–".to_owned();
    }
    format!("{:.2} [{:.2}, {:.2}]", r.rate, r.low, r.high)
}

/// The table printed by `vff bench`: one line per suite and configuration.
pub fn summary_table(summaries: &[Summary]) -> String {
    let mut lines = vec![vec![
        "suite".to_owned(),
        "configuration".to_owned(),
        "runs".to_owned(),
        "reached".to_owned(),
        "collided".to_owned(),
        "timeout".to_owned(),
        "stuck".to_owned(),
        "score".to_owned(),
        "score_vmax".to_owned(),
        "t_goal (s)".to_owned(),
        "map P/R".to_owned(),
        "false blocking".to_owned(),
        "as expected".to_owned(),
    ]];
    for s in summaries {
        let runs = if s.errors > 0 {
            format!("{} (+{} errors)", s.runs, s.errors)
        } else {
            s.runs.to_string()
        };
        let t = if s.median_time_to_goal.is_finite() {
            format!("{:.1}", s.median_time_to_goal)
        } else {
            "–".to_owned()
        };
        let score = |x: f64| {
            if x.is_finite() {
                format!("{x:.3}")
            } else {
                "–".to_owned()
            }
        };
        let two = |x: f64| {
            if x.is_finite() {
                format!("{x:.2}")
            } else {
                "–".to_owned()
            }
        };
        lines.push(vec![
            s.suite.to_owned(),
            s.configuration.clone(),
            runs,
            rate_text(&s.reached),
            rate_text(&s.collided),
            rate_text(&s.timeout),
            rate_text(&s.stuck),
            score(s.mean_score),
            score(s.mean_score_vmax),
            t,
            format!("{}/{}", two(s.mean_map_precision), two(s.mean_map_recall)),
            score(s.mean_false_blocking),
            s.as_expected
                .as_ref()
                .map_or_else(String::new, |r| format!("{}/{}", r.count, r.runs)),
        ]);
    }
    let cols = lines[0].len();
    let width: Vec<usize> = (0..cols)
        .map(|c| {
            lines
                .iter()
                .map(|l| l[c].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for l in &lines {
        let mut line = String::new();
        for (c, cell) in l.iter().enumerate() {
            let pad = width[c] - cell.chars().count();
            // Text columns left, numbers right.
            if c < 2 {
                line.push_str(cell);
                line.push_str(&" ".repeat(pad));
            } else {
                line.push_str(&" ".repeat(pad));
                line.push_str(cell);
            }
            line.push_str("  ");
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    if summaries.iter().any(|s| s.suite == "barn") {
        out.push_str(&format!(
            "Rates with 95 % Wilson intervals. BARN reference: ROS move_base DWA with a 2D lidar \
             reaches {:.2}-{:.2}.\n",
            BARN_DWA_SUCCESS.0, BARN_DWA_SUCCESS.1
        ));
    } else {
        out.push_str("Rates with 95 % Wilson intervals.\n");
    }
    out.push_str(
        "Map P/R: the final map's precision and recall over the area the sensor covered; false \
         blocking: the share of the reference corridor near the robot marked occupied (means \
         over the runs that have them).\n",
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::summary;

    fn row(world: &str, outcome: &'static str, t: f64) -> Row {
        Row {
            suite: "barn",
            world: world.to_owned(),
            configuration: "sensor.kind=ring".to_owned(),
            seed: 0,
            outcome,
            expected: None,
            time: t,
            time_to_goal: if outcome == "reached" { t } else { f64::NAN },
            path_length: 10.0,
            reference_length: 12.0,
            path_ratio: 1.2,
            min_clearance: 0.1,
            zigzag_index: 0.5,
            score: 0.1,
            score_vmax: 0.4,
            v_max: 0.3,
            readings_per_second: 180.0,
            final_distance: 0.5,
            error: None,
            map_precision: 0.75,
            map_recall: 0.5,
            false_blocking: 0.02,
            path: Vec::new(),
            map: None,
        }
    }

    #[test]
    fn runs_csv_quotes_what_needs_quoting_and_leaves_nan_empty() {
        let mut r = row("0", "collided", 12.5);
        r.configuration = "robot.start=[0,0,0]".to_owned();
        r.error = Some("said \"no\"".to_owned());
        r.false_blocking = f64::NAN;
        let csv = runs_csv(&[r]);
        let mut lines = csv.lines();
        assert_eq!(lines.next().unwrap(), RUN_COLUMNS.join(","));
        let l = lines.next().unwrap();
        assert!(
            l.starts_with("barn,0,\"robot.start=[0,0,0]\",0,collided,,12.5,,10,"),
            "{l}"
        );
        // The map's figures come after the error (appended columns), NaN left empty.
        assert!(l.ends_with(",\"said \"\"no\"\"\",0.75,0.5,"), "{l}");
    }

    #[test]
    fn the_summary_counts_rates_and_prints_them() {
        let mut rows = [
            row("0", "reached", 40.0),
            row("2", "reached", 50.0),
            row("4", "collided", 3.0),
            row("6", "stuck", 100.0),
        ];
        // The map's means are over the runs that have a value.
        rows[2].map_precision = f64::NAN;
        rows[3].map_precision = 0.25;
        rows[3].false_blocking = f64::NAN;
        let s = summary(&rows);
        assert_eq!(s[0].mean_map_precision, (0.75 + 0.75 + 0.25) / 3.0);
        assert_eq!(s[0].mean_false_blocking, 0.02);
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].runs, 4);
        assert_eq!(s[0].reached.count, 2);
        assert_eq!(s[0].median_time_to_goal, 45.0);
        let table = summary_table(&s);
        assert!(table.contains("0.50 [0.15, 0.85]"), "{table}");
        assert!(table.contains("DWA"), "{table}");
        assert!(
            table.contains("0.58/0.50") && table.contains("0.020"),
            "{table}"
        );
        let csv = summary_csv(&s);
        assert_eq!(csv.lines().count(), 2);
        let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        assert_eq!(
            head[head.len() - 3..],
            [
                "mean_map_precision",
                "mean_map_recall",
                "mean_false_blocking"
            ]
        );
        let v: Value = serde_json::from_str(&summary_json(&s, 4, 0)).unwrap();
        assert_eq!(v["summaries"][0]["mean_false_blocking"], 0.02);
        assert_eq!(v["summaries"][0]["reached"]["count"], 2);
        assert_eq!(v["summaries"][0]["as_expected"], Value::Null);
    }
}
