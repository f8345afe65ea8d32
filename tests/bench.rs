//! `vff bench` end to end: a smoke benchmark over every suite, its files, its determinism
//! across thread counts, and its errors.

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

fn vff(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vff"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the vff binary runs")
}

fn code(o: &Output) -> i32 {
    o.status.code().expect("exited normally")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A few worlds of every suite: BARN 0 and 2, tb3 pairs 0-2, two generated worlds, and two
/// classics.
const SMOKE: &[&str] = &[
    "bench",
    "barn",
    "tb3",
    "generated:count=2,seed=4",
    "classic",
    "--worlds",
    "0-2,paper-fig2b,u-trap",
];

#[test]
fn a_smoke_bench_over_every_suite_writes_its_files_and_threads_do_not_change_the_runs() {
    let dir = tempfile::tempdir().unwrap();
    let mut one = SMOKE.to_vec();
    one.extend(["--threads", "1", "--out", "one", "--json"]);
    let o = vff(dir.path(), &one);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let summary: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["runs"], 2 + 3 + 2 + 2);
    let suites: Vec<&str> = summary["summaries"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["suite"].as_str().unwrap())
        .collect();
    assert_eq!(suites, ["barn", "tb3", "generated", "classic"]);
    let classic = &summary["summaries"][3];
    assert_eq!(classic["as_expected"]["count"], 2, "{classic}");
    // Every suite measures its map; the three with a reference path their false blocking.
    for s in summary["summaries"].as_array().unwrap() {
        let keys = [
            "mean_map_precision",
            "mean_map_recall",
            "mean_false_blocking",
        ];
        let n = if s["suite"] == "classic" { 2 } else { 3 };
        for k in &keys[..n] {
            let x = s[k].as_f64().unwrap_or(f64::NAN);
            assert!((0.0..=1.0).contains(&x), "{k}: {s}");
        }
    }

    let mut two = SMOKE.to_vec();
    two.extend(["--threads", "2", "--out", "two", "--quiet"]);
    let o = vff(dir.path(), &two);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(o.stdout.is_empty());

    let runs_one = fs::read_to_string(dir.path().join("one/runs.csv")).unwrap();
    let runs_two = fs::read_to_string(dir.path().join("two/runs.csv")).unwrap();
    assert_eq!(
        runs_one, runs_two,
        "--threads 1 and 2 give the same runs.csv"
    );
    assert_eq!(runs_one.lines().count(), 1 + 9);
    assert!(runs_one.starts_with("suite,world,configuration,seed,outcome,"));
    let header = runs_one.lines().next().unwrap();
    assert!(
        header.ends_with(",error,map_precision,map_recall,false_blocking"),
        "{header}"
    );
    for f in [
        "summary.csv",
        "outcomes.svg",
        "sheet-barn-default.svg",
        "sheet-tb3-default.svg",
        "sheet-generated-default.svg",
        "sheet-classic-default.svg",
    ] {
        let text = fs::read_to_string(dir.path().join("one").join(f)).unwrap();
        assert!(!text.is_empty(), "{f}");
    }
}

#[test]
fn a_matrix_runs_every_combination_and_labels_it() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(
        dir.path(),
        &[
            "bench",
            "classic",
            "--worlds",
            "paper-fig2b",
            "--matrix",
            "controller.v_max=0.2,0.3",
            "--matrix",
            "sensor.count=8,12",
            "--repeats",
            "2",
            "--seed",
            "5",
            "--out",
            "m",
        ],
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let runs = fs::read_to_string(dir.path().join("m/runs.csv")).unwrap();
    let configs: Vec<&str> = runs
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap())
        .collect();
    assert_eq!(
        configs,
        [
            "controller.v_max=0.2;sensor.count=8",
            "controller.v_max=0.2;sensor.count=8",
            "controller.v_max=0.2;sensor.count=12",
            "controller.v_max=0.2;sensor.count=12",
            "controller.v_max=0.3;sensor.count=8",
            "controller.v_max=0.3;sensor.count=8",
            "controller.v_max=0.3;sensor.count=12",
            "controller.v_max=0.3;sensor.count=12",
        ]
    );
    let seeds: Vec<&str> = runs
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap())
        .collect();
    assert_eq!(seeds, ["5", "6", "5", "6", "5", "6", "5", "6"]);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("[0."), "rates with intervals: {table}");
}

#[test]
fn bad_benchmark_input_exits_2_and_names_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(dir.path(), &["bench", "barnyard"]);
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("unknown suite `barnyard`"),
        "{}",
        stderr(&o)
    );
    let o = vff(
        dir.path(),
        &["bench", "classic", "--set", "controller.k3=1"],
    );
    assert_eq!(code(&o), 2);
    assert!(stderr(&o).contains("did you mean `k2`"), "{}", stderr(&o));
    let o = vff(dir.path(), &["bench", "generated:fill=2"]);
    assert_eq!(code(&o), 2);
    assert!(stderr(&o).contains("generated:fill=2"), "{}", stderr(&o));
    let o = vff(dir.path(), &["bench", "classic", "--worlds", "nowhere"]);
    assert_eq!(code(&o), 2);
    assert!(stderr(&o).contains("selects no world"), "{}", stderr(&o));
    assert!(
        !dir.path().join("out").exists(),
        "nothing written on bad input"
    );
}

#[test]
fn record_all_writes_a_log_per_run_that_reruns_to_its_outcome() {
    let dir = tempfile::tempdir().unwrap();
    let o = vff(
        dir.path(),
        &[
            "bench",
            "classic",
            "--worlds",
            "paper-fig2b,u-trap",
            "--matrix",
            "controller.v_max=0.2,0.3",
            "--record-all",
            "--threads",
            "2",
            "--out",
            "r",
            "--quiet",
        ],
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let runs = fs::read_to_string(dir.path().join("r/runs.csv")).unwrap();
    let mut logs: Vec<String> = fs::read_dir(dir.path().join("r/logs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    logs.sort();
    assert_eq!(
        logs,
        [
            "paper-fig2b-controller.v_max_0.2.mcap",
            "paper-fig2b-controller.v_max_0.3.mcap",
            "u-trap-controller.v_max_0.2.mcap",
            "u-trap-controller.v_max_0.3.mcap",
        ]
    );
    for line in runs.lines().skip(1) {
        let cols: Vec<&str> = line.split(',').collect();
        let log = format!("r/logs/{}-{}.mcap", cols[1], cols[2].replace('=', "_"));
        let i = vff(dir.path(), &["inspect", &log]);
        assert_eq!(code(&i), 0, "{}", stderr(&i));
        assert!(String::from_utf8_lossy(&i.stdout).contains("complete log"));
        let s = vff(dir.path(), &["inspect", &log, "--scenario"]);
        assert_eq!(code(&s), 0, "{}", stderr(&s));
        fs::write(dir.path().join("again.toml"), &s.stdout).unwrap();
        let again = vff(dir.path(), &["run", "again.toml", "--json", "--no-record"]);
        let result: Value = serde_json::from_slice(&again.stdout).unwrap();
        assert_eq!(result["outcome"], cols[4], "{log}");
    }
    // --record-all runs the benchmark; --export runs nothing: they exclude each other.
    let o = vff(
        dir.path(),
        &["bench", "classic", "--record-all", "--export", "x"],
    );
    assert_eq!(code(&o), 2, "{}", stderr(&o));
}
