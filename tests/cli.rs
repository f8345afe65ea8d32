//! Integration tests of the `vff` binary: commands, output files, exit codes, ROS maps.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// The TurtleBot3 world map, shipped in the repository's `data/` folder.
const TB3_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/maps/turtlebot3_world");

fn vff(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vff"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the vff binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn code(o: &Output) -> i32 {
    o.status.code().expect("exited normally")
}

/// The JSON objects printed by `--json`, one per line.
fn json_lines(o: &Output) -> Vec<Value> {
    stdout(o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad JSON {l}: {e}")))
        .collect()
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p
}

/// A scenario with a wall across the direct line and no repulsion: it collides.
const WALL_NO_REPULSION: &str = r#"
name = "wall"
[robot]
start = [0.0, 0.0, 0.0]
[target]
position = [2.0, 0.0]
[vff]
fcr = 0
[sensor]
kind = "ideal"
[sim]
t_max = 30
[safety]
enabled = false
[[world.obstacles]]
kind = "segment"
from = [1.0, -1.0]
to = [1.0, 1.0]
"#;

#[test]
fn list_shows_the_builtins_with_descriptions() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(dir.path(), &["list"]);
    assert_eq!(code(&o), 0);
    let text = stdout(&o);
    let line = text
        .lines()
        .find(|l| l.starts_with("paper-fig2b "))
        .unwrap_or_else(|| panic!("no paper-fig2b in:\n{text}"));
    assert!(line.contains("k1 = 7"), "{line}");
    assert!(text.lines().any(|l| l.starts_with("u-trap ")));
}

#[test]
fn the_quadrants_group_runs_all_four_quadrant_scenarios() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(dir.path(), &["list"]);
    assert!(
        stdout(&o)
            .lines()
            .any(|l| l.starts_with("quadrants ") && l.contains("quadrant-sw"))
    );
    let o = vff(
        dir.path(),
        &["run", "--builtin", "quadrants", "--json", "--out", "q"],
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let names: Vec<String> = stdout(&o)
        .lines()
        .map(|l| {
            let v: Value = serde_json::from_str(l).unwrap();
            assert_eq!(v["outcome"], "reached", "{l}");
            v["scenario"].as_str().unwrap().to_owned()
        })
        .collect();
    assert_eq!(
        names,
        ["quadrant-ne", "quadrant-nw", "quadrant-sw", "quadrant-se"]
    );
}

#[test]
fn run_builtin_fig1_as_json_reaches_and_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("res");
    let o = vff(
        dir.path(),
        &["run", "--builtin", "paper-fig1", "--out", "res", "--json"],
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let runs = json_lines(&o);
    assert_eq!(runs.len(), 1);
    assert_eq!(runs[0]["outcome"], "reached");

    let csv = fs::read_to_string(out.join("paper-fig1.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,x,y,theta,v,omega,clearance"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|f| f.parse::<f64>().unwrap()).collect())
        .collect();
    assert!(rows.len() > 10);
    assert!(rows.iter().all(|r| r.len() == 7));
    assert_eq!(rows[0][0], 0.0, "first row at t = 0");
    assert!(rows.windows(2).all(|w| w[1][0] > w[0][0]), "time increases");

    let readings = fs::read_to_string(out.join("paper-fig1-readings.csv")).unwrap();
    assert!(readings.starts_with("t,angle,bearing,range,x,y,theta\n"));

    let svg = fs::read_to_string(out.join("paper-fig1.svg")).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..40.min(svg.len())]);
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("<polyline") || svg.contains("<path"));
    assert_eq!(svg.matches("<text").count(), svg.matches("</text>").count());
}

