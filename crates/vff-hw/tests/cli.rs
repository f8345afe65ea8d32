//! The `vff-robot` binary: exit codes, messages, a run against the emulation.
// The robot, its configuration and the emulation need the `std` feature (default).
#![cfg(feature = "std")]

use std::path::PathBuf;
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vff-robot"))
}

/// A config file with `text` in a fresh temporary directory.
fn config_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vff-robot-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("robot.toml");
    std::fs::write(&path, text).unwrap();
    path
}

const GOOD: &str = "[controller]\nv_max = 0.15\n";

fn run(args: &[&str]) -> (i32, String, String) {
    let Output {
        status,
        stdout,
        stderr,
    } = bin().args(args).output().unwrap();
    (
        status.code().unwrap_or(-1),
        String::from_utf8_lossy(&stdout).into_owned(),
        String::from_utf8_lossy(&stderr).into_owned(),
    )
}

#[test]
fn help_documents_the_exit_codes() {
    let (code, out, _) = run(&["--help"]);
    assert_eq!(code, 0);
    for needle in [
        "--config",
        "--sim",
        "--record",
        "--target",
        "EXIT CODES",
        "5   interrupted",
    ] {
        assert!(out.contains(needle), "{needle}");
    }
}

#[test]
fn a_run_against_the_emulation_arrives() {
    let cfg = config_file("arrive", GOOD);
    let (code, out, err) = run(&["--config", cfg.to_str().unwrap(), "--sim", "post"]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(
        out.contains("outcome:        arrived at the target"),
        "{out}"
    );
    assert!(
        out.contains("motors:         stopped and de-energised"),
        "{out}"
    );
    assert!(
        err.contains("start: pose (0.000, 0.000, 0.000 rad), target (-1.000, 1.000)"),
        "{err}"
    );
}

#[test]
fn a_scenario_and_a_target_can_be_given() {
    let cfg = config_file("scenario", GOOD);
    let (code, out, err) = run(&[
        "--config",
        cfg.to_str().unwrap(),
        "--sim",
        "paper-fig2b",
        "--target=-1.2,1.0",
        "-q",
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(err.is_empty(), "quiet: {err}");
    assert!(out.contains("target:         (-1.200, 1.000)"), "{out}");
}

#[test]
fn the_time_limit_stops_the_robot_with_code_4() {
    let cfg = config_file("limit", GOOD);
    let (code, out, _) = run(&[
        "--config",
        cfg.to_str().unwrap(),
        "--sim",
        "post",
        "--t-max",
        "3",
    ]);
    assert_eq!(code, 4, "{out}");
    assert!(out.contains("time limit reached"), "{out}");
    assert!(out.contains("stopped and de-energised"), "{out}");
}

#[test]
fn report_jitter_runs_the_emulation_in_real_time_and_prints_the_distribution() {
    let cfg = config_file("jitter", GOOD);
    let (code, out, err) = run(&[
        "--config",
        cfg.to_str().unwrap(),
        "--sim",
        "post",
        "--t-max",
        "0.5",
        "--report-jitter",
    ]);
    assert_eq!(code, 4, "{out}{err}");
    let line = out
        .lines()
        .find(|l| l.starts_with("tick lateness:"))
        .unwrap_or_else(|| panic!("no jitter line: {out}"));
    assert!(
        line.contains("median") && line.contains("99th percentile") && line.contains("max"),
        "{line}"
    );
    assert!(line.contains("this machine's clock"), "{line}");
    // On the machine's clock, 0.5 s of simulated time takes at least 0.5 s of wall time
    // (faster than real time it would take a few milliseconds).
    let time = out.lines().find(|l| l.starts_with("time:")).unwrap();
    let numbers: Vec<f64> = time
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    let [simulated, wall] = numbers[..] else {
        panic!("{time}");
    };
    assert!(simulated >= 0.5 && wall >= simulated - 0.01, "{time}");
    let ticks: u64 = line
        .split('(')
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!((1..=501).contains(&ticks), "{line}");
}

#[test]
fn a_standard_error_that_takes_nothing_never_holds_up_the_loop() {
    // --verbose logs every reading and command, some 100 kB over this run; nobody reads
    // standard error, whose pipe is full after 64 KiB. The loop only queues its lines and
    // drops what does not fit: the run ends on its time limit and the program exits
    // (writing its log line by line on the loop's thread, it would block for ever).
    let cfg = config_file("stalled-stderr", GOOD);
    let mut child = bin()
        .args([
            "--config",
            cfg.to_str().unwrap(),
            "--sim",
            "u-trap",
            "--t-max",
            "60",
            "--verbose",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // A guard against a hang, not a speed bound: the run takes seconds.
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > core::time::Duration::from_secs(300) {
            child.kill().unwrap();
            panic!("vff-robot blocked on its standard error");
        }
        std::thread::sleep(core::time::Duration::from_millis(50));
    };
    let mut out = String::new();
    let _ = std::io::Read::read_to_string(&mut child.stdout.take().unwrap(), &mut out).unwrap();
    assert_eq!(status.code(), Some(4), "{out}");
    assert!(out.contains("outcome:        time limit reached"), "{out}");
    assert!(out.contains("stopped and de-energised"), "{out}");
}

#[test]
fn config_errors_name_file_line_key_and_value() {
    let cfg = config_file("bad", "[turret]\nstep_rate = 800\nsettle_time = -0.5\n");
    let (code, _, err) = run(&["--config", cfg.to_str().unwrap(), "--sim", "post"]);
    assert_eq!(code, 2);
    let expected = format!(
        "vff-robot: {}:3:15: `turret.settle_time` = -0.5: expected a finite number >= 0",
        cfg.display()
    );
    assert!(err.contains(&expected), "{err}");
}

#[test]
fn usage_errors_exit_with_code_2() {
    let cfg = config_file("usage", GOOD);
    let c = cfg.to_str().unwrap();
    for args in [
        vec!["--sim", "post"],
        vec!["--config", c, "--sim", "post", "--target", "1;2"],
        vec!["--config", c, "--sim", "nowhere"],
        vec!["--config", c, "--bogus"],
        vec!["--config", "/nonexistent/robot.toml", "--sim", "post"],
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.starts_with("vff-robot: "), "{err}");
    }
}

#[cfg(not(feature = "linux"))]
#[test]
fn hardware_needs_the_linux_feature() {
    let cfg = config_file("hw", GOOD);
    let (code, _, err) = run(&["--config", cfg.to_str().unwrap()]);
    assert_eq!(code, 3);
    assert!(
        err.contains("real hardware is not available in this build"),
        "{err}"
    );
    assert!(err.contains("--features linux"), "{err}");
}

#[cfg(feature = "linux")]
#[test]
fn hardware_errors_name_the_device() {
    let cfg = config_file(
        "hw-linux",
        "[robot]\ntarget = [1.0, 0.0]\n[srf08]\nbus = \"/nonexistent/i2c-7\"\n",
    );
    let (code, out, err) = run(&["--config", cfg.to_str().unwrap()]);
    assert_eq!(code, 1, "{out}\n{err}");
    assert!(err.contains("/nonexistent/i2c-7"), "{err}");
}

/// `loop: ... N commands` of the summary.
fn commands_in(summary: &str) -> u64 {
    let line = summary
        .lines()
        .find(|l| l.starts_with("loop:"))
        .expect("loop line");
    let before = line.split(" commands").next().unwrap();
    before.rsplit(' ').next().unwrap().parse().unwrap()
}

#[test]
fn a_recorded_run_has_the_simulators_topics() {
    let cfg = config_file("record", GOOD);
    let log = cfg.with_file_name("run.mcap");
    let (code, out, err) = run(&[
        "--config",
        cfg.to_str().unwrap(),
        "--sim",
        "post",
        "--record",
        log.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("record:         "), "{out}");
    let summary = vff_io::record::summarize(&std::fs::read(&log).unwrap()).unwrap();
    assert!(summary.complete);
    for (topic, _) in vff_io::record::TOPICS {
        assert!(summary.topic(topic).is_some(), "{topic}");
    }
    assert_eq!(
        summary
            .topic(vff_io::record::TOPIC_POSE)
            .unwrap()
            .message_count,
        commands_in(&out)
    );
}

#[test]
fn an_unwritable_log_fails_before_the_run() {
    let cfg = config_file("record-bad", GOOD);
    let (code, out, err) = run(&[
        "--config",
        cfg.to_str().unwrap(),
        "--sim",
        "post",
        "--record",
        "/nonexistent/dir/run.mcap",
    ]);
    assert_eq!(code, 3, "{out}\n{err}");
    assert!(err.contains("/nonexistent/dir/run.mcap"), "{err}");
    assert!(out.is_empty(), "the robot ran: {out}");
    assert!(!err.contains("start: pose"), "{err}");
}

#[test]
fn a_start_after_an_unclean_end_refuses_until_the_robot_is_placed() {
    let config = config_file("state", GOOD);
    let state = config.with_file_name("state");
    let c = config.to_str().unwrap();
    let s = state.to_str().unwrap();
    // A clean run leaves `stopped`.
    let (code, out, err) = run(&["--config", c, "--sim", "post", "--state", s, "-q"]);
    assert_eq!(code, 0, "{out}{err}");
    let text = std::fs::read_to_string(&state).unwrap();
    assert!(text.starts_with("stopped turret_steps="), "{text}");
    // A run that died leaves `running`: the next start refuses, moving nothing.
    std::fs::write(&state, "running\n").unwrap();
    let (code, out, err) = run(&["--config", c, "--sim", "post", "--state", s]);
    assert_eq!(code, 7, "{out}{err}");
    assert!(
        err.contains("did not end cleanly") && err.contains("--placed"),
        "{err}"
    );
    assert!(!out.contains("outcome"), "{out}");
    // Told it is placed, it runs.
    let (code, out, err) = run(&["--config", c, "--sim", "post", "--state", s, "--placed"]);
    assert_eq!(code, 0, "{out}{err}");
}

#[test]
fn a_second_sigint_still_releases_the_motors_before_exiting() {
    // A long run (u-trap: stuck, never arrives) and two signals at once: the loop halts and
    // releases the motors, then the program exits without finishing its log. The process
    // is stopped while both are sent (a SIGINT and a SIGTERM: two SIGINTs pending at once
    // would merge into one), so both are there when it goes on, however busy the machine.
    use std::io::{BufRead as _, BufReader, Read as _};
    let config = config_file("sigint", GOOD);
    let log = config.with_file_name("run.mcap");
    let mut child = bin()
        .args([
            "--config",
            config.to_str().unwrap(),
            "--sim",
            "u-trap",
            "--t-max",
            "100000",
            "--record",
            log.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The handlers are in place once the loop has logged its start.
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut text = String::new();
    while !text.contains("start: pose") {
        let mut line = String::new();
        assert!(err.read_line(&mut line).unwrap() > 0, "no start: {text}");
        text.push_str(&line);
    }
    let pid = child.id().to_string();
    let kill = |sig: &str| {
        let ok = Command::new("kill").args([sig, &pid]).status().unwrap();
        assert!(ok.success(), "kill {sig}");
    };
    // SIGSTOP takes effect when the process next enters the kernel; a SIGINT sent before
    // that would be handled first (lower signals are taken first) and the graceful stop
    // could finish before the SIGTERM. So wait until the process is really stopped.
    kill("-STOP");
    let stat = format!("/proc/{pid}/stat");
    let stopped = (0..500).any(|_| {
        let state = std::fs::read_to_string(&stat).ok().and_then(|s| {
            s.rsplit_once(')')
                .map(|(_, rest)| rest.trim_start().to_owned())
        });
        if state.is_some_and(|s| s.starts_with('T')) {
            return true;
        }
        std::thread::sleep(core::time::Duration::from_millis(10));
        false
    });
    assert!(stopped, "the process did not stop");
    for sig in ["-INT", "-TERM", "-CONT"] {
        kill(sig);
    }
    let _ = err.read_to_string(&mut text).unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(5), "{text}");
    assert!(
        text.contains("stop: shutdown requested")
            && text.contains("second signal: motors stopped and de-energised"),
        "{text}"
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        !stdout.contains("outcome"),
        "the run was finished: {stdout}"
    );
}

/// A 2 m x 1.5 m room of 0.05 m cells as a ROS map: walls on the border, free inside.
fn room_map(dir: &std::path::Path) {
    let (w, h) = (40usize, 30usize);
    let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
    for row in 0..h {
        for col in 0..w {
            let wall = row == 0 || row == h - 1 || col == 0 || col == w - 1;
            pgm.push(if wall { 0 } else { 254 });
        }
    }
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    std::fs::write(dir.join("maps/room.pgm"), pgm).unwrap();
    std::fs::write(
        dir.join("maps/room.yaml"),
        "image: room.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n\
         occupied_thresh: 0.65\nfree_thresh: 0.196\n",
    )
    .unwrap();
}

/// `min clearance: X m` of the summary.
fn clearance_in(summary: &str) -> f64 {
    let line = summary
        .lines()
        .find(|l| l.starts_with("min clearance:"))
        .expect("clearance line");
    line.split_whitespace()
        .find_map(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("{line}"))
}

#[test]
fn a_scenario_with_a_map_runs_its_map_resolved_from_the_scenario_file() {
    // The example robot config, as a user would start it, against a scenario whose
    // `world.map` is relative to the scenario file (run from another directory).
    let example = concat!(env!("CARGO_MANIFEST_DIR"), "/robot.example.toml");
    let dir = tempfile::tempdir().unwrap();
    room_map(dir.path());
    let scenario = dir.path().join("room.toml");
    std::fs::write(
        &scenario,
        "name = \"room\"\n[robot]\nstart = [0.5, 0.75, 0.0]\nradius = 0.15\n\
         [target]\nposition = [1.5, 0.75]\n[world]\nmap = \"maps/room.yaml\"\n",
    )
    .unwrap();
    let (code, out, err) = run(&[
        "--config",
        example,
        "--sim",
        scenario.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("world:          room"), "{out}");
    assert!(
        out.contains("outcome:        arrived at the target"),
        "{out}"
    );
    // The walls are in the world: 0.75 m from the path less the cell and the radius.
    let clearance = clearance_in(&out);
    assert!(clearance > 0.0 && clearance < 0.6, "{out}");

    // A map that is not there is a usage error naming the map file and the scenario.
    std::fs::remove_file(dir.path().join("maps/room.yaml")).unwrap();
    let (code, out, err) = run(&["--config", example, "--sim", scenario.to_str().unwrap()]);
    assert_eq!(code, 2, "{out}\n{err}");
    assert!(
        err.contains("maps/room.yaml") && err.contains("room.toml"),
        "{err}"
    );
}

#[test]
fn a_simulated_run_watched_live_is_held_to_real_time() {
    let example = concat!(env!("CARGO_MANIFEST_DIR"), "/robot.example.toml");
    let t = std::time::Instant::now();
    let (code, _, err) = run(&[
        "--config",
        example,
        "--sim",
        "post",
        "--live=127.0.0.1:0",
        "--t-max",
        "1.5",
    ]);
    let wall = t.elapsed().as_secs_f64();
    assert!(err.contains("live view on ws://127.0.0.1:"), "{err}");
    assert_ne!(code, 2, "{err}");
    // 1.5 s simulated, watched: at least about that long on the wall clock.
    assert!(wall >= 1.3, "{wall} s");
    let (code, _, err) = run(&["--config", example, "--sim", "post", "--live=localhost"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--live") && err.contains("`localhost`"),
        "{err}"
    );
}