#[test]
fn run_without_arguments_runs_paper_fig2b_into_out() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(dir.path(), &["run"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    for f in [
        "paper-fig2b.csv",
        "paper-fig2b-readings.csv",
        "paper-fig2b.svg",
    ] {
        assert!(dir.path().join("out").join(f).is_file(), "missing out/{f}");
    }
    let text = stdout(&o);
    assert!(text.starts_with("paper-fig2b: reached at t = "), "{text}");
    assert!(text.contains("zigzag_index") && text.contains("nfev"));
    // The main job records its run too.
    assert!(
        dir.path().join("out/run.mcap").is_file(),
        "missing out/run.mcap"
    );
    assert!(text.contains("out/run.mcap"), "{text}");
}

#[test]
fn no_record_skips_the_default_log() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(dir.path(), &["run", "--no-record", "--quiet"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(dir.path().join("out/paper-fig2b.csv").is_file());
    assert!(!dir.path().join("out/run.mcap").exists());
}

/// `vff run ARGS... --json`: the one run's JSON object.
fn run_json_of(dir: &Path, args: &[&str]) -> Value {
    let mut all = vec!["run"];
    all.extend_from_slice(args);
    all.push("--json");
    let o = vff(dir, &all);
    assert!(code(&o) <= 1, "{}", stderr(&o));
    let mut runs = json_lines(&o);
    assert_eq!(runs.len(), 1);
    runs.remove(0)
}

#[test]
fn record_writes_a_log_that_inspect_summarises_with_every_topic() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_json_of(
        dir.path(),
        &["--builtin", "paper-fig2b", "--record", "fig.mcap"],
    );
    assert_eq!(r["files"]["log"], "fig.mcap");
    let o = vff(dir.path(), &["inspect", "fig.mcap"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.starts_with("fig.mcap: complete log, "), "{text}");
    for (topic, schema) in [
        ("/tf", "foxglove.FrameTransform"),
        ("/robot/pose", "foxglove.PoseInFrame"),
        ("/robot/path", "foxglove.PosesInFrame"),
        ("/grid", "foxglove.Grid"),
        ("/sonar", "foxglove.LaserScan"),
        ("/forces", "foxglove.SceneUpdate"),
        ("/world", "foxglove.SceneUpdate"),
        ("/events", "foxglove.Log"),
    ] {
        let line = text
            .lines()
            .find(|l| l.split_whitespace().next() == Some(topic))
            .unwrap_or_else(|| panic!("no {topic} in:\n{text}"));
        let cols: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(cols[1], schema, "{line}");
        assert!(cols[2].parse::<u64>().unwrap() > 0, "{line}");
    }
    // One pose per trajectory sample, and the duration is the run's.
    let pose = text.lines().find(|l| l.contains("/robot/pose")).unwrap();
    let samples = r["samples"].as_u64().unwrap();
    assert!(
        pose.ends_with(&format!(" {samples}")),
        "{pose} vs {samples}"
    );
    assert!(text.contains("name = \"paper-fig2b\""), "{text}");
}

#[test]
fn inspect_of_a_truncated_log_works_and_says_incomplete() {
    let dir = tempfile::tempdir().unwrap();
    let _ = run_json_of(
        dir.path(),
        &["--builtin", "paper-fig2b", "--record", "fig.mcap"],
    );
    let bytes = fs::read(dir.path().join("fig.mcap")).unwrap();
    // Cut inside the data: the summary section and the last chunks are gone.
    let _ = write_bytes(dir.path(), "cut.mcap", &bytes[..bytes.len() * 2 / 3]);
    let o = vff(dir.path(), &["inspect", "cut.mcap"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("INCOMPLETE"), "{text}");
    assert!(
        text.contains("/events"),
        "the first chunks are read: {text}"
    );
    // Even a cut scenario is still there (the metadata record is written first).
    let s = vff(dir.path(), &["inspect", "cut.mcap", "--scenario"]);
    assert_eq!(code(&s), 0, "{}", stderr(&s));
    assert!(stdout(&s).contains("[target]"));
}

fn write_bytes(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn record_path_in_a_missing_directory_exits_3_before_running() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(
        dir.path(),
        &[
            "run",
            "--builtin",
            "paper-fig1",
            "--record",
            "no-such-dir/run.mcap",
        ],
    );
    assert_eq!(code(&o), 3, "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("no-such-dir/run.mcap"), "{err}");
    assert!(!dir.path().join("out/paper-fig1.csv").exists(), "it ran");
}

#[test]
fn record_with_a_batch_is_bad_usage_pointing_at_record_all() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(
        dir.path(),
        &[
            "run",
            "--builtin",
            "paper-fig1",
            "--builtin",
            "paper-fig2b",
            "--record",
            "a.mcap",
        ],
    );
    assert_eq!(code(&o), 2);
    assert!(stderr(&o).contains("--record-all"), "{}", stderr(&o));
    assert!(!dir.path().join("a.mcap").exists());
}

#[test]
fn record_all_writes_one_log_per_run() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(
        dir.path(),
        &[
            "run",
            "--builtin",
            "paper-fig1",
            "--builtin",
            "paper-fig2b",
            "--record-all",
            "--quiet",
        ],
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    for name in ["paper-fig1", "paper-fig2b"] {
        let i = vff(dir.path(), &["inspect", &format!("out/{name}.mcap")]);
        assert_eq!(code(&i), 0, "{}", stderr(&i));
        assert!(stdout(&i).contains(&format!("name = \"{name}\"")));
    }
}

#[test]
fn a_live_run_streams_on_the_given_port_and_still_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    // Port 0: the system picks a free one; --speed max: no pacing.
    let o = vff(
        dir.path(),
        &[
            "run",
            "--builtin",
            "paper-fig2b",
            "--record",
            "fig.mcap",
            "--live=127.0.0.1:0",
            "--speed",
            "max",
        ],
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("live view on ws://127.0.0.1:"), "{err}");
    assert!(dir.path().join("fig.mcap").exists());
    assert!(dir.path().join("out/paper-fig2b.csv").exists());
    // Only watched: no log file.
    let o = vff(
        dir.path(),
        &[
            "run",
            "--builtin",
            "u-trap",
            "--live=127.0.0.1:0",
            "--speed=max",
            "--quiet",
        ],
    );
    assert!(matches!(code(&o), 0 | 1), "{}", stderr(&o));
    assert!(!dir.path().join("out/u-trap.mcap").exists());
}

#[test]
fn live_view_mistakes_are_usage_errors_that_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let _ = write(dir.path(), "a.toml", "[target]\nposition = [1, 0]\n");
    for (args, says) in [
        (vec!["run", "--live=localhost", "a.toml"], "`localhost`"),
        (
            vec!["run", "--live", "a.toml"],
            "put --live after the scenario files",
        ),
        (
            vec!["run", "a.toml", "--live=127.0.0.1:0", "--speed", "0"],
            "expected a speed > 0",
        ),
        (vec!["run", "a.toml", "--speed", "2"], "--live"),
        (
            vec!["run", "--builtin", "quadrants", "--live=127.0.0.1:0"],
            "--live streams one run",
        ),
    ] {
        let o = vff(dir.path(), &args);
        assert_eq!(code(&o), 2, "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{args:?}: {}", stderr(&o));
    }
}

#[test]
fn inspect_reads_a_log_of_the_earlier_json_recorder_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/json-log-v1.mcap");
    let _ = std::fs::copy(&fixture, dir.path().join("old.mcap")).unwrap();
    let o = vff(dir.path(), &["inspect", "old.mcap"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.starts_with("old.mcap: complete log, 318 messages"),
        "{text}"
    );
    assert!(
        text.contains("log format: vff-run-log/1, messages json (written by an earlier vff"),
        "{text}"
    );
    let pose = text.lines().find(|l| l.contains("/robot/pose")).unwrap();
    assert!(pose.ends_with(" 161"), "{pose}");
    // Its scenario reruns; today's log of the same run says it is of today's format.
    let s = vff(dir.path(), &["inspect", "old.mcap", "--scenario"]);
    assert_eq!(code(&s), 0, "{}", stderr(&s));
    let _ = write(dir.path(), "again.toml", &stdout(&s));
    let again = run_json_of(dir.path(), &["again.toml", "--record", "new.mcap"]);
    assert_eq!(again["samples"].as_u64(), Some(161));
    let n = vff(dir.path(), &["inspect", "new.mcap"]);
    let text = stdout(&n);
    assert!(
        text.contains("log format: vff-run-log/2, messages protobuf\n"),
        "{text}"
    );
}

#[test]
fn inspect_scenario_reruns_to_the_identical_outcome_and_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let first = run_json_of(
        dir.path(),
        &[
            "--builtin",
            "paper-fig2b",
            "--set",
            "controller.k2=4",
            "--record",
            "fig.mcap",
        ],
    );
    let o = vff(dir.path(), &["inspect", "fig.mcap", "--scenario"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let _ = write(dir.path(), "again.toml", &stdout(&o));
    let again = run_json_of(dir.path(), &["again.toml", "--out", "again"]);
    for key in [
        "scenario",
        "outcome",
        "outcome_time",
        "metrics",
        "samples",
        "readings",
    ] {
        assert_eq!(first[key], again[key], "{key}");
    }
    // The override is part of the recorded scenario: without it the run differs.
    let plain = run_json_of(dir.path(), &["--builtin", "paper-fig2b", "--out", "plain"]);
    assert_ne!(plain["metrics"], first["metrics"]);
}

#[test]
fn recording_does_not_change_the_printed_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let plain = vff(
        dir.path(),
        &["run", "--builtin", "paper-fig2b", "--out", "a"],
    );
    let recorded = vff(
        dir.path(),
        &[
            "run",
            "--builtin",
            "paper-fig2b",
            "--out",
            "b",
            "--record",
            "b.mcap",
        ],
    );
    assert_eq!(code(&plain), 0);
    assert_eq!(code(&recorded), 0, "{}", stderr(&recorded));
    // Everything but the files line is the same.
    let body = |o: &Output| {
        stdout(o)
            .lines()
            .filter(|l| !l.trim_start().starts_with("files"))
            .map(str::to_owned)
            .collect::<Vec<_>>()
    };
    assert_eq!(body(&plain), body(&recorded));
    assert_eq!(
        fs::read(dir.path().join("a/paper-fig2b.csv")).unwrap(),
        fs::read(dir.path().join("b/paper-fig2b.csv")).unwrap()
    );
}

#[test]
fn inspect_of_a_non_mcap_file_exits_2_and_of_a_missing_one_3() {
    let dir = tempfile::tempdir().unwrap();
    let _ = write(dir.path(), "notes.txt", "not a log\n");
    let o = vff(dir.path(), &["inspect", "notes.txt"]);
    assert_eq!(code(&o), 2);
    assert!(stderr(&o).contains("notes.txt") && stderr(&o).contains("MCAP"));
    let m = vff(dir.path(), &["inspect", "gone.mcap"]);
    assert_eq!(code(&m), 3);
    assert!(stderr(&m).contains("gone.mcap"));
}

#[test]
fn json_output_has_every_documented_field() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(dir.path(), &["run", "--builtin", "paper-fig2b", "--json"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let runs = json_lines(&o);
    let r = &runs[0];
    assert_eq!(r["scenario"], "paper-fig2b");
    assert!(r["outcome_time"].as_f64().unwrap() > 0.0);
    assert!(r["outcome_position"].is_null());
    let metrics = r["metrics"].as_object().unwrap();
    for name in [
        "time_to_goal",
        "path_length",
        "path_ratio",
        "min_clearance",
        "zigzag_index",
        "readings",
        "sensing_fraction",
    ] {
        assert!(metrics.contains_key(name), "no metric {name}");
    }
    assert!(r["stats"]["nfev"].as_u64().unwrap() > 0);
    assert!(r["stats"]["naccept"].as_u64().unwrap() > 0);
    assert!(r["stats"]["nreject"].is_u64());
    assert_eq!(r["files"]["svg"], "out/paper-fig2b.svg");
}

#[test]
fn check_of_a_bad_file_gives_file_line_column_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let _ = write(
        dir.path(),
        "bad.toml",
        "[target]\nposition = [1.0, 0.0]\n[controller]\nk1 = -3\n",
    );
    let o = vff(dir.path(), &["check", "bad.toml"]);
    assert_eq!(code(&o), 2);
    let err = stderr(&o);
    assert!(err.contains("bad.toml:4:6: controller.k1 = -3"), "{err}");
}

#[test]
fn safety_and_escape_keys_are_checked_with_the_key_named() {
    let dir = tempfile::tempdir().unwrap();
    for (text, expected) in [
        (
            "[safety]\ndeceleration = -1\n",
            "bad.toml:4:16: safety.deceleration = -1",
        ),
        (
            "[safety]\noccupied_cv = 0\n",
            "bad.toml:4:15: safety.occupied_cv = 0",
        ),
        ("[escape]\nmode = \"wall\"\n", "bad.toml:4:8: escape.mode"),
        (
            "[escape]\nfollow_speed = 2\n",
            "bad.toml:4:16: escape.follow_speed = 2",
        ),
        (
            "[schedule]\ntargeted_center = \"north\"\n",
            "schedule.targeted_center",
        ),
        (
            "[vff]\ngoal_repulsion_distance = 0\n",
            "vff.goal_repulsion_distance = 0",
        ),
    ] {
        let body = format!("[target]\nposition = [1.0, 0.0]\n{text}");
        let _ = write(dir.path(), "bad.toml", &body);
        let o = vff(dir.path(), &["check", "bad.toml"]);
        assert_eq!(code(&o), 2, "{text}");
        let err = stderr(&o);
        assert!(err.contains(expected), "{text}: {err}");
    }
    // Without the governor the wall fixture collides (above); with it (the default) the
    // robot stops in front of the wall it cannot feel.
    let text = WALL_NO_REPULSION.replace("[safety]\nenabled = false\n", "");
    let _ = write(dir.path(), "wall.toml", &text);
    let o = vff(dir.path(), &["run", "wall.toml", "--json"]);
    let r = &json_lines(&o)[0];
    assert_ne!(r["outcome"], "collided", "{r}");
}

#[test]
fn hostile_files_get_a_placed_error_not_a_crash_or_an_endless_read() {
    let dir = tempfile::tempdir().unwrap();
    // An endless scenario (read until memory ran out) stops at the size limit.
    let o = vff(dir.path(), &["check", "/dev/zero"]);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("larger than 67108864 bytes"),
        "{}",
        stderr(&o)
    );
    // So does a map YAML that is endless.
    let _ = write(
        dir.path(),
        "map.toml",
        "[world]\nmap = \"/dev/zero\"\n[target]\nposition = [1, 0]\n",
    );
    let o = vff(dir.path(), &["check", "map.toml"]);
    assert_ne!(code(&o), 0);
    assert!(
        stderr(&o).contains("larger than 1048576 bytes"),
        "{}",
        stderr(&o)
    );
    // An endless map image is refused by its magic, after two bytes.
    let _ = write(
        dir.path(),
        "zero.yaml",
        "image: /dev/zero\nresolution: 0.05\norigin: [0, 0, 0]\n",
    );
    let _ = write(
        dir.path(),
        "image.toml",
        "[world]\nmap = \"zero.yaml\"\n[target]\nposition = [1, 0]\n",
    );
    let o = vff(dir.path(), &["check", "image.toml"]);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("/dev/zero: pgm image, byte 0: not a PGM image"),
        "{}",
        stderr(&o)
    );
    // Invalid UTF-8 is located by line and column, not a byte offset.
    let _ = write_bytes(
        dir.path(),
        "latin1.toml",
        b"[target]\nposition = [1, 0]\n# caf\xe9\n",
    );
    let o = vff(dir.path(), &["check", "latin1.toml"]);
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("latin1.toml:3:6: not UTF-8 text (invalid byte 0xe9)"),
        "{}",
        stderr(&o)
    );
    // An empty log, a cut magic and /dev/zero hold no log: bad input, not "INCOMPLETE".
    let _ = write_bytes(dir.path(), "empty.mcap", b"");
    let _ = write_bytes(dir.path(), "short.mcap", b"\x89MCA");
    for log in ["empty.mcap", "short.mcap", "/dev/zero"] {
        let o = vff(dir.path(), &["inspect", log]);
        assert_eq!(code(&o), 2, "{log}: {}", stdout(&o));
        assert!(
            stderr(&o).contains("not an MCAP run log"),
            "{log}: {}",
            stderr(&o)
        );
    }
    // A tolerance of 1e308 panicked inside the picture (an infinite axis range).
    let _ = write(
        dir.path(),
        "tol.toml",
        "[target]\nposition = [1, 0]\ntolerance = 1e308\n",
    );
    let o = vff(dir.path(), &["run", "tol.toml"]);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("tol.toml:3:13: target.tolerance = 1e308"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn check_of_a_good_file_prints_ok() {
    let dir = tempfile::tempdir().unwrap();
    let _ = write(dir.path(), "good.toml", WALL_NO_REPULSION);
    let o = vff(dir.path(), &["check", "good.toml"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(stdout(&o), "good.toml: ok\n");
}

#[test]
fn shown_builtin_passes_check() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(dir.path(), &["show", "paper-fig2b"]);
    assert_eq!(code(&o), 0);
    let _ = write(dir.path(), "copy.toml", &stdout(&o));
    let c = vff(dir.path(), &["check", "copy.toml"]);
    assert_eq!(code(&c), 0, "{}", stderr(&c));
}

#[test]
fn set_typo_gets_a_suggestion_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(
        dir.path(),
        &["run", "--builtin", "paper-fig1", "--set", "controller.k3=1"],
    );
    assert_eq!(code(&o), 2);
    let err = stderr(&o);
    assert!(
        err.contains("controller.k3") && err.contains("did you mean"),
        "{err}"
    );
    assert!(!dir.path().join("out/paper-fig1.csv").exists());
}

#[test]
fn set_overrides_apply_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(
        dir.path(),
        &[
            "run",
            "--builtin",
            "paper-fig1",
            "--json",
            "--set",
            "sim.t_max=1",
            "--set",
            "sim.t_max=2",
        ],
    );
    assert_eq!(
        code(&o),
        1,
        "the last override (2 s) is too short to arrive"
    );
    let r = &json_lines(&o)[0];
    assert_eq!(r["outcome"], "timeout");
    assert!(
        (r["outcome_time"].as_f64().unwrap() - 2.0).abs() < 0.1,
        "{r}"
    );
}

#[test]
fn missing_file_exits_3_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(dir.path(), &["run", "no-such-scenario.toml"]);
    assert_eq!(code(&o), 3);
    assert!(
        stderr(&o).contains("no-such-scenario.toml"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn builtin_u_trap_does_not_reach_and_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(dir.path(), &["run", "--builtin", "u-trap", "--json"]);
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    assert_ne!(json_lines(&o)[0]["outcome"], "reached");
}

#[test]
fn wall_without_repulsion_collides_with_exit_1_and_position() {
    let dir = tempfile::tempdir().unwrap();
    let _ = write(dir.path(), "wall.toml", WALL_NO_REPULSION);
    let o = vff(dir.path(), &["run", "wall.toml", "--json"]);
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    let r = &json_lines(&o)[0];
    assert_eq!(r["outcome"], "collided");
    let x = r["outcome_position"][0].as_f64().unwrap();
    // The robot's disc (radius 0.15) touches the wall at x = 1.
    assert!((x - 0.85).abs() < 0.02, "{r}");
    assert!(r["metrics"]["time_to_goal"].is_null());
}

#[test]
fn batch_attempts_every_input_and_exits_with_the_worst_code() {
    let dir = tempfile::tempdir().unwrap();
    let _ = write(dir.path(), "wall.toml", WALL_NO_REPULSION);
    let o = vff(dir.path(), &["run", "wall.toml", "missing.toml", "--json"]);
    assert_eq!(code(&o), 3);
    assert_eq!(json_lines(&o).len(), 1, "the good file still ran");
    assert!(dir.path().join("out/wall.csv").is_file());
}

#[test]
fn piped_batch_shows_no_progress() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(
        dir.path(),
        &[
            "run",
            "--builtin",
            "paper-fig1",
            "--builtin",
            "paper-fig2b",
            "--json",
        ],
    );
    assert_eq!(code(&o), 0);
    assert_eq!(stderr(&o), "", "nothing on a piped stderr");
    assert_eq!(json_lines(&o).len(), 2);
}

#[test]
fn quiet_prints_nothing_but_writes_the_files() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(dir.path(), &["run", "--builtin", "paper-fig1", "--quiet"]);
    assert_eq!(code(&o), 0);
    assert_eq!(stdout(&o), "");
    assert!(dir.path().join("out/paper-fig1.svg").is_file());
}

#[test]
fn input_file_is_never_modified_even_with_out_in_its_folder() {
    let dir = tempfile::tempdir().unwrap();
    // A scenario file named like the trajectory output it would produce.
    let text = WALL_NO_REPULSION.replace("name = \"wall\"", "name = \"s\"");
    let p = write(dir.path(), "s.csv", &text);
    let o = vff(dir.path(), &["run", "s.csv", "--out", "."]);
    assert_eq!(code(&o), 3, "{}", stderr(&o));
    assert!(stderr(&o).contains("input"), "{}", stderr(&o));
    assert_eq!(fs::read_to_string(&p).unwrap(), text);
}

#[test]
fn help_documents_exit_codes() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(dir.path(), &["run", "--help"]);
    assert_eq!(code(&o), 0);
    let text = stdout(&o);
    assert!(text.contains("Exit codes") && text.contains("4  the simulation failed"));
    let top = vff(dir.path(), &["--help"]);
    assert!(stdout(&top).contains("3  a file could not be read or written"));
}

#[test]
fn unknown_subcommand_or_builtin_is_usage_error_2() {
    let dir = tempfile::tempdir().unwrap();
    assert_eq!(code(&vff(dir.path(), &["fly"])), 2);
    assert_eq!(code(&vff(dir.path(), &["run", "--builtin", "nope"])), 2);
    assert_eq!(code(&vff(dir.path(), &["show", "nope"])), 2);
}

/// A 40 x 40 map of 0.1 m cells (4 m square, origin at (-2, -2)) with an occupied block
/// 0.4 m wide across the direct line at x in [0.4, 0.8), y in [-0.6, 0.6).
fn write_tiny_map(dir: &Path) {
    let (w, h) = (40usize, 40usize);
    let mut px = vec![254u8; w * h];
    for row in 0..h {
        // Image row 0 is the top (highest y): y of the row's bottom edge.
        let y = -2.0 + 0.1 * (h - 1 - row) as f64;
        for (col, p) in px.iter_mut().skip(row * w).take(w).enumerate() {
            let x = -2.0 + 0.1 * col as f64;
            if (0.39..0.79).contains(&x) && (-0.61..0.59).contains(&y) {
                *p = 0;
            }
        }
    }
    let mut pgm = format!("P5\n# tiny test map\n{w} {h}\n255\n").into_bytes();
    pgm.extend_from_slice(&px);
    let maps = dir.join("maps");
    fs::create_dir_all(&maps).unwrap();
    fs::write(maps.join("tiny.pgm"), pgm).unwrap();
    fs::write(
        maps.join("tiny.yaml"),
        "image: tiny.pgm\nresolution: 0.1\norigin: [-2.0, -2.0, 0.0]\nnegate: 0\n\
         occupied_thresh: 0.65\nfree_thresh: 0.196\n",
    )
    .unwrap();
}

const MAP_SCENARIO: &str = r#"
name = "tiny-map"
[robot]
start = [-1.2, 0.0, 0.0]
radius = 0.1
[target]
position = [1.5, 0.0]
[sensor]
kind = "ideal"
[sim]
t_max = 40
[world]
map = "maps/tiny.yaml"
"#;

#[test]
fn ros_map_scenario_loads_its_map_relative_to_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let scen = dir.path().join("scen");
    fs::create_dir(&scen).unwrap();
    write_tiny_map(&scen);
    let _ = write(&scen, "s.toml", MAP_SCENARIO);
    // Run from the temp dir, not the scenario's folder: the map is found next to the file.
    let o = vff(dir.path(), &["run", "scen/s.toml", "--json"]);
    assert!(code(&o) <= 1, "{}", stderr(&o));
    let r = &json_lines(&o)[0];
    let min_clearance = r["metrics"]["min_clearance"].as_f64();
    // Without the map's block the world would be empty and the clearance infinite (null).
    let c = min_clearance.unwrap_or_else(|| panic!("no finite clearance: {r}"));
    assert!(c.is_finite() && c < 1.0, "{r}");
    let svg = fs::read_to_string(dir.path().join("out/tiny-map.svg")).unwrap();
    assert!(svg.contains("<polygon"), "the map's block is drawn");
}

#[test]
fn ros_map_missing_image_exits_3_naming_the_image() {
    let dir = tempfile::tempdir().unwrap();
    write_tiny_map(dir.path());
    fs::remove_file(dir.path().join("maps/tiny.pgm")).unwrap();
    let _ = write(dir.path(), "s.toml", MAP_SCENARIO);
    let o = vff(dir.path(), &["check", "s.toml"]);
    assert_eq!(code(&o), 3);
    let err = stderr(&o);
    assert!(err.contains("tiny.pgm") && err.contains("s.toml"), "{err}");
}

#[test]
fn ros_map_bad_image_exits_2_naming_the_image() {
    let dir = tempfile::tempdir().unwrap();
    write_tiny_map(dir.path());
    fs::write(dir.path().join("maps/tiny.pgm"), b"P6\n1 1\n255\n\x00").unwrap();
    let _ = write(dir.path(), "s.toml", MAP_SCENARIO);
    let o = vff(dir.path(), &["check", "s.toml"]);
    assert_eq!(code(&o), 2);
    assert!(stderr(&o).contains("tiny.pgm"), "{}", stderr(&o));
}

#[test]
fn turtlebot3_world_map_runs_a_short_scenario() {
    let yaml = Path::new(TB3_DIR).join("map.yaml");
    assert!(
        yaml.is_file(),
        "{} is part of the repository",
        yaml.display()
    );
    let dir = tempfile::tempdir().unwrap();
    // Along the free lane between the pillar rows at y = 0 and y = -1.1.
    let text = format!(
        "name = \"tb3\"\n[robot]\nstart = [-1.8, -0.55, 0.0]\nradius = 0.1\n\
         [target]\nposition = [0.0, -0.55]\n[sensor]\nkind = \"ideal\"\n[sim]\nt_max = 20\n\
         [world]\nmap = \"{}\"\n",
        yaml.display()
    );
    let _ = write(dir.path(), "tb3.toml", &text);
    let o = vff(dir.path(), &["run", "tb3.toml", "--json"]);
    assert!(code(&o) <= 1, "{}", stderr(&o));
    let r = &json_lines(&o)[0];
    let c = r["metrics"]["min_clearance"].as_f64().unwrap_or(f64::NAN);
    assert!(
        c.is_finite() && c > 0.0,
        "the map's walls are obstacles: {r}"
    );
    assert!(dir.path().join("out/tb3.svg").is_file());
}
